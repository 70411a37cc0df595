//! Checkpoints of the engine: [`EngineState`], everything that evolves (one record per
//! particle, the grid, the clock, counters and ledger, the particle order, the queued events),
//! and the restoration that continues bitwise identically, after checking that the state is one
//! the engine can continue (indices in range, finite values, every particle once in the list of
//! its cell, at most one event each): a damaged or foreign file is an error naming what is
//! wrong, never a panic or a run that goes astray.

use serde::{Deserialize, Serialize};

use super::grid::Grid;
use super::particle::Particle;
use super::queue::{self, EventKind, EventQueue};
use super::World;
use super::{memory, order, oscillator, Evolving, Ledger, SimError, SimTime, Simulation, Stats};

/// [`Evolving`] as checkpoints store it, one record per particle.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SavedState {
    particles: Vec<Particle>,
    grid: Option<Grid>,
    now: f64,
    cycle: u64,
    stats: Stats,
    ledger: Ledger,
    processed: u64,
    check_at: u64,
    check_time: SimTime,
    /// Slot -> index, as `Evolving::ids`. Absent in checkpoints written before: the identity.
    #[serde(default)]
    ids: Vec<u32>,
}

/// Everything that evolves in a simulation, for checkpoints: the state and the queued events.
/// Restoring it into a simulation of the same world continues bitwise identically.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EngineState {
    state: SavedState,
    events: Vec<queue::Event>,
    seq: u64,
}

impl Simulation {
    /// The evolving state, for a checkpoint.
    pub fn save_state(&self) -> EngineState {
        let s = &self.evolving;
        EngineState {
            state: SavedState {
                particles: s
                    .hot
                    .iter()
                    .zip(&s.cold)
                    .map(|(h, c)| Particle::join(h, c))
                    .collect(),
                grid: s.grid.clone(),
                now: s.now,
                cycle: s.cycle,
                stats: s.stats.clone(),
                ledger: s.ledger.clone(),
                processed: s.processed,
                check_at: s.check_at,
                check_time: s.check_time,
                ids: s.ids.clone(),
            },
            events: self.queue.events(),
            seq: self.queue.seq(),
        }
    }

    /// A simulation of `world` continuing from a saved state.
    pub fn restore(world: World, saved: EngineState) -> Result<Simulation, SimError> {
        saved.check(&world).map_err(SimError::Checkpoint)?;
        let osc = oscillator(&world);
        let n = saved.state.particles.len();
        let saved_state = saved.state;
        let mut hot = memory::with_capacity(n);
        let mut cold = memory::with_capacity(n);
        for p in &saved_state.particles {
            let (h, c) = p.split();
            hot.push(h);
            cold.push(c);
        }
        let ids = if saved_state.ids.is_empty() {
            (0..n as u32).collect()
        } else {
            saved_state.ids
        };
        let slots = order::inverse(&ids).ok_or_else(|| {
            SimError::InitialState("the checkpoint's particle order is not a permutation".into())
        })?;
        let s = Evolving {
            hot,
            cold,
            grid: saved_state.grid,
            now: saved_state.now,
            cycle: saved_state.cycle,
            stats: saved_state.stats,
            ledger: saved_state.ledger,
            processed: saved_state.processed,
            check_at: saved_state.check_at,
            check_time: saved_state.check_time,
            ids,
        };
        let queue =
            EventQueue::from_parts(n, world.event_queue.calendar(n), saved.events, saved.seq);
        Ok(Simulation {
            world,
            osc,
            queue,
            evolving: s,
            slots,
            stop: None,
        })
    }
}

impl EngineState {
    /// Whether the engine can continue this state in `world`: a grid exactly where the world
    /// puts one, every index in range, every value finite, every particle once in the list of
    /// the cell it records, at most one queued event per particle naming a real partner, and
    /// the particle order a permutation of the particles. The first thing wrong, named.
    fn check(&self, world: &World) -> Result<(), String> {
        let st = &self.state;
        let n = st.particles.len();
        if n == 0 {
            return Err("no particles".into());
        }
        if n > u32::MAX as usize / 2 {
            return Err(format!("{n} particles, more than the engine can index"));
        }
        for (i, p) in st.particles.iter().enumerate() {
            let finite = p.r.is_finite()
                && p.v.is_finite()
                && p.w.is_finite()
                && p.t.is_finite()
                && p.t_coll.is_finite();
            if !finite {
                return Err(format!(
                    "particle {i} has a non-finite position, velocity, spin or time"
                ));
            }
            let r = f64::from(p.radius);
            if !(r > 0.0 && r <= world.max_radius * (1.0 + 1e-12)) {
                return Err(format!(
                    "particle {i} has radius {r}, outside (0, {}]",
                    world.max_radius
                ));
            }
        }
        if !(st.now.is_finite() && st.now >= 0.0) {
            return Err(format!("the clock reads {}", st.now));
        }
        match (&st.grid, super::cell_geometry(world, n)) {
            (None, None) => {}
            (Some(g), Some(want)) => {
                let have = g.geometry();
                if have != want {
                    return Err(format!(
                        "its cell grid ({:?} cells from {}) is not the scene's ({:?} from {})",
                        have.n, have.origin, want.n, want.origin
                    ));
                }
                let cells: Vec<[i32; 3]> = st.particles.iter().map(|p| p.cell).collect();
                g.check_lists(&cells)?;
            }
            (Some(_), None) => return Err("it has a cell grid, the scene none".into()),
            (None, Some(_)) => return Err("it has no cell grid, the scene one".into()),
        }
        if !st.ids.is_empty() && st.ids.len() != n {
            return Err(format!(
                "its particle order lists {} particles, not {n}",
                st.ids.len()
            ));
        }
        let mut queued = vec![false; n];
        for ev in &self.events {
            let i = ev.i as usize;
            if i >= n {
                return Err(format!("a queued event names particle {i}; there are {n}"));
            }
            if std::mem::replace(&mut queued[i], true) {
                return Err(format!("particle {i} has two queued events"));
            }
            if ev.time.is_nan() {
                return Err(format!("the event of particle {i} has no time"));
            }
            match ev.kind {
                EventKind::Pair { j, .. } if j as usize >= n || j as usize == i => {
                    return Err(format!(
                        "the event of particle {i} names partner {j}; there are {n}"
                    ));
                }
                EventKind::Cell { axis, dir } if axis > 2 || !(dir == 1 || dir == -1) => {
                    return Err(format!(
                        "the event of particle {i} crosses along axis {axis} direction {dir}"
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }
}
