//! The Rerun recording layer: turns a run's collisions and frames into a `.rrd` recording (and/or
//! a live stream to a viewer), attaches a blueprint per scene kind, and reads recordings back
//! (`inspect`, CSV export of the events).
//!
//! Owns everything that touches `rerun`; no other module imports it. The simulation thread only
//! copies engine records (collisions, particle states) into reused buffers and sends them in
//! batches over a bounded channel (back-pressure: the simulation waits rather than dropping
//! anything) to the `sidewall-logger` thread, which converts units and colours, owns the
//! `RecordingStream` and its `sim_time` timeline, and sends every entity's rows in columns. The
//! recording threads run at a lower priority than the simulation (see `logger`), and the file is
//! written uncompressed by default (see `rrd_file`): both for the target of recording costing at most a
//! quarter of the run's wall time on two cores.
//!
//! What a recording holds (SI units throughout, timeline `sim_time`, a duration in seconds):
//! - `description` (static text): scene, version, seed, the resolved parameters as TOML.
//! - `box/balls`: Points3D, one row per frame (N instances), coloured by speed; radius d/2
//!   (static).
//! - `box/spins`: Arrows3D from each ball centre, length (d/2)·|ω|/ω_ref (ω_ref in `description`),
//!   every [`SPIN_EVERY`] frames (arrows repeat the centres, so at every frame they would cost
//!   more than the positions themselves).
//! - `box/container`: the box (or, for the plate scene, the plate) centred at z_box(t) = A sin(ωt)
//!   at every frame; size and look static (and the centre too when A = 0: the cooling box).
//! - `events/collisions`: one row per collision (never dropped), sent in columns of up to
//!   [`EVENT_BATCH`] rows: Points3D at the contact point with `class_ids` = kind
//!   ([`CollisionKind::index`]: 0 ball_ball, 1 ball_sidewall, 2 ball_endwall, 3 ball_bottom,
//!   4 ball_lid; labels in the static AnnotationContext on `events`), plus the columns `t` (s,
//!   exact), `i`, `j` (empty for walls), `v_n` (m/s), `e`, `beta`, `tc`.
//! - `counts/<kind>`: cumulative collision counts per kind, at frames.
//! - `histograms/vx`, `histograms/vz`: BarCharts of the density of v/σ in the measurement band
//!   (the cooling box: every ball), accumulated over the frames from `warmup_cycles` on, every
//!   [`HISTOGRAM_INTERVAL_S`] of simulated time; `histograms/vx/gaussian` and
//!   `histograms/vz/gaussian` the Gaussian of the same σ (logged once, with the first samples),
//!   `histograms/stats` a text of
//!   the samples, σ and what is counted.
//! - `box/band`: the measurement band across the box (scenes with a band).
//! - single-particle scenes: `box/track`, a Transform3D at the ball's centre at every frame (the
//!   3D view's camera follows it); `ball/vx`, `ball/vy`, `ball/vz`, `ball/spin_x|y|z` at every
//!   collision (post-collision values) and frame, and `ball/collisions/<wall>` markers on the
//!   v_x curve at collision instants; `ball/bottom_z` and `ball/plate_z`, the heights of the
//!   ball's lowest point and of the plate, at every frame and bottom collision.
//! - `summary` (static text): the run's JSON summary, written by [`Recorder::finish`].

mod blueprint;
mod layer;
mod live;
mod live_histogram;
mod logger;
mod reader;
mod rrd_file;

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender};

use crate::engine::{CollisionKind, CollisionRecord, ParticleState};
use crate::run::{LiveStream, Observation, Observer, Summary};
use crate::scene::Setup;

pub use blueprint::write_blueprint_files;

pub use reader::{export_events_csv, inspect, EventRow, InspectReport, Recording};

/// Rows per `send_columns` call: one chunk per call, so batches must be large.
pub const EVENT_BATCH: usize = 4096;
/// Frames per message at most (and per `send_columns` call on each frame entity).
pub const FRAME_BATCH: usize = 200;
/// Upper bound of the engine states held by one frame message, bytes.
pub const FRAME_BATCH_BYTES: usize = 2 << 20;
/// Wall-clock time after which a partial batch of frames goes out anyway (for a live viewer).
const LIVE_LAG: Duration = Duration::from_millis(200);
/// Wall-clock time after which a partial batch of events goes out with the next frames.
const EVENTS_LAG: Duration = Duration::from_secs(1);
/// Frames between two rows of spin arrows (`box/spins`); every frame carries positions.
pub const SPIN_EVERY: u64 = 10;
/// Simulated seconds between two updates of the velocity histograms (and one at the end). Every
/// 50 frames (20 per simulated second at 1000 frames/s) each update, a row-based `log` of three
/// 120-value arrays, cost more than all the frames' positions; five per simulated second are
/// still hundreds per second of wall time at the monolayer's speed.
pub const HISTOGRAM_INTERVAL_S: f64 = 0.2;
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
    /// Single-ball scenes: a transform at the ball's centre, which the 3D view's camera follows.
    pub const TRACK: &str = "box/track";
    /// The layer: its moving plate (the box and lid are `box/container`, at rest).
    pub const PLATE: &str = "box/plate";
    /// The layer: the smoothed top surface seen from above, an image per frame.
    pub const HEIGHT: &str = "layer/height";
    /// The layer: the pattern metrics per frame (`contrast`, `wavelength`, `q2`, `q4`, `q6`).
    pub const PATTERN: &str = "pattern";
    /// The measurement band, drawn across the box (scenes with a band).
    pub const BAND: &str = "box/band";
    /// The Gaussian densities of the same σ as the histograms (static).
    pub const HIST_VX_GAUSS: &str = "histograms/vx/gaussian";
    pub const HIST_VZ_GAUSS: &str = "histograms/vz/gaussian";
    /// What the live histograms count: the samples, σ, the region and the cycles (text).
    pub const HIST_STATS: &str = "histograms/stats";
    /// Single-ball scenes: the height of the ball's lowest point, z - d/2, and of the plate (the
    /// box bottom), m.
    pub const BALL_BOTTOM: &str = "ball/bottom_z";
    pub const PLATE_Z: &str = "ball/plate_z";
}

/// Which observations become frames.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum FrameSchedule {
    /// The run's frames, at the recorder's frame rate.
    #[default]
    Rate,
    /// The run's samples: phase 0 of every cycle, and every phase from `dense_from_cycle` on
    /// (the layer: one frame per cycle while it settles, 32 per cycle in the export window).
    Phases { dense_from_cycle: u64 },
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
    /// Which observations are frames (`Phases`: the layer's, with `frame_rate` unused).
    pub frames: FrameSchedule,
    /// Log every collision (true) or none.
    pub log_events: bool,
    /// LZ4-compress the file: about 25 % smaller, but compressing is the costliest step of
    /// recording (the frames' f32 positions hardly compress), so off by default.
    pub compress: bool,
    /// Bounded channel size, in messages (a frame message holds up to [`FRAME_BATCH`] frames, at
    /// most about [`FRAME_BATCH_BYTES`]; an event message up to [`EVENT_BATCH`] collisions).
    pub channel_capacity: usize,
}

impl Default for RecordConfig {
    fn default() -> Self {
        RecordConfig {
            out: None,
            connect: None,
            frame_rate: 1000.0,
            frames: FrameSchedule::Rate,
            log_events: true,
            compress: false,
            channel_capacity: 16,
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
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RecordStats {
    /// Messages sent over the channel to the logger thread.
    pub messages: u64,
    /// Collision rows logged on `events/collisions`.
    pub events_logged: u64,
    /// Frames logged on `box/balls`.
    pub frames_logged: u64,
    /// Size of the `.rrd` file (0 without a file).
    pub bytes: u64,
    /// The live stream to a viewer, if one was asked for.
    pub live: Option<LiveStream>,
}

/// Frames as plain data: the engine's states copied as they are (reduced units), so that the
/// simulation thread only copies memory; the logger thread converts units, colours and the band.
#[derive(Debug, Default)]
pub(crate) struct Frames {
    /// One per frame, in order.
    pub heads: Vec<FrameHead>,
    /// Every ball's state, frame after frame (`states.len() / heads.len()` balls per frame).
    pub states: Vec<ParticleState>,
}

/// What a frame holds besides the states.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameHead {
    /// Absolute simulated time, s.
    pub t_s: f64,
    /// Time within the drive period, reduced units (the container's phase is omega tau).
    pub tau: f64,
    /// Cumulative collision counts, indexed by [`CollisionKind::index`].
    pub counts: [u64; 5],
    /// The drive cycle.
    pub cycle: u64,
}

/// What the simulation thread sends to the logger thread.
pub(crate) enum Msg {
    Frames(Frames),
    /// Collisions as the engine reported them (reduced units).
    Events(Vec<CollisionRecord>),
    /// The run is over: write the summary, flush, close.
    Finish(Box<Summary>),
}

/// Emptied buffers the logger thread hands back, so that the simulation thread reuses them
/// instead of allocating (and page-faulting) a new batch every time.
pub(crate) struct Spares {
    pub frames: Receiver<Frames>,
    pub events: Receiver<Vec<CollisionRecord>>,
}

/// The logger thread's ends of the spare-buffer channels.
pub(crate) struct SpareSenders {
    pub frames: Sender<Frames>,
    pub events: Sender<Vec<CollisionRecord>>,
}

/// What the logger thread reports when it ends.
pub(crate) struct LoggerOutcome {
    pub events_logged: u64,
    pub frames_logged: u64,
    pub error: Option<String>,
    pub live: Option<LiveStream>,
}

/// The recorder: an [`Observer`] that forwards collisions and frames to the logger thread.
pub struct Recorder {
    tx: Option<Sender<Msg>>,
    handle: Option<JoinHandle<LoggerOutcome>>,
    /// Set once by the logger thread on its first error (the run then stops).
    failure: Arc<OnceLock<String>>,
    spares: Spares,
    out: Option<PathBuf>,
    log_events: bool,
    schedule: FrameSchedule,
    /// Frames per message (see [`frame_batch`]).
    frame_batch: usize,
    frames: Frames,
    pending: Vec<CollisionRecord>,
    last_frames_sent: Instant,
    last_events_sent: Instant,
    messages: u64,
}

/// Frames per message for `n` balls: [`FRAME_BATCH`], fewer when the states of that many frames
/// would exceed [`FRAME_BATCH_BYTES`].
fn frame_batch(n: usize) -> usize {
    let per_frame = n.max(1) * std::mem::size_of::<ParticleState>();
    (FRAME_BATCH_BYTES / per_frame).clamp(1, FRAME_BATCH)
}

impl Recorder {
    /// Open the outputs (file and/or viewer), log the description and the static layout, and
    /// start the logger thread.
    pub fn start(setup: &Setup, cfg: &RecordConfig) -> Result<Recorder, RecordError> {
        let failure = Arc::new(OnceLock::new());
        let sinks = logger::open_sinks(cfg, &failure)?;
        let capacity = cfg.channel_capacity.max(1);
        let (tx, rx) = crossbeam_channel::bounded(capacity);
        // Spares: one more than can be in flight, so that the logger never waits to return one.
        let (spare_frames_tx, spare_frames) = crossbeam_channel::bounded(capacity + 1);
        let (spare_events_tx, spare_events) = crossbeam_channel::bounded(capacity + 1);
        let spare_senders = SpareSenders {
            frames: spare_frames_tx,
            events: spare_events_tx,
        };
        let handle = logger::spawn(sinks, setup, cfg, rx, spare_senders, failure.clone())?;
        let n = setup.initial.len();
        let frame_batch = frame_batch(n);
        Ok(Recorder {
            tx: Some(tx),
            handle: Some(handle),
            failure,
            spares: Spares {
                frames: spare_frames,
                events: spare_events,
            },
            out: cfg.out.clone(),
            log_events: cfg.log_events,
            schedule: cfg.frames,
            frame_batch,
            frames: Frames {
                heads: Vec::with_capacity(frame_batch),
                states: Vec::with_capacity(frame_batch * n),
            },
            pending: Vec::with_capacity(EVENT_BATCH),
            last_frames_sent: Instant::now(),
            last_events_sent: Instant::now(),
            messages: 0,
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
            let spare = match self.spares.events.try_recv() {
                Ok(v) => v,
                Err(_) => Vec::with_capacity(EVENT_BATCH),
            };
            let batch = std::mem::replace(&mut self.pending, spare);
            self.send(Msg::Events(batch));
            self.last_events_sent = Instant::now();
        }
    }

    fn send_frames(&mut self) {
        if !self.frames.heads.is_empty() {
            let spare = match self.spares.frames.try_recv() {
                Ok(f) => f,
                Err(_) => Frames {
                    heads: Vec::with_capacity(self.frame_batch),
                    states: Vec::with_capacity(self.frames.states.capacity()),
                },
            };
            let batch = std::mem::replace(&mut self.frames, spare);
            self.send(Msg::Frames(batch));
            self.last_frames_sent = Instant::now();
        }
    }

    /// Flush everything, write the final summary, close the recording and join the logger.
    pub fn finish(mut self, summary: &Summary) -> Result<RecordStats, RecordError> {
        self.send_events();
        self.send_frames();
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
            live: outcome.live,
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
            self.send_frames();
            let _ = self.join();
        }
    }
}

impl Observer for Recorder {
    fn collision(&mut self, r: &CollisionRecord) {
        if !self.log_events {
            return;
        }
        self.pending.push(*r);
        if self.pending.len() >= EVENT_BATCH {
            self.send_events();
        }
    }

    fn observe(&mut self, obs: &Observation<'_>) {
        let take = match self.schedule {
            FrameSchedule::Rate => obs.frame,
            FrameSchedule::Phases { dense_from_cycle } => match obs.phase {
                Some(j) => j == 0 || obs.time.cycle >= dense_from_cycle,
                None => false,
            },
        };
        if !take {
            return;
        }
        // Only copies here; everything else happens on the logger thread.
        self.frames.heads.push(FrameHead {
            t_s: obs.time_s,
            tau: obs.time.tau,
            counts: CollisionKind::ALL.map(|k| obs.stats.count(k)),
            cycle: obs.time.cycle,
        });
        self.frames.states.extend_from_slice(obs.states);
        // A live view should not lag far behind: a partial batch goes out after LIVE_LAG of wall
        // clock, and events (a small batch costs a chunk) about once per wall-clock second.
        let full = self.frames.heads.len() >= self.frame_batch;
        if full || self.last_frames_sent.elapsed() > LIVE_LAG {
            if self.last_events_sent.elapsed() > EVENTS_LAG {
                // Events up to this frame go first, so that counts and events agree on screen.
                self.send_events();
            }
            self.send_frames();
        }
    }

    fn failed(&self) -> Option<String> {
        self.failure.get().cloned()
    }
}
