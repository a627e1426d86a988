//! A live stream from a running simulation: every collision as the engine applies it,
//! and a frame whenever the simulation has advanced by a frame interval.

use crate::VizError;
use crate::stream::{Impact, Stream, StreamStats};
use sonopeen_engine::{Collision, EventSink, Simulation};

/// Tees a running simulation into a [`Stream`]. Give it every collision (it is an
/// [`EventSink`]) and call [`Live::step`] between slices of the run; frames come at the
/// slice ends, so slices of at most one frame interval give the frame rate asked for.
pub struct Live {
    stream: Option<Stream>,
    interval: f64,
    next_frame: f64,
    /// Time of the first frame.
    origin: Option<f64>,
    error: Option<VizError>,
}

impl Live {
    /// A live stream; nothing is sent before [`Live::begin`].
    pub fn new(stream: Stream) -> Live {
        let interval = 1.0 / stream.options().fps;
        Live { stream: Some(stream), interval, next_frame: f64::NEG_INFINITY, origin: None, error: None }
    }

    /// Starts at the simulation's present state, with a first frame of it.
    pub fn begin(&mut self, sim: &Simulation) {
        self.step(sim);
    }

    /// The simulated time between frames, s: the longest slice that keeps the frame rate.
    pub fn frame_interval(&self) -> f64 {
        self.interval
    }

    /// Adds a frame of the simulation's present state if one is due. A stream that
    /// fails (a viewer closed, a full disk) stops streaming; the run goes on, and
    /// [`Live::finish`] reports the error.
    pub fn step(&mut self, sim: &Simulation) {
        let t = sim.time();
        let origin = *self.origin.get_or_insert(t);
        // Frames on the grid origin + k Δ; slice ends meet it up to round-off.
        let slack = 1e-6 * self.interval;
        if t < self.next_frame - slack {
            return;
        }
        if let Some(stream) = self.stream.as_mut() {
            let states = sim.states();
            let spins: Vec<[f64; 3]> =
                if sim.spins() { (0..sim.len()).map(|i| sim.spin(i)).collect() } else { Vec::new() };
            if let Err(e) = stream.frame_with_spins(t, states.iter().map(|s| (s.r, s.v)), &spins) {
                eprintln!("warning: the Rerun stream stopped: {e}");
                self.error = Some(e);
                self.stream = None;
            }
        }
        let k = ((t - origin) / self.interval + 1e-6).floor() + 1.0;
        self.next_frame = origin + k * self.interval;
    }

    /// Sends what is left and waits for the sink.
    pub fn finish(self) -> Result<StreamStats, VizError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.stream.expect("present unless it failed").finish()
    }
}

impl EventSink for Live {
    fn collision(&mut self, e: &Collision) {
        // A grazing event applies no impulse: not an impact.
        if e.grazing {
            return;
        }
        if let Some(stream) = self.stream.as_mut() {
            let half = 0.5 * stream.chamber().diameter;
            stream.impact(&Impact {
                time: e.time,
                kind: e.kind,
                position: e.after_i.r,
                normal_speed: e.normal_speed(),
                regularised: e.regularised,
                part: (e.kind == sonopeen_engine::EventKind::Part)
                    .then(|| (e.part, e.triangle, [0, 1, 2].map(|a| e.after_i.r[a] + half * e.normal[a]))),
            });
        }
    }
}
