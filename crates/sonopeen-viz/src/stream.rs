//! The Rerun stream: static chamber, frames gathered into columnar batches, time series.

use crate::VizError;
use crate::paths;
use crate::scene::{Chamber, circle, disc, inferno, viridis};
use crate::viewer;
use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, TimePanel, TimeSeriesView, Vertical};
use rerun::{
    Color, LineStrips3D, Mesh3D, Points3D, RecordingStream, RecordingStreamBuilder, Scalars, SeriesLines,
    TextDocument, TimeColumn, Transform3D, ViewCoordinates,
};
use sonopeen_engine::{Config, EventKind};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Duration;

/// Where the stream goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// An `.rrd` file, for `rerun FILE.rrd` later.
    Save(PathBuf),
    /// A viewer started from the `rerun` on PATH (or one already listening on the default port).
    Spawn,
    /// A viewer already running, at a gRPC URL such as `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
}

/// What the stream shows, and how often.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Frames per second of simulated time.
    pub fps: f64,
    /// How long an impact mark stays on the cover, s of simulated time.
    pub mark_lifetime_s: f64,
    /// Window over which the impact rates are counted, s of simulated time.
    pub rate_window_s: f64,
    /// Speed at the top of the spheres' colour scale, m/s; `None`: the sonotrode's peak
    /// speed (4 A f = 2 m/s for the paper's triangle wave).
    pub speed_max_m_s: Option<f64>,
    /// Normal impact speed at the top of the marks' colour scale, m/s; `None`: the
    /// sonotrode's peak speed.
    pub impact_speed_max_m_s: Option<f64>,
    /// Frames gathered before a batch is sent (fewer for a live stream, to keep it fresh).
    pub batch_frames: usize,
    /// In a run whose shot spins: colour the spheres by rotational energy ½ I ω² instead
    /// of speed.
    pub colour_by_rotation: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            fps: 1000.0,
            mark_lifetime_s: 0.02,
            rate_window_s: 0.05,
            speed_max_m_s: None,
            impact_speed_max_m_s: None,
            batch_frames: 250,
            colour_by_rotation: false,
        }
    }
}

impl Options {
    /// Checks every field, naming the one that is wrong.
    pub fn validate(&self) -> Result<(), VizError> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(VizError::Invalid { field, value: v.to_string(), allowed: "a finite number > 0".into() })
            }
        };
        positive("fps", self.fps)?;
        if self.fps > 1e7 {
            return Err(VizError::Invalid {
                field: "fps",
                value: self.fps.to_string(),
                allowed: "at most 1e7 frames per simulated second (the sonotrode period is 5e-5 s)".into(),
            });
        }
        positive("mark_lifetime_s", self.mark_lifetime_s)?;
        positive("rate_window_s", self.rate_window_s)?;
        if let Some(v) = self.speed_max_m_s {
            positive("speed_max_m_s", v)?;
        }
        if let Some(v) = self.impact_speed_max_m_s {
            positive("impact_speed_max_m_s", v)?;
        }
        if self.batch_frames == 0 {
            return Err(VizError::Invalid {
                field: "batch_frames",
                value: "0".into(),
                allowed: "at least 1".into(),
            });
        }
        Ok(())
    }
}

/// A collision as the viewer needs it, from the engine or from a replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impact {
    /// Simulated time, s.
    pub time: f64,
    pub kind: EventKind,
    /// Centre of sphere i at the impact, m.
    pub position: [f64; 3],
    /// Speed of approach along the normal, m/s (≥ 0).
    pub normal_speed: f64,
    /// Made elastic by the TC model.
    pub regularised: bool,
    /// For a part impact: the part, the triangle and the contact point, m.
    pub part: Option<(u32, u32, [f64; 3])>,
}

/// What a stream sent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamStats {
    pub frames: u64,
    /// Sphere positions sent (frames × spheres).
    pub sphere_points: u64,
    /// Collisions seen.
    pub events: u64,
    pub cover_impacts: u64,
    pub sonotrode_impacts: u64,
    pub part_impacts: u64,
    /// Simulated time of the first and last frames, s.
    pub first_frame_s: f64,
    pub last_frame_s: f64,
    /// Batches sent (send_columns calls per entity).
    pub batches: u64,
}

/// Frames not sent yet, column by column.
#[derive(Default)]
struct Batch {
    times: Vec<f64>,
    frames: Vec<i64>,
    positions: Vec<[f32; 3]>,
    colors: Vec<u32>,
    /// In a run that spins: the spin marks' positions and colours, and the rotational energy.
    spin_marks: Vec<[f32; 3]>,
    spin_colors: Vec<u32>,
    rotational_energy: Vec<f64>,
    sonotrode_z: Vec<f32>,
    /// The cover's and the parts' impact marks shown in each frame.
    cover_marks: MarkColumns,
    part_marks: MarkColumns,
    rate_cover: Vec<f64>,
    rate_sonotrode: Vec<f64>,
    kinetic_energy: Vec<f64>,
    regularised: Vec<f64>,
}

/// A Rerun stream of one run.
pub struct Stream {
    rec: RecordingStream,
    chamber: Chamber,
    options: Options,
    speed_max: f64,
    impact_speed_max: f64,
    batch: Batch,
    /// Cover impacts still shown: (time, position, colour).
    marks: VecDeque<(f64, [f32; 3], u32)>,
    /// Part impacts still shown, likewise.
    part_marks: VecDeque<(f64, [f32; 3], u32)>,
    /// Each part: its mesh, and the impacts on each triangle since the stream began.
    parts: Vec<PartShown>,
    /// Simulated time of the first frame, s: the start of the accumulated densities.
    first_time: Option<f64>,
    cover_times: VecDeque<f64>,
    sonotrode_times: VecDeque<f64>,
    regularised: u64,
    stats: StreamStats,
    /// In a run that spins: each sphere's spin mark, a unit vector from its centre turned
    /// with its spin, and the time of the frame it was last turned to.
    spin_dirs: Vec<[f64; 3]>,
    last_spin_frame: Option<f64>,
}

impl Stream {
    /// Opens a stream of a run of `config` to `target`, with the chamber, the legend and
    /// the default blueprint. `name` names the recording in the viewer.
    pub fn open(target: &Target, config: &Config, name: &str, options: Options) -> Result<Stream, VizError> {
        // Checked before the sink exists, so that bad input leaves no file behind.
        options.validate()?;
        Chamber::new(config)?;
        let builder =
            RecordingStreamBuilder::new("sonopeen").recording_name(name).with_blueprint(blueprint());
        let rec = match target {
            Target::Save(path) => {
                builder.save(path).map_err(|reason| VizError::Save { path: path.clone(), reason })?
            }
            Target::Spawn => {
                let options = viewer::spawn_options()?;
                builder.spawn_opts(&options)?
            }
            Target::Connect(url) => {
                viewer::check_listening(url)?;
                builder.connect_grpc_opts(url.clone())?
            }
        };
        Stream::with_recording_stream(rec, config, options)
    }

    /// A stream over a recording stream made elsewhere (a memory sink, say).
    pub fn with_recording_stream(
        rec: RecordingStream,
        config: &Config,
        options: Options,
    ) -> Result<Stream, VizError> {
        options.validate()?;
        let chamber = Chamber::new(config)?;
        let speed_max = options.speed_max_m_s.unwrap_or(chamber.plate_peak_speed).max(1e-12);
        let impact_speed_max = options.impact_speed_max_m_s.unwrap_or(chamber.plate_peak_speed).max(1e-12);
        let stream = Stream {
            rec,
            chamber,
            options,
            speed_max,
            impact_speed_max,
            batch: Batch::default(),
            marks: VecDeque::new(),
            part_marks: VecDeque::new(),
            parts: config.parts.iter().map(PartShown::new).collect(),
            first_time: None,
            cover_times: VecDeque::new(),
            sonotrode_times: VecDeque::new(),
            regularised: 0,
            stats: StreamStats::default(),
            spin_dirs: Vec::new(),
            last_spin_frame: None,
        };
        stream.log_static(config)?;
        Ok(stream)
    }

    /// The chamber this stream draws.
    pub fn chamber(&self) -> &Chamber {
        &self.chamber
    }

    /// The options it runs with.
    pub fn options(&self) -> &Options {
        &self.options
    }

    fn log_static(&self, config: &Config) -> Result<(), VizError> {
        let c = &self.chamber;
        let rec = &self.rec;
        rec.log_static(paths::CHAMBER, &ViewCoordinates::RIGHT_HAND_Z_UP())?;
        // The side wall: both rims and 24 generators of the cylinder, or a cavity's sharp
        // edges (its rims and corners).
        let strips = match &c.cavity {
            Some(cavity) => crate::scene::sharp_edges(cavity, 20.0),
            None => {
                let mut strips = vec![circle(c.radius, 0.0, 128), circle(c.radius, c.height, 128)];
                for k in 0..24 {
                    let a = std::f64::consts::TAU * k as f64 / 24.0;
                    let (x, y) = ((c.radius * a.cos()) as f32, (c.radius * a.sin()) as f32);
                    strips.push(vec![[x, y, 0.0], [x, y, c.height as f32]]);
                }
                strips
            }
        };
        rec.log_static(
            paths::SIDE_WALL,
            &LineStrips3D::new(strips)
                .with_radii([0.00015f32])
                .with_colors([Color::from_unmultiplied_rgba(150, 150, 160, 200)]),
        )?;
        use sonopeen_engine::boundary::Class;
        let (v, t) = match &c.cavity {
            Some(cavity) => crate::scene::cavity_surface(cavity, Class::Cover),
            None => disc(c.radius, c.height, 128),
        };
        rec.log_static(
            paths::COVER,
            &Mesh3D::new(v)
                .with_triangle_indices(t)
                .with_albedo_factor(rerun::datatypes::Rgba32::from_unmultiplied_rgba(120, 160, 220, 60)),
        )?;
        let (v, t) = match &c.cavity {
            Some(cavity) => crate::scene::cavity_surface(cavity, Class::Floor),
            None => disc(c.radius, 0.0, 128),
        };
        rec.log_static(
            paths::SONOTRODE_PLATE,
            &Mesh3D::new(v)
                .with_triangle_indices(t)
                .with_albedo_factor(rerun::datatypes::Rgba32::from_unmultiplied_rgba(200, 120, 60, 140)),
        )?;
        for p in &self.parts {
            let vertices: Vec<[f32; 3]> = p.mesh.vertices.iter().map(|v| v.map(|x| x as f32)).collect();
            let colours = p.vertex_colours(1.0);
            rec.log_static(
                p.path.as_str(),
                &Mesh3D::new(vertices)
                    .with_triangle_indices(p.mesh.triangles.clone())
                    .with_vertex_colors(colours),
            )?;
        }
        rec.log_static(
            paths::PART_IMPACTS,
            &Points3D::update_fields().with_radii([(0.2 * c.diameter) as f32]),
        )?;
        rec.log_static(paths::SPHERES, &Points3D::update_fields().with_radii([(0.5 * c.diameter) as f32]))?;
        if c.spins {
            rec.log_static(
                paths::SPIN_MARKERS,
                &Points3D::update_fields().with_radii([(0.15 * c.diameter) as f32]),
            )?;
            rec.log_static(
                paths::ROTATIONAL_ENERGY,
                &SeriesLines::new()
                    .with_names(["rotational energy / J"])
                    .with_colors([Color::from_rgb(200, 160, 40)]),
            )?;
        }
        rec.log_static(
            paths::COVER_IMPACTS,
            &Points3D::update_fields().with_radii([(0.3 * c.diameter) as f32]),
        )?;
        for (path, name, colour) in [
            (paths::RATE_COVER, "cover impacts / s", Color::from_rgb(70, 130, 220)),
            (paths::RATE_SONOTRODE, "sonotrode impacts / s", Color::from_rgb(220, 120, 50)),
            (paths::KINETIC_ENERGY, "kinetic energy / J", Color::from_rgb(60, 170, 90)),
            (paths::REGULARISED, "regularised collisions (TC)", Color::from_rgb(160, 80, 180)),
        ] {
            rec.log_static(path, &SeriesLines::new().with_names([name]).with_colors([colour]))?;
        }
        let legend = format!(
            "# sonopeen\n\n\
             {n} spheres of σ = {sigma} mm in {shape} of R = {r} mm, H = {h} mm; sonotrode {a} µm at {f} kHz \
             ({wave:?}), peak speed {peak:.3} m/s.\n\n\
             * **spheres**: true radius; colour = speed on viridis, 0 (dark) to {vmax:.3} m/s (yellow).\n\
             * **cover impacts**: the last {life} ms of impacts on the cover; colour = normal impact speed on inferno, \
               0 (black) to {imax:.3} m/s (pale yellow).\n\
             {parts}\
             * **sonotrode**: its height z_s(t) as computed by the engine (the amplitude is {a} µm, too small to see at \
               this scale).\n\
             * **series**: impact rates over the last {win} ms of simulated time; kinetic energy; collisions made \
               elastic by the TC model since the stream began.\n\n\
             Timeline `sim_time` is simulated time; `frame` counts frames at {fps} per simulated second.",
            n = c.count,
            shape = match &config.domain {
                sonopeen_engine::config::Domain::Prism { sides, .. } =>
                    format!("a {sides}-sided prism chamber (circumradius)"),
                sonopeen_engine::config::Domain::Mesh(m) =>
                    format!("a mesh chamber ({}, outer radius)", m.mesh),
                _ => "a chamber".to_string(),
            },
            sigma = c.diameter * 1e3,
            r = c.radius * 1e3,
            h = c.height * 1e3,
            a = config.sonotrode.amplitude_m * 1e6,
            f = config.sonotrode.frequency_hz * 1e-3,
            wave = config.sonotrode.waveform,
            peak = c.plate_peak_speed,
            vmax = self.speed_max,
            life = self.options.mark_lifetime_s * 1e3,
            imax = self.impact_speed_max,
            win = self.options.rate_window_s * 1e3,
            fps = self.options.fps,
            parts = if self.parts.is_empty() {
                String::new()
            } else {
                format!(
                    "* **parts** ({}): coloured by the impacts per mm² and second since the stream began, on viridis \
                     (dark: none; yellow: the part's densest triangle), updated every {} frames; their impacts are \
                     marked like the cover's.\n",
                    self.parts.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", "),
                    self.options.batch_frames
                )
            },
        );
        rec.log_static(paths::LEGEND, &TextDocument::from_markdown(legend))?;
        Ok(())
    }

    /// Takes one collision (in time order).
    pub fn impact(&mut self, e: &Impact) {
        self.stats.events += 1;
        if e.regularised {
            self.regularised += 1;
        }
        match e.kind {
            EventKind::Cover => {
                self.stats.cover_impacts += 1;
                self.cover_times.push_back(e.time);
                let p = e.position;
                // The mark sits on the cover's plane, under the sphere's centre.
                let at = [p[0] as f32, p[1] as f32, self.chamber.height as f32];
                self.marks.push_back((e.time, at, inferno(e.normal_speed / self.impact_speed_max)));
            }
            EventKind::Sonotrode => {
                self.stats.sonotrode_impacts += 1;
                self.sonotrode_times.push_back(e.time);
            }
            EventKind::Part => {
                if let Some((part, triangle, at)) = e.part {
                    self.stats.part_impacts += 1;
                    if let Some(p) = self.parts.get_mut(part as usize)
                        && let Some(c) = p.impacts.get_mut(triangle as usize)
                    {
                        *c += 1.0;
                    }
                    let at = [at[0] as f32, at[1] as f32, at[2] as f32];
                    self.part_marks.push_back((e.time, at, inferno(e.normal_speed / self.impact_speed_max)));
                }
            }
            _ => {}
        }
    }

    /// Adds the frame at simulated time `t` (not before the last collision taken), from
    /// every sphere's (position, velocity).
    pub fn frame<I>(&mut self, t: f64, states: I) -> Result<(), VizError>
    where
        I: IntoIterator<Item = ([f64; 3], [f64; 3])>,
    {
        self.frame_with_spins(t, states, &[])
    }

    /// [`Stream::frame`] with every sphere's angular velocity (rad/s), in a run whose shot
    /// spins: each sphere carries a mark on its surface that turns with its spin (turned
    /// from frame to frame by |ω| Δt about ω at the frame, exact where no collision falls
    /// between two frames), coloured by rotational energy ½ I ω² on viridis, 0 to the energy
    /// of a sphere rolling at the colour scale's top speed (½ κ m v²).
    pub fn frame_with_spins<I>(&mut self, t: f64, states: I, spins: &[[f64; 3]]) -> Result<(), VizError>
    where
        I: IntoIterator<Item = ([f64; 3], [f64; 3])>,
    {
        let a = 0.5 * self.chamber.diameter;
        let inertia = self.chamber.inertia_factor * self.chamber.mass * a * a;
        let e_max = 0.5 * self.chamber.inertia_factor * self.chamber.mass * self.speed_max * self.speed_max;
        let dt = self.last_spin_frame.map_or(0.0, |t0| t - t0);
        if !spins.is_empty() {
            self.last_spin_frame = Some(t);
            self.spin_dirs.resize(spins.len(), [1.0, 0.0, 0.0]);
        }
        let b = &mut self.batch;
        let mut v2 = 0.0;
        let mut rotational = 0.0;
        let before = b.positions.len();
        for (k, (r, v)) in states.into_iter().enumerate() {
            let s2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            v2 += s2;
            b.positions.push([r[0] as f32, r[1] as f32, r[2] as f32]);
            let Some(&w) = spins.get(k) else {
                b.colors.push(viridis(s2.sqrt() / self.speed_max));
                continue;
            };
            let e = 0.5 * inertia * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            rotational += e;
            let colour = viridis(e / e_max);
            b.colors.push(if self.options.colour_by_rotation {
                colour
            } else {
                viridis(s2.sqrt() / self.speed_max)
            });
            let d = rotate(self.spin_dirs[k], w, dt);
            self.spin_dirs[k] = d;
            b.spin_marks.push([(r[0] + a * d[0]) as f32, (r[1] + a * d[1]) as f32, (r[2] + a * d[2]) as f32]);
            b.spin_colors.push(colour);
        }
        if !spins.is_empty() {
            b.rotational_energy.push(rotational);
        }
        let n = b.positions.len() - before;
        if self.stats.frames == 0 {
            self.stats.first_frame_s = t;
        }
        self.stats.last_frame_s = t;
        b.times.push(t);
        b.frames.push(self.stats.frames as i64);
        b.sonotrode_z.push(self.chamber.sonotrode_z(t) as f32);
        b.kinetic_energy.push(0.5 * self.chamber.mass * v2);
        b.regularised.push(self.regularised as f64);
        // Rates: impacts in (t − w, t] over w. While less than w has been seen since the
        // start, that window is not full and the rate reads low.
        let w = self.options.rate_window_s;
        let rate = |q: &mut VecDeque<f64>| {
            while q.front().is_some_and(|&x| x <= t - w) {
                q.pop_front();
            }
            q.len() as f64 / w
        };
        b.rate_cover.push(rate(&mut self.cover_times));
        b.rate_sonotrode.push(rate(&mut self.sonotrode_times));
        let life = self.options.mark_lifetime_s;
        b.cover_marks.frame(&mut self.marks, t - life);
        b.part_marks.frame(&mut self.part_marks, t - life);
        self.first_time.get_or_insert(t);
        self.stats.frames += 1;
        self.stats.sphere_points += n as u64;
        if b.times.len() >= self.options.batch_frames {
            self.send()?;
        }
        Ok(())
    }

    /// Sends the frames gathered so far, one columnar chunk per entity.
    pub fn send(&mut self) -> Result<(), VizError> {
        let b = std::mem::take(&mut self.batch);
        if b.times.is_empty() {
            return Ok(());
        }
        let n = b.times.len();
        let per_frame = b.positions.len() / n;
        let timelines = || {
            [
                TimeColumn::new_duration_secs(paths::SIM_TIME, b.times.iter().copied()),
                TimeColumn::new_sequence(paths::FRAME, b.frames.iter().copied()),
            ]
        };
        let rec = &self.rec;
        rec.send_columns(
            paths::SPHERES,
            timelines(),
            Points3D::update_fields()
                .with_positions(b.positions)
                .with_colors(b.colors.into_iter().map(Color::from_u32))
                .columns(std::iter::repeat_n(per_frame, n))?,
        )?;
        rec.send_columns(paths::COVER_IMPACTS, timelines(), b.cover_marks.columns()?)?;
        if !b.rotational_energy.is_empty() {
            let per = b.spin_marks.len() / n;
            rec.send_columns(
                paths::SPIN_MARKERS,
                timelines(),
                Points3D::update_fields()
                    .with_positions(b.spin_marks)
                    .with_colors(b.spin_colors.into_iter().map(Color::from_u32))
                    .columns(std::iter::repeat_n(per, n))?,
            )?;
            rec.send_columns(
                paths::ROTATIONAL_ENERGY,
                timelines(),
                Scalars::update_fields().with_scalars(b.rotational_energy).columns_of_unit_batches()?,
            )?;
        }
        rec.send_columns(
            paths::SONOTRODE,
            timelines(),
            Transform3D::update_fields()
                .with_many_translation(b.sonotrode_z.iter().map(|&z| [0.0f32, 0.0, z]))
                .columns_of_unit_batches()?,
        )?;
        for (path, values) in [
            (paths::RATE_COVER, b.rate_cover),
            (paths::RATE_SONOTRODE, b.rate_sonotrode),
            (paths::KINETIC_ENERGY, b.kinetic_energy),
            (paths::REGULARISED, b.regularised),
        ] {
            rec.send_columns(
                path,
                timelines(),
                Scalars::update_fields().with_scalars(values).columns_of_unit_batches()?,
            )?;
        }
        if !self.parts.is_empty() {
            rec.send_columns(paths::PART_IMPACTS, timelines(), b.part_marks.columns()?)?;
            // The parts coloured by the impact density accumulated since the stream began,
            // once per batch, at its last frame.
            let (t, frame) = (b.times[n - 1], b.frames[n - 1]);
            rec.set_duration_secs(paths::SIM_TIME, t);
            rec.set_time_sequence(paths::FRAME, frame);
            let elapsed = (t - self.first_time.unwrap_or(t)).max(1e-12);
            for p in &self.parts {
                rec.log(
                    p.path.as_str(),
                    &Mesh3D::update_fields().with_vertex_colors(p.vertex_colours(elapsed)),
                )?;
            }
        }
        self.stats.batches += 1;
        Ok(())
    }

    /// Sends what is left and waits until the sink has it (the file is written, or the
    /// viewer has received it, up to a minute).
    pub fn finish(mut self) -> Result<StreamStats, VizError> {
        self.send()?;
        self.rec.flush_with_timeout(Duration::from_secs(60)).map_err(|e| VizError::Flush(e.to_string()))?;
        Ok(self.stats)
    }

    /// What has been sent so far.
    pub fn stats(&self) -> &StreamStats {
        &self.stats
    }
}

/// Direction d turned by the rotation of angle |ω| dt about ω (Rodrigues' formula).
fn rotate(d: [f64; 3], w: [f64; 3], dt: f64) -> [f64; 3] {
    let speed = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    if speed == 0.0 || dt == 0.0 {
        return d;
    }
    let k = w.map(|x| x / speed);
    let (s, c) = (speed * dt).sin_cos();
    let kd = k[0] * d[0] + k[1] * d[1] + k[2] * d[2];
    let kxd = [k[1] * d[2] - k[2] * d[1], k[2] * d[0] - k[0] * d[2], k[0] * d[1] - k[1] * d[0]];
    [0, 1, 2].map(|a| d[a] * c + kxd[a] * s + k[a] * kd * (1.0 - c))
}

/// Impact marks, frame by frame: all positions and colours, and how many each frame has.
#[derive(Default)]
struct MarkColumns {
    positions: Vec<[f32; 3]>,
    colors: Vec<u32>,
    counts: Vec<usize>,
}

impl MarkColumns {
    /// Drops the marks made before `since`, and adds those left as one frame's.
    fn frame(&mut self, marks: &mut VecDeque<(f64, [f32; 3], u32)>, since: f64) {
        while marks.front().is_some_and(|m| m.0 <= since) {
            marks.pop_front();
        }
        self.counts.push(marks.len());
        for m in marks.iter() {
            self.positions.push(m.1);
            self.colors.push(m.2);
        }
    }

    /// The frames as Rerun columns of points.
    fn columns(
        self,
    ) -> Result<impl Iterator<Item = rerun::SerializedComponentColumn>, rerun::SerializationError> {
        Points3D::update_fields()
            .with_positions(self.positions)
            .with_colors(self.colors.into_iter().map(Color::from_u32))
            .columns(self.counts)
    }
}

/// A part as the stream shows it.
struct PartShown {
    name: String,
    path: String,
    mesh: std::sync::Arc<sonopeen_geometry::TriMesh>,
    /// Per triangle: area, m², and impacts so far.
    area: Vec<f64>,
    impacts: Vec<f64>,
    /// Triangles around each vertex, for its colour.
    around: Vec<Vec<u32>>,
}

impl PartShown {
    fn new(p: &sonopeen_engine::Part) -> PartShown {
        let mesh = p.placed.clone();
        let around = mesh.vertex_triangles();
        PartShown {
            name: p.name.clone(),
            path: format!("{}/{}", paths::PARTS, p.name),
            area: (0..mesh.triangles.len()).map(|k| mesh.triangle(k).area()).collect(),
            impacts: vec![0.0; mesh.triangles.len()],
            mesh,
            around,
        }
    }

    /// Each vertex's colour: the impact density (impacts over area and `elapsed` seconds)
    /// of the triangles around it, pooled, on viridis scaled to the densest vertex.
    fn vertex_colours(&self, elapsed: f64) -> Vec<Color> {
        let density: Vec<f64> = self
            .around
            .iter()
            .map(|ts| {
                let (n, a) = ts
                    .iter()
                    .fold((0.0, 0.0), |(n, a), &k| (n + self.impacts[k as usize], a + self.area[k as usize]));
                if a > 0.0 { n / (a * elapsed) } else { 0.0 }
            })
            .collect();
        let max = density.iter().copied().fold(0.0, f64::max);
        density.iter().map(|&d| Color::from_u32(viridis(if max > 0.0 { d / max } else { 0.0 }))).collect()
    }
}

/// The default layout: the chamber in 3-D (and a tab with the cover's impact marks alone)
/// on the left, the time series and the legend on the right, side panels folded away.
fn blueprint() -> Blueprint {
    use rerun::blueprint::components::PanelState;
    use rerun::blueprint::{BlueprintPanel, SelectionPanel, Tabs, TextDocumentView};
    let chamber = Spatial3DView::new("Chamber").with_origin(format!("/{}", paths::CHAMBER));
    let cover = Spatial3DView::new("Cover impacts")
        .with_origin(format!("/{}", paths::CHAMBER))
        .with_contents([format!("/{}", paths::COVER_IMPACTS), format!("/{}", paths::SIDE_WALL)]);
    let rates = TimeSeriesView::new("Impact rate (1/s)").with_contents(["/series/impact_rate/**"]);
    let energy =
        TimeSeriesView::new("Kinetic energy (J)").with_contents([format!("/{}", paths::KINETIC_ENERGY)]);
    let regularised =
        TimeSeriesView::new("Regularised collisions").with_contents([format!("/{}", paths::REGULARISED)]);
    let legend = TextDocumentView::new("Legend").with_origin(format!("/{}", paths::LEGEND));
    Blueprint::new(
        Horizontal::new([
            Tabs::new([chamber.into(), cover.into()]).into(),
            Vertical::new([
                rates.into(),
                energy.into(),
                Tabs::new([regularised.into(), legend.into()]).into(),
            ])
            .into(),
        ])
        .with_column_shares([0.62f32, 0.38]),
    )
    .with_time_panel(TimePanel::new().with_timeline(paths::SIM_TIME))
    .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
}
