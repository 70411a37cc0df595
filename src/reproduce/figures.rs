//! The figures of a reproduction (Fig. 1-4 of the paper, for both models where they differ)
//! and the single ball's collision trace they are drawn from.

use std::fmt::Write as _;
use std::path::Path;

use super::paper::{BIZON, DAMPINGS, ROUYER_ALPHA, ROUYER_B, SINGLE_DURATION_S, STATED};
use super::plot::{self, Fig1, Fig3, Fig4, Series, Tails, TracePoint};
use super::runs::Runs;
use super::{density_points, distributions, find, tail_points, write, ReproduceError};
use crate::analysis::unit_variance_constants;
use crate::engine::CollisionRecord;
use crate::map::exact::{exact_density, exact_sigma};
use crate::run::Observer;
use crate::sweep::SweepTable;

/// Records the single ball's collisions (post-collision v_x, SI).
pub(super) struct Trace {
    pub period: f64,
    pub t_unit: f64,
    pub v_unit: f64,
    pub points: Vec<TracePoint>,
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

/// Fig. 1 and Fig. 2 of one model into `name` and `fig2_name`.
fn model_figures(
    monolayer: &SweepTable,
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
        if let Some((_, Some(m))) = find(monolayer, Some(variant), "mu_wall", mu) {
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
        if let Some((r, Some(m))) = find(monolayer, Some(variant), "mu_wall", mu) {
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

/// Every figure into `out`, and the single ball's trace as CSV; `iterations` of the map model.
pub(super) fn render_all(out: &Path, runs: &Runs, iterations: u64) -> Result<(), ReproduceError> {
    let fig = |e: String| ReproduceError::Plot(e);
    model_figures(&runs.monolayer.table, STATED, out, ("fig1", "fig2"))?;
    model_figures(
        &runs.monolayer.table,
        BIZON,
        out,
        ("fig1_bizon1998", "fig2_bizon1998"),
    )?;
    let zoom = zoom_window(&runs.trace.points, SINGLE_DURATION_S);
    plot::render(
        &Fig3 {
            v0: runs.v0,
            end: runs.single.sim_time_s,
            trace: runs.trace.points.clone(),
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
        if let Some((r, Some(m))) = find(&runs.map.table, None, "damping", g) {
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
    let _ = writeln!(csv, "0,start,{}", runs.v0);
    for p in &runs.trace.points {
        let _ = writeln!(csv, "{},{},{}", p.t, p.kind.name(), p.vx);
    }
    write(&out.join("fig3_single.csv"), &csv)?;

    Ok(())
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
