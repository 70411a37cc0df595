//! The `sidewall` binary: parse arguments, run, report, exit code. All work is in the library.

use std::io::{IsTerminal, Write};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Parser;

use std::collections::BTreeMap;

use sidewall::analysis::map::{run_map, MapParams};
use sidewall::analysis::measure::{MeasureOptions, Measurement};
use sidewall::checkpoint::Checkpoint;
use sidewall::cli::{
    resolve_scene, validate_output, validate_run_length, BenchArgs, Cli, Command, InspectArgs,
    LogEvents, OutputArgs, ResumeArgs, RunArgs,
};
use sidewall::engine::Simulation;
use sidewall::record::{RecordConfig, Recorder};
use sidewall::run::{run_sim, Observer, RunOptions, Schedule, Summary};
use sidewall::scene::{SceneKind, Setup, SCENES};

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
            let list: String = SCENES
                .iter()
                .map(|s| format!("{:<10} {}\n", s.name, s.summary))
                .collect();
            print_out(&list)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => run_command(&args),
        Command::Resume(args) => resume_command(&args),
        Command::Inspect(args) => inspect_command(&args),
        Command::Sweep(args) => sweep_command(&args),
        Command::Merge(args) => merge_command(&args),
        Command::Reproduce(args) => reproduce_command(&args),
        Command::Bench(args) => bench_command(&args),
        Command::Blueprints { out } => {
            for f in sidewall::record::write_blueprint_files(&out)? {
                println!("wrote {}", f.display());
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn bench_command(args: &BenchArgs) -> Result<ExitCode> {
    let rows = sidewall::bench::bench(args.quick, |r| {
        eprintln!(
            "{:<18} {:<28} {:>10.3e} collisions/s  {:.2} s",
            r.case, r.settings, r.collisions_per_s, r.wall_s
        )
    })?;
    let text = if args.json {
        serde_json::to_string_pretty(&rows)? + "\n"
    } else {
        sidewall::bench::to_markdown(&rows)
    };
    print_out(&text)?;
    Ok(ExitCode::SUCCESS)
}

/// Print to stdout; a closed pipe (`| head`) is not an error.
fn print_out(text: &str) -> Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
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

/// Write a file atomically: to a temporary name beside it, then rename. A target that exists
/// but is not a regular file (`/dev/null`, `/dev/stdout`, a FIFO) is written directly: renaming
/// over it would replace the device or pipe.
fn write_atomic(path: &Path, text: &str) -> Result<()> {
    if path.exists() && !path.is_file() {
        return std::fs::write(path, text)
            .with_context(|| format!("cannot write {}", path.display()));
    }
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
    if setup.kind == SceneKind::Map {
        return map_command(&setup, &args.output);
    }
    validate_run_length(args.cycles, args.duration, &setup)?;
    validate_output(&args.output)?;
    let duration = RunOptions::duration_for(&setup.params, args.cycles, args.duration);
    let sim = Simulation::new(setup.world.clone(), &setup.initial)?;
    execute(&setup, sim, None, None, duration, &args.output)
}

/// The paper's discrete map model: no engine, no recording; a summary with the same measurement
/// fields as an MD run.
fn map_command(setup: &Setup, o: &OutputArgs) -> Result<ExitCode> {
    if let Some(p) = &o.summary {
        check_output(p, o.force)?;
    }
    let p = &setup.params;
    let params = MapParams {
        gamma: p.damping,
        p: p.kick_probability,
        iterations: p.iterations,
        seed: p.seed,
        ..MapParams::default()
    };
    let started = std::time::Instant::now();
    let result = run_map(&params)?;
    let wall = started.elapsed().as_secs_f64();
    let measurement = result.summary()?;
    let summary = serde_json::json!({
        "sidewall_version": env!("CARGO_PKG_VERSION"),
        "scene": "map",
        "seed": p.seed,
        "parameters": { "damping": p.damping, "kick_probability": p.kick_probability, "iterations": p.iterations },
        "wall_time_s": wall,
        "iterations_per_second": p.iterations as f64 / wall,
        "measurement": measurement,
    });
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    match &o.summary {
        Some(path) => {
            write_atomic(path, &json)?;
            println!(
                "map: {} iterations in {wall:.2} s; sigma = {:.5}, P(0) sigma = {:.4}, kurtosis = {:.4}; summary {}",
                p.iterations,
                measurement.sigma_x,
                measurement.p0_sigma,
                measurement.kurtosis,
                path.display()
            );
        }
        None => print_out(&json)?,
    }
    Ok(ExitCode::SUCCESS)
}

fn resume_command(args: &ResumeArgs) -> Result<ExitCode> {
    let path = &args.checkpoint_file;
    let cp = Checkpoint::read(path)?;
    validate_output(&args.output)?;
    let frame_rate = cp.frame_rate;
    let observers = cp.observers.clone();
    let default_end = cp.duration_s;
    let (setup, sim, mut schedule) = cp.resume(path, &mut [])?;
    validate_run_length(args.cycles, args.duration, &setup)?;
    let duration = match (args.duration, args.cycles) {
        (Some(d), _) => d,
        (None, Some(c)) => c as f64 / setup.params.frequency,
        (None, None) => default_end,
    };
    let now_s = sim.time().absolute(setup.world.period) * setup.units.time;
    if duration <= now_s {
        bail!("{}: the checkpoint is at t = {now_s} s, already at or past the requested end {duration} s", path.display());
    }
    if args.output.frame_rate != frame_rate {
        let step = 1.0 / args.output.frame_rate / setup.units.time;
        schedule.next_frame =
            Schedule::starting_at(sim.time(), setup.world.period, step, setup.params.phases)
                .next_frame;
    }
    execute(
        &setup,
        sim,
        Some(schedule),
        Some(&observers),
        duration,
        &args.output,
    )
}

fn inspect_command(args: &InspectArgs) -> Result<ExitCode> {
    let report = sidewall::record::inspect(&args.file)?;
    if let Some(csv) = &args.events {
        check_output(csv, args.force)?;
        let rows = sidewall::record::export_events_csv(&args.file, csv)?;
        eprintln!("wrote {rows} collisions to {}", csv.display());
    }
    let mut text = String::new();
    if args.json {
        text = serde_json::to_string_pretty(&report)? + "\n";
    } else {
        use std::fmt::Write as _;
        writeln!(text, "{}", report.path)?;
        match report.time_range_s {
            Some((a, b)) => writeln!(text, "time range: {a} .. {b} s")?,
            None => writeln!(text, "time range: (empty)")?,
        }
        writeln!(text, "frames: {}", report.frames)?;
        writeln!(text, "collisions: {}", report.total_events)?;
        for (kind, n) in &report.events {
            writeln!(text, "  {kind:<14} {n}")?;
        }
        writeln!(text, "entities:")?;
        for e in &report.entities {
            writeln!(text, "  {e}")?;
        }
        if let Some(why) = &report.truncated {
            writeln!(text, "truncated: {why}")?;
        }
    }
    print_out(&text)?;
    Ok(ExitCode::SUCCESS)
}

/// Run (or continue) a simulation with the requested outputs: recording, checkpoints, summary.
fn execute(
    setup: &Setup,
    mut sim: Simulation,
    schedule: Option<Schedule>,
    restore: Option<&BTreeMap<String, toml::Value>>,
    duration_s: f64,
    o: &OutputArgs,
) -> Result<ExitCode> {
    let stem = format!("{}-seed{}", setup.scene, setup.params.seed);
    let default_dir = Path::new("recordings");
    let recording = if o.no_record {
        None
    } else {
        Some(
            o.out
                .clone()
                .unwrap_or_else(|| default_dir.join(format!("{stem}.rrd"))),
        )
    };
    let checkpoint_path = (o.checkpoint_every > 0).then(|| {
        o.checkpoint
            .clone()
            .unwrap_or_else(|| default_dir.join(format!("{stem}.ckpt.toml")))
    });
    let uses_default_dir =
        (o.out.is_none() && !o.no_record) || (o.checkpoint.is_none() && o.checkpoint_every > 0);
    if uses_default_dir && !default_dir.exists() {
        std::fs::create_dir_all(default_dir).context("cannot create recordings/")?;
    }
    for p in [
        o.summary.as_ref(),
        recording.as_ref(),
        checkpoint_path.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        check_output(p, o.force)?;
    }
    let stop = stop_flag()?;
    let mut recorder = match (&recording, &o.connect) {
        (None, None) => None,
        (out, connect) => Some(Recorder::start(
            setup,
            &RecordConfig {
                out: out.clone(),
                connect: connect.clone(),
                frame_rate: o.frame_rate,
                log_events: o.log_events == LogEvents::All,
                ..RecordConfig::default()
            },
        )?),
    };
    // The band measurement of the paper, for the monolayer.
    let mut measurement = if setup.kind == SceneKind::Monolayer {
        let total = (duration_s * setup.params.frequency).round() as u64;
        Some(Measurement::new(
            setup,
            &MeasureOptions::for_run(setup, total, 20),
        )?)
    } else {
        None
    };
    let opts = RunOptions {
        duration_s,
        frame_rate: if recorder.is_some() {
            o.frame_rate
        } else {
            0.0
        },
        samples: measurement.is_some(),
        progress: !o.quiet && std::io::stderr().is_terminal(),
        stop,
        checkpoint_every: o.checkpoint_every,
    };
    let mut observers: Vec<&mut dyn Observer> = Vec::new();
    if let Some(r) = recorder.as_mut() {
        observers.push(r);
    }
    if let Some(m) = measurement.as_mut() {
        observers.push(m);
    }
    if let Some(states) = restore {
        for ob in observers.iter_mut() {
            if let Some((name, _)) = ob.save() {
                if let Some(state) = states.get(&name) {
                    ob.load(&name, state)
                        .map_err(|e| anyhow::anyhow!("cannot restore {name}: {e}"))?;
                }
            }
        }
    }
    let mut write_checkpoint = |sim: &Simulation, sched: &Schedule, obs: &[&mut dyn Observer]| {
        let Some(path) = &checkpoint_path else {
            return Ok(());
        };
        Checkpoint::capture(
            setup,
            sim,
            sched,
            obs,
            duration_s,
            opts.frame_rate,
            opts.samples,
        )
        .write(path)
        .map_err(|e| e.to_string())
    };
    let mut summary = run_sim(
        setup,
        &mut sim,
        schedule,
        &opts,
        &mut observers,
        Some(&mut write_checkpoint),
    );
    drop(observers);
    if let Some(m) = measurement {
        // Too few samples (a short run, or one still in its warm-up) is not an error of the run.
        summary.measurement = match m.into_result().summary() {
            Ok(s) => Some(serde_json::to_value(s)?),
            Err(e) => Some(serde_json::json!({ "unavailable": e.to_string() })),
        };
    }
    let recorded = recorder.map(|r| r.finish(&summary));
    if let Some(Ok(stats)) = &recorded {
        summary.live_stream = stats.live.clone();
    }
    let code = report(&summary, o.summary.as_deref())?;
    // Streaming only, and the stream failed: nothing the run was asked to keep was kept.
    let live_only_failed =
        recording.is_none() && summary.live_stream.as_ref().is_some_and(|l| !l.delivered);
    match recorded {
        Some(Err(e)) => {
            eprintln!("error: {e}");
            Ok(ExitCode::FAILURE)
        }
        Some(Ok(stats)) => {
            if let Some(p) = &recording {
                eprintln!(
                    "recording {}: {} frames, {} collisions, {:.1} MB",
                    p.display(),
                    stats.frames_logged,
                    stats.events_logged,
                    stats.bytes as f64 / 1e6
                );
            }
            if live_only_failed && code == ExitCode::SUCCESS {
                return Ok(ExitCode::FAILURE);
            }
            Ok(code)
        }
        None => Ok(code),
    }
}

fn report(summary: &Summary, summary_path: Option<&Path>) -> Result<ExitCode> {
    let json = serde_json::to_string_pretty(summary)?;
    match summary_path {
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
        None => print_out(&(json + "\n"))?,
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

fn sweep_command(args: &sidewall::cli::SweepArgs) -> Result<ExitCode> {
    use sidewall::sweep::{self, ExecOptions, Shard, SweepSpec, Vary};
    let mut spec = SweepSpec::new(&args.scene);
    for v in &args.vary {
        spec.vary.push(Vary::parse(v)?);
    }
    for s in &args.set {
        spec.set.push(sidewall::config::parse_set(s)?);
    }
    spec.seeds = match (&args.seeds, args.seed) {
        (Some(list), _) => sweep::parse_seeds(list)?,
        (None, Some(s)) => vec![s],
        (None, None) => Vec::new(),
    };
    spec.cycles = args.cycles;
    spec.duration = args.duration;
    spec.blocks = args.blocks;
    if args.jobs == Some(0) {
        bail!("--jobs 0: must be at least 1");
    }
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    // Validate every run before creating anything.
    sweep::plan(&spec)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let base = Path::new("sweeps").join(&args.scene);
        match shard {
            Some(s) => base.join(format!("shard-{}-of-{}", s.index, s.count)),
            None => base,
        }
    });
    sweep::prepare_dir(&out, args.force)?;
    let exec = ExecOptions {
        jobs: args.jobs.unwrap_or(0),
        shard,
        stop: stop_flag()?,
    };
    let quiet = args.quiet;
    let progress = move |m: &str| {
        if !quiet {
            eprintln!("{m}");
        }
    };
    let outcome = sweep::run_sweep(&spec, &out, &exec, &progress)?;
    print_out(&outcome.table.to_text())?;
    eprintln!(
        "{} runs in {:.1} s; table {} and {}",
        outcome.records.len(),
        outcome.wall_time_s,
        out.join("table.csv").display(),
        out.join("table.json").display()
    );
    if outcome.interrupted {
        eprintln!(
            "interrupted: {} run(s) finished and are in the table; {} did not finish",
            outcome.records.len(),
            outcome.not_finished
        );
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}

fn merge_command(args: &sidewall::cli::MergeArgs) -> Result<ExitCode> {
    use sidewall::sweep;
    if args.dirs.iter().any(|d| d == &args.out) {
        bail!(
            "--out {}: must not be one of the input directories",
            args.out.display()
        );
    }
    sweep::prepare_dir(&args.out, args.force)?;
    let outcome = sweep::merge_dirs(&args.dirs, &args.out)?;
    print_out(&outcome.table.to_text())?;
    eprintln!(
        "merged {} of {} runs into {}",
        outcome.records.len(),
        outcome.manifest.runs_total,
        args.out.display()
    );
    if !outcome.table.missing.is_empty() {
        let list: Vec<String> = outcome
            .table
            .missing
            .iter()
            .map(|i| i.to_string())
            .collect();
        eprintln!("missing runs (not in any input): {}", list.join(", "));
    }
    Ok(ExitCode::SUCCESS)
}

fn reproduce_command(args: &sidewall::cli::ReproduceArgs) -> Result<ExitCode> {
    use sidewall::reproduce::{self, ReproduceOptions};
    if args.jobs == Some(0) {
        bail!("--jobs 0: must be at least 1");
    }
    let opts = ReproduceOptions {
        quick: args.quick,
        out: args.out.clone(),
        jobs: args.jobs.unwrap_or(0),
        force: args.force,
        stop: stop_flag()?,
    };
    let progress = |m: &str| eprintln!("{m}");
    let outcome = reproduce::reproduce(&opts, &progress)?;
    print_out(&outcome.report_table)?;
    eprintln!(
        "reproduce{}: wall time {:.1} s; results in {}",
        if args.quick { " --quick" } else { "" },
        outcome.wall_time_s,
        args.out.display()
    );
    if outcome.interrupted {
        eprintln!("interrupted: the results cover the runs that finished");
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}
