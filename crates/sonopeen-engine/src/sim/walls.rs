//! Times of impact on the surfaces: the analytic cylinder's side wall and cover
//! ([`sonopeen_geometry::sphere_cylinder`]), the sonotrode ([`crate::sonotrode`]), a held
//! sphere's exit from its face, and the triangles of parts and mesh chambers
//! ([`crate::parts::Features`]), each folded into a [`Candidate`].

use super::*;
use crate::parts::{LIST_BLOCK, SearchBox};

/// The box a centre on `flight` sweeps over τ ∈ [from, to]: x and y are linear in τ, z a
/// parabola with its apex at τ = v_z / g (and along a slope, each axis its own).
#[inline]
pub(super) fn swept_box(flight: &Parabola, from: f64, to: f64) -> ([f64; 3], [f64; 3]) {
    let to = to.max(from);
    if !to.is_finite() {
        return ([f64::NEG_INFINITY; 3], [f64::INFINITY; 3]);
    }
    let (a, _) = flight.at(from);
    let (b, _) = flight.at(to);
    let mut lo = [a[0].min(b[0]), a[1].min(b[1]), a[2].min(b[2])];
    let mut hi = [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])];
    for k in 0..3 {
        if flight.a[k] != 0.0 {
            let turn = -flight.v[k] / flight.a[k];
            if turn > from && turn < to {
                let x = flight.at(turn).0[k];
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
    }
    lo = lo.map(|x| x - 1e-12 * x.abs());
    hi = hi.map(|x| x + 1e-12 * x.abs());
    (lo, hi)
}

/// Entries of a cell's feature list gathered, and their records prefetched, before they are
/// solved ([`Simulation::part_time`]).
const GATHER: usize = 32;

/// Bound on the ramps walked for one feature of a part on the sonotrode
/// ([`Simulation::mounted_time_of_impact`]).
const MAX_MOUNTED_RAMPS: usize = 1 << 20;

impl Simulation {
    /// Sphere i's earliest wall contact and which wall, from its own time stamp.
    pub(super) fn wall_time(&self, i: usize) -> Candidate {
        let p = &self.p[i];
        let mut best = (f64::INFINITY, Partner::NOTHING);
        match self.surfaces.walls {
            Walls::Box { .. } => return Candidate::new(best.0, best.1, 0),
            Walls::Floor => {}
            Walls::Chamber { rw2, cover_z } => best = self.cylinder_time(i, rw2, cover_z),
        }
        // Sonotrode, eq (2): ramp by ramp, only inside the band it sweeps. A held sphere
        // is on the floor already, or on a face above the band; on a face, it moves on until
        // its centre leaves the face's shadow.
        if self.resting[i] {
            // With friction, its slip phase may end first ([`crate::rolling`]).
            if let Some(h) = self.held_motion(i)
                && p.t + h.slip_end < best.0
            {
                best = (p.t + h.slip_end, Partner::SLIP_END);
            }
            let f = self.support[i];
            if f != NO_FACE {
                let (tau, edge) = self.surfaces.features.exit_time(
                    f,
                    &Parabola { r: p.r, v: p.v, a: self.acc_of(i) },
                    2.0 * self.half_sigma,
                );
                if p.t + tau < best.0 {
                    return Candidate::new(p.t + tau, Partner::SUPPORT_EXIT, edge);
                }
            }
            return Candidate::new(best.0, best.1, 0);
        }
        let vert = Vertical { z: p.r[2], vz: p.v[2], t0: p.t, g: self.g };
        let plate = self.surfaces.plate.next_contact(&vert, || self.path(i), self.half_sigma, p.t);
        if plate < best.0 {
            best = (plate, Partner::SONOTRODE);
        }
        Candidate::new(best.0, best.1, 0)
    }

    /// [`Simulation::wall_time`] without the sonotrode, for a free sphere.
    #[inline]
    pub(super) fn cylinder_walls(&self, i: usize) -> Candidate {
        match self.surfaces.walls {
            Walls::Chamber { rw2, cover_z } => {
                let (t, wall) = self.cylinder_time(i, rw2, cover_z);
                Candidate::new(t, wall, 0)
            }
            Walls::Box { .. } | Walls::Floor => Candidate::NONE,
        }
    }

    /// Folds a free sphere's sonotrode contact into `best`, as if it had come right after
    /// the cylinder's walls: it keeps a tie against those, and wins one against a sphere.
    #[inline]
    pub(super) fn plate_after(&self, i: usize, best: &mut Candidate) {
        if matches!(self.surfaces.walls, Walls::Box { .. }) {
            return;
        }
        let p = &self.p[i];
        let vert = Vertical { z: p.r[2], vz: p.v[2], t0: p.t, g: self.g };
        if !self.surfaces.plate.may_touch_by(&vert, self.half_sigma, p.t, best.t) {
            return;
        }
        let plate = self.surfaces.plate.next_contact(&vert, || self.path(i), self.half_sigma, p.t);
        let walls_first = matches!(best.partner, Partner::SIDE_WALL | Partner::COVER);
        if plate < best.t || (plate == best.t && plate.is_finite() && !walls_first) {
            *best = Candidate::new(plate, Partner::SONOTRODE, 0);
        }
    }

    /// First contact of sphere i with the analytic cylinder's side wall or cover.
    #[inline(always)]
    pub(super) fn cylinder_time(&self, i: usize, rw2: f64, cover_z: f64) -> (f64, Partner) {
        let p = &self.p[i];
        let cylinder = Cylinder { radius2: rw2, top: cover_z };
        // Side wall, eq (1). A sliding sphere is on it already; one held on a slope
        // accelerates horizontally too.
        let side = if self.sliding[i] {
            f64::INFINITY
        } else if self.accelerated(i) {
            sphere_cylinder::accelerated_side_time(&cylinder, p.r, p.v, self.acc_of(i))
        } else {
            sphere_cylinder::side_time(&cylinder, p.r, p.v)
        };
        // Cover, eq (3) (none where a part replaces it).
        let az = if self.resting[i] { self.acc_of(i)[2] } else { -self.g };
        let cover = sphere_cylinder::top_time(&cylinder, p.r[2], p.v[2], az);
        if p.t + cover < p.t + side {
            (p.t + cover, Partner::COVER)
        } else {
            (p.t + side, Partner::SIDE_WALL)
        }
    }

    /// Folds into `best` sphere i's first contact with the parts' features listed in its
    /// cell, before it leaves the cell at `t_cross`. A free flight is solved exactly per
    /// feature ([`Features::time_of_impact`], from the sphere's time stamp, so the result is
    /// a function of its lazy state alone); a sphere sliding on the side wall is advanced
    /// conservatively ([`Simulation::sliding_part_time`]).
    pub(super) fn part_time(&self, i: usize, best: &mut Candidate, t_cross: f64) {
        // Most cells list no feature: nothing to do there, not even the window (its swept
        // box and chord were 4 % of the instructions of `table1-n1000-pin`).
        let listed = self.surfaces.features.listed_in_cell(self.p[i].cell as usize);
        if listed.is_empty() {
            return;
        }
        if self.sliding[i] {
            self.sliding_part_time(i, best, t_cross);
            return;
        }
        let p = &self.p[i];
        let flight = Parabola { r: p.r, v: p.v, a: self.acc_of(i) };
        let t_max = t_cross - p.t;
        // The box the centre sweeps from now to the cell exit: features whose grown boxes
        // miss it cannot be touched in this cell.
        let from = (self.time - p.t).max(0.0);
        // The window ends at the cell exit or at the best contact so far, whichever comes
        // first. Over it, the box the centre sweeps, and the chord of its flight with the
        // parabola's sagitta g Δ²/8: features whose grown boxes miss the box, and edges and
        // vertices further than ρ + sagitta from the chord, cannot be touched in it, and
        // skip their quartics. Each contact found shortens the window (faces come first in
        // the lists: their quadratics are cheap, and a face hit leaves few edges near).
        let window = |best: f64| {
            let end = t_max.min(best - p.t);
            let (lo, hi) = swept_box(&flight, from, end);
            let swept = SearchBox::around(lo, hi);
            let chord = end.is_finite().then(|| {
                let span = end - from;
                (
                    flight.at(from).0,
                    flight.at(end).0,
                    self.half_sigma * (1.0 + 1e-9) + 0.125 * self.g * span * span,
                )
            });
            (swept, chord, end)
        };
        let (mut swept, mut chord, mut end) = window(best.t);
        let stroke = self.surfaces.plate.amplitude() * (1.0 + 1e-9);
        // A sphere held on a face moves parallel to it, and to every face of the same
        // orientation: those it never meets (the ones in its plane hold it already).
        let own = self.held_normal(i);
        // The list is read in batches: first the entries whose boxes meet the window's are
        // gathered, block by block (a block whose box misses the window's is skipped
        // unread, `Features::blocks_in_cell`), and their features' records asked for
        // (`Features::prefetch`), so that the records of a batch come from memory together
        // rather than one after another; then they are solved in the list's order. The
        // window only shrinks, so each is tested again against the window as it is by then:
        // the features solved, and the order, are those of a single pass.
        let blocks = self.surfaces.features.blocks_in_cell(self.p[i].cell as usize);
        let mut gathered = [0u32; GATHER];
        let mut next = 0;
        while next < blocks.len() {
            let mut n = 0;
            while next < blocks.len() && n + LIST_BLOCK <= GATHER {
                if blocks[next].meets(&swept) {
                    let first = next * LIST_BLOCK;
                    for (k, entry) in listed[first..listed.len().min(first + LIST_BLOCK)].iter().enumerate() {
                        if entry.meets(&swept) {
                            self.surfaces.features.prefetch(entry.f);
                            gathered[n] = (first + k) as u32;
                            n += 1;
                        }
                    }
                }
                next += 1;
            }
            for &k in &gathered[..n] {
                let entry = &listed[k as usize];
                // Whether the feature's grown box meets the box the centre sweeps.
                if !entry.meets(&swept) {
                    continue;
                }
                let f = entry.f;
                if let Some(m) = own
                    && (self
                        .surfaces
                        .features
                        .hold_normal(f)
                        .is_some_and(|mf| dot(m, mf) > 1.0 - PARALLEL_FACES)
                        || self.surfaces.features.in_plane(
                            f,
                            self.held_on[i],
                            m,
                            crate::parts::HOLD_FLATNESS_SIGMA * 2.0 * self.half_sigma,
                        ))
                {
                    continue;
                }
                let moving = entry.moving();
                // A static edge that a free flight passes beside one of its faces, all along
                // the window, is never the first contact (`Features::beside_edge`); the
                // others skip their quartics if the chord keeps them out of reach.
                if let Some((a, b, reach)) = chord
                    && !entry.face()
                    && ((own.is_none()
                        && !moving
                        && self.surfaces.features.beside_edge(f, &flight, from, end, self.half_sigma))
                        || !self.surfaces.features.may_touch(
                            f,
                            a,
                            b,
                            if moving { reach + stroke } else { reach },
                        ))
                {
                    continue;
                }
                // Only contacts before the best so far matter: the search stops there (with
                // room for the rounding of best − t, so that no contact earlier than best is
                // missed), which ends a quartic's search early without moving its roots.
                let limit = t_max.min((best.t - p.t) * (1.0 + 4.0 * f64::EPSILON));
                let tau = if moving {
                    self.mounted_time_of_impact(f, &flight, p.t, limit)
                } else {
                    self.surfaces.features.time_of_impact(f, &flight, self.half_sigma, limit)
                };
                if p.t + tau < best.t {
                    *best = Candidate::new(p.t + tau, Partner::FEATURE, f);
                    (swept, chord, end) = window(best.t * (1.0 + 4.0 * f64::EPSILON) + f64::MIN_POSITIVE);
                }
            }
        }
    }

    /// First contact within τ ∈ [0, t_max] of a sphere on `flight` (from its time stamp t0)
    /// with feature f of a part on the sonotrode, which is at its place plus s(t) ẑ.
    ///
    /// On ramp k of the saw-tooth, s = s_k + v_k (t − t_k) is linear, so the centre's motion
    /// relative to the feature, r(t) − s(t) ẑ, is a parabola with the same acceleration and
    /// the velocity v − v_k ẑ: its contact on the ramp is the static feature's exact time of
    /// impact ([`Features::time_of_impact`]) on that relative flight, over the ramp alone.
    /// Ramps are walked only while the centre is within reach of the feature at some phase
    /// ([`Features::within_reach`]); out of reach, the centre flies straight to where it comes
    /// back ([`Features::reach_entry`]), as the plate's band is skipped (`crate::sonotrode`).
    /// A flight past the feature therefore costs a few ramps, not one per 25 µs. A static
    /// plate (A = 0) leaves a static feature.
    pub(super) fn mounted_time_of_impact(&self, f: u32, flight: &Parabola, t0: f64, t_max: f64) -> f64 {
        let (plate, features, radius) = (&self.surfaces.plate, &self.surfaces.features, self.half_sigma);
        if plate.is_static() {
            return features.time_of_impact(f, flight, radius, t_max);
        }
        let stroke = plate.amplitude();
        let mut t = t0;
        let mut ramp: Option<i64> = None;
        let mut inside = features.within_reach(f, flight.r, radius, stroke);
        for _ in 0..MAX_MOUNTED_RAMPS {
            if !inside {
                let tau = t - t0;
                let (r, v) = flight.at(tau);
                let dt =
                    features.reach_entry(f, &Parabola { r, v, a: flight.a }, radius, stroke, t_max - tau);
                if !(tau + dt <= t_max) {
                    return f64::INFINITY;
                }
                t = t0 + (tau + dt);
                ramp = None;
            }
            let k = ramp.unwrap_or_else(|| plate.ramp_index(t));
            let t_lo = t.max(plate.ramp_start(k));
            let t_end = plate.ramp_start(k + 1);
            let tau = t_lo - t0;
            if !(tau <= t_max) {
                return f64::INFINITY;
            }
            let (r, v) = flight.at(tau);
            let (s, vs) = plate.stroke_on_ramp(k, t_lo);
            let relative = Parabola { r: [r[0], r[1], r[2] - s], v: [v[0], v[1], v[2] - vs], a: flight.a };
            let span = (t_end - t_lo).min(t_max - tau);
            let hit = features.time_of_impact(f, &relative, radius, span);
            if hit <= span {
                return tau + hit;
            }
            ramp = Some(k + 1);
            t = t_end;
            if !(t - t0 <= t_max) {
                return f64::INFINITY;
            }
            inside = features.within_reach(f, flight.at(t - t0).0, radius, stroke);
        }
        // A centre within reach of one feature for 2^20 ramps (26 s): look again from there.
        t - t0
    }

    /// First contact, before `t_end`, of a sphere sliding on the side wall with the faces
    /// listed in its cell, by conservative advancement as in
    /// [`Simulation::sliding_pair_time`]: with D the distance from the centre to the nearest
    /// face, |D′| ≤ V (its speed bound over the window) and D″ ≤ |a| + V²/D ≤ ω² rw + g +
    /// 2V²/σ while D ≥ σ/2, so the step s = (D′ + √(D′² + 2A gap))/A never passes a contact.
    pub(super) fn sliding_part_time(&self, i: usize, best: &mut Candidate, t_end: f64) {
        let p = &self.p[i];
        let cell = p.cell as usize;
        let t_end = t_end.min(best.t);
        let mut tau = p.t.max(self.search_from);
        if tau >= t_end {
            return;
        }
        let (_, v) = self.at(i, tau);
        let horizontal = (v[0] * v[0] + v[1] * v[1]).sqrt();
        let vz = v[2].abs().max((v[2] - self.g * (t_end - tau)).abs());
        let speed = horizontal + vz;
        let accel =
            horizontal * horizontal / self.rw + self.g + 2.0 * speed * speed / (2.0 * self.half_sigma);
        let tol = SLIDE_CONTACT_TOLERANCE * 2.0 * self.half_sigma;
        for _ in 0..SLIDE_SEARCH_ITERATIONS {
            let (r, v) = self.at(i, tau);
            // The nearest face and the rate at which the distance to it changes.
            let Some((dist, f, d)) = self.surfaces.features.nearest_face(r, cell, None) else { return };
            let rate = dot(d, v) / dist;
            let gap = dist - self.half_sigma;
            if gap <= tol && rate < 0.0 {
                *best = Candidate::new(tau, Partner::FEATURE, f);
                return;
            }
            let slack = gap.max(0.0) + tol;
            let step = (rate + (rate * rate + 2.0 * accel * slack).sqrt()) / accel;
            tau += step.max(f64::EPSILON * tau.abs());
            if tau >= t_end {
                return;
            }
        }
        *best = Candidate::new(tau, Partner::RECHECK, 0);
    }
}
