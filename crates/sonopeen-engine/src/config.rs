//! The simulation's parameters: plain serde structs, SI units, validated up front.
//!
//! Field names carry their unit wherever it is not obvious (`radius_m`, `frequency_hz`,
//! `v0_m_s`). Every struct denies unknown keys, so a misspelt key is an error rather than
//! a silently ignored default. [`Config::validate`] checks every value against what the
//! physics allows and names the offending field in its [`ConfigError`].
//!
//! This module knows nothing of files: reading TOML, presets and `--set` overrides is
//! the job of the `sonopeen-config` crate.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A complete, self-contained description of one simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Where the spheres live: the peening chamber, or a periodic box for validation.
    pub domain: Domain,
    /// The shot (the spheres).
    pub shot: Shot,
    /// Gravity along −z.
    #[serde(default)]
    pub gravity: Gravity,
    /// The vibrating bottom wall. Ignored in a periodic box.
    #[serde(default)]
    pub sonotrode: Sonotrode,
    /// Restitution laws, one per kind of surface.
    pub restitution: Restitution,
    /// Protection against inelastic collapse (the TC model).
    #[serde(default)]
    pub collapse: Collapse,
    /// How the initial state is drawn.
    #[serde(default)]
    pub initial: Initial,
    /// Seed, duration and warm-up.
    pub run: Run,
}

/// The simulation domain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Domain {
    /// The cylindrical peening chamber of Micoulaut et al. (2006), Fig 1: the sonotrode's
    /// mean surface is the plane z = 0, the cover (the peened sample) is the plane
    /// z = `height_m`, and the side wall is the cylinder of radius `radius_m` about the z axis.
    Chamber {
        /// Inner radius R of the cylinder, m.
        radius_m: f64,
        /// Distance H from the sonotrode's mean surface to the cover, m.
        height_m: f64,
    },
    /// A cubic box with periodic boundaries, sized so that the spheres fill `packing_fraction`
    /// of it. Used to validate the engine against the hard-sphere equation of state and to
    /// benchmark it. Gravity must be zero.
    PeriodicBox {
        /// Volume fraction φ = N π σ³ / (6 L³) occupied by the spheres.
        packing_fraction: f64,
    },
}

impl Domain {
    /// Radius of the circle on which the centres of spheres touching the side wall lie,
    /// R − σ/2; zero for a periodic box.
    pub fn centre_radius(&self, sigma: f64) -> f64 {
        match *self {
            Domain::Chamber { radius_m, .. } => radius_m - 0.5 * sigma,
            Domain::PeriodicBox { .. } => 0.0,
        }
    }
}

/// The shot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shot {
    /// Number of spheres N.
    pub count: u32,
    /// Sphere diameter σ, m.
    pub diameter_m: f64,
    /// Material density, kg/m³ (steel: 7800). Sets the mass, hence the energies reported.
    #[serde(default = "default_density")]
    pub density_kg_m3: f64,
}

fn default_density() -> f64 {
    7800.0
}

impl Shot {
    /// Mass of one sphere, m = ρ π σ³ / 6.
    pub fn mass_kg(&self) -> f64 {
        self.density_kg_m3 * std::f64::consts::PI * self.diameter_m.powi(3) / 6.0
    }
}

/// Gravity, pointing along −z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gravity {
    /// Magnitude g, m/s². May be zero.
    pub g_m_s2: f64,
}

impl Default for Gravity {
    fn default() -> Self {
        Gravity { g_m_s2: 9.81 }
    }
}

/// Shape of the sonotrode's vertical motion s(t).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Waveform {
    /// The paper's symmetric saw-tooth: s moves linearly between −A and +A at speed ±4Af.
    Triangle,
    /// s(t) = −A cos(2π f t + φ).
    Sine,
}

/// The vibrating bottom wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sonotrode {
    /// Half the peak-to-peak stroke A, m. Zero makes the sonotrode a static floor at z = 0.
    pub amplitude_m: f64,
    /// Vibration frequency f, Hz.
    pub frequency_hz: f64,
    /// Phase φ, rad. At φ = 0 the sonotrode is at its lowest point, s(0) = −A.
    #[serde(default)]
    pub phase_rad: f64,
    /// Triangle (the paper) or sine.
    #[serde(default = "default_waveform")]
    pub waveform: Waveform,
}

fn default_waveform() -> Waveform {
    Waveform::Triangle
}

impl Default for Sonotrode {
    /// The paper's sonotrode (§2.1): 20 kHz, 25 µm, saw-tooth.
    fn default() -> Self {
        Sonotrode {
            amplitude_m: 25e-6,
            frequency_hz: 20e3,
            phase_rad: 0.0,
            waveform: Waveform::Triangle,
        }
    }
}

/// Restitution, per kind of surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Restitution {
    /// Sphere–sphere collisions (c, or c_s in Table 1).
    pub pair: Surface,
    /// The cylindrical side wall (c_w).
    pub side_wall: Surface,
    /// The cover, i.e. the peened sample (c_t).
    pub cover: Surface,
    /// The sonotrode (c_b).
    pub sonotrode: Surface,
}

/// The restitution law of one kind of surface: a normal law plus a tangential coefficient.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum Surface {
    /// A constant normal coefficient c (§3.1).
    Constant {
        /// Normal restitution, in [0, 1].
        c: f64,
        /// Tangential restitution c_T, in [0, 1]; 1 (no tangential loss) when absent.
        #[serde(default = "one")]
        tangential: f64,
    },
    /// The threshold law of eq (5): c = c0 below v0, c0 (v/v0)^(−1/4) above.
    Threshold {
        /// Low-velocity normal restitution c0, in [0, 1].
        c0: f64,
        /// Threshold normal impact speed v0, m/s.
        v0_m_s: f64,
        /// Tangential restitution c_T, in [0, 1]; 1 when absent.
        #[serde(default = "one")]
        tangential: f64,
    },
}

fn one() -> f64 {
    1.0
}

impl Surface {
    /// A perfectly elastic, smooth surface.
    pub const ELASTIC: Surface = Surface::Constant { c: 1.0, tangential: 1.0 };

    /// Normal restitution for a normal impact speed `v_n` ≥ 0, eq (5):
    ///
    /// c(v) = c0 for v ≤ v0, c0 (v / v0)^(−1/4) for v > v0.
    #[inline]
    pub fn normal(&self, v_n: f64) -> f64 {
        match *self {
            Surface::Constant { c, .. } => c,
            Surface::Threshold { c0, v0_m_s, .. } => {
                if v_n <= v0_m_s {
                    c0
                } else {
                    c0 * (v0_m_s / v_n).sqrt().sqrt()
                }
            }
        }
    }

    /// Tangential restitution c_T: the factor applied to the tangential relative velocity.
    #[inline]
    pub fn tangential(&self) -> f64 {
        match *self {
            Surface::Constant { tangential, .. } | Surface::Threshold { tangential, .. } => {
                tangential
            }
        }
    }
}

/// The TC model of Luding & McNamara (Granular Matter 1, 113, 1998): a collision is made
/// elastic when either partner collided less than `tc_s` ago. This stops the inelastic
/// collapse (infinitely many collisions in finite time) that hard spheres otherwise undergo.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Collapse {
    /// The contact duration t_c, s. Default 1 µs, the Hertz contact time quoted in §2.1.
    /// Zero switches the protection off.
    pub tc_s: f64,
}

impl Default for Collapse {
    fn default() -> Self {
        Collapse { tc_s: 1e-6 }
    }
}

/// How the initial state is drawn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    /// Root-mean-square speed of the initial Maxwell–Boltzmann velocities, m/s.
    pub rms_speed_m_s: f64,
}

impl Default for Initial {
    fn default() -> Self {
        Initial { rms_speed_m_s: 1.0 }
    }
}

/// Seed, duration, warm-up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Seed of the ChaCha12 generator that draws the initial state.
    pub seed: u64,
    /// Simulated time recorded after the warm-up, s.
    pub duration_s: f64,
    /// Simulated time run before recording starts, to reach the steady state, s.
    #[serde(default)]
    pub warmup_s: f64,
}

/// A configuration value that is not allowed, with the field's dotted path, the value,
/// and what would be allowed instead.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `restitution.side_wall.c`.
    pub field: String,
    /// The offending value, as written.
    pub value: String,
    /// What the field accepts.
    pub allowed: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid `{}` = {}: {}", self.field, self.value, self.allowed)
    }
}

impl std::error::Error for ConfigError {}

fn err(field: &str, value: impl fmt::Display, allowed: impl Into<String>) -> ConfigError {
    ConfigError { field: field.to_string(), value: value.to_string(), allowed: allowed.into() }
}

/// Checks `x` is finite and strictly positive.
fn positive(field: &str, x: f64) -> Result<(), ConfigError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(err(field, x, "a finite number > 0 is required"))
    }
}

/// Checks `x` is finite and ≥ 0.
fn non_negative(field: &str, x: f64) -> Result<(), ConfigError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(err(field, x, "a finite number ≥ 0 is required"))
    }
}

fn unit_interval(field: &str, x: f64) -> Result<(), ConfigError> {
    if (0.0..=1.0).contains(&x) {
        Ok(())
    } else {
        Err(err(field, x, "a coefficient of restitution must lie in [0, 1]"))
    }
}

impl Surface {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        match *self {
            Surface::Constant { c, tangential } => {
                unit_interval(&format!("{path}.c"), c)?;
                unit_interval(&format!("{path}.tangential"), tangential)
            }
            Surface::Threshold { c0, v0_m_s, tangential } => {
                unit_interval(&format!("{path}.c0"), c0)?;
                positive(&format!("{path}.v0_m_s"), v0_m_s)?;
                unit_interval(&format!("{path}.tangential"), tangential)
            }
        }
    }
}

impl Config {
    /// Checks every value, and that the spheres fit. Returns the first problem found.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let sigma = self.shot.diameter_m;
        positive("shot.diameter_m", sigma)?;
        positive("shot.density_kg_m3", self.shot.density_kg_m3)?;
        if self.shot.count == 0 {
            return Err(err("shot.count", 0, "at least one sphere is required"));
        }
        non_negative("gravity.g_m_s2", self.gravity.g_m_s2)?;
        let s = &self.sonotrode;
        non_negative("sonotrode.amplitude_m", s.amplitude_m)?;
        positive("sonotrode.frequency_hz", s.frequency_hz)?;
        if !s.phase_rad.is_finite() {
            return Err(err("sonotrode.phase_rad", s.phase_rad, "a finite angle in radians"));
        }
        let r = &self.restitution;
        r.pair.validate("restitution.pair")?;
        r.side_wall.validate("restitution.side_wall")?;
        r.cover.validate("restitution.cover")?;
        r.sonotrode.validate("restitution.sonotrode")?;
        non_negative("collapse.tc_s", self.collapse.tc_s)?;
        non_negative("initial.rms_speed_m_s", self.initial.rms_speed_m_s)?;
        non_negative("run.duration_s", self.run.duration_s)?;
        non_negative("run.warmup_s", self.run.warmup_s)?;
        match self.domain {
            Domain::Chamber { radius_m, height_m } => {
                positive("domain.radius_m", radius_m)?;
                positive("domain.height_m", height_m)?;
                if radius_m <= sigma {
                    return Err(err(
                        "domain.radius_m",
                        radius_m,
                        format!("the chamber must be wider than one sphere: radius > shot.diameter_m = {sigma}"),
                    ));
                }
                let min_h = sigma + s.amplitude_m;
                if height_m <= min_h {
                    return Err(err(
                        "domain.height_m",
                        height_m,
                        format!(
                            "a sphere must fit between the cover and the sonotrode at the top of its stroke: \
                             height > shot.diameter_m + sonotrode.amplitude_m = {min_h}"
                        ),
                    ));
                }
                let capacity = crate::init::chamber_capacity(radius_m, height_m, sigma, s.amplitude_m);
                if self.shot.count as usize > capacity {
                    return Err(err(
                        "shot.count",
                        self.shot.count,
                        format!(
                            "at most {capacity} spheres of diameter {sigma} m can be placed without overlap \
                             in a chamber of radius {radius_m} m and height {height_m} m"
                        ),
                    ));
                }
            }
            Domain::PeriodicBox { packing_fraction } => {
                // Random close packing is 0.64; the fcc start allows up to 0.74 but a fluid
                // is only meaningful below freezing (0.494). Allow up to 0.6 for metastable runs.
                if !(packing_fraction > 0.0 && packing_fraction <= 0.6) {
                    return Err(err(
                        "domain.packing_fraction",
                        packing_fraction,
                        "a packing fraction in (0, 0.6] is required",
                    ));
                }
                if self.gravity.g_m_s2 != 0.0 {
                    return Err(err(
                        "gravity.g_m_s2",
                        self.gravity.g_m_s2,
                        "gravity must be 0 in a periodic box",
                    ));
                }
                let side = crate::init::box_side(self.shot.count, sigma, packing_fraction);
                if side < 4.0 * sigma {
                    return Err(err(
                        "shot.count",
                        self.shot.count,
                        format!(
                            "the periodic box must be at least 4 diameters wide; with packing fraction \
                             {packing_fraction} it is {:.2} diameters: use more spheres",
                            side / sigma
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}
