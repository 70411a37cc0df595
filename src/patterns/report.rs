//! The report of a `sidewall patterns` directory: `report.md` (each case beside its published
//! panel), `montage.png` (the cases' surfaces laid out like Fig. 1), `settling.png` (their
//! patterns over the cycles before the window) and `manifest.json` (the benchmark's submission
//! manifest, `challenge/schema/submission.schema.json`, for the cases done). Written from the files of the cases, so that a directory filled by several calls, or
//! by the tasks of a cluster array, gets one report.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::json;

use super::paper::{panels, reference_rate};
use super::{montage, settling, CaseDir, CaseRecord, Panels};
use crate::config::LayerCase;
use crate::output::write_atomic;
use crate::trajectory;

/// Write `report.md`, `montage.png`, `settling.png` and `manifest.json` into `out` from the
/// cases done there.
pub fn write_report(out: &Path) -> Result<(), String> {
    let cases: Vec<(CaseRecord, Option<Panels>)> = LayerCase::ALL
        .iter()
        .filter_map(|&c| {
            let dir = CaseDir::new(out, c);
            let rec = dir.finished()?;
            let panels = std::fs::read_to_string(dir.panels())
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok());
            Some((rec, panels))
        })
        .collect();
    let pending: Vec<Pending> = LayerCase::ALL
        .iter()
        .filter(|c| !cases.iter().any(|(r, _)| r.case == **c))
        .map(|&case| {
            let dir = CaseDir::new(out, case);
            let checkpoint = dir.checkpoint().is_file().then(|| dir.checkpoint());
            let state = match (&checkpoint, dir.progress()) {
                (Some(_), Some((cycle, end))) => format!("in progress, cycle {cycle} of {end}"),
                (Some(_), None) => "in progress".to_string(),
                (None, _) => "not started".to_string(),
            };
            Pending {
                case,
                state,
                checkpoint,
            }
        })
        .collect();
    let totals: Vec<(LayerCase, Result<[i64; 3], String>)> = cases
        .iter()
        .map(|(r, _)| {
            let path = CaseDir::new(out, r.case).trajectory();
            (
                r.case,
                trajectory::read_collision_totals(&path).map_err(|e| e.to_string()),
            )
        })
        .collect();
    write_atomic(&out.join("report.md"), &markdown(&cases, &totals, &pending))
        .map_err(|e| e.to_string())?;
    write_atomic(
        &out.join("manifest.json"),
        &serde_json::to_string_pretty(&manifest(&cases)).map_err(|e| e.to_string())?,
    )
    .map_err(|e| e.to_string())?;
    montage::write(&out.join("montage.png"), &cases, &pending)?;
    let records: Vec<&CaseRecord> = cases.iter().map(|(r, _)| r).collect();
    settling::write(&out.join("settling.png"), &records)
}

/// A case not done: what it is at ("in progress, cycle 129 of 304", "not started") and its
/// checkpoint, if it has one.
pub(super) struct Pending {
    pub case: LayerCase,
    pub state: String,
    pub checkpoint: Option<PathBuf>,
}

/// report.md: what the pattern runs measure and how, the table of the cases, the correlations,
/// what is pending (most of its lines are the text that explains the table).
fn markdown(
    cases: &[(CaseRecord, Option<Panels>)],
    totals: &[(LayerCase, Result<[i64; 3], String>)],
    pending: &[Pending],
) -> String {
    let mut s = String::from(
        "# The 1998 layer: Bizon et al., PRL 80, 57 (1998), Fig. 1\n\n\
         Each case ran from a fresh start to its settled cycle and through its export cycles \
         (`sidewall patterns`; docs/physics.md §9). The pattern is measured as the benchmark \
         cbizon/granular_benchmark measures it (`harness/METRICS.md`): the top surface on a grid \
         of cells of about one diameter, smoothed (Gaussian, 2 cells), its contrast (d), the \
         wavelength of the strongest radial Fourier shell and the orders Q2, Q4, Q6 in that \
         shell, here at the window's clearest phase (largest mean contrast) averaged over the \
         window's cycles. The temporal period is the shortest lag (1, 2 or 4 cycles) at which \
         the fields at the same phase correlate at least 0.5; the class is flat without one, \
         else stripes if Q2 >= 0.5, else squares or hexagons by the larger of Q4 and Q6. The \
         paper's values are the benchmark's measurements of the published panels \
         (`reference/manifests/figure1-paper.json`); their contrast is of grey levels, not a \
         height.\n\n",
    );
    s.push_str(&case_table(cases));
    s.push_str(&correlations(cases));
    s.push_str(&collision_rates(cases, totals));
    s.push_str(&settling_lines(cases));
    if !pending.is_empty() {
        let lines: Vec<String> = pending
            .iter()
            .map(|p| match &p.checkpoint {
                Some(path) => format!("{} ({}: {})", p.case, p.state, path.display()),
                None => format!("{} ({})", p.case, p.state),
            })
            .collect();
        let _ = writeln!(s, "\nNot done yet: {}.", lines.join(", "));
    }
    s.push_str(
        "\n`montage.png` shows each case's smoothed surface at its clearest phase (case cd: two \
         consecutive cycles, the paper's c and d), laid out as Fig. 1: a, b, c, d on the left, \
         e, f, g, h on the right; each panel's colours run from its mean - 2.5 sd to mean + 2.5 sd.\n",
    );
    s
}

/// One row per case (ours) and per panel of the paper that shows it.
fn case_table(cases: &[(CaseRecord, Option<Panels>)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| case | Gamma | f* | N | cycles | collisions | wall time | min gap (d) | ledger error | \
         contrast (d) | wavelength (d) | Q2 | Q4 | Q6 | period | class |"
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (rec, _) in cases {
        let p = &rec.summary.parameters;
        let info = rec.case.info();
        let ours = rec.patterns();
        let (metrics, period, class) = match &ours {
            Some(x) => (
                format!(
                    "{:.3} | {:.1} | {:.2} | {:.2} | {:.2}",
                    x.clearest.contrast,
                    x.clearest.wavelength,
                    x.clearest.q2,
                    x.clearest.q4,
                    x.clearest.q6
                ),
                x.temporal_period
                    .map_or("none".into(), |t| format!("f/{t}")),
                x.class.name().to_string(),
            ),
            None => ("| | | |".into(), String::new(), "no window".into()),
        };
        let _ = writeln!(
            s,
            "| {} ours | {} | {} | {} | {} | {:.3e} | {:.0} s | {:.1e} | {:.1e} | {metrics} | {period} | {class} |",
            rec.case,
            p.gamma,
            p.f_star.unwrap_or(0.0),
            p.n,
            rec.summary.cycles,
            rec.summary.collisions as f64,
            rec.wall_time_total_s,
            rec.summary.min_gap_d,
            rec.summary.energy_ledger_max_rel_error,
        );
        for panel in panels(rec.case) {
            let _ = writeln!(
                s,
                "| {} paper ({}) | {} | {} | 60000 | | | | | | ({:.3}) | {:.1} | {:.2} | {:.2} | {:.2} | f/{} | {} |",
                rec.case,
                panel.panel,
                info.gamma,
                info.f_star,
                panel.contrast,
                panel.wavelength,
                panel.q2,
                panel.q4,
                panel.q6,
                info.temporal_period,
                info.pattern
            );
        }
    }
    s
}

/// Per case, the temporal correlations of its fields and its window.
fn correlations(cases: &[(CaseRecord, Option<Panels>)]) -> String {
    let mut s = String::new();
    s.push_str(
        "\nPer case, the temporal correlations of the fields (lag: mean correlation, pairs):\n\n",
    );
    for (rec, _) in cases {
        if let Some(x) = rec.patterns() {
            let lags: Vec<String> = x
                .correlations
                .iter()
                .map(|c| format!("{}: {:.2} ({})", c.lag, c.correlation, c.pairs))
                .collect();
            let _ = writeln!(
                s,
                "- {}: {}; clearest phase {} of {}; window cycles {} to {}, {} frames; collisions per ball and cycle {:.1}{}",
                rec.case,
                lags.join(", "),
                x.clearest.phase,
                x.phases,
                x.window_first_cycle,
                x.window_first_cycle + x.window_cycles,
                x.window_frames,
                rec.summary.collisions as f64
                    / (rec.summary.parameters.n as f64 * rec.summary.cycles.value().max(1.0)),
                cpu_time(rec)
            );
        }
    }
    s
}

/// Per case, its collisions per period over the window beside the 1998 code's reference run.
fn collision_rates(
    cases: &[(CaseRecord, Option<Panels>)],
    totals: &[(LayerCase, Result<[i64; 3], String>)],
) -> String {
    if cases.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\nCollisions per period over the window, 2 N_bb + N_wall + N_bottom (the trajectory's \
         `collision_counts`), beside the 1998 code's reference run: the rate its log ends with \
         (cbizon/granular_benchmark, `reference/generated-300/CASE/run.log`; the sum of the \
         balls' counters, which count a ball-ball collision for both balls), over the run's \
         last leg, at N = 60000:\n\n",
    );
    for (rec, _) in cases {
        let Some((_, total)) = totals.iter().find(|(c, _)| *c == rec.case) else {
            continue;
        };
        let line = match total {
            Ok([bb, wall, bottom]) => {
                let periods = rec.export_cycles.max(1) as f64;
                let ours = (2 * bb + wall + bottom) as f64 / periods;
                let theirs = match reference_rate(rec.case) {
                    Some(r) if rec.summary.parameters.n == 60000 => format!(
                        "; the 1998 code {:.3} M over cycles {}-{}: {:+.1} %",
                        r.per_period / 1e6,
                        r.cycles.0,
                        r.cycles.1,
                        100.0 * (ours / r.per_period - 1.0)
                    ),
                    Some(_) => "; not compared: the reference is of N = 60000".to_string(),
                    None => "; the 1998 code has no reference run of this case (it aborts)".into(),
                };
                format!(
                    "{:.3} M over cycles {} to {} (per period: ball-ball {:.3} M, walls and lid \
                     {:.3} M, bottom {:.3} M){theirs}",
                    ours / 1e6,
                    rec.settled_cycle,
                    rec.settled_cycle + rec.export_cycles,
                    *bb as f64 / periods / 1e6,
                    *wall as f64 / periods / 1e6,
                    *bottom as f64 / periods / 1e6,
                )
            }
            Err(e) => format!("the trajectory's counts could not be read: {e}"),
        };
        let _ = writeln!(s, "- {}: {line}", rec.case);
    }
    s
}

/// The simulation thread's CPU time of a case and its collisions per CPU second, when measured.
fn cpu_time(rec: &CaseRecord) -> String {
    match rec.cpu_time {
        Some(t) if t.complete => format!(
            "; CPU time {:.0} s, {:.3e} collisions per CPU second",
            t.seconds,
            rec.summary.collisions as f64 / t.seconds.max(1e-9)
        ),
        Some(t) => format!(
            "; CPU time at least {:.0} s (a call by an older version did not measure it)",
            t.seconds
        ),
        None => String::new(),
    }
}

/// Per case, the last two blocks of cycles before the window (settling.rs).
fn settling_lines(cases: &[(CaseRecord, Option<Panels>)]) -> String {
    let lines: Vec<String> = cases
        .iter()
        .filter_map(|(rec, _)| settling::line(rec))
        .collect();
    if lines.is_empty() {
        return String::new();
    }
    format!(
        "\nSettling: per case, the mean ± standard deviation over cycles at phase 0, in the last \
         two blocks of {} cycles before the window (half the cycles each if there are fewer); a \
         pattern that still drifts between them by more than it scatters within them had not \
         settled. `settling.png` shows every cycle.\n\n{}\n",
        settling::BLOCK_CYCLES,
        lines.join("\n")
    )
}

/// The benchmark's submission manifest for the cases done. Its schema fixes the language at
/// `python` (the challenge's); this implementation says what it is.
fn manifest(cases: &[(CaseRecord, Option<Panels>)]) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    for (rec, _) in cases {
        let p = &rec.summary.parameters;
        let dir = rec.case.name();
        map.insert(
            dir.to_string(),
            json!({
                "checkpoint": format!("{dir}/checkpoint.toml"),
                "trajectory": format!("{dir}/trajectory.npz"),
                "particle_count": p.n,
                "box_width": p.box_width,
                "box_height": p.box_height,
                "seed": p.seed,
                "settled_cycle": rec.settled_cycle,
            }),
        );
    }
    json!({
        "schema_version": "1.0",
        "implementation": {
            "language": "rust",
            "description": format!(
                "sidewall {}: event-driven hard spheres (Walton's model), docs/physics.md §9",
                env!("CARGO_PKG_VERSION")
            ),
        },
        "cases": map,
    })
}
