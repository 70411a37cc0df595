//! Fits of the stretched exponential P(c) = a exp(-B |c|^alpha) (paper eq. 1, c = v / sigma) to
//! a folded distribution, and the paper's local exponent: the slope of ln(-ln(P / a)) versus
//! ln |c| over 1.0 <= ln |c| <= 1.6 (docs/physics.md §6).
//!
//! Owns the estimators and their formal (statistical, independent-bin) errors. Block errors of
//! correlated data are the measurement's business ([`super::measure`]).
//!
//! Global fit: weighted least squares on y = ln P. For a fixed alpha, y = ln a - B |c|^alpha is
//! linear in (ln a, B), so alpha is found on a grid (step 0.01) refined by golden section, with
//! the linear problem solved exactly at each alpha. Observed densities use (n + 1/2) counts, which
//! removes the O(1/n) bias of ln n; the weights are the Poisson inverse variances of ln P, n + 1/2
//! in a first pass and the fitted expected counts in a second (so that upward fluctuations do not
//! earn more weight). Formal errors: the inverse of J^T W J of the three-parameter model at the
//! optimum (Poisson weights are absolute, not rescaled by chi^2/ndf).

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use statrs::function::gamma::ln_gamma;

use super::distribution::Distribution;
use super::AnalysisError;

/// Which |c| bins a global fit uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FitRange {
    /// Bins with centre >= `c_min`, outwards up to (excluding) the first bin with fewer than
    /// `min_count` entries.
    Auto { c_min: f64 },
    /// Bins with centres in `[c_min, c_max]` and at least one entry.
    Fixed { c_min: f64, c_max: f64 },
}

/// Options of the global fit. Default: `Auto { c_min: 1 }`, `min_count` 10, alpha in [0.3, 4].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    pub range: FitRange,
    pub min_count: f64,
    pub alpha_min: f64,
    pub alpha_max: f64,
}

impl Default for FitOptions {
    fn default() -> FitOptions {
        FitOptions {
            range: FitRange::Auto { c_min: 1.0 },
            min_count: 10.0,
            alpha_min: 0.3,
            alpha_max: 4.0,
        }
    }
}

/// A global fit of P(c) = a exp(-B |c|^alpha) with formal errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StretchedExpFit {
    pub a: f64,
    #[serde(rename = "B")]
    pub b: f64,
    pub alpha: f64,
    pub a_err: f64,
    #[serde(rename = "B_err")]
    pub b_err: f64,
    pub alpha_err: f64,
    /// Centres of the first and last |c| bins used.
    pub range: [f64; 2],
    pub chi2: f64,
    pub ndf: usize,
    pub points: usize,
}

impl StretchedExpFit {
    /// The fitted density at `c`.
    pub fn eval(&self, c: f64) -> f64 {
        self.a * (-self.b * c.abs().powf(self.alpha)).exp()
    }
}

/// Which normalisation `a` the local exponent uses in ln(-ln(P / a)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocalNorm {
    /// `a` of the global fit (default: the tail's own normalisation, insensitive to the cusp).
    GlobalFit,
    /// The measured central density P(0).
    PeakHeight,
}

/// Options of the local exponent. Default: 1.0 <= ln|c| <= 1.6 (the paper), `a` from the global
/// fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalAlphaOptions {
    pub ln_c_min: f64,
    pub ln_c_max: f64,
    pub norm: LocalNorm,
}

impl Default for LocalAlphaOptions {
    fn default() -> LocalAlphaOptions {
        LocalAlphaOptions {
            ln_c_min: 1.0,
            ln_c_max: 1.6,
            norm: LocalNorm::GlobalFit,
        }
    }
}

/// The local exponent: the slope of ln(-ln(P / a)) against ln |c|.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalAlpha {
    pub alpha: f64,
    /// Formal error of the slope (independent bins; the uncertainty of `a` is not included).
    pub alpha_err: f64,
    /// exp(intercept): the local B.
    #[serde(rename = "B")]
    pub b: f64,
    /// The normalisation used.
    pub a: f64,
    pub points: usize,
}

/// A unit-variance stretched exponential's constants (docs/physics.md §6):
/// B = [Gamma(3/alpha) / Gamma(1/alpha)]^{alpha/2}, a = alpha B^{1/alpha} / (2 Gamma(1/alpha)).
/// Returns `(a, B)`.
pub fn unit_variance_constants(alpha: f64) -> (f64, f64) {
    let lg1 = ln_gamma(1.0 / alpha);
    let lg3 = ln_gamma(3.0 / alpha);
    let b = ((lg3 - lg1) * alpha / 2.0).exp();
    let a = alpha * b.powf(1.0 / alpha) / (2.0 * lg1.exp());
    (a, b)
}

/// One point of a fit: |c|, ln of the observed density, the (n + 1/2) count and the factor from
/// a density to an expected count (entries * measure).
#[derive(Debug, Clone, Copy)]
struct Point {
    x: f64,
    y: f64,
    n: f64,
    to_count: f64,
}

fn point(b: &super::distribution::DistBin, entries: f64) -> Point {
    let to_count = entries * 2.0 * (b.hi - b.lo);
    let n = b.count + 0.5;
    Point {
        x: b.centre(),
        y: (n / to_count).ln(),
        n,
        to_count,
    }
}

fn select(folded: &Distribution, opts: &FitOptions) -> Vec<Point> {
    let mut pts = Vec::new();
    match opts.range {
        FitRange::Auto { c_min } => {
            for b in folded.bins.iter().filter(|b| b.centre() >= c_min) {
                if b.count < opts.min_count {
                    break;
                }
                pts.push(point(b, folded.entries));
            }
        }
        FitRange::Fixed { c_min, c_max } => {
            for b in &folded.bins {
                let x = b.centre();
                if x >= c_min && x <= c_max && b.count > 0.0 {
                    pts.push(point(b, folded.entries));
                }
            }
        }
    }
    pts
}

/// For fixed alpha, the weighted linear least squares of y = A - B t, t = x^alpha:
/// returns (A, B, chi^2).
fn linear(pts: &[Point], w: &[f64], alpha: f64) -> (f64, f64, f64) {
    let (mut s, mut st, mut sy, mut stt, mut sty) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (p, &wi) in pts.iter().zip(w) {
        let t = p.x.powf(alpha);
        s += wi;
        st += wi * t;
        sy += wi * p.y;
        stt += wi * t * t;
        sty += wi * t * p.y;
    }
    let det = s * stt - st * st;
    let slope = (s * sty - st * sy) / det;
    let intercept = (sy - slope * st) / s;
    let chi2 = pts
        .iter()
        .zip(w)
        .map(|(p, &wi)| {
            let r = p.y - intercept - slope * p.x.powf(alpha);
            wi * r * r
        })
        .sum();
    (intercept, -slope, chi2)
}

/// The alpha that minimises chi^2 (grid, then golden section).
fn best_alpha(pts: &[Point], w: &[f64], lo: f64, hi: f64) -> f64 {
    let step = 0.01;
    let n = ((hi - lo) / step).ceil() as usize;
    let mut best = (f64::INFINITY, lo);
    for k in 0..=n {
        let alpha = (lo + k as f64 * step).min(hi);
        let c = linear(pts, w, alpha).2;
        if c < best.0 {
            best = (c, alpha);
        }
    }
    let (mut a, mut b) = ((best.1 - step).max(lo), (best.1 + step).min(hi));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - g * (b - a);
    let mut x2 = a + g * (b - a);
    let mut f1 = linear(pts, w, x1).2;
    let mut f2 = linear(pts, w, x2).2;
    while b - a > 1e-9 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = linear(pts, w, x1).2;
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = linear(pts, w, x2).2;
        }
    }
    0.5 * (a + b)
}

/// Global fit of a folded distribution (see the module documentation).
pub fn fit_stretched(
    folded: &Distribution,
    opts: &FitOptions,
) -> Result<StretchedExpFit, AnalysisError> {
    if !folded.folded {
        return Err(AnalysisError::Fit(
            "the distribution must be folded onto |c|".into(),
        ));
    }
    let pts = select(folded, opts);
    if pts.len() < 4 {
        return Err(AnalysisError::Fit(format!(
            "{} bins in the fit range, need at least 4",
            pts.len()
        )));
    }
    // Pass 1: weights n + 1/2; pass 2: weights = expected counts of the pass-1 fit.
    let mut w: Vec<f64> = pts.iter().map(|p| p.n).collect();
    let mut alpha = best_alpha(&pts, &w, opts.alpha_min, opts.alpha_max);
    let (mut la, mut b, _) = linear(&pts, &w, alpha);
    w = pts
        .iter()
        .map(|p| p.to_count * (la - b * p.x.powf(alpha)).exp())
        .collect();
    alpha = best_alpha(&pts, &w, opts.alpha_min, opts.alpha_max);
    let chi2;
    (la, b, chi2) = linear(&pts, &w, alpha);
    // Formal covariance of (ln a, B, alpha): (J^T W J)^{-1}, model m = ln a - B x^alpha.
    let mut m = Matrix3::<f64>::zeros();
    for (p, &wi) in pts.iter().zip(&w) {
        let t = p.x.powf(alpha);
        let j = [1.0, -t, -b * t * p.x.ln()];
        for r in 0..3 {
            for c in 0..3 {
                m[(r, c)] += wi * j[r] * j[c];
            }
        }
    }
    let cov = m
        .cholesky()
        .ok_or_else(|| AnalysisError::Fit("singular fit (degenerate range?)".into()))?
        .inverse();
    let a = la.exp();
    let first = pts.first().map_or(f64::NAN, |p| p.x);
    let last = pts.last().map_or(f64::NAN, |p| p.x);
    Ok(StretchedExpFit {
        a,
        b,
        alpha,
        a_err: a * cov[(0, 0)].sqrt(),
        b_err: cov[(1, 1)].sqrt(),
        alpha_err: cov[(2, 2)].sqrt(),
        range: [first, last],
        chi2,
        ndf: pts.len() - 3,
        points: pts.len(),
    })
}

/// Local exponent over `opts.ln_c_min <= ln |c| <= opts.ln_c_max` (bin centres), with
/// normalisation `a` (chosen by the caller per `opts.norm`). Weighted linear fit of
/// y = ln(ln a - ln P) = ln B + alpha ln|c|, var(y) = var(ln P) / (ln a - ln P)^2 with
/// var(ln P) = 1 / (n + 1/2); bins with P >= a are skipped.
pub fn local_alpha(
    folded: &Distribution,
    a: f64,
    opts: &LocalAlphaOptions,
) -> Result<LocalAlpha, AnalysisError> {
    if !folded.folded {
        return Err(AnalysisError::Fit(
            "the distribution must be folded onto |c|".into(),
        ));
    }
    if !(a > 0.0 && a.is_finite()) {
        return Err(AnalysisError::Fit(format!(
            "normalisation a = {a} is not positive"
        )));
    }
    let ln_a = a.ln();
    let (mut s, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut points = 0;
    for b in &folded.bins {
        let x = b.centre();
        if x <= 0.0 || b.count <= 0.0 {
            continue;
        }
        let lx = x.ln();
        if lx < opts.ln_c_min || lx > opts.ln_c_max {
            continue;
        }
        let p = point(b, folded.entries);
        let d = ln_a - p.y;
        if d <= 0.0 {
            continue;
        }
        let y = d.ln();
        let w = p.n * d * d;
        s += w;
        sx += w * lx;
        sy += w * y;
        sxx += w * lx * lx;
        sxy += w * lx * y;
        points += 1;
    }
    if points < 3 {
        return Err(AnalysisError::Fit(format!(
            "{points} bins in the local-alpha range, need at least 3"
        )));
    }
    let det = s * sxx - sx * sx;
    let slope = (s * sxy - sx * sy) / det;
    let intercept = (sy - slope * sx) / s;
    Ok(LocalAlpha {
        alpha: slope,
        alpha_err: (s / det).sqrt(),
        b: intercept.exp(),
        a,
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::distribution::DistBin;

    #[test]
    fn unit_variance_constants_match_physics_md() {
        for (alpha, a, b) in [
            (2.0, 0.3989, 0.5),
            (1.8, 0.4222, 0.5972),
            (1.51, 0.4736, 0.7886),
            (1.5, 0.4760, 0.7966),
            (1.3, 0.5349, 0.9845),
            (
                1.0,
                std::f64::consts::FRAC_1_SQRT_2,
                std::f64::consts::SQRT_2,
            ),
        ] {
            let (ga, gb) = unit_variance_constants(alpha);
            assert!((ga - a).abs() < 1e-4, "alpha {alpha}: a {ga}");
            assert!((gb - b).abs() < 1e-4, "alpha {alpha}: B {gb}");
        }
    }

    /// A folded distribution with exactly the expected counts of a stretched exponential.
    fn noiseless(a: f64, b: f64, alpha: f64, entries: f64) -> Distribution {
        let mut bins = vec![];
        let w = 0.1;
        let mut lo = 0.0;
        let mut hi = 0.05;
        while hi < 8.0 {
            let x: f64 = 0.5 * (lo + hi);
            let measure = 2.0 * (hi - lo);
            let d = a * (-b * x.powf(alpha)).exp();
            bins.push(DistBin {
                lo,
                hi,
                count: d * entries * measure - 0.5, // the fit adds 1/2 back
                density: d,
                density_err: 0.0,
            });
            lo = hi;
            hi += w;
        }
        Distribution {
            bins,
            entries,
            underflow: 0.0,
            overflow: 0.0,
            folded: true,
        }
    }

    #[test]
    fn exact_points_are_fitted_exactly() {
        let d = noiseless(0.476, 0.7966, 1.5, 1e9);
        let f = fit_stretched(&d, &FitOptions::default()).unwrap();
        assert!((f.alpha - 1.5).abs() < 1e-6, "{f:?}");
        assert!((f.b - 0.7966).abs() < 1e-6);
        assert!((f.a - 0.476).abs() < 1e-6);
        assert!(f.chi2 < 1e-6);
        assert!(f.range[0] > 1.0 && f.range[0] < 1.1);
        let l = local_alpha(&d, f.a, &LocalAlphaOptions::default()).unwrap();
        assert!((l.alpha - 1.5).abs() < 1e-5, "{l:?}");
        assert!((l.b - 0.7966).abs() < 1e-5);
        let fixed = FitOptions {
            range: FitRange::Fixed {
                c_min: 2.0,
                c_max: 4.0,
            },
            ..FitOptions::default()
        };
        let f2 = fit_stretched(&d, &fixed).unwrap();
        assert!((f2.alpha - 1.5).abs() < 1e-6);
        assert_eq!(f2.points, 20);
    }
}
