//! `sonopeen bench`: collisions per second of wall time on the reference workloads.
//!
//! - the periodic box, elastic, N = 4000 at packing fractions 0.30 and 0.45, and N = 108 000
//!   at 0.30 (where memory order, not arithmetic, sets the speed);
//! - the chamber with the Table 1 presets at N = 200 and N = 1000, and the large chamber
//!   (`large-r100-n8000`: R = 100 mm, N = 8000, the paper's areal density).
//!
//! Each workload is equilibrated first, then timed on one thread. `--against` compares two
//! builds the way the host's drift allows: paired runs, alternating, and the median ratio.

use clap::Args;
use sonopeen_engine::Simulation;
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    /// Collisions timed per box workload.
    #[arg(long, default_value_t = 5_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    box_collisions: u64,
    /// Simulated seconds timed per chamber workload.
    #[arg(long, default_value_t = 2.0, value_parser = positive_seconds)]
    chamber_seconds: f64,
    /// Instead: measure recording on the Table 1 N = 1000 preset (slowdown against not
    /// recording, bytes per collision) and replay speed, over this many simulated seconds.
    #[arg(long, value_name = "SECONDS", value_parser = positive_seconds)]
    recording: Option<f64>,
    /// Run only the workload of this name (e.g. "chamber table1-n1000"), or those whose
    /// name contains this text (e.g. "N=4000"), to time or profile them alone.
    #[arg(long, value_name = "TEXT")]
    only: Option<String>,
    /// Instead: compare this build with another `sonopeen` binary, in alternating runs (each
    /// workload timed by each binary in its own process, in turn, the first of the two
    /// swapping every round), and report the median of the ratios of their wall times. On a
    /// host whose speed drifts from minute to minute, only such paired ratios compare.
    #[arg(long, value_name = "BINARY")]
    against: Option<std::path::PathBuf>,
    /// Rounds of a comparison (`--against`).
    #[arg(long, default_value_t = 11, value_parser = clap::value_parser!(u32).range(1..), requires = "against")]
    rounds: u32,
}

/// A number of simulated seconds: finite and above 0 (a time of 0 or less would time nothing).
fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err(format!("{text} is not a number of seconds > 0")),
    }
}

fn box_config(count: u32, packing_fraction: f64) -> anyhow::Result<sonopeen_engine::Config> {
    let toml = format!(
        r#"
[domain]
kind = "periodic_box"
packing_fraction = {packing_fraction}
[shot]
count = {count}
diameter_m = 0.003
[gravity]
g_m_s2 = 0.0
[restitution]
pair = {{ law = "constant", c = 1.0 }}
side_wall = {{ law = "constant", c = 1.0 }}
cover = {{ law = "constant", c = 1.0 }}
sonotrode = {{ law = "constant", c = 1.0 }}
[collapse]
tc_s = 0.0
[run]
seed = 42
duration_s = 1.0
"#
    );
    Ok(sonopeen_config::load(sonopeen_config::Source::Text { toml: &toml, origin: "bench box" }, &[])?)
}

/// Recording overhead, size and replay speed, measured in one process.
fn bench_recording(seconds: f64) -> anyhow::Result<()> {
    use sonopeen_record::{RecorderOptions, Recording, session};
    let cfg = sonopeen_config::load(
        sonopeen_config::Source::Preset("table1-n1000"),
        &["run.warmup_s=0.5".into(), format!("run.duration_s={seconds}")],
    )?;
    let end = cfg.run.warmup_s + cfg.run.duration_s;
    let options = RecorderOptions::default();
    let path = std::env::temp_dir().join(format!("sonopeen-bench-{}.mcap", std::process::id()));
    // Alternate the two, three times each, and keep the fastest of each.
    let (mut plain, mut recorded) = (f64::INFINITY, f64::INFINITY);
    let mut collisions = 0;
    for _ in 0..3 {
        let mut sim = Simulation::new(&cfg)?;
        let t0 = Instant::now();
        session::drive(&mut sim, None, &options, end, end, &mut ())?;
        plain = plain.min(t0.elapsed().as_secs_f64());
        collisions = sim.counters().total();
        let t0 = Instant::now();
        session::record(&cfg, &path, &options, end, &mut ())?;
        recorded = recorded.min(t0.elapsed().as_secs_f64());
    }
    let bytes = std::fs::metadata(&path)?.len();
    let rec = Recording::open(&path)?;
    let t0 = Instant::now();
    let mut replayed = 0u64;
    for e in rec.replay() {
        e?;
        replayed += 1;
    }
    let replay = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let scanned = rec.collisions().count();
    let scan = t0.elapsed().as_secs_f64();
    println!(
        "recording: table1-n1000, {:.1} s simulated ({} s warm-up included), {} collisions",
        end, cfg.run.warmup_s, collisions
    );
    println!("  without recording     {plain:.3} s wall");
    println!(
        "  recording             {recorded:.3} s wall  -> slowdown {:+.1} %",
        100.0 * (recorded / plain - 1.0)
    );
    println!(
        "  file                  {bytes} bytes -> {:.2} bytes per collision (keyframes every {} s included)",
        bytes as f64 / collisions as f64,
        options.keyframe_interval_s
    );
    println!(
        "  replay (full states)  {replayed} events in {replay:.3} s -> {:.2} M events/s",
        replayed as f64 / replay / 1e6
    );
    println!(
        "  record scan           {scanned} records in {scan:.3} s -> {:.2} M records/s",
        scanned as f64 / scan / 1e6
    );
    std::fs::remove_file(&path).ok();
    Ok(())
}

const BOXES: [(u32, f64); 3] = [(4000, 0.30), (4000, 0.45), (108_000, 0.30)];
const CHAMBERS: [&str; 9] = [
    "table1-n200",
    "table1-n1000",
    "large-r100-n8000",
    "table1-n1000-pin",
    "large-r100-n8000-ring",
    "table1-n1000-rough",
    "large-r100-n8000-ring-rough",
    "table1-n1000-droop",
    "large-r100-n8000-ring-tip",
];

fn box_name(count: u32, phi: f64) -> String {
    format!("periodic box N={count} phi={phi:.2}")
}

/// Every workload's name, boxes first.
fn workloads() -> Vec<String> {
    BOXES
        .iter()
        .map(|&(count, phi)| box_name(count, phi))
        .chain(CHAMBERS.iter().map(|c| format!("chamber {c}")))
        .collect()
}

/// The workloads that `--only` picks: a workload's exact name picks it alone; other text,
/// every workload whose name holds it; none, all. An error, listing them, if it picks none.
fn chosen(only: Option<&str>) -> anyhow::Result<Vec<String>> {
    let names = workloads();
    let Some(only) = only else { return Ok(names) };
    let exact = names.iter().any(|name| name == only);
    let picked: Vec<String> = names
        .iter()
        .filter(|name| if exact { *name == only } else { name.contains(only) })
        .cloned()
        .collect();
    if picked.is_empty() {
        anyhow::bail!("--only `{only}` names no workload; the workloads are: {}", names.join(", "));
    }
    Ok(picked)
}

/// The wall time of `workload` in the table that `sonopeen bench` printed, from the line's
/// collisions and collisions per second (the fourth and second columns from the right; a
/// chamber's name is followed by its simulated seconds in brackets): to six figures or more,
/// where the wall-time column has milliseconds.
fn wall_time_in(table: &str, workload: &str) -> Option<f64> {
    table.lines().find_map(|line| {
        let rest = line.strip_prefix(workload)?;
        if !rest.starts_with(' ') {
            return None;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let k = fields.len().checked_sub(4)?;
        let (collisions, rate): (f64, f64) = (fields[k].parse().ok()?, fields[k + 2].parse().ok()?);
        let wall = collisions / rate;
        (wall.is_finite() && wall > 0.0).then_some(wall)
    })
}

/// The median of numbers in ascending order (the mean of the middle two of an even count).
fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) }
}

/// `sonopeen bench --against OTHER`: each chosen workload timed by this binary and by the
/// other in alternating processes, `rounds` times each, and the median of the ratios of
/// their wall times (this binary's over the other's: below 1 is faster).
fn compare(args: &BenchArgs, other: &std::path::Path) -> anyhow::Result<()> {
    use anyhow::Context;
    let this = std::env::current_exe().context("cannot find this sonopeen binary")?;
    if !other.is_file() {
        anyhow::bail!("--against {}: no such binary", other.display());
    }
    let time = |binary: &std::path::Path, workload: &str| -> anyhow::Result<f64> {
        let out = std::process::Command::new(binary)
            .args([
                "bench",
                "--only",
                workload,
                "--box-collisions",
                &args.box_collisions.to_string(),
                "--chamber-seconds",
                &args.chamber_seconds.to_string(),
            ])
            .output()
            .with_context(|| format!("--against: cannot run {}", binary.display()))?;
        let table = String::from_utf8_lossy(&out.stdout);
        if !out.status.success() {
            anyhow::bail!(
                "--against: `{} bench --only \"{workload}\"` failed: {}",
                binary.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        wall_time_in(&table, workload).with_context(|| {
            format!(
                "--against: {} printed no time for `{workload}` (a build without that workload?)",
                binary.display()
            )
        })
    };
    let picked = chosen(args.only.as_deref())?;
    println!(
        "{:<34} {:>8} {:>12} {:>12} {:>12} {:>12} {:>14}",
        "workload", "rounds", "this min s", "this med s", "other min s", "other med s", "median ratio"
    );
    for workload in picked {
        let (mut mine, mut theirs, mut ratios) = (vec![], vec![], vec![]);
        for round in 0..args.rounds {
            // The first of the two swaps every round, so that neither always runs on the
            // host as the other left it.
            let (a, b) = if round % 2 == 0 {
                let a = time(&this, &workload)?;
                (a, time(other, &workload)?)
            } else {
                let b = time(other, &workload)?;
                (time(&this, &workload)?, b)
            };
            mine.push(a);
            theirs.push(b);
            ratios.push(a / b);
        }
        for x in [&mut mine, &mut theirs, &mut ratios] {
            x.sort_by(f64::total_cmp);
        }
        let last = ratios.len() - 1;
        println!(
            "{:<34} {:>8} {:>12.4} {:>12.4} {:>12.4} {:>12.4} {:>14.3}",
            workload,
            args.rounds,
            mine[0],
            median(&mine),
            theirs[0],
            median(&theirs),
            median(&ratios)
        );
        println!(
            "    ratios (this / other): quartiles {:.3} to {:.3}, all {:.3} to {:.3}",
            ratios[last / 4],
            ratios[3 * last / 4],
            ratios[0],
            ratios[last]
        );
    }
    println!("other: {}", other.display());
    Ok(())
}

pub fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    if let Some(seconds) = args.recording {
        return bench_recording(seconds);
    }
    if let Some(other) = &args.against {
        return compare(args, other);
    }
    let picked = chosen(args.only.as_deref())?;
    let wanted = |name: &str| picked.iter().any(|p| p == name);
    println!(
        "{:<34} {:>12} {:>10} {:>16} {:>18}",
        "workload", "collisions", "wall s", "collisions/s", "events/sim s"
    );
    for (count, phi) in BOXES {
        let name = box_name(count, phi);
        if !wanted(&name) {
            continue;
        }
        let cfg = box_config(count, phi)?;
        let mut sim = Simulation::new(&cfg)?;
        // Melt the fcc start: 50 collisions per sphere.
        sim.run_collisions(50 * u64::from(count), f64::INFINITY, &mut ())?;
        sim.reset_counters();
        let (t_sim0, t0) = (sim.time(), Instant::now());
        sim.run_collisions(args.box_collisions, f64::INFINITY, &mut ())?;
        let wall = t0.elapsed().as_secs_f64();
        let n = sim.counters().total();
        println!(
            "{:<34} {:>12} {:>10.3} {:>16.0} {:>18}",
            name,
            n,
            wall,
            n as f64 / wall,
            format!("{:.3e}", n as f64 / (sim.time() - t_sim0))
        );
        let c = sim.counters();
        println!(
            "    per collision: {:.3} {}, {:.3} stale entries{}",
            c.crossings as f64 / n as f64,
            if sim.uses_neighbour_lists() { "shell exits (neighbour lists)" } else { "cell crossings" },
            c.stale as f64 / n as f64,
            if sim.fetches_ahead() { "; fetching ahead" } else { "" }
        );
    }
    let (mut plain, mut large) = (None, None);
    for preset in CHAMBERS {
        // The pin's and the rough shot's ratios need the plain chamber's rate, and the ring's
        // the large chamber's.
        if !(wanted(&format!("chamber {preset}"))
            || (preset == "table1-n1000"
                && (wanted("chamber table1-n1000-pin")
                    || wanted("chamber table1-n1000-rough")
                    || wanted("chamber table1-n1000-droop")))
            || (preset == "large-r100-n8000"
                && (wanted("chamber large-r100-n8000-ring")
                    || wanted("chamber large-r100-n8000-ring-rough")
                    || wanted("chamber large-r100-n8000-ring-tip"))))
        {
            continue;
        }
        let cfg = sonopeen_config::load(sonopeen_config::Source::Preset(preset), &[])?;
        let mut sim = Simulation::new(&cfg)?;
        sim.run_until(cfg.run.warmup_s, &mut ())?;
        sim.reset_counters();
        let t0 = Instant::now();
        sim.run_until(cfg.run.warmup_s + args.chamber_seconds, &mut ())?;
        let wall = t0.elapsed().as_secs_f64();
        let c = sim.counters();
        let n = c.total();
        println!(
            "{:<34} {:>12} {:>10.3} {:>16.0} {:>18}",
            format!("chamber {preset} ({} s)", args.chamber_seconds),
            n,
            wall,
            n as f64 / wall,
            format!("{:.3e}", n as f64 / args.chamber_seconds)
        );
        println!(
            "    crossings {} stale {} regularised {} captures {} -> projected wall time for the paper's 26 s: {:.1} s",
            c.crossings,
            c.stale,
            c.regularised,
            c.captures,
            wall / args.chamber_seconds * 26.0
        );
        println!(
            "    collisions: pair {} side wall {} cover {} sonotrode {} parts {}",
            c.collisions[0], c.collisions[1], c.collisions[2], c.collisions[3], c.part_collisions
        );
        let rate = n as f64 / wall;
        let with_part = |plain: Option<f64>, of: &str| {
            let triangles: usize = cfg.parts.iter().map(|p| p.placed.triangles.len()).sum();
            println!(
                "    {} triangles, {} part collisions; {:.2} of the plain {of} chamber's collisions/s",
                triangles,
                c.of(sonopeen_engine::EventKind::Part),
                plain.map_or(f64::NAN, |p| rate / p)
            );
        };
        match preset {
            "table1-n1000" => plain = Some(rate),
            "large-r100-n8000" => large = Some(rate),
            "table1-n1000-pin" => with_part(plain, "table1-n1000"),
            "large-r100-n8000-ring" | "large-r100-n8000-ring-rough" | "large-r100-n8000-ring-tip" => {
                with_part(large, "large-r100-n8000")
            }
            "table1-n1000-rough" => println!(
                "    spinning shot, Walton's friction on every surface: {:.2} of the plain table1-n1000 chamber's collisions/s",
                plain.map_or(f64::NAN, |p| rate / p)
            ),
            "table1-n1000-droop" => println!(
                "    a drooping face (sonotrode.profile, A(R) = 0.9 A(0)): {:.2} of the plain table1-n1000 chamber's collisions/s",
                plain.map_or(f64::NAN, |p| rate / p)
            ),
            _ => {}
        }
    }
    Ok(())
}
