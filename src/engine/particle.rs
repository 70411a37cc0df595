//! What the engine stores per particle: [`Particle`], whose position and velocity are those at
//! its own time (lazy update) with the caches of its next events, the [`PairCache`] of its last
//! neighbour search, and [`ParticleState`], a particle's state at a common time.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::WallId;

/// A particle's stored state; position and velocity are those at its own time `t`.
///
/// Laid out for the pair search: what it reads of every neighbour (position, velocity, own
/// time, collision count, radius) fills the first 64 bytes, one cache line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[repr(C, align(64))]
pub struct Particle {
    pub r: DVec3,
    pub v: DVec3,
    /// The particle's own time (lazy update).
    pub t: f64,
    /// Collision count, for event invalidation.
    pub count: u32,
    /// Radius. An f32 so that it fits the first cache line; scenes draw radii that are f32
    /// values (`scene::radius_on_f32_grid`), so it holds the radius exactly. Absent in
    /// checkpoints written before spheres had sizes: all were 0.5 then.
    #[serde(default = "half")]
    pub radius: f32,
    /// Angular velocity.
    pub w: DVec3,
    /// Time of its last collision of any kind (TC model).
    pub t_coll: f64,
    pub(super) cell: [i32; 3],
    /// Set right after a wall collision that put it exactly onto that wall.
    pub(super) touching: Option<WallId>,
    /// Cached next wall contact (absolute time within the clock, wall, exact). Not exact: the
    /// time the ball enters the plate's band of motion, before which no plate contact is
    /// possible; the exact plate root is searched only then (most trajectories change before).
    pub(super) own: Option<(f64, WallId, bool)>,
    /// A deferred plate search: no plate contact before this time, and the exact root, not yet
    /// searched, is to be found by `predict` as soon as it could be the particle's next event.
    /// `own` then holds the other walls only.
    #[serde(default)]
    pub(super) plate_bound: Option<f64>,
    /// Cached next cell crossing (time, axis, direction).
    pub(super) cross: Option<(f64, u8, i8)>,
    /// Events since the last run-away check.
    pub(super) recent: u32,
    /// The earliest pair contact its last neighbour search found, for the next cell crossing.
    /// Absent in checkpoints written before it existed: unknown, so the whole neighbourhood
    /// is searched again.
    #[serde(default)]
    pub(super) pair: PairCache,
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
pub(super) struct PairCache {
    pub(super) t: f64,
    pub(super) j: u32,
    pub(super) count: u32,
}

impl PairCache {
    /// Partner index of an unknown cache (a new particle, or an old checkpoint).
    const UNKNOWN: u32 = u32::MAX;
    /// Partner index when the search found no contact.
    const NO_CONTACT: u32 = u32::MAX - 1;

    pub(super) fn of(found: Option<(f64, u32, u32)>) -> PairCache {
        match found {
            Some((t, j, count)) => PairCache { t, j, count },
            None => PairCache {
                t: 0.0,
                j: Self::NO_CONTACT,
                count: 0,
            },
        }
    }

    /// The same cache with the partner's index mapped by `new_of_old`.
    pub(super) fn relabelled(self, new_of_old: &[u32]) -> PairCache {
        match self.j {
            Self::UNKNOWN | Self::NO_CONTACT => self,
            j => PairCache {
                j: new_of_old[j as usize],
                ..self
            },
        }
    }

    /// `None` if unknown, else the contact found (if any).
    pub(super) fn get(self) -> Option<Option<(f64, u32, u32)>> {
        match self.j {
            Self::UNKNOWN => None,
            Self::NO_CONTACT => Some(None),
            j => Some(Some((self.t, j, self.count))),
        }
    }
}

fn half() -> f32 {
    0.5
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

impl Particle {
    /// A particle of radius `radius` at time 0 in `state`, with empty caches and no collision
    /// yet (its last collision at `t_coll`, "long ago").
    pub(super) fn at_rest_in_time(state: &ParticleState, radius: f32, t_coll: f64) -> Particle {
        Particle {
            r: state.r,
            v: state.v,
            w: state.w,
            t: 0.0,
            t_coll,
            count: 0,
            radius,
            cell: [0; 3],
            touching: None,
            own: None,
            plate_bound: None,
            cross: None,
            recent: 0,
            pair: PairCache::default(),
        }
    }

    /// Position and velocity at time `t` of free flight under gravity `g` from the stored state.
    #[inline]
    pub(super) fn flight(&self, t: f64, g: DVec3) -> (DVec3, DVec3) {
        let s = t - self.t;
        (self.r + self.v * s + 0.5 * g * s * s, self.v + g * s)
    }

    /// Shift every stored time (own time, last collision, cached event times) back by `dt`:
    /// the clock's rebasing. Positions and velocities stay as stored.
    pub(super) fn shift_times(&mut self, dt: f64) {
        self.t -= dt;
        self.t_coll -= dt;
        if let Some(o) = &mut self.own {
            o.0 -= dt;
        }
        if let Some(c) = &mut self.cross {
            c.0 -= dt;
        }
        if let Some(Some(_)) = self.pair.get() {
            self.pair.t -= dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(r: [f64; 3], v: [f64; 3]) -> ParticleState {
        ParticleState {
            r: DVec3::from(r),
            v: DVec3::from(v),
            w: DVec3::ZERO,
        }
    }

    #[test]
    fn the_pair_cache_tells_unknown_from_no_contact_from_a_contact() {
        assert_eq!(PairCache::default().get(), None);
        assert_eq!(PairCache::of(None).get(), Some(None));
        assert_eq!(
            PairCache::of(Some((0.25, 7, 3))).get(),
            Some(Some((0.25, 7, 3)))
        );
        // The record stays three cache lines, the neighbour's fields in the first.
        assert_eq!(std::mem::size_of::<Particle>(), 192);
        assert_eq!(std::mem::offset_of!(Particle, count), 56);
        assert_eq!(std::mem::offset_of!(Particle, radius), 60);
    }

    #[test]
    fn flight_is_the_parabola_and_times_shift_without_moving_the_ball() {
        let g = DVec3::new(0.0, 0.0, -1.0);
        let mut p =
            Particle::at_rest_in_time(&state([1.0, 2.0, 3.0], [0.5, 0.0, 2.0]), 0.5, -1e300);
        let (r, v) = p.flight(2.0, g);
        assert_eq!(r, DVec3::new(2.0, 2.0, 5.0));
        assert_eq!(v, DVec3::new(0.5, 0.0, 0.0));
        p.own = Some((4.0, WallId::Bottom, true));
        p.cross = Some((3.0, 2, 1));
        p.pair = PairCache::of(Some((5.0, 1, 0)));
        p.shift_times(1.5);
        assert_eq!(
            (p.t, p.own.map(|o| o.0), p.cross.map(|c| c.0)),
            (-1.5, Some(2.5), Some(1.5))
        );
        assert_eq!(p.pair.get(), Some(Some((3.5, 1, 0))));
        // The same instant, now 0.5 on the shifted clock: the same place.
        let (r2, v2) = p.flight(0.5, g);
        assert!((r2 - r).length() < 1e-15 && (v2 - v).length() < 1e-15);
        // An empty cache has no time to shift.
        p.pair = PairCache::of(None);
        p.shift_times(1.0);
        assert_eq!(p.pair.get(), Some(None));
    }
}
