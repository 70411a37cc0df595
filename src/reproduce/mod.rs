//! `sidewall reproduce`: reruns van Zon et al., PRE 70, 040301 (2004) and compares with it,
//! for both models of its simulations: the one the paper states (`compat = none`) and the one
//! the code it ran implements (`compat = bizon1998`).
//!
//! Runs (through [`crate::sweep`], in parallel): the monolayer in both models at
//! mu_w = 0, 0.075, 0.1, 0.2 (the paper's 7650 measured cycles after the warm-up; `--quick`:
//! 2000); the ablation, at mu_w = 0, 0.075, 0.2 and shorter runs: each behaviour of the 1998
//! code alone on top of the stated model, the 1998 model without each one, both models with
//! TC off (`tc = 0`), and both models with the camera-like displacement estimator; the map model at gamma = 0, 0.005, 0.01 (10^9
//! iterations; `--quick`: 10^8); and one ball in the box at mu_w = 0.4 (scene `single`, 1 s)
//! with every collision traced. Writes into the output directory `fig1..fig4` (`.svg` and
//! `.png`; `fig1_bizon1998`, `fig2_bizon1998` for the other model), `fig3_single.csv`,
//! `results.json`, `results.csv`, `report.md`, and the sweeps' own directories `md/`,
//! `ablation/` and `map/`.
//!
//! By job: [`paper`] the paper's statements and the comparison rule, `runs` the choice of
//! runs, `figures` the figures, `report` report.md; this module the order of the steps and
//! results.json.
//!
//! Owns the choice of runs, the figures' data and the comparison with the paper's numbers;
//! tunes nothing. The comparison rule: a number agrees when |ours - paper| <= t + 2 sigma, with
//! sigma our block-jackknife error and t the tolerance of the paper's rounded, error-free
//! numbers (docs/physics.md §6: 0.15 for alpha at mu_w = 0, 0.2 for the local alphas, 1 for the
//! "about three" collision ratio).

mod figures;
pub mod paper;
pub mod plot;
mod report;
mod runs;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use crate::analysis::{AnalysisError, Axis, Distribution, MeasurementResult};
use crate::plan::PlanError;
use crate::scene;
use crate::sweep::{self, SweepError, SweepRow, SweepTable, VARIANT_KEY};
use figures::Trace;
pub use paper::*;
pub use runs::ablation_variants;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    #[error(transparent)]
    Sweep(#[from] SweepError),
    #[error("analysis: {0}")]
    Analysis(#[from] AnalysisError),
    #[error("single-ball run: {0}")]
    Run(#[from] PlanError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("figure: {0}")]
    Plot(String),
    #[error("cannot write {path}: {message}")]
    Io { path: String, message: String },
    #[error("{0}")]
    Invalid(String),
}

/// Options of a reproduction.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    pub quick: bool,
    pub out: PathBuf,
    /// Parallel runs (0: available parallelism).
    pub jobs: usize,
    pub force: bool,
    pub stop: Arc<AtomicBool>,
}

/// What a reproduction did.
#[derive(Debug, Clone)]
pub struct ReproduceOutcome {
    pub wall_time_s: f64,
    pub interrupted: bool,
    /// The monolayer in both models (`variant` = "stated" or "bizon1998", and `mu_wall`).
    pub monolayer: SweepTable,
    pub ablation: SweepTable,
    pub map: SweepTable,
    pub checks: Vec<Check>,
    /// The comparison table (Markdown), as in report.md.
    pub report_table: String,
}

fn write(path: &Path, text: &str) -> Result<(), ReproduceError> {
    std::fs::write(path, text).map_err(|e| ReproduceError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

fn value_of(row: &SweepRow, key: &str) -> f64 {
    row.values
        .get(key)
        .and_then(|v| v.as_f64())
        .unwrap_or(f64::NAN)
}

fn variant_of(row: &SweepRow) -> Option<&str> {
    row.values.get(VARIANT_KEY).and_then(|v| v.as_str())
}

/// The row (and merged result) of `t` with `key` = `x`, of variant `variant` if given.
fn find<'a>(
    t: &'a SweepTable,
    variant: Option<&str>,
    key: &str,
    x: f64,
) -> Option<(&'a SweepRow, Option<&'a MeasurementResult>)> {
    t.rows
        .iter()
        .zip(&t.results)
        .find(|(r, _)| value_of(r, key) == x && variant.is_none_or(|v| variant_of(r) == Some(v)))
        .map(|(r, m)| (r, m.as_ref()))
}

/// Signed and folded distributions of c = v / sigma on 0.1-wide bins (the analysis's binning).
fn distributions(m: &MeasurementResult) -> Result<(Distribution, Distribution), AnalysisError> {
    let total = m.pooled()?;
    let sigma = total.vx.rms();
    let axis = Axis::centred(0.1, 80)?;
    let d = Distribution::rescaled(&total.vx_hist, sigma, &axis)?;
    let f = d.fold()?;
    Ok((d, f))
}

fn density_points(d: &Distribution) -> Vec<(f64, f64)> {
    d.bins
        .iter()
        .filter(|b| b.count > 0.0)
        .map(|b| (b.centre(), b.density))
        .collect()
}

/// -ln(P / a) against |c| (points with P < a only).
fn tail_points(f: &Distribution, a: f64) -> Vec<(f64, f64)> {
    f.bins
        .iter()
        .filter(|b| b.count >= 1.0 && b.density > 0.0 && b.density < a)
        .map(|b| (b.centre(), -(b.density / a).ln()))
        .collect()
}

/// The lengths of a reproduction's runs.
struct Lengths {
    /// Measured cycles per run of both models (after the warm-up).
    measured: u64,
    ablation_measured: u64,
    /// Map model iterations per run.
    iterations: u64,
    warmup: u64,
}

/// Run everything and write the outputs (see the module documentation).
pub fn reproduce(
    opts: &ReproduceOptions,
    progress: &sweep::Progress<'_>,
) -> Result<ReproduceOutcome, ReproduceError> {
    let started = Instant::now();
    let out = &opts.out;
    if out.join("results.json").exists() && !opts.force {
        return Err(ReproduceError::Invalid(format!(
            "{} already holds results (use --force to overwrite)",
            out.display()
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| ReproduceError::Io {
        path: out.display().to_string(),
        message: e.to_string(),
    })?;
    let (measured, ablation_measured, iterations) = if opts.quick {
        (QUICK_CYCLES, QUICK_ABLATION_CYCLES, QUICK_ITERATIONS)
    } else {
        (PAPER_CYCLES, ABLATION_CYCLES, PAPER_ITERATIONS)
    };
    let n = Lengths {
        measured,
        ablation_measured,
        iterations,
        warmup: (scene::find("monolayer")?.defaults)().warmup_cycles,
    };
    progress(&format!(
        "reproduce{}: monolayer, stated and bizon1998 models, mu_w = {:?}, {measured} cycles after {} warm-up; ablation at mu_w = {:?}, {ablation_measured} cycles; map gamma = {:?}, {iterations} iterations; single ball mu_w = 0.4",
        if opts.quick { " --quick" } else { "" },
        MU_WALLS,
        n.warmup,
        ABLATION_MU_WALLS,
        DAMPINGS
    ));
    let mut runs = runs::run_all(opts, &n, progress)?;
    progress("figures");
    let figures_started = Instant::now();
    figures::render_all(out, &runs, iterations)?;
    runs.costs
        .push(("figures", figures_started.elapsed().as_secs_f64(), 0));
    write_results(opts, &n, runs, started)
}

/// results.csv, results.json and report.md, and what the reproduction did.
fn write_results(
    opts: &ReproduceOptions,
    n: &Lengths,
    runs: runs::Runs,
    started: Instant,
) -> Result<ReproduceOutcome, ReproduceError> {
    let out = &opts.out;
    let interrupted = runs.interrupted();
    let mut checks = checks(&runs.monolayer.table, &runs.map.table);
    paper::note_tc_off(&mut checks, &runs.ablation.table, n.ablation_measured);
    let mut all = SweepTable {
        rows: runs
            .monolayer
            .table
            .rows
            .iter()
            .chain(&runs.map.table.rows)
            .cloned()
            .collect(),
        keys: vec![VARIANT_KEY.into(), "mu_wall".into(), "damping".into()],
        missing: Vec::new(),
        results: Vec::new(),
    };
    all.results = vec![None; all.rows.len()];
    write(&out.join("results.csv"), &all.to_csv())?;
    let wall = started.elapsed().as_secs_f64();
    let listed: Vec<serde_json::Value> = runs::rows_with_switches(&runs.monolayer)
        .into_iter()
        .chain(runs::rows_with_switches(&runs.map))
        .collect();
    let results = serde_json::json!({
        "sidewall_version": env!("CARGO_PKG_VERSION"),
        "quick": opts.quick,
        "measured_cycles_per_mu_wall": n.measured,
        "ablation_measured_cycles": n.ablation_measured,
        "warmup_cycles": n.warmup,
        "map_iterations": n.iterations,
        "wall_time_s": wall,
        "interrupted": interrupted,
        "runs": listed,
        "ablation": runs::rows_with_switches(&runs.ablation),
        "checks": checks,
    });
    write(
        &out.join("results.json"),
        &(serde_json::to_string_pretty(&results).unwrap_or_default() + "\n"),
    )?;
    let table_markdown = checks_markdown(&checks);
    let report = report::report_markdown(&report::Report {
        opts,
        measured: n.measured,
        ablation_measured: n.ablation_measured,
        iterations: n.iterations,
        warmup: n.warmup,
        wall,
        interrupted,
        table_markdown: &table_markdown,
        checks: &checks,
        all: &all,
        ablation: &runs.ablation.table,
        costs: &runs.costs,
        trace: &runs.trace.points,
    });
    write(&out.join("report.md"), &report)?;
    Ok(ReproduceOutcome {
        wall_time_s: wall,
        interrupted,
        monolayer: runs.monolayer.table,
        ablation: runs.ablation.table,
        map: runs.map.table,
        checks,
        report_table: table_markdown,
    })
}
