//! Parameter sweeps: the cartesian product of `--vary` lists times seeds, run as independent
//! simulations in parallel on local cores, each measured with a [`Measurement`] (or, for the
//! `map` scene, by [`run_map`]); shards of a sweep for cluster job arrays; the exact merge of
//! shard outputs; and the table of results (CSV and JSON).
//!
//! Owns the run plan (order and indices), the worker pool, the output directory layout and the
//! table. Does not print: progress goes through a caller-supplied callback.
//!
//! Layout of an output directory:
//! - `sweep.json`: the [`Manifest`] (the sweep's specification, the shard, the number of runs);
//! - `runs/run-NNNNN.json`: one [`RunRecord`] per finished run (its [`Summary`] and its
//!   [`MeasurementResult`], so nothing is lost), written as soon as the run ends;
//! - `table.csv`, `table.json`: one [`SweepRow`] per parameter point, seeds pooled with
//!   [`MeasurementResult::merge`] in run order and counters summed.
//!
//! Runs are numbered in plan order: the first `--vary` key varies slowest, seeds fastest
//! (index = point * seeds + seed position). Shard `I/N` is 0-based: it runs the runs with
//! `index % N == I`, for 0 <= I < N (a Slurm array `--array=0-(N-1)` passes
//! `$SLURM_ARRAY_TASK_ID/N`).
//!
//! Exactness: every table, whether written by a sweep or by a merge, is computed from the run
//! records as parsed back from their JSON text, and a merge copies run files byte for byte, so a
//! merge of shards gives exactly the table of the unsharded sweep (timings aside).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::analysis::map::{run_map, MapMethod, MapParams};
use crate::analysis::measure::{FitSummary, PhaseVariation};
use crate::analysis::{AnalysisError, MeasureOptions, Measurement, MeasurementResult};
use crate::config::{parse_set, ConfigError};
use crate::run::{run, Observer, RunOptions, Summary};
use crate::scene::{self, SceneKind, Setup};

/// The table column naming a run's [`Variant`].
pub const VARIANT_KEY: &str = "variant";

/// Version of the output directory layout.
pub const FORMAT_VERSION: u32 = 1;

/// What can go wrong in a sweep or a merge. Every message names the flag, file or run at fault.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("--vary `{0}`: expected KEY=V1,V2,... with at least one value")]
    VarySyntax(String),
    #[error("--vary {key}: {message}")]
    Vary { key: String, message: String },
    #[error("--shard `{0}`: expected I/N with 0 <= I < N (0-based)")]
    Shard(String),
    #[error("--seeds: {0}")]
    Seeds(String),
    #[error("run {index} ({label}): {message}")]
    Run {
        index: usize,
        label: String,
        message: String,
    },
    #[error("cannot {action} {path}: {message}")]
    Io {
        action: &'static str,
        path: String,
        message: String,
    },
    #[error("merge: {0}")]
    Merge(String),
    #[error("analysis: {0}")]
    Analysis(#[from] AnalysisError),
    #[error("{0}")]
    Invalid(String),
}

fn io_err(action: &'static str, path: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        action,
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// A named group of overrides, applied after the fixed ones and before the varied keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    pub name: String,
    pub set: Vec<(String, toml::Value)>,
}

/// One varied key and its values, in the order given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vary {
    pub key: String,
    pub values: Vec<toml::Value>,
}

impl Vary {
    /// Parse `KEY=V1,V2,...` (each value in TOML syntax, as `--set`).
    pub fn parse(arg: &str) -> Result<Vary, SweepError> {
        let (key, list) = arg
            .split_once('=')
            .ok_or_else(|| SweepError::VarySyntax(arg.to_string()))?;
        let key = key.trim();
        if key.is_empty() || list.trim().is_empty() {
            return Err(SweepError::VarySyntax(arg.to_string()));
        }
        let mut values = Vec::new();
        for v in list.split(',') {
            if v.trim().is_empty() {
                return Err(SweepError::VarySyntax(arg.to_string()));
            }
            values.push(parse_set(&format!("{key}={v}"))?.1);
        }
        Ok(Vary {
            key: key.to_string(),
            values,
        })
    }
}

/// Parse a seed list `1,2,3`.
pub fn parse_seeds(arg: &str) -> Result<Vec<u64>, SweepError> {
    let seeds = arg
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| SweepError::Seeds(format!("`{s}` is not a non-negative integer")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(seeds)
}

/// A shard of a sweep: runs with `index % count == index_of_shard` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Parse `I/N` (0 <= I < N).
    pub fn parse(arg: &str) -> Result<Shard, SweepError> {
        let bad = || SweepError::Shard(arg.to_string());
        let (i, n) = arg.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
    pub fn contains(&self, run: usize) -> bool {
        run % self.count == self.index
    }
}

/// What a sweep runs (written to `sweep.json`; shards of one sweep have equal specs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    pub scene: String,
    /// Fixed overrides (`--set`), in the order given.
    pub set: Vec<(String, toml::Value)>,
    pub vary: Vec<Vary>,
    /// Named groups of overrides crossed with `vary` (the first, slowest, factor; the name is
    /// the table's `variant` column). Empty: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub variants: Vec<Variant>,
    /// Seeds (default: the scene's seed).
    pub seeds: Vec<u64>,
    /// Run length in cycles, including the warm-up (default: the scene's).
    pub cycles: Option<u64>,
    /// Run length in simulated seconds.
    pub duration: Option<f64>,
    /// Measurement blocks per run (for the error bars).
    pub blocks: u64,
}

impl SweepSpec {
    /// A sweep of `scene` with no overrides, the scene's seed and length, 20 blocks.
    pub fn new(scene: &str) -> SweepSpec {
        SweepSpec {
            scene: scene.to_string(),
            set: Vec::new(),
            vary: Vec::new(),
            variants: Vec::new(),
            seeds: Vec::new(),
            cycles: None,
            duration: None,
            blocks: 20,
        }
    }
}

/// One planned run.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    pub index: usize,
    /// Index of its parameter point (runs of one point differ only in the seed).
    pub point: usize,
    pub values: Vec<(String, toml::Value)>,
    pub seed: u64,
    pub setup: Setup,
    /// Simulated time, s (MD scenes).
    pub duration_s: f64,
    /// Total cycles of the run, warm-up included (MD scenes).
    pub cycles: u64,
}

impl PlannedRun {
    /// `key=value ... seed=S`, for messages.
    pub fn label(&self) -> String {
        label(&self.values, self.seed)
    }
}

fn label(values: &[(String, toml::Value)], seed: u64) -> String {
    let mut s = String::new();
    for (k, v) in values {
        let _ = write!(s, "{k}={v} ");
    }
    let _ = write!(s, "seed={seed}");
    s
}

/// Plan every run of the sweep (all shards), validating each before anything runs.
pub fn plan(spec: &SweepSpec) -> Result<Vec<PlannedRun>, SweepError> {
    let info = scene::find(&spec.scene)?;
    let mut seen = Vec::new();
    for v in &spec.vary {
        if v.key == "seed" {
            return Err(SweepError::Vary {
                key: v.key.clone(),
                message: "use --seeds to vary the seed".into(),
            });
        }
        if seen.contains(&v.key) {
            return Err(SweepError::Vary {
                key: v.key.clone(),
                message: "given twice".into(),
            });
        }
        if v.values.is_empty() {
            return Err(SweepError::VarySyntax(v.key.clone()));
        }
        seen.push(v.key.clone());
    }
    if spec.blocks == 0 {
        return Err(SweepError::Invalid("--blocks: must be at least 1".into()));
    }
    let mut fixed = toml::Table::new();
    for (k, v) in &spec.set {
        fixed.insert(k.clone(), v.clone());
    }
    let defaults = (info.defaults)().with_overrides(&fixed)?;
    let seeds = if spec.seeds.is_empty() {
        vec![defaults.seed]
    } else {
        spec.seeds.clone()
    };
    for (i, s) in seeds.iter().enumerate() {
        if seeds[..i].contains(s) {
            return Err(SweepError::Seeds(format!("seed {s} is given twice")));
        }
        if i64::try_from(*s).is_err() {
            return Err(SweepError::Seeds(format!("seed {s} is above {}", i64::MAX)));
        }
    }
    let is_map = info.kind == SceneKind::Map;
    if is_map && (spec.cycles.is_some() || spec.duration.is_some()) {
        return Err(SweepError::Invalid(
            "--cycles/--duration: the map scene's length is `iterations` (use --set iterations=N or --vary iterations=...)".into(),
        ));
    }
    for (i, v) in spec.variants.iter().enumerate() {
        if spec.variants[..i].iter().any(|w| w.name == v.name) {
            return Err(SweepError::Invalid(format!(
                "variant `{}` is given twice",
                v.name
            )));
        }
        if let Some((k, _)) = v
            .set
            .iter()
            .find(|(k, _)| spec.vary.iter().any(|w| &w.key == k))
        {
            return Err(SweepError::Vary {
                key: k.clone(),
                message: format!("also set by variant `{}`", v.name),
            });
        }
    }
    // Cartesian product, variants first, then the first key slowest.
    let mut points: Vec<Vec<(String, toml::Value)>> = if spec.variants.is_empty() {
        vec![Vec::new()]
    } else {
        spec.variants
            .iter()
            .map(|v| vec![(VARIANT_KEY.to_string(), toml::Value::String(v.name.clone()))])
            .collect()
    };
    for v in &spec.vary {
        let mut next = Vec::with_capacity(points.len() * v.values.len());
        for p in &points {
            for val in &v.values {
                let mut q = p.clone();
                q.push((v.key.clone(), val.clone()));
                next.push(q);
            }
        }
        points = next;
    }
    let mut runs = Vec::with_capacity(points.len() * seeds.len());
    for (point, values) in points.into_iter().enumerate() {
        for &seed in &seeds {
            let index = runs.len();
            let mut t = fixed.clone();
            for (k, v) in &values {
                if k == VARIANT_KEY {
                    let name = v.as_str().unwrap_or_default();
                    for (vk, vv) in spec
                        .variants
                        .iter()
                        .filter(|w| w.name == name)
                        .flat_map(|w| &w.set)
                    {
                        t.insert(vk.clone(), vv.clone());
                    }
                } else {
                    t.insert(k.clone(), v.clone());
                }
            }
            // Checked above to fit an i64.
            t.insert("seed".into(), toml::Value::Integer(seed as i64));
            let lbl = label(&values, seed);
            let params = (info.defaults)()
                .with_overrides(&t)
                .map_err(|e| SweepError::Run {
                    index,
                    label: lbl.clone(),
                    message: e.to_string(),
                })?;
            let setup = scene::build(info, &params).map_err(|e| SweepError::Run {
                index,
                label: lbl.clone(),
                message: e.to_string(),
            })?;
            let (duration_s, cycles) = if is_map {
                (0.0, 0)
            } else {
                crate::cli::validate_run_length(spec.cycles, spec.duration, &setup).map_err(
                    |e| SweepError::Run {
                        index,
                        label: lbl.clone(),
                        message: e.to_string(),
                    },
                )?;
                let d = RunOptions::duration_for(&setup.params, spec.cycles, spec.duration);
                let c = if setup.params.frequency > 0.0 {
                    (d * setup.params.frequency).round() as u64
                } else {
                    0
                };
                if setup.params.frequency > 0.0 && c <= setup.params.warmup_cycles {
                    return Err(SweepError::Run {
                        index,
                        label: lbl,
                        message: format!(
                            "the run has {c} cycles, not more than warmup_cycles = {}: nothing would be measured",
                            setup.params.warmup_cycles
                        ),
                    });
                }
                (d, c)
            };
            runs.push(PlannedRun {
                index,
                point,
                values: values.clone(),
                seed,
                setup,
                duration_s,
                cycles,
            });
        }
    }
    Ok(runs)
}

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
        None => merged.pooled().map_or(0.0, |b| b.span()),
    };
    match merged.summary() {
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

/// How to execute a sweep.
#[derive(Debug, Clone)]
pub struct ExecOptions {
    /// Parallel runs (0: available parallelism).
    pub jobs: usize,
    pub shard: Option<Shard>,
    /// Set (e.g. by a signal handler) to stop all runs.
    pub stop: Arc<AtomicBool>,
}

/// What a sweep did.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    pub manifest: Manifest,
    /// Finished runs, parsed back from their files, in run order.
    pub records: Vec<RunRecord>,
    /// Runs of this shard that did not finish because of an interrupt.
    pub not_finished: usize,
    pub interrupted: bool,
    pub table: SweepTable,
    pub wall_time_s: f64,
}

/// Progress messages of a sweep (one line each).
pub type Progress<'a> = dyn Fn(&str) + Sync + 'a;

/// Available parallelism, at least 1.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Check that `dir` may be written: refuse a directory holding a sweep unless `force`, in
/// which case its old run files are removed.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), SweepError> {
    let manifest = dir.join("sweep.json");
    let runs = dir.join("runs");
    if manifest.exists() || runs.exists() {
        if !force {
            return Err(SweepError::Invalid(format!(
                "{} already holds a sweep (use --force to overwrite)",
                dir.display()
            )));
        }
        if runs.is_dir() {
            let entries = std::fs::read_dir(&runs).map_err(|e| io_err("read", &runs, e))?;
            for e in entries.flatten() {
                let p = e.path();
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                if name.starts_with("run-") && name.ends_with(".json") {
                    std::fs::remove_file(&p).map_err(|e| io_err("remove", &p, e))?;
                }
            }
        }
    }
    std::fs::create_dir_all(&runs).map_err(|e| io_err("create", &runs, e))?;
    Ok(())
}

fn write_file(path: &Path, text: &str) -> Result<(), SweepError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|e| io_err("write", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err("write", path, e))
}

fn run_file(dir: &Path, index: usize) -> PathBuf {
    dir.join("runs").join(format!("run-{index:05}.json"))
}

/// Execute one planned run (MD scene with a [`Measurement`], or the map model).
pub fn execute_run(
    run_plan: &PlannedRun,
    spec: &SweepSpec,
    stop: &Arc<AtomicBool>,
    map_threads: usize,
) -> Result<(RunRecord, bool), SweepError> {
    let started = Instant::now();
    let setup = &run_plan.setup;
    let fail = |message: String| SweepError::Run {
        index: run_plan.index,
        label: run_plan.label(),
        message,
    };
    let (summary, result, interrupted) = if setup.kind == SceneKind::Map {
        let p = &setup.params;
        let result = run_map(&MapParams {
            gamma: p.damping,
            p: p.kick_probability,
            iterations: p.iterations,
            blocks: u32::try_from(spec.blocks).unwrap_or(u32::MAX),
            seed: p.seed,
            method: MapMethod::Fast,
            threads: map_threads.max(1),
        })
        .map_err(|e| fail(e.to_string()))?;
        (None, result, false)
    } else {
        let mopts = MeasureOptions::for_run(setup, run_plan.cycles, spec.blocks);
        let mut meas = Measurement::new(setup, &mopts).map_err(|e| fail(e.to_string()))?;
        let opts = RunOptions {
            samples: true,
            stop: stop.clone(),
            ..RunOptions::new(run_plan.duration_s)
        };
        let summary = {
            let mut obs: [&mut dyn Observer; 1] = [&mut meas];
            run(setup, &opts, &mut obs).map_err(|e| fail(e.to_string()))?
        };
        let interrupted = summary.interrupted;
        (Some(summary), meas.into_result(), interrupted)
    };
    Ok((
        RunRecord {
            index: run_plan.index,
            point: run_plan.point,
            scene: setup.scene.to_string(),
            values: run_plan.values.clone(),
            seed: run_plan.seed,
            summary,
            result,
            wall_time_s: started.elapsed().as_secs_f64(),
        },
        interrupted,
    ))
}

/// Run the sweep (or one shard) into `dir` (prepared with [`prepare_dir`]): runs in parallel,
/// each run's record written as it finishes, then the table. An interrupt stops all runs; the
/// finished ones are kept (an interrupted run's partial record goes to
/// `runs/partial-NNNNN.json`, outside the table).
pub fn run_sweep(
    spec: &SweepSpec,
    dir: &Path,
    exec: &ExecOptions,
    progress: &Progress<'_>,
) -> Result<SweepOutcome, SweepError> {
    let started = Instant::now();
    let runs = plan(spec)?;
    let manifest = Manifest {
        format_version: FORMAT_VERSION,
        sidewall_version: env!("CARGO_PKG_VERSION").to_string(),
        spec: spec.clone(),
        shard: exec.shard,
        runs_total: runs.len(),
    };
    let text =
        serde_json::to_string_pretty(&manifest).map_err(|e| SweepError::Invalid(e.to_string()))?;
    write_file(&dir.join("sweep.json"), &(text + "\n"))?;
    let mine: Vec<&PlannedRun> = runs
        .iter()
        .filter(|r| exec.shard.is_none_or(|s| s.contains(r.index)))
        .collect();
    let cores = if exec.jobs == 0 {
        default_jobs()
    } else {
        exec.jobs
    };
    // A map run is itself parallel over its independent blocks (its result does not depend on
    // the thread count): map runs go one at a time, each on all the cores.
    let is_map = runs.first().is_some_and(|r| r.setup.kind == SceneKind::Map);
    let jobs = if is_map {
        1
    } else {
        cores.min(mine.len()).max(1)
    };
    let map_threads = if is_map { cores } else { 1 };
    progress(&format!(
        "sweep {}: {} of {} runs{} on {jobs} job(s) into {}",
        spec.scene,
        mine.len(),
        runs.len(),
        exec.shard.map_or(String::new(), |s| format!(
            " (shard {}/{})",
            s.index, s.count
        )),
        dir.display()
    ));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let texts: Mutex<Vec<(usize, String)>> = Mutex::new(Vec::new());
    let first_error: Mutex<Option<SweepError>> = Mutex::new(None);
    let interrupted = AtomicBool::new(false);
    let stop = exec.stop.clone();
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                if stop.load(Ordering::Relaxed) {
                    interrupted.store(true, Ordering::Relaxed);
                    return;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(r) = mine.get(k) else { return };
                let outcome = execute_run(r, spec, &stop, map_threads).and_then(|(rec, int)| {
                    let text = serde_json::to_string(&rec)
                        .map_err(|e| SweepError::Invalid(e.to_string()))?;
                    if int {
                        let p = dir
                            .join("runs")
                            .join(format!("partial-{:05}.json", r.index));
                        write_file(&p, &text)?;
                        return Ok(None);
                    }
                    write_file(&run_file(dir, r.index), &text)?;
                    Ok(Some((rec, text)))
                });
                match outcome {
                    Ok(Some((rec, text))) => {
                        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                        let eps = rec.summary.as_ref().map_or(String::new(), |s| {
                            format!(", {:.2e} collisions/s", s.events_per_second)
                        });
                        progress(&format!(
                            "[{n}/{}] run {} {} done in {:.1} s{eps}",
                            mine.len(),
                            r.index,
                            r.label(),
                            rec.wall_time_s
                        ));
                        if let Ok(mut t) = texts.lock() {
                            t.push((r.index, text));
                        }
                    }
                    Ok(None) => {
                        interrupted.store(true, Ordering::Relaxed);
                        progress(&format!("run {} {} interrupted", r.index, r.label()));
                    }
                    Err(e) => {
                        // Stop the others: the sweep is incomplete anyway.
                        stop.store(true, Ordering::Relaxed);
                        if let Ok(mut f) = first_error.lock() {
                            f.get_or_insert(e);
                        }
                        return;
                    }
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut texts = texts.into_inner().unwrap_or_default();
    texts.sort_by_key(|(i, _)| *i);
    let records = texts
        .iter()
        .map(|(i, t)| {
            serde_json::from_str::<RunRecord>(t).map_err(|e| io_err("parse", &run_file(dir, *i), e))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let not_finished = mine.len() - records.len();
    let table = table(&manifest, &records);
    write_tables(dir, &table)?;
    Ok(SweepOutcome {
        manifest,
        records,
        not_finished,
        interrupted: interrupted.load(Ordering::Relaxed),
        table,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// Write `table.csv` and `table.json` into `dir`.
pub fn write_tables(dir: &Path, table: &SweepTable) -> Result<(), SweepError> {
    write_file(&dir.join("table.csv"), &table.to_csv())?;
    write_file(&dir.join("table.json"), &table.to_json())
}

/// A sweep directory read back.
#[derive(Debug, Clone)]
pub struct SweepDir {
    pub manifest: Manifest,
    /// (run index, file text), in run order.
    pub runs: Vec<(usize, String)>,
}

/// Read a sweep directory (its manifest and run files).
pub fn read_dir(dir: &Path) -> Result<SweepDir, SweepError> {
    let mpath = dir.join("sweep.json");
    let text = std::fs::read_to_string(&mpath).map_err(|e| io_err("read", &mpath, e))?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| io_err("parse", &mpath, e))?;
    if manifest.format_version != FORMAT_VERSION {
        return Err(SweepError::Merge(format!(
            "{}: format version {} (this sidewall reads {FORMAT_VERSION})",
            mpath.display(),
            manifest.format_version
        )));
    }
    let rdir = dir.join("runs");
    let mut runs = Vec::new();
    if rdir.is_dir() {
        let entries = std::fs::read_dir(&rdir).map_err(|e| io_err("read", &rdir, e))?;
        for e in entries.flatten() {
            let p = e.path();
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            let Some(num) = name
                .strip_prefix("run-")
                .and_then(|n| n.strip_suffix(".json"))
            else {
                continue;
            };
            let index: usize = num
                .parse()
                .map_err(|_| io_err("parse", &p, "not a run file name"))?;
            let t = std::fs::read_to_string(&p).map_err(|e| io_err("read", &p, e))?;
            runs.push((index, t));
        }
    }
    runs.sort_by_key(|(i, _)| *i);
    Ok(SweepDir { manifest, runs })
}

/// What a merge did.
#[derive(Debug, Clone)]
pub struct MergeOutcome {
    pub manifest: Manifest,
    pub records: Vec<RunRecord>,
    pub table: SweepTable,
}

/// Merge shard directories of one sweep into `out` (prepared with [`prepare_dir`]; may not be
/// one of the inputs): run files are copied byte for byte, the table rebuilt from them.
pub fn merge_dirs(dirs: &[PathBuf], out: &Path) -> Result<MergeOutcome, SweepError> {
    if dirs.is_empty() {
        return Err(SweepError::Merge("no input directories".into()));
    }
    let mut spec: Option<(SweepSpec, usize, &Path)> = None;
    let mut all: BTreeMap<usize, (String, &Path)> = BTreeMap::new();
    for d in dirs {
        let sd = read_dir(d)?;
        match &spec {
            None => spec = Some((sd.manifest.spec.clone(), sd.manifest.runs_total, d)),
            Some((s, n, first)) => {
                if *s != sd.manifest.spec || *n != sd.manifest.runs_total {
                    return Err(SweepError::Merge(format!(
                        "{} and {} hold different sweeps (their sweep.json specs differ)",
                        first.display(),
                        d.display()
                    )));
                }
            }
        }
        for (i, t) in sd.runs {
            if let Some((_, other)) = all.get(&i) {
                return Err(SweepError::Merge(format!(
                    "run {i} is in both {} and {}",
                    other.display(),
                    d.display()
                )));
            }
            all.insert(i, (t, d));
        }
    }
    let Some((spec, runs_total, _)) = spec else {
        return Err(SweepError::Merge("no input directories".into()));
    };
    let manifest = Manifest {
        format_version: FORMAT_VERSION,
        sidewall_version: env!("CARGO_PKG_VERSION").to_string(),
        spec,
        shard: None,
        runs_total,
    };
    let text =
        serde_json::to_string_pretty(&manifest).map_err(|e| SweepError::Invalid(e.to_string()))?;
    write_file(&out.join("sweep.json"), &(text + "\n"))?;
    let mut records = Vec::with_capacity(all.len());
    for (i, (t, d)) in &all {
        let rec: RunRecord =
            serde_json::from_str(t).map_err(|e| io_err("parse", &run_file(d, *i), e))?;
        if rec.index != *i {
            return Err(SweepError::Merge(format!(
                "{} holds run {}",
                run_file(d, *i).display(),
                rec.index
            )));
        }
        write_file(&run_file(out, *i), t)?;
        records.push(rec);
    }
    let table = table(&manifest, &records);
    write_tables(out, &table)?;
    Ok(MergeOutcome {
        manifest,
        records,
        table,
    })
}
