//! `sonopeen-analyse` as a user meets it: a report from a real recording, and clear errors
//! for files that are not recordings.

use std::process::Command;

fn analyse(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sonopeen-analyse")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn bad_inputs_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("sonopeen-analyse-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = dir.join("notes.mcap");
    std::fs::write(&text, b"this is not a recording").unwrap();
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let cases: [(&[&str], &str); 4] = [
        (&["report", "/nonexistent/run.mcap"], "cannot open recording /nonexistent/run.mcap"),
        (&["report", text.to_str().unwrap()], "not an MCAP file"),
        (&["tables", empty.to_str().unwrap()], "is empty"),
        (&["report", "--from", "2", "--to", "1", text.to_str().unwrap()], "not an MCAP file"),
    ];
    for (args, needle) in cases {
        let (ok, _, err) = analyse(args);
        assert!(!ok, "{args:?} should fail");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(needle), "{args:?}: `{needle}` not in {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_report_and_tables_from_a_short_recording() {
    let dir = std::env::temp_dir().join(format!("sonopeen-analyse-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = sonopeen_config::load(
        sonopeen_config::Source::Preset("sec3.1-cw0.60"),
        &["run.warmup_s=0.2".into(), "run.duration_s=0.4".into()],
    )
    .unwrap();
    let file = dir.join("cw.mcap");
    sonopeen_record::session::record(&cfg, &file, &Default::default(), 1.0, &mut ()).unwrap();
    let out = dir.join("report");
    let (ok, stdout, err) = analyse(&["report", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--label-key", "restitution.side_wall.c", "--quiet"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("c = 0.6: N_cover centre"), "{stdout}");
    for f in ["cw/nr.png", "cw/nr_cover.csv", "cw/summary.json", "overlay_nr_cover.svg", "summary.json"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let (ok, stdout, err) = analyse(&["tables", file.to_str().unwrap(), "--out", dir.join("t").to_str().unwrap(), "--format", "both"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("impacts:") && stdout.contains("samples:"), "{stdout}");
    assert!(dir.join("t/impacts.parquet").exists() && dir.join("t/collisions.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
}
