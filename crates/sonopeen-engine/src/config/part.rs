//! A part as the configuration gives it: its mesh file, where and how it is placed, and its
//! restitution law ([`crate::parts`] turns it into the features the engine meets).

use super::RestitutionLaw;
use serde::{Deserialize, Serialize};
use sonopeen_geometry::TriMesh;
use std::sync::Arc;

/// A static part: a triangle mesh placed in the chamber (a workpiece being peened), with
/// its own restitution law (eq (5) or a constant, with c_T), like the chamber's surfaces.
///
/// The configuration names the mesh file and how to place it; the configuration crate reads
/// the file (the engine reads no files) and sets [`Part::placed`] from it with
/// [`Part::place`]. A recording carries the placed triangles, so a replay needs no file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// The part's name, as analyses report it and in their file names
    /// (`part_<name>_triangles.csv`): a name by [`sonopeen_names::check`]'s rule.
    pub name: String,
    /// The mesh file, STL (binary or ASCII) or Wavefront OBJ, as the configuration gives it
    /// (none for an Almen strip, [`Part::almen`], whose mesh is the strip's).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub mesh: String,
    /// SHA-256 of the mesh file, hexadecimal: set when the file is read; if the configuration
    /// gives one, the file must match it.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub mesh_sha256: String,
    /// The unit of the file's coordinates (metres if not given).
    #[serde(default)]
    pub unit: LengthUnit,
    /// Uniform scale applied to the file's coordinates (after the unit).
    #[serde(default = "one")]
    pub scale: f64,
    /// Rotation about the chamber's fixed x, y and z axes, in that order, degrees (after
    /// scaling).
    #[serde(default)]
    pub rotate_deg: [f64; 3],
    /// Translation, m (last).
    #[serde(default)]
    pub translate_m: [f64; 3],
    /// Its restitution law.
    pub restitution: RestitutionLaw,
    /// The part replaces the cover as the peened sample: the chamber's own cover (the
    /// cylinder's plane, or a prism's or mesh chamber's top) is removed, and the part's
    /// surface closes the chamber at the top. It must then cover the chamber's cross-section,
    /// so that no sphere can pass it (see [`crate::config::Config::validate`]).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub closes_top: bool,
    /// What the part is fixed to: the chamber (the default: a workpiece or a fixture), or
    /// the sonotrode, whose shape it then is (a tip reaching into a bore, a step, a ridge:
    /// a shaped sonotrode, issue 32). A part on the sonotrode stands on its face and moves
    /// rigidly with it, x ↦ x + s(t) ẑ with the waveform s(t) of eq (2); the recording says
    /// so (FORMAT.md, version 7).
    #[serde(default, skip_serializing_if = "Mount::is_chamber")]
    pub mount: Mount,
    /// The part is an Almen strip of SAE J442 in its holder (issue 31): its mesh is the
    /// strip's box ([`AlmenStrip::mesh`], no file), placed by `rotate_deg` and
    /// `translate_m`, its peened face the box's z = 0 side. The analyses read its arc height
    /// from the impacts on that face.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub almen: Option<AlmenStrip>,
    /// The triangles as placed: metres, chamber frame (z up from the sonotrode's mean
    /// surface).
    #[serde(skip)]
    pub placed: Arc<TriMesh>,
}

/// The Almen strips of SAE J442 (*Test Strip, Holder, and Gage for Shot Peening*): 76.2 mm
/// (3.00 in) long and 19.05 mm (0.750 in) wide, of SAE 1070 spring steel, in three
/// thicknesses: N 0.79 mm (0.031 in), A 1.29 mm (0.051 in), C 2.39 mm (0.094 in).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum AlmenStrip {
    N,
    A,
    C,
}

impl AlmenStrip {
    /// Length, m (SAE J442: 3.00 in).
    pub const LENGTH_M: f64 = 0.0762;
    /// Width, m (SAE J442: 0.750 in).
    pub const WIDTH_M: f64 = 0.01905;

    /// Thickness, m (SAE J442: N 0.031 in, A 0.051 in, C 0.094 in).
    pub fn thickness_m(self) -> f64 {
        match self {
            AlmenStrip::N => 0.79e-3,
            AlmenStrip::A => 1.29e-3,
            AlmenStrip::C => 2.39e-3,
        }
    }

    /// The letter an intensity is written with (0.20 mmA).
    pub fn letter(self) -> &'static str {
        match self {
            AlmenStrip::N => "N",
            AlmenStrip::A => "A",
            AlmenStrip::C => "C",
        }
    }

    /// The strip in its own frame: x along its length, y across, z through its thickness,
    /// [−L/2, L/2] × [−W/2, W/2] × [0, t]; its peened face is z = 0, facing −z.
    pub fn mesh(self) -> TriMesh {
        TriMesh::cuboid(
            [-0.5 * Self::LENGTH_M, -0.5 * Self::WIDTH_M, 0.0],
            [0.5 * Self::LENGTH_M, 0.5 * Self::WIDTH_M, self.thickness_m()],
        )
    }
}

/// What a part is fixed to ([`Part::mount`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mount {
    /// Static in the chamber.
    #[default]
    Chamber,
    /// On the sonotrode's face, moving with it.
    Sonotrode,
}

impl Mount {
    fn is_chamber(&self) -> bool {
        *self == Mount::Chamber
    }
}

impl Part {
    /// Whether the part moves with the sonotrode ([`Mount::Sonotrode`]).
    #[inline]
    pub fn on_sonotrode(&self) -> bool {
        self.mount == Mount::Sonotrode
    }
}

fn one() -> f64 {
    1.0
}

/// The unit of a mesh file's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum LengthUnit {
    #[serde(rename = "m")]
    #[default]
    Metre,
    #[serde(rename = "mm")]
    Millimetre,
}

impl LengthUnit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::Metre => 1.0,
            LengthUnit::Millimetre => 1e-3,
        }
    }
}

impl Part {
    /// A part from triangles already placed in the chamber, in metres (for programs that
    /// build their meshes in memory): its `mesh` names no file.
    pub fn from_placed(name: &str, placed: TriMesh, restitution: RestitutionLaw) -> Part {
        Part {
            name: name.to_string(),
            mesh: String::new(),
            mesh_sha256: String::new(),
            unit: LengthUnit::Metre,
            scale: 1.0,
            rotate_deg: [0.0; 3],
            translate_m: [0.0; 3],
            restitution,
            closes_top: false,
            mount: Mount::Chamber,
            almen: None,
            placed: Arc::new(placed),
        }
    }

    /// The file's mesh placed in the chamber: x ↦ T + R (s u x), with u the unit, s the
    /// scale and R = R_z R_y R_x the rotation (nalgebra's `Rotation3::from_euler_angles`,
    /// roll about x first).
    pub fn place(&self, file_mesh: &TriMesh) -> TriMesh {
        place(file_mesh, self.unit, self.scale, self.rotate_deg, self.translate_m)
    }

    /// A point of the chamber in the file's frame (the inverse of [`Part::place`]):
    /// x = Rᵀ (p − T) / (s u). For an Almen strip, the strip's own frame.
    pub fn unplace(&self, p: [f64; 3]) -> [f64; 3] {
        let [rx, ry, rz] = self.rotate_deg.map(f64::to_radians);
        let rotation = nalgebra::Rotation3::from_euler_angles(rx, ry, rz);
        let q = rotation.inverse() * (nalgebra::Vector3::from(p) - nalgebra::Vector3::from(self.translate_m))
            / (self.scale * self.unit.metres());
        [q[0], q[1], q[2]]
    }
}

/// A file's mesh placed in the chamber: x ↦ T + R (s u x), with u the unit, s the scale and
/// R = R_z R_y R_x the rotation by `rotate_deg` (nalgebra's `Rotation3::from_euler_angles`,
/// roll about x first), T the translation.
pub fn place(
    file_mesh: &TriMesh,
    unit: LengthUnit,
    scale: f64,
    rotate_deg: [f64; 3],
    translate_m: [f64; 3],
) -> TriMesh {
    let [rx, ry, rz] = rotate_deg.map(f64::to_radians);
    let rotation = nalgebra::Rotation3::from_euler_angles(rx, ry, rz);
    let s = scale * unit.metres();
    let t = nalgebra::Vector3::from(translate_m);
    file_mesh.mapped(|p| {
        let q = rotation * (nalgebra::Vector3::from(p) * s) + t;
        [q[0], q[1], q[2]]
    })
}
