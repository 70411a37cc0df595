//! The run's counters ([`Stats`]) and the energy ledger ([`Ledger`], docs/physics.md §1.5,
//! §5.8): E(t) = E(0) + wall work + collisional changes + energy of position corrections.

use serde::{Deserialize, Serialize};

use super::CollisionKind;
use crate::numeric::CompensatedSum;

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

/// The energy ledger: what the energy should be, from where it started and what went in and
/// out.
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

impl Ledger {
    /// The energy the ledger predicts now.
    pub fn predicted(&self) -> f64 {
        self.initial + self.wall_work.value() + self.collisional.value() + self.corrections.value()
    }

    /// Compare the measured energy `e` (of scale `scale`, the sum of absolute values) with the
    /// prediction: the relative error, kept as the last and, if larger, the largest.
    pub fn audit(&mut self, e: f64, scale: f64) -> f64 {
        let err = (e - self.predicted()).abs() / scale.max(f64::MIN_POSITIVE);
        self.last_rel_error = err;
        self.max_rel_error = self.max_rel_error.max(err);
        err
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ledger_predicts_the_sum_and_keeps_the_largest_error() {
        let mut l = Ledger {
            initial: 10.0,
            ..Ledger::default()
        };
        l.wall_work.add(2.0);
        l.collisional.add(-3.0);
        l.corrections.add(0.5);
        assert_eq!(l.predicted(), 9.5);
        assert_eq!(l.audit(9.5, 20.0), 0.0);
        assert_eq!(l.audit(10.5, 20.0), 0.05);
        assert_eq!(l.audit(9.6, 20.0), l.last_rel_error);
        assert_eq!(l.max_rel_error, 0.05);
        // A zero scale (no particles) gives a finite error.
        assert!(Ledger::default().audit(0.0, 0.0).is_finite());
    }

    #[test]
    fn stats_count_by_kind() {
        let mut s = Stats::default();
        s.collisions[CollisionKind::BallSidewall.index()] = 3;
        s.collisions[CollisionKind::BallBall.index()] = 2;
        assert_eq!(s.total_collisions(), 5);
        assert_eq!(s.count(CollisionKind::BallSidewall), 3);
        assert_eq!(s.count(CollisionKind::BallLid), 0);
    }
}
