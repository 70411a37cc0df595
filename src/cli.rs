//! Command-line arguments (clap) and their conversion into validated run configurations.
//! Parsing does no I/O; `resolve_scene` reads the scene file and validates everything before
//! anything runs.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::config::{parse_set, read_scene_file, ConfigError};
use crate::scene::{self, Setup};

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
    /// Run a scene and write its summary.
    Run(RunArgs),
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
    /// Write the JSON summary here (otherwise it goes to stdout).
    #[arg(long, value_name = "PATH.json")]
    pub summary: Option<PathBuf>,
    /// Print the resolved configuration (TOML, with units) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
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

/// Check the run-length flags.
pub fn validate_run_length(args: &RunArgs, setup: &Setup) -> Result<(), ConfigError> {
    if let Some(c) = args.cycles {
        if c == 0 {
            return Err(ConfigError::OutOfRange {
                key: "cycles",
                value: "0".into(),
                allowed: "at least 1".into(),
            });
        }
        if setup.params.frequency <= 0.0 {
            return Err(ConfigError::Invalid(format!(
                "--cycles: scene `{}` is not driven (frequency = 0); use --duration SECONDS",
                setup.scene
            )));
        }
    }
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(ConfigError::OutOfRange {
                key: "duration",
                value: d.to_string(),
                allowed: "a finite number > 0 (seconds)".into(),
            });
        }
    }
    Ok(())
}
