//! Merge the directories of a sweep's shards into one: run files copied byte for byte, the
//! table rebuilt from them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::dir::{prepare_dir, read_dir, run_file, write_file, write_tables};
use super::spec::SweepSpec;
use super::table::{table, Manifest, RunRecord, SweepTable};
use super::{io_err, SweepError, FORMAT_VERSION};

/// What a merge did.
#[derive(Debug, Clone)]
pub struct MergeOutcome {
    pub manifest: Manifest,
    pub records: Vec<RunRecord>,
    pub table: SweepTable,
}

impl MergeOutcome {
    /// What the merge did, for stderr: how many runs, and which are missing.
    pub fn report(&self, out: &Path) -> String {
        let mut text = format!(
            "merged {} of {} runs into {}",
            self.records.len(),
            self.manifest.runs_total,
            out.display()
        );
        if !self.table.missing.is_empty() {
            let list: Vec<String> = self.table.missing.iter().map(|i| i.to_string()).collect();
            text += &format!("\nmissing runs (not in any input): {}", list.join(", "));
        }
        text
    }
}

/// `sidewall merge`: check that `out` is not one of the inputs, prepare it ([`prepare_dir`],
/// `force` to replace a sweep there) and merge into it.
pub fn merge_into(dirs: &[PathBuf], out: &Path, force: bool) -> Result<MergeOutcome, SweepError> {
    check_not_an_input(dirs, out)?;
    prepare_dir(out, force)?;
    merge_dirs(dirs, out)
}

fn check_not_an_input(dirs: &[PathBuf], out: &Path) -> Result<(), SweepError> {
    if dirs.iter().any(|d| d == out) {
        return Err(SweepError::Merge(format!(
            "--out {}: must not be one of the input directories",
            out.display()
        )));
    }
    Ok(())
}

/// Merge shard directories of one sweep into `out` (prepared with [`prepare_dir`]; may not be
/// one of the inputs): run files are copied byte for byte, the table rebuilt from them.
pub fn merge_dirs(dirs: &[PathBuf], out: &Path) -> Result<MergeOutcome, SweepError> {
    if dirs.is_empty() {
        return Err(SweepError::Merge("no input directories".into()));
    }
    check_not_an_input(dirs, out)?;
    let mut spec: Option<(SweepSpec, usize, &Path)> = None;
    let mut all: BTreeMap<usize, (String, &Path)> = BTreeMap::new();
    for d in dirs {
        let sd = read_dir(d)?;
        match &spec {
            None => spec = Some((sd.manifest.spec.clone(), sd.manifest.runs_total, d)),
            Some((s, n, first)) => {
                if *s != sd.manifest.spec || *n != sd.manifest.runs_total {
                    return Err(SweepError::Merge(format!(
                        "{} and {} hold different sweeps (their sweep.json specs differ)",
                        first.display(),
                        d.display()
                    )));
                }
            }
        }
        for (i, t) in sd.runs {
            if let Some((_, other)) = all.get(&i) {
                return Err(SweepError::Merge(format!(
                    "run {i} is in both {} and {}",
                    other.display(),
                    d.display()
                )));
            }
            all.insert(i, (t, d));
        }
    }
    let Some((spec, runs_total, _)) = spec else {
        return Err(SweepError::Merge("no input directories".into()));
    };
    let manifest = Manifest {
        format_version: FORMAT_VERSION,
        sidewall_version: env!("CARGO_PKG_VERSION").to_string(),
        spec,
        shard: None,
        runs_total,
    };
    let text =
        serde_json::to_string_pretty(&manifest).map_err(|e| SweepError::Invalid(e.to_string()))?;
    write_file(&out.join("sweep.json"), &(text + "\n"))?;
    let mut records = Vec::with_capacity(all.len());
    for (i, (t, d)) in &all {
        let rec: RunRecord =
            serde_json::from_str(t).map_err(|e| io_err("parse", &run_file(d, *i), e))?;
        if rec.index != *i {
            return Err(SweepError::Merge(format!(
                "{} holds run {}",
                run_file(d, *i).display(),
                rec.index
            )));
        }
        write_file(&run_file(out, *i), t)?;
        records.push(rec);
    }
    let table = table(&manifest, &records);
    write_tables(out, &table)?;
    Ok(MergeOutcome {
        manifest,
        records,
        table,
    })
}
