//! The paper's discrete map model of a damped, driven particle (van Zon et al. 2004, Fig. 4):
//! v_{n+1} = v_n e^{-gamma}, except that with probability p per iteration v_{n+1} is replaced by a
//! fresh N(0, 1) draw; v_0 ~ N(0, 1); the histogram collects v_0 .. v_{n-1}.
//!
//! Owns the two simulators ([`simulate_plain`], the obvious loop kept as the reference, and
//! [`simulate_fast`], which fills whole decay runs at once), the exact stationary distribution,
//! block-wise Monte Carlo runs reported as a [`MeasurementResult`], tests of Monte Carlo
//! histograms against the exact distribution, and a convergence report.
//!
//! Exact distribution. Let K_n be the number of iterations since the last kick (K_n = 0 when v_n
//! itself is a fresh draw, which happens with probability p independently of the past). Then
//! K_n = 0 with probability p and K_n = K_{n-1} + 1 otherwise, so in the stationary state
//! P(K = k) = p (1 - p)^k, k >= 0 (the kicked value itself is recorded, at k = 0), and
//! v = g e^{-gamma K} with g ~ N(0, 1) independent of K. Hence
//!   P(lo <= v < hi) = sum_k p (1 - p)^k [Phi(hi e^{gamma k}) - Phi(lo e^{gamma k})],
//!   f(v) = sum_k p (1 - p)^k e^{gamma k} phi(v e^{gamma k}),
//!   <v^2> = p / (1 - (1 - p) e^{-2 gamma}),  <v^4> = 3 p / (1 - (1 - p) e^{-4 gamma}).
//! (v_0 is a fresh draw, so the chain starts at K = 0 rather than in the stationary state; the
//! bias this leaves in a run of n iterations is O(1 / (p n)).)
//!
//! Correlations: consecutive values are strongly correlated (a run of ~1/p iterations stays in one
//! or a few neighbouring bins), so Poisson errors and a Pearson chi-square are far too optimistic.
//! Errors and tests use independent blocks (independent random streams): Hotelling's T^2 over the
//! block histograms (see [`super::special`]).

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_distr::{Exp1, StandardNormal};
use serde::{Deserialize, Serialize};

use super::histogram::{Axis, Histogram, Moments};
use super::measure::{Block, MeasurementResult, Source};
use super::special::{hotelling_one_sample, hotelling_two_sample, normal_interval, TestResult};
use super::AnalysisError;
use crate::scene::SimRng;

/// Which simulator to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapMethod {
    Plain,
    Fast,
}

/// A map-model run. Defaults: the paper's p = 0.01 and 10^9 iterations, gamma = 0.01, 20 blocks,
/// seed 1, the fast simulator, all available threads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapParams {
    /// Damping per iteration.
    pub gamma: f64,
    /// Kick probability per iteration.
    pub p: f64,
    /// Total iterations (shared among the blocks).
    pub iterations: u64,
    /// Independent blocks (each its own random stream and fresh v_0).
    pub blocks: u32,
    pub seed: u64,
    pub method: MapMethod,
    /// Worker threads (0: all available). Blocks are independent streams, so the result does not
    /// depend on it.
    pub threads: usize,
}

impl Default for MapParams {
    fn default() -> MapParams {
        MapParams {
            gamma: 0.01,
            p: 0.01,
            iterations: 1_000_000_000,
            blocks: 20,
            seed: 1,
            method: MapMethod::Fast,
            threads: 0,
        }
    }
}

/// The parameters of a map run, as recorded in its [`MeasurementResult`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapInfo {
    pub gamma: f64,
    pub p: f64,
    pub iterations: u64,
    pub method: MapMethod,
}

fn check(gamma: f64, p: f64) -> Result<(), AnalysisError> {
    if !(gamma >= 0.0 && gamma.is_finite()) {
        return Err(AnalysisError::InvalidParameter(format!(
            "map gamma = {gamma}: must be >= 0"
        )));
    }
    if !(p > 0.0 && p <= 1.0) {
        return Err(AnalysisError::InvalidParameter(format!(
            "map p = {p}: must be in (0, 1]"
        )));
    }
    Ok(())
}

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

/// `<v^2>` of the stationary map: p / (1 - (1 - p) e^{-2 gamma}).
pub fn exact_second_moment(gamma: f64, p: f64) -> f64 {
    p / (1.0 - (1.0 - p) * (-2.0 * gamma).exp())
}

/// `<v^4>` of the stationary map: 3 p / (1 - (1 - p) e^{-4 gamma}).
pub fn exact_fourth_moment(gamma: f64, p: f64) -> f64 {
    3.0 * p / (1.0 - (1.0 - p) * (-4.0 * gamma).exp())
}

/// sigma = <v^2>^{1/2} of the stationary map.
pub fn exact_sigma(gamma: f64, p: f64) -> f64 {
    exact_second_moment(gamma, p).sqrt()
}

/// `<v^4> / <v^2>^2` of the stationary map (3 at gamma = 0).
pub fn exact_kurtosis(gamma: f64, p: f64) -> f64 {
    let m2 = exact_second_moment(gamma, p);
    exact_fourth_moment(gamma, p) / (m2 * m2)
}

/// Weights below this are dropped from the mixture sums (the brief's truncation, (1-p)^k < 1e-17).
const TRUNCATE: f64 = 1e-17;
/// |x| beyond which phi(x) and the normal tails are zero in f64 for our purposes.
const NORMAL_EDGE: f64 = 40.0;

/// Exact stationary density f(v) = sum_k p (1 - p)^k e^{gamma k} phi(v e^{gamma k}).
/// Infinite at v = 0 when (1 - p) e^{gamma} >= 1.
pub fn exact_density(gamma: f64, p: f64, v: f64) -> f64 {
    let phi = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    if gamma == 0.0 {
        return phi(v);
    }
    let q = (1.0 - p) * gamma.exp();
    if v == 0.0 {
        return if q < 1.0 {
            p * phi(0.0) / (1.0 - q)
        } else {
            f64::INFINITY
        };
    }
    let mut sum = 0.0;
    let mut w = p; // p (1 - p)^k
    let mut s = 1.0; // e^{gamma k}
    let growth = gamma.exp();
    loop {
        let x = v.abs() * s;
        if x > NORMAL_EDGE {
            break;
        }
        sum += w * s * phi(x);
        // Stop when the weight bound p ((1-p) e^gamma)^k is negligible.
        if w * s < TRUNCATE * p && w < TRUNCATE * p {
            break;
        }
        w *= 1.0 - p;
        s *= growth;
        if w == 0.0 {
            break;
        }
    }
    sum
}

/// Exact P(lo <= v < hi) for the stationary map.
pub fn exact_bin_probability(gamma: f64, p: f64, lo: f64, hi: f64) -> f64 {
    let probs = exact_bin_probabilities(gamma, p, &[lo, hi]);
    probs.bins[0]
}

/// Exact probabilities of the bins between consecutive `edges` (increasing), and of the values
/// below the first and at or above the last edge.
#[derive(Debug, Clone, PartialEq)]
pub struct BinProbabilities {
    pub below: f64,
    pub bins: Vec<f64>,
    pub above: f64,
}

/// Exact bin probabilities: sum_k p (1-p)^k [Phi(hi e^{gamma k}) - Phi(lo e^{gamma k})], truncated
/// once (1 - p)^k < 1e-17, or earlier once every scaled edge is beyond +-40 (or zero), when the
/// brackets no longer change and the remaining weight (1 - p)^k is added in one go.
pub fn exact_bin_probabilities(gamma: f64, p: f64, edges: &[f64]) -> BinProbabilities {
    // Pad with the infinite edges so that the tails are bins too.
    let mut e = Vec::with_capacity(edges.len() + 2);
    e.push(f64::NEG_INFINITY);
    e.extend_from_slice(edges);
    e.push(f64::INFINITY);
    let n = e.len() - 1;
    let mut prob = vec![0.0; n];
    let mut remaining = 1.0; // (1 - p)^k
    let mut s = 1.0; // e^{gamma k}
    let growth = gamma.exp();
    loop {
        let settled = gamma == 0.0
            || e.iter()
                .all(|&x| x == 0.0 || x.is_infinite() || (x * s).abs() > NORMAL_EDGE);
        // Once settled, the brackets are the same for every later k: add all remaining weight.
        let weight = if settled { remaining } else { p * remaining };
        for j in 0..n {
            let (a, b) = (e[j] * s, e[j + 1] * s);
            // A bin entirely beyond +-40 after scaling contributes nothing.
            if a > NORMAL_EDGE || b < -NORMAL_EDGE {
                continue;
            }
            prob[j] += weight * normal_interval(a, b);
        }
        if settled {
            break;
        }
        remaining *= 1.0 - p;
        s *= growth;
        if remaining < TRUNCATE {
            break;
        }
    }
    BinProbabilities {
        below: prob[0],
        above: prob[n - 1],
        bins: prob[1..n - 1].to_vec(),
    }
}

/// The histogram axis a map run uses: bins of width 0.1 sigma_exact, one centred on zero, over
/// |v| < 12.05 sigma_exact. Aligned with the measurement's c-bins (width 0.1, centred), so that
/// rescaling by the sample sigma hardly splits bins; the fast filler supports it.
pub fn map_axis(gamma: f64, p: f64) -> Axis {
    let w = 0.1 * exact_sigma(gamma, p);
    Axis::Uniform {
        lo: -120.5 * w,
        hi: 120.5 * w,
        bins: 241,
    }
}

/// The reference simulator: one iteration at a time.
pub fn simulate_plain(
    gamma: f64,
    p: f64,
    iterations: u64,
    rng: &mut SimRng,
    hist: &mut Histogram,
    moments: &mut Moments,
) -> Result<(), AnalysisError> {
    check(gamma, p)?;
    let r = (-gamma).exp();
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
/// each value.
pub fn simulate_fast(
    gamma: f64,
    p: f64,
    iterations: u64,
    rng: &mut SimRng,
    hist: &mut Histogram,
    moments: &mut Moments,
) -> Result<(), AnalysisError> {
    check(gamma, p)?;
    let folded = Folded::new(&hist.axis);
    let r = (-gamma).exp();
    let inv_gamma = 1.0 / gamma;
    // 1 / -ln(1 - p), the mean of the exponential variate that gives the run length (p = 1:
    // every iteration is a kick).
    let inv_rate = if p < 1.0 { -1.0 / (1.0 - p).ln() } else { 0.0 };
    let (d1, d2, d4) = (1.0 - r, 1.0 - r * r, 1.0 - r.powi(4));
    // exp(-gamma L) by run length L, the same values as computed one at a time (a run is longer
    // than the table with probability (1 - p)^RUN_TABLE, 1e-9 at the paper's p).
    let decay_of = |l: u64| (-gamma * l as f64).exp();
    let decay: Vec<f64> = (0..=RUN_TABLE.min(iterations)).map(decay_of).collect();
    // The moments' sums over up to MOMENT_BLOCK runs, added to the compensated sums at once.
    let mut block = (0u64, 0.0f64, 0.0f64, 0.0f64);
    let mut runs = 0;
    // ln E_j / gamma for the |v| edges.
    let lg: Vec<f64> = folded
        .as_ref()
        .filter(|_| gamma > 0.0)
        .map(|f| f.ln_edge.iter().map(|x| x * inv_gamma).collect())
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
        let (s1, s2, s4) = if gamma == 0.0 {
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
        if gamma == 0.0 {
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
        let te = e.ln() * inv_gamma;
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
    gamma: f64,
    p: f64,
    iterations: u64,
    rng: &mut SimRng,
    hist: &mut Histogram,
    moments: &mut Moments,
) -> Result<(), AnalysisError> {
    match method {
        MapMethod::Plain => simulate_plain(gamma, p, iterations, rng, hist, moments),
        MapMethod::Fast => simulate_fast(gamma, p, iterations, rng, hist, moments),
    }
}

/// Run the map in `blocks` independent blocks (stream b of the seed for block b) on the
/// [`map_axis`], reported like an MD measurement.
pub fn run_map(params: &MapParams) -> Result<MeasurementResult, AnalysisError> {
    check(params.gamma, params.p)?;
    if params.blocks == 0 {
        return Err(AnalysisError::InvalidParameter("map blocks = 0".into()));
    }
    let axis = map_axis(params.gamma, params.p);
    let nb = params.blocks as u64;
    let per = params.iterations / nb;
    let extra = params.iterations % nb;
    let one = |b: u64| -> Result<Block, AnalysisError> {
        let n = per + u64::from(b < extra);
        let mut block = Block::new(params.seed, b, 0.0, axis, 0);
        let mut rng = map_rng(params.seed, b);
        simulate(
            params.method,
            params.gamma,
            params.p,
            n,
            &mut rng,
            &mut block.vx_hist,
            &mut block.vx,
        )?;
        block.end = n as f64;
        Ok(block)
    };
    let threads = if params.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        params.threads
    }
    .min(params.blocks as usize)
    .max(1);
    let mut blocks: Vec<Result<Block, AnalysisError>> = Vec::with_capacity(nb as usize);
    if threads == 1 {
        blocks.extend((0..nb).map(one));
    } else {
        let mut slots: Vec<Option<Result<Block, AnalysisError>>> = (0..nb).map(|_| None).collect();
        std::thread::scope(|s| {
            for (t, chunk) in slots
                .chunks_mut(nb.div_ceil(threads as u64) as usize)
                .enumerate()
            {
                let one = &one;
                let start = t as u64 * nb.div_ceil(threads as u64);
                s.spawn(move || {
                    for (i, slot) in chunk.iter_mut().enumerate() {
                        *slot = Some(one(start + i as u64));
                    }
                });
            }
        });
        blocks.extend(slots.into_iter().map(|s| {
            s.unwrap_or_else(|| Err(AnalysisError::InvalidParameter("map worker failed".into())))
        }));
    }
    let blocks = blocks.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(MeasurementResult {
        source: Source::Map,
        velocity_unit_si: None,
        band: None,
        particles: 1,
        phases: 0,
        block_length: per,
        map: Some(MapInfo {
            gamma: params.gamma,
            p: params.p,
            iterations: params.iterations,
            method: params.method,
        }),
        blocks,
    })
}

/// Groups of consecutive bins, each with exact probability at least `min_prob` (the last group
/// absorbs a remainder); under- and overflow join the outer groups.
fn groups(exact: &BinProbabilities, min_prob: f64) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    let mut acc = exact.below;
    for (i, &q) in exact.bins.iter().enumerate() {
        acc += q;
        if acc >= min_prob {
            out.push((start, i + 1));
            start = i + 1;
            acc = 0.0;
        }
    }
    if start < exact.bins.len() {
        match out.last_mut() {
            Some(last) => last.1 = exact.bins.len(),
            None => out.push((start, exact.bins.len())),
        }
    }
    out
}

/// Fractions of a histogram's entries in each group (under/overflow in the outer groups), the
/// last group left out (fractions sum to one).
fn group_fractions(h: &Histogram, gs: &[(usize, usize)]) -> Vec<f64> {
    let n = h.entries() as f64;
    let last = gs.len() - 1;
    gs.iter()
        .enumerate()
        .take(last)
        .map(|(g, &(a, b))| {
            let mut c: u64 = h.counts[a..b].iter().sum();
            if g == 0 {
                c += h.underflow;
            }
            c as f64 / n
        })
        .collect()
}

/// The exact bin probabilities on `h`'s axis and the bin groups of exact probability >=
/// `min_prob` that both tests use; `None` with fewer than two groups.
fn exact_groups(
    h: &Histogram,
    gamma: f64,
    p: f64,
    min_prob: f64,
) -> Option<(BinProbabilities, Vec<(usize, usize)>)> {
    let exact = exact_bin_probabilities(gamma, p, &h.axis.edges());
    let gs = groups(&exact, min_prob);
    (gs.len() >= 2).then_some((exact, gs))
}

/// Test independent block histograms of a map run (same axis, equal sizes) against the exact
/// distribution: bins grouped to exact probability >= `min_prob`, Hotelling's T^2 of the group
/// fractions. `None` if there are too few blocks for the number of groups.
pub fn test_against_exact(
    blocks: &[Histogram],
    gamma: f64,
    p: f64,
    min_prob: f64,
) -> Option<TestResult> {
    let (exact, gs) = exact_groups(blocks.first()?, gamma, p, min_prob)?;
    let mut expected: Vec<f64> = gs
        .iter()
        .map(|&(a, b)| exact.bins[a..b].iter().sum::<f64>())
        .collect();
    expected[0] += exact.below;
    expected.pop();
    let fr: Vec<Vec<f64>> = blocks.iter().map(|h| group_fractions(h, &gs)).collect();
    hotelling_one_sample(&fr, &expected)
}

/// Two-sample test that two sets of block histograms (same axis) come from the same
/// distribution (groups chosen from the exact distribution as in [`test_against_exact`]).
pub fn test_two_sample(
    a: &[Histogram],
    b: &[Histogram],
    gamma: f64,
    p: f64,
    min_prob: f64,
) -> Option<TestResult> {
    let (_, gs) = exact_groups(a.first()?, gamma, p, min_prob)?;
    let fa: Vec<Vec<f64>> = a.iter().map(|h| group_fractions(h, &gs)).collect();
    let fb: Vec<Vec<f64>> = b.iter().map(|h| group_fractions(h, &gs)).collect();
    hotelling_two_sample(&fa, &fb)
}

/// One point of a convergence report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConvergencePoint {
    pub iterations: u64,
    pub wall_s: f64,
    /// Total variation distance to the exact distribution, (1/2) sum |n_i / N - pi_i| over the
    /// bins of [`map_axis`] plus under/overflow.
    pub total_variation: f64,
    /// Pearson chi^2 / ndf against the exact distribution with Poisson variances (bins with
    /// expected >= 5): grows with the correlation of the chain, ~2/p for gamma = 0; a
    /// convergence indicator, not a test.
    pub chi2_ndf_poisson: f64,
}

/// The Monte Carlo error against the exact distribution versus iterations and wall time, one
/// single-stream run per entry of `iterations` (stream = index).
pub fn convergence(
    gamma: f64,
    p: f64,
    iterations: &[u64],
    seed: u64,
    method: MapMethod,
) -> Result<Vec<ConvergencePoint>, AnalysisError> {
    check(gamma, p)?;
    let axis = map_axis(gamma, p);
    let exact = exact_bin_probabilities(gamma, p, &axis.edges());
    let mut out = Vec::with_capacity(iterations.len());
    for (i, &n) in iterations.iter().enumerate() {
        let mut h = Histogram::new(axis);
        let mut m = Moments::default();
        let mut rng = map_rng(seed, i as u64);
        let t0 = Instant::now();
        simulate(method, gamma, p, n, &mut rng, &mut h, &mut m)?;
        let wall_s = t0.elapsed().as_secs_f64();
        let nf = h.entries().max(1) as f64;
        let mut tv = (h.underflow as f64 / nf - exact.below).abs()
            + (h.overflow as f64 / nf - exact.above).abs();
        let (mut chi2, mut used) = (0.0, 0usize);
        for (&c, &q) in h.counts.iter().zip(&exact.bins) {
            tv += (c as f64 / nf - q).abs();
            let e = q * nf;
            if e >= 5.0 {
                chi2 += (c as f64 - e).powi(2) / e;
                used += 1;
            }
        }
        out.push(ConvergencePoint {
            iterations: n,
            wall_s,
            total_variation: 0.5 * tv,
            chi2_ndf_poisson: chi2 / used.saturating_sub(1).max(1) as f64,
        });
    }
    Ok(out)
}

/// Convenience for tests and benches: a fresh seeded stream (`SimRng::seed_from_u64`).
pub fn seeded(seed: u64) -> SimRng {
    SimRng::seed_from_u64(seed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_probabilities_sum_to_one_and_match_moments() {
        for gamma in [0.0, 0.005, 0.01, 0.05] {
            let p = 0.01;
            let axis = Axis::centred(0.002, 5_000).unwrap(); // |v| < 10.001, w = 2e-3
            let edges = axis.edges();
            let ex = exact_bin_probabilities(gamma, p, &edges);
            let total = ex.below + ex.above + ex.bins.iter().sum::<f64>();
            assert!((total - 1.0).abs() < 1e-12, "gamma {gamma}: total {total}");
            // Moments from the bin sums (midpoint rule, + w^2/12 per bin for <v^2>).
            let (mut m2, mut m4) = (0.0, 0.0);
            for (i, &q) in ex.bins.iter().enumerate() {
                let c: f64 = 0.5 * (edges[i] + edges[i + 1]);
                m2 += q * (c * c + 0.002f64.powi(2) / 12.0);
                m4 += q * c.powi(4);
            }
            let (w2, w4) = (exact_second_moment(gamma, p), exact_fourth_moment(gamma, p));
            assert!((m2 / w2 - 1.0).abs() < 1e-5, "gamma {gamma}: {m2} vs {w2}");
            assert!((m4 / w4 - 1.0).abs() < 1e-4, "gamma {gamma}: {m4} vs {w4}");
            // The density integrates to the bin probabilities (Simpson on one bin away from 0).
            let (lo, hi) = (0.7, 0.8);
            let nn = 200;
            let h = (hi - lo) / nn as f64;
            let mut simpson = exact_density(gamma, p, lo) + exact_density(gamma, p, hi);
            for k in 1..nn {
                let f = exact_density(gamma, p, lo + k as f64 * h);
                simpson += if k % 2 == 1 { 4.0 * f } else { 2.0 * f };
            }
            simpson *= h / 3.0;
            let direct = exact_bin_probability(gamma, p, lo, hi);
            assert!(
                (simpson / direct - 1.0).abs() < 1e-9,
                "{simpson} vs {direct}"
            );
        }
        assert!((exact_kurtosis(0.0, 0.01) - 3.0).abs() < 1e-14);
        assert!((exact_sigma(0.0, 0.3) - 1.0).abs() < 1e-15);
    }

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
        for gamma in [0.003, 0.01, 0.2] {
            let axes = [
                map_axis(gamma, 0.01),
                Axis::symmetric(0.05, 100).unwrap(),
                Axis::centred(0.01, 100).unwrap(),
            ];
            for axis in axes {
                for seed in 11..19 {
                    let mut fast = Histogram::new(axis);
                    let mut m = Moments::default();
                    let mut rng = seeded(seed);
                    simulate_fast(gamma, 1e-12, 2_000, &mut rng, &mut fast, &mut m).unwrap();
                    let mut rng = seeded(seed);
                    let g: f64 = rng.sample(StandardNormal);
                    let mut direct = Histogram::new(axis);
                    let mut md = Moments::default();
                    let mut v = g;
                    for _ in 0..2_000 {
                        direct.fill(v);
                        md.push(v);
                        v *= (-gamma).exp();
                    }
                    let diff: u64 = fast
                        .counts
                        .iter()
                        .zip(&direct.counts)
                        .map(|(a, b)| a.abs_diff(*b))
                        .sum();
                    // Values landing exactly on an edge may be counted on either side.
                    let case = format!("gamma {gamma}, seed {seed}, axis {axis:?}");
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
