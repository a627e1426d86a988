//! Replaying a recording into Polars DataFrames.
//!
//! Three tables, built chunk by chunk so that a recording far larger than memory streams
//! through with bounded memory:
//!
//! - **impacts**: one row per wall impact (cover, sonotrode, side wall);
//! - **collisions**: one row per sphere–sphere collision;
//! - **samples**: every sphere at regular sample times.
//!
//! Only the recording is read: positions and velocities come from its exact replay.

use crate::dent::{DentModel, Materials};
use polars::prelude::*;
use sonopeen_engine::EventKind;
use sonopeen_record::layout::FLAG_GRAZING;
use sonopeen_record::{RecordError, Recording, ReplayEvent};

/// Rows per chunk handed to a consumer: 2^16, half a MiB per float column — small enough
/// that a chunk stays near the cores while Polars works on it (2^20 was slower), large
/// enough that a query's fixed cost is nothing per row.
pub const CHUNK_ROWS: usize = 1 << 16;

/// A window of simulated time, [from, to).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Window {
    pub from: f64,
    pub to: f64,
}

impl Window {
    /// From the end of the warm-up to the end of the run: what analyses use by default.
    pub fn after_warmup(rec: &Recording) -> Window {
        let run = &rec.config().run;
        Window { from: run.warmup_s, to: run.warmup_s + run.duration_s }
    }

    /// Its length, s.
    pub fn duration(&self) -> f64 {
        self.to - self.from
    }

    #[inline]
    pub fn contains(&self, t: f64) -> bool {
        t >= self.from && t < self.to
    }
}

/// The name of a wall in the `wall` column.
pub fn wall_name(kind: EventKind) -> &'static str {
    match kind {
        EventKind::Cover => "cover",
        EventKind::Sonotrode => "sonotrode",
        EventKind::SideWall => "side",
        EventKind::Pair => "pair",
        EventKind::Part => "part",
    }
}

/// Columns of the impacts table, filled row by row.
#[derive(Default)]
struct ImpactColumns {
    time_s: Vec<f64>,
    wall: Vec<&'static str>,
    sphere: Vec<u32>,
    x_m: Vec<f64>,
    y_m: Vec<f64>,
    z_m: Vec<f64>,
    r_m: Vec<f64>,
    azimuth_rad: Vec<f64>,
    v_normal_m_s: Vec<f64>,
    v_tangential_m_s: Vec<f64>,
    angle_deg: Vec<f64>,
    v_z_m_s: Vec<f64>,
    kinetic_energy_j: Vec<f64>,
    normal_energy_j: Vec<f64>,
    plastic_work_j: Vec<f64>,
    dent_diameter_m: Vec<f64>,
    dent_depth_m: Vec<f64>,
    from_r_m: Vec<f64>,
    from_z_m: Vec<f64>,
    /// For a part impact, the part's index and the triangle hit; null otherwise.
    part: Vec<Option<u32>>,
    triangle: Vec<Option<u32>>,
    /// In a recording whose shot spins (format 4): |ω| before and after the impact, and the
    /// slip speed |g_t| of the contact point before it (`crate::law::slip_velocity`).
    spin_rad_s: Vec<f64>,
    spin_after_rad_s: Vec<f64>,
    slip_m_s: Vec<f64>,
}

impl ImpactColumns {
    fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Room for `rows` rows without growing: a chunk's columns are allocated once, not
    /// regrown (and copied) a dozen times on the way to [`CHUNK_ROWS`].
    fn with_capacity(rows: usize) -> ImpactColumns {
        ImpactColumns {
            time_s: Vec::with_capacity(rows),
            wall: Vec::with_capacity(rows),
            sphere: Vec::with_capacity(rows),
            x_m: Vec::with_capacity(rows),
            y_m: Vec::with_capacity(rows),
            z_m: Vec::with_capacity(rows),
            r_m: Vec::with_capacity(rows),
            azimuth_rad: Vec::with_capacity(rows),
            v_normal_m_s: Vec::with_capacity(rows),
            v_tangential_m_s: Vec::with_capacity(rows),
            angle_deg: Vec::with_capacity(rows),
            v_z_m_s: Vec::with_capacity(rows),
            kinetic_energy_j: Vec::with_capacity(rows),
            normal_energy_j: Vec::with_capacity(rows),
            plastic_work_j: Vec::with_capacity(rows),
            dent_diameter_m: Vec::with_capacity(rows),
            dent_depth_m: Vec::with_capacity(rows),
            from_r_m: Vec::with_capacity(rows),
            from_z_m: Vec::with_capacity(rows),
            part: Vec::new(),
            triangle: Vec::new(),
            spin_rad_s: Vec::new(),
            spin_after_rad_s: Vec::new(),
            slip_m_s: Vec::new(),
        }
    }

    /// The rows so far as a DataFrame, every column (`full`) or only those of
    /// [`ImpactRows::for_analysis`]; the builder starts again empty.
    fn take(&mut self, full: bool) -> PolarsResult<DataFrame> {
        let c = std::mem::replace(self, ImpactColumns::with_capacity(self.len().max(1024)));
        let mut columns = vec![f64_column("time_s", c.time_s), Column::new("wall".into(), c.wall)];
        if full {
            columns.push(UInt32Chunked::from_vec("sphere".into(), c.sphere).into_column());
        }
        columns.extend([f64_column("x_m", c.x_m), f64_column("y_m", c.y_m)]);
        if full {
            columns.push(f64_column("z_m", c.z_m));
        }
        columns.push(f64_column("r_m", c.r_m));
        if full {
            columns.extend([
                f64_column("azimuth_rad", c.azimuth_rad),
                f64_column("v_normal_m_s", c.v_normal_m_s),
                f64_column("v_tangential_m_s", c.v_tangential_m_s),
            ]);
        }
        columns.extend([f64_column("angle_deg", c.angle_deg), f64_column("v_z_m_s", c.v_z_m_s)]);
        if full {
            columns.push(f64_column("kinetic_energy_j", c.kinetic_energy_j));
        }
        columns.extend([
            f64_column("normal_energy_j", c.normal_energy_j),
            f64_column("dent_diameter_m", c.dent_diameter_m),
        ]);
        if full {
            columns.extend([
                f64_column("plastic_work_j", c.plastic_work_j),
                f64_column("dent_depth_m", c.dent_depth_m),
            ]);
        }
        columns.extend([f64_column("from_r_m", c.from_r_m), f64_column("from_z_m", c.from_z_m)]);
        if full {
            columns.push(UInt32Chunked::from_iter_options("part".into(), c.part.into_iter()).into_column());
            columns.push(
                UInt32Chunked::from_iter_options("triangle".into(), c.triangle.into_iter()).into_column(),
            );
            if !c.spin_rad_s.is_empty() {
                columns.extend([
                    f64_column("spin_rad_s", c.spin_rad_s),
                    f64_column("spin_after_rad_s", c.spin_after_rad_s),
                    f64_column("slip_m_s", c.slip_m_s),
                ]);
            }
        }
        DataFrame::new_infer_height(columns)
    }
}

/// Columns of the part-impacts table: one row per impact on a part's triangle.
#[derive(Default)]
struct PartColumns {
    time_s: Vec<f64>,
    part: Vec<u32>,
    triangle: Vec<u32>,
    v_normal_m_s: Vec<f64>,
    angle_deg: Vec<f64>,
    kinetic_energy_j: Vec<f64>,
    normal_energy_j: Vec<f64>,
    dent_diameter_m: Vec<f64>,
    contact_m: [Vec<f64>; 3],
}

impl PartColumns {
    fn take(&mut self) -> PolarsResult<DataFrame> {
        let c = std::mem::take(self);
        let [cx, cy, cz] = c.contact_m;
        DataFrame::new_infer_height(vec![
            f64_column("time_s", c.time_s),
            UInt32Chunked::from_vec("part".into(), c.part).into_column(),
            UInt32Chunked::from_vec("triangle".into(), c.triangle).into_column(),
            f64_column("v_normal_m_s", c.v_normal_m_s),
            f64_column("angle_deg", c.angle_deg),
            f64_column("kinetic_energy_j", c.kinetic_energy_j),
            f64_column("normal_energy_j", c.normal_energy_j),
            f64_column("dent_diameter_m", c.dent_diameter_m),
            f64_column("contact_x_m", cx),
            f64_column("contact_y_m", cy),
            f64_column("contact_z_m", cz),
        ])
    }
}

/// A column that takes the vector over, without a copy.
fn f64_column(name: &str, values: Vec<f64>) -> Column {
    Float64Chunked::from_vec(name.into(), values).into_column()
}

/// Errors of the analyses.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The Polars error is in the message, not chained as a source as well, so that a
    /// report of the whole chain (`{:#}`) says it once.
    #[error("dataframe: {0}")]
    Polars(PolarsError),
    #[error("cannot write {path}: {why}")]
    Write { path: std::path::PathBuf, why: String },
    #[error("{0}")]
    Invalid(String),
}

impl From<PolarsError> for AnalysisError {
    fn from(e: PolarsError) -> Self {
        AnalysisError::Polars(e)
    }
}

/// The dent model of every surface of a recording ([`crate::dent`]).
#[derive(Clone)]
struct Dents {
    cover: DentModel,
    sonotrode: DentModel,
    side_wall: DentModel,
    parts: Vec<DentModel>,
}

impl Dents {
    fn of(rec: &Recording, m: &Materials) -> Dents {
        let shot = &rec.config().shot;
        let model = |surface: &crate::dent::Material| {
            DentModel::new(&m.shot, surface, shot.diameter_m, shot.density_kg_m3)
        };
        Dents {
            cover: model(&m.cover),
            sonotrode: model(&m.sonotrode),
            side_wall: model(&m.side_wall),
            parts: rec.config().parts.iter().map(|p| model(&m.for_part(p))).collect(),
        }
    }
}

/// Builds impacts-table rows from replayed events. It remembers where each sphere's
/// previous event happened, for the `from_r_m`, `from_z_m` columns.
pub struct ImpactRows {
    mass: f64,
    /// The dent models of the cover, the sonotrode, the side wall and each part.
    dents: Dents,
    previous: Vec<Option<[f64; 3]>>,
    /// Every wall and column ([`ImpactRows::new`]), or only what the analyses read
    /// ([`ImpactRows::for_analysis`]).
    full: bool,
    /// Wall impacts inside the window so far, on every wall, rows or not.
    impacts: u64,
    cols: ImpactColumns,
    parts: PartColumns,
    /// Whether the shot spins (its spin columns are filled), and its radius σ/2.
    spins: bool,
    radius: f64,
    /// Per part, whether it stands on the sonotrode (and moves with it), and the sonotrode's
    /// motion: the part-impacts table gives a contact point on the part at its place.
    on_sonotrode: Vec<bool>,
    plate: sonopeen_engine::sonotrode::Plate,
}

impl ImpactRows {
    /// The whole impacts table, for a replay from the recording's first keyframe: no
    /// sphere has a previous event.
    pub fn new(rec: &Recording) -> ImpactRows {
        ImpactRows {
            mass: rec.config().shot.mass_kg(),
            dents: Dents::of(rec, &Materials::default()),
            previous: vec![None; rec.config().shot.count as usize],
            full: true,
            impacts: 0,
            cols: ImpactColumns::default(),
            parts: PartColumns::default(),
            spins: rec.config().spins(),
            radius: 0.5 * rec.config().shot.diameter_m,
            on_sonotrode: rec.config().parts.iter().map(|p| p.on_sonotrode()).collect(),
            plate: sonopeen_engine::sonotrode::Plate::new(&rec.config().sonotrode),
        }
    }

    /// The rows the analyses read and no more: impacts on the cover and the sonotrode
    /// (not the side wall), with the columns `time_s`, `wall`, `x_m`, `y_m`, `r_m`,
    /// `angle_deg`, `v_z_m_s`, `from_r_m`, `from_z_m`. The side wall takes about half of
    /// the impacts and the other columns a third of the work of a row (azimuth, speeds,
    /// energy), none of which an analysis uses.
    pub fn for_analysis(rec: &Recording) -> ImpactRows {
        ImpactRows { full: false, ..ImpactRows::new(rec) }
    }

    /// Dents in these materials instead of the defaults.
    pub fn with_materials(mut self, rec: &Recording, materials: &Materials) -> ImpactRows {
        self.dents = Dents::of(rec, materials);
        self
    }

    /// For a replay from a later keyframe, whose lazy states hold each sphere's position
    /// at its last event: that is its previous event, unless its time stamp is still the
    /// recording's start (`t_start`), when it has had none.
    pub fn resuming(mut self, keyframe: &[sonopeen_engine::LazyState], t_start: f64) -> ImpactRows {
        for (p, s) in self.previous.iter_mut().zip(keyframe) {
            *p = (s.t > t_start).then_some(s.r);
        }
        self
    }

    /// Rows so far of the impacts table.
    pub fn len(&self) -> usize {
        self.cols.len()
    }

    /// Rows so far of the part-impacts table.
    pub fn part_rows(&self) -> usize {
        self.parts.time_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Wall impacts inside the window so far, on every wall (with
    /// [`ImpactRows::for_analysis`], also those on the side wall, which make no rows).
    pub fn impacts(&self) -> u64 {
        self.impacts
    }

    /// Takes one replayed event; a wall impact inside `window` becomes a row.
    ///
    /// Normal speed is the approach speed along the wall's normal, relative to the wall
    /// (the sonotrode moves); tangential speed is what remains of the relative velocity;
    /// the impact angle is measured from the normal, θ = atan2(v_t, v_n).
    #[inline]
    pub fn event(&mut self, e: &ReplayEvent, window: Window) {
        let t = e.record.time_s;
        let kind = e.record.event_kind().expect("replay checks kinds");
        let i = e.record.i as usize;
        let from = self.previous[i].replace(e.r_i);
        if kind == EventKind::Pair {
            self.previous[e.record.j as usize] = Some(e.r_j);
            return;
        }
        if e.record.flags & FLAG_GRAZING != 0 || !window.contains(t) {
            return;
        }
        self.impacts += 1;
        if kind == EventKind::SideWall && !self.full {
            return;
        }
        let [x, y, z] = e.r_i;
        let rho = (x * x + y * y).sqrt();
        let v = e.v_i_before;
        // The wall's normal pointing into it, and the velocity relative to the wall.
        let n_hat = match kind {
            EventKind::Cover => [0.0, 0.0, 1.0],
            EventKind::Sonotrode => [0.0, 0.0, -1.0],
            EventKind::Part => e.normal,
            _ => [x / rho, y / rho, 0.0],
        };
        // The sonotrode moves, and so does a part on it (a static part's wall velocity is 0).
        let w = if kind == EventKind::Sonotrode || kind == EventKind::Part { e.wall_velocity } else { 0.0 };
        let v_rel = [v[0], v[1], v[2] - w];
        let vn = v_rel[0] * n_hat[0] + v_rel[1] * n_hat[1] + v_rel[2] * n_hat[2];
        // The separation speed: the velocity after, relative to the wall, away from it.
        let va = e.v_i_after;
        let vn_after = -(va[0] * n_hat[0] + va[1] * n_hat[1] + (va[2] - w) * n_hat[2]);
        let model = match (kind, e.record.part()) {
            (_, Some(p)) => &self.dents.parts[p],
            (EventKind::Cover, _) => &self.dents.cover,
            (EventKind::Sonotrode, _) => &self.dents.sonotrode,
            _ => &self.dents.side_wall,
        };
        let dent = model.dent(vn, vn_after.max(0.0));
        let normal_energy = 0.5 * self.mass * vn * vn;
        let vt = {
            let t = [v_rel[0] - vn * n_hat[0], v_rel[1] - vn * n_hat[1], v_rel[2] - vn * n_hat[2]];
            (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt()
        };
        let kinetic_energy = 0.5 * self.mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if let Some(part) = e.record.part() {
            let p = &mut self.parts;
            p.time_s.push(t);
            p.part.push(part as u32);
            p.triangle.push(e.record.j);
            p.v_normal_m_s.push(vn);
            p.angle_deg.push(vt.atan2(vn).to_degrees());
            p.kinetic_energy_j.push(kinetic_energy);
            p.normal_energy_j.push(normal_energy);
            p.dent_diameter_m.push(dent.diameter_m);
            // On a part on the sonotrode, the point of the part at its place (the stroke s(t)
            // taken off), where its triangles' maps put it.
            let lift = if self.on_sonotrode[part] { self.plate.motion(t).0 } else { 0.0 };
            p.contact_m[0].push(e.contact[0]);
            p.contact_m[1].push(e.contact[1]);
            p.contact_m[2].push(e.contact[2] - lift);
            if !self.full {
                return;
            }
        }
        let from = from.unwrap_or([f64::NAN; 3]);
        let cols = &mut self.cols;
        cols.time_s.push(t);
        cols.wall.push(wall_name(kind));
        cols.x_m.push(x);
        cols.y_m.push(y);
        cols.r_m.push(rho);
        cols.angle_deg.push(vt.atan2(vn).to_degrees());
        cols.v_z_m_s.push(v[2]);
        cols.from_r_m.push((from[0] * from[0] + from[1] * from[1]).sqrt());
        cols.from_z_m.push(from[2]);
        cols.normal_energy_j.push(normal_energy);
        cols.dent_diameter_m.push(dent.diameter_m);
        if self.full {
            cols.plastic_work_j.push(dent.work_j);
            cols.dent_depth_m.push(dent.depth_m);
            cols.sphere.push(i as u32);
            cols.z_m.push(z);
            cols.azimuth_rad.push(y.atan2(x));
            cols.v_normal_m_s.push(vn);
            cols.v_tangential_m_s.push(vt);
            cols.kinetic_energy_j.push(kinetic_energy);
            let part = e.record.part().map(|p| p as u32);
            cols.part.push(part);
            cols.triangle.push(part.map(|_| e.record.j));
            if self.spins {
                let norm = |w: [f64; 3]| (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                let g =
                    sonopeen_engine::law::slip_velocity(v_rel, [0.0; 3], e.spin_i_before, n_hat, self.radius);
                cols.spin_rad_s.push(norm(e.spin_i_before));
                cols.spin_after_rad_s.push(norm(e.spin_i_after));
                cols.slip_m_s.push(norm(g));
            }
        }
    }

    /// The part-impact rows so far (columns `time_s`, `part`, `triangle`, `v_normal_m_s`,
    /// `angle_deg`, `kinetic_energy_j`, `contact_x_m`, `contact_y_m`, `contact_z_m`: the
    /// contact point, on a part on the sonotrode the point of the part at its place); that
    /// builder starts again empty.
    pub fn take_parts(&mut self) -> PolarsResult<DataFrame> {
        self.parts.take()
    }

    /// The rows so far as a DataFrame; the builder starts again empty.
    pub fn take(&mut self) -> PolarsResult<DataFrame> {
        self.cols.take(self.full)
    }
}

/// Streams the impacts table in chunks of at most [`CHUNK_ROWS`] rows to `sink`; see
/// [`ImpactRows::event`] for the columns. `from_r_m`, `from_z_m` give where the sphere's
/// previous event happened: the region it came from (Fig 10).
pub fn impacts_chunked(
    rec: &Recording,
    window: Window,
    materials: &Materials,
    mut sink: impl FnMut(DataFrame) -> Result<(), AnalysisError>,
    mut progress: impl FnMut(f64),
) -> Result<u64, AnalysisError> {
    let mut rows = ImpactRows::new(rec).with_materials(rec, materials);
    let mut total = 0u64;
    let mut seen = 0u64;
    for event in rec.replay() {
        let e = event?;
        let t = e.record.time_s;
        seen += 1;
        if seen.is_multiple_of(65536) {
            progress(t);
        }
        if t >= window.to {
            break;
        }
        rows.event(&e, window);
        if rows.len() >= CHUNK_ROWS {
            total += rows.len() as u64;
            sink(rows.take()?)?;
        }
    }
    if !rows.is_empty() {
        total += rows.len() as u64;
        sink(rows.take()?)?;
    }
    Ok(total)
}

/// The whole impacts table in memory (short recordings, exports), with the dents of the
/// default materials.
pub fn impacts(rec: &Recording, window: Window) -> Result<DataFrame, AnalysisError> {
    impacts_with(rec, window, &Materials::default())
}

/// The whole impacts table, with the dents of `materials`.
pub fn impacts_with(
    rec: &Recording,
    window: Window,
    materials: &Materials,
) -> Result<DataFrame, AnalysisError> {
    let mut frames = Vec::new();
    impacts_chunked(
        rec,
        window,
        materials,
        |df| {
            frames.push(df);
            Ok(())
        },
        |_| {},
    )?;
    concat_frames(frames, empty_impacts)
}

fn empty_impacts() -> PolarsResult<DataFrame> {
    ImpactColumns::default().take(true)
}

fn concat_frames(
    frames: Vec<DataFrame>,
    empty: fn() -> PolarsResult<DataFrame>,
) -> Result<DataFrame, AnalysisError> {
    let mut it = frames.into_iter();
    let Some(mut df) = it.next() else { return Ok(empty()?) };
    for f in it {
        df.vstack_mut(&f)?;
    }
    Ok(df)
}

/// Sphere–sphere collisions: time, spheres, contact point, normal relative speed.
pub fn collisions(rec: &Recording, window: Window) -> Result<DataFrame, AnalysisError> {
    let (mut t, mut i, mut j, mut x, mut y, mut z, mut r, mut vn) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for event in rec.replay() {
        let e = event?;
        if e.record.time_s >= window.to {
            break;
        }
        if e.record.kind != EventKind::Pair as u8
            || e.record.flags & FLAG_GRAZING != 0
            || !window.contains(e.record.time_s)
        {
            continue;
        }
        let c = [0.5 * (e.r_i[0] + e.r_j[0]), 0.5 * (e.r_i[1] + e.r_j[1]), 0.5 * (e.r_i[2] + e.r_j[2])];
        let d = [e.r_j[0] - e.r_i[0], e.r_j[1] - e.r_i[1], e.r_j[2] - e.r_i[2]];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let u = [
            e.v_i_before[0] - e.v_j_before[0],
            e.v_i_before[1] - e.v_j_before[1],
            e.v_i_before[2] - e.v_j_before[2],
        ];
        t.push(e.record.time_s);
        i.push(e.record.i);
        j.push(e.record.j);
        x.push(c[0]);
        y.push(c[1]);
        z.push(c[2]);
        r.push((c[0] * c[0] + c[1] * c[1]).sqrt());
        vn.push((u[0] * d[0] + u[1] * d[1] + u[2] * d[2]) / dist);
    }
    Ok(DataFrame::new_infer_height(vec![
        Column::new("time_s".into(), t),
        Column::new("i".into(), i),
        Column::new("j".into(), j),
        Column::new("x_m".into(), x),
        Column::new("y_m".into(), y),
        Column::new("z_m".into(), z),
        Column::new("r_m".into(), r),
        Column::new("v_normal_m_s".into(), vn),
    ])?)
}

/// Sample times every `dt` over a window.
pub fn sample_times(window: Window, dt: f64) -> Vec<f64> {
    let n = (window.duration() / dt).floor().max(0.0) as usize;
    (0..n).map(|k| window.from + (k as f64 + 0.5) * dt).collect()
}

/// A sphere's state in the chamber's cylindrical coordinates, as the samples table has
/// it: r = √(x² + y²), v_r = v_x cos φ + v_y sin φ = (x v_x + y v_y) / r and
/// v_φ = −v_x sin φ + v_y cos φ = (x v_y − y v_x) / r (φ = 0 on the axis, where the
/// azimuth is undefined).
#[derive(Clone, Copy, Debug)]
pub struct Cylindrical {
    pub r: f64,
    pub v_r: f64,
    pub v_phi: f64,
}

impl Cylindrical {
    #[inline]
    pub fn of(s: &sonopeen_engine::State) -> Cylindrical {
        let ([x, y, _], [vx, vy, _]) = (s.r, s.v);
        let r = (x * x + y * y).sqrt();
        if r > 0.0 {
            // One division per state: this runs for every sphere at every sample time.
            let inv = 1.0 / r;
            Cylindrical { r, v_r: (x * vx + y * vy) * inv, v_phi: (x * vy - y * vx) * inv }
        } else {
            Cylindrical { r, v_r: vx, v_phi: vy }
        }
    }
}

/// Builds samples-table rows: every sphere at one instant per [`SampleRows::add`].
#[derive(Default)]
pub struct SampleRows {
    cols: [Vec<f64>; 10],
    sphere: Vec<u32>,
    frames: usize,
}

impl SampleRows {
    /// Room for `rows` rows without growing.
    pub fn with_capacity(rows: usize) -> SampleRows {
        SampleRows {
            cols: std::array::from_fn(|_| Vec::with_capacity(rows)),
            sphere: Vec::with_capacity(rows),
            frames: 0,
        }
    }

    /// Rows so far.
    pub fn len(&self) -> usize {
        self.sphere.len()
    }

    /// Whether no row is held yet.
    pub fn is_empty(&self) -> bool {
        self.sphere.is_empty()
    }

    /// Instants so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Adds every sphere's state at time `t`.
    pub fn add(&mut self, t: f64, states: &[sonopeen_engine::State]) {
        for (k, s) in states.iter().enumerate() {
            let c = Cylindrical::of(s);
            let vals = [t, s.r[0], s.r[1], s.r[2], c.r, s.v[0], s.v[1], s.v[2], c.v_r, c.v_phi];
            for (col, v) in self.cols.iter_mut().zip(vals) {
                col.push(v);
            }
            self.sphere.push(k as u32);
        }
        self.frames += 1;
    }

    /// The rows so far as a DataFrame, and the number of instants in it; the builder
    /// starts again empty.
    pub fn take(&mut self) -> PolarsResult<(DataFrame, usize)> {
        let rows = self.len();
        let SampleRows { cols, sphere, frames } = std::mem::replace(self, SampleRows::with_capacity(rows));
        let names =
            ["time_s", "x_m", "y_m", "z_m", "r_m", "vx_m_s", "vy_m_s", "vz_m_s", "v_r_m_s", "v_phi_m_s"];
        let mut columns: Vec<Column> = names.iter().zip(cols).map(|(name, c)| f64_column(name, c)).collect();
        columns.insert(1, UInt32Chunked::from_vec("sphere".into(), sphere).into_column());
        Ok((DataFrame::new_infer_height(columns)?, frames))
    }
}

/// Streams the samples table (every sphere at each time) to `sink`, one chunk per batch
/// of times.
pub fn samples_chunked(
    rec: &Recording,
    times: &[f64],
    mut sink: impl FnMut(DataFrame) -> Result<(), AnalysisError>,
    mut progress: impl FnMut(f64),
) -> Result<(), AnalysisError> {
    let n = rec.config().shot.count as usize;
    let per_chunk = (CHUNK_ROWS / n.max(1)).max(1);
    let Some(&first) = times.first() else { return Ok(()) };
    let mut replay = rec.replay_from(first)?;
    for batch in times.chunks(per_chunk) {
        let mut rows = SampleRows::default();
        for &t in batch {
            replay.advance_to(t)?;
            progress(t);
            rows.add(t, &replay.states_at(t));
        }
        sink(rows.take()?.0)?;
    }
    Ok(())
}

/// The whole samples table in memory.
pub fn samples(rec: &Recording, times: &[f64]) -> Result<DataFrame, AnalysisError> {
    let mut frames = Vec::new();
    samples_chunked(
        rec,
        times,
        |df| {
            frames.push(df);
            Ok(())
        },
        |_| {},
    )?;
    concat_frames(frames, || {
        let names = [
            "time_s",
            "sphere",
            "x_m",
            "y_m",
            "z_m",
            "r_m",
            "vx_m_s",
            "vy_m_s",
            "vz_m_s",
            "v_r_m_s",
            "v_phi_m_s",
        ];
        DataFrame::new_infer_height(
            names.iter().map(|n| Column::new((*n).into(), Vec::<f64>::new())).collect(),
        )
    })
}

/// Writes a table as Parquet.
pub fn write_parquet(df: &mut DataFrame, path: &std::path::Path) -> Result<(), AnalysisError> {
    let file = std::fs::File::create(path)
        .map_err(|e| AnalysisError::Write { path: path.into(), why: e.to_string() })?;
    ParquetWriter::new(file).finish(df)?;
    Ok(())
}

/// Writes a table as CSV.
pub fn write_csv(df: &mut DataFrame, path: &std::path::Path) -> Result<(), AnalysisError> {
    let file = std::fs::File::create(path)
        .map_err(|e| AnalysisError::Write { path: path.into(), why: e.to_string() })?;
    CsvWriter::new(file).finish(df)?;
    Ok(())
}
