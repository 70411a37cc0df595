//! Recordings: what is logged is what the simulator counted, frames land where the schedule
//! puts them, positions read back match the engine, and cut-short or damaged files are handled.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use sidewall::engine::CollisionKind;
use sidewall::record::{
    export_events_csv, inspect, write_blueprint_files, RecordConfig, RecordError, Recorder,
    Recording,
};
use sidewall::run::{run, Observation, Observer, Summary};
use sidewall::scene::Setup;

fn temp_path(name: &str) -> PathBuf {
    let unique = format!(
        "sidewall-record-{}-{}-{name}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos()
    );
    std::env::temp_dir().join(unique)
}

#[path = "common/recording.rs"]
mod recording;
use recording::{config, default_setup as setup, options};

/// Keeps the engine's positions (m) at the `at`-th frame, and optionally stops the run after
/// `stop_after` frames.
struct Probe {
    length: f64,
    at: u64,
    frames: u64,
    captured: Option<(f64, Vec<[f64; 3]>)>,
    stop_after: Option<(u64, Arc<AtomicBool>)>,
}

impl Probe {
    fn new(setup: &Setup, at: u64) -> Probe {
        Probe {
            length: setup.units.length,
            at,
            frames: 0,
            captured: None,
            stop_after: None,
        }
    }
}

impl Observer for Probe {
    fn observe(&mut self, obs: &Observation<'_>) {
        if !obs.frame {
            return;
        }
        if self.frames == self.at {
            let pos = obs
                .states
                .iter()
                .map(|s| (s.r * self.length).to_array())
                .collect();
            self.captured = Some((obs.time_s, pos));
        }
        self.frames += 1;
        if let Some((n, stop)) = &self.stop_after {
            if self.frames >= *n {
                stop.store(true, Ordering::Relaxed);
            }
        }
    }
}

/// Run `scene` for `duration_s` recording into a temp file; returns the file, the summary, the
/// recorder's stats and the probe.
fn record(
    scene: &str,
    duration_s: f64,
    frame_rate: f64,
    probe_at: u64,
    stop_after: Option<u64>,
) -> (PathBuf, Summary, sidewall::record::RecordStats, Probe) {
    let setup = setup(scene);
    let out = temp_path(&format!("{scene}.rrd"));
    let opts = options(duration_s, frame_rate);
    let mut recorder = Recorder::start(&setup, &config(&out, frame_rate)).unwrap();
    let mut probe = Probe::new(&setup, probe_at);
    probe.stop_after = stop_after.map(|n| (n, opts.stop.clone()));
    let summary = run(&setup, &opts, &mut [&mut recorder, &mut probe]).unwrap();
    assert_eq!(summary.error, None);
    let stats = recorder.finish(&summary).unwrap();
    (out, summary, stats, probe)
}

fn assert_counts_match(report: &sidewall::record::InspectReport, summary: &Summary) {
    for k in CollisionKind::ALL {
        assert_eq!(
            report.events[k.name()],
            summary.events.get(k),
            "logged {} vs simulator",
            k.name()
        );
    }
    assert_eq!(report.total_events, summary.collisions);
}

fn assert_positions_match(out: &std::path::Path, probe: &Probe) {
    let (t, engine) = probe.captured.clone().expect("probe frame reached");
    let rec = Recording::open(out).unwrap();
    let (t_logged, logged) = rec.frame_positions(t).unwrap();
    assert!(
        (t_logged - t).abs() < 1e-9,
        "frame at {t} logged at {t_logged}"
    );
    assert_eq!(logged.len(), engine.len());
    for (a, b) in logged.iter().zip(&engine) {
        for c in 0..3 {
            // Positions are logged as f32 metres.
            assert!(
                (a[c] as f64 - b[c]).abs() <= 1e-6 * (1.0 + b[c].abs()),
                "{a:?} vs {b:?}"
            );
        }
    }
}

#[test]
fn single_particle_recording_matches_the_simulator() {
    let duration = 1.0; // 50 cycles
    let rate = 1000.0;
    let (out, summary, stats, probe) = record("single", duration, rate, 537, None);
    let report = inspect(&out).unwrap();
    assert_eq!(report.truncated, None);
    assert_counts_match(&report, &summary);
    assert!(summary.events.ball_sidewall > 0 && summary.events.ball_bottom > 0);
    // Frame 0 at t = 0, then every 1/rate up to and including the end.
    let expected_frames = (duration * rate).round() as u64 + 1;
    assert_eq!(report.frames, expected_frames);
    assert_eq!(stats.frames_logged, expected_frames);
    assert_eq!(stats.events_logged, summary.collisions);
    let (t0, t1) = report.time_range_s.unwrap();
    assert!(
        t0.abs() < 1e-12 && (t1 - duration).abs() < 1e-6,
        "{t0} {t1}"
    );
    for e in [
        "description",
        "summary",
        "box/balls",
        "box/spins",
        "box/container",
        "events/collisions",
        "counts/ball_sidewall",
        "ball/vx",
        "ball/vz",
        "ball/spin_y",
        "ball/collisions/sidewall",
        "ball/collisions/bottom",
        "ball/bottom_z",
        "ball/plate_z",
    ] {
        assert!(
            report
                .entities
                .iter()
                .any(|x| x == &format!("/{e}") || x == e),
            "missing {e} in {:?}",
            report.entities
        );
    }
    // v_x is logged at every collision and every frame.
    let rec = Recording::open(&out).unwrap();
    assert_eq!(rec.rows("ball/vx"), summary.collisions + expected_frames);
    assert_eq!(
        rec.rows("ball/collisions/sidewall"),
        summary.events.ball_sidewall
    );
    // The heights at every frame and at every bottom collision, where ball and plate meet.
    for e in ["ball/bottom_z", "ball/plate_z"] {
        assert_eq!(
            rec.rows(e),
            summary.events.ball_bottom + expected_frames,
            "{e}"
        );
    }
    assert_positions_match(&out, &probe);

    let csv = temp_path("single.csv");
    let rows = export_events_csv(&out, &csv).unwrap();
    assert_eq!(rows, summary.collisions);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,kind,i,j,x,y,z,v_n,e,beta,tc"));
    let first: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(first.len(), 11);
    assert_eq!(first[3], "", "wall collisions have no j");
    assert_eq!(text.lines().count() as u64, rows + 1);
    let _ = std::fs::remove_file(csv);
    let _ = std::fs::remove_file(out);
}

#[test]
fn cooling_histograms_get_their_reference_once_with_their_first_samples() {
    // The cooling box counts every ball from the start (no warm-up), and its box is at rest:
    // its centre is static, not a row per frame.
    let (out, summary, _, _) = record("cooling", 0.05, 200.0, 0, None);
    assert_eq!(summary.error, None);
    let rec = Recording::open(&out).unwrap();
    assert!(rec.rows("histograms/vx") >= 1);
    for e in ["histograms/vx/gaussian", "histograms/vz/gaussian"] {
        assert_eq!(rec.rows(e), 1, "{e}");
    }
    assert_eq!(
        rec.rows("box/container"),
        0,
        "a box at rest is logged statically"
    );
    let _ = std::fs::remove_file(out);
}

#[test]
fn monolayer_recording_matches_the_simulator() {
    let cycles = 20.0;
    let duration = cycles / 50.0;
    let rate = 1000.0;
    let (out, summary, stats, probe) = record("monolayer", duration, rate, 200, None);
    let report = inspect(&out).unwrap();
    assert_counts_match(&report, &summary);
    assert!(summary.events.ball_ball > 1000, "{:?}", summary.events);
    let expected_frames = (duration * rate).round() as u64 + 1;
    assert_eq!(report.frames, expected_frames);
    assert_eq!(stats.frames_logged, expected_frames);
    // Frames travel in batches: far fewer messages than frames.
    assert!(stats.bytes > 0 && stats.messages > 0 && stats.messages < expected_frames);
    for e in [
        "histograms/vx",
        "histograms/vz",
        "histograms/vx/gaussian",
        "histograms/vz/gaussian",
        "histograms/stats",
        "box/band",
        "counts/ball_ball",
    ] {
        assert!(
            report
                .entities
                .iter()
                .any(|x| x.trim_start_matches('/') == e),
            "missing {e}"
        );
    }
    assert_positions_match(&out, &probe);

    // Events read back in time order, with partners exactly for ball-ball rows.
    let rec = Recording::open(&out).unwrap();
    // 20 cycles are all warm-up (100 cycles): the histograms are empty, and their Gaussian
    // reference is not drawn over empty bars.
    assert!(rec.rows("histograms/vx") > 0);
    for e in ["histograms/vx/gaussian", "histograms/vz/gaussian"] {
        assert_eq!(rec.rows(e), 0, "{e} drawn before any sample");
    }
    let events = rec.events().unwrap();
    assert_eq!(events.len() as u64, summary.collisions);
    assert!(events.windows(2).all(|w| w[0].t <= w[1].t));
    for e in &events {
        assert_eq!(e.j.is_some(), e.kind == CollisionKind::BallBall);
        assert!(e.t >= 0.0 && e.t <= duration + 1e-9);
        assert!(e.v_n >= 0.0 && e.e > 0.0 && e.e <= 1.0);
    }
    let _ = std::fs::remove_file(out);
}

/// Every collision row has its own nanosecond of `sim_time`, so that readers that merge rows of
/// equal time (the Python SDK's dataframe on `sim_time`) keep them all. The monolayer's first
/// 200 cycles (seed 1) hold two collisions 0.17 ns apart that round to the same nanosecond
///; the later one is placed 1 ns later, its exact time kept in `t`.
#[test]
fn collision_rows_have_distinct_times() {
    let (out, summary, _, _) = record("monolayer", 200.0 / 50.0, 50.0, 0, None);
    let rec = Recording::open(&out).unwrap();
    let ns = rec.event_times_ns();
    assert_eq!(ns.len() as u64, summary.collisions);
    assert!(ns.windows(2).all(|w| w[0] < w[1]), "two rows share a time");
    let events = rec.events().unwrap();
    let moved = events
        .iter()
        .zip(&ns)
        .filter(|(e, &t)| (e.t * 1e9).round() as i64 != t)
        .count();
    assert!(
        moved >= 1,
        "the run should hold a collision that needed moving"
    );
    assert!(moved < 10, "{moved} rows moved");
    for (e, &t) in events.iter().zip(&ns) {
        assert!(
            (t as f64 - e.t * 1e9).abs() <= 2.0,
            "a row far from its time"
        );
    }
    let _ = std::fs::remove_file(out);
}

#[test]
fn interrupted_recording_is_readable_and_complete_so_far() {
    let rate = 1000.0;
    let stop_after = 150;
    let (out, summary, stats, _) = record("monolayer", 1.0, rate, 0, Some(stop_after));
    assert!(summary.interrupted);
    assert!(summary.sim_time_s < 0.2, "{}", summary.sim_time_s);
    let report = inspect(&out).unwrap();
    assert_eq!(report.truncated, None);
    assert_eq!(report.frames, stop_after);
    assert_eq!(report.frames, stats.frames_logged);
    assert_eq!(report.total_events, stats.events_logged);
    assert_counts_match(&report, &summary);
    let rec = Recording::open(&out).unwrap();
    assert_eq!(rec.rows("summary"), 0, "the summary is static");
    assert!(report
        .entities
        .iter()
        .any(|e| e.trim_start_matches('/') == "summary"));
    let _ = std::fs::remove_file(out);
}

#[test]
fn damaged_recordings_give_errors_or_partial_reads_not_panics() {
    let (out, summary, _, _) = record("single", 0.5, 1000.0, 0, None);
    let bytes = std::fs::read(&out).unwrap();
    let mut partial_reads = 0;
    for keep in [
        bytes.len() - 7,
        bytes.len() - 200,
        bytes.len() * 3 / 4,
        bytes.len() / 2,
        bytes.len() / 10,
        100,
        5,
        0,
    ] {
        let cut = temp_path("cut.rrd");
        std::fs::write(&cut, &bytes[..keep]).unwrap();
        let report = match inspect(&cut) {
            Ok(r) => {
                partial_reads += 1;
                assert!(r.total_events <= summary.collisions);
                Some(r)
            }
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains(&cut.display().to_string()), "{msg}");
                None
            }
        };
        // The CSV export fails as inspect does, naming the file, or writes a header and one
        // row per event that inspect counted.
        let csv = temp_path("cut.csv");
        match (export_events_csv(&cut, &csv), &report) {
            (Ok(rows), Some(r)) => {
                assert_eq!(rows, r.total_events, "cut at {keep}");
                let text = std::fs::read_to_string(&csv).unwrap();
                assert_eq!(text.lines().count() as u64, rows + 1, "cut at {keep}");
            }
            (Err(e), None) => {
                let msg = e.to_string();
                assert!(msg.contains(&cut.display().to_string()), "{msg}");
            }
            (export, _) => panic!("cut at {keep}: export {export:?} but inspect {report:?}"),
        }
        let _ = std::fs::remove_file(csv);
        let _ = std::fs::remove_file(cut);
    }
    assert!(partial_reads > 0, "a file cut near its end reads partially");
    let garbage = temp_path("garbage.rrd");
    std::fs::write(&garbage, b"this is not a rerun recording at all").unwrap();
    assert!(matches!(
        inspect(&garbage),
        Err(RecordError::Corrupt { .. })
    ));
    let missing = temp_path("missing.rrd");
    let e = inspect(&missing).unwrap_err();
    assert!(matches!(e, RecordError::Read { .. }), "{e}");
    assert!(e.to_string().contains("missing.rrd"));
    let _ = std::fs::remove_file(garbage);
    let _ = std::fs::remove_file(out);
}

#[test]
fn a_failing_output_stops_the_run() {
    // /dev/full accepts the open and fails every write with ENOSPC, like a full disk.
    let full = std::path::Path::new("/dev/full");
    if !full.exists() {
        return;
    }
    let setup = setup("monolayer");
    let cfg = config(full, 1000.0);
    let mut recorder = match Recorder::start(&setup, &cfg) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("start refused /dev/full: {e}");
            assert!(e.to_string().contains("/dev/full"), "{e}");
            return;
        }
    };
    let opts = options(20.0, 1000.0);
    let started = Instant::now();
    let summary = run(&setup, &opts, &mut [&mut recorder]).unwrap();
    let err = summary
        .error
        .clone()
        .expect("the run stops on a write error");
    eprintln!("run stopped at {} s: {err}", summary.sim_time_s);
    assert!(err.contains("/dev/full"), "{err}");
    assert!(summary.sim_time_s < 20.0);
    assert!(started.elapsed().as_secs_f64() < 60.0);
    let e = recorder.finish(&summary).unwrap_err().to_string();
    assert!(e.contains("/dev/full"), "{e}");
}

/// A disk that fills up mid-run: `sidewall run` under a file-size limit (and SIGXFSZ ignored,
/// so writes past it fail with EFBIG like a full disk) stops the run with an error naming the
/// file, writes its summary, and leaves a recording that reads back up to where it was cut.
#[test]
fn a_disk_filling_up_mid_run_stops_the_run_and_keeps_the_file_readable() {
    let out = temp_path("full.rrd");
    let summary_path = temp_path("full.json");
    let status = std::process::Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 2000; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_sidewall"))
        .args(["run", "monolayer", "--duration", "100", "--quiet", "--out"])
        .arg(&out)
        .arg("--summary")
        .arg(&summary_path)
        .status()
        .unwrap();
    assert!(
        !status.success(),
        "a run whose recording failed must not succeed"
    );
    // The limit is in blocks of 512 or 1024 bytes depending on the shell.
    let len = std::fs::metadata(&out).unwrap().len();
    assert!(len <= 2000 * 1024, "{len}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap()).unwrap();
    let err = summary["error"]
        .as_str()
        .expect("the summary names the error");
    assert!(err.contains(&out.display().to_string()), "{err}");
    assert!(summary["sim_time_s"].as_f64().unwrap() < 100.0, "{summary}");
    let report = inspect(&out).unwrap();
    // What reached the disk before it filled up reads back (which entities made it depends on
    // which chunk no longer fitted).
    assert!(
        report.entities.iter().any(|e| e == "/description"),
        "{report:?}"
    );
    assert!(report.total_events > 0, "{report:?}");
    let _ = std::fs::remove_file(out);
    let _ = std::fs::remove_file(summary_path);
}

/// A recording another program wrote, with 2D points where sidewall has its balls and events
/// without sidewall's columns: `inspect` reports what is there, and reading positions or
/// events is an error naming the file and the missing column, never a panic.
#[test]
fn foreign_recordings_are_read_safely() {
    let path = temp_path("foreign.rrd");
    let rec = rerun::RecordingStreamBuilder::new("not_sidewall")
        .save(&path)
        .unwrap();
    for k in 0..5 {
        rec.set_duration_secs("sim_time", 0.1 * k as f64);
        rec.log("box/balls", &rerun::Points2D::new([(1.0, 2.0), (3.0, 4.0)]))
            .unwrap();
        rec.log(
            "events/collisions",
            &rerun::Points3D::new([(0.0, 0.0, 0.0)]).with_class_ids([0]),
        )
        .unwrap();
    }
    rec.flush_blocking().unwrap();
    drop(rec);
    let report = inspect(&path).unwrap();
    assert!(
        report.entities.iter().any(|e| e == "/box/balls"),
        "{report:?}"
    );
    assert_eq!(report.total_events, 5, "{report:?}");
    let shown = path.display().to_string();
    let recording = Recording::open(&path).unwrap();
    let e = recording.frame_positions(0.2).unwrap_err().to_string();
    assert!(
        e.contains(&shown) && e.contains("Points3D:positions"),
        "{e}"
    );
    let e = recording.events().unwrap_err().to_string();
    assert!(e.contains(&shown) && e.contains("has no column"), "{e}");
    let csv = temp_path("foreign.csv");
    let e = export_events_csv(&path, &csv).unwrap_err().to_string();
    assert!(e.contains(&shown), "{e}");
    let _ = std::fs::remove_file(path);
}

#[test]
fn no_destination_is_an_error() {
    let setup = setup("single");
    let cfg = RecordConfig {
        out: None,
        connect: None,
        ..RecordConfig::default()
    };
    assert!(matches!(
        Recorder::start(&setup, &cfg),
        Err(RecordError::NoDestination)
    ));
    let cfg = config(&temp_path("no-such-dir").join("x.rrd"), 1000.0);
    let e = Recorder::start(&setup, &cfg)
        .err()
        .expect("missing directory");
    assert!(e.to_string().contains("no-such-dir"), "{e}");
}

#[test]
fn blueprint_files_are_written() {
    let dir = temp_path("blueprints");
    std::fs::create_dir_all(&dir).unwrap();
    let files = write_blueprint_files(&dir).unwrap();
    assert!(files.iter().any(|f| f.ends_with("monolayer.rbl")));
    assert!(files.iter().any(|f| f.ends_with("single.rbl")));
    for f in &files {
        assert!(std::fs::metadata(f).unwrap().len() > 100);
        // A blueprint file holds no recording.
        assert!(matches!(inspect(f), Err(RecordError::Corrupt { .. })));
    }
    let _ = std::fs::remove_dir_all(dir);
}
