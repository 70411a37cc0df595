//! The event-driven engine: particle state with lazy per-particle times, the event loop, the
//! clock that is rebased every period, the energy ledger and the run-away guard
//! (physics.md §3.7-3.8, §4).
//!
//! Owns the simulation state and its evolution. Does no I/O: collisions leave through a
//! [`Sink`], snapshots are copied out on request, and errors are returned, never printed.
//!
//! Scheduling: each particle has exactly one pending event in the queue, the earliest of its next
//! wall contact (cached until its trajectory changes), its next cell crossing and its pair
//! contacts with balls in the neighbouring cells. Predicting a particle replaces its queued
//! event, so the queued one is always its latest; a pair event is valid while the partner's
//! collision count is unchanged. When a partner has collided meanwhile the particle is simply
//! predicted again. A cell crossing leaves the trajectory as it was, so after one only the
//! newly adjacent cells are searched; the earliest contact with the others is the one the last
//! search found (kept per particle), valid while its partner's count is unchanged.

pub mod contact;
pub mod grid;
mod memory;
pub mod queue;
pub mod sink;
pub mod world;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::numeric::CompensatedSum;
use crate::physics::collision::{self, Body};
use crate::predict::plate::{Oscillator, Side};
use crate::predict::{interval_exit, pair_time, quadratic_gap_time};
use contact::WallContact;
use grid::Grid;
use queue::{EventKind, EventQueue};
pub use sink::{CollisionRecord, SimTime, Sink};
pub use world::{CollisionKind, Container, WallId, Walls, World};

/// A particle's stored state; position and velocity are those at its own time `t`.
///
/// Laid out for the pair search: what it reads of every neighbour (position, velocity, own
/// time, collision count) fills the first 64 bytes, one cache line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[repr(C, align(64))]
pub struct Particle {
    pub r: DVec3,
    pub v: DVec3,
    /// The particle's own time (lazy update).
    pub t: f64,
    /// Collision count, for event invalidation.
    pub count: u32,
    /// Angular velocity.
    pub w: DVec3,
    /// Time of its last collision of any kind (TC model).
    pub t_coll: f64,
    cell: [i32; 3],
    /// Set right after a wall collision that put it exactly onto that wall.
    touching: Option<WallId>,
    /// Cached next wall contact (absolute time within the clock, wall, exact). Not exact: the
    /// time the ball enters the plate's band of motion, before which no plate contact is
    /// possible; the exact plate root is searched only then (most trajectories change before).
    own: Option<(f64, WallId, bool)>,
    /// A deferred plate search: no plate contact before this time, and the exact root, not yet
    /// searched, is to be found by `predict` as soon as it could be the particle's next event.
    /// `own` then holds the other walls only.
    #[serde(default)]
    plate_bound: Option<f64>,
    /// Cached next cell crossing (time, axis, direction).
    cross: Option<(f64, u8, i8)>,
    /// Events since the last run-away check.
    recent: u32,
    /// The earliest pair contact its last neighbour search found, for the next cell crossing.
    /// Absent in checkpoints written before it existed: unknown, so the whole neighbourhood
    /// is searched again.
    #[serde(default)]
    pair: PairCache,
}

/// The earliest pair contact found by a particle's last neighbour search: clock time, partner,
/// and the partner's collision count then. A cell crossing does not change the particle's
/// trajectory, so after one only the newly adjacent cells need a search: contacts with the
/// rest of the neighbourhood are what the last search found, and its earliest is kept here. A
/// partner that has collided since makes the cache useless (its next-earliest contact is not
/// kept), and the whole neighbourhood is searched again. Stored in 16 bytes with the partner
/// index as the tag, so that the particle record stays three cache lines; the time stays
/// finite for JSON checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct PairCache {
    t: f64,
    j: u32,
    count: u32,
}

impl PairCache {
    /// Partner index of an unknown cache (a new particle, or an old checkpoint).
    const UNKNOWN: u32 = u32::MAX;
    /// Partner index when the search found no contact.
    const NO_CONTACT: u32 = u32::MAX - 1;

    fn of(found: Option<(f64, u32, u32)>) -> PairCache {
        match found {
            Some((t, j, count)) => PairCache { t, j, count },
            None => PairCache {
                t: 0.0,
                j: Self::NO_CONTACT,
                count: 0,
            },
        }
    }

    /// `None` if unknown, else the contact found (if any).
    fn get(self) -> Option<Option<(f64, u32, u32)>> {
        match self.j {
            Self::UNKNOWN => None,
            Self::NO_CONTACT => Some(None),
            j => Some(Some((self.t, j, self.count))),
        }
    }
}

impl Default for PairCache {
    fn default() -> PairCache {
        PairCache {
            t: 0.0,
            j: Self::UNKNOWN,
            count: 0,
        }
    }
}

const _: () = assert!(std::mem::size_of::<Particle>() == 192);

/// A copy of one particle's state at a common time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParticleState {
    pub r: DVec3,
    pub v: DVec3,
    pub w: DVec3,
}

/// Counters and extremes of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Collisions per kind, indexed by [`CollisionKind::index`].
    pub collisions: [u64; 5],
    pub cell_crossings: u64,
    pub tc_elastic: u64,
    /// Wall collisions whose recoil was raised to the minimum recoil speed.
    pub floor_recoils: u64,
    /// Predicted contacts that were not approaching when processed (zero impulse).
    pub grazing: u64,
    /// Particles predicted again because a partner collided first.
    pub repredictions: u64,
    /// Most negative surface gap seen (0 if none was negative).
    pub min_gap: f64,
    /// Largest position correction applied at a wall.
    pub max_correction: f64,
    /// Largest |gap| at a plate or lid collision: the residual of the plate root search.
    #[serde(default)]
    pub max_plate_residual: f64,
    /// Particles found outside the container.
    pub escapes: u64,
}

impl Stats {
    pub fn total_collisions(&self) -> u64 {
        self.collisions.iter().sum()
    }
    pub fn count(&self, k: CollisionKind) -> u64 {
        self.collisions[k.index()]
    }
}

/// The energy ledger (physics.md §1.5, §5.8): E(t) = E(0) + wall work + collisional changes +
/// energy of position corrections.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    pub initial: f64,
    /// The sums are compensated: over 10^8 collisions plain sums of terms that cancel on
    /// average lose ~1e-8 of the energy to rounding (measured in the soak test).
    pub wall_work: CompensatedSum,
    pub collisional: CompensatedSum,
    pub corrections: CompensatedSum,
    pub max_rel_error: f64,
    pub last_rel_error: f64,
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SimError {
    #[error("invalid initial state: {0}")]
    InitialState(String),
    #[error(
        "run-away event rate at t = {time:.6} (reduced): {rate:.3e} events per particle per unit \
         time exceeds the bound {bound:.3e}; busiest particles (id, events, position): {busiest}"
    )]
    RunAway {
        time: f64,
        rate: f64,
        bound: f64,
        busiest: String,
    },
    #[error(
        "particle {particle} left the container at t = {time:.6} (reduced), position {position}"
    )]
    Escape {
        particle: u32,
        time: f64,
        position: DVec3,
    },
    #[error("particle {particle} has a non-finite state at t = {time:.6} (reduced)")]
    NonFinite { particle: u32, time: f64 },
}

/// "Long ago": the last-collision time of a ball that has not collided (finite, so that
/// checkpoints in JSON keep it; `t - NEVER` exceeds any TC window).
const NEVER: f64 = -1e300;
/// Events between run-away checks (at least; see [`check_every`]).
const CHECK_EVERY: u64 = 1 << 14;
/// A ball more than this above the plate's highest reach gets a band-entry bound instead of an
/// exact plate root.
const PLATE_BAND_MARGIN: f64 = 0.01;
/// How far outside the container a centre may be before it counts as an escape.
const ESCAPE_TOL: f64 = 1e-6;

/// What evolves in a simulation besides its event queue.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Evolving {
    particles: Vec<Particle>,
    grid: Option<Grid>,
    now: f64,
    cycle: u64,
    stats: Stats,
    ledger: Ledger,
    processed: u64,
    check_at: u64,
    check_time: SimTime,
}

/// Everything that evolves in a simulation, for checkpoints: the state and the queued events.
/// Restoring it into a simulation of the same world continues bitwise identically.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EngineState {
    state: Evolving,
    events: Vec<queue::Event>,
    seq: u64,
}

/// Events between run-away checks for `n` particles: a check visits every particle, so at
/// least 16 events per particle pass between two (it cost 3 % of the run at N = 6e4 when it
/// came every 16 384 events).
fn check_every(n: usize) -> u64 {
    CHECK_EVERY.max(16 * n as u64)
}

/// The oscillating plate and lid of a driven box.
fn oscillator(world: &World) -> Option<Oscillator> {
    let c = world.container;
    c.driven().then(|| Oscillator {
        amp: c.amp,
        omega: c.omega,
        g: -world.gravity.z,
        tol: world.root_tol,
    })
}

/// The simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    world: World,
    osc: Option<Oscillator>,
    queue: EventQueue,
    s: Evolving,
}

impl Simulation {
    /// A simulation of `world` with particles in the given initial states (at time 0).
    pub fn new(world: World, initial: &[ParticleState]) -> Result<Simulation, SimError> {
        let c = world.container;
        let osc = oscillator(&world);
        let mut particles = memory::with_capacity(initial.len());
        particles.extend(initial.iter().map(|s| Particle {
            r: s.r,
            v: s.v,
            w: s.w,
            t: 0.0,
            t_coll: NEVER,
            count: 0,
            cell: [0; 3],
            touching: None,
            own: None,
            plate_bound: None,
            cross: None,
            recent: 0,
            pair: PairCache::default(),
        }));
        let grid = if world.pairs && initial.len() > 1 {
            let lo = DVec3::new(0.0, 0.0, -c.amp);
            let hi = DVec3::new(c.width, c.gap, c.height + c.amp);
            Some(Grid::new(
                lo,
                hi,
                world.cell_factor * 2.0 * world.radius,
                initial.len(),
            ))
        } else {
            None
        };
        let queue = EventQueue::new(initial.len(), world.event_queue.calendar(initial.len()));
        let mut sim = Simulation {
            world,
            osc,
            queue,
            s: Evolving {
                particles,
                grid,
                now: 0.0,
                cycle: 0,
                stats: Stats::default(),
                ledger: Ledger::default(),
                processed: 0,
                check_at: check_every(initial.len()),
                check_time: SimTime::ZERO,
            },
        };
        sim.validate_initial()?;
        sim.s.ledger.initial = sim.energy().0;
        for i in 0..sim.s.particles.len() {
            if let Some(g) = &mut sim.s.grid {
                let cell = g.cell_of(sim.s.particles[i].r).ok_or_else(|| {
                    SimError::InitialState(format!(
                        "particle {i} at {} is outside the box",
                        sim.s.particles[i].r
                    ))
                })?;
                g.insert(i as u32, cell);
                sim.s.particles[i].cell = cell;
            }
        }
        sim.check_pair_overlaps()?;
        for i in 0..sim.s.particles.len() {
            sim.refresh_own(i);
            sim.refresh_cross(i);
        }
        for i in 0..sim.s.particles.len() {
            sim.predict(i);
        }
        Ok(sim)
    }

    /// The evolving state, for a checkpoint.
    pub fn save_state(&self) -> EngineState {
        EngineState {
            state: self.s.clone(),
            events: self.queue.events(),
            seq: self.queue.seq(),
        }
    }

    /// A simulation of `world` continuing from a saved state.
    pub fn restore(world: World, saved: EngineState) -> Result<Simulation, SimError> {
        let osc = oscillator(&world);
        let n = saved.state.particles.len();
        let grid_fits = saved.state.grid.as_ref().is_none_or(|g| g.particles() == n);
        if n == 0 || saved.state.grid.is_some() != (world.pairs && n > 1) || !grid_fits {
            return Err(SimError::InitialState(
                "the checkpoint does not match the scene".into(),
            ));
        }
        let mut s = saved.state;
        s.particles = memory::copied(&s.particles);
        let queue =
            EventQueue::from_parts(n, world.event_queue.calendar(n), saved.events, saved.seq);
        Ok(Simulation {
            world,
            osc,
            queue,
            s,
        })
    }

    fn validate_initial(&self) -> Result<(), SimError> {
        let z_box = self.z_box(0.0);
        for (i, p) in self.s.particles.iter().enumerate() {
            if !(p.r.is_finite() && p.v.is_finite() && p.w.is_finite()) {
                return Err(SimError::InitialState(format!(
                    "particle {i} has a non-finite position, velocity or spin"
                )));
            }
            if let Some((w, gap)) = self.worst_wall_gap(p.r, z_box) {
                if gap < -1e-12 {
                    return Err(SimError::InitialState(format!(
                        "particle {i} at {} overlaps the {:?} wall by {:.3e} d",
                        p.r, w, -gap
                    )));
                }
            }
        }
        Ok(())
    }

    /// Pair overlaps in the initial state, through the grid (cells are at least one diameter
    /// wide, so overlapping balls are neighbours): O(N) at any size.
    fn check_pair_overlaps(&self) -> Result<(), SimError> {
        let Some(grid) = &self.s.grid else {
            return Ok(());
        };
        let d2 = (2.0 * self.world.radius).powi(2) * (1.0 - 1e-12);
        for (i, p) in self.s.particles.iter().enumerate() {
            let mut overlap = None;
            grid.for_neighbours(p.cell, |j| {
                let j = j as usize;
                if j > i && overlap.is_none() && (p.r - self.s.particles[j].r).length_squared() < d2
                {
                    overlap = Some(j);
                }
            });
            if let Some(j) = overlap {
                return Err(SimError::InitialState(format!(
                    "particles {i} and {j} overlap"
                )));
            }
        }
        Ok(())
    }

    // ----- accessors -----

    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn stats(&self) -> &Stats {
        &self.s.stats
    }
    pub fn ledger(&self) -> &Ledger {
        &self.s.ledger
    }
    pub fn len(&self) -> usize {
        self.s.particles.len()
    }
    pub fn is_empty(&self) -> bool {
        self.s.particles.is_empty()
    }
    /// The current time.
    pub fn time(&self) -> SimTime {
        SimTime {
            cycle: self.s.cycle,
            tau: self.s.now,
        }
    }
    pub fn queue_len(&self) -> usize {
        self.queue.len()
    }
    /// Phase of the drive at clock time `t` (within the current period).
    #[inline]
    fn phase(&self, t: f64) -> f64 {
        self.world.container.omega * t
    }

    /// State of particle `i` at the current time (a copy; the stored state stays lazy).
    pub fn state(&self, i: usize) -> ParticleState {
        self.state_of(&self.s.particles[i])
    }

    /// States of all particles at the current time (a walk over the particles, without the
    /// index checks of one `state` per particle: the band measurement takes 20 per cycle).
    pub fn snapshot(&self, out: &mut Vec<ParticleState>) {
        out.clear();
        out.extend(self.s.particles.iter().map(|p| self.state_of(p)));
    }

    #[inline]
    fn state_of(&self, p: &Particle) -> ParticleState {
        let (r, v) = self.flight(p, self.s.now);
        ParticleState { r, v, w: p.w }
    }

    #[inline]
    fn flight(&self, p: &Particle, t: f64) -> (DVec3, DVec3) {
        let s = t - p.t;
        let g = self.world.gravity;
        (p.r + p.v * s + 0.5 * g * s * s, p.v + g * s)
    }

    /// Move particle `i`'s stored state to time `t`.
    #[inline]
    fn stream(&mut self, i: usize, t: f64) {
        let p = self.s.particles[i];
        if p.t != t {
            let (r, v) = self.flight(&p, t);
            let q = &mut self.s.particles[i];
            q.r = r;
            q.v = v;
            q.t = t;
            q.touching = None;
        }
    }

    /// Total energy (translation + rotation + potential) at the current time, and its scale
    /// (sum of absolute values) for relative errors.
    pub fn energy(&self) -> (f64, f64) {
        let rad = self.world.radius;
        let g = self.world.gravity;
        let (mut e, mut scale) = (0.0, 0.0);
        for i in 0..self.s.particles.len() {
            let s = self.state(i);
            let k = collision::kinetic_energy(s.v, s.w, rad);
            let pe = -g.dot(s.r);
            e += k + pe;
            scale += k + pe.abs();
        }
        (e, scale)
    }

    // ----- geometry -----

    /// Signed gap between a sphere at `r` and wall `w` when the box is `z_box` above its mean
    /// position (see [`Self::z_box`]).
    fn wall_gap(&self, w: WallId, r: DVec3, z_box: f64) -> f64 {
        let c = &self.world.container;
        let rad = self.world.radius;
        match w {
            WallId::EndLeft => r.x - rad,
            WallId::EndRight => c.width - rad - r.x,
            WallId::SideFront => r.y - rad,
            WallId::SideBack => c.gap - rad - r.y,
            WallId::Bottom => r.z - rad - z_box,
            WallId::Lid => c.height + z_box - rad - r.z,
        }
    }

    /// Height of the box above its mean position at clock time `t`.
    fn z_box(&self, t: f64) -> f64 {
        self.world.container.z_box(self.phase(t))
    }

    /// The most negative gap to any existing wall, the box at `z_box`.
    fn worst_wall_gap(&self, r: DVec3, z_box: f64) -> Option<(WallId, f64)> {
        WallId::ALL
            .into_iter()
            .filter(|w| self.world.container.walls.has(*w))
            .map(|w| (w, self.wall_gap(w, r, z_box)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    // ----- prediction -----

    /// Recompute the cached next wall contact of particle `i` from its stored state; with
    /// `plate_prefilter`, a plate search that a cheap bound shows cannot be the next event yet
    /// is deferred.
    fn refresh_own(&mut self, i: usize) {
        let (own, bound) = self.wall_contacts(i, self.world.plate_prefilter);
        let p = &mut self.s.particles[i];
        p.own = own;
        p.plate_bound = bound;
    }

    /// Search a deferred plate contact of particle `i` now.
    fn resolve_plate(&mut self, i: usize) {
        let (own, _) = self.wall_contacts(i, false);
        let p = &mut self.s.particles[i];
        p.own = own;
        p.plate_bound = None;
    }

    /// The next wall contact of particle `i` from its stored state (absolute time, wall,
    /// exact), and, if `defer` and the plate search was deferred, the bound before which it
    /// cannot touch the plate. Deferring changes nothing else: the contacts found later from
    /// the same stored state are bitwise the same.
    fn wall_contacts(&self, i: usize, defer: bool) -> (Option<(f64, WallId, bool)>, Option<f64>) {
        let p = self.s.particles[i];
        let c = self.world.container;
        let g = self.world.gravity;
        let rad = self.world.radius;
        let mut best: Option<(f64, WallId, bool)> = None;
        let mut deferred = None;
        let mut consider = |s: Option<f64>, w: WallId, exact: bool| {
            if let Some(s) = s {
                if best.is_none_or(|(b, _, _)| s < b) {
                    best = Some((s, w, exact));
                }
            }
        };
        if c.walls.ends {
            consider(
                quadratic_gap_time(p.r.x - rad, p.v.x, g.x),
                WallId::EndLeft,
                true,
            );
            let s = quadratic_gap_time(c.width - rad - p.r.x, -p.v.x, -g.x);
            consider(s, WallId::EndRight, true);
        }
        if c.walls.sides {
            consider(
                quadratic_gap_time(p.r.y - rad, p.v.y, g.y),
                WallId::SideFront,
                true,
            );
            let s = quadratic_gap_time(c.gap - rad - p.r.y, -p.v.y, -g.y);
            consider(s, WallId::SideBack, true);
        }
        let phase = self.phase(p.t);
        match &self.osc {
            Some(osc) => {
                let top = rad + c.amp;
                if self.world.plate_band_entry && p.r.z - top > PLATE_BAND_MARGIN {
                    // Far above the plate's reach: only the time of entering its band; the
                    // exact root is searched then, if the trajectory has not changed before.
                    let level = top + 0.5 * PLATE_BAND_MARGIN;
                    consider(
                        quadratic_gap_time(p.r.z - level, p.v.z, g.z),
                        WallId::Bottom,
                        false,
                    );
                } else {
                    let touching = p.touching == Some(WallId::Bottom);
                    let bound = if defer {
                        osc.plate_contact_bound(rad, p.r.z, p.v.z, phase, touching)
                    } else {
                        0.0
                    };
                    if bound > 0.0 {
                        deferred = Some(p.t + bound);
                    } else {
                        let s = osc.first_contact(Side::Plate, rad, p.r.z, p.v.z, phase, touching);
                        consider(s, WallId::Bottom, true);
                    }
                }
                if c.walls.lid {
                    let touching = p.touching == Some(WallId::Lid);
                    let level = c.height - rad;
                    let s = osc.first_contact(Side::Lid, level, p.r.z, p.v.z, phase, touching);
                    consider(s, WallId::Lid, true);
                }
            }
            None => {
                consider(
                    quadratic_gap_time(p.r.z - rad, p.v.z, g.z),
                    WallId::Bottom,
                    true,
                );
                if c.walls.lid {
                    let s = quadratic_gap_time(c.height - rad - p.r.z, -p.v.z, -g.z);
                    consider(s, WallId::Lid, true);
                }
            }
        }
        (best.map(|(s, w, exact)| (p.t + s, w, exact)), deferred)
    }

    /// Recompute the cached next cell crossing of particle `i`, from its state now.
    fn refresh_cross(&mut self, i: usize) {
        let Some(grid) = &self.s.grid else { return };
        let p = &self.s.particles[i];
        let (r, v) = self.flight(p, self.s.now);
        let g = self.world.gravity;
        let mut best: Option<(f64, u8, i8)> = None;
        for axis in 0..3 {
            if grid.n[axis] < 2 {
                continue;
            }
            let (lo, hi) = grid.bounds(p.cell, axis);
            if let Some((s, dir)) = interval_exit(r[axis], v[axis], g[axis], lo, hi) {
                if best.is_none_or(|(b, _, _)| s < b) {
                    best = Some((s, axis as u8, dir));
                }
            }
        }
        let now = self.s.now;
        self.s.particles[i].cross = best.map(|(s, a, d)| (now + s, a, d));
    }

    /// Push particle `i`'s earliest event (pairs in the neighbourhood, wall, cell crossing).
    /// Ties go to the wall, then the cell crossing, then the first pair found.
    fn predict(&mut self, i: usize) {
        self.predict_after(i, None);
    }

    /// [`Self::predict`], after particle `i` crossed into its cell along `entered` (axis,
    /// direction) without changing its trajectory: with `crossing_new_cells`, only the cells
    /// the crossing made adjacent are searched, and the earliest contact with the others is
    /// the cached one (if its partner has not collided since; else all are searched).
    fn predict_after(&mut self, i: usize, entered: Option<(usize, i8)>) {
        let p = self.s.particles[i];
        let mut best_t = f64::INFINITY;
        let mut best = None;
        if let Some((t, axis, dir)) = p.cross {
            best_t = t;
            best = Some(EventKind::Cell { axis, dir });
        }
        if let Some(grid) = &self.s.grid {
            let particles = &self.s.particles;
            let cached = entered
                .filter(|_| self.world.crossing_new_cells)
                .and_then(|_| p.pair.get())
                .filter(|c| {
                    c.is_none_or(|(_, j, count)| {
                        particles.get(j as usize).is_some_and(|q| q.count == count)
                    })
                });
            let mut found = cached.flatten();
            let now = self.s.now;
            let (ri, vi) = self.flight(&p, now);
            let sigma = 2.0 * self.world.radius;
            let test = |j: u32| {
                if j as usize == i {
                    return;
                }
                let q = &particles[j as usize];
                let (rj, vj) = self.flight(q, now);
                if let Some(s) = pair_time(ri - rj, vi - vj, sigma) {
                    let t = now + s;
                    if found.is_none_or(|(b, _, _)| t < b) {
                        found = Some((t, j, q.count));
                    }
                }
            };
            match (entered, cached) {
                (Some((axis, dir)), Some(_)) => grid.for_entered(p.cell, axis, dir, test),
                _ => grid.for_neighbours(p.cell, test),
            }
            self.s.particles[i].pair = PairCache::of(found);
            if let Some((t, j, count_j)) = found {
                if t < best_t {
                    best_t = t;
                    best = Some(EventKind::Pair { j, count_j });
                }
            }
        }
        let mut own = p.own;
        if let Some(bound) = p.plate_bound {
            if bound <= best_t.min(own.map_or(f64::INFINITY, |o| o.0)) {
                self.resolve_plate(i);
                own = self.s.particles[i].own;
            }
        }
        if let Some((t, w, exact)) = own {
            if t <= best_t {
                best_t = t;
                best = Some(if exact {
                    EventKind::Wall(w)
                } else {
                    EventKind::Recheck
                });
            }
        }
        match best {
            Some(kind) => self.queue.push(best_t, i as u32, kind),
            None => self.queue.remove(i as u32),
        }
    }

    // ----- the event loop -----

    /// Process every event up to `target` and set the clock to it. Rebases the clock at each
    /// period boundary on the way.
    pub fn advance<S: Sink + ?Sized>(
        &mut self,
        target: SimTime,
        sink: &mut S,
    ) -> Result<(), SimError> {
        while self.s.cycle < target.cycle {
            self.advance_within(self.world.period, sink)?;
            self.rebase();
        }
        self.advance_within(target.tau.max(self.s.now), sink)
    }

    /// Shift the clock back by one period (physics.md §4.6).
    fn rebase(&mut self) {
        // Deferred plate searches are done before the shift, from the same clock values as
        // when they were deferred, so that deferring never changes a result.
        for i in 0..self.s.particles.len() {
            if self.s.particles[i].plate_bound.is_some() {
                self.resolve_plate(i);
            }
        }
        let dt = self.world.period;
        self.s.now -= dt;
        for p in &mut self.s.particles {
            p.t -= dt;
            p.t_coll -= dt;
            if let Some(o) = &mut p.own {
                o.0 -= dt;
            }
            if let Some(c) = &mut p.cross {
                c.0 -= dt;
            }
            if let Some(Some(_)) = p.pair.get() {
                p.pair.t -= dt;
            }
        }
        self.queue.shift(dt);
        self.s.cycle += 1;
    }

    fn advance_within<S: Sink + ?Sized>(
        &mut self,
        t_end: f64,
        sink: &mut S,
    ) -> Result<(), SimError> {
        // The event stays queued: every branch below sets or removes particle i's next event
        // (an error ends the run).
        while let Some(ev) = self.queue.first() {
            if ev.time > t_end {
                break;
            }
            let i = ev.i as usize;
            self.prefetch_next();
            debug_assert!(
                ev.time >= self.s.now - 1e-9,
                "event in the past: {} < {}",
                ev.time,
                self.s.now
            );
            self.s.now = ev.time.max(self.s.now);
            match ev.kind {
                EventKind::Pair { j, count_j } => {
                    if self.s.particles[j as usize].count != count_j {
                        self.s.stats.repredictions += 1;
                        self.predict(i);
                        continue;
                    }
                    self.pair_collision(i, j as usize, sink)?;
                }
                EventKind::Wall(w) => self.wall_collision(i, w, sink)?,
                EventKind::Recheck => {
                    self.stream(i, self.s.now);
                    self.refresh_own(i);
                    self.predict(i);
                    continue;
                }
                EventKind::Cell { axis, dir } => self.cell_crossing(i, axis as usize, dir)?,
            }
            self.s.processed += 1;
            self.s.particles[i].recent += 1;
            if self.s.processed >= self.s.check_at {
                self.check_rate()?;
            }
        }
        self.s.now = t_end;
        Ok(())
    }

    /// Start loading the particles of the two runners-up in the queue, one of which is usually
    /// next, while the first event is processed, and (with the calendar) move its lookahead
    /// one node along the next bucket's list and load that node's particle, due a few events
    /// later. At large N those loads miss every cache and cost more than the event's
    /// arithmetic; results do not change. (The runners-up's partners too: no measurable gain;
    /// six runners-up instead of two: none either.)
    #[inline]
    fn prefetch_next(&mut self) {
        let ahead = self.queue.lookahead();
        let runners_up = self.queue.runners_up().iter().map(|ev| ev.i);
        for i in runners_up.chain(ahead) {
            if let Some(p) = self.s.particles.get(i as usize) {
                queue::prefetch(p);
                queue::prefetch(&p.w);
            }
        }
    }

    fn check_rate(&mut self) -> Result<(), SimError> {
        let period = self.world.period;
        let dt = self.time().absolute(period) - self.s.check_time.absolute(period);
        let every = check_every(self.s.particles.len());
        let events = self.s.processed - (self.s.check_at - every);
        let rate = events as f64 / (self.s.particles.len() as f64 * dt);
        if rate > self.world.max_event_rate {
            let mut busy: Vec<(usize, u32)> = self
                .s
                .particles
                .iter()
                .map(|p| p.recent)
                .enumerate()
                .collect();
            busy.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            let busiest = busy
                .iter()
                .take(3)
                .map(|&(i, n)| format!("({i}, {n}, {:.6})", self.state(i).r))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(SimError::RunAway {
                time: self.time().absolute(period),
                rate,
                bound: self.world.max_event_rate,
                busiest,
            });
        }
        for p in &mut self.s.particles {
            p.recent = 0;
        }
        self.s.check_time = self.time();
        self.s.check_at = self.s.processed + every;
        Ok(())
    }

    fn pair_collision<S: Sink + ?Sized>(
        &mut self,
        i: usize,
        j: usize,
        sink: &mut S,
    ) -> Result<(), SimError> {
        let t = self.s.now;
        self.stream(i, t);
        self.stream(j, t);
        let rad = self.world.radius;
        let (pi, pj) = (self.s.particles[i], self.s.particles[j]);
        let dr = pi.r - pj.r;
        let dist = dr.length();
        self.s.stats.min_gap = self.s.stats.min_gap.min(dist - 2.0 * rad);
        let n = dr / dist;
        let (a, b, out, tc) = contact::pair_contact(
            &self.world,
            Body { v: pi.v, w: pi.w },
            Body { v: pj.v, w: pj.w },
            n,
            t,
            pi.t_coll.max(pj.t_coll),
        );
        match out {
            Some(o) => {
                if !(a.v.is_finite() && b.v.is_finite() && a.w.is_finite() && b.w.is_finite()) {
                    return Err(SimError::NonFinite {
                        particle: i as u32,
                        time: self.time().absolute(self.world.period),
                    });
                }
                self.s.ledger.collisional.add(o.d_energy);
                self.s.stats.collisions[CollisionKind::BallBall.index()] += 1;
                if tc {
                    self.s.stats.tc_elastic += 1;
                }
                for (k, body) in [(i, a), (j, b)] {
                    let p = &mut self.s.particles[k];
                    p.v = body.v;
                    p.w = body.w;
                    p.t_coll = t;
                    p.count = p.count.wrapping_add(1);
                }
                sink.collision(&CollisionRecord {
                    time: self.time(),
                    kind: CollisionKind::BallBall,
                    i: i as u32,
                    j: Some(j as u32),
                    wall: None,
                    point: pj.r + n * rad,
                    vn: o.vn,
                    e: o.e,
                    beta: o.beta,
                    tc,
                    v_i: a.v,
                    w_i: a.w,
                });
                for k in [i, j] {
                    self.refresh_own(k);
                    self.refresh_cross(k);
                }
                self.predict(i);
                self.predict(j);
            }
            None => {
                self.s.stats.grazing += 1;
                self.predict(i);
            }
        }
        Ok(())
    }

    fn wall_collision<S: Sink + ?Sized>(
        &mut self,
        i: usize,
        w: WallId,
        sink: &mut S,
    ) -> Result<(), SimError> {
        let t = self.s.now;
        self.stream(i, t);
        let world = &self.world;
        let c = world.container;
        let rad = world.radius;
        let n = w.normal();
        let phase = self.phase(t);
        // The bottom and the lid move with the box along their normal; the others across it.
        let side_or_end = !matches!(w, WallId::Bottom | WallId::Lid);
        let z_box = if side_or_end { 0.0 } else { c.z_box(phase) };
        let gap = self.wall_gap(w, self.s.particles[i].r, z_box);
        self.s.stats.min_gap = self.s.stats.min_gap.min(gap);
        if !side_or_end {
            self.s.stats.max_plate_residual = self.s.stats.max_plate_residual.max(gap.abs());
        }
        let p = self.s.particles[i];
        let mut r = p.r;
        if world.position_correction {
            r -= gap * n;
            self.s.stats.max_correction = self.s.stats.max_correction.max(gap.abs());
            self.s.ledger.corrections.add(gap * world.gravity.dot(n));
        }
        let WallContact {
            body: a,
            outcome: out,
            tc,
            floored,
            wall_v,
        } = contact::wall_contact(world, w, Body { v: p.v, w: p.w }, phase, t, p.t_coll);
        let q = &mut self.s.particles[i];
        q.r = r;
        match out {
            Some(o) => {
                if !(a.v.is_finite() && a.w.is_finite()) {
                    return Err(SimError::NonFinite {
                        particle: i as u32,
                        time: self.time().absolute(self.world.period),
                    });
                }
                self.s.ledger.collisional.add(o.d_energy);
                self.s.ledger.wall_work.add(wall_v.dot(a.v - p.v));
                let kind = w.kind();
                self.s.stats.collisions[kind.index()] += 1;
                if tc {
                    self.s.stats.tc_elastic += 1;
                }
                if floored {
                    self.s.stats.floor_recoils += 1;
                }
                q.v = a.v;
                q.w = a.w;
                q.t_coll = t;
                q.count = q.count.wrapping_add(1);
                q.touching = if self.world.position_correction {
                    Some(w)
                } else {
                    None
                };
                sink.collision(&CollisionRecord {
                    time: self.time(),
                    kind,
                    i: i as u32,
                    j: None,
                    wall: Some(w),
                    point: r - rad * n,
                    vn: o.vn,
                    e: o.e,
                    beta: o.beta,
                    tc,
                    v_i: a.v,
                    w_i: a.w,
                });
            }
            None => {
                self.s.stats.grazing += 1;
                q.touching = None;
            }
        }
        self.refresh_own(i);
        self.refresh_cross(i);
        self.predict(i);
        Ok(())
    }

    fn cell_crossing(&mut self, i: usize, axis: usize, dir: i8) -> Result<(), SimError> {
        let Some(grid) = &mut self.s.grid else {
            return Ok(());
        };
        let old = self.s.particles[i].cell;
        let mut new = old;
        new[axis] += dir as i32;
        if !grid.contains(new) {
            self.s.stats.escapes += 1;
            let r = self.state(i).r;
            return Err(SimError::Escape {
                particle: i as u32,
                time: self.time().absolute(self.world.period),
                position: r,
            });
        }
        grid.remove(i as u32, old);
        grid.insert(i as u32, new);
        self.s.particles[i].cell = new;
        self.s.stats.cell_crossings += 1;
        self.refresh_cross(i);
        self.predict_after(i, Some((axis, dir)));
        Ok(())
    }

    // ----- checks -----

    /// Check the energy ledger, escapes and overlaps at the current time. Updates the ledger's
    /// error and the stats; returns an error if a particle is outside the container.
    pub fn audit(&mut self) -> Result<(), SimError> {
        let (e, scale) = self.energy();
        let l = &mut self.s.ledger;
        let predicted =
            l.initial + l.wall_work.value() + l.collisional.value() + l.corrections.value();
        let err = (e - predicted).abs() / scale.max(f64::MIN_POSITIVE);
        l.last_rel_error = err;
        l.max_rel_error = l.max_rel_error.max(err);
        let rad = self.world.radius;
        let mut first_escape = None;
        let z_box = self.z_box(self.s.now);
        for i in 0..self.s.particles.len() {
            let s = self.state(i);
            if let Some((_, gap)) = self.worst_wall_gap(s.r, z_box) {
                self.s.stats.min_gap = self.s.stats.min_gap.min(gap);
                if gap < -ESCAPE_TOL {
                    self.s.stats.escapes += 1;
                    first_escape.get_or_insert((i, s.r));
                }
            }
            if let Some(grid) = &self.s.grid {
                let mut worst = 0.0f64;
                grid.for_neighbours(self.s.particles[i].cell, |j| {
                    if (j as usize) > i {
                        let rj = self.state(j as usize).r;
                        worst = worst.min((s.r - rj).length() - 2.0 * rad);
                    }
                });
                self.s.stats.min_gap = self.s.stats.min_gap.min(worst);
            }
        }
        match first_escape {
            Some((i, r)) => Err(SimError::Escape {
                particle: i as u32,
                time: self.time().absolute(self.world.period),
                position: r,
            }),
            None => Ok(()),
        }
    }
}
