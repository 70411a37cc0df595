//! Parameter sweeps: the cartesian product of `--vary` lists times seeds, run as independent
//! simulations in parallel on local cores, each measured with a [`crate::analysis::Measurement`] (or, for the
//! `map` scene, by [`run_map`]); shards of a sweep for cluster job arrays; the exact merge of
//! shard outputs; and the table of results (CSV and JSON).
//!
//! Parts: [`plan`] (the spec and the order and indices of its runs), [`pool`] (the worker pool
//! that executes them), [`dir`] (the output directory layout), [`table`] (run records and the
//! table built from them) and [`merge`] (shards into one directory). Does not print: progress goes through a caller-supplied callback.
//!
//! Layout of an output directory:
//! - `sweep.json`: the [`Manifest`] (the sweep's specification, the shard, the number of runs);
//! - `runs/run-NNNNN.json`: one [`RunRecord`] per finished run (its [`Summary`] and its
//!   [`MeasurementResult`], so nothing is lost), written as soon as the run ends;
//! - `table.csv`, `table.json`: one [`SweepRow`] per parameter point, seeds pooled with
//!   [`MeasurementResult::merge`] in run order and counters summed.
//!
//! Runs are numbered in plan order: the first `--vary` key varies slowest, seeds fastest
//! (index = point * seeds + seed position). Shard `I/N` is 0-based: it runs the runs with
//! `index % N == I`, for 0 <= I < N (a Slurm array `--array=0-(N-1)` passes
//! `$SLURM_ARRAY_TASK_ID/N`).
//!
//! Exactness: every table, whether written by a sweep or by a merge, is computed from the run
//! records as parsed back from their JSON text, and a merge copies run files byte for byte, so a
//! merge of shards gives exactly the table of the unsharded sweep (timings aside).

pub mod dir;
pub mod merge;
pub mod pool;
pub mod spec;
pub mod table;

use std::path::Path;

use crate::analysis::AnalysisError;
use crate::config::ConfigError;

pub use dir::{prepare_dir, read_dir, write_tables, SweepDir};
pub use merge::{merge_dirs, merge_into, MergeOutcome};
pub use pool::{default_jobs, execute_run, run_sweep, ExecOptions, Progress, SweepOutcome};
pub use spec::{parse_seeds, plan, PlannedRun, Shard, SweepSpec, Variant, Vary};
pub use table::{table, Manifest, RunRecord, SweepRow, SweepTable};

/// The table column naming a run's [`Variant`].
pub const VARIANT_KEY: &str = "variant";

/// Version of the output directory layout.
pub const FORMAT_VERSION: u32 = 1;

/// What can go wrong in a sweep or a merge. Every message names the flag, file or run at fault.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("--vary `{0}`: expected KEY=V1,V2,... with at least one value")]
    VarySyntax(String),
    #[error("--vary {key}: {message}")]
    Vary { key: String, message: String },
    #[error("--shard `{0}`: expected I/N with 0 <= I < N (0-based)")]
    Shard(String),
    #[error("--seeds: {0}")]
    Seeds(String),
    #[error("run {index} ({label}): {message}")]
    Run {
        index: usize,
        label: String,
        message: String,
    },
    #[error("cannot {action} {path}: {message}")]
    Io {
        action: &'static str,
        path: String,
        message: String,
    },
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("merge: {0}")]
    Merge(String),
    #[error("analysis: {0}")]
    Analysis(#[from] AnalysisError),
    #[error("{0}")]
    Invalid(String),
}

pub(crate) fn io_err(action: &'static str, path: &Path, e: impl std::fmt::Display) -> SweepError {
    SweepError::Io {
        action,
        path: path.display().to_string(),
        message: e.to_string(),
    }
}
