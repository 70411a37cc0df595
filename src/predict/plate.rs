//! Guaranteed first-root prediction of contacts with a sinusoidally oscillating horizontal surface:
//! the bottom plate (particle above it) and the lid (particle below it). docs/physics.md §3.4-3.5.
//!
//! The gap is evaluated relative to the particle's last update, without cancellation:
//! `h(s) = h0 + w0 s - sig g s^2/2 - sig A [sin p0 (cos ws - 1) + cos p0 (sin ws - ws)]`
//! (`sig = +1` plate, `-1` lid). `h''` changes sign only where `sin(phase) = 1/Gamma`, so between
//! those phases `h'` is monotone; splitting there and at the roots of `h'` leaves monotone pieces
//! on which a root is unique and bracketed. The first decreasing piece that ends at or below zero
//! holds the first contact. Only approaching roots (`h' <= 0`) are ever returned, so the contact
//! just processed is never found again, whatever the sign of the round-off in `h(0)`.

use std::f64::consts::{PI, TAU};

/// Which side of the oscillating surface the particle is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The bottom plate: the particle is above the surface, normal +z.
    Plate,
    /// The lid: the particle is below the surface, normal -z.
    Lid,
}

/// An oscillating surface `z_s(t) = level + A sin(omega t)` under vertical gravity `g > 0`
/// (reduced units). `level` is `R` above the plate's mean for the plate (its centre height at
/// contact) and `H - R` for the lid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oscillator {
    pub amp: f64,
    pub omega: f64,
    /// Vertical component of gravity (positive).
    pub g: f64,
    /// Root polish tolerance on time.
    pub tol: f64,
}

/// Gap below which an approaching tangency counts as grazing and is skipped (docs/physics.md §4.7).
pub const GRAZE_GAP: f64 = 1e-12;
/// Relative normal speed below which a tangency counts as grazing.
pub const GRAZE_SPEED: f64 = 1e-12;

/// The gap function of one particle against one oscillating surface, relative to `s = 0`.
#[derive(Debug, Clone, Copy)]
pub struct Gap {
    pub h0: f64,
    pub w0: f64,
    sig: f64,
    g: f64,
    amp: f64,
    omega: f64,
    sin0: f64,
    cos0: f64,
    phase0: f64,
}

/// `sin x - x`, accurate for small `x`.
#[inline]
fn sin_minus_x(x: f64) -> f64 {
    if x.abs() < 1e-2 {
        let x2 = x * x;
        -x * x2 * (1.0 / 6.0 - x2 * (1.0 / 120.0 - x2 * (1.0 / 5040.0 - x2 / 362880.0)))
    } else {
        x.sin() - x
    }
}

impl Gap {
    /// Gap of a particle at height `z` (centre) with vertical velocity `w`, at plate phase `phase`,
    /// against the surface at `level + A sin(phase)`. If `touching`, the gap is exactly zero (the
    /// particle was just put onto the surface by the collision that preceded).
    pub fn new(
        osc: &Oscillator,
        side: Side,
        level: f64,
        z: f64,
        w: f64,
        phase: f64,
        touching: bool,
    ) -> Gap {
        let (sin0, cos0) = phase.sin_cos();
        let surf = level + osc.amp * sin0;
        let surf_v = osc.amp * osc.omega * cos0;
        let (sig, h0, w0) = match side {
            Side::Plate => (1.0, z - surf, w - surf_v),
            Side::Lid => (-1.0, surf - z, surf_v - w),
        };
        Gap {
            h0: if touching { 0.0 } else { h0 },
            w0,
            sig,
            g: osc.g,
            amp: osc.amp,
            omega: osc.omega,
            sin0,
            cos0,
            phase0: phase,
        }
    }

    /// sin and cos of half the phase advance `omega s / 2`: every term of h, h' and h'' follows
    /// from these by the angle-addition formulas (one `sin_cos` per evaluation point instead of
    /// up to five sines).
    #[inline]
    fn half(&self, s: f64) -> (f64, f64, f64) {
        let x = self.omega * s;
        let (sh, ch) = (0.5 * x).sin_cos();
        (x, sh, ch)
    }

    /// h(s).
    #[inline]
    pub fn h(&self, s: f64) -> f64 {
        let (x, sh, ch) = self.half(s);
        self.h_from(s, x, sh, ch)
    }

    #[inline]
    fn h_from(&self, s: f64, x: f64, sh: f64, ch: f64) -> f64 {
        let cos_m1 = -2.0 * sh * sh;
        let sin_m_x = if x.abs() < 1e-2 {
            sin_minus_x(x)
        } else {
            2.0 * sh * ch - x
        };
        self.h0 + self.w0 * s
            - self.sig
                * (0.5 * self.g * s * s + self.amp * (self.sin0 * cos_m1 + self.cos0 * sin_m_x))
    }

    /// h'(s), the normal relative velocity.
    #[inline]
    pub fn dh(&self, s: f64) -> f64 {
        let (_, sh, ch) = self.half(s);
        self.dh_from(s, sh, ch)
    }

    /// `cos p0 - cos(p0 + x) = 2 sin(p0 + x/2) sin(x/2)`, without cancellation for small x.
    #[inline]
    fn dh_from(&self, s: f64, sh: f64, ch: f64) -> f64 {
        let sin_mid = self.sin0 * ch + self.cos0 * sh;
        self.w0 + self.sig * (-self.g * s + 2.0 * self.amp * self.omega * sin_mid * sh)
    }

    /// h''(s).
    #[inline]
    pub fn d2h(&self, s: f64) -> f64 {
        let (_, sh, ch) = self.half(s);
        self.d2h_from(sh, ch)
    }

    #[inline]
    fn d2h_from(&self, sh: f64, ch: f64) -> f64 {
        let sin_end = self.sin0 * (1.0 - 2.0 * sh * sh) + self.cos0 * 2.0 * sh * ch;
        self.sig * (-self.g + self.amp * self.omega * self.omega * sin_end)
    }

    /// (h, h') at s, from one `sin_cos`.
    #[inline]
    fn h_dh(&self, s: f64) -> (f64, f64) {
        let (x, sh, ch) = self.half(s);
        (self.h_from(s, x, sh, ch), self.dh_from(s, sh, ch))
    }

    /// (h', h'') at s, from one `sin_cos`.
    #[inline]
    fn dh_d2h(&self, s: f64) -> (f64, f64) {
        let (_, sh, ch) = self.half(s);
        (self.dh_from(s, sh, ch), self.d2h_from(sh, ch))
    }
}

/// Safeguarded Newton (Numerical Recipes' `rtsafe`): root of `f` in `[a, b]` where `f(a)` and
/// `f(b)` have opposite signs (`fa_pos`: sign of `f(a)`). `f` returns (value, derivative).
/// When it ends on bisection (the bracket narrower than `tol`), it returns the bracket's end on
/// `a`'s side, not its middle: for a gap that is positive at `a`, the contact is then reported
/// at most `tol` early, never late (a late one lets the ball sink into the plate by up to
/// `tol` times its approach speed, which `plate_root_tol = 1e-10` periods showed as 7e-10 d).
fn safe_newton(
    f: impl Fn(f64) -> (f64, f64),
    mut a: f64,
    mut b: f64,
    fa_pos: bool,
    tol: f64,
) -> f64 {
    let mut x = 0.5 * (a + b);
    let mut last_step = (b - a).abs();
    for _ in 0..200 {
        let (fx, dfx) = f(x);
        if fx == 0.0 {
            return x;
        }
        if (fx > 0.0) == fa_pos {
            a = x;
        } else {
            b = x;
        }
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        let step = fx / dfx;
        let xn = x - step;
        if dfx != 0.0 && xn.is_finite() && xn > lo && xn < hi && step.abs() < 0.5 * last_step {
            if step.abs() <= tol {
                return xn;
            }
            last_step = step.abs();
            x = xn;
        } else {
            last_step = hi - lo;
            x = 0.5 * (lo + hi);
            if hi - lo <= tol {
                return a;
            }
        }
    }
    a
}

/// The ends of the pieces of `[lo, hi]` on which h' is monotone, in increasing order: the times
/// in `(lo, hi)` at which `h''` can change sign (the phase is `asin(1/Gamma)` or
/// `pi - asin(1/Gamma)`, mod 2 pi), then `hi`. Two arithmetic sequences merged as they are
/// generated, so a search allocates nothing.
struct Splits {
    /// The next time of each sequence (infinite if Gamma <= 1: h'' < 0 throughout).
    next: [f64; 2],
    step: f64,
    hi: f64,
    done: bool,
}

impl Splits {
    fn new(osc: &Oscillator, phase0: f64, lo: f64, hi: f64) -> Splits {
        let omega = osc.omega;
        // The first time after `lo` at which `phase0 + omega s` is `target (mod 2 pi)`.
        let first = |target: f64| {
            let start = phase0 + omega * lo;
            let k = ((start - target) / TAU).floor() + 1.0;
            let s = (target + TAU * k - phase0) / omega;
            if s <= lo {
                s + TAU / omega
            } else {
                s
            }
        };
        let gamma = osc.amp * omega * omega / osc.g;
        let next = if gamma > 1.0 {
            let pa = (1.0 / gamma).asin();
            [first(pa), first(PI - pa)]
        } else {
            [f64::INFINITY; 2]
        };
        Splits {
            next,
            step: TAU / omega,
            hi,
            done: false,
        }
    }
}

impl Iterator for Splits {
    type Item = f64;

    fn next(&mut self) -> Option<f64> {
        let k = usize::from(self.next[1] < self.next[0]);
        let s = self.next[k];
        if s < self.hi {
            self.next[k] += self.step;
            Some(s)
        } else if self.done {
            None
        } else {
            self.done = true;
            Some(self.hi)
        }
    }
}

/// Time at which the free parabola `z(s) = z0 + w s - g s^2/2` first passes `level` going down.
#[inline]
fn descend_to(z0: f64, w: f64, g: f64, level: f64) -> f64 {
    super::quadratic_gap_time(z0 - level, w, -g).unwrap_or(0.0)
}

impl Oscillator {
    /// The paper's drive in reduced units (d = g = 1): Gamma = 20 at f = 50 Hz for d = 1.6 mm,
    /// i.e. f* = f sqrt(d/g) = 0.63855, with a root tolerance of `tol_periods` drive periods.
    /// For tests and benches.
    pub fn paper(tol_periods: f64) -> Oscillator {
        let omega = TAU * 0.63855;
        Oscillator {
            amp: 20.0 / (omega * omega),
            omega,
            g: 1.0,
            tol: tol_periods * TAU / omega,
        }
    }

    /// First approaching contact of a particle (centre height `z`, vertical velocity `w`, plate
    /// phase `phase` at `s = 0`) with the surface at `level + A sin`, or `None`.
    pub fn first_contact(
        &self,
        side: Side,
        level: f64,
        z: f64,
        w: f64,
        phase: f64,
        touching: bool,
    ) -> Option<f64> {
        let (g, a) = (self.g, self.amp);
        let mut windows = [(0.0, 0.0); 2];
        let n_windows;
        match side {
            Side::Plate => {
                // Contact needs z(s) <= level + A; it is certain before z(s) reaches level - A.
                let top = level + a + 1e-9;
                let s_hi = descend_to(z, w, g, level - a - 1e-9);
                if z > top {
                    windows[0] = (descend_to(z, w, g, top), s_hi);
                    n_windows = 1;
                } else {
                    // Skip an upward excursion above the band (a bounce).
                    let d = w * w - 2.0 * g * (top - z);
                    if w > 0.0 && d > 0.0 {
                        let root = w + d.sqrt();
                        windows[0] = (0.0, 2.0 * (top - z) / root);
                        windows[1] = (root / g, s_hi);
                        n_windows = 2;
                    } else {
                        windows[0] = (0.0, s_hi);
                        n_windows = 1;
                    }
                }
            }
            Side::Lid => {
                // Contact needs z(s) >= level - A.
                let bottom = level - a - 1e-9;
                if z >= bottom {
                    windows[0] = (0.0, descend_to(z, w, g, bottom));
                } else {
                    let d = w * w - 2.0 * g * (bottom - z);
                    if w <= 0.0 || d < 0.0 {
                        return None;
                    }
                    let root = w + d.sqrt();
                    windows[0] = (2.0 * (bottom - z) / root, root / g);
                }
                n_windows = 1;
            }
        }
        // The gap (one sin_cos) only once a contact is possible: most lid checks end above.
        let gap = Gap::new(self, side, level, z, w, phase, touching);
        for &(lo, hi) in &windows[..n_windows] {
            if let Some(s) = self.scan(&gap, lo, hi) {
                return Some(s);
            }
        }
        None
    }

    /// A conservative lower bound on the time of first contact of a particle above the plate
    /// (centre height `z`, vertical velocity `w`, plate phase `phase`): no contact, approaching
    /// or not, happens before it. Costs one `sin_cos`, against a dozen sines for the exact
    /// root, so the engine searches the root only if it could be the particle's next event.
    ///
    /// The plate's height is at most `A sin p0 + A w cos p0 s + A w^2 s^2 / 2` (its acceleration
    /// is at most `A w^2`) and never above `A`, so the gap is at least the larger of two downward
    /// parabolas; their first zeros bound the contact from below. A safety margin of
    /// `1e-9 s + 10 tol` covers the root polish tolerance and round-off. Returns 0 when the
    /// particle is touching or overlapping.
    pub fn plate_contact_bound(
        &self,
        level: f64,
        z: f64,
        w: f64,
        phase: f64,
        touching: bool,
    ) -> f64 {
        if touching {
            return 0.0;
        }
        let a = self.amp;
        let (sin0, cos0) = phase.sin_cos();
        let h0 = z - level - a * sin0;
        if h0 <= 0.0 {
            return 0.0;
        }
        let accel = self.g + a * self.omega * self.omega;
        let mut s = super::quadratic_gap_time(h0, w - a * self.omega * cos0, -accel).unwrap_or(0.0);
        let above = z - level - a;
        if above > 0.0 {
            s = s.max(super::quadratic_gap_time(above, w, -self.g).unwrap_or(0.0));
        }
        (s * (1.0 - 1e-9) - 10.0 * self.tol).max(0.0)
    }

    /// Scan `[lo, hi]` for the first approaching root of `gap` (docs/physics.md §3.5 steps 2-4).
    /// Each end of a piece gets (h, h') from one `sin_cos`, kept for the piece on either side.
    fn scan(&self, gap: &Gap, lo: f64, hi: f64) -> Option<f64> {
        if hi < lo {
            return None;
        }
        let dh2 = |s: f64| gap.dh_d2h(s);
        let dh1 = |s: f64| gap.h_dh(s);
        // A point of the scan: (s, h(s), h'(s)).
        let at = |s: f64| {
            let (h, dh) = gap.h_dh(s);
            (s, h, dh)
        };
        let mut start = at(lo);
        for q in Splits::new(self, gap.phase0, lo, hi) {
            let (p, _, dp) = start;
            let end = at(q);
            let dq = end.2;
            // h' is monotone on [p, q]: at most one root, which splits it into monotone pieces.
            let mut pieces = [(start, end), (end, end)];
            let mut n_pieces = 1;
            if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
                let mid = at(safe_newton(dh2, p, q, dp > 0.0, self.tol));
                pieces = [(start, mid), (mid, end)];
                n_pieces = 2;
            }
            for &((a, ha, da), (b, hb, db)) in &pieces[..n_pieces] {
                if da + db >= 0.0 {
                    continue; // increasing (or flat) piece: no approaching root
                }
                if hb > 0.0 {
                    continue;
                }
                if ha <= 0.0 {
                    return Some(a); // round-off overlap while approaching: collide now
                }
                let root = safe_newton(dh1, a, b, true, self.tol);
                // A tangency (the piece ends at a minimum of h at round-off depth, and the
                // approach speed at the root is zero to round-off) gives no impulse: skip it.
                // The approach speed is judged at the root, not at the minimum, where h' = 0
                // by construction (docs/physics.md §3.5, "Grazing").
                if hb >= -GRAZE_GAP && db.abs() < GRAZE_SPEED && gap.dh(root).abs() < GRAZE_SPEED {
                    continue;
                }
                return Some(root);
            }
            start = end;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn osc() -> Oscillator {
        // Paper: Gamma = 20, f* = 0.63855 -> omega = 4.01211, A = 1.24245 (g = d = 1); a time
        // tolerance of 1e-13 (reduced).
        Oscillator::paper(1e-13 * 0.63855)
    }

    #[test]
    fn gap_matches_direct_formula() {
        let o = osc();
        let (z, w, ph) = (3.0, -1.3, 0.7);
        let gap = Gap::new(&o, Side::Plate, 0.5, z, w, ph, false);
        for s in [0.0, 1e-9, 0.01, 0.3, 1.7] {
            let direct = z + w * s - 0.5 * s * s - 0.5 - o.amp * (ph + o.omega * s).sin();
            assert!((gap.h(s) - direct).abs() < 1e-12, "s = {s}");
            let ddirect = w - s - o.amp * o.omega * (ph + o.omega * s).cos();
            assert!((gap.dh(s) - ddirect).abs() < 1e-12);
        }
        let lid = Gap::new(&o, Side::Lid, 199.5, 190.0, 3.0, ph, false);
        for s in [0.0, 0.2, 1.1] {
            let direct = 199.5 + o.amp * (ph + o.omega * s).sin() - (190.0 + 3.0 * s - 0.5 * s * s);
            assert!((lid.h(s) - direct).abs() < 1e-11);
        }
    }

    #[test]
    fn static_plate_drop() {
        // A = 0: h = 1 - s^2/2 -> s = sqrt 2.
        let o = Oscillator {
            amp: 0.0,
            omega: 1.0,
            g: 1.0,
            tol: 1e-14,
        };
        let s = o
            .first_contact(Side::Plate, 0.5, 1.5, 0.0, 0.0, false)
            .unwrap();
        assert!((s - 2f64.sqrt()).abs() < 1e-13);
    }

    #[test]
    fn no_redetection_after_contact() {
        let o = osc();
        for ph in [0.0, 0.5, 1.5, 3.0, 4.5] {
            let surf_v = o.amp * o.omega * f64::cos(ph);
            let z = 0.5 + o.amp * f64::sin(ph);
            let s = o
                .first_contact(Side::Plate, 0.5, z, surf_v + 0.3, ph, true)
                .unwrap();
            assert!(s > 1e-3, "phase {ph}: re-detected at {s}");
        }
    }

    /// The merged split times are those of the two phase sequences, found here one k at a
    /// time and sorted, and end with `hi`.
    #[test]
    fn splits_are_the_sorted_phase_times() {
        use rand::{Rng, SeedableRng};
        let o = osc();
        let gamma = o.amp * o.omega * o.omega / o.g;
        let pa = (1.0 / gamma).asin();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        for _ in 0..20_000 {
            let ph = rng.random_range(0.0..TAU);
            let lo = rng.random_range(0.0..3.0);
            let hi = lo + rng.random_range(0.0..10.0f64).powi(2);
            let mut want = Vec::new();
            for target in [pa, PI - pa] {
                for k in -2..200 {
                    let s = (target + TAU * f64::from(k) - ph) / o.omega;
                    if s > lo && s < hi {
                        want.push(s);
                    }
                }
            }
            want.sort_by(f64::total_cmp);
            if want
                .iter()
                .any(|s| (s - lo).abs() < 1e-9 || (s - hi).abs() < 1e-9)
            {
                continue; // on an end, up to round-off
            }
            want.push(hi);
            let got: Vec<f64> = Splits::new(&o, ph, lo, hi).collect();
            assert_eq!(got.len(), want.len(), "phase {ph}, [{lo}, {hi}]");
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-11 * (1.0 + w), "{g} vs {w}");
            }
        }
        // Gamma <= 1: h'' < 0 throughout, one piece.
        let calm = Oscillator { amp: 0.01, ..o };
        assert_eq!(
            Splits::new(&calm, 0.3, 0.0, 50.0).collect::<Vec<_>>(),
            vec![50.0]
        );
    }

    #[test]
    fn plate_bound_never_passes_a_contact() {
        use rand::{Rng, SeedableRng};
        // Random states in and above the plate's band; the bound must not exceed the exact first
        // root, nor the first time a fine scan finds the gap closed (any contact at all).
        let o = osc();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let (mut found, mut useful) = (0, 0);
        for _ in 0..20_000 {
            let ph = rng.random_range(0.0..TAU);
            let surf = 0.5 + o.amp * ph.sin();
            let z = surf + rng.random_range(0.0..4.0f64).powi(3) / 16.0;
            let w = rng.random_range(-4.0..4.0);
            let bound = o.plate_contact_bound(0.5, z, w, ph, false);
            assert!(bound >= 0.0);
            let gap = Gap::new(&o, Side::Plate, 0.5, z, w, ph, false);
            let step = 1e-3;
            let mut s = 0.0;
            while s < bound {
                assert!(gap.h(s) > 0.0, "gap closed at {s} before the bound {bound}");
                s += step;
            }
            if let Some(root) = o.first_contact(Side::Plate, 0.5, z, w, ph, false) {
                found += 1;
                assert!(bound <= root, "bound {bound} after the root {root}");
                if bound > 0.5 * root {
                    useful += 1;
                }
            }
        }
        // The bound must also be worth having: at least half the bound on most roots.
        assert!(found > 10_000 && useful * 2 > found, "{useful} of {found}");
    }
}
