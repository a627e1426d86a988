//! The spin of the shot, in a recording whose shot spins (Walton's friction, format 4):
//! the distribution of |ω|, the translational and rotational temperatures and their ratio
//! over height and radius, and the energy the collisions dissipate, split into its normal,
//! sliding and sticking parts.
//!
//! One pass over the replay ([`analyse`]): the spheres' states and spins sampled at fixed
//! instants of the window (every `sample_s`; the spins are constant between collisions,
//! so the replayed lazy states give them exactly at any instant), and every collision in
//! the window.
//!
//! **Temperatures.** Per bin, T_tr = m ⟨|v − v̄|²⟩/3 and T_rot = I ⟨|ω − ω̄|²⟩/3 (energies per
//! degree of freedom, J), with I = κ m (σ/2)² and the means v̄, ω̄ of the bin's samples.
//! This is the convention of Huthmann & Zippelius (PRE 56, R6275 (1997)) and Luding et al.
//! (PRE 58, 3416 (1998)), fluctuations about the local mean.
//!
//! **Dissipation.** At each impulse, the kinetic energy lost in the frame of the surface
//! (the sonotrode moves; its work is not a loss), translational and rotational: for a
//! surface ΔE = ½ m (|v − V|² − |v′ − V|²) + ½ I (|ω|² − |ω′|²), for a pair the same summed
//! over both spheres. The normal part is ½ m* (g_n² − g_n′²), m* = m (a surface) or m/2 (a
//! pair), g_n the normal relative speed of the contact points; the rest is tangential. It
//! is *sliding* when the contact's tangential restitution β = −g_t′·g_t / |g_t|² falls below
//! the law's β₀ (Coulomb's limit, [`sonopeen_engine::law::walton_beta`]), *sticking*
//! otherwise; under the minimal model (a law with `tangential`), *minimal*.

use crate::accumulators::Distribution;
use crate::tables::{AnalysisError, Window};
use polars::prelude::*;
use serde::Serialize;
use sonopeen_engine::EventKind;
use sonopeen_engine::config::RestitutionLaw;
use sonopeen_engine::law::{pair_normal, side_wall_normal, slip_velocity};
use sonopeen_record::Recording;
use sonopeen_record::layout::FLAG_GRAZING;

/// Sums of one bin of the temperature profiles.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SpinBin {
    /// Sphere samples in the bin.
    pub samples: f64,
    sum_v: [f64; 3],
    sum_v2: f64,
    sum_w: [f64; 3],
    sum_w2: f64,
}

impl SpinBin {
    fn add(&mut self, v: [f64; 3], w: [f64; 3]) {
        self.samples += 1.0;
        for a in 0..3 {
            self.sum_v[a] += v[a];
            self.sum_w[a] += w[a];
        }
        self.sum_v2 += v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        self.sum_w2 += w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    }

    /// ⟨|x − x̄|²⟩ from the sums.
    fn fluctuation(n: f64, sum: [f64; 3], sum2: f64) -> f64 {
        let mean2 = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]) / (n * n);
        sum2 / n - mean2
    }

    /// T_tr and T_rot, J per degree of freedom (NaN in a bin with fewer than two samples).
    pub fn temperatures(&self, mass: f64, inertia: f64) -> (f64, f64) {
        if self.samples < 2.0 {
            return (f64::NAN, f64::NAN);
        }
        (
            mass * Self::fluctuation(self.samples, self.sum_v, self.sum_v2) / 3.0,
            inertia * Self::fluctuation(self.samples, self.sum_w, self.sum_w2) / 3.0,
        )
    }
}

/// The energy dissipated by the collisions of the window, J.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Dissipation {
    /// In the normal direction: ½ m* (g_n² − g_n′²).
    pub normal_j: f64,
    /// Tangentially, at contacts that slid (Coulomb's limit).
    pub sliding_j: f64,
    /// Tangentially, at contacts that stuck (β = β₀).
    pub sticking_j: f64,
    /// Tangentially, under the minimal model's c_T.
    pub minimal_j: f64,
    /// Impulses counted, and how many slid.
    pub impulses: u64,
    pub sliding_impulses: u64,
}

impl Dissipation {
    /// All of it, J.
    pub fn total_j(&self) -> f64 {
        self.normal_j + self.sliding_j + self.sticking_j + self.minimal_j
    }
}

/// The spin analyses of one recording.
#[derive(Clone, Debug, Serialize)]
pub struct SpinAnalysis {
    /// |ω| of every sphere at every sample instant, rad/s.
    pub spin: Distribution,
    /// Bins of height z from the sonotrode's mean surface, and of distance r from the axis.
    pub dz_m: f64,
    pub dr_m: f64,
    pub by_z: Vec<SpinBin>,
    pub by_r: Vec<SpinBin>,
    /// Sample instants taken.
    pub instants: usize,
    pub dissipation: Dissipation,
    /// Mass and moment of inertia of a sphere.
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
}

/// The law of the surface an impact names: a part's, the cover's, the sonotrode's or the
/// side wall's (a mesh chamber's triangles take the side wall's or the cover's).
fn law_of(rec: &Recording, kind: EventKind, part: Option<usize>) -> RestitutionLaw {
    let r = &rec.config().restitution;
    match (kind, part) {
        (_, Some(k)) => rec.config().parts[k].restitution,
        (EventKind::Pair, _) => r.pair,
        (EventKind::Cover, _) => r.cover,
        (EventKind::Sonotrode, _) => r.sonotrode,
        _ => r.side_wall,
    }
}

/// One pass over `rec` in `window`, sampling every `sample_s`, in bins of `bin_m`.
pub fn analyse(
    rec: &Recording,
    window: Window,
    sample_s: f64,
    bin_m: f64,
) -> Result<SpinAnalysis, AnalysisError> {
    let cfg = rec.config();
    if !cfg.spins() {
        return Err(AnalysisError::Invalid(
            "the recording's shot does not spin: no law has `friction`".into(),
        ));
    }
    if !(sample_s > 0.0 && bin_m > 0.0) {
        return Err(AnalysisError::Invalid(format!(
            "spin analysis: sample interval {sample_s} s and bin {bin_m} m must be > 0"
        )));
    }
    let a = 0.5 * cfg.shot.diameter_m;
    let mass = cfg.shot.mass_kg();
    let kappa = cfg.shot.inertia_factor;
    let inertia = kappa * mass * a * a;
    let height = cfg.domain.height_m();
    let radius = cfg.domain.outer_radius_m();
    let nz = (height / bin_m).ceil().max(1.0) as usize;
    let nr = (radius / bin_m).ceil().max(1.0) as usize;
    let periodic = sonopeen_engine::law::periodic_side(cfg);
    // Up to the rolling speed of the sonotrode's peak × 10 about the radius: |ω| in rad/s.
    let w_max = 10.0 * 4.0 * cfg.sonotrode.amplitude_m * cfg.sonotrode.frequency_hz / a;
    let mut out = SpinAnalysis {
        spin: Distribution::new("spin |ω|, rad/s", 0.0, w_max.max(1.0), w_max.max(1.0) / 100.0),
        dz_m: bin_m,
        dr_m: bin_m,
        by_z: vec![SpinBin::default(); nz],
        by_r: vec![SpinBin::default(); nr],
        instants: 0,
        dissipation: Dissipation::default(),
        mass_kg: mass,
        inertia_kg_m2: inertia,
    };
    let mut replay = rec.replay();
    let mut next = window.from;
    let wall_law_beta0 = |law: &RestitutionLaw| law.friction().map(|f| f.beta0);
    loop {
        let until = next.min(window.to);
        while let Some(e) = replay.next_until(until)? {
            let r = e.record;
            let t = r.time_s;
            if r.flags & FLAG_GRAZING != 0 || !window.contains(t) {
                continue;
            }
            let Some(kind) = r.event_kind() else { continue };
            let law = law_of(rec, kind, r.part());
            let beta0 = wall_law_beta0(&law);
            let d = &mut out.dissipation;
            d.impulses += 1;
            let (lost, normal, gt, gt_after) = if kind == EventKind::Pair {
                let n = pair_normal(e.r_i, e.r_j, periodic);
                let spin_j_after =
                    [0, 1, 2].map(|k| e.spin_i_after[k] - e.spin_i_before[k] + e.spin_j_before[k]);
                let (u, u2) = (
                    [0, 1, 2].map(|k| e.v_i_before[k] - e.v_j_before[k]),
                    [0, 1, 2].map(|k| e.v_i_after[k] - e.v_j_after[k]),
                );
                let w = [0, 1, 2].map(|k| e.spin_i_before[k] + e.spin_j_before[k]);
                let w2 = [0, 1, 2].map(|k| e.spin_i_after[k] + spin_j_after[k]);
                let sq = |x: [f64; 3]| x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
                let lost = 0.5
                    * mass
                    * (sq(e.v_i_before) + sq(e.v_j_before) - sq(e.v_i_after) - sq(e.v_j_after))
                    + 0.5
                        * inertia
                        * (sq(e.spin_i_before) + sq(e.spin_j_before) - sq(e.spin_i_after) - sq(spin_j_after));
                let (gn, gn2) =
                    (u[0] * n[0] + u[1] * n[1] + u[2] * n[2], u2[0] * n[0] + u2[1] * n[1] + u2[2] * n[2]);
                let normal = 0.25 * mass * (gn * gn - gn2 * gn2);
                (lost, normal, slip_velocity(u, [0.0; 3], w, n, a), slip_velocity(u2, [0.0; 3], w2, n, a))
            } else {
                let n = if r.part().is_some() || (r.j != u32::MAX && kind != EventKind::Sonotrode) {
                    e.normal
                } else {
                    match kind {
                        EventKind::SideWall => side_wall_normal(e.r_i),
                        EventKind::Cover => [0.0, 0.0, 1.0],
                        _ => [0.0, 0.0, -1.0],
                    }
                };
                let surface = [0.0, 0.0, if kind == EventKind::Sonotrode { e.wall_velocity } else { 0.0 }];
                let rel = |v: [f64; 3]| [v[0] - surface[0], v[1] - surface[1], v[2] - surface[2]];
                let (v, v2) = (rel(e.v_i_before), rel(e.v_i_after));
                let sq = |x: [f64; 3]| x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
                let lost = 0.5 * mass * (sq(v) - sq(v2))
                    + 0.5 * inertia * (sq(e.spin_i_before) - sq(e.spin_i_after));
                let (gn, gn2) =
                    (v[0] * n[0] + v[1] * n[1] + v[2] * n[2], v2[0] * n[0] + v2[1] * n[1] + v2[2] * n[2]);
                let normal = 0.5 * mass * (gn * gn - gn2 * gn2);
                (
                    lost,
                    normal,
                    slip_velocity(v, [0.0; 3], e.spin_i_before, n, a),
                    slip_velocity(v2, [0.0; 3], e.spin_i_after, n, a),
                )
            };
            d.normal_j += normal;
            let tangential = lost - normal;
            let g2 = gt[0] * gt[0] + gt[1] * gt[1] + gt[2] * gt[2];
            match beta0 {
                None => d.minimal_j += tangential,
                Some(b0) => {
                    let beta = if g2 > 0.0 {
                        -(gt_after[0] * gt[0] + gt_after[1] * gt[1] + gt_after[2] * gt[2]) / g2
                    } else {
                        b0
                    };
                    // TC-regularised collisions are smooth (β = −1) and dissipate nothing.
                    if beta < b0 - 1e-9 && r.flags & sonopeen_record::layout::FLAG_REGULARISED == 0 {
                        d.sliding_j += tangential;
                        d.sliding_impulses += 1;
                    } else {
                        d.sticking_j += tangential;
                    }
                }
            }
        }
        if next > window.to || replay.is_exhausted()? && next > replay.covered_until() {
            break;
        }
        if next >= window.from {
            let states = replay.states_at(next);
            let spins = replay.lazy_states();
            for (s, l) in states.iter().zip(spins) {
                let w = l.spin;
                out.spin.add_values([(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt()]);
                let z = ((s.r[2] / bin_m).floor().max(0.0) as usize).min(nz - 1);
                let rho = (s.r[0] * s.r[0] + s.r[1] * s.r[1]).sqrt();
                let ir = ((rho / bin_m).floor() as usize).min(nr - 1);
                out.by_z[z].add(s.v, w);
                out.by_r[ir].add(s.v, w);
            }
            out.instants += 1;
        }
        next += sample_s;
    }
    out.spin.finish();
    Ok(out)
}

impl SpinAnalysis {
    /// A profile as a table: bin centre (mm), samples, T_tr, T_rot (J) and their ratio.
    fn profile(&self, bins: &[SpinBin], width: f64, name: &str) -> PolarsResult<DataFrame> {
        let (mut t_tr, mut t_rot, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
        for b in bins {
            let (tr, rot) = b.temperatures(self.mass_kg, self.inertia_kg_m2);
            t_tr.push(tr);
            t_rot.push(rot);
            ratio.push(rot / tr);
        }
        DataFrame::new_infer_height(vec![
            Column::new(
                name.into(),
                (0..bins.len()).map(|k| (k as f64 + 0.5) * width * 1e3).collect::<Vec<f64>>(),
            ),
            Column::new("samples".into(), bins.iter().map(|b| b.samples).collect::<Vec<f64>>()),
            Column::new("t_tr_j".into(), t_tr),
            Column::new("t_rot_j".into(), t_rot),
            Column::new("t_rot_over_t_tr".into(), ratio),
        ])
    }

    /// The temperature profile over height (`z_mm`).
    pub fn profile_z(&self) -> PolarsResult<DataFrame> {
        self.profile(&self.by_z, self.dz_m, "z_mm")
    }

    /// The temperature profile over radius (`r_mm`).
    pub fn profile_r(&self) -> PolarsResult<DataFrame> {
        self.profile(&self.by_r, self.dr_m, "r_mm")
    }

    /// The dissipation split as a table: part, energy (J) and share of the total.
    pub fn dissipation_table(&self) -> PolarsResult<DataFrame> {
        let d = &self.dissipation;
        let parts = ["normal", "sliding", "sticking", "minimal_model"];
        let values = [d.normal_j, d.sliding_j, d.sticking_j, d.minimal_j];
        let total = d.total_j();
        DataFrame::new_infer_height(vec![
            Column::new("part".into(), parts.to_vec()),
            Column::new("energy_j".into(), values.to_vec()),
            Column::new("share".into(), values.iter().map(|v| v / total).collect::<Vec<f64>>()),
        ])
    }

    /// The whole gas's T_rot/T_tr over all samples (from the z bins, pooled).
    pub fn overall_ratio(&self) -> f64 {
        let mut all = SpinBin::default();
        for b in &self.by_z {
            all.samples += b.samples;
            for a in 0..3 {
                all.sum_v[a] += b.sum_v[a];
                all.sum_w[a] += b.sum_w[a];
            }
            all.sum_v2 += b.sum_v2;
            all.sum_w2 += b.sum_w2;
        }
        let (tr, rot) = all.temperatures(self.mass_kg, self.inertia_kg_m2);
        rot / tr
    }
}
