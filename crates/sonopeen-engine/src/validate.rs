//! Validation: every value of a [`Config`] checked against what the physics and the
//! arithmetic allow, before anything runs (`Config::validate`). A refusal is a
//! [`ConfigError`] that names the field, shows the value and says what is allowed.
//!
//! It lives beside the schema, not in it, because it asks the modules that turn a
//! configuration into a system ([`crate::boundary`], [`crate::init`], [`crate::estimate`],
//! [`crate::parts`]) whether they can: the schema depends on none of them, and they depend
//! on the schema.

use crate::config::*;
use crate::estimate::SpeedFrom;
use sonopeen_geometry::TriMesh;
use std::sync::Arc;

fn err(field: &str, value: impl Shown, allowed: impl Into<String>) -> ConfigError {
    ConfigError { field: field.to_string(), value: value.shown(), allowed: allowed.into() }
}

/// A value as a message shows it (see [`shown`] for numbers).
trait Shown {
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        shown(*self)
    }
}

impl Shown for &str {
    fn shown(&self) -> String {
        format!("{self:?}")
    }
}

impl Shown for u32 {
    fn shown(&self) -> String {
        self.to_string()
    }
}

impl Shown for i32 {
    fn shown(&self) -> String {
        self.to_string()
    }
}

/// Checks `x` is finite and strictly positive.
fn positive(field: &str, x: f64) -> Result<(), ConfigError> {
    if x.is_finite() && x > 0.0 { Ok(()) } else { Err(err(field, x, "a finite number > 0 is required")) }
}

/// A mesh's placement (a part's, or a mesh chamber's, under `path`): a finite scale > 0,
/// finite rotation angles and translation.
fn validate_placement(
    path: &str,
    scale: f64,
    rotate_deg: [f64; 3],
    translate_m: [f64; 3],
) -> Result<(), ConfigError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(err(&format!("{path}.scale"), scale, "a finite number > 0 is required"));
    }
    for (key, v) in [("rotate_deg", rotate_deg), ("translate_m", translate_m)] {
        if v.iter().any(|x| !x.is_finite()) {
            return Err(err(
                &format!("{path}.{key}"),
                format!("{v:?}").as_str(),
                "three finite numbers are required",
            ));
        }
    }
    Ok(())
}

/// Checks `x` is finite and ≥ 0.
fn non_negative(field: &str, x: f64) -> Result<(), ConfigError> {
    if x.is_finite() && x >= 0.0 { Ok(()) } else { Err(err(field, x, "a finite number ≥ 0 is required")) }
}

fn unit_interval(field: &str, x: f64) -> Result<(), ConfigError> {
    if (0.0..=1.0).contains(&x) {
        Ok(())
    } else {
        Err(err(field, x, "a coefficient of restitution must lie in [0, 1]"))
    }
}

impl RestitutionLaw {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        match *self {
            RestitutionLaw::Constant { c, tangential, .. } => {
                unit_interval(&format!("{path}.c"), c)?;
                unit_interval(&format!("{path}.tangential"), tangential)?;
            }
            RestitutionLaw::Threshold { c0, v0_m_s, tangential, .. } => {
                unit_interval(&format!("{path}.c0"), c0)?;
                positive(&format!("{path}.v0_m_s"), v0_m_s)?;
                unit_interval(&format!("{path}.tangential"), tangential)?;
            }
        }
        if let Some(f) = self.friction() {
            if !(f.mu >= 0.0) {
                return Err(err(
                    &format!("{path}.friction"),
                    f.mu,
                    "a Coulomb friction coefficient ≥ 0 is required (inf: a contact never slides)",
                ));
            }
            if !(-1.0..=1.0).contains(&f.beta0) {
                return Err(err(
                    &format!("{path}.beta0"),
                    f.beta0,
                    "the tangential restitution at sticking must lie in [-1, 1] (-1 smooth, +1 perfectly rough)",
                ));
            }
        }
        Ok(())
    }
}

impl Config {
    /// Checks every value, and that the spheres fit. Returns the first problem found.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let sigma = self.shot.diameter_m;
        positive("shot.diameter_m", sigma)?;
        positive("shot.density_kg_m3", self.shot.density_kg_m3)?;
        let kappa = self.shot.inertia_factor;
        if !(kappa > 0.0 && kappa <= MAX_INERTIA_FACTOR) {
            return Err(err(
                "shot.inertia_factor",
                kappa,
                "κ in I = κ m (σ/2)² must lie in (0, 2/3]: 2/5 for solid shot, 2/3 for a thin hollow shell",
            ));
        }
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
        // The profile over the face, and the highest the face reaches (A₀ max P).
        let peak = crate::sonotrode::Plate::of(self)?.peak_amplitude();
        let r = &self.restitution;
        r.pair.validate("restitution.pair")?;
        r.side_wall.validate("restitution.side_wall")?;
        r.cover.validate("restitution.cover")?;
        r.sonotrode.validate("restitution.sonotrode")?;
        non_negative("collapse.tc_s", self.collapse.tc_s)?;
        non_negative("initial.rms_speed_m_s", self.initial.rms_speed_m_s)?;
        non_negative("run.duration_s", self.run.duration_s)?;
        non_negative("run.warmup_s", self.run.warmup_s)?;
        self.validate_scales()?;
        match self.domain {
            Domain::Chamber { radius_m, height_m } => {
                positive("domain.radius_m", radius_m)?;
                positive("domain.height_m", height_m)?;
                if radius_m <= sigma {
                    return Err(err(
                        "domain.radius_m",
                        radius_m,
                        format!(
                            "the chamber must be wider than one sphere: radius > shot.diameter_m = {sigma}"
                        ),
                    ));
                }
                let min_h = sigma + peak;
                // A face that would fit without its profile, but not with it: the profile's
                // peak is what is too large, and the refusal names it.
                if height_m <= min_h && height_m > sigma + s.amplitude_m {
                    return Err(err(
                        "sonotrode.profile",
                        peak,
                        format!(
                            "the face's highest point, A₀ max P (this value, m), must leave a sphere room under the \
                             cover: A₀ max P < domain.height_m − shot.diameter_m = {} m",
                            shown(height_m - sigma)
                        ),
                    ));
                }
                if height_m <= min_h {
                    return Err(err(
                        "domain.height_m",
                        height_m,
                        format!(
                            "a sphere must fit between the cover and the sonotrode at the top of its stroke: \
                             height > shot.diameter_m + the sonotrode's largest amplitude = {min_h}"
                        ),
                    ));
                }
                self.validate_grid(peak)?;
                self.validate_parts(None)?;
                self.validate_capacity()?;
            }
            Domain::Prism { .. } | Domain::Mesh(_) => {
                let cavity = self.validate_cavity(peak)?;
                self.validate_grid(peak)?;
                self.validate_parts(Some(&cavity))?;
                self.validate_capacity()?;
            }
            Domain::PeriodicBox { packing_fraction } => {
                if !self.parts.is_empty() {
                    return Err(err(
                        "parts",
                        self.parts.len() as u32,
                        "parts need a chamber (domain.kind = \"chamber\", \"prism\" or \"mesh\")",
                    ));
                }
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
                self.validate_grid(peak)?;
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
        self.validate_sonotrode()?;
        self.validate_rates()
    }

    /// The chamber's lattice holds the shot (see [`crate::init`]).
    fn validate_capacity(&self) -> Result<(), ConfigError> {
        let capacity = crate::init::chamber_capacity(self);
        if self.shot.count as usize > capacity {
            let sigma = self.shot.diameter_m;
            return Err(err(
                "shot.count",
                self.shot.count,
                format!(
                    "at most {capacity} spheres of diameter {sigma} m can be placed without overlap in this chamber \
                     (outer radius {} m, height {} m{})",
                    shown(self.domain.outer_radius_m()),
                    shown(self.domain.height_m()),
                    if self.parts.is_empty() {
                        String::new()
                    } else {
                        format!(", clear of its {} part(s)", self.parts.len())
                    }
                ),
            ));
        }
        Ok(())
    }

    /// A prism's numbers, or a mesh chamber's cavity: closed, oriented outwards, its floor
    /// in the plane z = 0 (the sonotrode's mean surface, which replaces it), nothing below
    /// it, a cover (its top plane), room for a sphere above the plate's highest point, `peak`
    /// above its mean (A₀ max P). Returns the cavity.
    fn validate_cavity(&self, peak: f64) -> Result<Arc<TriMesh>, ConfigError> {
        let sigma = self.shot.diameter_m;
        let min_h = sigma + peak;
        let m = match &self.domain {
            Domain::Prism { sides, circumradius_m, height_m, rotate_deg } => {
                if !(3..=MAX_PRISM_SIDES).contains(sides) {
                    return Err(err(
                        "domain.sides",
                        *sides,
                        format!("a prism has 3 to {MAX_PRISM_SIDES} sides"),
                    ));
                }
                positive("domain.circumradius_m", *circumradius_m)?;
                positive("domain.height_m", *height_m)?;
                if !rotate_deg.is_finite() {
                    return Err(err("domain.rotate_deg", *rotate_deg, "a finite angle in degrees"));
                }
                let apothem = circumradius_m * (std::f64::consts::PI / *sides as f64).cos();
                if apothem <= sigma {
                    return Err(err(
                        "domain.circumradius_m",
                        *circumradius_m,
                        format!(
                            "the prism must be wider than one sphere: its apothem R_c cos(π/n) = {} m must exceed shot.diameter_m = {sigma} m",
                            shown(apothem)
                        ),
                    ));
                }
                if *height_m <= min_h {
                    return Err(err(
                        "domain.height_m",
                        *height_m,
                        format!(
                            "a sphere must fit between the cover and the sonotrode at the top of its stroke: height > shot.diameter_m + the sonotrode's largest amplitude = {min_h}"
                        ),
                    ));
                }
                return Ok(self.domain.cavity().expect("a prism has a cavity"));
            }
            Domain::Mesh(m) => m,
            _ => unreachable!("only prism and mesh chambers have a cavity"),
        };
        validate_placement("domain", m.scale, m.rotate_deg, m.translate_m)?;
        let mesh = &m.placed;
        let bad = |why: String| Err(err("domain.mesh", m.mesh.as_str(), why));
        if mesh.triangles.is_empty() {
            return bad(
                "no triangles were loaded for the chamber (the configuration crate reads the mesh file)"
                    .into(),
            );
        }
        if let Err(e) = mesh.check_closed() {
            return bad(format!("a chamber's mesh must be closed: {e}"));
        }
        let (lo, hi) = mesh.aabb();
        for (a, (&l, &h)) in lo.iter().zip(&hi).enumerate() {
            let axis = ["x", "y", "z"][a];
            for x in [l, h] {
                if !(x.abs() <= MAX_LENGTH_M) {
                    return bad(format!(
                        "its {axis} extent reaches {} m, beyond the {MAX_LENGTH_M:e} m the arithmetic carries",
                        shown(x)
                    ));
                }
            }
        }
        if mesh.signed_volume() <= 0.0 {
            return bad(
                "the mesh's normals point inwards (its enclosed volume is negative): reverse its triangles"
                    .into(),
            );
        }
        let tol = CAVITY_PLANE_TOLERANCE * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(hi[2] - lo[2]);
        if lo[2].abs() > tol {
            return bad(format!(
                "its lowest point is at z = {} m: the chamber's floor must lie in the plane z = 0, the sonotrode's mean surface (place it with domain.translate_m)",
                shown(lo[2])
            ));
        }
        let classes = crate::boundary::classify(mesh);
        if !classes.contains(&crate::boundary::Class::Floor) {
            return bad("it has no floor: no triangle lies in the plane z = 0 facing down".into());
        }
        if !classes.contains(&crate::boundary::Class::Cover) {
            return bad("it has no cover: no triangle lies in its top plane facing up".into());
        }
        if hi[2] <= min_h {
            return bad(format!(
                "it is {} m high: a sphere must fit between the cover and the sonotrode at the top of its stroke, height > shot.diameter_m + the sonotrode's largest amplitude = {min_h}",
                shown(hi[2])
            ));
        }
        Ok(mesh.clone())
    }

    /// Scales the arithmetic can carry. Lengths enter squared, and times speeds squared
    /// (the pair gap b² − ac, eq. of [`crate::sim`]), so each must stay within 10^±100 for
    /// every product to remain a normal f64 (10^±308). The run's span is a sum and must
    /// stay finite. The density is bounded by matter: no element is denser than osmium,
    /// 22 590 kg/m³, and 10⁵ leaves room for any alloy or test material.
    fn validate_scales(&self) -> Result<(), ConfigError> {
        let scale = |field: &str, x: f64| {
            if (MIN_LENGTH_M..=MAX_LENGTH_M).contains(&x) {
                Ok(())
            } else {
                Err(err(
                    field,
                    x,
                    format!(
                        "a length between {MIN_LENGTH_M:e} m and {MAX_LENGTH_M:e} m is required (lengths enter squared, twice, into the collision arithmetic)"
                    ),
                ))
            }
        };
        scale("shot.diameter_m", self.shot.diameter_m)?;
        match self.domain {
            Domain::Chamber { radius_m, height_m } => {
                scale("domain.radius_m", radius_m)?;
                scale("domain.height_m", height_m)?;
            }
            Domain::Prism { circumradius_m, height_m, .. } => {
                scale("domain.circumradius_m", circumradius_m)?;
                scale("domain.height_m", height_m)?;
            }
            _ => {}
        }
        if self.sonotrode.amplitude_m > MAX_LENGTH_M {
            return Err(err(
                "sonotrode.amplitude_m",
                self.sonotrode.amplitude_m,
                format!("at most {MAX_LENGTH_M:e} m"),
            ));
        }
        if self.shot.density_kg_m3 > MAX_DENSITY_KG_M3 {
            return Err(err(
                "shot.density_kg_m3",
                self.shot.density_kg_m3,
                format!("at most {MAX_DENSITY_KG_M3:e} kg/m³ (osmium, the densest element, is 22 590 kg/m³)"),
            ));
        }
        if self.shot.count > MAX_SPHERES {
            return Err(err(
                "shot.count",
                self.shot.count,
                format!(
                    "at most 2^26 = {MAX_SPHERES} spheres: the engine keeps about 160 bytes per sphere, so 2^26 of them already take 10 GiB"
                ),
            ));
        }
        let span = self.run.warmup_s + self.run.duration_s;
        if !span.is_finite() {
            return Err(err(
                "run.duration_s",
                self.run.duration_s,
                "run.warmup_s + run.duration_s must be a finite time",
            ));
        }
        Ok(())
    }

    /// The neighbour grid has cells at least σ wide over the domain; their count is a
    /// product of three `i32` and each cell costs at least 20 bytes, so it is bounded by
    /// [`MAX_CELLS`] (2^26, over a gigabyte of grid) before anything is allocated. The grid
    /// reaches `peak` (A₀ max P) below the plate's mean.
    fn validate_grid(&self, peak: f64) -> Result<(), ConfigError> {
        let sigma = self.shot.diameter_m;
        let (field, value, axes) = match self.domain {
            Domain::Chamber { radius_m, height_m } => {
                let across = (2.0 * radius_m - sigma) / sigma;
                let up = (height_m - sigma + peak) / sigma;
                let field =
                    if across >= up { ("domain.radius_m", radius_m) } else { ("domain.height_m", height_m) };
                (field.0, field.1, [across, across, up])
            }
            Domain::Prism { circumradius_m, height_m, .. } => {
                let across = (2.0 * circumradius_m - sigma) / sigma;
                let up = (height_m - sigma + peak) / sigma;
                let field = if across >= up {
                    ("domain.circumradius_m", circumradius_m)
                } else {
                    ("domain.height_m", height_m)
                };
                (field.0, field.1, [across, across, up])
            }
            Domain::Mesh(ref m) => {
                let (lo, hi) = m.placed.aabb();
                let axes = [
                    (hi[0] - lo[0] - sigma) / sigma,
                    (hi[1] - lo[1] - sigma) / sigma,
                    (hi[2] - sigma + peak) / sigma,
                ];
                ("domain.scale", m.scale, axes)
            }
            Domain::PeriodicBox { packing_fraction } => {
                let side = crate::init::box_side(self.shot.count, sigma, packing_fraction) / sigma;
                ("domain.packing_fraction", packing_fraction, [side; 3])
            }
        };
        let cells: f64 = axes.iter().map(|a| a.floor().max(1.0)).product();
        if cells > MAX_CELLS as f64 {
            return Err(err(
                field,
                value,
                format!(
                    "the domain spans {:.3e} × {:.3e} × {:.3e} sphere diameters ({sigma} m), {cells:.3e} cells of the neighbour grid; \
                     at most 2^26 = {MAX_CELLS} are allowed (each costs at least 20 bytes): use a smaller domain or larger shot",
                    axes[0], axes[1], axes[2]
                ),
            ));
        }
        Ok(())
    }

    /// The sonotrode's ramps (half periods, see [`crate::sonotrode`]) are numbered in `i64`
    /// and their start times computed in f64 as t_k = (k/2 − φ/2π)/f. For those to be exact
    /// to 1/4096 of a ramp up to the end of the run, k must stay below 2^40: 2 f T + |φ|/π ≤
    /// 2^40. And a collision with the plate is instantaneous only if it lasts less than a
    /// ramp: the contact time t_c (`collapse.tc_s`) must be shorter than 1/(2f).
    fn validate_sonotrode(&self) -> Result<(), ConfigError> {
        let s = &self.sonotrode;
        if !self.domain.is_chamber() || s.amplitude_m == 0.0 {
            return Ok(());
        }
        if s.frequency_hz < MIN_FREQUENCY_HZ {
            return Err(err(
                "sonotrode.frequency_hz",
                s.frequency_hz,
                format!(
                    "at least {MIN_FREQUENCY_HZ:e} Hz: the plate's ramps start at (k/2 − φ/2π)/f, which must stay finite \
                     (a period of at most {:e} s, the bound on lengths in time)",
                    1.0 / MIN_FREQUENCY_HZ
                ),
            ));
        }
        let tc = self.collapse.tc_s;
        if tc > 0.0 && 0.5 / s.frequency_hz <= tc {
            return Err(err(
                "sonotrode.frequency_hz",
                s.frequency_hz,
                format!(
                    "the plate's half period 1/(2f) must be longer than the contact time collapse.tc_s = {tc} s, so that a \
                     collision with it is instantaneous: a frequency below {} Hz",
                    (0.5 / tc).shown()
                ),
            ));
        }
        let span = self.run.warmup_s + self.run.duration_s;
        let from_time = 2.0 * s.frequency_hz * span;
        let from_phase = s.phase_rad.abs() / std::f64::consts::PI;
        if from_time + from_phase > MAX_RAMPS {
            let (field, value) = if from_phase > from_time {
                ("sonotrode.phase_rad", s.phase_rad)
            } else {
                ("sonotrode.frequency_hz", s.frequency_hz)
            };
            return Err(err(
                field,
                value,
                format!(
                    "the run would pass {:.3e} half periods of the plate (2 f (run.warmup_s + run.duration_s) + |phase|/π), \
                     more than the 2^40 whose start times f64 can place exactly; lower the frequency, the duration or the phase",
                    from_time + from_phase
                ),
            ));
        }
        Ok(())
    }

    /// Each part: a unique name, a valid restitution law, and a mesh that fits in the
    /// chamber (inside the cylinder, or inside a prism's or mesh's `cavity`) above the band
    /// the sonotrode sweeps (z > A), so that the plate never meets it.
    fn validate_parts(&self, cavity: Option<&TriMesh>) -> Result<(), ConfigError> {
        let amplitude = self.sonotrode.amplitude_m;
        let sigma = self.shot.diameter_m;
        let (radius_m, height_m) = (self.domain.outer_radius_m(), self.domain.height_m());
        for (k, part) in self.parts.iter().enumerate() {
            let field = format!("parts[{k}]");
            // The name becomes part of file names (`part_<name>_triangles.csv`), whether the
            // configuration comes from TOML, `--set`, Python or a recording.
            if let Err(e) = sonopeen_names::check(&format!("{field}.name"), &part.name) {
                return Err(ConfigError { field: e.key, value: e.value, allowed: e.why });
            }
            if self.parts[..k].iter().any(|p| p.name == part.name) {
                return Err(err(
                    &format!("{field}.name"),
                    part.name.as_str(),
                    "each part needs its own name",
                ));
            }
            part.restitution.validate(&format!("{field}.restitution"))?;
            validate_placement(&field, part.scale, part.rotate_deg, part.translate_m)?;
            let mesh = &part.placed;
            if mesh.triangles.is_empty() {
                return Err(err(
                    &format!("{field}.mesh"),
                    part.mesh.as_str(),
                    "no triangles were loaded for this part (the configuration crate reads the mesh file)",
                ));
            }
            if self.parts.len() > MAX_PARTS {
                return Err(err("parts", self.parts.len() as u32, format!("at most {MAX_PARTS} parts")));
            }
            let (lo, hi) = mesh.aabb();
            let size = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
            if size[0].max(size[1]) > 2.0 * radius_m || size[2] > height_m {
                return Err(err(
                    &format!("{field}.mesh"),
                    part.name.as_str(),
                    format!(
                        "the part is {} × {} × {} m, larger than the chamber ({} m across, {} m high): is its unit right?",
                        shown(size[0]),
                        shown(size[1]),
                        shown(size[2]),
                        shown(2.0 * radius_m),
                        shown(height_m)
                    ),
                ));
            }
            let slack = 1e-9 * radius_m.max(height_m);
            for (v, p) in mesh.vertices.iter().enumerate() {
                let rho = (p[0] * p[0] + p[1] * p[1]).sqrt();
                let outside = match cavity {
                    None => rho > radius_m + slack,
                    Some(c) => c.winding_number(*p) < 0.5,
                };
                let out = if outside {
                    Some(match cavity {
                        None => format!(
                            "at radius {} m, outside the side wall (R = {} m)",
                            shown(rho),
                            shown(radius_m)
                        ),
                        Some(_) => "outside the chamber's cavity".to_string(),
                    })
                } else if part.on_sonotrode() {
                    // It stands on the face and rides the stroke: its lowest point on the face
                    // (z ≥ 0), its highest below the cover at the top of the stroke, and a
                    // sphere sliding on the side wall (its centre at R − σ/2) out of its reach,
                    // so that a slide never meets a moving triangle.
                    let clear = radius_m - sigma * (1.0 + 1e-6);
                    if p[2] < -slack {
                        Some(format!(
                            "at z = {} m, below the sonotrode's face: a part on the sonotrode stands on it (z ≥ 0)",
                            shown(p[2])
                        ))
                    } else if p[2] + amplitude >= height_m {
                        Some(format!(
                            "at z = {} m, which meets the cover (H = {} m) at the top of the stroke (+A = {} m)",
                            shown(p[2]),
                            shown(height_m),
                            shown(amplitude)
                        ))
                    } else if cavity.is_none() && rho > clear {
                        Some(format!(
                            "at radius {} m, within a diameter of the side wall (R = {} m): a part on the sonotrode must keep \
                             a sphere sliding on the wall out of its reach (radius ≤ R − σ = {} m)",
                            shown(rho),
                            shown(radius_m),
                            shown(clear)
                        ))
                    } else {
                        None
                    }
                } else if p[2] > height_m + slack {
                    Some(format!("at z = {} m, above the cover (H = {} m)", shown(p[2]), shown(height_m)))
                } else if p[2] <= amplitude {
                    Some(format!(
                        "at z = {} m, inside the band the sonotrode sweeps (z ≤ A = {} m): parts must stay above it",
                        shown(p[2]),
                        shown(amplitude)
                    ))
                } else {
                    None
                };
                if let Some(why) = out {
                    return Err(err(
                        &format!("{field}.mesh"),
                        part.name.as_str(),
                        format!(
                            "the part sticks out of the chamber: vertex {v} ({}, {}, {}) m is {why}",
                            shown(p[0]),
                            shown(p[1]),
                            shown(p[2])
                        ),
                    ));
                }
            }
            if part.on_sonotrode() {
                self.validate_mount(k)?;
            }
            if let Some(strip) = part.almen {
                let field = format!("{field}.almen");
                let refuse = |why: &str| Err(err(&field, strip.letter(), why.to_string()));
                if part.unit != LengthUnit::Metre || part.scale != 1.0 {
                    return refuse("an Almen strip is SAE J442's, in metres: leave unit and scale out");
                }
                if part.on_sonotrode() || part.closes_top {
                    return refuse(
                        "an Almen strip is held in the chamber, facing the shot: no mount or closes_top",
                    );
                }
            }
            if part.closes_top {
                if self.parts[..k].iter().any(|p| p.closes_top) {
                    return Err(err(
                        &format!("{field}.closes_top"),
                        part.name.as_str(),
                        "only one part can replace the cover",
                    ));
                }
                self.validate_closure(k, cavity)?;
            }
        }
        Ok(())
    }

    /// A part on the sonotrode (`mount = "sonotrode"`) moves rigidly with the saw-tooth: on
    /// each ramp its relative motion to a sphere is a parabola, solved exactly as a static
    /// part's. A sine stroke (whose relative motion is not polynomial), a face whose
    /// amplitude varies (which is not rigid) and a part that replaces the cover are refused.
    fn validate_mount(&self, k: usize) -> Result<(), ConfigError> {
        let field = format!("parts[{k}].mount");
        let name = self.parts[k].name.as_str();
        if self.sonotrode.waveform != crate::config::Waveform::Triangle {
            return Err(err(
                &field,
                name,
                "a part on the sonotrode needs sonotrode.waveform = \"triangle\" (the paper's saw-tooth, on whose ramps \
                 its motion is exact)",
            ));
        }
        if self.sonotrode.profile != crate::config::Profile::Uniform {
            return Err(err(
                &field,
                name,
                "a part on the sonotrode moves rigidly, which needs a uniform face (no sonotrode.profile)",
            ));
        }
        if self.parts[k].closes_top {
            return Err(err(&field, name, "a part on the sonotrode cannot replace the cover (closes_top)"));
        }
        Ok(())
    }

    /// A part that replaces the cover must close the chamber at the top: every vertical line
    /// through the cross-section at least σ from the side walls meets it (checked on a
    /// square raster of σ/4, finer than any gap a sphere could pass), so that no sphere can
    /// fly past it to where the cover was.
    fn validate_closure(&self, k: usize, cavity: Option<&TriMesh>) -> Result<(), ConfigError> {
        use sonopeen_geometry::columns::ColumnIndex;
        let sigma = self.shot.diameter_m;
        let part = &self.parts[k];
        let index = ColumnIndex::new(&part.placed, sigma);
        let (radius, height) = (self.domain.outer_radius_m(), self.domain.height_m());
        let walls = cavity.map(|c| (c, ColumnIndex::new(c, sigma), crate::boundary::classify(c)));
        let step = 0.25 * sigma;
        let n = (radius / step).ceil() as i64;
        for j in -n..=n {
            for i in -n..=n {
                let (x, y) = (i as f64 * step, j as f64 * step);
                let inside = match &walls {
                    None => x.hypot(y) <= radius - sigma,
                    Some((c, idx, classes)) => {
                        let p = [x, y, height - sigma];
                        let line =
                            idx.column(x, y, sigma, |t| classes[t] == crate::boundary::Class::SideWall);
                        idx.contains(p) && line.clear(c, p, sigma)
                    }
                };
                if inside && !index.covers(x, y) {
                    return Err(err(
                        &format!("parts[{k}].closes_top"),
                        part.name.as_str(),
                        format!(
                            "a part that replaces the cover must close the chamber at the top, but no part of it lies above ({}, {}) m: \
                             shot would fly past it (extend it to within σ = {sigma} m of the side wall)",
                            shown(x),
                            shown(y)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Refuses runs whose collisions could not be resolved, by the kinetic-theory
    /// [`Estimate`](crate::estimate::Estimate) of how often each sphere collides, ν₁:
    ///
    /// - With a contact time t_c > 0, collisions are binary and instantaneous only while a
    ///   sphere collides less than once per contact: ν₁ t_c < 1. Beyond it the TC model
    ///   would make nearly every collision elastic, and the gas would never cool.
    /// - Whatever t_c, consecutive collisions of one sphere must be told apart in f64 time:
    ///   1/ν₁ must span at least 2^12 units in the last place of the run's end time T, i.e.
    ///   ν₁ ≤ 2^40 / T.
    fn validate_rates(&self) -> Result<(), ConfigError> {
        let e = crate::estimate::Estimate::of(self);
        let nu = e.per_sphere_per_s;
        let tc = self.collapse.tc_s;
        let span = e.span_s.max(f64::MIN_POSITIVE);
        let limit_tc = if tc > 0.0 { 1.0 / tc } else { f64::INFINITY };
        let limit_time = MAX_RAMPS / span;
        let limit = limit_tc.min(limit_time);
        if nu.is_finite() && nu <= limit {
            return Ok(());
        }
        let (field, value) = match e.speed_from {
            SpeedFrom::Initial => ("initial.rms_speed_m_s", self.initial.rms_speed_m_s),
            SpeedFrom::Sonotrode => ("sonotrode.amplitude_m", self.sonotrode.amplitude_m),
            SpeedFrom::Gravity => ("gravity.g_m_s2", self.gravity.g_m_s2),
        };
        // ν is proportional to the speed scale.
        let max_speed = e.speed_m_s * limit / nu;
        let why = if limit_tc <= limit_time {
            format!(
                "more often than once per contact time collapse.tc_s = {tc} s, so that collisions could not be binary and instantaneous"
            )
        } else {
            format!("too often for f64 time stamps to tell its collisions apart over a run of {span} s")
        };
        Err(err(
            field,
            value,
            format!(
                "by kinetic theory each sphere would collide {nu:.3e} times a second at the speed scale {:.3e} m/s this sets, {why}; \
                 the gas must stay below about {max_speed:.3e} m/s",
                e.speed_m_s
            ),
        ))
    }
}
