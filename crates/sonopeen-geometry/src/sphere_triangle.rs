//! A sphere against a triangle: its face, its three edges and its three vertices.
//!
//! A sphere of radius ρ touches a triangle when its centre comes within ρ of the triangle's
//! closest point. That point lies on the face, on an edge or at a vertex, so the first
//! contact is the earliest of three kinds of gap, each solved exactly along the flight
//! r(τ) = r + v τ + ½ a τ² (a = −g ẑ):
//!
//! - **face**, a quadratic: ±n · (r(τ) − p₀) − ρ, valid where the centre projects inside the
//!   (closed) triangle;
//! - **edge** p₀p₁ with e = p₁ − p₀, a quartic: |(r(τ) − p₀) × e|² − ρ² |e|², valid where the
//!   centre projects onto the segment, 0 ≤ (r(τ) − p₀) · e ≤ |e|²;
//! - **vertex** p, a quartic: |r(τ) − p|² − ρ², always valid.
//!
//! A candidate of any kind is a moment at which the sphere touches a point of the triangle,
//! and the first contact is one of them; so the earliest valid candidate is the first
//! contact. Round-off that rejects a face candidate at an edge is caught by the edge, and an
//! edge candidate at a vertex by the vertex: the three overlap at the boundaries.

use crate::parabola::Parabola;
use crate::roots::{Quartic, entries, first_entry};
use crate::vector::{Vec3, cross, dot, norm, scale, sub};

/// A triangle with vertices a, b, c; its normal (b − a) × (c − a) follows the right hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub a: Vec3,
    pub b: Vec3,
    pub c: Vec3,
}

impl Triangle {
    /// (b − a) × (c − a): twice the area times the unit normal.
    #[inline]
    pub fn scaled_normal(&self) -> Vec3 {
        cross(sub(self.b, self.a), sub(self.c, self.a))
    }

    /// The unit normal.
    pub fn normal(&self) -> Vec3 {
        let n = self.scaled_normal();
        scale(n, 1.0 / norm(n))
    }

    /// The area, m².
    pub fn area(&self) -> f64 {
        0.5 * norm(self.scaled_normal())
    }

    /// The vertices in order.
    pub fn vertices(&self) -> [Vec3; 3] {
        [self.a, self.b, self.c]
    }

    /// The point of the triangle closest to p (Ericson, *Real-Time Collision Detection*
    /// §5.1.5: p's Voronoi region among the vertices, edges and face, by barycentric
    /// coordinates).
    pub fn closest_point(&self, p: Vec3) -> Vec3 {
        let (a, b, c) = (self.a, self.b, self.c);
        let ab = sub(b, a);
        let ac = sub(c, a);
        let ap = sub(p, a);
        let d1 = dot(ab, ap);
        let d2 = dot(ac, ap);
        if d1 <= 0.0 && d2 <= 0.0 {
            return a;
        }
        let bp = sub(p, b);
        let d3 = dot(ab, bp);
        let d4 = dot(ac, bp);
        if d3 >= 0.0 && d4 <= d3 {
            return b;
        }
        let vc = d1 * d4 - d3 * d2;
        if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            let v = d1 / (d1 - d3);
            return along(a, ab, v);
        }
        let cp = sub(p, c);
        let d5 = dot(ab, cp);
        let d6 = dot(ac, cp);
        if d6 >= 0.0 && d5 <= d6 {
            return c;
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            let w = d2 / (d2 - d6);
            return along(a, ac, w);
        }
        let va = d3 * d6 - d5 * d4;
        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            return along(b, sub(c, b), w);
        }
        let denom = 1.0 / (va + vb + vc);
        let v = vb * denom;
        let w = vc * denom;
        [a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w]
    }

    /// The barycentric coordinates (λ_a, λ_b, λ_c) of the projection of q on the
    /// triangle's plane: λ_a = ((b − q) × (c − q)) · n / |n|², and cyclically, with
    /// n = [`Triangle::scaled_normal`].
    pub fn barycentric(&self, q: Vec3) -> [f64; 3] {
        let n = self.scaled_normal();
        let nn = dot(n, n);
        let [a, b, c] = self.vertices();
        [(b, c), (c, a), (a, b)].map(|(u, v)| dot(cross(sub(u, q), sub(v, q)), n) / nn)
    }

    /// Whether p projects inside the closed triangle, given n = [`Triangle::scaled_normal`].
    #[inline]
    pub fn projects_inside(&self, p: Vec3, n: Vec3) -> bool {
        let [a, b, c] = self.vertices();
        dot(cross(sub(b, a), sub(p, a)), n) >= 0.0
            && dot(cross(sub(c, b), sub(p, b)), n) >= 0.0
            && dot(cross(sub(a, c), sub(p, c)), n) >= 0.0
    }
}

#[inline(always)]
fn along(a: Vec3, d: Vec3, s: f64) -> Vec3 {
    [a[0] + d[0] * s, a[1] + d[1] * s, a[2] + d[2] * s]
}

/// First time τ ∈ [0, t_max] at which a sphere of radius ρ touches the face of `tri`, from
/// either side: with h(τ) = n̂ · (r(τ) − a) = h₀ + (n̂ · v) τ + ½ (n̂ · a_g) τ², the gap on the
/// side s = ±1, s h(τ) − ρ, is a quadratic solved by [`first_entry`]; the contact counts
/// where the centre is on that side (s h > 0) and projects inside the triangle. A sphere that passes the
/// plane beside the triangle and comes back from the other side is caught by that side's gap.
pub fn face_time_of_impact(tri: &Triangle, flight: &Parabola, radius: f64, t_max: f64) -> f64 {
    face_time_of_impact_with(tri, tri.scaled_normal(), flight, radius, t_max)
}

/// [`face_time_of_impact`] with the triangle's scaled normal (b − a) × (c − a) given, as a
/// mesh keeps it.
#[inline]
pub fn face_time_of_impact_with(tri: &Triangle, n2: Vec3, flight: &Parabola, radius: f64, t_max: f64) -> f64 {
    face_time_of_impact_normals(tri, n2, face_unit_normal(n2), flight, radius, t_max)
}

/// The unit normal n̂ = n / |n| of a face with scaled normal n, as
/// [`face_time_of_impact_with`] computes it: a mesh that keeps it
/// ([`face_time_of_impact_normals`]) gets the same bits.
#[inline]
pub fn face_unit_normal(n2: Vec3) -> Vec3 {
    scale(n2, 1.0 / norm(n2))
}

/// [`face_time_of_impact_with`] with the face's unit normal n̂ ([`face_unit_normal`]) given
/// too: the same contact to the bit, without a square root and a division per test.
#[inline]
pub fn face_time_of_impact_normals(
    tri: &Triangle,
    n2: Vec3,
    n: Vec3,
    flight: &Parabola,
    radius: f64,
    t_max: f64,
) -> f64 {
    let h0 = dot(n, sub(flight.r, tri.a));
    let h1 = dot(n, flight.v);
    let h2 = 0.5 * dot(flight.a, n);
    let mut best = f64::INFINITY;
    for s in [1.0, -1.0] {
        let t = first_entry(s * h0 - radius, s * h1, s * h2);
        if t <= t_max && t < best {
            // Valid on the side the centre is on (a centre behind the plane "overlaps" the
            // front gap without touching the face) and over the triangle.
            let r = flight.at(t).0;
            if s * dot(n, sub(r, tri.a)) > 0.0 && tri.projects_inside(r, n2) {
                best = t;
            }
        }
    }
    best
}

/// The quartic |d(τ)|² − ρ² with d(τ) = d₀ + v τ + ½ a τ², the centre's flight relative to a
/// point:
///
/// (|d₀|² − ρ²) + 2 d₀·v τ + (|v|² + d₀·a) τ² + (v·a) τ³ + ¼ |a|² τ⁴.
#[inline]
pub fn point_gap(d0: Vec3, v: Vec3, acc: Vec3, radius: f64) -> Quartic {
    [
        dot(d0, d0) - radius * radius,
        2.0 * dot(d0, v),
        dot(v, v) + dot(d0, acc),
        dot(v, acc),
        0.25 * dot(acc, acc),
    ]
}

/// First time τ ∈ [0, t_max] at which a sphere of radius ρ touches the point p: the first
/// entry of the quartic |r(τ) − p|² − ρ².
pub fn point_time_of_impact(p: Vec3, flight: &Parabola, radius: f64, t_max: f64) -> f64 {
    let f = point_gap(sub(flight.r, p), flight.v, flight.acceleration(), radius);
    entries(&f, t_max, |_| true)
}

/// First time τ ∈ [0, t_max] at which a sphere of radius ρ touches the segment p₀p₁ away
/// from its ends: with e = p₁ − p₀ and w(τ) = (r(τ) − p₀) × e = A + B τ + C τ² (A = d₀ × e,
/// B = v × e, C = ½ a × e), the quartic
///
/// |w|² − ρ²|e|² = (|A|² − ρ²|e|²) + 2 A·B τ + (|B|² + 2 A·C) τ² + 2 B·C τ³ + |C|² τ⁴,
///
/// at its first entry where the centre projects onto the segment.
pub fn segment_time_of_impact(p0: Vec3, p1: Vec3, flight: &Parabola, radius: f64, t_max: f64) -> f64 {
    let e = sub(p1, p0);
    let ee = dot(e, e);
    let d0 = sub(flight.r, p0);
    let acc = flight.acceleration();
    let a = cross(d0, e);
    let b = cross(flight.v, e);
    let c = scale(cross(acc, e), 0.5);
    let f = [
        dot(a, a) - radius * radius * ee,
        2.0 * dot(a, b),
        dot(b, b) + 2.0 * dot(a, c),
        2.0 * dot(b, c),
        dot(c, c),
    ];
    entries(&f, t_max, |t| {
        let s = dot(sub(flight.at(t).0, p0), e);
        (0.0..=ee).contains(&s)
    })
}

/// First time τ ∈ [0, t_max] at which a sphere of radius ρ on `flight` touches `tri`
/// anywhere: the earliest of its face, edges and vertices.
pub fn time_of_impact(tri: &Triangle, flight: &Parabola, radius: f64, t_max: f64) -> f64 {
    let [a, b, c] = tri.vertices();
    let mut best = face_time_of_impact(tri, flight, radius, t_max);
    for (p, q) in [(a, b), (b, c), (c, a)] {
        best = best.min(segment_time_of_impact(p, q, flight, radius, t_max.min(best)));
    }
    for p in [a, b, c] {
        best = best.min(point_time_of_impact(p, flight, radius, t_max.min(best)));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vector::unit;
    use rand::{RngExt, SeedableRng};

    const G: f64 = 9.81;
    const RHO: f64 = 0.0015;

    /// A flat triangle at height h, large enough to hit in its middle.
    fn floor(h: f64) -> Triangle {
        Triangle { a: [-1.0, -1.0, h], b: [1.0, -1.0, h], c: [0.0, 1.0, h] }
    }

    #[test]
    fn closest_point_regions() {
        let t = Triangle { a: [0.0, 0.0, 0.0], b: [1.0, 0.0, 0.0], c: [0.0, 1.0, 0.0] };
        let p = t.closest_point([0.2, 0.2, 1.0]);
        assert!((p[0] - 0.2).abs() < 1e-15 && (p[1] - 0.2).abs() < 1e-15 && p[2] == 0.0);
        assert_eq!(t.closest_point([-1.0, -1.0, 0.5]), [0.0, 0.0, 0.0]);
        assert_eq!(t.closest_point([0.5, -2.0, 0.0]), [0.5, 0.0, 0.0]);
        let p = t.closest_point([1.0, 1.0, 0.0]);
        assert!((p[0] - 0.5).abs() < 1e-15 && (p[1] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn a_drop_onto_a_tilted_face_lands_where_and_when_the_parabola_says() {
        // A plane through the origin tilted by 30° about x; a sphere dropped from rest above
        // the middle of a large triangle on it. Contact when the centre's height above the
        // plane along n̂ equals ρ: n̂·r(τ) = ρ with n̂ = (0, −sin θ, cos θ), so
        // cos θ (z₀ − ½ g τ²) − sin θ y₀ = ρ.
        let th = 30f64.to_radians();
        let (s, c) = th.sin_cos();
        let tilt = |p: Vec3| [p[0], p[1] * c, p[1] * s];
        let tri =
            Triangle { a: tilt([-0.1, -0.1, 0.0]), b: tilt([0.1, -0.1, 0.0]), c: tilt([0.0, 0.1, 0.0]) };
        let n = tri.normal();
        assert!((n[1] + s).abs() < 1e-15 && (n[2] - c).abs() < 1e-15);
        let (y0, z0) = (0.01, 0.05);
        let flight = Parabola::falling([0.0, y0, z0], [0.0; 3], G);
        let t = time_of_impact(&tri, &flight, RHO, 10.0);
        let exact = (2.0 * (z0 - (RHO + s * y0) / c) / G).sqrt();
        assert!((t - exact).abs() < 1e-14, "{t} vs {exact}");
        // The centre is then exactly ρ above the plane, over the contact point.
        let (r, v) = flight.at(t);
        let foot = tri.closest_point(r);
        assert!((norm(sub(r, foot)) - RHO).abs() < 1e-15);
        // Speed at contact √(2 g Δz), and the elastic bounce v′ = v − 2 (v·n̂) n̂ leaves
        // at the angle of reflection: 2θ from the vertical.
        let speed = (2.0 * G * (z0 - r[2])).sqrt();
        assert!((norm(v) - speed).abs() < 1e-12);
        let out = sub(v, scale(n, 2.0 * dot(v, n)));
        let angle = (out[2] / norm(out)).acos();
        assert!((angle - 2.0 * th).abs() < 1e-12, "{angle}");
    }

    #[test]
    fn an_edge_hit_comes_at_the_exact_time_and_along_the_perpendicular() {
        // A sphere flying horizontally at speed u (no gravity) along y toward the edge x ∈
        // [−1, 1], y = 0, z = 0 of a triangle lying in y < 0... seen edge-on: its centre at
        // height h < ρ above the edge's line meets the edge when √(y² + h²) = ρ.
        let tri = Triangle { a: [-1.0, 0.0, 0.0], b: [1.0, 0.0, 0.0], c: [0.0, -1.0, -1.0] };
        let (h, y0, u) = (0.001, 0.01, 2.0);
        let flight = Parabola::falling([0.2, y0, h], [0.0, -u, 0.0], 0.0);
        let t = time_of_impact(&tri, &flight, RHO, 1.0);
        let exact = (y0 - (RHO * RHO - h * h).sqrt()) / u;
        assert!((t - exact).abs() < 1e-15, "{t} vs {exact}");
        let (r, _) = flight.at(t);
        let foot = tri.closest_point(r);
        assert!((foot[0] - 0.2).abs() < 1e-15 && foot[1].abs() < 1e-15 && foot[2].abs() < 1e-15, "{foot:?}");
        // The contact normal points from the edge to the centre: (0, y, h)/ρ.
        let n = unit(sub(r, foot));
        assert!((n[2] - h / RHO).abs() < 1e-12);
    }

    #[test]
    fn a_vertex_hit_under_gravity_is_exact() {
        // Dropped from rest above a vertex pointing up, offset horizontally by δ < ρ: contact
        // when the centre is √(ρ² − δ²) above the tip.
        let tip = [0.0, 0.0, 0.0];
        let tri = Triangle { a: tip, b: [0.05, -0.05, -0.1], c: [-0.05, -0.05, -0.1] };
        let (delta, z0) = (0.001, 0.02);
        let flight = Parabola::falling([delta, 0.0, z0], [0.0; 3], G);
        let t = time_of_impact(&tri, &flight, RHO, 1.0);
        let exact = (2.0 * (z0 - (RHO * RHO - delta * delta).sqrt()) / G).sqrt();
        assert!((t - exact).abs() < 1e-13, "{t} vs {exact}");
        assert_eq!(tri.closest_point(flight.at(t).0), tip);
    }

    #[test]
    fn a_sphere_behind_a_face_does_not_touch_it() {
        // 1 cm under a horizontal triangle, thrown up to an apex 5 mm below it: its front gap
        // h − ρ is negative throughout, but it never touches the face.
        let tri = floor(0.0);
        let flight = Parabola::falling([0.0, 0.0, -0.01], [0.0, 0.0, (2.0 * G * 0.005f64).sqrt()], G);
        assert_eq!(time_of_impact(&tri, &flight, RHO, 10.0), f64::INFINITY);
        // Thrown harder, it hits the underside, ρ below the plane.
        let flight = Parabola { v: [0.0, 0.0, 1.0], ..flight };
        let t = time_of_impact(&tri, &flight, RHO, 10.0);
        assert!((flight.at(t).0[2] + RHO).abs() < 1e-15);
    }

    #[test]
    fn a_sphere_passing_beside_the_face_and_coming_back_behind_is_caught() {
        // Thrown up past a horizontal triangle (beside it), it falls back onto its top.
        let tri = Triangle { a: [0.0, -0.01, 0.0], b: [0.02, -0.01, 0.0], c: [0.01, 0.01, 0.0] };
        // Starts below the plane at x = −0.01, moving +x and up; lands on top near x = 0.01.
        let (u, w) = (0.1, 1.0);
        let flight = Parabola::falling([-0.01, 0.0, -0.01], [u, 0.0, w], G);
        let t = face_time_of_impact(&tri, &flight, RHO, 10.0);
        assert!(t.is_finite());
        let (r, v) = flight.at(t);
        assert!(v[2] < 0.0 && (r[2] - RHO).abs() < 1e-15, "{r:?} {v:?}");
    }

    /// The gap to the triangle, sampled: distance to the closest point minus ρ.
    fn gap(tri: &Triangle, flight: &Parabola, t: f64) -> f64 {
        let r = flight.at(t).0;
        norm(sub(r, tri.closest_point(r))) - RHO
    }

    #[test]
    fn no_contact_is_missed_or_invented() {
        // Random triangles and flights near them: every contact found is a true touch (gap
        // ≈ 0 there, no overlap before it), and where none is found, a fine sampling finds
        // no overlap in the window either.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut found = 0;
        for _ in 0..20_000 {
            let mut p = || {
                [
                    rng.random_range(-0.004..0.004),
                    rng.random_range(-0.004..0.004),
                    rng.random_range(-0.004..0.004),
                ]
            };
            let tri = Triangle { a: p(), b: p(), c: p() };
            if tri.area() < 1e-7 {
                continue;
            }
            let r = p().map(|x| 2.0 * x);
            let v = p().map(|x| 200.0 * x);
            let flight = Parabola::falling(r, v, G);
            if gap(&tri, &flight, 0.0) < 0.0 {
                continue;
            }
            let t_max = 0.02;
            let t = time_of_impact(&tri, &flight, RHO, t_max);
            let steps = 4000;
            let first_overlap =
                (0..=steps).map(|k| t_max * k as f64 / steps as f64).find(|&s| gap(&tri, &flight, s) < -1e-9);
            if t.is_finite() {
                found += 1;
                assert!(gap(&tri, &flight, t).abs() < 1e-12, "gap {} at the contact", gap(&tri, &flight, t));
                if let Some(s) = first_overlap {
                    assert!(s >= t, "overlap at {s} before the contact at {t}");
                }
            } else {
                assert!(
                    first_overlap.is_none(),
                    "missed a contact: overlap at {first_overlap:?} ({tri:?}, {flight:?})"
                );
            }
        }
        assert!(found > 500, "{found}");
    }
}
