//! What produced a measurement result, recorded in it so that results merge only with results
//! of the same kind: MD runs, caller-supplied samples, or the map model with its parameters.
//! The map's parameters live here rather than in [`crate::map`] because a result must carry
//! them and the analysis is below the map model in the layers (the map uses the analysis).

use serde::{Deserialize, Serialize};

/// What produced a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    Md,
    Map,
    /// Velocities supplied by the caller ([`MeasurementResult::from_blocks`]).
    Samples,
}

/// Which simulator to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapMethod {
    Plain,
    Fast,
}

/// The parameters of a map run, as recorded in its [`MeasurementResult`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapInfo {
    /// Damping per iteration (the paper's gamma; `gamma` in result files).
    #[serde(rename = "gamma")]
    pub damping: f64,
    pub p: f64,
    pub iterations: u64,
    pub method: MapMethod,
}
