//! `sonopeen info` and `sonopeen repair`.

use crate::{InfoArgs, RepairArgs};
use anyhow::Context;
use sonopeen_record::Recording;

pub fn info(args: &InfoArgs) -> anyhow::Result<()> {
    let rec = Recording::open(&args.file)?;
    let info = rec.info()?;
    if args.json {
        return emit(&(serde_json::to_string_pretty(&info)? + "\n"));
    }
    let mut out = String::new();
    // Written whole at the end, so that a reader that stops early (`| head`) ends nothing
    // but the output.
    macro_rules! say {
        ($($t:tt)*) => {{
            use std::fmt::Write as _;
            let _ = writeln!(out, $($t)*);
        }};
    }
    let fmt_t = |t: Option<f64>| t.map_or("-".to_string(), |t| format!("{t:.6} s"));
    say!("recording       {}", info.path.display());
    say!("complete        {}", if info.complete { "yes (summary section present)" } else { "NO: cut off" });
    say!("written by      {} (format version {})", info.software_version, info.format_version);
    say!("file size       {} bytes", info.file_bytes);
    say!("collisions      {}", info.collisions);
    for (kind, n) in &info.by_kind {
        say!("  {kind:<13} {n}");
    }
    say!("regularised     {} ({:.2} %)", info.regularised, 100.0 * info.regularised as f64 / info.collisions.max(1) as f64);
    if info.grazing > 0 {
        say!("grazing         {} (no impulse)", info.grazing);
    }
    say!("bytes/collision {:.2}", info.bytes_per_collision);
    say!("events          {} to {}", fmt_t(info.first_event_s), fmt_t(info.last_event_s));
    say!(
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
    say!("\nconfiguration:\n{}", rec.config_toml());
    emit(&out)
}

/// Writes to stdout; a reader that has gone (a closed pipe) is not an error.
pub(crate) fn emit(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout.write_all(text.as_bytes()).and_then(|()| stdout.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r.context("cannot write to standard output")?),
    }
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
