//! Block-based goodness-of-fit tests for histograms whose bins are correlated: Hotelling's T^2,
//! one- and two-sample. The tail probability comes from `statrs` (the F distribution), the
//! Cholesky solve from `nalgebra`; the statistics themselves are written here.
//!
//! Owns numerics only; no I/O, no randomness.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// The outcome of a goodness-of-fit test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestResult {
    /// Hotelling's T^2.
    pub statistic: f64,
    /// Number of compared components.
    pub ndf: usize,
    /// Tail probability of the statistic under the null hypothesis.
    pub p_value: f64,
}

/// The mean vector of `blocks` (each of length `k`) and their matrix of summed squared
/// deviations (not yet divided by a number of degrees of freedom).
fn mean_and_scatter(blocks: &[Vec<f64>], k: usize) -> (DVector<f64>, DMatrix<f64>) {
    let nb = blocks.len() as f64;
    let mut mean = DVector::zeros(k);
    for b in blocks {
        mean += DVector::from_column_slice(b) / nb;
    }
    let mut ss = DMatrix::zeros(k, k);
    for b in blocks {
        let d = DVector::from_column_slice(b) - &mean;
        ss.ger(1.0, &d, &d, 1.0);
    }
    (mean, ss)
}

/// d^T S^{-1} d for a symmetric positive definite S; `None` if S is not positive definite.
fn quadratic_form(s: DMatrix<f64>, d: &DVector<f64>) -> Option<f64> {
    let x = s.cholesky()?.solve(d);
    Some(d.dot(&x))
}

/// P(F >= f) for F ~ F(d1, d2); `None` for degrees of freedom the distribution refuses.
fn f_tail(f: f64, d1: f64, d2: f64) -> Option<f64> {
    Some(FisherSnedecor::new(d1, d2).ok()?.sf(f))
}

/// One-sample test that independent blocks have mean vector `expected`: each block is a vector
/// of `k` statistics (e.g. the fractions of its histogram in `k` groups of bins; leave out one
/// group so that they do not sum to one). Hotelling's T^2 = n (m - mu)^T S^{-1} (m - mu) with the
/// sample covariance S of the blocks; (n - k) / (k (n - 1)) T^2 ~ F(k, n - k) for normal blocks.
/// Valid for correlated bins (the map model's runs put counts into neighbouring bins), where a
/// Poisson chi-square is not. Needs more blocks than components plus one; `None` otherwise, for
/// blocks of the wrong length, or for a singular covariance.
pub fn hotelling_one_sample(blocks: &[Vec<f64>], expected: &[f64]) -> Option<TestResult> {
    let k = expected.len();
    let n = blocks.len();
    if k == 0 || n <= k + 1 || blocks.iter().any(|b| b.len() != k) {
        return None;
    }
    let (mean, ss) = mean_and_scatter(blocks, k);
    let d = mean - DVector::from_column_slice(expected);
    let t2 = n as f64 * quadratic_form(ss / (n as f64 - 1.0), &d)?;
    let f = (n - k) as f64 / (k as f64 * (n as f64 - 1.0)) * t2;
    Some(TestResult {
        statistic: t2,
        ndf: k,
        p_value: f_tail(f, k as f64, (n - k) as f64)?,
    })
}

/// Two-sample Hotelling T^2 test that two sets of independent blocks have the same mean vector
/// (pooled covariance); (n1 + n2 - k - 1) / (k (n1 + n2 - 2)) T^2 ~ F(k, n1 + n2 - k - 1).
pub fn hotelling_two_sample(a: &[Vec<f64>], b: &[Vec<f64>]) -> Option<TestResult> {
    let k = a.first()?.len();
    let (na, nb) = (a.len(), b.len());
    if k == 0 || na + nb <= k + 2 || na < 2 || nb < 2 || a.iter().chain(b).any(|v| v.len() != k) {
        return None;
    }
    let (ma, ssa) = mean_and_scatter(a, k);
    let (mb, ssb) = mean_and_scatter(b, k);
    let dof = (na + nb - 2) as f64;
    let scale = 1.0 / na as f64 + 1.0 / nb as f64;
    let t2 = quadratic_form((ssa + ssb) * (scale / dof), &(ma - mb))?;
    let d2 = (na + nb - k - 1) as f64;
    let f = d2 / (k as f64 * dof) * t2;
    Some(TestResult {
        statistic: t2,
        ndf: k,
        p_value: f_tail(f, k as f64, d2)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two-sided tail of Student's t with 4 degrees of freedom, in closed form:
    /// P(|t| > x) = 1 - (3/2) u (1 - u^2/3), u = x / sqrt(x^2 + 4).
    fn t4_two_sided(x: f64) -> f64 {
        let u = x / (x * x + 4.0).sqrt();
        1.0 - 1.5 * u * (1.0 - u * u / 3.0)
    }

    #[test]
    fn one_component_one_sample_is_students_t() {
        // Mean 3, variance 5/2, n = 5: t = (3 - 1) / sqrt(0.5) and T^2 = t^2 = 8, F(1, 4).
        let blocks: Vec<Vec<f64>> = (1..=5).map(|x| vec![x as f64]).collect();
        let r = hotelling_one_sample(&blocks, &[1.0]).unwrap();
        assert!((r.statistic - 8.0).abs() < 1e-12, "{r:?}");
        assert_eq!(r.ndf, 1);
        let want = t4_two_sided(8f64.sqrt());
        assert!((r.p_value - want).abs() < 1e-12, "{} vs {want}", r.p_value);
    }

    #[test]
    fn one_component_two_sample_is_the_pooled_t_test() {
        // Means 2 and 4, pooled variance 1, scale 2/3: T^2 = 4 / (2/3) = 6 with 4 dof.
        let a: Vec<Vec<f64>> = [1.0, 2.0, 3.0].iter().map(|&x| vec![x]).collect();
        let b: Vec<Vec<f64>> = [3.0, 4.0, 5.0].iter().map(|&x| vec![x]).collect();
        let r = hotelling_two_sample(&a, &b).unwrap();
        assert!((r.statistic - 6.0).abs() < 1e-12, "{r:?}");
        let want = t4_two_sided(6f64.sqrt());
        assert!((r.p_value - want).abs() < 1e-12, "{} vs {want}", r.p_value);
    }

    #[test]
    fn two_components_use_the_covariance() {
        // Components correlated across blocks: with covariance S and offset d along the
        // correlated direction, T^2 = n d^T S^{-1} d, checked against the 2x2 inverse by hand.
        let blocks = vec![
            vec![1.0, 1.2],
            vec![2.0, 1.9],
            vec![3.0, 3.3],
            vec![4.0, 3.8],
            vec![5.0, 5.1],
            vec![2.5, 2.2],
        ];
        let expected = [2.0, 2.5];
        let n = blocks.len() as f64;
        let m: Vec<f64> = (0..2)
            .map(|i| blocks.iter().map(|b| b[i]).sum::<f64>() / n)
            .collect();
        let cov = |i: usize, j: usize| {
            blocks
                .iter()
                .map(|b| (b[i] - m[i]) * (b[j] - m[j]))
                .sum::<f64>()
                / (n - 1.0)
        };
        let (s00, s01, s11) = (cov(0, 0), cov(0, 1), cov(1, 1));
        let det = s00 * s11 - s01 * s01;
        let (d0, d1) = (m[0] - expected[0], m[1] - expected[1]);
        let t2 = n * (s11 * d0 * d0 - 2.0 * s01 * d0 * d1 + s00 * d1 * d1) / det;
        let r = hotelling_one_sample(&blocks, &expected).unwrap();
        assert!(
            (r.statistic / t2 - 1.0).abs() < 1e-12,
            "{} vs {t2}",
            r.statistic
        );
        assert!(r.p_value > 0.0 && r.p_value < 1.0);
    }

    #[test]
    fn degenerate_inputs_give_none() {
        // A component that never varies: singular covariance.
        let same: Vec<Vec<f64>> = (0..6).map(|x| vec![x as f64, 0.0]).collect();
        assert!(hotelling_one_sample(&same, &[0.0, 0.0]).is_none());
        // Too few blocks for two components.
        assert!(hotelling_one_sample(&same[..3], &[0.0, 0.0]).is_none());
        // Blocks of the wrong length.
        assert!(hotelling_one_sample(&same, &[0.0]).is_none());
        assert!(hotelling_two_sample(&same[..1], &same).is_none());
    }
}
