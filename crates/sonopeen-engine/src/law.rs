//! The collision laws: the velocity changes of an instantaneous inelastic impact, for a
//! sphere on a surface and for a pair of equal spheres, given the coefficients that a
//! restitution law ([`crate::config::RestitutionLaw`]) and the TC model give.
//!
//! This is the one place where an impulse is computed: the engine's collision path
//! (`sim/collide.rs`) calls [`wall_rule`] for every surface and [`pair_impulse`] for every
//! pair, so a new collision law (for example one that spins the shot) changes these two
//! and the coefficients that feed them.

use crate::math::dot;

/// The wall rule, eqs (1)–(3) of Micoulaut et al. (2006) with tangential restitution:
/// with n̂ the surface's normal (pointing into it), v_n the approach speed relative to the
/// surface and v_t = v − (v·n̂) n̂ the tangential velocity (no surface moves tangentially),
///
/// v′ = v − (1 + c) v_n n̂ − (1 − c_T) v_t.
#[inline]
pub(crate) fn wall_rule(v: [f64; 3], n: [f64; 3], vn: f64, c: f64, ct: f64) -> [f64; 3] {
    let vdn = dot(v, n);
    let mut out = [0.0; 3];
    for a in 0..3 {
        let vt = v[a] - vdn * n[a];
        out[a] = v[a] - (1.0 + c) * vn * n[a] - (1.0 - ct) * vt;
    }
    out
}

/// Eq (4) with tangential restitution, for equal masses: with n̂ from i to j, the relative
/// velocity u = v_i − v_j and u_n = u·n̂ > 0 when approaching, sphere i's change
///
/// Δv_i = −P n̂ − (1 − c_T)/2 (u − u_n n̂),   Δv_j = −Δv_i,
///
/// where P = (1 + c) u_n / 2 for two free spheres (eq (4)), and for a sphere that a support
/// holds the normal impulse's share that the support does not take (see
/// `Simulation::collide_pair`).
#[inline]
pub(crate) fn pair_impulse(u: [f64; 3], n: [f64; 3], un: f64, normal: f64, ct: f64) -> [f64; 3] {
    let mut dv = [0.0; 3];
    for a in 0..3 {
        let ut = u[a] - un * n[a];
        dv[a] = -normal * n[a] - 0.5 * (1.0 - ct) * ut;
    }
    dv
}
