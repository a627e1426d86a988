//! A shaped sonotrode: parts that stand on the sonotrode's face and move rigidly with its
//! saw-tooth (`mount = "sonotrode"`), against exact references. A sphere dropped onto a
//! vibrating inclined face bounces as the closed-form solution says, event by event; every
//! contact with a vibrating wedge and ball is a true touch and none is missed; the energy
//! they give an elastic gas is the work of their force; and with the plate at rest, an
//! elastic gas presses each face of a part on the plate as the contact theorem says.

use sonopeen_engine::config::*;
use sonopeen_engine::event::FnSink;
use sonopeen_engine::{Collision, EventKind, Simulation};
use sonopeen_geometry::TriMesh;
use sonopeen_geometry::sphere_triangle::Triangle;
use sonopeen_tests::{ContactTheorem, ELASTIC, chamber, meshes, surface, with_spheres};

const G: f64 = 9.81;
const HALF: f64 = 0.0015;
const F: f64 = 20e3;
const A: f64 = 25e-6;

/// A block on the face, x, y ∈ [−h, h], whose top is the plane z = z0 + y tan θ: closed,
/// outward. Its top face is triangles 2 and 3.
fn wedge(h: f64, z0: f64, theta: f64) -> TriMesh {
    let top = |y: f64| z0 + y * theta.tan();
    let v = vec![
        [-h, -h, 0.0],
        [h, -h, 0.0],
        [h, h, 0.0],
        [-h, h, 0.0],
        [-h, -h, top(-h)],
        [h, -h, top(-h)],
        [h, h, top(h)],
        [-h, h, top(h)],
    ];
    let quads = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]];
    let mesh = TriMesh::new(v, quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect())
        .unwrap();
    mesh.check_closed().unwrap();
    mesh
}

fn on_sonotrode(name: &str, mesh: TriMesh, law: RestitutionLaw) -> Part {
    Part { mount: Mount::Sonotrode, ..Part::from_placed(name, mesh, law) }
}

/// The saw-tooth written out here, independently of the engine (phase 0): ramp k starts at
/// k/2f, rising from −A at 4Af on even ramps, falling from +A on odd ones.
fn stroke(k: i64, t: f64) -> (f64, f64) {
    let t_k = k as f64 * 0.5 / F;
    if k.rem_euclid(2) == 0 {
        (-A + 4.0 * A * F * (t - t_k), 4.0 * A * F)
    } else {
        (A - 4.0 * A * F * (t - t_k), -4.0 * A * F)
    }
}

fn stroke_at(t: f64) -> (f64, f64) {
    stroke((2.0 * F * t).floor() as i64, t)
}

/// The first contact after t of a sphere at (r, v) under gravity with the plane of the
/// wedge's top face (unit normal n̂ up out of it, through p₀ at its place), moving with the
/// saw-tooth, before `until`: ramp by ramp, D(u) = n̂·(r(u) − p₀) − n̂_z s(u) − ρ is the
/// quadratic D₀ + D₁ u − ½ g n̂_z u², whose contact is its larger root.
fn plane_contact(r: [f64; 3], v: [f64; 3], t: f64, n: [f64; 3], p0: [f64; 3], until: f64) -> Option<f64> {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut k = (2.0 * F * t).floor() as i64;
    loop {
        let t_lo = t.max(k as f64 * 0.5 / F);
        let t_end = (k + 1) as f64 * 0.5 / F;
        if t_lo > until {
            return None;
        }
        let u = t_lo - t;
        let rl = [r[0] + v[0] * u, r[1] + v[1] * u, r[2] + v[2] * u - 0.5 * G * u * u];
        let vl = [v[0], v[1], v[2] - G * u];
        let (s, vs) = stroke(k, t_lo);
        let d0 = dot(n, [rl[0] - p0[0], rl[1] - p0[1], rl[2] - p0[2]]) - n[2] * s - HALF;
        let d1 = dot(n, vl) - n[2] * vs;
        let d2 = -0.5 * G * n[2];
        let root = (d1 + (d1 * d1 - 4.0 * d2 * d0).max(0.0).sqrt()) / (-2.0 * d2);
        if root >= 0.0 && t_lo + root < t_end {
            return Some(t_lo + root);
        }
        k += 1;
    }
}

#[test]
fn a_drop_onto_a_vibrating_inclined_face_bounces_as_the_exact_solution_says() {
    // The paper's chamber and plate, one sphere, a 30 mm block on the face whose top slopes
    // by 10° (c = 0.8, frictionless: c_T = 1), everything else elastic. From each event's
    // state, the closed-form contact with the top face's moving plane: where the engine's
    // next event is on that face, it is at that time with the velocity
    // v′ = v − (1 + c) ((v − w)·n̂) n̂, w = ṡ ẑ; where it is elsewhere, the plane is not
    // touched (over the face) before it.
    let (h, z0, theta) = (0.015, 0.010, 10f64.to_radians());
    let c = 0.8;
    let mut cfg = chamber(1, 0.035, 0.040, G);
    cfg.sonotrode.amplitude_m = A;
    cfg.parts = vec![on_sonotrode("wedge", wedge(h, z0, theta), surface(c, 1.0))];
    let n = [0.0, -theta.sin(), theta.cos()];
    let p0 = [0.0, 0.0, z0];
    let mut sim = with_spheres(&cfg, &[([0.002, -0.004, 0.030], [0.0; 3])]);
    let mut events: Vec<Collision> = Vec::new();
    sim.run_until(5.0, &mut events).unwrap();
    let (mut state, mut matched, mut elsewhere) = (([0.002, -0.004, 0.030], [0.0; 3], 0.0), 0, 0);
    let mut worst = (0.0f64, 0.0f64);
    for e in &events {
        let (r, v, t) = state;
        // On the top face itself (its edges are reported on its triangles too, with their
        // own normals).
        let face_normal = e.normal[0] * n[0] + e.normal[1] * n[1] + e.normal[2] * n[2] < -1.0 + 1e-9;
        let on_top =
            e.kind == EventKind::Part && (e.triangle == 2 || e.triangle == 3) && !e.grazing && face_normal;
        let predicted = plane_contact(r, v, t, n, p0, e.time + 1e-9);
        // Where the predicted contact lies: over the face, clear of its edges by 1 mm.
        let over_face = predicted.is_some_and(|tc| {
            let u = tc - t;
            let q = [r[0] + v[0] * u, r[1] + v[1] * u];
            q[0].abs() < h - 1e-3 && q[1].abs() * theta.cos() < h - 1e-3
        });
        if on_top {
            let tc = predicted.expect("the engine hit the top face where the plane is never reached");
            let dt = (tc - e.time).abs();
            let u = tc - t;
            let vb = [v[0], v[1], v[2] - G * u];
            let (_, vs) = stroke_at(tc);
            let un = vb[0] * n[0] + vb[1] * n[1] + (vb[2] - vs) * n[2];
            let expect = [0, 1, 2].map(|a| vb[a] - (1.0 + c) * un * n[a]);
            let dv = (0..3).map(|a| (expect[a] - e.after_i.v[a]).abs()).fold(0.0, f64::max);
            worst = (worst.0.max(dt), worst.1.max(dv));
            assert!(
                dt < 1e-12 && dv < 1e-9,
                "impact {matched} at {} s: Δt = {dt:e} s, Δv = {dv:e} m/s",
                e.time
            );
            matched += 1;
        } else if over_face {
            let tc = predicted.unwrap();
            assert!(
                tc >= e.time - 1e-12,
                "the top face is touched at {tc} s, before the engine's next event ({:?} at {} s)",
                e.kind,
                e.time
            );
            elsewhere += 1;
        }
        state = (e.after_i.r, e.after_i.v, e.time);
    }
    eprintln!(
        "{matched} impacts on the vibrating slope matched (worst Δt {:e} s, Δv {:e} m/s); {elsewhere} events before a \
         predicted touch; {} events",
        worst.0,
        worst.1,
        events.len()
    );
    assert!(matched >= 20, "only {matched} impacts on the slope");
}

/// An icosahedral ball of radius `radius` standing on the face at (x, y).
fn ball(x: f64, y: f64, radius: f64) -> TriMesh {
    let m = meshes::icosphere([x, y, radius], radius, 2);
    let low = m.vertices.iter().map(|v| v[2]).fold(f64::INFINITY, f64::min);
    m.mapped(|p| [p[0], p[1], p[2] - low])
}

#[test]
fn contacts_with_vibrating_parts_are_true_touches_and_the_energy_they_give_is_their_work() {
    // 150 elastic spheres, the paper's plate, a vibrating wedge and ball on the face (faces,
    // edges and vertices, up, down and sideways). Every impact on them is a true touch of the
    // triangle moved by the test's own s(t); no overlap is found at any sampled time; and
    // the energy the gas gains is the work of the plate's and the parts' force, Σ m Δv·w.
    let mut cfg = chamber(150, 0.035, 0.040, G);
    cfg.sonotrode.amplitude_m = A;
    let wedge_mesh = wedge(0.010, 0.008, 20f64.to_radians());
    let wedge_mesh = wedge_mesh.mapped(|p| [p[0] - 0.012, p[1], p[2]]);
    let ball_mesh = ball(0.015, 0.005, 0.006);
    cfg.parts = vec![
        on_sonotrode("wedge", wedge_mesh.clone(), ELASTIC),
        on_sonotrode("ball", ball_mesh.clone(), ELASTIC),
    ];
    let meshes = [wedge_mesh, ball_mesh];
    let mut sim = Simulation::new(&cfg).unwrap();
    let m = cfg.shot.mass_kg();
    let energy = |s: &Simulation| s.kinetic_energy() + s.potential_energy();
    let e0 = energy(&sim);
    let (mut work, mut on_parts, mut worst_gap) = (0.0, 0u64, 0.0f64);
    let mut worst_overlap = 0.0f64;
    for k in 1..=40 {
        let mut sink = FnSink(|e: &Collision| {
            if e.kind == EventKind::Pair || e.grazing {
                return;
            }
            let dv = [0, 1, 2].map(|a| e.after_i.v[a] - e.v_i_before[a]);
            if e.kind == EventKind::Sonotrode || e.kind == EventKind::Part {
                work += m * dv[2] * e.wall_velocity;
            }
            if e.kind == EventKind::Part {
                let (s, vs) = stroke_at(e.time);
                assert!(
                    (vs - e.wall_velocity).abs() < 1e-12,
                    "the part moves at {} m/s, not {vs}",
                    e.wall_velocity
                );
                let t = meshes[e.part as usize].triangle(e.triangle as usize);
                let moved = Triangle { a: lift(t.a, s), b: lift(t.b, s), c: lift(t.c, s) };
                let q = moved.closest_point(e.after_i.r);
                let d = [0, 1, 2].map(|a| q[a] - e.after_i.r[a]);
                let gap = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - HALF;
                worst_gap = worst_gap.max(gap.abs());
                on_parts += 1;
            }
        });
        sim.run_until(0.05 * k as f64, &mut sink).unwrap();
        worst_overlap = worst_overlap.max(sim.max_overlap_now());
    }
    let gained = energy(&sim) - e0;
    eprintln!(
        "{on_parts} impacts on the vibrating parts, worst |gap| {worst_gap:e} m, overlap {worst_overlap:e} σ; \
         gained {gained:e} J, work {work:e} J"
    );
    assert!(on_parts > 2000, "only {on_parts} impacts on the parts");
    assert!(worst_gap < 1e-12, "a contact {worst_gap} m off the moved triangle");
    assert!(worst_overlap < 1e-9 && sim.counters().max_overlap_sigma < 1e-9, "overlap {worst_overlap} σ");
    assert!(work > 1e-3 * e0, "the plate and parts did {work} J");
    assert!((gained - work).abs() < 1e-9 * energy(&sim), "gained {gained} J, work {work} J");
}

fn lift(p: [f64; 3], s: f64) -> [f64; 3] {
    [p[0], p[1], p[2] + s]
}

#[test]
fn an_elastic_gas_presses_the_faces_of_a_part_on_the_plate_at_rest_as_the_contact_theorem_says() {
    // A 16 mm cube standing on the plate at rest in a chamber of R = 20 mm, H = 30 mm, 250
    // spheres (φ ≈ 0.105), no gravity, every surface elastic. For each of its five open
    // faces, over its central part (1.5 σ clear of its edges and of the floor): the pressure,
    // Σ 2 m v_n over the impacts there per area and time, and the density of centres at
    // contact, from the exact time the centres spend in two slabs of δ = 0.1 mm beside it,
    // extrapolated linearly to contact. The contact theorem: p = kT ρ(σ/2), kT = 2E/3N.
    let (l, sigma, delta) = (0.016, 0.003, 1e-4);
    let mut c = chamber(250, 0.020, 0.030, 0.0);
    c.parts =
        vec![on_sonotrode("cube", meshes::cuboid([-0.5 * l, -0.5 * l, 0.0], [0.5 * l, 0.5 * l, l]), ELASTIC)];
    c.run.seed = 5;
    let mut sim = Simulation::new(&c).unwrap();
    sim.run_until(1.0, &mut ()).unwrap();
    let t0 = sim.time();
    let duration = 300.0;
    let n = c.shot.count as usize;
    let mass = c.shot.mass_kg();
    let kt = 2.0 * sim.kinetic_energy() / (3.0 * n as f64);
    let (rho, edge) = (0.5 * sigma, 1.5 * sigma);
    // Faces: ±x, ±y (axis, side) and +z, the gas outside.
    let faces = vec![(0, 0), (0, 1), (1, 0), (1, 1), (2, 1)];
    let (lo, hi) = ([-0.5 * l, -0.5 * l, 0.0], [0.5 * l, 0.5 * l, l]);
    let mut theorem = ContactTheorem::new(&sim, lo, hi, false, faces, rho, delta, edge, mass);
    sim.run_until(t0 + duration, &mut FnSink(|e: &Collision| theorem.observe(e))).unwrap();
    let worst = theorem.ratios(&sim, kt).iter().fold(0.0f64, |w, r| w.max((r - 1.0).abs()));
    assert!(worst < 0.02, "the contact theorem fails by {worst}");
}

#[test]
fn parts_on_the_sonotrode_that_cannot_move_exactly_are_refused_naming_the_key() {
    let mut base = chamber(10, 0.035, 0.040, G);
    base.sonotrode.amplitude_m = A;
    base.parts = vec![on_sonotrode("tip", ball(0.0, 0.0, 0.005), ELASTIC)];
    base.validate().unwrap();
    let refused = |c: &Config, key: &str, words: &str| {
        let e = c.validate().expect_err("refused");
        assert_eq!(e.field, key, "{e}");
        assert!(e.to_string().contains(words), "{e}");
    };
    let mut c = base.clone();
    c.sonotrode.waveform = Waveform::Sine;
    refused(&c, "parts[0].mount", "triangle");
    let mut c = base.clone();
    c.sonotrode.profile = Profile::Droop { a2: -0.1, a4: 0.0, radius_m: None };
    refused(&c, "parts[0].mount", "uniform face");
    let mut c = base.clone();
    c.parts = vec![on_sonotrode("tip", ball(0.0, 0.0, 0.005).mapped(|p| [p[0], p[1], p[2] - 1e-4]), ELASTIC)];
    refused(&c, "parts[0].mesh", "below the sonotrode's face");
    let mut c = base.clone();
    c.parts = vec![on_sonotrode("tip", ball(0.028, 0.0, 0.004), ELASTIC)];
    refused(&c, "parts[0].mesh", "within a diameter of the side wall");
    let mut c = base.clone();
    c.parts = vec![on_sonotrode("tip", meshes::cuboid([-0.01, -0.01, 0.0], [0.01, 0.01, 0.04]), ELASTIC)];
    refused(&c, "parts[0].mesh", "meets the cover");
}
