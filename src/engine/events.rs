//! What happens at each kind of event: a pair collision, a wall collision and a cell crossing
//! (docs/physics.md §1-2): stream the particles to the event, apply the contact law, update the
//! counters and the ledger, report the collision to the sink, refresh the caches and predict.

use super::contact::{self, WallContact};
use super::{CollisionKind, CollisionRecord, SimError, Simulation, Sink, WallId};
use crate::physics::collision::Body;

impl Simulation {
    pub(super) fn pair_collision<S: Sink + ?Sized>(
        &mut self,
        i: usize,
        j: usize,
        sink: &mut S,
    ) -> Result<(), SimError> {
        let t = self.evolving.now;
        self.stream(i, t);
        self.stream(j, t);
        let (pi, pj) = (self.evolving.hot[i], self.evolving.hot[j]);
        let (ci, cj) = (self.evolving.cold[i], self.evolving.cold[j]);
        let (si, sj) = (self.sphere(&pi), self.sphere(&pj));
        let dr = pi.r - pj.r;
        let dist = dr.length();
        self.evolving.stats.min_gap = self
            .evolving
            .stats
            .min_gap
            .min(dist - (si.radius + sj.radius));
        let n = dr / dist;
        let (a, b, out, tc) = contact::pair_contact(
            &self.world,
            Body { v: pi.v, w: ci.w },
            Body { v: pj.v, w: cj.w },
            (si, sj),
            n,
            t,
            ci.t_coll.max(cj.t_coll),
        );
        match out {
            Some(o) => {
                if !(a.v.is_finite() && b.v.is_finite() && a.w.is_finite() && b.w.is_finite()) {
                    return Err(SimError::NonFinite {
                        particle: self.evolving.ids[i],
                        time: self.time().absolute(self.world.period),
                    });
                }
                self.evolving.ledger.collisional.add(o.d_energy);
                self.evolving.stats.collisions[CollisionKind::BallBall.index()] += 1;
                if tc {
                    self.evolving.stats.tc_elastic += 1;
                }
                for (k, body) in [(i, a), (j, b)] {
                    let h = &mut self.evolving.hot[k];
                    h.v = body.v;
                    h.count = h.count.wrapping_add(1);
                    let c = &mut self.evolving.cold[k];
                    c.w = body.w;
                    c.t_coll = t;
                }
                sink.collision(&CollisionRecord {
                    time: self.time(),
                    kind: CollisionKind::BallBall,
                    i: self.evolving.ids[i],
                    j: Some(self.evolving.ids[j]),
                    wall: None,
                    point: pj.r + n * sj.radius,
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
                self.evolving.stats.grazing += 1;
                self.predict(i);
            }
        }
        Ok(())
    }

    /// Particle `i` meets wall `w`: one collision, in the order its steps depend on each other
    /// (stream, the wall's frame, the contact law with its TC window, the ledger, the record,
    /// the caches); kept whole so that the order stays readable beside docs/physics.md §2.
    pub(super) fn wall_collision<S: Sink + ?Sized>(
        &mut self,
        i: usize,
        w: WallId,
        sink: &mut S,
    ) -> Result<(), SimError> {
        let t = self.evolving.now;
        self.stream(i, t);
        let p = self.evolving.hot[i];
        let pc = self.evolving.cold[i];
        let sphere = self.sphere(&p);
        let world = &self.world;
        let c = world.container;
        let n = w.normal();
        let phase = self.phase(t);
        // The bottom and the lid move along their normal when they move; the others across it.
        let side_or_end = !matches!(w, WallId::Bottom | WallId::Lid);
        let z_box = if side_or_end { 0.0 } else { c.z_box(phase) };
        let gap = self.wall_gap(w, p.r, sphere.radius, z_box);
        self.evolving.stats.min_gap = self.evolving.stats.min_gap.min(gap);
        if !side_or_end {
            self.evolving.stats.max_plate_residual =
                self.evolving.stats.max_plate_residual.max(gap.abs());
        }
        let mut r = p.r;
        if world.position_correction {
            r -= gap * n;
            self.evolving.stats.max_correction = self.evolving.stats.max_correction.max(gap.abs());
            self.evolving
                .ledger
                .corrections
                .add(sphere.mass * (gap * world.gravity.dot(n)));
        }
        let WallContact {
            body: a,
            outcome: out,
            tc,
            floored,
            wall_v,
        } = contact::wall_contact(
            world,
            w,
            Body { v: p.v, w: pc.w },
            sphere,
            phase,
            t,
            pc.t_coll,
        );
        let position_correction = world.position_correction;
        let q = &mut self.evolving.hot[i];
        let qc = &mut self.evolving.cold[i];
        q.r = r;
        match out {
            Some(o) => {
                if !(a.v.is_finite() && a.w.is_finite()) {
                    return Err(SimError::NonFinite {
                        particle: self.evolving.ids[i],
                        time: self.time().absolute(self.world.period),
                    });
                }
                self.evolving.ledger.collisional.add(o.d_energy);
                self.evolving
                    .ledger
                    .wall_work
                    .add(sphere.mass * wall_v.dot(a.v - p.v));
                let kind = w.kind();
                self.evolving.stats.collisions[kind.index()] += 1;
                if tc {
                    self.evolving.stats.tc_elastic += 1;
                }
                if floored {
                    self.evolving.stats.floor_recoils += 1;
                }
                q.v = a.v;
                q.count = q.count.wrapping_add(1);
                qc.w = a.w;
                qc.t_coll = t;
                qc.touching = if position_correction { Some(w) } else { None };
                sink.collision(&CollisionRecord {
                    time: self.time(),
                    kind,
                    i: self.evolving.ids[i],
                    j: None,
                    wall: Some(w),
                    point: r - sphere.radius * n,
                    vn: o.vn,
                    e: o.e,
                    beta: o.beta,
                    tc,
                    v_i: a.v,
                    w_i: a.w,
                });
            }
            None => {
                self.evolving.stats.grazing += 1;
                qc.touching = None;
            }
        }
        self.refresh_own(i);
        self.refresh_cross(i);
        self.predict(i);
        Ok(())
    }

    pub(super) fn cell_crossing(&mut self, i: usize, axis: usize, dir: i8) -> Result<(), SimError> {
        let Some(grid) = &mut self.evolving.grid else {
            return Ok(());
        };
        let old = self.evolving.cold[i].cell;
        let mut new = old;
        new[axis] += dir as i32;
        if !grid.contains(new) {
            self.evolving.stats.escapes += 1;
            let r = self.state_of(i).r;
            return Err(SimError::Escape {
                particle: self.evolving.ids[i],
                time: self.time().absolute(self.world.period),
                position: r,
            });
        }
        grid.remove(i as u32, old);
        grid.insert(i as u32, new);
        self.evolving.cold[i].cell = new;
        self.evolving.stats.cell_crossings += 1;
        self.refresh_cross(i);
        self.predict_after(i, Some((axis, dir)));
        Ok(())
    }
}
