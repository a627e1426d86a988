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
use crate::config::Surface;
use sonopeen_geometry::sphere_triangle::{face_time_of_impact_with, point_time_of_impact, segment_time_of_impact, Triangle};
use sonopeen_geometry::vector::{norm, sub, Vec3};
use sonopeen_geometry::{Parabola, TriMesh};
use std::sync::Arc;

/// A static part: a triangle mesh in the chamber's frame, in metres, with its own
/// restitution law (eq (5) or a constant, with c_T), like the chamber's own surfaces.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// The part's name, as analyses report it.
    pub name: String,
    /// Its triangles, placed: in metres, in the chamber's frame (z up from the sonotrode's
    /// mean surface).
    pub mesh: Arc<TriMesh>,
    /// Its restitution law.
    pub restitution: Surface,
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

#[derive(Clone, Copy, Debug)]
struct Feature {
    shape: Shape,
    /// Index of the part in [`crate::config::Config::parts`].
    part: u32,
    /// A triangle of the part that holds the feature: the one reported as hit.
    triangle: u32,
    /// Bounding box, grown by the sphere radius.
    lo: Vec3,
    hi: Vec3,
}

/// All features of all parts, and their lists per cell.
#[derive(Clone, Debug, Default)]
pub(crate) struct Features {
    features: Vec<Feature>,
    /// Triangles of each part, for closest points.
    parts: Vec<Arc<TriMesh>>,
    /// `list[start[c]..start[c + 1]]` are the features cell c must test.
    start: Vec<u32>,
    list: Vec<u32>,
}

impl Features {
    /// The features of `parts`, listed in the cells of `grid` within `radius` of them.
    pub fn new(parts: &[Part], grid: &Grid, radius: f64) -> Features {
        let mut features = Vec::new();
        for (p, part) in parts.iter().enumerate() {
            let mesh = &part.mesh;
            let mut add = |shape: Shape, triangle: usize| {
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
                features.push(Feature { shape, part: p as u32, triangle: triangle as u32, lo, hi });
            };
            // A triangle holding each vertex and each edge, the first in mesh order.
            let mut vertex_owner = vec![u32::MAX; mesh.vertices.len()];
            for (k, t) in mesh.triangles.iter().enumerate() {
                let tri = mesh.triangle(k);
                add(Shape::Face(tri, tri.scaled_normal()), k);
                for &v in t {
                    if vertex_owner[v as usize] == u32::MAX {
                        vertex_owner[v as usize] = k as u32;
                    }
                }
            }
            let mut edge_owner = std::collections::HashMap::new();
            for (k, t) in mesh.triangles.iter().enumerate() {
                for e in 0..3 {
                    let (a, b) = (t[e], t[(e + 1) % 3]);
                    edge_owner.entry([a.min(b), a.max(b)]).or_insert(k);
                }
            }
            for e in mesh.edges() {
                // The lower vertex index first, so that each edge is solved one way only.
                add(Shape::Edge(mesh.vertices[e[0] as usize], mesh.vertices[e[1] as usize]), edge_owner[&e]);
            }
            for (v, &owner) in vertex_owner.iter().enumerate() {
                if owner != u32::MAX {
                    add(Shape::Vertex(mesh.vertices[v]), owner as usize);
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
        Features { features, parts: parts.iter().map(|p| p.mesh.clone()).collect(), start, list }
    }

    /// True when there are no parts.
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
        self.parts[f.part as usize].triangle(f.triangle as usize).closest_point(p)
    }

    /// The part and triangle reported for a contact with feature f.
    #[inline]
    pub fn owner(&self, f: u32) -> (u32, u32) {
        let f = &self.features[f as usize];
        (f.part, f.triangle)
    }

    /// Smallest distance from p to any part's triangles, over the features listed in `cell`
    /// (all of them when `cell` is `None`).
    pub fn distance(&self, p: Vec3, cell: Option<usize>) -> f64 {
        let mut best = f64::INFINITY;
        let mut visit = |f: u32| {
            if self.is_face(f) {
                best = best.min(norm(sub(p, self.closest_point(f, p))));
            }
        };
        match cell {
            Some(c) => self.in_cell(c).iter().for_each(|&f| visit(f)),
            None => (0..self.features.len() as u32).for_each(visit),
        }
        best
    }
}

