//! The collision laws: the velocity changes of an instantaneous inelastic impact, for a
//! sphere on a surface and for a pair of equal spheres, given the coefficients that a
//! restitution law ([`crate::config::RestitutionLaw`]) and the TC model give.
//!
//! This is the one place where an impulse is computed: the engine's collision path
//! (`sim/collide.rs`) calls [`wall_rule`] or [`rough_wall`] for every surface and
//! [`pair_impulse`] for every pair, with the minimal model's c_T (§2.2 of Micoulaut et al.
//! 2006) or Walton's rough-sphere model ([`walton_beta`]), and [`spin_change`] turns the
//! spin of a spinning run at every impulse.
//!
//! ## Walton's model
//! A sphere of mass m, radius a and moment of inertia I = κ m a² (κ = 2/5 solid) meets a
//! surface, or an equal sphere, at the contact point r + a n̂ (n̂ from its centre into the
//! surface, or towards the other sphere). The velocity of the contact points relative to
//! each other is
//!
//! g = v − V + a ω × n̂ (on a surface moving at V),   g = u + a (ω_i + ω_j) × n̂ (a pair,
//! u = v_i − v_j),
//!
//! with normal part g_n = g·n̂ > 0 approaching and tangential part g_t = g − g_n n̂. An
//! impulse J (on the sphere, or on i and −J on j) at the contact gives Δv = J/m and
//! Δω = a n̂ × J / I; for J ⊥ n̂ the contact point's velocity changes by J/m (1 + 1/κ) (twice
//! that for a pair, whose reduced mass is m/2). Walton (1993) asks g_n′ = −e g_n, the normal
//! law, and g_t′ = −β g_t, so that
//!
//! Δv = −p_n n̂ − (1 + β) k g_t,   k = κ/(1 + κ) on a surface, κ/(2(1 + κ)) for a pair,
//!
//! p_n = J_n/m the normal impulse per unit mass ((1 + e) g_n on a surface, (1 + e) g_n / 2
//! for a free pair). β is β₀ while the contact sticks; Coulomb's |J_t| ≤ μ J_n caps it,
//! (1 + β) k |g_t| ≤ μ p_n, which is the sliding branch:
//!
//! β = min(β₀, −1 + μ p_n / (k |g_t|)) = min(β₀, −1 + μ (1 + e)(1 + 1/κ) g_n / |g_t|)
//!
//! (the second form for a surface or a free pair: Luding et al., PRE 58, 3416 (1998), eq
//! (6)). The spin follows from the impulse at the contact point, whose torque about it is
//! zero: the sphere's angular momentum about the contact point, I ω + m (−a n̂) × v, is
//! conserved, so Δω = n̂ × Δv / (κ a) ([`spin_change`]), for each sphere of a pair alike.
//! FORMAT.md writes the same rule for a reader: the recording keeps the velocities, and
//! the spins follow.
//!
//! The TC model (Luding & McNamara, Granular Matter 1, 113 (1998)) makes a collision within
//! t_c of a sphere's last one elastic: e = 1, and here also smooth (β = −1), the only
//! tangential restitution besides +1 that dissipates nothing whatever the spins, and the one
//! that leaves them alone. The TC model exists to stop dissipation in a collapse, and a
//! collision of a rapid sequence should not spin the shot either.

use crate::config::Friction;
use crate::math::{cross, dot};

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

/// Walton's tangential restitution of a contact: β = min(β₀, −1 + μ p_n / (k |g_t|)), for a
/// normal impulse per unit mass p_n, the tangential factor k (κ/(1 + κ) on a surface,
/// κ/(2(1 + κ)) for a pair) and the tangential slip speed |g_t| > 0 (see the module's
/// derivation). The first branch sticks, the second slides at Coulomb's limit.
#[inline]
pub fn walton_beta(f: Friction, pn: f64, k: f64, gt: f64) -> f64 {
    f.beta0.min(-1.0 + f.mu * pn / (k * gt))
}

/// The velocity change of Walton's model: −p_n n̂ − (1 + β) k g_t, with β from
/// [`walton_beta`] (or −1, smooth, when `f` is `None`), for the normal impulse per unit mass
/// p_n, the tangential factor k and the tangential slip velocity g_t.
#[inline]
pub fn rough_impulse(n: [f64; 3], pn: f64, gt: [f64; 3], k: f64, f: Option<Friction>) -> [f64; 3] {
    let slip = dot(gt, gt).sqrt();
    let tangential = match f {
        Some(f) if slip > 0.0 => (1.0 + walton_beta(f, pn, k, slip)) * k,
        _ => 0.0,
    };
    let mut dv = [0.0; 3];
    for a in 0..3 {
        dv[a] = -pn * n[a] - tangential * gt[a];
    }
    dv
}

/// The tangential slip velocity g_t at a contact of normal n̂: of a sphere (velocity v,
/// spin ω, radius a) on a surface moving at V, g = v − V + a ω × n̂; of a pair, pass u =
/// v_i − v_j as v, ω_i + ω_j as ω and V = 0. The normal part is removed.
#[inline]
pub fn slip_velocity(v: [f64; 3], surface: [f64; 3], spin: [f64; 3], n: [f64; 3], a: f64) -> [f64; 3] {
    let w = cross(spin, n);
    let mut g = [0.0; 3];
    for k in 0..3 {
        g[k] = v[k] - surface[k] + a * w[k];
    }
    let gn = dot(g, n);
    [g[0] - gn * n[0], g[1] - gn * n[1], g[2] - gn * n[2]]
}

/// Walton's model on a surface: the velocity after an impact at approach speed v_n > 0,
/// with normal restitution e, of a sphere of velocity v and spin ω, on a surface of normal
/// n̂ moving at V: v′ = v − (1 + e) v_n n̂ − (1 + β) κ/(1 + κ) g_t.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn rough_wall(
    v: [f64; 3],
    spin: [f64; 3],
    n: [f64; 3],
    surface: [f64; 3],
    vn: f64,
    e: f64,
    f: Option<Friction>,
    kappa: f64,
    a: f64,
) -> [f64; 3] {
    let gt = slip_velocity(v, surface, spin, n, a);
    let dv = rough_impulse(n, (1.0 + e) * vn, gt, kappa / (1.0 + kappa), f);
    [v[0] + dv[0], v[1] + dv[1], v[2] + dv[2]]
}

/// The spin change of a sphere of radius a and inertia factor κ that an impulse at its
/// contact point of normal n̂ (from its centre into the surface, or from sphere i to j for
/// both spheres of a pair) gives with the velocity change Δv: Δω = n̂ × Δv / (κ a), its
/// angular momentum about the contact point being conserved. The engine and the replay both
/// turn the spin with this, on the recorded Δv, so that they agree to the bit.
#[inline]
pub fn spin_change(n: [f64; 3], dv: [f64; 3], kappa: f64, a: f64) -> [f64; 3] {
    let c = cross(n, dv);
    let s = 1.0 / (kappa * a);
    [c[0] * s, c[1] * s, c[2] * s]
}

/// The unit normal of a pair's contact, from sphere i (the smaller index) to sphere j:
/// d = r_j − r_i (in the periodic box of side L its minimum image), n̂ = d/|d|, as the
/// engine computes it at a pair collision.
#[inline]
pub fn pair_normal(ri: [f64; 3], rj: [f64; 3], periodic_side: Option<f64>) -> [f64; 3] {
    let mut d = crate::math::sub(rj, ri);
    if let Some(side) = periodic_side {
        let inv_side = 1.0 / side;
        for x in d.iter_mut() {
            *x = crate::pairs::min_image(*x, side, inv_side);
        }
    }
    let dist = dot(d, d).sqrt();
    d.map(|x| x / dist)
}

/// The unit normal of a contact with the analytic cylinder's side wall, from a centre at r:
/// (x, y, 0)/ρ, ρ = √(x² + y²).
#[inline]
pub fn side_wall_normal(r: [f64; 3]) -> [f64; 3] {
    let rho = (r[0] * r[0] + r[1] * r[1]).sqrt();
    [r[0] / rho, r[1] / rho, 0.0]
}

/// The side of the periodic box of a configuration, `None` for a chamber.
pub fn periodic_side(config: &crate::Config) -> Option<f64> {
    match config.domain {
        crate::config::Domain::PeriodicBox { packing_fraction } => {
            Some(crate::init::box_side(config.shot.count, config.shot.diameter_m, packing_fraction))
        }
        _ => None,
    }
}
