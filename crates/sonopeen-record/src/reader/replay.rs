//! Replay: every collision of a recording applied to the lazy states of its spheres from a
//! keyframe on, so that the exact state of every sphere is known at any time
//! ([`sonopeen_engine::math::lazy_flight`], the engine's own evaluation).

use super::*;

/// What [`Replayer::on_keyframe`] calls at each keyframe after the first.
pub(super) type KeyframeCheck<'a> = Box<dyn FnMut(&Keyframe, &[LazyState]) + 'a>;

/// A stretch of a finished recording between two keyframes (see [`Recording::segments`]).
#[derive(Clone, Debug)]
pub struct Segment {
    /// Time of its first keyframe, s, to the nanosecond (the chunk index's resolution).
    pub from_s: f64,
    /// Time of the next segment's first keyframe (or of the recording's last message), s,
    /// to the nanosecond.
    pub to_s: f64,
    chunks: Vec<mcap::records::ChunkIndex>,
}

/// A sphere's motion between two of its events, from (`r`, `v`) at time `t`: constant
/// acceleration `a` (a free flight: (0, 0, −g); held on the floor or a level face: 0; held on
/// a sloped face: the face's [`sonopeen_engine::parts::hold_acceleration`]), or, with
/// `slide_radius`, sliding on the side wall: at that distance from the axis with constant
/// angular speed, vertically in free fall ([`sonopeen_engine::math::slide_flight`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flight {
    pub r: [f64; 3],
    pub v: [f64; 3],
    pub t: f64,
    pub a: [f64; 3],
    pub slide_radius: Option<f64>,
}

impl Flight {
    /// Position and velocity at time `t`.
    pub fn at(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let dt = t - self.t;
        match self.slide_radius {
            Some(rw) => sonopeen_engine::math::slide_flight(self.r, self.v, -self.a[2], dt, rw),
            None => sonopeen_geometry::Parabola { r: self.r, v: self.v, a: self.a }.at(dt),
        }
    }
}

/// A collision with the full states of the spheres involved, rebuilt by replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayEvent {
    pub record: CollisionRecord,
    /// Position of sphere i at the event, m.
    pub r_i: [f64; 3],
    /// Position of sphere j (equal to `r_i` for a wall), m.
    pub r_j: [f64; 3],
    /// Velocity of sphere i just before, m/s.
    pub v_i_before: [f64; 3],
    /// Velocity of sphere j just before (zero for a wall), m/s.
    pub v_j_before: [f64; 3],
    /// Velocity of sphere i just after, m/s.
    pub v_i_after: [f64; 3],
    /// Velocity of sphere j just after (zero for a wall), m/s.
    pub v_j_after: [f64; 3],
    /// The sonotrode's velocity at the event, m/s: under the centre for a sonotrode impact,
    /// and for an impact on a part on the sonotrode its stroke's (zero for other kinds).
    pub wall_velocity: f64,
    /// For a part impact, the contact point on the triangle hit (the point of it closest to
    /// the centre) and the unit normal from the centre into the part; zero otherwise.
    pub contact: [f64; 3],
    pub normal: [f64; 3],
    /// Angular velocities of spheres i and j just before the event, rad/s (zero for j at a
    /// wall, and for both in a run without spin).
    pub spin_i_before: [f64; 3],
    pub spin_j_before: [f64; 3],
    /// Angular velocity of sphere i just after, rad/s.
    pub spin_i_after: [f64; 3],
}

impl ReplayEvent {
    /// Speed of approach along the contact normal, ≥ 0 for an impact, relative to the wall
    /// (the sonotrode moves): what the restitution laws take, as
    /// [`sonopeen_engine::Collision::normal_speed`] gives it for the engine's events.
    pub fn normal_speed(&self) -> f64 {
        let (v, r) = (self.v_i_before, self.r_i);
        match self.record.event_kind() {
            Some(EventKind::Pair) => {
                let d = [self.r_j[0] - r[0], self.r_j[1] - r[1], self.r_j[2] - r[2]];
                let u = [v[0] - self.v_j_before[0], v[1] - self.v_j_before[1], v[2] - self.v_j_before[2]];
                (u[0] * d[0] + u[1] * d[1] + u[2] * d[2]) / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            }
            Some(EventKind::SideWall) => (v[0] * r[0] + v[1] * r[1]) / (r[0] * r[0] + r[1] * r[1]).sqrt(),
            Some(EventKind::Cover) => v[2],
            Some(EventKind::Sonotrode) => self.wall_velocity - v[2],
            // Relative to the part, which moves at ṡ ẑ if it is on the sonotrode.
            Some(EventKind::Part) => {
                v[0] * self.normal[0] + v[1] * self.normal[1] + (v[2] - self.wall_velocity) * self.normal[2]
            }
            None => f64::NAN,
        }
    }
}

/// Rebuilds states event by event. Each sphere's lazy state follows the engine's exactly:
/// at an event the position is advanced by the same free-flight arithmetic and the
/// velocity taken from the record.
pub struct Replayer<'a> {
    rec: &'a Recording,
    items: Box<dyn Iterator<Item = Result<Item, RecordError>> + 'a>,
    states: Vec<LazyState>,
    started: bool,
    /// The current block, and the offset of its next unread record.
    block: Payload,
    next: usize,
    g: f64,
    /// Radius of the circle sliding spheres run on.
    rw: f64,
    /// σ/2: the height of the centres the floor holds.
    half_sigma: f64,
    plate: Plate,
    /// Whether the shot spins (format version 4), its inertia factor κ, and the periodic
    /// box's side, which a pair's contact normal needs.
    spins: bool,
    kappa: f64,
    periodic_side: Option<f64>,
    /// Whether held spheres roll or slip with their support's friction (format version 5;
    /// in version 4 a held sphere moved without friction, its spin constant).
    rolls: bool,
    /// Keyframes met after the start, with the replayed states at their time (for checks).
    on_keyframe: Option<KeyframeCheck<'a>>,
    time: f64,
    /// Time of the latest keyframe read.
    last_keyframe: f64,
    /// The event just replayed, built in place: [`Replayer::next_until`] lends it rather
    /// than moving ~200 bytes through `Result<Option<…>>` at every event.
    current: ReplayEvent,
}

impl<'a> Replayer<'a> {
    pub(super) fn new(
        rec: &'a Recording,
        items: Box<dyn Iterator<Item = Result<Item, RecordError>> + 'a>,
    ) -> Self {
        Replayer {
            rec,
            items,
            states: Vec::new(),
            started: false,
            block: Payload::owned(Vec::new()),
            next: 0,
            g: rec.config.gravity.g_m_s2,
            rw: rec.config.domain.centre_radius(rec.config.shot.diameter_m),
            half_sigma: 0.5 * rec.config.shot.diameter_m,
            // A recording's configuration was validated on opening (`load_recorded`).
            plate: Plate::of(&rec.config).unwrap_or_else(|_| Plate::new(&rec.config.sonotrode)),
            spins: rec.config.spins(),
            kappa: rec.config.shot.inertia_factor,
            rolls: rec.config.spins() && rec.version >= 5,
            periodic_side: sonopeen_engine::law::periodic_side(&rec.config),
            on_keyframe: None,
            time: f64::NEG_INFINITY,
            last_keyframe: f64::NEG_INFINITY,
            current: ReplayEvent {
                record: bytemuck::Zeroable::zeroed(),
                r_i: [0.0; 3],
                r_j: [0.0; 3],
                v_i_before: [0.0; 3],
                v_j_before: [0.0; 3],
                v_i_after: [0.0; 3],
                v_j_after: [0.0; 3],
                wall_velocity: 0.0,
                contact: [0.0; 3],
                normal: [0.0; 3],
                spin_i_before: [0.0; 3],
                spin_j_before: [0.0; 3],
                spin_i_after: [0.0; 3],
            },
        }
    }

    /// Calls `f` at every keyframe met after the first, with the replayed lazy states at
    /// that instant: they should equal the keyframe's bit for bit.
    pub fn on_keyframe(mut self, f: impl FnMut(&Keyframe, &[LazyState]) + 'a) -> Self {
        self.on_keyframe = Some(Box::new(f));
        self
    }

    /// The lazy states as replayed so far.
    pub fn lazy_states(&self) -> &[LazyState] {
        &self.states
    }

    /// Every sphere's state at `t`, which must not precede the last event replayed.
    pub fn states_at(&self, t: f64) -> Vec<State> {
        let mut out = Vec::with_capacity(self.states.len());
        self.states_into(t, &mut out);
        out
    }

    /// [`Replayer::states_at`] into a buffer the caller keeps (cleared first).
    pub fn states_into(&self, t: f64, out: &mut Vec<State>) {
        out.clear();
        out.extend((0..self.states.len()).map(|i| {
            let (r, v) = self.flight_of(i, t);
            State { r, v }
        }));
    }

    /// Every sphere's angular velocity at `t` (not before the last event replayed), rad/s:
    /// its spin after its last event, turned by its support's friction while it is held
    /// (format 5; zero in a run without spin).
    pub fn spins_at(&self, t: f64) -> Vec<[f64; 3]> {
        self.states.iter().map(|s| self.spin_of(s, t)).collect()
    }

    /// Sphere i's current motion, from its last event on: what [`Replayer::states_at`]
    /// evaluates, as a description an analysis can integrate over.
    pub fn flight(&self, i: usize) -> Flight {
        let s = &self.states[i];
        if s.resting
            && let Some(a) = self.held_acceleration(s)
        {
            return Flight { r: s.r, v: s.v, t: s.t, a, slide_radius: None };
        }
        let a = [0.0, 0.0, if s.resting { 0.0 } else { -self.g }];
        Flight { r: s.r, v: s.v, t: s.t, a, slide_radius: s.sliding.then_some(self.rw) }
    }

    /// Sphere i's position and velocity at t on its current flight (free, sliding on the
    /// side wall, or held by its support).
    #[inline]
    fn flight_of(&self, i: usize, t: f64) -> ([f64; 3], [f64; 3]) {
        let s = &self.states[i];
        // The engine's own evaluation of a lazy state, so that the two agree to the bit.
        sonopeen_engine::math::lazy_flight(
            s.r,
            s.v,
            self.g,
            t - s.t,
            s.resting,
            || self.held_acceleration(s),
            || s.sliding.then_some(self.rw),
        )
    }

    /// A held sphere's acceleration in its support's plane, as the engine takes it
    /// ([`sonopeen_engine::rolling::held_acceleration`]).
    fn held_acceleration(&self, s: &LazyState) -> Option<[f64; 3]> {
        sonopeen_engine::rolling::held_acceleration(self.normal_of(s.support), self.g, self.held_motion(s))
    }

    /// A held sphere's rolling or slipping on a support with friction
    /// ([`sonopeen_engine::rolling::support_law`]), in a recording whose held shot rolls
    /// (format 5).
    fn held_motion(&self, s: &LazyState) -> Option<sonopeen_engine::rolling::HeldMotion> {
        if !self.rolls || !s.resting || s.sliding {
            return None;
        }
        let friction =
            sonopeen_engine::rolling::support_law(&self.rec.config, s.support.map(|[part, _]| part))?
                .friction()?;
        let m = self.normal_of(s.support);
        Some(sonopeen_engine::rolling::held_motion(
            m,
            self.g,
            s.v,
            s.spin,
            self.half_sigma,
            self.kappa,
            friction,
        ))
    }

    /// A sphere's spin at t: its lazy spin, turned by friction while it is held.
    #[inline]
    fn spin_of(&self, s: &LazyState, t: f64) -> [f64; 3] {
        sonopeen_engine::rolling::spin_at(s.spin, self.held_motion(s), t - s.t)
    }

    /// The unit normal of a held sphere's support: the face it was captured on (ẑ on the
    /// floor or a level face), as the engine computes it.
    fn normal_of(&self, support: Option<[u32; 2]>) -> [f64; 3] {
        let Some([part, triangle]) = support else { return [0.0, 0.0, 1.0] };
        let mesh = if part == sonopeen_engine::parts::CHAMBER {
            self.rec.cavity.as_ref()
        } else {
            self.rec.config.parts.get(part as usize).map(|p| &p.placed)
        };
        mesh.and_then(|m| self.support_normal([part, triangle], m)).unwrap_or([0.0, 0.0, 1.0])
    }

    /// The normal of triangle `triangle` of `mesh` (a part's, or the cavity's for
    /// [`sonopeen_engine::parts::CHAMBER`]) as a support ([`sonopeen_engine::parts::hold_normal`]).
    fn support_normal(
        &self,
        [part, triangle]: [u32; 2],
        mesh: &sonopeen_geometry::TriMesh,
    ) -> Option<[f64; 3]> {
        if triangle as usize >= mesh.triangles.len() {
            return None;
        }
        let gas = if part == sonopeen_engine::parts::CHAMBER { -1.0 } else { 1.0 };
        sonopeen_engine::parts::hold_normal(&mesh.triangle(triangle as usize), gas, 2.0 * self.half_sigma)
    }

    /// Makes sure a record is ready in the current block, reading the next block if
    /// needed; false at the end.
    #[inline(always)]
    fn refill(&mut self) -> Result<bool, RecordError> {
        if self.next < self.block.len() {
            return Ok(true);
        }
        self.next_block()
    }

    #[inline(never)]
    fn next_block(&mut self) -> Result<bool, RecordError> {
        while self.next >= self.block.len() {
            let Some(item) = self.items.next() else { return Ok(false) };
            match item? {
                Item::Block(data) => {
                    if self.started {
                        // Checked by decode_block when the message was read: 8-byte count, then records.
                        self.block = data;
                        self.next = 8;
                    }
                }
                Item::Keyframe(k) => {
                    self.last_keyframe = self.last_keyframe.max(k.time);
                    if !self.started {
                        self.states = k.spheres.clone();
                        self.started = true;
                        self.time = k.time;
                    } else if let Some(f) = self.on_keyframe.as_mut() {
                        f(&k, &self.states);
                    }
                }
                Item::Stats(_) => {}
            }
        }
        Ok(true)
    }

    /// The next event if it happens at or before `t` (replayed), or `None`, leaving it
    /// unread, when it comes later or the recording ends. With [`Replayer::states_at`],
    /// this lets a consumer see both the events up to an instant and the states at it.
    #[inline]
    pub fn next_until(&mut self, t: f64) -> Result<Option<&ReplayEvent>, RecordError> {
        if !self.refill()? {
            if !self.started {
                return Err(self.rec.corrupt("no keyframe to replay from"));
            }
            return Ok(None);
        }
        let time = f64::from_le_bytes(self.block[self.next..self.next + 8].try_into().expect("8 bytes"));
        if time > t {
            return Ok(None);
        }
        self.step()?;
        Ok(Some(&self.current))
    }

    /// Simulated time of the last event replayed (of the starting keyframe before any).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// How far the replay is known to be exact: the later of the last event replayed and
    /// the last keyframe read. Once the replay is exhausted, states after this instant
    /// would be extrapolated past the end of the recording (a run cut off or stopped).
    pub fn covered_until(&self) -> f64 {
        self.time.max(self.last_keyframe)
    }

    /// True once every event of the recording has been replayed. A replay that ends before
    /// any keyframe (a crafted or damaged file whose index promises one) is an error, as
    /// in [`Replayer::next_until`]: it has no states to give.
    pub fn is_exhausted(&mut self) -> Result<bool, RecordError> {
        let exhausted = !self.refill()?;
        if exhausted && !self.started {
            return Err(self.rec.corrupt("no keyframe to replay from"));
        }
        Ok(exhausted)
    }

    /// Replays every event up to and including `t`.
    pub fn advance_to(&mut self, t: f64) -> Result<(), RecordError> {
        while self.next_until(t)?.is_some() {}
        Ok(())
    }

    /// Replays record `r` into the states and into `self.current`.
    #[inline(always)]
    fn apply(&mut self, r: CollisionRecord) -> Result<(), RecordError> {
        let n = self.states.len() as u32;
        let grazing = r.flags & FLAG_GRAZING != 0;
        let kind =
            r.event_kind().ok_or_else(|| self.rec.corrupt(format!("unknown event kind {}", r.kind)))?;
        let (i, j) = (r.i, r.j);
        if i >= n || (kind == EventKind::Pair && j >= n) {
            return Err(self.rec.corrupt(format!(
                "an event names sphere {} of {n}",
                i.max(if j == u32::MAX { 0 } else { j })
            )));
        }
        if kind == EventKind::Pair && i == j {
            return Err(self.rec.corrupt(format!("a pair event names sphere {i} twice")));
        }
        // A part on the sonotrode (format 7) is at its place plus s(t) ẑ.
        let mut mounted = false;
        let part = match r.part() {
            Some(k) => {
                let part = self.rec.config.parts.get(k).ok_or_else(|| {
                    self.rec.corrupt(format!("an impact names part {k}, which does not exist"))
                })?;
                mounted = part.on_sonotrode();
                let mesh = &part.placed;
                if j as usize >= mesh.triangles.len() {
                    return Err(self.rec.corrupt(format!(
                        "an impact names triangle {j} of part {k}, which has {}",
                        mesh.triangles.len()
                    )));
                }
                Some(mesh.clone())
            }
            None if (kind == EventKind::SideWall || kind == EventKind::Cover) && j != u32::MAX => {
                let mesh = self.rec.cavity.as_ref().ok_or_else(|| {
                    self.rec.corrupt(format!("a wall impact names triangle {j}, but the chamber has no mesh"))
                })?;
                if j as usize >= mesh.triangles.len() {
                    return Err(self.rec.corrupt(format!(
                        "a wall impact names triangle {j} of the chamber, which has {}",
                        mesh.triangles.len()
                    )));
                }
                Some(mesh.clone())
            }
            None => None,
        };
        let t = r.time_s;
        if !(t >= self.time) || !t.is_finite() {
            return Err(self.rec.corrupt(format!("an event at t = {t} s follows one at {} s", self.time)));
        }
        let (i, j) = (i as usize, j as usize);
        // Flight to the event, in the engine's arithmetic.
        let (r_i, v_i_before) = self.flight_of(i, t);
        let (r_j, v_j_before) = if kind == EventKind::Pair { self.flight_of(j, t) } else { (r_i, [0.0; 3]) };
        // Velocities after, exactly as the engine formed them.
        let (v_i_after, v_j_after) = if kind == EventKind::Pair {
            let mut vi = v_i_before;
            let mut vj = v_j_before;
            for a in 0..3 {
                vi[a] += r.v[a];
                vj[a] -= r.v[a];
            }
            (vi, vj)
        } else {
            (r.v, [0.0; 3])
        };
        // The contact as the engine found it: the closest point of the triangle to the centre
        // (a part's, or a prism's or mesh chamber's wall).
        let stroke = if mounted { self.plate.motion(t) } else { (0.0, 0.0) };
        let (contact, normal) = match &part {
            Some(mesh) => {
                let q = if mounted {
                    sonopeen_engine::parts::mounted_closest_point(&mesh.triangle(j), r_i, stroke.0)
                } else {
                    mesh.triangle(j).closest_point(r_i)
                };
                let d = [q[0] - r_i[0], q[1] - r_i[1], q[2] - r_i[2]];
                let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                (q, d.map(|x| x / len))
            }
            None => ([0.0; 3], [0.0; 3]),
        };
        // The spins, turned by the impulse at the contact exactly as the engine turns them
        // (sonopeen_engine::law::spin_change, on the recorded velocity change), about the
        // normal from the centres as they were at the event.
        let (spin_i_before, spin_j_before) = (
            self.spin_of(&self.states[i], t),
            if kind == EventKind::Pair { self.spin_of(&self.states[j], t) } else { [0.0; 3] },
        );
        let (mut spin_i, mut spin_j) = (spin_i_before, spin_j_before);
        if self.spins && !grazing {
            use sonopeen_engine::law::{pair_normal, side_wall_normal, spin_change};
            let (n, dv) = match kind {
                EventKind::Pair => (pair_normal(r_i, r_j, self.periodic_side), r.v),
                _ => {
                    let n = match kind {
                        _ if part.is_some() => normal,
                        EventKind::SideWall => side_wall_normal(r_i),
                        EventKind::Cover => [0.0, 0.0, 1.0],
                        _ => [0.0, 0.0, -1.0],
                    };
                    let dv = [r.v[0] - v_i_before[0], r.v[1] - v_i_before[1], r.v[2] - v_i_before[2]];
                    (n, dv)
                }
            };
            let dw = spin_change(n, dv, self.kappa, self.half_sigma);
            for a in 0..3 {
                spin_i[a] += dw[a];
                if kind == EventKind::Pair {
                    spin_j[a] += dw[a];
                }
            }
        }
        // A sphere held after the event moves in its support's plane. Where it is captured
        // it is placed on its support exactly, as the engine places it: on the floor,
        // z = σ/2; on a face, σ/2 above the contact point along the face's normal. After a
        // pair collision, its support takes the part of its velocity along that normal (a
        // wall event records the velocity after it already).
        let (mut r_i, mut r_j, mut v_i_after, mut v_j_after) = (r_i, r_j, v_i_after, v_j_after);
        let held_i = r.flags & FLAG_RESTING_I != 0;
        let held_j = kind == EventKind::Pair && r.flags & FLAG_RESTING_J != 0;
        let mut support_i = if held_i { self.states[i].support } else { None };
        let support_j = if held_j { self.states[j].support } else { None };
        if held_i && !self.states[i].resting {
            if let Some(mesh) = &part {
                let owner = r.part().map_or(sonopeen_engine::parts::CHAMBER, |k| k as u32);
                let m = self.support_normal([owner, j as u32], mesh).unwrap_or([0.0, 0.0, 1.0]);
                let h = self.half_sigma;
                r_i = [contact[0] + h * m[0], contact[1] + h * m[1], contact[2] + h * m[2]];
                support_i = Some([owner, j as u32]);
            } else {
                r_i[2] = self.half_sigma;
            }
        }
        if kind == EventKind::Pair {
            if held_i {
                v_i_after = sonopeen_engine::math::remove_along(v_i_after, self.normal_of(support_i));
            }
            if held_j {
                v_j_after = sonopeen_engine::math::remove_along(v_j_after, self.normal_of(support_j));
                if !self.states[j].resting {
                    r_j[2] = self.half_sigma;
                }
            }
        } else if held_i && support_i.is_none() {
            v_i_after[2] = 0.0;
        }
        let last = |s: &LazyState| if grazing { s.last_collision } else { t };
        let si = &mut self.states[i];
        *si = LazyState {
            r: r_i,
            v: v_i_after,
            t,
            last_collision: last(si),
            sliding: r.flags & FLAG_SLIDING_I != 0,
            resting: held_i,
            support: support_i,
            spin: spin_i,
        };
        if kind == EventKind::Pair {
            let sj = &mut self.states[j];
            *sj = LazyState {
                r: r_j,
                v: v_j_after,
                t,
                last_collision: last(sj),
                sliding: r.flags & FLAG_SLIDING_J != 0,
                resting: held_j,
                support: support_j,
                spin: spin_j,
            };
        }
        // The face's own velocity under the centre (format 6: with the amplitude's profile).
        // A part on the sonotrode moves with its centre's stroke (format 7).
        let wall_velocity = if kind == EventKind::Sonotrode {
            self.plate.motion_at(r_i[0], r_i[1], t).1
        } else if mounted {
            stroke.1
        } else {
            0.0
        };
        self.time = t;
        let c = &mut self.current;
        c.record = r;
        (c.contact, c.normal) = (contact, normal);
        (c.spin_i_before, c.spin_j_before, c.spin_i_after) = (spin_i_before, spin_j_before, spin_i);
        (c.r_i, c.r_j, c.v_i_before, c.v_j_before, c.v_i_after, c.v_j_after, c.wall_velocity) =
            (r_i, r_j, v_i_before, v_j_before, v_i_after, v_j_after, wall_velocity);
        Ok(())
    }

    /// Replays the next record of the current block (which [`Replayer::refill`] made sure
    /// has one).
    #[inline(always)]
    fn step(&mut self) -> Result<(), RecordError> {
        let r = CollisionRecord::read(&self.block[self.next..]);
        self.next += COLLISION_RECORD_LEN;
        self.apply(r)
    }

    #[inline(always)]
    fn next_event(&mut self) -> Result<Option<ReplayEvent>, RecordError> {
        if !self.refill()? {
            return Ok(None);
        }
        self.step()?;
        Ok(Some(self.current))
    }
}

impl Iterator for Replayer<'_> {
    type Item = Result<ReplayEvent, RecordError>;

    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        self.next_event().transpose()
    }
}

impl Recording {
    /// Replays the recording from its first keyframe: every collision with the full
    /// states of the spheres involved, exact between events.
    pub fn replay(&self) -> Replayer<'_> {
        Replayer::new(self, Box::new(self.items()))
    }

    /// Replays from the last keyframe at or before `t`, found through the chunk index
    /// without reading the chunks before it (complete files), or by a linear scan.
    pub fn replay_from(&self, t: f64) -> Result<Replayer<'_>, RecordError> {
        let Some(summary) = &self.summary else { return Ok(self.replay()) };
        let key_channel = self.keyframe_channel(summary)?;
        let chunks = sorted_chunks(summary);
        // Keyframes close their chunk: the wanted chunk is the last one holding a keyframe
        // and ending at or before t.
        let t_ns = nanos(t);
        let start = chunks
            .iter()
            .rposition(|c| c.message_index_offsets.contains_key(&key_channel) && c.message_end_time <= t_ns)
            .unwrap_or(0);
        self.replay_chunks(summary, chunks[start..].iter().map(|c| (*c).clone()).collect())
    }

    /// The recording cut at its keyframes into stretches that replay on their own, each
    /// with at least `min_events` collisions (but the last), in time order; `None` for a
    /// file without a summary section, which only replays from its start.
    ///
    /// Segment k runs from its first keyframe to the first keyframe of segment k + 1. Its
    /// replay ([`Recording::replay_segment`]) starts from that keyframe and yields exactly
    /// the events after it and up to the next segment's keyframe, so that a recording is
    /// analysed in parallel, segment by segment, with results independent of the order.
    pub fn segments(&self, min_events: u64) -> Result<Option<Vec<Segment>>, RecordError> {
        let Some(summary) = &self.summary else { return Ok(None) };
        let key_channel = self.keyframe_channel(summary)?;
        let chunks = sorted_chunks(summary);
        let keyed: Vec<usize> = (0..chunks.len())
            .filter(|&k| chunks[k].message_index_offsets.contains_key(&key_channel))
            .collect();
        let Some(&first) = keyed.first() else { return Err(self.corrupt("no keyframe to replay from")) };
        let mut segments = Vec::new();
        let (mut start, mut events) = (first, 0u64);
        for k in first + 1..chunks.len() {
            // Uncompressed bytes over the record size: close enough to count events.
            events += chunks[k].uncompressed_size / crate::layout::COLLISION_RECORD_LEN as u64;
            let last = k + 1 == chunks.len();
            if (keyed.binary_search(&k).is_ok() && events >= min_events) || last {
                segments.push(Segment {
                    from_s: chunks[start].message_end_time as f64 * 1e-9,
                    to_s: chunks[k].message_end_time as f64 * 1e-9,
                    chunks: chunks[start..=k].iter().map(|c| (*c).clone()).collect(),
                });
                (start, events) = (k, 0);
            }
        }
        if segments.is_empty() {
            // A keyframe alone (a run of zero length).
            segments.push(Segment {
                from_s: chunks[first].message_end_time as f64 * 1e-9,
                to_s: chunks[first].message_end_time as f64 * 1e-9,
                chunks: vec![chunks[first].clone()],
            });
        }
        Ok(Some(segments))
    }

    /// Replays one segment: from its first keyframe to the first of the next segment.
    pub fn replay_segment(&self, segment: &Segment) -> Result<Replayer<'_>, RecordError> {
        let summary =
            self.summary.as_ref().ok_or_else(|| self.corrupt("segments need the summary section"))?;
        self.replay_chunks(summary, segment.chunks.clone())
    }
}
