//! The sweep's specification and its plan: every run, in order, validated before any runs.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::{SweepError, VARIANT_KEY};
use crate::config::parse_set;
use crate::plan::RunLength;
use crate::scene::{self, SceneInfo, SceneKind, Setup};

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
    /// The length as asked for (MD scenes): in whole cycles when given so, so that the run
    /// ends exactly on a cycle boundary and reports whole cycles.
    pub length: Option<RunLength>,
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
    check_vary(spec)?;
    if spec.blocks == 0 {
        return Err(SweepError::Invalid("--blocks: must be at least 1".into()));
    }
    let fixed: toml::Table = spec
        .set
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let defaults = (info.defaults)().with_overrides(&fixed)?;
    let seeds = if spec.seeds.is_empty() {
        vec![defaults.seed]
    } else {
        spec.seeds.clone()
    };
    check_seeds(&seeds)?;
    if info.kind == SceneKind::Map && (spec.cycles.is_some() || spec.duration.is_some()) {
        return Err(SweepError::Invalid(
            "--cycles/--duration: the map scene's length is `iterations` (use --set iterations=N or --vary iterations=...)".into(),
        ));
    }
    check_variants(spec)?;
    let points = points(spec);
    let mut runs = Vec::with_capacity(points.len() * seeds.len());
    for (point, values) in points.into_iter().enumerate() {
        for &seed in &seeds {
            let run = planned_run(spec, info, &fixed, runs.len(), (point, &values), seed)?;
            runs.push(run);
        }
    }
    Ok(runs)
}

/// Each varied key once, not the seed, with values.
fn check_vary(spec: &SweepSpec) -> Result<(), SweepError> {
    for (i, v) in spec.vary.iter().enumerate() {
        if v.key == "seed" {
            return Err(SweepError::Vary {
                key: v.key.clone(),
                message: "use --seeds to vary the seed".into(),
            });
        }
        if spec.vary[..i].iter().any(|w| w.key == v.key) {
            return Err(SweepError::Vary {
                key: v.key.clone(),
                message: "given twice".into(),
            });
        }
        if v.values.is_empty() {
            return Err(SweepError::VarySyntax(v.key.clone()));
        }
    }
    Ok(())
}

/// Seeds distinct, and each fits the TOML integer it is stored as.
fn check_seeds(seeds: &[u64]) -> Result<(), SweepError> {
    for (i, s) in seeds.iter().enumerate() {
        if seeds[..i].contains(s) {
            return Err(SweepError::Seeds(format!("seed {s} is given twice")));
        }
        if i64::try_from(*s).is_err() {
            return Err(SweepError::Seeds(format!("seed {s} is above {}", i64::MAX)));
        }
    }
    Ok(())
}

/// Variants named once each, setting no varied key.
fn check_variants(spec: &SweepSpec) -> Result<(), SweepError> {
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
    Ok(())
}

/// The sweep's points: the Cartesian product, variants first, then the first key slowest.
fn points(spec: &SweepSpec) -> Vec<Vec<(String, toml::Value)>> {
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
    points
}

/// Run `index` of the sweep: point `point` (its values) with `seed`, built and checked.
fn planned_run(
    spec: &SweepSpec,
    info: &'static SceneInfo,
    fixed: &toml::Table,
    index: usize,
    (point, values): (usize, &[(String, toml::Value)]),
    seed: u64,
) -> Result<PlannedRun, SweepError> {
    let mut t = fixed.clone();
    for (k, v) in values {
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
    // Checked by `check_seeds` to fit an i64.
    t.insert("seed".into(), toml::Value::Integer(seed as i64));
    let lbl = label(values, seed);
    let failed = |message: String| SweepError::Run {
        index,
        label: lbl.clone(),
        message,
    };
    let params = (info.defaults)()
        .with_overrides(&t)
        .map_err(|e| failed(e.to_string()))?;
    let setup = scene::build(info, &params).map_err(|e| failed(e.to_string()))?;
    let (duration_s, cycles, length) = if info.kind == SceneKind::Map {
        (0.0, 0, None)
    } else {
        let length = RunLength::from_flags(spec.cycles, spec.duration, &setup)
            .map_err(|e| failed(e.to_string()))?;
        let d = length.seconds(setup.params.frequency);
        let c = length.cycles(setup.params.frequency);
        if setup.params.frequency > 0.0 && c <= setup.params.warmup_cycles {
            return Err(failed(format!(
                "the run has {c} cycles, not more than warmup_cycles = {}: nothing would be measured",
                setup.params.warmup_cycles
            )));
        }
        (d, c, Some(length))
    };
    Ok(PlannedRun {
        index,
        point,
        values: values.to_vec(),
        seed,
        setup,
        duration_s,
        length,
        cycles,
    })
}
