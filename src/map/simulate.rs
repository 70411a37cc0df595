//! The map's two simulators: [`simulate_plain`], the obvious loop kept as the reference, and
//! [`simulate_fast`], which fills whole decay runs between kicks at once; and the random streams
//! they draw from.

use rand::{Rng, SeedableRng};
use rand_distr::{Exp1, StandardNormal};

use super::exact::check;
use crate::analysis::MapMethod;
use crate::analysis::{AnalysisError, Axis, Histogram, Moments};
use crate::scene::SimRng;

/// Random stream `stream` of `seed` (PCG-64 streams are independent sequences).
pub fn map_rng(seed: u64, stream: u64) -> SimRng {
    // Expand the seed to PCG's 128-bit state with SplitMix64 steps.
    let mut z = seed;
    let mut next = || {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut x = z;
        x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        x ^ (x >> 31)
    };
    let state = ((next() as u128) << 64) | next() as u128;
    SimRng::new(state, stream as u128)
}

/// The reference simulator: one iteration at a time.
pub fn simulate_plain(
    damping: f64,
    p: f64,
    iterations: u64,
    rng: &mut SimRng,
    hist: &mut Histogram,
    moments: &mut Moments,
) -> Result<(), AnalysisError> {
    check(damping, p)?;
    let r = (-damping).exp();
    let mut v: f64 = rng.sample(StandardNormal);
    for _ in 0..iterations {
        hist.fill(v);
        moments.push(v);
        if rng.random::<f64>() < p {
            v = rng.sample(StandardNormal);
        } else {
            v *= r;
        }
    }
    Ok(())
}

/// A symmetric uniform axis seen as bins in |v|: edges `E_0 = 0 < E_1 < ... < E_m` and, for
/// |v|-bin j, the histogram bins for v >= 0 and v < 0.
struct Folded {
    /// ln E_j for j >= 1 (index 0 unused).
    ln_edge: Vec<f64>,
    /// 1 / width of the |v| bins above the first.
    inv_w: f64,
    /// E_1 (first |v| edge).
    first: f64,
    m: usize,
    centred: bool,
    half: usize,
}

impl Folded {
    fn new(axis: &Axis) -> Option<Folded> {
        let (lo, hi, bins) = match *axis {
            Axis::Uniform { lo, hi, bins } => (lo, hi, bins),
            Axis::Asinh { .. } => return None,
        };
        if (lo + hi).abs() > 1e-12 * hi.abs() {
            return None;
        }
        let w = (hi - lo) / bins as f64;
        let centred = bins % 2 == 1;
        let half = bins / 2;
        // |v| bins: centred: [0, w/2), [w/2, 3w/2), ...; symmetric: [0, w), [w, 2w), ...
        let m = if centred { half + 1 } else { half };
        let first = if centred { 0.5 * w } else { w };
        let edge = |j: usize| first + (j as f64 - 1.0) * w;
        let ln_edge = (0..=m)
            .map(|j| {
                if j == 0 {
                    f64::NEG_INFINITY
                } else {
                    edge(j).ln()
                }
            })
            .collect();
        Some(Folded {
            ln_edge,
            inv_w: 1.0 / w,
            first,
            m,
            centred,
            half,
        })
    }

    /// |v|-bin of `e >= 0` (m: beyond the range).
    #[inline]
    fn bin_of(&self, e: f64) -> usize {
        if e < self.first {
            0
        } else {
            (((e - self.first) * self.inv_w) as usize + 1).min(self.m)
        }
    }

    #[inline]
    fn index(&self, j: usize, negative: bool) -> usize {
        if self.centred {
            if negative {
                self.half - j
            } else {
                self.half + j
            }
        } else if negative {
            self.half - 1 - j
        } else {
            self.half + j
        }
    }
}

/// Run lengths whose exp(-gamma L) [`simulate_fast`] looks up instead of computing.
const RUN_TABLE: u64 = 2048;
/// Runs whose moment sums [`simulate_fast`] adds up plainly before adding them to the
/// compensated sums: the plain sum of 256 terms keeps about 1e-15 of its value, and the
/// compensated additions (a tenth of the instructions per run) happen 256 times less often.
const MOMENT_BLOCK: u32 = 256;

/// The fast simulator: between kicks the velocity is the geometric sequence g e^{-gamma k}, so it
/// draws the kick g ~ N(0, 1) and the run length L (P(L = l) = p (1 - p)^{l - 1}, from an
/// exponential variate) and adds the run's counts bin by bin: the number of k >= 0 with
/// g e^{-gamma k} >= x is K(x) = floor((ln|g| - ln x) / gamma) + 1, and |v|-bin [E_j, E_{j+1})
/// gets K(E_j) - K(E_{j+1}) of the L values. Moments of the run in closed form (geometric sums).
/// Statistically identical to [`simulate_plain`] (it consumes randomness differently); gamma = 0
/// gives runs of exactly constant v. Axes other than a symmetric uniform one fall back to filling
/// each value. One loop, kept whole: it is the map's hot path (10^9 iterations a second).
pub fn simulate_fast(
    damping: f64,
    p: f64,
    iterations: u64,
    rng: &mut SimRng,
    hist: &mut Histogram,
    moments: &mut Moments,
) -> Result<(), AnalysisError> {
    check(damping, p)?;
    let folded = Folded::new(&hist.axis);
    let r = (-damping).exp();
    let inv_damping = 1.0 / damping;
    // 1 / -ln(1 - p), the mean of the exponential variate that gives the run length (p = 1:
    // every iteration is a kick).
    let inv_rate = if p < 1.0 { -1.0 / (1.0 - p).ln() } else { 0.0 };
    let (d1, d2, d4) = (1.0 - r, 1.0 - r * r, 1.0 - r.powi(4));
    // exp(-gamma L) by run length L, the same values as computed one at a time (a run is longer
    // than the table with probability (1 - p)^RUN_TABLE, 1e-9 at the paper's p).
    let decay_of = |l: u64| (-damping * l as f64).exp();
    let decay: Vec<f64> = (0..=RUN_TABLE.min(iterations)).map(decay_of).collect();
    // The moments' sums over up to MOMENT_BLOCK runs, added to the compensated sums at once.
    let mut block = (0u64, 0.0f64, 0.0f64, 0.0f64);
    let mut runs = 0;
    // ln E_j / gamma for the |v| edges.
    let lg: Vec<f64> = folded
        .as_ref()
        .filter(|_| damping > 0.0)
        .map(|f| f.ln_edge.iter().map(|x| x * inv_damping).collect())
        .unwrap_or_default();
    let mut left = iterations;
    while left > 0 {
        let g: f64 = rng.sample(StandardNormal);
        // Failures before the next kick: floor(X / -ln(1 - p)) with X ~ Exp(1) is geometric,
        // P(extra >= k) = P(X >= -k ln(1 - p)) = (1 - p)^k. The ziggurat draws X without a
        // logarithm in all but its rare tail cases (inversion, ln U, cost a tenth of the run).
        let extra = if p < 1.0 {
            (rng.sample::<f64, _>(Exp1) * inv_rate) as u64
        } else {
            0
        };
        let l = extra.min(left - 1) + 1;
        left -= l;
        // Moments: sum_{k<L} r^{jk} = (1 - r^{jL}) / (1 - r^j).
        let g2 = g * g;
        let (s1, s2, s4) = if damping == 0.0 {
            (g * l as f64, g2 * l as f64, g2 * g2 * l as f64)
        } else {
            let x = decay
                .get(l as usize)
                .copied()
                .unwrap_or_else(|| decay_of(l));
            let x2 = x * x;
            (
                g * (1.0 - x) / d1,
                g2 * (1.0 - x2) / d2,
                g2 * g2 * (1.0 - x2 * x2) / d4,
            )
        };
        block = (block.0 + l, block.1 + s1, block.2 + s2, block.3 + s4);
        runs += 1;
        if runs == MOMENT_BLOCK || left == 0 {
            moments.add_sums(block.0, block.1, block.2, block.3);
            block = (0, 0.0, 0.0, 0.0);
            runs = 0;
        }
        let Some(f) = &folded else {
            let mut v = g;
            for _ in 0..l {
                hist.fill(v);
                v *= r;
            }
            continue;
        };
        if g.is_nan() {
            hist.invalid += l;
            continue;
        }
        let e = g.abs();
        let neg = g < 0.0;
        let top = f.bin_of(e);
        if damping == 0.0 {
            if top == f.m {
                if neg {
                    hist.underflow += l;
                } else {
                    hist.overflow += l;
                }
            } else {
                hist.counts[f.index(top, neg)] += l;
            }
            continue;
        }
        // In units of gamma: the run reaches |v| = E_j after t_j = (ln|g| - ln E_j) / gamma
        // iterations, so K(E_j) = floor(t_j) + 1 for t_j >= 0, capped at L.
        let te = e.ln() * inv_damping;
        let mut j = top;
        let mut prev = 0;
        if top == f.m {
            prev = k_of(te - lg[f.m], l);
            if neg {
                hist.underflow += prev;
            } else {
                hist.overflow += prev;
            }
            j = f.m - 1;
        }
        // The run's histogram bins from |v|-bin j down to 0: base + j ... base (v >= 0) or
        // base - j ... base (v < 0), each side filled by its own copy of the loop.
        let base = f.index(0, neg);
        let edges = lg[1..=j].iter().rev();
        if neg {
            fill_run(hist.counts[base - j..=base].iter_mut(), edges, te, l, prev);
        } else {
            fill_run(
                hist.counts[base..=base + j].iter_mut().rev(),
                edges,
                te,
                l,
                prev,
            );
        }
    }
    Ok(())
}

/// K(E) = floor(t) + 1 values of a run of `l` reach |v| >= E, where t = (ln|g| - ln E) / gamma
/// (0 if t < 0, at most `l`). Below L - 1, t fits an i64, whose conversion is one instruction
/// (the saturating one to u64 took a dozen, in the hottest loop).
#[inline(always)]
fn k_of(t: f64, l: u64) -> u64 {
    if t < 0.0 {
        0
    } else if t >= (l - 1) as f64 {
        l
    } else {
        t as i64 as u64 + 1
    }
}

/// Add a run's counts to its histogram bins, given in order of decreasing |v| (|v|-bins j, j -
/// 1, ..., 0), with `edges` the ln E / gamma of their lower edges but the last (E_0 = 0, which
/// every value reaches), and `prev` values already counted above bin j: bin k gets K(E_k) -
/// K(E_{k+1}). Stops once all `l` are counted.
#[inline(always)]
fn fill_run<'a>(
    bins: impl Iterator<Item = &'a mut u64>,
    mut edges: impl Iterator<Item = &'a f64>,
    te: f64,
    l: u64,
    mut prev: u64,
) {
    for c in bins {
        let cur = edges.next().map_or(l, |&lg| k_of(te - lg, l));
        *c += cur - prev;
        prev = cur;
        if prev >= l {
            break;
        }
    }
}

/// Simulate one block with the chosen method.
pub fn simulate(
    method: MapMethod,
    damping: f64,
    p: f64,
    iterations: u64,
    rng: &mut SimRng,
    hist: &mut Histogram,
    moments: &mut Moments,
) -> Result<(), AnalysisError> {
    match method {
        MapMethod::Plain => simulate_plain(damping, p, iterations, rng, hist, moments),
        MapMethod::Fast => simulate_fast(damping, p, iterations, rng, hist, moments),
    }
}

/// Convenience for tests and benches: a fresh seeded stream (`SimRng::seed_from_u64`).
pub fn seeded(seed: u64) -> SimRng {
    SimRng::seed_from_u64(seed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::exact::map_axis;
    use rand::Rng;
    use rand_distr::StandardNormal;

    #[test]
    fn fast_matches_plain_for_gamma_zero_in_structure() {
        // gamma = 0: every run is a constant, so only as many bins are hit as there were kicks.
        let axis = map_axis(0.0, 0.01);
        let mut h = Histogram::new(axis);
        let mut m = Moments::default();
        let mut rng = seeded(3);
        simulate_fast(0.0, 0.01, 1_000, &mut rng, &mut h, &mut m).unwrap();
        assert_eq!(h.entries(), 1_000);
        assert_eq!(m.count, 1_000);
        let hit = h.counts.iter().filter(|&&c| c > 0).count();
        assert!(hit <= 30, "{hit} bins hit by ~10 runs");
    }

    #[test]
    fn fast_run_counts_match_a_direct_loop() {
        // One long run, no kicks (p tiny): the fast bin counting equals filling each value.
        // Several seeds, so that kicks of both signs occur, and a narrow axis (|v| < 1), so
        // that runs starting beyond it (the under- and overflow) occur too.
        let (mut neg, mut pos, mut beyond) = (0, 0, 0);
        for damping in [0.003, 0.01, 0.2] {
            let axes = [
                map_axis(damping, 0.01),
                Axis::symmetric(0.05, 100).unwrap(),
                Axis::centred(0.01, 100).unwrap(),
            ];
            for axis in axes {
                for seed in 11..19 {
                    let mut fast = Histogram::new(axis);
                    let mut m = Moments::default();
                    let mut rng = seeded(seed);
                    simulate_fast(damping, 1e-12, 2_000, &mut rng, &mut fast, &mut m).unwrap();
                    let mut rng = seeded(seed);
                    let g: f64 = rng.sample(StandardNormal);
                    let mut direct = Histogram::new(axis);
                    let mut md = Moments::default();
                    let mut v = g;
                    for _ in 0..2_000 {
                        direct.fill(v);
                        md.push(v);
                        v *= (-damping).exp();
                    }
                    let diff: u64 = fast
                        .counts
                        .iter()
                        .zip(&direct.counts)
                        .map(|(a, b)| a.abs_diff(*b))
                        .sum();
                    // Values landing exactly on an edge may be counted on either side.
                    let case = format!("damping {damping}, seed {seed}, axis {axis:?}");
                    assert!(diff <= 4, "{case}: {diff} counts differ");
                    let outside = |h: &Histogram| h.underflow + h.overflow;
                    assert!(outside(&fast).abs_diff(outside(&direct)) <= 1, "{case}");
                    assert_eq!(fast.entries(), direct.entries(), "{case}");
                    assert!((m.mean_sq() / md.mean_sq() - 1.0).abs() < 1e-10, "{case}");
                    assert!((m.kurtosis() / md.kurtosis() - 1.0).abs() < 1e-10, "{case}");
                    if g < 0.0 {
                        neg += 1;
                    } else {
                        pos += 1;
                    }
                    beyond += u32::from(outside(&direct) > 0);
                }
            }
        }
        assert!(neg > 0 && pos > 0 && beyond > 0, "{neg} {pos} {beyond}");
    }
}
