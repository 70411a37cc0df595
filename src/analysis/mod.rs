//! Analysis of velocity distributions (physics.md §6): mergeable histograms and moments, the
//! stretched-exponential fits and the paper's local exponent, the MD measurement observer with
//! block error bars, and the paper's discrete map model (Fig. 4) with its exact distribution.
//!
//! Owns everything from raw velocities to reported numbers; does no I/O (results and summaries
//! are serde types the caller writes).
//!
//! - [`histogram`]: [`Histogram`] (fixed bins, exact merge), [`Moments`].
//! - [`distribution`]: distributions of c = v / sigma, rescaling and folding.
//! - [`fit`]: P(c) = a exp(-B |c|^alpha) fits, local alpha, unit-variance constants.
//! - [`measure`]: [`Measurement`] (an [`crate::run::Observer`]), [`MeasurementResult`],
//!   [`MeasurementSummary`].
//! - [`map`]: the map model: plain and fast simulators, exact distribution, tests, convergence.
//! - [`special`]: ln Gamma, incomplete gamma/beta, erfc, Hotelling's T^2.

pub mod distribution;
pub mod fit;
pub mod histogram;
pub mod map;
pub mod measure;
pub mod special;

pub use distribution::{DistBin, Distribution};
pub use fit::{
    fit_stretched, local_alpha, unit_variance_constants, FitOptions, FitRange, LocalAlpha,
    LocalAlphaOptions, LocalNorm, StretchedExpFit,
};
pub use histogram::{Axis, CompensatedSum, Histogram, Moments};
pub use map::{run_map, MapInfo, MapMethod, MapParams};
pub use measure::{
    AnalysisOptions, MeasureOptions, Measurement, MeasurementResult, MeasurementSummary, Source,
};

/// What can go wrong in the analysis. Every message says which input was at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    #[error("invalid histogram axis: {0}")]
    InvalidAxis(String),
    #[error("cannot combine: {0}")]
    Incompatible(String),
    #[error("not enough data: {0}")]
    NoData(String),
    #[error("fit failed: {0}")]
    Fit(String),
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
}
