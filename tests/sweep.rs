//! Sweeps, shards and merges (`sidewall::sweep`), and the `--quick` reproduction of the paper
//! (`sidewall::reproduce`, `#[ignore]`: CI runs it in release).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use sidewall::reproduce::{self, ReproduceOptions, GAUSSIAN_P0_SIGMA};
use sidewall::sweep::{self, ExecOptions, Shard, SweepSpec, Vary};

/// `r` failed with an error that says `needle`: the refusal is the one meant, not another.
fn refused<T: std::fmt::Debug, E: std::fmt::Display>(r: Result<T, E>, needle: &str) {
    match r {
        Ok(v) => panic!("accepted ({v:?}); expected an error saying `{needle}`"),
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains(needle), "`{e}` does not say `{needle}`");
        }
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sidewall-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn exec(shard: Option<Shard>) -> ExecOptions {
    ExecOptions {
        jobs: 2,
        shard,
        stop: Arc::new(AtomicBool::new(false)),
    }
}

fn tiny_spec() -> SweepSpec {
    let mut spec = SweepSpec::new("monolayer");
    spec.vary
        .push(Vary::parse("mu_wall=0.0,0.2").expect("valid --vary"));
    spec.set
        .push(("warmup_cycles".into(), toml::Value::Integer(5)));
    spec.seeds = vec![1, 2];
    spec.cycles = Some(30);
    spec.blocks = 5;
    spec
}

#[test]
fn sharded_and_merged_sweep_equals_the_unsharded_one_exactly() {
    let spec = tiny_spec();
    let quiet = |_: &str| {};
    let whole_dir = tmp("whole");
    sweep::prepare_dir(&whole_dir, false).unwrap();
    let whole = sweep::run_sweep(&spec, &whole_dir, &exec(None), &quiet).unwrap();
    assert_eq!(whole.records.len(), 4);
    assert_eq!(whole.table.rows.len(), 2);
    assert!(!whole.interrupted);
    // Two seeds of 30 cycles after 5 of warm-up: 50 measured cycles, whole (the blocks' span
    // ends at the last event, a fraction of a period short).
    for row in &whole.table.rows {
        assert_eq!(row.cycles, 50.0, "{:?}", row.values);
    }

    let mut shard_dirs = Vec::new();
    for i in 0..2 {
        let d = tmp(&format!("shard{i}"));
        sweep::prepare_dir(&d, false).unwrap();
        let s = Shard { index: i, count: 2 };
        let out = sweep::run_sweep(&spec, &d, &exec(Some(s)), &quiet).unwrap();
        assert_eq!(out.records.len(), 2);
        assert!(out.records.iter().all(|r| r.index % 2 == i));
        shard_dirs.push(d);
    }
    let merged_dir = tmp("merged");
    sweep::prepare_dir(&merged_dir, false).unwrap();
    let merged = sweep::merge_dirs(&shard_dirs, &merged_dir).unwrap();
    assert!(merged.table.missing.is_empty());
    assert_eq!(merged.records.len(), whole.records.len());
    for (a, b) in whole.records.iter().zip(&merged.records) {
        assert_eq!(a.index, b.index);
        assert_eq!(a.result, b.result, "run {}: measurement differs", a.index);
        let (sa, sb) = (a.summary.as_ref().unwrap(), b.summary.as_ref().unwrap());
        assert_eq!(sa.without_timings(), sb.without_timings());
        assert_eq!(sa.events, sb.events);
    }
    assert_eq!(whole.table.rows.len(), merged.table.rows.len());
    for (a, b) in whole.table.rows.iter().zip(&merged.table.rows) {
        assert_eq!(a.without_timings(), b.without_timings());
        assert_eq!(a.samples, b.samples);
        assert_eq!(a.collisions, b.collisions);
        assert_eq!(a.seeds, vec![1, 2]);
        assert!(a.samples > 0 && a.collisions > 0);
    }
    assert_eq!(whole.table.results, merged.table.results);
    // A merge of one shard only: the table covers it and names the missing runs.
    let half_dir = tmp("half");
    sweep::prepare_dir(&half_dir, false).unwrap();
    let half = sweep::merge_dirs(&shard_dirs[..1], &half_dir).unwrap();
    assert_eq!(half.table.missing, vec![1, 3]);
    // The same shard twice is refused.
    let twice = tmp("twice");
    sweep::prepare_dir(&twice, false).unwrap();
    let twice_dirs = [shard_dirs[0].clone(), shard_dirs[0].clone()];
    refused(sweep::merge_dirs(&twice_dirs, &twice), "is in both");
    // An existing sweep directory is not overwritten without force.
    refused(
        sweep::prepare_dir(&whole_dir, false),
        "already holds a sweep",
    );
    assert!(sweep::prepare_dir(&whole_dir, true).is_ok());
    for d in [whole_dir, merged_dir, half_dir, twice]
        .into_iter()
        .chain(shard_dirs)
    {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn map_sweep_runs_the_map_model() {
    let mut spec = SweepSpec::new("map");
    spec.vary.push(Vary::parse("damping=0.0,0.01").unwrap());
    spec.set
        .push(("iterations".into(), toml::Value::Integer(2_000_000)));
    let dir = tmp("map");
    sweep::prepare_dir(&dir, false).unwrap();
    let out = sweep::run_sweep(&spec, &dir, &exec(None), &|_| {}).unwrap();
    assert_eq!(out.table.rows.len(), 2);
    let (g0, g1) = (&out.table.rows[0], &out.table.rows[1]);
    assert_eq!(g0.samples, 2_000_000);
    assert_eq!(g0.cycles, 2e6);
    // gamma = 0 is Gaussian, gamma > 0 peaked at v = 0 (exactly known values beside).
    assert!((g0.exact_p0_sigma.unwrap() - GAUSSIAN_P0_SIGMA).abs() < 1e-3);
    assert!(g1.p0_sigma.unwrap() > 0.8 && g1.exact_p0_sigma.unwrap() > 1.0);
    assert!(g1.kurtosis.unwrap() > 4.5);
    assert!(out
        .table
        .to_csv()
        .starts_with("scene,damping,seeds,cycles,samples,"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_sweeps_are_refused_before_running() {
    refused(Shard::parse("2/2"), "--shard `2/2`: expected I/N");
    refused(Shard::parse("0/0"), "--shard `0/0`: expected I/N");
    refused(Shard::parse("x"), "--shard `x`: expected I/N");
    assert_eq!(Shard::parse("1/3").unwrap(), Shard { index: 1, count: 3 });
    refused(
        Vary::parse("mu_wall"),
        "--vary `mu_wall`: expected KEY=V1,V2",
    );
    refused(
        Vary::parse("mu_wall="),
        "--vary `mu_wall=`: expected KEY=V1,V2",
    );
    refused(
        Vary::parse("mu_wall=0,,1"),
        "--vary `mu_wall=0,,1`: expected KEY=V1,V2",
    );
    refused(
        sweep::parse_seeds("1,x"),
        "`x` is not a non-negative integer",
    );
    let mut s = tiny_spec();
    s.vary.push(Vary::parse("seed=1,2").unwrap());
    refused(sweep::plan(&s), "use --seeds to vary the seed");
    let mut s = tiny_spec();
    s.seeds = vec![1, 1];
    refused(sweep::plan(&s), "seed 1 is given twice");
    let mut s = tiny_spec();
    s.vary.push(Vary::parse("no_such_key=1").unwrap());
    refused(sweep::plan(&s), "unknown key `no_such_key`");
    let mut s = tiny_spec();
    s.cycles = Some(5);
    refused(sweep::plan(&s), "nothing would be measured");
    let mut s = SweepSpec::new("map");
    s.cycles = Some(10);
    refused(sweep::plan(&s), "the map scene's length is `iterations`");
    let s = tiny_spec();
    assert_eq!(sweep::plan(&s).unwrap().len(), 4);
}

/// The `--quick` reproduction: files written, and the qualitative results that the paper and the
/// physics support and that the engine gives (see report.md for the full comparison; the
/// friction dependence of the central peak is not asserted: at this engine's current state
/// P(0) sigma is about 0.42 at every mu_w, including mu_w = 0, which report.md states).
#[test]
#[ignore]
fn quick_reproduce_writes_figures_and_gives_the_qualitative_results() {
    let dir = tmp("reproduce");
    let started = std::time::Instant::now();
    let out = reproduce::reproduce(
        &ReproduceOptions {
            quick: true,
            out: dir.clone(),
            jobs: 0,
            force: false,
            stop: Arc::new(AtomicBool::new(false)),
        },
        &|m| eprintln!("{m}"),
    )
    .unwrap();
    eprintln!(
        "quick reproduce took {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert!(!out.interrupted);
    for f in [
        "fig1.svg",
        "fig1.png",
        "fig2.svg",
        "fig2.png",
        "fig1_bizon1998.svg",
        "fig1_bizon1998.png",
        "fig2_bizon1998.svg",
        "fig2_bizon1998.png",
        "fig3.svg",
        "fig3.png",
        "fig4.svg",
        "fig4.png",
        "fig3_single.csv",
        "results.json",
        "results.csv",
        "report.md",
    ] {
        let p = dir.join(f);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{} missing or empty", p.display());
    }
    let png = std::fs::read(dir.join("fig1.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(dir.join("fig2.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("α"));
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    let runs = results["runs"].as_array().unwrap();
    assert_eq!(
        runs.len(),
        11,
        "both models at four mu_w, and the map at three gammas"
    );
    for r in runs.iter().filter(|r| r["scene"] == "monolayer") {
        let compat = &r["switches"]["compat"];
        let want = if r["variant"] == "bizon1998" {
            "bizon1998"
        } else {
            "none"
        };
        assert_eq!(compat, want, "run {r}");
        assert!(!r["switches"]["tc_walls"].is_null());
    }
    let ablation = results["ablation"].as_array().unwrap();
    // 16 variants (the stated model, five behaviours alone, the 1998 model, five removed, TC
    // off in both, the displacement estimator in both) at three mu_w.
    assert_eq!(ablation.len(), 16 * 3);
    let tc_off: Vec<_> = ablation
        .iter()
        .filter(|r| {
            r["switches"]["compat"].is_string()
                && r["variant"].as_str().is_some_and(|v| v.contains("TC off"))
        })
        .collect();
    assert_eq!(tc_off.len(), 2 * 3);
    // Runs given in cycles report whole cycles: 2000 measured after the warm-up.
    for r in runs.iter().filter(|r| r["scene"] == "monolayer") {
        assert_eq!(r["cycles"], serde_json::json!(2000.0), "run {r}");
    }
    for r in runs {
        for k in [
            "scene", "cycles", "samples", "sigma_x", "p0_sigma", "kurtosis", "fit",
        ] {
            assert!(!r[k].is_null(), "results.json run lacks {k}: {r}");
        }
        for k in ["a", "B", "alpha", "a_err", "B_err", "alpha_err", "range"] {
            assert!(!r["fit"][k].is_null(), "fit lacks {k}");
        }
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("Wall time"));
    assert!(report.contains("| quantity | paper | stated model | agrees | bizon1998 | agrees |"));
    assert!(report.contains("## Ablation"));
    assert!(report.contains("## TC on and off"));
    let alpha_row = report
        .lines()
        .find(|l| l.starts_with("| α, global fit, μ_w = 0 |"))
        .expect("the alpha row");
    assert!(alpha_row.contains("with TC off"), "{alpha_row}");

    let sig = |x: Option<f64>, e: Option<f64>| (x.unwrap(), e.unwrap());
    // Map model (exactly solvable): gamma = 0 Gaussian, gamma > 0 peaked with fat tails.
    for r in &out.map.rows {
        let g = r.values["damping"].as_f64().unwrap();
        let (p0, p0e) = sig(r.p0_sigma, r.p0_sigma_err);
        let (k, ke) = sig(r.kurtosis, r.kurtosis_err);
        assert!(
            (p0 - r.exact_p0_sigma.unwrap()).abs() < 4.0 * p0e,
            "map {g}: P0 vs exact"
        );
        assert!(
            (k - r.exact_kurtosis.unwrap()).abs() < 4.0 * ke,
            "map {g}: kurtosis vs exact"
        );
        if g == 0.0 {
            assert!((p0 - GAUSSIAN_P0_SIGMA).abs() < 4.0 * p0e);
            assert!((k - 3.0).abs() < 4.0 * ke);
        } else {
            assert!(p0 - GAUSSIAN_P0_SIGMA > 3.0 * p0e, "map {g}: not peaked");
            assert!(k - 3.0 > 3.0 * ke);
        }
    }
    // Monolayer: non-Gaussian, over-populated tails at every mu_w (kurtosis above 3, the global
    // alpha below 2 at mu_w = 0, paper: 1.8); no depletion at v_x = 0 with sidewall friction;
    // a ball hits the sidewalls more often than other balls.
    for r in &out.monolayer.rows {
        let mu = r.values["mu_wall"].as_f64().unwrap();
        let (k, ke) = sig(r.kurtosis, r.kurtosis_err);
        assert!(k - 3.0 > 3.0 * ke, "mu_w = {mu}: kurtosis {k} ± {ke}");
        let (p0, p0e) = sig(r.p0_sigma, r.p0_sigma_err);
        if mu > 0.0 {
            assert!(
                p0 > GAUSSIAN_P0_SIGMA - 2.0 * p0e,
                "mu_w = {mu}: P0 sigma {p0} ± {p0e}"
            );
        }
        assert!(r.wall_ball_ratio_per_ball.unwrap() > 1.0);
        if r.values["variant"] == "bizon1998" {
            // The 1998 code's elastic side walls: the balls keep their v_y and hit the
            // sidewalls 2-4 times as often as other balls (the paper: "three times").
            assert!(r.wall_ball_ratio_per_ball.unwrap() > 2.0, "mu_w = {mu}");
        } else {
            assert!(r.wall_ball_ratio_per_ball.unwrap() < 2.0, "mu_w = {mu}");
        }
        if mu == 0.0 {
            let f = r.fit.unwrap();
            assert!(
                2.0 - f.alpha > 2.0 * f.alpha_err.unwrap(),
                "alpha {}",
                f.alpha
            );
        }
    }
    // The paper's central statement holds in the 1998 model: the peak grows with mu_w.
    let p0 = |v: &str, mu: f64| {
        let r = out
            .monolayer
            .rows
            .iter()
            .find(|r| r.values["variant"] == v && r.values["mu_wall"].as_f64() == Some(mu))
            .unwrap();
        sig(r.p0_sigma, r.p0_sigma_err)
    };
    let ((hi, hie), (lo, loe)) = (p0("bizon1998", 0.2), p0("bizon1998", 0.0));
    assert!(hi - lo > 3.0 * hie.hypot(loe), "bizon1998: {hi} vs {lo}");
    let _ = std::fs::remove_dir_all(dir);
}

/// Variants: named groups of overrides crossed with the varied keys, first and slowest; each
/// run gets its variant's keys (here `compat`, which sets its behaviour keys), the table a
/// `variant` column, and a variant may not set a varied key.
#[test]
fn variants_cross_the_varied_keys() {
    let mut spec = tiny_spec();
    spec.seeds = vec![1];
    spec.variants = vec![
        sweep::Variant {
            name: "stated".into(),
            set: vec![],
        },
        sweep::Variant {
            name: "bizon1998".into(),
            set: vec![("compat".into(), toml::Value::String("bizon1998".into()))],
        },
    ];
    let runs = sweep::plan(&spec).unwrap();
    assert_eq!(runs.len(), 4);
    let variant_of = |r: &sweep::PlannedRun| r.values[0].1.as_str().unwrap().to_string();
    assert_eq!(
        runs.iter().map(variant_of).collect::<Vec<_>>(),
        ["stated", "stated", "bizon1998", "bizon1998"]
    );
    assert_eq!(
        runs[0].setup.params.compat,
        sidewall::config::Compat::Stated
    );
    assert_eq!(
        runs[2].setup.params.compat,
        sidewall::config::Compat::Bizon1998
    );
    assert_eq!(
        runs[3].setup.params.sidewall_slip,
        sidewall::config::WallSlip::Static
    );
    assert_eq!(runs[3].setup.params.mu_wall, 0.2);
    let dir = tmp("variants");
    sweep::prepare_dir(&dir, false).unwrap();
    let out = sweep::run_sweep(&spec, &dir, &exec(None), &|_: &str| {}).unwrap();
    assert_eq!(out.table.keys, ["variant", "mu_wall"]);
    assert_eq!(out.table.rows.len(), 4);
    assert!(out.table.to_csv().starts_with("scene,variant,mu_wall,"));
    let _ = std::fs::remove_dir_all(&dir);

    let mut clash = tiny_spec();
    clash.variants = vec![sweep::Variant {
        name: "x".into(),
        set: vec![("mu_wall".into(), toml::Value::Float(0.1))],
    }];
    refused(sweep::plan(&clash), "also set by variant `x`");
}
