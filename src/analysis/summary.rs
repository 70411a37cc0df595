//! The analysed measurement, [`MeasurementSummary`] (the summary's `measurement`), its parts
//! and the options of the analysis; computed by [`super::MeasurementResult::summary`].

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::distribution::DistBin;
use super::fit::{FitOptions, LocalAlphaOptions, LocalNorm};
use super::source::Source;

/// Options of the analysis. Defaults: c-bins of width 0.1 over [-8.05, 8.05] (the middle bin
/// centred on c = 0: P(0) sigma is its density), the default global fit and local alpha.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnalysisOptions {
    pub c_bin: f64,
    pub c_half_bins: usize,
    pub fit: FitOptions,
    pub local: LocalAlphaOptions,
}

impl Default for AnalysisOptions {
    fn default() -> AnalysisOptions {
        AnalysisOptions {
            c_bin: 0.1,
            c_half_bins: 80,
            fit: FitOptions::default(),
            local: LocalAlphaOptions::default(),
        }
    }
}

/// The global fit with block and formal errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    pub a: f64,
    #[serde(rename = "B")]
    pub b: f64,
    pub alpha: f64,
    /// Block-jackknife errors.
    pub a_err: Option<f64>,
    #[serde(rename = "B_err")]
    pub b_err: Option<f64>,
    pub alpha_err: Option<f64>,
    /// Formal (independent-bin Poisson) errors of the pooled fit.
    pub a_formal_err: f64,
    #[serde(rename = "B_formal_err")]
    pub b_formal_err: f64,
    pub alpha_formal_err: f64,
    /// |c| bin centres of the first and last bins used.
    pub range: [f64; 2],
    pub chi2: f64,
    pub ndf: usize,
    pub points: usize,
}

/// Band statistics of an MD measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BandSummary {
    /// Mean number of particles in the band per observation.
    pub mean_count: f64,
    pub mean_count_err: Option<f64>,
    /// mean_count / band area, per d^2.
    pub areal_density: f64,
    /// Collisions with the contact point in the band, by kind name.
    pub collisions: BTreeMap<String, u64>,
    /// In-band sidewall collisions per band particle per cycle.
    pub sidewall_rate_per_band_particle: Option<f64>,
    /// In-band ball-ball collisions per band particle per cycle (each collision counts for both
    /// balls: 2 N_bb / (mean_count * cycles)).
    pub ball_ball_rate_per_band_particle: Option<f64>,
}

/// One sampling phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseSummary {
    pub phase: u32,
    pub observations: u64,
    pub mean_count: f64,
    pub mean_count_err: Option<f64>,
    /// Reduced units.
    pub sigma_x: f64,
    pub sigma_x_err: Option<f64>,
}

/// The variation of the band over the sampling phases, (max - min) / mean of the per-phase
/// values (the paper: density and v_x distribution "change by less than 5 % during each
/// cycle" in 11d < z < 12d). Each per-phase value carries noise, which adds to the range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseVariation {
    /// Of the mean number of balls in the band.
    pub density: f64,
    pub density_err: Option<f64>,
    /// Of sigma_x.
    pub sigma_x: f64,
    pub sigma_x_err: Option<f64>,
    /// Of the kurtosis of v_x.
    pub kurtosis: f64,
    pub kurtosis_err: Option<f64>,
}

/// The map model's exact values, for comparison.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapExact {
    pub sigma: f64,
    pub kurtosis: f64,
    /// Exact density of the central c-bin times sigma (exact sigma).
    pub p0_sigma: f64,
}

/// The analysed measurement (velocities in reduced units unless `_si`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasurementSummary {
    pub source: Source,
    /// Number of v_x values.
    pub samples: u64,
    /// Non-empty blocks used for the errors.
    pub blocks: usize,
    pub error_method: String,
    /// sigma_x = <v_x^2>^{1/2}, pooled over blocks and phases.
    pub sigma_x: f64,
    pub sigma_x_err: Option<f64>,
    /// sigma_x in m/s (MD).
    pub sigma_x_si: Option<f64>,
    pub sigma_x_si_err: Option<f64>,
    pub sigma_z: Option<f64>,
    pub sigma_z_err: Option<f64>,
    /// <v_x> / sigma_x (asymmetry check; the analysis folds c onto |c|).
    pub mean_c: f64,
    /// P(0) sigma: the density of c in the central bin |c| < c_bin / 2.
    pub p0_sigma: f64,
    pub p0_sigma_err: Option<f64>,
    /// <c^4> / <c^2>^2 from the moments.
    pub kurtosis: f64,
    pub kurtosis_err: Option<f64>,
    pub fit: Option<FitSummary>,
    /// Why the fit failed, if it did.
    pub fit_error: Option<String>,
    pub alpha_local: Option<f64>,
    /// Block-jackknife error.
    pub alpha_local_err: Option<f64>,
    pub alpha_local_formal_err: Option<f64>,
    pub alpha_local_norm: LocalNorm,
    pub alpha_local_error: Option<String>,
    /// In-band sidewall collisions per in-band ball-ball collision (each ball-ball collision
    /// counted once), MD only.
    pub wall_ball_ratio: Option<f64>,
    pub wall_ball_ratio_err: Option<f64>,
    /// The same per ball: sidewall collisions per ball / ball-ball collisions per ball
    /// = wall_ball_ratio / 2 (the paper's "three times as often").
    pub wall_ball_ratio_per_ball: Option<f64>,
    pub band: Option<BandSummary>,
    /// All collisions (anywhere, after warm-up) per particle per cycle, by kind name (MD).
    pub collision_rates: Option<BTreeMap<String, f64>>,
    pub phases: Vec<PhaseSummary>,
    /// How much the band changes over a cycle (MD with at least two phases).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_variation: Option<PhaseVariation>,
    /// The map model's exact values: filled by [`crate::map::summary`], which knows the law.
    pub exact: Option<MapExact>,
    /// The distribution of c = v_x / sigma_x with Poisson errors.
    pub histogram: Vec<DistBin>,
}
