//! Checkpoints: the full state of a run (engine, schedule, observers' accumulators, the run's
//! parameters) in one TOML file, written atomically (temporary file, synced, then renamed), and
//! read back to resume. TOML, not JSON: the TOML reader parses floats with correct rounding, so
//! every f64 written out comes back bit for bit (serde_json's default float parser loses the
//! last bit of about a third of random doubles), and the bulk, the engine's state, is packed
//! as bytes ([`crate::packed`]), which keep every bit too: a resumed run is bitwise identical
//! to an uninterrupted one. The engine uses no random numbers after the initial state is
//! built, so there is no generator state to keep.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::Params;
use crate::engine::{EngineState, Simulation};
use crate::output::{write_atomic_bytes, OutputError};
use crate::run::{Observer, Schedule};
use crate::scene::{self, Setup};

/// The format tag of checkpoint files. 3: the engine's state and the pattern watch's fields
/// packed ([`crate::packed`]: postcard bytes in base64). 2: the engine's state written out in
/// `[engine.state]`, with the plate pre-filter's deferred bounds; still read.
pub const FORMAT: &str = "sidewall-checkpoint/3";

/// The earlier format this sidewall reads.
const READS_ALSO: &str = "sidewall-checkpoint/2";

/// A checkpoint file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub sidewall_version: String,
    pub scene: String,
    pub parameters: Params,
    /// The run's end, simulated seconds.
    pub duration_s: f64,
    /// The run's end in cycles, when it was given in cycles (absent in checkpoints written
    /// before it existed: the end is then `duration_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_cycle: Option<u64>,
    pub frame_rate: f64,
    pub samples: bool,
    /// Packed: TOML written out costs 17-27 kB of parser memory a sphere.
    #[serde(with = "crate::packed")]
    pub engine: EngineState,
    pub schedule: Schedule,
    pub observers: BTreeMap<String, toml::Value>,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot write checkpoint {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read checkpoint {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a sidewall checkpoint: {message}")]
    Format { path: PathBuf, message: String },
    #[error(
        "checkpoint {path} has format `{found}` (written by sidewall {version}); this sidewall \
         reads `{FORMAT}` and `{READS_ALSO}`: resume it with the build that wrote it"
    )]
    OtherFormat {
        path: PathBuf,
        found: String,
        version: String,
    },
    #[error("checkpoint {path}: {message}")]
    Scene { path: PathBuf, message: String },
}

impl Checkpoint {
    /// Capture a run that ends at `duration_s` (or, given in cycles, at `end_cycle`).
    pub fn capture(
        setup: &Setup,
        sim: &Simulation,
        schedule: &Schedule,
        observers: &[&mut dyn Observer],
        (duration_s, end_cycle): (f64, Option<u64>),
        frame_rate: f64,
        samples: bool,
    ) -> Checkpoint {
        Checkpoint {
            format: FORMAT.to_string(),
            sidewall_version: env!("CARGO_PKG_VERSION").to_string(),
            scene: setup.scene.to_string(),
            parameters: setup.params.clone(),
            duration_s,
            end_cycle,
            frame_rate,
            samples,
            engine: sim.save_state(),
            schedule: schedule.clone(),
            observers: observers.iter().filter_map(|o| o.save()).collect(),
        }
    }

    /// Write atomically ([`write_atomic_bytes`]: a temporary file beside `path`, synced, then
    /// renamed over it).
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        let err = |source| CheckpointError::Write {
            path: path.to_path_buf(),
            source,
        };
        let text = toml::to_string(self).map_err(|e| err(std::io::Error::other(e)))?;
        write_atomic_bytes(path, text.as_bytes()).map_err(|e| match e {
            OutputError::Write { source, .. } => err(source),
            other => err(std::io::Error::other(other.to_string())),
        })
    }

    /// How far the run in the checkpoint file `path` has got, without decoding its engine
    /// state: the cycle it continues from (its schedule's next sample) and its last cycle, when
    /// the run was given in cycles. `None` if the file cannot be read as a checkpoint.
    pub fn progress(path: &Path) -> Option<(u64, Option<u64>)> {
        #[derive(Deserialize)]
        struct Head {
            #[serde(default)]
            end_cycle: Option<u64>,
            schedule: Schedule,
        }
        let text = std::fs::read_to_string(path).ok()?;
        let head: Head = toml::from_str(&text).ok()?;
        Some((head.schedule.next_sample.0, head.end_cycle))
    }

    pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
        let text = std::fs::read_to_string(path).map_err(|source| CheckpointError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        // One line: the TOML crate puts the key path and the offending text on lines of their
        // own.
        let format_err = |message: String| CheckpointError::Format {
            path: path.to_path_buf(),
            message: message
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join(" "),
        };
        // The format tag first, so that a checkpoint of another format is named as such rather
        // than as whatever field it lacks.
        let table: toml::Table = toml::from_str(&text).map_err(|e| format_err(e.to_string()))?;
        match table.get("format").and_then(|v| v.as_str()) {
            Some(FORMAT | READS_ALSO) => {}
            Some(other) => {
                let version = table.get("sidewall_version").and_then(|v| v.as_str());
                return Err(CheckpointError::OtherFormat {
                    path: path.to_path_buf(),
                    found: other.to_string(),
                    version: version.unwrap_or("?").to_string(),
                });
            }
            None => return Err(format_err("no `format` field".into())),
        }
        Checkpoint::deserialize(table).map_err(|e| format_err(e.to_string()))
    }

    /// The scene and the simulation to continue, with the observers' states restored.
    pub fn resume(
        self,
        path: &Path,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(Setup, Simulation, Schedule), CheckpointError> {
        let scene_err = |message: String| CheckpointError::Scene {
            path: path.to_path_buf(),
            message,
        };
        let info = scene::find(&self.scene).map_err(|e| scene_err(e.to_string()))?;
        let setup = scene::build(info, &self.parameters).map_err(|e| scene_err(e.to_string()))?;
        let sim = Simulation::restore(setup.world.clone(), self.engine)
            .map_err(|e| scene_err(e.to_string()))?;
        for o in observers.iter_mut() {
            if let Some((name, _)) = o.save() {
                if let Some(state) = self.observers.get(&name) {
                    o.load(&name, state).map_err(scene_err)?;
                }
            }
        }
        Ok((setup, sim, self.schedule))
    }
}
