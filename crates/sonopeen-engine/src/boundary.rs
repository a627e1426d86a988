//! The chamber's boundary as triangles: which of a prism's or mesh chamber's triangles are
//! its cover, its side wall and its floor.
//!
//! The engine meets every static triangle, a part's or the chamber's, through one index
//! ([`crate::parts::Features`]); this module only says which surface, and so which
//! restitution law and which impact kind, each of the chamber's triangles belongs to. The
//! floor is not a surface the spheres meet: the sonotrode's plane replaces it.

use crate::config::CAVITY_PLANE_TOLERANCE;
use sonopeen_geometry::TriMesh;

/// What a triangle of a chamber's cavity is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// Below the top plane and above the floor: impacts on it are side-wall impacts.
    SideWall,
    /// In the cavity's top plane, facing up: the cover (the peened sample).
    Cover,
    /// In the plane z = 0, facing down: replaced by the sonotrode.
    Floor,
}

/// Each triangle's class. A triangle is in a plane when its three vertices lie within
/// [`CAVITY_PLANE_TOLERANCE`] of the cavity's largest extent from it; it faces up (down)
/// when its outward normal has a positive (negative) z component.
pub fn classify(mesh: &TriMesh) -> Vec<Class> {
    let (lo, hi) = mesh.aabb();
    let tol = CAVITY_PLANE_TOLERANCE * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(hi[2] - lo[2]);
    let top = hi[2];
    (0..mesh.triangles.len())
        .map(|k| {
            let t = mesh.triangle(k);
            let nz = t.scaled_normal()[2];
            let all = |f: &dyn Fn(f64) -> bool| t.vertices().iter().all(|v| f(v[2]));
            if nz > 0.0 && all(&|z| (z - top).abs() <= tol) {
                Class::Cover
            } else if nz < 0.0 && all(&|z| z.abs() <= tol) {
                Class::Floor
            } else {
                Class::SideWall
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prism_has_its_top_as_cover_and_its_bottom_as_floor() {
        let m = TriMesh::prism(6, 0.04, 0.03, 0.0);
        let c = classify(&m);
        let count = |x: Class| c.iter().filter(|&&y| y == x).count();
        assert_eq!((count(Class::SideWall), count(Class::Cover), count(Class::Floor)), (12, 6, 6));
    }
}
