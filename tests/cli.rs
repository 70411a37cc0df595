//! The command line: bad input is refused with one clear line naming the problem, non-zero exit,
//! no panic and no output file; good input works and writes what was asked.

use std::path::PathBuf;
use std::process::{Command, Output};

/// The binary, run in a scratch directory (default outputs go to its `recordings/`).
fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sidewall"));
    c.current_dir(tmp(""));
    c
}

/// The command succeeded; if not, fail with what it printed on stderr.
fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The command `what` failed without a panic and without output, with exactly one line on
/// stderr that says `needle`.
fn assert_refused(what: &str, out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{what} succeeded");
    assert!(!stderr.contains("panicked"), "{what} panicked: {stderr}");
    assert!(
        stderr.contains(needle),
        "{what}: stderr does not say `{needle}`: {stderr}"
    );
    let lines: Vec<_> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: expected one line, got: {stderr}");
    assert!(stdout.is_empty(), "{what}: printed output: {stdout}");
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sidewall-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// (arguments, text the error line must contain)
fn bad_inputs() -> Vec<(Vec<String>, &'static str)> {
    let malformed = tmp("malformed.toml");
    std::fs::write(&malformed, "mu_wall = = 0.1\n").unwrap();
    let unknown_in_file = tmp("unknown.toml");
    std::fs::write(&unknown_in_file, "mu_wal = 0.1\n").unwrap();
    let existing = tmp("existing.json");
    std::fs::write(&existing, "{}").unwrap();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let with = |v: &[&str], p: &PathBuf| {
        let mut a = s(v);
        a.push(p.display().to_string());
        a
    };
    vec![
        (s(&["run", "nosuch"]), "unknown scene `nosuch`"),
        (
            s(&["run", "monolayer", "--set", "foo=1"]),
            "unknown key `foo`",
        ),
        (
            s(&["run", "monolayer", "--set", "mu_wal=0.1"]),
            "did you mean `mu_wall`",
        ),
        (s(&["run", "monolayer", "--set", "n=abc"]), "`n`"),
        (s(&["run", "monolayer", "--set", "n=-5"]), "`n`"),
        (s(&["run", "monolayer", "--set", "n=0"]), "`n`"),
        (
            s(&["run", "monolayer", "--set", "n=50000000"]),
            "`n` = 50000000: must be in [1, 10000000]",
        ),
        (
            s(&[
                "run",
                "monolayer",
                "--cycles",
                "2",
                "--set",
                "phases=4000000000",
            ]),
            "`phases` = 4000000000: must be in [1, 1000]",
        ),
        (
            s(&["run", "monolayer", "--set", "restitution=nan"]),
            "`restitution`",
        ),
        (
            s(&["run", "monolayer", "--set", "diameter=inf"]),
            "`diameter`",
        ),
        (
            s(&["run", "monolayer", "--set", "diameter=-1"]),
            "`diameter`",
        ),
        (
            s(&["run", "monolayer", "--set", "restitution=1.5"]),
            "`restitution`",
        ),
        (
            s(&["run", "monolayer", "--set", "restitution=0"]),
            "`restitution`",
        ),
        (s(&["run", "monolayer", "--set", "beta0=2"]), "`beta0`"),
        (s(&["run", "monolayer", "--set", "beta0=-1.5"]), "`beta0`"),
        (
            s(&["run", "monolayer", "--set", "mu_wall=-0.1"]),
            "`mu_wall`",
        ),
        (s(&["run", "monolayer", "--set", "mu_ball=-1"]), "`mu_ball`"),
        (
            s(&["run", "monolayer", "--set", "box_gap=0.9"]),
            "`box_gap`",
        ),
        (s(&["run", "monolayer", "--set", "n=100000"]), "`n`"),
        (
            s(&[
                "run",
                "single",
                "--set",
                "initial_position=[0.0384,0.0001,0.016]",
            ]),
            "`initial_position`",
        ),
        (s(&["run", "single", "--set", "n=2"]), "`n`"),
        (s(&["run", "monolayer", "--set", "gamma=-1"]), "`gamma`"),
        (
            s(&["run", "monolayer", "--set", "frequency=0"]),
            "`frequency`",
        ),
        (
            s(&["run", "monolayer", "--set", "frequency=-50"]),
            "`frequency`",
        ),
        (s(&["run", "monolayer", "--cycles", "0"]), "cycles"),
        (s(&["run", "monolayer", "--duration", "-1"]), "duration"),
        (s(&["run", "monolayer", "--set", "tc=-1e-4"]), "`tc`"),
        (
            s(&["run", "monolayer", "--set", "gravity=-9.81"]),
            "`gravity`",
        ),
        (
            s(&["run", "monolayer", "--set", "tilt_deg=90"]),
            "`tilt_deg`",
        ),
        (
            s(&["run", "monolayer", "--set", "restitution_law=fast"]),
            "`restitution_law`",
        ),
        (s(&["run", "monolayer", "--set", "phases=0"]), "`phases`"),
        (
            s(&[
                "run",
                "monolayer",
                "--set",
                "band_lo=12",
                "--set",
                "band_hi=11",
            ]),
            "`band_lo`",
        ),
        (
            s(&["run", "monolayer", "--set", "restitution"]),
            "expected KEY=VALUE",
        ),
        (s(&["run", "cooling", "--cycles", "10"]), "not driven"),
        (
            s(&["run", "cooling", "--set", "restitution_law=velocity"]),
            "`restitution_law`",
        ),
        (
            with(&["run", "monolayer", "--config"], &malformed),
            "not valid TOML",
        ),
        (
            with(&["run", "monolayer", "--config"], &unknown_in_file),
            "unknown key `mu_wal`",
        ),
        (
            with(&["run", "monolayer", "--config"], &tmp("missing.toml")),
            "cannot read scene file",
        ),
        (
            s(&["run", "monolayer", "--set", "compat=bizon"]),
            "`compat`",
        ),
        (
            s(&[
                "run",
                "monolayer",
                "--set",
                "tc_walls=always",
                "--set",
                "tc_scope=pairs",
            ]),
            "`tc_walls`",
        ),
        (
            s(&["run", "monolayer", "--set", "frame_interval=0"]),
            "`frame_interval`",
        ),
        (
            s(&["run", "monolayer", "--set", "frame_interval=0.5"]),
            "at most one drive period",
        ),
        (
            s(&["run", "monolayer", "--set", "velocity_estimator=camera"]),
            "`velocity_estimator`",
        ),
        (
            s(&[
                "run",
                "monolayer",
                "--cycles",
                "1",
                "--summary",
                "/nonexistent-dir/x.json",
            ]),
            "does not exist",
        ),
        (
            with(
                &["run", "monolayer", "--cycles", "1", "--summary"],
                &existing,
            ),
            "already exists",
        ),
    ]
}

#[test]
fn bad_input_is_refused_clearly() {
    let cases = bad_inputs();
    assert!(cases.len() >= 25);
    for (args, needle) in cases {
        let out = bin().args(&args).output().unwrap();
        assert_refused(&format!("{args:?}"), &out, needle);
    }
    // Nothing was written for the refused runs.
    assert_eq!(std::fs::read_to_string(tmp("existing.json")).unwrap(), "{}");
}

/// A damaged checkpoint is refused by `resume` in one line naming the file and the fault
/// (before, an event naming particle 7000000 of 130 panicked, and a NaN position ran until the
/// escape check stopped it).
#[test]
fn damaged_checkpoints_are_refused_in_one_line() {
    let good = tmp("damage-good.toml");
    let out = bin()
        .args([
            "run",
            "monolayer",
            "--cycles",
            "2",
            "--quiet",
            "--no-record",
            "--force",
        ])
        .args(["--checkpoint-every", "1", "--checkpoint"])
        .arg(&good)
        .output()
        .unwrap();
    assert_ok(&out);
    let packed = std::fs::read_to_string(&good).unwrap();
    // The engine's state written out, as format 2 holds it (still read), so that single values
    // can be edited in the text.
    let mut table: toml::Table = toml::from_str(&packed).unwrap();
    let engine = sidewall::checkpoint::Checkpoint::read(&good)
        .unwrap()
        .engine;
    table.insert("engine".into(), toml::Value::try_from(&engine).unwrap());
    table.insert("format".into(), "sidewall-checkpoint/2".into());
    let text = toml::to_string(&table).unwrap();
    // The packed state replaced by `value`.
    let repack = |value: &str| -> String {
        let mut t: toml::Table = toml::from_str(&packed).unwrap();
        t.insert("engine".into(), value.into());
        toml::to_string(&t).unwrap()
    };
    let engine_text = packed_engine(&packed);
    // The first line after `after` that starts with `prefix`, replaced by `line`.
    let edit = |after: &str, prefix: &str, line: &str| -> String {
        let from = text.find(after).expect("the section") + after.len();
        let at = from
            + text[from..]
                .find(&format!("\n{prefix}"))
                .expect("the field")
            + 1;
        let end = at + text[at..].find('\n').unwrap();
        format!("{}{line}{}", &text[..at], &text[end..])
    };
    let cases = [
        (
            "event",
            edit("[[engine.events]]", "i = ", "i = 7000000"),
            "names particle 7000000; there are 130",
        ),
        (
            "nan",
            edit("[[engine.state.particles]]", "r = ", "r = [nan, 0.5, 0.5]"),
            "particle 0 has a non-finite position",
        ),
        (
            "partner",
            edit("Pair", "j = ", "j = 4000"),
            "names partner 4000",
        ),
        ("garbled", repack("not*base64"), "packed value: not base64"),
        (
            "truncated",
            repack(&engine_text[..engine_text.len() / 2 / 4 * 4]),
            "packed value:",
        ),
    ];
    for (name, damaged, needle) in cases {
        let path = tmp(&format!("damage-{name}.toml"));
        std::fs::write(&path, damaged).unwrap();
        let out = bin()
            .args(["resume", "--quiet", "--no-record"])
            .arg(&path)
            .output()
            .unwrap();
        assert_refused(name, &out, needle);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {stderr}");
        assert!(
            stderr.contains(&path.display().to_string()),
            "{name}: {stderr}"
        );
    }
    // The undamaged file resumes.
    let out = bin()
        .args(["resume", "--quiet", "--no-record", "--cycles", "3"])
        .arg(&good)
        .output()
        .unwrap();
    assert_ok(&out);
}

/// The packed engine state of a checkpoint's text.
fn packed_engine(text: &str) -> String {
    let t: toml::Table = toml::from_str(text).unwrap();
    t["engine"]
        .as_str()
        .expect("a packed engine state")
        .to_string()
}

#[test]
fn good_runs_write_their_summary() {
    let out_path = tmp("single.json");
    let _ = std::fs::remove_file(&out_path);
    let out = bin()
        .args([
            "run",
            "single",
            "--cycles",
            "20",
            "--quiet",
            "--force",
            "--summary",
        ])
        .arg(&out_path)
        .output()
        .unwrap();
    assert_ok(&out);
    // The default recording went to recordings/ under the working directory, and inspect reads
    // the same counts back.
    let rec = tmp("recordings/single-seed1.rrd");
    let insp = bin()
        .args(["inspect", "--json"])
        .arg(&rec)
        .output()
        .unwrap();
    assert_ok(&insp);
    let r: serde_json::Value = serde_json::from_slice(&insp.stdout).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    assert_eq!(v["scene"], "single");
    assert_eq!(v["parameters"]["mu_wall"], 0.4);
    assert!(v["final_state"]["position"].is_array());
    assert!(v["events"]["ball_sidewall"].as_u64().unwrap() > 0);
    for kind in [
        "ball_ball",
        "ball_sidewall",
        "ball_endwall",
        "ball_bottom",
        "ball_lid",
    ] {
        assert_eq!(r["events"][kind], v["events"][kind], "{kind}");
    }
    assert_eq!(
        r["frames"], 401,
        "20 cycles at 1000 frames per second, plus the frame at t = 0"
    );
    // --print-config round-trips through --config.
    let printed = bin()
        .args(["run", "monolayer", "--print-config", "--set", "mu_wall=0.2"])
        .output()
        .unwrap();
    let cfg = tmp("printed.toml");
    std::fs::write(&cfg, &printed.stdout).unwrap();
    let again = bin()
        .args(["run", "monolayer", "--print-config", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert_eq!(printed.stdout, again.stdout);
    assert!(String::from_utf8_lossy(&printed.stdout).contains("mu_wall = 0.2"));
    let scenes = bin().arg("scenes").output().unwrap();
    for name in ["monolayer", "single", "plate", "cooling"] {
        assert!(String::from_utf8_lossy(&scenes.stdout).contains(name));
    }
}

/// The 1998 code's model from the command line: `compat` sets its keys, and with its wall TC
/// every side-wall, end-wall and lid collision is one that TC made elastic.
#[test]
fn the_bizon1998_model_runs_from_the_command_line() {
    let out_path = tmp("bizon.json");
    let out = bin()
        .args([
            "run",
            "monolayer",
            "--set",
            "compat=bizon1998",
            "--set",
            "mu_wall=0.075",
            "--cycles",
            "150",
            "--no-record",
            "--quiet",
            "--force",
            "--summary",
        ])
        .arg(&out_path)
        .output()
        .unwrap();
    assert_ok(&out);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    let p = &v["parameters"];
    assert_eq!(p["compat"], "bizon1998");
    assert_eq!(p["mu_wall"], 0.075);
    assert_eq!(p["tc_walls"], "always");
    assert_eq!(p["sidewall_spin"], "reversed");
    let e = &v["events"];
    let n = |k: &str| e[k].as_u64().unwrap();
    assert!(n("ball_sidewall") > 1000);
    assert!(
        n("tc_elastic") >= n("ball_sidewall") + n("ball_endwall") + n("ball_lid"),
        "{e}"
    );
    assert!(v["energy_ledger_max_rel_error"].as_f64().unwrap() < 1e-9);
    assert!(v["measurement"]["phase_variation"]["sigma_x"]
        .as_f64()
        .is_some());
}

/// SIGINT during a run: exit 130, the summary says interrupted, the recording and a checkpoint
/// are complete up to the interrupt, and `inspect` counts what the summary counts.
#[test]
fn interrupt_flushes_summary_recording_and_checkpoint() {
    let dir = tmp("interrupt");
    std::fs::create_dir_all(&dir).unwrap();
    let (summary, rec, ckpt) = (dir.join("s.json"), dir.join("r.rrd"), dir.join("c.toml"));
    for p in [&summary, &rec, &ckpt] {
        let _ = std::fs::remove_file(p);
    }
    let child = bin()
        .args([
            "run",
            "monolayer",
            "--cycles",
            "1000000",
            "--quiet",
            "--checkpoint-every",
            "1000",
            "--summary",
        ])
        .arg(&summary)
        .arg("--out")
        .arg(&rec)
        .arg("--checkpoint")
        .arg(&ckpt)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["interrupted"], true);
    let insp = bin()
        .args(["inspect", "--json"])
        .arg(&rec)
        .output()
        .unwrap();
    assert_ok(&insp);
    let r: serde_json::Value = serde_json::from_slice(&insp.stdout).unwrap();
    for kind in [
        "ball_ball",
        "ball_sidewall",
        "ball_endwall",
        "ball_bottom",
        "ball_lid",
    ] {
        assert_eq!(r["events"][kind], s["events"][kind], "{kind}");
    }
    // The checkpoint continues the run.
    let resumed = bin()
        .args(["resume", "--quiet", "--no-record", "--duration"])
        .arg((s["sim_time_s"].as_f64().unwrap() + 0.2).to_string())
        .arg(&ckpt)
        .output()
        .unwrap();
    assert_ok(&resumed);
    let r: serde_json::Value = serde_json::from_slice(&resumed.stdout).unwrap();
    assert!(r["events"]["ball_ball"].as_u64() > s["events"]["ball_ball"].as_u64());
}

/// A run resumed to a later end than the one it was started for: its measurement goes on in
/// blocks of the length the checkpointed blocks have, so everything that does not depend on
/// the blocking (band counts and rates, sigma_x) equals that of one run to the new end. (Before,
/// the block length was set again from the new end, and the new cycles fell into the old
/// blocks: the rates per band particle came out several times too small.)
#[test]
fn resume_to_a_later_end_keeps_the_measurement() {
    let dir = tmp("resume-later");
    std::fs::create_dir_all(&dir).unwrap();
    let ckpt = dir.join("c.toml");
    let run = |cycles: &str, extra: &[&str]| {
        let out = bin()
            .args(["run", "monolayer", "--quiet", "--no-record", "--force"])
            .args(["--set", "warmup_cycles=10", "--cycles", cycles])
            .args(extra)
            .output()
            .unwrap();
        assert_ok(&out);
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let straight = run("120", &[]);
    let ck = ckpt.to_str().unwrap();
    run("60", &["--checkpoint-every", "60", "--checkpoint", ck]);
    let out = bin()
        .args(["resume", "--quiet", "--no-record", "--cycles", "120"])
        .arg(&ckpt)
        .output()
        .unwrap();
    assert_ok(&out);
    let resumed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(resumed["collisions"], straight["collisions"]);
    let (m, n) = (&resumed["measurement"], &straight["measurement"]);
    for key in [
        "sigma_x",
        "wall_ball_ratio",
        "band.collisions",
        "band.mean_count",
    ] {
        let get = |v: &serde_json::Value| key.split('.').fold(v.clone(), |v, k| v[k].clone());
        assert!(!get(n).is_null(), "{key} missing");
        assert_eq!(get(m), get(n), "{key}");
    }
    // Rates divide by the time covered, a sum over blocks of different lengths in the two
    // runs: equal to round-off.
    let close = |a: &serde_json::Value, b: &serde_json::Value| {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    };
    for kind in ["ball_ball", "ball_sidewall", "ball_bottom"] {
        let (a, b) = (&m["collision_rates"][kind], &n["collision_rates"][kind]);
        assert!(close(a, b), "{kind} rate {a} vs {b}");
    }
    for rate in [
        "sidewall_rate_per_band_particle",
        "ball_ball_rate_per_band_particle",
    ] {
        let (a, b) = (&m["band"][rate], &n["band"][rate]);
        assert!(close(a, b), "{rate} {a} vs {b}");
    }
}

/// A truncated or corrupt recording given to `inspect`: a clear error or a partial read, never a
/// panic.
#[test]
fn inspect_refuses_corrupt_recordings_clearly() {
    let garbage = tmp("garbage.rrd");
    std::fs::write(&garbage, b"this is not a rerun recording at all").unwrap();
    let out = bin().arg("inspect").arg(&garbage).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains("garbage.rrd"),
        "the error names the file: {stderr}"
    );
    let missing = bin()
        .arg("inspect")
        .arg(tmp("missing.rrd"))
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("missing.rrd"));
    // Truncated: a real recording cut in half.
    let rec = tmp("whole.rrd");
    let made = bin()
        .args([
            "run",
            "single",
            "--cycles",
            "10",
            "--quiet",
            "--force",
            "--summary",
        ])
        .arg(tmp("whole.json"))
        .arg("--out")
        .arg(&rec)
        .output()
        .unwrap();
    assert_ok(&made);
    let bytes = std::fs::read(&rec).unwrap();
    let cut = tmp("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = bin().arg("inspect").arg(&cut).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    if !out.status.success() {
        assert!(stderr.contains("cut.rrd"), "{stderr}");
    }
}

/// SIGTERM stops a run as cleanly as SIGINT.
#[test]
fn summary_to_a_device_is_written_not_replaced() {
    // Renaming a temporary file over /dev/null would replace the device node.
    let out = bin()
        .args([
            "run",
            "single",
            "--cycles",
            "2",
            "--quiet",
            "--no-record",
            "--force",
            "--summary",
            "/dev/null",
        ])
        .output()
        .unwrap();
    assert_ok(&out);
    let meta = std::fs::metadata("/dev/null").unwrap();
    assert!(!meta.is_file(), "/dev/null was replaced by a regular file");
}

#[test]
fn sigterm_flushes_the_summary() {
    let summary = tmp("term.json");
    let _ = std::fs::remove_file(&summary);
    let child = bin()
        .args([
            "run",
            "monolayer",
            "--cycles",
            "1000000",
            "--quiet",
            "--no-record",
            "--summary",
        ])
        .arg(&summary)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(800));
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["interrupted"], true);
}

/// Same seed, same build: the recordings hold the same content (the files differ only in the
/// recording id and wall-clock metadata Rerun writes).
#[test]
fn recordings_are_deterministic() {
    let mut reports = Vec::new();
    let mut csvs = Vec::new();
    for k in 0..2 {
        let rec = tmp(&format!("det{k}.rrd"));
        let csv = tmp(&format!("det{k}.csv"));
        let made = bin()
            .args([
                "run",
                "monolayer",
                "--cycles",
                "20",
                "--quiet",
                "--force",
                "--summary",
            ])
            .arg(tmp(&format!("det{k}.json")))
            .arg("--out")
            .arg(&rec)
            .output()
            .unwrap();
        assert_ok(&made);
        let out = bin()
            .args(["inspect", "--json", "--force", "--events"])
            .arg(&csv)
            .arg(&rec)
            .output()
            .unwrap();
        assert_ok(&out);
        let mut r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        r["path"] = serde_json::Value::Null;
        reports.push(r);
        csvs.push(std::fs::read(&csv).unwrap());
    }
    assert_eq!(reports[0], reports[1]);
    assert!(csvs[0].len() > 1000);
    assert_eq!(csvs[0], csvs[1], "event streams differ");
}

/// `bench --quick --json` prints a row per scene and knob with its error measures.
#[test]
fn bench_prints_the_speed_against_error_table() {
    let out = bin().args(["bench", "--quick", "--json"]).output().unwrap();
    assert_ok(&out);
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    for case in ["monolayer", "single", "plate", "cooling", "map"] {
        assert!(rows.iter().any(|r| r["case"] == case), "no row for {case}");
    }
    for r in rows.iter().filter(|r| r["case"] == "monolayer") {
        assert!(r["collisions"].as_u64().unwrap() > 0);
        assert!(r["ledger_rel_error"].as_f64().unwrap() < 1e-8);
        let residual = r["plate_residual_d"].as_f64().unwrap();
        assert!((0.0..1e-6).contains(&residual), "plate residual {residual}");
    }
    // The knob rows say whether they are on the speed-against-error frontier (which ones is
    // the unit test of `mark_frontier`).
    let knobs: Vec<_> = rows.iter().filter(|r| r["case"] == "monolayer").collect();
    assert!(knobs.iter().all(|r| r["frontier"].is_boolean()));
    // --quick runs each knob once.
    assert!(knobs.iter().all(|r| r["rounds"] == 1));
    // The recording row and the scaling rows carry their cost ratios; the first scaling row
    // is the reference.
    let ratio = |case: &str| {
        let row = rows.iter().find(|r| r["case"] == case);
        row.unwrap_or_else(|| panic!("no row {case}"))["cost_ratio"]
            .as_f64()
            .unwrap()
    };
    assert!(ratio("monolayer, recording") > 0.0);
    assert_eq!(ratio("monolayer N=130"), 1.0);
    for n in [1300, 10000, 60000] {
        assert!(ratio(&format!("monolayer N={n}")) > 0.0);
    }
}
