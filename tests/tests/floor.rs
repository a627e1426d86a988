//! The static floor holds the shot that settles on it: no chattering.
//!
//! On an inelastic static floor (the sonotrode at A = 0) a bouncing sphere's hops shrink by
//! c each time and accumulate in finite time (the inelastic collapse). Once a hop would last
//! less than t_c, the TC model would make every further landing elastic, and the sphere
//! would chatter on the floor forever (10⁸ events per simulated second for the §3.1 chamber).
//! Instead the floor captures it: it rests there, sliding horizontally, until the end.

use sonopeen_engine::config::*;
use sonopeen_engine::{Collision, EventKind, LazyState, Part, Simulation};
use sonopeen_geometry::TriMesh;
use sonopeen_tests::*;

const G: f64 = 9.81;
const HALF: f64 = 0.0015;

fn state(r: [f64; 3], v: [f64; 3], resting: bool) -> LazyState {
    LazyState {
        r,
        v,
        t: 0.0,
        last_collision: f64::NEG_INFINITY,
        sliding: false,
        resting,
        support: None,
        spin: [0.0; 3],
    }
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
    let mut sim =
        Simulation::from_states(&cfg, 0.0, &[state([0.0, 0.0, HALF + h], [0.01, 0.0, 0.0], false)]).unwrap();
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(2.0, &mut events).unwrap();
    let v0 = (2.0 * G * h).sqrt();
    // Hops until 2 c^k v0 / g < t_c.
    let landings = (0..).find(|&k| 2.0 * c.powi(k) * v0 / G < cfg.collapse.tc_s).unwrap() as usize;
    let floor_events: Vec<&Collision> = events.iter().filter(|e| e.kind == EventKind::Sonotrode).collect();
    assert_eq!(
        floor_events.len(),
        landings,
        "landings {:?}",
        floor_events.iter().map(|e| e.after_i.v[2]).collect::<Vec<_>>()
    );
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
    let mut sim = Simulation::from_states(
        &cfg,
        0.0,
        &[state([0.0, 0.0, HALF], [0.0; 3], true), state([0.001, 0.0, 0.02], [0.0; 3], false)],
    )
    .unwrap();
    let mut events: Vec<Collision> = Vec::new();
    sim.run_collisions(1, 1.0, &mut events).unwrap();
    let e = events[0];
    assert_eq!(e.kind, EventKind::Pair);
    let ke = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>();
    let before = ke(e.v_i_before) + ke(e.v_j_before);
    let after = ke(e.after_i.v) + ke(e.after_j.v);
    assert!((after - before).abs() < 1e-12 * before, "{before} → {after}");
    assert!(
        e.resting[0] && e.after_i.v[2] == 0.0 && e.after_i.v[0] < 0.0,
        "pushed sideways along the floor: {:?}",
        e.after_i.v
    );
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
    assert!(
        sim.max_overlap_now() < 1e-9,
        "overlap {} σ (largest at a contact {} σ)",
        sim.max_overlap_now(),
        c.max_overlap_sigma
    );
}

/// The elastic chamber with the sonotrode running (25 µm, 20 kHz: the floor holds nothing)
/// and a ledge: a flat square plate 20 mm wide at z = 15 mm, its normals up, cut into a 4 × 4
/// grid of squares (32 coplanar triangles), with restitution c (c_T = 1).
fn ledge(c: f64, n: u32) -> Config {
    let mut cfg = chamber(n, 0.035, 0.04, G);
    cfg.sonotrode.amplitude_m = 25e-6;
    cfg.collapse.tc_s = 1e-6;
    let at = |i: usize, j: usize| [-0.01 + 0.005 * i as f64, -0.01 + 0.005 * j as f64, LEDGE];
    let mut soup = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            soup.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            soup.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    cfg.parts = vec![Part::from_placed("ledge", TriMesh::from_soup(&soup).unwrap(), surface(c, 1.0))];
    cfg
}

const LEDGE: f64 = 0.015;

/// The ledge with a rim: four vertical walls 4 mm high round its border (a tray), so that
/// the shot that lands on it stays (held spheres slide without friction).
fn tray(c: f64, n: u32) -> Config {
    let mut cfg = ledge(c, n);
    let mut soup: Vec<[[f64; 3]; 3]> = (0..cfg.parts[0].placed.triangles.len())
        .map(|k| cfg.parts[0].placed.triangle(k).vertices())
        .collect();
    let (lo, hi, top) = (-0.01, 0.01, LEDGE + 0.004);
    let corners = [[lo, lo], [hi, lo], [hi, hi], [lo, hi]];
    for k in 0..4 {
        let (a, b) = (corners[k], corners[(k + 1) % 4]);
        let (p, q, r, s) = ([a[0], a[1], LEDGE], [b[0], b[1], LEDGE], [b[0], b[1], top], [a[0], a[1], top]);
        soup.push([p, q, r]);
        soup.push([p, r, s]);
    }
    cfg.parts = vec![Part::from_placed("tray", TriMesh::from_soup(&soup).unwrap(), surface(c, 1.0))];
    cfg
}

#[test]
fn a_sphere_settles_on_a_ledge_slides_across_it_and_falls_off_its_end() {
    // Dropped from 10 mm above the ledge with c = 0.5 and a horizontal speed u: its landings
    // come at c^k √(2 g h) (as on the floor), until a hop would last less than t_c; then
    // the ledge holds it at z = 15 mm + σ/2, v_z = 0, and it slides at u over the ledge's
    // 32 triangles to the edge x = 10 mm; 10⁻⁴ σ past it, at t = (10 mm + 10⁻⁴ σ − x₀)/u, it
    // leaves the ledge (a grazing event on it) and falls.
    let c = 0.5;
    let u = 0.02;
    let x0 = -0.008;
    let cfg = ledge(c, 1);
    let h = 0.01;
    let start = state([x0, 0.0013, LEDGE + HALF + h], [u, 0.0, 0.0], false);
    let mut sim = Simulation::from_states(&cfg, 0.0, &[start]).unwrap();
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(1.5, &mut events).unwrap();
    let v0 = (2.0 * G * h).sqrt();
    let landings = (0..).find(|&k| 2.0 * c.powi(k) * v0 / G < cfg.collapse.tc_s).unwrap() as usize;
    let on_ledge: Vec<&Collision> = events.iter().filter(|e| e.kind == EventKind::Part).collect();
    for (k, e) in on_ledge.iter().take(landings).enumerate() {
        let want = c.powi(k as i32) * v0;
        assert!((-e.v_i_before[2] - want).abs() < 1e-9 * v0, "landing {k}: {} vs {want}", -e.v_i_before[2]);
    }
    let capture = on_ledge[landings - 1];
    assert!(capture.resting[0] && capture.after_i.v[2] == 0.0, "{capture:?}");
    assert!((capture.after_i.r[2] - (LEDGE + HALF)).abs() < 1e-15, "{}", capture.after_i.r[2]);
    // Next on the ledge: the grazing event where the centre passes its edge, no longer held.
    let leave = on_ledge[landings];
    let x_edge = 0.01 + 1e-4 * 2.0 * HALF;
    let t_edge = (x_edge - x0) / u;
    assert!(leave.grazing && !leave.resting[0], "{leave:?}");
    assert!((leave.time - t_edge).abs() < 1e-12, "{} vs {t_edge}", leave.time);
    assert!(
        (leave.after_i.r[0] - x_edge).abs() < 1e-15 && (leave.after_i.r[2] - (LEDGE + HALF)).abs() < 1e-15
    );
    // Nothing happened between capture and edge but crossing the ledge's triangles.
    assert_eq!(events.iter().filter(|e| e.time > capture.time && e.time < leave.time).count(), 0);
    // Off the ledge, it falls (after rolling over the edge) to the plate.
    assert!(events.iter().any(|e| e.kind == EventKind::Sonotrode && e.time > leave.time));
    assert_eq!(sim.counters().captures, 1);
}

#[test]
fn a_bed_in_a_tray_settles_and_costs_few_events() {
    // 150 spheres dropped into the tray (c = 0.5) and on the static inelastic floor below
    // (the sonotrode switched off), with inelastic pairs and side wall (c = 0.5, c_T = 5/7):
    // the shot settles on both, each sphere held by the floor or the tray's face. Once
    // settled, the tray's face, rim and shot cost next to no events a simulated second (the
    // floor's bed, a two-dimensional inelastic gas, goes on cooling by pair collisions).
    let mut cfg = tray(0.5, 150);
    cfg.sonotrode.amplitude_m = 0.0;
    cfg.restitution.sonotrode = surface(0.5, 1.0);
    cfg.restitution.pair = surface(0.5, 5.0 / 7.0);
    cfg.restitution.side_wall = surface(0.5, 5.0 / 7.0);
    cfg.initial.rms_speed_m_s = 0.05;
    let mut sim = Simulation::new(&cfg).unwrap();
    sim.run_until(3.0, &mut ()).unwrap();
    sim.reset_counters();
    let mut in_tray = 0u64;
    let mut sink = sonopeen_engine::event::FnSink(|e: &Collision| {
        if e.after_i.r[2] > LEDGE || e.kind == EventKind::Part {
            in_tray += 1;
        }
    });
    sim.run_until(4.0, &mut sink).unwrap();
    let c = sim.counters().clone();
    let held = (0..sim.len()).filter(|&i| sim.is_resting(i)).count();
    let on_tray =
        (0..sim.len()).filter(|&i| sim.is_resting(i) && sim.state(i, sim.time()).r[2] > LEDGE).count();
    println!(
        "tray: {held} of {} spheres held, {on_tray} of them in the tray; in the fourth simulated second {in_tray} events in the \
         tray and {} in all ({} pair, {} side wall, {} on the tray, {} regularised)",
        sim.len(),
        c.total(),
        c.of(EventKind::Pair),
        c.of(EventKind::SideWall),
        c.part_collisions,
        c.regularised
    );
    assert!(held == sim.len() && on_tray >= 5, "{held} held, {on_tray} in the tray");
    assert!(in_tray < 1000, "{in_tray} events in the tray in a simulated second");
    assert!(sim.max_overlap_now() < 1e-9 && c.max_overlap_sigma < 1e-9, "overlap {} σ", c.max_overlap_sigma);
}

#[test]
fn a_sphere_settles_on_a_slope_and_slides_down_it() {
    // A 20 mm square plate tilted by θ = 20° about x (rising to +y), 15 mm up, c = 0.5 and
    // c_T = 1: a sphere dropped on it bounces down the slope (its normal speed falls by c at
    // each landing, its speed along the slope grows by g sin θ a second, untouched by the
    // impacts) until the face holds it: σ/2 above its plane, moving in it with the
    // acceleration g sin θ down the slope. It leaves 10⁻⁴ σ past the low edge.
    let th = 20f64.to_radians();
    let (s, c) = th.sin_cos();
    let mut cfg = chamber(1, 0.035, 0.04, G);
    cfg.collapse.tc_s = 1e-6;
    cfg.parts = vec![Part::from_placed(
        "slope",
        meshes::tilted_square([0.0, 0.0, LEDGE], 0.02, th),
        surface(0.5, 1.0),
    )];
    let m = [0.0, -s, c];
    let down = [0.0, -c, -s];
    let along = |v: [f64; 3]| v[0] * down[0] + v[1] * down[1] + v[2] * down[2];
    let height = |r: [f64; 3]| r[1] * m[1] + (r[2] - LEDGE) * m[2];
    // Dropped 1 mm onto local (x, y) = (9, 8) mm: on the triangle (−h, −h), (h, −h), (h, h),
    // which it bounces and slides down without leaving.
    let y0 = 0.008 * c;
    let z_plane = LEDGE + 0.008 * s;
    let start = state([0.009, y0, z_plane + HALF / c + 0.001], [0.0; 3], false);
    let mut sim = Simulation::from_states(&cfg, 0.0, &[start]).unwrap();
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(1.0, &mut events).unwrap();
    let on: Vec<&Collision> = events.iter().filter(|e| e.kind == EventKind::Part).collect();
    let capture = on.iter().position(|e| e.resting[0]).expect("the slope holds the sphere");
    let (first, held) = (on[0], on[capture]);
    assert!(capture >= 5, "{capture} landings before the hold");
    for w in on[..=capture].windows(2) {
        // Landings: normal speed down by c (the TC model regularises none here).
        let (a, b) = (w[0], w[1]);
        let na = -(a.v_i_before[1] * m[1] + a.v_i_before[2] * m[2]);
        let nb = -(b.v_i_before[1] * m[1] + b.v_i_before[2] * m[2]);
        assert!((nb - 0.5 * na).abs() < 1e-9 * na + 1e-12, "{na} then {nb}");
    }
    let g_along = G * s;
    let want = along(first.v_i_before) + g_along * (held.time - first.time);
    assert!(
        (along(held.after_i.v) - want).abs() < 1e-9,
        "speed along the slope {} vs {want}",
        along(held.after_i.v)
    );
    assert!((height(held.after_i.r) - HALF).abs() < 1e-15, "{} above the plane", height(held.after_i.r));
    assert!((held.after_i.v[1] * m[1] + held.after_i.v[2] * m[2]).abs() < 1e-15);
    let leave = on[capture + 1];
    assert!(leave.grazing && !leave.resting[0], "{leave:?}");
    assert_eq!(events.iter().filter(|e| e.time > held.time && e.time < leave.time).count(), 0);
    assert!((height(leave.after_i.r) - HALF).abs() < 1e-14, "{} above the plane", height(leave.after_i.r));
    let want = along(held.after_i.v) + g_along * (leave.time - held.time);
    assert!((along(leave.after_i.v) - want).abs() < 1e-9, "{} vs {want}", along(leave.after_i.v));
    // The centre's projection 10⁻⁴ σ past the low edge (local y = −10 mm).
    let local_y = leave.after_i.r[1] * c + (leave.after_i.r[2] - LEDGE) * s;
    assert!((local_y - (-0.01 - 1e-4 * 2.0 * HALF)).abs() < 1e-12, "local y {local_y}");
}

#[test]
fn shot_on_a_slope_slides_off_it_without_chattering() {
    // 100 spheres dropped on a 50 mm square plate tilted by 15°, the floor below static and
    // inelastic: each that lands on the slope bounces a few times, is held, slides down and
    // leaves over its lower edge (hopping round it, elastic below the creep speed), and the
    // floor holds them all. Nothing chatters: a bounded number of impacts on the slope.
    let mut cfg = chamber(100, 0.035, 0.04, G);
    cfg.collapse.tc_s = 1e-6;
    cfg.restitution.sonotrode = surface(0.5, 1.0);
    cfg.restitution.pair = surface(0.5, 5.0 / 7.0);
    cfg.initial.rms_speed_m_s = 0.05;
    cfg.parts = vec![Part::from_placed(
        "slope",
        meshes::tilted_square([0.0, 0.0, 0.012], 0.05, 15f64.to_radians()),
        surface(0.5, 5.0 / 7.0),
    )];
    let mut sim = Simulation::new(&cfg).unwrap();
    sim.run_until(3.0, &mut ()).unwrap();
    let on_slope = sim.counters().part_collisions;
    sim.run_until(4.0, &mut ()).unwrap();
    let c = sim.counters();
    let held = (0..sim.len()).filter(|&i| sim.is_resting(i)).count();
    println!(
        "slope: {} events in 4 s, {} on the slope ({} captures, {} regularised); {held} of 100 held at the end",
        c.total(),
        c.part_collisions,
        c.captures,
        c.regularised
    );
    assert!(
        c.part_collisions > 100 && c.part_collisions < 2_000 * 100,
        "{} impacts on the slope",
        c.part_collisions
    );
    assert_eq!(c.part_collisions, on_slope, "impacts on the slope after 3 s");
    assert_eq!(held, 100);
    assert!(c.max_overlap_sigma < 1e-9, "{}", c.max_overlap_sigma);
}

#[test]
fn shot_resting_on_held_shot_stops_with_an_error_that_says_so() {
    // Not modelled yet: 200 spheres of the §3.1 preset in a chamber of R = 20 mm (more than
    // one layer of shot) on a still floor, with tangential restitution c_T = 5/7 on every
    // surface, settle until a sphere comes to rest against one that the floor holds, at
    // zero normal speed with gravity pressing them together; every prediction then finds
    // that contact again at the same instant. The run must stop with an error that names
    // the two spheres and says what to change, not hang or panic.
    let ct = "0.7142857142857143";
    let sets: Vec<String> = [
        "sonotrode.amplitude_m=0",
        "domain.radius_m=0.02",
        "restitution.sonotrode.c=0.91",
        "restitution.side_wall.c=0.91",
        "run.warmup_s=0",
    ]
    .map(String::from)
    .into_iter()
    .chain(["pair", "side_wall", "cover", "sonotrode"].map(|s| format!("restitution.{s}.tangential={ct}")))
    .collect();
    let cfg = sonopeen_config::load(sonopeen_config::Source::Preset("sec3.1-cw0.60"), &sets).unwrap();
    let mut sim = Simulation::new(&cfg).unwrap();
    let err = sim.run_until(2.0, &mut ()).expect_err("shot resting on held shot stalls");
    let sonopeen_engine::EngineError::Stalled { time, partner, cause, .. } = err.clone();
    assert!(time > 0.1 && time < 2.0, "{time}");
    assert!(partner.is_some(), "{err}");
    assert_eq!(cause, sonopeen_engine::StallCause::RestingOnHeldShot, "{err}");
    let message = err.to_string();
    assert!(
        message.contains("one layer")
            && message.contains("sonotrode.amplitude_m > 0")
            && !message.contains("tc_s"),
        "{message}"
    );
}
