//! Timing tools that print tables rather than assert (speed targets are not tests): what
//! recording costs a run, where a recorded run's wall time goes, and the map model's speed and
//! convergence. `cargo bench --bench tools` runs them all; `cargo bench --bench tools --
//! overhead` (or `phases`, `map`) one. The machine is shared: repeat when compilers run.

use std::time::Instant;

use sidewall::map::{run_map, MapMethod, MapParams};
use sidewall::record::Recorder;
use sidewall::run::run;

#[path = "../tests/common/recording.rs"]
mod recording;
use recording::{config, default_setup as setup, options};

fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("sidewall-tools-{}-{name}", std::process::id()))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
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

/// Recording overhead and size: the monolayer for 200 cycles plain (no frames), with frames at
/// 1000 Hz but no observer (what stopping for frames costs the engine), and recorded;
/// interleaved, medians of 7. For the recorded run the simulation thread's wall time is split
/// into running, waiting for a CPU (taken by the recording threads or others) and blocked
/// (back-pressure, start and finish).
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
        let s = run(&setup, &options(duration, 0.0), &mut []).expect("a valid start");
        plain.push(t.elapsed().as_secs_f64());
        collisions = s.collisions;
        let t = Instant::now();
        run(&setup, &options(duration, rate), &mut []).expect("a valid start");
        frames.push(t.elapsed().as_secs_f64());
        let out = temp("overhead.rrd");
        let (run0, wait0) = thread_sched_times();
        let t = Instant::now();
        let mut recorder = Recorder::start(&setup, &config(&out, rate)).expect("a recorder");
        let s = run(&setup, &options(duration, rate), &mut [&mut recorder]).expect("a start");
        let stats = recorder.finish(&s).expect("the recording is written");
        recorded.push(t.elapsed().as_secs_f64());
        let (run1, wait1) = thread_sched_times();
        running.push(run1 - run0);
        waiting.push(wait1 - wait0);
        bytes = stats.bytes;
        let _ = std::fs::remove_file(out);
    }
    let (plain, frames, recorded) = (
        median(&mut plain),
        median(&mut frames),
        median(&mut recorded),
    );
    let (running, waiting) = (median(&mut running), median(&mut waiting));
    println!(
        "overhead: monolayer 200 cycles ({collisions} collisions, {} frames), medians of 7: \
         {plain:.3} s plain, {frames:.3} s with frame stops ({:.2}x), {recorded:.3} s recorded \
         ({:.2}x); simulation thread while recording: {running:.3} s running, {waiting:.3} s \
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

/// Where a recorded run's wall time goes: start, run, finish (draining what the logger has not
/// written yet, the footer).
fn phases() {
    let setup = setup("monolayer");
    for cycles in [200.0, 500.0] {
        let out = temp("phases.rrd");
        let t = Instant::now();
        let mut recorder = Recorder::start(&setup, &config(&out, 1000.0)).expect("a recorder");
        let started = t.elapsed().as_secs_f64();
        let opts = options(cycles / 50.0, 1000.0);
        let s = run(&setup, &opts, &mut [&mut recorder]).expect("a valid start");
        let ran = t.elapsed().as_secs_f64();
        recorder.finish(&s).expect("the recording is written");
        let done = t.elapsed().as_secs_f64();
        println!(
            "phases: {cycles} cycles recorded: start {started:.3} s, run {:.3} s, finish {:.3} s",
            ran - started,
            done - ran
        );
        let _ = std::fs::remove_file(out);
    }
}

/// The map model's iterations per second, both methods, one and two threads, and the
/// convergence of its kurtosis with the number of iterations.
fn map() {
    for (method, n) in [
        (MapMethod::Fast, 1_000_000_000u64),
        (MapMethod::Plain, 100_000_000),
    ] {
        for threads in [1, 2] {
            let t0 = Instant::now();
            let r = run_map(&MapParams {
                iterations: n,
                method,
                threads,
                ..MapParams::default()
            })
            .expect("valid map parameters");
            let dt = t0.elapsed().as_secs_f64();
            println!(
                "map: {method:?}, {threads} threads: {n} iterations in {dt:.3} s = {:.3e} it/s \
                 ({} blocks)",
                n as f64 / dt,
                r.blocks.len()
            );
        }
    }
    let conv = sidewall::map::compare::convergence(
        0.01,
        0.01,
        &[1_000_000, 10_000_000, 100_000_000, 1_000_000_000],
        1,
        MapMethod::Fast,
    )
    .expect("valid map parameters");
    for c in conv {
        println!("map convergence: {c:?}");
    }
}

fn main() {
    let tools: [(&str, fn()); 3] = [("overhead", overhead), ("phases", phases), ("map", map)];
    let asked: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    for (name, tool) in tools {
        if asked.is_empty() || asked.iter().any(|a| a == name) {
            tool();
        }
    }
}
