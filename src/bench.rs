//! `sidewall bench`: speed against error. Runs each scene and the accuracy knobs the engine has
//! (plate root tolerance, TC contact time, position correction), and reports, side by side,
//! collisions per CPU second and simulated seconds per wall second with the error measures:
//! energy-ledger error, most negative gap, plate-root residual, and the standard error of
//! sigma_x and of the local alpha reached per minute of wall time. It also measures the cost of
//! recording (wall time with and without, interleaved) and the cost per collision at larger N
//! (after a warm-up, against N = 130 measured the same way). Timings are measurements on
//! whatever machine runs it; nothing here asserts a speed.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::analysis::MeasureOptions;
use crate::config::{parse_set, ConfigError};
use crate::map::{run_map, MapParams};
use crate::plan::{execute, RunLength, RunPlan};
use crate::record::RecordConfig;
use crate::run::{Observation, Observer, Summary};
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
    /// Largest |gap| at a plate collision (the plate root's residual), d.
    pub plate_residual_d: f64,
    /// Knob rows of the monolayer: whether the setting is on the speed-against-error frontier
    /// (see `mark_frontier`: no other knob row is as fast and as accurate and better in one).
    pub frontier: Option<bool>,
    /// Scaling rows: cost per collision relative to N = 130 measured the same way. Recording
    /// rows: wall time relative to the same run without recording (median of interleaved runs).
    pub cost_ratio: Option<f64>,
    /// Standard error of sigma_x (relative) scaled to one minute of wall time.
    pub sigma_x_rel_err_per_min: Option<f64>,
    /// Standard error of the local alpha scaled to one minute of wall time.
    pub alpha_local_err_per_min: Option<f64>,
    /// Runs the row is the median of (the knob and scaling rows take turns over rounds; the
    /// row shows the run with the median rate).
    pub rounds: usize,
    /// At-scale rows: the process's peak resident memory during the row (its peak is reset
    /// before the row starts; Linux), MB.
    pub peak_rss_mb: Option<f64>,
}

impl BenchRow {
    /// The row as one progress line: case, settings, rate, wall time.
    pub fn progress_line(&self) -> String {
        format!(
            "{:<18} {:<28} {:>10.3e} collisions/s  {:.2} s",
            self.case, self.settings, self.collisions_per_s, self.wall_s
        )
    }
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
    Ok(scene::build(info, &params_with(name, sets)?)?)
}

/// Scene `name`'s parameters with `sets` applied (checked as keys, not built into a scene).
fn params_with(name: &str, sets: &[String]) -> Result<crate::config::Params, BenchError> {
    let info = scene::find(name)?;
    let mut t = toml::Table::new();
    for s in sets {
        let (k, v) = parse_set(s)?;
        t.insert(k, v);
    }
    Ok((info.defaults)().with_overrides(&t)?)
}

/// Notes the wall clock and the collision count at the first observation after the warm-up.
struct Stopwatch {
    warmup_s: f64,
    start: Option<(Instant, u64)>,
}

impl Observer for Stopwatch {
    fn observe(&mut self, obs: &Observation<'_>) {
        if self.start.is_none() && obs.time_s >= self.warmup_s {
            self.start = Some((Instant::now(), obs.stats.total_collisions()));
        }
    }
}

/// One run of `scene_name` for `duration_s`; with `warmup_s > 0` the rate counts only what
/// follows the warm-up (the lattice the scenes start from is far from the steady state).
fn md_row(
    case: &str,
    scene_name: &str,
    sets: &[String],
    duration_s: f64,
    warmup_s: f64,
    measure: bool,
) -> Result<BenchRow, BenchError> {
    let setup = setup_with(scene_name, sets)?;
    let total_cycles = (duration_s * setup.params.frequency).round() as u64;
    let measure = measure.then(|| MeasureOptions::for_run(&setup, total_cycles, 20));
    let plan = RunPlan {
        measure,
        // One observation per cycle for the stopwatch (undriven: one at the warm-up's end).
        frame_rate: match (warmup_s > 0.0, setup.params.frequency > 0.0) {
            (false, _) => 0.0,
            (true, true) => setup.params.frequency,
            (true, false) => 1.0 / warmup_s,
        },
        ..RunPlan::new(setup, RunLength::Seconds(duration_s))
    };
    let mut watch = Stopwatch {
        warmup_s,
        start: None,
    };
    let run = execute(plan, &mut [&mut watch]).map_err(|e| BenchError::Run(e.to_string()))?;
    let summary = run.summary;
    let end = Instant::now();
    if let Some(e) = &summary.error {
        return Err(BenchError::Run(format!("{case}: {e}")));
    }
    let collisions_per_s = match watch.start {
        Some((t0, c0)) if warmup_s > 0.0 => {
            (summary.collisions - c0) as f64 / (end - t0).as_secs_f64()
        }
        _ => summary.events_per_second,
    };
    let per_min = (summary.wall_time_s / 60.0).sqrt();
    let (sx, al) = match run.measurement.map(|m| m.summary()) {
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
        collisions_per_s,
        sim_s_per_wall_s: summary.sim_time_s / summary.wall_time_s,
        ledger_rel_error: summary.energy_ledger_max_rel_error,
        min_gap_d: summary.min_gap_d,
        plate_residual_d: summary.diagnostics.max_plate_residual_d,
        frontier: None,
        cost_ratio: None,
        sigma_x_rel_err_per_min: sx,
        alpha_local_err_per_min: al,
        rounds: 1,
        peak_rss_mb: None,
    })
}

/// One monolayer run of `duration_s`, recording every collision and `frame_rate` frames per
/// simulated second to `out` (or nothing): the wall time including closing the file, and the
/// summary.
fn timed_recording(
    duration_s: f64,
    out: Option<&PathBuf>,
    frame_rate: f64,
) -> Result<(f64, Summary), BenchError> {
    let setup = setup_with("monolayer", &[])?;
    let err = |e: &dyn std::fmt::Display| BenchError::Run(format!("recording bench: {e}"));
    let started = Instant::now();
    let plan = RunPlan {
        record: out.map(|p| RecordConfig {
            out: Some(p.clone()),
            frame_rate,
            ..RecordConfig::default()
        }),
        ..RunPlan::new(setup, RunLength::Seconds(duration_s))
    };
    let run = execute(plan, &mut []).map_err(|e| err(&e))?;
    if let Some(Err(e)) = run.recording {
        return Err(err(&e));
    }
    Ok((started.elapsed().as_secs_f64(), run.summary))
}

/// Rounds of the scaling rows.
const SCALING_ROUNDS: usize = 3;

/// Rounds of the knob rows.
const KNOB_ROUNDS: usize = 3;

/// The run with the median rate of `runs` (the lower middle one for an even count), with the
/// number of runs.
fn median_run(runs: &[BenchRow]) -> BenchRow {
    let mut sorted: Vec<&BenchRow> = runs.iter().collect();
    sorted.sort_by(|a, b| a.collisions_per_s.total_cmp(&b.collisions_per_s));
    let mut row = sorted[(sorted.len() - 1) / 2].clone();
    row.rounds = runs.len();
    row
}

/// [`median_run`] with the given cost ratio and the number of rounds in its settings.
fn median_row(runs: &[BenchRow], cost_ratio: f64) -> BenchRow {
    let mut row = median_run(runs);
    row.cost_ratio = Some(cost_ratio);
    if runs.len() > 1 {
        row.settings = format!("{}; median of {} rounds", row.settings, runs.len());
    }
    row
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Recording cost: `pairs` interleaved runs with and without recording, medians.
fn recording_row(duration_s: f64, pairs: usize) -> Result<BenchRow, BenchError> {
    let path = std::env::temp_dir().join(format!("sidewall-bench-{}.rrd", std::process::id()));
    let (mut off, mut on) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..pairs {
        off.push(timed_recording(duration_s, None, 0.0)?.0);
        // Each run writes a new file, as `sidewall run` does by default: truncating the last
        // run's (tens of MB in the page cache) is not part of recording.
        let _ = std::fs::remove_file(&path);
        let (t, s) = timed_recording(duration_s, Some(&path), 1000.0)?;
        on.push(t);
        last = Some(s);
    }
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    // The file is only a by-product of the measurement.
    let _ = std::fs::remove_file(&path);
    let s = last.ok_or_else(|| BenchError::Run("no recording runs".into()))?;
    let (off, on) = (median(off), median(on));
    Ok(BenchRow {
        case: "monolayer, recording".into(),
        settings: format!(
            "{} cycles, 1000 frames/s, every collision; {:.1} MB per sim s; median of {pairs} pairs, {off:.2} s off",
            s.cycles,
            bytes as f64 / 1e6 / s.sim_time_s
        ),
        collisions: s.collisions,
        wall_s: on,
        collisions_per_s: s.collisions as f64 / on,
        sim_s_per_wall_s: s.sim_time_s / on,
        ledger_rel_error: s.energy_ledger_max_rel_error,
        min_gap_d: s.min_gap_d,
        plate_residual_d: s.diagnostics.max_plate_residual_d,
        frontier: None,
        cost_ratio: Some(on / off),
        sigma_x_rel_err_per_min: None,
        alpha_local_err_per_min: None,
        rounds: pairs,
        peak_rss_mb: None,
    })
}

/// Errors below this (d for gaps, relative for the ledger) are round-off, all alike.
const ERROR_FLOOR: f64 = 1e-12;
/// Speeds within this fraction of each other are alike (run-to-run noise on a shared machine).
const SPEED_NOISE: f64 = 0.05;

/// Mark which of `rows` (the monolayer's knob rows) are on the speed-against-error frontier.
/// Speed is simulated time per wall second (a knob that changes the number of collisions, such
/// as a longer TC window, is not faster for doing more of them); the errors are the geometric
/// one (the larger of |min gap| and the plate residual) and the ledger's, both floored at
/// round-off. A row is off the frontier if another is as fast (within the noise) and no less
/// accurate, and either clearly faster or more accurate.
fn mark_frontier(rows: &mut [BenchRow]) {
    let geometric = |r: &BenchRow| r.min_gap_d.abs().max(r.plate_residual_d).max(ERROR_FLOOR);
    let ledger = |r: &BenchRow| r.ledger_rel_error.max(ERROR_FLOOR);
    let flags: Vec<bool> = rows
        .iter()
        .map(|r| {
            !rows.iter().any(|o| {
                let as_fast = o.sim_s_per_wall_s >= (1.0 - SPEED_NOISE) * r.sim_s_per_wall_s;
                let faster = o.sim_s_per_wall_s > (1.0 + SPEED_NOISE) * r.sim_s_per_wall_s;
                let no_less_accurate = geometric(o) <= geometric(r) && ledger(o) <= ledger(r);
                let more_accurate = geometric(o) < geometric(r) || ledger(o) < ledger(r);
                as_fast && no_less_accurate && (faster || more_accurate)
            })
        })
        .collect();
    for (r, f) in rows.iter_mut().zip(flags) {
        r.frontier = Some(f);
    }
}

/// Run the benchmark table. `quick` shortens every run (for smoke tests). `progress` sees
/// every run as it ends.
pub fn bench(
    quick: bool,
    mut progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    let scale = if quick { 0.1 } else { 1.0 };
    // One untimed run first: the first run in a process was 10-20 % slower than the same run
    // after it (page faults, caches, clock ramp-up), which made the first row look worse.
    md_row("warm-up", "monolayer", &[], 4.0 * scale, 0.0, false)?;
    let mut rows = knob_rows(quick, scale, &mut progress)?;
    rows.extend(scene_rows(scale, &mut progress)?);
    rows.extend(scaling_rows(quick, scale, &mut progress)?);
    let map = map_row(quick)?;
    progress(&map);
    rows.push(map);
    rows.extend(bench_at_scale(quick, &mut progress)?);
    Ok(rows)
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

/// The monolayer for 2000 cycles with one accuracy or speed knob changed each, marked on the
/// speed-against-error frontier. The knobs take turns over rounds, and each row is its median
/// run: the speed of these shared machines drifts by 20-30 % within a minute, which with one run
/// each made a row's rate depend on when it ran (the first rows of a run were the slowest).
/// Each round starts one knob further on, so that no knob always runs first or after the same
/// one.
fn knob_rows(
    quick: bool,
    scale: f64,
    progress: &mut impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    let mono = 40.0 * scale;
    let knobs = [
        strings(&[]),
        strings(&["plate_root_tol=1e-10"]),
        strings(&["plate_root_tol=1e-7"]),
        strings(&["tc=1e-3"]),
        strings(&["tc=1e-4"]),
        strings(&["position_correction=false"]),
        strings(&["cell_factor=1.5"]),
        strings(&["plate_prefilter=false"]),
        strings(&["plate_band_entry=false", "plate_prefilter=false"]),
    ];
    let knob_rounds = if quick { 1 } else { KNOB_ROUNDS };
    let mut knob_runs: Vec<Vec<BenchRow>> = vec![Vec::new(); knobs.len()];
    for round in 0..knob_rounds {
        for k in (0..knobs.len()).map(|k| (k + round) % knobs.len()) {
            let r = md_row("monolayer", "monolayer", &knobs[k], mono, 0.0, true)?;
            progress(&r);
            knob_runs[k].push(r);
        }
    }
    let mut rows: Vec<BenchRow> = knob_runs.iter().map(|runs| median_run(runs)).collect();
    mark_frontier(&mut rows);
    Ok(rows)
}

/// The other scenes, one run each, and the cost of recording the monolayer.
fn scene_rows(
    scale: f64,
    progress: &mut impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    let mut rows = Vec::new();
    let mut push = |r: BenchRow| {
        progress(&r);
        rows.push(r);
    };
    push(md_row("single", "single", &[], 20.0 * scale, 0.0, false)?);
    let plate = strings(&["gamma=2.5"]);
    push(md_row("plate", "plate", &plate, 20.0 * scale, 0.0, false)?);
    let cooling = strings(&["n=10000"]);
    push(md_row(
        "cooling",
        "cooling",
        &cooling,
        2.0 * scale,
        0.0,
        false,
    )?);
    // The monolayer's default run length (1000 cycles): start-up and closing the file are a
    // fixed cost that a shorter run would overweight.
    push(recording_row(20.0 * scale.sqrt(), 5)?);
    Ok(rows)
}

/// Scaling of the monolayer: same density and drive, wider box; about 2e6 collisions (1e6 for
/// N = 6e4) after a warm-up of 25 cycles from the starting lattice, timed the same way at every
/// N. The sizes take turns over three rounds, and each ratio is the median of the ratios within
/// a round: one pair of runs swung by 30 % with the load of a shared machine.
fn scaling_rows(
    quick: bool,
    scale: f64,
    progress: &mut impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    let warmup = 0.5 * scale;
    let sizes = [130usize, 1300, 10_000, 60_000];
    let rounds = if quick { 1 } else { SCALING_ROUNDS };
    let mut runs: Vec<Vec<BenchRow>> = vec![Vec::new(); sizes.len()];
    for _ in 0..rounds {
        for (k, &n) in sizes.iter().enumerate() {
            let width = (48.0 * n as f64 / 130.0).round();
            let sets = vec![format!("n={n}"), format!("box_width={width}")];
            let target = if n == 60_000 { 1e6 } else { 2e6 };
            // The monolayer makes ~195 collisions per ball per simulated second.
            let measure_s = (target * scale / (195.0 * n as f64)).max(0.04);
            let r = md_row(
                &format!("monolayer N={n}"),
                "monolayer",
                &sets,
                warmup + measure_s,
                warmup,
                false,
            )?;
            // Each run is reported as it ends (the rounds take about 40 s).
            progress(&r);
            runs[k].push(r);
        }
    }
    Ok((0..sizes.len())
        .map(|k| {
            let ratios = (0..rounds)
                .map(|r| runs[0][r].collisions_per_s / runs[k][r].collisions_per_s)
                .collect();
            median_row(&runs[k], median(ratios))
        })
        .collect())
}

/// The map model on all cores, with the error bars a minute buys.
fn map_row(quick: bool) -> Result<BenchRow, BenchError> {
    let iterations = if quick { 100_000_000 } else { 1_000_000_000 };
    let started = Instant::now();
    let r = run_map(&MapParams {
        iterations,
        ..MapParams::default()
    })
    .map_err(|e| BenchError::Run(e.to_string()))?;
    let wall = started.elapsed().as_secs_f64();
    let m = crate::map::summary(&r).map_err(|e| BenchError::Run(e.to_string()))?;
    let per_min = (wall / 60.0).sqrt();
    Ok(BenchRow {
        case: "map".into(),
        settings: format!("iterations={iterations} (all cores)"),
        collisions: iterations,
        wall_s: wall,
        collisions_per_s: iterations as f64 / wall,
        sim_s_per_wall_s: f64::NAN,
        ledger_rel_error: f64::NAN,
        min_gap_d: f64::NAN,
        plate_residual_d: f64::NAN,
        frontier: None,
        cost_ratio: None,
        sigma_x_rel_err_per_min: m.sigma_x_err.map(|e| e / m.sigma_x * per_min),
        alpha_local_err_per_min: m.alpha_local_err.map(|e| e * per_min),
        rounds: 1,
        peak_rss_mb: None,
    })
}

/// The dense 3D rows: the 1998 layer (panel h, the same depth, boxes scaled with N) at
/// N = 2000, 15 000 and 60 000 from a fresh start, timed after 2 cycles over the next 2, and
/// the cooling box at packing 0.45, e = 0.7 at N = 8000, 60 000 and 10^6, timed after 5 ms over
/// the next 15 ms; each with its cost per collision against the smallest N of its kind and its
/// peak memory. One run each (they take minutes). `quick`: the smallest of each, shorter.
pub fn bench_at_scale(
    quick: bool,
    progress: &mut impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    let layer: &[usize] = if quick {
        &[2000]
    } else {
        &[2000, 15_000, 60_000]
    };
    let cooling: &[usize] = if quick {
        &[8000]
    } else {
        &[8000, 60_000, 1_000_000]
    };
    let (warm_cycles, cycles) = if quick { (1.0, 1.0) } else { (2.0, 2.0) };
    let (warm_s, cool_s) = if quick {
        (0.002, 0.004)
    } else {
        (0.005, 0.015)
    };
    let mut rows = Vec::new();
    let mut family = |rows: &mut Vec<BenchRow>, runs: Vec<BenchRow>| {
        let base = runs[0].collisions_per_s;
        for mut r in runs {
            r.cost_ratio = Some(base / r.collisions_per_s);
            progress(&r);
            rows.push(r);
        }
    };
    let mut runs = Vec::new();
    for &n in layer {
        // The panel's depth, 6 spheres per d^2 in a 100 d square at N = 60 000.
        let width = 100.0 * (n as f64 / 60_000.0).sqrt();
        let sets = vec![
            "case=\"h\"".to_string(),
            format!("n={n}"),
            format!("box_width={width}"),
        ];
        // The drive's frequency, to give the run in cycles (the panel sets it from f*).
        let f = params_with("layer", &sets)?.frequency;
        let row = with_peak_rss(|| {
            md_row(
                &format!("layer h N={n}"),
                "layer",
                &sets,
                (warm_cycles + cycles) / f,
                warm_cycles / f,
                false,
            )
        })?;
        runs.push(row);
    }
    family(&mut rows, runs);
    let mut runs = Vec::new();
    for &n in cooling {
        let sets = vec![
            format!("n={n}"),
            "packing_fraction=0.45".to_string(),
            "restitution=0.7".to_string(),
        ];
        let name = format!("cooling 0.45 N={n}");
        let row =
            with_peak_rss(|| md_row(&name, "cooling", &sets, warm_s + cool_s, warm_s, false))?;
        runs.push(row);
    }
    family(&mut rows, runs);
    Ok(rows)
}

/// `f`'s row with the peak resident memory it reached: the process's peak is reset first
/// (`/proc/self/clear_refs`), then read (`VmHWM`). Linux only; elsewhere no figure.
fn with_peak_rss(f: impl FnOnce() -> Result<BenchRow, BenchError>) -> Result<BenchRow, BenchError> {
    let reset = std::fs::write("/proc/self/clear_refs", "5").is_ok();
    let mut row = f()?;
    row.peak_rss_mb = reset
        .then(|| std::fs::read_to_string("/proc/self/status").ok())
        .flatten()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
            let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kb / 1024.0)
        });
    Ok(row)
}

/// The table as Markdown.
pub fn to_markdown(rows: &[BenchRow]) -> String {
    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2e}"));
    let num = |v: f64, text: String| if v.is_finite() { text } else { "-".into() };
    let mut out = String::from(
        "| case | settings | collisions | wall s | collisions/s | cost ratio | sim s / wall s | ledger error | min gap (d) | plate residual (d) | frontier | sigma_x rel. err. / min | alpha_local err. / min | peak RSS (MB) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.3e} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.case,
            if r.settings.is_empty() {
                "paper"
            } else {
                &r.settings
            },
            r.collisions,
            r.wall_s,
            r.collisions_per_s,
            r.cost_ratio.map_or("-".into(), |c| format!("{c:.2}")),
            num(r.sim_s_per_wall_s, format!("{:.1}", r.sim_s_per_wall_s)),
            num(r.ledger_rel_error, format!("{:.1e}", r.ledger_rel_error)),
            num(r.min_gap_d, format!("{:.1e}", r.min_gap_d)),
            num(r.plate_residual_d, format!("{:.1e}", r.plate_residual_d)),
            match r.frontier {
                Some(true) => "yes",
                Some(false) => "no",
                None => "-",
            },
            f(r.sigma_x_rel_err_per_min),
            f(r.alpha_local_err_per_min),
            r.peak_rss_mb.map_or("-".into(), |m| format!("{m:.0}")),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(rate: f64, collisions: u64) -> BenchRow {
        BenchRow {
            case: "monolayer".into(),
            settings: "tc=1e-4".into(),
            collisions,
            wall_s: 1.0,
            collisions_per_s: rate,
            sim_s_per_wall_s: rate / 1e4,
            ledger_rel_error: 0.0,
            min_gap_d: 0.0,
            plate_residual_d: 0.0,
            frontier: None,
            cost_ratio: None,
            sigma_x_rel_err_per_min: None,
            alpha_local_err_per_min: None,
            rounds: 1,
            peak_rss_mb: None,
        }
    }

    /// A row of several rounds is the whole run with the median rate (the lower middle one for
    /// an even count), its settings unchanged; the scaling rows add their ratio and say so.
    #[test]
    fn median_rows_are_whole_runs() {
        let runs = [row(3e5, 3), row(1e5, 1), row(2e5, 2)];
        let m = median_run(&runs);
        assert_eq!((m.collisions, m.rounds), (2, 3));
        assert_eq!(m.settings, "tc=1e-4");
        assert_eq!(median_run(&runs[..2]).collisions, 1);
        let s = median_row(&runs, 1.5);
        assert_eq!((s.collisions, s.cost_ratio), (2, Some(1.5)));
        assert_eq!(s.settings, "tc=1e-4; median of 3 rounds");
    }

    /// The frontier by hand: a row as fast and more accurate than another pushes it off, as
    /// does one clearly faster and as accurate; a faster but less accurate row stays on beside
    /// a slower accurate one; speeds within the noise count as alike.
    #[test]
    fn frontier_rows_are_those_no_other_row_beats() {
        let knob = |sim_s_per_wall_s: f64, gap: f64, ledger: f64| BenchRow {
            sim_s_per_wall_s,
            min_gap_d: -gap,
            ledger_rel_error: ledger,
            ..row(1e6, 1)
        };
        let mut rows = [
            knob(1.00, 1e-9, 1e-10), // accurate and slow: on
            knob(1.02, 1e-6, 1e-10), // as fast as the first (noise), less accurate: off
            knob(2.00, 1e-6, 1e-10), // twice as fast, less accurate: on
            knob(2.00, 1e-6, 1e-8),  // as fast as the third, worse ledger: off
            knob(1.50, 1e-5, 1e-10), // slower than the third and less accurate: off
            knob(0.50, 1e-13, 0.0),  // slowest, accurate to round-off: on
        ];
        mark_frontier(&mut rows);
        let on: Vec<bool> = rows.iter().map(|r| r.frontier.unwrap_or(false)).collect();
        assert_eq!(on, [true, false, true, false, false, true]);
    }
}
