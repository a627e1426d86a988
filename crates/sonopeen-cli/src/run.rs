//! `sonopeen run`: warm up, run, report.

use crate::RunArgs;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use sonopeen_engine::{EventKind, Simulation};
use std::time::Instant;

/// The JSON written by `--summary`.
#[derive(Serialize)]
pub struct Summary {
    /// Collisions reported in the recorded window (after the warm-up).
    pub events: u64,
    pub collisions: CollisionCounts,
    /// Collisions made elastic by the TC model.
    pub regularised: u64,
    /// Simulated time of the recorded window, s.
    pub sim_time_s: f64,
    /// Warm-up simulated before it, s.
    pub warmup_s: f64,
    /// Wall-clock time of the recorded window, s.
    pub wall_time_s: f64,
    pub events_per_s: f64,
    /// Energies at the start (after the warm-up) and at the end of the recorded window, J.
    pub kinetic_energy_start_j: f64,
    pub kinetic_energy_end_j: f64,
    pub potential_energy_start_j: f64,
    pub potential_energy_end_j: f64,
    /// Largest overlap met at any contact, and in a full scan at the end, in diameters.
    pub max_overlap_sigma: f64,
    pub cell_crossings: u64,
    pub stale_events: u64,
}

#[derive(Serialize)]
pub struct CollisionCounts {
    pub pair: u64,
    pub side_wall: u64,
    pub cover: u64,
    pub sonotrode: u64,
}

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let mut extra = Vec::new();
    if let Some(d) = args.duration {
        extra.push(format!("run.duration_s={d:e}"));
    }
    let config = args.config.load(&extra)?;
    let mut sim = Simulation::new(&config)?;
    let warmup = config.run.warmup_s;
    let end = warmup + config.run.duration_s;

    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(1_000_000) };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {msg} ETA {eta}",
        )
        .expect("static template"),
    );
    let total = end.max(f64::MIN_POSITIVE);
    let step = (total / 2000.0).max(1e-4);
    let advance = |sim: &mut Simulation, to: f64, bar: &ProgressBar, t0: Instant, phase: &str| -> anyhow::Result<()> {
        while sim.time() < to {
            let next = (sim.time() + step).min(to);
            sim.run_until(next, &mut ())?;
            let elapsed = t0.elapsed().as_secs_f64().max(1e-9);
            bar.set_position((sim.time() / total * 1e6) as u64);
            bar.set_message(format!(
                "{phase} t = {:.4} / {:.4} s, {:.2} M events/s",
                sim.time(),
                end,
                sim.counters().total() as f64 / elapsed / 1e6
            ));
        }
        Ok(())
    };
    let t0 = Instant::now();
    advance(&mut sim, warmup, &bar, t0, "warm-up").context("during the warm-up")?;
    sim.reset_counters();
    let (ke0, pe0) = (sim.kinetic_energy(), sim.potential_energy());
    let t1 = Instant::now();
    advance(&mut sim, end, &bar, t1, "run").context("during the run")?;
    let wall = t1.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let c = sim.counters().clone();
    let summary = Summary {
        events: c.total(),
        collisions: CollisionCounts {
            pair: c.of(EventKind::Pair),
            side_wall: c.of(EventKind::SideWall),
            cover: c.of(EventKind::Cover),
            sonotrode: c.of(EventKind::Sonotrode),
        },
        regularised: c.regularised,
        sim_time_s: config.run.duration_s,
        warmup_s: warmup,
        wall_time_s: wall,
        events_per_s: c.total() as f64 / wall.max(1e-9),
        kinetic_energy_start_j: ke0,
        kinetic_energy_end_j: sim.kinetic_energy(),
        potential_energy_start_j: pe0,
        potential_energy_end_j: sim.potential_energy(),
        max_overlap_sigma: c.max_overlap_sigma.max(sim.max_overlap_now()),
        cell_crossings: c.crossings,
        stale_events: c.stale,
    };
    eprintln!(
        "{} collisions in {:.3} s simulated ({} pair, {} side wall, {} cover, {} sonotrode; {} regularised), \
         {:.2} s wall, {:.3} M collisions/s",
        summary.events,
        summary.sim_time_s,
        summary.collisions.pair,
        summary.collisions.side_wall,
        summary.collisions.cover,
        summary.collisions.sonotrode,
        summary.regularised,
        wall,
        summary.events_per_s / 1e6
    );
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&summary)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        }
        std::fs::write(path, json + "\n").with_context(|| format!("cannot write the summary to {}", path.display()))?;
    }
    Ok(())
}
