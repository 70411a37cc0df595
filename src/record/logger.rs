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

use super::histogram::{BandHistogram, HIST_BINS, HIST_LO, HIST_WIDTH};
use super::layer::{height_colour, LayerView};
use super::live::LiveSink;
use super::sink::RrdFileSink;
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

    fn log_static(&self) -> LogResult {
        let rec = self.rec()?;
        rr(rec.log_static(
            paths::DESCRIPTION,
            &TextDocument::from_markdown(self.description.clone()),
        ))?;
        rr(rec.log_static("box", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()))?;
        rr(rec.log_static(
            paths::EVENTS_ROOT,
            &AnnotationContext::new(
                CollisionKind::ALL.map(|k| (k.index() as u16, k.name(), KIND_COLORS[k.index()])),
            ),
        ))?;
        // What does not change from frame to frame is logged once: radii, the container's size
        // and look (only its centre moves).
        let equal = self.radii.iter().all(|&r| r == self.radius);
        rr(rec.log_static(
            paths::BALLS,
            &if equal {
                Points3D::update_fields().with_radii([self.radius])
            } else {
                Points3D::update_fields().with_radii(self.radii.clone())
            },
        ))?;
        rr(rec.log_static(
            paths::SPINS,
            &Arrows3D::update_fields().with_radii([self.radius * 0.15]),
        ))?;
        // Contact points are drawn small; one static radius instead of one per row.
        rr(rec.log_static(
            paths::EVENTS,
            &Points3D::update_fields().with_radii([self.radius * 0.3]),
        ))?;
        rr(rec.log_static(
            paths::CONTAINER,
            &Boxes3D::update_fields()
                .with_half_sizes([self.container_half_size()])
                .with_fill_mode(if self.plate {
                    FillMode::Solid
                } else {
                    FillMode::MajorWireframe
                })
                .with_colors([Color::from_rgb(160, 160, 160)]),
        ))?;
        if let Some(layer) = &self.layer {
            // The box and lid at rest (drawn once, here); the plate moves.
            let [w, g, _] = self.size;
            let lid = (self.container.lid_level(0.0) * self.length) as f32;
            let bottom = (-self.container.amp * self.length) as f32;
            rr(rec.log_static(
                paths::CONTAINER,
                &Boxes3D::from_centers_and_half_sizes(
                    [[w / 2.0, g / 2.0, 0.5 * (lid + bottom)]],
                    [[w / 2.0, g / 2.0, 0.5 * (lid - bottom)]],
                ),
            ))?;
            rr(rec.log_static(
                paths::PLATE,
                &Boxes3D::update_fields()
                    .with_half_sizes([[w / 2.0, g / 2.0, 0.05 * self.radius]])
                    .with_fill_mode(FillMode::Solid)
                    .with_colors([Color::from_rgb(120, 120, 120)]),
            ))?;
            layer.log_static(rec)?;
            for k in CollisionKind::ALL {
                rr(rec.log_static(
                    format!("{}/{}", paths::COUNTS, k.name()),
                    &SeriesLines::new()
                        .with_names([k.name()])
                        .with_colors([KIND_COLORS[k.index()]]),
                ))?;
            }
            return Ok(());
        }
        // The bars' positions and widths never change: once, statically.
        let centres: Vec<f64> = (0..HIST_BINS)
            .map(|b| HIST_LO + (b as f64 + 0.5) * HIST_WIDTH)
            .collect();
        // The bars leave a gap at every bin edge, where the Gaussian's stems stand: both stay
        // visible wherever the histogram is above or below its reference.
        let edges: Vec<f64> = (0..=HIST_BINS)
            .map(|b| HIST_LO + b as f64 * HIST_WIDTH)
            .collect();
        let gaussian: Vec<f64> = edges
            .iter()
            .map(|x| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt())
            .collect();
        for (path, gauss) in [
            (paths::HIST_VX, paths::HIST_VX_GAUSS),
            (paths::HIST_VZ, paths::HIST_VZ_GAUSS),
        ] {
            rr(rec.log_static(
                path,
                &BarChart::update_fields()
                    .with_abscissa(centres.clone())
                    .with_widths(std::iter::repeat_n((0.7 * HIST_WIDTH) as f32, HIST_BINS))
                    .with_color(HIST_COLOR),
            ))?;
            rr(rec.log_static(
                gauss,
                &BarChart::new(gaussian.clone())
                    .with_abscissa(edges.clone())
                    .with_widths(std::iter::repeat_n(
                        (0.25 * HIST_WIDTH) as f32,
                        HIST_BINS + 1,
                    ))
                    .with_color(GAUSS_COLOR),
            ))?;
        }
        if !self.whole_box && !self.single {
            // The measurement band across the box (moving with the plate when measured from it).
            let [w, g, _] = self.size;
            let (lo, hi) = (
                (self.band.lo * self.length) as f32,
                (self.band.hi * self.length) as f32,
            );
            rr(rec.log_static(
                paths::BAND,
                &Boxes3D::from_centers_and_half_sizes(
                    [[w / 2.0, g / 2.0, 0.5 * (lo + hi)]],
                    [[w / 2.0, g / 2.0, 0.5 * (hi - lo)]],
                )
                .with_fill_mode(FillMode::Solid)
                .with_colors([Color::from_unmultiplied_rgba(230, 159, 0, 70)])
                .with_labels(["measurement band"]),
            ))?;
        }
        for k in CollisionKind::ALL {
            rr(rec.log_static(
                format!("{}/{}", paths::COUNTS, k.name()),
                &SeriesLines::new()
                    .with_names([k.name()])
                    .with_colors([KIND_COLORS[k.index()]]),
            ))?;
        }
        if self.single {
            let series = [
                ("vx", "v_x [m/s]", Color::from_rgb(230, 60, 60)),
                ("vy", "v_y [m/s]", Color::from_rgb(60, 160, 60)),
                ("vz", "v_z [m/s]", Color::from_rgb(60, 100, 230)),
                ("spin_x", "ω_x [rad/s]", Color::from_rgb(230, 60, 60)),
                ("spin_y", "ω_y [rad/s]", Color::from_rgb(60, 160, 60)),
                ("spin_z", "ω_z [rad/s]", Color::from_rgb(60, 100, 230)),
            ];
            for (path, name, color) in series {
                rr(rec.log_static(
                    format!("{}/{path}", paths::BALL),
                    &SeriesLines::new().with_names([name]).with_colors([color]),
                ))?;
            }
            for (path, name, color) in [
                (
                    paths::BALL_BOTTOM,
                    "ball's lowest point z - d/2 [m]",
                    Color::from_rgb(86, 180, 233),
                ),
                (
                    paths::PLATE_Z,
                    "plate (box bottom) z_box(t) [m]",
                    Color::from_rgb(230, 159, 0),
                ),
            ] {
                rr(rec.log_static(
                    path,
                    &SeriesLines::new().with_names([name]).with_colors([color]),
                ))?;
            }
            for k in CollisionKind::ALL {
                rr(rec.log_static(
                    marker_path(k),
                    &SeriesPoints::new()
                        .with_names([format!("{} collision (v_x after)", short_name(k))])
                        .with_colors([KIND_COLORS[k.index()]])
                        .with_marker_sizes([4.0f32]),
                ))?;
            }
        }
        Ok(())
    }

    /// Half size of the drawn container, m: the box, or a thin square plate 20 d across.
    fn container_half_size(&self) -> [f32; 3] {
        if self.plate {
            let half = 10.0 * 2.0 * self.radius;
            [half, half, 0.05 * self.radius]
        } else {
            let [w, g, h] = self.size;
            [w / 2.0, g / 2.0, h / 2.0]
        }
    }

    /// Centre of the drawn container when the box bottom is at `z` (m).
    fn container_centre(&self, z: f32) -> [f32; 3] {
        if self.plate {
            // Under the ball's starting point, its top face at the plate height.
            let t = 0.05 * self.radius;
            [self.plate_centre[0], self.plate_centre[1], z - t]
        } else {
            let [w, g, h] = self.size;
            [w / 2.0, g / 2.0, z + h / 2.0]
        }
    }

    /// A batch of frames: one `send_columns` per entity, N instances per row on `box/balls` and
    /// `box/spins`, one row per frame everywhere.
    fn frames(&mut self, f: &Frames) -> LogResult {
        let k = f.heads.len();
        if k == 0 {
            return Ok(());
        }
        if self.layer.is_some() {
            return self.layer_frames(f);
        }
        let n = f.states.len() / k;
        debug_assert_eq!(n * k, f.states.len(), "every frame holds every ball");
        let rec = self.rec()?.clone();
        let times = [TimeColumn::new_duration_secs(
            TIMELINE,
            f.heads.iter().map(|h| h.t_s),
        )];
        let rows = || std::iter::repeat_n(n, k);
        self.last_frame_s = f.heads[k - 1].t_s;

        let (len, vel, inv_t) = (self.length, self.velocity, 1.0 / self.time);
        let mut positions = Vec::with_capacity(3 * n * k);
        let mut velocities = Vec::with_capacity(3 * n * k);
        let mut colours = Vec::with_capacity(n * k);
        let top = (SPEED_COLOURS - 1) as f64;
        let colour_scale = vel / f64::from(self.v_ref) * top;
        for s in &f.states {
            positions.extend_from_slice(&[
                (s.r.x * len) as f32,
                (s.r.y * len) as f32,
                (s.r.z * len) as f32,
            ]);
            velocities.extend_from_slice(&[
                (s.v.x * vel) as f32,
                (s.v.y * vel) as f32,
                (s.v.z * vel) as f32,
            ]);
            let at = (s.v.length() * colour_scale).min(top) as usize;
            colours.push(self.colours[at]);
        }
        // Spins on every SPIN_EVERY-th frame (counted from the first): arrows need their own
        // copy of the centres, which would otherwise double what a frame costs.
        let spin_frames: Vec<usize> = (0..k)
            .filter(|i| (self.frames_logged + *i as u64).is_multiple_of(SPIN_EVERY))
            .collect();
        if !spin_frames.is_empty() {
            // Arrow length (d/2)·|ω|/ω_ref with ω_ref = v_ref/(d/2): a ball rolling at the
            // reference speed shows an arrow one radius long.
            let spin_scale = inv_t * f64::from(self.radius * self.radius / self.v_ref);
            let mut vectors = Vec::with_capacity(3 * n * spin_frames.len());
            let mut origins = Vec::with_capacity(3 * n * spin_frames.len());
            for &i in &spin_frames {
                origins.extend_from_slice(&positions[3 * n * i..3 * n * (i + 1)]);
                for s in &f.states[n * i..n * (i + 1)] {
                    vectors.extend_from_slice(&[
                        (s.w.x * spin_scale) as f32,
                        (s.w.y * spin_scale) as f32,
                        (s.w.z * spin_scale) as f32,
                    ]);
                }
            }
            let rows = || std::iter::repeat_n(n, spin_frames.len());
            rr(rec.send_columns(
                paths::SPINS,
                [TimeColumn::new_duration_secs(
                    TIMELINE,
                    spin_frames.iter().map(|&i| f.heads[i].t_s),
                )],
                [
                    rr(SerializedComponentBatch::new(
                        vec3_array(vectors),
                        Arrows3D::descriptor_vectors(),
                    )
                    .partitioned(rows()))?,
                    rr(SerializedComponentBatch::new(
                        vec3_array(origins),
                        Arrows3D::descriptor_origins(),
                    )
                    .partitioned(rows()))?,
                ],
            ))?;
        }
        rr(rec.send_columns(
            paths::BALLS,
            times.clone(),
            [
                rr(SerializedComponentBatch::new(
                    vec3_array(positions),
                    Points3D::descriptor_positions(),
                )
                .partitioned(rows()))?,
                rr(SerializedComponentBatch::new(
                    Arc::new(UInt32Array::from(colours)),
                    Points3D::descriptor_colors(),
                )
                .partitioned(rows()))?,
                rr(SerializedComponentBatch::new(
                    vec3_array(velocities),
                    ComponentDescriptor::partial(BALL_VELOCITY),
                )
                .partitioned(rows()))?,
            ],
        ))?;
        let c = self.container;
        let z_box: Vec<f64> = f.heads.iter().map(|h| c.z_box(c.omega * h.tau)).collect();
        if !self.whole_box && !self.single && self.band.reference == BandReference::Plate {
            let [w, g, _] = self.size;
            let mid = 0.5 * (self.band.lo + self.band.hi);
            let centres = z_box
                .iter()
                .flat_map(|&z| [w / 2.0, g / 2.0, ((z + mid) * len) as f32])
                .collect();
            rr(rec.send_columns(
                paths::BAND,
                times.clone(),
                [rr(SerializedComponentBatch::new(
                    vec3_array(centres),
                    Boxes3D::descriptor_centers(),
                )
                .column_of_unit_batches())?],
            ))?;
        }
        let centres = z_box
            .iter()
            .flat_map(|&z| self.container_centre((z * len) as f32))
            .collect();
        rr(rec.send_columns(
            paths::CONTAINER,
            times.clone(),
            [rr(SerializedComponentBatch::new(
                vec3_array(centres),
                Boxes3D::descriptor_centers(),
            )
            .column_of_unit_batches())?],
        ))?;
        for kind in CollisionKind::ALL {
            let counts = f.heads.iter().map(|h| h.counts[kind.index()] as f64);
            rr(rec.send_columns(
                format!("{}/{}", paths::COUNTS, kind.name()),
                times.clone(),
                rr(Scalars::new(counts).columns_of_unit_batches())?,
            ))?;
        }
        if self.single {
            // The camera follows the ball: a transform that moves with it (a view can track
            // an entity's transform, not a point).
            let centres: Vec<f32> = (0..k)
                .flat_map(|i| {
                    let r = f.states[i * n].r;
                    [(r.x * len) as f32, (r.y * len) as f32, (r.z * len) as f32]
                })
                .collect();
            rr(rec.send_columns(
                paths::TRACK,
                times.clone(),
                [rr(SerializedComponentBatch::new(
                    vec3_array(centres),
                    Transform3D::descriptor_translation(),
                )
                .column_of_unit_batches())?],
            ))?;
            let first = |frame: usize| f.states[frame * n];
            let series: [&dyn Fn(usize) -> f64; 6] = [
                &|i| first(i).v.x * vel,
                &|i| first(i).v.y * vel,
                &|i| first(i).v.z * vel,
                &|i| first(i).w.x * inv_t,
                &|i| first(i).w.y * inv_t,
                &|i| first(i).w.z * inv_t,
            ];
            if n > 0 {
                // Heights: the ball's lowest point and the plate under it.
                let bottom = (0..k).map(|i| first(i).r.z * len - f64::from(self.radius));
                rr(rec.send_columns(
                    paths::BALL_BOTTOM,
                    times.clone(),
                    rr(Scalars::new(bottom).columns_of_unit_batches())?,
                ))?;
                rr(rec.send_columns(
                    paths::PLATE_Z,
                    times.clone(),
                    rr(Scalars::new(z_box.iter().map(|z| z * len)).columns_of_unit_batches())?,
                ))?;
                for (name, value) in BALL_SERIES.iter().zip(series) {
                    // Through f32, as the per-frame values always were.
                    let v = (0..k).map(|i| f64::from(value(i) as f32));
                    rr(rec.send_columns(
                        format!("{}/{name}", paths::BALL),
                        times.clone(),
                        rr(Scalars::new(v).columns_of_unit_batches())?,
                    ))?;
                }
            }
            self.frames_logged += k as u64;
            return Ok(());
        }
        for (i, (head, z)) in f.heads.iter().zip(z_box).enumerate() {
            // As the measurement: nothing of the warm-up.
            if head.cycle >= self.warmup {
                for s in &f.states[i * n..(i + 1) * n] {
                    if self.whole_box || self.band.contains(s.r.z, z) {
                        self.vx.push(s.v.x * vel);
                        self.vz.push(s.v.z * vel);
                    }
                }
            }
            self.frames_logged += 1;
            if head.t_s >= self.next_histogram_s {
                self.histograms(head.t_s)?;
                self.next_histogram_s = head.t_s + HISTOGRAM_INTERVAL_S;
            }
        }
        Ok(())
    }

    /// The layer's frames: the balls (on the frames that carry them) coloured by their height
    /// above the plate, the plate, the counts, the height images and the pattern series.
    fn layer_frames(&mut self, f: &Frames) -> LogResult {
        let Some(layer) = self.layer.as_mut() else {
            return Ok(());
        };
        let rec = self.rec.clone().ok_or("the recording is closed")?;
        let k = f.heads.len();
        let n = f.states.len() / k;
        let len = self.length;
        let times = [TimeColumn::new_duration_secs(
            TIMELINE,
            f.heads.iter().map(|h| h.t_s),
        )];
        self.last_frame_s = f.heads[k - 1].t_s;
        let with_balls: Vec<usize> = (0..k).filter(|&i| layer.has_balls(&f.heads[i])).collect();
        if !with_balls.is_empty() {
            let mut positions = Vec::with_capacity(3 * n * with_balls.len());
            let mut colours = Vec::with_capacity(n * with_balls.len());
            for &i in &with_balls {
                let plate = layer.plate_z(f.heads[i].tau);
                for s in &f.states[i * n..(i + 1) * n] {
                    positions.extend_from_slice(&[
                        (s.r.x * len) as f32,
                        (s.r.y * len) as f32,
                        (s.r.z * len) as f32,
                    ]);
                    colours.push(height_colour(s.r.z - plate).0);
                }
            }
            let rows = || std::iter::repeat_n(n, with_balls.len());
            rr(rec.send_columns(
                paths::BALLS,
                [TimeColumn::new_duration_secs(
                    TIMELINE,
                    with_balls.iter().map(|&i| f.heads[i].t_s),
                )],
                [
                    rr(SerializedComponentBatch::new(
                        vec3_array(positions),
                        Points3D::descriptor_positions(),
                    )
                    .partitioned(rows()))?,
                    rr(SerializedComponentBatch::new(
                        Arc::new(UInt32Array::from(colours)),
                        Points3D::descriptor_colors(),
                    )
                    .partitioned(rows()))?,
                ],
            ))?;
        }
        let [w, g, _] = self.size;
        let centres = f
            .heads
            .iter()
            .flat_map(|h| {
                let z = (layer.plate_z(h.tau) * len) as f32;
                [w / 2.0, g / 2.0, z - 0.05 * self.radius]
            })
            .collect();
        rr(rec.send_columns(
            paths::PLATE,
            times.clone(),
            [rr(SerializedComponentBatch::new(
                vec3_array(centres),
                Boxes3D::descriptor_centers(),
            )
            .column_of_unit_batches())?],
        ))?;
        for kind in CollisionKind::ALL {
            let counts = f.heads.iter().map(|h| h.counts[kind.index()] as f64);
            rr(rec.send_columns(
                format!("{}/{}", paths::COUNTS, kind.name()),
                times.clone(),
                rr(Scalars::new(counts).columns_of_unit_batches())?,
            ))?;
        }
        layer.frames(&rec, &f.heads, &f.states)?;
        self.frames_logged += k as u64;
        Ok(())
    }

    /// Log the densities of v_x/σ_x and v_z/σ_z at `t_s`, σ² = <v²> over all samples so far,
    /// and what they count.
    fn histograms(&self, t_s: f64) -> LogResult {
        let rec = self.rec()?;
        rec.set_duration_secs(TIMELINE, t_s);
        for (path, samples) in [(paths::HIST_VX, &self.vx), (paths::HIST_VZ, &self.vz)] {
            rr(rec.log(path, &BarChart::new(samples.density())))?;
        }
        rr(rec.log(
            paths::HIST_STATS,
            &TextDocument::from_markdown(self.histogram_text()),
        ))?;
        Ok(())
    }

    /// What the live histograms hold so far: region, cycles, samples and σ.
    fn histogram_text(&self) -> String {
        let region = if self.whole_box {
            "every ball in the box".to_string()
        } else {
            format!("the balls with {} d ≤ z < {} d", self.band.lo, self.band.hi)
        };
        let cycles = if self.warmup == 0 {
            "every frame from the start".to_string()
        } else {
            format!(
                "every frame from cycle {} on (the warm-up excluded)",
                self.warmup
            )
        };
        let stat = |c: &str, h: &BandHistogram| match h.sigma() {
            Some(s) => format!("v_{c}: {} samples, σ_{c} = {s:.4e} m/s", h.samples()),
            None => format!("v_{c}: no samples yet"),
        };
        format!(
            "**Live** histograms of {region}, {cycles}: {}; {}. Blue bars: bins 0.1 σ wide; orange \
             stems between them: the Gaussian exp(-x²/2)/√(2π). The summary's measurement samples only its phases.",
            stat("x", &self.vx),
            stat("z", &self.vz),
        )
    }

    fn events(&mut self, ev: &[CollisionRecord]) -> LogResult {
        if ev.is_empty() {
            return Ok(());
        }
        let rec = self.rec()?.clone();
        let (len, period, time) = (self.length, self.period, self.time);
        let t: Vec<f64> = ev.iter().map(|e| e.time.absolute(period) * time).collect();
        // One row per collision, each at its own nanosecond of `sim_time`: a collision that
        // rounds to the nanosecond of the one before it goes 1 ns later (the exact time is `t`),
        // so that no reader that merges rows of equal time (a dataframe query on `sim_time`)
        // can lose one.
        let nanos: Vec<i64> = t
            .iter()
            .map(|&s| {
                let ns = ((1e9 * s).round() as i64).max(self.last_event_ns + 1);
                self.last_event_ns = ns;
                ns
            })
            .collect();
        let times = TimeColumn::new_duration_nanos(TIMELINE, nanos);
        let points = ev
            .iter()
            .flat_map(|e| {
                [
                    (e.point.x * len) as f32,
                    (e.point.y * len) as f32,
                    (e.point.z * len) as f32,
                ]
            })
            .collect();
        let unit = |a: ArrayRef, d: ComponentDescriptor| {
            rr(SerializedComponentBatch::new(a, d).column_of_unit_batches())
        };
        let f64_col = |name: &'static str, f: &dyn Fn(&CollisionRecord) -> f64| {
            unit(
                Arc::new(Float64Array::from_iter_values(ev.iter().map(f))),
                ComponentDescriptor::partial(name),
            )
        };
        let vel = self.velocity;
        let columns = [
            unit(vec3_array(points), Points3D::descriptor_positions())?,
            unit(
                Arc::new(UInt16Array::from_iter_values(
                    ev.iter().map(|e| e.kind.index() as u16),
                )),
                Points3D::descriptor_class_ids(),
            )?,
            unit(
                Arc::new(Float64Array::from(t)),
                ComponentDescriptor::partial(EV_T),
            )?,
            f64_col(EV_VN, &|e| e.vn * vel)?,
            f64_col(EV_E, &|e| e.e)?,
            f64_col(EV_BETA, &|e| e.beta)?,
            unit(
                Arc::new(UInt32Array::from_iter_values(ev.iter().map(|e| e.i))),
                ComponentDescriptor::partial(EV_I),
            )?,
            // j: one value for ball-ball rows, none for wall rows (an empty list, not a sentinel).
            rr(SerializedComponentBatch::new(
                Arc::new(UInt32Array::from_iter_values(ev.iter().filter_map(|e| e.j))),
                ComponentDescriptor::partial(EV_J),
            )
            .partitioned(ev.iter().map(|e| usize::from(e.j.is_some()))))?,
            unit(
                Arc::new(BooleanArray::from_iter(ev.iter().map(|e| Some(e.tc)))),
                ComponentDescriptor::partial(EV_TC),
            )?,
        ];
        rr(rec.send_columns(paths::EVENTS, [times.clone()], columns))?;
        self.events_logged += ev.len() as u64;

        if self.single {
            self.ball_series(ev, &times)?;
        }
        Ok(())
    }

    /// Post-collision velocity and spin of the single ball, and markers at the collision
    /// instants (on the v_x curve, so that the staircase's steps are labelled by wall).
    fn ball_series(&self, ev: &[CollisionRecord], times: &TimeColumn) -> LogResult {
        let rec = self.rec()?;
        let (vel, inv_t) = (self.velocity, 1.0 / self.time);
        let comps: [&dyn Fn(&CollisionRecord) -> f64; 6] = [
            &|e| e.v_i.x * vel,
            &|e| e.v_i.y * vel,
            &|e| e.v_i.z * vel,
            &|e| e.w_i.x * inv_t,
            &|e| e.w_i.y * inv_t,
            &|e| e.w_i.z * inv_t,
        ];
        for (name, f) in BALL_SERIES.iter().zip(comps) {
            let cols = rr(Scalars::new(ev.iter().map(f)).columns_of_unit_batches())?;
            rr(rec.send_columns(format!("{}/{name}", paths::BALL), [times.clone()], cols))?;
        }
        let (period, time) = (self.period, self.time);
        // At a bottom collision the ball touches the plate: both heights are the contact's.
        let bottom: Vec<&CollisionRecord> = ev
            .iter()
            .filter(|e| e.kind == CollisionKind::BallBottom)
            .collect();
        if !bottom.is_empty() {
            let t = TimeColumn::new_duration_secs(
                TIMELINE,
                bottom.iter().map(|e| e.time.absolute(period) * time),
            );
            let c = self.container;
            let len = self.length;
            let plate = bottom.iter().map(|e| c.z_box(c.omega * e.time.tau) * len);
            rr(rec.send_columns(
                paths::PLATE_Z,
                [t.clone()],
                rr(Scalars::new(plate).columns_of_unit_batches())?,
            ))?;
            let contact = bottom.iter().map(|e| e.point.z * len);
            rr(rec.send_columns(
                paths::BALL_BOTTOM,
                [t],
                rr(Scalars::new(contact).columns_of_unit_batches())?,
            ))?;
        }
        for k in CollisionKind::ALL {
            let of_kind: Vec<&CollisionRecord> = ev.iter().filter(|e| e.kind == k).collect();
            if of_kind.is_empty() {
                continue;
            }
            let t = TimeColumn::new_duration_secs(
                TIMELINE,
                of_kind.iter().map(|e| e.time.absolute(period) * time),
            );
            let cols =
                rr(Scalars::new(of_kind.iter().map(|e| e.v_i.x * vel)).columns_of_unit_batches())?;
            rr(rec.send_columns(marker_path(k), [t], cols))?;
        }
        Ok(())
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

/// The balls' velocities (m/s, f32) on `box/balls`, one per instance.
pub(crate) const BALL_VELOCITY: &str = "velocity";

/// Custom event columns (component names on `events/collisions`).
pub(crate) const EV_T: &str = "t";
pub(crate) const EV_I: &str = "i";
pub(crate) const EV_J: &str = "j";
pub(crate) const EV_VN: &str = "v_n";
pub(crate) const EV_E: &str = "e";
pub(crate) const EV_BETA: &str = "beta";
pub(crate) const EV_TC: &str = "tc";

/// The single ball's series under `ball/`: velocity (m/s), then spin (rad/s).
pub(crate) const BALL_SERIES: [&str; 6] = ["vx", "vy", "vz", "spin_x", "spin_y", "spin_z"];

fn short_name(k: CollisionKind) -> &'static str {
    k.name().trim_start_matches("ball_")
}

pub(crate) fn marker_path(k: CollisionKind) -> String {
    format!("{}/collisions/{}", paths::BALL, short_name(k))
}

/// A column of 3-vectors (positions, vectors, centres) from flat x, y, z values, without copying.
fn vec3_array(flat: Vec<f32>) -> ArrayRef {
    let item = Arc::new(Field::new("item", DataType::Float32, false));
    Arc::new(FixedSizeListArray::new(
        item,
        3,
        Arc::new(Float32Array::from(flat)),
        None,
    ))
}

/// A perceptually ordered blue-to-yellow-to-red ramp for speed / v_ref in [0, 1].
fn speed_color(x: f32) -> Color {
    let x = x.clamp(0.0, 1.0);
    let stops: [(f32, [f32; 3]); 4] = [
        (0.0, [40.0, 60.0, 200.0]),
        (0.35, [40.0, 190.0, 220.0]),
        (0.7, [250.0, 220.0, 40.0]),
        (1.0, [220.0, 40.0, 30.0]),
    ];
    let mut rgb = stops[3].1;
    for w in stops.windows(2) {
        let ((x0, c0), (x1, c1)) = (w[0], w[1]);
        if x <= x1 {
            let s = (x - x0) / (x1 - x0);
            rgb = [0, 1, 2].map(|i| c0[i] + s * (c1[i] - c0[i]));
            break;
        }
    }
    Color::from_rgb(rgb[0] as u8, rgb[1] as u8, rgb[2] as u8)
}

/// The run description: what the recording holds, the scene and its parameters.
fn description(setup: &Setup, v_ref: f64, frames: FrameSchedule) -> String {
    if let (SceneKind::Layer, FrameSchedule::Phases { dense_from_cycle }) = (setup.kind, frames) {
        return layer_description(setup, dense_from_cycle);
    }
    let p = &setup.params;
    let u = &setup.units;
    let walls: Vec<&str> = WallId::ALL
        .iter()
        .filter(|w| setup.world.container.walls.has(**w))
        .map(|w| match w {
            WallId::EndLeft => "left end wall",
            WallId::EndRight => "right end wall",
            WallId::SideFront => "front sidewall",
            WallId::SideBack => "back sidewall",
            WallId::Bottom => "bottom",
            WallId::Lid => "lid",
        })
        .collect();
    let kinds: Vec<String> = CollisionKind::ALL
        .iter()
        .map(|k| format!("{} = {}", k.index(), k.name()))
        .collect();
    format!(
        "# sidewall `{scene}`\n\n\
         sidewall {version}, seed {seed}, N = {n}, d = {d} m, f = {f} Hz, Γ = {gamma}.\n\
         Walls: {walls}.\n\n\
         All positions in metres, velocities in m/s, spins in rad/s, timeline `sim_time` in \
         seconds. Time unit of the engine sqrt(d/g) = {tu:.6e} s.\n\n\
         - `box/balls`: ball centres, radius d/2, coloured by speed (blue 0 → red ≥ {v_ref:.4} \
         m/s, the plate's peak speed A·ω when driven); `velocity`: each ball's velocity [m/s].\n\
         - `box/spins`: spin arrows, length (d/2)·|ω|/ω_ref, ω_ref = {w_ref:.4e} rad/s, every \
         {spin_every} frames.\n\
         - `box/container`: the container at z_box(t) = A sin(ωt), A = {amp:.4e} m.\n\
         - `events/collisions`: one row per collision, each at its own nanosecond of `sim_time` \
         (a collision that would share the nanosecond of the previous one is placed 1 ns later; \
         `t` is exact): contact point, `class_ids` = kind ({kinds}), `t` [s], `i`, `j` (empty \
         for walls), `v_n` [m/s], `e`, `beta`, `tc`.\n\
         - `counts/*`: cumulative collisions per kind, at frames.\n\
         - `histograms/vx`, `histograms/vz` (many-ball scenes): live densities of v/σ \
         (σ² = <v²>) for {region}, over every frame so far {warmup}; `histograms/*/gaussian`: \
         the Gaussian of the same σ; `histograms/stats`: the samples and σ.\n\
         - `box/band` (scenes with gravity): the measurement band.\n\
         - `ball/*` (single-particle scenes): post-collision and per-frame v and ω; \
         `ball/collisions/*` marks each collision on the v_x curve; `ball/bottom_z` and \
         `ball/plate_z`: the heights of the ball's lowest point and of the plate [m].\n\n\
         ## Parameters\n\n```toml\n{toml}```\n",
        scene = setup.scene,
        version = env!("CARGO_PKG_VERSION"),
        seed = p.seed,
        n = p.n,
        d = p.diameter,
        f = p.frequency,
        gamma = p.gamma,
        walls = walls.join(", "),
        tu = u.time,
        w_ref = v_ref / (setup.world.max_radius * u.length),
        spin_every = SPIN_EVERY,
        amp = setup.world.container.amp * u.length,
        region = if setup.kind == SceneKind::Cooling {
            "every ball (the box has no gravity and no band)".to_string()
        } else {
            format!(
                "balls with {} d ≤ z < {} d ({:?} reference)",
                p.band_lo, p.band_hi, p.band_reference
            )
        },
        warmup = if p.warmup_cycles == 0 {
            "(no warm-up)".to_string()
        } else {
            format!("from cycle {} on (the warm-up excluded)", p.warmup_cycles)
        },
        kinds = kinds.join(", "),
        toml = wrap_toml(&p.to_toml_documented(setup.scene), TOML_WIDTH),
    )
}

/// Characters per line of the parameters in the description: a code block does not wrap, and
/// the Description view is about this wide at the default window.
const TOML_WIDTH: usize = 64;

/// `toml` with every line longer than `width` broken: a value's trailing comment goes onto
/// comment lines of its own, after the value, and long comments are wrapped at spaces. What
/// TOML reads is unchanged.
fn wrap_toml(toml: &str, width: usize) -> String {
    let mut out = String::new();
    for line in toml.lines() {
        if line.chars().count() <= width {
            out.push_str(line);
            out.push('\n');
            continue;
        }
        // A value line's comment starts at the first `#` outside a string.
        let mut in_string = false;
        let mut split = None;
        for (i, ch) in line.char_indices() {
            match ch {
                '"' => in_string = !in_string,
                '#' if !in_string => {
                    split = Some(i);
                    break;
                }
                _ => {}
            }
        }
        let (head, comment) = match split {
            Some(i) => (line[..i].trim_end(), line[i + 1..].trim()),
            None => (line, ""),
        };
        if !head.is_empty() {
            out.push_str(head);
            out.push('\n');
        }
        let indent = if head.is_empty() { "# " } else { "  # " };
        let mut current = String::new();
        for word in comment.split_whitespace() {
            if !current.is_empty() && indent.len() + current.len() + 1 + word.len() > width {
                out.push_str(indent);
                out.push_str(&current);
                out.push('\n');
                current.clear();
            }
            if !current.is_empty() {
                current.push(' ');
            }
            current.push_str(word);
        }
        if !current.is_empty() {
            out.push_str(indent);
            out.push_str(&current);
            out.push('\n');
        }
    }
    out
}

/// What a layer recording holds (its entities differ from the other scenes').
fn layer_description(setup: &Setup, dense_from_cycle: u64) -> String {
    let p = &setup.params;
    let u = &setup.units;
    let c = &setup.world.container;
    format!(
        "# sidewall `layer`\n\n\
         sidewall {version}, seed {seed}, N = {n}, d = {d} m (mean; polydispersity {pd}), \
         Γ = {gamma}, f* = {f_star} (f = {f} Hz), case {case}. A {w} d x {g} d box and a lid \
         {lid:.3} d above the plate's mean position, at rest; the plate at z = A sin(ωt), \
         A = {amp:.4} d.\n\n\
         Positions in metres, timeline `sim_time` in seconds (the engine's unit sqrt(d/g) = \
         {tu:.6e} s). One frame per drive cycle (phase 0) while the layer settles, and all \
         {phases} phases per cycle in the run's last cycles (from cycle {dense}).\n\n\
         - `layer/height`: the top surface seen from above (x right, y up): per cell of about \
         one d the highest sphere top above the plate, smoothed (Gaussian, 2 cells), coloured \
         from its mean - 2.5 sd (dark) to mean + 2.5 sd (bright) in each frame.\n\
         - `pattern/*`: the surface's contrast (d), dominant wavelength (d) and angular orders \
         Q2, Q4, Q6 (the benchmark's metrics; docs/physics.md §9.4).\n\
         - `box/balls`: ball centres with their own radii, coloured by height above the plate \
         (dark 0 to bright {range} d), at phase 0 of every 10th cycle and every frame of the \
         last cycles.\n\
         - `box/container`: the box and lid; `box/plate`: the plate.\n\
         - `counts/*`: cumulative collisions per kind. Single collisions are not logged by \
         default (`--log-events all` logs them: billions for a settled layer).\n\n\
         ## Parameters\n\n```toml\n{toml}```\n",
        version = env!("CARGO_PKG_VERSION"),
        seed = p.seed,
        n = p.n,
        d = p.diameter,
        pd = p.polydispersity,
        gamma = p.gamma,
        f_star = p.f_star.map_or("unset".into(), |f| f.to_string()),
        f = p.frequency,
        case = p.case.map_or("none".into(), |c| c.to_string()),
        w = c.width,
        g = c.gap,
        lid = c.lid_level(0.0),
        amp = c.amp,
        tu = u.time,
        phases = p.phases,
        dense = dense_from_cycle,
        range = super::layer::BALL_HEIGHT_RANGE,
        toml = wrap_toml(&p.to_toml_documented(setup.scene), TOML_WIDTH),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connect_urls() {
        assert_eq!(connect_url(""), rerun::DEFAULT_CONNECT_URL);
        assert_eq!(
            connect_url("10.0.0.2:9876"),
            "rerun+http://10.0.0.2:9876/proxy"
        );
        assert_eq!(
            connect_url("rerun+http://h:1/proxy"),
            "rerun+http://h:1/proxy"
        );
    }

    #[test]
    fn long_parameter_lines_wrap_and_read_back_the_same() {
        let text = "# a header comment that is much longer than the width we allow here\n\
                    n = 130                # number of spheres\n\
                    name = \"a # b\"         # a string with a hash, and a comment that goes on and on\n\
                    short = 1\n";
        let wrapped = wrap_toml(text, 30);
        assert!(
            wrapped.lines().all(|l| l.chars().count() <= 30),
            "{wrapped}"
        );
        let a: toml::Table = toml::from_str(text).unwrap();
        let b: toml::Table = toml::from_str(&wrapped).unwrap();
        assert_eq!(a, b);
        assert!(
            wrapped.contains("name = \"a # b\"\n  # a string"),
            "{wrapped}"
        );
        // Every word of the comments is kept.
        let words = |t: &str| t.split_whitespace().filter(|w| *w != "#").count();
        assert_eq!(words(text), words(&wrapped));
    }

    #[test]
    fn every_scene_s_parameters_read_back_after_wrapping() {
        for info in crate::scene::SCENES {
            let p = (info.defaults)();
            let text = p.to_toml_documented(info.name);
            let wrapped = wrap_toml(&text, TOML_WIDTH);
            let a: toml::Table = toml::from_str(&text).unwrap();
            let b: toml::Table = toml::from_str(&wrapped).unwrap();
            assert_eq!(a, b, "{}", info.name);
            assert!(
                wrapped.lines().all(|l| l.chars().count() <= TOML_WIDTH),
                "{}",
                info.name
            );
        }
    }

    #[test]
    fn speed_colours_run_from_blue_to_red() {
        assert_eq!(speed_color(0.0), Color::from_rgb(40, 60, 200));
        assert_eq!(speed_color(2.0), Color::from_rgb(220, 40, 30));
    }
}
