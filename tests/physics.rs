//! Physical laws the engine must obey (docs/physics.md §5): analytic impact sequences, the sidewall
//! staircase, conservation in the elastic limits, Haff's law and the rough-sphere cooling ratio,
//! a long monolayer run, and determinism. Long checks are `#[ignore]` and run in CI in release.

mod common;

use common::{options, run_ok, setup, Collisions, OnObserve};
use glam::DVec3;
use sidewall::engine::{CollisionKind, ParticleState, SimTime, Simulation, World};

/// Impact times of a ball dropped from rest with its centre at 1.5 d onto the static plate
/// (g = d = 1), from the scene with the given overrides.
fn drop_impacts(sets: &[&str], count: usize) -> Vec<(f64, f64, bool)> {
    let mut all = vec![
        "gamma=0",
        "initial_position=[0.0, 0.0, 0.0024]",
        "initial_velocity=[0.0, 0.0, 0.0]",
    ];
    all.extend_from_slice(sets);
    let s = setup("plate", &all);
    let mut sim = s.simulation().unwrap();
    let period = s.world.period;
    let mut out = Vec::new();
    let mut cycle = 0;
    while out.len() < count {
        cycle += 1;
        sim.advance(
            SimTime { cycle, tau: 0.0 },
            &mut |r: &sidewall::engine::CollisionRecord| {
                out.push((r.time.absolute(period), r.vn, r.tc))
            },
        )
        .unwrap();
        assert!(cycle < 100_000, "no impacts");
    }
    out.truncate(count);
    out
}

/// docs/physics.md §5.6: constant e = 0.7, no TC: t_1 = sqrt 2, t_{k+1} = t_k + 2 e^k sqrt 2.
#[test]
fn static_plate_drop_constant_restitution() {
    let got = drop_impacts(&["restitution_law=constant", "tc=0"], 25);
    let e: f64 = 0.7;
    let mut t = 2f64.sqrt();
    for (k, &(tk, vn, tc)) in got.iter().enumerate() {
        let v = 2f64.sqrt() * e.powi(k as i32);
        assert!(
            (tk - t).abs() < 1e-10,
            "impact {k}: t = {tk:.14} vs {t:.14}"
        );
        assert!(
            (vn - v).abs() < 1e-10 * (1.0 + v),
            "impact {k}: v = {vn} vs {v}"
        );
        assert!(!tc);
        t += 2.0 * e.powi(k as i32 + 1) * 2f64.sqrt();
    }
}

/// docs/physics.md §5.6: e(v) law with TC. The reference sequence is computed here from §2: each
/// impact speed, e(v), the next flight time; TC engages once a flight is shorter than t_c, after
/// which the hops are elastic with a constant period.
#[test]
fn static_plate_drop_velocity_law_with_tc() {
    let count = 400;
    let got = drop_impacts(&[], count);
    let tc = 3.7e-4 / (1.6e-3f64 / 9.81).sqrt();
    let (mut t, mut v, mut last) = (2f64.sqrt(), 2f64.sqrt(), f64::NEG_INFINITY);
    let mut first_tc = None;
    for (k, &(tk, vn, was_tc)) in got.iter().enumerate() {
        let engaged = t - last < tc;
        assert!(
            (tk - t).abs() < 1e-10,
            "impact {k}: t = {tk:.14} vs {t:.14}"
        );
        assert!(
            (vn - v).abs() < 1e-10,
            "impact {k}: v = {vn:.14} vs {v:.14}"
        );
        assert_eq!(was_tc, engaged, "impact {k}: TC flag");
        if engaged && first_tc.is_none() {
            first_tc = Some(k);
        }
        let e = if engaged {
            1.0
        } else {
            (1.0 - 0.3 * v.powf(0.75)).max(0.7)
        };
        last = t;
        v *= e;
        t += 2.0 * v;
    }
    let k = first_tc.expect("TC engages within the first impacts");
    // After TC engages the hop period is constant.
    let periods: Vec<f64> = got[k + 1..].windows(2).map(|w| w[1].0 - w[0].0).collect();
    for p in &periods {
        assert!(
            (p - periods[0]).abs() < 1e-12,
            "elastic hop period varies: {p} vs {}",
            periods[0]
        );
    }
    assert!(periods[0] < tc);
}

fn sidewall_world(mu_w: f64) -> World {
    common::bare_world([1000.0, 1.1, 1000.0], 0.7, 0.5, mu_w, false, 1000.0)
}

/// docs/physics.md §5.9: a ball rattling between two sidewalls (no gravity): v_x is a staircase.
/// Reference: the scalar per-collision map of §5.9 (sticking/sliding, alternating walls),
/// computed here independently of the engine's vector algebra; plus the printed table.
#[test]
fn sidewall_staircase() {
    for mu in [0.5, 0.1, 0.05] {
        let world = sidewall_world(mu);
        let start = ParticleState {
            r: DVec3::new(500.0, 0.55, 500.0),
            v: DVec3::new(1.0, 0.2, 0.0),
            w: DVec3::ZERO,
        };
        let mut sim = Simulation::new(world, &[start]).unwrap();
        let mut hits = Vec::new();
        sim.advance(
            SimTime {
                cycle: 0,
                tau: 40.0,
            },
            &mut |r: &sidewall::engine::CollisionRecord| hits.push(*r),
        )
        .unwrap();
        assert!(hits.len() >= 8);
        // Independent map: state (v_x, v_y, s = R w_z); the wall hit has normal sigma y.
        let (mut vx, mut vy, mut s, mut t) = (1.0f64, 0.2f64, 0.0f64, 0.25f64);
        let (e, b0) = (0.7, 0.35);
        for (k, h) in hits.iter().enumerate() {
            assert_eq!(h.kind, CollisionKind::BallSidewall);
            let sigma = if vy > 0.0 { -1.0 } else { 1.0 };
            let ux = vx + sigma * s;
            let beta = if ux == 0.0 {
                -1.0
            } else {
                f64::min(b0, -1.0 + mu * (1.0 + e) * 3.5 * vy.abs() / ux.abs())
            };
            vx -= 2.0 / 7.0 * (1.0 + beta) * ux;
            s -= sigma * 5.0 / 7.0 * (1.0 + beta) * ux;
            vy *= -e;
            let tk = h.time.absolute(1000.0);
            assert!(
                (tk - t).abs() < 1e-12 * (1.0 + t),
                "mu {mu} hit {k}: t {tk} vs {t}"
            );
            assert!(
                (h.v_i.x - vx).abs() < 1e-12,
                "mu {mu} hit {k}: v_x {} vs {vx}",
                h.v_i.x
            );
            assert!((h.v_i.y - vy).abs() < 1e-12);
            assert!(
                (0.5 * h.w_i.z - s).abs() < 1e-12,
                "mu {mu} hit {k}: R w_z {} vs {s}",
                0.5 * h.w_i.z
            );
            assert!((h.beta - beta).abs() < 1e-12);
            t += 0.1 / vy.abs();
        }
        if mu == 0.5 {
            // The table of docs/physics.md §5.9 (printed to 4-6 digits).
            let table = [
                (0.2500, 0.830000, -0.140000, 0.425000, -0.4050),
                (0.9643, 0.711000, 0.098000, 0.127500, -0.6681),
                (1.9847, 0.627700, -0.068600, 0.335750, -0.5003),
                (3.4424, 0.569390, 0.048020, 0.189975, -0.7882),
            ];
            for (h, &(t, vx, vy, s, beta)) in hits.iter().zip(&table) {
                assert!((h.time.absolute(1000.0) - t).abs() < 1e-4);
                assert!((h.v_i.x - vx).abs() < 1e-6 && (h.v_i.y - vy).abs() < 1e-6);
                assert!((0.5 * h.w_i.z - s).abs() < 1e-6 && (h.beta - beta).abs() < 1e-4);
            }
            for (h, vx) in hits[4..8]
                .iter()
                .zip([0.528573, 0.500001, 0.480001, 0.466001])
            {
                assert!((h.v_i.x - vx).abs() < 1e-6, "{} vs {vx}", h.v_i.x);
            }
        }
    }
}

/// Run a simulation until it has processed at least `collisions` collisions.
fn run_until_collisions(sim: &mut Simulation, collisions: u64) {
    let mut cycle = sim.time().cycle;
    while sim.stats().total_collisions() < collisions {
        cycle += 1;
        sim.advance(SimTime { cycle, tau: 0.0 }, &mut ()).unwrap();
        sim.audit().unwrap();
    }
}

fn conservation_check(sets: &[&str], collisions: u64, tol: f64) {
    let s = setup("monolayer", sets);
    let mut sim = s.simulation().unwrap();
    let e0 = sim.energy().0;
    run_until_collisions(&mut sim, collisions);
    let e1 = sim.energy().0;
    assert!(
        ((e1 - e0) / e0).abs() < tol,
        "energy drift {:e}",
        (e1 - e0) / e0
    );
    assert!(
        sim.ledger().max_rel_error < tol,
        "ledger {:e}",
        sim.ledger().max_rel_error
    );
    assert!(
        sim.stats().min_gap > -1e-9,
        "min gap {:e}",
        sim.stats().min_gap
    );
    assert_eq!(sim.stats().escapes, 0);
}

const ELASTIC: [&str; 6] = [
    "gamma=0",
    "restitution=1",
    "restitution_wall=1",
    "restitution_law=constant",
    "tc=0",
    "min_recoil_speed=0",
];

/// docs/physics.md §5.2: e = 1, mu = 0 in a static box under gravity: energy conserved over 10^6
/// collisions.
#[test]
#[ignore]
fn elastic_smooth_conserves_energy() {
    let mut sets = ELASTIC.to_vec();
    sets.extend(["mu_ball=0", "mu_wall=0"]);
    conservation_check(&sets, 1_000_000, 1e-10);
}

/// docs/physics.md §5.3: e = 1, beta0 = 1, huge mu: perfectly rough and elastic, translational plus
/// rotational energy conserved.
#[test]
#[ignore]
fn elastic_rough_conserves_energy() {
    let mut sets = ELASTIC.to_vec();
    sets.extend([
        "mu_ball=1e9",
        "mu_wall=1e9",
        "beta0=1",
        "initial_spin_rms=100",
    ]);
    conservation_check(&sets, 1_000_000, 1e-10);
}

/// The 1998 code's reversed spin coupling at every wall keeps a perfectly rough elastic gas
/// conservative (it is the physical operator on the opposite spin), and its wall TC with an
/// elastic gas changes nothing but the tangential rule.
#[test]
fn reversed_spin_coupling_conserves_energy_in_the_elastic_rough_limit() {
    let mut sets = ELASTIC.to_vec();
    sets.extend([
        "mu_ball=1e9",
        "mu_wall=1e9",
        "beta0=1",
        "initial_spin_rms=100",
        "sidewall_spin=reversed",
        "bottom_spin=reversed",
        "sidewall_slip=static",
    ]);
    conservation_check(&sets, 50_000, 1e-11);
}

/// Quick version of the conservation checks for a developer's `cargo test`.
#[test]
fn elastic_limits_quick() {
    let mut sets = ELASTIC.to_vec();
    sets.extend(["mu_ball=0", "mu_wall=0"]);
    conservation_check(&sets, 50_000, 1e-11);
    let mut sets = ELASTIC.to_vec();
    sets.extend([
        "mu_ball=1e9",
        "mu_wall=1e9",
        "beta0=1",
        "initial_spin_rms=100",
    ]);
    conservation_check(&sets, 50_000, 1e-11);
}

/// Temperatures (translational, rotational) and collisions per particle along a cooling run.
fn cooling_curve(sets: &[&str], duration: f64) -> Vec<(f64, f64, f64)> {
    let s = setup("cooling", sets);
    let n = s.initial.len() as f64;
    let q_r2 = 0.4 * 0.25;
    let mut curve = Vec::new();
    let mut obs = OnObserve(|o: &sidewall::run::Observation<'_>| {
        let tt = o.states.iter().map(|p| p.v.length_squared()).sum::<f64>() / (3.0 * n);
        let tr = q_r2 * o.states.iter().map(|p| p.w.length_squared()).sum::<f64>() / (3.0 * n);
        let c = 2.0 * o.stats.count(CollisionKind::BallBall) as f64 / n;
        curve.push((c, tt, tr));
    });
    run_ok(&s, &options(duration, 50.0), &mut [&mut obs]);
    curve
}

/// Least-squares slope of y against x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// docs/physics.md §5.4: Haff's law per collision: ln T = ln T0 - (1 - e^2) c / 3, within 3 %.
#[test]
#[ignore]
fn haff_law_smooth_spheres() {
    let curve = cooling_curve(&["n=4000", "restitution=0.9"], 4.0);
    let pts: Vec<(f64, f64)> = curve
        .iter()
        .filter(|p| p.0 > 5.0 && p.0 < 40.0)
        .map(|p| (p.0, p.1.ln()))
        .collect();
    assert!(pts.len() > 20, "too few points: {}", pts.len());
    let k = slope(&pts);
    eprintln!(
        "Haff: slope per collision {k:.6} over {} points (mean field {:.6})",
        pts.len(),
        -(1.0 - 0.81) / 3.0
    );
    let want = -(1.0 - 0.81) / 3.0;
    assert!((k / want - 1.0).abs() < 0.03, "slope {k} vs {want}");
}

/// docs/physics.md §5.5: rough spheres (e = 0.9, beta = 0) reach T_rot / T_tr = 0.573792 within 5 %.
#[test]
#[ignore]
fn rough_spheres_cooling_ratio() {
    // Equipartition at the start: w_rms = v_rms / (R sqrt(q)), R = 0.8 mm.
    let w_rms = 0.1 / (0.8e-3 * 0.4f64.sqrt());
    let w = format!("initial_spin_rms={w_rms}");
    let curve = cooling_curve(
        &["n=4000", "restitution=0.9", "mu_ball=1e9", "beta0=0", &w],
        4.0,
    );
    let r: Vec<f64> = curve
        .iter()
        .filter(|p| p.0 > 15.0 && p.0 < 40.0)
        .map(|p| p.2 / p.1)
        .collect();
    assert!(r.len() > 10, "too few points: {}", r.len());
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    eprintln!(
        "rough cooling: T_rot/T_tr = {mean:.5} over {} frames (mean field 0.573792)",
        r.len()
    );
    assert!((mean / 0.573792 - 1.0).abs() < 0.05, "T_rot/T_tr = {mean}");
}

/// The paper's monolayer for 1000 cycles: no overlaps, no escapes, ledger closed.
#[test]
#[ignore]
fn monolayer_thousand_cycles() {
    for sets in [&[][..], &["compat=bizon1998", "mu_wall=0.2"][..]] {
        let s = setup("monolayer", sets);
        let sum = run_ok(&s, &options(20.0, 0.0), &mut []);
        assert!(sum.min_gap_d > -1e-9, "{sets:?}: min gap {}", sum.min_gap_d);
        assert_eq!(sum.escapes, 0);
        assert!(
            sum.energy_ledger_max_rel_error < 1e-8,
            "{sets:?}: ledger {}",
            sum.energy_ledger_max_rel_error
        );
        assert!(
            sum.events.ball_ball > 0 && sum.events.ball_sidewall > 0 && sum.events.ball_bottom > 0
        );
    }
}

/// Same seed, same build: bitwise identical summaries (but the timings) and collision streams.
#[test]
fn same_seed_same_results() {
    let s = setup("monolayer", &["seed=42"]);
    let mut a = Collisions::default();
    let mut b = Collisions::default();
    let sa = run_ok(&s, &options(0.4, 100.0), &mut [&mut a]);
    let sb = run_ok(&s, &options(0.4, 100.0), &mut [&mut b]);
    assert_eq!(sa.without_timings(), sb.without_timings());
    assert_eq!(a.0.len(), b.0.len());
    for (x, y) in a.0.iter().zip(&b.0) {
        assert_eq!(x, y);
    }
    // Recording-independent: frames do not touch the state.
    let sc = run_ok(&s, &options(0.4, 0.0), &mut []);
    assert_eq!(sa.without_timings(), sc.without_timings());
    let other = setup("monolayer", &["seed=43"]);
    assert_ne!(
        run_ok(&other, &options(0.4, 0.0), &mut []).events,
        sa.events
    );
}
