//! The `.rrd` file sink: encodes each message as the recording stream hands it over and writes it
//! through a buffer, on the stream's own forwarding thread.
//!
//! Rerun's `FileSink` always compresses (LZ4) and adds a writer thread of its own. On this
//! project's 2-core target the simulation has one core and everything the recording does shares
//! the other, and LZ4 over frames of f32 positions (which hardly compress) was the largest single
//! cost there. So compression is a choice ([`super::RecordConfig::compress`], off by
//! default: about 25 % larger files), and there is no extra thread. Back-pressure is kept: `send`
//! returns once the message is written.
//!
//! The first write error is kept, nothing more is written, every later flush reports it, and it
//! is set at once on the recorder's failure flag, so that a full disk stops the run at the next
//! message rather than at the logger's next periodic flush.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use rerun::external::re_log_encoding::{CrateVersion, Encoder, EncodingOptions};
use rerun::log::LogMsg;
use rerun::sink::{LogSink, SinkFlushError};

/// Bytes buffered before a write system call.
const WRITE_BUFFER: usize = 1 << 20;

struct State {
    /// None once closed or after an error.
    encoder: Option<Encoder<BufWriter<File>>>,
    error: Option<String>,
    /// Where the recorder learns at once that the file failed (it stops the run), and the name
    /// of the file for that message.
    failure: Arc<OnceLock<String>>,
    shown: String,
}

impl State {
    fn fail(&mut self, message: String) {
        // Stop writing: drop the encoder and its buffer without the footer (which would land
        // after a partly written message).
        if let Some(enc) = self.encoder.take() {
            if let Ok(w) = enc.into_inner() {
                let _ = w.into_parts();
            }
        }
        if self.error.is_none() {
            let _ = self.failure.set(format!(
                "writing {}: the file writer failed (disk full or file size limit?): {message}",
                self.shown
            ));
            self.error = Some(message);
        }
    }

    /// Write the footer and flush; after this nothing more is written.
    fn close(&mut self) -> Result<(), String> {
        if let Some(mut enc) = self.encoder.take() {
            let done = enc.finish().and_then(|()| enc.flush_blocking());
            if let Err(e) = done {
                self.encoder = Some(enc);
                self.fail(format!("cannot write: {e}"));
            }
        }
        match &self.error {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }
}

/// Writes a recording to a file. Clones share the file: the recording stream owns one, the
/// logger keeps one to close the file and learn whether the end was written.
#[derive(Clone)]
pub(crate) struct RrdFileSink {
    state: Arc<Mutex<State>>,
}

impl RrdFileSink {
    /// Create (or truncate) `path` and write the stream header. A write error is also set on
    /// `failure`.
    pub fn create(
        path: &Path,
        compress: bool,
        failure: Arc<OnceLock<String>>,
    ) -> Result<RrdFileSink, String> {
        let file = File::create(path).map_err(|e| e.to_string())?;
        let options = if compress {
            EncodingOptions::PROTOBUF_COMPRESSED
        } else {
            EncodingOptions::PROTOBUF_UNCOMPRESSED
        };
        let encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            options,
            BufWriter::with_capacity(WRITE_BUFFER, file),
        )
        .map_err(|e| e.to_string())?;
        Ok(RrdFileSink {
            state: Arc::new(Mutex::new(State {
                encoder: Some(encoder),
                error: None,
                failure,
                shown: path.display().to_string(),
            })),
        })
    }

    fn with_state<T>(&self, f: impl FnOnce(&mut State) -> T) -> T {
        // A panic while holding the lock cannot leave the state half-updated in a way that
        // matters (at worst a message is missing), so a poisoned lock is still used.
        let mut guard = match self.state.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        };
        f(&mut guard)
    }

    /// Write the footer and flush the file (call after the stream's last flush). Later messages
    /// are ignored.
    pub fn close(&self) -> Result<(), String> {
        self.with_state(State::close)
    }
}

impl LogSink for RrdFileSink {
    fn send(&self, msg: LogMsg) {
        self.with_state(|s| {
            if let Some(enc) = s.encoder.as_mut() {
                if let Err(e) = enc.append(&msg) {
                    s.fail(format!("cannot write: {e}"));
                }
            }
        });
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        self.with_state(|s| {
            if let Some(enc) = s.encoder.as_mut() {
                if let Err(e) = enc.flush_blocking() {
                    s.fail(format!("cannot write: {e}"));
                }
            }
            match &s.error {
                Some(e) => Err(SinkFlushError::failed(e.clone())),
                None => Ok(()),
            }
        })
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}

impl Drop for State {
    fn drop(&mut self) {
        // Not closed (the logger ended early): still write the footer if the file takes it.
        let _ = self.close();
    }
}
