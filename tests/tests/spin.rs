//! Spinning shot with friction (Walton's model, issue 30) against theory: single impacts on
//! a surface worked out by hand from the impulse equations, conservation of momentum and of
//! angular momentum at every collision, exact energy conservation in the two elastic limits,
//! and equipartition between translation and rotation for perfectly rough elastic spheres.

use sonopeen_engine::config::*;
use sonopeen_engine::{LazyState, Simulation};
use sonopeen_tests::*;

const SIGMA: f64 = 0.003;
const A: f64 = 0.5 * SIGMA;
const KAPPA: f64 = 0.4;

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// One impact of a sphere (velocity v, spin ω) on a static surface of normal n (from the
/// centre into it), solved by hand: the normal impulse per unit mass j_n = (1 + e) v_n; the
/// tangential one sticks, reversing the contact point's slip g_t = v_t + a ω × n to −β₀ g_t,
/// j_t = (1 + β₀) κ/(1 + κ) |g_t| (the contact point's tangential velocity changes by
/// j_t (1 + a²m/I) = j_t (1 + 1/κ)), unless that exceeds Coulomb's μ j_n, when it slides with
/// j_t = μ j_n. The impulse −j_n n − j_t ĝ_t at the contact point a n turns the sphere by
/// (a n × (−j_t ĝ_t)) m / I.
fn impact_by_hand(
    v: [f64; 3],
    w: [f64; 3],
    n: [f64; 3],
    e: f64,
    mu: f64,
    beta0: f64,
) -> ([f64; 3], [f64; 3], bool) {
    let vn = dot(v, n);
    let wn = cross(w, n);
    let gt: Vec<f64> = (0..3).map(|k| v[k] - vn * n[k] + A * wn[k]).collect();
    let gt = [gt[0], gt[1], gt[2]];
    let slip = norm(gt);
    let jn = (1.0 + e) * vn;
    let stick = (1.0 + beta0) * KAPPA / (1.0 + KAPPA) * slip;
    let (jt, sliding) = if stick <= mu * jn { (stick, false) } else { (mu * jn, true) };
    let g_hat = if slip > 0.0 { gt.map(|x| x / slip) } else { [0.0; 3] };
    let v2 = [0, 1, 2].map(|k| v[k] - jn * n[k] - jt * g_hat[k]);
    let turn = cross(n, g_hat);
    let w2 = [0, 1, 2].map(|k| w[k] - jt / (KAPPA * A) * turn[k]);
    (v2, w2, sliding)
}

/// A single sphere in a gravity-free chamber (no holds, no TC model), whose cover and floor
/// have Walton's friction.
fn one_sphere(e: f64, mu: f64, beta0: f64) -> Config {
    let mut c = chamber(1, 0.05, 0.04, 0.0);
    c.restitution.cover = RestitutionLaw::rough(e, mu, beta0);
    c.restitution.sonotrode = RestitutionLaw::rough(e, mu, beta0);
    c
}

fn first_impact(config: &Config, r: [f64; 3], v: [f64; 3], spin: [f64; 3]) -> ([f64; 3], [f64; 3], f64) {
    let state = LazyState {
        r,
        v,
        t: 0.0,
        last_collision: f64::NEG_INFINITY,
        sliding: false,
        resting: false,
        support: None,
        spin,
    };
    let mut sim = Simulation::from_states(config, 0.0, &[state]).unwrap();
    let mut events = Vec::new();
    sim.run_collisions(1, 1.0, &mut events).unwrap();
    assert_eq!(events.len(), 1);
    let t = events[0].time;
    (sim.state(0, t).v, sim.spin(0), t)
}

#[test]
fn oblique_impacts_follow_walton_s_two_branches_exactly() {
    // Glass on glass (Foerster et al., Phys. Fluids 6, 1108 (1994)): e = 0.97, μ = 0.092,
    // β₀ = 0.44. From rest (ω = 0) the contact sticks while tan θ ≤ μ (1 + e)(1 + 1/κ)/(1 + β₀)
    // = 0.44, θ ≤ 23.7°, and slides above.
    let (e, mu, beta0) = (0.97, 0.092, 0.44);
    let config = one_sphere(e, mu, beta0);
    let mut branches = [0, 0];
    for spin in [[0.0; 3], [0.0, 300.0, 0.0], [-150.0, 0.0, 80.0]] {
        for deg in (1..90).step_by(4) {
            let th = (deg as f64).to_radians();
            let v = [th.sin(), 0.0, th.cos()];
            let (v2, w2, t) = first_impact(&config, [-0.02, 0.0, 0.0375], v, spin);
            assert!((t - 0.001 / th.cos()).abs() < 1e-12, "θ = {deg}°: the cover at t = {t}");
            let (want_v, want_w, sliding) = impact_by_hand(v, spin, [0.0, 0.0, 1.0], e, mu, beta0);
            branches[sliding as usize] += 1;
            for k in 0..3 {
                assert!(
                    (v2[k] - want_v[k]).abs() < 1e-13,
                    "θ = {deg}°, ω = {spin:?}: v′ {v2:?}, by hand {want_v:?}"
                );
                assert!(
                    (w2[k] - want_w[k]).abs() < 1e-9,
                    "θ = {deg}°, ω = {spin:?}: ω′ {w2:?}, by hand {want_w:?}"
                );
            }
            // The tangential restitution of the contact point: −β₀ sticking, above −β₀ sliding.
            let g = |v: [f64; 3], w: [f64; 3]| {
                let c = cross(w, [0.0, 0.0, 1.0]);
                [v[0] + A * c[0], v[1] + A * c[1]]
            };
            let (g1, g2) = (g(v, spin), g(v2, w2));
            let beta = -(g2[0] * g1[0] + g2[1] * g1[1]) / (g1[0] * g1[0] + g1[1] * g1[1]);
            if sliding {
                assert!(beta < beta0 + 1e-9, "θ = {deg}°: β = {beta} sliding");
            } else {
                assert!((beta - beta0).abs() < 1e-9, "θ = {deg}°: β = {beta} sticking");
            }
        }
    }
    assert!(branches[0] >= 8 && branches[1] >= 8, "both branches met: {branches:?}");
}

#[test]
fn a_spinning_sphere_dropped_vertically_leaves_at_walton_s_angle() {
    // Onto the floor (the sonotrode at rest), straight down at 1 m/s spinning at ω ŷ: its
    // lowest point slips along −x, and the floor's friction throws it along +x. Sticking
    // (|g_t| small) and sliding (large) both.
    let (e, mu, beta0) = (0.8, 0.2, 0.3);
    let config = one_sphere(e, mu, beta0);
    for w0 in [50.0, 200.0, 2000.0] {
        let (v2, w2, _) = first_impact(&config, [0.0, 0.0, A + 0.001], [0.0, 0.0, -1.0], [0.0, w0, 0.0]);
        let (want_v, want_w, sliding) =
            impact_by_hand([0.0, 0.0, -1.0], [0.0, w0, 0.0], [0.0, 0.0, -1.0], e, mu, beta0);
        let angle = v2[0].atan2(v2[2]).to_degrees();
        let want = want_v[0].atan2(want_v[2]).to_degrees();
        assert!(
            (angle - want).abs() < 1e-9,
            "ω = {w0}: leaves at {angle}°, Walton {want}° (sliding: {sliding})"
        );
        assert!(norm([w2[0] - want_w[0], w2[1] - want_w[1], w2[2] - want_w[2]]) < 1e-9 * w0);
        assert!(v2[0] > 0.0, "friction throws it against the slip");
    }
}

/// Every sphere's spin, by configuration index.
fn spins(sim: &Simulation) -> Vec<[f64; 3]> {
    (0..sim.len()).map(|i| sim.spin(i)).collect()
}

#[test]
fn every_collision_conserves_momentum_and_angular_momentum_about_its_contact() {
    // Table 1's chamber with friction everywhere (the rough preset), 200 spheres.
    let config = sonopeen_config::load(
        sonopeen_config::Source::Preset("table1-n1000-rough"),
        &["shot.count=200".into(), "run.warmup_s=0".into()],
    )
    .unwrap();
    let mut sim = Simulation::new(&config).unwrap();
    sim.run_until(0.3, &mut ()).unwrap();
    let m = sim.mass();
    let inertia = KAPPA * m * A * A;
    let (mut pairs, mut walls, mut turned) = (0, 0, 0);
    while pairs < 3000 || walls < 3000 {
        let before = spins(&sim);
        let mut events = Vec::new();
        sim.run_collisions(1, 10.0, &mut events).unwrap();
        let after = spins(&sim);
        let [e] = events[..] else { continue };
        if e.grazing {
            continue;
        }
        let (i, j) = (e.i as usize, e.j as usize);
        let dw_i = [0, 1, 2].map(|k| after[i][k] - before[i][k]);
        if norm(dw_i) > 1.0 {
            turned += 1;
        }
        if e.j != u32::MAX && e.triangle == u32::MAX {
            pairs += 1;
            // Linear momentum; and each sphere's angular momentum about the contact point, which
            // the impulse there cannot change: I Δω_i − m a n × Δv_i = 0, and for j (lever −a n,
            // Δv_j = −Δv_i) the same. Their sum is the total, orbital plus spin, about any point
            // (to the contact's gap |d| − σ, which the lever a = σ/2 stands for).
            let dv_i = [0, 1, 2].map(|k| e.after_i.v[k] - e.v_i_before[k]);
            let dv_j = [0, 1, 2].map(|k| e.after_j.v[k] - e.v_j_before[k]);
            let scale = norm(e.v_i_before) + norm(e.v_j_before);
            assert!(norm([0, 1, 2].map(|k| dv_i[k] + dv_j[k])) < 1e-14 * scale);
            let d = [0, 1, 2].map(|k| e.after_j.r[k] - e.after_i.r[k]);
            let n = d.map(|x| x / norm(d));
            let dw_j = [0, 1, 2].map(|k| after[j][k] - before[j][k]);
            let (ti, tj) = (cross(n, dv_i), cross([-n[0], -n[1], -n[2]], dv_j));
            for (dw, t) in [(dw_i, ti), (dw_j, tj)] {
                let dl = [0, 1, 2].map(|k| inertia * dw[k] - m * A * t[k]);
                assert!(norm(dl) < 1e-12 * m * A * norm(dv_i), "pair at t = {}: ΔL = {dl:?}", e.time);
            }
        } else {
            walls += 1;
            // About the contact point c = r + a n: I Δω + m (r − c) × Δv = I Δω − m a n × Δv.
            let n = match e.kind {
                sonopeen_engine::EventKind::SideWall => {
                    let rho = e.after_i.r[0].hypot(e.after_i.r[1]);
                    [e.after_i.r[0] / rho, e.after_i.r[1] / rho, 0.0]
                }
                sonopeen_engine::EventKind::Cover => [0.0, 0.0, 1.0],
                _ => [0.0, 0.0, -1.0],
            };
            let dv = [0, 1, 2].map(|k| e.after_i.v[k] - e.v_i_before[k]);
            let t = cross(n, dv);
            let dl = [0, 1, 2].map(|k| inertia * dw_i[k] - m * A * t[k]);
            assert!(norm(dl) < 1e-12 * m * A * norm(e.v_i_before), "wall at t = {}: ΔL = {dl:?}", e.time);
        }
    }
    assert!(turned > 1000, "friction turned the shot at {turned} collisions");
}

/// Translational and rotational kinetic energy per unit mass.
fn energies(sim: &Simulation) -> (f64, f64) {
    let t = sim.time();
    let tr: f64 = (0..sim.len()).map(|i| 0.5 * dot(sim.state(i, t).v, sim.state(i, t).v)).sum();
    let rot: f64 = (0..sim.len()).map(|i| 0.5 * KAPPA * A * A * dot(sim.spin(i), sim.spin(i))).sum();
    (tr, rot)
}

#[test]
fn elastic_smooth_and_perfectly_rough_spheres_conserve_energy_and_rough_ones_equipartition() {
    for (mu, beta0) in [(0.3, -1.0), (f64::INFINITY, 1.0)] {
        let mut config = periodic_box(500, 0.25);
        config.restitution.pair = RestitutionLaw::rough(1.0, mu, beta0);
        let mut sim = Simulation::new(&config).unwrap();
        let (tr0, rot0) = energies(&sim);
        assert_eq!(rot0, 0.0);
        sim.run_collisions(50_000, 1e3, &mut ()).unwrap();
        // Then the ratio averaged over 40 instants, 5000 collisions apart.
        let mut ratio = 0.0;
        for _ in 0..40 {
            sim.run_collisions(5_000, 1e3, &mut ()).unwrap();
            let (tr, rot) = energies(&sim);
            let drift = ((tr + rot) - tr0).abs() / tr0;
            assert!(drift < 1e-12, "μ = {mu}, β₀ = {beta0}: energy drifts by {drift:e}");
            ratio += rot / tr / 40.0;
        }
        let (tr, rot) = energies(&sim);
        if beta0 == 1.0 {
            // Perfectly rough elastic spheres exchange energy with their spins until each of the
            // six degrees of freedom holds the same share (Pidduck's gas, Chapman & Cowling §11.6).
            assert!((ratio - 1.0).abs() < 0.05, "E_rot/E_tr = {ratio}");
        } else {
            assert!(rot < 1e-20 * tr, "smooth spheres never spin: E_rot/E_tr = {}", rot / tr);
        }
    }
}
