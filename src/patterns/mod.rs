//! `sidewall patterns`: the 1998 paper's Fig. 1 (docs/physics.md §9): each panel's layer run
//! from a fresh start to its settled cycle and through its export cycles, checkpointed so that a
//! second call continues rather than starts again, exported in the benchmark's trajectory
//! format, and reported beside the published panels (`report.md`, `montage.png` laid out like
//! Fig. 1, and the benchmark's `manifest.json`).
//!
//! Layout of the output directory: `CASE/summary.json` (the run's summary, its total wall
//! time and the simulation thread's CPU time over every call, written when the case is done),
//! `CASE/trajectory.npz`, `CASE/checkpoint.toml` (kept: the state at the end),
//! `CASE/panels.json` (the fields the montage draws), `CASE/layer-from-CYCLE.rrd` with
//! `--record`; `report.md`, `montage.png`, `settling.png`, `manifest.json`.

mod montage;
pub mod paper;
mod report;
pub mod settling;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, LayerCase};
use crate::output::{create_dir, write_atomic, OutputError};
use crate::pattern::PatternSummary;
use crate::plan::{self, Checkpointing, PlanError, RunLength, RunPlan, Start, TrajectoryPlan};
use crate::record::{FrameSchedule, RecordConfig};
use crate::run::{Observation, Observer, Summary};
use crate::scene::{self, Setup};

pub use report::write_report;

/// What `sidewall patterns` is to do.
#[derive(Debug, Clone)]
pub struct PatternsSpec {
    pub cases: Vec<LayerCase>,
    /// Overrides on top of each panel (a reduced layer: `n`, `box_width`; `cycles`).
    pub sets: Vec<(String, toml::Value)>,
    pub out: PathBuf,
    /// Cases run at once (each on one core).
    pub jobs: usize,
    /// Checkpoint every this many cycles.
    pub checkpoint_every: u64,
    /// Also write a recording of each case (one per call that runs it).
    pub record: bool,
    pub stop: Arc<AtomicBool>,
}

#[derive(Debug, thiserror::Error)]
pub enum PatternsError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("case {case}: {message}")]
    Case { case: LayerCase, message: String },
    #[error("{0}")]
    Report(String),
    #[error(
        "{}: another `sidewall patterns` is running this case (it holds the lock); wait for it, \
         or stop it (Ctrl-C checkpoints the case) before running it again",
        path.display()
    )]
    Busy { path: PathBuf },
    #[error("{}: cannot take the case's lock: {message}", path.display())]
    Lock { path: PathBuf, message: String },
}

/// The lock of a case's directory, held while a run of the case writes into it: two runs of
/// one case would continue the same checkpoint and overwrite each other's (runs of different
/// cases into one directory, as the cluster script's array tasks do, are fine). An advisory
/// lock of the operating system (`CASE/.lock`), released when the run ends, however it ends.
#[derive(Debug)]
pub struct CaseLock(#[allow(dead_code)] std::fs::File);

impl CaseLock {
    pub fn take(case_dir: &Path) -> Result<CaseLock, PatternsError> {
        let path = case_dir.join(".lock");
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| PatternsError::Lock {
                path: path.clone(),
                message: e.to_string(),
            })?;
        match file.try_lock() {
            Ok(()) => Ok(CaseLock(file)),
            Err(std::fs::TryLockError::WouldBlock) => Err(PatternsError::Busy { path }),
            Err(std::fs::TryLockError::Error(e)) => Err(PatternsError::Lock {
                path,
                message: e.to_string(),
            }),
        }
    }
}

/// What a finished case leaves in `CASE/summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseRecord {
    pub case: LayerCase,
    /// Wall-clock seconds of the simulation over every call that ran it.
    pub wall_time_total_s: f64,
    /// CPU time of the simulation thread over the calls that ran it (summaries of older
    /// versions have none).
    #[serde(default)]
    pub cpu_time: Option<CpuTime>,
    /// The cycle the export starts at, and its length.
    pub settled_cycle: u64,
    pub export_cycles: u64,
    pub summary: Summary,
}

impl CaseRecord {
    pub fn patterns(&self) -> Option<PatternSummary> {
        self.summary
            .patterns
            .clone()
            .and_then(|v| serde_json::from_value(v).ok())
    }
}

/// The smoothed fields the montage draws for a case: at the clearest phase of the window's
/// last two whole cycles (`cd`: the paper's c and d, one cycle apart).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Panels {
    pub grid: usize,
    pub phase: u32,
    /// (cycle, field) in time order.
    pub fields: Vec<(u64, Vec<f64>)>,
}

/// Where a case's files are.
pub struct CaseDir(pub PathBuf);

impl CaseDir {
    pub fn new(out: &Path, case: LayerCase) -> CaseDir {
        CaseDir(out.join(case.name()))
    }
    pub fn summary(&self) -> PathBuf {
        self.0.join("summary.json")
    }
    pub fn trajectory(&self) -> PathBuf {
        self.0.join("trajectory.npz")
    }
    pub fn checkpoint(&self) -> PathBuf {
        self.0.join("checkpoint.toml")
    }
    pub fn panels(&self) -> PathBuf {
        self.0.join("panels.json")
    }
    /// How far the case's checkpoint is: (the cycle it continues from, the case's last cycle),
    /// from [`Checkpoint::progress`](crate::checkpoint::Checkpoint::progress).
    pub fn progress(&self) -> Option<(u64, u64)> {
        match crate::checkpoint::Checkpoint::progress(&self.checkpoint())? {
            (cycle, Some(end)) => Some((cycle, end)),
            (_, None) => None,
        }
    }
    /// The case's record if it is done (summary and trajectory written).
    pub fn finished(&self) -> Option<CaseRecord> {
        let text = std::fs::read_to_string(self.summary()).ok()?;
        let rec: CaseRecord = serde_json::from_str(&text).ok()?;
        (self.trajectory().is_file() && rec.summary.error.is_none() && !rec.summary.interrupted)
            .then_some(rec)
    }
}

/// How a call went.
#[derive(Debug, Default)]
pub struct PatternsOutcome {
    /// Cases done (now or before), in the order asked.
    pub done: Vec<LayerCase>,
    /// Cases stopped by an interrupt, resumable from their checkpoints.
    pub interrupted: Vec<LayerCase>,
    /// Cases that failed, with why.
    pub failed: Vec<(LayerCase, String)>,
}

/// The setup of `case` with `sets` on top of the layer's defaults.
pub fn case_setup(case: LayerCase, sets: &[(String, toml::Value)]) -> Result<Setup, ConfigError> {
    let info = scene::find("layer")?;
    let mut overrides = toml::Table::new();
    overrides.insert("case".into(), toml::Value::String(case.name().into()));
    for (k, v) in sets {
        if k == "case" {
            return Err(ConfigError::Invalid(
                "--set case: give the panels with --case".into(),
            ));
        }
        overrides.insert(k.clone(), v.clone());
    }
    let params = (info.defaults)().with_overrides(&overrides)?;
    if params.case != Some(case) {
        return Err(ConfigError::Invalid(format!(
            "case {case}: the overrides change its drive (gamma, f_star or frequency), so it is no \
             longer the panel"
        )));
    }
    scene::build(info, &params)
}

/// Run the cases (those done before are kept), then write the report of every case done in
/// `spec.out`. Each case's setup is checked before anything runs.
pub fn run(
    spec: &PatternsSpec,
    log: &(dyn Fn(&str) + Sync),
) -> Result<PatternsOutcome, PatternsError> {
    let setups = spec
        .cases
        .iter()
        .map(|&c| case_setup(c, &spec.sets).map(|s| (c, s)))
        .collect::<Result<Vec<_>, _>>()?;
    create_dir(&spec.out)?;
    let outcome = Mutex::new(PatternsOutcome::default());
    let next = AtomicUsize::new(0);
    let report_lock = Mutex::new(());
    let jobs = spec.jobs.clamp(1, setups.len().max(1));
    log(&format!(
        "patterns: {} case(s) on {jobs} job(s) into {}",
        setups.len(),
        spec.out.display()
    ));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                if spec.stop.load(Ordering::Relaxed) {
                    return;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some((case, setup)) = setups.get(k) else {
                    return;
                };
                let result = run_case(spec, *case, setup, log);
                if let Ok(CaseEnd::Ran) = result {
                    // The report shows a case as soon as it is done, not only when the call's
                    // last case is (a chain of cases runs for days); one writer at a time.
                    let _one = report_lock.lock();
                    if let Err(e) = write_report(&spec.out) {
                        log(&format!(
                            "case {case}: the report could not be written: {e}"
                        ));
                    }
                }
                if let Ok(mut o) = outcome.lock() {
                    match result {
                        Ok(CaseEnd::Ran | CaseEnd::Kept) => o.done.push(*case),
                        Ok(CaseEnd::Interrupted) => o.interrupted.push(*case),
                        Err(e) => {
                            log(&format!("case {case}: failed: {e}"));
                            o.failed.push((*case, e.to_string()));
                        }
                    }
                }
            });
        }
    });
    let mut outcome = outcome.into_inner().unwrap_or_default();
    let order = |c: &LayerCase| spec.cases.iter().position(|x| x == c);
    outcome.done.sort_by_key(order);
    write_report(&spec.out).map_err(PatternsError::Report)?;
    Ok(outcome)
}

/// How a call left a case.
enum CaseEnd {
    /// Done by this call.
    Ran,
    /// Done before, kept.
    Kept,
    /// Stopped with a checkpoint, to be continued.
    Interrupted,
}

/// Run (or continue, or skip) one case.
fn run_case(
    spec: &PatternsSpec,
    case: LayerCase,
    setup: &Setup,
    log: &(dyn Fn(&str) + Sync),
) -> Result<CaseEnd, PatternsError> {
    let dir = CaseDir::new(&spec.out, case);
    if dir.finished().is_some() {
        log(&format!("case {case}: done before, kept"));
        return Ok(CaseEnd::Kept);
    }
    create_dir(&dir.0)?;
    let _lock = CaseLock::take(&dir.0)?;
    let export_cycles = case.info().export_cycles.min(setup.params.cycles);
    let (setup, start, length) = case_start(&dir, case, setup, log)?;
    let start_cycle = match &start {
        Start::Resume { sim, .. } => sim.time().cycle,
        Start::Fresh => 0,
    };
    let record = spec.record.then(|| RecordConfig {
        out: Some(dir.0.join(format!("layer-from-{start_cycle}.rrd"))),
        frames: FrameSchedule::Rate,
        log_events: false,
        ..RecordConfig::default()
    });
    let end = setup.params.cycles;
    let mut progress = CaseProgress::new(case, end, log);
    let mut cpu = CpuClock::new(matches!(start, Start::Fresh));
    let plan = RunPlan {
        start,
        record,
        checkpoint: Some(Checkpointing {
            path: dir.checkpoint(),
            every: spec.checkpoint_every.max(1),
        }),
        trajectory: Some(TrajectoryPlan {
            path: dir.trajectory(),
            cycles: export_cycles,
        }),
        stop: spec.stop.clone(),
        ..RunPlan::new(setup, length)
    };
    let done = plan::execute(plan, &mut [&mut progress, &mut cpu])?;
    if let Some(Err(e)) = &done.recording {
        log(&format!("case {case}: the recording failed: {e}"));
    }
    if done.summary.interrupted {
        log(&format!(
            "case {case}: interrupted at {} cycles; run again to continue from {}",
            done.summary.cycles,
            dir.checkpoint().display()
        ));
        return Ok(CaseEnd::Interrupted);
    }
    let record = CaseRecord {
        case,
        wall_time_total_s: progress.total_wall_s(),
        cpu_time: Some(cpu.total()),
        settled_cycle: end - export_cycles,
        export_cycles,
        summary: done.summary.clone(),
    };
    save_case(&dir, &done, record, log)?;
    Ok(CaseEnd::Ran)
}

/// Where a case starts: its checkpoint (of a run with the same parameters), or afresh.
fn case_start(
    dir: &CaseDir,
    case: LayerCase,
    setup: &Setup,
    log: &(dyn Fn(&str) + Sync),
) -> Result<(Setup, Start, RunLength), PatternsError> {
    if !dir.checkpoint().is_file() {
        log(&format!(
            "case {case}: Gamma = {}, f* = {}, N = {}, {} cycles from a fresh start",
            setup.params.gamma,
            setup.params.f_star.unwrap_or(0.0),
            setup.params.n,
            setup.params.cycles
        ));
        return Ok((
            setup.clone(),
            Start::Fresh,
            RunLength::Cycles(setup.params.cycles),
        ));
    }
    let (resumed, start, length) = plan::resume(&dir.checkpoint(), None, None, 0.0)?;
    if resumed.params != setup.params {
        return Err(PatternsError::Case {
            case,
            message: format!(
                "the checkpoint {} is of a run with other parameters; use another --out, or \
                 remove {}",
                dir.checkpoint().display(),
                dir.0.display()
            ),
        });
    }
    let at = match &start {
        Start::Resume { sim, .. } => sim.time().cycle,
        Start::Fresh => 0,
    };
    log(&format!(
        "case {case}: resuming at cycle {at} of {}",
        setup.params.cycles
    ));
    Ok((resumed, start, length))
}

/// A finished case's files: its panels and its record (the run's error, if it stopped on
/// one, instead).
fn save_case(
    dir: &CaseDir,
    done: &plan::Executed,
    record: CaseRecord,
    log: &(dyn Fn(&str) + Sync),
) -> Result<(), PatternsError> {
    let case = record.case;
    let err = |message: String| PatternsError::Case { case, message };
    if let Some(e) = &done.summary.error {
        return Err(err(format!(
            "the run stopped at {} cycles: {e} (its last checkpoint is {})",
            done.summary.cycles,
            dir.checkpoint().display()
        )));
    }
    if !done.trajectory_written {
        return Err(err("the run ended without its trajectory".into()));
    }
    if let Some(watch) = &done.patterns {
        let panels = panels_of(watch, record.settled_cycle + record.export_cycles);
        let text = serde_json::to_string(&panels).map_err(|e| err(e.to_string()))?;
        write_atomic(&dir.panels(), &text)?;
    }
    let text = serde_json::to_string_pretty(&record).map_err(|e| err(e.to_string()))?;
    write_atomic(&dir.summary(), &text)?;
    log(&format!(
        "case {case}: done, {} collisions in {:.0} s of wall time",
        record.summary.collisions, record.wall_time_total_s
    ));
    Ok(())
}

/// The montage's fields: the clearest phase of the window, in its last two whole cycles.
fn panels_of(watch: &crate::pattern::PatternWatch, end: u64) -> Panels {
    let summary = watch.summary();
    let phase = summary.as_ref().map_or(0, |s| s.clearest.phase);
    let mut grid = 0;
    let fields = watch
        .window_fields()
        .filter(|(f, _)| f.phase == phase && f.cycle + 2 >= end && f.cycle < end)
        .map(|(f, field)| {
            grid = field.n;
            (f.cycle, field.values.clone())
        })
        .collect();
    Panels {
        grid,
        phase,
        fields,
    }
}

/// A case's progress on stderr (about once a minute, at cycle boundaries: its cycle, collisions,
/// rate, most negative gap so far and time to go) and its wall time over every call (kept in
/// checkpoints).
struct CaseProgress<'a> {
    case: LayerCase,
    end: u64,
    log: &'a (dyn Fn(&str) + Sync),
    started: Instant,
    last: Instant,
    /// Wall seconds of the calls before this one (from the checkpoint).
    before_s: f64,
    first: Option<(u64, u64)>,
}

impl<'a> CaseProgress<'a> {
    fn new(case: LayerCase, end: u64, log: &'a (dyn Fn(&str) + Sync)) -> CaseProgress<'a> {
        CaseProgress {
            case,
            end,
            log,
            started: Instant::now(),
            last: Instant::now(),
            before_s: 0.0,
            first: None,
        }
    }

    fn total_wall_s(&self) -> f64 {
        self.before_s + self.started.elapsed().as_secs_f64()
    }
}

impl Observer for CaseProgress<'_> {
    fn observe(&mut self, obs: &Observation<'_>) {
        if obs.phase != Some(0) {
            return;
        }
        let collisions = obs.stats.total_collisions();
        let (c0, n0) = *self.first.get_or_insert((obs.time.cycle, collisions));
        if self.last.elapsed().as_secs() < 60 {
            return;
        }
        self.last = Instant::now();
        let wall = self.started.elapsed().as_secs_f64();
        let rate = (collisions - n0) as f64 / wall.max(1e-9);
        let per_cycle = wall / (obs.time.cycle - c0).max(1) as f64;
        let eta_min = per_cycle * self.end.saturating_sub(obs.time.cycle) as f64 / 60.0;
        (self.log)(&format!(
            "case {}: cycle {} of {}, {collisions} collisions, {rate:.3e}/s, min gap {:.1e} d, \
             about {eta_min:.0} min to go",
            self.case, obs.time.cycle, self.end, obs.stats.min_gap
        ));
    }

    fn save(&self) -> Option<(String, toml::Value)> {
        Some((
            "patterns_wall_time".into(),
            toml::Value::Float(self.total_wall_s()),
        ))
    }

    fn load(&mut self, _name: &str, state: &toml::Value) -> Result<(), String> {
        self.before_s = state
            .as_float()
            .ok_or_else(|| "the saved wall time is not a number".to_string())?;
        Ok(())
    }
}

/// The CPU time of the simulation thread over the calls that ran a case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CpuTime {
    pub seconds: f64,
    /// Whether every call was measured (checkpoints of older versions keep only the wall
    /// time): if not, `seconds` is a lower bound.
    pub complete: bool,
}

/// The CPU time of the simulation thread over every call that ran a case, kept in checkpoints
/// beside the wall time: the wall time of a case depends on what else the machine ran, its CPU
/// time much less.
struct CpuClock {
    /// The thread's CPU time when this call began (`None`: the clock is not available).
    started: Option<f64>,
    /// The calls before this one.
    before: CpuTime,
}

impl CpuClock {
    /// `fresh`: the case starts from nothing; otherwise the earlier calls' time comes from the
    /// checkpoint, and stays unmeasured if the checkpoint has none.
    fn new(fresh: bool) -> CpuClock {
        CpuClock {
            started: thread_cpu_s(),
            before: CpuTime {
                seconds: 0.0,
                complete: fresh,
            },
        }
    }

    fn total(&self) -> CpuTime {
        let now = self.started.zip(thread_cpu_s()).map(|(a, b)| b - a);
        CpuTime {
            seconds: self.before.seconds + now.unwrap_or(0.0),
            complete: self.before.complete && now.is_some(),
        }
    }
}

impl Observer for CpuClock {
    fn save(&self) -> Option<(String, toml::Value)> {
        let t = self.total();
        let mut table = toml::Table::new();
        table.insert("seconds".into(), toml::Value::Float(t.seconds));
        table.insert("complete".into(), toml::Value::Boolean(t.complete));
        Some(("patterns_cpu_time".into(), toml::Value::Table(table)))
    }

    fn load(&mut self, _name: &str, state: &toml::Value) -> Result<(), String> {
        let seconds = state
            .get("seconds")
            .and_then(toml::Value::as_float)
            .filter(|s| s.is_finite() && *s >= 0.0);
        let complete = state.get("complete").and_then(toml::Value::as_bool);
        let (Some(seconds), Some(complete)) = (seconds, complete) else {
            return Err(
                "the saved CPU time is not a table of `seconds` (>= 0) and `complete`".into(),
            );
        };
        self.before = CpuTime { seconds, complete };
        Ok(())
    }
}

/// The calling thread's CPU time in seconds (`CLOCK_THREAD_CPUTIME_ID`), `None` if the system
/// does not give it.
fn thread_cpu_s() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}
