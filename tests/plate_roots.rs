//! The oscillating-plate root finder against a brute-force scan (docs/physics.md §5.7): thousands of
//! random states at Gamma = 20, constructed near-grazing contacts, and starts just after a plate
//! collision, where a naive finder re-detects the contact it just processed or misses the
//! re-collision after a tiny recoil.
//!
//! Tolerance: roots agree to 1e-11 T, except that a root cannot be known better than the
//! round-off of the gap divided by the approach speed there (a near-grazing root with
//! |h'| = 1e-7 moves by ~1e-8 when h changes by 1e-15). The allowance is that condition number
//! times 8 ulp of the gap's largest term, for both evaluations.

use std::f64::consts::TAU;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use sidewall::predict::plate::{Oscillator, Side};

const LEVEL: f64 = 0.5;

fn paper_osc() -> Oscillator {
    Oscillator::paper(1e-13)
}

/// Independent gap evaluation (plate side), relative to the state at s = 0, without cancellation.
struct RefGap {
    h0: f64,
    w0: f64,
    o: Oscillator,
    ph: f64,
}

impl RefGap {
    fn new(o: Oscillator, z: f64, w: f64, ph: f64, touching: bool) -> RefGap {
        let surf = LEVEL + o.amp * ph.sin();
        let h0 = if touching { 0.0 } else { z - surf };
        RefGap {
            h0,
            w0: w - o.amp * o.omega * ph.cos(),
            o,
            ph,
        }
    }
    fn h(&self, s: f64) -> f64 {
        let x = self.o.omega * s;
        let sxm = if x.abs() < 1e-3 {
            -x * x * x / 6.0 + x.powi(5) / 120.0
        } else {
            x.sin() - x
        };
        let cm1 = -2.0 * (0.5 * x).sin().powi(2);
        self.h0 + self.w0 * s
            - 0.5 * self.o.g * s * s
            - self.o.amp * (self.ph.sin() * cm1 + self.ph.cos() * sxm)
    }
    fn dh(&self, s: f64) -> f64 {
        self.w0 - self.o.g * s
            + self.o.amp * self.o.omega * (self.ph.cos() - (self.ph + self.o.omega * s).cos())
    }
}

/// First approaching root by dense sampling (log-spaced from 1e-14 plus uniform, plus optional
/// extra points around `focus`) and bisection.
fn brute_first_root(g: &RefGap, s_max: f64, focus: Option<f64>) -> Option<f64> {
    if g.h(0.0) <= 0.0 && g.dh(0.0) < 0.0 {
        return Some(0.0);
    }
    let mut pts = Vec::with_capacity(600_000);
    let n = 200_000;
    let (l0, l1) = (1e-14f64.ln(), s_max.ln());
    for k in 0..n {
        pts.push(
            (l0 + (l1 - l0) * k as f64 / (n - 1) as f64)
                .exp()
                .min(s_max),
        );
        pts.push((s_max * k as f64 / (n - 1) as f64).min(s_max));
    }
    if let Some(f) = focus {
        for k in 0..20_000 {
            let d = (1e-14f64.ln() + (1e-2f64.ln() - 1e-14f64.ln()) * k as f64 / 19_999.0).exp();
            pts.push(f - d);
            pts.push(f + d);
        }
    }
    pts.retain(|&s| (0.0..=s_max).contains(&s));
    pts.sort_by(f64::total_cmp);
    let mut prev = 0.0;
    let mut hp = g.h(0.0);
    for &s in &pts[1..] {
        let hs = g.h(s);
        if hp > 0.0 && hs <= 0.0 {
            let (mut a, mut b) = (prev, s);
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if g.h(m) > 0.0 {
                    a = m;
                } else {
                    b = m;
                }
            }
            return Some(0.5 * (a + b));
        }
        prev = s;
        hp = hs;
    }
    None
}

fn window_end(o: &Oscillator, z: f64, w: f64) -> f64 {
    // Time at which the free flight reaches LEVEL - A (the plate is then certainly hit).
    let d = z - (LEVEL - o.amp);
    (w + (w * w + 2.0 * o.g * d).sqrt()) / o.g
}

fn check(o: &Oscillator, z: f64, w: f64, ph: f64, touching: bool, focus: Option<f64>, what: &str) {
    let got = o.first_contact(Side::Plate, LEVEL, z, w, ph, touching);
    let g = RefGap::new(*o, z, w, ph, touching);
    let want = brute_first_root(&g, window_end(o, z, w) + 1e-6, focus);
    let period = TAU / o.omega;
    match (got, want) {
        (Some(a), Some(b)) => assert!(
            (a - b).abs() <= 1e-11 * period + 8.0 * f64::EPSILON * (z.abs() + o.amp + w.abs() * b + b * b) / g.dh(b).abs(),
            "{what}: z={z:e} w={w:e} phase={ph}: root {a:.15e} vs brute force {b:.15e} (h' there {:e})",
            g.dh(b)
        ),
        (a, b) => panic!("{what}: z={z:e} w={w:e} phase={ph}: engine {a:?} vs brute force {b:?}"),
    }
}

fn random_free_states(count: usize) {
    let o = paper_osc();
    let mut rng = Pcg64::seed_from_u64(7);
    for _ in 0..count {
        let ph = rng.random::<f64>() * TAU;
        let h0 = 10f64.powf(rng.random_range(-6.0..1.0));
        let z = LEVEL + o.amp * ph.sin() + h0;
        let w = rng.random_range(-8.0..8.0);
        check(&o, z, w, ph, false, None, "free");
    }
}

fn starts_right_after_a_plate_collision(count: usize) {
    let o = paper_osc();
    let mut rng = Pcg64::seed_from_u64(11);
    for k in 0..count {
        let ph = rng.random::<f64>() * TAU;
        let w_rel = 10f64.powf(rng.random_range(-7.0..0.0));
        let w = o.amp * o.omega * ph.cos() + w_rel;
        let surf = LEVEL + o.amp * ph.sin();
        // Exactly touching, or one ulp above or below the surface.
        let (z, touching) = match k % 3 {
            0 => (surf, true),
            1 => (surf + surf.abs() * f64::EPSILON, false),
            _ => (surf - surf.abs() * f64::EPSILON, false),
        };
        let got = o
            .first_contact(Side::Plate, LEVEL, z, w, ph, touching)
            .expect("a free particle lands");
        assert!(
            got > 0.0,
            "re-detected the contact just processed (phase {ph}, w_rel {w_rel:e})"
        );
        check(&o, z, w, ph, touching, None, "after contact");
    }
}

fn constructed_near_grazing_contacts(count: usize) {
    let o = paper_osc();
    let mut rng = Pcg64::seed_from_u64(13);
    let mut tested = 0;
    for k in 0..count {
        // Contact at s* with h(s*) = 0 and h'(s*) = -eps (approaching slowly) or +eps (the true
        // first contact is then the entry of the dip just before s*).
        let s_star = rng.random_range(0.05..2.0);
        let psi = rng.random::<f64>() * TAU;
        let eps = 10f64.powf(rng.random_range(-9.0..-3.0));
        let sign = if k % 2 == 0 { -1.0 } else { 1.0 };
        let z_star = LEVEL + o.amp * psi.sin();
        let w_star = o.amp * o.omega * psi.cos() + sign * eps;
        // Back to s = 0 along the free flight.
        let z0 = z_star - w_star * s_star - 0.5 * o.g * s_star * s_star;
        let w0 = w_star + o.g * s_star;
        let ph0 = (psi - o.omega * s_star).rem_euclid(TAU);
        if z0 <= LEVEL + o.amp * ph0.sin() {
            continue; // started below the plate: not a valid state
        }
        // Where h is convex at s*, the dip below zero next to s* is eps^2 / (2 h'') deep; below
        // ~1e-13 d it is under the round-off of the gap and neither finder can tell whether the
        // contact happens at all (it would be a zero-impulse graze). Such cases are undecidable
        // in f64 and are left out; concave contacts are kept at every eps.
        let h2 = -o.g + o.amp * o.omega * o.omega * psi.sin();
        if h2 > 0.0 && eps * eps / (2.0 * h2) < 1e-13 {
            continue;
        }
        tested += 1;
        check(&o, z0, w0, ph0, false, Some(s_star), "near grazing");
    }
    assert!(
        tested >= count / 4,
        "only {tested} constructed cases were decidable"
    );
}

#[test]
fn lid_contacts_match_a_scan() {
    // The lid at H - R + A sin: a particle thrown up hits it only if it gets there.
    let o = paper_osc();
    let level = 199.5;
    let mut rng = Pcg64::seed_from_u64(17);
    for _ in 0..300 {
        let ph = rng.random::<f64>() * TAU;
        let z = level - 3.0 + rng.random_range(-1.0..1.0);
        let w = rng.random_range(-1.0..6.0);
        let got = o.first_contact(Side::Lid, level, z, w, ph, false);
        // Reference: scan the lid gap directly.
        let h = |s: f64| level + o.amp * (ph + o.omega * s).sin() - (z + w * s - 0.5 * s * s);
        let s_max = 2.0 * w.max(0.0) + 1.0;
        let n = 400_000;
        let mut want = None;
        let mut prev = h(0.0);
        for k in 1..=n {
            let s = s_max * k as f64 / n as f64;
            let hs = h(s);
            if prev > 0.0 && hs <= 0.0 {
                let (mut a, mut b) = (s - s_max / n as f64, s);
                for _ in 0..100 {
                    let m = 0.5 * (a + b);
                    if h(m) > 0.0 {
                        a = m
                    } else {
                        b = m
                    }
                }
                want = Some(a);
                break;
            }
            prev = hs;
        }
        match (got, want) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-9, "lid: {a} vs {b}"),
            (None, None) => {}
            (a, b) => panic!("lid z={z} w={w} ph={ph}: engine {a:?} vs scan {b:?}"),
        }
    }
}

#[test]
fn quick_sample_of_every_family() {
    random_free_states(120);
    starts_right_after_a_plate_collision(120);
    constructed_near_grazing_contacts(120);
}

/// Thousands of states (about 20 s in release).
#[test]
#[ignore]
fn thousands_of_states() {
    random_free_states(2000);
    starts_right_after_a_plate_collision(2000);
    constructed_near_grazing_contacts(1500);
}
