//! Mergeable accumulators: a fixed-bin 1-D [`Histogram`] (integer counts, under/overflow, Poisson
//! error bars, density normalisation) and [`Moments`] (count, sums of v, v^2, v^4).
//!
//! Owns only accumulation and merging. Merging histograms adds integer counts, so it is exact and
//! associative: shards of a sweep combine to the histogram a single run would have filled. Moment
//! sums are compensated (Neumaier) f64 sums: merging them is associative up to rounding.

use serde::{Deserialize, Serialize};

use super::AnalysisError;

/// How a histogram's range is cut into bins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Axis {
    /// `bins` equal bins over `[lo, hi)`.
    Uniform { lo: f64, hi: f64, bins: usize },
    /// Bins equal in `u = asinh(x / scale)` over `u` in `[-u_max, u_max)`: width `~ scale / n`
    /// near zero, a constant relative width far out. Used for velocities whose scale is not known
    /// in advance (the measurement rebins them into `c = v / sigma` at the end).
    Asinh { scale: f64, u_max: f64, bins: usize },
}

/// Where a value falls on an [`Axis`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    Under,
    Bin(usize),
    Over,
    /// NaN.
    Invalid,
}

fn bad(what: &str, why: &str) -> AnalysisError {
    AnalysisError::InvalidAxis(format!("{what}: {why}"))
}

impl Axis {
    /// `bins` equal bins over `[lo, hi)`.
    pub fn uniform(lo: f64, hi: f64, bins: usize) -> Result<Axis, AnalysisError> {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(bad("uniform axis", "needs finite lo < hi"));
        }
        if bins == 0 {
            return Err(bad("uniform axis", "needs at least one bin"));
        }
        Ok(Axis::Uniform { lo, hi, bins })
    }

    /// `2 * half_bins` bins of width `width` over `[-half_bins * width, half_bins * width)`: a
    /// bin edge at zero (the layout the map model's fast filler needs).
    pub fn symmetric(width: f64, half_bins: usize) -> Result<Axis, AnalysisError> {
        let hi = width * half_bins as f64;
        Axis::uniform(-hi, hi, 2 * half_bins)
    }

    /// `2 * half_bins + 1` bins of width `width`, the middle one centred on zero: over
    /// `[-(half_bins + 1/2) width, (half_bins + 1/2) width)`.
    pub fn centred(width: f64, half_bins: usize) -> Result<Axis, AnalysisError> {
        let hi = width * (half_bins as f64 + 0.5);
        Axis::uniform(-hi, hi, 2 * half_bins + 1)
    }

    /// Bins uniform in `asinh(x / scale)` covering `|x| < x_max`, `bins_per_unit` bins per unit
    /// of `u` (relative resolution `1 / bins_per_unit` for `|x| >> scale`).
    pub fn asinh(scale: f64, x_max: f64, bins_per_unit: usize) -> Result<Axis, AnalysisError> {
        if !(scale > 0.0 && scale.is_finite() && x_max > scale && x_max.is_finite()) {
            return Err(bad("asinh axis", "needs 0 < scale < x_max, finite"));
        }
        if bins_per_unit == 0 {
            return Err(bad("asinh axis", "needs at least one bin per unit"));
        }
        // Round the range up to whole bins of width exactly 1 / bins_per_unit in u.
        let half = ((x_max / scale).asinh() * bins_per_unit as f64).ceil();
        let u_max = half / bins_per_unit as f64;
        let bins = 2 * half as usize;
        Ok(Axis::Asinh { scale, u_max, bins })
    }

    pub fn bins(&self) -> usize {
        match *self {
            Axis::Uniform { bins, .. } | Axis::Asinh { bins, .. } => bins,
        }
    }

    /// Edge `i` (`0 <= i <= bins`): bin `i` is `[edge(i), edge(i + 1))`.
    pub fn edge(&self, i: usize) -> f64 {
        match *self {
            Axis::Uniform { lo, hi, bins } => {
                if i >= bins {
                    hi
                } else {
                    lo + (hi - lo) * i as f64 / bins as f64
                }
            }
            Axis::Asinh { scale, u_max, bins } => {
                let u = -u_max + 2.0 * u_max * i as f64 / bins as f64;
                scale * u.sinh()
            }
        }
    }

    /// All `bins + 1` edges.
    pub fn edges(&self) -> Vec<f64> {
        (0..=self.bins()).map(|i| self.edge(i)).collect()
    }

    pub fn lo(&self) -> f64 {
        self.edge(0)
    }

    pub fn hi(&self) -> f64 {
        self.edge(self.bins())
    }

    /// The slot of `x`: bin `i` holds `[edge(i), edge(i + 1))` exactly. The bin computed from
    /// `x` can be one off next to an edge (rounding of `x - lo`: with an edge at zero, values
    /// below about 1e-16 |lo| fell on the wrong side whatever their sign), so the edges decide.
    #[inline]
    pub fn slot(&self, x: f64) -> Slot {
        if x.is_nan() {
            return Slot::Invalid;
        }
        let (t, bins) = match *self {
            Axis::Uniform { lo, hi, bins } => ((x - lo) / (hi - lo), bins),
            Axis::Asinh { scale, u_max, bins } => {
                (((x / scale).asinh() + u_max) / (2.0 * u_max), bins)
            }
        };
        // The bin of t, clamped to the range (t * bins can round to bins for t just below 1);
        // then its edges decide.
        let k = ((t.max(0.0) * bins as f64) as usize).min(bins - 1);
        if x < self.edge(k) {
            if k == 0 {
                Slot::Under
            } else {
                Slot::Bin(k - 1)
            }
        } else if x >= self.edge(k + 1) {
            if k + 1 == bins {
                Slot::Over
            } else {
                Slot::Bin(k + 1)
            }
        } else {
            Slot::Bin(k)
        }
    }
}

/// Integer bin counts, stored sparsely in serialised form (most bins of a fine velocity axis
/// are empty).
mod sparse {
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Sparse {
        len: usize,
        /// (bin, count) for the non-empty bins, in bin order.
        nonzero: Vec<(usize, u64)>,
    }

    pub fn serialize<S: Serializer>(v: &[u64], s: S) -> Result<S::Ok, S::Error> {
        Sparse {
            len: v.len(),
            nonzero: v
                .iter()
                .enumerate()
                .filter(|(_, &c)| c > 0)
                .map(|(i, &c)| (i, c))
                .collect(),
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u64>, D::Error> {
        let sp = Sparse::deserialize(d)?;
        let mut v = vec![0; sp.len];
        for (i, c) in sp.nonzero {
            *v.get_mut(i)
                .ok_or_else(|| D::Error::custom(format!("bin {i} beyond {} bins", sp.len)))? += c;
        }
        Ok(v)
    }
}

/// A fixed-bin histogram with integer counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    pub axis: Axis,
    #[serde(with = "sparse")]
    pub counts: Vec<u64>,
    pub underflow: u64,
    pub overflow: u64,
    /// NaN values offered (not in any bin, not in `entries`).
    pub invalid: u64,
}

impl Histogram {
    pub fn new(axis: Axis) -> Histogram {
        Histogram {
            axis,
            counts: vec![0; axis.bins()],
            underflow: 0,
            overflow: 0,
            invalid: 0,
        }
    }

    #[inline]
    pub fn fill(&mut self, x: f64) {
        self.fill_n(x, 1);
    }

    /// Count `x` `n` times.
    #[inline]
    pub fn fill_n(&mut self, x: f64, n: u64) {
        match self.axis.slot(x) {
            Slot::Under => self.underflow += n,
            Slot::Over => self.overflow += n,
            Slot::Invalid => self.invalid += n,
            Slot::Bin(i) => self.counts[i] += n,
        }
    }

    /// Counts inside the range.
    pub fn in_range(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// All valid entries, including under- and overflow: the normalisation of [`Self::density`].
    pub fn entries(&self) -> u64 {
        self.in_range() + self.underflow + self.overflow
    }

    fn check_compatible(&self, other: &Histogram) -> Result<(), AnalysisError> {
        if self.axis != other.axis || self.counts.len() != other.counts.len() {
            return Err(AnalysisError::Incompatible(format!(
                "histogram axes differ: {:?} vs {:?}",
                self.axis, other.axis
            )));
        }
        Ok(())
    }

    /// Add `other`'s counts (exact; requires the same axis).
    pub fn merge(&mut self, other: &Histogram) -> Result<(), AnalysisError> {
        self.check_compatible(other)?;
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.underflow += other.underflow;
        self.overflow += other.overflow;
        self.invalid += other.invalid;
        Ok(())
    }

    /// Remove `other`'s counts (exact; `other` must be a part of `self`), for leave-one-out
    /// (jackknife) estimates.
    pub fn subtract(&mut self, other: &Histogram) -> Result<(), AnalysisError> {
        self.check_compatible(other)?;
        let part = self.counts.iter().zip(&other.counts).all(|(a, b)| a >= b)
            && self.underflow >= other.underflow
            && self.overflow >= other.overflow
            && self.invalid >= other.invalid;
        if !part {
            return Err(AnalysisError::Incompatible(
                "subtracting a histogram that is not part of this one".into(),
            ));
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a -= b;
        }
        self.underflow -= other.underflow;
        self.overflow -= other.overflow;
        self.invalid -= other.invalid;
        Ok(())
    }

    pub fn width(&self, i: usize) -> f64 {
        self.axis.edge(i + 1) - self.axis.edge(i)
    }

    pub fn centre(&self, i: usize) -> f64 {
        0.5 * (self.axis.edge(i) + self.axis.edge(i + 1))
    }

    /// Probability density per bin, `count / (entries * width)` (0 when empty).
    pub fn density(&self) -> Vec<f64> {
        let n = self.entries() as f64;
        (0..self.counts.len())
            .map(|i| {
                if n > 0.0 {
                    self.counts[i] as f64 / (n * self.width(i))
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Poisson error of the density, `sqrt(count) / (entries * width)` (0 for an empty bin).
    pub fn density_err(&self) -> Vec<f64> {
        let n = self.entries() as f64;
        (0..self.counts.len())
            .map(|i| {
                if n > 0.0 {
                    (self.counts[i] as f64).sqrt() / (n * self.width(i))
                } else {
                    0.0
                }
            })
            .collect()
    }
}

pub use crate::numeric::CompensatedSum;

/// Count and sums of v, v^2, v^4 of a sample (moments about zero: the paper's
/// sigma = <v^2>^{1/2}, eq. 1).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Moments {
    pub count: u64,
    pub s1: CompensatedSum,
    pub s2: CompensatedSum,
    pub s4: CompensatedSum,
}

impl Moments {
    #[inline]
    pub fn push(&mut self, v: f64) {
        let v2 = v * v;
        self.count += 1;
        self.s1.add(v);
        self.s2.add(v2);
        self.s4.add(v2 * v2);
    }

    /// Add precomputed sums over `count` values (the map model's closed-form runs).
    pub fn add_sums(&mut self, count: u64, s1: f64, s2: f64, s4: f64) {
        self.count += count;
        self.s1.add(s1);
        self.s2.add(s2);
        self.s4.add(s4);
    }

    pub fn merge(&mut self, other: &Moments) {
        self.count += other.count;
        self.s1.merge(&other.s1);
        self.s2.merge(&other.s2);
        self.s4.merge(&other.s4);
    }

    /// `self` without the values of `other` (a part of it), for jackknife estimates.
    pub fn without(&self, other: &Moments) -> Moments {
        let neg = |s: &CompensatedSum| CompensatedSum {
            sum: -s.sum,
            comp: -s.comp,
        };
        let mut m = *self;
        m.count = self.count.saturating_sub(other.count);
        m.s1.merge(&neg(&other.s1));
        m.s2.merge(&neg(&other.s2));
        m.s4.merge(&neg(&other.s4));
        m
    }

    pub fn mean(&self) -> f64 {
        self.s1.value() / self.count as f64
    }

    /// `<v^2>`.
    pub fn mean_sq(&self) -> f64 {
        self.s2.value() / self.count as f64
    }

    /// `sigma = <v^2>^{1/2}` (NaN when empty).
    pub fn rms(&self) -> f64 {
        self.mean_sq().sqrt()
    }

    /// `<v^4> / <v^2>^2` (3 for a Gaussian; NaN when empty).
    pub fn kurtosis(&self) -> f64 {
        let m2 = self.mean_sq();
        self.s4.value() / self.count as f64 / (m2 * m2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_follow_the_edges_exactly() {
        // An edge at zero: the sign decides, however small the value.
        let a = Axis::symmetric(0.05, 100).unwrap();
        assert_eq!(a.slot(-1e-17), Slot::Bin(99));
        assert_eq!(a.slot(-f64::MIN_POSITIVE), Slot::Bin(99));
        assert_eq!(a.slot(0.0), Slot::Bin(100));
        assert_eq!(a.slot(1e-17), Slot::Bin(100));
        assert_eq!(a.slot(-3.3e-16), Slot::Bin(99));
        // Random values next to random edges of uniform and asinh axes.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let axes = [
            a,
            Axis::centred(0.1, 120).unwrap(),
            Axis::uniform(-0.3, 7.7, 17).unwrap(),
            Axis::Asinh {
                scale: 0.2,
                u_max: 4.0,
                bins: 81,
            },
        ];
        for axis in axes {
            let edges = axis.edges();
            for _ in 0..20_000 {
                let e = edges[rng.random_range(0..edges.len())];
                let ulps: i64 = rng.random_range(-3..=3);
                let x = if e == 0.0 {
                    // Next to zero: from 1e-300 up to the round-off of x - lo.
                    ulps as f64 * 10f64.powf(rng.random_range(-300.0..-14.0))
                } else {
                    f64::from_bits((e.to_bits() as i64 + ulps * e.signum() as i64) as u64)
                };
                let want = match edges.iter().rposition(|&b| b <= x) {
                    None => Slot::Under,
                    Some(i) if i == edges.len() - 1 => Slot::Over,
                    Some(i) => Slot::Bin(i),
                };
                assert_eq!(axis.slot(x), want, "{axis:?}: x = {x:e} next to edge {e:e}");
            }
        }
    }

    #[test]
    fn uniform_slots_and_edges() {
        let a = Axis::uniform(-1.0, 1.0, 4).unwrap();
        assert_eq!(a.slot(-1.0), Slot::Bin(0));
        assert_eq!(a.slot(-0.5), Slot::Bin(1));
        assert_eq!(a.slot(0.0), Slot::Bin(2));
        assert_eq!(a.slot(0.999_999), Slot::Bin(3));
        assert_eq!(a.slot(1.0), Slot::Over);
        assert_eq!(a.slot(-1.01), Slot::Under);
        assert_eq!(a.slot(f64::NAN), Slot::Invalid);
        assert_eq!(a.edges(), vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        let c = Axis::centred(0.1, 80).unwrap();
        assert_eq!(c.bins(), 161);
        assert_eq!(c.slot(0.049), Slot::Bin(80));
        assert_eq!(c.slot(-0.049), Slot::Bin(80));
    }

    #[test]
    fn asinh_axis_is_consistent() {
        let a = Axis::asinh(0.01, 100.0, 200).unwrap();
        let e = a.edges();
        assert!(e.windows(2).all(|w| w[0] < w[1]));
        assert!(e[0] <= -100.0 && *e.last().unwrap() >= 100.0);
        // Symmetric, with an edge at 0.
        assert!(e[a.bins() / 2].abs() < 1e-15);
        for &x in &[-50.0, -0.3, -1e-4, 0.0, 2e-3, 7.0, 99.0] {
            match a.slot(x) {
                Slot::Bin(i) => assert!(e[i] <= x * (1.0 + 1e-12) && x < e[i + 1] * (1.0 + 1e-12)),
                s => panic!("{x} -> {s:?}"),
            }
        }
        // Relative width 1/200 far out.
        let i = match a.slot(10.0) {
            Slot::Bin(i) => i,
            _ => unreachable!(),
        };
        let rel = (e[i + 1] - e[i]) / e[i];
        assert!((rel - 0.005).abs() < 1e-4, "{rel}");
    }

    #[test]
    fn merge_is_exact_and_serde_round_trips() {
        let a = Axis::asinh(0.01, 10.0, 50).unwrap();
        let xs: Vec<f64> = (0..1000)
            .map(|i| ((i * 7919) % 2001) as f64 / 80.0 - 12.5)
            .collect();
        let mut whole = Histogram::new(a);
        xs.iter().for_each(|&x| whole.fill(x));
        let mut parts: Vec<Histogram> = (0..3).map(|_| Histogram::new(a)).collect();
        for (k, &x) in xs.iter().enumerate() {
            parts[k % 3].fill(x);
        }
        let mut ab_c = parts[0].clone();
        ab_c.merge(&parts[1]).unwrap();
        ab_c.merge(&parts[2]).unwrap();
        let mut bc = parts[1].clone();
        bc.merge(&parts[2]).unwrap();
        let mut a_bc = parts[0].clone();
        a_bc.merge(&bc).unwrap();
        assert_eq!(ab_c, whole);
        assert_eq!(a_bc, whole);
        assert_eq!(whole.entries(), 1000);
        assert!(whole.underflow > 0 && whole.overflow > 0);
        let mut rest = whole.clone();
        rest.subtract(&parts[0]).unwrap();
        assert_eq!(rest, bc);
        assert!(parts[0].clone().subtract(&whole).is_err());
        let json = serde_json::to_string(&whole).unwrap();
        let back: Histogram = serde_json::from_str(&json).unwrap();
        assert_eq!(back, whole);
        let other = Histogram::new(Axis::uniform(0.0, 1.0, 3).unwrap());
        assert!(whole.clone().merge(&other).is_err());
    }

    #[test]
    fn density_normalises_and_errors_are_poisson() {
        let mut h = Histogram::new(Axis::uniform(0.0, 1.0, 2).unwrap());
        h.fill_n(0.25, 4);
        h.fill_n(0.75, 12);
        h.fill(5.0);
        let d = h.density();
        let e = h.density_err();
        assert_eq!(d, vec![4.0 / 17.0 / 0.5, 12.0 / 17.0 / 0.5]);
        assert_eq!(e, vec![2.0 / 17.0 / 0.5, 12f64.sqrt() / 17.0 / 0.5]);
    }

    #[test]
    fn moments_merge_and_gaussian_kurtosis() {
        let mut m = Moments::default();
        let mut parts = [Moments::default(), Moments::default()];
        for i in 0..1000 {
            let v = (i as f64 * 0.37).sin() * 2.0;
            m.push(v);
            parts[i % 2].push(v);
        }
        let mut merged = parts[0];
        merged.merge(&parts[1]);
        assert_eq!(merged.count, m.count);
        assert!((merged.mean_sq() - m.mean_sq()).abs() < 1e-14);
        assert!((merged.kurtosis() - m.kurtosis()).abs() < 1e-13);
        let rest = m.without(&parts[0]);
        assert_eq!(rest.count, parts[1].count);
        assert!((rest.mean_sq() - parts[1].mean_sq()).abs() < 1e-13);
        // A sine sampled uniformly in phase has <v^4>/<v^2>^2 = 3/2.
        assert!((m.kurtosis() - 1.5).abs() < 0.01);
    }

    #[test]
    fn compensated_sum_keeps_small_terms() {
        let mut s = CompensatedSum::default();
        s.add(1e16);
        for _ in 0..1000 {
            s.add(1.0);
        }
        s.add(-1e16);
        assert_eq!(s.value(), 1000.0);
    }
}
