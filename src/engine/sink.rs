//! What the engine reports: one owned, plain-data record per collision, handed to a [`Sink`].
//! The recorder, the measurements and the tests are sinks; `()` is the no-op sink.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::world::{CollisionKind, WallId};

/// Simulation time as a whole number of clock periods plus the time within the current period.
/// Kept apart so that the phase never loses precision on long runs (docs/physics.md §4.6).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
pub struct SimTime {
    pub cycle: u64,
    pub tau: f64,
}

impl SimTime {
    pub const ZERO: SimTime = SimTime { cycle: 0, tau: 0.0 };
    /// Absolute time (for reporting; loses precision on very long runs, the engine never uses it).
    pub fn absolute(self, period: f64) -> f64 {
        self.cycle as f64 * period + self.tau
    }
    /// This time shifted by `dt` (|dt| at most one period), kept within its period; `None`
    /// before time zero.
    pub fn shifted(self, dt: f64, period: f64) -> Option<SimTime> {
        let tau = self.tau + dt;
        if tau < 0.0 {
            let cycle = self.cycle.checked_sub(1)?;
            Some(SimTime {
                cycle,
                tau: tau + period,
            })
        } else if tau >= period {
            Some(SimTime {
                cycle: self.cycle + 1,
                tau: tau - period,
            })
        } else {
            Some(SimTime {
                cycle: self.cycle,
                tau,
            })
        }
    }
    /// The SimTime of an absolute time.
    pub fn from_absolute(t: f64, period: f64) -> SimTime {
        let cycle = (t / period).floor().max(0.0);
        SimTime {
            cycle: cycle as u64,
            tau: t - cycle * period,
        }
    }
}

/// One collision, as processed. Velocities and spins are the post-collision values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionRecord {
    pub time: SimTime,
    pub kind: CollisionKind,
    pub i: u32,
    /// The partner ball, for ball-ball collisions.
    pub j: Option<u32>,
    /// The wall, for ball-container collisions.
    pub wall: Option<WallId>,
    /// Contact point.
    pub point: DVec3,
    /// Normal approach speed before the collision.
    pub vn: f64,
    /// Normal restitution used.
    pub e: f64,
    /// Tangential restitution used.
    pub beta: f64,
    /// Whether the TC model made the collision elastic.
    pub tc: bool,
    /// Post-collision velocity and spin of ball i.
    pub v_i: DVec3,
    pub w_i: DVec3,
}

/// Receives the engine's collisions as they happen. Must not fail: a sink that can fail (a file
/// writer) keeps its error and reports it when asked.
pub trait Sink {
    fn collision(&mut self, record: &CollisionRecord);
}

impl Sink for () {
    #[inline]
    fn collision(&mut self, _: &CollisionRecord) {}
}

impl<F: FnMut(&CollisionRecord)> Sink for F {
    #[inline]
    fn collision(&mut self, record: &CollisionRecord) {
        self(record)
    }
}

#[cfg(test)]
mod tests {
    use super::SimTime;

    #[test]
    fn shifted_stays_within_the_period() {
        let t = SimTime {
            cycle: 3,
            tau: 0.25,
        };
        assert_eq!(
            t.shifted(-0.5, 1.0),
            Some(SimTime {
                cycle: 2,
                tau: 0.75
            })
        );
        assert_eq!(t.shifted(0.75, 1.0), Some(SimTime { cycle: 4, tau: 0.0 }));
        assert_eq!(
            t.shifted(0.5, 1.0),
            Some(SimTime {
                cycle: 3,
                tau: 0.75
            })
        );
        assert_eq!(SimTime::ZERO.shifted(-0.1, 1.0), None);
    }
}
