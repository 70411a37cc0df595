//! report.md: the comparison with the paper, the ablation (with what TC off gives), every run,
//! and the figures, written from the runs' tables.

use std::fmt::Write as _;

use super::paper::{
    agree, pm, tc_rows, Check, ABLATION_MU_WALLS, BEHAVIOURS, BIZON, DAMPINGS, MU_WALLS,
    PAPER_ALPHA_MU0, SINGLE_DURATION_S, STATED,
};
use super::plot::TracePoint;
use super::{find, value_of, variant_of, ReproduceOptions};
use crate::sweep::{self, SweepRow, SweepTable};

/// Everything the report is written from.
pub(super) struct Report<'a> {
    pub opts: &'a ReproduceOptions,
    pub measured: u64,
    pub ablation_measured: u64,
    pub iterations: u64,
    pub warmup: u64,
    pub wall: f64,
    pub interrupted: bool,
    pub table_markdown: &'a str,
    pub checks: &'a [Check],
    pub all: &'a SweepTable,
    pub ablation: &'a SweepTable,
    /// (part, wall time s, runs).
    pub costs: &'a [(&'a str, f64, usize)],
    pub trace: &'a [TracePoint],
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

/// The report: what was run and what it cost, the paper's statements beside both models, the
/// ablation, every run, the figures.
pub(super) fn report_markdown(r: &Report<'_>) -> String {
    let mut s = header_section(r);
    s.push_str(&statements_section(r));
    s.push_str(&ablation_section(r));
    s.push_str(&runs_section(r));
    s.push_str(&figures_section(r));
    s
}

/// The title, the runs and the wall time they took.
fn header_section(r: &Report<'_>) -> String {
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
    s
}

/// The paper's statements beside both models, and the list of disagreements.
fn statements_section(r: &Report<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## The paper's statements beside both models\n");
    let _ = writeln!(s, "Error bars: block jackknife over 20 blocks per run (see `analysis::measure`). A number agrees when |ours − paper| ≤ t + 2σ, σ our error bar, t the tolerance of the paper's rounded numbers given in the last column (docs/physics.monolayer §6). Nothing was tuned to match: every behaviour of the bizon1998 model comes from reading the code.\n");
    s.push_str(r.table_markdown);
    let _ = writeln!(s);
    for c in r.checks {
        let stated = c.agrees.contains("**no**");
        let bizon = c
            .bizon1998_agrees
            .as_deref()
            .is_some_and(|a| a.contains("**no**"));
        let who = match (stated, bizon) {
            (false, false) => continue,
            (true, true) => "both models",
            (true, false) => "the stated model",
            (false, true) => "the bizon1998 model",
        };
        let _ = writeln!(s, "- Disagrees ({who}): {}.", c.quantity);
    }
    s
}

/// Which behaviour of the 1998 code does what, and TC off beside TC on.
fn ablation_section(r: &Report<'_>) -> String {
    let mut s = String::new();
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
    s.push_str(&tc_off_section(r.ablation, r.ablation_measured));
    s
}

/// Every run's numbers in one table.
fn runs_section(r: &Report<'_>) -> String {
    let mut s = String::new();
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
    let _ = writeln!(s, "\nσ_x in units of √(g d); MD velocities in the band pooled over phases. Map rows: σ and P(0)σ of v/σ.\n");
    s
}

/// What each figure shows.
fn figures_section(r: &Report<'_>) -> String {
    use crate::engine::CollisionKind as K;
    let mut s = String::new();
    let nb = r.trace.iter().filter(|p| p.kind == K::BallBottom).count();
    let ns = r.trace.iter().filter(|p| p.kind == K::BallSidewall).count();
    let _ = writeln!(s, "## Figures\n");
    let _ = writeln!(s, "- `fig1.svg`/`.png` (stated model) and `fig1_bizon1998.svg`/`.png`: P(v_x/σ_x), (a) linear, (b) log, μ_w = 0.075 and 0; dashed: Rouyer & Menon's a exp(−0.8|c|^1.51) with the unit-variance a.");
    let _ = writeln!(s, "- `fig2.svg`/`.png` (stated model) and `fig2_bizon1998.svg`/`.png`: −ln(P/a) against |c| on log-log axes (a stretched exponential has slope α), μ_w = 0, 0.1, 0.2 offset ×1, ×3, ×9; dashed α = 3/2, solid α = 2; dotted: the local-α window 1.0 ≤ ln|c| ≤ 1.6.");
    let _ = writeln!(s, "- `fig3.svg`/`.png`: v_x of one ball (stated model, μ_w = 0.4): {nb} bottom collisions (dotted lines), {ns} sidewall collisions (dots); (b) enlarges the bounce with the most sidewall collisions. Data: `fig3_single.csv`.");
    let _ = writeln!(s, "- `fig4.svg`/`.png`: the map model, (a) P(v/σ) log scale offset ×1, ×10, ×100 with the exact distribution as lines, (b) its tails as in Fig. 2.");
    let _ = writeln!(s, "\nMachine-readable: `results.json` (each run with its `switches`: compat, the behaviour keys, the estimator), `results.csv`; every run's summary and raw measurement: `md/runs/`, `ablation/runs/`, `map/runs/`.");
    s
}

/// What TC off (`tc = 0`) gives beside TC on, both models, at each μ_w of the ablation: which
/// of the paper's numbers follow from TC off.
fn tc_off_section(t: &SweepTable, cycles: u64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## TC on and off\n\nBoth models with the TC model switched off (`tc = 0`) beside them with it on ({cycles} measured cycles each, seed 1). The paper's α = {PAPER_ALPHA_MU0} at μ_w = 0 is tested for each (tolerance 0.15).\n"
    );
    let _ = writeln!(
        s,
        "| μ_w | model | TC | α (global fit) | agrees with α = {PAPER_ALPHA_MU0} | kurtosis | P(0)σ_x | sidewall/ball-ball per ball |\n|---|---|---|---|---|---|---|---|"
    );
    for mu in ABLATION_MU_WALLS {
        for (model, on, off) in tc_rows(t, mu) {
            for (tc, row) in [("on", on), ("off", off)] {
                let Some(r) = row else { continue };
                let f = r.fit.as_ref();
                let (a, e) = (f.map(|f| f.alpha), f.and_then(|f| f.alpha_err));
                let _ = writeln!(
                    s,
                    "| {mu} | {model} | {tc} | {} | {} | {} | {} | {} |",
                    pm(a, e),
                    if mu == 0.0 {
                        agree(a, e, PAPER_ALPHA_MU0, 0.15)
                    } else {
                        "—".into()
                    },
                    pm(r.kurtosis, r.kurtosis_err),
                    pm(r.p0_sigma, r.p0_sigma_err),
                    pm(
                        r.wall_ball_ratio_per_ball,
                        r.wall_ball_ratio_err.map(|e| e / 2.0)
                    ),
                );
            }
        }
    }
    s
}
