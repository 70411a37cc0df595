//! The clock: time runs within the current drive period, as (cycle, tau), and is rebased by one
//! period at every boundary, so that tau stays small and keeps its precision over any number of
//! cycles (docs/physics.md §4.6).

use super::{particle, SimError, SimTime, Simulation, Sink};

impl Simulation {
    /// Process every event up to `target` and set the clock to it. Rebases the clock at each
    /// period boundary on the way.
    pub fn advance<S: Sink + ?Sized>(
        &mut self,
        target: SimTime,
        sink: &mut S,
    ) -> Result<(), SimError> {
        while self.evolving.cycle < target.cycle {
            self.advance_within(self.world.period, sink)?;
            self.rebase();
        }
        self.advance_within(target.tau.max(self.evolving.now), sink)
    }

    /// Shift the clock back by one period (docs/physics.md §4.6).
    pub(super) fn rebase(&mut self) {
        // Deferred plate searches are done before the shift, from the same clock values as
        // when they were deferred, so that deferring never changes a result.
        for i in 0..self.len() {
            if self.evolving.cold[i].plate_bound.is_some() {
                self.resolve_plate(i);
            }
        }
        let dt = self.world.period;
        self.evolving.now -= dt;
        for (h, c) in self.evolving.hot.iter_mut().zip(&mut self.evolving.cold) {
            particle::shift_times(h, c, dt);
        }
        self.queue.shift(dt);
        self.evolving.cycle += 1;
        if self.reorders() {
            self.renumber();
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::super::{ParticleState, SimTime, Simulation, World};

    #[test]
    fn a_rebase_keeps_every_ball_where_it_was() {
        // A ball in flight in a driven box, stopped just before a period boundary, then moved
        // over it: the states before and after the rebase agree, and the clock reads tau = 0.
        let mut w = World::test_box(10.0, 1.1, 10.0);
        w.container.amp = 0.01;
        w.container.omega = 2.0 * std::f64::consts::PI;
        w.period = 1.0;
        let balls = [ParticleState {
            r: DVec3::new(5.0, 0.55, 5.0),
            v: DVec3::new(0.1, 0.0, 0.2),
            w: DVec3::ZERO,
        }];
        let mut sim = Simulation::new(w, &balls).unwrap();
        sim.advance(
            SimTime {
                cycle: 0,
                tau: 0.999_999,
            },
            &mut (),
        )
        .unwrap();
        let before = sim.state(0);
        let t_own = sim.evolving.cold[0].own.map(|o| o.0);
        sim.rebase();
        assert_eq!(
            sim.time(),
            SimTime {
                cycle: 1,
                tau: 0.999_999 - 1.0
            }
        );
        let after = sim.state(0);
        assert!((after.r - before.r).length() < 1e-12 && (after.v - before.v).length() < 1e-12);
        assert_eq!(
            sim.evolving.cold[0].own.map(|o| o.0),
            t_own.map(|t| t - 1.0)
        );
        // Advancing to the boundary itself lands on (1, 0).
        let mut sim2 = Simulation::new(sim.world().clone(), &balls).unwrap();
        sim2.advance(SimTime { cycle: 1, tau: 0.0 }, &mut ())
            .unwrap();
        assert_eq!(sim2.time(), SimTime { cycle: 1, tau: 0.0 });
    }
}
