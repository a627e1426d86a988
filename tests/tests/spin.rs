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

/// A sphere in free flight at t = 0 that has not collided yet.
fn free(r: [f64; 3], v: [f64; 3], spin: [f64; 3]) -> LazyState {
    LazyState {
        r,
        v,
        t: 0.0,
        last_collision: f64::NEG_INFINITY,
        sliding: false,
        resting: false,
        support: None,
        spin,
    }
}

fn first_impact(config: &Config, r: [f64; 3], v: [f64; 3], spin: [f64; 3]) -> ([f64; 3], [f64; 3], f64) {
    let mut sim = Simulation::from_states(config, 0.0, &[free(r, v, spin)]).unwrap();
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

/// The homogeneous cooling state of rough spheres with constant tangential restitution β
/// (μ = ∞), after Huthmann & Zippelius (PRE 56, R6275 (1997)) and Luding, Huthmann,
/// McNamara & Zippelius (PRE 58, 3416 (1998)). Averaging one collision's energy changes over
/// Maxwellian velocities and spins at temperatures T_tr, T_rot (molecular chaos), weighted by
/// the approach speed, gives per collision
///
/// ⟨ΔE_tr⟩ = −4 (A T_tr − B T_rot),   ⟨ΔE_rot⟩ = 4 (B T_tr − C T_rot),
///
/// A = (1 − e²)/4 + η(1 − η), B = η²/κ, C = (η/κ)(1 − η/κ), η = κ(1 + β)/(2(1 + κ)) (their
/// eq (8), q = κ). With 3N/2 T of each kind of energy in the box, the ratio r = T_rot/T_tr
/// settles where B r² + (C − A) r − B = 0, and then ln T_tr falls by 8 (A − B r)/(3N) per
/// collision, whatever the density: Haff's law, T_tr ∝ t⁻² at long times.
fn cooling_theory(e: f64, beta: f64) -> (f64, f64) {
    let eta = KAPPA * (1.0 + beta) / (2.0 * (1.0 + KAPPA));
    let a = (1.0 - e * e) / 4.0 + eta * (1.0 - eta);
    let b = eta * eta / KAPPA;
    let c = eta / KAPPA * (1.0 - eta / KAPPA);
    let r = ((a - c) + ((a - c) * (a - c) + 4.0 * b * b).sqrt()) / (2.0 * b);
    (r, 8.0 * (a - b * r) / 3.0)
}

/// The Boltzmann equation's homogeneous cooling state, solved by direct simulation Monte
/// Carlo (Bird's method with a majorant, one cell: molecular chaos exactly, no positions),
/// with the collision rule written out here: Δv_i = −(1 + e)/2 u_n n − η g_t, Δv_j = −Δv_i,
/// Δω_i = Δω_j = n × Δv_i/(κ a), g_t the contact points' tangential slip. Returns
/// T_rot/T_tr averaged over the last 30 of 100 collisions per particle. This is the exact
/// kinetic theory that the Huthmann–Zippelius formula approximates with Maxwellians.
fn cooling_dsmc(e: f64, beta: f64, n: usize, seed: u64) -> f64 {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut gauss = move || {
        // Box–Muller.
        let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let mut v: Vec<[f64; 3]> = (0..n).map(|_| [gauss(), gauss(), gauss()]).collect();
    let mean = [0, 1, 2].map(|k| v.iter().map(|x| x[k]).sum::<f64>() / n as f64);
    for x in &mut v {
        for k in 0..3 {
            x[k] -= mean[k];
        }
    }
    let mut w = vec![[0.0; 3]; n];
    let eta = KAPPA * (1.0 + beta) / (2.0 * (1.0 + KAPPA));
    let mut pick = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 1);
    let (mut collisions, mut ratios) = (0usize, Vec::new());
    while collisions < 50 * n {
        // A sweep: candidate pairs accepted with probability u_n / u_max, the normal uniform.
        let u_max = 2.0 * v.iter().map(|x| norm(*x)).fold(0.0, f64::max);
        for _ in 0..n {
            let (i, j) = (pick.random_range(0..n), pick.random_range(0..n));
            if i == j {
                continue;
            }
            let nn = {
                let g = [gauss(), gauss(), gauss()];
                g.map(|x| x / norm(g))
            };
            let u = [0, 1, 2].map(|k| v[i][k] - v[j][k]);
            let un = dot(u, nn);
            if un <= 0.0 || pick.random::<f64>() * u_max >= un {
                continue;
            }
            let ws = [0, 1, 2].map(|k| w[i][k] + w[j][k]);
            let c = cross(ws, nn);
            let g = [0, 1, 2].map(|k| u[k] + A * c[k]);
            let gn = dot(g, nn);
            let dv = [0, 1, 2].map(|k| -0.5 * (1.0 + e) * un * nn[k] - eta * (g[k] - gn * nn[k]));
            let dw = cross(nn, dv).map(|x| x / (KAPPA * A));
            for k in 0..3 {
                v[i][k] += dv[k];
                v[j][k] -= dv[k];
                w[i][k] += dw[k];
                w[j][k] += dw[k];
            }
            collisions += 1;
        }
        // Rescaled to unit temperature, which changes no ratio.
        let tr: f64 = v.iter().map(|x| dot(*x, *x)).sum();
        let rot: f64 = w.iter().map(|x| KAPPA * A * A * dot(*x, *x)).sum();
        if collisions > 35 * n {
            ratios.push(rot / tr);
        }
        let s = (tr / (3 * n) as f64).sqrt();
        for (x, y) in v.iter_mut().zip(w.iter_mut()) {
            *x = x.map(|c| c / s);
            *y = y.map(|c| c / s);
        }
    }
    ratios.iter().sum::<f64>() / ratios.len() as f64
}

#[test]
fn homogeneous_cooling_follows_the_boltzmann_equation_and_haff_s_law() {
    // Dilute (φ = 0.02, the molecular chaos of the Boltzmann equation) and large enough
    // (L ≈ 73 σ, some 12 mean free paths) that a sphere meets no image of a recent partner,
    // yet short enough (90 collisions per sphere) that the cooling stays homogeneous. Smaller
    // boxes fail the first (N = 1000: T_rot/T_tr 4-10 % low; N = 250: 7-20 %), denser ones
    // the second (φ = 0.05 clusters: 30-70 % low).
    let n = 16_000u32;
    let e = 0.9;
    for beta in [-0.5, 0.0, 0.5] {
        let mut config = periodic_box(n, 0.02);
        config.restitution.pair = RestitutionLaw::Constant {
            c: e,
            tangential: 1.0,
            friction: Some(Friction { mu: f64::INFINITY, beta0: beta }),
        };
        let (r_maxwell, rate_theory) = cooling_theory(e, beta);
        let r_boltzmann = cooling_dsmc(e, beta, 50_000, 5);
        // From below (no spin) and from above (twice the ratio): both settle on one value.
        for start in [0.0, 2.0 * r_maxwell] {
            let mut states = Simulation::new(&config).unwrap().lazy_states();
            // Maxwellian spins at T_rot = start × T_tr: another sphere's velocity, scaled.
            let scale = (start / (KAPPA * A * A)).sqrt();
            let velocities: Vec<[f64; 3]> = states.iter().map(|s| s.v).collect();
            for (k, s) in states.iter_mut().enumerate() {
                s.spin = velocities[(k + 1) % velocities.len()].map(|v| v * scale);
            }
            let mut sim = Simulation::from_states(&config, 0.0, &states).unwrap();
            sim.run_collisions(35 * n as u64, 1e6, &mut ()).unwrap();
            let mut samples = Vec::new();
            for _ in 0..20 {
                sim.run_collisions(n as u64 / 2, 1e6, &mut ()).unwrap();
                let (tr, rot) = energies(&sim);
                samples.push((sim.counters().total() as f64, tr, rot, sim.time()));
            }
            let r = samples.iter().map(|s| s.2 / s.1).sum::<f64>() / samples.len() as f64;
            // ln T_tr against the collision count: slope −8(A − B r)/(3N).
            let fit = |xs: &[f64], ys: &[f64]| {
                let mx = xs.iter().sum::<f64>() / xs.len() as f64;
                let my = ys.iter().sum::<f64>() / ys.len() as f64;
                let sxy: f64 = xs.iter().zip(ys).map(|(x, y)| (x - mx) * (y - my)).sum();
                let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
                sxy / sxx
            };
            let count: Vec<f64> = samples.iter().map(|s| s.0).collect();
            let log_t: Vec<f64> = samples.iter().map(|s| s.1.ln()).collect();
            let rate = -fit(&count, &log_t) * n as f64;
            // Haff's law: 1/√T_tr grows linearly in time, the same slope over both halves.
            let time: Vec<f64> = samples.iter().map(|s| s.3).collect();
            let inv: Vec<f64> = samples.iter().map(|s| 1.0 / s.1.sqrt()).collect();
            let (s1, s2) = (fit(&time[..10], &inv[..10]), fit(&time[10..], &inv[10..]));
            eprintln!(
                "e = {e}, β = {beta}, from {start:.3}: T_rot/T_tr = {r:.4}, Boltzmann (DSMC) {r_boltzmann:.4}, \
                 Huthmann–Zippelius {r_maxwell:.4}; cooling per collision × N {rate:.4} (theory {rate_theory:.4}); \
                 Haff's 1/√T slopes {s1:.4e}, {s2:.4e}"
            );
            assert!(
                (r / r_boltzmann - 1.0).abs() < 0.03,
                "β = {beta}, from {start}: T_rot/T_tr = {r:.4}, the Boltzmann equation's {r_boltzmann:.4}"
            );
            // The Maxwellian closure of Huthmann & Zippelius is a few per cent off the
            // Boltzmann equation's own answer (the velocity and spin distributions are not
            // Maxwellian, and they correlate: Brilliantov et al., PRL 98, 128001 (2007)).
            assert!((r / r_maxwell - 1.0).abs() < 0.08, "β = {beta}: T_rot/T_tr = {r:.4}, HZ {r_maxwell:.4}");
            assert!(
                (rate / rate_theory - 1.0).abs() < 0.05,
                "β = {beta}: cooling {rate:.4}, theory {rate_theory:.4}"
            );
            assert!((s2 / s1 - 1.0).abs() < 0.05, "β = {beta}: Haff's slopes {s1:.4e} and {s2:.4e}");
        }
    }
}

/// Kharaz, Gorham & Salman (Powder Technol. 120, 281 (2001)): 5 mm alumina spheres on a
/// thick soda-lime glass anvil at 3.9 m/s, for impact angles θ from the normal. The points
/// as digitised from their figures for the DEM05 benchmark of MFIX and Lethe's
/// `examples/dem/3d-oblique-wall-impact`: (θ°, tangential restitution of the centre
/// v_t′/v_t), (θ°, spin after, rad/s), (θ°, rebound angle°).
const KHARAZ_RESTITUTION: [(f64, f64); 8] = [
    (1.84, 0.79344),
    (3.703, 0.74533),
    (9.496, 0.67257),
    (20.012, 0.59691),
    (30.127, 0.68756),
    (39.382, 0.77148),
    (49.694, 0.84761),
    (60.02, 0.90142),
];
const KHARAZ_SPIN: [(f64, f64); 7] = [
    (6.143, 136.18),
    (10.991, 265.69),
    (21.251, 577.65),
    (31.157, 612.88),
    (39.143, 595.49),
    (50.348, 453.21),
    (60.328, 382.09),
];
const KHARAZ_REBOUND: [(f64, f64); 9] = [
    (0.016, 0.074),
    (2.15, 1.733),
    (4.096, 2.962),
    (9.826, 6.518),
    (20.567, 12.208),
    (30.29, 21.67),
    (39.535, 32.613),
    (49.747, 45.125),
    (60.208, 57.474),
];

#[test]
fn oblique_impacts_of_alumina_on_glass_match_kharaz_et_al_where_the_contact_slides() {
    // Their e = 0.98 and μ = 0.092 (Kharaz et al. 2001, as MFIX's DEM05 takes them). β₀ is
    // the one constant calibrated, on one of their points: the sticking branch's centre
    // restitution 1 − (1 + β₀) κ/(1 + κ) = 0.60, their minimum at 20°, gives β₀ = 0.40. Then
    // the contact slides past tan θ* = μ (1 + e)(1 + 1/κ)/(1 + β₀), θ* = 24.5°, and every
    // point beyond is a prediction. Below θ*, Walton's constant β₀ cannot follow the
    // microslip of Maw, Barber & Fawcett (1976) that their small-angle points show.
    let (e, mu, beta0, speed, sigma) = (0.98, 0.092, 0.40, 3.9, 0.005);
    let a = 0.5 * sigma;
    let mut config = chamber(1, 0.05, 0.04, 0.0);
    config.shot.diameter_m = sigma;
    config.shot.density_kg_m3 = 4000.0;
    config.restitution.cover = RestitutionLaw::rough(e, mu, beta0);
    let ours = |deg: f64| {
        let th = deg.to_radians();
        let v = [speed * th.sin(), 0.0, speed * th.cos()];
        let state = free([-0.02, 0.0, 0.04 - a - 0.001], v, [0.0; 3]);
        let mut sim = Simulation::from_states(&config, 0.0, &[state]).unwrap();
        let mut events = Vec::new();
        sim.run_collisions(1, 1.0, &mut events).unwrap();
        let after = sim.state(0, events[0].time).v;
        // Tangential restitution of the centre, spin, and rebound angle from the normal.
        (after[0] / v[0], norm(sim.spin(0)), after[0].atan2(-after[2]).to_degrees())
    };
    let theta_star = (mu * (1.0 + e) * (1.0 + 1.0 / KAPPA) / (1.0 + beta0)).atan().to_degrees();
    let mut compared = 0;
    for (deg, theirs) in KHARAZ_RESTITUTION {
        let (et, _, _) = ours(deg);
        eprintln!("θ = {deg:6.2}°: v_t′/v_t ours {et:.3}, Kharaz et al. {theirs:.3}");
        if deg > theta_star {
            assert!((et - theirs).abs() < 0.02, "θ = {deg}°: v_t′/v_t = {et:.3}, measured {theirs:.3}");
            compared += 1;
        }
    }
    for (deg, theirs) in KHARAZ_SPIN {
        let (_, w, _) = ours(deg);
        eprintln!("θ = {deg:6.2}°: ω′ ours {w:.1} rad/s, Kharaz et al. {theirs:.1}");
        if deg > theta_star {
            assert!((w / theirs - 1.0).abs() < 0.1, "θ = {deg}°: ω′ = {w:.1} rad/s, measured {theirs:.1}");
            compared += 1;
        }
    }
    for (deg, theirs) in KHARAZ_REBOUND {
        let (_, _, out) = ours(deg);
        eprintln!("θ = {deg:6.2}°: rebound ours {out:.2}°, Kharaz et al. {theirs:.2}°");
        if deg > theta_star {
            assert!((out - theirs).abs() < 1.5, "θ = {deg}°: rebound at {out:.2}°, measured {theirs:.2}°");
            compared += 1;
        }
    }
    assert_eq!(compared, 4 + 4 + 4);
    // The figures: our impacts as lines, their measurements as points. Into
    // $SONOPEEN_FIGURES if set (docs/src/figures regenerates the book's), else a scratch
    // folder.
    let dir = std::env::var_os("SONOPEEN_FIGURES").map_or_else(
        || std::env::temp_dir().join(format!("sonopeen-kharaz-{}", std::process::id())),
        Into::into,
    );
    std::fs::create_dir_all(&dir).unwrap();
    let angles: Vec<f64> = (1..=85).map(f64::from).collect();
    let model: Vec<(f64, f64, f64)> = angles.iter().map(|&d| ours(d)).collect();
    let series = |label: &str, x: Vec<f64>, y: Vec<f64>, markers: bool| sonopeen_analysis::figures::Series {
        label: label.into(),
        x,
        y,
        err: None,
        dashed: false,
        markers,
        colour: Some(if markers { 1 } else { 0 }),
    };
    let model_label = format!("sonopeen, Walton: e = {e}, μ = {mu}, β₀ = {beta0}");
    let measured = "Kharaz, Gorham & Salman (2001), measured";
    for (stem, y_desc, pick, data) in [
        ("kharaz-tangential-restitution", "v_t′ / v_t of the centre", 0, KHARAZ_RESTITUTION.to_vec()),
        ("kharaz-spin", "ω after impact (rad/s)", 1, KHARAZ_SPIN.to_vec()),
        ("kharaz-rebound-angle", "rebound angle from the normal (°)", 2, KHARAZ_REBOUND.to_vec()),
    ] {
        let y: Vec<f64> = model.iter().map(|m| [m.0, m.1, m.2][pick]).collect();
        let files = sonopeen_analysis::figures::line_chart(
            &dir.join(stem),
            "5 mm alumina on glass at 3.9 m/s",
            "impact angle from the normal (°)",
            y_desc,
            &[
                series(&model_label, angles.clone(), y, false),
                series(
                    measured,
                    data.iter().map(|p| p.0).collect(),
                    data.iter().map(|p| p.1).collect(),
                    true,
                ),
            ],
            true,
        )
        .unwrap();
        assert!(files.iter().all(|f| std::fs::metadata(f).unwrap().len() > 1000));
    }
}
