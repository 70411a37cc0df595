//! The loop of a run: advance the engine to the schedule's next stop, audit at period
//! boundaries, hand the observers what is due, checkpoint, honour interrupts, show progress,
//! and sum up where it ended.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::schedule::{Due, Instants, Stop};
use super::{
    Displacement, Fanout, Observation, Observer, OpenSample, RunOptions, Schedule, Summary,
};
use crate::engine::{ParticleState, SimError, SimTime, Simulation};
use crate::scene::Setup;

/// Called at checkpoint times with the simulation, the schedule and the observers.
pub type CheckpointFn<'a> =
    dyn FnMut(&Simulation, &Schedule, &[&mut dyn Observer]) -> Result<(), String> + 'a;

/// How the loop ended.
enum Ending {
    Finished,
    Interrupted,
    Failed(String),
}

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
    let at = Instants::of(setup, opts);
    sim.stop_on(opts.stop.clone());
    let mut sched = schedule
        .unwrap_or_else(|| Schedule::starting_at(sim.time(), at.period, at.frame_step, at.phases));
    if let Some(h) = at.half {
        sched.start_displacement(sim.time(), at.period, at.phases, h);
    }
    let collisions_at_start = sim.stats().total_collisions();
    let mut states = Vec::with_capacity(sim.len());
    let mut progress = Progress::new(opts.progress, opts.duration_s, started);
    let ending = loop {
        let stop = sched.next_stop(&at, sim.time());
        match sim.advance(stop.target, &mut Fanout(observers)) {
            Ok(()) => {}
            Err(SimError::Stopped { .. }) => break Ending::Interrupted,
            Err(e) => break Ending::Failed(e.to_string()),
        }
        let due = stop.due(&at, opts.samples);
        let audit = if due.boundary || stop.target == at.end {
            sim.audit().err()
        } else {
            None
        };
        observe(&at, &mut sched, &stop, due, sim, &mut states, observers);
        if let Some(e) = audit {
            break Ending::Failed(e.to_string());
        }
        if let Some(msg) = observers.iter().find_map(|o| o.failed()) {
            break Ending::Failed(msg);
        }
        if stop.target >= at.end {
            break Ending::Finished;
        }
        let every = opts.checkpoint_every;
        if every > 0 && due.boundary && stop.target.cycle.is_multiple_of(every) {
            if let Some(cp) = checkpoint.as_mut() {
                if let Err(e) = cp(sim, &sched, observers) {
                    break Ending::Failed(format!("checkpoint failed: {e}"));
                }
            }
        }
        if opts.stop.load(Ordering::Relaxed) {
            break Ending::Interrupted;
        }
        progress.show(at.seconds(stop.target));
    };
    progress.finish();
    let (interrupted, mut error) = match ending {
        Ending::Finished => (false, None),
        Ending::Interrupted => (true, None),
        Ending::Failed(e) => (false, Some(e)),
    };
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
    Summary::of_run(setup, sim, wall, collisions_at_start, interrupted, error)
}

/// Hand the observers what is due at `stop` (taking the snapshot it needs) and move the
/// schedule past it. With the displacement estimator a sample's first frame opens it, its
/// instant is kept, and its second frame delivers it with both frames.
fn observe(
    at: &Instants,
    sched: &mut Schedule,
    stop: &Stop,
    due: Due,
    sim: &Simulation,
    states: &mut Vec<ParticleState>,
    observers: &mut [&mut dyn Observer],
) {
    if due.sample || due.frame || due.first || due.second {
        sim.snapshot(states);
    }
    let target = stop.target;
    let mut tell = |time: SimTime, frame, phase, states: &[ParticleState], displacement| {
        let obs = Observation {
            time,
            time_s: at.seconds(time),
            frame,
            phase,
            states,
            stats: sim.stats(),
            displacement,
        };
        for o in observers.iter_mut() {
            o.observe(&obs);
        }
    };
    if let Some(h) = at.half {
        if due.first {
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
        if due.sample {
            let k = sched.next_sample;
            if let Some(o) = sched
                .open
                .iter_mut()
                .find(|o| (o.cycle, o.phase) == k && o.at.is_none())
            {
                o.at = Some(states.clone());
            }
        }
        if due.frame {
            tell(target, true, None, states, None);
        }
        if due.second {
            let done = sched.open.remove(0);
            let displacement = Displacement {
                before: &done.before,
                after: states.as_slice(),
                interval: 2.0 * h,
            };
            tell(
                at.sample_time((done.cycle, done.phase)),
                false,
                Some(done.phase as u32),
                done.at.as_deref().unwrap_or(states.as_slice()),
                Some(displacement),
            );
        }
    } else if due.sample || due.frame {
        let phase = due.sample.then_some(sched.next_sample.1 as u32);
        tell(target, due.frame, phase, states, None);
    }
    if due.phase {
        sched.next_sample.1 += 1;
    }
    if due.frame {
        sched.next_frame += 1;
    }
}

/// A progress bar on stderr, shown once a run has taken more than a second.
struct Progress {
    wanted: bool,
    end_s: f64,
    started: Instant,
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    fn new(wanted: bool, end_s: f64, started: Instant) -> Progress {
        Progress {
            wanted,
            end_s,
            started,
            bar: None,
        }
    }

    /// The run has reached `t` s of simulated time.
    fn show(&mut self, t: f64) {
        if self.wanted && self.bar.is_none() && self.started.elapsed() > Duration::from_secs(1) {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {percent:>3}% sim {msg} (eta {eta})",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            self.bar = Some(b);
        }
        if let Some(b) = &self.bar {
            let end_s = self.end_s;
            b.set_position((1000.0 * t / end_s).min(1000.0) as u64);
            b.set_message(format!("{t:.3}/{end_s:.3} s"));
        }
    }

    fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}
