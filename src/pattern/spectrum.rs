//! The pattern of a smoothed height field (docs/physics.md §9.4, the benchmark's
//! `harness/balls_bench/metrics.py`): its contrast, the wavelength of the strongest radial
//! Fourier shell after mean removal and a 2-D Hann window, and the angular orders Q2, Q4, Q6 of
//! the power in that shell.

use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use super::field::Field;

/// What one height field shows.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PatternMetrics {
    /// Standard deviation of the smoothed field, d.
    pub contrast: f64,
    /// Wavelength of the strongest shell, d (0: none).
    pub wavelength: f64,
    pub q2: f64,
    pub q4: f64,
    pub q6: f64,
}

/// The metrics of the smoothed field `field` over a square box of side `box_width`. Shells are
/// 1 / box_width wide (`rint` of the radial wavenumber in units of the box); the two lowest
/// (the mean and the box scale) do not count; Q_m = |sum P exp(i m theta)| / sum P over the
/// Fourier modes within 0.75 shell widths of the strongest shell.
pub fn metrics(field: &Field, box_width: f64) -> PatternMetrics {
    let n = field.n;
    let (mean, contrast) = field.mean_std();
    if contrast == 0.0 {
        return PatternMetrics::default();
    }
    // numpy.hanning(n): 0.5 - 0.5 cos(2 pi j / (n - 1)).
    let hann: Vec<f64> = (0..n)
        .map(|j| {
            if n > 1 {
                0.5 - 0.5 * (std::f64::consts::TAU * j as f64 / (n - 1) as f64).cos()
            } else {
                1.0
            }
        })
        .collect();
    let mut data: Vec<Complex64> = (0..n * n)
        .map(|k| {
            let (iy, ix) = (k / n, k % n);
            Complex64::new(
                (field.values[k] - mean) / contrast * hann[iy] * hann[ix],
                0.0,
            )
        })
        .collect();
    fft_2d(&mut data, n);
    // The wavenumber of index j in units of 1 / box_width (numpy.fft.fftfreq times n d).
    let freq = |j: usize| {
        if j < n.div_ceil(2) {
            j as f64
        } else {
            j as f64 - n as f64
        }
    };
    let mut shells = vec![0.0f64; n + 2];
    for (k, c) in data.iter().enumerate() {
        let (fy, fx) = (freq(k / n), freq(k % n));
        let shell = fx.hypot(fy).round_ties_even() as usize;
        if shell < shells.len() {
            shells[shell] += c.norm_sqr();
        }
    }
    shells[0] = 0.0;
    shells[1] = 0.0;
    // The first of equal maxima, as numpy.argmax.
    let mut peak = 0;
    for (s, &p) in shells.iter().enumerate() {
        if p > shells[peak] {
            peak = s;
        }
    }
    if peak == 0 || shells[peak] <= 0.0 {
        return PatternMetrics {
            contrast,
            ..PatternMetrics::default()
        };
    }
    let mut sums = [Complex64::new(0.0, 0.0); 3];
    let mut total = 0.0;
    for (k, c) in data.iter().enumerate() {
        let (fy, fx) = (freq(k / n), freq(k % n));
        if (fx.hypot(fy) - peak as f64).abs() <= 0.75 {
            let power = c.norm_sqr();
            let theta = fy.atan2(fx);
            total += power;
            for (s, m) in sums.iter_mut().zip([2.0, 4.0, 6.0]) {
                *s += Complex64::from_polar(power, m * theta);
            }
        }
    }
    let order = |s: Complex64| if total > 0.0 { s.norm() / total } else { 0.0 };
    PatternMetrics {
        contrast,
        wavelength: box_width / peak as f64,
        q2: order(sums[0]),
        q4: order(sums[1]),
        q6: order(sums[2]),
    }
}

/// In-place 2-D FFT of an `n` x `n` row-major array: rows, then columns.
fn fft_2d(data: &mut [Complex64], n: usize) {
    let fft = FftPlanner::new().plan_fft_forward(n);
    for row in data.chunks_exact_mut(n) {
        fft.process(row);
    }
    let mut column = vec![Complex64::new(0.0, 0.0); n];
    for ix in 0..n {
        for (iy, c) in column.iter_mut().enumerate() {
            *c = data[iy * n + ix];
        }
        fft.process(&mut column);
        for (iy, c) in column.iter().enumerate() {
            data[iy * n + ix] = *c;
        }
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{PI, TAU};

    use super::*;

    /// A field of `n` x `n` cells over a box of side `w`: the sum of cosines along the given
    /// directions (angles) with wavelength `lambda`.
    fn waves(n: usize, w: f64, lambda: f64, angles: &[f64]) -> Field {
        let k = TAU / lambda;
        let values = (0..n * n)
            .map(|i| {
                let (x, y) = (
                    ((i % n) as f64 + 0.5) * w / n as f64,
                    ((i / n) as f64 + 0.5) * w / n as f64,
                );
                angles
                    .iter()
                    .map(|a| (k * (x * a.cos() + y * a.sin())).cos())
                    .sum()
            })
            .collect();
        Field { n, values }
    }

    /// The benchmark's own `height_metrics` (numpy 2, `harness/balls_bench/metrics.py`, run on
    /// the same fields without its smoothing step) gives these numbers; the Hann window spreads
    /// each peak over neighbouring modes of the shell, so the orders are below 1.
    const NUMPY: [(&str, [f64; 5]); 3] = [
        (
            "stripes",
            [
                std::f64::consts::FRAC_1_SQRT_2,
                20.0,
                0.9738411206484396,
                0.8993925242298488,
                0.7881154984331209,
            ],
        ),
        (
            "squares",
            [
                1.0,
                25.0,
                6.396789108517234e-17,
                0.8493918039068533,
                6.396789108517234e-17,
            ],
        ),
        (
            "hexagons",
            [
                1.2287239557433327,
                16.666666666666668,
                0.10077723650636179,
                0.05773240784012932,
                0.8437692255366026,
            ],
        ),
    ];

    fn check(m: PatternMetrics, name: &str) {
        let want = NUMPY.iter().find(|(n, _)| *n == name).unwrap().1;
        let got = [m.contrast, m.wavelength, m.q2, m.q4, m.q6];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{name}: {got:?} vs {want:?}");
        }
    }

    #[test]
    fn stripes_give_their_wavelength_and_q2_first() {
        let m = metrics(&waves(100, 100.0, 20.0, &[0.0]), 100.0);
        assert_eq!(m.wavelength, 20.0);
        // Power at +k and -k: every even order is high, Q2 highest.
        assert!(m.q2 > 0.95 && m.q2 > m.q4 && m.q4 > m.q6, "{m:?}");
        check(m, "stripes");
    }

    #[test]
    fn squares_give_q4_and_no_q2_or_q6() {
        let m = metrics(&waves(100, 100.0, 25.0, &[0.0, PI / 2.0]), 100.0);
        assert_eq!(m.wavelength, 25.0);
        assert!(m.q4 > 0.8 && m.q2 < 1e-12 && m.q6 < 1e-12, "{m:?}");
        check(m, "squares");
    }

    #[test]
    fn hexagons_give_q6_and_little_q2_or_q4() {
        // Three waves 120 degrees apart, wavelength 100/6 d: the sixth shell.
        let m = metrics(
            &waves(100, 100.0, 100.0 / 6.0, &[0.0, TAU / 3.0, 2.0 * TAU / 3.0]),
            100.0,
        );
        assert_eq!(m.wavelength, 100.0 / 6.0);
        assert!(m.q6 > 0.8 && m.q2 < 0.15 && m.q4 < 0.1, "{m:?}");
        check(m, "hexagons");
    }

    #[test]
    fn a_flat_field_has_no_pattern() {
        let f = Field {
            n: 10,
            values: vec![1.5; 100],
        };
        assert_eq!(metrics(&f, 10.0), PatternMetrics::default());
    }
}
