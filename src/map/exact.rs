//! The exact stationary distribution of the map model (see the derivation in [`super`]): its
//! moments, density and bin probabilities, and the histogram axis the runs use.

use crate::analysis::{AnalysisError, Axis};

/// Check the map's parameters: gamma >= 0 and finite, 0 < p <= 1.
pub fn check(damping: f64, p: f64) -> Result<(), AnalysisError> {
    if !(damping >= 0.0 && damping.is_finite()) {
        return Err(AnalysisError::InvalidParameter(format!(
            "map damping = {damping}: must be >= 0"
        )));
    }
    if !(p > 0.0 && p <= 1.0) {
        return Err(AnalysisError::InvalidParameter(format!(
            "map p = {p}: must be in (0, 1]"
        )));
    }
    Ok(())
}

/// `<v^2>` of the stationary map: p / (1 - (1 - p) e^{-2 gamma}).
pub fn exact_second_moment(damping: f64, p: f64) -> f64 {
    p / (1.0 - (1.0 - p) * (-2.0 * damping).exp())
}

/// `<v^4>` of the stationary map: 3 p / (1 - (1 - p) e^{-4 gamma}).
pub fn exact_fourth_moment(damping: f64, p: f64) -> f64 {
    3.0 * p / (1.0 - (1.0 - p) * (-4.0 * damping).exp())
}

/// sigma = <v^2>^{1/2} of the stationary map.
pub fn exact_sigma(damping: f64, p: f64) -> f64 {
    exact_second_moment(damping, p).sqrt()
}

/// `<v^4> / <v^2>^2` of the stationary map (3 at gamma = 0).
pub fn exact_kurtosis(damping: f64, p: f64) -> f64 {
    let m2 = exact_second_moment(damping, p);
    exact_fourth_moment(damping, p) / (m2 * m2)
}

/// Weights below this are dropped from the mixture sums (the brief's truncation, (1-p)^k < 1e-17).
const TRUNCATE: f64 = 1e-17;
/// |x| beyond which phi(x) and the normal tails are zero in f64 for our purposes.
const NORMAL_EDGE: f64 = 40.0;

/// Exact stationary density f(v) = sum_k p (1 - p)^k e^{gamma k} phi(v e^{gamma k}).
/// Infinite at v = 0 when (1 - p) e^{gamma} >= 1.
pub fn exact_density(damping: f64, p: f64, v: f64) -> f64 {
    let phi = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    if damping == 0.0 {
        return phi(v);
    }
    let q = (1.0 - p) * damping.exp();
    if v == 0.0 {
        return if q < 1.0 {
            p * phi(0.0) / (1.0 - q)
        } else {
            f64::INFINITY
        };
    }
    let mut sum = 0.0;
    let mut w = p; // p (1 - p)^k
    let mut s = 1.0; // e^{damping k}
    let growth = damping.exp();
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
pub fn exact_bin_probability(damping: f64, p: f64, lo: f64, hi: f64) -> f64 {
    let probs = exact_bin_probabilities(damping, p, &[lo, hi]);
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

/// Standard normal upper tail P(G > x) = erfc(x / sqrt 2) / 2. erf and erfc come from `libm`
/// (musl's, within an ulp): statrs 0.19.1's are off by up to 1e-10 relative for x >= 0.5
/// (truncated interval constants, fixed by statrs-dev/statrs#412 but not in 0.19.1), which
/// the tests below would catch.
fn normal_sf(x: f64) -> f64 {
    0.5 * libm::erfc(x * std::f64::consts::FRAC_1_SQRT_2)
}

/// P(lo <= G < hi) for a standard normal G without cancellation: on one side of zero as a
/// difference of the two tails (both small there, so far tails keep their relative precision,
/// which 1 - Phi would lose), across zero as a sum of the two halves (erf, accurate for a narrow
/// central bin, where 1 - two tails would cancel).
fn normal_interval(lo: f64, hi: f64) -> f64 {
    if hi <= lo {
        0.0
    } else if lo >= 0.0 {
        normal_sf(lo) - normal_sf(hi)
    } else if hi <= 0.0 {
        normal_sf(-hi) - normal_sf(-lo)
    } else {
        let half = |x: f64| 0.5 * libm::erf(x * std::f64::consts::FRAC_1_SQRT_2);
        half(hi) + half(-lo)
    }
}

/// Exact bin probabilities: sum_k p (1-p)^k [Phi(hi e^{gamma k}) - Phi(lo e^{gamma k})], truncated
/// once (1 - p)^k < 1e-17, or earlier once every scaled edge is beyond +-40 (or zero), when the
/// brackets no longer change and the remaining weight (1 - p)^k is added in one go.
pub fn exact_bin_probabilities(damping: f64, p: f64, edges: &[f64]) -> BinProbabilities {
    // Pad with the infinite edges so that the tails are bins too.
    let mut e = Vec::with_capacity(edges.len() + 2);
    e.push(f64::NEG_INFINITY);
    e.extend_from_slice(edges);
    e.push(f64::INFINITY);
    let n = e.len() - 1;
    let mut prob = vec![0.0; n];
    let mut remaining = 1.0; // (1 - p)^k
    let mut s = 1.0; // e^{damping k}
    let growth = damping.exp();
    loop {
        let settled = damping == 0.0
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
pub fn map_axis(damping: f64, p: f64) -> Axis {
    let w = 0.1 * exact_sigma(damping, p);
    Axis::Uniform {
        lo: -120.5 * w,
        hi: 120.5 * w,
        bins: 241,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::Axis;

    #[test]
    fn normal_intervals_keep_their_precision() {
        // P(-1 <= G < 1) = erf(1 / sqrt 2).
        assert!((normal_interval(-1.0, 1.0) - 0.682_689_492_137_085_9).abs() < 1e-14);
        assert!((normal_interval(-1.0, f64::INFINITY) - 0.841_344_746_068_542_9).abs() < 1e-14);
        assert_eq!(normal_interval(1.0, 1.0), 0.0);
        // Narrow central bins, which 1 - P(G < lo) - P(G >= hi) would lose to cancellation:
        // erf(0.01 / sqrt 2) and erf(0.001 / sqrt 2) (mpmath, 30 digits).
        for (h, want) in [
            (0.01, 0.007_978_712_629_263_208),
            (0.001, 0.000_797_884_427_822_125_2),
        ] {
            let got = normal_interval(-h, h);
            assert!((got / want - 1.0).abs() < 1e-15, "h {h}: {got} vs {want}");
        }
        // P(8 <= G < 9), which 1 - Phi(x) differences would lose entirely.
        let tail = normal_interval(8.0, 9.0);
        assert!(
            (tail / 6.219_831_985_865_866e-16 - 1.0).abs() < 1e-9,
            "{tail}"
        );
        assert_eq!(normal_interval(-9.0, -8.0), tail);
    }

    #[test]
    fn exact_probabilities_sum_to_one_and_match_moments() {
        for damping in [0.0, 0.005, 0.01, 0.05] {
            let p = 0.01;
            let axis = Axis::centred(0.002, 5_000).unwrap(); // |v| < 10.001, w = 2e-3
            let edges = axis.edges();
            let ex = exact_bin_probabilities(damping, p, &edges);
            let total = ex.below + ex.above + ex.bins.iter().sum::<f64>();
            assert!(
                (total - 1.0).abs() < 1e-12,
                "damping {damping}: total {total}"
            );
            // Moments from the bin sums (midpoint rule, + w^2/12 per bin for <v^2>).
            let (mut m2, mut m4) = (0.0, 0.0);
            for (i, &q) in ex.bins.iter().enumerate() {
                let c: f64 = 0.5 * (edges[i] + edges[i + 1]);
                m2 += q * (c * c + 0.002f64.powi(2) / 12.0);
                m4 += q * c.powi(4);
            }
            let (w2, w4) = (
                exact_second_moment(damping, p),
                exact_fourth_moment(damping, p),
            );
            assert!(
                (m2 / w2 - 1.0).abs() < 1e-5,
                "damping {damping}: {m2} vs {w2}"
            );
            assert!(
                (m4 / w4 - 1.0).abs() < 1e-4,
                "damping {damping}: {m4} vs {w4}"
            );
            // The density integrates to the bin probabilities (Simpson on one bin away from 0).
            let (lo, hi) = (0.7, 0.8);
            let nn = 200;
            let h = (hi - lo) / nn as f64;
            let mut simpson = exact_density(damping, p, lo) + exact_density(damping, p, hi);
            for k in 1..nn {
                let f = exact_density(damping, p, lo + k as f64 * h);
                simpson += if k % 2 == 1 { 4.0 * f } else { 2.0 * f };
            }
            simpson *= h / 3.0;
            let direct = exact_bin_probability(damping, p, lo, hi);
            assert!(
                (simpson / direct - 1.0).abs() < 1e-9,
                "{simpson} vs {direct}"
            );
        }
        assert!((exact_kurtosis(0.0, 0.01) - 3.0).abs() < 1e-14);
        assert!((exact_sigma(0.0, 0.3) - 1.0).abs() < 1e-15);
    }
}
