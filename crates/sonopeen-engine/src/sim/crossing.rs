//! Cell crossings: when a sphere's centre leaves its cell (or its neighbour shell), and
//! moving it into the next, where only the cells that became adjacent are scanned.

use super::*;

impl Simulation {
    /// When sphere i leaves its cell, and through which face.
    ///
    /// Unlike contacts, cell exits are solved from the current time, not from the sphere's
    /// time stamp: since its stamp a sphere may well have left and re-entered through the
    /// same face, which the overlap rule of [`first_entry`] would mistake for a crossing
    /// now. Exits only decide which cells are scanned, never when a collision happens.
    pub(super) fn crossing_time(&self, i: usize) -> (f64, u8) {
        if !self.sliding[i] && !self.resting[i] {
            return self.free_crossing_time(i);
        }
        let (r, v) = self.at(i, self.time);
        let c = self.ucell[i];
        let mut best = (f64::INFINITY, 0u8);
        let sliding = self.sliding[i];
        let acc = self.acc_of(i);
        for a in 0..3 {
            let lo = self.grid.exit_lower(a, c[a]);
            let hi = self.grid.exit_upper(a, c[a]);
            for (dir, face) in [(-1, 2 * a as u8), (1, 2 * a as u8 + 1)] {
                if self.grid.is_outer_face(a, c[a], dir) {
                    continue;
                }
                let plane = if dir < 0 { lo } else { hi };
                let t = if sliding && a < 2 {
                    self.circle_exit(r, v, a, plane, dir)
                } else {
                    let acc = acc[a];
                    // Gap to the lower face, x(τ) − lo; to the upper face, hi − x(τ).
                    if dir < 0 {
                        first_entry(r[a] - lo, v[a], 0.5 * acc)
                    } else {
                        first_entry(hi - r[a], -v[a], -0.5 * acc)
                    }
                };
                if t < best.0 {
                    best = (t, face);
                }
            }
        }
        (self.time + best.0, best.1)
    }

    /// [`Simulation::crossing_time`] of a sphere in free flight, the common case, with the
    /// same arithmetic and so the same bits. Across x and y it moves straight: of the two
    /// faces only the one it heads for can be crossed, at τ = (plane − x) / v (0 if it is
    /// on or past it already, as [`first_entry`] has it), chosen by selects rather than by
    /// a branch on the sign of v, a coin toss. Along z, gravity bends the path: both faces
    /// are solved, as in the general case.
    #[inline]
    pub(super) fn free_crossing_time(&self, i: usize) -> (f64, u8) {
        let p = &self.p[i];
        let (r, v) = crate::math::free_flight(p.r, p.v, self.g, self.time - p.t);
        let c = self.ucell[i];
        let mut best = (f64::INFINITY, 0u8);
        for a in 0..2 {
            let lo = self.grid.exit_lower(a, c[a]);
            let hi = self.grid.exit_upper(a, c[a]);
            let down = v[a] < 0.0;
            // first_entry(x − lo, v, 0) going down, first_entry(hi − x, −v, −0) going up.
            let (gap, rate) = if down { (r[a] - lo, v[a]) } else { (hi - r[a], -v[a]) };
            let t = if rate < 0.0 { if gap <= 0.0 { 0.0 } else { -gap / rate } } else { f64::INFINITY };
            let outer = self.grid.is_outer_face(a, c[a], if down { -1 } else { 1 });
            let t = if outer { f64::INFINITY } else { t };
            if t < best.0 {
                best = (t, 2 * a as u8 + (!down) as u8);
            }
        }
        let lo = self.grid.exit_lower(2, c[2]);
        let hi = self.grid.exit_upper(2, c[2]);
        let acc = -self.g;
        // A sphere that rises through the upper face does so before it could fall back
        // through the lower one, so that one is solved only when it does not (under gravity;
        // without it, at most one of the two is finite anyway).
        let up = if self.grid.is_outer_face(2, c[2], 1) {
            f64::INFINITY
        } else {
            first_entry(hi - r[2], -v[2], -0.5 * acc)
        };
        let down = if up.is_finite() || self.grid.is_outer_face(2, c[2], -1) {
            f64::INFINITY
        } else {
            first_entry(r[2] - lo, v[2], 0.5 * acc)
        };
        if down < best.0 {
            best = (down, 4);
        }
        if up < best.0 {
            best = (up, 5);
        }
        (self.time + best.0, best.1)
    }

    /// Time until a sphere sliding on the circle of radius rw, at (r, v) now, crosses the
    /// plane x_a = `plane` moving in direction `dir`: the angles where rw cos φ (or rw sin φ)
    /// equals the plane, reached going round at ω. A root at the current point (the face
    /// just crossed) is skipped.
    pub(super) fn circle_exit(&self, r: [f64; 3], v: [f64; 3], a: usize, plane: f64, dir: i32) -> f64 {
        use std::f64::consts::{PI, TAU};
        let rw = self.rw;
        let omega = (r[0] * v[1] - r[1] * v[0]) / (rw * rw);
        if omega == 0.0 || plane.abs() >= rw {
            return f64::INFINITY;
        }
        let phi = r[1].atan2(r[0]);
        let roots = if a == 0 {
            let th = (plane / rw).acos();
            [th, -th]
        } else {
            let th = (plane / rw).asin();
            [th, PI - th]
        };
        let mut best = f64::INFINITY;
        for th in roots {
            // The sphere crosses this plane in direction `dir` only if its velocity there
            // points that way.
            let vel = if a == 0 { -omega * th.sin() } else { omega * th.cos() };
            if (vel > 0.0) != (dir > 0) {
                continue;
            }
            let mut delta = if omega > 0.0 { th - phi } else { phi - th };
            delta = delta.rem_euclid(TAU);
            if delta < 1e-12 {
                delta += TAU;
            }
            best = best.min(delta / omega.abs());
        }
        best
    }

    /// Moves sphere i into the neighbouring cell through `face`, and scans the 9 cells that
    /// have just become adjacent.
    pub(super) fn cross(&mut self, i: usize, face: u8) {
        self.counters.crossings += 1;
        if face == SHELL_EXIT {
            self.make_shell(i);
            if self.shells_overflowed {
                // Some sphere has more neighbours than a list holds (a packing denser than
                // any fluid): cells from here on, which find the very same events.
                self.fall_back_to_cells();
            } else {
                self.after_new_shell(i);
            }
            return;
        }
        let a = (face / 2) as usize;
        let dir = if face.is_multiple_of(2) { -1 } else { 1 };
        let old = self.p[i].cell as usize;
        self.ucell[i][a] += dir;
        let c = self.ucell[i];
        let new = self.grid.index(c).expect("crossing stays inside the grid");
        self.grid.remove(old, i as u32);
        self.grid.insert(new, i as u32);
        self.p[i].cell = new as u32;
        if self.sliding[i] {
            // All of a sliding sphere's pairs are windowed searches: redo them all.
            self.predict(i);
            return;
        }
        let s = self.slot[i];
        let mut best = Candidate::new(s.t_event, s.partner, s.partner_count);
        let (t_cross, face) = self.crossing_time(i);
        // The stencil of the new cell, with axis a narrowed to the layer ahead.
        let mut st = self.grid.stencil(c);
        let ahead = st[a][(1 + dir) as usize];
        st[a] = [ahead, -1, -1];
        let mut batch = self.batch.take().expect("scans do not nest");
        self.scan(i, &st, &mut best, t_cross, false, &mut batch);
        self.batch = Some(batch);
        // Searches against sliding spheres were windowed up to this crossing: renew them
        // over the whole stencil.
        if self.n_sliding > 0 {
            self.scan_stencil(i, &mut best, t_cross, true);
        }
        // The parts' features listed in the cell just entered, up to its exit.
        if !self.surfaces.features.is_empty() {
            self.part_time(i, &mut best, t_cross);
        }
        self.commit(i, best, t_cross, face);
    }
}
