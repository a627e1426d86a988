//! `sonopeen`: simulate an ultrasonic shot-peening chamber.
//!
//! A thin command-line layer over `sonopeen-config` (what to run) and `sonopeen-engine`
//! (running it). See `sonopeen --help`.

#![forbid(unsafe_code)]

mod bench;
mod recording;
mod run;
mod viz;

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Huge pages for the large arrays of large systems ([`sonopeen_alloc`]).
#[global_allocator]
static ALLOCATOR: sonopeen_alloc::HugePages = sonopeen_alloc::HugePages;

#[derive(Parser)]
#[command(name = "sonopeen", version, about = "Event-driven simulation of ultrasonic shot peening chambers", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the presets shipped with sonopeen (the runs of Micoulaut et al. 2006).
    Presets,
    /// Print a resolved configuration as TOML.
    Config(ConfigArgs),
    /// Run a simulation.
    Run(RunArgs),
    /// Describe a recording: configuration, duration, counts, size, completeness.
    Info(InfoArgs),
    /// Rewrite a recording cut off by a crash, with its summary section (like `mcap recover`).
    Repair(RepairArgs),
    /// Rewrite a recording uncompressed (about three times as fast to replay and analyse,
    /// a quarter larger) or zstd-compressed: the same messages, chunked alike.
    Repack(RepackArgs),
    /// Measure the engine's speed on the reference workloads, and the recording's cost.
    Bench(bench::BenchArgs),
    /// Show a recording in the Rerun viewer, or convert it to an .rrd file (needs the
    /// `rerun` feature).
    View(ViewArgs),
}

#[derive(Args)]
pub struct ViewArgs {
    /// The recording.
    file: PathBuf,
    /// Write an .rrd file here (open it later with `rerun FILE.rrd`).
    #[arg(long, value_name = "FILE.rrd", conflicts_with_all = ["spawn", "connect"])]
    out: Option<PathBuf>,
    /// Start a viewer (the `rerun` on PATH) and stream to it; the default.
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Stream to a viewer already running.
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    connect: Option<String>,
    /// First frame, s of simulated time (default: the start of the recording).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    from: Option<f64>,
    /// Last frame at or before this, s of simulated time (default: the end of the recording).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    to: Option<f64>,
    /// Frames per second of simulated time.
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    fps: f64,
    /// How long an impact mark stays on the cover, ms of simulated time.
    #[arg(long, value_name = "MS", default_value_t = 20.0, allow_negative_numbers = true)]
    mark_lifetime_ms: f64,
    /// Speed at the top of the spheres' colour scale, m/s (default: the sonotrode's peak speed).
    #[arg(long, value_name = "M/S", allow_negative_numbers = true)]
    speed_max: Option<f64>,
    /// In a recording whose shot spins: colour the spheres by rotational energy instead of
    /// speed (their spin marks always are).
    #[arg(long)]
    colour_by_rotation: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
pub struct InfoArgs {
    /// The recording.
    file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct RepairArgs {
    /// The recording to repair (rewritten in place unless --out is given).
    file: PathBuf,
    /// Write the repaired recording here instead.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
pub struct RepackArgs {
    /// The recording to rewrite.
    file: PathBuf,
    /// Where to write the copy (it may be FILE itself: the copy is written beside it and
    /// replaces it once finished).
    #[arg(long)]
    out: PathBuf,
    /// Store the chunks uncompressed.
    #[arg(long, conflicts_with = "zstd_level")]
    uncompressed: bool,
    /// Compress the chunks with zstd at this level, 1 to 22 (the default: zstd's own, 3).
    #[arg(long, value_name = "LEVEL")]
    zstd_level: Option<u32>,
}

/// Where the configuration comes from, and what to change in it.
#[derive(Args, Clone)]
pub struct ConfigArgs {
    /// A preset name (see `sonopeen presets`).
    #[arg(long, conflicts_with = "config")]
    preset: Option<String>,
    /// A TOML configuration file.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override any key, e.g. `--set restitution.side_wall.c=0.2`. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ConfigArgs {
    fn load(&self, extra: &[String]) -> anyhow::Result<sonopeen_engine::Config> {
        let mut overrides = self.set.clone();
        overrides.extend_from_slice(extra);
        let source = match (&self.preset, &self.config) {
            (Some(name), _) => sonopeen_config::Source::Preset(name),
            (None, Some(path)) => sonopeen_config::Source::File(path),
            (None, None) => {
                return Err(anyhow::anyhow!(
                    "give a configuration: --preset NAME (see `sonopeen presets`) or --config FILE"
                ));
            }
        };
        Ok(sonopeen_config::load(source, &overrides)?)
    }
}

#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Simulated time to run after the warm-up, s (overrides run.duration_s).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Write a JSON summary of the run to this file.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Record to this MCAP file (default: out/<preset or config name>.mcap).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
    out: Option<PathBuf>,
    /// Do not record (summary and progress only).
    #[arg(long)]
    no_record: bool,
    /// Continue an interrupted recording from its last keyframe, in place.
    #[arg(long, value_name = "FILE.mcap", conflicts_with_all = ["out", "no_record"])]
    resume: Option<PathBuf>,
    /// Store the recording's chunks uncompressed: about 25 % larger, replayed about three
    /// times as fast (zstd decompression is most of a replay's work).
    #[arg(long, conflicts_with_all = ["no_record", "resume"])]
    uncompressed: bool,
    /// Simulated time between keyframes, s (default 0.25).
    #[arg(long, value_name = "SECONDS")]
    keyframe_interval: Option<f64>,
    /// Simulated time between statistics messages, s (default 0.01).
    #[arg(long, value_name = "SECONDS")]
    stats_interval: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Stream the run live to a Rerun viewer: the `rerun` on PATH is started, or one already
    /// listening on the default port is used (needs the `rerun` feature).
    #[arg(long)]
    rerun: bool,
    /// Stream the run live to a Rerun viewer already running at this URL.
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy", conflicts_with = "rerun_save")]
    rerun_connect: Option<String>,
    /// Save the live Rerun stream to this .rrd file while the simulation runs.
    #[arg(long, value_name = "FILE.rrd")]
    rerun_save: Option<PathBuf>,
    /// Frames per second of simulated time in the live Rerun stream.
    #[arg(long, value_name = "FPS", default_value_t = 200.0, allow_negative_numbers = true)]
    rerun_fps: f64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Presets => {
            let list: String =
                sonopeen_config::presets().map(|p| format!("{:<18} {}\n", p.name, p.description())).collect();
            recording::emit(&list)
        }
        Command::Config(args) => args.load(&[]).and_then(|c| recording::emit(&sonopeen_config::to_toml(&c))),
        Command::Run(args) => run::run(&args),
        Command::Info(args) => recording::info(&args),
        Command::Repair(args) => recording::repair(&args),
        Command::Repack(args) => recording::repack(&args),
        Command::Bench(args) => bench::bench(&args),
        Command::View(args) => viz::view(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
