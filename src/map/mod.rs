//! The paper's discrete map model of a damped, driven particle (van Zon et al. 2004, Fig. 4):
//! v_{n+1} = v_n e^{-gamma}, except that with probability p per iteration v_{n+1} is replaced by a
//! fresh N(0, 1) draw; v_0 ~ N(0, 1); the histogram collects v_0 .. v_{n-1}.
//!
//! A second simulator beside the MD engine, in its own module: [`simulate`] (the plain and the
//! fast simulator), [`exact`] (the exact stationary law), [`compare`] (Hotelling tests of Monte
//! Carlo histograms against it, a convergence report), and here block-wise runs reported as a
//! [`MeasurementResult`] like an MD measurement ([`run_map`]), their summary with the exact
//! values ([`summary`]) and the `map` scene's JSON summary ([`run_scene`]).
//!
//! Exact distribution. Let K_n be the number of iterations since the last kick (K_n = 0 when v_n
//! itself is a fresh draw, which happens with probability p independently of the past). Then
//! K_n = 0 with probability p and K_n = K_{n-1} + 1 otherwise, so in the stationary state
//! P(K = k) = p (1 - p)^k, k >= 0 (the kicked value itself is recorded, at k = 0), and
//! v = g e^{-gamma K} with g ~ N(0, 1) independent of K. Hence
//!   P(lo <= v < hi) = sum_k p (1 - p)^k [Phi(hi e^{gamma k}) - Phi(lo e^{gamma k})],
//!   f(v) = sum_k p (1 - p)^k e^{gamma k} phi(v e^{gamma k}),
//!   <v^2> = p / (1 - (1 - p) e^{-2 gamma}),  <v^4> = 3 p / (1 - (1 - p) e^{-4 gamma}).
//! (v_0 is a fresh draw, so the chain starts at K = 0 rather than in the stationary state; the
//! bias this leaves in a run of n iterations is O(1 / (p n)).)
//!
//! Correlations: consecutive values are strongly correlated (a run of ~1/p iterations stays in one
//! or a few neighbouring bins), so Poisson errors and a Pearson chi-square are far too optimistic.
//! Errors and tests use independent blocks (independent random streams): Hotelling's T^2 over the
//! block histograms (see [`crate::analysis::hotelling`]).

pub mod compare;
pub mod exact;
pub mod simulate;

use serde::{Deserialize, Serialize};

use crate::analysis::{
    AnalysisError, AnalysisOptions, Block, MapExact, MeasurementResult, MeasurementSummary, Source,
};
pub use crate::analysis::{MapInfo, MapMethod};
use crate::config::Params;
use exact::{exact_bin_probability, exact_kurtosis, exact_sigma};
use simulate::{map_rng, simulate};

/// A map-model run. Defaults: the paper's p = 0.01 and 10^9 iterations, gamma = 0.01, 20 blocks,
/// seed 1, the fast simulator, all available threads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapParams {
    /// Damping per iteration.
    pub damping: f64,
    /// Kick probability per iteration.
    pub p: f64,
    /// Total iterations (shared among the blocks).
    pub iterations: u64,
    /// Independent blocks (each its own random stream and fresh v_0).
    pub blocks: u32,
    pub seed: u64,
    pub method: MapMethod,
    /// Worker threads (0: all available). Blocks are independent streams, so the result does not
    /// depend on it.
    pub threads: usize,
}

impl MapParams {
    /// The map scene's parameters (`damping`, `kick_probability`, `iterations`, `seed`) with the
    /// default blocks, simulator and threads.
    pub fn of_scene(p: &Params) -> MapParams {
        MapParams {
            damping: p.damping,
            p: p.kick_probability,
            iterations: p.iterations,
            seed: p.seed,
            ..MapParams::default()
        }
    }
}

impl Default for MapParams {
    fn default() -> MapParams {
        MapParams {
            damping: 0.01,
            p: 0.01,
            iterations: 1_000_000_000,
            blocks: 20,
            seed: 1,
            method: MapMethod::Fast,
            threads: 0,
        }
    }
}

/// Run the map in `blocks` independent blocks (stream b of the seed for block b) on the
/// [`map_axis`], reported like an MD measurement.
pub fn run_map(params: &MapParams) -> Result<MeasurementResult, AnalysisError> {
    exact::check(params.damping, params.p)?;
    if params.blocks == 0 {
        return Err(AnalysisError::InvalidParameter("map blocks = 0".into()));
    }
    let axis = exact::map_axis(params.damping, params.p);
    let nb = params.blocks as u64;
    let per = params.iterations / nb;
    let extra = params.iterations % nb;
    let one = |b: u64| -> Result<Block, AnalysisError> {
        let n = per + u64::from(b < extra);
        let mut block = Block::new(params.seed, b, 0.0, axis, 0);
        let mut rng = map_rng(params.seed, b);
        simulate(
            params.method,
            params.damping,
            params.p,
            n,
            &mut rng,
            &mut block.vx_hist,
            &mut block.vx,
        )?;
        block.end = n as f64;
        Ok(block)
    };
    let threads = if params.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        params.threads
    }
    .min(params.blocks as usize)
    .max(1);
    let mut blocks: Vec<Result<Block, AnalysisError>> = Vec::with_capacity(nb as usize);
    if threads == 1 {
        blocks.extend((0..nb).map(one));
    } else {
        let mut slots: Vec<Option<Result<Block, AnalysisError>>> = (0..nb).map(|_| None).collect();
        std::thread::scope(|s| {
            for (t, chunk) in slots
                .chunks_mut(nb.div_ceil(threads as u64) as usize)
                .enumerate()
            {
                let one = &one;
                let start = t as u64 * nb.div_ceil(threads as u64);
                s.spawn(move || {
                    for (i, slot) in chunk.iter_mut().enumerate() {
                        *slot = Some(one(start + i as u64));
                    }
                });
            }
        });
        blocks.extend(slots.into_iter().map(|s| {
            s.unwrap_or_else(|| Err(AnalysisError::InvalidParameter("map worker failed".into())))
        }));
    }
    let blocks = blocks.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(MeasurementResult {
        source: Source::Map,
        velocity_unit_si: None,
        band: None,
        particles: 1,
        phases: 0,
        block_length: per,
        map: Some(MapInfo {
            damping: params.damping,
            p: params.p,
            iterations: params.iterations,
            method: params.method,
        }),
        blocks,
    })
}

/// The summary of a map result with default options, with the exact values.
pub fn summary(result: &MeasurementResult) -> Result<MeasurementSummary, AnalysisError> {
    summary_with(result, &AnalysisOptions::default())
}

/// [`MeasurementResult::summary_with`], and for a map result the exact sigma, kurtosis and
/// central-bin density (on the analysis' c-bin) of its (gamma, p).
pub fn summary_with(
    result: &MeasurementResult,
    opts: &AnalysisOptions,
) -> Result<MeasurementSummary, AnalysisError> {
    let mut s = result.summary_with(opts)?;
    s.exact = result.map.map(|m| {
        let sigma = exact_sigma(m.damping, m.p);
        let h = 0.5 * opts.c_bin * sigma;
        MapExact {
            sigma,
            kurtosis: exact_kurtosis(m.damping, m.p),
            p0_sigma: exact_bin_probability(m.damping, m.p, -h, h) / opts.c_bin,
        }
    });
    Ok(s)
}

/// The map scene's parameters as its summary reports them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SceneParameters {
    pub damping: f64,
    pub kick_probability: f64,
    pub iterations: u64,
}

/// The JSON summary of a `map` scene run: the same measurement fields as an MD run's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSummary {
    pub sidewall_version: String,
    pub scene: String,
    pub seed: u64,
    pub parameters: SceneParameters,
    pub wall_time_s: f64,
    pub iterations_per_second: f64,
    pub measurement: MeasurementSummary,
}

/// Run the `map` scene with parameters `p` (its default blocks, the fast simulator, all cores).
pub fn run_scene(p: &Params) -> Result<MapSummary, AnalysisError> {
    let started = std::time::Instant::now();
    let result = run_map(&MapParams::of_scene(p))?;
    let wall = started.elapsed().as_secs_f64();
    Ok(MapSummary {
        sidewall_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: "map".to_string(),
        seed: p.seed,
        parameters: SceneParameters {
            damping: p.damping,
            kick_probability: p.kick_probability,
            iterations: p.iterations,
        },
        wall_time_s: wall,
        iterations_per_second: p.iterations as f64 / wall,
        measurement: summary(&result)?,
    })
}
