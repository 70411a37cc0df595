//! The runs of a reproduction: the sweeps of both models, the ablation, the map model and the
//! single ball, and the rows results.json lists with each run's switches.

use std::path::Path;
use std::time::Instant;

use super::paper::{tc_off_variant, BEHAVIOURS, BIZON, STATED};
use super::{Lengths, ReproduceError, ReproduceOptions, Trace};
use crate::config::Params;
use crate::plan::{execute, RunLength, RunPlan};
use crate::run::Summary;
use crate::scene;
use crate::sweep::{self, ExecOptions, SweepOutcome, SweepSpec, Variant, Vary};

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

fn string(v: &str) -> toml::Value {
    toml::Value::String(v.to_string())
}

/// The two models as sweep variants.
fn model_variants() -> Vec<Variant> {
    vec![
        Variant {
            name: STATED.into(),
            set: vec![],
        },
        Variant {
            name: BIZON.into(),
            set: vec![("compat".into(), string("bizon1998"))],
        },
    ]
}

/// The ablation's variants: the stated model, each behaviour alone on top of it, the 1998
/// model, the 1998 model without each behaviour, both models with TC off (`tc = 0`), and both
/// with the displacement estimator.
pub fn ablation_variants() -> Vec<Variant> {
    let mut v = vec![Variant {
        name: STATED.into(),
        set: vec![],
    }];
    for (key, code, _, _) in BEHAVIOURS {
        v.push(Variant {
            name: format!("{STATED} + {key}={code}"),
            set: vec![(key.into(), string(code))],
        });
    }
    v.push(Variant {
        name: BIZON.into(),
        set: vec![("compat".into(), string("bizon1998"))],
    });
    for (key, _, stated, _) in BEHAVIOURS {
        v.push(Variant {
            name: format!("{BIZON} − {key} ({key}={stated})"),
            set: vec![
                ("compat".into(), string("bizon1998")),
                (key.into(), string(stated)),
            ],
        });
    }
    for (name, compat) in [(STATED, "none"), (BIZON, "bizon1998")] {
        v.push(Variant {
            name: tc_off_variant(name),
            set: vec![
                ("compat".into(), string(compat)),
                ("tc".into(), toml::Value::Float(0.0)),
            ],
        });
    }
    for (name, compat) in [(STATED, "none"), (BIZON, "bizon1998")] {
        v.push(Variant {
            name: format!("{name}, displacement estimator"),
            set: vec![
                ("compat".into(), string(compat)),
                ("velocity_estimator".into(), string("displacement")),
            ],
        });
    }
    v
}

/// The model keys of a run, for results.json: `compat`, the behaviour keys and the estimator.
pub(super) fn switches(p: &Params) -> serde_json::Value {
    let t = p.to_table();
    let mut m = serde_json::Map::new();
    for key in ["compat"]
        .into_iter()
        .chain(BEHAVIOURS.iter().map(|b| b.0))
        .chain(["velocity_estimator", "frame_interval"])
    {
        let v = t.get(key).map_or(serde_json::Value::Null, |v| {
            serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
        });
        m.insert(key.to_string(), v);
    }
    serde_json::Value::Object(m)
}

/// The rows of a sweep for results.json, each with its run's `switches`.
pub(super) fn rows_with_switches(out: &SweepOutcome) -> Vec<serde_json::Value> {
    out.table
        .rows
        .iter()
        .map(|row| {
            let mut v = serde_json::to_value(row).unwrap_or(serde_json::Value::Null);
            let params = out
                .records
                .iter()
                .find(|r| {
                    r.values
                        .iter()
                        .all(|(k, x)| row.values.get(k) == serde_json::to_value(x).ok().as_ref())
                })
                .and_then(|r| r.summary.as_ref())
                .map(|s| switches(&s.parameters));
            if let (Some(obj), Some(p)) = (v.as_object_mut(), params) {
                obj.insert("switches".into(), p);
            }
            v
        })
        .collect()
}

/// Everything a reproduction runs.
pub(super) struct Runs {
    pub monolayer: SweepOutcome,
    pub ablation: SweepOutcome,
    pub map: SweepOutcome,
    /// The single ball: its collisions, its initial v_x (m/s) and its summary.
    pub trace: Trace,
    pub v0: f64,
    pub single: Summary,
    /// (part, wall time s, runs).
    pub costs: Vec<(&'static str, f64, usize)>,
}

impl Runs {
    pub fn interrupted(&self) -> bool {
        self.monolayer.interrupted
            || self.ablation.interrupted
            || self.map.interrupted
            || self.single.interrupted
    }
}

/// The sweep of `scene` over `key` = `values` with `variants`, `cycles` long (MD) or with the
/// given fixed keys.
fn spec(
    scene: &str,
    variants: Vec<Variant>,
    key: &str,
    values: &[f64],
    cycles: Option<u64>,
) -> SweepSpec {
    let mut s = SweepSpec::new(scene);
    s.variants = variants;
    s.vary.push(Vary {
        key: key.into(),
        values: values.iter().map(|&m| toml::Value::Float(m)).collect(),
    });
    s.cycles = cycles;
    s
}

/// Run the sweeps and the single ball.
pub(super) fn run_all(
    opts: &ReproduceOptions,
    n: &Lengths,
    progress: &sweep::Progress<'_>,
) -> Result<Runs, ReproduceError> {
    let out = &opts.out;
    let mut costs = Vec::new();
    let monolayer_spec = spec(
        "monolayer",
        model_variants(),
        "mu_wall",
        &super::paper::MU_WALLS,
        Some(n.warmup + n.measured),
    );
    let monolayer = sweep_into(&monolayer_spec, &out.join("md"), opts, progress)?;
    costs.push((
        "monolayer, both models",
        monolayer.wall_time_s,
        monolayer.records.len(),
    ));
    let ab_spec = spec(
        "monolayer",
        ablation_variants(),
        "mu_wall",
        &super::paper::ABLATION_MU_WALLS,
        Some(n.warmup + n.ablation_measured),
    );
    let ablation = sweep_into(&ab_spec, &out.join("ablation"), opts, progress)?;
    costs.push(("ablation", ablation.wall_time_s, ablation.records.len()));
    let mut map_spec = spec("map", Vec::new(), "damping", &super::paper::DAMPINGS, None);
    map_spec.set.push((
        "iterations".into(),
        toml::Value::Integer(n.iterations as i64),
    ));
    map_spec
        .set
        .push(("kick_probability".into(), toml::Value::Float(0.01)));
    let map = sweep_into(&map_spec, &out.join("map"), opts, progress)?;
    costs.push(("map model", map.wall_time_s, map.records.len()));
    // The single ball (Fig. 3).
    progress("single ball, mu_w = 0.4 (Fig. 3)");
    let single_started = Instant::now();
    let info = scene::find("single")?;
    let setup = scene::build(info, &(info.defaults)())?;
    let mut trace = Trace {
        period: setup.world.period,
        t_unit: setup.units.time,
        v_unit: setup.units.velocity(),
        points: Vec::new(),
    };
    let v0 = setup.params.initial_velocity[0];
    let plan = RunPlan {
        stop: opts.stop.clone(),
        ..RunPlan::new(setup, RunLength::Seconds(super::paper::SINGLE_DURATION_S))
    };
    let single = execute(plan, &mut [&mut trace])?.summary;
    if let Some(e) = &single.error {
        return Err(ReproduceError::Invalid(format!(
            "single-ball run failed: {e}"
        )));
    }
    costs.push(("single ball", single_started.elapsed().as_secs_f64(), 1));
    Ok(Runs {
        monolayer,
        ablation,
        map,
        trace,
        v0,
        single,
        costs,
    })
}
