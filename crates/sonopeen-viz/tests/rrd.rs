//! The `.rrd` files this crate writes, read back with Rerun's own decoder
//! (`re_log_encoding`, the loader the viewer uses): the expected entities, one row per
//! frame on each per-frame entity, and sphere positions equal to the replay's exact states.

use re_chunk::Chunk;
use re_log_encoding::DecoderApp;
use re_log_types::LogMsg;
use rerun::components::Position3D;
use sonopeen_engine::{EventKind, Simulation};
use sonopeen_record::session::{self, Monitor};
use sonopeen_record::{RecorderOptions, Recording};
use sonopeen_viz::{Live, Options, Stream, Target, VizError, Window, convert, paths};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sonopeen-viz-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The N = 200 preset of Table 1, 0.3 s in all.
fn config() -> sonopeen_engine::Config {
    sonopeen_config::load(
        sonopeen_config::Source::Preset("table1-n200"),
        &["run.warmup_s=0.05".into(), "run.duration_s=0.25".into()],
    )
    .unwrap()
}

/// What a decoded .rrd holds, per entity of the recording store.
#[derive(Default)]
struct Decoded {
    /// Rows of temporal chunks, per entity.
    rows: BTreeMap<String, usize>,
    /// Entities with static data.
    statics: BTreeMap<String, usize>,
    /// Sphere positions per frame number.
    spheres: BTreeMap<i64, Vec<[f32; 3]>>,
    /// Number of cover marks per frame number.
    marks: BTreeMap<i64, usize>,
    /// Spin marks' positions per frame number (a run that spins).
    spin_marks: BTreeMap<i64, Vec<[f32; 3]>>,
    blueprint_messages: usize,
}

fn decode(path: &Path) -> Decoded {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut d = Decoded::default();
    for msg in DecoderApp::decode_eager(file).expect("an rrd stream") {
        let msg = msg.expect("every message decodes");
        if msg.store_id().is_blueprint() {
            d.blueprint_messages += 1;
            continue;
        }
        let LogMsg::ArrowMsg(_, arrow) = msg else { continue };
        let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk");
        let entity = chunk.entity_path().to_string().trim_start_matches('/').to_owned();
        if chunk.is_static() {
            *d.statics.entry(entity).or_default() += chunk.num_rows();
            continue;
        }
        *d.rows.entry(entity.clone()).or_default() += chunk.num_rows();
        if entity == paths::SPHERES || entity == paths::COVER_IMPACTS || entity == paths::SPIN_MARKERS {
            let frames =
                chunk.timelines().get(&paths::FRAME.into()).expect("a frame timeline").times_raw().to_vec();
            let positions: Vec<Vec<[f32; 3]>> = chunk
                .iter_component::<Position3D>(rerun::Points3D::descriptor_positions().component)
                .map(|batch| batch.iter().map(|p| [p.x(), p.y(), p.z()]).collect())
                .collect();
            assert_eq!(positions.len(), frames.len());
            for (f, p) in frames.into_iter().zip(positions) {
                if entity == paths::SPHERES {
                    d.spheres.insert(f, p);
                } else if entity == paths::SPIN_MARKERS {
                    d.spin_marks.insert(f, p);
                } else {
                    d.marks.insert(f, p.len());
                }
            }
        }
    }
    d
}

#[test]
fn a_recording_converts_to_an_rrd_with_every_entity_and_frame() {
    let dir = dir("convert");
    let mcap = dir.join("n200.mcap");
    let config = config();
    session::record(&config, &mcap, &RecorderOptions::default(), 0.01, &mut ()).unwrap();
    let recording = Recording::open(&mcap).unwrap();
    let rrd = dir.join("n200.rrd");
    let options = Options { fps: 1000.0, ..Options::default() };
    let stream = Stream::open(&Target::Save(rrd.clone()), recording.config(), "n200", options).unwrap();
    let stats = convert(&recording, stream, Window::default(), &mut |_, _| {}).unwrap();
    // Frames at 0, 1, …, 300 ms.
    assert_eq!(stats.stream.frames, 301);
    assert_eq!(stats.stream.sphere_points, 301 * 200);
    assert_eq!(stats.stream.first_frame_s, 0.0);
    assert!((stats.stream.last_frame_s - 0.3).abs() < 1e-12);

    let d = decode(&rrd);
    for entity in [
        paths::SPHERES,
        paths::COVER_IMPACTS,
        paths::SONOTRODE,
        paths::RATE_COVER,
        paths::RATE_SONOTRODE,
        paths::KINETIC_ENERGY,
        paths::REGULARISED,
    ] {
        assert_eq!(d.rows.get(entity), Some(&301), "rows of {entity}: {:?}", d.rows);
    }
    for entity in [
        paths::CHAMBER,
        paths::SIDE_WALL,
        paths::COVER,
        paths::SONOTRODE_PLATE,
        paths::SPHERES,
        paths::LEGEND,
    ] {
        assert!(d.statics.contains_key(entity), "no static {entity}: {:?}", d.statics);
    }
    assert!(d.blueprint_messages > 0, "the default blueprint is in the file");

    // The positions are the replay's exact states at the frame times.
    let times: Vec<f64> = [0u32, 57, 150, 300].iter().map(|&k| k as f64 * 1e-3).collect();
    let exact = recording.states_at(&times).unwrap();
    for (k, states) in [0i64, 57, 150, 300].into_iter().zip(exact) {
        let logged = &d.spheres[&k];
        assert_eq!(logged.len(), 200);
        for (p, s) in logged.iter().zip(&states) {
            assert_eq!(*p, [s.r[0] as f32, s.r[1] as f32, s.r[2] as f32], "frame {k}");
        }
    }
    // Every cover impact shows up as a mark for its lifetime: the marks summed over the
    // frames count each impact about lifetime × fps = 20 times.
    let cover = recording
        .replay()
        .filter_map(|e| e.ok())
        .filter(|e| e.record.event_kind() == Some(EventKind::Cover) && e.record.flags & 2 == 0)
        .count();
    assert!(cover > 20, "{cover} cover impacts");
    let marks: usize = d.marks.values().sum();
    let expected = 20.0 * cover as f64;
    assert!((marks as f64 - expected).abs() < 0.1 * expected + 40.0, "{marks} marks for {cover} impacts");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_window_gives_its_frames() {
    let dir = dir("window");
    let mcap = dir.join("n200.mcap");
    session::record(&config(), &mcap, &RecorderOptions::default(), 0.01, &mut ()).unwrap();
    let recording = Recording::open(&mcap).unwrap();
    let rrd = dir.join("w.rrd");
    let stream = Stream::open(
        &Target::Save(rrd.clone()),
        recording.config(),
        "w",
        Options { fps: 500.0, ..Options::default() },
    )
    .unwrap();
    let stats =
        convert(&recording, stream, Window { from_s: Some(0.26), to_s: Some(0.29) }, &mut |_, _| {}).unwrap();
    // 0.26 + k / 500 ≤ 0.29: k = 0 … 15.
    assert_eq!(stats.stream.frames, 16);
    let d = decode(&rrd);
    assert_eq!(d.rows[paths::SPHERES], 16);
    let exact = recording.states_at(&[0.26 + 7.0 / 500.0]).unwrap();
    for (p, s) in d.spheres[&7].iter().zip(&exact[0]) {
        assert_eq!(*p, [s.r[0] as f32, s.r[1] as f32, s.r[2] as f32]);
    }
    // A window past the end is refused, naming the option.
    let stream =
        Stream::open(&Target::Save(dir.join("x.rrd")), recording.config(), "x", Options::default()).unwrap();
    let e =
        convert(&recording, stream, Window { from_s: Some(5.0), to_s: None }, &mut |_, _| {}).unwrap_err();
    assert!(matches!(e, VizError::Invalid { field: "from", .. }), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Runs a recorded simulation with a live stream tapped in, as `sonopeen run --rerun-save`.
struct Tap<'a>(&'a mut Live);

impl Monitor for Tap<'_> {
    fn begin(&mut self, sim: &Simulation) {
        self.0.begin(sim);
    }
    fn progress(&mut self, sim: &Simulation) {
        self.0.step(sim);
    }
    fn tap(&mut self) -> Option<&mut dyn sonopeen_engine::EventSink> {
        Some(self.0)
    }
}

#[test]
fn a_live_stream_sees_every_impact_and_leaves_the_recording_unchanged() {
    let dir = dir("live");
    let config = config();
    let plain = dir.join("plain.mcap");
    session::record(&config, &plain, &RecorderOptions::default(), 0.01, &mut ()).unwrap();
    let rrd = dir.join("live.rrd");
    let stream = Stream::open(
        &Target::Save(rrd.clone()),
        &config,
        "live",
        Options { fps: 200.0, batch_frames: 10, ..Options::default() },
    )
    .unwrap();
    let mut live = Live::new(stream);
    let tapped = dir.join("tapped.mcap");
    let (sim, _) = session::record(
        &config,
        &tapped,
        &RecorderOptions::default(),
        live.frame_interval(),
        &mut Tap(&mut live),
    )
    .unwrap();
    let stats = live.finish().unwrap();
    // The tap only observes: the same run, byte for byte.
    assert_eq!(std::fs::read(&plain).unwrap(), std::fs::read(&tapped).unwrap());
    // Every non-grazing cover and sonotrode collision reached the stream.
    let recording = Recording::open(&tapped).unwrap();
    let count = |kind| {
        recording
            .replay()
            .filter_map(|e| e.ok())
            .filter(|e| e.record.event_kind() == Some(kind) && e.record.flags & 2 == 0)
            .count() as u64
    };
    assert_eq!(stats.cover_impacts, count(EventKind::Cover));
    assert_eq!(stats.sonotrode_impacts, count(EventKind::Sonotrode));
    // A frame at t = 0 and one per 5 ms after (slice ends; round-off may add one at a keyframe).
    assert!((61..=63).contains(&stats.frames), "{} frames", stats.frames);
    let d = decode(&rrd);
    assert_eq!(d.rows[paths::SPHERES] as u64, stats.frames);
    // The last frame is the simulation's final state.
    let last = d.spheres.values().last().unwrap();
    for (p, s) in last.iter().zip(sim.states()) {
        assert_eq!(*p, [s.r[0] as f32, s.r[1] as f32, s.r[2] as f32]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_options_and_targets_are_refused_clearly() {
    let config = config();
    let e = Stream::open(
        &Target::Save(dir("bad").join("x.rrd")),
        &config,
        "x",
        Options { fps: 0.0, ..Options::default() },
    )
    .err()
    .unwrap();
    assert_eq!(e.to_string(), "fps = 0 is not allowed: a finite number > 0");
    let e = Stream::open(&Target::Connect("localhost:9876".into()), &config, "x", Options::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("rerun+http://127.0.0.1:9876/proxy"), "{e}");
    let mut boxed = config.clone();
    boxed.domain = sonopeen_engine::config::Domain::PeriodicBox { packing_fraction: 0.3 };
    let e =
        Stream::open(&Target::Save(dir("bad").join("y.rrd")), &boxed, "y", Options::default()).err().unwrap();
    assert!(e.to_string().contains("domain.kind"), "{e}");
    std::fs::remove_dir_all(dir("bad")).ok();
}

#[test]
fn a_part_is_a_coloured_mesh_with_its_impacts_marked() {
    // The pin preset: the part as a static Mesh3D with its 10 752 triangles, recoloured by
    // the accumulated impact density once per batch, and every impact on it marked.
    let dir = dir("part");
    let mcap = dir.join("pin.mcap");
    let config = sonopeen_config::load(
        sonopeen_config::Source::Preset("table1-n1000-pin"),
        &["run.warmup_s=0.2".into(), "run.duration_s=0.1".into()],
    )
    .unwrap();
    session::record(&config, &mcap, &RecorderOptions::default(), 0.01, &mut ()).unwrap();
    let recording = Recording::open(&mcap).unwrap();
    let rrd = dir.join("pin.rrd");
    let options = Options { fps: 1000.0, batch_frames: 100, ..Options::default() };
    let stream = Stream::open(&Target::Save(rrd.clone()), recording.config(), "pin", options).unwrap();
    let stats = convert(&recording, stream, Window::default(), &mut |_, _| {}).unwrap();
    let hits = recording
        .replay()
        .filter_map(|e| e.ok())
        .filter(|e| e.record.part().is_some() && e.record.flags & 2 == 0)
        .count();
    assert!(hits > 50, "{hits} impacts on the pin");
    assert_eq!(stats.stream.part_impacts as usize, hits);
    let d = decode(&rrd);
    let mesh = format!("{}/pin", paths::PARTS);
    assert!(d.statics.contains_key(&mesh), "no static part mesh: {:?}", d.statics);
    assert_eq!(d.rows.get(paths::PART_IMPACTS), Some(&301), "a row of part marks per frame: {:?}", d.rows);
    // Recoloured once per batch of 100 frames (301 frames: 4 batches).
    assert_eq!(d.rows.get(&mesh), Some(&4), "{:?}", d.rows);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn spinning_shot_shows_marks_that_turn_with_it_and_its_rotational_energy() {
    let dir = dir("spin");
    let mcap = dir.join("rough.mcap");
    let config = sonopeen_config::load(
        sonopeen_config::Source::Preset("table1-n1000-rough"),
        &["shot.count=200".into(), "run.warmup_s=0.05".into(), "run.duration_s=0.15".into()],
    )
    .unwrap();
    session::record(&config, &mcap, &RecorderOptions::default(), 0.01, &mut ()).unwrap();
    let recording = Recording::open(&mcap).unwrap();
    let rrd = dir.join("rough.rrd");
    let options = Options { fps: 1000.0, colour_by_rotation: true, ..Options::default() };
    let stream = Stream::open(&Target::Save(rrd.clone()), recording.config(), "rough", options).unwrap();
    let stats = convert(&recording, stream, Window::default(), &mut |_, _| {}).unwrap();
    assert_eq!(stats.stream.frames, 201);
    let d = decode(&rrd);
    for entity in [paths::SPIN_MARKERS, paths::ROTATIONAL_ENERGY] {
        assert_eq!(d.rows.get(entity), Some(&201), "rows of {entity}: {:?}", d.rows);
        assert!(d.statics.contains_key(entity), "no static {entity}");
    }
    // Each mark lies on its sphere's surface, and a spinning sphere's mark moves round it
    // between frames.
    let a = 0.5 * config.shot.diameter_m;
    let (mut turned, mut checked) = (0, 0);
    for (k, marks) in &d.spin_marks {
        let spheres = &d.spheres[k];
        assert_eq!(marks.len(), spheres.len());
        for (m, c) in marks.iter().zip(spheres) {
            let r = ((m[0] - c[0]).powi(2) + (m[1] - c[1]).powi(2) + (m[2] - c[2]).powi(2)).sqrt() as f64;
            assert!((r - a).abs() < 1e-6, "frame {k}: a mark {r} m from its centre");
            checked += 1;
        }
        if let Some(prev) = d.spin_marks.get(&(k - 1)) {
            let prev_c = &d.spheres[&(k - 1)];
            turned += marks
                .iter()
                .zip(spheres)
                .zip(prev.iter().zip(prev_c))
                .filter(|((m, c), (pm, pc))| (0..3).any(|x| ((m[x] - c[x]) - (pm[x] - pc[x])).abs() > 1e-6))
                .count();
        }
    }
    assert_eq!(checked, 201 * 200);
    assert!(turned > 10_000, "{turned} marks turned between frames");
    // A run without friction logs neither.
    let plain = dir.join("plain.rrd");
    let mcap_plain = dir.join("plain.mcap");
    session::record(&config_plain(), &mcap_plain, &RecorderOptions::default(), 0.01, &mut ()).unwrap();
    let rec_plain = Recording::open(&mcap_plain).unwrap();
    let stream =
        Stream::open(&Target::Save(plain.clone()), rec_plain.config(), "plain", Options::default()).unwrap();
    convert(&rec_plain, stream, Window::default(), &mut |_, _| {}).unwrap();
    let d = decode(&plain);
    assert!(!d.rows.contains_key(paths::SPIN_MARKERS) && !d.statics.contains_key(paths::SPIN_MARKERS));
    std::fs::remove_dir_all(&dir).ok();
}

fn config_plain() -> sonopeen_engine::Config {
    sonopeen_config::load(
        sonopeen_config::Source::Preset("table1-n200"),
        &["run.warmup_s=0.05".into(), "run.duration_s=0.05".into()],
    )
    .unwrap()
}
