//! The event-driven engine: particle state with lazy per-particle times, the event loop, the
//! clock that is rebased every period, the energy ledger and the run-away guard
//! (docs/physics.md §3.7-3.8, §4).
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

mod caches;
mod clock;
pub mod contact;
mod events;
pub mod grid;
pub mod ledger;
mod memory;
mod order;
pub mod particle;
pub mod queue;
mod saved;
pub mod sink;
pub mod world;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use glam::DVec3;

use crate::physics::collision::{self, Sphere};
use crate::predict::plate::Oscillator;
use grid::Grid;
pub use ledger::{Ledger, Stats};
pub use particle::ParticleState;
use particle::{Cold, Hot};
use queue::{EventKind, EventQueue};
pub use saved::EngineState;
pub use sink::{CollisionRecord, SimTime, Sink};
pub use world::{CollisionKind, Container, Drive, ParticleOrder, QueueKind, WallId, Walls, World};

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
    /// The stop flag was set ([`Simulation::stop_on`]): the simulation stopped between two
    /// events, consistent, at `time`.
    #[error("stopped at t = {time:.6} (reduced)")]
    Stopped { time: f64 },
    /// A checkpoint's state that the engine cannot continue (damaged, edited, or of another
    /// scene), and what is wrong with it.
    #[error("the checkpoint's state cannot be continued: {0}")]
    Checkpoint(String),
}

/// "Long ago": the last-collision time of a ball that has not collided (finite, so that
/// checkpoints in JSON keep it; `t - NEVER` exceeds any TC window).
const NEVER: f64 = -1e300;
/// The empty cell grid of `n` particles in `world`, or `None` where the world has no pair
/// collisions or a single ball.
fn cell_grid(world: &World, n: usize) -> Option<Grid> {
    let (lo, hi, min_size) = grid_span(world, n)?;
    Some(Grid::new(lo, hi, min_size, n))
}

/// Where [`cell_grid`] puts its cells, without making it.
fn cell_geometry(world: &World, n: usize) -> Option<grid::Geometry> {
    let (lo, hi, min_size) = grid_span(world, n)?;
    Some(grid::Geometry::new(lo, hi, min_size))
}

/// The box the grid of `n` particles in `world` spans and its least cell size, if it has one.
fn grid_span(world: &World, n: usize) -> Option<(DVec3, DVec3, f64)> {
    if !(world.pairs && n > 1) {
        return None;
    }
    let c = world.container;
    let (z_lo, z_hi) = c.z_range();
    let lo = DVec3::new(0.0, 0.0, z_lo);
    let hi = DVec3::new(c.width, c.gap, z_hi);
    Some((lo, hi, world.cell_factor * 2.0 * world.max_radius))
}

/// Events between run-away checks (at least; see [`check_every`]).
const CHECK_EVERY: u64 = 1 << 14;
/// A ball more than this above the plate's highest reach gets a band-entry bound instead of an
/// exact plate root.
const PLATE_BAND_MARGIN: f64 = 0.01;
/// How far outside the container a centre may be before it counts as an escape.
const ESCAPE_TOL: f64 = 1e-6;

/// What evolves in a simulation besides its event queue. A particle's state is in two arrays
/// of one slot each: what pair searches read (`hot`) and the rest (`cold`).
#[derive(Debug, Clone)]
struct Evolving {
    hot: Vec<Hot>,
    cold: Vec<Cold>,
    grid: Option<Grid>,
    now: f64,
    cycle: u64,
    stats: Stats,
    ledger: Ledger,
    processed: u64,
    check_at: u64,
    check_time: SimTime,
    /// The particle in each slot (slot -> the index the world knows it by); particles are
    /// stored in space-filling-curve order of their cells (docs/physics.md §4.10).
    ids: Vec<u32>,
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

/// The simulation. Particles are known outside by their index in the initial state; inside
/// they live in slots that follow space (`Evolving::ids`, `slots`).
#[derive(Debug, Clone)]
pub struct Simulation {
    world: World,
    osc: Option<Oscillator>,
    queue: EventQueue,
    evolving: Evolving,
    /// Each particle's slot (index -> slot), the inverse of `evolving.ids`.
    slots: Vec<u32>,
    /// Checked between events (at the run-away checks): set, the simulation stops.
    stop: Option<Arc<AtomicBool>>,
}

impl Simulation {
    /// A simulation of `world` with equal spheres of radius `world.max_radius` in the given
    /// initial states (at time 0).
    pub fn new(world: World, initial: &[ParticleState]) -> Result<Simulation, SimError> {
        let radii = vec![world.max_radius; initial.len()];
        Simulation::with_radii(world, initial, &radii)
    }

    /// A simulation of `world` with spheres of the given radii (each positive, at most
    /// `world.max_radius`, and an f32 value: the engine stores radii as f32) in the given
    /// initial states (at time 0).
    pub fn with_radii(
        world: World,
        initial: &[ParticleState],
        radii: &[f64],
    ) -> Result<Simulation, SimError> {
        if radii.len() != initial.len() {
            return Err(SimError::InitialState(format!(
                "{} radii for {} particles",
                radii.len(),
                initial.len()
            )));
        }
        if let Some((i, r)) = radii.iter().enumerate().find(|(_, &r)| {
            !(r.is_finite() && r > 0.0 && r <= world.max_radius && f64::from(r as f32) == r)
        }) {
            return Err(SimError::InitialState(format!(
                "particle {i} has radius {r}: radii must be in (0, {}] and f32 values",
                world.max_radius
            )));
        }
        let osc = oscillator(&world);
        let mut hot = memory::with_capacity(initial.len());
        let mut cold = memory::with_capacity(initial.len());
        for (s, &r) in initial.iter().zip(radii) {
            let (h, c) = particle::at_rest_in_time(s, r as f32, NEVER);
            hot.push(h);
            cold.push(c);
        }
        let grid = cell_grid(&world, initial.len());
        let queue = EventQueue::new(initial.len(), world.event_queue.calendar(initial.len()));
        let identity: Vec<u32> = (0..initial.len() as u32).collect();
        let mut sim = Simulation {
            world,
            osc,
            queue,
            stop: None,
            slots: identity.clone(),
            evolving: Evolving {
                ids: identity,
                hot,
                cold,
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
        sim.evolving.ledger.initial = sim.energy().0;
        let n = sim.len();
        for i in 0..n {
            if let Some(g) = &mut sim.evolving.grid {
                let r = sim.evolving.hot[i].r;
                let cell = g.cell_of(r).ok_or_else(|| {
                    SimError::InitialState(format!("particle {i} at {r} is outside the box"))
                })?;
                g.insert(i as u32, cell);
                sim.evolving.cold[i].cell = cell;
            }
        }
        sim.check_pair_overlaps()?;
        for i in 0..n {
            sim.refresh_own(i);
            sim.refresh_cross(i);
        }
        for i in 0..n {
            sim.predict(i);
        }
        Ok(sim)
    }

    fn validate_initial(&self) -> Result<(), SimError> {
        let z_box = self.z_box(0.0);
        for (i, (p, c)) in self
            .evolving
            .hot
            .iter()
            .zip(&self.evolving.cold)
            .enumerate()
        {
            if !(p.r.is_finite() && p.v.is_finite() && c.w.is_finite()) {
                return Err(SimError::InitialState(format!(
                    "particle {i} has a non-finite position, velocity or spin"
                )));
            }
            if let Some((w, gap)) = self.worst_wall_gap(p.r, p.radius.into(), z_box) {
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

    /// Pair overlaps in the initial state, through the grid (cells are at least the largest
    /// diameter wide, so overlapping balls are neighbours): O(N) at any size.
    fn check_pair_overlaps(&self) -> Result<(), SimError> {
        let Some(grid) = &self.evolving.grid else {
            return Ok(());
        };
        let hot = &self.evolving.hot;
        for (i, p) in hot.iter().enumerate() {
            let mut overlap = None;
            grid.for_neighbours(self.evolving.cold[i].cell, |j| {
                let j = j as usize;
                let q = &hot[j];
                let d2 = (f64::from(p.radius) + f64::from(q.radius)).powi(2) * (1.0 - 1e-12);
                if j > i && overlap.is_none() && (p.r - q.r).length_squared() < d2 {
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

    /// Stop at the first run-away check (at least every 16 384 events) after `flag` is set,
    /// with [`SimError::Stopped`]: a run that spends a long time between two observations
    /// still answers an interrupt within seconds.
    pub fn stop_on(&mut self, flag: Arc<AtomicBool>) {
        self.stop = Some(flag);
    }

    // ----- accessors -----

    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn stats(&self) -> &Stats {
        &self.evolving.stats
    }
    pub fn ledger(&self) -> &Ledger {
        &self.evolving.ledger
    }
    pub fn len(&self) -> usize {
        self.evolving.hot.len()
    }
    pub fn is_empty(&self) -> bool {
        self.evolving.hot.is_empty()
    }
    /// The current time.
    pub fn time(&self) -> SimTime {
        SimTime {
            cycle: self.evolving.cycle,
            tau: self.evolving.now,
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

    /// The slot of particle `i`.
    #[inline]
    fn slot(&self, i: usize) -> usize {
        self.slots[i] as usize
    }

    /// State of particle `i` at the current time (a copy; the stored state stays lazy).
    pub fn state(&self, i: usize) -> ParticleState {
        self.state_of(self.slot(i))
    }

    /// Radius of particle `i`.
    pub fn radius(&self, i: usize) -> f64 {
        self.evolving.hot[self.slot(i)].radius.into()
    }

    /// The radii of all particles, in order.
    pub fn radii(&self) -> Vec<f64> {
        (0..self.len()).map(|i| self.radius(i)).collect()
    }

    /// Size and mass of a particle.
    #[inline]
    fn sphere(&self, p: &Hot) -> Sphere {
        let radius = f64::from(p.radius);
        Sphere {
            radius,
            mass: self.world.mass_law.mass(radius),
        }
    }

    /// States of all particles at the current time (a walk over the particles, without the
    /// index checks of one `state` per particle: the band measurement takes 20 per cycle).
    pub fn snapshot(&self, out: &mut Vec<ParticleState>) {
        out.clear();
        out.extend((0..self.len()).map(|i| self.state_of(self.slot(i))));
    }

    /// The state of the particle in `slot` at the current time.
    #[inline]
    fn state_of(&self, slot: usize) -> ParticleState {
        let (r, v) = self.flight(&self.evolving.hot[slot], self.evolving.now);
        ParticleState {
            r,
            v,
            w: self.evolving.cold[slot].w,
        }
    }

    #[inline]
    fn flight(&self, p: &Hot, t: f64) -> (DVec3, DVec3) {
        p.flight(t, self.world.gravity)
    }

    /// Move the stored state of the particle in slot `i` to time `t`.
    #[inline]
    fn stream(&mut self, i: usize, t: f64) {
        let p = self.evolving.hot[i];
        if p.t != t {
            let (r, v) = self.flight(&p, t);
            let q = &mut self.evolving.hot[i];
            q.r = r;
            q.v = v;
            q.t = t;
            self.evolving.cold[i].touching = None;
        }
    }

    /// Total energy (translation + rotation + potential) at the current time, and its scale
    /// (sum of absolute values) for relative errors.
    pub fn energy(&self) -> (f64, f64) {
        let g = self.world.gravity;
        let (mut e, mut scale) = (0.0, 0.0);
        // In index order, so that the sums do not depend on where particles are stored.
        for i in 0..self.len() {
            let slot = self.slot(i);
            let s = self.state_of(slot);
            let sphere = self.sphere(&self.evolving.hot[slot]);
            let k = collision::kinetic_energy(s.v, s.w, sphere);
            let pe = -sphere.mass * g.dot(s.r);
            e += k + pe;
            scale += k + pe.abs();
        }
        (e, scale)
    }

    // ----- geometry -----

    /// Signed gap between a sphere of radius `rad` at `r` and wall `w` when the bottom is
    /// `z_box` above its mean position (see [`Self::z_box`]).
    fn wall_gap(&self, w: WallId, r: DVec3, rad: f64, z_box: f64) -> f64 {
        let c = &self.world.container;
        match w {
            WallId::EndLeft => r.x - rad,
            WallId::EndRight => c.width - rad - r.x,
            WallId::SideFront => r.y - rad,
            WallId::SideBack => c.gap - rad - r.y,
            WallId::Bottom => r.z - rad - z_box,
            WallId::Lid => c.lid_level(z_box) - rad - r.z,
        }
    }

    /// Height of the box above its mean position at clock time `t`.
    fn z_box(&self, t: f64) -> f64 {
        self.world.container.z_box(self.phase(t))
    }

    /// The most negative gap of a sphere of radius `rad` at `r` to any existing wall, the
    /// bottom at `z_box`.
    fn worst_wall_gap(&self, r: DVec3, rad: f64, z_box: f64) -> Option<(WallId, f64)> {
        WallId::ALL
            .into_iter()
            .filter(|w| self.world.container.walls.has(*w))
            .map(|w| (w, self.wall_gap(w, r, rad, z_box)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    // ----- the event loop -----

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
                ev.time >= self.evolving.now - 1e-9,
                "event in the past: {} < {}",
                ev.time,
                self.evolving.now
            );
            self.evolving.now = ev.time.max(self.evolving.now);
            match ev.kind {
                EventKind::Pair { j, count_j } => {
                    if self.evolving.hot[j as usize].count != count_j {
                        self.evolving.stats.repredictions += 1;
                        self.predict(i);
                        continue;
                    }
                    self.pair_collision(i, j as usize, sink)?;
                }
                EventKind::Wall(w) => self.wall_collision(i, w, sink)?,
                EventKind::Recheck => {
                    self.stream(i, self.evolving.now);
                    self.refresh_own(i);
                    self.predict(i);
                    continue;
                }
                EventKind::Cell { axis, dir } => self.cell_crossing(i, axis as usize, dir)?,
            }
            self.evolving.processed += 1;
            self.evolving.cold[i].recent += 1;
            if self.evolving.processed >= self.evolving.check_at {
                self.check_rate()?;
                if self
                    .stop
                    .as_ref()
                    .is_some_and(|f| f.load(Ordering::Relaxed))
                {
                    return Err(SimError::Stopped {
                        time: self.time().absolute(self.world.period),
                    });
                }
            }
        }
        self.evolving.now = t_end;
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
            if let (Some(h), Some(c)) = (
                self.evolving.hot.get(i as usize),
                self.evolving.cold.get(i as usize),
            ) {
                queue::prefetch(h);
                queue::prefetch(c);
            }
        }
    }

    fn check_rate(&mut self) -> Result<(), SimError> {
        let period = self.world.period;
        let dt = self.time().absolute(period) - self.evolving.check_time.absolute(period);
        let every = check_every(self.len());
        let events = self.evolving.processed - (self.evolving.check_at - every);
        let rate = events as f64 / (self.len() as f64 * dt);
        if rate > self.world.max_event_rate {
            let mut busy: Vec<(usize, u32)> = (0..self.len())
                .map(|i| (i, self.evolving.cold[self.slot(i)].recent))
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
        for c in &mut self.evolving.cold {
            c.recent = 0;
        }
        self.evolving.check_time = self.time();
        self.evolving.check_at = self.evolving.processed + every;
        Ok(())
    }

    // ----- checks -----

    /// Check the energy ledger, escapes and overlaps at the current time. Updates the ledger's
    /// error and the stats; returns an error if a particle is outside the container.
    pub fn audit(&mut self) -> Result<(), SimError> {
        let (e, scale) = self.energy();
        self.evolving.ledger.audit(e, scale);
        let mut first_escape = None;
        let z_box = self.z_box(self.evolving.now);
        for i in 0..self.len() {
            let s = self.state(i);
            let rad = self.radius(i);
            if let Some((_, gap)) = self.worst_wall_gap(s.r, rad, z_box) {
                self.evolving.stats.min_gap = self.evolving.stats.min_gap.min(gap);
                if gap < -ESCAPE_TOL {
                    self.evolving.stats.escapes += 1;
                    first_escape.get_or_insert((i, s.r));
                }
            }
            if let Some(grid) = &self.evolving.grid {
                let mut worst = 0.0f64;
                let slot = self.slots[i];
                grid.for_neighbours(self.evolving.cold[slot as usize].cell, |j| {
                    if j > slot {
                        let q = &self.evolving.hot[j as usize];
                        let contact = rad + f64::from(q.radius);
                        worst = worst.min((s.r - self.state_of(j as usize).r).length() - contact);
                    }
                });
                self.evolving.stats.min_gap = self.evolving.stats.min_gap.min(worst);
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
