//! The prediction caches of each particle and the choice of its one queued event: the cached
//! next wall contact (`own`, with the plate pre-filter's deferred bound `plate_bound`), the
//! cached next cell crossing (`cross`), and the pair search with its cache for cell crossings
//! (`pair`); [`Simulation::predict`] queues the earliest (docs/physics.md §3, §4).

use super::particle::PairCache;
use super::queue::EventKind;
use super::{Simulation, WallId, PLATE_BAND_MARGIN};
use crate::predict::plate::Side;
use crate::predict::{interval_exit, pair_time, quadratic_gap_time};

impl Simulation {
    /// Recompute the cached next wall contact of particle `i` from its stored state; with
    /// `plate_prefilter`, a plate search that a cheap bound shows cannot be the next event yet
    /// is deferred.
    pub(super) fn refresh_own(&mut self, i: usize) {
        let (own, bound) = self.wall_contacts(i, self.world.plate_prefilter);
        let c = &mut self.evolving.cold[i];
        c.own = own;
        c.plate_bound = bound;
    }

    /// Search a deferred plate contact of particle `i` now.
    pub(super) fn resolve_plate(&mut self, i: usize) {
        let (own, _) = self.wall_contacts(i, false);
        let c = &mut self.evolving.cold[i];
        c.own = own;
        c.plate_bound = None;
    }

    /// The next wall contact of particle `i` from its stored state (absolute time, wall,
    /// exact), and, if `defer` and the plate search was deferred, the bound before which it
    /// cannot touch the plate. Deferring changes nothing else: the contacts found later from
    /// the same stored state are bitwise the same.
    pub(super) fn wall_contacts(
        &self,
        i: usize,
        defer: bool,
    ) -> (Option<(f64, WallId, bool)>, Option<f64>) {
        let p = self.evolving.hot[i];
        let touching = self.evolving.cold[i].touching;
        let c = self.world.container;
        let g = self.world.gravity;
        let rad = f64::from(p.radius);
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
                    let touching = touching == Some(WallId::Bottom);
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
                if c.walls.lid && c.moves(WallId::Lid) {
                    let touching = touching == Some(WallId::Lid);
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
            }
        }
        if c.walls.lid && !(self.osc.is_some() && c.moves(WallId::Lid)) {
            // A lid at rest: the static box, or the plate-driven layer.
            let level = c.lid_level(0.0);
            let s = quadratic_gap_time(level - rad - p.r.z, -p.v.z, -g.z);
            consider(s, WallId::Lid, true);
        }
        (best.map(|(s, w, exact)| (p.t + s, w, exact)), deferred)
    }

    /// Recompute the cached next cell crossing of particle `i`, from its state now.
    pub(super) fn refresh_cross(&mut self, i: usize) {
        let Some(grid) = &self.evolving.grid else {
            return;
        };
        let (r, v) = self.flight(&self.evolving.hot[i], self.evolving.now);
        let cell = self.evolving.cold[i].cell;
        let g = self.world.gravity;
        let mut best: Option<(f64, u8, i8)> = None;
        for axis in 0..3 {
            if grid.n[axis] < 2 {
                continue;
            }
            let (lo, hi) = grid.bounds(cell, axis);
            if let Some((s, dir)) = interval_exit(r[axis], v[axis], g[axis], lo, hi) {
                if best.is_none_or(|(b, _, _)| s < b) {
                    best = Some((s, axis as u8, dir));
                }
            }
        }
        let now = self.evolving.now;
        self.evolving.cold[i].cross = best.map(|(s, a, d)| (now + s, a, d));
    }

    /// Push particle `i`'s earliest event (pairs in the neighbourhood, wall, cell crossing).
    /// Ties go to the wall, then the cell crossing, then the first pair found.
    pub(super) fn predict(&mut self, i: usize) {
        self.predict_after(i, None);
    }

    /// [`Self::predict`], after particle `i` crossed into its cell along `entered` (axis,
    /// direction) without changing its trajectory: with `crossing_new_cells`, only the cells
    /// the crossing made adjacent are searched, and the earliest contact with the others is
    /// the cached one (if its partner has not collided since; else all are searched).
    pub(super) fn predict_after(&mut self, i: usize, entered: Option<(usize, i8)>) {
        let p = self.evolving.hot[i];
        let pc = self.evolving.cold[i];
        let mut best_t = f64::INFINITY;
        let mut best = None;
        if let Some((t, axis, dir)) = pc.cross {
            best_t = t;
            best = Some(EventKind::Cell { axis, dir });
        }
        if let Some(grid) = &self.evolving.grid {
            let particles = &self.evolving.hot;
            let cached = entered
                .filter(|_| self.world.crossing_new_cells)
                .and_then(|_| pc.pair.get())
                .filter(|c| {
                    c.is_none_or(|(_, j, count)| {
                        particles.get(j as usize).is_some_and(|q| q.count == count)
                    })
                });
            let mut found = cached.flatten();
            let now = self.evolving.now;
            let (ri, vi) = self.flight(&p, now);
            let rad_i = f64::from(p.radius);
            let test = |j: u32| {
                if j as usize == i {
                    return;
                }
                let q = &particles[j as usize];
                let (rj, vj) = self.flight(q, now);
                if let Some(s) = pair_time(ri - rj, vi - vj, rad_i + f64::from(q.radius)) {
                    let t = now + s;
                    if found.is_none_or(|(b, _, _)| t < b) {
                        found = Some((t, j, q.count));
                    }
                }
            };
            match (entered, cached) {
                (Some((axis, dir)), Some(_)) => grid.for_entered(pc.cell, axis, dir, test),
                _ => grid.for_neighbours(pc.cell, test),
            }
            self.evolving.cold[i].pair = PairCache::of(found);
            if let Some((t, j, count_j)) = found {
                if t < best_t {
                    best_t = t;
                    best = Some(EventKind::Pair { j, count_j });
                }
            }
        }
        let mut own = pc.own;
        if let Some(bound) = pc.plate_bound {
            if bound <= best_t.min(own.map_or(f64::INFINITY, |o| o.0)) {
                self.resolve_plate(i);
                own = self.evolving.cold[i].own;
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
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::super::{ParticleState, Simulation, WallId, World};

    fn ball(r: [f64; 3], v: [f64; 3]) -> ParticleState {
        ParticleState {
            r: DVec3::from(r),
            v: DVec3::from(v),
            w: DVec3::ZERO,
        }
    }

    /// A static 10 x 1.1 x 10 box without gravity.
    fn world() -> World {
        let mut w = World::test_box(10.0, 1.1, 10.0);
        w.gravity = DVec3::ZERO;
        w
    }

    #[test]
    fn the_cached_wall_contact_is_the_analytic_one() {
        let sim = Simulation::new(world(), &[ball([2.0, 0.55, 5.0], [1.5, 0.0, 0.0])]).unwrap();
        let (t, w, exact) = sim.evolving.cold[0].own.unwrap();
        assert_eq!(w, WallId::EndRight);
        assert!(exact);
        assert!((t - (10.0 - 0.5 - 2.0) / 1.5).abs() < 1e-12, "{t}");
    }

    #[test]
    fn a_deferred_plate_search_finds_what_a_direct_one_finds() {
        let mut w = world();
        w.gravity = DVec3::new(0.0, 0.0, -1.0);
        w.container.amp = 0.05;
        w.container.omega = 2.0;
        w.plate_prefilter = true;
        w.plate_band_entry = false;
        let balls = [ball([5.0, 0.55, 0.9], [0.0, 0.0, 0.3])];
        let sim = Simulation::new(w, &balls).unwrap();
        let direct = sim.wall_contacts(0, false);
        let deferred = sim.wall_contacts(0, true);
        assert_eq!(direct.1, None);
        match deferred.1 {
            // Deferred: the bound is not after the direct contact.
            Some(bound) => assert!(bound <= direct.0.unwrap().0),
            None => assert_eq!(deferred.0, direct.0),
        }
        let mut resolved = sim.clone();
        resolved.resolve_plate(0);
        assert_eq!(resolved.evolving.cold[0].own, direct.0);
    }

    #[test]
    fn the_queued_event_is_the_earliest_of_the_caches() {
        // Two balls in neighbouring cells approaching along x: their pair contact comes before
        // any wall.
        let mut w = world();
        w.pairs = true;
        let balls = [
            ball([4.0, 0.55, 5.0], [1.0, 0.0, 0.0]),
            ball([5.5, 0.55, 5.0], [-1.0, 0.0, 0.0]),
        ];
        let mut sim = Simulation::new(w, &balls).unwrap();
        let pair = sim.evolving.cold[0].pair.get().flatten().unwrap();
        assert_eq!(pair.1, 1);
        assert!((pair.0 - 0.25).abs() < 1e-12, "{pair:?}");
        let next = sim.queue.first().unwrap();
        assert!((next.time - 0.25).abs() < 1e-12);
    }
}
