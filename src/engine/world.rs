//! The engine's view of a scene in reduced units (length d, mass m, time sqrt(d/g)): container
//! geometry and drive, gravity, materials, TC and the numerical knobs. Built and validated by
//! `config`; the engine only reads it.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::physics::model::{Material, TcModel};

/// One wall of the container. The box spans `0 <= x <= width`, `0 <= y <= gap`, and
/// `z_box(t) <= z <= z_box(t) + height` with `z_box(t) = A sin(omega t)`.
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
}

impl Container {
    pub fn driven(&self) -> bool {
        self.amp > 0.0 && self.omega > 0.0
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
    /// Sphere radius (0.5 in reduced units).
    pub radius: f64,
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
    /// Clock period: the drive period, or a fixed interval for a static box. The clock is kept
    /// in `[0, period]` and rebased every period so that it never loses precision.
    pub period: f64,
}

#[cfg(test)]
impl World {
    /// For the engine's unit tests: a static `width` x `gap` x `height` box with every wall,
    /// elastic smooth contacts, gravity -1 along z, no TC, no pairs, a clock period of 1.
    pub(crate) fn test_box(width: f64, gap: f64, height: f64) -> World {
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
            radius: 0.5,
            gravity: DVec3::new(0.0, 0.0, -1.0),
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
            period: 1.0,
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
/// in cache and a calendar only adds work (measured in issue 6).
pub const CALENDAR_MIN_N: usize = 4096;
