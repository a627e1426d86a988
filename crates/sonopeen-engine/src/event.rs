//! What the engine tells the world: one [`Collision`] per state-changing event, pushed
//! into an [`EventSink`].
//!
//! Cell crossings and stale calendar entries change no velocity and are not reported.
//! Every reported event carries enough to rebuild the state of the spheres it touched:
//! the post-event lazy states (position and velocity at the event time) and the
//! pre-impact velocities. The engine performs no I/O; recording is the sink's business.

use serde::{Deserialize, Serialize};

/// What a sphere hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum EventKind {
    /// Another sphere (eq 4).
    Pair = 0,
    /// The cylindrical side wall (eq 1).
    SideWall = 1,
    /// The cover, the peened sample, at z = H (eq 3).
    Cover = 2,
    /// The sonotrode (eq 2).
    Sonotrode = 3,
    /// A static part's triangle mesh (eq (1) with the contact normal).
    Part = 4,
}

impl EventKind {
    /// The chamber's kinds, in code order (parts come with their own list).
    pub const ALL: [EventKind; 4] =
        [EventKind::Pair, EventKind::SideWall, EventKind::Cover, EventKind::Sonotrode];

    /// The snake_case name used in summaries and recordings.
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Pair => "pair",
            EventKind::SideWall => "side_wall",
            EventKind::Cover => "cover",
            EventKind::Sonotrode => "sonotrode",
            EventKind::Part => "part",
        }
    }
}

/// A sphere's position and velocity at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Centre position, m.
    pub r: [f64; 3],
    /// Velocity, m/s.
    pub v: [f64; 3],
}

/// One instantaneous collision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// Simulated time, s.
    pub time: f64,
    /// What was hit.
    pub kind: EventKind,
    /// The sphere (for a pair, the one with the smaller index).
    pub i: u32,
    /// The partner sphere of a pair; `u32::MAX` for a wall.
    pub j: u32,
    /// True when the TC model made this collision elastic.
    pub regularised: bool,
    /// True for a predicted contact found not approaching when its time came (a round-off
    /// grazing): no impulse was applied, but the spheres' lazy states were brought to this
    /// time. Reported so that a replay stays exact; impact statistics skip these.
    pub grazing: bool,
    /// Normal restitution applied (1 when regularised).
    pub restitution: f64,
    /// Velocity of sphere i just before the impact.
    pub v_i_before: [f64; 3],
    /// Velocity of sphere j just before the impact (zero for a wall).
    pub v_j_before: [f64; 3],
    /// For a pair, the exact increment applied to sphere i's velocity (and subtracted from
    /// j's): v_i' = v_i + Δv, v_j' = v_j − Δv, bit for bit. Zero for a wall.
    pub delta_v: [f64; 3],
    /// State of sphere i just after.
    pub after_i: State,
    /// State of sphere j just after (equal to `after_i` for a wall).
    pub after_j: State,
    /// Whether spheres i and j slide on the side wall after the event.
    pub sliding: [bool; 2],
    /// Whether spheres i and j rest on the static floor after the event.
    pub resting: [bool; 2],
    /// Sonotrode velocity at the impact, m/s: the plate's, or a part's on the sonotrode
    /// (zero for other kinds).
    pub wall_velocity: f64,
    /// For an impact on a static triangle, the part's index in the configuration's list
    /// ([`crate::parts::CHAMBER`] for a prism's or mesh chamber's own walls and cover) and
    /// the triangle hit; `u32::MAX` for other impacts.
    pub part: u32,
    pub triangle: u32,
    /// For an impact on a static triangle, the unit contact normal from the sphere's centre
    /// into the surface (zero for other impacts).
    pub normal: [f64; 3],
}

impl Collision {
    /// Speed of approach along the contact normal, ≥ 0: the quantity that the restitution
    /// laws take.
    pub fn normal_speed(&self) -> f64 {
        match self.kind {
            EventKind::Pair => {
                let d = crate::math::sub(self.after_j.r, self.after_i.r);
                let n = d.map(|x| x / crate::math::dot(d, d).sqrt());
                crate::math::dot(crate::math::sub(self.v_i_before, self.v_j_before), n)
            }
            // Relative to the triangle, which moves at ṡ ẑ on a part on the sonotrode
            // (`wall_velocity`, zero for a static one).
            _ if self.triangle != u32::MAX => {
                crate::math::dot(self.v_i_before, self.normal) - self.wall_velocity * self.normal[2]
            }
            EventKind::SideWall => {
                let [x, y, _] = self.after_i.r;
                let rho = (x * x + y * y).sqrt();
                (self.v_i_before[0] * x + self.v_i_before[1] * y) / rho
            }
            EventKind::Cover => self.v_i_before[2],
            EventKind::Sonotrode => self.wall_velocity - self.v_i_before[2],
            EventKind::Part => crate::math::dot(self.v_i_before, self.normal),
        }
    }
}

/// Receives every collision, in time order.
pub trait EventSink {
    /// Called once per collision, after the engine has applied it.
    fn collision(&mut self, event: &Collision);
}

/// Discards everything.
impl EventSink for () {
    #[inline]
    fn collision(&mut self, _: &Collision) {}
}

/// Wraps a closure taking a collision into a sink.
pub struct FnSink<F>(pub F);

impl<F: FnMut(&Collision)> EventSink for FnSink<F> {
    #[inline]
    fn collision(&mut self, event: &Collision) {
        (self.0)(event)
    }
}

impl<S: EventSink + ?Sized> EventSink for &mut S {
    #[inline]
    fn collision(&mut self, event: &Collision) {
        (**self).collision(event)
    }
}

/// Collects every collision in memory (tests, short runs).
impl EventSink for Vec<Collision> {
    fn collision(&mut self, event: &Collision) {
        self.push(*event);
    }
}
