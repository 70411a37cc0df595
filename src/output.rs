//! Output files: the overwrite rule, atomic writes, stdout that tolerates a closed pipe.
//!
//! The overwrite rule: an existing file is replaced only with `--force`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// What can go wrong with an output file. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{} already exists (use --force to overwrite)", .0.display())]
    Exists(PathBuf),
    #[error("cannot write {}: directory {} does not exist", .path.display(), .dir.display())]
    NoDirectory { path: PathBuf, dir: PathBuf },
    #[error("cannot write {}: {source}", .path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot create directory {}: {source}", .path.display())]
    CreateDir {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Check that `path` may be written: it does not exist (or `force`), and its directory does.
pub fn check_output(path: &Path, force: bool) -> Result<(), OutputError> {
    if path.exists() && !force {
        return Err(OutputError::Exists(path.to_path_buf()));
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(OutputError::NoDirectory {
            path: path.to_path_buf(),
            dir: dir.to_path_buf(),
        });
    }
    Ok(())
}

/// Create directory `dir` (and its parents) if it does not exist.
pub fn create_dir(dir: &Path) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })
}

/// Write a file atomically: to a temporary name beside it, synced, then rename. A target that
/// exists but is not a regular file (`/dev/null`, `/dev/stdout`, a FIFO) is written directly:
/// renaming over it would replace the device or pipe.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), OutputError> {
    write_atomic_bytes(path, text.as_bytes())
}

/// [`write_atomic`] for bytes. The temporary name is the writer's own (process id and a count),
/// so that writers of one file at once (the array tasks of `sidewall patterns` each rewrite the
/// report of the directory they share) each rename a whole file of their own and the last one
/// wins; with one temporary name for all, one writer would rename another's half-written file
/// and the other would find its own gone.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| OutputError::Write { path, source }
    };
    if path.exists() && !path.is_file() {
        return std::fs::write(path, bytes).map_err(err(path));
    }
    let mut tmp = path.as_os_str().to_owned();
    let k = WRITES.fetch_add(1, Ordering::Relaxed);
    tmp.push(format!(".{}-{k}.tmp", std::process::id()));
    let tmp = PathBuf::from(tmp);
    // Synced before the rename, so that after a crash the name holds the old file or the new
    // one, whole.
    let mut f = std::fs::File::create(&tmp).map_err(err(&tmp))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .map_err(err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(path)(e)
    })
}

/// Print to stdout; a closed pipe (`| head`) is not an error.
pub fn print_out(text: &str) -> std::io::Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writers_of_one_file_at_once_each_rename_a_whole_file_of_their_own() {
        let dir = std::env::temp_dir().join(format!("sidewall-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("report.md");
        let texts: Vec<String> = (0..8).map(|k| format!("{k}").repeat(100_000)).collect();
        std::thread::scope(|s| {
            for text in &texts {
                let path = &path;
                s.spawn(move || {
                    for _ in 0..20 {
                        write_atomic(path, text).unwrap();
                    }
                });
            }
        });
        let left = std::fs::read_to_string(&path).unwrap();
        assert!(
            texts.contains(&left),
            "the file is not one writer's whole text"
        );
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            names,
            vec![std::ffi::OsString::from("report.md")],
            "temporary files left"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
