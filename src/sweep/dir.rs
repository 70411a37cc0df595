//! The output directory of a sweep: `sweep.json`, `runs/run-NNNNN.json`, `table.csv` and
//! `table.json` (see [`super`]).

use std::path::{Path, PathBuf};

use super::table::{Manifest, SweepTable};
use super::{io_err, SweepError, FORMAT_VERSION};
use crate::output::write_atomic;

/// Check that `dir` may be written: refuse a directory holding a sweep unless `force`, in
/// which case its old run files are removed.
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), SweepError> {
    let manifest = dir.join("sweep.json");
    let runs = dir.join("runs");
    if manifest.exists() || runs.exists() {
        if !force {
            return Err(SweepError::Invalid(format!(
                "{} already holds a sweep (use --force to overwrite)",
                dir.display()
            )));
        }
        if runs.is_dir() {
            let entries = std::fs::read_dir(&runs).map_err(|e| io_err("read", &runs, e))?;
            for e in entries.flatten() {
                let p = e.path();
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                if name.starts_with("run-") && name.ends_with(".json") {
                    std::fs::remove_file(&p).map_err(|e| io_err("remove", &p, e))?;
                }
            }
        }
    }
    std::fs::create_dir_all(&runs).map_err(|e| io_err("create", &runs, e))?;
    Ok(())
}

/// Write a file of the sweep atomically ([`write_atomic`]).
pub(super) fn write_file(path: &Path, text: &str) -> Result<(), SweepError> {
    Ok(write_atomic(path, text)?)
}

pub(super) fn run_file(dir: &Path, index: usize) -> PathBuf {
    dir.join("runs").join(format!("run-{index:05}.json"))
}

/// Write `table.csv` and `table.json` into `dir`.
pub fn write_tables(dir: &Path, table: &SweepTable) -> Result<(), SweepError> {
    write_file(&dir.join("table.csv"), &table.to_csv())?;
    write_file(&dir.join("table.json"), &table.to_json())
}

/// A sweep directory read back.
#[derive(Debug, Clone)]
pub struct SweepDir {
    pub manifest: Manifest,
    /// (run index, file text), in run order.
    pub runs: Vec<(usize, String)>,
}

/// Read a sweep directory (its manifest and run files).
pub fn read_dir(dir: &Path) -> Result<SweepDir, SweepError> {
    let mpath = dir.join("sweep.json");
    let text = std::fs::read_to_string(&mpath).map_err(|e| io_err("read", &mpath, e))?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| io_err("parse", &mpath, e))?;
    if manifest.format_version != FORMAT_VERSION {
        return Err(SweepError::Merge(format!(
            "{}: format version {} (this sidewall reads {FORMAT_VERSION})",
            mpath.display(),
            manifest.format_version
        )));
    }
    let rdir = dir.join("runs");
    let mut runs = Vec::new();
    if rdir.is_dir() {
        let entries = std::fs::read_dir(&rdir).map_err(|e| io_err("read", &rdir, e))?;
        for e in entries.flatten() {
            let p = e.path();
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            let Some(num) = name
                .strip_prefix("run-")
                .and_then(|n| n.strip_suffix(".json"))
            else {
                continue;
            };
            let index: usize = num
                .parse()
                .map_err(|_| io_err("parse", &p, "not a run file name"))?;
            let t = std::fs::read_to_string(&p).map_err(|e| io_err("read", &p, e))?;
            runs.push((index, t));
        }
    }
    runs.sort_by_key(|(i, _)| *i);
    Ok(SweepDir { manifest, runs })
}
