//! The worker pool: a sweep's runs in parallel on local cores, each record written as it
//! finishes.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::dir::{run_file, write_file, write_tables};
use super::spec::{plan, PlannedRun, Shard, SweepSpec};
use super::table::{table, Manifest, RunRecord, SweepTable};
use super::{io_err, SweepError, FORMAT_VERSION};
use crate::analysis::MeasureOptions;
use crate::map::{run_map, MapMethod, MapParams};
use crate::plan::{execute, RunLength, RunPlan};
use crate::scene::SceneKind;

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

impl SweepOutcome {
    /// What the sweep did, for stderr: where the table is, and what an interrupt left out.
    pub fn report(&self, dir: &Path) -> String {
        let mut text = format!(
            "{} runs in {:.1} s; table {} and {}",
            self.records.len(),
            self.wall_time_s,
            dir.join("table.csv").display(),
            dir.join("table.json").display()
        );
        if self.interrupted {
            text += &format!(
                "\ninterrupted: {} run(s) finished and are in the table; {} did not finish",
                self.records.len(),
                self.not_finished
            );
        }
        text
    }
}

/// Progress messages of a sweep (one line each).
pub type Progress<'a> = dyn Fn(&str) + Sync + 'a;

/// Available parallelism, at least 1.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Execute one planned run (MD scene with a [`crate::analysis::Measurement`], or the map model).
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
        let result = run_map(&MapParams {
            blocks: u32::try_from(spec.blocks).unwrap_or(u32::MAX),
            method: MapMethod::Fast,
            threads: map_threads.max(1),
            ..MapParams::of_scene(&setup.params)
        })
        .map_err(|e| fail(e.to_string()))?;
        (None, result, false)
    } else {
        let plan = RunPlan {
            measure: Some(MeasureOptions::for_run(setup, run_plan.cycles, spec.blocks)),
            stop: stop.clone(),
            ..RunPlan::new(
                setup.clone(),
                run_plan
                    .length
                    .unwrap_or(RunLength::Seconds(run_plan.duration_s)),
            )
        };
        let run = execute(plan, &mut []).map_err(|e| fail(e.to_string()))?;
        let result = run
            .measurement
            .ok_or_else(|| fail("the run measured nothing".into()))?;
        let interrupted = run.summary.interrupted;
        (Some(run.summary), result, interrupted)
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
    let pool = Pool {
        spec,
        dir,
        mine: &mine,
        map_threads: if is_map { cores } else { 1 },
        stop: exec.stop.clone(),
        progress,
        next: AtomicUsize::new(0),
        done: AtomicUsize::new(0),
        texts: Mutex::new(Vec::new()),
        first_error: Mutex::new(None),
        interrupted: AtomicBool::new(false),
    };
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| pool.work());
        }
    });
    let interrupted = pool.interrupted.load(Ordering::Relaxed);
    if let Some(e) = pool.first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut texts = pool.texts.into_inner().unwrap_or_default();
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
        interrupted,
        table,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// What the workers of a sweep share: the runs to take in turn, and what they leave.
struct Pool<'a> {
    spec: &'a SweepSpec,
    dir: &'a Path,
    mine: &'a [&'a PlannedRun],
    map_threads: usize,
    stop: Arc<AtomicBool>,
    progress: &'a Progress<'a>,
    next: AtomicUsize,
    done: AtomicUsize,
    /// Each finished run's record as written, by run index.
    texts: Mutex<Vec<(usize, String)>>,
    first_error: Mutex<Option<SweepError>>,
    interrupted: AtomicBool,
}

impl Pool<'_> {
    /// One worker: the next run not taken, until none is left, an interrupt or an error.
    fn work(&self) {
        loop {
            if self.stop.load(Ordering::Relaxed) {
                self.interrupted.store(true, Ordering::Relaxed);
                return;
            }
            let k = self.next.fetch_add(1, Ordering::Relaxed);
            let Some(r) = self.mine.get(k) else { return };
            match self.run_one(r) {
                Ok(Some((rec, text))) => {
                    let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
                    let eps = rec.summary.as_ref().map_or(String::new(), |s| {
                        format!(", {:.2e} collisions/s", s.events_per_second)
                    });
                    (self.progress)(&format!(
                        "[{n}/{}] run {} {} done in {:.1} s{eps}",
                        self.mine.len(),
                        r.index,
                        r.label(),
                        rec.wall_time_s
                    ));
                    if let Ok(mut t) = self.texts.lock() {
                        t.push((r.index, text));
                    }
                }
                Ok(None) => {
                    self.interrupted.store(true, Ordering::Relaxed);
                    (self.progress)(&format!("run {} {} interrupted", r.index, r.label()));
                }
                Err(e) => {
                    // Stop the others: the sweep is incomplete anyway.
                    self.stop.store(true, Ordering::Relaxed);
                    if let Ok(mut f) = self.first_error.lock() {
                        f.get_or_insert(e);
                    }
                    return;
                }
            }
        }
    }

    /// Run `r` and write its record: the finished record and its text, or `None` for an
    /// interrupted run (its partial record written apart).
    fn run_one(&self, r: &PlannedRun) -> Result<Option<(RunRecord, String)>, SweepError> {
        let (rec, interrupted) = execute_run(r, self.spec, &self.stop, self.map_threads)?;
        let text = serde_json::to_string(&rec).map_err(|e| SweepError::Invalid(e.to_string()))?;
        if interrupted {
            let p = self
                .dir
                .join("runs")
                .join(format!("partial-{:05}.json", r.index));
            write_file(&p, &text)?;
            return Ok(None);
        }
        write_file(&run_file(self.dir, r.index), &text)?;
        Ok(Some((rec, text)))
    }
}
