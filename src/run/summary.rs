//! The JSON summary of a run: what was simulated, the collisions by kind, the accuracy measures
//! and the numerical diagnostics, built from the simulation where the run ended.

use serde::{Deserialize, Serialize};

use crate::config::Params;
use crate::engine::{CollisionKind, SimTime, Simulation, Stats};
use crate::scene::Setup;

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

impl Summary {
    /// The summary of `sim` where its run ended: `wall_s` seconds of wall-clock time, in which
    /// the run's collisions beyond `collisions_at_start` were done.
    pub(super) fn of_run(
        setup: &Setup,
        sim: &Simulation,
        wall_s: f64,
        collisions_at_start: u64,
        interrupted: bool,
        error: Option<String>,
    ) -> Summary {
        let period = setup.world.period;
        let t_unit = setup.units.time;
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
                sim_time_s / (period * t_unit),
            ),
            wall_time_s: wall_s,
            events,
            collisions: events.collisions(),
            events_per_second: if wall_s > 0.0 {
                (events.collisions() - collisions_at_start) as f64 / wall_s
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
}
