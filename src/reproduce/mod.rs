//! `sidewall reproduce`: reruns van Zon et al., PRE 70, 040301 (2004) and compares with it,
//! for both models of its simulations: the one the paper states (`compat = none`) and the one
//! the code it ran implements (`compat = bizon1998`).
//!
//! Runs (through [`crate::sweep`], in parallel): the monolayer in both models at
//! mu_w = 0, 0.075, 0.1, 0.2 (the paper's 7650 measured cycles after the warm-up; `--quick`:
//! 2000); the ablation, at mu_w = 0, 0.075, 0.2 and shorter runs: each behaviour of the 1998
//! code alone on top of the stated model, the 1998 model without each one, and both models
//! with the camera-like displacement estimator; the map model at gamma = 0, 0.005, 0.01 (10^9
//! iterations; `--quick`: 10^8); and one ball in the box at mu_w = 0.4 (scene `single`, 1 s)
//! with every collision traced. Writes into the output directory `fig1..fig4` (`.svg` and
//! `.png`; `fig1_bizon1998`, `fig2_bizon1998` for the other model), `fig3_single.csv`,
//! `results.json`, `results.csv`, `report.md`, and the sweeps' own directories `md/`,
//! `ablation/` and `map/`.
//!
//! Owns the choice of runs, the figures' data and the comparison with the paper's numbers;
//! tunes nothing. The comparison rule: a number agrees when |ours - paper| <= t + 2 sigma, with
//! sigma our block-jackknife error and t the tolerance of the paper's rounded, error-free
//! numbers (docs/physics.md §6: 0.15 for alpha at mu_w = 0, 0.2 for the local alphas, 1 for the
//! "about three" collision ratio).

pub mod plot;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::analysis::{
    unit_variance_constants, AnalysisError, Axis, Distribution, MeasurementResult,
};
use crate::config::Params;
use crate::engine::CollisionRecord;
use crate::map::exact::{exact_density, exact_sigma};
use crate::plan::{execute, PlanError, RunLength, RunPlan};
use crate::run::Observer;
use crate::scene;
use crate::sweep::{
    self, ExecOptions, SweepError, SweepOutcome, SweepRow, SweepSpec, SweepTable, Variant, Vary,
    VARIANT_KEY,
};
use plot::{Fig1, Fig3, Fig4, Series, Tails, TracePoint};

/// The paper's numbers.
pub const PAPER_ALPHA_MU0: f64 = 1.8;
pub const PAPER_LOCAL_ALPHA_MU01: f64 = 1.8;
pub const PAPER_LOCAL_ALPHA_MU02: f64 = 1.3;
pub const PAPER_WALL_BALL_PER_BALL: f64 = 3.0;
/// The band's density and v_x distribution change by less than this over a cycle.
pub const PAPER_STEADY_VARIATION: f64 = 0.05;
pub const ROUYER_ALPHA: f64 = 1.51;
pub const ROUYER_B: f64 = 0.8;
/// P(0) sigma of a Gaussian, 1 / sqrt(2 pi).
pub const GAUSSIAN_P0_SIGMA: f64 = 0.398_942_280_401_432_7;
/// The measured cycles per mu_w in the paper (after the warm-up) and in `--quick`.
pub const PAPER_CYCLES: u64 = 7650;
pub const QUICK_CYCLES: u64 = 2000;
/// Measured cycles of each ablation run (full and `--quick`).
pub const ABLATION_CYCLES: u64 = 2000;
pub const QUICK_ABLATION_CYCLES: u64 = 300;
pub const PAPER_ITERATIONS: u64 = 1_000_000_000;
pub const QUICK_ITERATIONS: u64 = 100_000_000;
pub const MU_WALLS: [f64; 4] = [0.0, 0.075, 0.1, 0.2];
pub const ABLATION_MU_WALLS: [f64; 3] = [0.0, 0.075, 0.2];
pub const DAMPINGS: [f64; 3] = [0.0, 0.005, 0.01];
/// Single-ball trace length (Fig. 3), simulated seconds.
pub const SINGLE_DURATION_S: f64 = 1.0;

/// The two models: the variant names of the runs and their `compat`.
pub const STATED: &str = "stated";
pub const BIZON: &str = "bizon1998";

/// The 1998 code's behaviours (docs/physics.md §8): key, the code's value, the stated model's
/// value, what it means.
pub const BEHAVIOURS: [(&str, &str, &str, &str); 5] = [
    (
        "tc_walls",
        "always",
        "window",
        "TC makes every side/end-wall and lid collision elastic",
    ),
    (
        "tc_tangential_bottom",
        "walton",
        "smooth",
        "TC at the bottom keeps Walton's β",
    ),
    (
        "sidewall_slip",
        "static",
        "moving",
        "side-wall slip ignores the box's motion",
    ),
    (
        "sidewall_spin",
        "reversed",
        "physical",
        "reversed spin coupling at side and end walls",
    ),
    (
        "bottom_spin",
        "reversed",
        "physical",
        "reversed spin coupling at the bottom",
    ),
];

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
    pub md: SweepTable,
    pub ablation: SweepTable,
    pub map: SweepTable,
    pub checks: Vec<Check>,
    /// The comparison table (Markdown), as in report.md.
    pub report_table: String,
}

/// One line of the comparison with the paper: the stated model's number (`ours`) and the 1998
/// model's (`bizon1998`, absent for the map model, which has no such variant).
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub quantity: String,
    pub paper: String,
    pub ours: String,
    /// "yes", "no", "reference" or "n/a".
    pub agrees: String,
    pub bizon1998: Option<String>,
    pub bizon1998_agrees: Option<String>,
    pub note: String,
}

fn write(path: &Path, text: &str) -> Result<(), ReproduceError> {
    std::fs::write(path, text).map_err(|e| ReproduceError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Records the single ball's collisions (post-collision v_x, SI).
struct Trace {
    period: f64,
    t_unit: f64,
    v_unit: f64,
    points: Vec<TracePoint>,
}

impl Observer for Trace {
    fn collision(&mut self, r: &CollisionRecord) {
        if r.i == 0 {
            self.points.push(TracePoint {
                t: r.time.absolute(self.period) * self.t_unit,
                kind: r.kind,
                vx: r.v_i.x * self.v_unit,
            });
        }
    }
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

fn pm(x: Option<f64>, e: Option<f64>) -> String {
    match (x, e) {
        (Some(x), Some(e)) => format!("{x:.3} ± {e:.3}"),
        (Some(x), None) => format!("{x:.3} (no error bar)"),
        _ => "n/a".into(),
    }
}

fn agree(x: Option<f64>, e: Option<f64>, target: f64, tol: f64) -> String {
    match (x, e) {
        (Some(x), Some(e)) if (x - target).abs() <= tol + 2.0 * e => "yes".into(),
        (Some(x), None) if (x - target).abs() <= tol => "yes (no error bar)".into(),
        (Some(_), _) => "**no**".into(),
        _ => "n/a".into(),
    }
}

/// Whether `x` is significantly above `level` (by more than 2 sigma).
fn above(x: Option<f64>, e: Option<f64>, level: f64) -> Option<bool> {
    match (x, e) {
        (Some(x), Some(e)) => Some(x - level > 2.0 * e),
        _ => None,
    }
}

fn yes_no(b: Option<bool>) -> String {
    match b {
        Some(true) => "yes".into(),
        Some(false) => "**no**".into(),
        None => "n/a".into(),
    }
}

/// A model's number for one of the paper's statements: (ours, agrees, note).
type Line = (String, String, String);

/// The paper's statements about its simulations, as (quantity, paper, how to read one model's
/// rows), in the report's order.
#[allow(clippy::type_complexity)]
fn md_statements() -> Vec<(
    String,
    String,
    Box<dyn Fn(&SweepTable, &str) -> Option<Line>>,
)> {
    let row =
        |t: &SweepTable, v: &str, mu: f64| find(t, Some(v), "mu_wall", mu).map(|(r, _)| r.clone());
    let mut out: Vec<(
        String,
        String,
        Box<dyn Fn(&SweepTable, &str) -> Option<Line>>,
    )> = Vec::new();
    out.push((
        "α, global fit, μ_w = 0".into(),
        format!("{PAPER_ALPHA_MU0}"),
        Box::new(move |t, v| {
            let r = row(t, v, 0.0)?;
            let f = r.fit.as_ref();
            Some((
                pm(f.map(|f| f.alpha), f.and_then(|f| f.alpha_err)),
                agree(
                    f.map(|f| f.alpha),
                    f.and_then(|f| f.alpha_err),
                    PAPER_ALPHA_MU0,
                    0.15,
                ),
                format!(
                    "fit of a exp(−B|c|^α) over |c| in [{}] (tolerance 0.15)",
                    f.map_or("-".into(), |f| format!(
                        "{:.2}, {:.2}",
                        f.range[0], f.range[1]
                    ))
                ),
            ))
        }),
    ));
    for (mu, target) in [(0.1, PAPER_LOCAL_ALPHA_MU01), (0.2, PAPER_LOCAL_ALPHA_MU02)] {
        out.push((
            format!("local α, 1.0 ≤ ln|c| ≤ 1.6, μ_w = {mu}"),
            format!("{target}"),
            Box::new(move |t, v| {
                let r = row(t, v, mu)?;
                Some((
                    pm(r.alpha_local, r.alpha_local_err),
                    agree(r.alpha_local, r.alpha_local_err, target, 0.2),
                    "slope of ln(−ln(P/a)) vs ln|c|, a from the global fit (tolerance 0.2)".into(),
                ))
            }),
        ));
    }
    for mu in MU_WALLS {
        out.push((
            format!("sidewall / ball-ball collisions per ball, band, μ_w = {mu}"),
            "≈ 3".into(),
            Box::new(move |t, v| {
                let r = row(t, v, mu)?;
                let per_ball = r.wall_ball_ratio_per_ball;
                let per_ball_err = r.wall_ball_ratio_err.map(|e| e / 2.0);
                Some((
                    pm(per_ball, per_ball_err),
                    agree(per_ball, per_ball_err, PAPER_WALL_BALL_PER_BALL, 1.0),
                    format!(
                        "per ball: N_sidewall / (2 N_ball-ball) in 11d<z<12d; per ball-ball collision: {} (tolerance 1)",
                        pm(r.wall_ball_ratio, r.wall_ball_ratio_err)
                    ),
                ))
            }),
        ));
    }
    for mu in MU_WALLS {
        let paper_peaked = mu > 0.0;
        out.push((
            format!("peak at v_x = 0: P(0)σ_x, μ_w = {mu}"),
            if paper_peaked {
                "peaked (> Gaussian 0.3989)".into()
            } else {
                "not peaked".into()
            },
            Box::new(move |t, v| {
                let r = row(t, v, mu)?;
                let peaked = above(r.p0_sigma, r.p0_sigma_err, GAUSSIAN_P0_SIGMA);
                Some((
                    format!(
                        "{} (kurtosis {})",
                        pm(r.p0_sigma, r.p0_sigma_err),
                        pm(r.kurtosis, r.kurtosis_err)
                    ),
                    yes_no(peaked.map(|p| p == paper_peaked)),
                    "peaked: P(0)σ above 1/√(2π) by more than 2σ; Gaussian kurtosis 3".into(),
                ))
            }),
        ));
    }
    out.push((
        "the peak grows with μ_w: P(0)σ_x(0.2) − P(0)σ_x(0)".into(),
        "> 0 (\"the peak decreases as μ_w is decreased\")".into(),
        Box::new(move |t, v| {
            let (a, b) = (row(t, v, 0.2)?, row(t, v, 0.0)?);
            let d = a.p0_sigma.zip(b.p0_sigma).map(|(x, y)| x - y);
            let e = a
                .p0_sigma_err
                .zip(b.p0_sigma_err)
                .map(|(x, y)| x.hypot(y));
            Some((
                pm(d, e),
                yes_no(above(d, e, 0.0)),
                "independent runs: error of the difference in quadrature; agrees if above 0 by more than 2σ".into(),
            ))
        }),
    ));
    for mu in [0.0, 0.075, 0.2] {
        out.push((
            format!("steady state in 11d<z<12d over a cycle, μ_w = {mu}: (max − min)/mean of density; of σ_x"),
            "< 5 %".into(),
            Box::new(move |t, v| {
                let r = row(t, v, mu)?;
                let pv = r.phase_variation?;
                let ok = |x: f64, e: Option<f64>| x <= PAPER_STEADY_VARIATION + 2.0 * e.unwrap_or(0.0);
                Some((
                    format!(
                        "{}; {}",
                        pm(Some(pv.density), pv.density_err),
                        pm(Some(pv.sigma_x), pv.sigma_x_err)
                    ),
                    yes_no(Some(ok(pv.density, pv.density_err) && ok(pv.sigma_x, pv.sigma_x_err))),
                    "over the 20 phases; the per-phase noise adds to the range (agrees if both ≤ 5 % + 2σ)".into(),
                ))
            }),
        ));
    }
    out.push((
        "experiment of Rouyer & Menon: α, B (vs our μ_w = 0.075 fit)".into(),
        format!("α = {ROUYER_ALPHA}, B = {ROUYER_B}"),
        Box::new(move |t, v| {
            let r = row(t, v, 0.075)?;
            let f = r.fit.as_ref();
            Some((
                format!(
                    "α = {}, B = {}",
                    pm(f.map(|f| f.alpha), f.and_then(|f| f.alpha_err)),
                    pm(f.map(|f| f.b), f.and_then(|f| f.b_err))
                ),
                "reference".into(),
                "for reference only: the paper says its own distributions differ from this one"
                    .into(),
            ))
        }),
    ));
    out.push((
        "experiment, clean steel: local α (vs our μ_w = 0.075)".into(),
        "1.8".into(),
        Box::new(move |t, v| {
            let r = row(t, v, 0.075)?;
            Some((
                pm(r.alpha_local, r.alpha_local_err),
                "reference".into(),
                "the paper matches the clean-steel experiment with μ_w = 0.075 (Fig. 1c)".into(),
            ))
        }),
    ));
    out
}

/// The paper's statements for both models (MD) and for the map model.
fn checks(md: &SweepTable, map: &SweepTable) -> Vec<Check> {
    let mut out = Vec::new();
    for (quantity, paper, line) in md_statements() {
        let stated = line(md, STATED);
        let bizon = line(md, BIZON);
        let Some(note) = stated.as_ref().or(bizon.as_ref()).map(|l| l.2.clone()) else {
            continue;
        };
        out.push(Check {
            quantity,
            paper,
            ours: stated.as_ref().map_or("n/a".into(), |l| l.0.clone()),
            agrees: stated.as_ref().map_or("n/a".into(), |l| l.1.clone()),
            bizon1998: bizon.as_ref().map(|l| l.0.clone()),
            bizon1998_agrees: bizon.as_ref().map(|l| l.1.clone()),
            note,
        });
    }
    let map_row = |g: f64| find(map, None, "damping", g).map(|(r, _)| r);
    for g in DAMPINGS {
        if let Some(r) = map_row(g) {
            let gaussian = g == 0.0;
            let p0 = above(r.p0_sigma, r.p0_sigma_err, GAUSSIAN_P0_SIGMA);
            let k = above(r.kurtosis, r.kurtosis_err, 3.0);
            let ours_peaked = p0.zip(k).map(|(a, b)| a && b);
            let consistent_gauss = match (r.p0_sigma, r.p0_sigma_err, r.kurtosis, r.kurtosis_err) {
                (Some(p), Some(pe), Some(k), Some(ke)) => Some(
                    (p - r.exact_p0_sigma.unwrap_or(GAUSSIAN_P0_SIGMA)).abs() <= 2.0 * pe
                        && (k - 3.0).abs() <= 2.0 * ke,
                ),
                _ => None,
            };
            out.push(Check {
                quantity: format!("map model γ = {g}: shape"),
                paper: if gaussian { "Gaussian".into() } else { "peaked at v = 0".into() },
                ours: format!(
                    "P(0)σ {} (exact {}), kurtosis {} (exact {})",
                    pm(r.p0_sigma, r.p0_sigma_err),
                    r.exact_p0_sigma.map_or("-".into(), |x| format!("{x:.4}")),
                    pm(r.kurtosis, r.kurtosis_err),
                    r.exact_kurtosis.map_or("-".into(), |x| format!("{x:.3}"))
                ),
                agrees: match (gaussian, consistent_gauss, ours_peaked) {
                    (true, Some(true), _) => "yes".into(),
                    (false, _, Some(true)) => "yes".into(),
                    (_, None, _) | (false, _, None) => "n/a".into(),
                    _ => "**no**".into(),
                },
                bizon1998: None,
                bizon1998_agrees: None,
                note: if gaussian {
                    "Gaussian: P(0)σ within 2σ of the exact central-bin value and kurtosis within 2σ of 3".into()
                } else {
                    "peaked: P(0)σ and kurtosis both above the Gaussian's (0.3989, 3) by more than 2σ".into()
                },
            });
        }
    }
    for (g, target) in [(0.01, 1.3), (0.0, 2.0)] {
        if let Some(r) = map_row(g) {
            out.push(Check {
                quantity: format!("map model γ = {g}: local α (tails)"),
                paper: format!("{target} (text: slope from 1.3 to 2 as γ → 0)"),
                ours: pm(r.alpha_local, r.alpha_local_err),
                agrees: agree(r.alpha_local, r.alpha_local_err, target, 0.2),
                bizon1998: None,
                bizon1998_agrees: None,
                note: "the paper does not say over which range or at which γ it reads 1.3 (tolerance 0.2)".into(),
            });
        }
    }
    out
}

fn checks_markdown(checks: &[Check]) -> String {
    let mut s = String::from(
        "| quantity | paper | stated model | agrees | bizon1998 | agrees | how |\n|---|---|---|---|---|---|---|\n",
    );
    for c in checks {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            c.quantity,
            c.paper,
            c.ours,
            c.agrees,
            c.bizon1998.as_deref().unwrap_or("—"),
            c.bizon1998_agrees.as_deref().unwrap_or("—"),
            c.note
        );
    }
    s
}

fn sweep_into(
    spec: &SweepSpec,
    dir: &Path,
    opts: &ReproduceOptions,
    progress: &sweep::Progress<'_>,
) -> Result<SweepOutcome, ReproduceError> {
    sweep::prepare_dir(dir, true)?;
    Ok(sweep::run_sweep(
        spec,
        dir,
        &ExecOptions {
            jobs: opts.jobs,
            shard: None,
            stop: opts.stop.clone(),
        },
        progress,
    )?)
}

fn string(v: &str) -> toml::Value {
    toml::Value::String(v.to_string())
}

/// The two models as sweep variants.
fn model_variants() -> Vec<Variant> {
    vec![
        Variant {
            name: STATED.into(),
            set: vec![],
        },
        Variant {
            name: BIZON.into(),
            set: vec![("compat".into(), string("bizon1998"))],
        },
    ]
}

/// The ablation's variants: the stated model, each behaviour alone on top of it, the 1998
/// model, the 1998 model without each behaviour, and both models with the displacement
/// estimator.
pub fn ablation_variants() -> Vec<Variant> {
    let mut v = vec![Variant {
        name: STATED.into(),
        set: vec![],
    }];
    for (key, code, _, _) in BEHAVIOURS {
        v.push(Variant {
            name: format!("{STATED} + {key}={code}"),
            set: vec![(key.into(), string(code))],
        });
    }
    v.push(Variant {
        name: BIZON.into(),
        set: vec![("compat".into(), string("bizon1998"))],
    });
    for (key, _, stated, _) in BEHAVIOURS {
        v.push(Variant {
            name: format!("{BIZON} − {key} ({key}={stated})"),
            set: vec![
                ("compat".into(), string("bizon1998")),
                (key.into(), string(stated)),
            ],
        });
    }
    for (name, compat) in [(STATED, "none"), (BIZON, "bizon1998")] {
        v.push(Variant {
            name: format!("{name}, displacement estimator"),
            set: vec![
                ("compat".into(), string(compat)),
                ("velocity_estimator".into(), string("displacement")),
            ],
        });
    }
    v
}

/// The model keys of a run, for results.json: `compat`, the behaviour keys and the estimator.
fn switches(p: &Params) -> serde_json::Value {
    let t = p.to_table();
    let mut m = serde_json::Map::new();
    for key in ["compat"]
        .into_iter()
        .chain(BEHAVIOURS.iter().map(|b| b.0))
        .chain(["velocity_estimator", "frame_interval"])
    {
        let v = t.get(key).map_or(serde_json::Value::Null, |v| {
            serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
        });
        m.insert(key.to_string(), v);
    }
    serde_json::Value::Object(m)
}

/// The rows of a sweep for results.json, each with its run's `switches`.
fn rows_with_switches(out: &SweepOutcome) -> Vec<serde_json::Value> {
    out.table
        .rows
        .iter()
        .map(|row| {
            let mut v = serde_json::to_value(row).unwrap_or(serde_json::Value::Null);
            let params = out
                .records
                .iter()
                .find(|r| {
                    r.values
                        .iter()
                        .all(|(k, x)| row.values.get(k) == serde_json::to_value(x).ok().as_ref())
                })
                .and_then(|r| r.summary.as_ref())
                .map(|s| switches(&s.parameters));
            if let (Some(obj), Some(p)) = (v.as_object_mut(), params) {
                obj.insert("switches".into(), p);
            }
            v
        })
        .collect()
}

/// Fig. 1 and Fig. 2 of one model into `name` and `fig2_name`.
fn model_figures(
    md: &SweepTable,
    variant: &str,
    out: &Path,
    names: (&str, &str),
) -> Result<(), ReproduceError> {
    let fig = |e: String| ReproduceError::Plot(e);
    let label_mu = |mu: f64| format!("μ_w = {mu}");
    let model = if variant == STATED {
        "stated model".to_string()
    } else {
        format!("{variant} model")
    };
    let mut fig1_sets = Vec::new();
    for mu in [0.075, 0.0] {
        if let Some((_, Some(m))) = find(md, Some(variant), "mu_wall", mu) {
            let (d, _) = distributions(m)?;
            fig1_sets.push(Series {
                label: label_mu(mu),
                points: density_points(&d),
            });
        }
    }
    let (ra, _) = unit_variance_constants(ROUYER_ALPHA);
    plot::render(
        &Fig1 {
            sets: fig1_sets,
            reference: (
                format!("a exp(−{ROUYER_B}|c|^{ROUYER_ALPHA}) (Rouyer & Menon)"),
                ra,
                ROUYER_B,
                ROUYER_ALPHA,
            ),
            title: format!("Fig. 1: P(v_x/σ_x), monolayer, 11d < z < 12d ({model})"),
        },
        out,
        names.0,
    )
    .map_err(fig)?;
    let mut fig2_sets = Vec::new();
    for (k, mu) in [0.0, 0.1, 0.2].into_iter().enumerate() {
        if let Some((r, Some(m))) = find(md, Some(variant), "mu_wall", mu) {
            let (_, f) = distributions(m)?;
            let a = r.fit.map_or(f64::NAN, |f| f.a);
            fig2_sets.push((
                Series {
                    label: label_mu(mu),
                    points: tail_points(&f, a),
                },
                [1.0, 3.0, 9.0][k],
            ));
        }
    }
    plot::render(
        &Tails {
            sets: fig2_sets,
            title: format!("Fig. 2: double-log plot, slope = α ({model}; local-α window dotted)"),
            window: Some((1f64.exp(), 1.6f64.exp())),
            guide: 0.3,
        },
        out,
        names.1,
    )
    .map_err(fig)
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
    let warmup = (scene::find("monolayer")?.defaults)().warmup_cycles;
    progress(&format!(
        "reproduce{}: monolayer, stated and bizon1998 models, mu_w = {:?}, {measured} cycles after {warmup} warm-up; ablation at mu_w = {:?}, {ablation_measured} cycles; map gamma = {:?}, {iterations} iterations; single ball mu_w = 0.4",
        if opts.quick { " --quick" } else { "" },
        MU_WALLS,
        ABLATION_MU_WALLS,
        DAMPINGS
    ));
    let mut costs = Vec::new();
    // The MD runs: both models.
    let mut md_spec = SweepSpec::new("monolayer");
    md_spec.variants = model_variants();
    md_spec.vary.push(Vary {
        key: "mu_wall".into(),
        values: MU_WALLS.iter().map(|&m| toml::Value::Float(m)).collect(),
    });
    md_spec.cycles = Some(warmup + measured);
    let md = sweep_into(&md_spec, &out.join("md"), opts, progress)?;
    costs.push(("monolayer, both models", md.wall_time_s, md.records.len()));
    // The ablation.
    let mut ab_spec = SweepSpec::new("monolayer");
    ab_spec.variants = ablation_variants();
    ab_spec.vary.push(Vary {
        key: "mu_wall".into(),
        values: ABLATION_MU_WALLS
            .iter()
            .map(|&m| toml::Value::Float(m))
            .collect(),
    });
    ab_spec.cycles = Some(warmup + ablation_measured);
    let ablation = sweep_into(&ab_spec, &out.join("ablation"), opts, progress)?;
    costs.push(("ablation", ablation.wall_time_s, ablation.records.len()));
    // The map model.
    let mut map_spec = SweepSpec::new("map");
    map_spec.vary.push(Vary {
        key: "damping".into(),
        values: DAMPINGS.iter().map(|&g| toml::Value::Float(g)).collect(),
    });
    map_spec
        .set
        .push(("iterations".into(), toml::Value::Integer(iterations as i64)));
    map_spec
        .set
        .push(("kick_probability".into(), toml::Value::Float(0.01)));
    let map = sweep_into(&map_spec, &out.join("map"), opts, progress)?;
    costs.push(("map model", map.wall_time_s, map.records.len()));
    // The single ball (Fig. 3).
    progress("single ball, mu_w = 0.4 (Fig. 3)");
    let single_started = Instant::now();
    let info = scene::find("single")?;
    let setup = scene::build(info, &(info.defaults)())?;
    let mut trace = Trace {
        period: setup.world.period,
        t_unit: setup.units.time,
        v_unit: setup.units.velocity(),
        points: Vec::new(),
    };
    let v0 = setup.params.initial_velocity[0];
    let plan = RunPlan {
        stop: opts.stop.clone(),
        ..RunPlan::new(setup, RunLength::Seconds(SINGLE_DURATION_S))
    };
    let summary = execute(plan, &mut [&mut trace])?.summary;
    if let Some(e) = &summary.error {
        return Err(ReproduceError::Invalid(format!(
            "single-ball run failed: {e}"
        )));
    }
    costs.push(("single ball", single_started.elapsed().as_secs_f64(), 1));
    let interrupted =
        md.interrupted || ablation.interrupted || map.interrupted || summary.interrupted;

    // Figures.
    progress("figures");
    let figures_started = Instant::now();
    let fig = |e: String| ReproduceError::Plot(e);
    model_figures(&md.table, STATED, out, ("fig1", "fig2"))?;
    model_figures(&md.table, BIZON, out, ("fig1_bizon1998", "fig2_bizon1998"))?;
    let zoom = zoom_window(&trace.points, SINGLE_DURATION_S);
    plot::render(
        &Fig3 {
            v0,
            end: summary.sim_time_s,
            trace: trace.points.clone(),
            zoom,
            title: "Fig. 3: v_x of a single ball, μ_w = 0.4, μ_b = 0.5, e = 0.7".into(),
        },
        out,
        "fig3",
    )
    .map_err(fig)?;
    let mut fig4_sets = Vec::new();
    let mut fig4_tails = Vec::new();
    for (k, g) in DAMPINGS.into_iter().enumerate() {
        if let Some((r, Some(m))) = find(&map.table, None, "damping", g) {
            let (d, f) = distributions(m)?;
            let p = m.map.map_or(0.01, |i| i.p);
            let s = exact_sigma(g, p);
            let exact: Vec<(f64, f64)> = (-600..=600)
                .map(|i| {
                    let c = i as f64 / 100.0;
                    (c, s * exact_density(g, p, s * c))
                })
                .collect();
            let off = [1.0, 10.0, 100.0][k];
            fig4_sets.push((
                Series {
                    label: format!("γ = {g}"),
                    points: density_points(&d),
                },
                exact,
                off,
            ));
            let a = r.fit.map_or(f64::NAN, |f| f.a);
            fig4_tails.push((
                Series {
                    label: format!("γ = {g}"),
                    points: tail_points(&f, a),
                },
                [1.0, 3.0, 9.0][k],
            ));
        }
    }
    plot::render(
        &Fig4 {
            sets: fig4_sets,
            tails: Tails {
                sets: fig4_tails,
                title: "(b) tails: −ln(P/a) vs |v|/σ".into(),
                window: None,
                guide: 0.3,
            },
            title: format!("Fig. 4: map model, p = 0.01, {iterations} iterations (lines: exact)"),
        },
        out,
        "fig4",
    )
    .map_err(fig)?;
    let mut csv = String::from("t_s,kind,vx_m_per_s\n");
    let _ = writeln!(csv, "0,start,{v0}");
    for p in &trace.points {
        let _ = writeln!(csv, "{},{},{}", p.t, p.kind.name(), p.vx);
    }
    write(&out.join("fig3_single.csv"), &csv)?;

    costs.push(("figures", figures_started.elapsed().as_secs_f64(), 0));

    // Results.
    let checks = checks(&md.table, &map.table);
    let mut all = SweepTable {
        rows: md
            .table
            .rows
            .iter()
            .chain(&map.table.rows)
            .cloned()
            .collect(),
        keys: vec![VARIANT_KEY.into(), "mu_wall".into(), "damping".into()],
        missing: Vec::new(),
        results: Vec::new(),
    };
    all.results = vec![None; all.rows.len()];
    write(&out.join("results.csv"), &all.to_csv())?;
    let wall = started.elapsed().as_secs_f64();
    let runs: Vec<serde_json::Value> = rows_with_switches(&md)
        .into_iter()
        .chain(rows_with_switches(&map))
        .collect();
    let results = serde_json::json!({
        "sidewall_version": env!("CARGO_PKG_VERSION"),
        "quick": opts.quick,
        "measured_cycles_per_mu_wall": measured,
        "ablation_measured_cycles": ablation_measured,
        "warmup_cycles": warmup,
        "map_iterations": iterations,
        "wall_time_s": wall,
        "interrupted": interrupted,
        "runs": runs,
        "ablation": rows_with_switches(&ablation),
        "checks": checks,
    });
    write(
        &out.join("results.json"),
        &(serde_json::to_string_pretty(&results).unwrap_or_default() + "\n"),
    )?;
    let table_md = checks_markdown(&checks);
    let report = report_md(&Report {
        opts,
        measured,
        ablation_measured,
        iterations,
        warmup,
        wall,
        interrupted,
        table_md: &table_md,
        all: &all,
        ablation: &ablation.table,
        costs: &costs,
        trace: &trace.points,
    });
    write(&out.join("report.md"), &report)?;
    Ok(ReproduceOutcome {
        wall_time_s: wall,
        interrupted,
        md: md.table,
        ablation: ablation.table,
        map: map.table,
        checks,
        report_table: table_md,
    })
}

/// The interval between two bottom collisions with the most sidewall collisions (padded), or
/// the first tenth of the run.
fn zoom_window(points: &[TracePoint], end: f64) -> (f64, f64) {
    use crate::engine::CollisionKind as K;
    let bottoms: Vec<f64> = points
        .iter()
        .filter(|p| p.kind == K::BallBottom)
        .map(|p| p.t)
        .collect();
    let mut best = (0usize, 0.0, 0.1 * end);
    for w in bottoms.windows(2) {
        let n = points
            .iter()
            .filter(|p| p.kind == K::BallSidewall && p.t > w[0] && p.t < w[1])
            .count();
        if n > best.0 {
            best = (n, w[0], w[1]);
        }
    }
    let pad = 0.1 * (best.2 - best.1);
    ((best.1 - pad).max(0.0), (best.2 + pad).min(end))
}

/// Everything the report is written from.
struct Report<'a> {
    opts: &'a ReproduceOptions,
    measured: u64,
    ablation_measured: u64,
    iterations: u64,
    warmup: u64,
    wall: f64,
    interrupted: bool,
    table_md: &'a str,
    all: &'a SweepTable,
    ablation: &'a SweepTable,
    /// (part, wall time s, runs).
    costs: &'a [(&'a str, f64, usize)],
    trace: &'a [TracePoint],
}

/// The ablation's quantities: (label, value and error of a row).
#[allow(clippy::type_complexity)]
fn ablation_quantities() -> [(&'static str, fn(&SweepRow) -> (Option<f64>, Option<f64>)); 5] {
    [
        ("P(0)σ_x", |r| (r.p0_sigma, r.p0_sigma_err)),
        ("kurtosis", |r| (r.kurtosis, r.kurtosis_err)),
        ("α (global fit)", |r| {
            let f = r.fit.as_ref();
            (f.map(|f| f.alpha), f.and_then(|f| f.alpha_err))
        }),
        ("local α", |r| (r.alpha_local, r.alpha_local_err)),
        ("sidewall/ball-ball per ball", |r| {
            (
                r.wall_ball_ratio_per_ball,
                r.wall_ball_ratio_err.map(|e| e / 2.0),
            )
        }),
    ]
}

/// For each mu_w and quantity, the single behaviour that moves the stated model most (alone)
/// and the one whose removal moves the 1998 model most, in units of the difference's error.
fn ablation_findings(t: &SweepTable) -> String {
    let mut s = String::new();
    let row = |v: &str, mu: f64| find(t, Some(v), "mu_wall", mu).map(|(r, _)| r);
    for mu in ABLATION_MU_WALLS {
        let (Some(stated), Some(bizon)) = (row(STATED, mu), row(BIZON, mu)) else {
            continue;
        };
        for (label, q) in ablation_quantities() {
            let diff = |a: &SweepRow, b: &SweepRow| {
                let ((x, ex), (y, ey)) = (q(a), q(b));
                x.zip(y)
                    .map(|(x, y)| (x - y, ex.zip(ey).map(|(a, b)| a.hypot(b))))
            };
            let Some((total, total_err)) = diff(bizon, stated) else {
                continue;
            };
            let mut alone = Vec::new();
            let mut removed = Vec::new();
            for (key, code, stated_v, _) in BEHAVIOURS {
                if let Some(r) = row(&format!("{STATED} + {key}={code}"), mu) {
                    if let Some((d, e)) = diff(r, stated) {
                        alone.push((key, d, e));
                    }
                }
                if let Some(r) = row(&format!("{BIZON} − {key} ({key}={stated_v})"), mu) {
                    if let Some((d, e)) = diff(bizon, r) {
                        removed.push((key, d, e));
                    }
                }
            }
            let biggest = |v: &[(&str, f64, Option<f64>)]| {
                v.iter()
                    .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                    .map(|(k, d, e)| format!("`{k}` ({})", pm(Some(*d), *e)))
                    .unwrap_or_else(|| "-".into())
            };
            let _ = writeln!(
                s,
                "- μ_w = {mu}, {label}: bizon1998 − stated = {}; largest alone: {}; largest loss when removed from bizon1998: {}.",
                pm(Some(total), total_err),
                biggest(&alone),
                biggest(&removed)
            );
        }
    }
    s
}

fn report_md(r: &Report<'_>) -> String {
    use crate::engine::CollisionKind as K;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Reproduction of van Zon et al., PRE 70, 040301 (2004)\n"
    );
    let _ = writeln!(
        s,
        "`sidewall reproduce{}` (sidewall {}): monolayer (N = 130, 48d × 1.1d × 200d, f = 50 Hz, Γ = 20) in two models, the one the paper states (`compat = none`) and the one the 1998 Bizon et al. code it ran implements (`compat = bizon1998`), at μ_w = {:?} with {} measured cycles after {} warm-up cycles each (seed 1, 20 phases per cycle, band 11d < z < 12d above the mean plate position); the ablation at μ_w = {:?} with {} measured cycles per run; map model at γ = {:?}, p = 0.01, {} iterations; one ball at μ_w = 0.4 for {SINGLE_DURATION_S} s.\n",
        if r.opts.quick { " --quick" } else { "" },
        env!("CARGO_PKG_VERSION"),
        MU_WALLS,
        r.measured,
        r.warmup,
        ABLATION_MU_WALLS,
        r.ablation_measured,
        DAMPINGS,
        r.iterations
    );
    let _ = writeln!(
        s,
        "Wall time: **{:.1} s** on {} job(s){}.{}\n",
        r.wall,
        if r.opts.jobs == 0 {
            sweep::default_jobs()
        } else {
            r.opts.jobs
        },
        r.costs
            .iter()
            .map(|(what, t, n)| if *n > 0 {
                format!("{what} {t:.1} s ({n} runs)")
            } else {
                format!("{what} {t:.1} s")
            })
            .fold(String::new(), |acc, x| if acc.is_empty() {
                format!(": {x}")
            } else {
                format!("{acc}, {x}")
            }),
        if r.interrupted {
            " **Interrupted**: the numbers cover the runs that finished."
        } else {
            ""
        }
    );
    let _ = writeln!(s, "## The paper's statements beside both models\n");
    let _ = writeln!(s, "Error bars: block jackknife over 20 blocks per run (see `analysis::measure`). A number agrees when |ours − paper| ≤ t + 2σ, σ our error bar, t the tolerance of the paper's rounded numbers given in the last column (docs/physics.md §6). Nothing was tuned to match: every behaviour of the bizon1998 model comes from reading the code.\n");
    s.push_str(r.table_md);
    let _ = writeln!(s);
    for line in r.table_md.lines().skip(2) {
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
        if cells.len() >= 6 {
            let (q, stated, bizon) = (cells[0], cells[3], cells[5]);
            if stated.contains("**no**") || bizon.contains("**no**") {
                let who = match (stated.contains("**no**"), bizon.contains("**no**")) {
                    (true, true) => "both models",
                    (true, false) => "the stated model",
                    _ => "the bizon1998 model",
                };
                let _ = writeln!(s, "- Disagrees ({who}): {q}.");
            }
        }
    }
    let _ = writeln!(
        s,
        "\n## Ablation: which behaviour of the 1998 code does what\n"
    );
    let _ = writeln!(s, "Each behaviour alone on top of the stated model (`stated + KEY=VALUE`), the 1998 model without each one (`bizon1998 − KEY`), and both models with the camera's displacement estimator (frames 1 ms apart). The behaviours: {}.\n", BEHAVIOURS.iter().map(|(k, c, _, what)| format!("`{k} = {c}`: {what}")).collect::<Vec<_>>().join("; "));
    for mu in ABLATION_MU_WALLS {
        let _ = writeln!(s, "### μ_w = {mu}\n");
        let _ = write!(s, "| variant |");
        for (label, _) in ablation_quantities() {
            let _ = write!(s, " {label} |");
        }
        let _ = writeln!(s, "\n|---|---|---|---|---|---|");
        for row in r
            .ablation
            .rows
            .iter()
            .filter(|x| value_of(x, "mu_wall") == mu)
        {
            let _ = write!(s, "| {} |", variant_of(row).unwrap_or("-"));
            for (_, q) in ablation_quantities() {
                let (x, e) = q(row);
                let _ = write!(s, " {} |", pm(x, e));
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "Largest effects (differences with their errors in quadrature):\n"
    );
    s.push_str(&ablation_findings(r.ablation));
    let _ = writeln!(s, "\n## All runs\n");
    let _ = writeln!(s, "| scene | model | μ_w | γ | cycles / iterations | samples | σ_x | P(0)σ_x | kurtosis | a | B | α | local α | sidewall/ball-ball (per collision) | band density, σ_x: variation over a cycle | collisions/s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for row in &r.all.rows {
        let f = row.fit.as_ref();
        let v = |k: &str| row.values.get(k).map_or("".into(), |v| v.to_string());
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2e} |",
            row.scene,
            variant_of(row).unwrap_or(""),
            v("mu_wall"),
            v("damping"),
            row.cycles,
            row.samples,
            pm(row.sigma_x, row.sigma_x_err),
            pm(row.p0_sigma, row.p0_sigma_err),
            pm(row.kurtosis, row.kurtosis_err),
            pm(f.map(|f| f.a), f.and_then(|f| f.a_err)),
            pm(f.map(|f| f.b), f.and_then(|f| f.b_err)),
            pm(f.map(|f| f.alpha), f.and_then(|f| f.alpha_err)),
            pm(row.alpha_local, row.alpha_local_err),
            pm(row.wall_ball_ratio, row.wall_ball_ratio_err),
            row.phase_variation.map_or("-".into(), |pv| format!(
                "{}; {}",
                pm(Some(pv.density), pv.density_err),
                pm(Some(pv.sigma_x), pv.sigma_x_err)
            )),
            row.events_per_second
        );
    }
    let nb = r.trace.iter().filter(|p| p.kind == K::BallBottom).count();
    let ns = r.trace.iter().filter(|p| p.kind == K::BallSidewall).count();
    let _ = writeln!(s, "\nσ_x in units of √(g d); MD velocities in the band pooled over phases. Map rows: σ and P(0)σ of v/σ.\n");
    let _ = writeln!(s, "## Figures\n");
    let _ = writeln!(s, "- `fig1.svg`/`.png` (stated model) and `fig1_bizon1998.svg`/`.png`: P(v_x/σ_x), (a) linear, (b) log, μ_w = 0.075 and 0; dashed: Rouyer & Menon's a exp(−0.8|c|^1.51) with the unit-variance a.");
    let _ = writeln!(s, "- `fig2.svg`/`.png` (stated model) and `fig2_bizon1998.svg`/`.png`: −ln(P/a) against |c| on log-log axes (a stretched exponential has slope α), μ_w = 0, 0.1, 0.2 offset ×1, ×3, ×9; dashed α = 3/2, solid α = 2; dotted: the local-α window 1.0 ≤ ln|c| ≤ 1.6.");
    let _ = writeln!(s, "- `fig3.svg`/`.png`: v_x of one ball (stated model, μ_w = 0.4): {nb} bottom collisions (dotted lines), {ns} sidewall collisions (dots); (b) enlarges the bounce with the most sidewall collisions. Data: `fig3_single.csv`.");
    let _ = writeln!(s, "- `fig4.svg`/`.png`: the map model, (a) P(v/σ) log scale offset ×1, ×10, ×100 with the exact distribution as lines, (b) its tails as in Fig. 2.");
    let _ = writeln!(s, "\nMachine-readable: `results.json` (each run with its `switches`: compat, the behaviour keys, the estimator), `results.csv`; every run's summary and raw measurement: `md/runs/`, `ablation/runs/`, `map/runs/`.");
    s
}
