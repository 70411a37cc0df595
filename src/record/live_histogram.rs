//! The live velocity histograms of the band: densities of v/σ (σ² = <v²> over every sample so far)
//! in 0.1-wide bins over [-6, 6], updated every few frames over a whole run.
//!
//! σ changes as samples come in, so the bins cannot be counted once and kept. Instead every
//! sample goes into a fine, fixed, logarithmic grid of |v| (a Fenwick tree of counts, O(log M) per
//! sample), and each update reads the cumulative count at the 121 edges ±σ·x (O(log M) each). The
//! cost of an update no longer grows with the number of samples, and the run's total cost is linear
//! in its length. The fine grid is the leading bits of the f64 representation of |v|: 2^10 steps
//! per octave, so an edge is placed to within a relative 2^-10 ≈ 0.1 % (at 6σ, 0.6 % of a bar's
//! width; nearer the centre less).

/// Histogram bins of v/σ: 0.1 wide over [-6, 6].
pub(crate) const HIST_LO: f64 = -6.0;
pub(crate) const HIST_WIDTH: f64 = 0.1;
pub(crate) const HIST_BINS: usize = 120;

/// Edge `b` of the bins (0 ..= HIST_BINS), in units of σ.
#[inline]
pub(crate) fn bin_edge(b: usize) -> f64 {
    HIST_LO + b as f64 * HIST_WIDTH
}

/// Fine steps per octave of |v|, as bits of the f64 mantissa.
const MANTISSA_BITS: u32 = 10;
/// Octaves of |v| resolved: 2^-40 to 2^24 m/s (1e-12 to 1.7e7 m/s); smaller speeds count as the
/// smallest, larger as the largest.
const MIN_EXP: i64 = -40;
const MAX_EXP: i64 = 24;
/// Fine cells per sign.
const CELLS: usize = ((MAX_EXP - MIN_EXP) as usize) << MANTISSA_BITS;

/// One velocity component's samples.
pub(crate) struct BandHistogram {
    /// Fenwick tree over 2·CELLS cells: negative v from most negative up, then positive v.
    tree: Vec<u32>,
    n: u64,
    sum_sq: f64,
}

impl Default for BandHistogram {
    fn default() -> Self {
        BandHistogram {
            tree: vec![0; 2 * CELLS + 1],
            n: 0,
            sum_sq: 0.0,
        }
    }
}

/// The fine cell of |v| among CELLS: exponent and leading mantissa bits, clamped.
fn cell_of_magnitude(a: f64) -> usize {
    let bits = a.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i64 - 1023;
    if exp < MIN_EXP {
        return 0;
    }
    if exp >= MAX_EXP {
        return CELLS - 1;
    }
    let mantissa = (bits >> (52 - MANTISSA_BITS)) & ((1 << MANTISSA_BITS) - 1);
    (((exp - MIN_EXP) as usize) << MANTISSA_BITS) | mantissa as usize
}

/// The cell of v in the whole ordered range (0-based): below all cells of larger values.
fn cell(v: f64) -> usize {
    if v < 0.0 {
        CELLS - 1 - cell_of_magnitude(-v)
    } else {
        CELLS + cell_of_magnitude(v)
    }
}

impl BandHistogram {
    pub fn push(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.n += 1;
        self.sum_sq += v * v;
        let mut i = cell(v) + 1;
        while i < self.tree.len() {
            self.tree[i] += 1;
            i += i & i.wrapping_neg();
        }
    }

    /// Samples so far.
    pub fn samples(&self) -> u64 {
        self.n
    }

    /// σ = sqrt(<v²>) over the samples so far (None before the first, or if all are zero).
    pub fn sigma(&self) -> Option<f64> {
        let s = (self.sum_sq / self.n as f64).sqrt();
        (self.n > 0 && s > 0.0 && s.is_finite()).then_some(s)
    }

    /// Samples in cells below `cell` (exclusive).
    fn below_cell(&self, cell: usize) -> u64 {
        let mut i = cell.min(self.tree.len() - 1);
        let mut s = 0u64;
        while i > 0 {
            s += u64::from(self.tree[i]);
            i -= i & i.wrapping_neg();
        }
        s
    }

    /// Samples below v (to within the fine grid; exactly at 0).
    fn below(&self, v: f64) -> u64 {
        if v == 0.0 {
            return self.below_cell(CELLS);
        }
        self.below_cell(cell(v))
    }

    /// Density of v/σ per bin; samples outside [-6, 6] count in the normalisation, so the bars
    /// integrate to the fraction inside.
    pub fn density(&self) -> Vec<f64> {
        let mut bins = vec![0.0; HIST_BINS];
        if self.n == 0 {
            return bins;
        }
        let sigma = (self.sum_sq / self.n as f64).sqrt();
        if sigma.is_nan() || sigma <= 0.0 {
            return bins;
        }
        let norm = 1.0 / (self.n as f64 * HIST_WIDTH);
        let edge = |b: usize| {
            // Edge 60 is v = 0 exactly.
            let x = bin_edge(b);
            if b * 2 == HIST_BINS {
                0.0
            } else {
                x * sigma
            }
        };
        let mut lower = self.below(edge(0));
        for (b, bar) in bins.iter_mut().enumerate() {
            let upper = self.below(edge(b + 1));
            *bar = upper.saturating_sub(lower) as f64 * norm;
            lower = upper;
        }
        bins
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact density, for comparison.
    fn exact(samples: &[f64]) -> Vec<f64> {
        let n = samples.len() as f64;
        let sigma = (samples.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        let mut bins = vec![0.0; HIST_BINS];
        for v in samples {
            let b = ((v / sigma - HIST_LO) / HIST_WIDTH).floor();
            if b >= 0.0 && (b as usize) < HIST_BINS {
                bins[b as usize] += 1.0 / (n * HIST_WIDTH);
            }
        }
        bins
    }

    fn gaussian_like(count: usize, scale: f64) -> Vec<f64> {
        // Deterministic, roughly normal samples: sums of uniforms.
        let mut x = 1u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..count)
            .map(|_| scale * ((0..12).map(|_| next()).sum::<f64>() - 6.0))
            .collect()
    }

    #[test]
    fn a_gaussian_integrates_to_one_and_peaks_at_one_over_root_two_pi() {
        let mut h = BandHistogram::default();
        for v in gaussian_like(20000, 0.03) {
            h.push(v);
        }
        let d = h.density();
        let total: f64 = d.iter().sum::<f64>() * HIST_WIDTH;
        assert!((total - 1.0).abs() < 1e-3, "{total}");
        let peak = d[59].max(d[60]);
        assert!((peak - 0.3989).abs() < 0.03, "{peak}");
    }

    #[test]
    fn matches_the_exact_histogram_at_any_scale() {
        for scale in [1e-6, 0.02, 3.0, 400.0] {
            let samples = gaussian_like(5000, scale);
            let mut h = BandHistogram::default();
            samples.iter().for_each(|&v| h.push(v));
            let (a, b) = (h.density(), exact(&samples));
            // A sample within 0.1 % of an edge may land in the neighbouring bar (each moved
            // sample counts twice in the sum): about 0.4 % of the samples here.
            let moved = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum::<f64>()
                * HIST_WIDTH
                * samples.len() as f64
                / 2.0;
            assert!(
                moved <= 0.01 * samples.len() as f64,
                "scale {scale}: {moved} moved"
            );
        }
    }

    #[test]
    fn sigma_and_count_are_those_of_the_samples() {
        let mut h = BandHistogram::default();
        assert_eq!((h.samples(), h.sigma()), (0, None));
        h.push(0.0);
        assert_eq!(h.sigma(), None, "all zero: no scale");
        for v in [3.0, -3.0, 3.0] {
            h.push(v);
        }
        assert_eq!(h.samples(), 4);
        let s = h.sigma().unwrap();
        assert!((s - (27.0f64 / 4.0).sqrt()).abs() < 1e-12, "{s}");
    }

    #[test]
    fn zero_and_extremes_are_counted() {
        let mut h = BandHistogram::default();
        for v in [0.0, -0.0, 1e-300, -1e-300, 1.0, -1.0] {
            h.push(v);
        }
        h.push(f64::NAN);
        assert_eq!(h.n, 6);
        // v = 0 and the tiny ones sit in the two central bars, ±1 (±1.7σ) further out.
        let d = h.density();
        let centre = (d[59] + d[60]) * HIST_WIDTH * 6.0;
        assert!((centre - 4.0).abs() < 1e-9, "{centre}");
        let total = d.iter().sum::<f64>() * HIST_WIDTH * 6.0;
        assert!((total - 6.0).abs() < 1e-9, "{total}");
        // Beyond the grid: clamped, not lost.
        let mut h = BandHistogram::default();
        for v in [f64::MAX, -f64::MAX, 1.0] {
            h.push(v);
        }
        assert_eq!(h.below_cell(2 * CELLS), 3);
        assert_eq!(h.below(0.0), 1);
    }
}
