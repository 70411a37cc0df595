//! The benchmark's trajectory export (cbizon/granular_benchmark, `challenge/prompt.md`;
//! docs/physics.md §9.5): the last cycles of a layer run at 32 equal phases per cycle, the
//! initial frame and the final endpoint included, as an NPZ of `time`, `drive_phase`,
//! `positions`, `velocities`, `angular_velocities`, `diameters`, `plate_z`, `plate_vz` and
//! `collision_counts` (ball_ball, stationary_wall, bottom_plate between consecutive frames), in
//! units of the mean diameter and g, z up from the plate's mean position.
//!
//! Owns the file: frames stream to three temporary files beside it (the large arrays), which a
//! checkpoint can resume, and the NPZ is assembled and renamed into place once the last frame is
//! in. Each `.npy` member is written with `npyz` (header and dtype `<f8`, `<i8`) into a `zip`
//! archive without compression, as `numpy.savez` does.

use std::fs::{File, OpenOptions};
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use npyz::WriterBuilder;
use serde::{Deserialize, Serialize};

use crate::engine::{CollisionKind, Container, Stats};
use crate::run::{Observation, Observer};
use crate::scene::Setup;

/// The arrays of the format, in the benchmark's order.
pub const ARRAYS: [&str; 9] = [
    "time",
    "drive_phase",
    "positions",
    "velocities",
    "angular_velocities",
    "diameters",
    "plate_z",
    "plate_vz",
    "collision_counts",
];

/// The three large arrays, streamed to temporary files.
const STREAMED: [&str; 3] = ["positions", "velocities", "angular_velocities"];

#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("cannot write the trajectory {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read the trajectory {path}: {message}")]
    Read { path: PathBuf, message: String },
    #[error("the trajectory {path} is incomplete: {frames} of {expected} frames")]
    Incomplete {
        path: PathBuf,
        frames: usize,
        expected: usize,
    },
}

/// What a checkpoint keeps: the small arrays so far (the large ones are in the temporary
/// files, cut back to these frames on resume).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Small {
    /// The window: its first cycle and its length.
    first_cycle: u64,
    cycles: u64,
    time: Vec<f64>,
    drive_phase: Vec<f64>,
    plate_z: Vec<f64>,
    plate_vz: Vec<f64>,
    /// Cumulative counts (ball_ball, stationary_wall, bottom_plate) at each frame.
    counts: Vec<[u64; 3]>,
}

/// The exporter: an [`Observer`] of the run's samples (`phases` per cycle) from the first
/// cycle of the window on, and [`TrajectoryExport::end`] for the final endpoint.
pub struct TrajectoryExport {
    path: PathBuf,
    container: Container,
    period: f64,
    phases: u32,
    first_cycle: u64,
    cycles: u64,
    diameters: Vec<f64>,
    small: Small,
    streams: Option<[BufWriter<File>; 3]>,
    /// Keep the temporary files if the run stops early (a checkpoint can resume them).
    keep_partial: bool,
    error: Option<String>,
    done: bool,
}

/// The cumulative counts of the format's three columns.
fn columns(stats: &Stats) -> [u64; 3] {
    [
        stats.count(CollisionKind::BallBall),
        stats.count(CollisionKind::BallSidewall)
            + stats.count(CollisionKind::BallEndwall)
            + stats.count(CollisionKind::BallLid),
        stats.count(CollisionKind::BallBottom),
    ]
}

fn partial(path: &Path, array: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".partial-{array}"));
    path.with_file_name(name)
}

impl TrajectoryExport {
    /// Export the `cycles` cycles of `setup`'s run that end at `end_cycle` to `path`.
    /// `keep_partial`: leave the temporary files if the run stops early (with checkpoints).
    pub fn new(
        setup: &Setup,
        path: &Path,
        end_cycle: u64,
        cycles: u64,
        keep_partial: bool,
    ) -> TrajectoryExport {
        let cycles = cycles.min(end_cycle);
        TrajectoryExport {
            path: path.to_path_buf(),
            container: setup.world.container,
            period: setup.world.period,
            phases: setup.params.phases,
            first_cycle: end_cycle - cycles,
            cycles,
            diameters: setup.radii.iter().map(|r| 2.0 * r).collect(),
            small: Small {
                first_cycle: end_cycle - cycles,
                cycles,
                ..Small::default()
            },
            streams: None,
            keep_partial,
            error: None,
            done: false,
        }
    }

    /// Frames the finished file holds: `phases` per cycle and the endpoint.
    pub fn expected_frames(&self) -> usize {
        self.cycles as usize * self.phases as usize + 1
    }

    fn io_err(&self, source: std::io::Error) -> TrajectoryError {
        TrajectoryError::Write {
            path: self.path.clone(),
            source,
        }
    }

    fn open_streams(&mut self, append: bool) -> Result<(), TrajectoryError> {
        let open = |array: &str| -> Result<BufWriter<File>, TrajectoryError> {
            let p = partial(&self.path, array);
            let f = OpenOptions::new()
                .create(true)
                .write(true)
                .append(append)
                .truncate(!append)
                .open(&p)
                .map_err(|source| TrajectoryError::Write { path: p, source })?;
            Ok(BufWriter::with_capacity(1 << 20, f))
        };
        self.streams = Some([open(STREAMED[0])?, open(STREAMED[1])?, open(STREAMED[2])?]);
        Ok(())
    }

    fn frame(&mut self, obs: &Observation<'_>, phase: u32) -> Result<(), TrajectoryError> {
        if self.done || obs.time.cycle < self.first_cycle {
            return Ok(());
        }
        if self.streams.is_none() {
            self.open_streams(false)?;
        }
        let c = &self.container;
        let t = obs.time.cycle as f64 * self.period + obs.time.tau;
        let omega_t = c.omega * obs.time.tau;
        self.small.time.push(t);
        self.small
            .drive_phase
            .push(f64::from(phase) / f64::from(self.phases));
        self.small.plate_z.push(c.z_box(omega_t));
        self.small.plate_vz.push(c.v_box(omega_t));
        self.small.counts.push(columns(obs.stats));
        let Some(streams) = self.streams.as_mut() else {
            return Ok(());
        };
        let mut buf = Vec::with_capacity(obs.states.len() * 24);
        for (k, stream) in streams.iter_mut().enumerate() {
            buf.clear();
            for s in obs.states {
                let v = [s.r, s.v, s.w][k];
                for x in [v.x, v.y, v.z] {
                    buf.extend_from_slice(&x.to_le_bytes());
                }
            }
            stream
                .write_all(&buf)
                .map_err(|source| TrajectoryError::Write {
                    path: partial(&self.path, STREAMED[k]),
                    source,
                })?;
        }
        Ok(())
    }

    /// Take the final endpoint (phase 0 of the end cycle, which the run's samples leave out)
    /// and write the file.
    pub fn end(&mut self, obs: &Observation<'_>) -> Result<(), TrajectoryError> {
        self.frame(obs, 0)?;
        self.finish()
    }

    /// Assemble the NPZ (atomically: a temporary file renamed into place) and remove the
    /// temporary files.
    fn finish(&mut self) -> Result<(), TrajectoryError> {
        let frames = self.small.time.len();
        if frames != self.expected_frames() {
            return Err(TrajectoryError::Incomplete {
                path: self.path.clone(),
                frames,
                expected: self.expected_frames(),
            });
        }
        if let Some(streams) = self.streams.take() {
            for mut s in streams {
                s.flush().map_err(|e| self.io_err(e))?;
            }
        }
        let tmp = partial(&self.path, "npz");
        self.write_npz(&tmp, frames)?;
        std::fs::rename(&tmp, &self.path).map_err(|e| self.io_err(e))?;
        for array in STREAMED {
            let _ = std::fs::remove_file(partial(&self.path, array));
        }
        self.done = true;
        Ok(())
    }

    fn write_npz(&self, tmp: &Path, frames: usize) -> Result<(), TrajectoryError> {
        let err = |source| TrajectoryError::Write {
            path: tmp.to_path_buf(),
            source,
        };
        let file = File::create(tmp).map_err(err)?;
        let mut zip = zip::ZipWriter::new(BufWriter::with_capacity(1 << 20, file));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(true);
        let n = self.diameters.len() as u64;
        let f = frames as u64;
        let zip_err = |e: zip::result::ZipError| err(std::io::Error::other(e));
        for array in ARRAYS {
            zip.start_file(format!("{array}.npy"), options)
                .map_err(zip_err)?;
            let small: Option<&[f64]> = match array {
                "time" => Some(&self.small.time),
                "drive_phase" => Some(&self.small.drive_phase),
                "plate_z" => Some(&self.small.plate_z),
                "plate_vz" => Some(&self.small.plate_vz),
                "diameters" => Some(&self.diameters),
                _ => None,
            };
            if let Some(values) = small {
                let mut w = npyz::WriteOptions::new()
                    .default_dtype()
                    .shape(&[values.len() as u64])
                    .writer(&mut zip)
                    .begin_nd()
                    .map_err(err)?;
                w.extend(values.iter().copied()).map_err(err)?;
                w.finish().map_err(err)?;
            } else if array == "collision_counts" {
                let mut w = npyz::WriteOptions::<i64>::new()
                    .default_dtype()
                    .shape(&[f - 1, 3])
                    .writer(&mut zip)
                    .begin_nd()
                    .map_err(err)?;
                for pair in self.small.counts.windows(2) {
                    for (after, before) in pair[1].iter().zip(&pair[0]) {
                        w.push(&((after - before) as i64)).map_err(err)?;
                    }
                }
                w.finish().map_err(err)?;
            } else {
                // A large array: the npy header, then the frames' little-endian f64s as
                // streamed.
                let w = npyz::WriteOptions::<f64>::new()
                    .default_dtype()
                    .shape(&[f, n, 3])
                    .writer(&mut zip)
                    .write_header_only()
                    .map_err(err)?;
                let p = partial(&self.path, array);
                let mut src = File::open(&p).map_err(|source| TrajectoryError::Write {
                    path: p.clone(),
                    source,
                })?;
                let copied = std::io::copy(&mut src, w).map_err(err)?;
                if copied != f * n * 24 {
                    return Err(TrajectoryError::Read {
                        path: p,
                        message: format!("{copied} bytes, expected {}", f * n * 24),
                    });
                }
            }
        }
        let mut out = zip.finish().map_err(zip_err)?;
        out.flush().map_err(err)?;
        out.get_ref().sync_all().map_err(err)
    }
}

impl Drop for TrajectoryExport {
    fn drop(&mut self) {
        if !self.done && !self.keep_partial {
            self.streams = None;
            for array in STREAMED {
                let _ = std::fs::remove_file(partial(&self.path, array));
            }
        }
    }
}

impl Observer for TrajectoryExport {
    fn observe(&mut self, obs: &Observation<'_>) {
        if let (Some(j), None) = (obs.phase, &self.error) {
            if let Err(e) = self.frame(obs, j) {
                self.error = Some(e.to_string());
            }
        }
    }

    fn failed(&self) -> Option<String> {
        self.error.clone()
    }

    fn save(&self) -> Option<(String, toml::Value)> {
        toml::Value::try_from(&self.small)
            .ok()
            .map(|v| ("trajectory".to_string(), v))
    }

    /// Resume: the small arrays from the checkpoint, the temporary files cut back to the same
    /// frames (a run killed after the checkpoint may have written more). A run continued past
    /// the end of a finished export, with a window that starts where it ended or later, writes
    /// a new export of its own (a settled case continued to look at later cycles).
    fn load(&mut self, _name: &str, state: &toml::Value) -> Result<(), String> {
        let small: Small = state.clone().try_into().map_err(|e| format!("{e}"))?;
        // Every sample of the old window (its endpoint is the state at the checkpoint, taken
        // by `end` when the run stops there).
        let finished = small.time.len() as u64 >= small.cycles * u64::from(self.phases);
        if finished && self.first_cycle >= small.first_cycle + small.cycles {
            return Ok(());
        }
        if (small.first_cycle, small.cycles) != (self.first_cycle, self.cycles) {
            let end = small.first_cycle + small.cycles;
            let or_later = if finished {
                format!(", or with a window that starts at cycle {end} or later")
            } else {
                String::new()
            };
            return Err(format!(
                "its trajectory export covers cycles {} to {end}, this run's would cover {} to \
                 {}: resume to the original end, or without --npz{or_later}",
                small.first_cycle,
                self.first_cycle,
                self.first_cycle + self.cycles
            ));
        }
        let frames = small.time.len() as u64;
        let bytes = frames * self.diameters.len() as u64 * 24;
        if frames > 0 {
            for array in STREAMED {
                let p = partial(&self.path, array);
                let f = OpenOptions::new().write(true).open(&p).map_err(|e| {
                    format!("the partial trajectory {} is missing: {e}", p.display())
                })?;
                let have = f.metadata().map_err(|e| e.to_string())?.len();
                if have < bytes {
                    return Err(format!(
                        "the partial trajectory {} has {have} bytes, the checkpoint needs {bytes}",
                        p.display()
                    ));
                }
                f.set_len(bytes).map_err(|e| e.to_string())?;
            }
            self.open_streams(true).map_err(|e| e.to_string())?;
        }
        self.small = small;
        Ok(())
    }
}

/// A trajectory read back (tests and tools): every array as f64 with its shape, the counts as
/// i64.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub arrays: Vec<(String, Vec<u64>, Vec<f64>)>,
    pub collision_counts: Vec<i64>,
}

impl Trajectory {
    pub fn get(&self, name: &str) -> Option<(&[u64], &[f64])> {
        self.arrays
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, s, v)| (s.as_slice(), v.as_slice()))
    }
}

/// Read an NPZ written by [`TrajectoryExport`].
pub fn read(path: &Path) -> Result<Trajectory, TrajectoryError> {
    let mut zip = open_npz(path)?;
    let mut arrays = Vec::new();
    let mut collision_counts = Vec::new();
    for array in ARRAYS {
        let npy = member(&mut zip, path, array)?;
        let shape = npy.shape().to_vec();
        if array == "collision_counts" {
            collision_counts = npy
                .into_vec::<i64>()
                .map_err(|e| read_err(path, format!("{array}: {e}")))?;
        } else {
            let values = npy
                .into_vec::<f64>()
                .map_err(|e| read_err(path, format!("{array}: {e}")))?;
            arrays.push((array.to_string(), shape, values));
        }
    }
    Ok(Trajectory {
        arrays,
        collision_counts,
    })
}

/// The window's collisions of each kind (ball_ball, stationary_wall, bottom_plate), summed over
/// an NPZ's `collision_counts`; only that member is read, not the frames.
pub fn read_collision_totals(path: &Path) -> Result<[i64; 3], TrajectoryError> {
    let mut zip = open_npz(path)?;
    let npy = member(&mut zip, path, "collision_counts")?;
    if npy.shape().len() != 2 || npy.shape()[1] != 3 {
        return Err(read_err(
            path,
            format!(
                "collision_counts has shape {:?}, not (frames - 1, 3)",
                npy.shape()
            ),
        ));
    }
    let counts = npy
        .into_vec::<i64>()
        .map_err(|e| read_err(path, format!("collision_counts: {e}")))?;
    let mut total = [0i64; 3];
    for row in counts.chunks_exact(3) {
        for (t, c) in total.iter_mut().zip(row) {
            *t += c;
        }
    }
    Ok(total)
}

fn read_err(path: &Path, message: String) -> TrajectoryError {
    TrajectoryError::Read {
        path: path.to_path_buf(),
        message,
    }
}

fn open_npz(path: &Path) -> Result<zip::ZipArchive<BufReader<File>>, TrajectoryError> {
    let file = File::open(path).map_err(|e| read_err(path, e.to_string()))?;
    zip::ZipArchive::new(BufReader::new(file)).map_err(|e| read_err(path, e.to_string()))
}

/// One `.npy` member of the archive, read into memory.
fn member(
    zip: &mut zip::ZipArchive<BufReader<File>>,
    path: &Path,
    array: &str,
) -> Result<npyz::NpyFile<std::io::Cursor<Vec<u8>>>, TrajectoryError> {
    let mut member = zip
        .by_name(&format!("{array}.npy"))
        .map_err(|e| read_err(path, format!("{array}: {e}")))?;
    let mut bytes = Vec::with_capacity(member.size() as usize);
    member
        .read_to_end(&mut bytes)
        .map_err(|e| read_err(path, format!("{array}: {e}")))?;
    npyz::NpyFile::new(std::io::Cursor::new(bytes))
        .map_err(|e| read_err(path, format!("{array}: {e}")))
}
