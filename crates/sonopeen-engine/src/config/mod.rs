//! The simulation's parameters: plain serde structs, SI units, validated up front.
//!
//! Field names carry their unit wherever it is not obvious (`radius_m`, `frequency_hz`,
//! `v0_m_s`). Every struct denies unknown keys, so a misspelt key is an error rather than
//! a silently ignored default. [`Config::validate`] checks every value against what the
//! physics allows and names the offending field in its [`ConfigError`].
//!
//! The schema is here, with a part's definition ([`part`]), the error of a refused value
//! ([`ConfigError`]) and the bounds validation enforces ([`limits`]); the validation itself
//! is `Config::validate`, in the engine's `validate` module, which asks the modules that
//! build a system whether they can.
//!
//! This module knows nothing of files: reading TOML, presets and `--set` overrides is
//! the job of the `sonopeen-config` crate.

use serde::{Deserialize, Serialize};
use sonopeen_geometry::TriMesh;
use std::sync::Arc;

mod error;
mod limits;
pub mod part;

pub use error::{ConfigError, shown};
pub(crate) use limits::MAX_RAMPS;
pub use limits::*;
pub use part::{AlmenStrip, LengthUnit, Mount, Part};

impl Config {
    /// Whether the shot spins: some law (the pairs', a wall's, the sonotrode's or a part's)
    /// has Walton's friction. Only then does the engine carry each sphere's angular velocity,
    /// and every impulse turns it ([`crate::law::spin_change`]); a run without friction is
    /// the paper's minimal model, recorded in format version 3.
    pub fn spins(&self) -> bool {
        let r = &self.restitution;
        [r.pair, r.side_wall, r.cover, r.sonotrode]
            .iter()
            .chain(self.parts.iter().map(|p| &p.restitution))
            .any(|law| law.friction().is_some())
    }
}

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
    /// Static parts in the chamber (`[[parts]]`): triangle meshes with their placement and
    /// restitution. Reading the mesh files is the configuration crate's job; the engine
    /// takes the placed triangles.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<Part>,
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
    /// A chamber over a regular polygon, as the prismatic chambers of Badreddine et al.
    /// (J. Mater. Process. Technol. 214, 2014): the sonotrode's mean surface is the plane
    /// z = 0 and vibrates over the whole outline, the cover is the plane z = `height_m`, and
    /// the side walls are the `sides` flat faces of the prism whose vertical edges stand at
    /// `circumradius_m` from the z axis, the first at `rotate_deg` from the x axis. The
    /// engine meets its walls and cover as triangles ([`Domain::cavity`]), like a mesh
    /// chamber's.
    Prism {
        /// Number of sides n (3 to 4096).
        sides: u32,
        /// Distance R_c from the axis to the vertical edges, m. The cross-section area is
        /// (n/2) R_c² sin(2π/n).
        circumradius_m: f64,
        /// Distance H from the sonotrode's mean surface to the cover, m.
        height_m: f64,
        /// Angle of the first vertical edge from the x axis, degrees.
        #[serde(default)]
        rotate_deg: f64,
    },
    /// A chamber of any shape: a closed triangle mesh of its cavity (walls, cover and a
    /// flat floor in the plane z = 0, normals outwards), above the flat vibrating sonotrode,
    /// which replaces the mesh's floor. The mesh's triangles in its top plane are the
    /// **cover** (the peened sample: cover impacts, the cover's restitution law), all the
    /// others (below the top plane, above the floor) the **side wall**.
    Mesh(MeshChamber),
    /// A cubic box with periodic boundaries, sized so that the spheres fill `packing_fraction`
    /// of it. Used to validate the engine against the hard-sphere equation of state and to
    /// benchmark it. Gravity must be zero.
    PeriodicBox {
        /// Volume fraction φ = N π σ³ / (6 L³) occupied by the spheres.
        packing_fraction: f64,
    },
}

/// A mesh chamber's cavity: the mesh file and how it is placed (as a part's, see
/// [`Part`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshChamber {
    /// The mesh file, STL (binary or ASCII) or Wavefront OBJ, as the configuration gives it.
    pub mesh: String,
    /// SHA-256 of the mesh file, hexadecimal: set when the file is read; if the configuration
    /// gives one, the file must match it.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub mesh_sha256: String,
    /// The unit of the file's coordinates.
    pub unit: LengthUnit,
    /// Uniform scale applied to the file's coordinates (after the unit).
    #[serde(default = "one")]
    pub scale: f64,
    /// Rotation about the fixed x, y and z axes, in that order, degrees (after scaling).
    #[serde(default)]
    pub rotate_deg: [f64; 3],
    /// Translation, m (last): the placed floor must lie in the plane z = 0.
    #[serde(default)]
    pub translate_m: [f64; 3],
    /// The cavity as placed: metres, z up from the sonotrode's mean surface.
    #[serde(skip)]
    pub placed: Arc<TriMesh>,
}

impl MeshChamber {
    /// The file's mesh placed: see [`part::place`].
    pub fn place(&self, file_mesh: &TriMesh) -> TriMesh {
        part::place(file_mesh, self.unit, self.scale, self.rotate_deg, self.translate_m)
    }
}

impl Domain {
    /// Radius of the circle on which the centres of spheres touching the cylinder's side
    /// wall lie, R − σ/2; zero for other domains (whose walls are flat faces, which hold no
    /// sliding sphere).
    pub fn centre_radius(&self, sigma: f64) -> f64 {
        match *self {
            Domain::Chamber { radius_m, .. } => radius_m - 0.5 * sigma,
            _ => 0.0,
        }
    }

    /// Whether this is a chamber (with a sonotrode and gravity), not the periodic box.
    pub fn is_chamber(&self) -> bool {
        !matches!(self, Domain::PeriodicBox { .. })
    }

    /// The chamber's height H, from the sonotrode's mean surface to the cover (for a mesh,
    /// its highest point); 0 for the periodic box.
    pub fn height_m(&self) -> f64 {
        match self {
            Domain::Chamber { height_m, .. } | Domain::Prism { height_m, .. } => *height_m,
            Domain::Mesh(m) => m.placed.vertices.iter().map(|v| v[2]).fold(0.0, f64::max),
            Domain::PeriodicBox { .. } => 0.0,
        }
    }

    /// The largest distance of the chamber's walls from the z axis, m: the cylinder's R, the
    /// prism's circumradius, the mesh's farthest vertex; 0 for the periodic box.
    pub fn outer_radius_m(&self) -> f64 {
        match self {
            Domain::Chamber { radius_m, .. } => *radius_m,
            Domain::Prism { circumradius_m, .. } => *circumradius_m,
            Domain::Mesh(m) => m.placed.vertices.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max),
            Domain::PeriodicBox { .. } => 0.0,
        }
    }

    /// The cavity of a prism or mesh chamber as a closed mesh, normals outwards, in metres
    /// (the prism's generated by [`TriMesh::prism`]); `None` for the analytic cylinder and
    /// the periodic box. Its triangles are what a recording's wall impacts name.
    pub fn cavity(&self) -> Option<Arc<TriMesh>> {
        match self {
            Domain::Prism { sides, circumradius_m, height_m, rotate_deg } => {
                Some(Arc::new(TriMesh::prism(*sides, *circumradius_m, *height_m, rotate_deg.to_radians())))
            }
            Domain::Mesh(m) => Some(m.placed.clone()),
            _ => None,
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
    /// κ in the moment of inertia I = κ m (σ/2)²: 2/5 for solid shot (the default), up to
    /// 2/3 for a thin hollow shell. Only a run with friction on some surface spins the shot.
    #[serde(default = "solid_sphere", skip_serializing_if = "is_solid_sphere")]
    pub inertia_factor: f64,
}

/// κ = 2/5: a uniform solid sphere.
pub const SOLID_SPHERE: f64 = 0.4;

fn solid_sphere() -> f64 {
    SOLID_SPHERE
}

fn is_solid_sphere(k: &f64) -> bool {
    *k == SOLID_SPHERE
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
    /// How the amplitude varies over the face ([`crate::amplitude`]): uniform, as in the
    /// paper, unless given. A uniform face writes no key, so its configuration reads as
    /// before.
    #[serde(default, skip_serializing_if = "Profile::is_uniform")]
    pub profile: Profile,
}

/// The sonotrode's amplitude over its face, A(x, y) = A₀ P(x/R_p, y/R_p), with A₀ =
/// `amplitude_m` ([`crate::amplitude`]). R_p is `radius_m`, by default the cylinder's
/// radius (a prism or a mesh chamber must give it).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Profile {
    /// The whole face moves as one (the paper's sonotrode).
    #[default]
    Uniform,
    /// An axisymmetric droop, P = 1 + a₂ ρ² + a₄ ρ⁴, ρ = r/R_p. The face's uniformity
    /// (lowest amplitude over highest) at the rim is 1 + a₂ + a₄ for a droop.
    Droop {
        a2: f64,
        #[serde(default)]
        a4: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius_m: Option<f64>,
    },
    /// A polynomial of degree ≤ 4 in ξ = x/R_p and η = y/R_p: a tilt, a rocking mode, or
    /// any mode shape fitted to vibrometry, P = Σ c ξ^x η^y.
    Polynomial {
        terms: Vec<ProfileTerm>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius_m: Option<f64>,
    },
    /// An axisymmetric profile measured as a table of radii and amplitude ratios A/A₀,
    /// fitted by least squares with c₀ + c₂ ρ² + c₄ ρ⁴ (its largest residual is reported).
    Table {
        r_m: Vec<f64>,
        ratio: Vec<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius_m: Option<f64>,
    },
}

impl Profile {
    /// True for the face that moves as one.
    pub fn is_uniform(&self) -> bool {
        matches!(self, Profile::Uniform)
    }
}

/// One term c ξ^x η^y of a polynomial profile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileTerm {
    pub x: u32,
    pub y: u32,
    pub c: f64,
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
            profile: Profile::Uniform,
        }
    }
}

/// Restitution, per kind of surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Restitution {
    /// Sphere–sphere collisions (c, or c_s in Table 1).
    pub pair: RestitutionLaw,
    /// The cylindrical side wall (c_w).
    pub side_wall: RestitutionLaw,
    /// The cover, i.e. the peened sample (c_t).
    pub cover: RestitutionLaw,
    /// The sonotrode (c_b).
    pub sonotrode: RestitutionLaw,
}

/// The restitution law of one kind of surface: a normal law, and either the minimal model's
/// tangential coefficient c_T (§2.2) or Walton's friction ([`Friction`]).
///
/// In TOML a law gives `tangential` (c_T, 1 when absent) or `friction` with `beta0`, never
/// both (`LawKeys`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LawKeys", into = "LawKeys")]
pub enum RestitutionLaw {
    /// A constant normal coefficient c (§3.1).
    Constant {
        /// Normal restitution, in [0, 1].
        c: f64,
        /// Tangential restitution c_T, in [0, 1]; 1 (no tangential loss) when absent; unused
        /// (1) under Walton's model.
        tangential: f64,
        /// Walton's Coulomb friction and tangential restitution at sticking, instead of c_T.
        friction: Option<Friction>,
    },
    /// The threshold law of eq (5): c = c0 below v0, c0 (v/v0)^(−1/4) above.
    Threshold {
        /// Low-velocity normal restitution c0, in [0, 1].
        c0: f64,
        /// Threshold normal impact speed v0, m/s.
        v0_m_s: f64,
        /// Tangential restitution c_T, in [0, 1]; 1 when absent; unused (1) under Walton's
        /// model.
        tangential: f64,
        /// Walton's friction, instead of c_T.
        friction: Option<Friction>,
    },
}

/// The tangential part of Walton's rough-sphere model (Walton, in *Particulate Two-Phase
/// Flow*, 1993; Luding et al., PRE 58, 3416 (1998)): a Coulomb friction coefficient μ and the
/// tangential restitution β₀ of a sticking contact. The law itself is
/// [`crate::law::walton_beta`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Friction {
    /// Coulomb friction coefficient μ ≥ 0 (TOML `friction`).
    pub mu: f64,
    /// Tangential restitution at sticking β₀, in [−1, 1]: −1 smooth, +1 perfectly rough
    /// (TOML `beta0`).
    pub beta0: f64,
}

/// A restitution law as TOML writes it: the keys of both tangential models, so that giving
/// both is an error that names them, and a law without friction writes exactly the keys it
/// always wrote.
#[derive(Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
enum LawKeys {
    Constant {
        c: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tangential: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        friction: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        beta0: Option<f64>,
    },
    Threshold {
        c0: f64,
        v0_m_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tangential: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        friction: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        beta0: Option<f64>,
    },
}

/// The tangential model of a law's keys: c_T, or Walton's friction.
fn tangential_keys(
    tangential: Option<f64>,
    friction: Option<f64>,
    beta0: Option<f64>,
) -> Result<(f64, Option<Friction>), String> {
    match (tangential, friction, beta0) {
        (Some(_), Some(_), _) | (Some(_), _, Some(_)) => Err(
            "`tangential` (the minimal model's c_T) and `friction`/`beta0` (Walton's model) are both given; give one of them"
                .into(),
        ),
        (t, None, None) => Ok((t.unwrap_or(1.0), None)),
        (None, Some(mu), Some(beta0)) => Ok((1.0, Some(Friction { mu, beta0 }))),
        (None, Some(_), None) => Err("`friction` needs `beta0`, the tangential restitution at sticking, in [-1, 1]".into()),
        (None, None, Some(_)) => Err("`beta0` needs `friction`, the Coulomb friction coefficient".into()),
    }
}

impl TryFrom<LawKeys> for RestitutionLaw {
    type Error = String;
    fn try_from(k: LawKeys) -> Result<Self, String> {
        Ok(match k {
            LawKeys::Constant { c, tangential, friction, beta0 } => {
                let (tangential, friction) = tangential_keys(tangential, friction, beta0)?;
                RestitutionLaw::Constant { c, tangential, friction }
            }
            LawKeys::Threshold { c0, v0_m_s, tangential, friction, beta0 } => {
                let (tangential, friction) = tangential_keys(tangential, friction, beta0)?;
                RestitutionLaw::Threshold { c0, v0_m_s, tangential, friction }
            }
        })
    }
}

impl From<RestitutionLaw> for LawKeys {
    fn from(law: RestitutionLaw) -> LawKeys {
        let keys = |tangential: f64, friction: Option<Friction>| match friction {
            None => (Some(tangential), None, None),
            Some(f) => (None, Some(f.mu), Some(f.beta0)),
        };
        match law {
            RestitutionLaw::Constant { c, tangential, friction } => {
                let (tangential, friction, beta0) = keys(tangential, friction);
                LawKeys::Constant { c, tangential, friction, beta0 }
            }
            RestitutionLaw::Threshold { c0, v0_m_s, tangential, friction } => {
                let (tangential, friction, beta0) = keys(tangential, friction);
                LawKeys::Threshold { c0, v0_m_s, tangential, friction, beta0 }
            }
        }
    }
}

fn one() -> f64 {
    1.0
}

impl RestitutionLaw {
    /// A perfectly elastic, smooth surface.
    pub const ELASTIC: RestitutionLaw = RestitutionLaw::Constant { c: 1.0, tangential: 1.0, friction: None };

    /// A constant normal coefficient c with the minimal model's c_T.
    pub const fn constant(c: f64, tangential: f64) -> RestitutionLaw {
        RestitutionLaw::Constant { c, tangential, friction: None }
    }

    /// A constant normal coefficient c with Walton's friction μ and β₀.
    pub const fn rough(c: f64, mu: f64, beta0: f64) -> RestitutionLaw {
        RestitutionLaw::Constant { c, tangential: 1.0, friction: Some(Friction { mu, beta0 }) }
    }

    /// Normal restitution for a normal impact speed `v_n` ≥ 0, eq (5):
    ///
    /// c(v) = c0 for v ≤ v0, c0 (v / v0)^(−1/4) for v > v0.
    #[inline]
    pub fn normal(&self, v_n: f64) -> f64 {
        match *self {
            RestitutionLaw::Constant { c, .. } => c,
            RestitutionLaw::Threshold { c0, v0_m_s, .. } => {
                if v_n <= v0_m_s {
                    c0
                } else {
                    c0 * (v0_m_s / v_n).sqrt().sqrt()
                }
            }
        }
    }

    /// Walton's friction, if the law has it instead of c_T.
    #[inline]
    pub fn friction(&self) -> Option<Friction> {
        match *self {
            RestitutionLaw::Constant { friction, .. } | RestitutionLaw::Threshold { friction, .. } => {
                friction
            }
        }
    }

    /// Tangential restitution c_T: the factor applied to the tangential relative velocity.
    #[inline]
    pub fn tangential(&self) -> f64 {
        match *self {
            RestitutionLaw::Constant { tangential, .. } | RestitutionLaw::Threshold { tangential, .. } => {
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
