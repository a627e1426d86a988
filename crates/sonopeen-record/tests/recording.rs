//! Recordings are lossless, deterministic, resumable, and bad files are clear errors.

use sonopeen_engine::{Collision, Config, EventKind, Simulation};
use sonopeen_record::session::{self, Monitor};
use sonopeen_record::{RecordError, Recorder, RecorderOptions, Recording};
use std::path::PathBuf;

/// Replays the whole recording, comparing each keyframe it meets with the replayed states:
/// the events, the number of keyframes, and of spheres whose states differed.
fn replay_against_keyframes(rec: &Recording) -> (Vec<sonopeen_record::ReplayEvent>, usize, usize) {
    let (mut keyframes, mut mismatches) = (0, 0);
    let events = rec
        .replay()
        .on_keyframe(|k, replayed| {
            keyframes += 1;
            mismatches += k.spheres.iter().zip(replayed).filter(|(a, b)| a != b).count();
        })
        .map(|e| e.unwrap())
        .collect();
    (events, keyframes, mismatches)
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sonopeen-record-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn config(preset: &str, duration: f64) -> Config {
    sonopeen_config::load(
        sonopeen_config::Source::Preset(preset),
        &[format!("run.duration_s={duration}"), "run.warmup_s=0.1".into()],
    )
    .unwrap()
}

fn options() -> RecorderOptions {
    RecorderOptions { keyframe_interval_s: 0.05, chunk_size_bytes: 256 << 10, ..RecorderOptions::default() }
}

fn record(cfg: &Config, name: &str) -> PathBuf {
    let path = temp(name);
    session::record(cfg, &path, &options(), 0.01, &mut ()).unwrap();
    path
}

#[test]
fn replay_reproduces_every_keyframe_bit_for_bit() {
    // c_w = 0.2: spheres slide on the wall, so sliding states go through keyframes too.
    let path = record(&config("sec3.1-cw0.20", 0.3), "roundtrip.mcap");
    let rec = Recording::open(&path).unwrap();
    assert!(rec.is_complete());
    let mut checked = 0;
    let mut mismatches = 0;
    let replay = rec.replay().on_keyframe(|k, replayed| {
        checked += 1;
        // Bit for bit: compare the raw bits of every field.
        for (a, b) in k.spheres.iter().zip(replayed) {
            let bits = |s: &sonopeen_engine::LazyState| {
                let mut b: Vec<u64> = [s.r, s.v]
                    .concat()
                    .iter()
                    .chain([s.t, s.last_collision].iter())
                    .map(|x| x.to_bits())
                    .collect();
                b.push(s.sliding as u64);
                b
            };
            if bits(a) != bits(b) {
                mismatches += 1;
            }
        }
    });
    let events = replay.inspect(|e| assert!(e.is_ok(), "{e:?}")).count();
    assert!(events > 2_000, "{events}");
    let last = rec.keyframes().last().unwrap().unwrap();
    assert!(last.spheres.iter().any(|s| s.sliding), "some spheres slide");
    assert_eq!(checked, 8, "keyframes every 0.05 s over 0.4 s, after the first");
    assert_eq!(mismatches, 0);
}

#[test]
fn replayed_events_match_the_engine_and_states_at_any_time() {
    let cfg = config("sec3.1-cw0.60", 0.1);
    let path = record(&cfg, "states.mcap");
    let rec = Recording::open(&path).unwrap();
    // The engine's own events, for comparison.
    let mut sim = Simulation::new(&cfg).unwrap();
    let mut engine: Vec<Collision> = Vec::new();
    sim.run_until(0.2, &mut engine).unwrap();
    let replayed: Vec<_> = rec.replay().map(|e| e.unwrap()).collect();
    assert_eq!(replayed.len(), engine.len());
    for (r, e) in replayed.iter().zip(&engine) {
        assert_eq!(r.record.time_s.to_bits(), e.time.to_bits());
        assert_eq!(r.r_i, e.after_i.r);
        assert_eq!(r.v_i_before, e.v_i_before);
        assert_eq!(r.v_i_after, e.after_i.v);
        if e.kind == EventKind::Pair {
            assert_eq!(r.r_j, e.after_j.r);
            assert_eq!(r.v_j_after, e.after_j.v);
        }
        if e.kind == EventKind::Sonotrode {
            assert_eq!(r.wall_velocity, e.wall_velocity);
        }
    }
    // States at arbitrary times, from the nearest keyframe on, equal the engine's.
    let times = [0.0, 0.0123, 0.05, 0.1337, 0.2];
    let states = rec.states_at(&times).unwrap();
    let mut sim = Simulation::new(&cfg).unwrap();
    for (t, s) in times.iter().zip(&states) {
        sim.run_until(*t, &mut ()).unwrap();
        assert_eq!(s, &sim.states(), "t = {t}");
    }
    // Seeking through the chunk index lands on the same states.
    let mut from = rec.replay_from(0.13).unwrap();
    from.advance_to(0.1337).unwrap();
    assert_eq!(from.states_at(0.1337), states[3]);
}

#[test]
fn the_same_configuration_and_seed_give_a_byte_identical_file() {
    let cfg = config("table1-n200", 0.2);
    let a = std::fs::read(record(&cfg, "det-a.mcap")).unwrap();
    let b = std::fs::read(record(&cfg, "det-b.mcap")).unwrap();
    assert!(a.len() > 100_000);
    assert!(a == b, "recordings differ");
}

/// Stops after a given simulated time, like Ctrl-C.
struct StopAt(f64, bool);
impl Monitor for StopAt {
    fn progress(&mut self, sim: &Simulation) {
        self.1 = sim.time() >= self.0;
    }
    fn stop_requested(&self) -> bool {
        self.1
    }
}

#[test]
fn a_cut_off_recording_resumes_to_the_uninterrupted_file_bit_for_bit() {
    let cfg = config("table1-n1000", 0.3);
    let whole = std::fs::read(record(&cfg, "resume-whole.mcap")).unwrap();
    // A crash: the file cut at arbitrary points, as a kill leaves it.
    for (k, fraction) in [0.35, 0.62, 0.9].into_iter().enumerate() {
        let path = temp(&format!("resume-cut-{k}.mcap"));
        std::fs::write(&path, &whole[..(whole.len() as f64 * fraction) as usize]).unwrap();
        let cut = Recording::open(&path).unwrap();
        assert!(!cut.is_complete());
        assert!(cut.warning().unwrap().contains("sonopeen repair"));
        let info = cut.info().unwrap();
        assert!(info.collisions > 0 && !info.complete);
        drop(cut);
        session::resume(&path, 0.01, &mut ()).unwrap();
        assert!(std::fs::read(&path).unwrap() == whole, "resumed from a cut at {fraction} differs");
    }
    // A clean stop (Ctrl-C) leaves a finished file that resumes to the same events.
    let path = temp("resume-stopped.mcap");
    let (_, outcome) = session::record(&cfg, &path, &options(), 0.01, &mut StopAt(0.17, false)).unwrap();
    assert!(outcome.interrupted);
    assert!(Recording::open(&path).unwrap().is_complete());
    session::resume(&path, 0.01, &mut ()).unwrap();
    // It continues from the last keyframe on the grid, so the stop keyframe and the
    // events after that keyframe are computed again: the very file of the whole run.
    assert!(
        std::fs::read(&path).unwrap() == whole,
        "a resumed Ctrl-C stop differs from the uninterrupted run"
    );
}

/// The dense periodic box, predicted from neighbour lists: a resumed run makes its shells
/// afresh round where the spheres are at the keyframe, where the uninterrupted run's shells
/// lie wherever each sphere last left one, but shells decide which pairs are tested, never
/// when a collision happens, and the resumed file is the uninterrupted one byte for byte.
#[test]
fn a_cut_off_recording_of_the_dense_box_resumes_bit_for_bit() {
    let toml = r#"
[domain]
kind = "periodic_box"
packing_fraction = 0.45
[shot]
count = 500
diameter_m = 0.003
[gravity]
g_m_s2 = 0.0
[restitution]
pair = { law = "constant", c = 1.0 }
side_wall = { law = "constant", c = 1.0 }
cover = { law = "constant", c = 1.0 }
sonotrode = { law = "constant", c = 1.0 }
[collapse]
tc_s = 0.0
[run]
seed = 5
duration_s = 0.04
warmup_s = 0.0
"#;
    let cfg =
        sonopeen_config::load(sonopeen_config::Source::Text { toml, origin: "dense box" }, &[]).unwrap();
    let options = RecorderOptions {
        keyframe_interval_s: 0.01,
        chunk_size_bytes: 64 << 10,
        ..RecorderOptions::default()
    };
    let whole_path = temp("resume-box-whole.mcap");
    session::record(&cfg, &whole_path, &options, 0.002, &mut ()).unwrap();
    let whole = std::fs::read(&whole_path).unwrap();
    let rec = Recording::open(&whole_path).unwrap();
    assert!(rec.collisions().count() > 50_000);
    drop(rec);
    for (k, fraction) in [0.4, 0.85].into_iter().enumerate() {
        let path = temp(&format!("resume-box-cut-{k}.mcap"));
        std::fs::write(&path, &whole[..(whole.len() as f64 * fraction) as usize]).unwrap();
        session::resume(&path, 0.002, &mut ()).unwrap();
        assert!(std::fs::read(&path).unwrap() == whole, "the box resumed from a cut at {fraction} differs");
    }
}

#[test]
fn repair_rewrites_a_cut_off_file_with_its_summary() {
    let cfg = config("table1-n200", 0.2);
    let whole = std::fs::read(record(&cfg, "repair-whole.mcap")).unwrap();
    let path = temp("repair-cut.mcap");
    std::fs::write(&path, &whole[..whole.len() * 2 / 3]).unwrap();
    let cut = Recording::open(&path).unwrap();
    let n_cut = cut.collisions().count();
    let out = temp("repair-fixed.mcap");
    cut.repair_to(&out).unwrap();
    let fixed = Recording::open(&out).unwrap();
    assert!(fixed.is_complete());
    assert_eq!(fixed.collisions().count(), n_cut);
    assert!(n_cut > 0);
}

#[test]
fn repacking_changes_the_compression_and_nothing_else() {
    let cfg = config("table1-n200", 0.2);
    let path = record(&cfg, "repack-zstd.mcap");
    let original = std::fs::read(&path).unwrap();
    let rec = Recording::open(&path).unwrap();
    assert!(rec.recorder_options().compress);
    let raw = temp("repack-raw.mcap");
    rec.repack_to(&raw, false, 0).unwrap();
    let copy = Recording::open(&raw).unwrap();
    assert!(copy.is_complete());
    assert!(!copy.recorder_options().compress);
    let bytes = std::fs::metadata(&raw).unwrap().len() as f64;
    assert!(
        bytes > 1.1 * original.len() as f64,
        "{bytes} bytes uncompressed against {} compressed",
        original.len()
    );
    // The same events, keyframes and segments.
    let events = |r: &Recording| r.collisions().map(|e| e.unwrap()).collect::<Vec<_>>();
    assert_eq!(events(&copy), events(&rec));
    assert!(events(&rec).len() > 1000);
    assert_eq!(copy.info().unwrap().keyframes, rec.info().unwrap().keyframes);
    assert_eq!(copy.segments(1).unwrap().map(|s| s.len()), rec.segments(1).unwrap().map(|s| s.len()));
    let t = [0.12, 0.2, 0.29];
    let (a, b) = (copy.states_at(&t).unwrap(), rec.states_at(&t).unwrap());
    assert!(a == b);
    // And back: the original, byte for byte.
    let back = temp("repack-back.mcap");
    copy.repack_to(&back, true, rec.recorder_options().compression_level).unwrap();
    assert!(std::fs::read(&back).unwrap() == original, "repacked back, the file differs");
}

fn open_err(bytes: &[u8], name: &str) -> RecordError {
    let path = temp(name);
    std::fs::write(&path, bytes).unwrap();
    match Recording::open(&path) {
        Err(e) => e,
        Ok(r) => {
            // Opened: reading must then fail cleanly or end early, never panic.
            let _ = r.info();
            let _ = r.replay().count();
            panic!("{name} opened")
        }
    }
}

#[test]
fn bad_files_give_clear_errors_and_never_panic() {
    let missing = Recording::open(temp("does-not-exist.mcap")).err().unwrap();
    assert!(missing.to_string().contains("cannot open recording"), "{missing}");
    assert!(open_err(b"", "empty.mcap").to_string().contains("is empty"));
    assert!(open_err(b"hello, world, not an mcap", "text.mcap").to_string().contains("not an MCAP file"));

    // A valid MCAP that is not a sonopeen recording.
    let path = temp("foreign.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
    w.finish().unwrap();
    drop(w);
    let e = Recording::open(&path).err().unwrap();
    assert!(e.to_string().contains("not a sonopeen recording"), "{e}");

    // A future format version.
    let path = temp("future.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("format_version".to_string(), "8".to_string());
    w.write_metadata(&mcap::records::Metadata { name: "sonopeen".into(), metadata: meta }).unwrap();
    w.finish().unwrap();
    drop(w);
    let e = Recording::open(&path).err().unwrap();
    assert!(matches!(e, RecordError::FutureVersion { found: 8, .. }), "{e}");
    assert!(e.to_string().contains("upgrade sonopeen"));

    // A short attachment record, on which mcap 0.26's record parser panics (a slice
    // index out of range, found by the fuzzer): inserted after the header record of a
    // real recording, it is a clear error.
    let whole = std::fs::read(record(&config("table1-n50", 0.05), "attachment-src.mcap")).unwrap();
    let header_len = u64::from_le_bytes(whole[9..17].try_into().unwrap()) as usize;
    let at = 8 + 9 + header_len;
    let mut bytes = whole[..at].to_vec();
    bytes.extend_from_slice(&[0x09, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    bytes.extend_from_slice(&whole[at..]);
    let e = open_err(&bytes, "short-attachment.mcap");
    assert!(e.to_string().contains("attachment record is shorter"), "{e}");

    // Corrupted bytes anywhere: an error or an early end, never a panic.
    let whole = std::fs::read(record(&config("table1-n50", 0.1), "corrupt-src.mcap")).unwrap();
    let mut rng = 0x9e3779b97f4a7c15u64;
    for k in 0..40 {
        let mut bytes = whole.clone();
        for _ in 0..8 {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let at = (rng % bytes.len() as u64) as usize;
            bytes[at] ^= (rng >> 32) as u8 | 1;
        }
        let path = temp(&format!("corrupt-{k}.mcap"));
        std::fs::write(&path, &bytes).unwrap();
        eprintln!("corrupt case {k}");
        if let Ok(r) = Recording::open(&path) {
            let _ = r.info();
            let _ = r.replay().take_while(|e| e.is_ok()).count();
            let _ = r.states_at(&[0.05]);
        }
    }
}

#[test]
fn recorder_options_are_validated() {
    let cfg = config("table1-n50", 0.1);
    let bad = RecorderOptions { keyframe_interval_s: 0.0, ..RecorderOptions::default() };
    let e = Recorder::create(&temp("bad-options.mcap"), &cfg, &bad).err().unwrap();
    assert!(e.to_string().contains("keyframe_interval_s"), "{e}");
}

#[test]
fn segments_replay_on_their_own_and_together_give_the_whole_replay() {
    // Small chunks (256 KiB) and keyframes every 0.05 s: many chunks per segment.
    let path = record(&config("table1-n400", 0.6), "segments.mcap");
    let rec = Recording::open(&path).unwrap();
    let whole: Vec<_> = rec.replay().map(|e| e.unwrap()).collect();
    for min_events in [0u64, 5_000, 40_000, u64::MAX] {
        let segments = rec.segments(min_events).unwrap().expect("a complete file has segments");
        assert!(!segments.is_empty());
        if min_events == 0 {
            // One segment per keyframe interval: 0.7 s / 0.05 s.
            assert_eq!(segments.len(), 14, "{segments:?}");
        }
        if min_events == u64::MAX {
            assert_eq!(segments.len(), 1);
        }
        let mut joined = Vec::new();
        for (k, s) in segments.iter().enumerate() {
            assert!(s.to_s >= s.from_s);
            if k > 0 {
                assert_eq!(s.from_s, segments[k - 1].to_s, "segments meet");
            }
            let mut replay = rec.replay_segment(s).unwrap();
            assert!(!replay.is_exhausted().unwrap() || k + 1 == segments.len());
            assert!((replay.time() - s.from_s).abs() < 1e-9, "starts at its keyframe");
            for e in replay {
                let e = e.unwrap();
                assert!(e.record.time_s > s.from_s - 1e-9 && e.record.time_s <= s.to_s + 1e-9);
                joined.push(e);
            }
        }
        assert_eq!(joined.len(), whole.len(), "min_events {min_events}");
        assert!(joined == whole, "segment replays differ from the whole replay (min_events {min_events})");
    }
    // A cut-off file has no summary, hence no segments.
    let bytes = std::fs::read(&path).unwrap();
    let cut = temp("segments-cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert!(Recording::open(&cut).unwrap().segments(0).unwrap().is_none());
}

#[test]
fn uncompressed_recordings_hold_the_same_events_and_resume_bit_for_bit() {
    let cfg = config("table1-n400", 0.3);
    let zstd = record(&cfg, "zstd.mcap");
    let raw = temp("raw.mcap");
    let raw_options = RecorderOptions { compress: false, ..options() };
    session::record(&cfg, &raw, &raw_options, 0.01, &mut ()).unwrap();
    let (a, b) = (Recording::open(&zstd).unwrap(), Recording::open(&raw).unwrap());
    assert!(b.file_bytes() > a.file_bytes(), "{} vs {} bytes", b.file_bytes(), a.file_bytes());
    assert_eq!(b.metadata()["compression"], "none");
    assert!(!b.recorder_options().compress && a.recorder_options().compress);
    let ea: Vec<_> = a.replay().map(|e| e.unwrap()).collect();
    let eb: Vec<_> = b.replay().map(|e| e.unwrap()).collect();
    assert!(!ea.is_empty() && ea == eb);
    // Its segments replay it whole too.
    let joined: Vec<_> = b
        .segments(0)
        .unwrap()
        .unwrap()
        .iter()
        .flat_map(|s| b.replay_segment(s).unwrap().map(|e| e.unwrap()).collect::<Vec<_>>())
        .collect();
    assert!(joined == eb);
    // Cut, and resumed uncompressed to the very same bytes.
    let whole = std::fs::read(&raw).unwrap();
    let cut = temp("raw-cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    drop(b);
    session::resume(&cut, 0.01, &mut ()).unwrap();
    assert!(std::fs::read(&cut).unwrap() == whole, "the resumed uncompressed file differs");
}

/// A version 1 recording, written by the format 1 writer (sonopeen before parts, commit
/// 68d5e4e: `sonopeen run --preset table1-n200 --set run.warmup_s=0.05 --duration 0.1
/// --keyframe-interval 0.05`), still reads, replays and analyses as before.
#[test]
fn a_version_1_recording_still_reads_and_replays_exactly() {
    let v1 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/v1-table1-n200.mcap");
    let rec = Recording::open(&v1).unwrap();
    assert_eq!(rec.info().unwrap().format_version, 1);
    assert!(rec.config().parts.is_empty());
    // The replay equals the current engine's run of the recorded configuration, event for
    // event (the engine's chamber is unchanged by format 2).
    let mut sim = Simulation::new(rec.config()).unwrap();
    let mut engine: Vec<Collision> = Vec::new();
    sim.run_until(0.15, &mut engine).unwrap();
    let (replayed, keyframes, mismatches) = replay_against_keyframes(&rec);
    assert_eq!(replayed.len(), engine.len());
    for (r, e) in replayed.iter().zip(&engine) {
        assert_eq!(r.record.time_s.to_bits(), e.time.to_bits());
        assert_eq!((r.r_i, r.v_i_after), (e.after_i.r, e.after_i.v));
    }
    assert!(keyframes >= 2 && mismatches == 0, "{keyframes} keyframes, {mismatches} mismatches");
    let last = rec.keyframes().last().unwrap().unwrap();
    assert_eq!(last.counters.total(), engine.len() as u64);
    // Repacked, it becomes a file of the current version with the same events.
    let out = temp("v1-repacked.mcap");
    rec.repack_to(&out, true, 3).unwrap();
    let v2 = Recording::open(&out).unwrap();
    // Version 3: the format of a run without spin.
    assert_eq!(v2.info().unwrap().format_version, 3);
    let again: Vec<_> = v2.replay().map(|e| e.unwrap()).collect();
    assert_eq!(again, replayed);
    assert_eq!(v2.keyframes().last().unwrap().unwrap().counters, last.counters);
}

/// A version 2 recording, written by the format 2 writer (commit b24b65d: `sonopeen run
/// --preset table1-n1000-pin --set shot.count=100 --set run.warmup_s=0.05 --duration 0.05
/// --keyframe-interval 0.025`), still reads and replays exactly: every keyframe equals the
/// replayed states, its part impacts name triangles of its mesh attachment, and repacked it
/// becomes a current file with the same events.
#[test]
fn a_version_2_recording_still_reads_and_replays_exactly() {
    let v2 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/v2-pin-n100.mcap");
    let rec = Recording::open(&v2).unwrap();
    let info = rec.info().unwrap();
    assert_eq!((info.format_version, rec.config().parts.len()), (2, 1));
    assert_eq!(rec.config().parts[0].placed.triangles.len(), 10_752);
    let (replayed, keyframes, mismatches) = replay_against_keyframes(&rec);
    let on_part = replayed.iter().filter(|e| e.record.part().is_some()).count();
    assert!(keyframes >= 3 && mismatches == 0, "{keyframes} keyframes, {mismatches} mismatches");
    assert_eq!(on_part as u64, info.by_part["pin"]);
    assert!(on_part > 0);
    let out = temp("v2-repacked.mcap");
    rec.repack_to(&out, true, 3).unwrap();
    let v3 = Recording::open(&out).unwrap();
    assert_eq!(v3.info().unwrap().format_version, 3);
    let again: Vec<_> = v3.replay().map(|e| e.unwrap()).collect();
    assert_eq!(again, replayed);
}

/// The pin preset (a 10 752-triangle part hanging from the cover) recorded for a short while.
fn pin_config() -> Config {
    config("table1-n1000-pin", 0.1)
}

#[test]
fn a_recording_with_a_part_carries_its_mesh_and_replays_its_impacts_exactly() {
    let cfg = pin_config();
    let path = record(&cfg, "pin.mcap");
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.config(), &cfg, "the recorded configuration, meshes included, is the one run");
    let mut sim = Simulation::new(&cfg).unwrap();
    let mut engine: Vec<Collision> = Vec::new();
    sim.run_until(0.2, &mut engine).unwrap();
    let (replayed, _, mismatches) = replay_against_keyframes(&rec);
    assert_eq!(replayed.len(), engine.len());
    let mut hits = 0;
    for (r, e) in replayed.iter().zip(&engine) {
        assert_eq!(r.record.time_s.to_bits(), e.time.to_bits());
        assert_eq!((r.r_i, r.v_i_before, r.v_i_after), (e.after_i.r, e.v_i_before, e.after_i.v));
        if e.kind == EventKind::Part {
            hits += 1;
            assert_eq!((r.record.part(), r.record.j), (Some(e.part as usize), e.triangle));
            assert_eq!(r.normal, e.normal, "the replay finds the engine's contact normal");
            assert_eq!(r.normal_speed().to_bits(), e.normal_speed().to_bits());
            let foot = [
                r.r_i[0] + 0.0015 * r.normal[0],
                r.r_i[1] + 0.0015 * r.normal[1],
                r.r_i[2] + 0.0015 * r.normal[2],
            ];
            assert!(
                (0..3).all(|a| (foot[a] - r.contact[a]).abs() < 1e-9),
                "the contact is σ/2 along the normal"
            );
        }
    }
    assert!(hits > 50, "{hits} impacts on the pin");
    assert_eq!(mismatches, 0);
    let last = rec.keyframes().last().unwrap().unwrap();
    assert_eq!(last.counters.of(EventKind::Part), hits);
    // Cut off and resumed, it is the uninterrupted file byte for byte: the mesh comes from
    // the recording, not from the file system.
    let whole = std::fs::read(&path).unwrap();
    let cut = temp("pin-cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() * 2 / 3]).unwrap();
    session::resume(&cut, 0.01, &mut ()).unwrap();
    assert!(std::fs::read(&cut).unwrap() == whole, "the resumed recording differs");
}

#[test]
fn spheres_held_by_the_floor_replay_and_resume_exactly() {
    // The §3.1 chamber with the sonotrode switched off and an inelastic floor: the shot
    // settles and the floor holds it (flags bits 4–5 of the events, bit 1 of the keyframes).
    let cfg = sonopeen_config::load(
        sonopeen_config::Source::Preset("sec3.1-cw0.60"),
        &[
            "sonotrode.amplitude_m=0".into(),
            "restitution.sonotrode.c=0.5".into(),
            "run.warmup_s=0.1".into(),
            "run.duration_s=0.6".into(),
        ],
    )
    .unwrap();
    let path = record(&cfg, "floor.mcap");
    let rec = Recording::open(&path).unwrap();
    let (events, checked, mismatches) = replay_against_keyframes(&rec);
    let events = events.len();
    let last = rec.keyframes().last().unwrap().unwrap();
    let held = last.spheres.iter().filter(|s| s.resting).count();
    assert!(held > 150, "{held} spheres held at the end");
    assert!(checked >= 10 && mismatches == 0, "{checked} keyframes, {mismatches} mismatches");
    // The engine's states at the end equal the replay's.
    let mut sim = Simulation::new(&cfg).unwrap();
    sim.run_until(0.7, &mut ()).unwrap();
    assert_eq!(rec.states_at(&[0.7]).unwrap()[0], sim.states());
    assert!(events > 1000);
    let whole = std::fs::read(&path).unwrap();
    let cut = temp("floor-cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    session::resume(&cut, 0.01, &mut ()).unwrap();
    assert!(std::fs::read(&cut).unwrap() == whole, "the resumed recording differs");
}

/// A tray at z = 15 mm: a 20 mm square face (normals up) cut into 8 triangles, with a rim
/// of four vertical walls 4 mm high.
fn tray() -> sonopeen_geometry::TriMesh {
    let z = 0.015;
    let at = |i: usize, j: usize| [-0.01 + 0.01 * i as f64, -0.01 + 0.01 * j as f64, z];
    let mut soup = Vec::new();
    for i in 0..2 {
        for j in 0..2 {
            soup.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            soup.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    let c = [[-0.01, -0.01], [0.01, -0.01], [0.01, 0.01], [-0.01, 0.01]];
    for k in 0..4 {
        let (a, b) = (c[k], c[(k + 1) % 4]);
        let (p, q, r, s) =
            ([a[0], a[1], z], [b[0], b[1], z], [b[0], b[1], z + 0.004], [a[0], a[1], z + 0.004]);
        soup.push([p, q, r]);
        soup.push([p, r, s]);
    }
    sonopeen_geometry::TriMesh::from_soup(&soup).unwrap()
}

#[test]
fn spheres_held_by_a_face_replay_and_resume_exactly() {
    // The §3.1 chamber, sonotrode off, inelastic floor, an inelastic tray and a ramp: shot
    // settles on the floor and in the tray, each held (on the tray: placed σ/2 above the
    // contact at its capture, then moving horizontally until it leaves the tray's face), and
    // slides down the ramp held on it (accelerating in its plane).
    let mut cfg = sonopeen_config::load(
        sonopeen_config::Source::Preset("sec3.1-cw0.60"),
        &[
            "sonotrode.amplitude_m=0".into(),
            "restitution.sonotrode.c=0.5".into(),
            "run.warmup_s=0.1".into(),
            "run.duration_s=1.0".into(),
        ],
    )
    .unwrap();
    // And a ramp: a 24 mm square tilted by 12° about x, on which shot slides down, held.
    let ramp = {
        let (s, c) = 12f64.to_radians().sin_cos();
        let at = |x: f64, y: f64| [0.02 + x, y * c, 0.02 + y * s];
        let h = 0.012;
        sonopeen_geometry::TriMesh::new(
            vec![at(-h, -h), at(h, -h), at(h, h), at(-h, h)],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap()
    };
    let law = sonopeen_engine::config::RestitutionLaw::constant(0.5, 1.0);
    cfg.parts = vec![
        sonopeen_engine::Part::from_placed("tray", tray(), law),
        sonopeen_engine::Part::from_placed("ramp", ramp, law),
    ];
    cfg.validate().unwrap();
    let path = record(&cfg, "tray.mcap");
    let rec = Recording::open(&path).unwrap();
    let (events, checked, mismatches) = replay_against_keyframes(&rec);
    let last = rec.keyframes().last().unwrap().unwrap();
    let in_tray = last.spheres.iter().filter(|s| s.resting && s.r[2] > 0.015).count();
    assert!(in_tray >= 3, "{in_tray} spheres held in the tray at the end");
    assert!(checked >= 10 && mismatches == 0, "{checked} keyframes, {mismatches} mismatches");
    for part in [0, 1] {
        let held = events
            .iter()
            .filter(|e| {
                e.record.part() == Some(part) && e.record.flags & sonopeen_record::layout::FLAG_RESTING_I != 0
            })
            .count();
        assert!(held > 0, "no sphere held on part {part}");
    }
    let mut sim = Simulation::new(&cfg).unwrap();
    sim.run_until(1.1, &mut ()).unwrap();
    assert_eq!(rec.states_at(&[1.1]).unwrap()[0], sim.states());
    let whole = std::fs::read(&path).unwrap();
    let cut = temp("tray-cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    session::resume(&cut, 0.01, &mut ()).unwrap();
    assert!(std::fs::read(&cut).unwrap() == whole, "the resumed recording differs");
}

/// Whether any sphere of a keyframe spins.
fn spinning(k: &sonopeen_record::Keyframe) -> usize {
    k.spheres.iter().filter(|s| s.spin.iter().any(|&w| w != 0.0)).count()
}

#[test]
fn a_spinning_run_is_format_5_its_replay_turns_every_spin_to_the_bit_and_it_resumes_exactly() {
    let cfg = sonopeen_config::load(
        sonopeen_config::Source::Preset("table1-n1000-rough"),
        &["shot.count=300".into(), "run.duration_s=0.3".into(), "run.warmup_s=0.1".into()],
    )
    .unwrap();
    assert!(cfg.spins());
    let path = record(&cfg, "rough.mcap");
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.info().unwrap().format_version, 5);
    let (events, keyframes, mismatches) = replay_against_keyframes(&rec);
    assert!(keyframes >= 6 && mismatches == 0, "{keyframes} keyframes, {mismatches} mismatches");
    let last = rec.keyframes().last().unwrap().unwrap();
    assert!(spinning(&last) > 250, "{} of 300 spheres spin", spinning(&last));
    // The replayed events carry the spins before and after.
    assert!(events.iter().any(|e| e.spin_i_after != e.spin_i_before));
    // Cut off and resumed, it is the uninterrupted file byte for byte.
    let whole = std::fs::read(&path).unwrap();
    let cut = temp("rough-cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    session::resume(&cut, 0.01, &mut ()).unwrap();
    assert!(std::fs::read(&cut).unwrap() == whole, "the resumed spinning run differs");
    // And a run without friction stays in format 3.
    let plain = record(&config("table1-n200", 0.05), "plain.mcap");
    assert_eq!(Recording::open(&plain).unwrap().info().unwrap().format_version, 3);
}

#[test]
fn spinning_shot_on_parts_and_held_on_faces_replays_exactly() {
    // The tray and ramp of the held-spheres test, every surface rough: impacts on triangles
    // (their normals from the contact point) and spheres held on faces turn the spins too.
    let rough = sonopeen_engine::config::RestitutionLaw::rough(0.5, 0.3, 0.4);
    let mut cfg = sonopeen_config::load(
        sonopeen_config::Source::Preset("sec3.1-cw0.60"),
        &[
            "sonotrode.amplitude_m=0".into(),
            "shot.count=12".into(),
            "run.warmup_s=0.1".into(),
            "run.duration_s=0.6".into(),
        ],
    )
    .unwrap();
    // Few spheres, and shot on shot smooth: on a static floor with friction the held shot
    // cools, and a sphere that settles on a held one makes a resting contact that no
    // event-driven engine resolves (the run stops and says so,
    // `StallCause::RestingOnHeldShot`).
    let r = &mut cfg.restitution;
    (r.side_wall, r.cover, r.sonotrode) = (rough, rough, rough);
    r.pair = sonopeen_engine::config::RestitutionLaw::constant(0.5, 1.0);
    cfg.parts = vec![sonopeen_engine::Part::from_placed("tray", tray(), rough)];
    cfg.validate().unwrap();
    let path = record(&cfg, "rough-tray.mcap");
    let rec = Recording::open(&path).unwrap();
    let (events, keyframes, mismatches) = replay_against_keyframes(&rec);
    assert!(keyframes >= 6 && mismatches == 0, "{keyframes} keyframes, {mismatches} mismatches");
    let on_tray =
        events.iter().filter(|e| e.record.part() == Some(0) && e.spin_i_after != e.spin_i_before).count();
    assert!(on_tray > 0, "impacts on the tray turn the shot");
    assert!(events.iter().any(|e| e.record.flags & sonopeen_record::layout::FLAG_RESTING_I != 0));
    // Held shot slips and then rolls with its support's friction (format 5): the ends of
    // its slip phases are grazing events that keep it held, and the replay turns its spin
    // between events as the engine does.
    let held = sonopeen_record::layout::FLAG_RESTING_I | sonopeen_record::layout::FLAG_GRAZING;
    let slip_ends = events
        .iter()
        .filter(|e| {
            e.record.flags & held == held && e.record.event_kind() != Some(sonopeen_engine::EventKind::Pair)
        })
        .count();
    assert!(slip_ends > 10, "{slip_ends} slip phases ended");
    assert_eq!(rec.info().unwrap().format_version, 5);
    // Between events too, the replayed spins are the engine's, held shot's turned by friction.
    let mut sim = Simulation::new(&cfg).unwrap();
    let mut replay = rec.replay();
    let mut turning = 0;
    for k in 11..70 {
        let t = 0.01 * k as f64;
        sim.run_until(t, &mut ()).unwrap();
        replay.advance_to(t).unwrap();
        let engine: Vec<[f64; 3]> = (0..sim.len()).map(|i| sim.spin(i)).collect();
        assert_eq!(replay.spins_at(t), engine, "t = {t} s");
        turning += (0..sim.len()).filter(|&i| engine[i] != replay.lazy_states()[i].spin).count();
    }
    assert!(turning > 0, "no held sphere's spin turned between events");
}

/// Version 4 recordings, written by the format 4 writer (commit 64ce653): `sonopeen run
/// --preset table1-n1000-rough --set shot.count=50 --set run.warmup_s=0.05 --duration 0.05
/// --keyframe-interval 0.025` (no sphere can be held: the sonotrode vibrates and there is no
/// part), and the §3.1 chamber at rest with a rough floor (`--preset sec3.1-cw0.60 --set
/// sonotrode.amplitude_m=0 --set 'restitution.sonotrode={ law = "constant", c = 0.5, friction
/// = 0.3, beta0 = 0.4 }' --set shot.count=20`, the same times), where held shot moved without
/// friction. Both still replay exactly; a repack keeps version 4; the first, cut off, resumes to
/// the original byte for byte; the second cannot be resumed, and the refusal says why.
#[test]
fn version_4_recordings_replay_repack_as_version_4_and_resume_only_where_nothing_is_held() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    for name in ["v4-rough-n50.mcap", "v4-floor-n20.mcap"] {
        let rec = Recording::open(data.join(name)).unwrap();
        assert_eq!(rec.info().unwrap().format_version, 4, "{name}");
        let (replayed, keyframes, mismatches) = replay_against_keyframes(&rec);
        assert!(keyframes >= 3 && mismatches == 0, "{name}: {keyframes} keyframes, {mismatches} mismatches");
        let out = temp(&format!("repacked-{name}"));
        rec.repack_to(&out, true, 0).unwrap();
        let again = Recording::open(&out).unwrap();
        assert_eq!(again.info().unwrap().format_version, 4, "{name} repacked");
        assert_eq!(again.replay().map(|e| e.unwrap()).collect::<Vec<_>>(), replayed, "{name} repacked");
    }
    let whole = std::fs::read(data.join("v4-rough-n50.mcap")).unwrap();
    let cut = temp("v4-cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    session::resume(&cut, 0.01, &mut ()).unwrap();
    assert!(std::fs::read(&cut).unwrap() == whole, "the resumed version 4 recording differs");
    let held = std::fs::read(data.join("v4-floor-n20.mcap")).unwrap();
    let cut = temp("v4-floor-cut.mcap");
    std::fs::write(&cut, &held[..held.len() / 2]).unwrap();
    let e =
        session::resume(&cut, 0.01, &mut ()).err().expect("a version 4 file with held shot is not resumed");
    assert!(e.to_string().contains("format version 4") && e.to_string().contains("run it again"), "{e}");
}
