//! Shared helpers for sonopeen's validation tests (`tests/tests/*.rs`).
//!
//! Every test there checks the engine against theory or an exact solution: conservation
//! laws, the hard-sphere equation of state, the barometric law and analytic trajectories.

use sonopeen_engine::config::*;

/// A perfectly elastic surface.
pub const ELASTIC: Surface = Surface::ELASTIC;

/// A constant-restitution surface with tangential coefficient `ct`.
pub fn surface(c: f64, ct: f64) -> Surface {
    Surface::Constant { c, tangential: ct }
}

/// A chamber configuration with every surface elastic, no TC model, and a static floor.
pub fn chamber(n: u32, radius_m: f64, height_m: f64, g: f64) -> Config {
    Config {
        domain: Domain::Chamber { radius_m, height_m },
        shot: Shot { count: n, diameter_m: 0.003, density_kg_m3: 7800.0 },
        gravity: Gravity { g_m_s2: g },
        sonotrode: Sonotrode { amplitude_m: 0.0, frequency_hz: 20e3, phase_rad: 0.0, waveform: Waveform::Triangle },
        restitution: Restitution { pair: ELASTIC, side_wall: ELASTIC, cover: ELASTIC, sonotrode: ELASTIC },
        collapse: Collapse { tc_s: 0.0 },
        initial: Initial { rms_speed_m_s: 1.0 },
        run: Run { seed: 7, duration_s: 1.0, warmup_s: 0.0 },
    }
}

/// An elastic periodic box of `n` spheres at packing fraction `phi`, no gravity.
pub fn periodic_box(n: u32, phi: f64) -> Config {
    let mut c = chamber(n, 1.0, 1.0, 0.0);
    c.domain = Domain::PeriodicBox { packing_fraction: phi };
    c
}

/// Kolafa's equation of state for the hard-sphere fluid (Boublík & Nezbeda 1986):
///
/// Z = (1 + η + η² − ⅔ η³ (1 + η)) / (1 − η)³,
///
/// within ~0.1 % of simulation data up to freezing.
pub fn kolafa_z(eta: f64) -> f64 {
    (1.0 + eta + eta * eta - 2.0 / 3.0 * eta.powi(3) * (1.0 + eta)) / (1.0 - eta).powi(3)
}

/// Carnahan–Starling: Z = (1 + η + η² − η³) / (1 − η)³.
pub fn carnahan_starling_z(eta: f64) -> f64 {
    (1.0 + eta + eta * eta - eta.powi(3)) / (1.0 - eta).powi(3)
}
