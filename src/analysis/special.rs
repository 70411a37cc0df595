//! Special functions and tests the analysis needs and the standard library lacks: ln Gamma,
//! regularised incomplete gamma and beta functions (chi-square and F tail probabilities), erfc
//! and the normal distribution, a small Cholesky solver, and block-based goodness-of-fit tests
//! (Hotelling's T^2) for histograms whose bins are correlated.
//!
//! Owns numerics only; no I/O, no randomness.

use serde::{Deserialize, Serialize};

const SQRT_PI: f64 = 1.772_453_850_905_516;

/// ln Gamma(x) for x > 0: Lanczos (g = 7, n = 9), relative error ~1e-15; reflection below 1/2.
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Gamma(x) Gamma(1 - x) = pi / sin(pi x).
        let s = (std::f64::consts::PI * x).sin().abs();
        return std::f64::consts::PI.ln() - s.ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Gamma(x) for x > 0.
pub fn gamma(x: f64) -> f64 {
    ln_gamma(x).exp()
}

/// Regularised lower incomplete gamma P(a, x) (series for x < a + 1, continued fraction above).
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x < a + 1.0 {
        gamma_series(a, x)
    } else {
        1.0 - gamma_cf(a, x)
    }
}

/// Regularised upper incomplete gamma Q(a, x) = 1 - P(a, x).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if x < a + 1.0 {
        1.0 - gamma_series(a, x)
    } else {
        gamma_cf(a, x)
    }
}

fn gamma_series(a: f64, x: f64) -> f64 {
    // P(a, x) = e^{-x} x^a / Gamma(a + 1) * sum_n x^n / ((a + 1)...(a + n)).
    let mut ap = a;
    let mut term = 1.0 / a;
    let mut sum = term;
    for _ in 0..10_000 {
        ap += 1.0;
        term *= x / ap;
        sum += term;
        if term.abs() < sum.abs() * 1e-16 {
            break;
        }
    }
    sum * (-x + a * x.ln() - ln_gamma(a)).exp()
}

fn gamma_cf(a: f64, x: f64) -> f64 {
    // Q(a, x) by the Legendre continued fraction 1/(b0 + a1/(b1 + ...)), a_i = -i (i - a),
    // b_i = x + 1 - a + 2i.
    let mut b = x + 1.0 - a;
    let mut cf = Lentz::new(1.0 / b, 1.0 / LENTZ_TINY, 1.0 / b);
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        if (cf.step(an, b) - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x + a * x.ln() - ln_gamma(a)).exp() * cf.value
}

/// Upper tail of the chi-square distribution with `ndf` degrees of freedom: P(X >= x).
pub fn chi2_sf(x: f64, ndf: f64) -> f64 {
    gamma_q(0.5 * ndf, 0.5 * x)
}

/// Regularised incomplete beta I_x(a, b) (continued fraction, Numerical Recipes' betacf form).
pub fn beta_inc(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_cf(a, b, x) / a
    } else {
        1.0 - ln_front.exp() * beta_cf(b, a, 1.0 - x) / b
    }
}

fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < LENTZ_TINY {
        d = LENTZ_TINY;
    }
    d = 1.0 / d;
    let mut cf = Lentz::new(d, 1.0, d);
    for m in 1..10_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        cf.step(m * (b - m) * x / ((qam + m2) * (a + m2)), 1.0);
        let del = cf.step(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), 1.0);
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    cf.value
}

/// Floor of the modified Lentz method's intermediate denominators (they must not be zero).
const LENTZ_TINY: f64 = 1e-300;

/// A continued fraction evaluated by the modified Lentz method (Numerical Recipes 5.2): `value`
/// is the fraction so far, `c` and `d` the method's ratios; each step appends `a / (b + ...)`.
struct Lentz {
    value: f64,
    c: f64,
    d: f64,
}

impl Lentz {
    fn new(value: f64, c: f64, d: f64) -> Lentz {
        Lentz { value, c, d }
    }

    /// Append the term with partial numerator `a` and denominator `b`; returns the factor the
    /// value changed by (1 at convergence).
    fn step(&mut self, a: f64, b: f64) -> f64 {
        self.d = b + a * self.d;
        if self.d.abs() < LENTZ_TINY {
            self.d = LENTZ_TINY;
        }
        self.c = b + a / self.c;
        if self.c.abs() < LENTZ_TINY {
            self.c = LENTZ_TINY;
        }
        self.d = 1.0 / self.d;
        let del = self.c * self.d;
        self.value *= del;
        del
    }
}

/// Upper tail of the F distribution with (d1, d2) degrees of freedom: P(F >= f).
pub fn f_sf(f: f64, d1: f64, d2: f64) -> f64 {
    if f <= 0.0 {
        return 1.0;
    }
    beta_inc(0.5 * d2, 0.5 * d1, d2 / (d2 + d1 * f))
}

/// erfc(x), relative error ~1e-15 for x < 27 (underflows to 0 beyond).
pub fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.5 {
        // erf x = (2/sqrt(pi)) e^{-x^2} sum_n 2^n x^{2n+1} / (2n+1)!!, all terms positive.
        let x2 = x * x;
        let mut term = x;
        let mut sum = x;
        let mut n = 0.0;
        loop {
            n += 1.0;
            term *= 2.0 * x2 / (2.0 * n + 1.0);
            sum += term;
            if term <= sum * 1e-17 {
                break;
            }
        }
        1.0 - 2.0 / SQRT_PI * (-x2).exp() * sum
    } else if x > 27.0 {
        0.0
    } else {
        // erfc x = e^{-x^2}/sqrt(pi) * 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + ...)))), Lentz.
        let mut cf = Lentz::new(x, x, 0.0);
        for i in 1..5_000 {
            if (cf.step(i as f64 * 0.5, x) - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (-x * x).exp() / SQRT_PI / cf.value
    }
}

/// Standard normal upper tail Q(x) = P(G > x).
pub fn normal_sf(x: f64) -> f64 {
    0.5 * erfc(x * std::f64::consts::FRAC_1_SQRT_2)
}

/// Standard normal CDF Phi(x).
pub fn normal_cdf(x: f64) -> f64 {
    normal_sf(-x)
}

/// P(lo <= G < hi) for a standard normal G, without cancellation in either tail.
pub fn normal_interval(lo: f64, hi: f64) -> f64 {
    if hi <= lo {
        0.0
    } else if lo >= 0.0 {
        normal_sf(lo) - normal_sf(hi)
    } else if hi <= 0.0 {
        normal_sf(-hi) - normal_sf(-lo)
    } else {
        1.0 - normal_sf(-lo) - normal_sf(hi)
    }
}

/// Solve `A x = b` for a symmetric positive definite `A` (row-major, n x n) by Cholesky.
/// `None` if `A` is not positive definite.
pub fn cholesky_solve(a: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    if a.len() != n * n {
        return None;
    }
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    let mut y = b.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[i * n + k] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[k * n + i] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    Some(y)
}

/// Inverse of a small symmetric positive definite matrix (row-major), by Cholesky solves.
pub fn spd_inverse(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut inv = vec![0.0; n * n];
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        let col = cholesky_solve(a, &e)?;
        for i in 0..n {
            inv[i * n + j] = col[i];
        }
    }
    Some(inv)
}

/// The outcome of a goodness-of-fit test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestResult {
    /// Hotelling's T^2 (or chi^2).
    pub statistic: f64,
    /// Number of compared components.
    pub ndf: usize,
    /// Tail probability of the statistic under the null hypothesis.
    pub p_value: f64,
}

fn mean_and_cov(blocks: &[Vec<f64>], k: usize) -> (Vec<f64>, Vec<f64>) {
    let nb = blocks.len() as f64;
    let mut mean = vec![0.0; k];
    for b in blocks {
        for i in 0..k {
            mean[i] += b[i] / nb;
        }
    }
    // Sums of squared deviations (not yet divided).
    let mut ss = vec![0.0; k * k];
    for b in blocks {
        for i in 0..k {
            let di = b[i] - mean[i];
            for j in 0..=i {
                ss[i * k + j] += di * (b[j] - mean[j]);
            }
        }
    }
    for i in 0..k {
        for j in 0..i {
            ss[j * k + i] = ss[i * k + j];
        }
    }
    (mean, ss)
}

/// One-sample test that independent blocks have mean vector `expected`: each block is a vector
/// of `k` statistics (e.g. the fractions of its histogram in `k` groups of bins; leave out one
/// group so that they do not sum to one). Hotelling's T^2 = n (m - mu)^T S^{-1} (m - mu) with the
/// sample covariance S of the blocks; (n - k) / (k (n - 1)) T^2 ~ F(k, n - k) for normal blocks.
/// Valid for correlated bins (the map model's runs put counts into neighbouring bins), where a
/// Poisson chi-square is not. Needs more blocks than components.
pub fn hotelling_one_sample(blocks: &[Vec<f64>], expected: &[f64]) -> Option<TestResult> {
    let k = expected.len();
    let n = blocks.len();
    if n <= k + 1 || blocks.iter().any(|b| b.len() != k) {
        return None;
    }
    let (mean, ss) = mean_and_cov(blocks, k);
    let s: Vec<f64> = ss.iter().map(|x| x / (n as f64 - 1.0)).collect();
    let d: Vec<f64> = mean.iter().zip(expected).map(|(m, e)| m - e).collect();
    let x = cholesky_solve(&s, &d)?;
    let t2 = n as f64 * d.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
    let f = (n - k) as f64 / (k as f64 * (n as f64 - 1.0)) * t2;
    Some(TestResult {
        statistic: t2,
        ndf: k,
        p_value: f_sf(f, k as f64, (n - k) as f64),
    })
}

/// Two-sample Hotelling T^2 test that two sets of independent blocks have the same mean vector
/// (pooled covariance); (n1 + n2 - k - 1) / (k (n1 + n2 - 2)) T^2 ~ F(k, n1 + n2 - k - 1).
pub fn hotelling_two_sample(a: &[Vec<f64>], b: &[Vec<f64>]) -> Option<TestResult> {
    let k = a.first()?.len();
    let (na, nb) = (a.len(), b.len());
    if na + nb <= k + 2 || na < 2 || nb < 2 || a.iter().chain(b).any(|v| v.len() != k) {
        return None;
    }
    let (ma, ssa) = mean_and_cov(a, k);
    let (mb, ssb) = mean_and_cov(b, k);
    let dof = (na + nb - 2) as f64;
    let scale = 1.0 / na as f64 + 1.0 / nb as f64;
    let s: Vec<f64> = ssa
        .iter()
        .zip(&ssb)
        .map(|(x, y)| (x + y) / dof * scale)
        .collect();
    let d: Vec<f64> = ma.iter().zip(&mb).map(|(x, y)| x - y).collect();
    let x = cholesky_solve(&s, &d)?;
    let t2 = d.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>();
    let d2 = (na + nb - k - 1) as f64;
    let f = d2 / (k as f64 * dof) * t2;
    Some(TestResult {
        statistic: t2,
        ndf: k,
        p_value: f_sf(f, k as f64, d2),
    })
}

/// Pearson chi-square of counts against expected counts over bins with `expected >= min_expected`
/// (assumes independent Poisson bins: right for i.i.d. samples, too small an error for
/// correlated ones). `ndf` = number of bins used minus `constraints`.
pub fn pearson_chi2(
    counts: &[f64],
    expected: &[f64],
    min_expected: f64,
    constraints: usize,
) -> TestResult {
    let mut chi2 = 0.0;
    let mut used = 0usize;
    for (&o, &e) in counts.iter().zip(expected) {
        if e >= min_expected {
            chi2 += (o - e) * (o - e) / e;
            used += 1;
        }
    }
    let ndf = used.saturating_sub(constraints);
    TestResult {
        statistic: chi2,
        ndf,
        p_value: chi2_sf(chi2, ndf as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_function_values() {
        assert!((gamma(5.0) - 24.0).abs() < 1e-12);
        assert!((gamma(0.5) - SQRT_PI).abs() < 1e-14);
        assert!((ln_gamma(100.0) - 359.134_205_369_575_4).abs() < 1e-10);
        assert!((gamma(1.0 / 3.0) - 2.678_938_534_707_747_6).abs() < 1e-13);
    }

    #[test]
    fn chi2_and_f_tails() {
        // chi^2 with 2 dof: P(X >= x) = e^{-x/2}.
        for &x in &[0.1, 1.0, 5.0, 30.0] {
            assert!((chi2_sf(x, 2.0) - (-x / 2.0f64).exp()).abs() < 1e-14);
        }
        // Median of chi^2_10 is 9.341818.
        assert!((chi2_sf(9.341_818, 10.0) - 0.5).abs() < 1e-6);
        // 95th percentile of chi^2_30 = 43.77297.
        assert!((chi2_sf(43.772_97, 30.0) - 0.05).abs() < 1e-6);
        // F(5, 10) 95th percentile = 3.325835.
        assert!((f_sf(3.325_835, 5.0, 10.0) - 0.05).abs() < 1e-6);
        // F(1, d) = t_d^2: P(|t_20| > 2.085963) = 0.05.
        assert!((f_sf(2.085_963f64.powi(2), 1.0, 20.0) - 0.05).abs() < 1e-6);
    }

    #[test]
    fn erfc_and_normal() {
        let cases = [
            (0.0, 1.0),
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_13),
            (2.0, 4.677_734_981_047_266e-3),
            (2.4999, 4.071_699_003_334_514e-4),
            (2.5, 4.069_520_174_449_59e-4),
            (3.0, 2.209_049_699_858_544e-5),
            (5.0, 1.537_459_794_428_035e-12),
            (10.0, 2.088_487_583_762_545e-45),
        ];
        for (x, want) in cases {
            let got = erfc(x);
            assert!(
                ((got - want) / want).abs() < 1e-12,
                "erfc({x}) = {got}, want {want}"
            );
        }
        assert!((erfc(-1.0) - (2.0 - 0.157_299_207_050_285_13)).abs() < 1e-15);
        assert!((normal_cdf(1.959_963_984_540_054) - 0.975).abs() < 1e-14);
        assert!((normal_interval(-1.0, 1.0) - 0.682_689_492_137_085_9).abs() < 1e-14);
        let tail = normal_interval(8.0, 9.0);
        assert!(
            (tail / 6.219_831_985_865_866e-16 - 1.0).abs() < 1e-9,
            "{tail}"
        );
    }

    #[test]
    fn cholesky_solves() {
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let x = [1.0, -2.0, 0.5];
        let b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a[i * 3 + j] * x[j]).sum())
            .collect();
        let got = cholesky_solve(&a, &b).unwrap();
        for i in 0..3 {
            assert!((got[i] - x[i]).abs() < 1e-12);
        }
        assert!(cholesky_solve(&[1.0, 2.0, 2.0, 1.0], &[1.0, 1.0]).is_none());
    }
}
