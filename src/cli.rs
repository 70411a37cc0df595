//! Command-line arguments (clap) and their conversion into validated run plans ([`Job`]).
//! Parsing does no I/O; `resolve_scene` reads the scene file, `resume_job` the checkpoint, and
//! the jobs check their output paths, all before anything runs.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};

use crate::config::{parse_set, read_scene_file, ConfigError};
use crate::output::{check_output, create_dir, OutputError};
use crate::plan::{self, Checkpointing, PlanError, RunLength, RunPlan, Start, TrajectoryPlan};
use crate::record::RecordConfig;
use crate::scene::{self, SceneKind, Setup};
use crate::sweep::{self, ExecOptions, Shard, SweepError, SweepSpec, Vary};

#[derive(Debug, Parser)]
#[command(
    name = "sidewall",
    version,
    about = "Event-driven simulation of vibrated quasi-2D granular gases, recorded to Rerun"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the scenes.
    Scenes,
    /// Run a scene: write its summary and (by default) a Rerun recording.
    Run(RunArgs),
    /// Continue a run from a checkpoint written with --checkpoint-every.
    Resume(ResumeArgs),
    /// Read a recording back: entities, time range, frames, collision counts per kind.
    Inspect(InspectArgs),
    /// Run a parameter sweep (--vary lists x seeds) in parallel, measured; write a table.
    Sweep(SweepArgs),
    /// Merge the output directories of a sweep's shards into one table.
    Merge(MergeArgs),
    /// Rerun the paper (van Zon et al. 2004): Figs. 1-4, results.json/csv and report.md.
    Reproduce(ReproduceArgs),
    /// The 1998 paper's Fig. 1: layer runs of its panels to their settled cycles, exported,
    /// reported beside the published panels (resumable: a second call continues).
    Patterns(PatternsArgs),
    /// Speed against error: each scene and accuracy knob, as a table.
    Bench(BenchArgs),
    /// Write the viewer layouts (blueprints) of the scenes as .rbl files.
    Blueprints {
        /// Directory to write them to.
        #[arg(long, default_value = "blueprints")]
        out: PathBuf,
    },
}

/// What to record and where (shared by `run` and `resume`).
#[derive(Debug, Args, Clone)]
pub struct OutputArgs {
    /// Recording to write (default: recordings/SCENE-seedSEED.rrd, replaced by a rerun).
    #[arg(long, value_name = "PATH.rrd")]
    pub out: Option<PathBuf>,
    /// Do not write a recording (with --connect: stream to the viewer only).
    #[arg(long, conflicts_with = "out")]
    pub no_record: bool,
    /// Recorded frames per simulated second.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 1000.0,
        allow_negative_numbers = true
    )]
    pub frame_rate: f64,
    /// Log every collision (`all`) or none (`none`) [default: all; layer: none, its
    /// collisions are billions].
    #[arg(long, value_enum)]
    pub log_events: Option<LogEvents>,
    /// Also stream to a running Rerun viewer (default address, or ADDR / URL).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "")]
    pub connect: Option<String>,
    /// Write the JSON summary here (alone: recordings/SCENE-seedSEED.json; otherwise it goes
    /// to stdout).
    #[arg(long, value_name = "PATH.json", num_args = 0..=1)]
    pub summary: Option<Option<PathBuf>>,
    /// Write a checkpoint every N cycles (see --checkpoint).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub checkpoint_every: u64,
    /// Checkpoint file (default: recordings/SCENE-seedSEED.ckpt.toml).
    #[arg(long, value_name = "PATH")]
    pub checkpoint: Option<PathBuf>,
    /// Layer: write the benchmark's trajectory (NPZ, 32 phases per cycle) of the run's last
    /// cycles here (a resumed run continues it when given the same path; a finished run
    /// continued to a later end writes a new one if its window starts where the old one
    /// ended or later).
    #[arg(long, value_name = "PATH.npz")]
    pub npz: Option<PathBuf>,
    /// Cycles of the trajectory export (default: the panel's, 4 or 8; else 4).
    #[arg(long, value_name = "K", requires = "npz")]
    pub npz_cycles: Option<u64>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Overwrite output files named on the command line (files at default paths are always
    /// replaced).
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogEvents {
    All,
    None,
}

#[derive(Debug, Args, Clone)]
pub struct ResumeArgs {
    /// The checkpoint file.
    pub checkpoint_file: PathBuf,
    /// New end of the run in cycles (default: the original run's end).
    #[arg(long, conflicts_with = "duration", allow_negative_numbers = true)]
    pub cycles: Option<u64>,
    /// New end of the run in simulated seconds.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub output: OutputArgs,
}

#[derive(Debug, Args, Clone)]
pub struct InspectArgs {
    /// The recording.
    pub file: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Export every logged collision to this CSV file (t,kind,i,j,x,y,z,v_n,e,beta,tc).
    #[arg(long, value_name = "PATH.csv")]
    pub events: Option<PathBuf>,
    /// Overwrite an existing CSV file.
    #[arg(long)]
    pub force: bool,
}

/// Which scene, with which parameters.
#[derive(Debug, Args, Clone)]
pub struct SceneArgs {
    /// Scene name (see `sidewall scenes`).
    pub scene: String,
    /// TOML scene file with parameter overrides.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one parameter, KEY=VALUE (TOML syntax for VALUE). Repeatable; applied after --config.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Random seed (same as --set seed=S).
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Run length in drive cycles.
    #[arg(long, conflicts_with = "duration", allow_negative_numbers = true)]
    pub cycles: Option<u64>,
    /// Run length in simulated seconds.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Print the resolved configuration (TOML, with units) and exit.
    #[arg(long)]
    pub print_config: bool,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Resolve the scene and its parameters: defaults, then the scene file, then `--set`, then
/// `--seed`; validated.
pub fn resolve_scene(args: &SceneArgs) -> Result<Setup, ConfigError> {
    let info = scene::find(&args.scene)?;
    let mut overrides = match &args.config {
        Some(path) => read_scene_file(path)?,
        None => toml::Table::new(),
    };
    for s in &args.set {
        let (k, v) = parse_set(s)?;
        overrides.insert(k, v);
    }
    if let Some(seed) = args.seed {
        let seed = i64::try_from(seed).map_err(|_| ConfigError::OutOfRange {
            key: "seed",
            value: seed.to_string(),
            allowed: format!("at most {}", i64::MAX),
        })?;
        overrides.insert("seed".into(), toml::Value::Integer(seed));
    }
    let params = (info.defaults)().with_overrides(&overrides)?;
    scene::build(info, &params)
}

/// What can be wrong with the arguments of a command, found before anything runs.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{0}")]
    Invalid(String),
}

/// A run as the CLI asked for it: the plan, and where its files go.
pub struct Job {
    pub plan: RunPlan,
    /// The summary's file (`None`: stdout).
    pub summary: Option<PathBuf>,
    /// The recording's file, if one is written.
    pub recording: Option<PathBuf>,
    /// Existing files at default paths that the run replaces.
    pub replaced: Vec<PathBuf>,
}

/// The job of `sidewall run` for a resolved (MD) scene.
pub fn run_job(args: &RunArgs, setup: Setup, stop: Arc<AtomicBool>) -> Result<Job, CliError> {
    let length = RunLength::from_flags(args.cycles, args.duration, &setup)?;
    job(&args.output, setup, Start::Fresh, length, stop)
}

/// The job of `sidewall resume`.
pub fn resume_job(args: &ResumeArgs, stop: Arc<AtomicBool>) -> Result<Job, CliError> {
    validate_output(&args.output)?;
    let (setup, start, length) = plan::resume(
        &args.checkpoint_file,
        args.cycles,
        args.duration,
        args.output.frame_rate,
    )?;
    job(&args.output, setup, start, length, stop)
}

/// The outputs of a run or resume: default paths under `recordings/`, the overwrite rule
/// ([`Outputs`]), the recorder, checkpoints and the band measurement.
fn job(
    o: &OutputArgs,
    setup: Setup,
    start: Start,
    length: RunLength,
    stop: Arc<AtomicBool>,
) -> Result<Job, CliError> {
    validate_output(o)?;
    let mut files = Outputs::new(&setup, o.force);
    let summary = files.summary(o.summary.as_ref().map(Option::as_deref))?;
    let recording = if o.no_record {
        None
    } else {
        Some(files.file(o.out.as_deref(), "rrd")?)
    };
    let checkpoint = if o.checkpoint_every > 0 {
        Some(Checkpointing {
            path: files.file(o.checkpoint.as_deref(), "ckpt.toml")?,
            every: o.checkpoint_every,
        })
    } else {
        None
    };
    let trajectory = match &o.npz {
        Some(p) => {
            let cycles = o
                .npz_cycles
                .unwrap_or_else(|| plan::default_window_cycles(&setup));
            if cycles == 0 {
                return Err(CliError::Invalid(
                    "--npz-cycles 0: must be at least 1".into(),
                ));
            }
            Some(TrajectoryPlan {
                path: files.file(Some(p), "npz")?,
                cycles,
            })
        }
        None => None,
    };
    let record = (recording.is_some() || o.connect.is_some()).then(|| RecordConfig {
        out: recording.clone(),
        connect: o.connect.clone(),
        frame_rate: o.frame_rate,
        log_events: o
            .log_events
            .map_or(setup.kind != SceneKind::Layer, |l| l == LogEvents::All),
        ..RecordConfig::default()
    });
    let plan = RunPlan {
        start,
        record,
        checkpoint,
        trajectory,
        summarize_measurement: true,
        progress: !o.quiet && std::io::stderr().is_terminal(),
        stop,
        ..RunPlan::new(setup, length)
    }
    .measured(MEASUREMENT_BLOCKS);
    Ok(Job {
        plan,
        summary,
        recording,
        replaced: files.replaced,
    })
}

/// The overwrite rule of `run` and `resume`: a file at its default path
/// (`recordings/SCENE-seedSEED.EXT`) is replaced, as a rerun of the same command expects; a file
/// named on the command line is not replaced without `--force`.
pub struct Outputs {
    stem: String,
    force: bool,
    /// Existing files at default paths that the run replaces.
    pub replaced: Vec<PathBuf>,
}

impl Outputs {
    /// The outputs of a run of `setup`; `force` replaces named files too.
    pub fn new(setup: &Setup, force: bool) -> Outputs {
        Outputs {
            stem: format!("{}-seed{}", setup.scene, setup.params.seed),
            force,
            replaced: Vec::new(),
        }
    }

    /// The file named `given`, or the default `recordings/STEM.EXT` (the directory created).
    pub fn file(&mut self, given: Option<&Path>, ext: &str) -> Result<PathBuf, CliError> {
        match given {
            Some(p) => {
                check_output(p, self.force)?;
                Ok(p.to_path_buf())
            }
            None => {
                let dir = Path::new(DEFAULT_DIR);
                if !dir.exists() {
                    create_dir(dir)?;
                }
                let p = dir.join(format!("{}.{ext}", self.stem));
                check_output(&p, true)?;
                if p.exists() {
                    self.replaced.push(p.clone());
                }
                Ok(p)
            }
        }
    }

    /// The summary's file: `--summary PATH`, `--summary` alone for the default path, or none
    /// (stdout).
    pub fn summary(&mut self, given: Option<Option<&Path>>) -> Result<Option<PathBuf>, CliError> {
        match given {
            None => Ok(None),
            Some(p) => self.file(p, "json").map(Some),
        }
    }
}

/// Where `run` and `resume` put what they are not told where to put.
pub const DEFAULT_DIR: &str = "recordings";

/// Blocks of the band measurement of a single run (for its error bars).
pub const MEASUREMENT_BLOCKS: u64 = 20;

/// Check the output flags.
pub fn validate_output(o: &OutputArgs) -> Result<(), ConfigError> {
    if !(o.frame_rate.is_finite() && o.frame_rate > 0.0) {
        return Err(ConfigError::Invalid(format!(
            "--frame-rate {}: must be a finite number of frames per simulated second > 0",
            o.frame_rate
        )));
    }
    Ok(())
}

#[derive(Debug, Args, Clone)]
pub struct SweepArgs {
    /// Scene name (see `sidewall scenes`; `map` runs the map model).
    pub scene: String,
    /// Vary one parameter, KEY=V1,V2,... (TOML values). Repeatable: the runs are the cartesian
    /// product (first --vary slowest) times the seeds.
    #[arg(long = "vary", value_name = "KEY=V1,V2,...")]
    pub vary: Vec<String>,
    /// Fix one parameter, KEY=VALUE (TOML syntax for VALUE). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Seeds, comma-separated (each parameter point runs once per seed; results pooled).
    #[arg(long, value_name = "S1,S2,...", conflicts_with = "seed")]
    pub seeds: Option<String>,
    /// A single seed (same as --seeds S).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run length in drive cycles, warm-up included.
    #[arg(long, conflicts_with = "duration", allow_negative_numbers = true)]
    pub cycles: Option<u64>,
    /// Run length in simulated seconds.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Measurement blocks per run, for the block-jackknife error bars.
    #[arg(long, default_value_t = 20)]
    pub blocks: u64,
    /// Parallel runs (default: the available cores).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Run only shard I of N (0-based): the runs with index % N == I.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Output directory (default: sweeps/SCENE, or sweeps/SCENE/shard-I-of-N with --shard).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Overwrite a directory that already holds a sweep.
    #[arg(long)]
    pub force: bool,
    /// No progress messages.
    #[arg(long, short)]
    pub quiet: bool,
}

/// What `sidewall sweep` is to do, validated: every run planned before anything is created.
pub struct SweepJob {
    pub spec: SweepSpec,
    pub exec: ExecOptions,
    pub out: PathBuf,
}

impl SweepArgs {
    /// The sweep's spec, shard and output directory (default `sweeps/SCENE`, with a shard
    /// `sweeps/SCENE/shard-I-of-N`), with every run validated.
    pub fn job(&self, stop: Arc<AtomicBool>) -> Result<SweepJob, SweepError> {
        let mut spec = SweepSpec::new(&self.scene);
        for v in &self.vary {
            spec.vary.push(Vary::parse(v)?);
        }
        for s in &self.set {
            spec.set.push(parse_set(s)?);
        }
        spec.seeds = match (&self.seeds, self.seed) {
            (Some(list), _) => sweep::parse_seeds(list)?,
            (None, Some(s)) => vec![s],
            (None, None) => Vec::new(),
        };
        spec.cycles = self.cycles;
        spec.duration = self.duration;
        spec.blocks = self.blocks;
        let jobs = jobs(self.jobs).map_err(|e| SweepError::Invalid(e.to_string()))?;
        let shard = self.shard.as_deref().map(Shard::parse).transpose()?;
        sweep::plan(&spec)?;
        let out = self.out.clone().unwrap_or_else(|| {
            let base = Path::new("sweeps").join(&self.scene);
            match shard {
                Some(s) => base.join(format!("shard-{}-of-{}", s.index, s.count)),
                None => base,
            }
        });
        Ok(SweepJob {
            spec,
            exec: ExecOptions { jobs, shard, stop },
            out,
        })
    }
}

/// `--jobs`: `None` is the available cores (0 to the library), 0 is refused.
pub fn jobs(arg: Option<usize>) -> Result<usize, CliError> {
    match arg {
        Some(0) => Err(CliError::Invalid("--jobs 0: must be at least 1".into())),
        Some(n) => Ok(n),
        None => Ok(0),
    }
}

#[derive(Debug, Args, Clone)]
pub struct MergeArgs {
    /// Shard output directories of one sweep.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Output directory for the merged sweep.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Overwrite a directory that already holds a sweep.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Args, Clone)]
pub struct ReproduceArgs {
    /// A quick pass (under a minute; wider error bars): 2000 measured cycles per mu_w and 10^8
    /// map iterations instead of the paper's 7650 cycles and 10^9 iterations.
    #[arg(long)]
    pub quick: bool,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "recordings/reproduce")]
    pub out: PathBuf,
    /// Parallel runs (default: the available cores).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Overwrite a directory that already holds results.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Args, Clone)]
pub struct BenchArgs {
    /// Print the table as JSON instead of Markdown.
    #[arg(long)]
    pub json: bool,
    /// Short runs (a smoke test; the numbers are noisier).
    #[arg(long)]
    pub quick: bool,
    /// Only the dense 3D rows: the 1998 layer at N = 2000 / 15 000 / 60 000 and the cooling
    /// box at packing 0.45 at N = 8000 / 60 000 / 10^6 (several minutes; about 0.4 GB at 10^6).
    #[arg(long)]
    pub scale: bool,
}

#[derive(Debug, Args, Clone)]
pub struct PatternsArgs {
    /// Panels, comma-separated (a, b, cd, e, f, g, h; default all).
    #[arg(long = "case", value_name = "X,...")]
    pub cases: Option<String>,
    /// Output directory (a second call with the same directory continues).
    #[arg(long, value_name = "DIR", default_value = "recordings/patterns")]
    pub out: PathBuf,
    /// Cases run at once, one core each (default: the available cores).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Override a key of every case (TOML value): a reduced layer keeps the depth at 6 spheres
    /// per d^2 (`--set n=4000 --set box_width=25.82`); `cycles` shortens the runs.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Checkpoint every N cycles.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub checkpoint_every: u64,
    /// Also record each case (one .rrd per call that runs it, in the case's directory).
    #[arg(long)]
    pub record: bool,
    /// Only write the report, montage, settling figure and manifest from the cases done in DIR
    /// (the merge of a cluster array's tasks).
    #[arg(long, conflicts_with_all = ["cases", "set", "record"])]
    pub report: bool,
}

impl PatternsArgs {
    /// The spec: the cases parsed and named in Fig. 1's order, every override parsed.
    pub fn spec(&self, stop: Arc<AtomicBool>) -> Result<crate::patterns::PatternsSpec, CliError> {
        use crate::config::LayerCase;
        let cases = match &self.cases {
            None => LayerCase::ALL.to_vec(),
            Some(list) => {
                let mut v = Vec::new();
                for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
                    let c = LayerCase::from_name(name).ok_or_else(|| {
                        CliError::Invalid(format!(
                            "--case {name}: not a panel; the panels are a, b, cd, e, f, g, h"
                        ))
                    })?;
                    if !v.contains(&c) {
                        v.push(c);
                    }
                }
                if v.is_empty() {
                    return Err(CliError::Invalid("--case: no panel given".into()));
                }
                v
            }
        };
        if self.checkpoint_every == 0 {
            return Err(CliError::Invalid(
                "--checkpoint-every 0: the cases run for hours; checkpoints are how they resume"
                    .into(),
            ));
        }
        let sets = self
            .set
            .iter()
            .map(|s| parse_set(s))
            .collect::<Result<Vec<_>, _>>()?;
        let jobs = match jobs(self.jobs)? {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        };
        Ok(crate::patterns::PatternsSpec {
            cases,
            sets,
            out: self.out.clone(),
            jobs,
            checkpoint_every: self.checkpoint_every,
            record: self.record,
            stop,
        })
    }
}
