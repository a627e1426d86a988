//! Where a sphere is: its lazy state evaluated at any time ([`crate::math::lazy_flight`],
//! which the replay calls too), the acceleration that bends its flight, the face that holds
//! it, and advancing it to an event.

use super::*;

impl Simulation {
    /// Sphere i's position and velocity at t, on its flight (free or sliding).
    #[inline(always)]
    pub(super) fn at(&self, i: usize, t: f64) -> ([f64; 3], [f64; 3]) {
        let p = &self.p[i];
        lazy_flight(p.r, p.v, self.g, t - p.t, self.resting[i], || self.held_normal(i), || self.slide(i))
    }

    /// Sphere i's acceleration: gravity when free; none on the floor or a level face; along
    /// a sloping face that holds it, the part of gravity in its plane.
    #[inline(always)]
    pub(super) fn acc_of(&self, i: usize) -> [f64; 3] {
        if !self.resting[i] {
            return [0.0, 0.0, -self.g];
        }
        match self.held_normal(i) {
            Some(m) => crate::parts::hold_acceleration(m, self.g),
            None => [0.0; 3],
        }
    }

    /// The unit normal of the face holding sphere i (None on the floor or when free).
    #[inline(always)]
    pub(super) fn held_normal(&self, i: usize) -> Option<[f64; 3]> {
        let f = self.held_on[i];
        if f == NO_FACE { None } else { self.surfaces.features.hold_normal(f) }
    }

    /// Whether sphere i is held on a face that slopes (it then accelerates in its plane).
    #[inline(always)]
    pub(super) fn sloped(&self, i: usize) -> bool {
        self.held_on[i] != NO_FACE && self.held_normal(i).is_some_and(|m| m != [0.0, 0.0, 1.0])
    }

    /// The acceleration that bends sphere i's flight: g, or 0 while the floor holds it.
    #[inline(always)]
    pub(super) fn g_of(&self, i: usize) -> f64 {
        if self.resting[i] { 0.0 } else { self.g }
    }

    /// The radius of the circle sphere i slides on, if it slides.
    #[inline(always)]
    pub(super) fn slide(&self, i: usize) -> Option<f64> {
        self.sliding[i].then_some(self.rw)
    }

    /// Brings sphere i's lazy state to time t.
    #[inline]
    pub(super) fn advance(&mut self, i: usize, t: f64) {
        let (r, v) = self.at(i, t);
        let p = &mut self.p[i];
        p.r = r;
        p.v = v;
        p.t = t;
    }
}
