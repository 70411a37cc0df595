//! `sidewall reproduce`: reruns van Zon et al., PRE 70, 040301 (2004) and compares with it.
//!
//! Runs (through [`crate::sweep`], in parallel): the monolayer at mu_w = 0, 0.075, 0.1, 0.2
//! (the paper's 7650 measured cycles after the warm-up; `--quick`: 2000), the map model at
//! gamma = 0, 0.005, 0.01 (10^9 iterations; `--quick`: 10^8), and one ball in the box at
//! mu_w = 0.4 (scene `single`, 1 s) with every collision traced. Writes into the output
//! directory `fig1..fig4` (`.svg` and `.png`), `fig3_single.csv`, `results.json`,
//! `results.csv`, `report.md`, and the sweeps' own directories `md/` and `map/`.
//!
//! Owns the choice of runs, the figures' data and the comparison with the paper's numbers;
//! tunes nothing. The comparison rule: a number agrees when |ours - paper| <= t + 2 sigma, with
//! sigma our block-jackknife error and t the tolerance of the paper's rounded, error-free
//! numbers (physics.md §6: 0.15 for alpha at mu_w = 0, 0.2 for the local alphas, 1 for the
//! "about three" collision ratio).

pub mod plot;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::analysis::map::{exact_density, exact_sigma};
use crate::analysis::{
    unit_variance_constants, AnalysisError, Axis, Distribution, MeasurementResult,
};
use crate::engine::{CollisionRecord, SimError};
use crate::run::{run, Observer, RunOptions};
use crate::scene;
use crate::sweep::{
    self, ExecOptions, SweepError, SweepOutcome, SweepRow, SweepSpec, SweepTable, Vary,
};
use plot::{Fig1, Fig3, Fig4, Series, Tails, TracePoint};

/// The paper's numbers.
pub const PAPER_ALPHA_MU0: f64 = 1.8;
pub const PAPER_LOCAL_ALPHA_MU01: f64 = 1.8;
pub const PAPER_LOCAL_ALPHA_MU02: f64 = 1.3;
pub const PAPER_WALL_BALL_PER_BALL: f64 = 3.0;
pub const ROUYER_ALPHA: f64 = 1.51;
pub const ROUYER_B: f64 = 0.8;
/// P(0) sigma of a Gaussian, 1 / sqrt(2 pi).
pub const GAUSSIAN_P0_SIGMA: f64 = 0.398_942_280_401_432_7;
/// The measured cycles per mu_w in the paper (after the warm-up) and in `--quick`.
pub const PAPER_CYCLES: u64 = 7650;
pub const QUICK_CYCLES: u64 = 2000;
pub const PAPER_ITERATIONS: u64 = 1_000_000_000;
pub const QUICK_ITERATIONS: u64 = 100_000_000;
pub const MU_WALLS: [f64; 4] = [0.0, 0.075, 0.1, 0.2];
pub const DAMPINGS: [f64; 3] = [0.0, 0.005, 0.01];
/// Single-ball trace length (Fig. 3), simulated seconds.
pub const SINGLE_DURATION_S: f64 = 1.0;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    #[error(transparent)]
    Sweep(#[from] SweepError),
    #[error("analysis: {0}")]
    Analysis(#[from] AnalysisError),
    #[error("single-ball run: {0}")]
    Sim(#[from] SimError),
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
    pub md: SweepTable,
    pub map: SweepTable,
    pub checks: Vec<Check>,
    /// The comparison table (Markdown), as in report.md.
    pub report_table: String,
}

/// One line of the comparison with the paper.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub quantity: String,
    pub paper: String,
    pub ours: String,
    /// "yes", "no", "reference" or "n/a".
    pub agrees: String,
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

fn find<'a>(
    t: &'a SweepTable,
    key: &str,
    x: f64,
) -> Option<(&'a SweepRow, Option<&'a MeasurementResult>)> {
    t.rows
        .iter()
        .zip(&t.results)
        .find(|(r, _)| value_of(r, key) == x)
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

fn checks(md: &SweepTable, map: &SweepTable) -> Vec<Check> {
    let mut out = Vec::new();
    let md_row = |mu: f64| find(md, "mu_wall", mu).map(|(r, _)| r);
    let map_row = |g: f64| find(map, "damping", g).map(|(r, _)| r);
    if let Some(r) = md_row(0.0) {
        let f = r.fit.as_ref();
        out.push(Check {
            quantity: "α, global fit, μ_w = 0".into(),
            paper: format!("{PAPER_ALPHA_MU0}"),
            ours: pm(f.map(|f| f.alpha), f.and_then(|f| f.alpha_err)),
            agrees: agree(
                f.map(|f| f.alpha),
                f.and_then(|f| f.alpha_err),
                PAPER_ALPHA_MU0,
                0.15,
            ),
            note: format!(
                "fit of a exp(−B|c|^α) over |c| in [{}] (tolerance 0.15)",
                f.map_or("-".into(), |f| format!(
                    "{:.2}, {:.2}",
                    f.range[0], f.range[1]
                ))
            ),
        });
    }
    for (mu, target) in [(0.1, PAPER_LOCAL_ALPHA_MU01), (0.2, PAPER_LOCAL_ALPHA_MU02)] {
        if let Some(r) = md_row(mu) {
            out.push(Check {
                quantity: format!("local α, 1.0 ≤ ln|c| ≤ 1.6, μ_w = {mu}"),
                paper: format!("{target}"),
                ours: pm(r.alpha_local, r.alpha_local_err),
                agrees: agree(r.alpha_local, r.alpha_local_err, target, 0.2),
                note: "slope of ln(−ln(P/a)) vs ln|c|, a from the global fit (tolerance 0.2)"
                    .into(),
            });
        }
    }
    for mu in MU_WALLS {
        if let Some(r) = md_row(mu) {
            let per_ball = r.wall_ball_ratio_per_ball;
            let per_ball_err = r.wall_ball_ratio_err.map(|e| e / 2.0);
            out.push(Check {
                quantity: format!("sidewall / ball-ball collisions per ball, band, μ_w = {mu}"),
                paper: "≈ 3".into(),
                ours: pm(per_ball, per_ball_err),
                agrees: agree(per_ball, per_ball_err, PAPER_WALL_BALL_PER_BALL, 1.0),
                note: format!(
                    "per ball: N_sidewall / (2 N_ball-ball) in 11d<z<12d; per ball-ball collision: {} (tolerance 1)",
                    pm(r.wall_ball_ratio, r.wall_ball_ratio_err)
                ),
            });
        }
    }
    if let Some(r) = md_row(0.075) {
        out.push(Check {
            quantity: "sidewall collisions per ball-ball collision, band, μ_w = 0.075".into(),
            paper: "≈ 3 (other reading of the same sentence)".into(),
            ours: pm(r.wall_ball_ratio, r.wall_ball_ratio_err),
            agrees: agree(r.wall_ball_ratio, r.wall_ball_ratio_err, PAPER_WALL_BALL_PER_BALL, 1.0),
            note: "N_sidewall / N_ball-ball in 11d<z<12d, each ball-ball collision counted once (tolerance 1)".into(),
        });
    }
    for mu in MU_WALLS {
        if let Some(r) = md_row(mu) {
            let peaked = above(r.p0_sigma, r.p0_sigma_err, GAUSSIAN_P0_SIGMA);
            let paper_peaked = mu > 0.0;
            out.push(Check {
                quantity: format!("peak at v_x = 0: P(0)σ_x, μ_w = {mu}"),
                paper: if paper_peaked {
                    "peaked (> Gaussian 0.3989)".into()
                } else {
                    "not peaked".into()
                },
                ours: format!(
                    "{} (kurtosis {})",
                    pm(r.p0_sigma, r.p0_sigma_err),
                    pm(r.kurtosis, r.kurtosis_err)
                ),
                agrees: match peaked {
                    Some(p) if p == paper_peaked => "yes".into(),
                    Some(_) => "**no**".into(),
                    None => "n/a".into(),
                },
                note: "peaked: P(0)σ above 1/√(2π) by more than 2σ; Gaussian kurtosis 3".into(),
            });
        }
    }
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
                note: "the paper does not say over which range or at which γ it reads 1.3 (tolerance 0.2)".into(),
            });
        }
    }
    if let Some(r) = md_row(0.075) {
        let f = r.fit.as_ref();
        out.push(Check {
            quantity: "experiment of Rouyer & Menon: α, B (vs our μ_w = 0.075 fit)".into(),
            paper: format!("α = {ROUYER_ALPHA}, B = {ROUYER_B}"),
            ours: format!(
                "α = {}, B = {}",
                pm(f.map(|f| f.alpha), f.and_then(|f| f.alpha_err)),
                pm(f.map(|f| f.b), f.and_then(|f| f.b_err))
            ),
            agrees: "reference".into(),
            note: "for reference only: the paper says its own distributions differ from this one"
                .into(),
        });
        out.push(Check {
            quantity: "experiment, clean steel: local α (vs our μ_w = 0.075)".into(),
            paper: "1.8".into(),
            ours: pm(r.alpha_local, r.alpha_local_err),
            agrees: "reference".into(),
            note: "the paper matches the clean-steel experiment with μ_w = 0.075 (Fig. 1c)".into(),
        });
    }
    out
}

fn checks_markdown(checks: &[Check]) -> String {
    let mut s = String::from("| quantity | paper | ours | agrees | how |\n|---|---|---|---|---|\n");
    for c in checks {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            c.quantity, c.paper, c.ours, c.agrees, c.note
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
    let measured = if opts.quick {
        QUICK_CYCLES
    } else {
        PAPER_CYCLES
    };
    let iterations = if opts.quick {
        QUICK_ITERATIONS
    } else {
        PAPER_ITERATIONS
    };
    let warmup = (scene::find("monolayer")?.defaults)().warmup_cycles;
    progress(&format!(
        "reproduce{}: monolayer mu_w = {:?}, {measured} cycles after {warmup} warm-up; map gamma = {:?}, {iterations} iterations; single ball mu_w = 0.4",
        if opts.quick { " --quick" } else { "" },
        MU_WALLS,
        DAMPINGS
    ));
    // The MD runs.
    let mut md_spec = SweepSpec::new("monolayer");
    md_spec.vary.push(Vary {
        key: "mu_wall".into(),
        values: MU_WALLS.iter().map(|&m| toml::Value::Float(m)).collect(),
    });
    md_spec.cycles = Some(warmup + measured);
    let md = sweep_into(&md_spec, &out.join("md"), opts, progress)?;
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
    // The single ball (Fig. 3).
    progress("single ball, mu_w = 0.4 (Fig. 3)");
    let info = scene::find("single")?;
    let setup = scene::build(info, &(info.defaults)())?;
    let mut trace = Trace {
        period: setup.world.period,
        t_unit: setup.units.time,
        v_unit: setup.units.velocity(),
        points: Vec::new(),
    };
    let summary = {
        let mut obs: [&mut dyn Observer; 1] = [&mut trace];
        run(
            &setup,
            &RunOptions {
                stop: opts.stop.clone(),
                ..RunOptions::new(SINGLE_DURATION_S)
            },
            &mut obs,
        )?
    };
    if let Some(e) = &summary.error {
        return Err(ReproduceError::Invalid(format!(
            "single-ball run failed: {e}"
        )));
    }
    let interrupted = md.interrupted || map.interrupted || summary.interrupted;

    // Figures.
    progress("figures");
    let fig = |e: String| ReproduceError::Plot(e);
    let label_mu = |mu: f64| format!("μ_w = {mu}");
    let mut fig1_sets = Vec::new();
    for mu in [0.075, 0.0] {
        if let Some((_, Some(m))) = find(&md.table, "mu_wall", mu) {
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
            title: "Fig. 1: P(v_x/σ_x), monolayer, 11d < z < 12d".into(),
        },
        out,
        "fig1",
    )
    .map_err(fig)?;
    let mut fig2_sets = Vec::new();
    for (k, mu) in [0.0, 0.1, 0.2].into_iter().enumerate() {
        if let Some((r, Some(m))) = find(&md.table, "mu_wall", mu) {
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
            title: "Fig. 2: double-log plot, slope = α (local-α window dotted)".into(),
            window: Some((1f64.exp(), 1.6f64.exp())),
            guide: 0.3,
        },
        out,
        "fig2",
    )
    .map_err(fig)?;
    let zoom = zoom_window(&trace.points, SINGLE_DURATION_S);
    let v0 = setup.params.initial_velocity[0];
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
        if let Some((r, Some(m))) = find(&map.table, "damping", g) {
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
        keys: vec!["mu_wall".into(), "damping".into()],
        missing: Vec::new(),
        results: Vec::new(),
    };
    all.results = vec![None; all.rows.len()];
    write(&out.join("results.csv"), &all.to_csv())?;
    let wall = started.elapsed().as_secs_f64();
    let results = serde_json::json!({
        "sidewall_version": env!("CARGO_PKG_VERSION"),
        "quick": opts.quick,
        "measured_cycles_per_mu_wall": measured,
        "warmup_cycles": warmup,
        "map_iterations": iterations,
        "wall_time_s": wall,
        "interrupted": interrupted,
        "runs": all.rows,
        "checks": checks,
    });
    write(
        &out.join("results.json"),
        &(serde_json::to_string_pretty(&results).unwrap_or_default() + "\n"),
    )?;
    let table_md = checks_markdown(&checks);
    let report = report_md(
        opts,
        measured,
        iterations,
        warmup,
        wall,
        interrupted,
        &table_md,
        &all,
        &trace.points,
    );
    write(&out.join("report.md"), &report)?;
    Ok(ReproduceOutcome {
        wall_time_s: wall,
        interrupted,
        md: md.table,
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

#[allow(clippy::too_many_arguments)]
fn report_md(
    opts: &ReproduceOptions,
    measured: u64,
    iterations: u64,
    warmup: u64,
    wall: f64,
    interrupted: bool,
    table_md: &str,
    all: &SweepTable,
    trace: &[TracePoint],
) -> String {
    use crate::engine::CollisionKind as K;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Reproduction of van Zon et al., PRE 70, 040301 (2004)\n"
    );
    let _ = writeln!(
        s,
        "`sidewall reproduce{}` (sidewall {}): monolayer (N = 130, 48d × 1.1d × 200d, f = 50 Hz, Γ = 20) at μ_w = {:?} with {measured} measured cycles after {warmup} warm-up cycles each (seed 1, 20 phases per cycle, band 11d < z < 12d above the mean plate position); map model at γ = {:?}, p = 0.01, {iterations} iterations; one ball at μ_w = 0.4 for {SINGLE_DURATION_S} s.\n",
        if opts.quick { " --quick" } else { "" },
        env!("CARGO_PKG_VERSION"),
        MU_WALLS,
        DAMPINGS
    );
    let _ = writeln!(
        s,
        "Wall time: **{wall:.1} s** on {} job(s).{}\n",
        if opts.jobs == 0 {
            sweep::default_jobs()
        } else {
            opts.jobs
        },
        if interrupted {
            " **Interrupted**: the numbers cover the runs that finished."
        } else {
            ""
        }
    );
    let _ = writeln!(s, "## The paper's numbers beside ours\n");
    let _ = writeln!(s, "Error bars: block jackknife over 20 blocks per run (see `analysis::measure`). A number agrees when |ours − paper| ≤ t + 2σ, σ our error bar, t the tolerance of the paper's rounded numbers given in the last column (physics.md §6). Nothing was tuned to match.\n");
    s.push_str(table_md);
    let _ = writeln!(s);
    for line in table_md.lines().filter(|l| l.contains("**no**")) {
        let q = line
            .trim_start_matches("| ")
            .split(" | ")
            .next()
            .unwrap_or("");
        let _ = writeln!(s, "- Disagrees: {q}.");
    }
    let _ = writeln!(s, "\n## All runs\n");
    let _ = writeln!(s, "| scene | μ_w | γ | cycles / iterations | samples | σ_x | P(0)σ_x | kurtosis | a | B | α | local α | sidewall/ball-ball (per collision) | collisions/s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &all.rows {
        let f = r.fit.as_ref();
        let v = |k: &str| r.values.get(k).map_or("".into(), |v| v.to_string());
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2e} |",
            r.scene,
            v("mu_wall"),
            v("damping"),
            r.cycles,
            r.samples,
            pm(r.sigma_x, r.sigma_x_err),
            pm(r.p0_sigma, r.p0_sigma_err),
            pm(r.kurtosis, r.kurtosis_err),
            pm(f.map(|f| f.a), f.and_then(|f| f.a_err)),
            pm(f.map(|f| f.b), f.and_then(|f| f.b_err)),
            pm(f.map(|f| f.alpha), f.and_then(|f| f.alpha_err)),
            pm(r.alpha_local, r.alpha_local_err),
            pm(r.wall_ball_ratio, r.wall_ball_ratio_err),
            r.events_per_second
        );
    }
    let nb = trace.iter().filter(|p| p.kind == K::BallBottom).count();
    let ns = trace.iter().filter(|p| p.kind == K::BallSidewall).count();
    let _ = writeln!(s, "\nσ_x in units of √(g d); MD velocities in the band pooled over phases. Map rows: σ and P(0)σ of v/σ.\n");
    let _ = writeln!(s, "## Figures\n");
    let _ = writeln!(s, "- `fig1.svg`/`.png`: P(v_x/σ_x), (a) linear, (b) log, μ_w = 0.075 and 0; dashed: Rouyer & Menon's a exp(−0.8|c|^1.51) with the unit-variance a.");
    let _ = writeln!(s, "- `fig2.svg`/`.png`: −ln(P/a) against |c| on log-log axes (a stretched exponential has slope α), μ_w = 0, 0.1, 0.2 offset ×1, ×3, ×9; dashed α = 3/2, solid α = 2; dotted: the local-α window 1.0 ≤ ln|c| ≤ 1.6.");
    let _ = writeln!(s, "- `fig3.svg`/`.png`: v_x of one ball (μ_w = 0.4): {nb} bottom collisions (dotted lines), {ns} sidewall collisions (dots); (b) enlarges the bounce with the most sidewall collisions. Data: `fig3_single.csv`.");
    let _ = writeln!(s, "- `fig4.svg`/`.png`: the map model, (a) P(v/σ) log scale offset ×1, ×10, ×100 with the exact distribution as lines, (b) its tails as in Fig. 2.");
    let _ = writeln!(s, "\nMachine-readable: `results.json`, `results.csv`; every run's summary and raw measurement: `md/runs/`, `map/runs/`.");
    s
}
