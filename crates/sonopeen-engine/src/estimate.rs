//! How many events a run will take, from its configuration alone, by the kinetic theory of
//! a hard-sphere gas — so that a run can be judged before it starts: refused when its
//! collisions could no longer be binary and instantaneous, announced when it is enormous.
//!
//! The gas is taken as uniform and Maxwellian at a speed scale u (the rms speed, ⟨v²⟩ = u²):
//!
//! - u is the largest of the initial rms speed, the sonotrode's peak speed (4Af for the
//!   saw-tooth, 2πAf for the sine: a sphere leaves the plate at about that speed) and the
//!   free-fall speed over the chamber, √(2gH). The driven gas is dissipative, so the
//!   steady state is usually slower; the estimate errs on the busy side.
//! - Mean speed c̄ = √(8/3π) u.
//! - Pair collisions, Enskog (Chapman & Cowling, *The Mathematical Theory of Non-uniform
//!   Gases*, §16.5): each sphere collides ν = √2 π σ² n c̄ χ times a second, with the
//!   Carnahan–Starling contact value χ = (1 − φ/2) / (1 − φ)³ at packing fraction φ; the
//!   gas has N ν / 2 pair collisions a second. In an elastic box at low φ this is exact
//!   (the test below checks it against the engine).
//! - Walls: each unit area is struck n c̄ / 4 times a second (effusion), over the side wall,
//!   the cover and the sonotrode, 2πRH + 2πR².
//! - Cell crossings, which are calendar events but no collisions: a sphere crosses a face of
//!   its cell of width w about 3 ⟨|v_x|⟩ / w = 3 √(2/π) (u / √3) / w times a second.

use crate::config::{Config, Domain, Waveform};

/// What a run costs, by kinetic theory: rates per simulated second and totals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The speed scale u of the gas, m/s (see the module documentation).
    pub speed_m_s: f64,
    /// What sets u.
    pub speed_from: SpeedFrom,
    /// Packing fraction φ of the gas spread over the whole domain.
    pub packing_fraction: f64,
    /// Pair collisions per second of the whole gas.
    pub pair_per_s: f64,
    /// Wall collisions per second (side wall, cover and sonotrode together).
    pub wall_per_s: f64,
    /// Cell crossings per second.
    pub crossings_per_s: f64,
    /// Collisions of one sphere per second, pair and wall: ν + wall rate / N.
    pub per_sphere_per_s: f64,
    /// Simulated time of the whole run, warm-up included, s.
    pub span_s: f64,
}

/// Which term sets the speed scale of an [`Estimate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpeedFrom {
    /// The initial rms speed, `initial.rms_speed_m_s`.
    Initial,
    /// The sonotrode's peak speed, from `sonotrode.amplitude_m` × `sonotrode.frequency_hz`.
    Sonotrode,
    /// Free fall over the chamber's height, `gravity.g_m_s2`.
    Gravity,
}

impl Estimate {
    /// The estimate for `config`. Any finite, positive configuration gives finite numbers.
    pub fn of(config: &Config) -> Estimate {
        let sigma = config.shot.diameter_m;
        let n_spheres = config.shot.count as f64;
        let (volume, wall_area, height) = match config.domain {
            Domain::Chamber { radius_m, height_m } => {
                let pi = std::f64::consts::PI;
                (pi * radius_m * radius_m * height_m, 2.0 * pi * radius_m * (height_m + radius_m), height_m)
            }
            Domain::PeriodicBox { packing_fraction } => {
                let side = crate::init::box_side(config.shot.count, sigma, packing_fraction);
                (side * side * side, 0.0, 0.0)
            }
            Domain::Prism { .. } | Domain::Mesh(_) => {
                // The cavity's enclosed volume and whole surface, the floor (the plate) included.
                let cavity = config.domain.cavity().expect("prism and mesh chambers have a cavity");
                (cavity.signed_volume().abs().max(f64::MIN_POSITIVE), cavity.area(), config.domain.height_m())
            }
        };
        let s = &config.sonotrode;
        let plate = match (config.domain.is_chamber(), s.waveform) {
            (false, _) => 0.0,
            (true, Waveform::Triangle) => 4.0 * s.amplitude_m * s.frequency_hz,
            (true, Waveform::Sine) => std::f64::consts::TAU * s.amplitude_m * s.frequency_hz,
        };
        let fall = (2.0 * config.gravity.g_m_s2 * height).sqrt();
        let mut speed = (config.initial.rms_speed_m_s, SpeedFrom::Initial);
        for candidate in [(plate, SpeedFrom::Sonotrode), (fall, SpeedFrom::Gravity)] {
            if candidate.0 > speed.0 {
                speed = candidate;
            }
        }
        let u = speed.0;
        let mean_speed = (8.0 / (3.0 * std::f64::consts::PI)).sqrt() * u;
        let density = n_spheres / volume;
        let phi = density * std::f64::consts::PI * sigma.powi(3) / 6.0;
        // Carnahan–Starling; φ < 0.6 in a validated box, far below in a chamber.
        let chi = (1.0 - 0.5 * phi) / (1.0 - phi.min(0.9)).powi(3);
        let nu = std::f64::consts::SQRT_2 * std::f64::consts::PI * sigma * sigma * density * mean_speed * chi;
        let wall = 0.25 * density * mean_speed * wall_area;
        let crossings = n_spheres * 3.0 * (2.0 / std::f64::consts::PI).sqrt() * (u / 3f64.sqrt())
            / sigma.max(f64::MIN_POSITIVE);
        Estimate {
            speed_m_s: u,
            speed_from: speed.1,
            packing_fraction: phi,
            pair_per_s: 0.5 * n_spheres * nu,
            wall_per_s: wall,
            crossings_per_s: crossings,
            per_sphere_per_s: nu + wall / n_spheres,
            span_s: config.run.warmup_s + config.run.duration_s,
        }
    }

    /// Collisions per simulated second, pair and wall.
    pub fn collisions_per_s(&self) -> f64 {
        self.pair_per_s + self.wall_per_s
    }

    /// Calendar events per simulated second: collisions and cell crossings.
    pub fn events_per_s(&self) -> f64 {
        self.collisions_per_s() + self.crossings_per_s
    }

    /// Calendar events over the whole run.
    pub fn events(&self) -> f64 {
        self.events_per_s() * self.span_s
    }

    /// Wall-clock seconds the run would take at [`NOMINAL_EVENTS_PER_S`].
    pub fn nominal_wall_s(&self) -> f64 {
        self.events() / NOMINAL_EVENTS_PER_S
    }

    /// A warning to show before a run that would take more than an hour at the nominal
    /// speed; `None` for an ordinary run.
    pub fn long_run_warning(&self) -> Option<String> {
        let wall = self.nominal_wall_s();
        if !(wall > 3600.0) {
            return None;
        }
        let set_by = match self.speed_from {
            SpeedFrom::Initial => "initial.rms_speed_m_s",
            SpeedFrom::Sonotrode => "sonotrode.amplitude_m × sonotrode.frequency_hz",
            SpeedFrom::Gravity => "gravity.g_m_s2",
        };
        Some(format!(
            "a very long run: about {:.1e} events over {} s of simulated time ({:.2e} a simulated second by kinetic theory, \
             at the speed scale {:.3e} m/s set by {set_by}); at about 1 M events/s that is {}",
            self.events(),
            self.span_s,
            self.events_per_s(),
            self.speed_m_s,
            human_duration(wall)
        ))
    }
}

/// Events per wall-clock second that the engine sustains on one core, in round numbers
/// (`sonopeen bench`: 0.5–1 M collisions/s in the box and the chamber).
pub const NOMINAL_EVENTS_PER_S: f64 = 1e6;

/// Seconds as minutes, hours, days or years, to two figures.
fn human_duration(s: f64) -> String {
    const UNITS: [(f64, &str); 5] = [
        (365.25 * 86400.0, "years"),
        (86400.0, "days"),
        (3600.0, "hours"),
        (60.0, "minutes"),
        (1.0, "seconds"),
    ];
    let (size, name) = UNITS.iter().copied().find(|&(size, _)| s >= size).unwrap_or((1.0, "seconds"));
    format!("{:.2} {name}", s / size)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Simulation;
    use crate::config::*;

    fn gas(phi: f64, n: u32) -> Config {
        Config {
            domain: Domain::PeriodicBox { packing_fraction: phi },
            shot: Shot { count: n, diameter_m: 1.0, density_kg_m3: 1.0, inertia_factor: 0.4 },
            gravity: Gravity { g_m_s2: 0.0 },
            sonotrode: Sonotrode::default(),
            restitution: Restitution {
                pair: RestitutionLaw::ELASTIC,
                side_wall: RestitutionLaw::ELASTIC,
                cover: RestitutionLaw::ELASTIC,
                sonotrode: RestitutionLaw::ELASTIC,
            },
            collapse: Collapse { tc_s: 0.0 },
            initial: Initial { rms_speed_m_s: 1.0 },
            run: Run { seed: 7, duration_s: 1.0, warmup_s: 0.0 },
            parts: vec![],
        }
    }

    /// The Enskog collision rate with the Carnahan–Starling contact value is accurate to a
    /// few per cent for an elastic hard-sphere fluid up to φ ≈ 0.3 (Alder, Gass &
    /// Wainwright, J. Chem. Phys. 53, 3813, 1970): the engine's measured rate must agree.
    #[test]
    fn the_pair_rate_of_an_elastic_gas_is_enskogs() {
        for (phi, tolerance) in [(0.05, 0.03), (0.2, 0.05)] {
            let config = gas(phi, 2000);
            let estimate = Estimate::of(&config);
            let mut sim = Simulation::new(&config).unwrap();
            // Let the fcc start melt, then count.
            sim.run_collisions(200_000, f64::INFINITY, &mut ()).unwrap();
            let (t0, c0) = (sim.time(), sim.counters().total());
            sim.run_collisions(400_000, f64::INFINITY, &mut ()).unwrap();
            let measured = (sim.counters().total() - c0) as f64 / (sim.time() - t0);
            let ratio = measured / estimate.pair_per_s;
            assert!(
                (ratio - 1.0).abs() < tolerance,
                "φ = {phi}: measured {measured:.1}/s, Enskog {:.1}/s",
                estimate.pair_per_s
            );
        }
    }

    #[test]
    fn long_runs_are_announced_in_plain_units() {
        assert_eq!(human_duration(7200.0), "2.00 hours");
        assert_eq!(human_duration(3.0 * 365.25 * 86400.0), "3.00 years");
        let mut config = gas(0.1, 1000);
        assert_eq!(Estimate::of(&config).long_run_warning(), None);
        config.initial.rms_speed_m_s = 1e4;
        config.run.duration_s = 1e3;
        let warning = Estimate::of(&config).long_run_warning().expect("a long run");
        assert!(warning.contains("initial.rms_speed_m_s"), "{warning}");
    }

    #[test]
    fn the_paper_chamber_is_a_modest_run() {
        let steel = RestitutionLaw::constant(0.91, 1.0);
        let mut config = gas(0.1, 1000);
        config.domain = Domain::Chamber { radius_m: 0.035, height_m: 0.04 };
        config.shot = Shot { count: 1000, diameter_m: 0.003, density_kg_m3: 7800.0, inertia_factor: 0.4 };
        config.gravity = Gravity::default();
        config.restitution = Restitution { pair: steel, side_wall: steel, cover: steel, sonotrode: steel };
        let e = Estimate::of(&config);
        // The saw-tooth's peak speed 4Af = 2 m/s sets the scale.
        assert_eq!(e.speed_from, SpeedFrom::Sonotrode);
        assert!((e.speed_m_s - 2.0).abs() < 1e-12);
        // 10^5 to 10^6 collisions a second: a second per simulated second, not a year.
        assert!(e.collisions_per_s() > 1e5 && e.collisions_per_s() < 1e6, "{e:?}");
    }
}
