//! What the engine stores per particle, in two arrays: [`Hot`], what a pair search reads of
//! every neighbour (position and velocity at the particle's own time, that time, its collision
//! count, its radius: one cache line), and [`Cold`], its spin and the caches of its next events
//! with the [`PairCache`] of its last neighbour search; [`Particle`], the two together as
//! checkpoints store them; and [`ParticleState`], a particle's state at a common time.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::WallId;

/// A particle's stored state as checkpoints hold it: [`Hot`] and [`Cold`] in one record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Particle {
    pub r: DVec3,
    pub v: DVec3,
    /// The particle's own time (lazy update).
    pub t: f64,
    /// Collision count, for event invalidation.
    pub count: u32,
    /// Radius (see [`Hot::radius`]). Absent in checkpoints written before spheres had sizes:
    /// all were 0.5 then.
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

/// What a pair search reads of every neighbour, in one cache line; position and velocity are
/// those at the particle's own time `t` (lazy update).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Hot {
    pub r: DVec3,
    pub v: DVec3,
    /// The particle's own time.
    pub t: f64,
    /// Collision count, for event invalidation.
    pub count: u32,
    /// Radius. An f32 so that it fits the cache line; scenes draw radii that are f32 values
    /// (`scene::radius_on_f32_grid`), so it holds the radius exactly.
    pub radius: f32,
}

/// The rest of a particle's state: its spin, its last collision and the caches of its next
/// events (see [`Particle`] for each field).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Cold {
    pub w: DVec3,
    pub t_coll: f64,
    pub(super) cell: [i32; 3],
    pub(super) touching: Option<WallId>,
    pub(super) own: Option<(f64, WallId, bool)>,
    pub(super) plate_bound: Option<f64>,
    pub(super) cross: Option<(f64, u8, i8)>,
    pub(super) recent: u32,
    pub(super) pair: PairCache,
}

const _: () = assert!(std::mem::size_of::<Hot>() == 64);
const _: () = assert!(std::mem::size_of::<Cold>() == 128);

impl Particle {
    /// The two parts of the record.
    pub(super) fn split(&self) -> (Hot, Cold) {
        (
            Hot {
                r: self.r,
                v: self.v,
                t: self.t,
                count: self.count,
                radius: self.radius,
            },
            Cold {
                w: self.w,
                t_coll: self.t_coll,
                cell: self.cell,
                touching: self.touching,
                own: self.own,
                plate_bound: self.plate_bound,
                cross: self.cross,
                recent: self.recent,
                pair: self.pair,
            },
        )
    }

    /// The record of a particle's two parts.
    pub(super) fn join(h: &Hot, c: &Cold) -> Particle {
        Particle {
            r: h.r,
            v: h.v,
            t: h.t,
            count: h.count,
            radius: h.radius,
            w: c.w,
            t_coll: c.t_coll,
            cell: c.cell,
            touching: c.touching,
            own: c.own,
            plate_bound: c.plate_bound,
            cross: c.cross,
            recent: c.recent,
            pair: c.pair,
        }
    }
}

/// The earliest pair contact found by a particle's last neighbour search: clock time, partner,
/// and the partner's collision count then. A cell crossing does not change the particle's
/// trajectory, so after one only the newly adjacent cells need a search: contacts with the
/// rest of the neighbourhood are what the last search found, and its earliest is kept here. A
/// partner that has collided since makes the cache useless (its next-earliest contact is not
/// kept), and the whole neighbourhood is searched again. Stored in 16 bytes with the partner
/// index as the tag, so that [`Cold`] stays two cache lines; the time stays finite for JSON
/// checkpoints.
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

/// A copy of one particle's state at a common time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParticleState {
    pub r: DVec3,
    pub v: DVec3,
    pub w: DVec3,
}

/// A particle of radius `radius` at time 0 in `state`, with empty caches and no collision yet
/// (its last collision at `t_coll`, "long ago").
pub(super) fn at_rest_in_time(state: &ParticleState, radius: f32, t_coll: f64) -> (Hot, Cold) {
    (
        Hot {
            r: state.r,
            v: state.v,
            t: 0.0,
            count: 0,
            radius,
        },
        Cold {
            w: state.w,
            t_coll,
            cell: [0; 3],
            touching: None,
            own: None,
            plate_bound: None,
            cross: None,
            recent: 0,
            pair: PairCache::default(),
        },
    )
}

impl Hot {
    /// Position and velocity at time `t` of free flight under gravity `g` from the stored state.
    #[inline]
    pub(super) fn flight(&self, t: f64, g: DVec3) -> (DVec3, DVec3) {
        let s = t - self.t;
        (self.r + self.v * s + 0.5 * g * s * s, self.v + g * s)
    }
}

/// Shift every stored time of a particle (own time, last collision, cached event times) back
/// by `dt`: the clock's rebasing. Positions and velocities stay as stored.
pub(super) fn shift_times(h: &mut Hot, c: &mut Cold, dt: f64) {
    h.t -= dt;
    c.t_coll -= dt;
    if let Some(o) = &mut c.own {
        o.0 -= dt;
    }
    if let Some(x) = &mut c.cross {
        x.0 -= dt;
    }
    if let Some(Some(_)) = c.pair.get() {
        c.pair.t -= dt;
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
        // What a search reads of a neighbour is one cache line.
        assert_eq!(std::mem::size_of::<Hot>(), 64);
        assert_eq!(std::mem::offset_of!(Hot, radius), 60);
    }

    #[test]
    fn flight_is_the_parabola_and_times_shift_without_moving_the_ball() {
        let g = DVec3::new(0.0, 0.0, -1.0);
        let (mut h, mut c) = at_rest_in_time(&state([1.0, 2.0, 3.0], [0.5, 0.0, 2.0]), 0.5, -1e300);
        let (r, v) = h.flight(2.0, g);
        assert_eq!(r, DVec3::new(2.0, 2.0, 5.0));
        assert_eq!(v, DVec3::new(0.5, 0.0, 0.0));
        c.own = Some((4.0, WallId::Bottom, true));
        c.cross = Some((3.0, 2, 1));
        c.pair = PairCache::of(Some((5.0, 1, 0)));
        shift_times(&mut h, &mut c, 1.5);
        assert_eq!(
            (h.t, c.own.map(|o| o.0), c.cross.map(|x| x.0)),
            (-1.5, Some(2.5), Some(1.5))
        );
        assert_eq!(c.pair.get(), Some(Some((3.5, 1, 0))));
        // The same instant, now 0.5 on the shifted clock: the same place.
        let (r2, v2) = h.flight(0.5, g);
        assert!((r2 - r).length() < 1e-15 && (v2 - v).length() < 1e-15);
        // An empty cache has no time to shift.
        c.pair = PairCache::of(None);
        shift_times(&mut h, &mut c, 1.0);
        assert_eq!(c.pair.get(), Some(None));
        // The record of the two parts splits back into them.
        assert_eq!(Particle::join(&h, &c).split(), (h, c));
    }
}
