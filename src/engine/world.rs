//! The engine's view of a scene in reduced units (length d, mass m, time sqrt(d/g)): container
//! geometry and drive, gravity, materials, TC and the numerical knobs. Built and validated by
//! `config`; the engine only reads it.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::physics::model::{MassLaw, Material, TcModel};

/// One wall of the container. The box spans `0 <= x <= width`, `0 <= y <= gap`, and in z from
/// the bottom at `z_box(t) = A sin(omega t)` to the lid ([`Container::lid_level`]): with
/// [`Drive::Box`] the whole box moves and the lid is at `z_box(t) + height`; with
/// [`Drive::Plate`] only the bottom plate moves and the lid stays at `height - A`, `height`
/// above the plate's lowest position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallId {
    /// Left end wall, x = 0, normal +x.
    EndLeft,
    /// Right end wall, x = width, normal -x.
    EndRight,
    /// Front sidewall, y = 0, normal +y.
    SideFront,
    /// Back sidewall, y = gap, normal -y.
    SideBack,
    /// Bottom plate, z = z_box(t), normal +z.
    Bottom,
    /// Lid, z = z_box(t) + height, normal -z.
    Lid,
}

impl WallId {
    pub const ALL: [WallId; 6] = [
        WallId::EndLeft,
        WallId::EndRight,
        WallId::SideFront,
        WallId::SideBack,
        WallId::Bottom,
        WallId::Lid,
    ];

    /// Unit normal pointing from the wall into the box.
    pub fn normal(self) -> DVec3 {
        match self {
            WallId::EndLeft => DVec3::X,
            WallId::EndRight => DVec3::NEG_X,
            WallId::SideFront => DVec3::Y,
            WallId::SideBack => DVec3::NEG_Y,
            WallId::Bottom => DVec3::Z,
            WallId::Lid => DVec3::NEG_Z,
        }
    }

    /// The collision kind a contact with this wall counts as.
    pub fn kind(self) -> CollisionKind {
        match self {
            WallId::EndLeft | WallId::EndRight => CollisionKind::BallEndwall,
            WallId::SideFront | WallId::SideBack => CollisionKind::BallSidewall,
            WallId::Bottom => CollisionKind::BallBottom,
            WallId::Lid => CollisionKind::BallLid,
        }
    }
}

/// The kinds of collision that are counted and logged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionKind {
    BallBall,
    BallSidewall,
    BallEndwall,
    BallBottom,
    BallLid,
}

impl CollisionKind {
    pub const ALL: [CollisionKind; 5] = [
        CollisionKind::BallBall,
        CollisionKind::BallSidewall,
        CollisionKind::BallEndwall,
        CollisionKind::BallBottom,
        CollisionKind::BallLid,
    ];

    /// The name used in summaries, recordings and CSV files.
    pub fn name(self) -> &'static str {
        match self {
            CollisionKind::BallBall => "ball_ball",
            CollisionKind::BallSidewall => "ball_sidewall",
            CollisionKind::BallEndwall => "ball_endwall",
            CollisionKind::BallBottom => "ball_bottom",
            CollisionKind::BallLid => "ball_lid",
        }
    }

    pub fn from_name(name: &str) -> Option<CollisionKind> {
        CollisionKind::ALL.into_iter().find(|k| k.name() == name)
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

/// Which walls exist (the bottom always does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Walls {
    pub ends: bool,
    pub sides: bool,
    pub lid: bool,
}

impl Walls {
    pub fn has(&self, w: WallId) -> bool {
        match w {
            WallId::EndLeft | WallId::EndRight => self.ends,
            WallId::SideFront | WallId::SideBack => self.sides,
            WallId::Bottom => true,
            WallId::Lid => self.lid,
        }
    }
}

/// What the drive moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Drive {
    /// The whole box: bottom, side and end walls and lid (the van Zon et al. cell).
    #[default]
    Box,
    /// The bottom plate only; side walls, end walls and lid stay at rest (the 1998 code's 3-D
    /// layer, Bizon et al. 1998).
    Plate,
}

/// Container geometry and drive, reduced units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Container {
    pub width: f64,
    pub gap: f64,
    pub height: f64,
    pub walls: Walls,
    /// Drive amplitude A (0: static box).
    pub amp: f64,
    /// Drive angular frequency omega (0: static box).
    pub omega: f64,
    pub drive: Drive,
}

impl Container {
    pub fn driven(&self) -> bool {
        self.amp > 0.0 && self.omega > 0.0
    }
    /// Whether wall `w` moves with the drive.
    #[inline]
    pub fn moves(&self, w: WallId) -> bool {
        self.driven() && (w == WallId::Bottom || self.drive == Drive::Box)
    }
    /// Height of the lid when the bottom is at `z_box`.
    #[inline]
    pub fn lid_level(&self, z_box: f64) -> f64 {
        match self.drive {
            Drive::Box => self.height + z_box,
            Drive::Plate => self.height - self.amp,
        }
    }
    /// The range of z that the container's inside ever covers: from the bottom's lowest
    /// position to the lid's highest.
    pub fn z_range(&self) -> (f64, f64) {
        (-self.amp, self.lid_level(self.amp))
    }
    /// Height of the box bottom at phase `omega t`.
    pub fn z_box(&self, phase: f64) -> f64 {
        if self.driven() {
            self.amp * phase.sin()
        } else {
            0.0
        }
    }
    /// Vertical velocity of the box at phase `omega t`.
    pub fn v_box(&self, phase: f64) -> f64 {
        if self.driven() {
            self.amp * self.omega * phase.cos()
        } else {
            0.0
        }
    }
    /// Vertical acceleration of the box at phase `omega t`.
    pub fn a_box(&self, phase: f64) -> f64 {
        if self.driven() {
            -self.amp * self.omega * self.omega * phase.sin()
        } else {
            0.0
        }
    }
}

/// Everything the engine needs to know about a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Radius of the largest sphere (0.5 in reduced units without polydispersity): spheres
    /// get their own radii, at most this; the pair-search grid is sized by it.
    pub max_radius: f64,
    /// How a sphere's mass follows from its radius.
    pub mass_law: MassLaw,
    /// Gravity vector.
    pub gravity: DVec3,
    pub container: Container,
    /// Ball-ball contacts.
    pub ball: Material,
    /// Ball-sidewall, ball-endwall and ball-lid contacts.
    pub wall: Material,
    /// Ball-bottom contacts.
    pub bottom: Material,
    pub tc: TcModel,
    /// Minimum recoil speed off a wall that pushes the ball back (docs/physics.md §3.5).
    pub v_floor: f64,
    /// Run-away guard: maximum events per particle per unit time.
    pub max_event_rate: f64,
    /// Plate root polish tolerance on time.
    pub root_tol: f64,
    /// Put a particle exactly onto the wall after a wall collision (docs/physics.md §4.2).
    pub position_correction: bool,
    /// A ball far above the plate gets the time it enters the plate's band of motion instead
    /// of a plate root (searched then, if its trajectory has not changed before).
    pub plate_band_entry: bool,
    /// Defer each plate root search behind a cheap lower bound until it could be the
    /// particle's next event (same results, fewer searches).
    pub plate_prefilter: bool,
    /// Whether the slip at side and end walls includes the box velocity (physical), or treats
    /// those walls as at rest (the rotating model of the 1998 Bizon et al. code).
    pub moving_wall_slip: bool,
    /// +1, or -1 for the reversed spin coupling of friction at the side walls, end walls and lid
    /// (the 1998 Bizon et al. code's contact vector).
    pub wall_spin_sign: f64,
    /// The same at the bottom.
    pub bottom_spin_sign: f64,
    /// Whether particles collide with each other (false for single-particle scenes).
    pub pairs: bool,
    /// Cells are at least this many diameters wide.
    pub cell_factor: f64,
    /// After a cell crossing, search only the cells it made adjacent and keep the earliest
    /// contact found before with the rest (false: search the whole neighbourhood again).
    pub crossing_new_cells: bool,
    /// The event queue (same events in the same order either way).
    pub event_queue: QueueKind,
    /// Where particles are stored (same results either way).
    pub particle_order: ParticleOrder,
    /// Clock period: the drive period, or a fixed interval for a static box. The clock is kept
    /// in `[0, period]` and rebased every period so that it never loses precision.
    pub period: f64,
}

impl World {
    /// A closed static `width` x `height` x `gap` box with every wall and no gravity, equal
    /// spheres of diameter 1 in elastic smooth contacts (e = 1, mu = 0, beta0 = 0.35), TC off,
    /// no recoil floor, no pairs, a clock period of 1: the bare engine for tests and
    /// hand-built states, which set what they need on top.
    pub fn closed_box(width: f64, gap: f64, height: f64) -> World {
        use crate::physics::model::{Restitution, RestitutionLaw, TcScope, TcTangential, TcWalls};
        let mat = Material {
            restitution: Restitution {
                e_min: 1.0,
                law: RestitutionLaw::Constant,
                v_scale: 1.0,
            },
            mu: 0.0,
            beta0: 0.35,
        };
        World {
            max_radius: 0.5,
            mass_law: MassLaw::Volume,
            gravity: DVec3::ZERO,
            container: Container {
                width,
                gap,
                height,
                walls: Walls {
                    ends: true,
                    sides: true,
                    lid: true,
                },
                amp: 0.0,
                omega: 0.0,
                drive: Drive::Box,
            },
            ball: mat,
            wall: mat,
            bottom: mat,
            tc: TcModel {
                tc: 0.0,
                scope: TcScope::All,
                tangential: TcTangential::Smooth,
                bottom_tangential: TcTangential::Smooth,
                walls: TcWalls::Window,
            },
            v_floor: 0.0,
            max_event_rate: 1e9,
            root_tol: 1e-14,
            position_correction: true,
            plate_prefilter: true,
            plate_band_entry: true,
            moving_wall_slip: true,
            wall_spin_sign: 1.0,
            bottom_spin_sign: 1.0,
            pairs: false,
            cell_factor: 1.0,
            crossing_new_cells: true,
            event_queue: QueueKind::Auto,
            particle_order: ParticleOrder::Auto,
            period: 1.0,
        }
    }

    /// For the engine's unit tests: [`World::closed_box`] with gravity -1 along z.
    #[cfg(test)]
    pub(crate) fn test_box(width: f64, gap: f64, height: f64) -> World {
        World {
            gravity: DVec3::new(0.0, 0.0, -1.0),
            ..World::closed_box(width, gap, height)
        }
    }
}

/// Which queue the engine uses (config key `event_queue`). Both pop the same events in the
/// same order, so the choice changes speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QueueKind {
    /// The calendar from [`CALENDAR_MIN_N`] particles on, the plain heap below.
    #[default]
    Auto,
    Heap,
    Calendar,
}

impl QueueKind {
    /// Whether `n` particles get the calendar.
    pub fn calendar(self, n: usize) -> bool {
        match self {
            QueueKind::Auto => n >= CALENDAR_MIN_N,
            QueueKind::Heap => false,
            QueueKind::Calendar => true,
        }
    }
}

/// The calendar is used from this many particles on: below, the heap is small enough to stay
/// in cache and a calendar only adds work (measured when the calendar was added).
pub const CALENDAR_MIN_N: usize = 4096;

/// Where the engine stores particles (config key `particle_order`): in the order of their
/// cells along a space-filling curve, renewed at every clock rebase, or as given. The results
/// are the same either way (docs/physics.md §4.10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParticleOrder {
    /// Morton order from [`CALENDAR_MIN_N`] particles on (below, everything is in cache).
    #[default]
    Auto,
    Morton,
    /// The initial state's order.
    Fixed,
}

impl ParticleOrder {
    /// Whether `n` particles are renumbered.
    pub fn reorders(self, n: usize) -> bool {
        match self {
            ParticleOrder::Auto => n >= CALENDAR_MIN_N,
            ParticleOrder::Morton => true,
            ParticleOrder::Fixed => false,
        }
    }
}
