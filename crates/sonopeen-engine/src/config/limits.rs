//! The limits that validation enforces: the ranges in which the engine's arithmetic stays
//! exact and its arrays stay addressable.

/// Shortest length the arithmetic carries (see [`Config::validate`]), m.
pub const MIN_LENGTH_M: f64 = 1e-100;
/// Longest length the arithmetic carries, m.
pub const MAX_LENGTH_M: f64 = 1e100;
/// Lowest sonotrode frequency accepted, Hz: a period of at most 1e100 s keeps every ramp
/// start up to the predictor's horizon (ramp 2^50) finite.
pub const MIN_FREQUENCY_HZ: f64 = 1e-100;
/// Most sides of a prism chamber.
pub const MAX_PRISM_SIDES: u32 = 4096;
/// How far from a mesh chamber's floor and top planes, relative to its largest extent, a
/// vertex still lies in them.
pub const CAVITY_PLANE_TOLERANCE: f64 = 1e-9;
/// Most parts in one chamber (a recording's kind byte numbers them from 4).
pub const MAX_PARTS: usize = 252;
/// Densest shot material accepted, kg/m³.
pub const MAX_DENSITY_KG_M3: f64 = 1e5;
/// Most spheres one simulation holds.
pub const MAX_SPHERES: u32 = 1 << 26;
/// Most cells of the neighbour grid.
pub const MAX_CELLS: u64 = 1 << 26;
/// Most sonotrode ramps, and the least ulps between a sphere's collisions: 2^40.
pub(crate) const MAX_RAMPS: f64 = 1_099_511_627_776.0;

/// The largest κ in I = κ m (σ/2)²: a thin hollow shell's 2/3.
pub const MAX_INERTIA_FACTOR: f64 = 2.0 / 3.0;
