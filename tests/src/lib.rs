//! Shared helpers for sonopeen's validation tests (`tests/tests/*.rs`).
//!
//! Every test there checks the engine against theory or an exact solution: conservation
//! laws, the hard-sphere equation of state, the barometric law and analytic trajectories.

#![forbid(unsafe_code)]

use sonopeen_engine::config::*;
use sonopeen_engine::{Collision, EventKind, LazyState, Simulation};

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

/// The contact theorem p = kT ρ(σ/2) on the flat faces of the axis-aligned box [lo, hi], for an
/// elastic gas without gravity, with the gas `inside` the box (a chamber) or outside it (a
/// part). On each face, over its central part (`edge` clear of the face's edges): the
/// pressure, Σ m |Δv_n| over the impacts there per area and time, against kT times the density
/// of centres at contact, from the exact time the centres spend in two slabs [ρ, ρ + δ) and
/// [ρ + δ, ρ + 2δ) beside the face ([`time_in_box`]), extrapolated linearly to contact:
/// ρ(σ/2) ≈ (3 ρ₁ − ρ₂)/2. An impact belongs to the face whose plane its centre touches, at
/// ρ from it within 1 nm, inside the face's central part.
pub struct ContactTheorem {
    lo: [f64; 3],
    hi: [f64; 3],
    inside: bool,
    /// Faces as (axis, side), side 0 the low one.
    faces: Vec<(usize, usize)>,
    rho: f64,
    delta: f64,
    edge: f64,
    mass: f64,
    /// Time in each face's two slabs, and the normal momentum given to it.
    occupancy: Vec<[f64; 2]>,
    push: Vec<f64>,
    /// Each sphere's state since its last event: position, velocity, time.
    last: Vec<([f64; 3], [f64; 3], f64)>,
    from_s: f64,
}

impl ContactTheorem {
    /// Starts at the simulation's present time. `rho` is the contact distance σ/2, `delta` the
    /// slabs' width, `mass` the shot's.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        sim: &Simulation,
        lo: [f64; 3],
        hi: [f64; 3],
        inside: bool,
        faces: Vec<(usize, usize)>,
        rho: f64,
        delta: f64,
        edge: f64,
        mass: f64,
    ) -> ContactTheorem {
        let t0 = sim.time();
        ContactTheorem {
            lo,
            hi,
            inside,
            occupancy: vec![[0.0; 2]; faces.len()],
            push: vec![0.0; faces.len()],
            faces,
            rho,
            delta,
            edge,
            mass,
            last: sim.states().iter().map(|s| (s.r, s.v, t0)).collect(),
            from_s: t0,
        }
    }

    /// Slab k (0 the nearer) beside face (a, side), as a box.
    fn slab(&self, a: usize, side: usize, k: usize) -> ([f64; 3], [f64; 3]) {
        let mut lo = [0, 1, 2].map(|b| self.lo[b] + self.edge);
        let mut hi = [0, 1, 2].map(|b| self.hi[b] - self.edge);
        let (near, far) = (self.rho + k as f64 * self.delta, self.rho + (k + 1) as f64 * self.delta);
        (lo[a], hi[a]) = match (self.inside, side) {
            (true, 0) => (self.lo[a] + near, self.lo[a] + far),
            (true, _) => (self.hi[a] - far, self.hi[a] - near),
            (false, 0) => (self.lo[a] - far, self.lo[a] - near),
            (false, _) => (self.hi[a] + near, self.hi[a] + far),
        };
        (lo, hi)
    }

    fn integrate(&mut self, s: usize, until: f64) {
        let (r, v, t) = self.last[s];
        for f in 0..self.faces.len() {
            let (a, side) = self.faces[f];
            for k in 0..2 {
                let (lo, hi) = self.slab(a, side, k);
                self.occupancy[f][k] += time_in_box(r, v, until - t, lo, hi);
            }
        }
    }

    /// One event of the run.
    pub fn observe(&mut self, e: &Collision) {
        for (s, after) in [(e.i as usize, e.after_i)]
            .into_iter()
            .chain((e.kind == EventKind::Pair).then_some((e.j as usize, e.after_j)))
        {
            self.integrate(s, e.time);
            self.last[s] = (after.r, after.v, e.time);
        }
        if e.kind == EventKind::Pair || e.grazing {
            return;
        }
        let r = e.after_i.r;
        let on = self.faces.iter().position(|&(a, side)| {
            let plane = if side == 0 { self.lo[a] } else { self.hi[a] };
            ((r[a] - plane).abs() - self.rho).abs() < 1e-9
                && (0..3)
                    .filter(|&b| b != a)
                    .all(|b| r[b] >= self.lo[b] + self.edge && r[b] < self.hi[b] - self.edge)
        });
        if let Some(f) = on {
            let a = self.faces[f].0;
            self.push[f] += self.mass * (e.v_i_before[a] - e.after_i.v[a]).abs();
        }
    }

    /// p / (kT ρ(σ/2)) on each face, up to the simulation's present time, printed.
    pub fn ratios(mut self, sim: &Simulation, kt: f64) -> Vec<f64> {
        let t_end = sim.time();
        for s in 0..self.last.len() {
            self.integrate(s, t_end);
        }
        let duration = t_end - self.from_s;
        let mut out = Vec::with_capacity(self.faces.len());
        for (f, &(a, side)) in self.faces.iter().enumerate() {
            let area: f64 =
                (0..3).filter(|&b| b != a).map(|b| self.hi[b] - self.lo[b] - 2.0 * self.edge).product();
            let p = self.push[f] / (area * duration);
            let [rho1, rho2] = self.occupancy[f].map(|o| o / (area * self.delta * duration));
            let contact = 1.5 * rho1 - 0.5 * rho2;
            let ratio = p / (kt * contact);
            eprintln!(
                "face {}{}: p = {p:.5e} Pa, kT ρ(σ/2) = {:.5e} Pa, ratio {ratio:.4}",
                ["-", "+"][side],
                ["x", "y", "z"][a],
                kt * contact
            );
            out.push(ratio);
        }
        out
    }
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
