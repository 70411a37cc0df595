//! The layer's top surface as a height field (docs/physics.md §9.4, the benchmark's
//! `harness/METRICS.md`): per cell of a square grid over the box the highest sphere top above the
//! plate, empty cells at the median of the occupied ones, then a periodic Gaussian smoothing.

use glam::DVec3;

/// A square field of `n` x `n` values, row-major with rows along y: `values[iy * n + ix]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub n: usize,
    pub values: Vec<f64>,
}

impl Field {
    #[inline]
    pub fn at(&self, ix: usize, iy: usize) -> f64 {
        self.values[iy * self.n + ix]
    }

    /// The mean and the population standard deviation.
    pub fn mean_std(&self) -> (f64, f64) {
        let len = self.values.len().max(1) as f64;
        let mean = self.values.iter().sum::<f64>() / len;
        let var = self.values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / len;
        (mean, var.sqrt())
    }

    /// Pearson correlation with `other` (same size): 0 if either is constant.
    pub fn correlation(&self, other: &Field) -> f64 {
        let (ma, sa) = self.mean_std();
        let (mb, sb) = other.mean_std();
        if sa == 0.0 || sb == 0.0 {
            return 0.0;
        }
        let cov = self
            .values
            .iter()
            .zip(&other.values)
            .map(|(a, b)| (a - ma) * (b - mb))
            .sum::<f64>()
            / self.values.len() as f64;
        cov / (sa * sb)
    }
}

/// The top surface: for each of `n` x `n` cells over the `box_width` square (cell of a centre
/// `floor(x n / W)`, clipped to the grid), the largest `z + radius - plate_z`; empty cells take
/// the median of the occupied cells. `None` if no sphere is given.
pub fn top_heights(
    positions: &[DVec3],
    radii: &[f64],
    plate_z: f64,
    box_width: f64,
    n: usize,
) -> Option<Field> {
    let mut values = vec![f64::NEG_INFINITY; n * n];
    let scale = n as f64 / box_width;
    let cell = |x: f64| ((x * scale).floor().max(0.0) as usize).min(n - 1);
    for (r, &rad) in positions.iter().zip(radii) {
        let k = cell(r.y) * n + cell(r.x);
        values[k] = values[k].max(r.z + rad - plate_z);
    }
    let mut occupied: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if occupied.is_empty() {
        return None;
    }
    let median = median(&mut occupied);
    for v in &mut values {
        if !v.is_finite() {
            *v = median;
        }
    }
    Some(Field { n, values })
}

/// The median as numpy takes it: the middle value, or the mean of the two middle values.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Gaussian smoothing with standard deviation `sigma` cells on a periodic grid, the kernel cut
/// at `floor(4 sigma + 1/2)` cells and normalised, applied along x and then along y
/// (`scipy.ndimage.gaussian_filter(mode="wrap")`).
pub fn smooth(field: &Field, sigma: f64) -> Field {
    let n = field.n;
    let half = (4.0 * sigma + 0.5).floor() as isize;
    let mut kernel: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let sum: f64 = kernel.iter().sum();
    kernel.iter_mut().for_each(|w| *w /= sum);
    let wrap = |i: isize| i.rem_euclid(n as isize) as usize;
    let mut along_x = vec![0.0; n * n];
    for iy in 0..n {
        for ix in 0..n {
            along_x[iy * n + ix] = kernel
                .iter()
                .enumerate()
                .map(|(k, w)| w * field.values[iy * n + wrap(ix as isize + k as isize - half)])
                .sum();
        }
    }
    let mut values = vec![0.0; n * n];
    for iy in 0..n {
        for ix in 0..n {
            values[iy * n + ix] = kernel
                .iter()
                .enumerate()
                .map(|(k, w)| w * along_x[wrap(iy as isize + k as isize - half) * n + ix])
                .sum();
        }
    }
    Field { n, values }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_top_of_each_cell_and_the_median_elsewhere() {
        // Three spheres in a 2 x 2 grid over a box of width 2: two in cell (0, 0), one in
        // (1, 1); the plate at 0.5.
        let p = [
            DVec3::new(0.2, 0.3, 1.0),
            DVec3::new(0.7, 0.1, 2.0),
            DVec3::new(1.5, 1.9, 1.5),
        ];
        let f = top_heights(&p, &[0.5, 0.5, 0.25], 0.5, 2.0, 2).unwrap();
        assert_eq!(f.at(0, 0), 2.0);
        assert_eq!(f.at(1, 1), 1.25);
        // Empty cells: the median of 2.0 and 1.25.
        assert_eq!(f.at(1, 0), 1.625);
        assert_eq!(f.at(0, 1), 1.625);
        // A centre on the far wall belongs to the last cell.
        let f = top_heights(&[DVec3::new(2.0, 2.0, 0.0)], &[0.5], 0.0, 2.0, 2).unwrap();
        assert_eq!(f.at(1, 1), 0.5);
        assert!(top_heights(&[], &[], 0.0, 2.0, 2).is_none());
    }

    #[test]
    fn smoothing_keeps_the_mean_and_a_constant_and_damps_a_cosine_by_its_transfer() {
        let n = 50;
        let k = 5.0;
        let cosine = Field {
            n,
            values: (0..n * n)
                .map(|i| (std::f64::consts::TAU * k * (i % n) as f64 / n as f64).cos())
                .collect(),
        };
        let s = smooth(&cosine, 2.0);
        // A cosine of wavenumber q is multiplied by the kernel's discrete transfer
        // sum_j w_j cos(q j), close to exp(-q^2 sigma^2 / 2) (the kernel is cut at 4 sigma,
        // where its weight is exp(-8) of the centre's).
        let q = std::f64::consts::TAU * k / n as f64;
        let w: Vec<f64> = (-8..=8)
            .map(|j: i32| (-0.125 * (j * j) as f64).exp())
            .collect();
        let total: f64 = w.iter().sum();
        let transfer: f64 = (-8..=8)
            .zip(&w)
            .map(|(j, wj)| wj / total * (q * j as f64).cos())
            .sum();
        assert!((transfer - (-2.0 * q * q).exp()).abs() < 1e-3);
        for i in 0..n * n {
            assert!((s.values[i] - transfer * cosine.values[i]).abs() < 1e-12);
        }
        let flat = Field {
            n,
            values: vec![3.25; n * n],
        };
        assert!(smooth(&flat, 2.0)
            .values
            .iter()
            .all(|v| (v - 3.25).abs() < 1e-14));
    }

    #[test]
    fn correlation_of_a_field_with_itself_and_its_negative() {
        let f = Field {
            n: 3,
            values: vec![1.0, 2.0, 0.5, 4.0, 3.0, 2.0, 0.0, 1.0, 5.0],
        };
        let neg = Field {
            n: 3,
            values: f.values.iter().map(|v| 7.0 - 2.0 * v).collect(),
        };
        assert!((f.correlation(&f) - 1.0).abs() < 1e-14);
        assert!((f.correlation(&neg) + 1.0).abs() < 1e-14);
    }
}
