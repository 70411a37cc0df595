//! Monte Carlo against the exact law: Hotelling tests of block histograms (one- and
//! two-sample) and the convergence report.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::exact::{check, exact_bin_probabilities, map_axis, BinProbabilities};
use super::simulate::{map_rng, simulate};
use crate::analysis::hotelling::{hotelling_one_sample, hotelling_two_sample, TestResult};
use crate::analysis::MapMethod;
use crate::analysis::{AnalysisError, Histogram, Moments};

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
    damping: f64,
    p: f64,
    min_prob: f64,
) -> Option<(BinProbabilities, Vec<(usize, usize)>)> {
    let exact = exact_bin_probabilities(damping, p, &h.axis.edges());
    let gs = groups(&exact, min_prob);
    (gs.len() >= 2).then_some((exact, gs))
}

/// Test independent block histograms of a map run (same axis, equal sizes) against the exact
/// distribution: bins grouped to exact probability >= `min_prob`, Hotelling's T^2 of the group
/// fractions. `None` if there are too few blocks for the number of groups.
pub fn test_against_exact(
    blocks: &[Histogram],
    damping: f64,
    p: f64,
    min_prob: f64,
) -> Option<TestResult> {
    let (exact, gs) = exact_groups(blocks.first()?, damping, p, min_prob)?;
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
    damping: f64,
    p: f64,
    min_prob: f64,
) -> Option<TestResult> {
    let (_, gs) = exact_groups(a.first()?, damping, p, min_prob)?;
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
    damping: f64,
    p: f64,
    iterations: &[u64],
    seed: u64,
    method: MapMethod,
) -> Result<Vec<ConvergencePoint>, AnalysisError> {
    check(damping, p)?;
    let axis = map_axis(damping, p);
    let exact = exact_bin_probabilities(damping, p, &axis.edges());
    let mut out = Vec::with_capacity(iterations.len());
    for (i, &n) in iterations.iter().enumerate() {
        let mut h = Histogram::new(axis);
        let mut m = Moments::default();
        let mut rng = map_rng(seed, i as u64);
        let t0 = Instant::now();
        simulate(method, damping, p, n, &mut rng, &mut h, &mut m)?;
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
