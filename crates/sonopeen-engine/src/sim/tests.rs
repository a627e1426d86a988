//! The engine's own invariant: prefetching, hysteresis, renumbering and neighbour lists
//! change no event.

use super::*;
use crate::config::*;

fn chamber(n: u32, side_wall: f64, amplitude_m: f64) -> Config {
    let steel = RestitutionLaw::constant(0.91, 5.0 / 7.0);
    Config {
        domain: Domain::Chamber { radius_m: 0.02, height_m: 0.03 },
        shot: Shot { count: n, diameter_m: 0.003, density_kg_m3: 7800.0, inertia_factor: 0.4 },
        gravity: Gravity::default(),
        sonotrode: Sonotrode { amplitude_m, ..Sonotrode::default() },
        restitution: Restitution {
            pair: steel,
            side_wall: RestitutionLaw::constant(side_wall, 5.0 / 7.0),
            cover: steel,
            sonotrode: steel,
        },
        collapse: Collapse::default(),
        initial: Initial::default(),
        run: Run { seed: 3, duration_s: 1.0, warmup_s: 0.0 },
        parts: vec![],
    }
}

/// An elastic periodic box of n spheres at packing fraction φ, without gravity or the
/// TC model (the chamber's other numbers, which a box does not use).
fn elastic_box(n: u32, phi: f64) -> Config {
    let mut c = chamber(n, 1.0, 0.0);
    c.domain = Domain::PeriodicBox { packing_fraction: phi };
    c.gravity = Gravity { g_m_s2: 0.0 };
    c.restitution = Restitution {
        pair: RestitutionLaw::ELASTIC,
        side_wall: RestitutionLaw::ELASTIC,
        cover: RestitutionLaw::ELASTIC,
        sonotrode: RestitutionLaw::ELASTIC,
    };
    c.collapse = Collapse { tc_s: 0.0 };
    c
}

/// Asserts that two runs of `name` reported the very collisions (compared through their
/// exact decimal forms, which tell every bit apart) and ended in the very lazy states.
fn assert_same_run(name: &str, a: &[Collision], b: &[Collision], sim_a: &Simulation, sim_b: &Simulation) {
    assert_eq!(a.len(), b.len(), "{name}");
    for (x, y) in a.iter().zip(b) {
        assert_eq!(format!("{x:?}"), format!("{y:?}"), "{name}");
    }
    assert_eq!(format!("{:?}", sim_a.lazy_states()), format!("{:?}", sim_b.lazy_states()), "{name}");
}

/// Fetching ahead changes no event: with its prefetches turned on (as past
/// [`FETCH_AHEAD_FROM`] spheres), a driven chamber, one whose side wall holds spheres,
/// and the periodic box on cells and on neighbour lists report the very collisions and
/// end in the very lazy states of the same runs without them.
#[test]
fn fetching_ahead_changes_no_event() {
    let cases = [
        ("driven chamber", chamber(300, 0.91, 25e-6), 0.3, false),
        ("sliding on the side wall", chamber(300, 0.2, 25e-6), 0.3, false),
        ("box on cells", elastic_box(500, 0.30), 0.05, false),
        ("box on neighbour lists", elastic_box(500, 0.45), 0.02, true),
    ];
    for (name, config, t_end, listed) in cases {
        let mut plain = Simulation::new(&config).unwrap();
        assert!(!plain.fetch_ahead, "{name}: too small to fetch ahead by default");
        assert_eq!(plain.uses_neighbour_lists(), listed, "{name}");
        let mut ahead = plain.clone();
        ahead.fetch_ahead = true;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        plain.run_until(t_end, &mut a).unwrap_or_else(|e| panic!("{name}: {e}"));
        ahead.run_until(t_end, &mut b).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(a.len() > 20_000, "{name}: {} collisions", a.len());
        assert_same_run(name, &a, &b, &plain, &ahead);
    }
}

/// The hysteresis of the chamber's cells ([`Grid::with_hysteresis`]) changes no event:
/// a driven chamber, and one whose side wall captures spheres (they slide, and cross
/// cells along the wall's circle), report the very collisions and end in the very lazy
/// states of the same runs with the margin taken away, with fewer crossings.
#[test]
fn hysteresis_changes_no_event() {
    for (name, config, t_end) in [
        ("driven chamber", chamber(300, 0.91, 25e-6), 0.4),
        ("sliding on the side wall", chamber(300, 0.2, 25e-6), 0.4),
    ] {
        let mut margin = Simulation::new(&config).unwrap();
        assert!(margin.grid.margin[2] > 0.2 * 0.003, "{name}: {:?}", margin.grid.margin);
        let mut none = margin.clone();
        none.grid.margin = [0.0; 3];
        for i in 0..none.len() {
            none.predict(i);
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        margin.run_until(t_end, &mut a).unwrap_or_else(|e| panic!("{name}: {e}"));
        none.run_until(t_end, &mut b).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(a.len() > 5000, "{name}: {} collisions", a.len());
        assert_same_run(name, &a, &b, &margin, &none);
        assert!(
            margin.counters().crossings < none.counters().crossings,
            "{name}: {} against {}",
            margin.counters().crossings,
            none.counters().crossings
        );
        if name.starts_with("sliding") {
            assert!(margin.counters().captures > 0, "{name}: spheres slide");
        }
    }
}

/// Renumbering the slots changes no event: a run renumbered after every few dozen
/// events reports the very collisions (compared through their exact decimal forms, which
/// tell every bit apart) and ends in the very lazy states of a run renumbered only on
/// its usual schedule. Covered: a driven chamber, one whose side wall captures spheres
/// (they slide), a static floor that holds them, and the dense periodic box.
#[test]
fn renumbering_changes_no_event() {
    let mut boxed = chamber(500, 0.91, 25e-6);
    boxed.domain = Domain::PeriodicBox { packing_fraction: 0.45 };
    boxed.gravity = Gravity { g_m_s2: 0.0 };
    boxed.restitution = Restitution {
        pair: RestitutionLaw::ELASTIC,
        side_wall: RestitutionLaw::ELASTIC,
        cover: RestitutionLaw::ELASTIC,
        sonotrode: RestitutionLaw::ELASTIC,
    };
    boxed.collapse = Collapse { tc_s: 0.0 };
    // The §3.1 chamber with the sonotrode still and an inelastic floor, which holds the
    // spheres once they have settled.
    // (With c_T = 5/7 this bed stalls at t = 0.19 s, renumbered or not, with the base engine
    // too: a limit of the floor's hold under tangential restitution, not of renumbering.)
    let mut held = chamber(200, 0.6, 0.0);
    held.domain = Domain::Chamber { radius_m: 0.035, height_m: 0.04 };
    let frictionless = |c| RestitutionLaw::constant(c, 1.0);
    held.restitution = Restitution {
        pair: frictionless(0.91),
        side_wall: frictionless(0.6),
        cover: frictionless(0.91),
        sonotrode: frictionless(0.5),
    };
    let cases = [
        ("driven chamber", chamber(300, 0.91, 25e-6), 0.4),
        ("sliding on the side wall", chamber(300, 0.2, 25e-6), 0.4),
        ("held by a static floor", held, 1.5),
        ("periodic box", boxed, 0.02),
    ];
    for (name, config, t_end) in cases {
        let mut plain = Simulation::new(&config).unwrap();
        assert!(
            plain.id.iter().enumerate().any(|(s, &id)| s as u32 != id),
            "{name}: the slots are in cell order, not the configuration's"
        );
        let mut shuffled = plain.clone();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        plain.run_until(t_end, &mut a).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut renumberings = 0;
        while !shuffled.run_until_at_most(t_end, 37, &mut b).unwrap() {
            shuffled.renumber();
            renumberings += 1;
        }
        assert!(a.len() > 5000, "{name}: {} collisions", a.len());
        assert!(renumberings > 100, "{name}");
        assert_same_run(name, &a, &b, &plain, &shuffled);
        assert_eq!(plain.counters().total(), shuffled.counters().total(), "{name}");
        if name.starts_with("sliding") {
            assert!(plain.counters().captures > 0, "{name}: spheres slide");
        }
        if name.starts_with("held") {
            assert!(plain.lazy_states().iter().any(|s| s.resting), "{name}: spheres rest");
        }
    }
}

/// Neighbour lists change no event: the dense box predicted from its neighbour lists
/// reports the very collisions (to the bit) and ends in the very lazy states as the same
/// box predicted from cells alone, through renumberings and tens of thousands of shell
/// exits; and the lists stay symmetric and hold every pair of near shells.
#[test]
fn neighbour_lists_change_no_event() {
    let config = elastic_box(500, 0.45);
    let start = Simulation::new(&config).unwrap();
    let states = start.lazy_states();
    let mut listed = Simulation::build_with(&config, 0.0, &states, true);
    let mut cells = Simulation::build_with(&config, 0.0, &states, false);
    assert!(listed.shells.is_some() && cells.shells.is_none());
    let (mut a, mut b) = (Vec::new(), Vec::new());
    listed.run_until(0.08, &mut a).unwrap();
    cells.run_until(0.08, &mut b).unwrap();
    assert!(a.len() > 100_000, "{} collisions", a.len());
    assert!(listed.shells.is_some(), "no list overflowed");
    assert!(listed.counters().crossings > 20_000, "{} shell exits", listed.counters().crossings);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(format!("{x:?}"), format!("{y:?}"));
    }
    assert_eq!(format!("{:?}", listed.lazy_states()), format!("{:?}", cells.lazy_states()));
    // Symmetric, and complete: every pair of spheres whose shells are near is listed.
    let shells = listed.shells.as_ref().unwrap();
    let n = listed.len();
    for i in 0..n {
        for k in 0..n {
            let listed_ik = shells.of(i).contains(&(k as u32));
            assert_eq!(listed_ik, shells.of(k).contains(&(i as u32)), "{i} {k}");
            if i != k {
                assert_eq!(listed_ik, shells.near(i, k), "{i} {k}");
            }
        }
    }
    // Every sphere is inside its shell.
    for i in 0..n {
        let (r, _) = listed.at(i, listed.time);
        let d = sub(r, shells.centre[i]);
        assert!(dot(d, d).sqrt() <= shells.delta * (1.0 + 1e-12), "sphere {i} outside its shell");
    }
    // A list that overflows (here with room for 13 neighbours, where some spheres have
    // up to 17) sends the run back to cells, with the very same events.
    let mut crowded = Simulation::build_with(&config, 0.0, &states, true);
    crowded.shells.as_mut().unwrap().limit = 13;
    let mut c = Vec::new();
    crowded.run_until(0.08, &mut c).unwrap();
    assert!(crowded.shells.is_none(), "a list overflowed");
    assert_eq!(c.len(), b.len());
    for (x, y) in c.iter().zip(&b) {
        assert_eq!(format!("{x:?}"), format!("{y:?}"));
    }
}
