//! Point queries on a closed mesh, bucketed by columns of the xy plane: whether a point is
//! inside, and whether it lies further than a margin from every triangle. Used to place the
//! shot in a mesh chamber and to measure the area its centres can reach.

use crate::TriMesh;
use crate::vector::{Vec3, dot, sub};

/// A mesh's triangles listed in the square columns (of side `cell`, over the xy plane) that
/// their bounding boxes overlap.
#[derive(Clone, Debug)]
pub struct ColumnIndex<'a> {
    mesh: &'a TriMesh,
    lo: [f64; 2],
    cell: f64,
    n: [usize; 2],
    buckets: Vec<Vec<u32>>,
    boxes: Vec<(Vec3, Vec3)>,
    /// The mesh's bounding box.
    bounds: (Vec3, Vec3),
}

impl<'a> ColumnIndex<'a> {
    /// The index of `mesh` with columns `cell` wide (at most 2²⁰ of them: wider ones are
    /// taken for a large mesh).
    pub fn new(mesh: &'a TriMesh, cell: f64) -> ColumnIndex<'a> {
        let (lo, hi) = mesh.aabb();
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE);
        let cell = cell.max(span / 1024.0);
        let n = [0, 1].map(|a| (((hi[a] - lo[a]) / cell).floor() as usize + 1).max(1));
        let mut buckets = vec![Vec::new(); n[0] * n[1]];
        let boxes: Vec<(Vec3, Vec3)> = (0..mesh.triangles.len())
            .map(|k| {
                let v = mesh.triangle(k).vertices();
                (
                    [0, 1, 2].map(|a| v[0][a].min(v[1][a]).min(v[2][a])),
                    [0, 1, 2].map(|a| v[0][a].max(v[1][a]).max(v[2][a])),
                )
            })
            .collect();
        let index =
            ColumnIndex { mesh, lo: [lo[0], lo[1]], cell, n, buckets: Vec::new(), boxes, bounds: (lo, hi) };
        for (k, (blo, bhi)) in index.boxes.iter().enumerate() {
            let (a, b) = (index.column_of(blo[0], blo[1]), index.column_of(bhi[0], bhi[1]));
            for y in a[1]..=b[1] {
                for x in a[0]..=b[0] {
                    buckets[y * n[0] + x].push(k as u32);
                }
            }
        }
        ColumnIndex { buckets, ..index }
    }

    fn column_of(&self, x: f64, y: f64) -> [usize; 2] {
        let c =
            |v: f64, a: usize| (((v - self.lo[a]) / self.cell).floor().max(0.0) as usize).min(self.n[a] - 1);
        [c(x, 0), c(y, 1)]
    }

    /// Whether p lies inside the closed, outward-oriented mesh: the parity of the crossings
    /// of the upward ray from p with the triangles over it. A ray that meets an edge or a
    /// vertex, where the parity is ambiguous, falls back to the winding number
    /// ([`TriMesh::winding_number`]).
    pub fn contains(&self, p: Vec3) -> bool {
        let (lo, hi) = self.bounds;
        if (0..3).any(|a| p[a] < lo[a] || p[a] > hi[a]) {
            return false;
        }
        inside(&self.crossings(p[0], p[1]), self.mesh, p)
    }

    /// The heights at which the vertical line through (x, y) crosses the mesh; None where it
    /// meets an edge or a vertex, whose parity is ambiguous.
    fn crossings(&self, x: f64, y: f64) -> Option<Vec<f64>> {
        let (lo, hi) = self.bounds;
        let mut crossings = Vec::new();
        if x < lo[0] || x > hi[0] || y < lo[1] || y > hi[1] {
            return Some(crossings);
        }
        let c = self.column_of(x, y);
        for &k in &self.buckets[c[1] * self.n[0] + c[0]] {
            let (blo, bhi) = self.boxes[k as usize];
            if x < blo[0] || x > bhi[0] || y < blo[1] || y > bhi[1] {
                continue;
            }
            let t = self.mesh.triangle(k as usize).vertices();
            let w = shadow_weights(t, x, y);
            let total = w[0] + w[1] + w[2];
            if total == 0.0 {
                continue; // a vertical triangle: the line runs along its plane or misses it
            }
            let tol = 1e-12 * total.abs();
            if w.iter().all(|v| v * total >= -tol) {
                if w.iter().any(|v| v.abs() <= tol) {
                    return None;
                }
                crossings.push((w[0] * t[0][2] + w[1] * t[1][2] + w[2] * t[2][2]) / total);
            }
        }
        Some(crossings)
    }

    /// What the vertical line through (x, y) meets, for the many points of a lattice column:
    /// its crossings with the mesh ([`ColumnIndex::contains`]), and the triangles k with
    /// `counts(k)` whose shadows come within `margin` of it.
    pub fn column(&self, x: f64, y: f64, margin: f64, counts: impl Fn(usize) -> bool) -> Column {
        let crossings = self.crossings(x, y);
        let mut near = Vec::new();
        let (a, b) = (self.column_of(x - margin, y - margin), self.column_of(x + margin, y + margin));
        for cy in a[1]..=b[1] {
            for cx in a[0]..=b[0] {
                for &k in &self.buckets[cy * self.n[0] + cx] {
                    let (blo, bhi) = self.boxes[k as usize];
                    if x >= blo[0] - margin
                        && x <= bhi[0] + margin
                        && y >= blo[1] - margin
                        && y <= bhi[1] + margin
                        && counts(k as usize)
                        && shadow_distance(self.mesh.triangle(k as usize).vertices(), x, y) <= margin
                    {
                        near.push((k, blo[2] - margin, bhi[2] + margin));
                    }
                }
            }
        }
        near.sort_unstable_by_key(|n| n.0);
        near.dedup_by_key(|n| n.0);
        // The heights where a point may come within the margin: the union of the boxes'.
        let mut spans: Vec<(f64, f64)> = near.iter().map(|&(_, lo, hi)| (lo, hi)).collect();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut risky: Vec<(f64, f64)> = Vec::new();
        for (lo, hi) in spans {
            match risky.last_mut() {
                Some(last) if lo <= last.1 => last.1 = last.1.max(hi),
                _ => risky.push((lo, hi)),
            }
        }
        Column { crossings, near, risky }
    }

    /// Whether some triangle's shadow on the xy plane holds (x, y): a vertical line there
    /// meets the mesh.
    pub fn covers(&self, x: f64, y: f64) -> bool {
        self.covers_above([x, y, f64::NEG_INFINITY])
    }

    /// Whether the upward vertical ray from p meets the mesh: some triangle's shadow holds
    /// (x, y) with the triangle above p there (its highest vertex, for a vertical one).
    pub fn covers_above(&self, p: Vec3) -> bool {
        let (x, y) = (p[0], p[1]);
        let (lo, hi) = self.bounds;
        if x < lo[0] || x > hi[0] || y < lo[1] || y > hi[1] || hi[2] < p[2] {
            return false;
        }
        let c = self.column_of(x, y);
        self.buckets[c[1] * self.n[0] + c[0]].iter().any(|&k| {
            let [a, b, c] = self.mesh.triangle(k as usize).vertices();
            let w = shadow_weights([a, b, c], x, y);
            if !(w.iter().all(|&s| s >= 0.0) || w.iter().all(|&s| s <= 0.0)) {
                return false;
            }
            let total = w[0] + w[1] + w[2];
            let z = if total == 0.0 {
                a[2].max(b[2]).max(c[2])
            } else {
                (w[0] * a[2] + w[1] * b[2] + w[2] * c[2]) / total
            };
            z > p[2]
        })
    }
}

/// The distance in the xy plane from (x, y) to a triangle's shadow on it: a lower bound of
/// the distance from any point of the vertical line through (x, y) to the triangle.
fn shadow_distance(t: [Vec3; 3], x: f64, y: f64) -> f64 {
    let w = shadow_weights(t, x, y);
    if w.iter().all(|&s| s >= 0.0) || w.iter().all(|&s| s <= 0.0) {
        return 0.0;
    }
    let segment = |u: Vec3, v: Vec3| {
        let (ex, ey) = (v[0] - u[0], v[1] - u[1]);
        let len2 = ex * ex + ey * ey;
        let s = if len2 > 0.0 { (((x - u[0]) * ex + (y - u[1]) * ey) / len2).clamp(0.0, 1.0) } else { 0.0 };
        (x - u[0] - s * ex).hypot(y - u[1] - s * ey)
    };
    segment(t[0], t[1]).min(segment(t[1], t[2])).min(segment(t[2], t[0]))
}

/// Twice the signed areas of the sub-triangles that (x, y) cuts a triangle's shadow into:
/// its barycentric coordinates there times twice the shadow's signed area (all of one sign
/// inside it).
fn shadow_weights(t: [Vec3; 3], x: f64, y: f64) -> [f64; 3] {
    let edge = |u: Vec3, v: Vec3| (v[0] - u[0]) * (y - u[1]) - (v[1] - u[1]) * (x - u[0]);
    [edge(t[1], t[2]), edge(t[2], t[0]), edge(t[0], t[1])]
}

/// Whether p lies inside the closed mesh, from the crossings of the vertical line through it:
/// their parity above p, or the winding number where the line meets an edge or a vertex or
/// passes a crossing exactly.
fn inside(crossings: &Option<Vec<f64>>, mesh: &TriMesh, p: Vec3) -> bool {
    match crossings {
        Some(list) if !list.contains(&p[2]) => list.iter().filter(|&&z| z > p[2]).count() % 2 == 1,
        _ => mesh.winding_number(p) > 0.5,
    }
}

/// A vertical line's view of a mesh ([`ColumnIndex::column`]).
#[derive(Clone, Debug)]
pub struct Column {
    crossings: Option<Vec<f64>>,
    /// Triangles near the line, with the z range of their boxes grown by the margin.
    near: Vec<(u32, f64, f64)>,
    /// The union of those z ranges, sorted.
    risky: Vec<(f64, f64)>,
}

impl Column {
    /// Whether the point of this line at height z lies inside the closed mesh: the parity of
    /// the crossings above it, or the winding number where the line meets an edge or a vertex
    /// or passes a crossing exactly.
    pub fn contains(&self, mesh: &TriMesh, p: Vec3) -> bool {
        inside(&self.crossings, mesh, p)
    }

    /// Whether the point p of this line lies inside the closed mesh, whichever way the mesh
    /// is oriented: the parity of the crossings above it, or |winding number| > ½ where the
    /// line meets an edge or a vertex or passes a crossing exactly.
    pub fn encloses(&self, mesh: &TriMesh, p: Vec3) -> bool {
        match &self.crossings {
            Some(list) if !list.contains(&p[2]) => list.iter().filter(|&&z| z > p[2]).count() % 2 == 1,
            _ => mesh.winding_number(p).abs() > 0.5,
        }
    }

    /// Whether the point p of this line lies further than the column's margin from every
    /// triangle it counted.
    pub fn clear(&self, mesh: &TriMesh, p: Vec3, margin: f64) -> bool {
        let z = p[2];
        let i = self.risky.partition_point(|r| r.1 < z);
        if self.risky.get(i).is_none_or(|r| r.0 > z) {
            return true;
        }
        self.near.iter().all(|&(k, zlo, zhi)| {
            if z < zlo || z > zhi {
                return true;
            }
            let d = sub(p, mesh.triangle(k as usize).closest_point(p));
            dot(d, d) > margin * margin
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_of_a_prism_are_inside_or_outside_as_the_winding_number_says() {
        let m = TriMesh::prism(6, 1.0, 2.0, 0.0);
        let idx = ColumnIndex::new(&m, 0.3);
        for k in 0..2000 {
            // Points on a lattice through the axis and the fan's spokes (where the ray meets
            // edges and vertices) and off it.
            let p = [
                -1.2 + 0.1 * (k % 25) as f64,
                -1.2 + 0.1 * ((k / 25) % 25) as f64,
                -0.5 + 0.25 * (k / 625) as f64,
            ];
            assert_eq!(idx.contains(p), m.winding_number(p) > 0.5, "{p:?}");
        }
        assert!(idx.column(0.0, 0.0, 0.8, |_| true).clear(&m, [0.0, 0.0, 1.0], 0.8));
        assert!(!idx.column(0.0, 0.0, 0.9, |_| true).clear(&m, [0.0, 0.0, 1.0], 0.9));
    }
}
