//! The Rerun recording layer: turns a run's collisions and frames into a `.rrd` recording (and/or
//! a live stream to a viewer), attaches a blueprint per scene kind, and reads recordings back
//! (`inspect`, CSV export of the events).
//!
//! Owns everything that touches `rerun`; no other module imports it. The simulation thread only
//! converts engine records into owned plain-data messages and sends them over a bounded channel
//! (back-pressure: the simulation waits rather than dropping anything) to the `sidewall-logger`
//! thread, which owns the `RecordingStream` and its `sim_time` timeline.
//!
//! What a recording holds (SI units throughout, timeline `sim_time`, a duration in seconds):
//! - `description` (static text): scene, version, seed, the resolved parameters as TOML.
//! - `box/balls`: Points3D, one row per frame; radii d/2, coloured by speed.
//! - `box/spins`: Arrows3D from each ball centre, length (d/2)·|ω|/ω_ref (ω_ref in `description`).
//! - `box/container`: the box (or, for the plate scene, the plate) at z_box(t) = A sin(ωt).
//! - `events/collisions`: one row per collision (never dropped), sent in columns of up to
//!   [`EVENT_BATCH`] rows: Points3D at the contact point with `class_ids` = kind
//!   ([`CollisionKind::index`]: 0 ball_ball, 1 ball_sidewall, 2 ball_endwall, 3 ball_bottom,
//!   4 ball_lid; labels in the static AnnotationContext on `events`), plus the columns `t` (s,
//!   exact), `i`, `j` (empty for walls), `v_n` (m/s), `e`, `beta`, `tc`.
//! - `counts/<kind>`: cumulative collision counts per kind, at frames.
//! - `histograms/vx`, `histograms/vz`: BarCharts of the density of v/σ in the measurement band,
//!   accumulated over frames, every [`HISTOGRAM_EVERY`] frames.
//! - single-particle scenes: `ball/vx`, `ball/vy`, `ball/vz`, `ball/spin_x|y|z` at every
//!   collision (post-collision values) and frame, and `ball/collisions/<wall>` markers on the
//!   v_x curve at collision instants.
//! - `summary` (static text): the run's JSON summary, written by [`Recorder::finish`].

mod blueprint;
mod logger;
mod reader;

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_channel::Sender;

use crate::config::BandReference;
use crate::engine::{CollisionKind, CollisionRecord};
use crate::run::{Observation, Observer, Summary};
use crate::scene::Setup;

pub use blueprint::{blueprint_for, write_blueprint_files};
pub use reader::{export_events_csv, inspect, EventRow, InspectReport, Recording};

/// Rows per `send_columns` call: one chunk per call, so batches must be large.
pub const EVENT_BATCH: usize = 4096;
/// Frames between two updates of the velocity histograms.
pub const HISTOGRAM_EVERY: u64 = 50;
/// Name of the timeline every temporal row is logged on.
pub const TIMELINE: &str = "sim_time";

/// Entity paths (a contract with `inspect`, the blueprints and scripts).
pub mod paths {
    pub const DESCRIPTION: &str = "description";
    pub const SUMMARY: &str = "summary";
    pub const BALLS: &str = "box/balls";
    pub const SPINS: &str = "box/spins";
    pub const CONTAINER: &str = "box/container";
    pub const EVENTS_ROOT: &str = "events";
    pub const EVENTS: &str = "events/collisions";
    pub const COUNTS: &str = "counts";
    pub const HIST_VX: &str = "histograms/vx";
    pub const HIST_VZ: &str = "histograms/vz";
    pub const BALL: &str = "ball";
}

/// Where and what to record.
#[derive(Debug, Clone)]
pub struct RecordConfig {
    /// `.rrd` file to write (None: no file).
    pub out: Option<PathBuf>,
    /// Also stream to a running viewer: `Some("")` for the default address, `Some(addr)` for a
    /// `rerun+http://…/proxy` URL or a bare `host:port`.
    pub connect: Option<String>,
    /// Frames per simulated second (the run's `RunOptions::frame_rate` must match).
    pub frame_rate: f64,
    /// Log every collision (true) or none.
    pub log_events: bool,
    /// Bounded channel size, in messages.
    pub channel_capacity: usize,
}

impl Default for RecordConfig {
    fn default() -> Self {
        RecordConfig {
            out: None,
            connect: None,
            frame_rate: 1000.0,
            log_events: true,
            channel_capacity: 1024,
        }
    }
}

/// What went wrong while recording or reading a recording. I/O errors name the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("nothing to record to: give an output file or a viewer address")]
    NoDestination,
    #[error("cannot create recording {path}: {message}")]
    Create { path: String, message: String },
    #[error("cannot connect to the viewer at {url}: {message}")]
    Connect { url: String, message: String },
    #[error("cannot start the recording: {0}")]
    Start(String),
    #[error("recording failed: {0}")]
    Logger(String),
    #[error("cannot read recording {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a readable Rerun recording: {message}")]
    Corrupt { path: String, message: String },
    #[error("{path}: {message}")]
    Content { path: String, message: String },
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// What the recorder sent, returned by [`Recorder::finish`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecordStats {
    /// Messages sent over the channel to the logger thread.
    pub messages: u64,
    /// Collision rows logged on `events/collisions`.
    pub events_logged: u64,
    /// Frames logged on `box/balls`.
    pub frames_logged: u64,
    /// Size of the `.rrd` file (0 without a file).
    pub bytes: u64,
}

/// One collision as plain data, SI units.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Event {
    pub t: f64,
    pub kind: CollisionKind,
    pub i: u32,
    pub j: Option<u32>,
    pub point: [f64; 3],
    pub v_n: f64,
    pub e: f64,
    pub beta: f64,
    pub tc: bool,
    /// Post-collision velocity and spin of ball i.
    pub v_i: [f64; 3],
    pub w_i: [f64; 3],
}

/// One frame as plain data, SI units.
#[derive(Debug, Clone)]
pub(crate) struct Frame {
    pub t: f64,
    /// Height of the box bottom, m.
    pub z_box: f64,
    pub positions: Vec<[f32; 3]>,
    pub velocities: Vec<[f32; 3]>,
    pub spins: Vec<[f32; 3]>,
    /// Cumulative collision counts, indexed by [`CollisionKind::index`].
    pub counts: [u64; 5],
    /// (v_x, v_z) of the balls in the measurement band, m/s.
    pub band: Vec<(f64, f64)>,
}

/// What the simulation thread sends to the logger thread.
pub(crate) enum Msg {
    Frame(Box<Frame>),
    Events(Vec<Event>),
    /// The run is over: write the summary, flush, close.
    Finish(Box<Summary>),
}

/// What the logger thread reports when it ends.
pub(crate) struct LoggerOutcome {
    pub events_logged: u64,
    pub frames_logged: u64,
    pub error: Option<String>,
}

/// The recorder: an [`Observer`] that forwards collisions and frames to the logger thread.
pub struct Recorder {
    tx: Option<Sender<Msg>>,
    handle: Option<JoinHandle<LoggerOutcome>>,
    /// Set once by the logger thread on its first error (the run then stops).
    failure: Arc<OnceLock<String>>,
    out: Option<PathBuf>,
    log_events: bool,
    pending: Vec<Event>,
    last_events_sent: Instant,
    messages: u64,
    // Unit conversions and the band, copied out of the setup.
    length: f64,
    time: f64,
    velocity: f64,
    period: f64,
    container: crate::engine::Container,
    band: (f64, f64),
    band_reference: BandReference,
}

impl Recorder {
    /// Open the outputs (file and/or viewer), log the description and the static layout, and
    /// start the logger thread.
    pub fn start(setup: &Setup, cfg: &RecordConfig) -> Result<Recorder, RecordError> {
        let rec = logger::open_stream(setup, cfg)?;
        let failure = Arc::new(OnceLock::new());
        let (tx, rx) = crossbeam_channel::bounded(cfg.channel_capacity.max(1));
        let handle = logger::spawn(rec, setup, cfg, rx, failure.clone())?;
        Ok(Recorder {
            tx: Some(tx),
            handle: Some(handle),
            failure,
            out: cfg.out.clone(),
            log_events: cfg.log_events,
            pending: Vec::with_capacity(EVENT_BATCH),
            last_events_sent: Instant::now(),
            messages: 0,
            length: setup.units.length,
            time: setup.units.time,
            velocity: setup.units.velocity(),
            period: setup.world.period,
            container: setup.world.container,
            band: (setup.params.band_lo, setup.params.band_hi),
            band_reference: setup.params.band_reference,
        })
    }

    fn send(&mut self, msg: Msg) {
        if self.failure.get().is_some() {
            // The logger has stopped writing; nothing more can be recorded.
            return;
        }
        let Some(tx) = &self.tx else { return };
        // A blocking send: back-pressure slows the simulation down rather than dropping data.
        if tx.send(msg).is_err() {
            let _ = self
                .failure
                .set("the logger thread ended unexpectedly".to_string());
        } else {
            self.messages += 1;
        }
    }

    fn send_events(&mut self) {
        if !self.pending.is_empty() {
            let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(EVENT_BATCH));
            self.send(Msg::Events(batch));
            self.last_events_sent = Instant::now();
        }
    }

    /// Flush everything, write the final summary, close the recording and join the logger.
    pub fn finish(mut self, summary: &Summary) -> Result<RecordStats, RecordError> {
        self.send_events();
        self.send(Msg::Finish(Box::new(summary.clone())));
        let outcome = self.join()?;
        if let Some(e) = outcome.error {
            return Err(RecordError::Logger(e));
        }
        let bytes = match &self.out {
            Some(p) => std::fs::metadata(p)
                .map_err(|source| RecordError::Read {
                    path: p.display().to_string(),
                    source,
                })?
                .len(),
            None => 0,
        };
        Ok(RecordStats {
            messages: self.messages,
            events_logged: outcome.events_logged,
            frames_logged: outcome.frames_logged,
            bytes,
        })
    }

    /// Close the channel and wait for the logger thread (which then closes the recording).
    fn join(&mut self) -> Result<LoggerOutcome, RecordError> {
        self.tx = None;
        match self.handle.take() {
            Some(h) => h
                .join()
                .map_err(|_| RecordError::Logger("the logger thread panicked".to_string())),
            None => Err(RecordError::Logger(
                "the recorder was already closed".into(),
            )),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.handle.is_some() {
            // Not finished (an early return, a panic unwinding): still close the file properly so
            // that what was recorded stays readable.
            self.send_events();
            let _ = self.join();
        }
    }
}

fn arr64(v: glam::DVec3, s: f64) -> [f64; 3] {
    [v.x * s, v.y * s, v.z * s]
}

fn arr32(v: glam::DVec3, s: f64) -> [f32; 3] {
    [(v.x * s) as f32, (v.y * s) as f32, (v.z * s) as f32]
}

impl Observer for Recorder {
    fn collision(&mut self, r: &CollisionRecord) {
        if !self.log_events {
            return;
        }
        self.pending.push(Event {
            t: r.time.absolute(self.period) * self.time,
            kind: r.kind,
            i: r.i,
            j: r.j,
            point: arr64(r.point, self.length),
            v_n: r.vn * self.velocity,
            e: r.e,
            beta: r.beta,
            tc: r.tc,
            v_i: arr64(r.v_i, self.velocity),
            w_i: arr64(r.w_i, 1.0 / self.time),
        });
        if self.pending.len() >= EVENT_BATCH {
            self.send_events();
        }
    }

    fn observe(&mut self, obs: &Observation<'_>) {
        if !obs.frame {
            return;
        }
        // Events before this frame go out first when the live view would otherwise lag (a
        // small batch costs a chunk, so only about once per wall-clock second).
        if self.last_events_sent.elapsed().as_secs_f64() > 1.0 {
            self.send_events();
        }
        let c = &self.container;
        let z_plate = c.z_box(c.omega * obs.time.tau);
        let z_ref = match self.band_reference {
            BandReference::Mean => 0.0,
            BandReference::Plate => z_plate,
        };
        let (lo, hi) = self.band;
        let n = obs.states.len();
        let mut frame = Frame {
            t: obs.time_s,
            z_box: z_plate * self.length,
            positions: Vec::with_capacity(n),
            velocities: Vec::with_capacity(n),
            spins: Vec::with_capacity(n),
            counts: CollisionKind::ALL.map(|k| obs.stats.count(k)),
            band: Vec::new(),
        };
        for s in obs.states {
            frame.positions.push(arr32(s.r, self.length));
            frame.velocities.push(arr32(s.v, self.velocity));
            frame.spins.push(arr32(s.w, 1.0 / self.time));
            let h = s.r.z - z_ref;
            if (lo..=hi).contains(&h) {
                frame
                    .band
                    .push((s.v.x * self.velocity, s.v.z * self.velocity));
            }
        }
        self.send(Msg::Frame(Box::new(frame)));
    }

    fn failed(&self) -> Option<String> {
        self.failure.get().cloned()
    }
}
