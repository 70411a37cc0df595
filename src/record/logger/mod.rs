//! The `sidewall-logger` thread: owns the `RecordingStream`, sets the `sim_time` timeline on its
//! own thread (Rerun's time is per thread), and maps [`Msg`]s onto Rerun archetypes.

use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::Receiver;
use rerun::external::arrow::array::{
    ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, UInt16Array,
    UInt32Array,
};
use rerun::external::arrow::datatypes::{DataType, Field};
use rerun::sink::LogSink;
use rerun::{
    AnnotationContext, Arrows3D, BarChart, Boxes3D, Color, ComponentDescriptor, FillMode, Points3D,
    RecordingStream, RecordingStreamBuilder, Rgba32, Scalars, SerializedComponentBatch,
    SeriesLines, SeriesPoints, TextDocument, TimeColumn, Transform3D,
};

use super::layer::{height_colour, LayerView};
use super::live::LiveSink;
use super::live_histogram::{bin_edge, BandHistogram, HIST_BINS, HIST_LO, HIST_WIDTH};
use super::rrd_file::RrdFileSink;
use super::{
    paths, FrameSchedule, Frames, LoggerOutcome, Msg, RecordConfig, RecordError, TIMELINE,
};
use super::{SpareSenders, Summary, HISTOGRAM_INTERVAL_S, SPIN_EVERY};
use crate::analysis::Band;
use crate::config::BandReference;
use crate::engine::{CollisionKind, CollisionRecord, Container, WallId, World};
use crate::scene::{SceneKind, Setup};

/// How often (wall clock) the logger flushes: a flush is the only way to learn that the file
/// writer has failed (a full disk would otherwise go unnoticed until the end), and it bounds what
/// a crash loses, since rows logged with `log` wait in Rerun's batcher until a flush.
const HEALTH_CHECK: Duration = Duration::from_millis(250);
/// How long a flush may wait for a slow viewer connection before the recording gives up.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(30);

/// Colours of the collision kinds, indexed by [`CollisionKind::index`].
/// Okabe-Ito colours, which stay apart on the viewer's dark background (and for colour-blind
/// eyes), none repeated: yellow, sky blue, vermillion (the end walls, whose count in the
/// cooling box follows the sidewalls' closely), bluish green, reddish purple.
const KIND_COLORS: [Rgba32; 5] = [
    Rgba32::from_rgb(240, 228, 66),
    Rgba32::from_rgb(86, 180, 233),
    Rgba32::from_rgb(213, 94, 0),
    Rgba32::from_rgb(0, 158, 115),
    Rgba32::from_rgb(204, 121, 167),
];

/// The histograms' bars (Okabe-Ito blue) and their Gaussian reference (orange).
const HIST_COLOR: Rgba32 = Rgba32::from_rgb(0, 114, 178);
const GAUSS_COLOR: Rgba32 = Rgba32::from_rgb(230, 159, 0);

/// The viewer URL for `--connect`: empty for the default, a bare `host:port`, or a full URL.
pub(crate) fn connect_url(addr: &str) -> String {
    if addr.is_empty() {
        rerun::DEFAULT_CONNECT_URL.to_string()
    } else if addr.contains("://") {
        addr.to_string()
    } else {
        format!("rerun+http://{addr}/proxy")
    }
}

/// Where a recording goes: the sinks, and the file sink again, which the logger closes itself to
/// learn whether the file's end was written.
pub(crate) struct Sinks {
    sinks: Vec<Box<dyn LogSink>>,
    file: Option<RrdFileSink>,
    live: Option<LiveSink>,
}

/// Open the outputs (on the caller's thread, so that a bad path or address is reported at once).
pub(crate) fn open_sinks(
    cfg: &RecordConfig,
    failure: &Arc<OnceLock<String>>,
) -> Result<Sinks, RecordError> {
    let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
    let mut file = None;
    let mut live = None;
    if let Some(path) = &cfg.out {
        let sink = RrdFileSink::create(path, cfg.compress, failure.clone()).map_err(|message| {
            RecordError::Create {
                path: path.display().to_string(),
                message,
            }
        })?;
        sinks.push(Box::new(sink.clone()));
        file = Some(sink);
    }
    if let Some(addr) = &cfg.connect {
        let url = connect_url(addr);
        let uri = url
            .parse::<rerun::external::re_uri::ProxyUri>()
            .map_err(|e| RecordError::Connect {
                url: url.clone(),
                message: e.to_string(),
            })?;
        let sink = LiveSink::start(uri, url.clone())
            .map_err(|message| RecordError::Connect { url, message })?;
        sinks.push(Box::new(sink.clone()));
        live = Some(sink);
    }
    if sinks.is_empty() {
        return Err(RecordError::NoDestination);
    }
    Ok(Sinks { sinks, file, live })
}

/// Open the recording stream on its sinks and send it the scene's blueprint first.
fn open_stream(
    scene: &str,
    name: String,
    kind: SceneKind,
    (world, length, ball): (&World, f64, super::blueprint::FirstBall),
    sinks: Vec<Box<dyn LogSink>>,
) -> Result<RecordingStream, RecordError> {
    let rec = RecordingStreamBuilder::new(super::blueprint::application_id(scene))
        .recording_name(name)
        .set_sinks(sinks)
        .map_err(|e| RecordError::Start(e.to_string()))?;
    let (msgs, activation) = super::blueprint::blueprint_messages(
        scene,
        kind,
        world,
        length,
        &ball,
        super::blueprint::application_id(scene),
    )
    .map_err(RecordError::Start)?;
    rec.send_blueprint(msgs, activation);
    // Wall-clock time means nothing for a simulation and costs bytes on every row; `sim_time`
    // is the only timeline.
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    Ok(rec)
}

/// How much lower than the simulation the recording threads run (Linux nice levels). The
/// recording needs less than one core but runs on three threads (the logger, Rerun's batcher and
/// its forwarding thread, which also encodes and writes the file); at the simulation's priority
/// they took turns on its core and it waited for a CPU for about a third of its run.
/// At a lower priority the scheduler keeps them on the other core, and they still get all of it
/// when nothing else runs.
const RECORDING_NICE: i32 = 10;

/// Lower the calling thread's priority (Linux: per thread, inherited by threads it spawns).
#[cfg(target_os = "linux")]
fn lower_thread_priority() {
    extern "C" {
        fn setpriority(which: i32, who: u32, prio: i32) -> i32;
    }
    const PRIO_PROCESS: i32 = 0;
    // SAFETY: setpriority takes plain integers and touches no memory of ours; `who` = 0 is the
    // calling thread on Linux. Failure (e.g. not permitted) only leaves the priority as it was.
    let _ = unsafe { setpriority(PRIO_PROCESS, 0, RECORDING_NICE) };
}

#[cfg(not(target_os = "linux"))]
fn lower_thread_priority() {}

/// Start the logger thread: it lowers its priority, opens the recording stream (whose threads
/// inherit that priority) and reports whether that worked before it starts logging.
pub(crate) fn spawn(
    sinks: Sinks,
    setup: &Setup,
    cfg: &RecordConfig,
    rx: Receiver<Msg>,
    spares: SpareSenders,
    failure: Arc<OnceLock<String>>,
) -> Result<JoinHandle<LoggerOutcome>, RecordError> {
    let Sinks { sinks, file, live } = sinks;
    let mut logger = Logger::new(file, live, setup, cfg);
    let scene = setup.scene.to_string();
    let name = format!("{} seed {}", setup.scene, setup.params.seed);
    let kind = setup.kind;
    let world = setup.world.clone();
    let length = setup.units.length;
    let ball = super::blueprint::first_ball(setup);
    let (ready_tx, ready_rx) = crossbeam_channel::bounded(1);
    let handle = std::thread::Builder::new()
        .name("sidewall-logger".into())
        .spawn(move || {
            lower_thread_priority();
            match open_stream(&scene, name, kind, (&world, length, ball), sinks) {
                Ok(rec) => {
                    logger.rec = Some(rec);
                    let _ = ready_tx.send(Ok(()));
                    logger.run(&rx, &spares, &failure)
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    LoggerOutcome {
                        events_logged: 0,
                        frames_logged: 0,
                        error: Some("the recording did not start".to_string()),
                        live: logger.live.take().map(|l| l.finish()),
                    }
                }
            }
        })
        .map_err(|e| RecordError::Start(format!("cannot spawn the logger thread: {e}")))?;
    let started = ready_rx
        .recv()
        .unwrap_or_else(|_| Err(RecordError::Start("the logger thread ended".to_string())));
    match started {
        Ok(()) => Ok(handle),
        Err(e) => {
            let _ = handle.join();
            Err(e)
        }
    }
}

struct Logger {
    rec: Option<RecordingStream>,
    file: Option<RrdFileSink>,
    /// The live stream to a viewer, finished after the file.
    live: Option<LiveSink>,
    target: String,
    description: String,
    single: bool,
    plate: bool,
    /// The layer's images and pattern series (its balls are coloured by height, its box is at
    /// rest and its plate moves).
    layer: Option<LayerView>,
    /// Each ball's radius, m (drawn per ball when the balls differ).
    radii: Vec<f32>,
    radius: f32,
    /// Speed that maps to the top of the colour scale, m/s.
    v_ref: f32,
    /// Container geometry, m: (width, gap, height); plate: the drawn plate's centre (x, y).
    size: [f32; 3],
    plate_centre: [f32; 2],
    /// Unit conversions from the engine's reduced units to SI: length (m), time (s), velocity
    /// (m/s).
    length: f64,
    time: f64,
    velocity: f64,
    /// Drive period, reduced units (collision times are kept as cycle + tau).
    period: f64,
    container: Container,
    /// The measurement band (reduced heights), for the live histograms.
    band: Band,
    /// What the live histograms sample: the band, or every ball (the cooling box, which has no
    /// gravity and so no band).
    whole_box: bool,
    /// The first cycle the histograms count: the measurement's (after its warm-up).
    warmup: u64,
    /// Speed colours: the colour of speed / v_ref in [0, 1] at `SPEED_COLOURS` steps.
    colours: Vec<u32>,
    vx: BandHistogram,
    vz: BandHistogram,
    /// Whether the Gaussian reference of `vx`, `vz` is logged (with their first samples).
    gaussian_shown: [bool; 2],
    events_logged: u64,
    frames_logged: u64,
    /// Time of the last frame logged, s.
    last_frame_s: f64,
    /// Simulated time at which the histograms are next logged, s.
    next_histogram_s: f64,
    /// `sim_time` of the last collision row, ns (rows get distinct times).
    last_event_ns: i64,
}

/// Steps of the speed colour table (finer than 8-bit colour channels can show).
const SPEED_COLOURS: usize = 1024;

/// Whatever went wrong in the logger, as the message `failed()` reports.
type LogResult = Result<(), String>;

fn rr<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

/// `array`, one row per frame of `rows` values each, as a column of `descriptor`.
fn batch_rows(
    array: ArrayRef,
    descriptor: ComponentDescriptor,
    rows: impl IntoIterator<Item = usize>,
) -> Result<rerun::SerializedComponentColumn, String> {
    rr(SerializedComponentBatch::new(array, descriptor).partitioned(rows))
}

/// `array`, one value per row, as a column of `descriptor`.
fn unit_batches(
    array: ArrayRef,
    descriptor: ComponentDescriptor,
) -> Result<rerun::SerializedComponentColumn, String> {
    rr(SerializedComponentBatch::new(array, descriptor).column_of_unit_batches())
}

impl Logger {
    fn new(
        file: Option<RrdFileSink>,
        live: Option<LiveSink>,
        setup: &Setup,
        cfg: &RecordConfig,
    ) -> Logger {
        let u = &setup.units;
        let c = &setup.world.container;
        // Colour scale: the plate's peak speed A·ω when driven (the natural velocity scale of a
        // vibrated gas), else three times the initial rms speed.
        let v_plate = c.amp * c.omega * u.velocity();
        let v_ref = if v_plate > 0.0 {
            v_plate
        } else {
            (3.0 * setup.params.initial_speed).max(1e-9)
        };
        let first = setup.initial.first().map(|s| s.r).unwrap_or_default();
        let mut target = Vec::new();
        if let Some(p) = &cfg.out {
            target.push(p.display().to_string());
        }
        if let Some(a) = &cfg.connect {
            target.push(connect_url(a));
        }
        Logger {
            rec: None,
            file,
            live,
            target: target.join(" and "),
            description: description(setup, v_ref, cfg.frames),
            single: setup.single_particle(),
            plate: setup.kind == SceneKind::Plate,
            layer: match cfg.frames {
                FrameSchedule::Phases { dense_from_cycle } if setup.kind == SceneKind::Layer => {
                    Some(LayerView::new(setup, dense_from_cycle))
                }
                _ => None,
            },
            radii: setup.radii.iter().map(|r| (r * u.length) as f32).collect(),
            radius: (setup.world.max_radius * u.length) as f32,
            v_ref: v_ref as f32,
            size: [
                (c.width * u.length) as f32,
                (c.gap * u.length) as f32,
                (c.height * u.length) as f32,
            ],
            plate_centre: [(first.x * u.length) as f32, (first.y * u.length) as f32],
            length: u.length,
            time: u.time,
            velocity: u.velocity(),
            period: setup.world.period,
            container: *c,
            band: Band::of_params(&setup.params, c.width),
            whole_box: setup.kind == SceneKind::Cooling,
            warmup: setup.params.warmup_cycles,
            colours: (0..SPEED_COLOURS)
                .map(|k| speed_color(k as f32 / (SPEED_COLOURS - 1) as f32).0 .0)
                .collect(),
            vx: BandHistogram::default(),
            gaussian_shown: [false; 2],
            vz: BandHistogram::default(),
            events_logged: 0,
            frames_logged: 0,
            last_frame_s: 0.0,
            next_histogram_s: 0.0,
            last_event_ns: i64::MIN,
        }
    }

    fn run(
        &mut self,
        rx: &Receiver<Msg>,
        spares: &SpareSenders,
        failure: &OnceLock<String>,
    ) -> LoggerOutcome {
        // The description goes to the file at once, so that even a run cut short by a crash or a
        // full disk says what it was.
        let mut error = self.log_static().and_then(|()| self.flush()).err();
        if let Some(e) = &error {
            // Reported at once: the loop below only drains once an error is known.
            let _ = failure.set(format!("writing {}: {e}", self.target));
        }
        let mut last_check = Instant::now();
        while let Ok(msg) = rx.recv() {
            if error.is_some() {
                // Keep draining so that the simulation never blocks on a dead logger; it stops
                // at its next `failed()` check.
                continue;
            }
            let finish = matches!(msg, Msg::Finish(_));
            let res = match msg {
                Msg::Frames(mut f) => {
                    let res = self.frames(&f);
                    // Hand the buffers back; if the simulation has enough spares, drop them.
                    f.heads.clear();
                    f.states.clear();
                    let _ = spares.frames.try_send(f);
                    res
                }
                Msg::Events(mut ev) => {
                    let res = self.events(&ev);
                    ev.clear();
                    let _ = spares.events.try_send(ev);
                    res
                }
                Msg::Finish(s) => self.finish(&s),
            };
            if let Err(e) = res {
                error = Some(e);
            } else if !finish && last_check.elapsed() > HEALTH_CHECK {
                last_check = Instant::now();
                error = self.flush().err();
            }
            if let Some(e) = &error {
                let _ = failure.set(format!("writing {}: {e}", self.target));
            }
            if finish {
                break;
            }
        }
        // Flush so that nothing is lost, then write the .rrd footer.
        if let Some(rec) = self.rec.take() {
            let mut end = rec
                .flush_with_timeout(FLUSH_TIMEOUT)
                .map_err(|e| e.to_string());
            if let Some(file) = self.file.take() {
                end = end.and(file.close());
            }
            if let Err(e) = end {
                if error.is_none() {
                    let _ = failure.set(format!("writing {}: {e}", self.target));
                    error = Some(e);
                }
            }
            drop(rec);
        }
        LoggerOutcome {
            events_logged: self.events_logged,
            frames_logged: self.frames_logged,
            error: error.map(|e| format!("writing {}: {e}", self.target)),
            live: self.live.take().map(|l| l.finish()),
        }
    }

    fn rec(&self) -> Result<&RecordingStream, String> {
        self.rec
            .as_ref()
            .ok_or_else(|| "the recording is closed".to_string())
    }

    fn flush(&self) -> LogResult {
        self.rec()?
            .flush_with_timeout(FLUSH_TIMEOUT)
            .map_err(|e| match e {
                // What the file sink reports once a write failed.
                rerun::sink::SinkFlushError::Failed { message }
                    if message.starts_with("cannot write") =>
                {
                    format!("the file writer failed (disk full or file size limit?): {message}")
                }
                e => e.to_string(),
            })
    }

    fn finish(&mut self, s: &Summary) -> LogResult {
        if !self.single && self.layer.is_none() && self.frames_logged > 0 {
            self.histograms(self.last_frame_s)?;
        }
        let rec = self.rec()?;
        let json = rr(serde_json::to_string_pretty(s))?;
        let mut text = format!(
            "# Run summary\n\n{} collisions in {:.6} s simulated ({} cycles){}{}.\n\n",
            s.collisions,
            s.sim_time_s,
            s.cycles,
            if s.interrupted {
                "; **interrupted**"
            } else {
                ""
            },
            match &s.error {
                Some(e) => format!("; stopped by an error: {e}"),
                None => String::new(),
            }
        );
        text.push_str("| kind | count |\n|---|---|\n");
        for k in CollisionKind::ALL {
            text.push_str(&format!("| {} | {} |\n", k.name(), s.events.get(k)));
        }
        text.push_str(&format!("\n```json\n{json}\n```\n"));
        rr(rec.log_static(paths::SUMMARY, &TextDocument::from_markdown(text)))?;
        Ok(())
    }
}

mod events;
mod frames;
mod scene;

use events::short_name;
use frames::{speed_color, vec3_array};
use scene::description;

pub(crate) use events::{
    marker_path, BALL_SERIES, BALL_VELOCITY, EV_BETA, EV_E, EV_I, EV_J, EV_T, EV_TC, EV_VN,
};
