//! Single-sphere and pair cases with exact solutions.

use sonopeen_engine::config::*;
use sonopeen_engine::{Collision, EventKind, LazyState, Simulation};
use sonopeen_tests::*;

const G: f64 = 9.81;
const HALF: f64 = 0.0015;

/// A simulation of the given spheres (position, velocity) at t = 0.
fn with_spheres(cfg: &Config, spheres: &[([f64; 3], [f64; 3])]) -> Simulation {
    let mut cfg = cfg.clone();
    cfg.shot.count = spheres.len() as u32;
    let states: Vec<LazyState> = spheres
        .iter()
        .map(|&(r, v)| LazyState { r, v, t: 0.0, last_collision: f64::NEG_INFINITY })
        .collect();
    Simulation::from_states(&cfg, 0.0, &states).unwrap()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn drop_onto_the_static_floor_bounces_with_restitution_c() {
    let c = 0.8;
    let mut cfg = chamber(1, 0.035, 0.5, G);
    cfg.restitution.sonotrode = surface(c, 1.0);
    let z0 = 0.1;
    let mut sim = with_spheres(&cfg, &[([0.0, 0.0, z0], [0.0; 3])]);
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(1.0, &mut events).unwrap();
    // First impact after falling h = z0 − σ/2: t1 = √(2h/g), speed v1 = g t1. Bounce k
    // leaves at c^k v1 and returns 2 c^k v1 / g later, rising to (c^k v1)² / 2g.
    let h = z0 - HALF;
    let v1 = (2.0 * G * h).sqrt();
    let mut t = (2.0 * h / G).sqrt();
    let mut v = v1;
    assert!(events.len() >= 6);
    for (k, e) in events.iter().take(6).enumerate() {
        assert_eq!(e.kind, EventKind::Sonotrode);
        assert!(close(e.time, t, 1e-12), "bounce {k}: t = {} expected {t}", e.time);
        assert!(close(-e.v_i_before[2], v, 1e-11), "bounce {k}: impact speed");
        assert!(close(e.after_i.v[2], c * v, 1e-11), "bounce {k}: launch speed");
        v *= c;
        t += 2.0 * v / G;
    }
    // Apex of the first rebound, from the state half-way to the second impact.
    let e = &events[0];
    let apex_t = e.time + c * v1 / G;
    let mut replay = with_spheres(&cfg, &[(e.after_i.r, e.after_i.v)]);
    replay.run_until(apex_t - e.time, &mut ()).unwrap();
    let apex = replay.state(0, apex_t - e.time).r[2] - HALF;
    assert!(close(apex, (c * v1).powi(2) / (2.0 * G), 1e-11), "apex {apex}");
}

#[test]
fn throw_against_the_cover_reverses_with_restitution_c_t() {
    let ct = 0.6;
    let height = 0.04;
    let mut cfg = chamber(1, 0.035, height, G);
    cfg.restitution.cover = surface(ct, 1.0);
    let (z0, v0) = (0.01, 3.0);
    let mut sim = with_spheres(&cfg, &[([0.0, 0.0, z0], [0.0, 0.0, v0])]);
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(0.05, &mut events).unwrap();
    // Reaching z = H − σ/2: Δz = v0 t − g t²/2, so t = (v0 − √(v0² − 2gΔz)) / g.
    let dz = height - HALF - z0;
    let vc = (v0 * v0 - 2.0 * G * dz).sqrt();
    let t = (v0 - vc) / G;
    let e = &events[0];
    assert_eq!(e.kind, EventKind::Cover);
    assert!(close(e.time, t, 1e-12));
    assert!(close(e.v_i_before[2], vc, 1e-12));
    assert!(close(e.after_i.v[2], -ct * vc, 1e-12));
    assert!(close(e.after_i.r[2], height - HALF, 1e-14));
}

#[test]
fn head_on_pair_exchanges_momentum_by_eq_4() {
    let c = 0.7;
    let mut cfg = chamber(2, 0.035, 0.04, 0.0);
    cfg.restitution.pair = surface(c, 1.0);
    let (d, v) = (0.01, 0.5);
    let mut sim = with_spheres(&cfg, &[([-d / 2.0, 0.0, 0.02], [v, 0.0, 0.0]), ([d / 2.0, 0.0, 0.02], [-v, 0.0, 0.0])]);
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(0.01, &mut events).unwrap();
    let e = &events[0];
    assert_eq!(e.kind, EventKind::Pair);
    // They close the gap d − σ at speed 2v; eq (4) then gives v' = ∓c v.
    assert!(close(e.time, (d - 0.003) / (2.0 * v), 1e-12));
    assert!(close(e.after_i.v[0], -c * v, 1e-12));
    assert!(close(e.after_j.v[0], c * v, 1e-12));
    assert!(close(e.after_j.r[0] - e.after_i.r[0], 0.003, 1e-12));
}

#[test]
fn oblique_side_wall_hit_applies_c_w_normally_and_c_t_tangentially() {
    let (cw, ct) = (0.6, 5.0 / 7.0);
    let mut cfg = chamber(1, 0.035, 0.04, 0.0);
    cfg.restitution.side_wall = surface(cw, ct);
    let v = [0.4, 0.0, 0.1];
    let mut sim = with_spheres(&cfg, &[([0.0, 0.0, 0.02], v)]);
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(0.1, &mut events).unwrap();
    let e = &events[0];
    assert_eq!(e.kind, EventKind::SideWall);
    // From the axis the wall r = R − σ/2 is reached after (R − σ/2) / v_x; the radial
    // component reverses with c_w (eq 1), the tangential one (here v_z) keeps c_T of itself.
    assert!(close(e.time, (0.035 - HALF) / v[0], 1e-12));
    assert!(close(e.after_i.v[0], -cw * v[0], 1e-12));
    assert!(close(e.after_i.v[2], ct * v[2], 1e-12));
    assert!(e.after_i.v[1].abs() < 1e-15);
}

/// The sonotrode's stroke speed 4Af.
fn plate_speed() -> f64 {
    4.0 * 25e-6 * 20e3
}

#[test]
fn sphere_resting_on_the_rising_triangle_sonotrode_is_launched_at_the_plate_speed() {
    for cb in [1.0, 0.5] {
        let mut cfg = chamber(1, 0.035, 0.04, G);
        cfg.sonotrode = Sonotrode::default(); // φ = 0: at its lowest point, rising at 4Af
        cfg.restitution.sonotrode = surface(cb, 1.0);
        // Resting on the plate at t = 0: centre at s(0) + σ/2 = −A + σ/2.
        let mut sim = with_spheres(&cfg, &[([0.0, 0.0, -25e-6 + HALF], [0.0; 3])]);
        let mut events: Vec<Collision> = Vec::new();
        sim.run_until(0.1, &mut events).unwrap();
        let e = &events[0];
        assert_eq!(e.kind, EventKind::Sonotrode);
        assert_eq!(e.time, 0.0);
        assert!(close(e.wall_velocity, plate_speed(), 1e-12));
        // Eq (2): v' = v − (1 + c_b)(v − v_S), with v = 0: (1 + c_b) v_S.
        assert!(close(e.after_i.v[2], (1.0 + cb) * plate_speed(), 1e-12), "c_b = {cb}");
        // It then flies to the cover on a free parabola.
        let v0 = e.after_i.v[2];
        let dz = 0.04 - HALF - (-25e-6 + HALF);
        let t_cover = (v0 - (v0 * v0 - 2.0 * G * dz).sqrt()) / G;
        assert_eq!(events[1].kind, EventKind::Cover);
        assert!(close(events[1].time, t_cover, 1e-12));
    }
}

/// The first time the gap z(t) − σ/2 − s(t) turns negative, by brute-force scan.
fn brute_force_contact(sim: &Simulation, z0: f64, dt: f64) -> f64 {
    let mut t = 0.0;
    loop {
        let z = z0 - 0.5 * G * t * t;
        let (s, _) = sonopeen_engine::sonotrode::Plate::new(&sim.config().sonotrode).motion(t);
        if z - HALF - s <= 0.0 {
            return t;
        }
        t += dt;
    }
}

#[test]
fn falling_sphere_meets_the_vibrating_plate_where_a_brute_force_scan_does() {
    for waveform in [Waveform::Triangle, Waveform::Sine] {
        for (k, z0) in [0.0021, 0.0053, 0.01, 0.0301].into_iter().enumerate() {
            let mut cfg = chamber(1, 0.035, 0.04, G);
            cfg.sonotrode = Sonotrode { waveform, phase_rad: 0.7 * k as f64, ..Sonotrode::default() };
            let mut sim = with_spheres(&cfg, &[([0.0, 0.0, z0], [0.0; 3])]);
            let mut events: Vec<Collision> = Vec::new();
            sim.run_until(0.2, &mut events).unwrap();
            let e = &events[0];
            assert_eq!(e.kind, EventKind::Sonotrode);
            let dt = 1e-9;
            let t = brute_force_contact(&sim, z0, dt);
            assert!(e.time <= t && e.time > t - 2.0 * dt, "{waveform:?} z0={z0}: {} vs scan {t}", e.time);
            assert!(e.after_i.v[2] - e.wall_velocity > 0.0, "leaves the plate");
        }
    }
}
