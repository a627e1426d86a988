//! The record layouts of format version 2 (and those of version 1, which are still read):
//! the contract between the simulator and every analysis. `FORMAT.md` describes the same
//! layouts for readers in other languages.
//!
//! Every record is a fixed-layout little-endian struct, byte-identical to the legacy
//! (fixint, little-endian) bincode 1 serde encoding of the same struct: fields in
//! declaration order, no padding, `f64`/`u64`/`u32` as 8/4 bytes, `u8` as 1 byte, `[T; n]`
//! as n consecutive `T`, and a `Vec<T>` as a u64 length followed by its elements. The
//! structs derive serde (so bincode can check the claim, see the tests) and bytemuck's
//! `Pod` (so the hot path reads and writes them without copying field by field).

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};
use sonopeen_engine::{Collision, Counters, EventKind, LazyState};
use sonopeen_geometry::TriMesh;

#[cfg(target_endian = "big")]
compile_error!(
    "sonopeen's recording format is little-endian and read zero-copy; big-endian hosts are not supported"
);

/// The newest version of the recording format, which this crate reads and writes. Version 2
/// added parts: impacts on a part's triangle (`kind` ≥ 4), a fifth collision counter, and
/// each part's placed mesh as an attachment. Version 3 added prism and mesh chambers: their
/// cavity as an attachment, and in a side-wall or cover impact on it, the triangle hit (`j`);
/// the layouts are those of version 2. Version 4 is a run that spins (friction on some
/// surface, [`sonopeen_engine::Config::spins`]): its keyframes carry each sphere's angular
/// velocity, and the spins follow from the collisions (FORMAT.md). A run without spin is
/// still written as version 3 ([`version_for`]), byte for byte as before. Version 5 has the
/// layouts of version 4: its held spheres roll or slip with their support's friction
/// ([`sonopeen_engine::rolling`]), where in version 4 they moved without friction, their spin
/// constant. Version 6 has the layouts and rules of version 5, and its sonotrode's amplitude
/// may vary over the face (`sonotrode.profile`, [`sonopeen_engine::amplitude`]): a sonotrode
/// impact's wall velocity is the face's under the sphere's centre. Its keyframes carry spins
/// (zero where nothing has friction). Version 7 has the layouts and rules of version 6, and
/// a part may stand on the sonotrode and move with it (`mount = "sonotrode"`,
/// [`sonopeen_engine::parts::Mount`]): an impact on it names its triangle as a static
/// part's, at its place plus s(t) ẑ, and the part moves at ṡ(t) ẑ.
pub const FORMAT_VERSION: u32 = 7;

/// The format version a run of `config` is written in: 7 if a part stands on its sonotrode,
/// else 6 if its sonotrode has an amplitude profile, else 5 if the shot spins, else 3.
pub fn version_for(config: &sonopeen_engine::Config) -> u32 {
    if config.parts.iter().any(|p| p.on_sonotrode()) {
        7
    } else if !config.sonotrode.profile.is_uniform() {
        6
    } else if config.spins() {
        5
    } else {
        3
    }
}

/// Topic of the collision channel.
pub const COLLISIONS_TOPIC: &str = "/collisions";
/// Topic of the keyframe channel.
pub const KEYFRAMES_TOPIC: &str = "/keyframes";
/// Topic of the run-statistics channel.
pub const STATS_TOPIC: &str = "/stats";

/// The schema names of a format version, in channel order (collisions, keyframes, stats).
pub fn schemas(version: u32) -> [&'static str; 3] {
    match version {
        4.. => ["sonopeen.CollisionBlock.v4", "sonopeen.Keyframe.v4", "sonopeen.RunStats.v4"],
        3 => ["sonopeen.CollisionBlock.v3", "sonopeen.Keyframe.v3", "sonopeen.RunStats.v3"],
        2 => ["sonopeen.CollisionBlock.v2", "sonopeen.Keyframe.v2", "sonopeen.RunStats.v2"],
        _ => ["sonopeen.CollisionBlock.v1", "sonopeen.Keyframe.v1", "sonopeen.RunStats.v1"],
    }
}

/// Attachment name of part k's placed mesh, and its media type.
pub fn mesh_attachment_name(k: usize) -> String {
    format!("parts/{k}.mesh")
}
pub const MESH_MEDIA_TYPE: &str = "application/x-sonopeen-trimesh";
/// Attachment name of a prism's or mesh chamber's cavity (format 3).
pub const CHAMBER_MESH_ATTACHMENT: &str = "chamber.mesh";

/// Kind codes from this one on are part impacts: part = kind − 4.
pub const FIRST_PART_KIND: u8 = 4;
/// Schema and message encoding name (MCAP's fields) for all channels.
pub const ENCODING: &str = "sonopeen-bincode-le";
/// Name of the MCAP metadata record holding the configuration.
pub const METADATA_NAME: &str = "sonopeen";

/// Flag bits of [`CollisionRecord::flags`].
pub const FLAG_REGULARISED: u8 = 1;
pub const FLAG_GRAZING: u8 = 2;
/// Sphere i slides on the side wall after the event.
pub const FLAG_SLIDING_I: u8 = 4;
/// Sphere j slides on the side wall after the event.
pub const FLAG_SLIDING_J: u8 = 8;
/// Sphere i (j) rests on the static floor after the event (format 2).
pub const FLAG_RESTING_I: u8 = 16;
pub const FLAG_RESTING_J: u8 = 32;

/// One collision, 42 bytes.
///
/// Only what cannot be recomputed is stored. A sphere's position and velocity just before
/// an event follow exactly from its previous state (the last keyframe or its last event) by
/// free flight; the replay computes them with the engine's own arithmetic. After the event:
/// - a wall hit stores the sphere's new velocity;
/// - a pair stores Δv, the increment the engine added to v_i and subtracted from v_j
///   (momentum conservation), so v_i' = v_i + Δv and v_j' = v_j − Δv bit for bit. That
///   halves the record, and it is what lets a pair cost ~29 bytes once compressed.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[repr(C, packed)]
pub struct CollisionRecord {
    /// Simulated time, s.
    pub time_s: f64,
    /// The sphere (for a pair, the smaller index).
    pub i: u32,
    /// The partner sphere; for a part impact, the triangle hit; for a side-wall or cover
    /// impact in a prism or mesh chamber, the cavity's triangle hit (version 3); `u32::MAX`
    /// for the analytic chamber's walls and the sonotrode.
    pub j: u32,
    /// 0 pair, 1 side wall, 2 cover, 3 sonotrode, 4 + k an impact on part k (version 2).
    pub kind: u8,
    /// Bit 0: made elastic by the TC model. Bit 1: grazing (no impulse). Bits 2 and 3:
    /// sphere i, j slides on the side wall after the event.
    pub flags: u8,
    /// Wall: velocity of sphere i just after, m/s. Pair: Δv = v_i' − v_i = v_j − v_j', m/s.
    pub v: [f64; 3],
}

/// Size of one encoded [`CollisionRecord`].
pub const COLLISION_RECORD_LEN: usize = std::mem::size_of::<CollisionRecord>();

impl CollisionRecord {
    /// Decodes the first [`COLLISION_RECORD_LEN`] bytes of `b`, field by field
    /// (little-endian, offsets 0, 8, 12, 16, 17, 18, 26, 34: the layout above).
    ///
    /// The same as `bytemuck::pod_read_unaligned` on a little-endian machine, but the
    /// replay's hot path reads each field straight into a register: a whole-record copy of
    /// the packed struct, read back field by field at odd offsets, stalls on store
    /// forwarding at every event.
    #[inline(always)]
    pub fn read(b: &[u8]) -> CollisionRecord {
        let b: &[u8; COLLISION_RECORD_LEN] = b[..COLLISION_RECORD_LEN].try_into().expect("a whole record");
        let f64_at = |o: usize| {
            f64::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3], b[o + 4], b[o + 5], b[o + 6], b[o + 7]])
        };
        let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        CollisionRecord {
            time_s: f64_at(0),
            i: u32_at(8),
            j: u32_at(12),
            kind: b[16],
            flags: b[17],
            v: [f64_at(18), f64_at(26), f64_at(34)],
        }
    }

    /// The record of an engine event.
    pub fn from_event(e: &Collision) -> CollisionRecord {
        CollisionRecord {
            time_s: e.time,
            i: e.i,
            j: if e.kind == EventKind::Pair { e.j } else { e.triangle },
            kind: if e.kind == EventKind::Part { FIRST_PART_KIND + e.part as u8 } else { e.kind as u8 },
            flags: ((e.regularised as u8) * FLAG_REGULARISED)
                | ((e.grazing as u8) * FLAG_GRAZING)
                | ((e.sliding[0] as u8) * FLAG_SLIDING_I)
                | ((e.sliding[1] as u8) * FLAG_SLIDING_J)
                | ((e.resting[0] as u8) * FLAG_RESTING_I)
                | ((e.resting[1] as u8) * FLAG_RESTING_J),
            v: if e.kind == EventKind::Pair { e.delta_v } else { e.after_i.v },
        }
    }

    /// The event kind, if the code is known.
    pub fn event_kind(&self) -> Option<EventKind> {
        if self.kind >= FIRST_PART_KIND {
            Some(EventKind::Part)
        } else {
            EventKind::ALL.get(self.kind as usize).copied()
        }
    }

    /// For a part impact, the part's index.
    pub fn part(&self) -> Option<usize> {
        (self.kind >= FIRST_PART_KIND).then(|| (self.kind - FIRST_PART_KIND) as usize)
    }
}

/// One sphere's lazy state in a keyframe, 72 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[repr(C, packed)]
pub struct SphereRecord {
    pub r: [f64; 3],
    pub v: [f64; 3],
    /// The sphere's own time stamp, s.
    pub t: f64,
    /// Its last collision, s (−∞ if none).
    pub last_collision: f64,
    /// Bit 0: the sphere slides on the side wall. Bit 1: it is held (by the floor, or a
    /// face). Bit 2: it is held by a face (version 3), whose part is bits 8–15 (255: the
    /// chamber's cavity) and triangle bits 32–63.
    pub flags: u64,
}

/// The part code of the chamber's cavity in [`SphereRecord::flags`].
const FLAGS_CHAMBER: u64 = 255;

impl From<LazyState> for SphereRecord {
    fn from(s: LazyState) -> Self {
        let support = s.support.map_or(0, |[part, triangle]| {
            let code = if part == sonopeen_engine::parts::CHAMBER { FLAGS_CHAMBER } else { part as u64 };
            4 | code << 8 | (triangle as u64) << 32
        });
        SphereRecord {
            r: s.r,
            v: s.v,
            t: s.t,
            last_collision: s.last_collision,
            flags: s.sliding as u64 | (s.resting as u64) << 1 | support,
        }
    }
}

impl From<SphereRecord> for LazyState {
    fn from(s: SphereRecord) -> Self {
        let support = (s.flags & 4 != 0).then(|| {
            let code = (s.flags >> 8) & 0xff;
            [
                if code == FLAGS_CHAMBER { sonopeen_engine::parts::CHAMBER } else { code as u32 },
                (s.flags >> 32) as u32,
            ]
        });
        LazyState {
            r: s.r,
            v: s.v,
            t: s.t,
            last_collision: s.last_collision,
            sliding: s.flags & 1 != 0,
            resting: s.flags & 2 != 0,
            support,
            spin: [0.0; 3],
        }
    }
}

/// Size of one encoded [`SphereRecord`].
pub const SPHERE_RECORD_LEN: usize = std::mem::size_of::<SphereRecord>();

/// One sphere's lazy state in a keyframe of format version 4, 96 bytes: the version 3
/// record, then its angular velocity ω, rad/s.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[repr(C, packed)]
pub struct SpinningSphereRecord {
    pub sphere: SphereRecord,
    pub spin: [f64; 3],
}

/// Size of one encoded [`SpinningSphereRecord`].
pub const SPINNING_SPHERE_RECORD_LEN: usize = std::mem::size_of::<SpinningSphereRecord>();

/// The engine's physical running totals, 72 bytes. Its bookkeeping counts (cell
/// crossings, stale calendar entries, re-checks, wall captures) are left out: they depend on the calendar's history,
/// not on the trajectory, and would make a resumed recording differ from the original.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[repr(C, packed)]
pub struct CountersRecord {
    /// Collisions by kind: pair, side wall, cover, sonotrode, all parts.
    pub collisions: [u64; 5],
    pub regularised: u64,
    pub grazing: u64,
    pub pair_virial_m2_s: f64,
    pub max_overlap_sigma: f64,
}

impl From<&Counters> for CountersRecord {
    fn from(c: &Counters) -> Self {
        let k = c.collisions;
        CountersRecord {
            collisions: [k[0], k[1], k[2], k[3], c.part_collisions],
            regularised: c.regularised,
            grazing: c.grazing,
            pair_virial_m2_s: c.pair_virial_m2_s,
            max_overlap_sigma: c.max_overlap_sigma,
        }
    }
}

impl From<CountersRecord> for Counters {
    fn from(c: CountersRecord) -> Self {
        let k = c.collisions;
        Counters {
            collisions: [k[0], k[1], k[2], k[3]],
            part_collisions: k[4],
            regularised: c.regularised,
            crossings: 0,
            stale: 0,
            captures: 0,
            rechecks: 0,
            grazing: c.grazing,
            pair_virial_m2_s: c.pair_virial_m2_s,
            max_overlap_sigma: c.max_overlap_sigma,
        }
    }
}

/// The counters of format version 1, 64 bytes: no part collisions.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[repr(C, packed)]
pub struct CountersRecordV1 {
    pub collisions: [u64; 4],
    pub regularised: u64,
    pub grazing: u64,
    pub pair_virial_m2_s: f64,
    pub max_overlap_sigma: f64,
}

impl From<CountersRecordV1> for CountersRecord {
    fn from(c: CountersRecordV1) -> Self {
        let k = c.collisions;
        CountersRecord {
            collisions: [k[0], k[1], k[2], k[3], 0],
            regularised: c.regularised,
            grazing: c.grazing,
            pair_virial_m2_s: c.pair_virial_m2_s,
            max_overlap_sigma: c.max_overlap_sigma,
        }
    }
}

/// A keyframe's fixed part in format version 1, 80 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C, packed)]
struct KeyframeHeaderV1 {
    time_s: f64,
    counters: CountersRecordV1,
    spheres: u64,
}

/// A statistics message in format version 1, 88 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C, packed)]
struct StatsRecordV1 {
    time_s: f64,
    kinetic_energy_j: f64,
    potential_energy_j: f64,
    counters: CountersRecordV1,
}

/// The fixed part of a keyframe message, 88 bytes: followed by `spheres` × [`SphereRecord`].
/// As a whole the message is the bincode encoding of
/// `struct Keyframe { time_s: f64, counters: CountersRecord, spheres: Vec<SphereRecord> }`.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[repr(C, packed)]
pub struct KeyframeHeader {
    pub time_s: f64,
    pub counters: CountersRecord,
    /// Number of sphere records that follow (the Vec's length prefix).
    pub spheres: u64,
}

/// A periodic statistics message, 96 bytes.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
#[repr(C, packed)]
pub struct StatsRecord {
    pub time_s: f64,
    pub kinetic_energy_j: f64,
    pub potential_energy_j: f64,
    pub counters: CountersRecord,
}

/// Human-readable layout descriptions, stored as each channel's MCAP schema.
pub const COLLISIONS_SCHEMA_TEXT: &str = "\
sonopeen.CollisionBlock.v3: a block of collisions in time order, little-endian, no padding.
u64 count, then count records of 42 bytes:
  f64 time_s; u32 i; u32 j (the partner; for a part impact the triangle; for a side-wall or
  cover impact in a prism or mesh chamber, the triangle of attachment chamber.mesh; otherwise
  0xFFFFFFFF); u8 kind (0 pair, 1 side wall, 2 cover, 3 sonotrode, 4 + k part k);
  u8 flags (bit 0 regularised by the TC model, bit 1 grazing, no impulse);
  f64 v[3]: for a wall, the velocity of i just after (m/s); for a pair, dv with
  v_i' = v_i + dv and v_j' = v_j - dv. Flags bits 2 and 3: i, j slide on the side wall after;
  bits 4 and 5: i, j rest on the static floor after (z fixed, v_z = 0, no gravity).
Positions and pre-impact velocities are not stored: they follow from each sphere's previous
state by free flight, r(t) = r + v dt - g dt^2/2 z, v(t) = v - g dt z (dt = t - t_prev), or, for a
sphere sliding on the side wall, on the circle of radius R - sigma/2 at angular velocity
(x v_y - y v_x)/(R - sigma/2)^2 with z as above.
Bincode 1 (legacy, fixint) of Vec<CollisionRecord>.";

pub const KEYFRAMES_SCHEMA_TEXT: &str = "\
sonopeen.Keyframe.v3: the full state of every sphere, little-endian, no padding.
f64 time_s; counters (u64 collisions[5]: pair, side wall, cover, sonotrode, parts, u64 regularised, u64 grazing,
f64 pair_virial_m2_s, f64 max_overlap_sigma); u64 n; then n records of 72 bytes:
  f64 r[3] (m); f64 v[3] (m/s); f64 t (the sphere's own time stamp, s); f64 last_collision (s);
  u64 flags (bit 0: slides on the side wall; bit 1: rests on the static floor).
A sphere's state at time T >= t is its free flight from (r, v, t). Bincode 1 of
struct { time_s, counters, spheres: Vec<SphereRecord> }.";

pub const STATS_SCHEMA_TEXT: &str = "\
sonopeen.RunStats.v3: periodic run statistics, little-endian, no padding, 96 bytes.
f64 time_s; f64 kinetic_energy_j; f64 potential_energy_j; counters (as in sonopeen.Keyframe.v3).";

pub const COLLISIONS_SCHEMA_TEXT_V4: &str = "\
sonopeen.CollisionBlock.v4: the records of sonopeen.CollisionBlock.v3, 42 bytes each, in a run
whose shot spins. The spins are not stored: at every event that is not grazing, each sphere's
angular velocity changes by n x dv / (kappa sigma/2), with dv the change of its velocity that
the record gives (for a wall, v after minus v before; for a pair, dv, the same for both) and n
the unit contact normal from its centre into the surface (for a pair, from i to j), kappa
the shot's inertia factor (I = kappa m (sigma/2)^2). FORMAT.md gives each normal.";

pub const KEYFRAMES_SCHEMA_TEXT_V4: &str = "\
sonopeen.Keyframe.v4: the records of sonopeen.Keyframe.v3, each sphere's 72 bytes followed by
f64 spin[3], its angular velocity (rad/s): n records of 96 bytes.";

pub const STATS_SCHEMA_TEXT_V4: &str = "\
sonopeen.RunStats.v4: the 96 bytes of sonopeen.RunStats.v3; kinetic_energy_j is translational.";

/// The schema descriptions of a format version (3 or 4), in channel order.
pub fn schema_texts(version: u32) -> [&'static str; 3] {
    if version >= 4 {
        [COLLISIONS_SCHEMA_TEXT_V4, KEYFRAMES_SCHEMA_TEXT_V4, STATS_SCHEMA_TEXT_V4]
    } else {
        [COLLISIONS_SCHEMA_TEXT, KEYFRAMES_SCHEMA_TEXT, STATS_SCHEMA_TEXT]
    }
}

/// Appends a collision block message: u64 count, then the records.
pub fn encode_block(records: &[CollisionRecord], out: &mut Vec<u8>) {
    out.extend_from_slice(&(records.len() as u64).to_le_bytes());
    out.extend_from_slice(bytemuck::cast_slice(records));
}

/// Why a message could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{what}: {why}")]
pub struct DecodeError {
    pub what: &'static str,
    pub why: String,
}

fn length_prefixed(
    data: &[u8],
    what: &'static str,
    header: usize,
    item: usize,
) -> Result<usize, DecodeError> {
    if data.len() < header {
        return Err(DecodeError {
            what,
            why: format!("{} bytes, shorter than its {header}-byte header", data.len()),
        });
    }
    let n = u64::from_le_bytes(data[header - 8..header].try_into().expect("8 bytes"));
    let expected = (n as u128) * item as u128 + header as u128;
    if expected != data.len() as u128 {
        return Err(DecodeError {
            what,
            why: format!("declares {n} records but holds {} bytes", data.len()),
        });
    }
    Ok(n as usize)
}

/// The records of a collision block, read unaligned without copying the block.
pub fn decode_block(data: &[u8]) -> Result<impl ExactSizeIterator<Item = CollisionRecord> + '_, DecodeError> {
    length_prefixed(data, "collision block", 8, COLLISION_RECORD_LEN)?;
    Ok(data[8..].chunks_exact(COLLISION_RECORD_LEN).map(bytemuck::pod_read_unaligned))
}

/// Encodes a keyframe message of format `version` (with the spins from version 4).
pub fn encode_keyframe(time_s: f64, counters: &Counters, spheres: &[LazyState], version: u32) -> Vec<u8> {
    let header = KeyframeHeader { time_s, counters: counters.into(), spheres: spheres.len() as u64 };
    let len = if version >= 4 { SPINNING_SPHERE_RECORD_LEN } else { SPHERE_RECORD_LEN };
    let mut out = Vec::with_capacity(std::mem::size_of::<KeyframeHeader>() + len * spheres.len());
    out.extend_from_slice(bytemuck::bytes_of(&header));
    for s in spheres {
        let sphere = SphereRecord::from(*s);
        if version >= 4 {
            out.extend_from_slice(bytemuck::bytes_of(&SpinningSphereRecord { sphere, spin: s.spin }));
        } else {
            out.extend_from_slice(bytemuck::bytes_of(&sphere));
        }
    }
    out
}

/// Decodes a keyframe message of format `version`.
pub fn decode_keyframe(data: &[u8], version: u32) -> Result<(KeyframeHeader, Vec<LazyState>), DecodeError> {
    let len = if version >= 4 { SPINNING_SPHERE_RECORD_LEN } else { SPHERE_RECORD_LEN };
    let (size, header) = if version >= 2 {
        let size = std::mem::size_of::<KeyframeHeader>();
        length_prefixed(data, "keyframe", size, len)?;
        (size, bytemuck::pod_read_unaligned::<KeyframeHeader>(&data[..size]))
    } else {
        let size = std::mem::size_of::<KeyframeHeaderV1>();
        length_prefixed(data, "keyframe", size, len)?;
        let h: KeyframeHeaderV1 = bytemuck::pod_read_unaligned(&data[..size]);
        (size, KeyframeHeader { time_s: h.time_s, counters: h.counters.into(), spheres: h.spheres })
    };
    let spheres = data[size..]
        .chunks_exact(len)
        .map(|c| {
            if version >= 4 {
                let s: SpinningSphereRecord = bytemuck::pod_read_unaligned(c);
                LazyState { spin: s.spin, ..LazyState::from(s.sphere) }
            } else {
                LazyState::from(bytemuck::pod_read_unaligned::<SphereRecord>(c))
            }
        })
        .collect();
    Ok((header, spheres))
}

/// Decodes a statistics message of format `version`.
pub fn decode_stats(data: &[u8], version: u32) -> Result<StatsRecord, DecodeError> {
    let size =
        if version >= 2 { std::mem::size_of::<StatsRecord>() } else { std::mem::size_of::<StatsRecordV1>() };
    if data.len() != size {
        return Err(DecodeError {
            what: "statistics",
            why: format!("{} bytes, expected {size}", data.len()),
        });
    }
    if version >= 2 {
        return Ok(bytemuck::pod_read_unaligned(data));
    }
    let s: StatsRecordV1 = bytemuck::pod_read_unaligned(data);
    Ok(StatsRecord {
        time_s: s.time_s,
        kinetic_energy_j: s.kinetic_energy_j,
        potential_energy_j: s.potential_energy_j,
        counters: s.counters.into(),
    })
}

/// A part's placed mesh as its attachment stores it: the bincode 1 encoding of
/// `struct { vertices: Vec<[f64; 3]>, triangles: Vec<[u32; 3]> }` (u64 count, 24 bytes per
/// vertex; u64 count, 12 bytes per triangle), the exact doubles the engine used.
pub fn encode_mesh(mesh: &TriMesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(16 + 24 * mesh.vertices.len() + 12 * mesh.triangles.len());
    out.extend_from_slice(&(mesh.vertices.len() as u64).to_le_bytes());
    for v in &mesh.vertices {
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    out.extend_from_slice(&(mesh.triangles.len() as u64).to_le_bytes());
    for t in &mesh.triangles {
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}

/// Decodes a mesh attachment, and checks the mesh.
pub fn decode_mesh(data: &[u8]) -> Result<TriMesh, DecodeError> {
    let bad = |why: String| DecodeError { what: "mesh attachment", why };
    let count = |at: usize| -> Result<u64, DecodeError> {
        data.get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
            .ok_or_else(|| bad(format!("cut off at byte {at}")))
    };
    let nv = count(0)?;
    let vertices_end = (nv as u128) * 24 + 8;
    if vertices_end + 8 > data.len() as u128 {
        return Err(bad(format!("declares {nv} vertices but holds {} bytes", data.len())));
    }
    let vertices_end = vertices_end as usize;
    let nt = count(vertices_end)?;
    if (nt as u128) * 12 + vertices_end as u128 + 8 != data.len() as u128 {
        return Err(bad(format!("declares {nt} triangles but holds {} bytes", data.len())));
    }
    let f64_at = |o: usize| f64::from_le_bytes(data[o..o + 8].try_into().expect("8 bytes"));
    let u32_at = |o: usize| u32::from_le_bytes(data[o..o + 4].try_into().expect("4 bytes"));
    let vertices =
        (0..nv as usize).map(|k| [f64_at(8 + 24 * k), f64_at(16 + 24 * k), f64_at(24 + 24 * k)]).collect();
    let at = vertices_end + 8;
    let triangles = (0..nt as usize)
        .map(|k| [u32_at(at + 12 * k), u32_at(at + 12 * k + 4), u32_at(at + 12 * k + 8)])
        .collect();
    TriMesh::new(vertices, triangles).map_err(|e| bad(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_the_documented_sizes() {
        assert_eq!(COLLISION_RECORD_LEN, 42);
        assert_eq!(std::mem::size_of::<SphereRecord>(), 72);
        assert_eq!(std::mem::size_of::<CountersRecord>(), 72);
        assert_eq!(std::mem::size_of::<KeyframeHeader>(), 88);
        assert_eq!(std::mem::size_of::<StatsRecord>(), 96);
        assert_eq!(std::mem::size_of::<CountersRecordV1>(), 64);
        assert_eq!(std::mem::size_of::<KeyframeHeaderV1>(), 80);
        assert_eq!(std::mem::size_of::<StatsRecordV1>(), 88);
    }

    fn sample() -> CollisionRecord {
        CollisionRecord { time_s: 1.25, i: 3, j: 9, kind: 0, flags: FLAG_REGULARISED, v: [0.5, -1.0, 2.0] }
    }

    /// The wire format is bincode 1's legacy encoding, checked with bincode itself.
    #[test]
    fn collision_block_is_bincode_legacy_encoding() {
        let records = vec![sample(), CollisionRecord { kind: 2, j: u32::MAX, flags: 0, ..sample() }];
        let mut ours = Vec::new();
        encode_block(&records, &mut ours);
        let theirs = bincode::serialize(&records).unwrap();
        assert_eq!(ours, theirs);
        let back: Vec<CollisionRecord> = bincode::deserialize(&ours).unwrap();
        assert_eq!(back, records);
        assert_eq!(decode_block(&theirs).unwrap().collect::<Vec<_>>(), records);
    }

    /// The replay's field-by-field decoder reads what bincode wrote.
    #[test]
    fn a_record_read_field_by_field_is_the_encoded_one() {
        let records = vec![
            sample(),
            CollisionRecord {
                time_s: -0.0,
                i: u32::MAX - 1,
                j: u32::MAX,
                kind: 3,
                flags: 0xff,
                v: [f64::MIN_POSITIVE, -7.5e300, 1.0 / 3.0],
            },
        ];
        let bytes = bincode::serialize(&records).unwrap();
        for (k, r) in records.iter().enumerate() {
            let at = 8 + k * COLLISION_RECORD_LEN;
            let read = CollisionRecord::read(&bytes[at..]);
            assert_eq!(bytemuck::bytes_of(&read), bytemuck::bytes_of(r), "bit for bit");
            assert_eq!(bytemuck::bytes_of(&read), &bytes[at..at + COLLISION_RECORD_LEN]);
        }
    }

    #[test]
    fn keyframe_is_bincode_legacy_encoding() {
        #[derive(Serialize)]
        struct Keyframe {
            time_s: f64,
            counters: CountersRecord,
            spheres: Vec<SphereRecord>,
        }
        let states = vec![
            LazyState {
                r: [1.0, 2.0, 3.0],
                v: [4.0, 5.0, 6.0],
                t: 0.5,
                last_collision: f64::NEG_INFINITY,
                sliding: false,
                resting: true,
                support: None,
                spin: [0.0; 3],
            },
            LazyState {
                r: [-1.0, 0.0, 1e-3],
                v: [0.0, 0.1, -9.0],
                t: 0.75,
                last_collision: 0.7,
                sliding: true,
                resting: false,
                support: None,
                spin: [0.0; 3],
            },
        ];
        let counters = Counters {
            collisions: [1, 2, 3, 4],
            part_collisions: 5,
            pair_virial_m2_s: 0.5,
            ..Default::default()
        };
        let ours = encode_keyframe(2.0, &counters, &states, 3);
        let theirs = bincode::serialize(&Keyframe {
            time_s: 2.0,
            counters: (&counters).into(),
            spheres: states.iter().map(|&s| s.into()).collect(),
        })
        .unwrap();
        assert_eq!(ours, theirs);
        let (header, back) = decode_keyframe(&ours, 2).unwrap();
        assert_eq!({ header.time_s }, 2.0);
        assert_eq!(Counters::from(header.counters), counters);
        assert_eq!(back, states);
        // Version 1: four counters, none for the parts.
        let v1 = bincode::serialize(&(
            2.0f64,
            CountersRecordV1 {
                collisions: [1, 2, 3, 4],
                regularised: 0,
                grazing: 0,
                pair_virial_m2_s: 0.5,
                max_overlap_sigma: 0.0,
            },
            states.iter().map(|&s| SphereRecord::from(s)).collect::<Vec<_>>(),
        ))
        .unwrap();
        let (header, back) = decode_keyframe(&v1, 1).unwrap();
        assert_eq!({ header.counters.collisions }, [1, 2, 3, 4, 0]);
        assert_eq!(back, states);
        // Version 4: each sphere's record followed by its spin, as bincode writes the pair.
        let spinning: Vec<LazyState> =
            states.iter().enumerate().map(|(k, s)| LazyState { spin: [k as f64, -0.5, 1e3], ..*s }).collect();
        let ours = encode_keyframe(2.0, &counters, &spinning, 4);
        let theirs = bincode::serialize(&(
            2.0f64,
            CountersRecord::from(&counters),
            spinning.iter().map(|&s| (SphereRecord::from(s), s.spin)).collect::<Vec<_>>(),
        ))
        .unwrap();
        assert_eq!(ours, theirs);
        assert_eq!(decode_keyframe(&ours, 4).unwrap().1, spinning);
        let stats = StatsRecord {
            time_s: 1.0,
            kinetic_energy_j: 2.0,
            potential_energy_j: 3.0,
            counters: (&counters).into(),
        };
        assert_eq!(bytemuck::bytes_of(&stats), bincode::serialize(&stats).unwrap().as_slice());
    }

    #[test]
    fn malformed_messages_are_errors() {
        let mut block = Vec::new();
        encode_block(&[sample()], &mut block);
        assert!(decode_block(&block[..block.len() - 1]).is_err());
        assert!(decode_block(&block[..4]).is_err());
        let mut lying = block.clone();
        lying[0] = 200;
        assert!(decode_block(&lying).is_err());
        assert!(decode_keyframe(&[0u8; 10], 2).is_err());
        assert!(decode_stats(&[0u8; 3], 2).is_err());
        assert!(decode_stats(&[0u8; 88], 2).is_err());
        assert!(decode_stats(&[0u8; 88], 1).is_ok());
        assert!(decode_mesh(&[0u8; 3]).is_err());
        assert!(decode_mesh(&[255u8; 40]).is_err());
    }

    #[test]
    fn a_mesh_attachment_is_bincode_and_exact() {
        let mesh =
            TriMesh::new(vec![[0.0, 0.0, 0.1], [1.0 / 3.0, 0.0, 0.0], [0.0, 2e-3, -0.0]], vec![[0, 1, 2]])
                .unwrap();
        let ours = encode_mesh(&mesh);
        assert_eq!(ours, bincode::serialize(&(&mesh.vertices, &mesh.triangles)).unwrap());
        assert_eq!(decode_mesh(&ours).unwrap(), mesh);
        assert!(decode_mesh(&ours[..ours.len() - 1]).is_err());
    }
}
