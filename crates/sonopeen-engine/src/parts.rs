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

use crate::boundary::{Class, classify};
use crate::cells::Grid;
use crate::event::EventKind;

use sonopeen_geometry::distance::{point_segment, segment_segment};
use sonopeen_geometry::roots::first_entry;
use sonopeen_geometry::sphere_triangle::{
    Triangle, face_time_of_impact_normals, face_unit_normal, point_time_of_impact, segment_time_of_impact,
};
use sonopeen_geometry::vector::{Vec3, cross, dot, norm, sub};
use sonopeen_geometry::{Parabola, TriMesh};
use std::sync::Arc;

pub use crate::config::part::{AlmenStrip, LengthUnit, Mount, Part, place};
pub use crate::math::hold_acceleration;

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
    /// A triangle's face, with its scaled normal (b − a) × (c − a) and its unit normal
    /// ([`face_unit_normal`], kept so that a search does not take a root per test).
    Face(Triangle, Vec3, Vec3),
    /// An edge p₀p₁, with the unit vectors u that point away from each of its static faces
    /// across it, in the face's plane and square to the edge (zero where it has no such face;
    /// [`Features::beside_edge`]).
    Edge(Vec3, Vec3, [Vec3; 2]),
    /// A vertex.
    Vertex(Vec3),
}

/// How far beside a face, in sphere radii, a flight must stay for the edge across it to be
/// skipped ([`Features::beside_edge`]).
pub const BESIDE_EDGE_RHO: f64 = 1e-4;

/// Whether (r(τ) − p₀)·u < −margin all over τ ∈ [from, end]: the parabola d(τ) is largest at
/// an end of the window or at its apex ([`Features::beside_edge`]).
#[inline]
fn stays_beside(p0: Vec3, u: Vec3, flight: &Parabola, from: f64, end: f64, margin: f64) -> bool {
    let side = |t: f64| dot(sub(flight.at(t).0, p0), u);
    let mut most = side(from).max(side(end));
    let curve = dot(flight.a, u);
    if curve < 0.0 {
        let apex = -dot(flight.v, u) / curve;
        if apex > from && apex < end {
            most = most.max(side(apex));
        }
    }
    most < -margin
}

/// For the edge p₀p₁ of triangle `tri`, the unit vector in the triangle's plane, square to
/// the edge, that points away from the triangle: minus the part of (c − p₀) square to the
/// edge, c the triangle's third vertex, normalised.
fn away_from_face(tri: Triangle, p0: Vec3, p1: Vec3) -> Vec3 {
    let c = tri.vertices().into_iter().find(|&v| v != p0 && v != p1).unwrap_or(tri.c);
    let e = sub(p1, p0);
    let w = sub(c, p0);
    let along = dot(w, e) / dot(e, e);
    let square = [w[0] - along * e[0], w[1] - along * e[1], w[2] - along * e[2]];
    let l = norm(square);
    if !(l > 0.0) {
        return [0.0; 3];
    }
    [-square[0] / l, -square[1] / l, -square[2] / l]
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

/// No face: a boundary edge, or one whose neighbour is not a face the spheres meet.
pub const NO_FACE: u32 = u32::MAX;

/// How far past the edge where its support ends a held sphere's centre goes before it is
/// released, in diameters (see [`Features::exit_time`]).
pub const RELEASE_BEYOND_SIGMA: f64 = 1e-4;

/// A face *holds* spheres (see [`crate::sim`]) when it faces up into the gas; it is
/// **level** when its three vertices lie within this many diameters of one height: a sphere
/// held on it then moves horizontally (its normal taken as ẑ exactly), and stays within this
/// of the face's plane.
pub const HOLD_FLATNESS_SIGMA: f64 = 1e-10;

/// The unit normal, into the gas, of a triangle that holds spheres (None if it faces down or
/// sideways): ẑ exactly for a level face, n̂ = (b − a) × (c − a) / |…| times `gas_side`
/// (+1 for a part, whose gas is outside; −1 for a chamber's cavity) otherwise. The engine and
/// a replay compute it the same way, so that a held sphere's plane and acceleration agree to
/// the bit.
pub fn hold_normal(tri: &Triangle, gas_side: f64, sigma: f64) -> Option<Vec3> {
    let n2 = tri.scaled_normal();
    if !(gas_side * n2[2] > 0.0) {
        return None;
    }
    let [a, b, c] = tri.vertices();
    if a[2].max(b[2]).max(c[2]) - a[2].min(b[2]).min(c[2]) <= HOLD_FLATNESS_SIGMA * sigma {
        return Some([0.0, 0.0, 1.0]);
    }
    let n = tri.normal();
    Some([gas_side * n[0], gas_side * n[1], gas_side * n[2]])
}

/// The point of triangle `tri` of a part on the sonotrode, when the sonotrode is at height s,
/// closest to p: the triangle is at its place plus s ẑ, so q = c(p − s ẑ) + s ẑ with c the
/// closest point at its place. The engine and a replay compute it this way, to the bit.
#[inline]
pub fn mounted_closest_point(tri: &Triangle, p: Vec3, s: f64) -> Vec3 {
    let q = tri.closest_point([p[0], p[1], p[2] - s]);
    [q[0], q[1], q[2] + s]
}

/// ρ + A, grown by a hair so that round-off never puts a touching centre out of reach.
#[inline]
fn reach(radius: f64, stroke: f64) -> f64 {
    (radius + stroke) * (1.0 + 1e-9)
}

/// A centre p's signed distance D to the plane of face `tri` (normal n2 = (b − a) × (c − a))
/// at its place, and the half-width c = A |n̂_z| of the slab about ρ within which the moving
/// face can be touched (grown by a hair of ρ + A, for round-off).
#[inline]
fn face_slab(tri: &Triangle, n2: Vec3, p: Vec3, stroke: f64, radius: f64) -> (f64, f64) {
    let l = norm(n2);
    let d = dot(n2, sub(p, tri.a)) / l;
    (d, stroke * (n2[2] / l).abs() + 1e-9 * (radius + stroke))
}

/// A feature, laid out for the parts' search (`Simulation::part_time`): its shape comes
/// first and fills the first two cache lines of the record (a face's is 128 bytes), so that a
/// time of impact reads those two lines only; what the search needs besides, whether it is
/// a face and whether it moves, its cell lists carry ([`Listed`]).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Feature {
    shape: Shape,
    /// For a face that holds spheres, the faces across its edges a → b, b → c, c → a (as
    /// feature indices; [`NO_FACE`] where none).
    across: [u32; 3],
    /// For a face that holds spheres, its unit normal into the gas ([`hold_normal`]).
    holds: Option<Vec3>,
    /// What an impact on it is: [`EventKind::Part`] or, for the chamber's triangles, the
    /// side wall or the cover.
    kind: EventKind,
    /// Index of the part in [`crate::config::Config::parts`], or [`CHAMBER`].
    part: u32,
    /// A triangle of the part that holds the feature: the one reported as hit.
    triangle: u32,
    /// Bounding box, grown by the sphere radius (and for a part on the sonotrode, by its
    /// stroke A as well: the box holds every centre that can touch it at any phase).
    lo: Vec3,
    hi: Vec3,
    /// Whether it is a part on the sonotrode's, at x + s(t) ẑ ([`crate::config::Mount`]).
    moving: bool,
}

/// A feature of a part on the sonotrode whose points all lie within this many diameters of
/// the face (z = 0) is the part's foot, covered by the plate it stands on: no sphere can
/// reach it, and it is left out.
pub const FOOT_SIGMA: f64 = 1e-9;

/// All features of all parts and of the chamber's walls, and their lists per cell.
#[derive(Clone, Debug, Default)]
pub(crate) struct Features {
    features: Vec<Feature>,
    /// Triangles of each part, for closest points.
    parts: Vec<Arc<TriMesh>>,
    /// The chamber's cavity, for closest points.
    chamber: Option<Arc<TriMesh>>,
    /// `listed[start[c]..start[c + 1]]` are the features cell c must test, each with its
    /// grown box: a search reads the boxes of its cell in sequence, not from the features
    /// (256 bytes each, the box at their end).
    start: Vec<u32>,
    listed: Vec<Listed>,
    /// `blocks[block_start[c]..block_start[c + 1]]` bound cell c's list [`LIST_BLOCK`]
    /// entries at a time, in its order: a search skips the entries of a block whose box its
    /// flight's box misses without reading them ([`Features::blocks_in_cell`]).
    block_start: Vec<u32>,
    blocks: Vec<SearchBox>,
}

/// Entries of a cell's feature list bounded by one box ([`Features::blocks_in_cell`]). A
/// cell near a part lists hundreds of features, and the features next to each other in a
/// list are next to each other on the mesh (faces, edges and vertices each in the mesh's
/// order), so most blocks lie wholly outside a flight's box, and 8 entries (256 bytes) are
/// skipped on one test of 32 bytes.
pub(crate) const LIST_BLOCK: usize = 8;

/// A feature as a cell lists it for a search: its grown box in single precision, rounded
/// outwards (so that it holds the double-precision one: a box test on it can only let
/// through more features, never fewer, and each is then solved exactly), its index, and
/// whether it is a face and whether it moves with the sonotrode. 32 bytes, two to a cache
/// line: a search near a part streams hundreds of them, and reads a feature's own record
/// only for those whose box its flight's box meets.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(crate) struct Listed {
    lo: [f32; 3],
    pub f: u32,
    hi: [f32; 3],
    flags: u32,
}

/// [`Listed::flags`]: the feature moves with the sonotrode.
const LISTED_MOVING: u32 = 1;
/// [`Listed::flags`]: the feature is a face.
const LISTED_FACE: u32 = 2;

/// The largest f32 at or below x.
#[inline(always)]
fn f32_down(x: f64) -> f32 {
    let y = x as f32;
    if f64::from(y) > x { y.next_down() } else { y }
}

/// The smallest f32 at or above x.
#[inline(always)]
fn f32_up(x: f64) -> f32 {
    let y = x as f32;
    if f64::from(y) < x { y.next_up() } else { y }
}

/// A box in single precision that holds a double-precision one ([`SearchBox::around`]), to
/// test against the cell lists' boxes.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub(crate) struct SearchBox {
    lo: [f32; 4],
    hi: [f32; 4],
}

impl SearchBox {
    /// The box [lo, hi] rounded outwards to single precision (the fourth lanes are unused).
    #[inline(always)]
    pub fn around(lo: Vec3, hi: Vec3) -> SearchBox {
        let (lo, hi) = (lo.map(f32_down), hi.map(f32_up));
        SearchBox { lo: [lo[0], lo[1], lo[2], 0.0], hi: [hi[0], hi[1], hi[2], 0.0] }
    }

    /// The smallest box that holds each of the entries' boxes (exact: a minimum or maximum
    /// of single-precision numbers rounds nothing).
    fn bounding(entries: &[Listed]) -> SearchBox {
        let mut b = SearchBox { lo: [f32::INFINITY; 4], hi: [f32::NEG_INFINITY; 4] };
        for e in entries {
            for a in 0..3 {
                b.lo[a] = b.lo[a].min(e.lo[a]);
                b.hi[a] = b.hi[a].max(e.hi[a]);
            }
        }
        b.lo[3] = 0.0;
        b.hi[3] = 0.0;
        b
    }

    /// Whether the two boxes meet (one SSE comparison of both corners, as
    /// [`Listed::meets`]). A block's box holds each of its entries' boxes, so where an
    /// entry's box meets `other`, so does its block's.
    #[inline(always)]
    pub fn meets(&self, other: &SearchBox) -> bool {
        // SAFETY: both arrays hold 4 floats.
        unsafe { corners_meet(self.lo.as_ptr(), self.hi.as_ptr(), other) }
    }
}

/// Whether the box with corners `lo` and `hi` meets `b`, their first three lanes compared at
/// once (one SSE comparison of both corners) and the fourth ignored.
///
/// # Safety
/// `lo` and `hi` must each point to 16 readable bytes.
#[inline(always)]
unsafe fn corners_meet(lo: *const f32, hi: *const f32, b: &SearchBox) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_and_ps, _mm_cmple_ps, _mm_load_ps, _mm_loadu_ps, _mm_movemask_ps};
        // SAFETY: SSE is part of x86-64; the caller gives 16 readable bytes at `lo` and at
        // `hi`, and `b`'s arrays are 16-byte aligned.
        unsafe {
            let below = _mm_cmple_ps(_mm_loadu_ps(lo), _mm_load_ps(b.hi.as_ptr()));
            let above = _mm_cmple_ps(_mm_load_ps(b.lo.as_ptr()), _mm_loadu_ps(hi));
            _mm_movemask_ps(_mm_and_ps(below, above)) & 7 == 7
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    // SAFETY: the caller gives at least 3 readable floats at `lo` and at `hi`.
    unsafe {
        (0..3).all(|a| *lo.add(a) <= b.hi[a] && b.lo[a] <= *hi.add(a))
    }
}

impl Listed {
    fn new(f: u32, feature: &Feature) -> Listed {
        let face = matches!(feature.shape, Shape::Face(..));
        Listed {
            lo: feature.lo.map(f32_down),
            hi: feature.hi.map(f32_up),
            f,
            flags: if feature.moving { LISTED_MOVING } else { 0 } | if face { LISTED_FACE } else { 0 },
        }
    }

    /// Whether the feature's box meets `b`: it does wherever the double-precision boxes
    /// meet. The six comparisons are made at once, with one branch on their outcome: a cell
    /// lists hundreds of features, most of which a flight misses on one axis or another, in
    /// no order a predictor learns (a test axis by axis mispredicted twice as often).
    #[inline(always)]
    pub fn meets(&self, b: &SearchBox) -> bool {
        // SAFETY: `lo` with `f` after it, and `hi` with `flags`, are 16 readable bytes each
        // (repr(C)); the fourth lanes, the index and flags read as floats, are masked out.
        unsafe { corners_meet(self.lo.as_ptr(), self.hi.as_ptr(), b) }
    }

    /// Whether the feature belongs to a part on the sonotrode ([`Features::is_moving`]).
    #[inline(always)]
    pub fn moving(&self) -> bool {
        self.flags & LISTED_MOVING != 0
    }

    /// Whether the feature is a face ([`Features::is_face`]).
    #[inline(always)]
    pub fn face(&self) -> bool {
        self.flags & LISTED_FACE != 0
    }
}

impl Features {
    /// The features of `parts` and of the chamber's `cavity` (a prism's or mesh chamber's,
    /// less its floor, and less its cover if a part replaces it), listed in the cells of `grid` within `radius` of them. Only the
    /// features a sphere can touch are kept: every face, and the edges and vertices that
    /// stand out into the gas (see [`FLAT_EDGE`]).
    ///
    /// A part on the sonotrode moves by ±`stroke` (the sonotrode's amplitude): its boxes are
    /// grown by that too, and its foot on the face ([`FOOT_SIGMA`]) is left out. None of its
    /// faces holds spheres (the face under a held sphere would have to move with it).
    pub fn new(
        parts: &[Part],
        cavity: Option<&Arc<TriMesh>>,
        cover_replaced: bool,
        grid: &Grid,
        radius: f64,
        stroke: f64,
    ) -> Features {
        let mut features = Vec::new();
        let meshes = parts
            .iter()
            .enumerate()
            .map(|(p, part)| (p as u32, &part.placed))
            .chain(cavity.map(|c| (CHAMBER, c)));
        for (p, mesh) in meshes {
            let moving = p != CHAMBER && parts[p as usize].on_sonotrode();
            let foot = |points: &[Vec3]| moving && points.iter().all(|q| q[2] <= FOOT_SIGMA * 2.0 * radius);
            // The gas lies outside a part and inside the cavity.
            let (gas_side, classes) = if p == CHAMBER { (-1.0, classify(mesh)) } else { (1.0, Vec::new()) };
            let kind_of = |k: usize| match classes.get(k) {
                None => Some(EventKind::Part),
                Some(Class::SideWall) => Some(EventKind::SideWall),
                // A part that replaces the cover removes the cavity's.
                Some(Class::Cover) => (!cover_replaced).then_some(EventKind::Cover),
                Some(Class::Floor) => None,
            };
            let make = |shape: Shape, triangle: usize, kind: EventKind| {
                let points: &[Vec3] = match &shape {
                    Shape::Face(t, ..) => &[t.a, t.b, t.c],
                    Shape::Edge(a, b, _) => &[*a, *b],
                    Shape::Vertex(v) => std::slice::from_ref(v),
                };
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                // Grown by a hair more than ρ, so that round-off never drops a feature that a
                // centre at exactly ρ touches (and by the stroke on the sonotrode).
                let grow = radius * (1.0 + 1e-9) + if moving { stroke * (1.0 + 1e-9) } else { 0.0 };
                for q in points {
                    for a in 0..3 {
                        lo[a] = lo[a].min(q[a] - grow);
                        hi[a] = hi[a].max(q[a] + grow);
                    }
                }
                Feature {
                    shape,
                    kind,
                    part: p,
                    triangle: triangle as u32,
                    lo,
                    hi,
                    across: [NO_FACE; 3],
                    holds: None,
                    moving,
                }
            };
            let mut face_of = vec![NO_FACE; mesh.triangles.len()];
            for k in 0..mesh.triangles.len() {
                if let Some(kind) = kind_of(k) {
                    let tri = mesh.triangle(k);
                    if foot(&tri.vertices()) {
                        continue;
                    }
                    face_of[k] = features.len() as u32;
                    let holds = if moving { None } else { hold_normal(&tri, gas_side, 2.0 * radius) };
                    features.push(Feature {
                        holds,
                        ..make(
                            Shape::Face(tri, tri.scaled_normal(), face_unit_normal(tri.scaled_normal())),
                            k,
                            kind,
                        )
                    });
                }
            }
            // The faces across each edge of a holding face, for spheres moving off it.
            for (e, around) in mesh.edge_triangles() {
                if around.len() != 2 {
                    continue;
                }
                for (me, other) in [(around[0], around[1]), (around[1], around[0])] {
                    let f = face_of[me as usize];
                    if f == NO_FACE || features[f as usize].holds.is_none() {
                        continue;
                    }
                    let t = mesh.triangles[me as usize];
                    let slot = (0..3).find(|&k| {
                        let (a, b) = (t[k], t[(k + 1) % 3]);
                        [a.min(b), a.max(b)] == e
                    });
                    if let Some(k) = slot {
                        features[f as usize].across[k] = face_of[other as usize];
                    }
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
                if foot(&[p0, p1]) {
                    continue;
                }
                if let Some(&owner) = around.iter().find(|&&t| kind_of(t as usize).is_some()) {
                    // Away from each face across the edge, for a static edge between at most
                    // two faces that are features themselves.
                    let mut beyond = [[0.0; 3]; 2];
                    if !moving && around.len() <= 2 {
                        for (slot, &t) in around.iter().enumerate() {
                            if face_of[t as usize] != NO_FACE {
                                beyond[slot] = away_from_face(mesh.triangle(t as usize), p0, p1);
                            }
                        }
                    }
                    // The lower vertex index first, so that each edge is solved one way only.
                    features.push(make(
                        Shape::Edge(p0, p1, beyond),
                        owner as usize,
                        kind_of(owner as usize).expect("not the floor"),
                    ));
                }
            }
            for (v, around) in mesh.vertex_triangles().iter().enumerate() {
                if !vertex_kept[v] || foot(&[mesh.vertices[v]]) {
                    continue;
                }
                if let Some(&owner) = around.iter().find(|&&t| kind_of(t as usize).is_some()) {
                    features.push(make(
                        Shape::Vertex(mesh.vertices[v]),
                        owner as usize,
                        kind_of(owner as usize).expect("not the floor"),
                    ));
                }
            }
        }
        // Count, then fill, the per-cell lists (compressed rows).
        let cells = (grid.n[0] * grid.n[1] * grid.n[2]) as usize;
        let range = |f: &Feature| {
            let mut r = [[0i32; 2]; 3];
            for a in 0..3 {
                let c = |x: f64| {
                    (((x - grid.origin[a]) / grid.width[a]).floor().clamp(-1.0, grid.n[a] as f64)) as i32
                };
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
        let mut listed = vec![Listed { lo: [0.0; 3], f: 0, hi: [0.0; 3], flags: 0 }; start[cells] as usize];
        for (k, f) in features.iter().enumerate() {
            each(f, &mut |c| {
                listed[fill[c] as usize] = Listed::new(k as u32, f);
                fill[c] += 1;
            });
        }
        let mut block_start = vec![0u32; cells + 1];
        let mut blocks = Vec::new();
        for c in 0..cells {
            let entries = &listed[start[c] as usize..start[c + 1] as usize];
            blocks.extend(entries.chunks(LIST_BLOCK).map(SearchBox::bounding));
            block_start[c + 1] = blocks.len() as u32;
        }
        Features {
            features,
            parts: parts.iter().map(|p| p.placed.clone()).collect(),
            chamber: cavity.cloned(),
            start,
            listed,
            block_start,
            blocks,
        }
    }

    /// True when there are no static triangles (no parts, an analytic chamber).
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.features.is_empty()
    }

    /// The features that a sphere whose centre is in `cell` must test.
    #[inline(always)]
    pub fn in_cell(&self, cell: usize) -> impl Iterator<Item = u32> + '_ {
        self.listed_in_cell(cell).iter().map(|l| l.f)
    }

    /// The boxes of cell `cell`'s list, [`LIST_BLOCK`] entries at a time: block b bounds
    /// `listed_in_cell(cell)[b * LIST_BLOCK..]`, up to LIST_BLOCK of them.
    #[inline(always)]
    pub fn blocks_in_cell(&self, cell: usize) -> &[SearchBox] {
        &self.blocks[self.block_start[cell] as usize..self.block_start[cell + 1] as usize]
    }

    /// [`Features::in_cell`], with each feature's grown box.
    #[inline(always)]
    pub fn listed_in_cell(&self, cell: usize) -> &[Listed] {
        &self.listed[self.start[cell] as usize..self.start[cell + 1] as usize]
    }

    /// Time since the flight's start at which a sphere of radius ρ first touches feature f,
    /// within [0, t_max]; `f64::INFINITY` if not.
    #[inline]
    pub fn time_of_impact(&self, f: u32, flight: &Parabola, radius: f64, t_max: f64) -> f64 {
        match &self.features[f as usize].shape {
            Shape::Face(tri, n2, n) => face_time_of_impact_normals(tri, *n2, *n, flight, radius, t_max),
            Shape::Edge(a, b, _) => segment_time_of_impact(*a, *b, flight, radius, t_max),
            Shape::Vertex(p) => point_time_of_impact(*p, flight, radius, t_max),
        }
    }

    /// Asks for the two cache lines of feature f's record that hold its shape, which its
    /// time of impact reads ([`Feature`]'s layout). Reads nothing.
    #[inline(always)]
    pub fn prefetch(&self, f: u32) {
        let record = self.features.as_ptr().wrapping_add(f as usize);
        crate::prefetch::prefetch_ptr(record);
        crate::prefetch::prefetch_ptr(record.cast::<u8>().wrapping_add(64));
    }

    /// Whether a sphere of radius ρ whose centre stays within `slack` of the segment ab can
    /// touch feature f: false when the edge or vertex lies further than ρ + slack from the
    /// segment. Faces always may (their quadratic is cheaper than the test).
    #[inline]
    pub fn may_touch(&self, f: u32, a: Vec3, b: Vec3, reach: f64) -> bool {
        match &self.features[f as usize].shape {
            Shape::Face(..) => true,
            Shape::Edge(p, q, _) => segment_segment(a, b, *p, *q) <= reach,
            Shape::Vertex(p) => point_segment(*p, a, b) <= reach,
        }
    }

    /// Whether a free flight over τ ∈ [from, end] stays beside one of edge f's faces all
    /// along: on the face's side of the edge by more than [`BESIDE_EDGE_RHO`] ρ, that is
    /// (r(τ) − p₀)·u < −δ for one of its vectors u ([`Shape::Edge`]). Then the edge is never
    /// the first contact in the window, and its quartic can be skipped (false for faces and
    /// vertices).
    ///
    /// Why: at any instant at which the centre r lies within ρ of the edge's interior point
    /// q and (r − q)·u ≤ −δ, moving from q into the face by s decreases |r − q + s u|² =
    /// ρ² + 2 s (r − q)·u + s², to at most ρ² − δ² at s = δ. The centre is then nearer than
    /// ρ − δ²/(2ρ) to the face: the sphere already overlaps the surface, which it did not at
    /// the window's start, so the surface was touched strictly earlier, and by one of the
    /// features the cell lists (the lists hold every feature within ρ of a centre in the
    /// cell, and the kept features' distance is the surface's). With δ = 10⁻⁴ ρ the earlier
    /// contact leads by 5 × 10⁻⁹ ρ over the closing speed, far beyond the rounding of either
    /// time, so the first contact found, its time and its feature, are those found with the
    /// edge solved.
    ///
    /// d(τ) = (r(τ) − p₀)·u = d₀ + (v·u) τ + ½ (a·u) τ² is a parabola: its largest value over
    /// the window is at an end or at its apex.
    #[inline]
    pub fn beside_edge(&self, f: u32, flight: &Parabola, from: f64, end: f64, radius: f64) -> bool {
        let Shape::Edge(p0, _, beyond) = &self.features[f as usize].shape else { return false };
        let margin = BESIDE_EDGE_RHO * radius;
        beyond.iter().any(|u| *u != [0.0; 3] && stays_beside(*p0, *u, flight, from, end, margin))
    }

    /// Whether feature f belongs to a part on the sonotrode, and moves with it.
    #[inline(always)]
    pub fn is_moving(&self, f: u32) -> bool {
        self.features[f as usize].moving
    }

    /// Whether a centre at p may touch feature f of a part on the sonotrode at some phase of
    /// its stroke ±A, the feature at its place plus s ẑ with |s| ≤ A: for a face, whose
    /// plane moves along its normal n̂ by at most c = A |n̂_z|, the centre's distance D to its
    /// plane at its place must lie within c of ρ (a slab, [`Features::reach_entry`]); for an
    /// edge or a vertex, the centre must lie within ρ + A of it.
    #[inline]
    pub fn within_reach(&self, f: u32, p: Vec3, radius: f64, stroke: f64) -> bool {
        match self.features[f as usize].shape {
            Shape::Face(tri, n2, _) => {
                let (d, c) = face_slab(&tri, n2, p, stroke, radius);
                (d.abs() - radius).abs() <= c
            }
            Shape::Edge(a, b, _) => point_segment(p, a, b) <= reach(radius, stroke),
            Shape::Vertex(q) => norm(sub(p, q)) <= reach(radius, stroke),
        }
    }

    /// For a centre on `flight` out of reach of feature f of a part on the sonotrode
    /// ([`Features::within_reach`]), the first τ ∈ [0, t_max] at which it comes within it;
    /// `f64::INFINITY` if not:
    /// - a face: the first time D(τ) = D₀ + (n̂·v) τ + ½ (n̂·a) τ² reaches the slab
    ///   ρ − c ≤ |D| ≤ ρ + c from outside it (from beyond ρ + c on its side, or from within
    ///   ρ − c on either side), each a quadratic's first entry;
    /// - an edge: the first time the centre comes within ρ + A of the segment, its
    ///   cylinder's quartic or either end's;
    /// - a vertex: within ρ + A of the point.
    pub fn reach_entry(&self, f: u32, flight: &Parabola, radius: f64, stroke: f64, t_max: f64) -> f64 {
        let grown = reach(radius, stroke);
        let t = match self.features[f as usize].shape {
            Shape::Face(tri, n2, _) => {
                let (d0, c) = face_slab(&tri, n2, flight.r, stroke, radius);
                let n = {
                    let l = norm(n2);
                    [n2[0] / l, n2[1] / l, n2[2] / l]
                };
                let (d1, d2) = (dot(n, flight.v), 0.5 * dot(n, flight.a));
                let side = if d0 >= 0.0 { 1.0 } else { -1.0 };
                if side * d0 > radius + c {
                    first_entry(side * d0 - (radius + c), side * d1, side * d2)
                } else {
                    // Within ρ − c of the plane: out through either side's ρ − c.
                    let out = |s: f64| first_entry((radius - c) - s * d0, -s * d1, -s * d2);
                    out(1.0).min(out(-1.0))
                }
            }
            Shape::Edge(a, b, _) => segment_time_of_impact(a, b, flight, grown, t_max)
                .min(point_time_of_impact(a, flight, grown, t_max))
                .min(point_time_of_impact(b, flight, grown, t_max)),
            Shape::Vertex(q) => point_time_of_impact(q, flight, grown, t_max),
        };
        if t <= t_max { t } else { f64::INFINITY }
    }

    /// Whether feature f is a face (sliding spheres test faces only: a face's distance
    /// already accounts for its edges and vertices).
    #[inline]
    pub fn is_face(&self, f: u32) -> bool {
        matches!(self.features[f as usize].shape, Shape::Face(..))
    }

    /// For a face that holds spheres, its unit normal into the gas ([`hold_normal`]).
    #[inline]
    pub fn hold_normal(&self, f: u32) -> Option<Vec3> {
        self.features[f as usize].holds
    }

    /// For a sphere held on face f (its normal m, [`Features::hold_normal`]) whose centre
    /// moves in the plane σ/2 above it, p(τ) = r + v τ + ½ a τ² from its time stamp: the first
    /// τ ≥ 0 at which the centre leaves the face's prism (its shadow along m), and through
    /// which edge (0: a → b, 1: b → c, 2: c → a). Each edge's s(τ) = ((b − a) × (p(τ) − a))·m
    /// = |b − a| × (distance inside) is a quadratic in τ, of the sign of the opposite vertex
    /// inside. Across an edge to a face that goes on holding ([`Features::continues`]) the
    /// centre leaves where s = 0; over an edge where the support ends, once it is
    /// [`RELEASE_BEYOND_SIGMA`] σ past it: a centre released right above the edge would touch
    /// it with no normal speed while gravity pulls it in, a contact at one instant that never
    /// resolves, where a hair past it the sphere falls onto the edge and rolls off it in a few
    /// bounces.
    pub fn exit_time(&self, f: u32, flight: &Parabola, sigma: f64) -> (f64, u32) {
        let Shape::Face(tri, ..) = self.features[f as usize].shape else { return (f64::INFINITY, 0) };
        let Some(m) = self.features[f as usize].holds else { return (f64::INFINITY, 0) };
        let v = tri.vertices();
        let mut best = (f64::INFINITY, 0);
        for k in 0..3 {
            let (a, b, c) = (v[k], v[(k + 1) % 3], v[(k + 2) % 3]);
            let e = sub(b, a);
            let side = dot(cross(e, sub(c, a)), m).signum();
            let s0 = side * dot(cross(e, sub(flight.r, a)), m);
            let s1 = side * dot(cross(e, flight.v), m);
            let s2 = side * 0.5 * dot(cross(e, flight.a), m);
            let beyond =
                if self.continues(f, k as u32, sigma).is_some() { 0.0 } else { RELEASE_BEYOND_SIGMA * sigma };
            let tau = first_entry(s0 + beyond * norm(e), s1, s2);
            if tau < best.0 {
                best = (tau, k as u32);
            }
        }
        best
    }

    /// The face across edge k of holding face f, if a sphere held on f goes on over it: it
    /// holds spheres with the very same normal (to the bit: the held sphere's plane and
    /// acceleration stay those it was captured with), and its far vertex lies within
    /// [`HOLD_FLATNESS_SIGMA`] σ of f's plane.
    pub fn continues(&self, f: u32, k: u32, sigma: f64) -> Option<u32> {
        let here = &self.features[f as usize];
        let next = here.across[k as usize];
        if next == NO_FACE || here.holds.is_none() || self.features[next as usize].holds != here.holds {
            return None;
        }
        let (Shape::Face(t0, ..), Shape::Face(t1, ..)) = (here.shape, self.features[next as usize].shape)
        else {
            return None;
        };
        let m = here.holds.expect("checked above");
        t1.vertices()
            .iter()
            .all(|v| dot(sub(*v, t0.a), m).abs() <= HOLD_FLATNESS_SIGMA * sigma)
            .then_some(next)
    }

    /// The face listed in `cell` with normal m ([`Features::hold_normal`]) under a centre p
    /// held on it: whose plane lies σ/2 from p (within [`HOLD_FLATNESS_SIGMA`] σ) and whose
    /// prism along m holds it. For a resumed run, whose keyframe names the face the sphere was
    /// captured on but not the coplanar one it has since moved over.
    pub fn support_under(&self, p: Vec3, m: Vec3, cell: usize, radius: f64) -> Option<u32> {
        self.in_cell(cell).find(|&f| {
            let Shape::Face(tri, n2, _) = self.features[f as usize].shape else { return false };
            self.features[f as usize].holds == Some(m)
                && (dot(sub(p, tri.a), m) - radius).abs() <= HOLD_FLATNESS_SIGMA * 2.0 * radius
                && tri.projects_inside(p, n2)
        })
    }

    /// Whether every point of feature f lies within `tol` of the plane through face
    /// `face` with unit normal m: a sphere held on that plane only ever touches such a
    /// feature tangentially, from above it.
    pub fn in_plane(&self, f: u32, face: u32, m: Vec3, tol: f64) -> bool {
        let Shape::Face(base, ..) = self.features[face as usize].shape else { return false };
        let near = |p: &Vec3| dot(sub(*p, base.a), m).abs() <= tol;
        match &self.features[f as usize].shape {
            Shape::Face(t, ..) => t.vertices().iter().all(near),
            Shape::Edge(a, b, _) => near(a) && near(b),
            Shape::Vertex(v) => near(v),
        }
    }

    /// The face feature of part `part`'s (or the chamber's) triangle, if it is one.
    pub fn face_of(&self, part: u32, triangle: u32) -> Option<u32> {
        self.features
            .iter()
            .position(|f| matches!(f.shape, Shape::Face(..)) && f.part == part && f.triangle == triangle)
            .map(|k| k as u32)
    }

    /// The point of feature f's triangle closest to p.
    #[inline]
    pub fn closest_point(&self, f: u32, p: Vec3) -> Vec3 {
        let f = &self.features[f as usize];
        let mesh = if f.part == CHAMBER {
            self.chamber.as_ref().expect("chamber features come with the cavity")
        } else {
            &self.parts[f.part as usize]
        };
        mesh.triangle(f.triangle as usize).closest_point(p)
    }

    /// The point of feature f's triangle closest to p when the sonotrode is at height s: for a
    /// part on the sonotrode, [`mounted_closest_point`]; for a static one, s plays no part.
    #[inline]
    pub fn closest_point_at(&self, f: u32, p: Vec3, s: f64) -> Vec3 {
        let feature = &self.features[f as usize];
        if !feature.moving {
            return self.closest_point(f, p);
        }
        mounted_closest_point(&self.parts[feature.part as usize].triangle(feature.triangle as usize), p, s)
    }

    /// The kind of impact, the part (or [`CHAMBER`]) and the triangle reported for a
    /// contact with feature f.
    #[inline]
    pub fn owner(&self, f: u32) -> (EventKind, u32, u32) {
        let f = &self.features[f as usize];
        (f.kind, f.part, f.triangle)
    }

    /// The face listed in `cell` nearest to p: its distance, the feature, and p minus the
    /// face's closest point (`None` when the cell lists no face). With `sonotrode` = Some(s)
    /// the faces of parts on the sonotrode count too, the sonotrode at height s; with `None`
    /// they do not (a sphere sliding on the side wall is out of their reach: validation
    /// keeps them a diameter from it).
    pub fn nearest_face(&self, p: Vec3, cell: usize, sonotrode: Option<f64>) -> Option<(f64, u32, Vec3)> {
        let mut best: Option<(f64, u32, Vec3)> = None;
        for f in self.in_cell(cell) {
            if !self.is_face(f) {
                continue;
            }
            let q = match (self.is_moving(f), sonotrode) {
                (false, _) => self.closest_point(f, p),
                (true, Some(s)) => self.closest_point_at(f, p, s),
                (true, None) => continue,
            };
            let d = sub(p, q);
            let dist = norm(d);
            if best.is_none_or(|b| dist < b.0) {
                best = Some((dist, f, d));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha12Rng;
    use sonopeen_geometry::sphere_triangle::face_time_of_impact;

    /// The skip of [`Features::beside_edge`] against its claim, on a roof of two triangles
    /// bent by 3° along the edge p₀p₁ (as the pin's facets are): over random flights under
    /// gravity, started clear of the roof, every flight that the test lets skip the edge
    /// either never touches the edge, or touches another of the roof's features strictly
    /// earlier (its faces, its other edges, its vertices).
    #[test]
    fn an_edge_passed_beside_a_face_is_never_the_first_contact() {
        let radius = 1.5e-3;
        let (p0, p1) = ([0.0, 0.0, 0.0], [0.0, 2e-3, 0.0]);
        let bend = 3f64.to_radians();
        let a = Triangle { a: p0, b: p1, c: [1e-3, 1e-3, -1e-3 * bend.sin()] };
        let b = Triangle { a: p1, b: p0, c: [-1e-3, 1e-3, -1e-3 * bend.sin()] };
        let (ua, ub) = (away_from_face(a, p0, p1), away_from_face(b, p0, p1));
        // u lies in the face's plane, square to the edge, pointing away from the face.
        for (u, t) in [(ua, a), (ub, b)] {
            assert!((norm(u) - 1.0).abs() < 1e-12 && dot(u, sub(p1, p0)).abs() < 1e-15);
            assert!(dot(u, t.scaled_normal()).abs() < 1e-15 && dot(u, sub(t.c, p0)) < 0.0);
        }
        let others = |flight: &Parabola, t_max: f64| {
            let mut first = face_time_of_impact(&a, flight, radius, t_max)
                .min(face_time_of_impact(&b, flight, radius, t_max));
            for (q0, q1) in [(a.b, a.c), (a.c, a.a), (b.b, b.c), (b.c, b.a)] {
                first = first.min(segment_time_of_impact(q0, q1, flight, radius, t_max));
            }
            for q in [p0, p1, a.c, b.c] {
                first = first.min(point_time_of_impact(q, flight, radius, t_max));
            }
            first
        };
        let mut rng = ChaCha12Rng::seed_from_u64(7);
        let (mut skipped, mut skipped_touching) = (0, 0);
        for _ in 0..200_000 {
            let r =
                [rng.random_range(-4e-3..4e-3), rng.random_range(-3e-3..5e-3), rng.random_range(-1e-3..4e-3)];
            let v = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            let flight = Parabola { r, v, a: [0.0, 0.0, -9.81] };
            let t_max = rng.random_range(0.0..8e-3);
            // Started clear of the roof.
            if [a, b].iter().any(|t| norm(sub(r, t.closest_point(r))) <= radius) {
                continue;
            }
            let margin = BESIDE_EDGE_RHO * radius;
            if !(stays_beside(p0, ua, &flight, 0.0, t_max, margin)
                || stays_beside(p0, ub, &flight, 0.0, t_max, margin))
            {
                continue;
            }
            skipped += 1;
            let edge = segment_time_of_impact(p0, p1, &flight, radius, t_max);
            if edge <= t_max {
                skipped_touching += 1;
                let first = others(&flight, t_max);
                assert!(first < edge, "edge at {edge} s, the roof's other features at {first} s: {flight:?}");
            }
        }
        // The test means something: many flights skip the edge, and some of them reach it.
        assert!(skipped > 10_000 && skipped_touching > 100, "{skipped} skipped, {skipped_touching} touching");
    }
}
