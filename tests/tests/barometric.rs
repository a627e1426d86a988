//! A dilute elastic gas under gravity settles into the barometric law.
//!
//! Hydrostatic balance dP/dz = −n m g with the hard-sphere pressure to second order in
//! density, P = n k T (1 + b n), b = 4 v_σ = 2π σ³ / 3, gives
//!
//! ln n(z) + 2 b n(z) = C − z / h,   h = k T / m g,
//!
//! the barometric law n ∝ exp(−z/h) plus its leading excluded-volume correction (1–2 % of
//! the slope at the densities used here). k T = m ⟨v²⟩ / 3 comes from equipartition.

use sonopeen_engine::Simulation;
use sonopeen_tests::*;

#[test]
fn dilute_elastic_gas_follows_the_barometric_law() {
    let g = 9.81;
    let sigma: f64 = 0.003;
    // Spheres start spread up to 0.15 m: their potential energy sets k T / m g ≈ 32 mm.
    let mut cfg = chamber(200, 0.035, 0.15, g);
    cfg.initial.rms_speed_m_s = 0.3;
    let mut sim = Simulation::new(&cfg).unwrap();
    sim.run_until(20.0, &mut ()).unwrap();
    let (bins, width) = (40, 0.0025);
    let mut hist = vec![0.0f64; bins];
    let (mut v2_sum, mut samples, mut frames) = (0.0, 0u64, 0u64);
    let mut t = sim.time();
    for _ in 0..40_000 {
        t += 0.005;
        sim.run_until(t, &mut ()).unwrap();
        frames += 1;
        for s in sim.states() {
            let b = ((s.r[2] - 0.5 * sigma) / width) as usize;
            if b < bins {
                hist[b] += 1.0;
            }
            v2_sum += s.v.iter().map(|x| x * x).sum::<f64>();
            samples += 1;
        }
    }
    let h_theory = v2_sum / samples as f64 / (3.0 * g);
    let rw = 0.035 - 0.5 * sigma;
    let bin_volume = std::f64::consts::PI * rw * rw * width;
    let b2 = 2.0 * std::f64::consts::PI * sigma.powi(3) / 3.0;
    // Weighted least squares of y = ln n + 2 b n against z over three scale heights.
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut floor_fraction = 0.0;
    for (k, &count) in hist.iter().enumerate() {
        let z = (k as f64 + 0.5) * width;
        if z > 3.0 * h_theory || count < 100.0 {
            continue;
        }
        let n = count / (frames as f64 * bin_volume);
        if k == 0 {
            floor_fraction = n * std::f64::consts::PI * sigma.powi(3) / 6.0;
        }
        let y = n.ln() + 2.0 * b2 * n;
        sw += count;
        sx += count * z;
        sy += count * y;
        sxx += count * z * z;
        sxy += count * z * y;
    }
    let h_fit = -(sw * sxx - sx * sx) / (sw * sxy - sx * sy);
    let dev = (h_fit - h_theory) / h_theory;
    println!(
        "barometric: fitted scale height {:.3} mm, kT/mg {:.3} mm, deviation {:.2} % (packing fraction at the floor {:.4})",
        1e3 * h_fit,
        1e3 * h_theory,
        100.0 * dev,
        floor_fraction
    );
    assert!(dev.abs() < 0.02, "scale height {h_fit} against kT/mg {h_theory}");
}
