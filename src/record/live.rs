//! The live stream to a viewer (`--connect`): a log sink that never holds up the recording or
//! the run.
//!
//! Rerun's gRPC sink retries a refused connection for as long as it takes and blocks its sender
//! once a hundred messages wait; a flush then fails after a few seconds, and that failure stopped
//! the whole recording, file included. Here the gRPC sink lives on a thread of its own behind a
//! bounded queue. A viewer that keeps up gets everything, in order (the queue applies
//! back-pressure for up to [`STALL`]); a viewer that is not there within [`CONNECT_TIMEOUT`],
//! that goes away, or that stops taking data for [`STALL`] ends the live stream: one warning on
//! stderr, and from then on its messages are counted and dropped while the file and the run go
//! on. [`LiveSink::finish`] reports what was delivered, for the run's summary.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{RecvTimeoutError, SendTimeoutError, Sender};
use rerun::external::re_uri::ProxyUri;
use rerun::log::LogMsg;
use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

use crate::run::LiveStream;

/// How long a viewer may take to accept the connection.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);
/// How long a connected viewer may stop taking data before the stream is given up.
pub const STALL: Duration = Duration::from_secs(10);
/// Messages waiting for the viewer (each is one chunk: a batch of frames or collisions).
const QUEUE: usize = 64;
/// Messages handed to the gRPC client while it is still connecting: below its own buffer of
/// 100, so that handing over never blocks before there is a connection.
const WHILE_CONNECTING: u64 = 90;
/// How long the last messages may take to reach a connected viewer at the end.
const FINAL_FLUSH: Duration = Duration::from_secs(30);

struct Shared {
    url: String,
    failure: OnceLock<String>,
    sent: AtomicU64,
    dropped: AtomicU64,
    connected: AtomicBool,
}

impl Shared {
    /// Give the stream up (once): warn, and drop everything from now on.
    fn fail(&self, why: String) {
        if self.failure.set(why.clone()).is_ok() {
            eprintln!(
                "warning: live stream to {}: {why}; the run goes on without it",
                self.url
            );
        }
    }
}

/// A log sink that forwards to a viewer over gRPC without ever blocking for long (cheap to
/// clone: one goes into the recording stream, one stays to [`Self::finish`] it).
#[derive(Clone)]
pub(crate) struct LiveSink {
    shared: Arc<Shared>,
    tx: Arc<Mutex<Option<Sender<LogMsg>>>>,
    worker: Arc<Mutex<Option<JoinHandle<()>>>>,
}

impl LiveSink {
    /// Start connecting to `uri` (shown as `url`) on a thread of its own.
    pub fn start(uri: ProxyUri, url: String) -> Result<LiveSink, String> {
        let shared = Arc::new(Shared {
            url,
            failure: OnceLock::new(),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            connected: AtomicBool::new(false),
        });
        let (tx, rx) = crossbeam_channel::bounded::<LogMsg>(QUEUE);
        let s = shared.clone();
        let worker = std::thread::Builder::new()
            .name("sidewall-live".into())
            .spawn(move || forward(&s, uri, &rx))
            .map_err(|e| format!("cannot start the live-stream thread: {e}"))?;
        Ok(LiveSink {
            shared,
            tx: Arc::new(Mutex::new(Some(tx))),
            worker: Arc::new(Mutex::new(Some(worker))),
        })
    }

    /// Close the queue, let the last messages reach the viewer (if it is there), and report.
    pub fn finish(&self) -> LiveStream {
        if let Ok(mut tx) = self.tx.lock() {
            tx.take();
        }
        let worker = self.worker.lock().ok().and_then(|mut w| w.take());
        if let Some(w) = worker {
            if w.join().is_err() {
                self.shared
                    .fail("the live-stream thread panicked".to_string());
            }
        }
        let s = &self.shared;
        let error = s.failure.get().cloned();
        LiveStream {
            url: s.url.clone(),
            delivered: error.is_none(),
            connected: s.connected.load(Ordering::Relaxed),
            error,
            messages_sent: s.sent.load(Ordering::Relaxed),
            messages_dropped: s.dropped.load(Ordering::Relaxed),
        }
    }
}

impl LogSink for LiveSink {
    fn send(&self, msg: LogMsg) {
        let s = &self.shared;
        if s.failure.get().is_some() {
            s.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let tx = self.tx.lock().ok().and_then(|t| t.clone());
        let Some(tx) = tx else {
            s.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        match tx.send_timeout(msg, STALL) {
            Ok(()) => {}
            Err(SendTimeoutError::Timeout(_)) => {
                s.dropped.fetch_add(1, Ordering::Relaxed);
                s.fail(format!("the viewer took no data for {} s", STALL.as_secs()));
            }
            Err(SendTimeoutError::Disconnected(_)) => {
                s.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Never fails and never waits: the live stream's health is reported by [`Self::finish`],
    /// not through the recording's flushes (which would stop the file).
    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        Ok(())
    }
}

/// The connection, as far as handing over the next message goes.
enum Gate {
    Open,
    /// Still connecting, with no room to hand over more without blocking.
    Wait,
    Failed(String),
}

fn gate(grpc: &GrpcSink, handed_while_connecting: u64, shared: &Shared) -> Gate {
    match grpc.status() {
        GrpcSinkConnectionState::Connected => {
            shared.connected.store(true, Ordering::Relaxed);
            Gate::Open
        }
        GrpcSinkConnectionState::Connecting { started } => {
            if started.elapsed() > CONNECT_TIMEOUT {
                Gate::Failed(format!(
                    "no viewer answered within {} s",
                    CONNECT_TIMEOUT.as_secs()
                ))
            } else if handed_while_connecting < WHILE_CONNECTING {
                Gate::Open
            } else {
                Gate::Wait
            }
        }
        GrpcSinkConnectionState::Disconnected(Ok(())) => {
            Gate::Failed("the connection was closed".to_string())
        }
        GrpcSinkConnectionState::Disconnected(Err(e)) => {
            Gate::Failed(format!("the connection was lost: {e}"))
        }
    }
}

/// The live-stream thread: hand messages to the gRPC client as the connection allows.
fn forward(shared: &Shared, uri: ProxyUri, rx: &crossbeam_channel::Receiver<LogMsg>) {
    let grpc = GrpcSink::new(uri);
    let mut handed_while_connecting = 0u64;
    let drop_all = |shared: &Shared| shared.dropped.fetch_add(1, Ordering::Relaxed);
    loop {
        let msg = match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(m) => m,
            Err(RecvTimeoutError::Timeout) => {
                if shared.failure.get().is_none() {
                    if let Gate::Failed(why) = gate(&grpc, 0, shared) {
                        shared.fail(why);
                    }
                }
                continue;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        };
        if shared.failure.get().is_some() {
            drop_all(shared);
            continue;
        }
        let open = loop {
            match gate(&grpc, handed_while_connecting, shared) {
                Gate::Open => break true,
                Gate::Wait => std::thread::sleep(Duration::from_millis(10)),
                Gate::Failed(why) => {
                    shared.fail(why);
                    break false;
                }
            }
        };
        if !open {
            drop_all(shared);
            continue;
        }
        if !shared.connected.load(Ordering::Relaxed) {
            handed_while_connecting += 1;
        }
        grpc.send(msg);
        shared.sent.fetch_add(1, Ordering::Relaxed);
    }
    if shared.failure.get().is_none() {
        // The end: wait for a late viewer as long as a running one would have been waited for,
        // then for the last messages to arrive.
        let started = Instant::now();
        loop {
            match gate(&grpc, 0, shared) {
                Gate::Open if shared.connected.load(Ordering::Relaxed) => break,
                Gate::Failed(why) => {
                    shared.fail(why);
                    break;
                }
                _ if started.elapsed() > CONNECT_TIMEOUT => {
                    shared.fail(format!(
                        "no viewer answered within {} s",
                        CONNECT_TIMEOUT.as_secs()
                    ));
                    break;
                }
                _ => std::thread::sleep(Duration::from_millis(20)),
            }
        }
        if shared.failure.get().is_none() {
            if let Err(e) = grpc.flush_blocking(FINAL_FLUSH) {
                shared.fail(format!("the last messages did not arrive: {e}"));
            }
        }
    }
    if shared.failure.get().is_some() {
        // Dropping the gRPC client flushes it without a time limit, which a viewer that is
        // connected but takes no data would make endless: drop it on a thread of its own.
        let _ = std::thread::Builder::new()
            .name("sidewall-live-close".into())
            .spawn(move || drop(grpc));
    }
}
