//! Reading, seeking and replaying recordings.

use crate::layout::*;
use crate::writer::{COLLISIONS, KEYFRAMES, Recorder, RecorderOptions, STATS, WriteError, nanos};
use memmap2::Mmap;
use sonopeen_engine::sonotrode::Plate;
use sonopeen_engine::{Config, Counters, EventKind, LazyState, State};
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

mod repair;
mod replay;
mod scan;

pub use replay::{Flight, ReplayEvent, Replayer, Segment};
use scan::*;

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot open recording {path}: {reason}")]
    Open { path: PathBuf, reason: std::io::Error },
    #[error("{path} is empty: it is not a recording (was the run killed before it wrote anything?)")]
    Empty { path: PathBuf },
    #[error("{path} is not an MCAP file (its first bytes are not the MCAP magic)")]
    NotMcap { path: PathBuf },
    #[error("{path} is an MCAP file but not a sonopeen recording: {why}")]
    NotSonopeen { path: PathBuf, why: String },
    #[error(
        "{path} uses recording format version {found}, newer than this sonopeen reads (version {FORMAT_VERSION}); \
         upgrade sonopeen to read it"
    )]
    FutureVersion { path: PathBuf, found: u32 },
    #[error("{path}: the configuration stored in the recording is invalid: {why}")]
    BadConfig { path: PathBuf, why: String },
    #[error("{path} is corrupt: {why}")]
    Corrupt { path: PathBuf, why: String },
    #[error("{path}: {why}")]
    Resume { path: PathBuf, why: String },
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// A keyframe: every sphere's lazy state at one time, with the engine's counters.
#[derive(Clone, Debug, PartialEq)]
pub struct Keyframe {
    pub time: f64,
    pub counters: Counters,
    pub spheres: Vec<LazyState>,
}

/// One message, decoded.
enum Item {
    Block(Payload),
    Keyframe(Keyframe),
    Stats(StatsRecord),
}

/// An open recording (memory-mapped: nothing is read until asked for).
pub struct Recording {
    path: PathBuf,
    map: Arc<Mmap>,
    config: Config,
    metadata: BTreeMap<String, String>,
    summary: Option<mcap::Summary>,
    /// The file's format version (1 to 7).
    version: u32,
    /// A prism's or mesh chamber's cavity, whose triangles its wall impacts name.
    cavity: Option<Arc<sonopeen_geometry::TriMesh>>,
}

/// What `sonopeen info` reports.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RecordingInfo {
    pub path: PathBuf,
    pub complete: bool,
    pub file_bytes: u64,
    pub software_version: String,
    pub format_version: u32,
    pub collisions: u64,
    pub by_kind: BTreeMap<String, u64>,
    /// Impacts on each part, by its name (empty without parts).
    pub by_part: BTreeMap<String, u64>,
    pub regularised: u64,
    pub grazing: u64,
    pub keyframes: u64,
    pub stats_messages: u64,
    pub first_event_s: Option<f64>,
    pub last_event_s: Option<f64>,
    pub last_keyframe_s: Option<f64>,
    /// Simulated time the configuration asks for: warm-up plus duration.
    pub planned_end_s: f64,
    pub bytes_per_collision: f64,
    /// How the chunks are stored: `zstd level L` or `uncompressed`.
    pub compression: String,
    /// Set when the file is cut off or damaged: what was read and what to do.
    pub warning: Option<String>,
}

impl Recording {
    /// Opens and checks a recording: MCAP magic, the sonopeen metadata, the format
    /// version, the configuration. A file without its summary section (a run that was
    /// killed) opens too; [`Recording::warning`] then says so.
    pub fn open(path: impl AsRef<Path>) -> Result<Recording, RecordError> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|reason| RecordError::Open { path: path.clone(), reason })?;
        let len = file.metadata().map_err(|reason| RecordError::Open { path: path.clone(), reason })?.len();
        if len == 0 {
            return Err(RecordError::Empty { path });
        }
        // SAFETY: the map is read-only; sonopeen never writes a recording in place, and a
        // file truncated under us by another process is the documented risk of mmap.
        let map =
            unsafe { Mmap::map(&file) }.map_err(|reason| RecordError::Open { path: path.clone(), reason })?;
        if map.len() < mcap::MAGIC.len() || map[..mcap::MAGIC.len()] != *mcap::MAGIC {
            return Err(RecordError::NotMcap { path });
        }
        let (metadata, attachments) =
            read_metadata(&map).map_err(|why| RecordError::NotSonopeen { path: path.clone(), why })?;
        let version: u32 = metadata.get("format_version").and_then(|v| v.parse().ok()).ok_or_else(|| {
            RecordError::NotSonopeen { path: path.clone(), why: "no format_version in its metadata".into() }
        })?;
        if version > FORMAT_VERSION {
            return Err(RecordError::FutureVersion { path, found: version });
        }
        let toml = metadata.get("config_toml").ok_or_else(|| RecordError::NotSonopeen {
            path: path.clone(),
            why: "no configuration in its metadata".into(),
        })?;
        // The parts' placed meshes travel as attachments `parts/k.mesh` (format 2), a mesh
        // chamber's as `chamber.mesh` (format 3).
        let parsed = sonopeen_config::parse(
            sonopeen_config::Source::Text { toml, origin: "recorded configuration" },
            &[],
        )
        .map_err(|e| RecordError::BadConfig { path: path.clone(), why: e.to_string() })?;
        let parts = parsed.parts.len();
        let mut meshes = Vec::with_capacity(parts);
        for k in 0..parts {
            let name = mesh_attachment_name(k);
            let data = attachments.get(&name).ok_or_else(|| RecordError::BadConfig {
                path: path.clone(),
                why: format!("part {k}'s mesh, attachment `{name}`, is missing"),
            })?;
            meshes.push(decode_mesh(data).map_err(|e| RecordError::Corrupt {
                path: path.clone(),
                why: format!("attachment `{name}`: {e}"),
            })?);
        }
        let cavity = match parsed.domain {
            sonopeen_engine::config::Domain::Mesh(_) => {
                let name = CHAMBER_MESH_ATTACHMENT;
                let data = attachments.get(name).ok_or_else(|| RecordError::BadConfig {
                    path: path.clone(),
                    why: format!("the chamber's mesh, attachment `{name}`, is missing"),
                })?;
                Some(decode_mesh(data).map_err(|e| RecordError::Corrupt {
                    path: path.clone(),
                    why: format!("attachment `{name}`: {e}"),
                })?)
            }
            _ => None,
        };
        let config = sonopeen_config::load_recorded(toml, meshes, cavity)
            .map_err(|e| RecordError::BadConfig { path: path.clone(), why: e.to_string() })?;
        let summary = if summary_is_safe(&map) { mcap::Summary::read(&map).ok().flatten() } else { None };
        let cavity = config.domain.cavity();
        Ok(Recording { path, map: Arc::new(map), config, metadata, summary, version, cavity })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A prism's or mesh chamber's cavity, as its wall impacts name its triangles.
    pub fn cavity(&self) -> Option<&Arc<sonopeen_geometry::TriMesh>> {
        self.cavity.as_ref()
    }

    /// The configuration that was run (parts and a mesh chamber with their recorded meshes).
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The configuration as stored, TOML.
    pub fn config_toml(&self) -> &str {
        &self.metadata["config_toml"]
    }

    /// All of the `sonopeen` metadata record.
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// True when the recording is finished and reaches the end its configuration plans
    /// (warm-up plus duration), read from the summary's statistics without a scan.
    pub fn reaches_planned_end(&self) -> bool {
        let end = self.config.run.warmup_s + self.config.run.duration_s;
        self.summary
            .as_ref()
            .and_then(|s| s.stats.as_ref())
            .is_some_and(|st| st.message_end_time >= nanos(end))
    }

    /// Simulated time of the last message (the final keyframe of a finished run), from the
    /// summary's statistics, to the nanosecond; `None` for a file without a summary.
    pub fn end_time(&self) -> Option<f64> {
        self.summary.as_ref().and_then(|s| s.stats.as_ref()).map(|st| st.message_end_time as f64 * 1e-9)
    }

    /// True when the file has its summary section (it was finished properly).
    pub fn is_complete(&self) -> bool {
        self.summary.is_some()
    }

    /// Size of the file, bytes.
    pub fn file_bytes(&self) -> u64 {
        self.map.len() as u64
    }

    /// A warning for a file that was cut off, if it was.
    pub fn warning(&self) -> Option<String> {
        (!self.is_complete()).then(|| {
            format!(
                "{} has no summary section: the run that wrote it was interrupted. It is read up to its last \
                 complete chunk; `sonopeen repair {}` rewrites it whole, `sonopeen run --resume {}` continues the run",
                self.path.display(),
                self.path.display(),
                self.path.display()
            )
        })
    }

    fn corrupt(&self, why: impl std::fmt::Display) -> RecordError {
        RecordError::Corrupt { path: self.path.clone(), why: why.to_string() }
    }

    /// Every collision record in time order, streamed block by block (bounded memory).
    pub fn collisions(&self) -> impl Iterator<Item = Result<CollisionRecord, RecordError>> + '_ {
        self.block_payloads().flat_map(|b| {
            let records: Vec<Result<CollisionRecord, RecordError>> = match b {
                Ok(data) => decode_block(&data).expect("checked").map(Ok).collect(),
                Err(e) => vec![Err(e)],
            };
            records
        })
    }

    /// The raw collision blocks in order (each the bytes of one message).
    pub fn blocks(&self) -> impl Iterator<Item = Result<Vec<u8>, RecordError>> + '_ {
        self.block_payloads().map(|b| b.map(|b| b.to_vec()))
    }

    /// Every keyframe in order.
    pub fn keyframes(&self) -> impl Iterator<Item = Result<Keyframe, RecordError>> + '_ {
        self.items().filter_map(|i| match i {
            Ok(Item::Keyframe(k)) => Some(Ok(k)),
            Ok(_) => None,
            Err(e) => Some(Err(e)),
        })
    }

    /// Every statistics message in order.
    pub fn stats(&self) -> impl Iterator<Item = Result<StatsRecord, RecordError>> + '_ {
        self.items().filter_map(|i| match i {
            Ok(Item::Stats(s)) => Some(Ok(s)),
            Ok(_) => None,
            Err(e) => Some(Err(e)),
        })
    }

    /// The states of all spheres at each of `times` (ascending), exact: the last keyframe
    /// before each, then free flights between the events.
    pub fn states_at(&self, times: &[f64]) -> Result<Vec<Vec<State>>, RecordError> {
        if times.windows(2).any(|w| w[1] < w[0]) {
            return Err(self.corrupt("states_at needs ascending times"));
        }
        let Some(&first) = times.first() else { return Ok(Vec::new()) };
        let mut replay = self.replay_from(first)?;
        let mut out = Vec::with_capacity(times.len());
        for &t in times {
            replay.advance_to(t)?;
            out.push(replay.states_at(t));
        }
        Ok(out)
    }

    /// Counts and times, read in one pass.
    pub fn info(&self) -> Result<RecordingInfo, RecordError> {
        let mut by_kind = [0u64; 5];
        let mut by_part = vec![0u64; self.config.parts.len()];
        let (mut regularised, mut grazing, mut keyframes, mut stats) = (0u64, 0u64, 0u64, 0u64);
        let (mut first, mut last, mut last_key) = (None, None, None);
        for item in self.items() {
            match item? {
                Item::Block(data) => {
                    for r in decode_block(&data).expect("checked") {
                        if r.flags & FLAG_GRAZING != 0 {
                            grazing += 1;
                            continue;
                        }
                        let k = r
                            .event_kind()
                            .ok_or_else(|| self.corrupt(format!("unknown event kind {}", r.kind)))?;
                        by_kind[k as usize] += 1;
                        if let Some(p) = r.part() {
                            *by_part.get_mut(p).ok_or_else(|| {
                                self.corrupt(format!("an impact names part {p}, which does not exist"))
                            })? += 1;
                        }
                        regularised += (r.flags & FLAG_REGULARISED != 0) as u64;
                        first.get_or_insert(r.time_s);
                        last = Some(r.time_s);
                    }
                }
                Item::Keyframe(k) => {
                    keyframes += 1;
                    last_key = Some(k.time);
                }
                Item::Stats(_) => stats += 1,
            }
        }
        let collisions: u64 = by_kind.iter().sum();
        Ok(RecordingInfo {
            path: self.path.clone(),
            complete: self.is_complete(),
            file_bytes: self.file_bytes(),
            software_version: self.metadata.get("software_version").cloned().unwrap_or_default(),
            format_version: self.metadata["format_version"].parse().unwrap_or(0),
            collisions,
            by_kind: EventKind::ALL
                .iter()
                .chain(if by_part.is_empty() { None } else { Some(&EventKind::Part) })
                .map(|k| (k.name().to_string(), by_kind[*k as usize]))
                .collect(),
            by_part: self.config.parts.iter().zip(&by_part).map(|(p, &n)| (p.name.clone(), n)).collect(),
            regularised,
            grazing,
            keyframes,
            stats_messages: stats,
            first_event_s: first,
            last_event_s: last,
            last_keyframe_s: last_key,
            planned_end_s: self.config.run.warmup_s + self.config.run.duration_s,
            bytes_per_collision: if collisions > 0 {
                self.file_bytes() as f64 / collisions as f64
            } else {
                f64::NAN
            },
            compression: {
                let o = self.recorder_options();
                // Level 0 asks for zstd's default, 3.
                if o.compress {
                    format!("zstd level {}", if o.compression_level == 0 { 3 } else { o.compression_level })
                } else {
                    "uncompressed".into()
                }
            },
            warning: self.warning(),
        })
    }
}
