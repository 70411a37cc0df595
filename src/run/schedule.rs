//! When a run stops next and what is due there: the frames of the recorder, the sampling
//! phases of the measurements, the period boundaries of the ledger audit, the two frames around
//! each sample of the displacement estimator, and the end. [`Schedule`] is where a run is in
//! that sequence (kept in checkpoints); [`Instants`] the fixed spacing of its kinds.

use serde::{Deserialize, Serialize};

use super::RunOptions;
use crate::config::VelocityEstimator;
use crate::engine::{ParticleState, SimTime};
use crate::scene::Setup;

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
    pub(super) fn start_displacement(&mut self, now: SimTime, period: f64, phases: u32, half: f64) {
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

/// The fixed spacing of a run's observations, reduced units.
pub(super) struct Instants {
    pub period: f64,
    /// Seconds per reduced time unit.
    pub t_unit: f64,
    /// The run's end: samples are taken in [start, end), the end's own instant belongs to what
    /// follows (a resumed run takes it), so the number of samples never depends on rounding.
    pub end: SimTime,
    pub phases: u32,
    pub sample_period: f64,
    /// Between frames (infinite: no frames).
    pub frame_step: f64,
    /// Half the frame interval of the displacement estimator, if it is used.
    pub half: Option<f64>,
}

impl Instants {
    pub fn of(setup: &Setup, opts: &RunOptions) -> Instants {
        let t_unit = setup.units.time;
        let period = setup.world.period;
        let end = match opts.end_cycle {
            Some(cycle) => SimTime { cycle, tau: 0.0 },
            None => SimTime::from_absolute(opts.duration_s / t_unit, period),
        };
        let phases = setup.params.phases.max(1);
        let frame_step = if opts.frame_rate > 0.0 {
            1.0 / opts.frame_rate / t_unit
        } else {
            f64::INFINITY
        };
        let displacement = setup.params.velocity_estimator == VelocityEstimator::Displacement;
        Instants {
            period,
            t_unit,
            end,
            phases,
            sample_period: period / phases as f64,
            frame_step,
            half: (opts.samples && displacement)
                .then(|| 0.5 * setup.params.frame_interval / t_unit),
        }
    }

    /// The instant of sampling phase `j` of `cycle`.
    pub fn sample_time(&self, (cycle, j): (u64, u64)) -> SimTime {
        SimTime {
            cycle,
            tau: j as f64 * self.sample_period,
        }
    }

    /// Absolute simulated time of `t`, s.
    pub fn seconds(&self, t: SimTime) -> f64 {
        t.absolute(self.period) * self.t_unit
    }
}

/// The next stop of a run: its time and the candidates it was chosen from.
pub(super) struct Stop {
    pub target: SimTime,
    sample: SimTime,
    /// The next frame's absolute time (reduced; infinite: no frames).
    pub frame_abs: f64,
    first: Option<SimTime>,
    second: Option<SimTime>,
}

/// What is due at a stop.
#[derive(Debug, Clone, Copy)]
pub(super) struct Due {
    /// The stop is the next sampling phase (before the end).
    pub phase: bool,
    /// ... and the run takes samples.
    pub sample: bool,
    pub frame: bool,
    /// A period boundary.
    pub boundary: bool,
    /// The displacement estimator's first frame of the next sample, and second frame of the
    /// oldest open one.
    pub first: bool,
    pub second: bool,
}

impl Stop {
    pub fn due(&self, at: &Instants, samples: bool) -> Due {
        let t = self.target;
        let phase = t == self.sample && t < at.end;
        Due {
            phase,
            sample: samples && phase,
            frame: self.frame_abs.is_finite()
                && (t.absolute(at.period) - self.frame_abs).abs() <= 1e-9 * at.period,
            boundary: t.tau == 0.0,
            first: self.first == Some(t),
            second: self.second == Some(t),
        }
    }
}

impl Schedule {
    /// The next stop after `now`: the earliest of the next sample, frame, period boundary
    /// (audit), displacement frames and the end, never before `now`.
    pub(super) fn next_stop(&mut self, at: &Instants, now: SimTime) -> Stop {
        let phases = u64::from(at.phases);
        if self.next_sample.1 >= phases {
            self.next_sample = (self.next_sample.0 + 1, 0);
        }
        let sample = at.sample_time(self.next_sample);
        let mut first = None;
        let mut second = None;
        if let Some(h) = at.half {
            if let Some(k) = &mut self.next_first_frame {
                if k.1 >= phases {
                    *k = (k.0 + 1, 0);
                }
                first = at.sample_time(*k).shifted(-h, at.period);
            }
            second = self
                .open
                .first()
                .filter(|o| o.at.is_some())
                .and_then(|o| at.sample_time((o.cycle, o.phase)).shifted(h, at.period));
        }
        let frame_abs = self.next_frame as f64 * at.frame_step;
        let frame = if frame_abs.is_finite() {
            SimTime::from_absolute(frame_abs, at.period)
        } else {
            at.end
        };
        let boundary = SimTime {
            cycle: now.cycle + 1,
            tau: 0.0,
        };
        let mut target = at.end;
        for cand in [Some(sample), Some(frame), Some(boundary), first, second]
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
        Stop {
            target,
            sample,
            frame_abs,
            first,
            second,
        }
    }
}
