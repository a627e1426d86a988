//! The static floor holds the shot that settles on it: no chattering.
//!
//! On an inelastic static floor (the sonotrode at A = 0) a bouncing sphere's hops shrink by
//! c each time and accumulate in finite time (the inelastic collapse). Once a hop would last
//! less than t_c, the TC model would make every further landing elastic, and the sphere
//! would chatter on the floor forever (10⁸ events per simulated second for the §3.1 chamber).
//! Instead the floor captures it: it rests there, sliding horizontally, until the end.

use sonopeen_engine::config::*;
use sonopeen_engine::{Collision, EventKind, LazyState, Simulation};
use sonopeen_tests::*;

const G: f64 = 9.81;
const HALF: f64 = 0.0015;

fn state(r: [f64; 3], v: [f64; 3], resting: bool) -> LazyState {
    LazyState { r, v, t: 0.0, last_collision: f64::NEG_INFINITY, sliding: false, resting }
}

/// The elastic chamber with an inelastic static floor and the TC model on.
fn floor(c: f64) -> Config {
    let mut cfg = chamber(1, 0.035, 0.04, G);
    cfg.restitution.sonotrode = surface(c, 1.0);
    cfg.collapse.tc_s = 1e-6;
    cfg
}

#[test]
fn a_dropped_sphere_bounces_down_and_then_rests_on_the_floor() {
    // Dropped from 20 mm with c = 0.5: landing speeds v_k = c^k √(2 g h), each hop 2 v_k/g,
    // until a hop would last less than t_c: then the floor holds it at z = σ/2, v_z = 0, and
    // it stays there, sliding at its horizontal speed.
    let c = 0.5;
    let cfg = floor(c);
    let h = 0.02;
    let mut sim = Simulation::from_states(&cfg, 0.0, &[state([0.0, 0.0, HALF + h], [0.01, 0.0, 0.0], false)]).unwrap();
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(2.0, &mut events).unwrap();
    let v0 = (2.0 * G * h).sqrt();
    // Hops until 2 c^k v0 / g < t_c.
    let landings = (0..).find(|&k| 2.0 * c.powi(k) * v0 / G < cfg.collapse.tc_s).unwrap() as usize;
    let floor_events: Vec<&Collision> = events.iter().filter(|e| e.kind == EventKind::Sonotrode).collect();
    assert_eq!(floor_events.len(), landings, "landings {:?}", floor_events.iter().map(|e| e.after_i.v[2]).collect::<Vec<_>>());
    for (k, e) in floor_events.iter().enumerate() {
        let want = c.powi(k as i32) * v0;
        assert!((-e.v_i_before[2] - want).abs() < 1e-9 * v0, "landing {k}: {} vs {want}", -e.v_i_before[2]);
    }
    let last = floor_events.last().unwrap();
    assert!(last.resting[0] && last.after_i.v[2] == 0.0 && last.after_i.r[2] == HALF);
    assert!(sim.is_resting(0));
    let s = sim.state(0, 2.0);
    assert_eq!(s.r[2], HALF);
    assert_eq!(s.v, [0.01, 0.0, 0.0]);
    assert_eq!(sim.counters().captures, 1);
}

#[test]
fn a_sphere_dropped_onto_a_held_one_bounces_off_with_energy_conserved() {
    // Elastic pair, c_T = 1: the held sphere takes only the horizontal part of the impulse
    // (the floor takes the rest), with P/m = 2 u_n / (1 + n_x² + n_y²); the kinetic energy is
    // conserved and the held sphere stays on the floor.
    let mut cfg = floor(0.5);
    cfg.shot.count = 2;
    let mut sim = Simulation::from_states(&cfg, 0.0, &[state([0.0, 0.0, HALF], [0.0; 3], true), state([0.001, 0.0, 0.02], [0.0; 3], false)]).unwrap();
    let mut events: Vec<Collision> = Vec::new();
    sim.run_collisions(1, 1.0, &mut events).unwrap();
    let e = events[0];
    assert_eq!(e.kind, EventKind::Pair);
    let ke = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>();
    let before = ke(e.v_i_before) + ke(e.v_j_before);
    let after = ke(e.after_i.v) + ke(e.after_j.v);
    assert!((after - before).abs() < 1e-12 * before, "{before} → {after}");
    assert!(e.resting[0] && e.after_i.v[2] == 0.0 && e.after_i.v[0] < 0.0, "pushed sideways along the floor: {:?}", e.after_i.v);
    assert!(e.after_j.v[2] > 0.0, "the dropped sphere bounces up");
    // Exact time: contact when the centres are σ apart, √(σ² − δ²) above.
    let t = (2.0 * (0.02 - HALF - (0.003f64.powi(2) - 0.001f64.powi(2)).sqrt()) / G).sqrt();
    assert!((e.time - t).abs() < 1e-12, "{} vs {t}", e.time);
}

#[test]
fn a_settled_bed_on_a_static_inelastic_floor_costs_few_events() {
    // The §3.1 chamber (N = 200, c_w = 0.6) with the sonotrode switched off and an
    // inelastic floor (c = 0.5): once settled, almost every sphere rests on the floor.
    let cfg = sonopeen_config::load(
        sonopeen_config::Source::Preset("sec3.1-cw0.60"),
        &["sonotrode.amplitude_m=0".into(), "restitution.sonotrode.c=0.5".into()],
    )
    .unwrap();
    let mut sim = Simulation::new(&cfg).unwrap();
    sim.run_until(1.0, &mut ()).unwrap();
    let settling = sim.counters().total();
    sim.reset_counters();
    sim.run_until(2.0, &mut ()).unwrap();
    let c = sim.counters();
    let resting = (0..sim.len()).filter(|&i| sim.is_resting(i)).count();
    println!(
        "settled floor: {settling} events in the first simulated second, then {} in the next ({} pair, {} side wall, {} floor); \
         {resting} of {} spheres resting",
        c.total(),
        c.of(EventKind::Pair),
        c.of(EventKind::SideWall),
        c.of(EventKind::Sonotrode),
        sim.len()
    );
    assert!(c.total() < 20_000, "{} events in a simulated second", c.total());
    assert!(resting > 150, "{resting} resting");
    assert!(sim.max_overlap_now() < 1e-9, "overlap {} σ (largest at a contact {} σ)", sim.max_overlap_now(), c.max_overlap_sigma);
}
