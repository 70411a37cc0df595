//! The run driver: advances a scene's simulation to a schedule of observation times (frames for
//! the recorder, sampling phases for the measurements, a ledger audit every period), hands
//! snapshots and collisions to observers, shows progress, honours interrupts, and builds the
//! JSON summary.
//!
//! Owns the schedule and the summary; does no file I/O itself (the CLI writes the summary, the
//! recorder writes recordings). By job: [`schedule`] says when the run stops next and what is
//! due there, `driver` advances the engine and hands out what is due, [`summary`] is the
//! JSON summary of a run.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::engine::{CollisionRecord, ParticleState, SimError, SimTime, Sink, Stats};
use crate::scene::Setup;

mod driver;
pub mod schedule;
pub mod summary;

pub use driver::{run_sim, CheckpointFn};
pub use schedule::{OpenSample, Schedule};
pub use summary::{Cycles, Diagnostics, EventCounts, FinalState, LiveStream, Summary};

/// One observation: the state of every particle at a scheduled time.
pub struct Observation<'a> {
    pub time: SimTime,
    /// Absolute simulated time, s.
    pub time_s: f64,
    /// Whether this time is a frame of the recorder's frame rate.
    pub frame: bool,
    /// Index of the sampling phase within the cycle, when this is a measurement sample.
    pub phase: Option<u32>,
    /// Particle states, reduced units.
    pub states: &'a [ParticleState],
    pub stats: &'a Stats,
    /// With the displacement estimator, a measurement sample comes with the frames before
    /// and after it (delivered once the later frame is taken; `time` is the sample's).
    pub displacement: Option<Displacement<'a>>,
}

/// The two frames of a displacement estimate, centred on a sample.
#[derive(Clone, Copy)]
pub struct Displacement<'a> {
    pub before: &'a [ParticleState],
    pub after: &'a [ParticleState],
    /// Time between the two frames, reduced units.
    pub interval: f64,
}

/// Something that watches a run: receives every collision and the scheduled observations.
pub trait Observer {
    fn collision(&mut self, _record: &CollisionRecord) {}
    fn observe(&mut self, _obs: &Observation<'_>) {}
    /// Whether the observer has failed and the run should stop (e.g. a full disk).
    fn failed(&self) -> Option<String> {
        None
    }
    /// State to keep in a checkpoint (e.g. measurement accumulators), under a unique name.
    fn save(&self) -> Option<(String, toml::Value)> {
        None
    }
    /// Restore what [`Observer::save`] kept.
    fn load(&mut self, _name: &str, _state: &toml::Value) -> Result<(), String> {
        Ok(())
    }
}

struct Fanout<'a, 'b>(&'a mut [&'b mut dyn Observer]);

impl Sink for Fanout<'_, '_> {
    #[inline]
    fn collision(&mut self, record: &CollisionRecord) {
        for o in self.0.iter_mut() {
            o.collision(record);
        }
    }
}

/// How long and how to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Simulated time to run, s.
    pub duration_s: f64,
    /// Frames per simulated second for frame observations (0: none).
    pub frame_rate: f64,
    /// Whether to take measurement samples at the scene's phases.
    pub samples: bool,
    /// Show a progress bar on stderr (only if the run takes more than a second and stderr is a
    /// terminal).
    pub progress: bool,
    /// Set from a signal handler to stop the run cleanly.
    pub stop: Arc<AtomicBool>,
    /// Call the checkpoint function every this many cycles (0: never).
    pub checkpoint_every: u64,
    /// A run given in whole cycles ends exactly at the start of this cycle (`duration_s` is
    /// then only for the progress bar); `None`: at `duration_s`.
    pub end_cycle: Option<u64>,
}

impl RunOptions {
    /// A quiet run of `duration_s` simulated seconds: no frames, no samples, no progress bar, no
    /// checkpoints, its own stop flag.
    pub fn new(duration_s: f64) -> RunOptions {
        RunOptions {
            duration_s,
            frame_rate: 0.0,
            samples: false,
            progress: false,
            stop: Arc::new(AtomicBool::new(false)),
            checkpoint_every: 0,
            end_cycle: None,
        }
    }
}

/// Run `setup` for `opts.duration_s`, feeding `observers`. Errors only if the initial state is
/// invalid; an engine failure mid-run ends the run and is reported in the summary's `error`.
pub fn run(
    setup: &Setup,
    opts: &RunOptions,
    observers: &mut [&mut dyn Observer],
) -> Result<Summary, SimError> {
    let mut sim = setup.simulation()?;
    Ok(run_sim(setup, &mut sim, None, opts, observers, None))
}
