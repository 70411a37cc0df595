//! Time-of-impact prediction: sphere pairs, planar walls and cell boundaries (quadratic gaps), and
//! the oscillating plate and lid (`predict::plate`). docs/physics.md §3.
//!
//! Every function returns the time *from now* (`s >= 0`) of the first approaching contact, or
//! `None`. Round-off overlaps follow the rule of Bannerman et al. [BKS14]: an overlapping pair or
//! wall contact that is approaching collides now (`s = 0`); one that is receding never does.

pub mod plate;

use glam::DVec3;

/// First contact of two spheres with relative position `dr`, relative velocity `dv` (both free
/// particles feel the same gravity, so relative motion is linear) and contact distance `sigma`.
/// docs/physics.md §3.2: `s* = c / (-b + sqrt(b^2 - a c))`, cancellation free.
#[inline]
pub fn pair_time(dr: DVec3, dv: DVec3, sigma: f64) -> Option<f64> {
    let b = dr.dot(dv);
    if b >= 0.0 {
        return None;
    }
    let c = dr.length_squared() - sigma * sigma;
    if c <= 0.0 {
        return Some(0.0);
    }
    let a = dv.length_squared();
    let disc = b * b - a * c;
    if disc <= 0.0 {
        return None;
    }
    Some(c / (-b + disc.sqrt()))
}

/// First time at which `h(s) = h0 + h1 s + h2 s^2 / 2` reaches zero while decreasing, for a gap
/// `h` that should stay positive (planar walls with gravity along their normal, cell boundaries).
/// docs/physics.md §3.3, with the overlap rule for `h0 <= 0`.
#[inline]
pub fn quadratic_gap_time(h0: f64, h1: f64, h2: f64) -> Option<f64> {
    if h2 == 0.0 {
        return if h1 < 0.0 {
            Some((-h0 / h1).max(0.0))
        } else {
            None
        };
    }
    if h0 <= 0.0 {
        if h1 < 0.0 {
            return Some(0.0);
        }
        if h2 > 0.0 {
            return None;
        }
        // Overlapping but moving out while pushed back (h2 < 0): the later root, when it returns.
        let d = h1 * h1 - 2.0 * h2 * h0;
        return Some(if d > 0.0 {
            (h1 + d.sqrt()) / -h2
        } else {
            -h1 / h2
        });
    }
    let d = h1 * h1 - 2.0 * h2 * h0;
    if h2 < 0.0 {
        // Pushed toward the boundary: always reached.
        Some(if h1 > 0.0 {
            (h1 + d.sqrt()) / -h2
        } else {
            2.0 * h0 / (-h1 + d.sqrt())
        })
    } else if h1 < 0.0 && d > 0.0 {
        Some(2.0 * h0 / (-h1 + d.sqrt()))
    } else {
        None
    }
}

/// Time for a coordinate `p(s) = p0 + v s + a s^2 / 2` to leave the interval `[lo, hi]`, and the
/// side it leaves through (+1 for `hi`, -1 for `lo`). Used for cell crossings (docs/physics.md §3.6):
/// both boundaries are gaps of the form of [`quadratic_gap_time`].
///
/// A parabola turns at most once, so a coordinate moving up that reaches `hi` does so before it
/// could come back to `lo` (and symmetrically): only the side it moves toward is solved, and
/// the other only if that side is never reached. [`interval_exit_reference`] solves both.
#[inline]
pub fn interval_exit(p0: f64, v: f64, a: f64, lo: f64, hi: f64) -> Option<(f64, i8)> {
    let up = || quadratic_gap_time(hi - p0, -v, -a).map(|u| (u, 1));
    let down = || quadratic_gap_time(p0 - lo, v, a).map(|d| (d, -1));
    if v > 0.0 || (v == 0.0 && a > 0.0) {
        up().or_else(down)
    } else if v < 0.0 || a < 0.0 {
        down().or_else(up)
    } else {
        interval_exit_reference(p0, v, a, lo, hi)
    }
}

/// [`interval_exit`] solving both sides and taking the earlier: the reference it is tested
/// against.
pub fn interval_exit_reference(p0: f64, v: f64, a: f64, lo: f64, hi: f64) -> Option<(f64, i8)> {
    let up = quadratic_gap_time(hi - p0, -v, -a);
    let down = quadratic_gap_time(p0 - lo, v, a);
    match (up, down) {
        (Some(u), Some(d)) => Some(if u <= d { (u, 1) } else { (d, -1) }),
        (Some(u), None) => Some((u, 1)),
        (None, Some(d)) => Some((d, -1)),
        (None, None) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_on_pair() {
        // Centres 3 apart closing at speed 2, contact at distance 1: s = 1.
        let s = pair_time(DVec3::new(3.0, 0.0, 0.0), DVec3::new(-2.0, 0.0, 0.0), 1.0).unwrap();
        assert!((s - 1.0).abs() < 1e-15);
        assert!(pair_time(DVec3::new(3.0, 0.0, 0.0), DVec3::new(2.0, 0.0, 0.0), 1.0).is_none());
        // Miss: impact parameter 1.5 > 1.
        assert!(pair_time(DVec3::new(3.0, 1.5, 0.0), DVec3::new(-2.0, 0.0, 0.0), 1.0).is_none());
        // Overlap and approaching collides now; overlap and receding never.
        assert_eq!(
            pair_time(DVec3::new(0.9, 0.0, 0.0), DVec3::new(-1.0, 0.0, 0.0), 1.0),
            Some(0.0)
        );
        assert!(pair_time(DVec3::new(0.9, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), 1.0).is_none());
    }

    #[test]
    fn quadratic_gap_cases() {
        // Linear.
        assert_eq!(quadratic_gap_time(1.0, -2.0, 0.0), Some(0.5));
        assert_eq!(quadratic_gap_time(1.0, 2.0, 0.0), None);
        // Pushed toward (h2 < 0) from rest: h = 1 - s^2/2 -> s = sqrt(2).
        let s = quadratic_gap_time(1.0, 0.0, -1.0).unwrap();
        assert!((s - 2f64.sqrt()).abs() < 1e-15);
        // Moving away first: h = 1 + s - s^2/2 -> s = 1 + sqrt(3).
        let s = quadratic_gap_time(1.0, 1.0, -1.0).unwrap();
        assert!((s - (1.0 + 3f64.sqrt())).abs() < 1e-14);
        // Pulled away, approaching fast enough: h = 1 - 2 s + s^2/2 -> s = 2 - sqrt(2).
        let s = quadratic_gap_time(1.0, -2.0, 1.0).unwrap();
        assert!((s - (2.0 - 2f64.sqrt())).abs() < 1e-15);
        // Pulled away, too slow: never.
        assert_eq!(quadratic_gap_time(1.0, -1.0, 1.0), None);
        // Just after a contact, moving away while pushed back: the return, not s = 0.
        for h0 in [0.0, 1e-17, -1e-17] {
            let s = quadratic_gap_time(h0, 1.0, -1.0).unwrap();
            assert!((s - 2.0).abs() < 1e-12, "h0 = {h0}: s = {s}");
        }
    }

    #[test]
    fn interval_exit_sides() {
        assert_eq!(interval_exit(0.5, 1.0, 0.0, 0.0, 1.0), Some((0.5, 1)));
        assert_eq!(interval_exit(0.5, -1.0, 0.0, 0.0, 1.0), Some((0.5, -1)));
        assert_eq!(interval_exit(0.5, 0.0, 0.0, 0.0, 1.0), None);
        // Thrown up but falls back through the bottom: 0.5 + s - s^2/2 = 0 -> s = 1 + sqrt(2).
        let (s, side) = interval_exit(0.5, 1.0, -1.0, 0.0, 10.0).unwrap();
        assert_eq!(side, -1);
        assert!((s - (1.0 + 2f64.sqrt())).abs() < 1e-14);
    }

    /// The one-sided exit gives bitwise the reference's answer on random inputs, including
    /// starts on a boundary, zero velocity and zero acceleration.
    #[test]
    fn interval_exit_matches_reference() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let pick = |rng: &mut rand_pcg::Pcg64, lo: f64, hi: f64| match rng.random_range(0..8) {
            0 => 0.0,
            1 => lo,
            2 => hi,
            _ => rng.random_range(lo..hi),
        };
        for _ in 0..200_000 {
            let (lo, hi) = (0.0, rng.random_range(0.5..3.0));
            let p0 = pick(&mut rng, lo, hi);
            let v = pick(&mut rng, -2.0, 2.0);
            let a = pick(&mut rng, -1.5, 1.5);
            assert_eq!(
                interval_exit(p0, v, a, lo, hi),
                interval_exit_reference(p0, v, a, lo, hi),
                "p0 {p0} v {v} a {a} hi {hi}"
            );
        }
    }
}
