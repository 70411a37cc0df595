//! Run records and the table of a sweep: one row per parameter point, its seeds pooled.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::spec::{Shard, SweepSpec};
use super::VARIANT_KEY;
use crate::analysis::{FitSummary, MeasurementResult, PhaseVariation};
use crate::run::Summary;

/// Everything a finished run produced (`runs/run-NNNNN.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub index: usize,
    pub point: usize,
    pub scene: String,
    pub values: Vec<(String, toml::Value)>,
    pub seed: u64,
    /// The run's summary (MD scenes; `None` for the map).
    pub summary: Option<Summary>,
    pub result: MeasurementResult,
    pub wall_time_s: f64,
}

/// The sweep's manifest (`sweep.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format_version: u32,
    pub sidewall_version: String,
    pub spec: SweepSpec,
    /// The shard this directory holds (`None`: all runs, or a merge).
    pub shard: Option<Shard>,
    /// Runs in the whole sweep.
    pub runs_total: usize,
}

/// One parameter point of the table: its runs (seeds) pooled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    pub scene: String,
    /// The varied keys' values (the JSON row has them as top-level keys).
    #[serde(flatten)]
    pub values: BTreeMap<String, serde_json::Value>,
    pub seeds: Vec<u64>,
    /// Measured length: cycles after the warm-up, summed over seeds (MD), iterations (map).
    pub cycles: f64,
    pub samples: u64,
    pub sigma_x: Option<f64>,
    pub sigma_x_err: Option<f64>,
    /// sigma_x in m/s (MD).
    pub sigma_x_si: Option<f64>,
    pub p0_sigma: Option<f64>,
    pub p0_sigma_err: Option<f64>,
    pub kurtosis: Option<f64>,
    pub kurtosis_err: Option<f64>,
    pub fit: Option<FitSummary>,
    pub alpha_local: Option<f64>,
    pub alpha_local_err: Option<f64>,
    /// In-band sidewall collisions per in-band ball-ball collision.
    pub wall_ball_ratio: Option<f64>,
    pub wall_ball_ratio_err: Option<f64>,
    /// The same per ball (wall_ball_ratio / 2).
    pub wall_ball_ratio_per_ball: Option<f64>,
    /// How much the band changes over the phases of a cycle (MD).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_variation: Option<PhaseVariation>,
    /// Map model: exact P(0) sigma and kurtosis, for comparison.
    pub exact_p0_sigma: Option<f64>,
    pub exact_kurtosis: Option<f64>,
    /// Collisions of all runs of the point (whole runs, warm-up included).
    pub collisions: u64,
    /// collisions / summed wall time.
    pub events_per_second: f64,
    pub wall_time_s: f64,
    /// Why the analysis or a run failed, if it did.
    pub error: Option<String>,
}

impl SweepRow {
    /// The row without its timing fields, for exactness checks.
    pub fn without_timings(&self) -> SweepRow {
        SweepRow {
            events_per_second: 0.0,
            wall_time_s: 0.0,
            ..self.clone()
        }
    }
}

/// A table and the runs it covers.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTable {
    pub rows: Vec<SweepRow>,
    /// Varied keys, in `--vary` order (the CSV's columns after `scene`).
    pub keys: Vec<String>,
    /// Indices of runs of the sweep that are not in the table.
    pub missing: Vec<usize>,
    /// Merged measurement results per point (same order as `rows`).
    pub results: Vec<Option<MeasurementResult>>,
}

/// Build the table from run records (any order; pooled in run order).
pub fn table(manifest: &Manifest, records: &[RunRecord]) -> SweepTable {
    let mut recs: Vec<&RunRecord> = records.iter().collect();
    recs.sort_by_key(|r| r.index);
    let keys: Vec<String> = (!manifest.spec.variants.is_empty())
        .then(|| VARIANT_KEY.to_string())
        .into_iter()
        .chain(manifest.spec.vary.iter().map(|v| v.key.clone()))
        .collect();
    let have: Vec<usize> = recs.iter().map(|r| r.index).collect();
    let missing = (0..manifest.runs_total)
        .filter(|i| have.binary_search(i).is_err())
        .collect();
    let mut groups: BTreeMap<usize, Vec<&RunRecord>> = BTreeMap::new();
    for r in recs {
        groups.entry(r.point).or_default().push(r);
    }
    let mut rows = Vec::new();
    let mut results = Vec::new();
    for runs in groups.values() {
        let (row, merged) = row_of(&manifest.spec.scene, runs);
        rows.push(row);
        results.push(merged);
    }
    SweepTable {
        rows,
        keys,
        missing,
        results,
    }
}

fn json_of(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or_else(|_| serde_json::Value::String(v.to_string()))
}

/// The measured cycles of runs that each ended on a cycle boundary (as runs given in cycles
/// do): their cycles after the warm-up, summed. `None` if one did not (its measured span is
/// then the blocks' span, up to the last event, a fraction of a period short of the end).
fn measured_whole_cycles(runs: &[&RunRecord]) -> Option<f64> {
    runs.iter()
        .map(|r| {
            let s = r.summary.as_ref()?;
            match s.cycles {
                crate::run::Cycles::Whole(c) => Some(c.saturating_sub(s.parameters.warmup_cycles)),
                crate::run::Cycles::Fraction(_) => None,
            }
        })
        .sum::<Option<u64>>()
        .map(|c| c as f64)
}

fn row_of(scene: &str, runs: &[&RunRecord]) -> (SweepRow, Option<MeasurementResult>) {
    let first = runs[0];
    let values = first
        .values
        .iter()
        .map(|(k, v)| (k.clone(), json_of(v)))
        .collect();
    let collisions: u64 = runs
        .iter()
        .map(|r| r.summary.as_ref().map_or(0, |s| s.collisions))
        .sum();
    let wall: f64 = runs.iter().map(|r| r.wall_time_s).sum();
    let mut row = SweepRow {
        scene: scene.to_string(),
        values,
        seeds: runs.iter().map(|r| r.seed).collect(),
        cycles: 0.0,
        samples: 0,
        sigma_x: None,
        sigma_x_err: None,
        sigma_x_si: None,
        p0_sigma: None,
        p0_sigma_err: None,
        kurtosis: None,
        kurtosis_err: None,
        fit: None,
        alpha_local: None,
        alpha_local_err: None,
        wall_ball_ratio: None,
        wall_ball_ratio_err: None,
        wall_ball_ratio_per_ball: None,
        phase_variation: None,
        exact_p0_sigma: None,
        exact_kurtosis: None,
        collisions,
        events_per_second: if wall > 0.0 {
            collisions as f64 / wall
        } else {
            0.0
        },
        wall_time_s: wall,
        error: runs
            .iter()
            .find_map(|r| r.summary.as_ref().and_then(|s| s.error.clone())),
    };
    let mut merged = first.result.clone();
    for r in &runs[1..] {
        if let Err(e) = merged.merge(&r.result) {
            row.error = Some(format!("cannot merge seed {}: {e}", r.seed));
            return (row, None);
        }
    }
    row.cycles = match &merged.map {
        Some(m) => m.iterations as f64,
        None => {
            measured_whole_cycles(runs).unwrap_or_else(|| merged.pooled().map_or(0.0, |b| b.span()))
        }
    };
    match crate::map::summary(&merged) {
        Ok(s) => {
            row.samples = s.samples;
            row.sigma_x = Some(s.sigma_x);
            row.sigma_x_err = s.sigma_x_err;
            row.sigma_x_si = s.sigma_x_si;
            row.p0_sigma = Some(s.p0_sigma);
            row.p0_sigma_err = s.p0_sigma_err;
            row.kurtosis = Some(s.kurtosis);
            row.kurtosis_err = s.kurtosis_err;
            row.fit = s.fit;
            row.alpha_local = s.alpha_local;
            row.alpha_local_err = s.alpha_local_err;
            row.wall_ball_ratio = s.wall_ball_ratio;
            row.wall_ball_ratio_err = s.wall_ball_ratio_err;
            row.wall_ball_ratio_per_ball = s.wall_ball_ratio_per_ball;
            row.phase_variation = s.phase_variation;
            row.exact_p0_sigma = s.exact.map(|e| e.p0_sigma);
            row.exact_kurtosis = s.exact.map(|e| e.kurtosis);
            if row.error.is_none() {
                row.error = s
                    .fit_error
                    .map(|e| format!("fit: {e}"))
                    .or(s.alpha_local_error.map(|e| format!("local alpha: {e}")));
            }
        }
        Err(e) => row.error = Some(e.to_string()),
    }
    (row, Some(merged))
}

const CSV_FIXED: &[&str] = &[
    "seeds",
    "cycles",
    "samples",
    "sigma_x",
    "sigma_x_err",
    "sigma_x_si",
    "p0_sigma",
    "p0_sigma_err",
    "kurtosis",
    "kurtosis_err",
    "a",
    "a_err",
    "B",
    "B_err",
    "alpha",
    "alpha_err",
    "fit_c_min",
    "fit_c_max",
    "alpha_local",
    "alpha_local_err",
    "wall_ball_ratio",
    "wall_ball_ratio_err",
    "wall_ball_ratio_per_ball",
    "exact_p0_sigma",
    "exact_kurtosis",
    "collisions",
    "events_per_second",
    "wall_time_s",
    "error",
];

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A row's seeds, space separated (one field in every table).
fn seeds_text(seeds: &[u64]) -> String {
    seeds
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

fn opt(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

impl SweepTable {
    /// The table as CSV: `scene`, the varied keys, then [`CSV_FIXED`]'s columns.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("scene");
        for k in &self.keys {
            out.push(',');
            out.push_str(&csv_field(k));
        }
        for c in CSV_FIXED {
            out.push(',');
            out.push_str(c);
        }
        out.push('\n');
        for r in &self.rows {
            let mut f: Vec<String> = vec![csv_field(&r.scene)];
            for k in &self.keys {
                f.push(csv_field(&match r.values.get(k) {
                    Some(serde_json::Value::String(s)) => s.clone(),
                    Some(v) => v.to_string(),
                    None => String::new(),
                }));
            }
            let fit = r.fit.as_ref();
            f.push(seeds_text(&r.seeds));
            f.push(r.cycles.to_string());
            f.push(r.samples.to_string());
            for x in [
                r.sigma_x,
                r.sigma_x_err,
                r.sigma_x_si,
                r.p0_sigma,
                r.p0_sigma_err,
                r.kurtosis,
                r.kurtosis_err,
                fit.map(|f| f.a),
                fit.and_then(|f| f.a_err),
                fit.map(|f| f.b),
                fit.and_then(|f| f.b_err),
                fit.map(|f| f.alpha),
                fit.and_then(|f| f.alpha_err),
                fit.map(|f| f.range[0]),
                fit.map(|f| f.range[1]),
                r.alpha_local,
                r.alpha_local_err,
                r.wall_ball_ratio,
                r.wall_ball_ratio_err,
                r.wall_ball_ratio_per_ball,
                r.exact_p0_sigma,
                r.exact_kurtosis,
            ] {
                f.push(opt(x));
            }
            f.push(r.collisions.to_string());
            f.push(r.events_per_second.to_string());
            f.push(r.wall_time_s.to_string());
            f.push(csv_field(r.error.as_deref().unwrap_or("")));
            out.push_str(&f.join(","));
            out.push('\n');
        }
        out
    }

    /// The rows as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.rows).unwrap_or_else(|_| "[]".into()) + "\n"
    }

    /// A fixed-width text table for the terminal.
    pub fn to_text(&self) -> String {
        let pm = |x: Option<f64>, e: Option<f64>, prec: usize| match (x, e) {
            (Some(x), Some(e)) => format!("{x:.prec$}±{e:.prec$}"),
            (Some(x), None) => format!("{x:.prec$}"),
            _ => "-".into(),
        };
        let mut head: Vec<String> = vec!["scene".into()];
        head.extend(self.keys.iter().cloned());
        head.extend(
            [
                "seeds",
                "cycles",
                "samples",
                "sigma_x",
                "P0*sigma",
                "kurtosis",
                "alpha",
                "B",
                "alpha_loc",
                "wall/ball",
                "coll/s",
            ]
            .map(String::from),
        );
        let mut rows: Vec<Vec<String>> = vec![head];
        for r in &self.rows {
            let mut f = vec![r.scene.clone()];
            for k in &self.keys {
                f.push(r.values.get(k).map_or(String::new(), |v| v.to_string()));
            }
            let fit = r.fit.as_ref();
            f.push(seeds_text(&r.seeds));
            f.push(format!("{:.0}", r.cycles));
            f.push(r.samples.to_string());
            f.push(pm(r.sigma_x, r.sigma_x_err, 4));
            f.push(pm(r.p0_sigma, r.p0_sigma_err, 3));
            f.push(pm(r.kurtosis, r.kurtosis_err, 2));
            f.push(pm(fit.map(|f| f.alpha), fit.and_then(|f| f.alpha_err), 2));
            f.push(pm(fit.map(|f| f.b), fit.and_then(|f| f.b_err), 2));
            f.push(pm(r.alpha_local, r.alpha_local_err, 2));
            f.push(pm(r.wall_ball_ratio, r.wall_ball_ratio_err, 2));
            f.push(format!("{:.2e}", r.events_per_second));
            rows.push(f);
        }
        let cols = rows[0].len();
        let widths: Vec<usize> = (0..cols)
            .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
            .collect();
        let mut out = String::new();
        for r in &rows {
            let line: Vec<String> = r
                .iter()
                .zip(&widths)
                .map(|(s, w)| format!("{s:>w$}"))
                .collect();
            out.push_str(line.join("  ").trim_end());
            out.push('\n');
        }
        for r in &self.rows {
            if let Some(e) = &r.error {
                let _ = writeln!(out, "note ({}): {e}", label_row(r, &self.keys));
            }
        }
        out
    }
}

fn label_row(r: &SweepRow, keys: &[String]) -> String {
    keys.iter()
        .map(|k| {
            format!(
                "{k}={}",
                r.values.get(k).map_or(String::new(), |v| v.to_string())
            )
        })
        .collect::<Vec<_>>()
        .join(" ")
}
