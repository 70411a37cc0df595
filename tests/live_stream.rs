//! `--connect`: a run streams to a real Rerun server on loopback and everything arrives; a
//! server that is not there, or that goes away mid-run, costs neither the file nor the run, and
//! the summary says what happened.
//!
//! The server is the Rerun CLI of the pip package (`rerun --port P --save FILE.rrd`: a gRPC
//! server that writes what it receives to a file). The tests that need it are `#[ignore]`d; CI
//! runs them after `.ci/python-check.sh` has made the venv, with `SIDEWALL_REQUIRE_RERUN_CLI`
//! set so that a missing CLI fails them; elsewhere they say they were skipped.

use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sidewall-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn sidewall() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sidewall"))
}

/// The Rerun CLI binary (not the venv's Python wrapper, so that a signal reaches the server),
/// or `None` when there is none: then the test is skipped with a message, unless
/// `SIDEWALL_REQUIRE_RERUN_CLI` is set (as `.ci/run` does), which makes it fail.
fn rerun_cli() -> Option<PathBuf> {
    let found = match std::env::var_os("SIDEWALL_RERUN_CLI") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            let venv = PathBuf::from(std::env::var_os("HOME").unwrap_or_default())
                .join(".cache/sidewall-venv/lib");
            std::fs::read_dir(&venv).ok().and_then(|dirs| {
                dirs.flatten()
                    .map(|d| d.path().join("site-packages/rerun_sdk/rerun_cli/rerun"))
                    .find(|p| p.is_file())
            })
        }
    };
    if found.is_none() {
        assert!(
            std::env::var_os("SIDEWALL_REQUIRE_RERUN_CLI").is_none(),
            "needs the Rerun CLI: run .ci/python-check.sh (it makes ~/.cache/sidewall-venv) or \
             set SIDEWALL_RERUN_CLI"
        );
        eprintln!(
            "skipped: no Rerun CLI (run .ci/python-check.sh to make ~/.cache/sidewall-venv, or set \
             SIDEWALL_RERUN_CLI)"
        );
    }
    found
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A Rerun server on loopback that saves what it receives; stopped (and its file finished) on
/// drop or [`Server::stop`].
struct Server {
    child: Option<Child>,
}

impl Server {
    fn start(cli: &Path, port: u16, save: &Path) -> Server {
        let child = Command::new(cli)
            .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
            .arg(save)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the Rerun CLI starts");
        let t = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "the server did not start"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Server { child: Some(child) }
    }

    /// Wait until the server's saved file has stopped growing for a second (it writes what it
    /// received behind a queue of its own; an interrupt may drop what is still queued).
    fn settle(&self, save: &Path) {
        let t = Instant::now();
        let mut last = (0, Instant::now());
        while t.elapsed() < Duration::from_secs(30) {
            let len = std::fs::metadata(save).map_or(0, |m| m.len());
            if len != last.0 {
                last = (len, Instant::now());
            } else if len > 0 && last.1.elapsed() > Duration::from_secs(1) {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Interrupt the server (it then finishes its file) and wait for it.
    fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            // SAFETY: kill(2) with our own child's pid and SIGINT touches no memory of ours.
            unsafe { libc::kill(c.id() as i32, libc::SIGINT) };
            let t = Instant::now();
            while c.try_wait().ok().flatten().is_none() && t.elapsed() < Duration::from_secs(20) {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Kill the server at once, as a crashed viewer.
    fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn inspect(path: &Path) -> serde_json::Value {
    let out = sidewall()
        .arg("inspect")
        .arg("--json")
        .arg(path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "inspect {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

const KINDS: [&str; 5] = [
    "ball_ball",
    "ball_sidewall",
    "ball_endwall",
    "ball_bottom",
    "ball_lid",
];

fn assert_counts_match(recording: &serde_json::Value, summary: &serde_json::Value, what: &str) {
    for k in KINDS {
        assert_eq!(
            recording["events"][k], summary["events"][k],
            "{what}: {k} in the recording vs the summary"
        );
    }
}

/// Streaming only (`--connect` with `--no-record`) to a real server: every collision and frame
/// arrives, and the summary says the stream was delivered.
#[test]
#[ignore]
fn a_run_streams_everything_to_a_server_on_loopback() {
    let Some(cli) = rerun_cli() else { return };
    let port = free_port();
    let saved = tmp("received.rrd");
    let summary = tmp("streamed.json");
    let mut server = Server::start(&cli, port, &saved);
    let out = sidewall()
        .args([
            "run",
            "monolayer",
            "--cycles",
            "100",
            "--no-record",
            "--quiet",
        ])
        .args([
            "--force",
            "--connect",
            &format!("127.0.0.1:{port}"),
            "--summary",
        ])
        .arg(&summary)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    server.settle(&saved);
    server.stop();
    let s = json(&summary);
    let live = &s["live_stream"];
    assert_eq!(live["delivered"], true, "{live}");
    assert_eq!(live["connected"], true);
    assert_eq!(live["messages_dropped"], 0);
    assert!(live["messages_sent"].as_u64().unwrap() > 10);
    let r = inspect(&saved);
    assert_counts_match(&r, &s, "received");
    assert_eq!(
        r["frames"], 2001,
        "100 cycles at 1000 frames per second, and t = 0"
    );
}

/// No server at the address: one warning, the run goes on, the file is complete, and the
/// summary says the live stream failed and what it handed over.
#[test]
fn a_refused_connection_costs_neither_the_file_nor_the_run() {
    let port = free_port();
    let rec = tmp("refused.rrd");
    let summary = tmp("refused.json");
    let t = Instant::now();
    let out = sidewall()
        .args([
            "run",
            "monolayer",
            "--cycles",
            "200",
            "--quiet",
            "--force",
            "--out",
        ])
        .arg(&rec)
        .args(["--connect", &format!("127.0.0.1:{port}"), "--summary"])
        .arg(&summary)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        t.elapsed() < Duration::from_secs(20),
        "the run waited {:?} for a viewer",
        t.elapsed()
    );
    assert_eq!(
        stderr.matches("warning: live stream").count(),
        1,
        "one warning: {stderr}"
    );
    let s = json(&summary);
    assert!(s["error"].is_null());
    let live = &s["live_stream"];
    assert_eq!(live["delivered"], false, "{live}");
    assert_eq!(live["connected"], false);
    assert!(live["error"].as_str().unwrap().contains("no viewer"));
    let r = inspect(&rec);
    assert_counts_match(&r, &s, "the file");
    assert_eq!(r["frames"], 4001);
}

/// The server dies mid-run: the run and the file go on to the end, the summary records the
/// lost stream.
#[test]
#[ignore]
fn a_lost_connection_costs_neither_the_file_nor_the_run() {
    let Some(cli) = rerun_cli() else { return };
    let port = free_port();
    let saved = tmp("lost-received.rrd");
    let rec = tmp("lost.rrd");
    let summary = tmp("lost.json");
    let mut server = Server::start(&cli, port, &saved);
    let run = sidewall()
        .args([
            "run",
            "monolayer",
            "--cycles",
            "3000",
            "--quiet",
            "--force",
            "--out",
        ])
        .arg(&rec)
        .args(["--connect", &format!("127.0.0.1:{port}"), "--summary"])
        .arg(&summary)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Well into the run: the stream is connected and delivering.
    std::thread::sleep(Duration::from_millis(700));
    server.kill();
    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let s = json(&summary);
    assert!(s["error"].is_null());
    let live = &s["live_stream"];
    assert_eq!(live["connected"], true, "{live}");
    assert_eq!(live["delivered"], false, "{live}");
    assert!(
        stderr.matches("warning: live stream").count() == 1,
        "{stderr}"
    );
    let r = inspect(&rec);
    assert_counts_match(&r, &s, "the file");
    assert_eq!(r["frames"], 60001);
}
