//! Normalised distributions of the scaled velocity c = v / sigma: a table of bins with
//! (possibly fractional) counts, densities and Poisson errors, made from a [`Histogram`] either
//! directly or by rescaling a fine velocity histogram by sigma, and folded onto |c|.
//!
//! Owns the bookkeeping between raw velocity histograms and what the fits read; no fitting.

use serde::{Deserialize, Serialize};

use super::histogram::{Axis, Histogram};
use super::AnalysisError;

/// One bin of a distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DistBin {
    pub lo: f64,
    pub hi: f64,
    /// Entries in the bin (fractional after rebinning).
    pub count: f64,
    /// Probability density, `count / (entries * measure)`, where the measure is the bin width
    /// (twice the width for a folded bin, which collects both signs).
    pub density: f64,
    /// Poisson error of the density, `sqrt(count) / (entries * measure)`.
    pub density_err: f64,
}

impl DistBin {
    pub fn centre(&self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
}

/// A binned, normalised distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    pub bins: Vec<DistBin>,
    /// All entries, including those outside the bins: the normalisation.
    pub entries: f64,
    pub underflow: f64,
    pub overflow: f64,
    /// Whether bins are on |c| (both signs collected).
    pub folded: bool,
}

fn make_bins(
    edges: &[(f64, f64)],
    counts: &[f64],
    entries: f64,
    measure_factor: f64,
) -> Vec<DistBin> {
    edges
        .iter()
        .zip(counts)
        .map(|(&(lo, hi), &count)| {
            let m = entries * measure_factor * (hi - lo);
            let (density, density_err) = if m > 0.0 {
                (count / m, count.max(0.0).sqrt() / m)
            } else {
                (0.0, 0.0)
            };
            DistBin {
                lo,
                hi,
                count,
                density,
                density_err,
            }
        })
        .collect()
}

impl Distribution {
    /// The distribution of a histogram as filled.
    pub fn from_histogram(h: &Histogram) -> Distribution {
        let edges: Vec<(f64, f64)> = (0..h.axis.bins())
            .map(|i| (h.axis.edge(i), h.axis.edge(i + 1)))
            .collect();
        let counts: Vec<f64> = h.counts.iter().map(|&c| c as f64).collect();
        let entries = h.entries() as f64;
        Distribution {
            bins: make_bins(&edges, &counts, entries, 1.0),
            entries,
            underflow: h.underflow as f64,
            overflow: h.overflow as f64,
            folded: false,
        }
    }

    /// The distribution of `x / scale` for the values in `fine`, on the uniform axis `target`.
    /// Each fine bin's count is shared among the target bins it overlaps in proportion to the
    /// overlap (a uniform density inside a fine bin); the error this makes is of second order in
    /// the fine bin width, which the caller keeps much smaller than the target's.
    pub fn rescaled(
        fine: &Histogram,
        scale: f64,
        target: &Axis,
    ) -> Result<Distribution, AnalysisError> {
        let (lo, hi, n) = match *target {
            Axis::Uniform { lo, hi, bins } => (lo, hi, bins),
            Axis::Asinh { .. } => {
                return Err(AnalysisError::InvalidAxis(
                    "rescaling needs a uniform target axis".into(),
                ))
            }
        };
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(AnalysisError::NoData(format!(
                "scale {scale} is not positive"
            )));
        }
        let w = (hi - lo) / n as f64;
        let mut counts = vec![0.0; n];
        let mut under = fine.underflow as f64;
        let mut over = fine.overflow as f64;
        for (i, &m) in fine.counts.iter().enumerate() {
            if m == 0 {
                continue;
            }
            let m = m as f64;
            let a = fine.axis.edge(i) / scale;
            let b = fine.axis.edge(i + 1) / scale;
            let len = b - a;
            if b <= lo {
                under += m;
                continue;
            }
            if a >= hi {
                over += m;
                continue;
            }
            if a < lo {
                under += m * (lo - a) / len;
            }
            if b > hi {
                over += m * (b - hi) / len;
            }
            let (ca, cb) = (a.max(lo), b.min(hi));
            let j0 = (((ca - lo) / w) as usize).min(n - 1);
            let j1 = (((cb - lo) / w) as usize).min(n - 1);
            for (j, c) in counts.iter_mut().enumerate().take(j1 + 1).skip(j0) {
                let bl = lo + j as f64 * w;
                let overlap = cb.min(bl + w) - ca.max(bl);
                if overlap > 0.0 {
                    *c += m * overlap / len;
                }
            }
        }
        let edges: Vec<(f64, f64)> = (0..n)
            .map(|j| (target.edge(j), target.edge(j + 1)))
            .collect();
        let entries = fine.entries() as f64;
        Ok(Distribution {
            bins: make_bins(&edges, &counts, entries, 1.0),
            entries,
            underflow: under,
            overflow: over,
            folded: false,
        })
    }

    /// Fold onto |c|: bin i and its mirror image are added; an odd middle bin `[-h, h]` becomes
    /// `[0, h]`. The density stays that of the (symmetrised) signed variable. Needs bins
    /// symmetric about zero.
    pub fn fold(&self) -> Result<Distribution, AnalysisError> {
        if self.folded {
            return Ok(self.clone());
        }
        let n = self.bins.len();
        let tol = 1e-9 * self.bins.iter().map(|b| b.hi.abs()).fold(0.0, f64::max);
        for i in 0..n {
            let (a, b) = (&self.bins[i], &self.bins[n - 1 - i]);
            if (a.lo + b.hi).abs() > tol {
                return Err(AnalysisError::InvalidAxis(
                    "folding needs bins symmetric about zero".into(),
                ));
            }
        }
        let mut edges = Vec::new();
        let mut counts = Vec::new();
        if n % 2 == 1 {
            let mid = &self.bins[n / 2];
            edges.push((0.0, mid.hi));
            // The middle bin's measure in c is its full width, 2 * mid.hi: measure factor 2.
            counts.push(mid.count);
        }
        for i in n.div_ceil(2)..n {
            let b = &self.bins[i];
            edges.push((b.lo, b.hi));
            counts.push(b.count + self.bins[n - 1 - i].count);
        }
        Ok(Distribution {
            bins: make_bins(&edges, &counts, self.entries, 2.0),
            entries: self.entries,
            underflow: 0.0,
            overflow: self.underflow + self.overflow,
            folded: true,
        })
    }

    /// Density of the bin containing c = 0 (for a folded distribution, its first bin).
    pub fn central_density(&self) -> Option<f64> {
        self.bins
            .iter()
            .find(|b| b.lo <= 0.0 && 0.0 < b.hi)
            .or_else(|| self.bins.first().filter(|_| self.folded))
            .map(|b| b.density)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rescaling_conserves_counts_and_folding_symmetrises() {
        let fine = Axis::asinh(0.001, 20.0, 400).unwrap();
        let mut h = Histogram::new(fine);
        for i in 0..20_000 {
            let v = ((i as f64 + 0.5) / 20_000.0 - 0.5) * 6.0; // uniform on [-3, 3)
            h.fill(v);
        }
        let target = Axis::centred(0.1, 20).unwrap(); // [-2.05, 2.05)
        let d = Distribution::rescaled(&h, 2.0, &target).unwrap(); // c uniform on [-1.5, 1.5)
        let total: f64 = d.bins.iter().map(|b| b.count).sum::<f64>() + d.underflow + d.overflow;
        assert!((total - 20_000.0).abs() < 1e-6);
        for b in &d.bins {
            let want = if b.hi <= 1.5 && b.lo >= -1.5 {
                1.0 / 3.0
            } else {
                -1.0
            };
            if want > 0.0 {
                assert!((b.density - want).abs() < 2e-3, "{b:?}");
            }
        }
        let f = d.fold().unwrap();
        assert_eq!(f.bins.len(), 21);
        assert_eq!(f.bins[0].lo, 0.0);
        assert!((f.bins[0].hi - 0.05).abs() < 1e-12);
        assert!((f.bins[0].density - 1.0 / 3.0).abs() < 2e-3);
        assert!((f.bins[5].density - 1.0 / 3.0).abs() < 2e-3);
        let folded_total: f64 = f.bins.iter().map(|b| b.count).sum();
        assert!((folded_total - 20_000.0).abs() < 1e-6);
        assert!((d.central_density().unwrap() - 1.0 / 3.0).abs() < 2e-3);
    }
}
