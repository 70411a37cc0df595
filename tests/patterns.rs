//! `sidewall patterns` on reduced layers: the report, montage and manifest of the cases done;
//! a case done before is kept, not run again; a case interrupted and continued ends where an
//! uninterrupted one does.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use sidewall::config::{parse_set, LayerCase};
use sidewall::patterns::{self, CaseDir, PatternsSpec};
use sidewall::trajectory;

fn dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sidewall-patterns-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn spec(out: &std::path::Path, cases: &[LayerCase], cycles: u64) -> PatternsSpec {
    PatternsSpec {
        cases: cases.to_vec(),
        sets: ["n=300", "box_width=7.0710678", &format!("cycles={cycles}")]
            .iter()
            .map(|s| parse_set(s).unwrap())
            .collect(),
        out: out.to_path_buf(),
        jobs: 2,
        checkpoint_every: 1,
        record: false,
        stop: Arc::new(AtomicBool::new(false)),
    }
}

fn quiet(_: &str) {}

#[test]
fn the_report_lists_the_cases_done_and_a_second_call_keeps_them() {
    let out = dir("report");
    let s = spec(&out, &[LayerCase::H, LayerCase::Cd], 9);
    let first = patterns::run(&s, &quiet).unwrap();
    assert_eq!(first.done, vec![LayerCase::H, LayerCase::Cd]);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for row in [
        "| h ours |",
        "| h paper (h) |",
        "| cd paper (c) |",
        "| cd paper (d) |",
    ] {
        assert!(report.contains(row), "{row} missing:\n{report}");
    }
    assert!(report.contains("Not done yet: a (not started)"));
    // Collisions per period over the window, 2 N_bb + N_wall + N_bottom, from the trajectory's
    // counts (h: 8 cycles exported, from cycle 1).
    let t = trajectory::read(&CaseDir::new(&out, LayerCase::H).trajectory()).unwrap();
    let kind = |k: usize| -> i64 { t.collision_counts.iter().skip(k).step_by(3).sum() };
    let per_period = (2 * kind(0) + kind(1) + kind(2)) as f64 / 8.0;
    assert!(kind(0) > 0 && kind(2) > 0);
    let line = format!(
        "- h: {:.3} M over cycles 1 to 9 (per period: ball-ball {:.3} M",
        per_period / 1e6,
        kind(0) as f64 / 8.0 / 1e6
    );
    assert!(report.contains(&line), "{line} missing:\n{report}");
    assert!(report.contains("not compared: the reference is of N = 60000"));
    let png = std::fs::read(out.join("montage.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let png = std::fs::read(out.join("settling.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Settling of cd: 9 cycles, the last 4 exported, so phase 0 of cycles 0-4 before the window;
    // two blocks of half of them each (2 cycles): 1-2 and 3-4.
    let cd: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(CaseDir::new(&out, LayerCase::Cd).summary()).unwrap(),
    )
    .unwrap();
    let history = cd["summary"]["patterns"]["history"].as_array().unwrap();
    let cycles: Vec<u64> = history
        .iter()
        .map(|m| m["cycle"].as_u64().unwrap())
        .collect();
    assert_eq!(cycles, [0, 1, 2, 3, 4]);
    let stat = |key: &str, range: std::ops::Range<usize>| {
        let x: Vec<f64> = history[range]
            .iter()
            .map(|m| m[key].as_f64().unwrap())
            .collect();
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
        format!("{mean:.2} ± {sd:.2}")
    };
    let line = format!(
        "- cd: cycles 1-2 then 3-4: Q2 {} then {}, Q4 {} then {}, Q6 {} then {}, contrast {} then {} d",
        stat("q2", 1..3),
        stat("q2", 3..5),
        stat("q4", 1..3),
        stat("q4", 3..5),
        stat("q6", 1..3),
        stat("q6", 3..5),
        stat("contrast", 1..3),
        stat("contrast", 3..5),
    );
    assert!(report.contains(&line), "{line} missing:\n{report}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let h = &manifest["cases"]["h"];
    assert_eq!(h["trajectory"], "h/trajectory.npz");
    assert_eq!(h["checkpoint"], "h/checkpoint.toml");
    assert_eq!(h["particle_count"], 300);
    // Panel h: 9 cycles run, the last 8 exported.
    assert_eq!(h["settled_cycle"], 1);
    assert_eq!(manifest["cases"]["cd"]["settled_cycle"], 5);
    let keys: Vec<&str> = h.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "box_height",
            "box_width",
            "checkpoint",
            "particle_count",
            "seed",
            "settled_cycle",
            "trajectory"
        ]
    );
    // A second call keeps what is done.
    let before = std::fs::read(CaseDir::new(&out, LayerCase::H).summary()).unwrap();
    let lines = Mutex::new(Vec::new());
    let log = |m: &str| lines.lock().unwrap().push(m.to_string());
    let again = patterns::run(&s, &log).unwrap();
    assert_eq!(again.done.len(), 2);
    assert!(lines
        .lock()
        .unwrap()
        .iter()
        .any(|l| l == "case h: done before, kept"));
    assert_eq!(
        std::fs::read(CaseDir::new(&out, LayerCase::H).summary()).unwrap(),
        before
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_interrupted_case_continues_to_the_same_end() {
    let whole = dir("whole");
    patterns::run(&spec(&whole, &[LayerCase::G], 10), &quiet).unwrap();
    let parts = dir("parts");
    let s = spec(&parts, &[LayerCase::G], 10);
    // Stop the first call once its first checkpoint (at the start, cycle 0 of 10) is on disk.
    let stop = s.stop.clone();
    let ckpt = CaseDir::new(&parts, LayerCase::G).checkpoint();
    let watcher = std::thread::spawn(move || {
        while !ckpt.exists() {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        stop.store(true, Ordering::Relaxed);
    });
    let first = patterns::run(&s, &quiet).unwrap();
    watcher.join().unwrap();
    assert_eq!(first.interrupted, vec![LayerCase::G]);
    // The report says how far it is: stopped before the end of its 10 cycles.
    let report = std::fs::read_to_string(parts.join("report.md")).unwrap();
    let at = report
        .split_once("g (in progress, cycle ")
        .and_then(|(_, rest)| rest.split_once(" of 10: "))
        .and_then(|(k, _)| k.parse::<u64>().ok());
    assert!(at.is_some_and(|k| k < 10), "{report}");
    // The same checkpoint as one written before checkpoints kept the CPU time.
    let old = dir("parts-old");
    std::fs::create_dir_all(CaseDir::new(&old, LayerCase::G).0).unwrap();
    let ckpt = CaseDir::new(&parts, LayerCase::G).checkpoint();
    let mut table: toml::Table = std::fs::read_to_string(&ckpt).unwrap().parse().unwrap();
    let observers = table["observers"].as_table_mut().unwrap();
    assert!(observers.remove("patterns_cpu_time").is_some());
    std::fs::write(
        CaseDir::new(&old, LayerCase::G).checkpoint(),
        toml::to_string(&table).unwrap(),
    )
    .unwrap();
    let resume = |out: &std::path::Path| {
        let s = PatternsSpec {
            stop: Arc::new(AtomicBool::new(false)),
            ..spec(out, &[LayerCase::G], 10)
        };
        assert_eq!(patterns::run(&s, &quiet).unwrap().done, vec![LayerCase::G]);
    };
    resume(&parts);
    resume(&old);
    let record = |d: &std::path::Path| -> patterns::CaseRecord {
        serde_json::from_str(
            &std::fs::read_to_string(CaseDir::new(d, LayerCase::G).summary()).unwrap(),
        )
        .unwrap()
    };
    let summary = |d: &std::path::Path| record(d).summary.without_timings();
    assert_eq!(summary(&parts), summary(&whole));
    assert_eq!(summary(&old), summary(&whole));
    // One thread's CPU time over both calls: positive, not more than their wall time; unknown
    // in part (a lower bound) when the first call's was not kept.
    for (d, complete) in [(&whole, true), (&parts, true), (&old, false)] {
        let rec = record(d);
        let cpu = rec.cpu_time.unwrap();
        assert_eq!(cpu.complete, complete, "{}", d.display());
        assert!(cpu.seconds > 0.0);
        assert!(
            cpu.seconds <= rec.wall_time_total_s + 1e-3,
            "{cpu:?} {}",
            rec.wall_time_total_s
        );
    }
    let report = |d: &std::path::Path| std::fs::read_to_string(d.join("report.md")).unwrap();
    assert!(report(&parts).contains("collisions per CPU second"));
    assert!(report(&old).contains("; CPU time at least "));
    let t =
        |d: &std::path::Path| std::fs::read(CaseDir::new(d, LayerCase::G).trajectory()).unwrap();
    assert_eq!(t(&parts), t(&whole));
    assert_eq!(t(&old), t(&whole));
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&parts);
    let _ = std::fs::remove_dir_all(&old);
}

#[test]
fn a_second_run_of_a_case_in_progress_is_refused_before_it_runs() {
    let out = dir("lock");
    let h = CaseDir::new(&out, LayerCase::H);
    std::fs::create_dir_all(&h.0).unwrap();
    let held = patterns::CaseLock::take(&h.0).unwrap();
    // Case h is held; case cd into the same directory runs (the cluster script's array tasks).
    let s = spec(&out, &[LayerCase::H, LayerCase::Cd], 3);
    let outcome = patterns::run(&s, &quiet).unwrap();
    assert_eq!(outcome.done, vec![LayerCase::Cd]);
    let [(case, why)] = &outcome.failed[..] else {
        panic!("expected case h to fail: {outcome:?}");
    };
    assert_eq!(*case, LayerCase::H);
    assert!(why.contains(".lock") && why.contains("another"), "{why}");
    assert!(!h.checkpoint().exists(), "nothing of case h ran");
    // Released with its holder, the case runs.
    drop(held);
    let done = patterns::run(&s, &quiet).unwrap();
    assert_eq!(done.done, vec![LayerCase::H, LayerCase::Cd]);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_case_done_is_in_the_report_while_the_next_one_runs() {
    let out = dir("early-report");
    let mut s = spec(&out, &[LayerCase::H, LayerCase::G], 9);
    s.jobs = 1;
    let report = out.join("report.md");
    let g_done = CaseDir::new(&out, LayerCase::G).summary();
    let watcher = std::thread::spawn(move || loop {
        let text = std::fs::read_to_string(&report).unwrap_or_default();
        if text.contains("| h ours |") {
            // Whether panel g (run after h, on the one job) had finished when h was reported.
            return g_done.exists();
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    });
    let outcome = patterns::run(&s, &quiet).unwrap();
    assert_eq!(outcome.done, vec![LayerCase::H, LayerCase::G]);
    assert!(
        !watcher.join().unwrap(),
        "h was reported only once g was done"
    );
    let _ = std::fs::remove_dir_all(&out);
}
