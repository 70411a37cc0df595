//! The analysis against known results: fits recover the parameters of distributions sampled
//! exactly (Gaussian; unit-variance stretched exponentials, docs/physics.md §6), the map model's Monte
//! Carlo histograms agree with its exact stationary distribution and with each other, results
//! merge exactly, and the MD measurement runs on a real simulation.

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution as _, Gamma, StandardNormal};

use sidewall::analysis::histogram::{Histogram, Moments};
use sidewall::analysis::{
    unit_variance_constants, Block, MeasureOptions, Measurement, MeasurementResult,
    MeasurementSummary,
};
use sidewall::engine::{CollisionRecord, SimTime};
use sidewall::map::compare::{test_against_exact, test_two_sample};
use sidewall::map::exact::{exact_kurtosis, exact_sigma, map_axis};
use sidewall::map::simulate::{map_rng, simulate_fast, simulate_plain};
use sidewall::map::{run_map, MapMethod, MapParams};
use sidewall::run::{Observation, Observer};
use sidewall::scene::{build, find, SimRng};

/// `blocks` blocks of `per_block` samples of `draw`, analysed like a measurement.
fn synthetic(
    blocks: u64,
    per_block: u64,
    seed: u64,
    draw: impl Fn(&mut SimRng) -> f64,
) -> MeasurementSummary {
    let axis = MeasureOptions::default().fine_axis;
    let bs = (0..blocks)
        .map(|b| {
            let mut rng = map_rng(seed, b);
            let mut block = Block::new(seed, b, 0.0, axis, 0);
            for _ in 0..per_block {
                let v = draw(&mut rng);
                block.vx_hist.fill(v);
                block.vx.push(v);
            }
            block
        })
        .collect();
    MeasurementResult::from_blocks(bs).summary().unwrap()
}

/// A unit-variance stretched exponential, sampled exactly: |c| = (G / B)^{1/alpha} with
/// G ~ Gamma(1/alpha, 1) and a random sign (then <c^2> = Gamma(3/alpha) / (Gamma(1/alpha)
/// B^{2/alpha}) = 1 for the unit-variance B).
fn stretched(alpha: f64) -> impl Fn(&mut SimRng) -> f64 {
    let (_, b) = unit_variance_constants(alpha);
    let g = Gamma::new(1.0 / alpha, 1.0).unwrap();
    move |rng: &mut SimRng| {
        let m = (g.sample(rng) / b).powf(1.0 / alpha);
        if rng.random::<bool>() {
            m
        } else {
            -m
        }
    }
}

fn within(name: &str, got: f64, want: f64, err: f64, k: f64) {
    assert!(
        (got - want).abs() <= k * err,
        "{name}: {got} vs {want}, |diff| = {} > {k} x {err}",
        (got - want).abs()
    );
}

fn check_fit(s: &MeasurementSummary, alpha: f64) {
    let (a, b) = unit_variance_constants(alpha);
    let f = s.fit.expect("fit");
    let (ea, eb, ealpha) = (f.a_err.unwrap(), f.b_err.unwrap(), f.alpha_err.unwrap());
    eprintln!(
        "alpha {alpha}: fit a {:.4}±{:.4} B {:.4}±{:.4} alpha {:.4}±{:.4} (formal {:.4}) range {:?} chi2/ndf {:.1}/{} local {:?}±{:?} sigma {:.4} kurt {:.3} p0 {:.4}",
        f.a, ea, f.b, eb, f.alpha, ealpha, f.alpha_formal_err, f.range, f.chi2, f.ndf,
        s.alpha_local, s.alpha_local_err, s.sigma_x, s.kurtosis, s.p0_sigma
    );
    within("alpha", f.alpha, alpha, ealpha, 3.0);
    within("B", f.b, b, eb, 3.0);
    within("a", f.a, a, ea, 3.0);
    // Block errors and formal errors of i.i.d. samples agree to within a factor ~2.
    assert!(ealpha < 2.5 * f.alpha_formal_err && ealpha > 0.4 * f.alpha_formal_err);
    within("sigma", s.sigma_x, 1.0, s.sigma_x_err.unwrap(), 3.0);
    // The local exponent of a pure stretched exponential is alpha.
    within(
        "alpha_local",
        s.alpha_local.unwrap(),
        alpha,
        s.alpha_local_err.unwrap(),
        3.0,
    );
    // P(0) sigma: the central bin's average of a exp(-B |c|^alpha).
    let w = 0.05;
    let n = 1000;
    let avg = (0..n)
        .map(|i| {
            let c: f64 = (i as f64 + 0.5) / n as f64 * w;
            a * (-b * c.powf(alpha)).exp()
        })
        .sum::<f64>()
        / n as f64;
    within("p0_sigma", s.p0_sigma, avg, s.p0_sigma_err.unwrap(), 3.0);
}

#[test]
fn gaussian_fit_gives_alpha_two() {
    let s = synthetic(20, 100_000, 7, |rng| rng.sample(StandardNormal));
    check_fit(&s, 2.0);
    within("kurtosis", s.kurtosis, 3.0, s.kurtosis_err.unwrap(), 3.0);
    assert_eq!(s.samples, 2_000_000);
    assert_eq!(s.blocks, 20);
}

#[test]
fn stretched_exponential_fits_recover_alpha_and_b() {
    for (alpha, seed) in [(1.5, 11), (1.3, 13)] {
        let s = synthetic(20, 100_000, seed, stretched(alpha));
        check_fit(&s, alpha);
        // <c^4> = Gamma(5/alpha) Gamma(1/alpha) / Gamma(3/alpha)^2 for the unit-variance law.
        let lg = statrs::function::gamma::ln_gamma;
        let k = (lg(5.0 / alpha) + lg(1.0 / alpha) - 2.0 * lg(3.0 / alpha)).exp();
        within("kurtosis", s.kurtosis, k, s.kurtosis_err.unwrap(), 3.0);
    }
}

/// `blocks` block histograms of the map on its axis.
fn map_blocks(method: MapMethod, gamma: f64, blocks: u64, per: u64, seed: u64) -> Vec<Histogram> {
    (0..blocks)
        .map(|b| {
            let mut h = Histogram::new(map_axis(gamma, 0.01));
            let mut m = Moments::default();
            let mut rng = map_rng(seed, b);
            match method {
                MapMethod::Plain => simulate_plain(gamma, 0.01, per, &mut rng, &mut h, &mut m),
                MapMethod::Fast => simulate_fast(gamma, 0.01, per, &mut rng, &mut h, &mut m),
            }
            .unwrap();
            assert_eq!(h.entries(), per);
            h
        })
        .collect()
}

#[test]
fn map_histograms_agree_with_the_exact_distribution() {
    for gamma in [0.0, 0.005, 0.01] {
        let fast = map_blocks(MapMethod::Fast, gamma, 400, 250_000, 21);
        let t = test_against_exact(&fast, gamma, 0.01, 0.02).unwrap();
        eprintln!("fast vs exact, gamma {gamma}: {t:?}");
        assert!(t.p_value > 1e-3, "fast vs exact, gamma {gamma}: {t:?}");
        let plain = map_blocks(MapMethod::Plain, gamma, 400, 100_000, 22);
        let t = test_against_exact(&plain, gamma, 0.01, 0.02).unwrap();
        eprintln!("plain vs exact, gamma {gamma}: {t:?}");
        assert!(t.p_value > 1e-3, "plain vs exact, gamma {gamma}: {t:?}");
        let fast_short = map_blocks(MapMethod::Fast, gamma, 400, 100_000, 23);
        let t = test_two_sample(&fast_short, &plain, gamma, 0.01, 0.02).unwrap();
        eprintln!("fast vs plain, gamma {gamma}: {t:?}");
        assert!(t.p_value > 1e-3, "fast vs plain, gamma {gamma}: {t:?}");
    }
}

#[test]
fn the_test_detects_a_wrong_distribution() {
    // gamma = 0.01 data against the gamma = 0.005 exact law (on the gamma = 0.01 axis the
    // groups differ, so compare on a common axis by re-using the 0.01 blocks).
    let blocks = map_blocks(MapMethod::Fast, 0.01, 400, 250_000, 5);
    let t = test_against_exact(&blocks, 0.008, 0.01, 0.02).unwrap();
    assert!(t.p_value < 1e-6, "{t:?}");
}

#[test]
fn map_run_reports_like_a_measurement() {
    for gamma in [0.0, 0.01] {
        let r = run_map(&MapParams {
            damping: gamma,
            iterations: 100_000_000,
            ..MapParams::default()
        })
        .unwrap();
        let s = sidewall::map::summary(&r).unwrap();
        let ex = s.exact.unwrap();
        eprintln!(
            "map gamma {gamma}: sigma {} ± {:?} (exact {}), kurtosis {} ± {:?} (exact {}), p0 {} ± {:?} (exact {}), fit {:?}, local {:?} ± {:?}",
            s.sigma_x, s.sigma_x_err, ex.sigma, s.kurtosis, s.kurtosis_err, ex.kurtosis,
            s.p0_sigma, s.p0_sigma_err, ex.p0_sigma, s.fit, s.alpha_local, s.alpha_local_err
        );
        assert_eq!(s.samples, 100_000_000);
        assert_eq!(s.blocks, 20);
        within(
            "sigma",
            s.sigma_x,
            exact_sigma(gamma, 0.01),
            s.sigma_x_err.unwrap(),
            4.0,
        );
        within(
            "kurtosis",
            s.kurtosis,
            exact_kurtosis(gamma, 0.01),
            s.kurtosis_err.unwrap(),
            4.0,
        );
        within(
            "p0_sigma",
            s.p0_sigma,
            ex.p0_sigma,
            s.p0_sigma_err.unwrap(),
            4.0,
        );
        let f = s.fit.unwrap();
        if gamma == 0.0 {
            within("alpha", f.alpha, 2.0, f.alpha_err.unwrap(), 4.0);
        } else {
            // Damping gives fat tails (the paper: the slope falls from 2 to 1.3).
            assert!(f.alpha < 1.7, "{f:?}");
            assert!(s.p0_sigma > 2.0 * 0.3989, "a peak at c = 0");
        }
    }
}

#[test]
fn map_speed_and_determinism() {
    let p = MapParams {
        iterations: 20_000_000,
        threads: 1,
        ..MapParams::default()
    };
    let a = run_map(&p).unwrap();
    let b = run_map(&MapParams { threads: 2, ..p }).unwrap();
    assert_eq!(a, b, "threads must not change the result");
}

#[test]
fn results_merge_like_a_single_accumulation() {
    let axis = map_axis(0.01, 0.01);
    let xs: Vec<f64> = {
        let mut rng = SimRng::seed_from_u64(3);
        (0..30_000)
            .map(|_| rng.sample::<f64, _>(StandardNormal))
            .collect()
    };
    // Two shards of the same blocks (same stream and index) add up to the whole.
    let fill = |range: std::ops::Range<usize>| {
        let bs = (0..3u64)
            .map(|b| {
                let mut block = Block::new(1, b, 0.0, axis, 0);
                for &x in &xs[range.clone()][b as usize * 100..] {
                    block.vx_hist.fill(x);
                    block.vx.push(x);
                }
                block
            })
            .collect();
        MeasurementResult::from_blocks(bs)
    };
    let mut first = fill(0..10_000);
    let second = fill(10_000..30_000);
    first.merge(&second).unwrap();
    let whole_counts: u64 = first.blocks.iter().map(|b| b.vx_hist.entries()).sum();
    let parts: u64 = fill(0..10_000)
        .blocks
        .iter()
        .chain(&second.blocks)
        .map(|b| b.vx_hist.entries())
        .sum();
    assert_eq!(whole_counts, parts);
    // Merging is associative and commutative in the counts.
    let (a, b, c) = (fill(0..5_000), fill(5_000..20_000), fill(20_000..30_000));
    let mut ab_c = a.clone();
    ab_c.merge(&b).unwrap();
    ab_c.merge(&c).unwrap();
    let mut bc = b.clone();
    bc.merge(&c).unwrap();
    let mut a_bc = a.clone();
    a_bc.merge(&bc).unwrap();
    let mut cba = c.clone();
    cba.merge(&b).unwrap();
    cba.merge(&a).unwrap();
    for (x, y) in ab_c
        .blocks
        .iter()
        .zip(&a_bc.blocks)
        .chain(ab_c.blocks.iter().zip(&cba.blocks))
    {
        assert_eq!(x.vx_hist, y.vx_hist);
        assert_eq!(x.vx.count, y.vx.count);
        assert!((x.vx.mean_sq() - y.vx.mean_sq()).abs() < 1e-14);
    }
    // Different seeds are kept as separate blocks.
    let mut seeds = run_map(&MapParams {
        iterations: 1_000_000,
        blocks: 4,
        seed: 1,
        ..MapParams::default()
    })
    .unwrap();
    let other = run_map(&MapParams {
        iterations: 1_000_000,
        blocks: 4,
        seed: 2,
        ..MapParams::default()
    })
    .unwrap();
    seeds.merge(&other).unwrap();
    assert_eq!(seeds.blocks.len(), 8);
    let s = sidewall::map::summary(&seeds).unwrap();
    assert_eq!(s.samples, 2_000_000);
    assert_eq!(s.blocks, 8);
    // Incompatible results do not merge.
    let mut g0 = run_map(&MapParams {
        damping: 0.0,
        iterations: 1000,
        blocks: 2,
        ..MapParams::default()
    })
    .unwrap();
    let err = g0.merge(&other).unwrap_err().to_string();
    assert!(err.contains("results of different measurements"), "{err}");
    // Serde round trip.
    let json = serde_json::to_string(&seeds).unwrap();
    let back: MeasurementResult = serde_json::from_str(&json).unwrap();
    // Counts round-trip exactly (floats to within serde_json's last-digit parsing).
    assert_eq!(back.blocks.len(), seeds.blocks.len());
    for (x, y) in back.blocks.iter().zip(&seeds.blocks) {
        assert!(x.vx_hist == y.vx_hist, "histograms round-trip exactly");
        assert_eq!(x.vx.count, y.vx.count);
        assert!((x.vx.mean_sq() / y.vx.mean_sq() - 1.0).abs() < 1e-14);
    }
    serde_json::to_string(&s).unwrap();
}

/// Drive a simulation by hand, feeding the observers collisions and the sampling phases.
fn drive(setup: &sidewall::scene::Setup, cycles: u64, observers: &mut [&mut dyn FnMut(Event<'_>)]) {
    let mut sim = setup.simulation().unwrap();
    let phases = setup.params.phases;
    let period = setup.world.period;
    let mut states = Vec::new();
    for c in 0..cycles {
        for j in 0..phases {
            let t = SimTime {
                cycle: c,
                tau: j as f64 * period / phases as f64,
            };
            sim.advance(t, &mut |r: &CollisionRecord| {
                for o in observers.iter_mut() {
                    o(Event::Collision(r));
                }
            })
            .unwrap();
            sim.snapshot(&mut states);
            let obs = Observation {
                time: t,
                time_s: t.absolute(period) * setup.units.time,
                frame: false,
                phase: Some(j),
                states: &states,
                stats: sim.stats(),
                displacement: None,
            };
            for o in observers.iter_mut() {
                o(Event::Observe(&obs));
            }
        }
    }
}

enum Event<'a> {
    Collision(&'a CollisionRecord),
    Observe(&'a Observation<'a>),
}

#[test]
fn md_measurement_runs_and_shards_merge_exactly() {
    let info = find("monolayer").unwrap();
    let mut p = (info.defaults)();
    p.warmup_cycles = 2;
    p.band_lo = 0.5;
    p.band_hi = 4.0;
    p.phases = 10;
    let setup = build(info, &p).unwrap();
    let opts = MeasureOptions {
        block_cycles: 2,
        ..MeasureOptions::default()
    };
    let mut all = Measurement::new(&setup, &opts).unwrap();
    let mut early = Measurement::new(&setup, &opts).unwrap();
    let mut late = Measurement::new(&setup, &opts).unwrap();
    let split = 6; // a block boundary: blocks of 2 cycles from cycle 2
    let mut feed_all = |e: Event<'_>| match e {
        Event::Collision(r) => all.collision(r),
        Event::Observe(o) => all.observe(o),
    };
    let mut feed_split = |e: Event<'_>| {
        let cycle = match &e {
            Event::Collision(r) => r.time.cycle,
            Event::Observe(o) => o.time.cycle,
        };
        let target = if cycle < split { &mut early } else { &mut late };
        match e {
            Event::Collision(r) => target.collision(r),
            Event::Observe(o) => target.observe(o),
        }
    };
    drive(&setup, 12, &mut [&mut feed_all, &mut feed_split]);
    let whole = all.into_result();
    let mut merged = early.into_result();
    merged.merge(&late.into_result()).unwrap();
    assert_eq!(
        merged, whole,
        "shards merge to exactly the single accumulation"
    );
    assert_eq!(whole.blocks.len(), 5);
    let s = whole.summary().unwrap();
    eprintln!(
        "md: samples {} sigma_x {} ± {:?} ({:?} m/s) ratio {:?} ± {:?} band {:?} rates {:?}",
        s.samples,
        s.sigma_x,
        s.sigma_x_err,
        s.sigma_x_si,
        s.wall_ball_ratio,
        s.wall_ball_ratio_err,
        s.band,
        s.collision_rates
    );
    assert!(s.samples > 0);
    assert_eq!(s.phases.len(), 10);
    assert!(s.phases.iter().all(|ph| ph.observations == 10));
    assert!(s.sigma_x > 0.0 && s.sigma_z.unwrap() > 0.0);
    assert!((s.sigma_x_si.unwrap() / s.sigma_x - setup.units.velocity()).abs() < 1e-12);
    let band = s.band.unwrap();
    let in_band_samples: u64 = whole
        .blocks
        .iter()
        .flat_map(|b| b.phases.iter())
        .map(|ph| ph.in_band)
        .sum();
    assert_eq!(in_band_samples, s.samples);
    assert!((band.mean_count * 100.0 - s.samples as f64).abs() < 1e-9);
    let rates = s.collision_rates.unwrap();
    assert!(rates["ball_bottom"] > 0.0);
}

/// The displacement estimator: with frames 1 ns apart it gives back the instantaneous v_x (a
/// ball's v_x changes only at collisions, which almost never fall between two such frames), the
/// same balls are sampled (membership by the centre at the sampling instant), and with the
/// camera's 1 ms it measures a different, time-averaged velocity.
#[test]
fn displacement_estimator_is_the_instantaneous_velocity_in_the_limit() {
    let measure = |sets: &[&str]| {
        let mut sets = sets.to_vec();
        sets.push("warmup_cycles=10");
        let s = common_setup("monolayer", &sets);
        let cycles = 60;
        let mut m = Measurement::new(&s, &MeasureOptions::for_run(&s, cycles, 5)).unwrap();
        let opts = sidewall::run::RunOptions {
            samples: true,
            ..sidewall::run::RunOptions::new(cycles as f64 / s.params.frequency)
        };
        let sum = sidewall::run::run(&s, &opts, &mut [&mut m]).unwrap();
        assert!(sum.error.is_none());
        m.into_result().summary().unwrap()
    };
    let inst = measure(&[]);
    let tiny = measure(&["velocity_estimator=displacement", "frame_interval=1e-9"]);
    let camera = measure(&["velocity_estimator=displacement"]);
    assert_eq!(tiny.samples, inst.samples);
    assert_eq!(camera.samples, inst.samples);
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    assert!(
        rel(tiny.sigma_x, inst.sigma_x) < 1e-5,
        "{} vs {}",
        tiny.sigma_x,
        inst.sigma_x
    );
    assert!(
        rel(camera.sigma_x, inst.sigma_x) > 1e-3,
        "{} vs {}",
        camera.sigma_x,
        inst.sigma_x
    );
}

fn common_setup(name: &str, sets: &[&str]) -> sidewall::scene::Setup {
    let info = find(name).unwrap();
    let mut t = toml::Table::new();
    for s in sets {
        let (k, v) = sidewall::config::parse_set(s).unwrap();
        t.insert(k, v);
    }
    build(info, &(info.defaults)().with_overrides(&t).unwrap()).unwrap()
}
