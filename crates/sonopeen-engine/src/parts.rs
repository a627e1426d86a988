//! Parts: static triangle meshes placed in the chamber (the workpieces being peened), and
//! the index that lets a sphere test only the triangles near it.
//!
//! A mesh is split into its distinct *features*: faces, edges and vertices, each tested
//! once however many triangles share it ([`sonopeen_geometry::sphere_triangle`] gives
//! each its exact time of impact). Every feature is listed in each cell of the neighbour
//! grid that its bounding box, grown by the sphere radius, reaches: a sphere's centre can
//! only come within σ/2 of a feature from such a cell, so a sphere tests only the
//! features of its own cell, over the time until it leaves it, and those of each cell it
//! enters.

use crate::cells::Grid;
use crate::boundary::{classify, Class};
use crate::config::Surface;
use crate::event::EventKind;
use sonopeen_geometry::sphere_triangle::{face_time_of_impact_with, point_time_of_impact, segment_time_of_impact, Triangle};
use sonopeen_geometry::distance::{point_segment, segment_segment};
use sonopeen_geometry::vector::{dot, norm, sub, Vec3};
use sonopeen_geometry::{Parabola, TriMesh};
use serde::{Deserialize, Serialize};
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
    /// The part's name, as analyses report it.
    pub name: String,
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
    /// Rotation about the chamber's fixed x, y and z axes, in that order, degrees (after
    /// scaling).
    #[serde(default)]
    pub rotate_deg: [f64; 3],
    /// Translation, m (last).
    #[serde(default)]
    pub translate_m: [f64; 3],
    /// Its restitution law.
    pub restitution: Surface,
    /// The triangles as placed: metres, chamber frame (z up from the sonotrode's mean
    /// surface).
    #[serde(skip)]
    pub placed: Arc<TriMesh>,
}

fn one() -> f64 {
    1.0
}

/// The unit of a mesh file's coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LengthUnit {
    #[serde(rename = "m")]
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
    pub fn from_placed(name: &str, placed: TriMesh, restitution: Surface) -> Part {
        Part {
            name: name.to_string(),
            mesh: String::new(),
            mesh_sha256: String::new(),
            unit: LengthUnit::Metre,
            scale: 1.0,
            rotate_deg: [0.0; 3],
            translate_m: [0.0; 3],
            restitution,
            placed: Arc::new(placed),
        }
    }

    /// The file's mesh placed in the chamber: x ↦ T + R (s u x), with u the unit, s the
    /// scale and R = R_z R_y R_x the rotation (nalgebra's `Rotation3::from_euler_angles`,
    /// roll about x first).
    pub fn place(&self, file_mesh: &TriMesh) -> TriMesh {
        place(file_mesh, self.unit, self.scale, self.rotate_deg, self.translate_m)
    }
}

/// A file's mesh placed in the chamber: x ↦ T + R (s u x), with u the unit, s the scale and
/// R = R_z R_y R_x the rotation by `rotate_deg` (nalgebra's `Rotation3::from_euler_angles`,
/// roll about x first), T the translation.
pub fn place(file_mesh: &TriMesh, unit: LengthUnit, scale: f64, rotate_deg: [f64; 3], translate_m: [f64; 3]) -> TriMesh {
    let [rx, ry, rz] = rotate_deg.map(f64::to_radians);
    let rotation = nalgebra::Rotation3::from_euler_angles(rx, ry, rz);
    let s = scale * unit.metres();
    let t = nalgebra::Vector3::from(translate_m);
    file_mesh.mapped(|p| {
        let q = rotation * (nalgebra::Vector3::from(p) * s) + t;
        [q[0], q[1], q[2]]
    })
}

/// Whether the edge p₀p₁ shared by the two triangles `around` stands out into the gas (on
/// the side `gas_side` × each triangle's normal): the far vertex of the second triangle lies
/// behind the first one's plane, seen from the gas, by more than [`FLAT_EDGE`].
fn stands_out(mesh: &TriMesh, around: &[u32], p0: Vec3, p1: Vec3, gas_side: f64) -> bool {
    let (a, b) = (mesh.triangle(around[0] as usize), mesh.triangle(around[1] as usize));
    let far = b.vertices().into_iter().find(|&v| v != p0 && v != p1).unwrap_or(b.c);
    let n = a.normal();
    let d = sub(far, p0);
    gas_side * dot(n, d) < -FLAT_EDGE * norm(d)
}

/// What one feature is.
#[derive(Clone, Copy, Debug)]
enum Shape {
    /// A triangle's face, with its scaled normal (b − a) × (c − a).
    Face(Triangle, Vec3),
    /// An edge p₀p₁.
    Edge(Vec3, Vec3),
    /// A vertex.
    Vertex(Vec3),
}

/// The owner of the chamber's own triangles (a prism's or a mesh chamber's walls and cover),
/// in place of a part index.
pub const CHAMBER: u32 = u32::MAX;

/// An edge whose two triangles bend by less than this (the sine of the angle between the
/// one's normal and the other's far vertex) is flat. A flat or concave edge, seen from the
/// gas, can never be the closest point of the surface to a centre, and a vertex all of
/// whose edges are flat or concave neither (near it the gas is an intersection of half
/// spaces, whose boundary is nearest on a face): they are left out. Treating a convex edge
/// bent by θ < 10⁻⁶ as flat lets a sphere sink into it by at most ρ θ²/8 < 10⁻¹³ ρ.
const FLAT_EDGE: f64 = 1e-6;

#[derive(Clone, Copy, Debug)]
struct Feature {
    shape: Shape,
    /// What an impact on it is: [`EventKind::Part`] or, for the chamber's triangles, the
    /// side wall or the cover.
    kind: EventKind,
    /// Index of the part in [`crate::config::Config::parts`], or [`CHAMBER`].
    part: u32,
    /// A triangle of the part that holds the feature: the one reported as hit.
    triangle: u32,
    /// Bounding box, grown by the sphere radius.
    lo: Vec3,
    hi: Vec3,
}

/// All features of all parts and of the chamber's walls, and their lists per cell.
#[derive(Clone, Debug, Default)]
pub(crate) struct Features {
    features: Vec<Feature>,
    /// Triangles of each part, for closest points.
    parts: Vec<Arc<TriMesh>>,
    /// The chamber's cavity, for closest points.
    chamber: Option<Arc<TriMesh>>,
    /// `list[start[c]..start[c + 1]]` are the features cell c must test.
    start: Vec<u32>,
    list: Vec<u32>,
}

impl Features {
    /// The features of `parts` and of the chamber's `cavity` (a prism's or mesh chamber's,
    /// less its floor), listed in the cells of `grid` within `radius` of them. Only the
    /// features a sphere can touch are kept: every face, and the edges and vertices that
    /// stand out into the gas (see [`FLAT_EDGE`]).
    pub fn new(parts: &[Part], cavity: Option<&Arc<TriMesh>>, grid: &Grid, radius: f64) -> Features {
        let mut features = Vec::new();
        let meshes = parts.iter().enumerate().map(|(p, part)| (p as u32, &part.placed)).chain(cavity.map(|c| (CHAMBER, c)));
        for (p, mesh) in meshes {
            // The gas lies outside a part and inside the cavity.
            let (gas_side, classes) = if p == CHAMBER { (-1.0, classify(mesh)) } else { (1.0, Vec::new()) };
            let kind_of = |k: usize| match classes.get(k) {
                None => Some(EventKind::Part),
                Some(Class::SideWall) => Some(EventKind::SideWall),
                Some(Class::Cover) => Some(EventKind::Cover),
                Some(Class::Floor) => None,
            };
            let mut add = |shape: Shape, triangle: usize, kind: EventKind| {
                let points: &[Vec3] = match &shape {
                    Shape::Face(t, _) => &[t.a, t.b, t.c],
                    Shape::Edge(a, b) => &[*a, *b],
                    Shape::Vertex(v) => std::slice::from_ref(v),
                };
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                // Grown by a hair more than ρ, so that round-off never drops a feature that a
                // centre at exactly ρ touches.
                let grow = radius * (1.0 + 1e-9);
                for q in points {
                    for a in 0..3 {
                        lo[a] = lo[a].min(q[a] - grow);
                        hi[a] = hi[a].max(q[a] + grow);
                    }
                }
                features.push(Feature { shape, kind, part: p, triangle: triangle as u32, lo, hi });
            };
            for k in 0..mesh.triangles.len() {
                if let Some(kind) = kind_of(k) {
                    let tri = mesh.triangle(k);
                    add(Shape::Face(tri, tri.scaled_normal()), k, kind);
                }
            }
            // Each edge and vertex is reported as hit on the first triangle that holds it
            // (and is not the floor).
            let mut vertex_kept = vec![false; mesh.vertices.len()];
            for (e, around) in mesh.edge_triangles() {
                let (p0, p1) = (mesh.vertices[e[0] as usize], mesh.vertices[e[1] as usize]);
                if around.len() == 2 && !stands_out(mesh, &around, p0, p1, gas_side) {
                    continue;
                }
                vertex_kept[e[0] as usize] = true;
                vertex_kept[e[1] as usize] = true;
                if let Some(&owner) = around.iter().find(|&&t| kind_of(t as usize).is_some()) {
                    // The lower vertex index first, so that each edge is solved one way only.
                    add(Shape::Edge(p0, p1), owner as usize, kind_of(owner as usize).expect("not the floor"));
                }
            }
            for (v, around) in mesh.vertex_triangles().iter().enumerate() {
                if !vertex_kept[v] {
                    continue;
                }
                if let Some(&owner) = around.iter().find(|&&t| kind_of(t as usize).is_some()) {
                    add(Shape::Vertex(mesh.vertices[v]), owner as usize, kind_of(owner as usize).expect("not the floor"));
                }
            }
        }
        // Count, then fill, the per-cell lists (compressed rows).
        let cells = (grid.n[0] * grid.n[1] * grid.n[2]) as usize;
        let range = |f: &Feature| {
            let mut r = [[0i32; 2]; 3];
            for a in 0..3 {
                let c = |x: f64| (((x - grid.origin[a]) / grid.width[a]).floor().clamp(-1.0, grid.n[a] as f64)) as i32;
                r[a] = [c(f.lo[a]).max(0), c(f.hi[a]).min(grid.n[a] - 1)];
            }
            r
        };
        let mut count = vec![0u32; cells + 1];
        let each = |f: &Feature, visit: &mut dyn FnMut(usize)| {
            let r = range(f);
            for z in r[2][0]..=r[2][1] {
                for y in r[1][0]..=r[1][1] {
                    for x in r[0][0]..=r[0][1] {
                        visit(grid.linear(x, y, z));
                    }
                }
            }
        };
        for f in &features {
            each(f, &mut |c| count[c + 1] += 1);
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let start = count.clone();
        let mut fill = count;
        let mut list = vec![0u32; start[cells] as usize];
        for (k, f) in features.iter().enumerate() {
            each(f, &mut |c| {
                list[fill[c] as usize] = k as u32;
                fill[c] += 1;
            });
        }
        Features { features, parts: parts.iter().map(|p| p.placed.clone()).collect(), chamber: cavity.cloned(), start, list }
    }

    /// True when there are no static triangles (no parts, an analytic chamber).
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.features.is_empty()
    }

    /// The features that a sphere whose centre is in `cell` must test.
    #[inline(always)]
    pub fn in_cell(&self, cell: usize) -> &[u32] {
        &self.list[self.start[cell] as usize..self.start[cell + 1] as usize]
    }

    /// Whether feature f's grown box meets the box [lo, hi] that a centre sweeps.
    #[inline(always)]
    pub fn near(&self, f: u32, lo: Vec3, hi: Vec3) -> bool {
        let f = &self.features[f as usize];
        (0..3).all(|a| f.lo[a] <= hi[a] && lo[a] <= f.hi[a])
    }

    /// Time since the flight's start at which a sphere of radius ρ first touches feature f,
    /// within [0, t_max]; `f64::INFINITY` if not.
    #[inline]
    pub fn time_of_impact(&self, f: u32, flight: &Parabola, radius: f64, t_max: f64) -> f64 {
        match self.features[f as usize].shape {
            Shape::Face(tri, n2) => face_time_of_impact_with(&tri, n2, flight, radius, t_max),
            Shape::Edge(a, b) => segment_time_of_impact(a, b, flight, radius, t_max),
            Shape::Vertex(p) => point_time_of_impact(p, flight, radius, t_max),
        }
    }

    /// Whether a sphere of radius ρ whose centre stays within `slack` of the segment ab can
    /// touch feature f: false when the edge or vertex lies further than ρ + slack from the
    /// segment. Faces always may (their quadratic is cheaper than the test).
    #[inline]
    pub fn may_touch(&self, f: u32, a: Vec3, b: Vec3, reach: f64) -> bool {
        match self.features[f as usize].shape {
            Shape::Face(..) => true,
            Shape::Edge(p, q) => segment_segment(a, b, p, q) <= reach,
            Shape::Vertex(p) => point_segment(p, a, b) <= reach,
        }
    }

    /// Whether feature f is a face (sliding spheres test faces only: a face's distance
    /// already accounts for its edges and vertices).
    #[inline]
    pub fn is_face(&self, f: u32) -> bool {
        matches!(self.features[f as usize].shape, Shape::Face(..))
    }

    /// The point of feature f's triangle closest to p.
    #[inline]
    pub fn closest_point(&self, f: u32, p: Vec3) -> Vec3 {
        let f = &self.features[f as usize];
        let mesh = if f.part == CHAMBER { self.chamber.as_ref().expect("chamber features come with the cavity") } else { &self.parts[f.part as usize] };
        mesh.triangle(f.triangle as usize).closest_point(p)
    }

    /// The kind of impact, the part (or [`CHAMBER`]) and the triangle reported for a
    /// contact with feature f.
    #[inline]
    pub fn owner(&self, f: u32) -> (EventKind, u32, u32) {
        let f = &self.features[f as usize];
        (f.kind, f.part, f.triangle)
    }

    /// The face listed in `cell` nearest to p: its distance, the feature, and p minus the
    /// face's closest point (`None` when the cell lists no face).
    pub fn nearest_face(&self, p: Vec3, cell: usize) -> Option<(f64, u32, Vec3)> {
        let mut best: Option<(f64, u32, Vec3)> = None;
        for &f in self.in_cell(cell) {
            if self.is_face(f) {
                let d = sub(p, self.closest_point(f, p));
                let dist = norm(d);
                if best.is_none_or(|b| dist < b.0) {
                    best = Some((dist, f, d));
                }
            }
        }
        best
    }
}

