//! Triangle meshes: vertices shared by index, checked once on construction.

use crate::sphere_triangle::Triangle;
use crate::vector::{Vec3, cross, dot, norm, sub};
use std::collections::HashMap;
use std::fmt;

/// A triangle mesh: `triangles[k]` indexes three of `vertices`, counter-clockwise seen from
/// the side its normal points to.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// What makes a mesh unusable, naming the triangle or edge.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshError {
    /// No triangles at all.
    Empty,
    /// A coordinate is NaN or infinite.
    NotFinite { vertex: usize },
    /// A triangle names a vertex that does not exist.
    BadIndex { triangle: usize, index: u32, vertices: usize },
    /// A triangle with (nearly) no area: repeated or collinear vertices. `ratio` is its
    /// area over its longest edge squared.
    Degenerate { triangle: usize, ratio: f64 },
    /// An edge not shared by exactly two triangles (an open or non-manifold mesh).
    OpenEdge { triangle: usize, edge: [Vec3; 2], sharing: usize },
    /// Two triangles that share an edge run it the same way: the normals are inconsistent.
    Inconsistent { triangle: usize, other: usize },
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MeshError::Empty => write!(f, "the mesh has no triangles"),
            MeshError::NotFinite { vertex } => {
                write!(f, "vertex {vertex} has a coordinate that is not a finite number")
            }
            MeshError::BadIndex { triangle, index, vertices } => {
                write!(f, "triangle {triangle} names vertex {index}, but there are {vertices} vertices")
            }
            MeshError::Degenerate { triangle, ratio } => write!(
                f,
                "triangle {triangle} is degenerate: its area is {ratio:.2e} of its longest edge squared \
                 (at least {MIN_SHAPE_RATIO:e} is required; remove or merge it)"
            ),
            MeshError::OpenEdge { triangle, edge, sharing } => write!(
                f,
                "the mesh is not closed: the edge {:?}–{:?} of triangle {triangle} belongs to {sharing} triangle(s), \
                 not 2",
                edge[0], edge[1]
            ),
            MeshError::Inconsistent { triangle, other } => write!(
                f,
                "triangles {triangle} and {other} share an edge in the same direction: their normals disagree \
                 (orient all triangles the same way)"
            ),
        }
    }
}

impl std::error::Error for MeshError {}

/// Smallest accepted area / (longest edge)² of a triangle (an equilateral one has 0.433).
pub const MIN_SHAPE_RATIO: f64 = 1e-9;

impl TriMesh {
    /// A mesh, checked: finite coordinates, valid indices, no degenerate triangle.
    pub fn new(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<TriMesh, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        if let Some(vertex) = vertices.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(MeshError::NotFinite { vertex });
        }
        for (k, t) in triangles.iter().enumerate() {
            if let Some(&index) = t.iter().find(|&&i| i as usize >= vertices.len()) {
                return Err(MeshError::BadIndex { triangle: k, index, vertices: vertices.len() });
            }
        }
        let mesh = TriMesh { vertices, triangles };
        for k in 0..mesh.triangles.len() {
            let t = mesh.triangle(k);
            let [a, b, c] = t.vertices();
            let longest = [sub(b, a), sub(c, b), sub(a, c)].iter().map(|e| dot(*e, *e)).fold(0.0, f64::max);
            let ratio = if longest > 0.0 { t.area() / longest } else { 0.0 };
            if !(ratio >= MIN_SHAPE_RATIO) {
                return Err(MeshError::Degenerate { triangle: k, ratio });
            }
        }
        Ok(mesh)
    }

    /// A mesh from a triangle soup (three points per triangle, as STL stores them), with
    /// exactly equal points welded into one vertex.
    pub fn from_soup(soup: &[[Vec3; 3]]) -> Result<TriMesh, MeshError> {
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let mut vertices = Vec::new();
        let mut triangles = Vec::with_capacity(soup.len());
        for tri in soup {
            let mut t = [0u32; 3];
            for (k, p) in tri.iter().enumerate() {
                // +0.0 and −0.0 are one point.
                let key = p.map(|x| (x + 0.0).to_bits());
                t[k] = *index.entry(key).or_insert_with(|| {
                    vertices.push(*p);
                    (vertices.len() - 1) as u32
                });
            }
            triangles.push(t);
        }
        TriMesh::new(vertices, triangles)
    }

    /// Triangle k.
    #[inline]
    pub fn triangle(&self, k: usize) -> Triangle {
        let [a, b, c] = self.triangles[k];
        Triangle { a: self.vertices[a as usize], b: self.vertices[b as usize], c: self.vertices[c as usize] }
    }

    /// The distinct edges, each once as (lower index, higher index), in order of first use.
    pub fn edges(&self) -> Vec<[u32; 2]> {
        self.edge_triangles().into_iter().map(|(e, _)| e).collect()
    }

    /// The distinct edges (as [`TriMesh::edges`]), each with the triangles that hold it, in
    /// mesh order.
    pub fn edge_triangles(&self) -> Vec<([u32; 2], Vec<u32>)> {
        let mut index: HashMap<[u32; 2], usize> = HashMap::new();
        let mut out: Vec<([u32; 2], Vec<u32>)> = Vec::new();
        for (k, t) in self.triangles.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let key = [a.min(b), a.max(b)];
                let slot = *index.entry(key).or_insert_with(|| {
                    out.push((key, Vec::new()));
                    out.len() - 1
                });
                out[slot].1.push(k as u32);
            }
        }
        out
    }

    /// For each vertex, the triangles that hold it, in mesh order.
    pub fn vertex_triangles(&self) -> Vec<Vec<u32>> {
        let mut out = vec![Vec::new(); self.vertices.len()];
        for (k, t) in self.triangles.iter().enumerate() {
            for &v in t {
                out[v as usize].push(k as u32);
            }
        }
        out
    }

    /// Checks that the mesh is closed and consistently oriented: every edge belongs to
    /// exactly two triangles, which run it in opposite directions.
    pub fn check_closed(&self) -> Result<(), MeshError> {
        let mut uses: HashMap<[u32; 2], Vec<(usize, bool)>> = HashMap::new();
        for (k, t) in self.triangles.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                uses.entry([a.min(b), a.max(b)]).or_default().push((k, a < b));
            }
        }
        let mut bad: Vec<_> = uses.iter().filter(|(_, u)| u.len() != 2 || u[0].1 == u[1].1).collect();
        // Report the first in triangle order, so the message does not depend on hashing.
        bad.sort_by_key(|(_, u)| u.iter().map(|x| x.0).min());
        if let Some((edge, u)) = bad.first() {
            if u.len() != 2 {
                let edge = [self.vertices[edge[0] as usize], self.vertices[edge[1] as usize]];
                return Err(MeshError::OpenEdge { triangle: u[0].0, edge, sharing: u.len() });
            }
            return Err(MeshError::Inconsistent { triangle: u[0].0, other: u[1].0 });
        }
        Ok(())
    }

    /// The volume enclosed by a closed mesh, positive when its normals point outwards
    /// (divergence theorem: Σ a · (b × c) / 6).
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|k| {
                let t = self.triangle(k);
                dot(t.a, cross(t.b, t.c)) / 6.0
            })
            .sum()
    }

    /// Total area, m².
    pub fn area(&self) -> f64 {
        (0..self.triangles.len()).map(|k| self.triangle(k).area()).sum()
    }

    /// The axis-aligned bounding box, (lower corner, upper corner).
    pub fn aabb(&self) -> (Vec3, Vec3) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in &self.vertices {
            for a in 0..3 {
                lo[a] = lo[a].min(v[a]);
                hi[a] = hi[a].max(v[a]);
            }
        }
        (lo, hi)
    }

    /// The same mesh with every vertex mapped by `f` (a rigid motion and a uniform scale
    /// keep it valid; a reflection reverses its orientation).
    pub fn mapped(&self, f: impl Fn(Vec3) -> Vec3) -> TriMesh {
        TriMesh { vertices: self.vertices.iter().map(|&v| f(v)).collect(), triangles: self.triangles.clone() }
    }

    /// The same mesh with every triangle's orientation reversed.
    pub fn flipped(&self) -> TriMesh {
        TriMesh {
            vertices: self.vertices.clone(),
            triangles: self.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect(),
        }
    }

    /// The winding number of the mesh about p: 1 inside a closed, outward-oriented mesh, 0
    /// outside, fractional for an open one. The sum of the solid angles of the triangles seen
    /// from p over 4π, each by Van Oosterom & Strackee (IEEE Trans. Biomed. Eng. 30, 125, 1983):
    /// tan(Ω/2) = a · (b × c) / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|), with a, b, c the
    /// vertices relative to p.
    pub fn winding_number(&self, p: Vec3) -> f64 {
        let mut total = 0.0;
        for k in 0..self.triangles.len() {
            let t = self.triangle(k);
            let (a, b, c) = (sub(t.a, p), sub(t.b, p), sub(t.c, p));
            let (la, lb, lc) = (norm(a), norm(b), norm(c));
            let num = dot(a, cross(b, c));
            let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
            total += 2.0 * num.atan2(den);
        }
        total / (4.0 * std::f64::consts::PI)
    }

    /// The closed surface of the axis-aligned box [lo, hi], normals outwards: its eight
    /// corners (vertex k at lo or hi on axis a as bit a of k is 0 or 1), each face two
    /// triangles.
    pub fn cuboid(lo: Vec3, hi: Vec3) -> TriMesh {
        let vertices = (0..8)
            .map(|k| {
                [
                    if k & 1 == 0 { lo[0] } else { hi[0] },
                    if k & 2 == 0 { lo[1] } else { hi[1] },
                    if k & 4 == 0 { lo[2] } else { hi[2] },
                ]
            })
            .collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let triangles = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        TriMesh { vertices, triangles }
    }

    /// The closed surface of a right prism over a regular polygon with `sides` sides and
    /// circumradius `circumradius`, from z = 0 to z = `height`, normals outwards: vertex k
    /// of each ring at angle θ₀ + 2πk/n. Each side is two triangles; the bottom and the top
    /// are fans about the axis (their centres are vertices 2n and 2n + 1). The cross-section
    /// area is (n/2) R² sin(2π/n).
    pub fn prism(sides: u32, circumradius: f64, height: f64, theta0: f64) -> TriMesh {
        let n = sides as usize;
        let mut vertices = Vec::with_capacity(2 * n + 2);
        for z in [0.0, height] {
            for k in 0..n {
                let th = theta0 + std::f64::consts::TAU * k as f64 / n as f64;
                vertices.push([circumradius * th.cos(), circumradius * th.sin(), z]);
            }
        }
        vertices.push([0.0, 0.0, 0.0]);
        vertices.push([0.0, 0.0, height]);
        let (bottom, top) = (2 * n as u32, 2 * n as u32 + 1);
        let mut triangles = Vec::with_capacity(4 * n);
        for k in 0..n as u32 {
            let k1 = (k + 1) % n as u32;
            let (a, b, c, d) = (k, k1, n as u32 + k1, n as u32 + k);
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
            triangles.push([bottom, k1, k]);
            triangles.push([top, d, c]);
        }
        TriMesh { vertices, triangles }
    }

    /// Length of the longest edge, m.
    pub fn longest_edge(&self) -> f64 {
        self.edges()
            .iter()
            .map(|e| norm(sub(self.vertices[e[1] as usize], self.vertices[e[0] as usize])))
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube [0, 1]³, normals outwards.
    fn cube() -> TriMesh {
        let v = (0..8).map(|k| [(k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64]).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        TriMesh::new(v, t).unwrap()
    }

    #[test]
    fn a_prism_is_closed_with_the_polygon_s_area_times_its_height() {
        for n in [3u32, 6, 256] {
            let m = TriMesh::prism(n, 2.0, 3.0, 0.1);
            m.check_closed().unwrap();
            let area = 0.5 * n as f64 * 4.0 * (std::f64::consts::TAU / n as f64).sin();
            assert!((m.signed_volume() - 3.0 * area).abs() < 1e-12 * area, "{n}: {}", m.signed_volume());
            assert!((m.winding_number([0.3, -0.2, 1.0]) - 1.0).abs() < 1e-12);
            TriMesh::new(m.vertices.clone(), m.triangles.clone()).unwrap();
        }
    }

    #[test]
    fn a_cube_is_closed_with_its_volume_and_area() {
        let c = cube();
        c.check_closed().unwrap();
        assert!((c.signed_volume() - 1.0).abs() < 1e-15);
        assert!((c.flipped().signed_volume() + 1.0).abs() < 1e-15);
        assert!((c.area() - 6.0).abs() < 1e-15);
        assert_eq!(c.edges().len(), 18);
        assert!((c.winding_number([0.3, 0.5, 0.7]) - 1.0).abs() < 1e-12);
        assert!(c.winding_number([1.3, 0.5, 0.7]).abs() < 1e-12);
    }

    #[test]
    fn broken_meshes_are_named() {
        let c = cube();
        let open = TriMesh::new(c.vertices.clone(), c.triangles[1..].to_vec()).unwrap();
        assert!(matches!(open.check_closed(), Err(MeshError::OpenEdge { sharing: 1, .. })));
        let mut t = c.triangles.clone();
        t[0] = [t[0][0], t[0][2], t[0][1]];
        let bad = TriMesh::new(c.vertices.clone(), t).unwrap();
        assert!(matches!(bad.check_closed(), Err(MeshError::Inconsistent { .. })));
        let e = TriMesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], vec![[0, 1, 2]]).unwrap_err();
        assert!(matches!(e, MeshError::Degenerate { triangle: 0, .. }), "{e}");
        assert!(e.to_string().contains("triangle 0 is degenerate"));
        let e = TriMesh::new(vec![[0.0; 3]], vec![[0, 1, 2]]).unwrap_err();
        assert_eq!(e.to_string(), "triangle 0 names vertex 1, but there are 1 vertices");
        assert_eq!(TriMesh::new(vec![], vec![]).unwrap_err(), MeshError::Empty);
        let e = TriMesh::new(vec![[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]])
            .unwrap_err();
        assert_eq!(e, MeshError::NotFinite { vertex: 0 });
    }

    #[test]
    fn a_soup_is_welded() {
        let c = cube();
        let soup: Vec<[Vec3; 3]> = (0..c.triangles.len()).map(|k| c.triangle(k).vertices()).collect();
        let welded = TriMesh::from_soup(&soup).unwrap();
        assert_eq!(welded.vertices.len(), 8);
        welded.check_closed().unwrap();
    }
}
