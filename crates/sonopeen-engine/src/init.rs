//! The initial state: non-overlapping positions and Maxwell–Boltzmann velocities, drawn
//! from a seeded ChaCha12 generator (`rand_chacha::ChaCha12Rng::seed_from_u64`), whose
//! output is specified by its algorithm and therefore identical on every platform.
//!
//! - Chamber: spheres take random sites of a simple cubic lattice of spacing 1.05 σ that
//!   fits inside the chamber above the sonotrode's highest point, each jittered by up to
//!   ±0.025 σ per axis. Jittered neighbours stay at least σ apart, so no overlap is
//!   possible, and every N up to the lattice's capacity can be placed at once (random
//!   sequential addition jams near packing fraction 0.38 and fails silently).
//! - Periodic box: a face-centred cubic lattice, which melts within a few collisions per
//!   sphere below the freezing packing fraction 0.494.

use crate::config::{Config, Domain};
use rand::seq::index::sample;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rand_distr::StandardNormal;
use sonopeen_geometry::TriMesh;
use sonopeen_geometry::columns::ColumnIndex;

/// Lattice spacing of the chamber placement, in diameters.
const SPACING: f64 = 1.05;

/// The sites of the chamber's placement lattice, before jitter.
fn chamber_sites(radius: f64, height: f64, sigma: f64, amplitude: f64) -> Vec<[f64; 3]> {
    let a = SPACING * sigma;
    let jitter = 0.5 * (a - sigma);
    let rw = radius - 0.5 * sigma - jitter * std::f64::consts::SQRT_2;
    let z_lo = amplitude + 0.5 * sigma + jitter;
    let z_hi = height - 0.5 * sigma - jitter;
    let mut sites = Vec::new();
    if rw < 0.0 || z_hi < z_lo {
        return sites;
    }
    let m = (rw / a).floor() as i64;
    let layers = ((z_hi - z_lo) / a).floor() as i64;
    for k in 0..=layers {
        for i in -m..=m {
            for j in -m..=m {
                let (x, y) = (i as f64 * a, j as f64 * a);
                if (x * x + y * y).sqrt() <= rw {
                    sites.push([x, y, z_lo + k as f64 * a]);
                }
            }
        }
    }
    sites
}

/// The sites of the same lattice in a prism's or mesh chamber: those of the cavity's
/// bounding box (less the floor's band) inside the cavity, clear of its walls and cover.
fn cavity_sites(cavity: &TriMesh, sigma: f64, amplitude: f64) -> Vec<[f64; 3]> {
    let a = SPACING * sigma;
    let jitter = 0.5 * (a - sigma);
    let (lo, hi) = cavity.aabb();
    let z_lo = amplitude + 0.5 * sigma + jitter;
    let z_hi = hi[2] - 0.5 * sigma - jitter;
    let mut sites = Vec::new();
    if z_hi < z_lo {
        return sites;
    }
    // A lattice through the axis, as the cylinder's, over the bounding box.
    let range = |l: f64, h: f64| (l / a).ceil() as i64..=(h / a).floor() as i64;
    let layers = ((z_hi - z_lo) / a).floor() as i64;
    for k in 0..=layers {
        for j in range(lo[1], hi[1]) {
            for i in range(lo[0], hi[0]) {
                sites.push([i as f64 * a, j as f64 * a, z_lo + k as f64 * a]);
            }
        }
    }
    let classes = crate::boundary::classify(cavity);
    let margin = 0.5 * sigma + jitter * 3f64.sqrt() + 1e-9 * sigma;
    let index = ColumnIndex::new(cavity, margin);
    // Each lattice column's crossings and nearby triangles once, for all its sites.
    let (i0, j0) = ((lo[0] / a).ceil() as i64, (lo[1] / a).ceil() as i64);
    let nx = ((hi[0] / a).floor() as i64 - i0 + 1).max(0) as usize;
    let columns: Vec<_> = (0..nx * ((hi[1] / a).floor() as i64 - j0 + 1).max(0) as usize)
        .map(|c| {
            index.column((i0 + (c % nx) as i64) as f64 * a, (j0 + (c / nx) as i64) as f64 * a, margin, |k| {
                classes[k] != crate::boundary::Class::Floor
            })
        })
        .collect();
    sites.retain(|&p| {
        let c = &columns
            [((p[1] / a).round() as i64 - j0) as usize * nx + ((p[0] / a).round() as i64 - i0) as usize];
        c.clear(cavity, p, margin) && c.contains(cavity, p)
    });
    sites
}

/// The chamber's placement sites clear of the parts: a site is dropped if its jittered
/// sphere could reach a part's triangle, or if it lies inside a closed part (|winding
/// number| above ½). Each lattice column's view of a part (its crossings, and the triangles
/// that come within the margin of it: `ColumnIndex::column`) is found once for all the
/// column's sites, so a site tests only the triangles near it, not all of them.
fn usable_sites(cfg: &Config) -> Vec<[f64; 3]> {
    let sigma = cfg.shot.diameter_m;
    let mut sites = match (&cfg.domain, cfg.domain.cavity()) {
        (Domain::Chamber { radius_m, height_m }, _) => {
            chamber_sites(*radius_m, *height_m, sigma, crate::sonotrode::Plate::peak_of(cfg))
        }
        (_, Some(cavity)) => cavity_sites(&cavity, sigma, crate::sonotrode::Plate::peak_of(cfg)),
        _ => return Vec::new(),
    };
    if cfg.parts.is_empty() {
        return sites;
    }
    // Under a part that replaces the cover, not above it.
    if let Some(top) = cfg.parts.iter().find(|p| p.closes_top) {
        let index = ColumnIndex::new(&top.placed, sigma);
        sites.retain(|&p| index.covers_above(p));
    }
    let jitter = 0.5 * (SPACING - 1.0) * sigma;
    let margin = 0.5 * sigma + jitter * 3f64.sqrt() + 1e-9 * sigma;
    for part in &cfg.parts {
        let mesh = &part.placed;
        let closed = mesh.check_closed().is_ok();
        // A part on the sonotrode is anywhere within ±A of its place at the start.
        let margin = if part.on_sonotrode() { margin + cfg.sonotrode.amplitude_m } else { margin };
        let (lo, hi) = mesh.aabb();
        let index = ColumnIndex::new(mesh, margin);
        let mut columns = std::collections::HashMap::new();
        sites.retain(|&p| {
            let near_box = (0..3).all(|a| p[a] >= lo[a] - margin && p[a] <= hi[a] + margin);
            if !near_box {
                return true;
            }
            let column = columns
                .entry((p[0].to_bits(), p[1].to_bits()))
                .or_insert_with(|| index.column(p[0], p[1], margin, |_| true));
            column.clear(mesh, p, margin) && !(closed && column.encloses(mesh, p))
        });
    }
    sites
}

/// How many spheres the chamber's placement lattice holds, clear of the parts.
pub fn chamber_capacity(cfg: &Config) -> usize {
    usable_sites(cfg).len()
}

/// Side L of the periodic box holding N spheres at packing fraction φ:
/// L = (N π σ³ / 6φ)^(1/3).
pub fn box_side(n: u32, sigma: f64, packing_fraction: f64) -> f64 {
    (n as f64 * std::f64::consts::PI * sigma.powi(3) / (6.0 * packing_fraction)).cbrt()
}

/// Every sphere's position, m.
pub type Positions = Vec<[f64; 3]>;
/// Every sphere's velocity, m/s.
pub type Velocities = Vec<[f64; 3]>;

/// Positions and velocities for a validated configuration.
///
/// Returns an error message if the spheres cannot be placed (only possible in a box packed
/// denser than its fcc start allows).
pub fn initial_state(cfg: &Config) -> Result<(Positions, Velocities), String> {
    let mut rng = ChaCha12Rng::seed_from_u64(cfg.run.seed);
    let n = cfg.shot.count as usize;
    let sigma = cfg.shot.diameter_m;
    let positions = match cfg.domain {
        Domain::Chamber { .. } | Domain::Prism { .. } | Domain::Mesh(_) => {
            let sites = usable_sites(cfg);
            if sites.len() < n {
                return Err(format!("only {} lattice sites for {} spheres", sites.len(), n));
            }
            let jitter = 0.5 * (SPACING - 1.0) * sigma * 0.999;
            let mut picked: Vec<usize> = sample(&mut rng, sites.len(), n).into_vec();
            picked.sort_unstable();
            picked
                .into_iter()
                .map(|s| {
                    let p = sites[s];
                    [
                        p[0] + rng.random_range(-jitter..=jitter),
                        p[1] + rng.random_range(-jitter..=jitter),
                        p[2] + rng.random_range(-jitter..=jitter),
                    ]
                })
                .collect()
        }
        Domain::PeriodicBox { packing_fraction } => {
            let side = box_side(cfg.shot.count, sigma, packing_fraction);
            let cells = ((n as f64 / 4.0).cbrt().ceil() as usize).max(1);
            let b = side / cells as f64;
            if b / std::f64::consts::SQRT_2 < sigma * (1.0 + 1e-9) {
                return Err(format!(
                    "an fcc lattice of {cells}³ cells does not hold {n} spheres at packing fraction {packing_fraction}"
                ));
            }
            let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
            let mut sites = Vec::with_capacity(4 * cells.pow(3));
            for i in 0..cells {
                for j in 0..cells {
                    for k in 0..cells {
                        for o in basis {
                            sites.push([
                                (i as f64 + o[0] + 0.25) * b,
                                (j as f64 + o[1] + 0.25) * b,
                                (k as f64 + o[2] + 0.25) * b,
                            ]);
                        }
                    }
                }
            }
            let mut picked: Vec<usize> = sample(&mut rng, sites.len(), n).into_vec();
            picked.sort_unstable();
            picked.into_iter().map(|s| sites[s]).collect()
        }
    };
    let scale = cfg.initial.rms_speed_m_s / 3f64.sqrt();
    let mut velocities: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            let g: [f64; 3] =
                [rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal)];
            g.map(|x: f64| x * scale)
        })
        .collect();
    if matches!(cfg.domain, Domain::PeriodicBox { .. }) && n > 1 {
        // Zero total momentum, then exactly the requested temperature.
        let mut mean = [0.0; 3];
        for v in &velocities {
            for a in 0..3 {
                mean[a] += v[a] / n as f64;
            }
        }
        let mut sum_sq = 0.0;
        for v in &mut velocities {
            for a in 0..3 {
                v[a] -= mean[a];
                sum_sq += v[a] * v[a];
            }
        }
        let f = if sum_sq > 0.0 { cfg.initial.rms_speed_m_s * (n as f64 / sum_sq).sqrt() } else { 0.0 };
        for v in &mut velocities {
            *v = v.map(|x| x * f);
        }
    }
    Ok((positions, velocities))
}
