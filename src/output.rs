//! Output files: the overwrite rule, atomic writes, stdout that tolerates a closed pipe.
//!
//! The overwrite rule: an existing file is replaced only with `--force`.

use std::io::Write;
use std::path::{Path, PathBuf};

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

/// Write a file atomically: to a temporary name beside it, then rename. A target that exists
/// but is not a regular file (`/dev/null`, `/dev/stdout`, a FIFO) is written directly: renaming
/// over it would replace the device or pipe.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), OutputError> {
    let err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| OutputError::Write { path, source }
    };
    if path.exists() && !path.is_file() {
        return std::fs::write(path, text).map_err(err(path));
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).map_err(err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(err(path))
}

/// Print to stdout; a closed pipe (`| head`) is not an error.
pub fn print_out(text: &str) -> std::io::Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}
