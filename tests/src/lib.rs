//! Shared helpers for sonopeen's validation tests (`tests/tests/*.rs`).
//!
//! Every test there checks the engine against theory or an exact solution: conservation
//! laws, the hard-sphere equation of state, the barometric law and analytic trajectories.

#![forbid(unsafe_code)]

use sonopeen_engine::config::*;
use sonopeen_engine::{LazyState, Simulation};

/// A perfectly elastic surface.
pub const ELASTIC: RestitutionLaw = RestitutionLaw::ELASTIC;

/// A constant-restitution surface with tangential coefficient `ct`.
pub fn surface(c: f64, ct: f64) -> RestitutionLaw {
    RestitutionLaw::constant(c, ct)
}

/// A simulation of `cfg` with the given spheres (position, velocity), free and without spin,
/// at t = 0 (`shot.count` set to their number).
pub fn with_spheres(cfg: &Config, spheres: &[([f64; 3], [f64; 3])]) -> Simulation {
    let mut cfg = cfg.clone();
    cfg.shot.count = spheres.len() as u32;
    let states: Vec<LazyState> = spheres
        .iter()
        .map(|&(r, v)| LazyState {
            r,
            v,
            t: 0.0,
            last_collision: f64::NEG_INFINITY,
            sliding: false,
            resting: false,
            support: None,
            spin: [0.0; 3],
        })
        .collect();
    Simulation::from_states(&cfg, 0.0, &states).unwrap()
}

/// A chamber configuration with every surface elastic, no TC model, and a static floor.
pub fn chamber(n: u32, radius_m: f64, height_m: f64, g: f64) -> Config {
    Config {
        domain: Domain::Chamber { radius_m, height_m },
        shot: Shot { count: n, diameter_m: 0.003, density_kg_m3: 7800.0, inertia_factor: 0.4 },
        gravity: Gravity { g_m_s2: g },
        sonotrode: Sonotrode {
            amplitude_m: 0.0,
            frequency_hz: 20e3,
            phase_rad: 0.0,
            waveform: Waveform::Triangle,
            profile: Profile::Uniform,
        },
        restitution: Restitution { pair: ELASTIC, side_wall: ELASTIC, cover: ELASTIC, sonotrode: ELASTIC },
        collapse: Collapse { tc_s: 0.0 },
        initial: Initial { rms_speed_m_s: 1.0 },
        run: Run { seed: 7, duration_s: 1.0, warmup_s: 0.0 },
        parts: vec![],
    }
}

/// An elastic periodic box of `n` spheres at packing fraction `phi`, no gravity.
pub fn periodic_box(n: u32, phi: f64) -> Config {
    let mut c = chamber(n, 1.0, 1.0, 0.0);
    c.domain = Domain::PeriodicBox { packing_fraction: phi };
    c
}

/// Time the segment r + v τ, τ ∈ [0, dt], spends with x_a in [lo_a, hi_a) for each axis (the
/// exact occupancy of a slab by a free flight without gravity, for contact densities).
pub fn time_in_box(r: [f64; 3], v: [f64; 3], dt: f64, lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let (mut from, mut to) = (0.0f64, dt);
    for a in 0..3 {
        if v[a] == 0.0 {
            if r[a] < lo[a] || r[a] >= hi[a] {
                return 0.0;
            }
            continue;
        }
        let (t1, t2) = ((lo[a] - r[a]) / v[a], (hi[a] - r[a]) / v[a]);
        from = from.max(t1.min(t2));
        to = to.min(t1.max(t2));
    }
    (to - from).max(0.0)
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

/// Meshes for the parts tests, built from their definition (no files).
pub mod meshes {
    use sonopeen_geometry::TriMesh;

    /// The axis-aligned box [lo, hi], closed, normals outwards.
    pub fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> TriMesh {
        TriMesh::cuboid(lo, hi)
    }

    /// A square plate of side `side` (two triangles, open) centred at `centre`, tilted by
    /// `tilt` radians about the x axis: its normal is (0, −sin θ, cos θ).
    pub fn tilted_square(centre: [f64; 3], side: f64, tilt: f64) -> TriMesh {
        let (s, c) = tilt.sin_cos();
        let h = 0.5 * side;
        let at = |x: f64, y: f64| [centre[0] + x, centre[1] + y * c, centre[2] + y * s];
        TriMesh::new(vec![at(-h, -h), at(h, -h), at(h, h), at(-h, h)], vec![[0, 1, 2], [0, 2, 3]])
            .expect("a square is a valid mesh")
    }

    /// A closed geodesic sphere of radius `radius` about `centre`: an icosahedron whose
    /// faces are split `levels` times, the vertices pushed onto the sphere.
    pub fn icosphere(centre: [f64; 3], radius: f64, levels: u32) -> TriMesh {
        let p = (1.0 + 5f64.sqrt()) / 2.0;
        let mut v: Vec<[f64; 3]> = vec![
            [-1.0, p, 0.0],
            [1.0, p, 0.0],
            [-1.0, -p, 0.0],
            [1.0, -p, 0.0],
            [0.0, -1.0, p],
            [0.0, 1.0, p],
            [0.0, -1.0, -p],
            [0.0, 1.0, -p],
            [p, 0.0, -1.0],
            [p, 0.0, 1.0],
            [-p, 0.0, -1.0],
            [-p, 0.0, 1.0],
        ];
        let mut t: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..levels {
            let mut mid = std::collections::HashMap::new();
            let mut split = |a: u32, b: u32, v: &mut Vec<[f64; 3]>| {
                *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let (x, y) = (v[a as usize], v[b as usize]);
                    v.push([(x[0] + y[0]) / 2.0, (x[1] + y[1]) / 2.0, (x[2] + y[2]) / 2.0]);
                    (v.len() - 1) as u32
                })
            };
            let mut next = Vec::with_capacity(4 * t.len());
            for &[a, b, c] in &t {
                let (ab, bc, ca) = (split(a, b, &mut v), split(b, c, &mut v), split(c, a, &mut v));
                next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            t = next;
        }
        let v = v
            .into_iter()
            .map(|x| {
                let n = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
                [centre[0] + radius * x[0] / n, centre[1] + radius * x[1] / n, centre[2] + radius * x[2] / n]
            })
            .collect();
        TriMesh::new(v, t).expect("an icosphere is a valid mesh")
    }
}

/// A chamber whose cavity is `mesh` (placed in metres, its floor at z = 0), otherwise as
/// [`chamber`].
pub fn mesh_chamber(n: u32, mesh: sonopeen_geometry::TriMesh, g: f64) -> Config {
    let mut c = chamber(n, 1.0, 1.0, g);
    c.domain = Domain::Mesh(MeshChamber {
        mesh: String::new(),
        mesh_sha256: String::new(),
        unit: sonopeen_engine::parts::LengthUnit::Metre,
        scale: 1.0,
        rotate_deg: [0.0; 3],
        translate_m: [0.0; 3],
        placed: std::sync::Arc::new(mesh),
    });
    c
}
