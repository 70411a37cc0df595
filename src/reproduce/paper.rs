//! The paper's statements about its simulations and how one model's runs are read against
//! them: its numbers, the 1998 code's behaviours that the ablation switches, the comparison
//! rule (|ours - paper| <= t + 2 sigma) and the table of checks.

use std::fmt::Write as _;

use serde::Serialize;

use super::find;
use crate::sweep::{SweepRow, SweepTable};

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

pub(super) fn pm(x: Option<f64>, e: Option<f64>) -> String {
    match (x, e) {
        (Some(x), Some(e)) => format!("{x:.3} ± {e:.3}"),
        (Some(x), None) => format!("{x:.3} (no error bar)"),
        _ => "n/a".into(),
    }
}

pub(super) fn agree(x: Option<f64>, e: Option<f64>, target: f64, tol: f64) -> String {
    match (x, e) {
        (Some(x), Some(e)) if (x - target).abs() <= tol + 2.0 * e => "yes".into(),
        (Some(x), None) if (x - target).abs() <= tol => "yes (no error bar)".into(),
        (Some(_), _) => "**no**".into(),
        _ => "n/a".into(),
    }
}

/// Whether `x` is significantly above `level` (by more than 2 sigma).
pub(super) fn above(x: Option<f64>, e: Option<f64>, level: f64) -> Option<bool> {
    match (x, e) {
        (Some(x), Some(e)) => Some(x - level > 2.0 * e),
        _ => None,
    }
}

pub(super) fn yes_no(b: Option<bool>) -> String {
    match b {
        Some(true) => "yes".into(),
        Some(false) => "**no**".into(),
        None => "n/a".into(),
    }
}

/// A model's number for one of the paper's statements: (ours, agrees, note).
type Line = (String, String, String);

/// The paper's statements about its simulations, as (quantity, paper, how to read one model's
/// rows), in the report's order: a table, one entry per statement.
#[allow(clippy::type_complexity)]
pub(super) fn monolayer_statements() -> Vec<(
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
pub(super) fn checks(monolayer: &SweepTable, map: &SweepTable) -> Vec<Check> {
    let mut out = Vec::new();
    for (quantity, paper, line) in monolayer_statements() {
        let stated = line(monolayer, STATED);
        let bizon = line(monolayer, BIZON);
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

pub(super) fn checks_markdown(checks: &[Check]) -> String {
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

/// The α row at μ_w = 0 gains what TC off gives (the ablation's `tc = 0` runs of both models):
/// the paper's 1.8 is what the model gives without TC.
pub(super) fn note_tc_off(checks: &mut [Check], ablation: &SweepTable, cycles: u64) {
    let Some(c) = checks
        .iter_mut()
        .find(|c| c.quantity == "α, global fit, μ_w = 0")
    else {
        return;
    };
    let mut parts = Vec::new();
    for model in [STATED, BIZON] {
        let name = tc_off_variant(model);
        if let Some((r, _)) = find(ablation, Some(&name), "mu_wall", 0.0) {
            let f = r.fit.as_ref();
            let (a, e) = (f.map(|f| f.alpha), f.and_then(|f| f.alpha_err));
            parts.push(format!(
                "{model} {} (agrees: {})",
                pm(a, e),
                agree(a, e, PAPER_ALPHA_MU0, 0.15)
            ));
        }
    }
    if !parts.is_empty() {
        let _ = write!(
            c.note,
            "; with TC off (`tc = 0`, ablation, {cycles} cycles): {}",
            parts.join(", ")
        );
    }
}

/// The ablation's variant of `model` (`stated` or `bizon1998`) with TC off.
pub(super) fn tc_off_variant(model: &str) -> String {
    format!("{model}, TC off (tc = 0)")
}

/// The ablation's rows at `mu` of each model with TC on and off, for the report.
pub(super) fn tc_rows(
    ablation: &SweepTable,
    mu: f64,
) -> Vec<(&'static str, Option<&SweepRow>, Option<&SweepRow>)> {
    [STATED, BIZON]
        .into_iter()
        .map(|m| {
            let on = find(ablation, Some(m), "mu_wall", mu).map(|(r, _)| r);
            let off = find(ablation, Some(&tc_off_variant(m)), "mu_wall", mu).map(|(r, _)| r);
            (m, on, off)
        })
        .filter(|(_, on, off)| on.is_some() || off.is_some())
        .collect()
}
