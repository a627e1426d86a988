//! `sonopeen bench`: collisions per second of wall time on the reference workloads.
//!
//! - the periodic box, elastic, N = 4000, at packing fractions 0.30 and 0.45;
//! - the chamber with the Table 1 presets at N = 200 and N = 1000.
//!
//! Each workload is equilibrated first, then timed on one thread.

use clap::Args;
use sonopeen_engine::Simulation;
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    /// Collisions timed per box workload.
    #[arg(long, default_value_t = 5_000_000)]
    box_collisions: u64,
    /// Simulated seconds timed per chamber workload.
    #[arg(long, default_value_t = 2.0)]
    chamber_seconds: f64,
}

fn box_config(packing_fraction: f64) -> anyhow::Result<sonopeen_engine::Config> {
    let toml = format!(
        r#"
[domain]
kind = "periodic_box"
packing_fraction = {packing_fraction}
[shot]
count = 4000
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

pub fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    println!("{:<34} {:>12} {:>10} {:>16} {:>18}", "workload", "collisions", "wall s", "collisions/s", "events/sim s");
    for phi in [0.30, 0.45] {
        let cfg = box_config(phi)?;
        let mut sim = Simulation::new(&cfg)?;
        // Melt the fcc start: 50 collisions per sphere.
        sim.run_collisions(200_000, f64::INFINITY, &mut ())?;
        sim.reset_counters();
        let (t_sim0, t0) = (sim.time(), Instant::now());
        sim.run_collisions(args.box_collisions, f64::INFINITY, &mut ())?;
        let wall = t0.elapsed().as_secs_f64();
        let n = sim.counters().total();
        println!(
            "{:<34} {:>12} {:>10.3} {:>16.0} {:>18}",
            format!("periodic box N=4000 phi={phi:.2}"),
            n,
            wall,
            n as f64 / wall,
            format!("{:.3e}", n as f64 / (sim.time() - t_sim0))
        );
        let c = sim.counters();
        println!(
            "    per collision: {:.3} cell crossings, {:.3} stale entries",
            c.crossings as f64 / n as f64,
            c.stale as f64 / n as f64
        );
    }
    for preset in ["table1-n200", "table1-n1000"] {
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
            "    crossings {} stale {} regularised {} -> projected wall time for the paper's 26 s: {:.1} s",
            c.crossings,
            c.stale,
            c.regularised,
            wall / args.chamber_seconds * 26.0
        );
    }
    Ok(())
}
