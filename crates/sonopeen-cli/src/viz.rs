//! `sonopeen view` and `sonopeen run --rerun`: the Rerun viewer, when this binary is built
//! with `--features rerun`; without it, a clear word on how to get it.

use crate::{RunArgs, ViewArgs};
use sonopeen_engine::{Config, EventSink, Simulation};

/// What to say when the Rerun support is not built in.
#[cfg(not(feature = "rerun"))]
fn not_built(what: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{what} needs the Rerun viewer support, which this build of sonopeen leaves out (it is an optional feature, \
         so that the default build stays light). Build it in with `cargo install --path crates/sonopeen-cli --features rerun`, \
         or run from the source tree with `cargo run --release -p sonopeen-cli --features rerun -- …`; the viewer itself \
         comes from `pip install rerun-sdk==0.36.3`"
    )
}

/// True when any of the run's Rerun options is given.
fn wants_live(args: &RunArgs) -> bool {
    args.rerun || args.rerun_save.is_some() || args.rerun_connect.is_some()
}

#[cfg(not(feature = "rerun"))]
pub enum LiveViz {}

#[cfg(not(feature = "rerun"))]
impl LiveViz {
    pub fn open(args: &RunArgs, _config: &Config, _name: &str) -> anyhow::Result<Option<LiveViz>> {
        if wants_live(args) {
            return Err(not_built("`sonopeen run --rerun` (and --rerun-save, --rerun-connect)"));
        }
        Ok(None)
    }
    pub fn frame_interval(&self) -> f64 {
        match *self {}
    }
    pub fn begin(&mut self, _sim: &Simulation) {
        match *self {}
    }
    pub fn step(&mut self, _sim: &Simulation) {
        match *self {}
    }
    pub fn sink(&mut self) -> &mut dyn EventSink {
        match *self {}
    }
    pub fn finish(self) -> anyhow::Result<()> {
        match self {}
    }
}

#[cfg(not(feature = "rerun"))]
pub fn view(_args: &ViewArgs) -> anyhow::Result<()> {
    Err(not_built("`sonopeen view`"))
}

#[cfg(feature = "rerun")]
pub use with_rerun::{LiveViz, view};

#[cfg(feature = "rerun")]
mod with_rerun {
    use super::*;
    use anyhow::Context;
    use indicatif::{ProgressBar, ProgressStyle};
    use sonopeen_viz::{Live, Options, Stream, Target, Window};
    use std::time::Instant;

    /// The live Rerun stream of a run.
    pub struct LiveViz {
        live: Live,
        target: Target,
        wall: Instant,
    }

    impl LiveViz {
        pub fn open(args: &RunArgs, config: &Config, name: &str) -> anyhow::Result<Option<LiveViz>> {
            if !wants_live(args) {
                return Ok(None);
            }
            let target = match (&args.rerun_save, &args.rerun_connect) {
                (Some(path), None) => Target::Save(path.clone()),
                (None, Some(url)) => Target::Connect(url.clone()),
                (None, None) => Target::Spawn,
                (Some(_), Some(_)) => anyhow::bail!("give one of --rerun-save and --rerun-connect"),
            };
            // Small batches, so that a viewer watching the run sees it move.
            let options = Options { fps: args.rerun_fps, batch_frames: 10, ..Options::default() };
            let stream = Stream::open(&target, config, name, options).map_err(flag_error(&[(
                "fps",
                "--rerun-fps",
                1.0,
            )]))?;
            Ok(Some(LiveViz { live: Live::new(stream), target, wall: Instant::now() }))
        }
        pub fn frame_interval(&self) -> f64 {
            self.live.frame_interval()
        }
        pub fn begin(&mut self, sim: &Simulation) {
            self.live.begin(sim)
        }
        pub fn step(&mut self, sim: &Simulation) {
            self.live.step(sim)
        }
        pub fn sink(&mut self) -> &mut dyn EventSink {
            &mut self.live
        }
        pub fn finish(self) -> anyhow::Result<()> {
            let stats = self.live.finish().context("the live Rerun stream")?;
            eprintln!(
                "rerun: {} frames ({:.4} to {:.4} s simulated), {} cover and {} sonotrode impacts sent to {}, {:.2} s wall",
                stats.frames,
                stats.first_frame_s,
                stats.last_frame_s,
                stats.cover_impacts,
                stats.sonotrode_impacts,
                describe(&self.target),
                self.wall.elapsed().as_secs_f64()
            );
            Ok(())
        }
    }

    fn describe(target: &Target) -> String {
        match target {
            Target::Save(p) => p.display().to_string(),
            Target::Spawn => "the spawned viewer".into(),
            Target::Connect(url) => url.clone(),
        }
    }

    /// An invalid option of the stream, named as the command line spells it: each entry is
    /// (the options' field, the flag, the flag's unit over the field's).
    fn flag_error(
        flags: &'static [(&'static str, &'static str, f64)],
    ) -> impl Fn(sonopeen_viz::VizError) -> anyhow::Error {
        move |e| match e {
            sonopeen_viz::VizError::Invalid { field, value, allowed } => {
                match flags.iter().find(|f| f.0 == field) {
                    Some(&(_, flag, scale)) => {
                        let value = value.parse::<f64>().map_or(value, |v| (v * scale).to_string());
                        anyhow::anyhow!("{flag} = {value} is not allowed: {allowed}")
                    }
                    None => sonopeen_viz::VizError::Invalid { field, value, allowed }.into(),
                }
            }
            e => e.into(),
        }
    }

    pub fn view(args: &ViewArgs) -> anyhow::Result<()> {
        let recording = sonopeen_record::Recording::open(&args.file)?;
        if let Some(w) = recording.warning() {
            eprintln!("warning: {w}");
        }
        let target = match (&args.out, args.spawn, &args.connect) {
            (Some(out), false, None) => Target::Save(out.clone()),
            (None, _, None) => Target::Spawn,
            (None, false, Some(url)) => Target::Connect(url.clone()),
            _ => anyhow::bail!("give one of --out FILE.rrd, --spawn and --connect"),
        };
        if let Target::Save(out) = &target
            && let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty())
        {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let options = Options {
            fps: args.fps,
            mark_lifetime_s: args.mark_lifetime_ms * 1e-3,
            speed_max_m_s: args.speed_max,
            colour_by_rotation: args.colour_by_rotation,
            ..Options::default()
        };
        for (flag, v) in [("--from", args.from), ("--to", args.to)] {
            if let Some(v) = v.filter(|v| !v.is_finite() || *v < 0.0) {
                anyhow::bail!("{flag} = {v} is not allowed: a simulated time ≥ 0, in seconds");
            }
        }
        let name = args
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "recording".into());
        let wall = Instant::now();
        let convert = |target: &Target| -> anyhow::Result<sonopeen_viz::ConvertStats> {
            let stream =
                Stream::open(target, recording.config(), &name, options.clone()).map_err(flag_error(&[
                    ("fps", "--fps", 1.0),
                    ("mark_lifetime_s", "--mark-lifetime-ms", 1e3),
                    ("speed_max_m_s", "--speed-max", 1.0),
                ]))?;
            let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(1_000_000) };
            bar.set_style(
                ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {msg}")
                    .expect("static template"),
            );
            let result = sonopeen_viz::convert(
                &recording,
                stream,
                Window { from_s: args.from, to_s: args.to },
                &mut |t, end| {
                    if end.is_finite() && end > 0.0 {
                        bar.set_position((t / end * 1e6) as u64);
                    }
                    bar.set_message(format!("t = {t:.4} s"));
                },
            );
            bar.finish_and_clear();
            Ok(result?)
        };
        // An .rrd is written whole or not at all.
        let stats = match &target {
            Target::Save(out) => {
                crate::recording::write_whole(out, |partial| convert(&Target::Save(partial.to_path_buf())))?
            }
            t => convert(t)?,
        };
        let wall = wall.elapsed().as_secs_f64();
        let s = stats.stream;
        eprintln!(
            "converted {} frames ({:.4} to {:.4} s simulated, {} fps), {} sphere positions, {} events ({} cover, {} sonotrode impacts) \
             to {} in {wall:.2} s wall: {:.0} frames/s, {:.2} M sphere positions/s",
            s.frames,
            s.first_frame_s,
            s.last_frame_s,
            args.fps,
            s.sphere_points,
            stats.events_replayed,
            s.cover_impacts,
            s.sonotrode_impacts,
            describe(&target),
            s.frames as f64 / wall.max(1e-9),
            s.sphere_points as f64 / wall.max(1e-9) / 1e6
        );
        if let Target::Save(out) = &target {
            eprintln!(
                "open it with `rerun {}` (viewer: pip install rerun-sdk=={})",
                out.display(),
                sonopeen_viz::RERUN_VERSION
            );
        }
        Ok(())
    }
}
