//! The run driver: advances a scene's simulation to a schedule of observation times (frames for
//! the recorder, sampling phases for the measurements, a ledger audit every period), hands
//! snapshots and collisions to observers, shows progress, honours interrupts, and builds the
//! JSON summary.
//!
//! Owns the schedule and the summary; does no file I/O itself (the CLI writes the summary, the
//! recorder writes recordings).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::config::{Params, VelocityEstimator};
use crate::engine::{
    CollisionKind, CollisionRecord, ParticleState, SimError, SimTime, Simulation, Sink, Stats,
};
use crate::scene::Setup;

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

/// Collision counts per kind, the summary's `events` object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct EventCounts {
    pub ball_ball: u64,
    pub ball_sidewall: u64,
    pub ball_endwall: u64,
    pub ball_bottom: u64,
    pub ball_lid: u64,
    pub cell_crossing: u64,
    pub tc_elastic: u64,
}

impl EventCounts {
    pub fn from_stats(s: &Stats) -> EventCounts {
        EventCounts {
            ball_ball: s.count(CollisionKind::BallBall),
            ball_sidewall: s.count(CollisionKind::BallSidewall),
            ball_endwall: s.count(CollisionKind::BallEndwall),
            ball_bottom: s.count(CollisionKind::BallBottom),
            ball_lid: s.count(CollisionKind::BallLid),
            cell_crossing: s.cell_crossings,
            tc_elastic: s.tc_elastic,
        }
    }
    pub fn get(&self, k: CollisionKind) -> u64 {
        match k {
            CollisionKind::BallBall => self.ball_ball,
            CollisionKind::BallSidewall => self.ball_sidewall,
            CollisionKind::BallEndwall => self.ball_endwall,
            CollisionKind::BallBottom => self.ball_bottom,
            CollisionKind::BallLid => self.ball_lid,
        }
    }
    pub fn collisions(&self) -> u64 {
        CollisionKind::ALL.iter().map(|&k| self.get(k)).sum()
    }
}

/// Final state of a single-particle scene, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FinalState {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub spin: [f64; 3],
}

/// Numerical diagnostics beyond the required summary fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    pub floor_recoils: u64,
    pub grazing: u64,
    pub repredictions: u64,
    pub max_position_correction_d: f64,
    /// Largest |gap| at a plate or lid collision (the plate root's residual), d. Absent from
    /// summaries written before it existed.
    #[serde(default)]
    pub max_plate_residual_d: f64,
    pub energy_ledger_final_rel_error: f64,
}

/// What a live stream to a viewer (`--connect`) delivered.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LiveStream {
    /// The viewer's address.
    pub url: String,
    /// Whether everything reached the viewer (the stream ended with a successful flush).
    pub delivered: bool,
    /// Whether a viewer accepted the connection at all.
    pub connected: bool,
    /// Why the stream was given up, if it was (the run and the file went on without it).
    pub error: Option<String>,
    /// Messages (chunks of frames or collisions) handed to the connection.
    pub messages_sent: u64,
    /// Messages dropped after the stream was given up.
    pub messages_dropped: u64,
}

/// Drive cycles simulated: a whole number when the run ended on a cycle boundary (always for a
/// run given in cycles), else the fraction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Cycles {
    Whole(u64),
    Fraction(f64),
}

impl Cycles {
    /// At time `t` of a driven (or, `driven` false, undriven: 0) run, `fraction` cycles.
    pub fn at(t: SimTime, driven: bool, fraction: f64) -> Cycles {
        match (driven, t.tau == 0.0) {
            (false, _) => Cycles::Whole(0),
            (true, true) => Cycles::Whole(t.cycle),
            (true, false) => Cycles::Fraction(fraction),
        }
    }

    /// As a number.
    pub fn value(self) -> f64 {
        match self {
            Cycles::Whole(c) => c as f64,
            Cycles::Fraction(f) => f,
        }
    }
}

impl std::fmt::Display for Cycles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cycles::Whole(c) => write!(f, "{c}"),
            Cycles::Fraction(x) => write!(f, "{x:.2}"),
        }
    }
}

/// The JSON summary of a run (schema documented in the README).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub sidewall_version: String,
    pub scene: String,
    pub seed: u64,
    pub parameters: Params,
    pub sim_time_s: f64,
    pub cycles: Cycles,
    pub wall_time_s: f64,
    pub events: EventCounts,
    pub collisions: u64,
    pub events_per_second: f64,
    pub min_gap_d: f64,
    pub escapes: u64,
    pub energy_ledger_max_rel_error: f64,
    pub interrupted: bool,
    pub error: Option<String>,
    pub diagnostics: Diagnostics,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub final_state: Option<FinalState>,
    /// The band measurement (`analysis::MeasurementSummary`), for scenes that measure.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub measurement: Option<serde_json::Value>,
    /// The layer's patterns (`pattern::PatternSummary`), for the layer scene.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub patterns: Option<serde_json::Value>,
    /// The live stream to a viewer, when one was asked for (`--connect`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub live_stream: Option<LiveStream>,
}

impl Summary {
    /// One line for the terminal: what was simulated, how fast, the collisions by kind and the
    /// accuracy measures.
    pub fn report_line(&self) -> String {
        let e = &self.events;
        format!(
            "{}: {:.4} s simulated in {:.2} s: {} collisions ({:.3e}/s): ball-ball {}, sidewall {}, \
             endwall {}, bottom {}, lid {}; min gap {:.2e} d; ledger error {:.2e}",
            self.scene,
            self.sim_time_s,
            self.wall_time_s,
            self.collisions,
            self.events_per_second,
            e.ball_ball,
            e.ball_sidewall,
            e.ball_endwall,
            e.ball_bottom,
            e.ball_lid,
            self.min_gap_d,
            self.energy_ledger_max_rel_error,
        )
    }

    /// The summary without its timing fields, for determinism checks.
    pub fn without_timings(&self) -> Summary {
        Summary {
            wall_time_s: 0.0,
            events_per_second: 0.0,
            ..self.clone()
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

/// Where a run is in its schedule of observations; saved in checkpoints so that a resumed run
/// observes exactly what the uninterrupted run would have.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Index of the next frame (frame k is at k / frame_rate).
    pub next_frame: u64,
    /// Next sampling phase: (cycle, phase index).
    pub next_sample: (u64, u64),
    /// Displacement estimator: the next sample whose first frame is still to be taken.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_first_frame: Option<(u64, u64)>,
    /// Displacement estimator: samples whose first frame is taken, in time order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub open: Vec<OpenSample>,
}

/// A sample of the displacement estimator waiting for its instant or its second frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpenSample {
    pub cycle: u64,
    pub phase: u64,
    pub before: Vec<ParticleState>,
    /// The states at the sampling instant, once reached.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<Vec<ParticleState>>,
}

impl Schedule {
    /// The schedule of a run starting now: frame 0 and phase 0 of cycle 0 at t = 0.
    pub fn starting_at(now: SimTime, period: f64, frame_step: f64, phases: u32) -> Schedule {
        let t0 = now.absolute(period);
        // The first frame at or after now (a run resumed exactly on a frame instant, as one
        // ending on a cycle boundary is, records that instant).
        let next_frame = if t0 == 0.0 || !frame_step.is_finite() {
            0
        } else {
            // Within the driver's frame tolerance of a frame instant, that frame.
            let k = t0 / frame_step;
            if (k.round() - k).abs() * frame_step <= 1e-9 * period {
                k.round() as u64
            } else {
                k.ceil() as u64
            }
        };
        let sample_period = period / phases as f64;
        let j = if now.tau == 0.0 {
            0
        } else {
            (now.tau / sample_period).floor() as u64 + 1
        };
        Schedule {
            next_frame,
            next_sample: (now.cycle, j),
            next_first_frame: None,
            open: Vec::new(),
        }
    }

    /// Prepare for the displacement estimator with frames `half` (reduced) before and after
    /// each sample: the first sample whose first frame is not before `now`.
    fn start_displacement(&mut self, now: SimTime, period: f64, phases: u32, half: f64) {
        if self.next_first_frame.is_some() || !self.open.is_empty() {
            return; // resumed: the checkpoint holds where it was
        }
        let sample_period = period / phases as f64;
        let mut k = self.next_sample;
        loop {
            if k.1 >= phases as u64 {
                k = (k.0 + 1, 0);
            }
            let t = SimTime {
                cycle: k.0,
                tau: k.1 as f64 * sample_period,
            };
            if t.shifted(-half, period).is_some_and(|f| f >= now) {
                break;
            }
            k.1 += 1;
        }
        self.next_first_frame = Some(k);
    }
}

/// Called at checkpoint times with the simulation, the schedule and the observers.
pub type CheckpointFn<'a> =
    dyn FnMut(&Simulation, &Schedule, &[&mut dyn Observer]) -> Result<(), String> + 'a;

/// Run an existing simulation (fresh or resumed) up to `opts.duration_s` of absolute time.
/// `schedule` continues a checkpointed run (`None`: start from the simulation's time).
/// Every `opts.checkpoint_every` cycles `checkpoint` is called at the cycle boundary.
pub fn run_sim(
    setup: &Setup,
    sim: &mut Simulation,
    schedule: Option<Schedule>,
    opts: &RunOptions,
    observers: &mut [&mut dyn Observer],
    mut checkpoint: Option<&mut CheckpointFn<'_>>,
) -> Summary {
    let started = Instant::now();
    let t_unit = setup.units.time;
    let period = setup.world.period;
    let period_s = period * t_unit;
    let end_s = opts.duration_s;
    // Samples are taken in [start, end): the instant of the end itself belongs to what follows
    // (a resumed run takes it), so the number of samples never depends on rounding.
    let end = match opts.end_cycle {
        Some(cycle) => SimTime { cycle, tau: 0.0 },
        None => SimTime::from_absolute(end_s / t_unit, period),
    };
    let phases = setup.params.phases.max(1);
    let sample_period = period / phases as f64;
    let frame_step = if opts.frame_rate > 0.0 {
        1.0 / opts.frame_rate / t_unit
    } else {
        f64::INFINITY
    };
    sim.stop_on(opts.stop.clone());
    let mut sched =
        schedule.unwrap_or_else(|| Schedule::starting_at(sim.time(), period, frame_step, phases));
    // Half the frame interval of the displacement estimator (reduced), if it is used.
    let half = (opts.samples && setup.params.velocity_estimator == VelocityEstimator::Displacement)
        .then(|| 0.5 * setup.params.frame_interval / t_unit);
    if let Some(h) = half {
        sched.start_displacement(sim.time(), period, phases, h);
    }
    let sample_time = |(cycle, j): (u64, u64)| SimTime {
        cycle,
        tau: j as f64 * sample_period,
    };
    let collisions_at_start = sim.stats().total_collisions();
    let mut states = Vec::with_capacity(sim.len());
    let mut error = None;
    let mut interrupted = false;
    let mut bar: Option<indicatif::ProgressBar> = None;
    loop {
        // The next scheduled time: a frame, a sample, a period boundary (audit), or the end.
        let now = sim.time();
        if sched.next_sample.1 >= phases as u64 {
            sched.next_sample = (sched.next_sample.0 + 1, 0);
        }
        let sample_t = sample_time(sched.next_sample);
        // The displacement estimator's next first frame and next second frame.
        let mut first_t = None;
        let mut second_t = None;
        if let Some(h) = half {
            if let Some(k) = &mut sched.next_first_frame {
                if k.1 >= phases as u64 {
                    *k = (k.0 + 1, 0);
                }
                first_t = sample_time(*k).shifted(-h, period);
            }
            second_t = sched
                .open
                .first()
                .filter(|o| o.at.is_some())
                .and_then(|o| sample_time((o.cycle, o.phase)).shifted(h, period));
        }
        let frame_abs = sched.next_frame as f64 * frame_step;
        let frame_t = if frame_abs.is_finite() {
            SimTime::from_absolute(frame_abs, period)
        } else {
            end
        };
        let boundary = SimTime {
            cycle: now.cycle + 1,
            tau: 0.0,
        };
        let mut target = end;
        for cand in [
            Some(sample_t),
            Some(frame_t),
            Some(boundary),
            first_t,
            second_t,
        ]
        .into_iter()
        .flatten()
        {
            if cand < target {
                target = cand;
            }
        }
        if target < now {
            target = now;
        }
        let mut fan = Fanout(observers);
        match sim.advance(target, &mut fan) {
            Ok(()) => {}
            Err(SimError::Stopped { .. }) => {
                interrupted = true;
                break;
            }
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
        let at_sample = target == sample_t && target < end;
        let is_sample = opts.samples && at_sample;
        let is_frame =
            frame_abs.is_finite() && (target.absolute(period) - frame_abs).abs() <= 1e-9 * period;
        let at_boundary = target.tau == 0.0;
        if at_boundary || target == end {
            if let Err(e) = sim.audit() {
                error = Some(e.to_string());
            }
        }
        let is_first = first_t == Some(target);
        let is_second = second_t == Some(target);
        if is_sample || is_frame || is_first || is_second {
            sim.snapshot(&mut states);
        }
        if half.is_some() {
            // Displacement estimator: the first frame opens a sample, its instant is kept,
            // and the second frame delivers it.
            if is_first {
                if let Some(k) = sched.next_first_frame {
                    sched.open.push(OpenSample {
                        cycle: k.0,
                        phase: k.1,
                        before: states.clone(),
                        at: None,
                    });
                    sched.next_first_frame = Some((k.0, k.1 + 1));
                }
            }
            if is_sample {
                let k = sched.next_sample;
                if let Some(o) = sched
                    .open
                    .iter_mut()
                    .find(|o| (o.cycle, o.phase) == k && o.at.is_none())
                {
                    o.at = Some(states.clone());
                }
            }
            if is_frame {
                let obs = Observation {
                    time: target,
                    time_s: target.absolute(period) * t_unit,
                    frame: true,
                    phase: None,
                    states: &states,
                    stats: sim.stats(),
                    displacement: None,
                };
                for o in observers.iter_mut() {
                    o.observe(&obs);
                }
            }
            if is_second {
                let done = sched.open.remove(0);
                let at_t = sample_time((done.cycle, done.phase));
                let obs = Observation {
                    time: at_t,
                    time_s: at_t.absolute(period) * t_unit,
                    frame: false,
                    phase: Some(done.phase as u32),
                    states: done.at.as_deref().unwrap_or(&states),
                    stats: sim.stats(),
                    displacement: half.map(|h| Displacement {
                        before: &done.before,
                        after: &states,
                        interval: 2.0 * h,
                    }),
                };
                for o in observers.iter_mut() {
                    o.observe(&obs);
                }
            }
        } else if is_sample || is_frame {
            let obs = Observation {
                time: target,
                time_s: target.absolute(period) * t_unit,
                frame: is_frame,
                phase: is_sample.then_some(sched.next_sample.1 as u32),
                states: &states,
                stats: sim.stats(),
                displacement: None,
            };
            for o in observers.iter_mut() {
                o.observe(&obs);
            }
        }
        if at_sample {
            sched.next_sample.1 += 1;
        }
        if is_frame {
            sched.next_frame += 1;
        }
        if error.is_some() {
            break;
        }
        if let Some(msg) = observers.iter().find_map(|o| o.failed()) {
            error = Some(msg);
            break;
        }
        if target >= end {
            break;
        }
        if opts.checkpoint_every > 0 && at_boundary && target.cycle % opts.checkpoint_every == 0 {
            if let Some(cp) = checkpoint.as_mut() {
                if let Err(e) = cp(sim, &sched, observers) {
                    error = Some(format!("checkpoint failed: {e}"));
                    break;
                }
            }
        }
        if opts.stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        if opts.progress && bar.is_none() && started.elapsed() > Duration::from_secs(1) {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {percent:>3}% sim {msg} (eta {eta})",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar = Some(b);
        }
        if let Some(b) = &bar {
            let t = target.absolute(period) * t_unit;
            b.set_position((1000.0 * t / end_s).min(1000.0) as u64);
            b.set_message(format!("{t:.3}/{end_s:.3} s"));
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    // A last checkpoint where the run ended (its end, or the interrupt), so that it can be
    // extended or continued.
    if opts.checkpoint_every > 0 && error.is_none() {
        if let Some(cp) = checkpoint.as_mut() {
            if let Err(e) = cp(sim, &sched, observers) {
                error = Some(format!("checkpoint failed: {e}"));
            }
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let stats = sim.stats();
    let events = EventCounts::from_stats(stats);
    let sim_time_s = sim.time().absolute(period) * t_unit;
    let final_state = setup.single_particle().then(|| {
        let s = sim.state(0);
        let u = &setup.units;
        FinalState {
            position: (s.r * u.length).to_array(),
            velocity: (s.v * u.velocity()).to_array(),
            spin: (s.w / u.time).to_array(),
        }
    });
    Summary {
        sidewall_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: setup.scene.to_string(),
        seed: setup.params.seed,
        parameters: setup.params.clone(),
        sim_time_s,
        cycles: Cycles::at(
            sim.time(),
            setup.params.frequency > 0.0,
            sim_time_s / period_s,
        ),
        wall_time_s: wall,
        events,
        collisions: events.collisions(),
        events_per_second: if wall > 0.0 {
            (events.collisions() - collisions_at_start) as f64 / wall
        } else {
            0.0
        },
        min_gap_d: stats.min_gap,
        escapes: stats.escapes,
        energy_ledger_max_rel_error: sim.ledger().max_rel_error,
        interrupted,
        error,
        diagnostics: Diagnostics {
            floor_recoils: stats.floor_recoils,
            grazing: stats.grazing,
            repredictions: stats.repredictions,
            max_position_correction_d: stats.max_correction,
            max_plate_residual_d: stats.max_plate_residual,
            energy_ledger_final_rel_error: sim.ledger().last_rel_error,
        },
        final_state,
        measurement: None,
        patterns: None,
        live_stream: None,
    }
}
