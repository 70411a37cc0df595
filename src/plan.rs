//! The composition root: a validated [`RunPlan`] (which scene, from where, how long, which
//! outputs) and the one [`execute`] that wires the run driver, the recorder, the band
//! measurement and checkpoints together for it. `run`, `resume`, `sweep`, `bench` and
//! `reproduce` all run MD scenes through here; the map model has its own, much smaller, entry
//! ([`crate::map::run_scene`]).
//!
//! Owns the wiring only: the CLI decides the paths and prints, the run driver advances the
//! simulation, the observers do their own work.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::analysis::{AnalysisError, MeasureOptions, Measurement, MeasurementResult};
use crate::checkpoint::{Checkpoint, CheckpointError};
use crate::config::ConfigError;
use crate::engine::{SimError, SimTime, Simulation};
use crate::pattern::PatternWatch;
use crate::record::{FrameSchedule, RecordConfig, RecordError, RecordStats, Recorder};
use crate::run::{run_sim, Observation, Observer, RunOptions, Schedule, Summary};
use crate::scene::{SceneKind, Setup};
use crate::trajectory::{TrajectoryError, TrajectoryExport};

/// How long a run goes, as asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunLength {
    /// To the end of this many drive cycles.
    Cycles(u64),
    /// To this absolute simulated time, s.
    Seconds(f64),
}

impl RunLength {
    /// The length from `--cycles`/`--duration` (at most one given), else the scene's own
    /// `duration` or `cycles`; checked: cycles at least 1 and only for driven scenes, seconds
    /// finite and positive.
    pub fn from_flags(
        cycles: Option<u64>,
        duration: Option<f64>,
        setup: &Setup,
    ) -> Result<RunLength, ConfigError> {
        let p = &setup.params;
        let length = match (duration, cycles) {
            (Some(d), _) => RunLength::Seconds(d),
            (None, Some(c)) => RunLength::Cycles(c),
            (None, None) => match p.duration {
                Some(d) => RunLength::Seconds(d),
                None if p.frequency > 0.0 => RunLength::Cycles(p.cycles),
                None => RunLength::Seconds(1.0),
            },
        };
        length.validate(setup)?;
        Ok(length)
    }

    fn validate(&self, setup: &Setup) -> Result<(), ConfigError> {
        match *self {
            RunLength::Cycles(0) => Err(ConfigError::OutOfRange {
                key: "cycles",
                value: "0".into(),
                allowed: "at least 1".into(),
            }),
            RunLength::Cycles(_) if setup.params.frequency <= 0.0 => {
                Err(ConfigError::Invalid(format!(
                    "--cycles: scene `{}` is not driven (frequency = 0); use --duration SECONDS",
                    setup.scene
                )))
            }
            RunLength::Seconds(d) if !(d.is_finite() && d > 0.0) => Err(ConfigError::OutOfRange {
                key: "duration",
                value: d.to_string(),
                allowed: "a finite number > 0 (seconds)".into(),
            }),
            _ => Ok(()),
        }
    }

    /// The end, absolute simulated seconds.
    pub fn seconds(&self, frequency: f64) -> f64 {
        match *self {
            RunLength::Cycles(c) => c as f64 / frequency,
            RunLength::Seconds(s) => s,
        }
    }

    /// The end in whole cycles (rounded; 0 for an undriven scene).
    pub fn cycles(&self, frequency: f64) -> u64 {
        match *self {
            RunLength::Cycles(c) => c,
            RunLength::Seconds(_) if frequency <= 0.0 => 0,
            RunLength::Seconds(s) => (s * frequency).round() as u64,
        }
    }
}

/// Where a run starts.
pub enum Start {
    /// From the scene's initial state.
    Fresh,
    /// From a checkpoint: the engine, where the schedule was, and the observers' saved states.
    Resume {
        sim: Box<Simulation>,
        schedule: Box<Schedule>,
        observers: BTreeMap<String, toml::Value>,
    },
}

/// The benchmark's trajectory export of a layer run's last cycles (docs/physics.md §9.5).
#[derive(Debug, Clone)]
pub struct TrajectoryPlan {
    pub path: PathBuf,
    /// The run's last this many cycles.
    pub cycles: u64,
}

/// The cycles a layer run's patterns and export cover by default: the panel's export cycles
/// (4 or 8), else 4.
pub fn default_window_cycles(setup: &Setup) -> u64 {
    setup.params.case.map_or(4, |c| c.info().export_cycles)
}

/// Checkpoints: where, and how often.
#[derive(Debug, Clone)]
pub struct Checkpointing {
    pub path: PathBuf,
    /// Every this many cycles (and once where the run ends).
    pub every: u64,
}

/// Everything one run needs, validated.
pub struct RunPlan {
    pub setup: Setup,
    pub start: Start,
    pub length: RunLength,
    /// Record to a file and/or a viewer.
    pub record: Option<RecordConfig>,
    pub checkpoint: Option<Checkpointing>,
    /// The paper's band measurement (monolayer scenes), with these options.
    pub measure: Option<MeasureOptions>,
    /// The benchmark's trajectory export (layer scenes; the run must end on a cycle).
    pub trajectory: Option<TrajectoryPlan>,
    /// Frames per simulated second delivered to observers when nothing records (a recording
    /// sets its own, [`RecordConfig::frame_rate`]); 0: none.
    pub frame_rate: f64,
    /// Put the measurement's summary into the run's summary (the CLI's `run`/`resume`; a sweep
    /// keeps the mergeable result instead).
    pub summarize_measurement: bool,
    /// Progress bar on stderr.
    pub progress: bool,
    pub stop: Arc<AtomicBool>,
}

impl RunPlan {
    /// A fresh, quiet run of `setup` for `length`: no recording, no checkpoints, no
    /// measurement, its own stop flag.
    pub fn new(setup: Setup, length: RunLength) -> RunPlan {
        RunPlan {
            setup,
            start: Start::Fresh,
            length,
            record: None,
            checkpoint: None,
            measure: None,
            trajectory: None,
            frame_rate: 0.0,
            summarize_measurement: false,
            progress: false,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }

    /// The band measurement in `blocks` blocks over the run's measured cycles, for the scenes
    /// that measure (the monolayer); none for the others.
    pub fn measured(mut self, blocks: u64) -> RunPlan {
        self.measure = (self.setup.kind == SceneKind::Monolayer).then(|| {
            let total = self.length.cycles(self.setup.params.frequency);
            MeasureOptions::for_run(&self.setup, total, blocks)
        });
        self
    }
}

/// What can stop a run before it starts or after it ends (an engine failure mid-run is not an
/// error here: it ends the run and is reported in the summary's `error`).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    #[error("--npz: {0}")]
    TrajectoryPlan(String),
    #[error("cannot restore {name} from the checkpoint: {message}")]
    Restore { name: String, message: String },
    #[error("{path}: the checkpoint is at t = {now_s} s, already at or past the requested end {end_s} s")]
    PastEnd {
        path: PathBuf,
        now_s: f64,
        end_s: f64,
    },
}

/// A run continued from the checkpoint at `path`: its scene, where it starts, and how long it
/// goes (`cycles`/`duration`: a new end; neither: the original run's end). `frame_rate`: the
/// frame rate the continued run records at (a new rate starts its frames afresh from now).
pub fn resume(
    path: &Path,
    cycles: Option<u64>,
    duration: Option<f64>,
    frame_rate: f64,
) -> Result<(Setup, Start, RunLength), PlanError> {
    let cp = Checkpoint::read(path)?;
    let saved_frame_rate = cp.frame_rate;
    let observers = cp.observers.clone();
    let default_end = match cp.end_cycle {
        Some(c) => RunLength::Cycles(c),
        None => RunLength::Seconds(cp.duration_s),
    };
    let (setup, sim, mut schedule) = cp.resume(path, &mut [])?;
    let length = match (duration, cycles) {
        (None, None) => default_end,
        _ => RunLength::from_flags(cycles, duration, &setup)?,
    };
    let end_s = length.seconds(setup.params.frequency);
    let now_s = sim.time().absolute(setup.world.period) * setup.units.time;
    if end_s <= now_s {
        return Err(PlanError::PastEnd {
            path: path.to_path_buf(),
            now_s,
            end_s,
        });
    }
    if frame_rate != saved_frame_rate {
        let step = 1.0 / frame_rate / setup.units.time;
        schedule.next_frame =
            Schedule::starting_at(sim.time(), setup.world.period, step, setup.params.phases)
                .next_frame;
    }
    let start = Start::Resume {
        sim: Box::new(sim),
        schedule: Box::new(schedule),
        observers,
    };
    Ok((setup, start, length))
}

/// What a run produced.
pub struct Executed {
    /// With `measurement` filled when the plan asked for it, and `live_stream` when it streamed.
    pub summary: Summary,
    /// The band measurement's mergeable result.
    pub measurement: Option<MeasurementResult>,
    /// How recording went, when the plan recorded. An error here leaves the summary valid: the
    /// run itself went to its end.
    pub recording: Option<Result<RecordStats, RecordError>>,
    /// The layer's patterns (their summary is also in `summary.patterns`).
    pub patterns: Option<PatternWatch>,
    /// Whether the trajectory export was written (the run reached its end).
    pub trajectory_written: bool,
}

/// Run `plan`. `extra` observers (a bench's stopwatch, a trace) watch the run before the
/// recorder and the measurement do.
pub fn execute(plan: RunPlan, extra: &mut [&mut dyn Observer]) -> Result<Executed, PlanError> {
    let RunPlan {
        setup,
        start,
        length,
        record,
        checkpoint,
        measure,
        trajectory,
        frame_rate,
        summarize_measurement,
        progress,
        stop,
    } = plan;
    let end_cycle = match length {
        RunLength::Cycles(c) => Some(c),
        RunLength::Seconds(_) => None,
    };
    check_trajectory_plan(trajectory.as_ref(), end_cycle, &setup)?;
    let (mut sim, schedule, restore) = match start {
        Start::Fresh => (setup.simulation()?, None, None),
        Start::Resume {
            sim,
            schedule,
            observers,
        } => (*sim, Some(*schedule), Some(observers)),
    };
    let mut attached = Attached::new(
        &setup,
        record,
        measure,
        trajectory.as_ref(),
        end_cycle.unwrap_or_else(|| length.cycles(setup.params.frequency)),
        checkpoint.is_some(),
    )?;
    let duration_s = length.seconds(setup.params.frequency);
    let opts = RunOptions {
        duration_s,
        frame_rate: attached.frame_rate().unwrap_or(frame_rate),
        samples: attached.wants_samples(),
        progress,
        stop,
        checkpoint_every: checkpoint.as_ref().map_or(0, |c| c.every),
        end_cycle,
    };
    let mut write_checkpoint = |sim: &Simulation, sched: &Schedule, obs: &[&mut dyn Observer]| {
        let Some(c) = &checkpoint else {
            return Ok(());
        };
        Checkpoint::capture(
            &setup,
            sim,
            sched,
            obs,
            (duration_s, opts.end_cycle),
            opts.frame_rate,
            opts.samples,
        )
        .write(&c.path)
        .map_err(|e| e.to_string())
    };
    let mut summary = {
        let mut observers = attached.with(extra);
        if let Some(states) = &restore {
            restore_observers(&mut observers, states)?;
        }
        run_sim(
            &setup,
            &mut sim,
            schedule,
            &opts,
            &mut observers,
            Some(&mut write_checkpoint),
        )
    };
    // The run's end (phase 0 of its last cycle) closes the layer's window; the run's samples
    // leave it to what follows.
    let reached_end = summary.error.is_none()
        && !summary.interrupted
        && end_cycle.is_some_and(|c| sim.time() == SimTime { cycle: c, tau: 0.0 });
    let trajectory_written = reached_end && attached.close_window(&setup, &sim, &mut summary);
    attached.finish(summary, summarize_measurement, trajectory_written)
}

/// The benchmark's export is of a `layer` run given in whole cycles.
fn check_trajectory_plan(
    trajectory: Option<&TrajectoryPlan>,
    end_cycle: Option<u64>,
    setup: &Setup,
) -> Result<(), PlanError> {
    if trajectory.is_none() {
        return Ok(());
    }
    if end_cycle.is_none() {
        return Err(PlanError::TrajectoryPlan(
            "the export covers whole cycles: give the run's length in cycles (--cycles)".into(),
        ));
    }
    if setup.kind != SceneKind::Layer {
        return Err(PlanError::TrajectoryPlan(format!(
            "the benchmark's trajectory is a `layer` export, not one of scene `{}`",
            setup.scene
        )));
    }
    Ok(())
}

/// Give every observer that saved a state in the checkpoint its state back.
fn restore_observers(
    observers: &mut [&mut dyn Observer],
    states: &BTreeMap<String, toml::Value>,
) -> Result<(), PlanError> {
    for ob in observers.iter_mut() {
        if let Some((name, _)) = ob.save() {
            if let Some(state) = states.get(&name) {
                ob.load(&name, state)
                    .map_err(|message| PlanError::Restore { name, message })?;
            }
        }
    }
    Ok(())
}

/// The observers a plan attaches beside the caller's: the recorder, the band measurement, the
/// layer's pattern watch and the benchmark's export.
struct Attached {
    recorder: Option<Recorder>,
    measurement: Option<Measurement>,
    patterns: Option<PatternWatch>,
    export: Option<TrajectoryExport>,
    /// The recording's frame rate, when there is one.
    record_frame_rate: Option<f64>,
}

impl Attached {
    fn new(
        setup: &Setup,
        record: Option<RecordConfig>,
        measure: Option<MeasureOptions>,
        trajectory: Option<&TrajectoryPlan>,
        end: u64,
        checkpointed: bool,
    ) -> Result<Attached, PlanError> {
        let layer = setup.kind == SceneKind::Layer;
        let window = trajectory
            .map_or_else(|| default_window_cycles(setup), |t| t.cycles)
            .min(end);
        // The layer records its samples: one frame per cycle while it settles, every phase in
        // the window (docs/physics.md §9.4).
        let record = record.map(|cfg| match layer {
            true => RecordConfig {
                frames: FrameSchedule::Phases {
                    dense_from_cycle: end - window,
                },
                frame_rate: 0.0,
                ..cfg
            },
            false => cfg,
        });
        Ok(Attached {
            record_frame_rate: record.as_ref().map(|r| r.frame_rate),
            recorder: record
                .as_ref()
                .map(|cfg| Recorder::start(setup, cfg))
                .transpose()?,
            measurement: measure
                .map(|opts| Measurement::new(setup, &opts))
                .transpose()?,
            patterns: layer.then(|| PatternWatch::new(setup, end, window)),
            export: trajectory
                .map(|t| TrajectoryExport::new(setup, &t.path, end, t.cycles, checkpointed)),
        })
    }

    fn frame_rate(&self) -> Option<f64> {
        self.record_frame_rate
    }

    /// Whether any of them reads the samples at the phases of the cycle.
    fn wants_samples(&self) -> bool {
        self.measurement.is_some() || self.patterns.is_some() || self.export.is_some()
    }

    /// The caller's observers first, then these, in the order the run feeds them.
    fn with<'a>(&'a mut self, extra: &'a mut [&mut dyn Observer]) -> Vec<&'a mut dyn Observer> {
        let mut observers: Vec<&mut dyn Observer> = Vec::with_capacity(extra.len() + 4);
        for o in extra.iter_mut() {
            observers.push(&mut **o);
        }
        if let Some(r) = self.recorder.as_mut() {
            observers.push(r);
        }
        if let Some(m) = self.measurement.as_mut() {
            observers.push(m);
        }
        if let Some(p) = self.patterns.as_mut() {
            observers.push(p);
        }
        if let Some(e) = self.export.as_mut() {
            observers.push(e);
        }
        observers
    }

    /// The layer's window ends at the run's end: its last sample goes to the pattern watch,
    /// the recording and the export. Returns whether the export was written (its error goes to
    /// the summary).
    fn close_window(&mut self, setup: &Setup, sim: &Simulation, summary: &mut Summary) -> bool {
        if self.patterns.is_none() && self.export.is_none() {
            return false;
        }
        let mut states = Vec::with_capacity(sim.len());
        sim.snapshot(&mut states);
        let time = sim.time();
        let obs = Observation {
            time,
            time_s: time.absolute(setup.world.period) * setup.units.time,
            frame: false,
            phase: Some(0),
            states: &states,
            stats: sim.stats(),
            displacement: None,
        };
        if let Some(p) = self.patterns.as_mut() {
            p.end(&obs);
        }
        if let Some(r) = self.recorder.as_mut() {
            r.observe(&obs);
        }
        match self.export.take().map(|mut e| e.end(&obs)) {
            Some(Ok(())) => true,
            Some(Err(err)) => {
                summary.error = Some(err.to_string());
                false
            }
            None => false,
        }
    }

    /// The summary completed with what the observers found, and the recording closed.
    fn finish(
        self,
        mut summary: Summary,
        summarize_measurement: bool,
        trajectory_written: bool,
    ) -> Result<Executed, PlanError> {
        drop(self.export);
        if let Some(p) = &self.patterns {
            summary.patterns = p.summary().map(|s| {
                serde_json::to_value(s)
                    .unwrap_or_else(|e| serde_json::json!({ "error": e.to_string() }))
            });
        }
        let measurement = self.measurement.map(Measurement::into_result);
        if let (Some(m), true) = (&measurement, summarize_measurement) {
            // Too few samples (a short run, or one still in its warm-up) is not an error of
            // the run.
            summary.measurement = Some(match m.summary() {
                Ok(s) => serde_json::to_value(s).map_err(|e| {
                    AnalysisError::InvalidParameter(format!("measurement summary: {e}"))
                })?,
                Err(e) => serde_json::json!({ "unavailable": e.to_string() }),
            });
        }
        let recording = self.recorder.map(|r| r.finish(&summary));
        if let Some(Ok(stats)) = &recording {
            summary.live_stream = stats.live.clone();
        }
        Ok(Executed {
            summary,
            measurement,
            recording,
            patterns: self.patterns,
            trajectory_written,
        })
    }
}
