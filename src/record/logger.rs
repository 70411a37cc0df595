//! The `sidewall-logger` thread: owns the `RecordingStream`, sets the `sim_time` timeline on its
//! own thread (Rerun's time is per thread), and maps [`Msg`]s onto Rerun archetypes.

use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::Receiver;
use rerun::external::arrow::array::{ArrayRef, BooleanArray, Float64Array, UInt32Array};
use rerun::sink::LogSink;
use rerun::{
    AnnotationContext, Arrows3D, BarChart, Boxes3D, Color, ComponentDescriptor, FillMode, Points3D,
    RecordingStream, RecordingStreamBuilder, Rgba32, Scalars, SerializedComponentBatch,
    SerializedComponentColumn, SeriesLines, SeriesPoints, TextDocument, TimeColumn,
};

use super::{paths, Event, Frame, LoggerOutcome, Msg, RecordConfig, RecordError, TIMELINE};
use super::{Summary, HISTOGRAM_EVERY};
use crate::engine::{CollisionKind, WallId};
use crate::scene::{SceneKind, Setup};

/// How often (wall clock) the logger flushes: a flush is the only way to learn that the file
/// writer has failed (a full disk would otherwise go unnoticed until the end), and it bounds what
/// a crash loses, since rows logged with `log` wait in Rerun's batcher until a flush.
const HEALTH_CHECK: Duration = Duration::from_millis(250);
/// How long a flush may wait for a slow viewer connection before the recording gives up.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(30);

/// Histogram bins of v/σ: 0.1 wide over [-6, 6].
const HIST_LO: f64 = -6.0;
const HIST_WIDTH: f64 = 0.1;
const HIST_BINS: usize = 120;

/// Colours of the collision kinds, indexed by [`CollisionKind::index`].
const KIND_COLORS: [Rgba32; 5] = [
    Rgba32::from_rgb(230, 159, 0),
    Rgba32::from_rgb(86, 180, 233),
    Rgba32::from_rgb(0, 158, 115),
    Rgba32::from_rgb(213, 94, 0),
    Rgba32::from_rgb(204, 121, 167),
];

/// The application id: one per scene, so that a saved blueprint (`blueprints/<scene>.rbl`)
/// applies to that scene's recordings only.
pub(crate) fn application_id(scene: &str) -> rerun::ApplicationId {
    rerun::ApplicationId::new_or_unknown(format!("sidewall_{scene}"))
}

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

/// Open the recording stream on its sinks, with the scene's blueprint attached.
pub(crate) fn open_stream(
    setup: &Setup,
    cfg: &RecordConfig,
) -> Result<RecordingStream, RecordError> {
    let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
    if let Some(path) = &cfg.out {
        let sink = rerun::sink::FileSink::new(path).map_err(|e| RecordError::Create {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        sinks.push(Box::new(sink));
    }
    if let Some(addr) = &cfg.connect {
        let url = connect_url(addr);
        let uri = url
            .parse::<rerun::external::re_uri::ProxyUri>()
            .map_err(|e| RecordError::Connect {
                url: url.clone(),
                message: e.to_string(),
            })?;
        sinks.push(Box::new(rerun::sink::GrpcSink::new(uri)));
    }
    if sinks.is_empty() {
        return Err(RecordError::NoDestination);
    }
    let rec = RecordingStreamBuilder::new(application_id(setup.scene))
        .recording_name(format!("{} seed {}", setup.scene, setup.params.seed))
        .with_blueprint(super::blueprint_for(setup.kind))
        .set_sinks(sinks)
        .map_err(|e| RecordError::Start(e.to_string()))?;
    // Wall-clock time means nothing for a simulation and costs bytes on every row; `sim_time`
    // is the only timeline.
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    Ok(rec)
}

/// Start the logger thread.
pub(crate) fn spawn(
    rec: RecordingStream,
    setup: &Setup,
    cfg: &RecordConfig,
    rx: Receiver<Msg>,
    failure: Arc<OnceLock<String>>,
) -> Result<JoinHandle<LoggerOutcome>, RecordError> {
    let mut logger = Logger::new(rec, setup, cfg);
    std::thread::Builder::new()
        .name("sidewall-logger".into())
        .spawn(move || logger.run(&rx, &failure))
        .map_err(|e| RecordError::Start(format!("cannot spawn the logger thread: {e}")))
}

struct Logger {
    rec: Option<RecordingStream>,
    target: String,
    description: String,
    single: bool,
    plate: bool,
    radius: f32,
    /// Speed that maps to the top of the colour scale, m/s.
    v_ref: f32,
    /// Container geometry, m: (width, gap, height); plate: the drawn plate's centre (x, y).
    size: [f32; 3],
    plate_centre: [f32; 2],
    vx: Vec<f64>,
    vz: Vec<f64>,
    events_logged: u64,
    frames_logged: u64,
}

/// Whatever went wrong in the logger, as the message `failed()` reports.
type LogResult = Result<(), String>;

fn rr<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

impl Logger {
    fn new(rec: RecordingStream, setup: &Setup, cfg: &RecordConfig) -> Logger {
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
            rec: Some(rec),
            target: target.join(" and "),
            description: description(setup, v_ref),
            single: setup.single_particle(),
            plate: setup.kind == SceneKind::Plate,
            radius: (setup.world.radius * u.length) as f32,
            v_ref: v_ref as f32,
            size: [
                (c.width * u.length) as f32,
                (c.gap * u.length) as f32,
                (c.height * u.length) as f32,
            ],
            plate_centre: [(first.x * u.length) as f32, (first.y * u.length) as f32],
            vx: Vec::new(),
            vz: Vec::new(),
            events_logged: 0,
            frames_logged: 0,
        }
    }

    fn run(&mut self, rx: &Receiver<Msg>, failure: &OnceLock<String>) -> LoggerOutcome {
        // The description goes to the file at once, so that even a run cut short by a crash or a
        // full disk says what it was.
        let mut error = self.log_static().and_then(|()| self.flush()).err();
        let mut last_check = Instant::now();
        while let Ok(msg) = rx.recv() {
            if error.is_some() {
                // Keep draining so that the simulation never blocks on a dead logger; it stops
                // at its next `failed()` check.
                continue;
            }
            let finish = matches!(msg, Msg::Finish(_));
            let res = match msg {
                Msg::Frame(f) => self.frame(&f),
                Msg::Events(ev) => self.events(&ev),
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
        // Dropping the last handle writes the .rrd footer; flush first so nothing is lost.
        if let Some(rec) = self.rec.take() {
            if let Err(e) = rec.flush_with_timeout(FLUSH_TIMEOUT) {
                if error.is_none() {
                    error = Some(e.to_string());
                    let _ = failure.set(format!("writing {}: {e}", self.target));
                }
            }
            drop(rec);
        }
        LoggerOutcome {
            events_logged: self.events_logged,
            frames_logged: self.frames_logged,
            error: error.map(|e| format!("writing {}: {e}", self.target)),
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
                // What Rerun's file sink reports once its writer thread hit a write error.
                rerun::sink::SinkFlushError::Failed { message }
                    if message.contains("shut down") =>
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
        // Contact points are drawn small; one static radius instead of one per row.
        rr(rec.log_static(
            paths::EVENTS,
            &Points3D::update_fields().with_radii([self.radius * 0.3]),
        ))?;
        rr(rec.log_static(
            paths::CONTAINER,
            &Boxes3D::update_fields()
                .with_fill_mode(if self.plate {
                    FillMode::Solid
                } else {
                    FillMode::MajorWireframe
                })
                .with_colors([Color::from_rgb(160, 160, 160)]),
        ))?;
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

    fn frame(&mut self, f: &Frame) -> LogResult {
        let rec = self.rec()?;
        rec.set_duration_secs(TIMELINE, f.t);
        let colors = f
            .velocities
            .iter()
            .map(|v| speed_color((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() / self.v_ref));
        rr(rec.log(
            paths::BALLS,
            &Points3D::new(f.positions.iter().copied())
                .with_radii([self.radius])
                .with_colors(colors),
        ))?;
        // Arrow length (d/2)·|ω|/ω_ref with ω_ref = v_ref/(d/2): a ball rolling at the reference
        // speed shows an arrow one radius long.
        let scale = self.radius * self.radius / self.v_ref;
        rr(rec.log(
            paths::SPINS,
            &Arrows3D::from_vectors(
                f.spins
                    .iter()
                    .map(|w| [w[0] * scale, w[1] * scale, w[2] * scale]),
            )
            .with_origins(f.positions.iter().copied())
            .with_radii([self.radius * 0.15]),
        ))?;
        let [w, g, h] = self.size;
        let z = f.z_box as f32;
        let container = if self.plate {
            // No walls: a thin square plate, 20 d across, under the ball's starting point.
            let half = 10.0 * 2.0 * self.radius;
            let t = 0.05 * self.radius;
            Boxes3D::from_centers_and_half_sizes(
                [[self.plate_centre[0], self.plate_centre[1], z - t]],
                [[half, half, t]],
            )
        } else {
            Boxes3D::from_centers_and_half_sizes(
                [[w / 2.0, g / 2.0, z + h / 2.0]],
                [[w / 2.0, g / 2.0, h / 2.0]],
            )
        };
        rr(rec.log(paths::CONTAINER, &container))?;
        for k in CollisionKind::ALL {
            rr(rec.log(
                format!("{}/{}", paths::COUNTS, k.name()),
                &Scalars::single(f.counts[k.index()] as f64),
            ))?;
        }
        if self.single {
            if let (Some(v), Some(s)) = (f.velocities.first(), f.spins.first()) {
                let vals = [v[0], v[1], v[2], s[0], s[1], s[2]];
                for (name, x) in BALL_SERIES.iter().zip(vals) {
                    rr(rec.log(
                        format!("{}/{name}", paths::BALL),
                        &Scalars::single(x as f64),
                    ))?;
                }
            }
        } else {
            for &(vx, vz) in &f.band {
                self.vx.push(vx);
                self.vz.push(vz);
            }
        }
        self.frames_logged += 1;
        if !self.single && self.frames_logged % HISTOGRAM_EVERY == 1 {
            self.histograms()?;
        }
        Ok(())
    }

    /// Log the densities of v_x/σ_x and v_z/σ_z, σ² = <v²> over all samples so far.
    fn histograms(&self) -> LogResult {
        let rec = self.rec()?;
        let centres: Vec<f64> = (0..HIST_BINS)
            .map(|b| HIST_LO + (b as f64 + 0.5) * HIST_WIDTH)
            .collect();
        for (path, samples) in [(paths::HIST_VX, &self.vx), (paths::HIST_VZ, &self.vz)] {
            let density = histogram(samples);
            rr(rec.log(
                path,
                &BarChart::new(density)
                    .with_abscissa(centres.clone())
                    .with_widths(std::iter::repeat_n(HIST_WIDTH as f32, HIST_BINS)),
            ))?;
        }
        Ok(())
    }

    fn events(&mut self, ev: &[Event]) -> LogResult {
        if ev.is_empty() {
            return Ok(());
        }
        let rec = self.rec()?;
        let times = TimeColumn::new_duration_secs(TIMELINE, ev.iter().map(|e| e.t));
        let mut columns: Vec<SerializedComponentColumn> = rr(Points3D::new(
            ev.iter()
                .map(|e| [e.point[0] as f32, e.point[1] as f32, e.point[2] as f32]),
        )
        .with_class_ids(ev.iter().map(|e| e.kind.index() as u16))
        .columns_of_unit_batches())?
        .collect();
        let f64_col = |name: &'static str, f: &dyn Fn(&Event) -> f64| -> Result<_, String> {
            let a: ArrayRef = Arc::new(Float64Array::from_iter_values(ev.iter().map(f)));
            rr(
                SerializedComponentBatch::new(a, ComponentDescriptor::partial(name))
                    .column_of_unit_batches(),
            )
        };
        columns.push(f64_col(EV_T, &|e| e.t)?);
        columns.push(f64_col(EV_VN, &|e| e.v_n)?);
        columns.push(f64_col(EV_E, &|e| e.e)?);
        columns.push(f64_col(EV_BETA, &|e| e.beta)?);
        let i: ArrayRef = Arc::new(UInt32Array::from_iter_values(ev.iter().map(|e| e.i)));
        columns.push(rr(SerializedComponentBatch::new(
            i,
            ComponentDescriptor::partial(EV_I),
        )
        .column_of_unit_batches())?);
        // j: one value for ball-ball rows, none for wall rows (an empty list, not a sentinel).
        let j: ArrayRef = Arc::new(UInt32Array::from_iter_values(ev.iter().filter_map(|e| e.j)));
        columns.push(rr(SerializedComponentBatch::new(
            j,
            ComponentDescriptor::partial(EV_J),
        )
        .partitioned(ev.iter().map(|e| usize::from(e.j.is_some()))))?);
        let tc: ArrayRef = Arc::new(BooleanArray::from(
            ev.iter().map(|e| e.tc).collect::<Vec<_>>(),
        ));
        columns.push(rr(SerializedComponentBatch::new(
            tc,
            ComponentDescriptor::partial(EV_TC),
        )
        .column_of_unit_batches())?);
        rr(rec.send_columns(paths::EVENTS, [times.clone()], columns))?;
        self.events_logged += ev.len() as u64;

        if self.single {
            self.ball_series(ev, &times)?;
        }
        Ok(())
    }

    /// Post-collision velocity and spin of the single ball, and markers at the collision
    /// instants (on the v_x curve, so that the staircase's steps are labelled by wall).
    fn ball_series(&self, ev: &[Event], times: &TimeColumn) -> LogResult {
        let rec = self.rec()?;
        let comps: [&dyn Fn(&Event) -> f64; 6] = [
            &|e| e.v_i[0],
            &|e| e.v_i[1],
            &|e| e.v_i[2],
            &|e| e.w_i[0],
            &|e| e.w_i[1],
            &|e| e.w_i[2],
        ];
        for (name, f) in BALL_SERIES.iter().zip(comps) {
            let cols = rr(Scalars::new(ev.iter().map(f)).columns_of_unit_batches())?;
            rr(rec.send_columns(format!("{}/{name}", paths::BALL), [times.clone()], cols))?;
        }
        for k in CollisionKind::ALL {
            let of_kind: Vec<&Event> = ev.iter().filter(|e| e.kind == k).collect();
            if of_kind.is_empty() {
                continue;
            }
            let t = TimeColumn::new_duration_secs(TIMELINE, of_kind.iter().map(|e| e.t));
            let cols =
                rr(Scalars::new(of_kind.iter().map(|e| e.v_i[0])).columns_of_unit_batches())?;
            rr(rec.send_columns(marker_path(k), [t], cols))?;
        }
        Ok(())
    }

    fn finish(&mut self, s: &Summary) -> LogResult {
        if !self.single && self.frames_logged > 0 {
            self.histograms()?;
        }
        let rec = self.rec()?;
        let json = rr(serde_json::to_string_pretty(s))?;
        let mut text = format!(
            "# Run summary\n\n{} collisions in {:.6} s simulated ({:.2} cycles){}{}.\n\n",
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

/// Density of v/σ in 0.1-wide bins over [-6, 6], σ² = <v²>; samples outside are not shown but
/// count in the normalisation, so the bars integrate to the fraction inside.
fn histogram(samples: &[f64]) -> Vec<f64> {
    let mut bins = vec![0.0; HIST_BINS];
    let n = samples.len();
    if n == 0 {
        return bins;
    }
    let sigma = (samples.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    if sigma <= 0.0 {
        return bins;
    }
    for v in samples {
        let b = ((v / sigma - HIST_LO) / HIST_WIDTH).floor();
        if b >= 0.0 && (b as usize) < HIST_BINS {
            bins[b as usize] += 1.0;
        }
    }
    let norm = 1.0 / (n as f64 * HIST_WIDTH);
    bins.iter_mut().for_each(|b| *b *= norm);
    bins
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
fn description(setup: &Setup, v_ref: f64) -> String {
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
         m/s, the plate's peak speed A·ω when driven).\n\
         - `box/spins`: spin arrows, length (d/2)·|ω|/ω_ref, ω_ref = {w_ref:.4e} rad/s.\n\
         - `box/container`: the container at z_box(t) = A sin(ωt), A = {amp:.4e} m.\n\
         - `events/collisions`: one row per collision: contact point, `class_ids` = kind \
         ({kinds}), `t` [s], `i`, `j` (empty for walls), `v_n` [m/s], `e`, `beta`, `tc`.\n\
         - `counts/*`: cumulative collisions per kind, at frames.\n\
         - `histograms/vx`, `histograms/vz`: density of v/σ (σ² = <v²>) for balls with \
         {blo} d ≤ z ≤ {bhi} d ({bref:?} reference), over all frames so far.\n\
         - `ball/*` (single-particle scenes): post-collision and per-frame v and ω; \
         `ball/collisions/*` marks each collision on the v_x curve.\n\n\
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
        w_ref = v_ref / (setup.world.radius * u.length),
        amp = setup.world.container.amp * u.length,
        blo = p.band_lo,
        bhi = p.band_hi,
        bref = p.band_reference,
        kinds = kinds.join(", "),
        toml = p.to_toml_documented(setup.scene),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_of_a_gaussian_integrates_to_one() {
        // Deterministic, roughly normal samples: sums of uniforms.
        let mut x = 1u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let samples: Vec<f64> = (0..20000)
            .map(|_| (0..12).map(|_| next()).sum::<f64>() - 6.0)
            .collect();
        let h = histogram(&samples);
        let total: f64 = h.iter().sum::<f64>() * HIST_WIDTH;
        assert!((total - 1.0).abs() < 1e-3, "{total}");
        // The peak is near v = 0 at about 1/sqrt(2 pi).
        let peak = h[59].max(h[60]);
        assert!((peak - 0.3989).abs() < 0.03, "{peak}");
    }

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
    fn speed_colours_run_from_blue_to_red() {
        assert_eq!(speed_color(0.0), Color::from_rgb(40, 60, 200));
        assert_eq!(speed_color(2.0), Color::from_rgb(220, 40, 30));
    }
}
