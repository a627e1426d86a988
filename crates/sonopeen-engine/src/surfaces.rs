//! Every surface a sphere can hit, as one kind of thing: after rapier's collider, a
//! surface is a shape, a material and an owner.
//!
//! - The **shapes** are the analytic cylinder's side wall and cover ([`Walls::Chamber`]),
//!   the sonotrode's plane ([`Plate`]), and each face, edge and vertex of the triangles of
//!   parts and mesh chambers ([`Features`]). Their times of impact are the geometry crate's
//!   (`sonopeen_geometry::sphere_cylinder`, `sphere_triangle`) and the sonotrode's
//!   ([`Plate::next_contact`]); the engine folds them into a sphere's prediction in
//!   `sim/walls.rs`.
//! - The **material** is a restitution law ([`RestitutionLaw`]), one row of one table
//!   ([`Laws`]): the pairs', the side wall's, the cover's, the sonotrode's, then each
//!   part's. The chamber's own triangles take the side wall's or the cover's.
//! - The **owner** is what an impact is reported as: its [`EventKind`], and for a triangle
//!   the part (or [`crate::parts::CHAMBER`]) and the triangle.
//!
//! [`Surfaces::contact`] is the one way to reach any of them at a contact: it gives a
//! [`Contact`] (the normal, the surface's velocity, the gap, the law, the owner and how the
//! surface may hold a sphere), and `Simulation::collide_surface` (`sim/collide.rs`) applies
//! one collision path to it: the collision law ([`crate::law`]), the TC model, grazing
//! contacts and holds. A new kind of surface is a [`SurfaceId`] and its arm of
//! [`Surfaces::contact`] here, its time of impact in `sim/walls.rs`, and its calendar code
//! in `sim/partner.rs`.

use crate::config::{Config, RestitutionLaw};
use crate::event::EventKind;
use crate::math::{dot, sub};
use crate::parts::{CHAMBER, Features};
use crate::sonotrode::Plate;

/// Which surface a contact is with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum SurfaceId {
    /// The analytic cylinder's side wall, eq (1).
    SideWall,
    /// The analytic cylinder's cover, eq (3).
    Cover,
    /// The sonotrode's plane, eq (2).
    Sonotrode,
    /// Feature f (a face, an edge or a vertex) of a part's or a mesh chamber's triangles.
    Feature(u32),
}

/// The analytic boundaries of the domain.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Walls {
    /// The analytic cylinder of radius rw + σ/2, its cover at height cover_z + σ/2, above
    /// the sonotrode (`rw2` = rw², `cover_z` = ∞ where a part replaces the cover).
    Chamber { rw2: f64, cover_z: f64 },
    /// Only the sonotrode: a prism's or mesh chamber's walls and cover are triangles, met
    /// through the features like a part's.
    Floor,
    /// The periodic box of side `side`: no surface at all.
    Box { side: f64, inv_side: f64 },
}

/// How a surface may hold a sphere that an impact or a grazing touch leaves on it (the
/// limits of the inelastic collapse that `sim/holds.rs` takes instead of chattering).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Capture {
    /// It holds nothing.
    Never,
    /// The side wall: a sphere leaving it slowly slides on it (`Simulation::capturable`).
    Slide,
    /// The static floor: a sphere leaving it slowly rests on it
    /// (`Simulation::floor_captures`).
    Floor,
    /// A face that holds spheres (feature `face`), with its unit normal into the gas
    /// ([`crate::parts::hold_normal`]).
    Face { face: u32, normal: [f64; 3] },
}

/// A restitution law's row in [`Laws`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct LawId(u32);

impl LawId {
    pub(crate) const PAIR: LawId = LawId(EventKind::Pair as u32);
    pub(crate) const SIDE_WALL: LawId = LawId(EventKind::SideWall as u32);
    pub(crate) const COVER: LawId = LawId(EventKind::Cover as u32);
    pub(crate) const SONOTRODE: LawId = LawId(EventKind::Sonotrode as u32);

    /// Part k's law.
    #[inline]
    pub(crate) fn part(k: u32) -> LawId {
        LawId(4 + k)
    }
}

/// The one restitution table: every surface's law, and the pairs'.
#[derive(Clone, Debug)]
pub(crate) struct Laws {
    table: Vec<RestitutionLaw>,
}

impl Laws {
    pub(crate) fn new(config: &Config) -> Laws {
        let r = &config.restitution;
        let mut table = vec![r.pair, r.side_wall, r.cover, r.sonotrode];
        table.extend(config.parts.iter().map(|p| p.restitution));
        Laws { table }
    }

    #[inline(always)]
    pub(crate) fn of(&self, law: LawId) -> &RestitutionLaw {
        &self.table[law.0 as usize]
    }
}

/// What a surface gives at a contact with a sphere.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Contact {
    /// The point of the surface touched, m (for a triangle, its point closest to the centre).
    pub point: [f64; 3],
    /// The unit normal from the sphere's centre into the surface.
    pub normal: [f64; 3],
    /// The surface's velocity at the contact, m/s (the sonotrode's ṡ ẑ, and its parts'; the
    /// others are static).
    pub velocity: [f64; 3],
    /// The surface's velocity along `normal`, m/s.
    pub normal_speed: f64,
    /// Distance between the sphere's surface and the surface, m (< 0 overlapping).
    pub gap: f64,
    /// Its restitution law.
    pub law: LawId,
    /// What an impact on it is reported as.
    pub kind: EventKind,
    /// For a triangle's feature: the part (or [`CHAMBER`]) and the triangle reported.
    pub triangle: Option<(u32, u32)>,
    /// Whether it is an edge or a vertex (a sphere cannot rest on one: see
    /// `Simulation::creep_speed`).
    pub edge: bool,
    /// How it may hold a sphere.
    pub capture: Capture,
    /// Whether a sphere sliding on the side wall stays on it after an impulse from this
    /// surface: the planes normal to the wall (the cover, the sonotrode) change only its
    /// height's motion and scale its velocity along the wall; a triangle knocks it off.
    pub keeps_slide: bool,
}

impl Contact {
    /// What an impact on it reports of a triangle: the part (or [`CHAMBER`]), the triangle
    /// and the contact's normal; `None` for the analytic surfaces.
    #[inline]
    pub(crate) fn reported_part(&self) -> Option<(u32, u32, [f64; 3])> {
        self.triangle.map(|(part, triangle)| (part, triangle, self.normal))
    }
}

/// The surfaces of a system: its analytic walls, the sonotrode, the triangles' features and
/// the restitution table.
#[derive(Clone, Debug)]
pub(crate) struct Surfaces {
    pub walls: Walls,
    pub plate: Plate,
    /// The parts' and the mesh chamber's faces, edges and vertices, listed per cell.
    pub features: Features,
    pub laws: Laws,
}

impl Surfaces {
    /// The restitution law of a triangle's feature: its part's, or for a mesh chamber's own
    /// walls and cover, the side wall's or the cover's.
    #[inline]
    fn law_of(kind: EventKind, part: u32) -> LawId {
        if part == CHAMBER { LawId(kind as u32) } else { LawId::part(part) }
    }

    /// The contact of a sphere of radius `radius` centred at `r`, at time t, with surface s.
    ///
    /// - Side wall (radius rw + σ/2 about the axis): n̂ = (x, y, 0)/ρ with ρ = √(x² + y²),
    ///   gap = rw − ρ.
    /// - Cover (at cover_z + σ/2): n̂ = ẑ, gap = cover_z − z.
    /// - Sonotrode at height s(x, y, t) under the centre, moving at ∂s/∂t there
    ///   ([`Plate::motion_at`]): n̂ = −ẑ (a profile's slope neglected,
    ///   [`crate::amplitude`]), the surface's velocity ṡ ẑ, along n̂ −ṡ; gap = z − σ/2 − s.
    /// - A triangle's feature, q the point of its triangle closest to r:
    ///   n̂ = (q − r)/|q − r|, gap = |q − r| − σ/2. A part on the sonotrode's triangle is at
    ///   its place plus s(t) ẑ ([`crate::parts::mounted_closest_point`]) and moves at ṡ ẑ,
    ///   along n̂ ṡ n̂_z.
    #[inline]
    pub(crate) fn contact(&self, s: SurfaceId, r: [f64; 3], t: f64, radius: f64) -> Contact {
        match s {
            SurfaceId::SideWall => {
                let Walls::Chamber { rw2, .. } = self.walls else {
                    unreachable!("side-wall events only arise in the cylinder")
                };
                let n = crate::law::side_wall_normal(r);
                let rho = (r[0] * r[0] + r[1] * r[1]).sqrt();
                Contact {
                    point: [r[0] + radius * n[0], r[1] + radius * n[1], r[2]],
                    normal: n,
                    velocity: [0.0; 3],
                    normal_speed: 0.0,
                    gap: rw2.sqrt() - rho,
                    law: LawId::SIDE_WALL,
                    kind: EventKind::SideWall,
                    triangle: None,
                    edge: false,
                    capture: Capture::Slide,
                    keeps_slide: true,
                }
            }
            SurfaceId::Cover => {
                let Walls::Chamber { cover_z, .. } = self.walls else {
                    unreachable!("cover events only arise in the cylinder")
                };
                Contact {
                    point: [r[0], r[1], r[2] + radius],
                    normal: [0.0, 0.0, 1.0],
                    velocity: [0.0; 3],
                    normal_speed: 0.0,
                    gap: cover_z - r[2],
                    law: LawId::COVER,
                    kind: EventKind::Cover,
                    triangle: None,
                    edge: false,
                    capture: Capture::Never,
                    keeps_slide: true,
                }
            }
            SurfaceId::Sonotrode => {
                let (s, vs) = self.plate.motion_at(r[0], r[1], t);
                Contact {
                    point: [r[0], r[1], s],
                    normal: [0.0, 0.0, -1.0],
                    velocity: [0.0, 0.0, vs],
                    normal_speed: -vs,
                    gap: r[2] - radius - s,
                    law: LawId::SONOTRODE,
                    kind: EventKind::Sonotrode,
                    triangle: None,
                    edge: false,
                    capture: Capture::Floor,
                    keeps_slide: true,
                }
            }
            SurfaceId::Feature(f) => {
                // A part on the sonotrode is at its place plus s(t) ẑ, moving at ṡ(t) ẑ.
                let moving = self.features.is_moving(f);
                let (s, vs) = if moving { self.plate.motion(t) } else { (0.0, 0.0) };
                let q = self.features.closest_point_at(f, r, s);
                let d = sub(q, r);
                let dist = dot(d, d).sqrt();
                let (kind, part, triangle) = self.features.owner(f);
                let normal = d.map(|x| x / dist);
                Contact {
                    point: q,
                    normal,
                    velocity: [0.0, 0.0, vs],
                    normal_speed: if moving { vs * normal[2] } else { 0.0 },
                    gap: dist - radius,
                    law: Surfaces::law_of(kind, part),
                    kind,
                    triangle: Some((part, triangle)),
                    edge: !self.features.is_face(f),
                    capture: self
                        .features
                        .hold_normal(f)
                        .map_or(Capture::Never, |normal| Capture::Face { face: f, normal }),
                    keeps_slide: false,
                }
            }
        }
    }
}
