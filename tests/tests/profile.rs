//! The sonotrode whose amplitude varies over its face (`sonotrode.profile`,
//! `sonopeen_engine::amplitude`), against exact references: a sphere bouncing at a fixed
//! radius meets the uniform plate of that radius's amplitude, every contact with a drooping
//! and rocking plate is a true touch and none is missed, and the energy the plate gives an
//! elastic gas is the work of its force.

use sonopeen_engine::config::*;
use sonopeen_engine::{Collision, EventKind, Simulation};
use sonopeen_tests::{chamber, surface, with_spheres};

const G: f64 = 9.81;
const HALF: f64 = 0.0015;
const R: f64 = 0.035;

/// A droop to 0.9 at the rim with a 4 % rocking mode along x, ξ = x/R:
/// P = 1 − 0.1 (ξ² + η²) + 0.04 ξ.
fn droop_and_rock() -> Profile {
    Profile::Polynomial {
        terms: vec![
            ProfileTerm { x: 0, y: 0, c: 1.0 },
            ProfileTerm { x: 2, y: 0, c: -0.1 },
            ProfileTerm { x: 0, y: 2, c: -0.1 },
            ProfileTerm { x: 1, y: 0, c: 0.04 },
        ],
        radius_m: None,
    }
}

/// The profile written out here, independently of the engine's polynomial.
fn ratio(x: f64, y: f64) -> f64 {
    let (xi, eta) = (x / R, y / R);
    1.0 - 0.1 * (xi * xi + eta * eta) + 0.04 * xi
}

/// The unit waveform at t (phase 0, 20 kHz): the saw-tooth, −1 at t = 0 rising at 4f, or
/// −cos 2πft.
fn unit_wave(w: Waveform, t: f64) -> f64 {
    let f = 20e3;
    match w {
        Waveform::Triangle => {
            let x = (2.0 * f * t).rem_euclid(2.0);
            if x < 1.0 { -1.0 + 2.0 * x } else { 3.0 - 2.0 * x }
        }
        Waveform::Sine => -(std::f64::consts::TAU * f * t).cos(),
    }
}

/// The face's speed per unit amplitude: 4f for the saw-tooth, 2πf |sin 2πft| for the sine.
fn unit_speed(w: Waveform, t: f64) -> f64 {
    let f = 20e3;
    match w {
        Waveform::Triangle => 4.0 * f,
        Waveform::Sine => (std::f64::consts::TAU * f * (std::f64::consts::TAU * f * t).sin()).abs(),
    }
}

/// A sphere with no horizontal motion sees the plate under it only: each of its bounces is
/// where the uniform plate of amplitude A₀ P(x₀, y₀), the paper's exact one-dimensional
/// problem, puts the next contact from the state the event before left it in, bounce after
/// bounce (so that the bouncing map's chaos does not enter), for both waveforms.
#[test]
fn a_sphere_bouncing_at_a_fixed_radius_meets_the_uniform_plate_of_its_amplitude() {
    use sonopeen_engine::sonotrode::{Plate, Vertical};
    for waveform in [Waveform::Triangle, Waveform::Sine] {
        let mut base = chamber(1, R, 0.04, G);
        base.sonotrode.amplitude_m = 25e-6;
        base.sonotrode.waveform = waveform;
        base.restitution.sonotrode = surface(0.8, 1.0);
        for (x0, y0) in [(0.0, 0.0), (0.012, -0.007), (-0.025, 0.02), (0.031, 0.0)] {
            let mut profiled = base.clone();
            profiled.sonotrode.profile = droop_and_rock();
            let mut uniform = base.sonotrode.clone();
            uniform.amplitude_m = 25e-6 * ratio(x0, y0);
            let plate = Plate::new(&uniform);
            let mut sim = with_spheres(&profiled, &[([x0, y0, 0.004], [0.0; 3])]);
            let mut events: Vec<Collision> = Vec::new();
            sim.run_until(0.5, &mut events).unwrap();
            let mut bounces = 0;
            for pair in events.windows(2) {
                let (before, e) = (&pair[0], &pair[1]);
                if e.kind != EventKind::Sonotrode {
                    continue;
                }
                let s = before.after_i;
                assert!(s.r[0] == x0 && s.r[1] == y0 && s.v[0] == 0.0 && s.v[1] == 0.0);
                let vertical = Vertical { z: s.r[2], vz: s.v[2], t0: before.time, g: G };
                let t = plate.next_contact(&vertical, || unreachable!("a uniform plate"), HALF, before.time);
                assert!(
                    (e.time - t).abs() < 1e-12 * t,
                    "{waveform:?} ({x0}, {y0}) bounce {bounces}: {} vs the uniform plate's {t}",
                    e.time
                );
                let (_, vs) = plate.motion(t);
                assert!(
                    (e.wall_velocity - vs).abs() < 1e-6 * vs.abs().max(1.0),
                    "{waveform:?}: {} vs {vs}",
                    e.wall_velocity
                );
                bounces += 1;
            }
            assert!(bounces >= 12, "{waveform:?} ({x0}, {y0}): {bounces} bounces");
        }
    }
}

/// Spheres crossing a drooping, rocking plate in every direction, sliding on an inelastic
/// side wall too: at every contact the gap to the face under the centre is zero to
/// 10⁻¹² m, and sampled every 2 µs (a twelfth of a ramp) no sphere is ever found through
/// the face.
#[test]
fn every_contact_with_a_drooping_plate_is_a_true_touch_and_none_is_missed() {
    for waveform in [Waveform::Triangle, Waveform::Sine] {
        touches_and_no_misses(waveform);
    }
}

fn touches_and_no_misses(waveform: Waveform) {
    let mut cfg = chamber(200, R, 0.04, G);
    cfg.sonotrode.waveform = waveform;
    cfg.sonotrode.amplitude_m = 25e-6;
    cfg.sonotrode.profile = droop_and_rock();
    cfg.restitution = Restitution {
        pair: surface(0.9, 1.0),
        side_wall: surface(0.3, 0.9),
        cover: surface(0.9, 1.0),
        sonotrode: surface(0.9, 1.0),
    };
    cfg.collapse.tc_s = 1e-5;
    cfg.initial.rms_speed_m_s = 0.5;
    let mut sim = Simulation::new(&cfg).unwrap();
    let (mut contacts, mut samples, mut slid) = (0usize, 0usize, 0usize);
    let mut worst_touch: f64 = 0.0;
    let mut worst_overlap: f64 = 0.0;
    let dt = 2e-6;
    for step in 1..=100_000 {
        let t = step as f64 * dt;
        let mut events: Vec<Collision> = Vec::new();
        sim.run_until(t, &mut events).unwrap();
        for e in events.iter().filter(|e| e.kind == EventKind::Sonotrode) {
            let r = e.after_i.r;
            let gap = r[2] - HALF - 25e-6 * ratio(r[0], r[1]) * unit_wave(waveform, e.time);
            worst_touch = worst_touch.max(gap.abs());
            contacts += 1;
            slid += usize::from(e.sliding[0]);
        }
        for i in 0..sim.len() {
            let s = sim.state(i, t);
            let gap = s.r[2] - HALF - 25e-6 * ratio(s.r[0], s.r[1]) * unit_wave(waveform, t);
            worst_overlap = worst_overlap.max(-gap);
            samples += 1;
        }
    }
    assert!(contacts > 500, "{contacts} contacts");
    assert!(worst_touch < 1e-12, "{waveform:?}: a contact {worst_touch} m off the face");
    assert!(
        worst_overlap < 1e-12,
        "{waveform:?}: a sphere {worst_overlap} m through the face in {samples} samples"
    );
    eprintln!(
        "{waveform:?}: {contacts} contacts ({slid} of sliding spheres), worst |gap| {worst_touch:.1e} m; {samples} samples"
    );
}

/// In an elastic, smooth gas the plate is the only source of energy: the kinetic and
/// potential energy gained over a run is the work of the plate's impulses, Σ J v_wall with
/// J = m Δv_z and v_wall the face's speed under the centre, to round-off.
#[test]
fn the_energy_a_profiled_plate_gives_an_elastic_gas_is_the_work_of_its_force() {
    for waveform in [Waveform::Triangle, Waveform::Sine] {
        energy_is_the_plate_s_work(waveform);
    }
}

fn energy_is_the_plate_s_work(waveform: Waveform) {
    let mut cfg = chamber(100, R, 0.04, G);
    cfg.sonotrode.waveform = waveform;
    cfg.sonotrode.amplitude_m = 25e-6;
    cfg.sonotrode.profile = droop_and_rock();
    cfg.initial.rms_speed_m_s = 0.3;
    let mut sim = Simulation::new(&cfg).unwrap();
    let m = cfg.shot.mass_kg();
    let e0 = sim.kinetic_energy() + sim.potential_energy();
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(0.5, &mut events).unwrap();
    let e1 = sim.kinetic_energy() + sim.potential_energy();
    let work: f64 = events
        .iter()
        .filter(|e| e.kind == EventKind::Sonotrode)
        .map(|e| m * (e.after_i.v[2] - e.v_i_before[2]) * e.wall_velocity)
        .sum();
    let hits = events.iter().filter(|e| e.kind == EventKind::Sonotrode).count();
    assert!(hits > 1000, "{hits} plate impacts");
    let scale = work.abs().max(e0);
    assert!(((e1 - e0) - work).abs() < 1e-9 * scale, "ΔE = {} J, work {work} J", e1 - e0);
    // And the face's speed is the profile's: A₀ P(x, y) times the waveform's, under each impact.
    for e in events.iter().filter(|e| e.kind == EventKind::Sonotrode).take(200) {
        let want = 25e-6 * ratio(e.after_i.r[0], e.after_i.r[1]) * unit_speed(waveform, e.time);
        assert!(
            (e.wall_velocity.abs() - want).abs() < 1e-9 * want.max(1e-3),
            "{} vs ±{want}",
            e.wall_velocity
        );
    }
}

/// What validation refuses, each naming the key: a profile that goes negative where a
/// sphere can touch, a term above degree 4, a profile in the periodic box, a profile whose
/// peak leaves no room under the cover, and a chamber too low for the face itself.
#[test]
fn bad_profiles_are_refused_by_name() {
    let field = |c: &Config| c.validate().unwrap_err().field;
    let mut c = chamber(10, R, 0.04, G);
    c.sonotrode.amplitude_m = 25e-6;
    c.sonotrode.profile = Profile::Droop { a2: -1.3, a4: 0.0, radius_m: None };
    assert_eq!(field(&c), "sonotrode.profile");
    c.sonotrode.profile =
        Profile::Polynomial { terms: vec![ProfileTerm { x: 5, y: 0, c: 0.1 }], radius_m: None };
    assert_eq!(field(&c), "sonotrode.profile.terms[0]");
    c.sonotrode.profile = droop_and_rock();
    c.validate().unwrap();
    // A face that rises to 2 mm at its rim in a chamber 4.5 mm high: its profile is too
    // large (the uniform face of 1 mm would fit). In one 3.5 mm high, the chamber is too low
    // for the face even without it.
    c.sonotrode.amplitude_m = 1e-3;
    c.sonotrode.profile = Profile::Droop { a2: 1.0, a4: 0.0, radius_m: None };
    c.domain = Domain::Chamber { radius_m: R, height_m: 0.0045 };
    assert_eq!(field(&c), "sonotrode.profile");
    c.domain = Domain::Chamber { radius_m: R, height_m: 0.0035 };
    assert_eq!(field(&c), "domain.height_m");
    let mut b = sonopeen_tests::periodic_box(100, 0.3);
    b.sonotrode.profile = droop_and_rock();
    assert_eq!(field(&b), "sonotrode.profile");
}

/// A flat profile (a droop with a₂ = a₄ = 0) goes down the profile's path, the quartic on
/// every ramp, and records the uniform plate's events bit for bit: the bracketed root of a
/// gap whose cubic and quartic terms vanish is the quadratic's closed form.
#[test]
fn a_flat_profile_records_the_uniform_plate_s_events_bit_for_bit() {
    let uniform = sonopeen_config::load(sonopeen_config::Source::Preset("table1-n200"), &[]).unwrap();
    let mut flat = uniform.clone();
    flat.sonotrode.profile = Profile::Droop { a2: 0.0, a4: 0.0, radius_m: None };
    let events = |cfg: &Config| {
        let mut sim = Simulation::new(cfg).unwrap();
        let mut out: Vec<Collision> = Vec::new();
        sim.run_until(1.0, &mut out).unwrap();
        out.iter()
            .map(|e| (e.time.to_bits(), e.i, e.j, e.after_i.v.map(f64::to_bits), e.wall_velocity.to_bits()))
            .collect::<Vec<_>>()
    };
    let (a, b) = (events(&uniform), events(&flat));
    assert!(a.len() > 5000, "{} events", a.len());
    assert_eq!(a, b);
}
