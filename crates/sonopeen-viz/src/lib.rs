//! # sonopeen-viz
//!
//! Shows a peening chamber in the [Rerun](https://rerun.io) viewer, live from a running
//! simulation or converted from a recording. This crate is optional: the `sonopeen`
//! binary links it only when built with `--features rerun`, so that the default build
//! stays light.
//!
//! Both sources feed the same [`Stream`]: the collisions as they happen (one
//! [`Impact`] each) and, at a fixed frame rate of *simulated* time, the state of every
//! sphere. From a recording the states come from the replay API
//! ([`sonopeen_record::Replayer`]), which is exact between events; live, from the
//! simulation itself. The stream gathers frames and sends them in columnar batches
//! (`send_columns`), one call per entity per batch, never one call per sphere or frame.
//!
//! ## What it logs
//!
//! Two timelines: `sim_time` (simulated time, a duration) and `frame` (the frame number).
//! Positions are in metres, in the chamber's frame: the sonotrode's mean surface is the
//! plane z = 0, the cover the plane z = H, the side wall the cylinder r = R (Fig 1 of
//! Micoulaut et al. 2006).
//!
//! | entity path | archetype | what |
//! | --- | --- | --- |
//! | `chamber` | ViewCoordinates (static) | right-handed, z up |
//! | `chamber/side_wall` | LineStrips3D (static) | the cylinder, as rims and generators |
//! | `chamber/cover` | Mesh3D (static) | the cover (the peened sample), translucent (its rim is drawn with the side wall) |
//! | `chamber/sonotrode` | Transform3D (per frame) | the sonotrode's height z_s(t) |
//! | `chamber/sonotrode/plate` | Mesh3D (static) | the sonotrode's face, moving with it |
//! | `chamber/spheres` | Points3D (per frame; radii static) | every sphere at its true radius, coloured by speed |
//! | `chamber/cover_impacts` | Points3D (per frame) | cover impacts of the last `mark_lifetime_s`, coloured by normal impact speed |
//! | `chamber/spin_markers` | Points3D (per frame; radii static) | in a run whose shot spins: a mark on each sphere's surface that turns with its spin, coloured by rotational energy |
//! | `series/impact_rate/cover` | Scalars (per frame) | cover impacts per second, over the last `rate_window_s` |
//! | `series/impact_rate/sonotrode` | Scalars (per frame) | sonotrode impacts per second, likewise |
//! | `series/kinetic_energy` | Scalars (per frame) | total translational kinetic energy, J |
//! | `series/rotational_energy` | Scalars (per frame) | in a run whose shot spins: total rotational kinetic energy, J |
//! | `series/regularised` | Scalars (per frame) | collisions made elastic by the TC model since the stream began |
//! | `legend` | TextDocument (static) | the run, and the colour scales |
//!
//! The default blueprint puts the 3-D view of `chamber` on the left (with a second tab
//! holding only the cover's impact marks and the wall), the impact-rate and energy plots
//! on the right above a tab pair of the regularised count and the legend, the time panel
//! on `sim_time`, and folds the side panels away.

#![forbid(unsafe_code)]

mod error;
mod live;
mod replay;
mod scene;
mod stream;
mod viewer;

pub use error::VizError;
pub use live::Live;
pub use replay::{ConvertStats, Window, convert};
pub use scene::Chamber;
pub use stream::{Impact, Options, Stream, StreamStats, Target};
pub use viewer::{RERUN_VERSION, find_viewer};

/// The entity paths and timelines, for tests and for users' own queries.
pub mod paths {
    pub const SIM_TIME: &str = "sim_time";
    pub const FRAME: &str = "frame";
    pub const CHAMBER: &str = "chamber";
    pub const SIDE_WALL: &str = "chamber/side_wall";
    pub const COVER: &str = "chamber/cover";
    pub const SONOTRODE: &str = "chamber/sonotrode";
    pub const SONOTRODE_PLATE: &str = "chamber/sonotrode/plate";
    pub const SPHERES: &str = "chamber/spheres";
    pub const COVER_IMPACTS: &str = "chamber/cover_impacts";
    /// Each part's mesh is `chamber/parts/<name>`; the marks of the impacts on all parts:
    pub const PARTS: &str = "chamber/parts";
    pub const PART_IMPACTS: &str = "chamber/part_impacts";
    pub const RATE_COVER: &str = "series/impact_rate/cover";
    pub const RATE_SONOTRODE: &str = "series/impact_rate/sonotrode";
    pub const KINETIC_ENERGY: &str = "series/kinetic_energy";
    pub const SPIN_MARKERS: &str = "chamber/spin_markers";
    pub const ROTATIONAL_ENERGY: &str = "series/rotational_energy";
    pub const REGULARISED: &str = "series/regularised";
    pub const LEGEND: &str = "legend";
}
