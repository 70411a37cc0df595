//! The `sidewall` binary: parse arguments, run, report, exit code. All work is in the library.

use std::io::{IsTerminal, Write};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Parser;

use sidewall::cli::{resolve_scene, validate_run_length, Cli, Command, RunArgs};
use sidewall::run::{run, RunOptions, Summary};
use sidewall::scene::SCENES;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Scenes => {
            for s in SCENES {
                println!("{:<10} {}", s.name, s.summary);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => run_command(&args),
    }
}

/// Refuse to overwrite an output file unless `--force`, and check its directory exists.
fn check_output(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "{} already exists (use --force to overwrite)",
            path.display()
        );
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        bail!(
            "cannot write {}: directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Write a file atomically: to a temporary name beside it, then rename.
fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
        .context("cannot install the signal handler")?;
    Ok(stop)
}

fn run_command(args: &RunArgs) -> Result<ExitCode> {
    let setup = resolve_scene(&args.scene)?;
    if args.print_config {
        print!("{}", setup.params.to_toml_documented(setup.scene));
        return Ok(ExitCode::SUCCESS);
    }
    validate_run_length(args, &setup)?;
    if let Some(p) = &args.summary {
        check_output(p, args.force)?;
    }
    let opts = RunOptions {
        duration_s: RunOptions::duration_for(&setup.params, args.cycles, args.duration),
        frame_rate: 0.0,
        samples: false,
        progress: !args.quiet && std::io::stderr().is_terminal(),
        stop: stop_flag()?,
    };
    let summary = run(&setup, &opts, &mut [])?;
    report(&summary, args)
}

fn report(summary: &Summary, args: &RunArgs) -> Result<ExitCode> {
    let json = serde_json::to_string_pretty(summary)?;
    match &args.summary {
        Some(p) => {
            write_atomic(p, &(json + "\n"))?;
            let e = &summary.events;
            println!(
                "{}: {:.4} s simulated in {:.2} s: {} collisions ({:.3e}/s): ball-ball {}, sidewall {}, endwall {}, \
                 bottom {}, lid {}; min gap {:.2e} d; ledger error {:.2e}; summary {}",
                summary.scene,
                summary.sim_time_s,
                summary.wall_time_s,
                summary.collisions,
                summary.events_per_second,
                e.ball_ball,
                e.ball_sidewall,
                e.ball_endwall,
                e.ball_bottom,
                e.ball_lid,
                summary.min_gap_d,
                summary.energy_ledger_max_rel_error,
                p.display()
            );
        }
        None => {
            let mut out = std::io::stdout().lock();
            writeln!(out, "{json}")?;
        }
    }
    if let Some(err) = &summary.error {
        eprintln!("error: the run stopped early: {err}");
        return Ok(ExitCode::FAILURE);
    }
    if summary.interrupted {
        eprintln!("interrupted: the summary covers the run up to the interrupt");
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}
