//! `sidewall bench`: speed against error. Runs each scene and the accuracy knobs the engine has
//! (plate root tolerance, TC contact time, position correction), and reports, side by side,
//! collisions per CPU second and simulated seconds per wall second with the error measures:
//! energy-ledger error, most negative gap, and the standard error of sigma_x and of the local
//! alpha reached per minute of wall time. Timings are measurements on whatever machine runs it;
//! nothing here asserts a speed.

use std::time::Instant;

use serde::Serialize;

use crate::analysis::map::{run_map, MapParams};
use crate::analysis::measure::{MeasureOptions, Measurement};
use crate::config::{parse_set, ConfigError};
use crate::run::{run, Observer, RunOptions};
use crate::scene;

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub case: String,
    pub settings: String,
    pub collisions: u64,
    pub wall_s: f64,
    /// Collisions (ball-ball + ball-wall + ball-plate; cell crossings not counted) per second of
    /// process CPU time on the simulation thread (= wall time: the run is single-threaded).
    pub collisions_per_s: f64,
    pub sim_s_per_wall_s: f64,
    pub ledger_rel_error: f64,
    pub min_gap_d: f64,
    /// Standard error of sigma_x (relative) scaled to one minute of wall time.
    pub sigma_x_rel_err_per_min: Option<f64>,
    /// Standard error of the local alpha scaled to one minute of wall time.
    pub alpha_local_err_per_min: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{0}")]
    Run(String),
}

fn setup_with(name: &str, sets: &[String]) -> Result<scene::Setup, BenchError> {
    let info = scene::find(name)?;
    let mut t = toml::Table::new();
    for s in sets {
        let (k, v) = parse_set(s)?;
        t.insert(k, v);
    }
    Ok(scene::build(info, &(info.defaults)().with_overrides(&t)?)?)
}

fn md_row(
    case: &str,
    scene_name: &str,
    sets: &[String],
    duration_s: f64,
    measure: bool,
) -> Result<BenchRow, BenchError> {
    let setup = setup_with(scene_name, sets)?;
    let opts = RunOptions {
        samples: measure,
        ..RunOptions::new(duration_s)
    };
    let total_cycles = (duration_s * setup.params.frequency).round() as u64;
    let mut m = if measure {
        Some(
            Measurement::new(&setup, &MeasureOptions::for_run(&setup, total_cycles, 20))
                .map_err(|e| BenchError::Run(e.to_string()))?,
        )
    } else {
        None
    };
    let mut observers: Vec<&mut dyn Observer> = Vec::new();
    if let Some(m) = m.as_mut() {
        observers.push(m);
    }
    let summary = run(&setup, &opts, &mut observers).map_err(|e| BenchError::Run(e.to_string()))?;
    if let Some(e) = &summary.error {
        return Err(BenchError::Run(format!("{case}: {e}")));
    }
    let per_min = (summary.wall_time_s / 60.0).sqrt();
    let (sx, al) = match m.map(|m| m.into_result().summary()) {
        Some(Ok(s)) => (
            s.sigma_x_err.map(|e| e / s.sigma_x * per_min),
            s.alpha_local_err.map(|e| e * per_min),
        ),
        _ => (None, None),
    };
    Ok(BenchRow {
        case: case.to_string(),
        settings: sets.join(" "),
        collisions: summary.collisions,
        wall_s: summary.wall_time_s,
        collisions_per_s: summary.events_per_second,
        sim_s_per_wall_s: summary.sim_time_s / summary.wall_time_s,
        ledger_rel_error: summary.energy_ledger_max_rel_error,
        min_gap_d: summary.min_gap_d,
        sigma_x_rel_err_per_min: sx,
        alpha_local_err_per_min: al,
    })
}

/// Run the benchmark table. `quick` shortens every run (for smoke tests).
pub fn bench(
    quick: bool,
    mut progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    let scale = if quick { 0.1 } else { 1.0 };
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let mut rows = Vec::new();
    let mut push = |r: BenchRow, rows: &mut Vec<BenchRow>| {
        progress(&r);
        rows.push(r);
    };
    let mono = 40.0 * scale; // 2000 cycles
    for (case, sets) in [
        ("monolayer", s(&[])),
        ("monolayer", s(&["plate_root_tol=1e-10"])),
        ("monolayer", s(&["plate_root_tol=1e-7"])),
        ("monolayer", s(&["tc=1e-3"])),
        ("monolayer", s(&["tc=1e-4"])),
        ("monolayer", s(&["position_correction=false"])),
        ("monolayer", s(&["cell_factor=1.5"])),
    ] {
        push(md_row(case, "monolayer", &sets, mono, true)?, &mut rows);
    }
    push(
        md_row("single", "single", &[], 20.0 * scale, false)?,
        &mut rows,
    );
    push(
        md_row("plate", "plate", &s(&["gamma=2.5"]), 20.0 * scale, false)?,
        &mut rows,
    );
    push(
        md_row("cooling", "cooling", &s(&["n=10000"]), 2.0 * scale, false)?,
        &mut rows,
    );
    // Scaling: same density and drive, wider box.
    for n in [1300usize, 10_000] {
        let width = (48.0 * n as f64 / 130.0).round();
        let sets = vec![format!("n={n}"), format!("box_width={width}")];
        push(
            md_row(
                &format!("monolayer N={n}"),
                "monolayer",
                &sets,
                mono * 130.0 / n as f64 * 2.0,
                false,
            )?,
            &mut rows,
        );
    }
    // The map model.
    let iterations = if quick { 100_000_000 } else { 1_000_000_000 };
    let started = Instant::now();
    let r = run_map(&MapParams {
        iterations,
        ..MapParams::default()
    })
    .map_err(|e| BenchError::Run(e.to_string()))?;
    let wall = started.elapsed().as_secs_f64();
    let m = r.summary().map_err(|e| BenchError::Run(e.to_string()))?;
    let per_min = (wall / 60.0).sqrt();
    push(
        BenchRow {
            case: "map".into(),
            settings: format!("iterations={iterations} (all cores)"),
            collisions: iterations,
            wall_s: wall,
            collisions_per_s: iterations as f64 / wall,
            sim_s_per_wall_s: f64::NAN,
            ledger_rel_error: f64::NAN,
            min_gap_d: f64::NAN,
            sigma_x_rel_err_per_min: m.sigma_x_err.map(|e| e / m.sigma_x * per_min),
            alpha_local_err_per_min: m.alpha_local_err.map(|e| e * per_min),
        },
        &mut rows,
    );
    Ok(rows)
}

/// The table as Markdown.
pub fn to_markdown(rows: &[BenchRow]) -> String {
    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2e}"));
    let mut out = String::from(
        "| case | settings | collisions | wall s | collisions/s | sim s / wall s | ledger error | min gap (d) | sigma_x rel. err. / min | alpha_local err. / min |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.3e} | {:.1} | {:.1e} | {:.1e} | {} | {} |\n",
            r.case,
            if r.settings.is_empty() {
                "paper"
            } else {
                &r.settings
            },
            r.collisions,
            r.wall_s,
            r.collisions_per_s,
            r.sim_s_per_wall_s,
            r.ledger_rel_error,
            r.min_gap_d,
            f(r.sigma_x_rel_err_per_min),
            f(r.alpha_local_err_per_min)
        ));
    }
    out
}
