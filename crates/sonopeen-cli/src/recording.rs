//! `sonopeen info` and `sonopeen repair`.

use crate::{InfoArgs, RepairArgs};
use anyhow::Context;
use sonopeen_record::Recording;

pub fn info(args: &InfoArgs) -> anyhow::Result<()> {
    let rec = Recording::open(&args.file)?;
    let info = rec.info()?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(());
    }
    let fmt_t = |t: Option<f64>| t.map_or("-".to_string(), |t| format!("{t:.6} s"));
    println!("recording       {}", info.path.display());
    println!("complete        {}", if info.complete { "yes (summary section present)" } else { "NO: cut off" });
    println!("written by      {} (format version {})", info.software_version, info.format_version);
    println!("file size       {} bytes", info.file_bytes);
    println!("collisions      {}", info.collisions);
    for (kind, n) in &info.by_kind {
        println!("  {kind:<13} {n}");
    }
    println!("regularised     {} ({:.2} %)", info.regularised, 100.0 * info.regularised as f64 / info.collisions.max(1) as f64);
    if info.grazing > 0 {
        println!("grazing         {} (no impulse)", info.grazing);
    }
    println!("bytes/collision {:.2}", info.bytes_per_collision);
    println!("events          {} to {}", fmt_t(info.first_event_s), fmt_t(info.last_event_s));
    println!(
        "simulated       to {} of {:.6} s planned (warm-up {} s); {} keyframes, {} statistics messages",
        fmt_t(info.last_keyframe_s),
        info.planned_end_s,
        rec.config().run.warmup_s,
        info.keyframes,
        info.stats_messages
    );
    if let Some(w) = &info.warning {
        eprintln!("warning: {w}");
    }
    println!("\nconfiguration:\n{}", rec.config_toml());
    Ok(())
}

pub fn repair(args: &RepairArgs) -> anyhow::Result<()> {
    let rec = Recording::open(&args.file)?;
    if rec.is_complete() && args.out.is_none() {
        println!("{} is complete; nothing to repair", args.file.display());
        return Ok(());
    }
    let out = args.out.clone().unwrap_or_else(|| args.file.with_extension("mcap.repair-partial"));
    let n = rec.repair_to(&out)?;
    drop(rec);
    if args.out.is_none() {
        std::fs::rename(&out, &args.file).with_context(|| format!("cannot replace {}", args.file.display()))?;
    }
    println!("wrote {} messages to {}", n, args.out.as_ref().unwrap_or(&args.file).display());
    Ok(())
}
