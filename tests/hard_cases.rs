//! Hard cases of event-driven granular dynamics: a ball resting on a plate, chattering
//! and lift-off, dense piles, contacts at the start, simultaneous and grazing collisions, a gap
//! of exactly one diameter, extreme drives, a long soak with a checkpoint, the run-away guard.
//! Each prints what it measured (run with --nocapture to see it).

mod common;

use common::{options, run_ok, setup, Collisions};
use glam::DVec3;
use sidewall::checkpoint::Checkpoint;
use sidewall::engine::{CollisionKind, ParticleState, SimTime, Simulation, World};
use sidewall::run::{run_sim, Observer, Schedule};

/// A ball lying on the plate, moving with it, at t = 0 (plate at its mean, moving up).
fn resting_ball(gamma: f64) -> sidewall::scene::Setup {
    let omega = std::f64::consts::TAU * 50.0;
    let v = gamma * 9.81 / omega; // A omega
    setup(
        "plate",
        &[
            &format!("gamma={gamma}"),
            "initial_position=[0.0, 0.0, 0.0008]",
            &format!("initial_velocity=[0.0, 0.0, {v}]"),
        ],
    )
}

/// Gamma < 1: the plate never accelerates downward faster than g, so the ball never leaves it by
/// more than a few g t_c^2, never sinks into it, and the event rate stays bounded.
#[test]
fn ball_resting_on_a_weak_plate() {
    for gamma in [0.5, 0.99] {
        let s = resting_ball(gamma);
        let cycles = 50.0;
        let mut max_gap: f64 = 0.0;
        let mut obs = common::OnObserve(|o: &sidewall::run::Observation<'_>| {
            let phase = s.world.container.omega * o.time.tau;
            let gap = o.states[0].r.z - 0.5 - s.world.container.z_box(phase);
            max_gap = max_gap.max(gap);
        });
        let sum = run_ok(&s, &options(cycles / 50.0, 2000.0), &mut [&mut obs]);
        let tc = 3.7e-4 / s.units.time;
        let per_cycle = sum.collisions as f64 / cycles;
        eprintln!(
            "Gamma {gamma}: max gap {max_gap:.3e} d (g t_c^2 = {:.3e} d), min gap {:.2e} d, \
             {per_cycle:.0} contacts per cycle, {} floor recoils",
            tc * tc,
            sum.min_gap_d,
            sum.diagnostics.floor_recoils
        );
        assert!(
            max_gap < 3.0 * tc * tc,
            "ball left the plate by {max_gap} d"
        );
        assert!(
            sum.min_gap_d > -1e-9,
            "sank into the plate: {}",
            sum.min_gap_d
        );
        assert!(per_cycle < 1e5, "event rate {per_cycle} per cycle");
        assert!(sum.energy_ledger_max_rel_error < 1e-8);
    }
}

/// Gamma = 20: a ball riding on the plate from phase 0 lifts off when the plate's deceleration
/// first exceeds g, at phase arcsin(1/Gamma) = 0.0500 rad.
#[test]
fn chattering_ball_lifts_off_at_arcsin_inverse_gamma() {
    let s = resting_ball(20.0);
    let mut hits = Collisions::default();
    run_ok(&s, &options(0.3, 0.0), &mut [&mut hits]);
    let omega = s.world.container.omega;
    // The last contact of the initial chatter: the first one followed by a long flight.
    let times: Vec<f64> = hits
        .0
        .iter()
        .map(|c| c.time.absolute(s.world.period))
        .collect();
    let k = times
        .windows(2)
        .position(|w| w[1] - w[0] > 0.05)
        .expect("a flight after the chatter");
    let lift_off = omega * times[k];
    let want = (1.0f64 / 20.0).asin();
    eprintln!(
        "lift-off phase {lift_off:.5} rad after {} contacts (arcsin(1/20) = {want:.5})",
        k + 1
    );
    assert!((lift_off - want).abs() < 0.01, "lift-off at {lift_off} rad");
}

/// Dense packing: 600 balls fill ~14 layers at rest; at Gamma = 1.5 inelastic collapse threatens.
#[test]
#[ignore]
fn dense_pile_at_low_gamma() {
    let s = setup("monolayer", &["n=600", "gamma=1.5", "initial_speed=0.02"]);
    let sum = run_ok(&s, &options(0.4, 0.0), &mut []);
    eprintln!(
        "N=600 Gamma=1.5, 20 cycles: {} collisions ({} TC-elastic, {} floor recoils), {:.0} per \
         particle per cycle, min gap {:.2e} d, ledger {:.2e}, {:.2} s wall",
        sum.collisions,
        sum.events.tc_elastic,
        sum.diagnostics.floor_recoils,
        sum.collisions as f64 / 600.0 / 20.0,
        sum.min_gap_d,
        sum.energy_ledger_max_rel_error,
        sum.wall_time_s
    );
    assert!(sum.min_gap_d > -1e-9);
    assert_eq!(sum.escapes, 0);
    assert!(sum.energy_ledger_max_rel_error < 1e-8);
}

fn free_world(e: f64, mu: f64) -> World {
    common::bare_world([20.0; 3], e, mu, mu, true, 1.0)
}

fn state(r: [f64; 3], v: [f64; 3]) -> ParticleState {
    ParticleState {
        r: DVec3::from_array(r),
        v: DVec3::from_array(v),
        w: DVec3::ZERO,
    }
}

fn momentum(sim: &Simulation) -> DVec3 {
    (0..sim.len()).map(|i| sim.state(i).v).sum()
}

/// Balls started exactly in contact (with each other and with a wall) and approaching collide
/// at once; a symmetric start gives exactly simultaneous collisions; a grazing pair (impact
/// parameter within 1e-12 of d) is handled without overlap or loss of conservation.
#[test]
fn contacts_at_start_simultaneous_and_grazing() {
    // In contact at t = 0, approaching each other; the left one also touches the end wall.
    let world = free_world(1.0, 0.0);
    let start = [
        state([0.5, 10.0, 10.0], [-1.0, 0.0, 0.0]),
        state([1.5, 10.0, 10.0], [-1.0, 0.0, 0.0]),
    ];
    let mut sim = Simulation::new(world.clone(), &start).unwrap();
    let mut hits = Vec::new();
    sim.advance(
        SimTime { cycle: 0, tau: 0.5 },
        &mut |r: &sidewall::engine::CollisionRecord| hits.push((r.time.tau, r.kind)),
    )
    .unwrap();
    assert!(hits.len() >= 2, "{hits:?}");
    assert!(
        hits.iter().take(2).all(|h| h.0 == 0.0),
        "contacts at t = 0 must be processed at once: {hits:?}"
    );
    assert!(sim.stats().min_gap > -1e-12);

    // Symmetric: A -> B <- C, both collisions at t = 0.5 exactly.
    let start = [
        state([5.0, 10.0, 10.0], [1.0, 0.0, 0.0]),
        state([7.0, 10.0, 10.0], [0.0, 0.0, 0.0]),
        state([9.0, 10.0, 10.0], [-1.0, 0.0, 0.0]),
    ];
    for e in [1.0, 0.7] {
        let mut sim = Simulation::new(free_world(e, 0.5), &start).unwrap();
        let p0 = momentum(&sim);
        let mut times = Vec::new();
        sim.advance(
            SimTime {
                cycle: 0,
                tau: 0.99,
            },
            &mut |r: &sidewall::engine::CollisionRecord| times.push(r.time.tau),
        )
        .unwrap();
        assert!(times.is_empty());
        sim.advance(
            SimTime { cycle: 1, tau: 0.5 },
            &mut |r: &sidewall::engine::CollisionRecord| times.push(r.time.absolute(1.0)),
        )
        .unwrap();
        // Both contacts at t = 1 (to round-off), at exactly the same time.
        assert!(
            times.len() >= 2 && (times[0] - 1.0).abs() < 1e-12 && times[1] == times[0],
            "e = {e}: {times:?}"
        );
        assert!((momentum(&sim) - p0).length() < 1e-14);
        sim.audit().unwrap();
        assert!(sim.stats().min_gap > -1e-12);
        assert!(sim.ledger().max_rel_error < 1e-13);
        // Determinism of the tie-break.
        let mut again = Simulation::new(free_world(e, 0.5), &start).unwrap();
        again
            .advance(SimTime { cycle: 1, tau: 0.5 }, &mut ())
            .unwrap();
        for i in 0..3 {
            assert_eq!(again.state(i), sim.state(i));
        }
    }

    // Grazing: impact parameter 1 - 1e-12 (and 1 + 1e-12: a miss).
    for (b, hit) in [(1.0 - 1e-12, true), (1.0 + 1e-12, false)] {
        let start = [
            state([5.0, 10.0, 10.0], [1.0, 0.0, 0.0]),
            state([8.0, 10.0 + b, 10.0], [0.0, 0.0, 0.0]),
        ];
        let mut sim = Simulation::new(free_world(0.9, 0.5), &start).unwrap();
        let mut n = 0;
        // Contact near t = 3 (x_A = 8 - 1.4e-6); run to t = 5.
        sim.advance(
            SimTime { cycle: 5, tau: 0.0 },
            &mut |r: &sidewall::engine::CollisionRecord| {
                if r.kind == CollisionKind::BallBall {
                    n += 1;
                }
            },
        )
        .unwrap();
        sim.audit().unwrap();
        assert_eq!(n > 0, hit, "b = {b}");
        assert!(
            sim.stats().min_gap > -1e-12,
            "b = {b}: {}",
            sim.stats().min_gap
        );
        assert!(sim.ledger().max_rel_error < 1e-13);
    }
}

/// A gap of exactly one diameter (no motion across it) and of 1.0001 d (rapid rattling).
#[test]
fn sidewall_gap_of_one_diameter_and_just_above() {
    let s = setup("monolayer", &["box_gap=1"]);
    let sum = run_ok(&s, &options(0.4, 0.0), &mut []);
    assert_eq!(
        sum.events.ball_sidewall, 0,
        "no room to move across the gap"
    );
    assert!(sum.min_gap_d > -1e-9 && sum.escapes == 0 && sum.energy_ledger_max_rel_error < 1e-8);
    let s = setup("monolayer", &["box_gap=1.0001"]);
    let sum = run_ok(&s, &options(0.2, 0.0), &mut []);
    eprintln!(
        "gap 1.0001 d, 10 cycles: {} sidewall of {} collisions, {} TC-elastic, min gap {:.2e} d, {:.2} s",
        sum.events.ball_sidewall, sum.collisions, sum.events.tc_elastic, sum.min_gap_d, sum.wall_time_s
    );
    assert!(sum.min_gap_d > -1e-9 && sum.escapes == 0 && sum.energy_ledger_max_rel_error < 1e-8);
}

/// Drives from Gamma = 100 and frequencies from 5 to 500 Hz.
#[test]
#[ignore]
fn extreme_drives() {
    for (f, gamma, height) in [
        (50.0, 100.0, 400.0),
        (5.0, 2.0, 200.0),
        (500.0, 20.0, 200.0),
        (500.0, 100.0, 200.0),
    ] {
        let s = setup(
            "monolayer",
            &[
                &format!("frequency={f}"),
                &format!("gamma={gamma}"),
                &format!("box_height={height}"),
            ],
        );
        let sum = run_ok(&s, &options(40.0 / f, 0.0), &mut []);
        eprintln!(
            "f = {f} Hz, Gamma = {gamma}: {} collisions (lid {}), min gap {:.2e} d, ledger {:.2e}, {:.2} s",
            sum.collisions, sum.events.ball_lid, sum.min_gap_d, sum.energy_ledger_max_rel_error, sum.wall_time_s
        );
        assert!(
            sum.min_gap_d > -1e-9,
            "f {f} Gamma {gamma}: min gap {}",
            sum.min_gap_d
        );
        assert_eq!(sum.escapes, 0);
        assert!(sum.energy_ledger_max_rel_error < 1e-8);
    }
}

/// The run-away guard stops a run whose event rate exceeds the bound, naming the particles.
#[test]
fn run_away_guard_stops_with_a_diagnostic() {
    let s = setup("monolayer", &["max_event_rate=100"]);
    let sum = sidewall::run::run(&s, &options(1.0, 0.0), &mut []).unwrap();
    let err = sum.error.expect("the guard must stop the run");
    assert!(
        err.contains("run-away event rate") && err.contains("busiest particles"),
        "{err}"
    );
    assert!(sum.sim_time_s < 1.0);
}

/// Soak: the monolayer for 10^8 collisions: no gap below -1e-9 d, no escape, ledger within
/// 1e-8, and the same final state when resumed from a checkpoint taken half way.
#[test]
#[ignore]
fn soak_hundred_million_collisions_with_resume() {
    let s = setup("monolayer", &[]);
    let target: u64 = 100_000_000;
    // Find the number of cycles that gives 10^8 collisions from a short run's rate.
    let probe = run_ok(&s, &options(10.0, 0.0), &mut []);
    let cycles = (target as f64 / (probe.collisions as f64 / 500.0)).ceil() as u64;
    let half = cycles / 2;
    let opts = options(cycles as f64 / 50.0, 0.0);
    let mut saved = None;
    let mut keep = |sim: &Simulation, sched: &Schedule, obs: &[&mut dyn Observer]| {
        if sim.time().cycle == half {
            let text = toml::to_string(&Checkpoint::capture(
                &s,
                sim,
                sched,
                obs,
                (opts.duration_s, None),
                0.0,
                false,
            ))
            .map_err(|e| e.to_string())?;
            saved = Some(text);
        }
        Ok(())
    };
    let mut opts_ck = opts.clone();
    opts_ck.checkpoint_every = half;
    let mut sim = s.simulation().unwrap();
    let full = run_sim(&s, &mut sim, None, &opts_ck, &mut [], Some(&mut keep));
    assert!(full.error.is_none(), "{:?}", full.error);
    eprintln!(
        "soak: {} collisions in {} cycles, {:.1} s wall ({:.3e}/s), min gap {:.2e} d, ledger {:.2e}, escapes {}",
        full.collisions,
        cycles,
        full.wall_time_s,
        full.events_per_second,
        full.min_gap_d,
        full.energy_ledger_max_rel_error,
        full.escapes
    );
    assert!(full.collisions >= target * 9 / 10);
    assert!(full.min_gap_d > -1e-9);
    assert_eq!(full.escapes, 0);
    assert!(full.energy_ledger_max_rel_error < 1e-8);
    let cp: Checkpoint = toml::from_str(&saved.expect("checkpoint at half way")).unwrap();
    let (s2, mut sim2, sched) = cp.resume(std::path::Path::new("memory"), &mut []).unwrap();
    let resumed = run_sim(&s2, &mut sim2, Some(sched), &opts, &mut [], None);
    assert_eq!(resumed.without_timings(), full.without_timings());
    for i in 0..sim.len() {
        assert_eq!(sim.state(i), sim2.state(i), "particle {i}");
    }
}

/// Overlapping initial positions are refused (through the grid, at any N).
#[test]
fn overlapping_initial_balls_are_refused() {
    let start = [
        state([5.0, 10.0, 10.0], [0.0; 3]),
        state([5.999, 10.0, 10.0], [0.0; 3]),
    ];
    let err = Simulation::new(free_world(0.9, 0.5), &start).unwrap_err();
    assert!(
        err.to_string().contains("particles 0 and 1 overlap"),
        "{err}"
    );
    let apart = [
        state([5.0, 10.0, 10.0], [0.0; 3]),
        state([6.0, 10.0, 10.0], [0.0; 3]),
    ];
    assert!(Simulation::new(free_world(0.9, 0.5), &apart).is_ok());
}

/// An interrupt is answered between events, not only at the run's next observation: a run
/// whose stop flag is set before it starts stops at the engine's first check (16 384 events),
/// long before its first observation (the clock boundary at one time unit, ~10^5 collisions
/// here), and is interrupted, not failed. Without that a bed collapsing on a static plate
/// (docs/physics.md §9.3) ignored Ctrl-C for as long as one period took.
#[test]
fn an_interrupt_stops_the_run_between_events() {
    let s = setup(
        "cooling",
        &["n=3000", "packing_fraction=0.3", "initial_speed=1.0"],
    );
    let opts = options(5.0 * s.world.period * s.units.time, 0.0);
    opts.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let mut sim = s.simulation().unwrap();
    let summary = run_sim(&s, &mut sim, None, &opts, &mut [], None);
    assert!(
        summary.interrupted && summary.error.is_none(),
        "{summary:?}"
    );
    assert!(
        summary.collisions < 20_000,
        "{} collisions",
        summary.collisions
    );
    assert!(summary.sim_time_s < s.world.period * s.units.time);
    // It stopped between events: a consistent state that continues to the end.
    let more = options(opts.duration_s, 0.0);
    let rest = run_sim(&s, &mut sim, None, &more, &mut [], None);
    assert!(rest.error.is_none() && !rest.interrupted, "{rest:?}");
    // Five periods have far more collisions than the stopped run had: the observation it
    // would otherwise have waited for was far away.
    assert!(rest.collisions > 100_000, "{} collisions", rest.collisions);
    assert!(rest.min_gap_d > -1e-9 && rest.energy_ledger_max_rel_error < 1e-9);
}
