//! The `sidewall` binary: parse arguments, run, report, exit code. All work is in the library:
//! [`sidewall::cli`] turns arguments into validated plans, [`sidewall::plan::execute`] runs them.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Parser;

use sidewall::cli::{self, Cli, Command, Job, OutputArgs, RunArgs};
use sidewall::output::{check_output, print_out, write_atomic};
use sidewall::scene::{SceneKind, Setup};
use sidewall::{map, plan, reproduce, sweep};

fn main() -> ExitCode {
    match dispatch(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// One arm per subcommand, each only the CLI's part (paths, printing, exit code) of a call
/// into the library.
fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Scenes => print_out(&sidewall::scene::list())?,
        Command::Run(args) => return run_command(&args),
        Command::Resume(args) => return finish(cli::resume_job(&args, stop_flag()?)?),
        Command::Inspect(args) => {
            let report = sidewall::record::inspect(&args.file)?;
            if let Some(csv) = &args.events {
                check_output(csv, args.force)?;
                let rows = sidewall::record::export_events_csv(&args.file, csv)?;
                eprintln!("wrote {rows} collisions to {}", csv.display());
            }
            print_out(&if args.json {
                serde_json::to_string_pretty(&report)? + "\n"
            } else {
                report.to_text()
            })?;
        }
        Command::Sweep(args) => {
            let job = args.job(stop_flag()?)?;
            sweep::prepare_dir(&job.out, args.force)?;
            let quiet = args.quiet;
            let progress = |m: &str| {
                if !quiet {
                    eprintln!("{m}");
                }
            };
            let outcome = sweep::run_sweep(&job.spec, &job.out, &job.exec, &progress)?;
            print_out(&outcome.table.to_text())?;
            eprintln!("{}", outcome.report(&job.out));
            if outcome.interrupted {
                return Ok(ExitCode::from(130));
            }
        }
        Command::Merge(args) => {
            let outcome = sweep::merge_into(&args.dirs, &args.out, args.force)?;
            print_out(&outcome.table.to_text())?;
            eprintln!("{}", outcome.report(&args.out));
        }
        Command::Reproduce(args) => {
            let opts = reproduce::ReproduceOptions {
                quick: args.quick,
                out: args.out.clone(),
                jobs: cli::jobs(args.jobs)?,
                force: args.force,
                stop: stop_flag()?,
            };
            let outcome = reproduce::reproduce(&opts, &|m: &str| eprintln!("{m}"))?;
            print_out(&outcome.report_table)?;
            let quick = if args.quick { " --quick" } else { "" };
            let (wall, out) = (outcome.wall_time_s, args.out.display());
            eprintln!("reproduce{quick}: wall time {wall:.1} s; results in {out}");
            if outcome.interrupted {
                eprintln!("interrupted: the results cover the runs that finished");
                return Ok(ExitCode::from(130));
            }
        }
        Command::Patterns(args) => {
            if args.report {
                sidewall::patterns::write_report(&args.out)
                    .map_err(anyhow::Error::msg)
                    .with_context(|| format!("writing the report of {}", args.out.display()))?;
                eprintln!(
                    "patterns: report, montage, settling figure and manifest in {}",
                    args.out.display()
                );
                return Ok(ExitCode::SUCCESS);
            }
            let spec = args.spec(stop_flag()?)?;
            let outcome = sidewall::patterns::run(&spec, &|m: &str| eprintln!("{m}"))?;
            eprintln!(
                "patterns: {} done, {} interrupted, {} failed; report in {}",
                outcome.done.len(),
                outcome.interrupted.len(),
                outcome.failed.len(),
                spec.out.join("report.md").display()
            );
            if !outcome.failed.is_empty() {
                return Ok(ExitCode::FAILURE);
            }
            if !outcome.interrupted.is_empty() || spec.stop.load(Ordering::Relaxed) {
                return Ok(ExitCode::from(130));
            }
        }
        Command::Bench(args) => {
            let mut progress = |r: &sidewall::bench::BenchRow| eprintln!("{}", r.progress_line());
            let rows = if args.scale {
                sidewall::bench::bench_at_scale(args.quick, &mut progress)?
            } else {
                sidewall::bench::bench(args.quick, progress)?
            };
            print_out(&if args.json {
                serde_json::to_string_pretty(&rows)? + "\n"
            } else {
                sidewall::bench::to_markdown(&rows)
            })?;
        }
        Command::Blueprints { out } => {
            for f in sidewall::record::write_blueprint_files(&out)? {
                println!("wrote {}", f.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn replacing(files: &[std::path::PathBuf]) {
    for f in files {
        eprintln!("replacing {}", f.display());
    }
}

fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
        .context("cannot install the signal handler")?;
    Ok(stop)
}

fn run_command(args: &RunArgs) -> Result<ExitCode> {
    let setup = cli::resolve_scene(&args.scene)?;
    if args.print_config {
        print!("{}", setup.params.to_toml_documented(setup.scene));
        return Ok(ExitCode::SUCCESS);
    }
    if setup.kind == SceneKind::Map {
        return map_command(&setup, &args.output);
    }
    finish(cli::run_job(args, setup, stop_flag()?)?)
}

/// The paper's discrete map model: no engine, no recording; a summary with the same measurement
/// fields as an MD run.
fn map_command(setup: &Setup, o: &OutputArgs) -> Result<ExitCode> {
    let mut files = cli::Outputs::new(setup, o.force);
    let path = files.summary(o.summary.as_ref().map(Option::as_deref))?;
    replacing(&files.replaced);
    let summary = map::run_scene(&setup.params)?;
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    match &path {
        Some(path) => {
            write_atomic(path, &json)?;
            let m = &summary.measurement;
            println!(
                "map: {} iterations in {:.2} s; sigma = {:.5}, P(0) sigma = {:.4}, kurtosis = {:.4}; summary {}",
                summary.parameters.iterations, summary.wall_time_s, m.sigma_x, m.p0_sigma, m.kurtosis, path.display()
            );
        }
        None => print_out(&json)?,
    }
    Ok(ExitCode::SUCCESS)
}

/// Run a job of `run` or `resume`, write its summary, report, and choose the exit code.
fn finish(job: Job) -> Result<ExitCode> {
    replacing(&job.replaced);
    let run = plan::execute(job.plan, &mut [])?;
    let s = &run.summary;
    let json = serde_json::to_string_pretty(s)? + "\n";
    match &job.summary {
        Some(p) => {
            write_atomic(p, &json)?;
            println!("{}; summary {}", s.report_line(), p.display());
        }
        None => print_out(&json)?,
    }
    let mut code = ExitCode::SUCCESS;
    if let Some(err) = &s.error {
        eprintln!("error: the run stopped early: {err}");
        code = ExitCode::FAILURE;
    } else if s.interrupted {
        eprintln!("interrupted: the summary covers the run up to the interrupt");
        code = ExitCode::from(130);
    }
    match &run.recording {
        Some(Err(e)) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::FAILURE);
        }
        Some(Ok(stats)) => {
            if let Some(p) = &job.recording {
                let mb = stats.bytes as f64 / 1e6;
                let (frames, events) = (stats.frames_logged, stats.events_logged);
                eprintln!(
                    "recording {}: {frames} frames, {events} collisions, {mb:.1} MB",
                    p.display()
                );
            }
        }
        None => {}
    }
    // Streaming only, and the stream failed: nothing the run was asked to keep was kept.
    let live_failed = s.live_stream.as_ref().is_some_and(|l| !l.delivered);
    if job.recording.is_none() && live_failed && code == ExitCode::SUCCESS {
        code = ExitCode::FAILURE;
    }
    Ok(code)
}
