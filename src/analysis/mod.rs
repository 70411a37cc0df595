//! Analysis of velocity distributions (docs/physics.md §6): mergeable histograms and moments, the
//! stretched-exponential fits and the paper's local exponent, the measurement's result record
//! with its block error bars, and the MD measurement observer.
//!
//! Owns everything from raw velocities to reported numbers; does no I/O (results and summaries
//! are serde types the caller writes). The map model, which produces results of the same kind,
//! is [`crate::map`].
//!
//! - [`histogram`]: [`Histogram`] (fixed bins, exact merge), [`Moments`].
//! - [`distribution`]: distributions of c = v / sigma, rescaling and folding.
//! - [`fit`]: P(c) = a exp(-B |c|^alpha) fits, local alpha, unit-variance constants.
//! - [`result`]: [`MeasurementResult`] (mergeable), [`Band`], [`MeasurementSummary`].
//! - [`measure`]: [`Measurement`], the [`crate::run::Observer`] that fills a result in MD runs.
//! - [`hotelling`]: Hotelling's T^2 tests of block histograms (tails from `statrs`).

pub mod distribution;
pub mod fit;
pub mod histogram;
pub mod hotelling;
pub mod measure;
pub mod result;
pub mod source;
pub mod summary;

pub use distribution::{DistBin, Distribution};
pub use fit::{
    fit_stretched, local_alpha, unit_variance_constants, FitOptions, FitRange, LocalAlpha,
    LocalAlphaOptions, LocalNorm, StretchedExpFit,
};
pub use histogram::{Axis, CompensatedSum, Histogram, Moments};
pub use measure::{MeasureOptions, Measurement};
pub use result::{Band, Block, MeasurementResult, PhaseAcc};
pub use source::{MapInfo, MapMethod, Source};
pub use summary::{
    AnalysisOptions, BandSummary, FitSummary, MapExact, MeasurementSummary, PhaseSummary,
    PhaseVariation,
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
