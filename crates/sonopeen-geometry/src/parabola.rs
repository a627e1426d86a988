//! A sphere's free flight under gravity g along −z.

use crate::vector::Vec3;

/// The centre's flight from a time stamp: r(τ) = r + v τ − ½ g τ² ẑ, v(τ) = v − g τ ẑ, τ
/// the time since the stamp.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Parabola {
    /// Position at τ = 0, m.
    pub r: Vec3,
    /// Velocity at τ = 0, m/s.
    pub v: Vec3,
    /// Gravity, m/s² (along −z).
    pub g: f64,
}

impl Parabola {
    /// Position and velocity at τ, in the engine's arithmetic (z as z + (v_z − ½ g τ) τ).
    #[inline(always)]
    pub fn at(&self, tau: f64) -> (Vec3, Vec3) {
        let (r, v) = (self.r, self.v);
        (
            [r[0] + v[0] * tau, r[1] + v[1] * tau, r[2] + (v[2] - 0.5 * self.g * tau) * tau],
            [v[0], v[1], v[2] - self.g * tau],
        )
    }

    /// The same flight seen from `origin`: r − origin.
    #[inline(always)]
    pub fn relative_to(&self, origin: Vec3) -> Parabola {
        Parabola { r: crate::vector::sub(self.r, origin), ..*self }
    }

    /// The acceleration, (0, 0, −g).
    #[inline(always)]
    pub fn acceleration(&self) -> Vec3 {
        [0.0, 0.0, -self.g]
    }
}
