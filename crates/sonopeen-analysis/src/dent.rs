//! The dent an impact leaves: materials of the shot and the peened surfaces, and the plastic
//! energy balance of Tabor (1948) and Johnson (Contact Mechanics, 1985, §11.4) that turns an
//! impact's normal speeds into a dent's diameter and depth.
//!
//! The recording knows speeds, not materials: the materials are options of the analysis
//! ([`Materials`], a TOML file given to `sonopeen-analyse report --materials`), so one run is
//! analysed for several samples without being run again. Defaults are the paper's materials
//! (Micoulaut et al. 2006, Table 1): steel shot, an aluminium sample and side walls, a titanium
//! sonotrode; each default says where its numbers come from.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Tabor's constraint factor: the mean pressure under a fully plastic spherical indentation
/// is about 3 Y (Tabor 1951, *The Hardness of Metals*; Johnson 1985, §6.3 and §11.4 take
/// the dynamic hardness p_d ≈ 3 Y).
pub const CONSTRAINT_FACTOR: f64 = 3.0;

/// Johnson's measure of how plastic a spherical indentation is, E* a / (Y R): elastic below
/// about 1.1 (first yield), fully plastic (mean pressure ≈ 3 Y) above about 40 (Johnson
/// 1985, §6.3, Fig 6.15).
pub const FULLY_PLASTIC_INDEX: f64 = 40.0;

/// A material, as the dent model needs it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Material {
    pub name: String,
    /// Dynamic hardness p_d: the mean pressure that resists a plastic indentation, Pa.
    pub dynamic_hardness_pa: f64,
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    /// Where the numbers come from.
    pub source: String,
}

impl Material {
    /// Steel shot: cast steel shot of regular hardness (SAE J827, HRC 40–51); E = 210 GPa,
    /// ν = 0.30 (carbon steel, ASM Handbook vol. 1); p_d = 4.7 GPa, the Vickers hardness
    /// HV 480 of the hardness range's middle (HRC 48, ASTM E140), Tabor's mean pressure.
    pub fn steel_shot() -> Material {
        Material {
            name: "cast steel shot (SAE J827, HRC 48)".into(),
            dynamic_hardness_pa: 4.7e9,
            youngs_modulus_pa: 210e9,
            poisson_ratio: 0.30,
            source: "SAE J827 regular hardness HRC 40–51, HV 480 at HRC 48 (ASTM E140); E, ν of carbon steel (ASM Handbook vol. 1)".into(),
        }
    }

    /// The aluminium sample and side walls of Table 1. The paper names no alloy; 2024-T3, the
    /// aerospace alloy most often peened: Y = 345 MPa, E = 73.1 GPa, ν = 0.33 (ASM Handbook
    /// vol. 2); p_d = 3 Y.
    pub fn aluminium_2024_t3() -> Material {
        Material {
            name: "aluminium 2024-T3".into(),
            dynamic_hardness_pa: CONSTRAINT_FACTOR * 345e6,
            youngs_modulus_pa: 73.1e9,
            poisson_ratio: 0.33,
            source: "Table 1 says aluminium, no alloy: 2024-T3, Y = 345 MPa, E = 73.1 GPa, ν = 0.33 (ASM Handbook vol. 2); p_d = 3 Y (Tabor)".into(),
        }
    }

    /// The titanium sonotrode of Table 1: Ti-6Al-4V annealed, Y = 880 MPa, E = 113.8 GPa,
    /// ν = 0.342 (ASM Handbook vol. 2); p_d = 3 Y.
    pub fn ti_6al_4v() -> Material {
        Material {
            name: "Ti-6Al-4V, annealed".into(),
            dynamic_hardness_pa: CONSTRAINT_FACTOR * 880e6,
            youngs_modulus_pa: 113.8e9,
            poisson_ratio: 0.342,
            source: "Table 1 says titanium: Ti-6Al-4V annealed, Y = 880 MPa, E = 113.8 GPa, ν = 0.342 (ASM Handbook vol. 2); p_d = 3 Y (Tabor)".into(),
        }
    }

    /// An Almen strip (SAE J442): SAE 1070 spring steel hardened to 44–50 HRC (the A and C
    /// strips; the N strip's 72.5–76.0 HRA is the same range, ASTM E140). At HRC 47, the
    /// range's middle, HV 471 (ASTM E140): p_d = 4.62 GPa, Tabor's mean pressure, Y = 1.54
    /// GPa; E = 207 GPa, ν = 0.29 (carbon spring steel, ASM Handbook vol. 1).
    pub fn almen_strip() -> Material {
        Material {
            name: "SAE 1070 spring steel, Almen strip (SAE J442, HRC 47)".into(),
            dynamic_hardness_pa: 4.62e9,
            youngs_modulus_pa: 207e9,
            poisson_ratio: 0.29,
            source: "SAE J442: SAE 1070 at 44–50 HRC; HV 471 at HRC 47 (ASTM E140); E, ν of carbon spring steel (ASM Handbook vol. 1)".into(),
        }
    }

    /// Yield strength Y = p_d / 3, Pa.
    pub fn yield_strength_pa(&self) -> f64 {
        self.dynamic_hardness_pa / CONSTRAINT_FACTOR
    }

    fn check(&self, field: &str) -> Result<(), String> {
        let positive = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{field}.{what} = {v}: must be a positive number (Pa)"))
            }
        };
        positive("dynamic_hardness_pa", self.dynamic_hardness_pa)?;
        positive("youngs_modulus_pa", self.youngs_modulus_pa)?;
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(format!("{field}.poisson_ratio = {}: must lie in (−1, 0.5)", self.poisson_ratio));
        }
        if self.dynamic_hardness_pa >= self.youngs_modulus_pa {
            return Err(format!(
                "{field}.dynamic_hardness_pa = {} Pa is not below its Young's modulus {} Pa: a hardness is a few thousandths of the modulus",
                self.dynamic_hardness_pa, self.youngs_modulus_pa
            ));
        }
        Ok(())
    }
}

/// Keys of one material in a materials file; any left out keep the default's value. Give a
/// dynamic hardness or a yield strength (p_d = 3 Y), not both.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialKeys {
    pub name: Option<String>,
    pub dynamic_hardness_pa: Option<f64>,
    pub yield_strength_pa: Option<f64>,
    pub youngs_modulus_pa: Option<f64>,
    pub poisson_ratio: Option<f64>,
    pub source: Option<String>,
}

impl MaterialKeys {
    fn apply(&self, mut m: Material, field: &str) -> Result<Material, String> {
        if let (Some(h), Some(y)) = (self.dynamic_hardness_pa, self.yield_strength_pa) {
            return Err(format!(
                "{field}: give dynamic_hardness_pa ({h}) or yield_strength_pa ({y}), not both"
            ));
        }
        let changed = self.dynamic_hardness_pa.is_some()
            || self.yield_strength_pa.is_some()
            || self.youngs_modulus_pa.is_some()
            || self.poisson_ratio.is_some();
        if let Some(h) = self.dynamic_hardness_pa {
            m.dynamic_hardness_pa = h;
        }
        if let Some(y) = self.yield_strength_pa {
            m.dynamic_hardness_pa = CONSTRAINT_FACTOR * y;
        }
        if let Some(e) = self.youngs_modulus_pa {
            m.youngs_modulus_pa = e;
        }
        if let Some(nu) = self.poisson_ratio {
            m.poisson_ratio = nu;
        }
        if let Some(n) = &self.name {
            m.name = n.clone();
        } else if changed {
            m.name = format!("{} (modified)", m.name);
        }
        m.source = match &self.source {
            Some(s) => s.clone(),
            None if changed => "the materials file".into(),
            None => m.source,
        };
        m.check(field)?;
        Ok(m)
    }
}

/// A materials file: `[shot]`, `[cover]`, `[sonotrode]`, `[side_wall]`, and `[parts.NAME]`
/// for a part named NAME.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialsFile {
    #[serde(default)]
    pub shot: MaterialKeys,
    #[serde(default)]
    pub cover: MaterialKeys,
    #[serde(default)]
    pub sonotrode: MaterialKeys,
    #[serde(default)]
    pub side_wall: MaterialKeys,
    #[serde(default)]
    pub parts: BTreeMap<String, MaterialKeys>,
}

/// The shot and every peened surface.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Materials {
    pub shot: Material,
    pub cover: Material,
    pub sonotrode: Material,
    pub side_wall: Material,
    /// By part name; a part not named here is of the cover's material (it is the sample).
    pub parts: BTreeMap<String, Material>,
}

impl Default for Materials {
    /// The paper's: steel shot, aluminium sample and side walls, titanium sonotrode.
    fn default() -> Self {
        Materials {
            shot: Material::steel_shot(),
            cover: Material::aluminium_2024_t3(),
            sonotrode: Material::ti_6al_4v(),
            side_wall: Material::aluminium_2024_t3(),
            parts: BTreeMap::new(),
        }
    }
}

impl Materials {
    /// The defaults with a materials file's keys applied; an error names the field, its value
    /// and what is allowed.
    pub fn from_file(file: &MaterialsFile) -> Result<Materials, String> {
        let d = Materials::default();
        let cover = file.cover.apply(d.cover, "cover")?;
        let mut parts = BTreeMap::new();
        for (name, keys) in &file.parts {
            parts.insert(name.clone(), keys.apply(cover.clone(), &format!("parts.{name}"))?);
        }
        Ok(Materials {
            shot: file.shot.apply(d.shot, "shot")?,
            sonotrode: file.sonotrode.apply(d.sonotrode, "sonotrode")?,
            side_wall: file.side_wall.apply(d.side_wall, "side_wall")?,
            cover,
            parts,
        })
    }

    /// Reads a materials file (TOML).
    pub fn read(path: &std::path::Path) -> Result<Materials, String> {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let file: MaterialsFile = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::from_file(&file).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// A part's material: its own, or the cover's.
    pub fn part(&self, name: &str) -> &Material {
        self.parts.get(name).unwrap_or(&self.cover)
    }

    /// A part's material: its own if the file names it, else an Almen strip's for a strip
    /// ([`Material::almen_strip`]), else the cover's.
    pub fn for_part(&self, part: &sonopeen_engine::Part) -> Material {
        match (self.parts.get(&part.name), part.almen) {
            (Some(m), _) => m.clone(),
            (None, Some(_)) => Material::almen_strip(),
            (None, None) => self.cover.clone(),
        }
    }

    /// Part names in the file that the recording has no part of: a misspelt name would
    /// silently fall back to the cover's material.
    pub fn unknown_parts<'a>(&'a self, names: &[&str]) -> Vec<&'a str> {
        self.parts.keys().map(String::as_str).filter(|n| !names.contains(n)).collect()
    }
}

/// What an impact leaves in a surface.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Dent {
    /// Diameter 2a of the dent's rim, m (0: no permanent dent).
    pub diameter_m: f64,
    /// Depth after the elastic recovery, m.
    pub depth_m: f64,
    /// Plastic work W, J.
    pub work_j: f64,
    /// Johnson's plasticity index E* a / (Y R) (0 without a dent).
    pub plasticity_index: f64,
}

/// The dent model for one pair of materials (shot on a surface).
///
/// **Energy balance** (Tabor 1948; Johnson 1985, §11.4; Kirk's V = W/B is the same form).
/// The work W spent in the plastic indentation is the normal kinetic energy the impact
/// loses, relative to the surface:
///
///   W = ½ m (v_n² − v_n'²),
///
/// with v_n, v_n' the normal approach and separation speeds (the tangential loss goes to the
/// shot's rotation, c_T, and digs nothing). A fully plastic indentation displaces a volume
/// V = W / p_d at the dynamic hardness p_d. The shot is taken rigid (it is far harder than
/// the sample), so the volume is the cap of its sphere (radius R = σ/2) pressed in to the
/// depth h,
///
///   V = π h² (R − h/3),   a² = h (2R − h),   d = 2a,
///
/// solved here exactly for h; for shallow dents a⁴ ≈ 4 R V / π, and if the impact loses its
/// whole normal energy ½ m v², a/R = (8 ρ v² / (3 p_d))^{1/4} (Johnson, §11.4).
///
/// **Depth after unloading** (Tabor 1948; Johnson §11.4). The rebound is elastic: unloading
/// from P = π a² p_d is Hertzian, so the dent's rim keeps its radius a and its curvature
/// relaxes to 1/R' = 1/R − 3π p_d / (4 E* a), with 1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂. The
/// residual depth is that of a cap of radius R' over the rim a (none if 1/R' ≤ 0).
///
/// **Range of validity.**
/// - No dent below the elastic limit: the Hertz pressure reaches 1.6 Y (first yield) at the
///   impact speed v_Y with ρ v_Y² / Y = 26 (Y / E*)⁴ (Johnson eq. 11.24); slower impacts
///   are elastic and leave nothing.
/// - The balance assumes a fully plastic indentation (mean pressure p_d). Between first
///   yield and E* a / (Y R) ≈ 40 ([`FULLY_PLASTIC_INDEX`]) the contact is elastic–plastic and
///   the mean pressure is lower, so the energy digs a wider dent than this estimate: each
///   dent carries its index so a report can say which share of the dents is in range.
/// - Shallow dents (a ≪ R), no strain-rate hardening beyond what p_d holds, no pile-up or
///   sinking-in, a surface flat on the dent's scale, and a shot harder than the surface.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DentModel {
    /// Shot radius R, m.
    pub radius_m: f64,
    pub mass_kg: f64,
    pub density_kg_m3: f64,
    /// The surface's dynamic hardness p_d, Pa.
    pub hardness_pa: f64,
    /// The contact modulus E*, Pa.
    pub contact_modulus_pa: f64,
    /// The elastic limit's impact speed v_Y, m/s.
    pub yield_speed_m_s: f64,
}

impl DentModel {
    /// Shot of diameter `diameter_m` and density `density_kg_m3` on `surface`.
    pub fn new(shot: &Material, surface: &Material, diameter_m: f64, density_kg_m3: f64) -> DentModel {
        let e_star = 1.0
            / ((1.0 - shot.poisson_ratio.powi(2)) / shot.youngs_modulus_pa
                + (1.0 - surface.poisson_ratio.powi(2)) / surface.youngs_modulus_pa);
        let y = surface.yield_strength_pa();
        // Johnson eq. 11.24: ρ v_Y² / Y = 26 (Y/E*)⁴.
        let yield_speed_m_s = (26.0 * (y / e_star).powi(4) * y / density_kg_m3).sqrt();
        let radius_m = 0.5 * diameter_m;
        DentModel {
            radius_m,
            mass_kg: density_kg_m3 * 4.0 / 3.0 * PI * radius_m.powi(3),
            density_kg_m3,
            hardness_pa: surface.dynamic_hardness_pa,
            contact_modulus_pa: e_star,
            yield_speed_m_s,
        }
    }

    /// The dent of an impact approaching at `v_normal` and leaving at `v_normal_after` (both
    /// ≥ 0, along the normal, relative to the surface), m/s.
    pub fn dent(&self, v_normal: f64, v_normal_after: f64) -> Dent {
        let energy = 0.5 * self.mass_kg * v_normal * v_normal;
        let work_j = 0.5 * self.mass_kg * (v_normal * v_normal - v_normal_after * v_normal_after);
        // An elastic law (c = 1) loses nothing but round-off: no dent.
        if !(v_normal >= self.yield_speed_m_s) || !(work_j > 1e-9 * energy) {
            return Dent::default();
        }
        let r = self.radius_m;
        // V = π h² (R − h/3), increasing on [0, R] (dV/dh = π h (2R − h)); Newton from the
        // shallow-dent value h₀ = √(V / (π R)), which lies above the root (the cap's
        // volume is below π R h²), so the iteration falls monotonically onto it.
        let v = (work_j / self.hardness_pa).min(2.0 / 3.0 * PI * r.powi(3));
        let mut h = (v / (PI * r)).sqrt().min(r);
        for _ in 0..50 {
            let f = PI * h * h * (r - h / 3.0) - v;
            let step = f / (PI * h * (2.0 * r - h));
            h -= step;
            if !(step.abs() > 1e-15 * r) {
                break;
            }
        }
        let a = (h * (2.0 * r - h)).sqrt();
        let curvature = 1.0 / r - 3.0 * PI * self.hardness_pa / (4.0 * self.contact_modulus_pa * a);
        let depth_m = if curvature > 0.0 {
            let rr = 1.0 / curvature;
            rr - (rr * rr - a * a).sqrt()
        } else {
            0.0
        };
        let y = self.hardness_pa / CONSTRAINT_FACTOR;
        Dent { diameter_m: 2.0 * a, depth_m, work_j, plasticity_index: self.contact_modulus_pa * a / (y * r) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> DentModel {
        DentModel::new(&Material::steel_shot(), &Material::aluminium_2024_t3(), 3e-3, 7800.0)
    }

    /// A dent that takes the whole normal energy, in the shallow limit, is Johnson's
    /// a/R = (8 ρ v² / (3 p_d))^{1/4}; and the exact cap holds V = W / p_d.
    #[test]
    fn johnson_fully_plastic_limit() {
        let m = model();
        for v in [0.5, 2.0, 5.0] {
            let d = m.dent(v, 0.0);
            let johnson =
                2.0 * m.radius_m * (8.0 * m.density_kg_m3 * v * v / (3.0 * m.hardness_pa)).powf(0.25);
            // The cap is a little deeper than the paraboloid: the exact a is below Johnson's
            // shallow value by O(a²/R²).
            let rel = d.diameter_m / johnson - 1.0;
            let shallow = (d.diameter_m / (2.0 * m.radius_m)).powi(2);
            assert!(
                rel < 0.0 && rel.abs() < shallow,
                "v = {v}: d = {}, Johnson {johnson}, rel {rel}",
                d.diameter_m
            );
            let a = 0.5 * d.diameter_m;
            let h = m.radius_m - (m.radius_m.powi(2) - a * a).sqrt();
            let volume = PI * h * h * (m.radius_m - h / 3.0);
            assert!((volume * m.hardness_pa / d.work_j - 1.0).abs() < 1e-12);
        }
    }

    /// At v_Y the Hertz impact's peak pressure is 1.6 Y, from Hertz's own impact solution
    /// (Johnson §11.1): δ* = (15 m v² / (16 E* √R))^{2/5}, a*² = R δ*, p₀ = 2 E* a* / (π R).
    #[test]
    fn elastic_limit_is_first_yield() {
        let m = model();
        let v = m.yield_speed_m_s;
        let delta = (15.0 * m.mass_kg * v * v / (16.0 * m.contact_modulus_pa * m.radius_m.sqrt())).powf(0.4);
        let a = (m.radius_m * delta).sqrt();
        let p0 = 2.0 * m.contact_modulus_pa * a / (PI * m.radius_m);
        let y = m.hardness_pa / 3.0;
        // Johnson rounds 25.5 to 26.
        assert!((p0 / (1.6 * y) - 1.0).abs() < 0.01, "p0 = {p0}, 1.6 Y = {}", 1.6 * y);
        assert_eq!(m.dent(0.99 * v, 0.0), Dent::default());
        assert!(m.dent(1.01 * v, 0.0).diameter_m > 0.0);
    }

    /// Steel shot (σ = 3 mm) at 2 m/s on 2024-T3 with the wall's c = 0.6: the numbers a
    /// peener checks by hand. W = ½ m v² (1 − 0.36) = 1.41e-4 J, V = W / p_d = 1.36e-13 m³,
    /// a = (4 R V / π)^{1/4} = 0.127 mm: a dent of 0.25 mm.
    #[test]
    fn hand_worked_dent() {
        let m = model();
        let d = m.dent(2.0, 1.2);
        let mass = 7800.0 * PI / 6.0 * 27e-9;
        let w = 0.5 * mass * 4.0 * 0.64;
        assert!((d.work_j / w - 1.0).abs() < 1e-12);
        let a = (4.0 * 1.5e-3 * (w / 1.035e9) / PI).powf(0.25);
        assert!((d.diameter_m / (2.0 * a) - 1.0).abs() < 1e-3, "{} vs {}", d.diameter_m, 2.0 * a);
        assert!((d.diameter_m - 0.254e-3).abs() < 0.005e-3, "{}", d.diameter_m);
        // The elastic recovery leaves a shallower dent than the plastic cap h = a²/(2R).
        assert!(d.depth_m > 0.0 && d.depth_m < a * a / 3e-3);
        // Elastic–plastic, not fully plastic: index E* a / (Y R) ≈ 14.
        assert!(
            d.plasticity_index > 5.0 && d.plasticity_index < FULLY_PLASTIC_INDEX,
            "{}",
            d.plasticity_index
        );
    }

    #[test]
    fn materials_file_errors_name_the_field() {
        let f: MaterialsFile = toml::from_str("[cover]\npoisson_ratio = 0.7\n").unwrap();
        let e = Materials::from_file(&f).unwrap_err();
        assert!(e.contains("cover.poisson_ratio = 0.7") && e.contains("(−1, 0.5)"), "{e}");
        let f: MaterialsFile =
            toml::from_str("[sonotrode]\nyield_strength_pa = 1e9\ndynamic_hardness_pa = 3e9\n").unwrap();
        assert!(Materials::from_file(&f).unwrap_err().contains("not both"));
        let f: MaterialsFile = toml::from_str("[parts.pin]\nyield_strength_pa = 500e6\n").unwrap();
        let m = Materials::from_file(&f).unwrap();
        assert_eq!(m.part("pin").dynamic_hardness_pa, 1.5e9);
        assert_eq!(m.part("other"), &m.cover);
        assert!(toml::from_str::<MaterialsFile>("[cover]\nhardness = 1\n").is_err());
    }
}
