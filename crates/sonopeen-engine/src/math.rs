//! Small, exact pieces of kinematics and root finding.
//!
//! Every contact in the engine is found as the first time a *gap function* f(τ) turns
//! negative: f ≥ 0 means "apart", f < 0 "overlapping". Between events every gap is a
//! polynomial in the time τ since the prediction: spheres fly on parabolas under gravity,
//! the relative motion of two spheres is a straight line, and the sonotrode's saw-tooth is
//! piecewise linear, so every gap is a quadratic f(τ) = c + b τ + a τ² on each piece.
//!
//! The roots are computed without cancellation (the `q` form of Numerical Recipes §5.6),
//! and the rules of Bannerman, Strobl, Lue & Pöschel (Comput. Part. Mech. 1, 191, 2014)
//! make detection stable against round-off: an overlapping pair that approaches collides
//! *now*; an overlapping pair that recedes is left alone until it next approaches.

/// Position and velocity after a free flight of duration `dt` under gravity `g` along −z:
///
/// r(t + dt) = r + v dt − ½ g dt² ẑ,   v(t + dt) = v − g dt ẑ.
#[inline(always)]
pub fn free_flight(r: [f64; 3], v: [f64; 3], g: f64, dt: f64) -> ([f64; 3], [f64; 3]) {
    (
        [
            r[0] + v[0] * dt,
            r[1] + v[1] * dt,
            r[2] + (v[2] - 0.5 * g * dt) * dt,
        ],
        [v[0], v[1], v[2] - g * dt],
    )
}

/// Position and velocity after `dt` of a sphere *sliding* on the side wall: its centre runs
/// on the circle of radius `rw` (= R − σ/2) at constant angular velocity, while its height
/// follows the usual parabola:
///
/// φ(t + dt) = φ + ω dt with φ = atan2(y, x), ω = (x v_y − y v_x) / rw²,
/// ρ = rw (cos φ, sin φ), v_ρ = ω rw (−sin φ, cos φ), z and v_z as in [`free_flight`].
///
/// This is the limit of infinitely many ever-shallower wall hits (the collapse that a
/// curved inelastic wall causes, §3.1 of Micoulaut et al.): the radial velocity has gone,
/// the tangential one is kept, and the wall supplies the centripetal force.
#[inline]
pub fn slide_flight(r: [f64; 3], v: [f64; 3], g: f64, dt: f64, rw: f64) -> ([f64; 3], [f64; 3]) {
    let omega = (r[0] * v[1] - r[1] * v[0]) / (rw * rw);
    let phi = r[1].atan2(r[0]) + omega * dt;
    let (s, c) = phi.sin_cos();
    (
        [rw * c, rw * s, r[2] + (v[2] - 0.5 * g * dt) * dt],
        [-omega * rw * s, omega * rw * c, v[2] - g * dt],
    )
}

/// A sphere's flight: [`slide_flight`] on the wall of radius `slide` if it slides there,
/// [`free_flight`] otherwise.
#[inline(always)]
pub fn flight(
    r: [f64; 3],
    v: [f64; 3],
    g: f64,
    dt: f64,
    slide: Option<f64>,
) -> ([f64; 3], [f64; 3]) {
    match slide {
        None => free_flight(r, v, g, dt),
        Some(rw) => slide_flight(r, v, g, dt, rw),
    }
}

/// The first time τ ≥ 0 at which the gap f(τ) = c + b τ + a τ² enters contact, that is
/// becomes ≤ 0 while decreasing; `f64::INFINITY` if it never does.
///
/// Stable-detection rules (Bannerman et al. 2014):
/// - already overlapping (c ≤ 0) and approaching (b < 0): τ = 0, collide now;
/// - overlapping and receding (b ≥ 0): the next time the gap decreases through zero, or,
///   if it never gets back above zero, the instant it starts to decrease (τ = −b / 2a).
///
/// Roots: with D = b² − 4ac and q = −(b + sgn(b) √D) / 2 the roots are q/a and c/q, of
/// which the one wanted is picked without subtracting nearly equal numbers.
#[inline(always)]
pub fn first_entry(c: f64, b: f64, a: f64) -> f64 {
    if c <= 0.0 && b < 0.0 {
        return 0.0;
    }
    if a > 0.0 {
        // Convex gap (sphere pair, cover under gravity): contact only while decreasing.
        if b >= 0.0 {
            return f64::INFINITY;
        }
        let d = b * b - 4.0 * a * c;
        if d < 0.0 {
            return f64::INFINITY;
        }
        // b < 0, c > 0: the smaller root, 2c / (−b + √D).
        (2.0 * c) / (d.sqrt() - b)
    } else if a < 0.0 {
        // Concave gap (side wall, sonotrode ramp, cell face under gravity): always enters,
        // through the larger root.
        let d = b * b - 4.0 * a * c;
        if c <= 0.0 {
            // Overlapping but receding.
            if d < 0.0 {
                return -b / (2.0 * a);
            }
            return (b + d.sqrt()) / (-2.0 * a);
        }
        if b > 0.0 {
            (b + d.sqrt()) / (-2.0 * a)
        } else {
            (2.0 * c) / (d.sqrt() - b)
        }
    } else if b < 0.0 {
        // Linear gap, decreasing.
        -c / b
    } else {
        f64::INFINITY
    }
}

/// Dot product of two 3-vectors.
#[inline(always)]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a − b.
#[inline(always)]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convex_gap_first_root() {
        // f = (τ − 1)(τ − 3) = 3 − 4τ + τ²: first entry at τ = 1.
        assert_eq!(first_entry(3.0, -4.0, 1.0), 1.0);
        // Receding pair never collides.
        assert_eq!(first_entry(3.0, 4.0, 1.0), f64::INFINITY);
        // Overlapping and approaching: now.
        assert_eq!(first_entry(-1e-18, -1.0, 1.0), 0.0);
        // Miss.
        assert_eq!(first_entry(3.0, -1.0, 1.0), f64::INFINITY);
    }

    #[test]
    fn concave_gap_larger_root() {
        // f = −(τ + 1)(τ − 2) = 2 + τ − τ²: enters at τ = 2.
        assert!((first_entry(2.0, 1.0, -1.0) - 2.0).abs() < 1e-15);
        assert!((first_entry(2.0, -1.0, -1.0) - 1.0).abs() < 1e-15);
        // Just bounced: c = 0, receding with b = 2 → returns at τ = b/|a| = 2.
        assert!((first_entry(0.0, 2.0, -1.0) - 2.0).abs() < 1e-15);
        // Overlapping, receding, never out: τ = −b/2a.
        assert!((first_entry(-1.0, 1.0, -1.0) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn cancellation_free_for_tiny_gaps() {
        // f = 1e-20 − τ + τ²: the first root is ≈ 1e-20, which the textbook formula
        // (−b − √D)/2a would give as 0.
        let t = first_entry(1e-20, -1.0, 1.0);
        assert!((t - 1e-20).abs() < 1e-34, "{t}");
    }
}
