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
use sidewall::run::{run, Observation, Observer, RunOptions, Summary};
use sidewall::scene::{build, find, Setup};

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

fn setup(scene: &str) -> Setup {
    let info = find(scene).unwrap();
    build(info, &(info.defaults)()).unwrap()
}

fn options(duration_s: f64, frame_rate: f64) -> RunOptions {
    RunOptions {
        frame_rate,
        ..RunOptions::new(duration_s)
    }
}

fn config(out: &std::path::Path, frame_rate: f64) -> RecordConfig {
    RecordConfig {
        out: Some(out.to_path_buf()),
        connect: None,
        frame_rate,
        log_events: true,
        ..RecordConfig::default()
    }
}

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
    for e in ["histograms/vx", "histograms/vz", "counts/ball_ball"] {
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
/// (issue 17); the later one is placed 1 ns later, its exact time kept in `t`.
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
        match inspect(&cut) {
            Ok(r) => {
                partial_reads += 1;
                assert!(r.total_events <= summary.collisions);
            }
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains(&cut.display().to_string()), "{msg}");
            }
        }
        // The CSV export either fails cleanly or writes what is there.
        let csv = temp_path("cut.csv");
        let _ = export_events_csv(&cut, &csv);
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
    assert!(recorder.finish(&summary).is_err());
}

/// A disk that fills up mid-run: the child process below runs with a file-size limit (and
/// SIGXFSZ ignored, so writes past it fail with EFBIG like a full disk).
#[test]
fn a_disk_filling_up_mid_run_stops_the_run_and_keeps_the_file_readable() {
    let exe = std::env::current_exe().unwrap();
    let out = temp_path("full.rrd");
    let status = std::process::Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 2000; exec \"$0\" --ignored --exact full_disk_child --nocapture")
        .arg(&exe)
        .env("SIDEWALL_FULL_DISK_OUT", &out)
        .status()
        .unwrap();
    assert!(status.success(), "child failed: {status}");
    // The limit is in blocks of 512 or 1024 bytes depending on the shell.
    let len = std::fs::metadata(&out).unwrap().len();
    assert!(len <= 2000 * 1024, "{len}");
    let report = inspect(&out).unwrap();
    // What reached the disk before it filled up reads back (which entities made it depends on
    // which chunk no longer fitted).
    assert!(
        report.entities.iter().any(|e| e == "/description"),
        "{report:?}"
    );
    assert!(report.total_events > 0, "{report:?}");
    let _ = std::fs::remove_file(out);
}

#[test]
#[ignore]
fn full_disk_child() {
    let Some(out) = std::env::var_os("SIDEWALL_FULL_DISK_OUT") else {
        return;
    };
    let out = PathBuf::from(out);
    let setup = setup("monolayer");
    let mut recorder = Recorder::start(&setup, &config(&out, 1000.0)).unwrap();
    let summary = run(&setup, &options(100.0, 1000.0), &mut [&mut recorder]).unwrap();
    let err = summary
        .error
        .clone()
        .expect("the run stops on a write error");
    eprintln!("run stopped at {} s: {err}", summary.sim_time_s);
    assert!(err.contains(&out.display().to_string()), "{err}");
    assert!(summary.sim_time_s < 100.0);
    let e = recorder.finish(&summary).unwrap_err();
    eprintln!("finish: {e}");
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

/// This thread's time on a CPU and time waiting for one (runnable), s, from the scheduler's
/// statistics (Linux; zeros elsewhere).
fn thread_sched_times() -> (f64, f64) {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
    let mut it = text
        .split_whitespace()
        .map(|x| x.parse::<f64>().unwrap_or(0.0) * 1e-9);
    (it.next().unwrap_or(0.0), it.next().unwrap_or(0.0))
}

/// Recording overhead and size (issue 6: recorded wall time at most 1.25x the plain run):
/// `cargo test --release --test record -- --ignored --nocapture overhead`. Runs the monolayer
/// for 200 cycles plain (no frames), with frames at 1000 Hz but no observer (what stopping for
/// frames costs the engine), and recorded; interleaved, medians of 7. For the recorded run it
/// also splits the simulation thread's wall time into running, waiting for a CPU (taken by the
/// recording threads or others) and blocked (back-pressure, start and finish). The machine is
/// shared: repeat when compilers are running.
#[test]
#[ignore]
fn overhead() {
    let setup = setup("monolayer");
    let duration = 200.0 / 50.0;
    let rate = 1000.0;
    let (mut plain, mut frames, mut recorded) = (Vec::new(), Vec::new(), Vec::new());
    let (mut running, mut waiting) = (Vec::new(), Vec::new());
    let mut bytes = 0;
    let mut collisions = 0;
    for _ in 0..7 {
        let t = Instant::now();
        let s = run(&setup, &options(duration, 0.0), &mut []).unwrap();
        plain.push(t.elapsed().as_secs_f64());
        collisions = s.collisions;
        let t = Instant::now();
        run(&setup, &options(duration, rate), &mut []).unwrap();
        frames.push(t.elapsed().as_secs_f64());
        let out = temp_path("overhead.rrd");
        let (run0, wait0) = thread_sched_times();
        let t = Instant::now();
        let mut recorder = Recorder::start(&setup, &config(&out, rate)).unwrap();
        let s = run(&setup, &options(duration, rate), &mut [&mut recorder]).unwrap();
        let stats = recorder.finish(&s).unwrap();
        recorded.push(t.elapsed().as_secs_f64());
        let (run1, wait1) = thread_sched_times();
        running.push(run1 - run0);
        waiting.push(wait1 - wait0);
        bytes = stats.bytes;
        let _ = std::fs::remove_file(out);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (plain, frames, recorded) = (
        median(&mut plain),
        median(&mut frames),
        median(&mut recorded),
    );
    let (running, waiting) = (median(&mut running), median(&mut waiting));
    println!(
        "monolayer 200 cycles ({collisions} collisions, {} frames), medians: {plain:.3} s plain, \
         {frames:.3} s with frame stops ({:.2}x), {recorded:.3} s recorded, overhead ratio \
         {:.2}; simulation thread while recording: {running:.3} s running, {waiting:.3} s \
         waiting for a CPU, {:.3} s blocked; {bytes} bytes = {:.2} MB per simulated second, \
         {:.1} bytes per collision",
        (duration * rate) as u64 + 1,
        frames / plain,
        recorded / plain,
        (recorded - running - waiting).max(0.0),
        bytes as f64 / duration / 1e6,
        bytes as f64 / collisions as f64
    );
}

/// Writes `single.rrd` (50 cycles) and `monolayer.rrd` (100 cycles) into `$SIDEWALL_SAMPLE_DIR`
/// (default: the temp dir) for a look in the viewer: `cargo test --release --test record --
/// --ignored --nocapture sample_recordings`.
#[test]
#[ignore]
fn sample_recordings() {
    let dir = std::env::var_os("SIDEWALL_SAMPLE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    for (scene, duration) in [("single", 1.0), ("monolayer", 2.0), ("plate", 0.5)] {
        let setup = setup(scene);
        let out = dir.join(format!("{scene}.rrd"));
        let mut recorder = Recorder::start(&setup, &config(&out, 1000.0)).unwrap();
        let summary = run(&setup, &options(duration, 1000.0), &mut [&mut recorder]).unwrap();
        let stats = recorder.finish(&summary).unwrap();
        println!("wrote {} ({stats:?})", out.display());
    }
}

/// What each entity of a recording costs (rows, bytes before compression):
/// `SIDEWALL_RRD=file.rrd cargo test --release --test record -- --ignored --nocapture
/// entity_sizes`.
#[test]
#[ignore]
fn entity_sizes() {
    let Some(path) = std::env::var_os("SIDEWALL_RRD") else {
        return;
    };
    let rec = Recording::open(std::path::Path::new(&path)).unwrap();
    let mut total = 0;
    for (entity, rows, bytes) in rec.entity_sizes() {
        total += bytes;
        println!(
            "{entity:28} {rows:>9} rows {bytes:>11} bytes {:>8.1} B/row",
            bytes as f64 / rows.max(1) as f64
        );
    }
    println!("total {total} bytes");
}

/// Where a recorded run's wall time goes: start, run, finish (draining what the logger has not
/// written yet, the footer): `cargo test --release --test record -- --ignored --nocapture
/// phases`.
#[test]
#[ignore]
fn phases() {
    let setup = setup("monolayer");
    for cycles in [200.0, 500.0] {
        let out = temp_path("phases.rrd");
        let t = Instant::now();
        let mut recorder = Recorder::start(&setup, &config(&out, 1000.0)).unwrap();
        let started = t.elapsed().as_secs_f64();
        let s = run(
            &setup,
            &options(cycles / 50.0, 1000.0),
            &mut [&mut recorder],
        )
        .unwrap();
        let ran = t.elapsed().as_secs_f64();
        recorder.finish(&s).unwrap();
        let done = t.elapsed().as_secs_f64();
        println!(
            "{cycles} cycles: start {started:.3} s, run {:.3} s, finish {:.3} s",
            ran - started,
            done - ran
        );
        let _ = std::fs::remove_file(out);
    }
}
