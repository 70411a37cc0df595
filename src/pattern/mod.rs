//! Patterns of the vibrated layer (docs/physics.md §9.4): the top surface as a height field, its
//! contrast, wavelength and angular orders as the benchmark cbizon/granular_benchmark measures
//! them (`harness/METRICS.md`), the temporal period and the class of the 1998 paper's panels,
//! and the observer that gathers them over a run.
//!
//! Owns the numbers only; does no I/O (the summary is a serde type the caller writes).
//!
//! - [`field`]: [`Field`], the top heights on a grid and their periodic Gaussian smoothing.
//! - [`spectrum`]: [`PatternMetrics`] of a field (FFT by `rustfft`).
//! - [`temporal`]: correlations at lags of 1, 2 and 4 cycles, the period, [`PatternClass`].
//! - [`watch`]: [`PatternWatch`], the observer, and its [`PatternSummary`].

pub mod field;
pub mod spectrum;
pub mod temporal;
pub mod watch;

pub use field::Field;
pub use spectrum::{metrics, PatternMetrics};
pub use temporal::{classify, LagCorrelation, PatternClass};
pub use watch::{FrameMetrics, PatternSummary, PatternWatch, PhaseMetrics};

/// The Gaussian smoothing of the height field, in cells (the benchmark's `sigma=2`).
pub const SMOOTHING: f64 = 2.0;

/// Cells per side of the height field of a box `box_width` d wide: cells of about one
/// diameter, so 100 for the benchmark's 100 d box (its `100 x 100` grid), at least 8.
pub fn grid_for(box_width: f64) -> usize {
    (box_width.round() as usize).max(8)
}

/// The colour scale of height fields and heights (recordings, the montage): a perceptual dark
/// blue to yellow ramp (viridis' end points and middle stops), for x in [0, 1].
pub fn ramp(x: f32) -> [u8; 3] {
    let stops: [(f32, [f32; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    let k = stops.iter().position(|s| s.0 >= x).unwrap_or(4).max(1);
    let (a, b) = (stops[k - 1], stops[k]);
    let t = (x - a.0) / (b.0 - a.0);
    let mix = |i: usize| (a.1[i] + t * (b.1[i] - a.1[i])).round() as u8;
    [mix(0), mix(1), mix(2)]
}
