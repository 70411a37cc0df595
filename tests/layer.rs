//! The `layer` scene (Bizon et al. 1998's 3-D layer, docs/physics.md §9) on reduced layers that
//! keep the full layer's depth (6 spheres per d^2): the code's set-up, the books of a driven
//! run (energy ledger, overlaps, escapes), determinism and the settled depth of a bed at rest.

mod common;

use common::{options, run_ok, setup, OnObserve};
use sidewall::config::LayerCase;
use sidewall::engine::Drive;
use sidewall::run::{run_sim, Observation};

/// A reduced layer of `n` spheres at the full layer's 6 spheres per d^2.
fn reduced(n: usize) -> [String; 2] {
    let side = (n as f64 / 6.0).sqrt();
    [format!("n={n}"), format!("box_width={side}")]
}

fn sets<'a>(base: &'a [String], more: &[&'a str]) -> Vec<&'a str> {
    base.iter()
        .map(String::as_str)
        .chain(more.iter().copied())
        .collect()
}

#[test]
fn the_layer_is_the_1998_set_up() {
    let s = setup("layer", &[]);
    let p = &s.params;
    assert_eq!(p.case, Some(LayerCase::H));
    assert_eq!((p.n, p.gamma, p.f_star), (60_000, 7.0, Some(0.75)));
    assert_eq!(p.cycles, 308);
    // f* = f sqrt(H/g), H = 5.42 d.
    let f_star = p.frequency * (5.42 * p.diameter / p.gravity).sqrt();
    assert!((f_star - 0.75).abs() < 1e-12);
    let c = &s.world.container;
    assert_eq!(c.drive, Drive::Plate);
    assert_eq!((c.width, c.gap), (100.0, 100.0));
    // The lid: 49.998 cells of d / 0.95 above the plate's lowest position, at rest.
    assert!((c.lid_level(0.3) - (49.998 / 0.95 - c.amp)).abs() < 1e-12);
    assert_eq!(c.lid_level(0.3), c.lid_level(-0.7));
    // A = Gamma g / omega^2 in d.
    assert!((c.amp - 7.0 / (c.omega * c.omega)).abs() < 1e-12);
    // TC off, e = 0.7 with the velocity law, mu = 0.5 everywhere, beta0 = 0.35.
    assert_eq!(s.world.tc.tc, 0.0);
    for m in [s.world.ball, s.world.wall, s.world.bottom] {
        assert_eq!((m.restitution.e_min, m.mu, m.beta0), (0.7, 0.5, 0.35));
    }
    // 1 % polydispersity: diameters uniform in [0.99, 1.01], mean 1, std 0.01/sqrt(3).
    let d: Vec<f64> = s.radii.iter().map(|r| 2.0 * r).collect();
    assert!(d.iter().all(|&d| (0.99..=1.01).contains(&d)));
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
    assert!((mean - 1.0).abs() < 1e-4, "mean diameter {mean}");
    assert!((sd / (0.01 / 3f64.sqrt()) - 1.0).abs() < 0.02, "sd {sd}");
    // The fresh start: at rest across, no spin, v_z summing to zero; above the plate.
    assert!(s
        .initial
        .iter()
        .all(|b| b.v.x == 0.0 && b.v.y == 0.0 && b.w == glam::DVec3::ZERO));
    let sum_vz: f64 = s.initial.iter().map(|b| b.v.z).sum();
    assert!(sum_vz.abs() < 1e-12, "{sum_vz}");
    let lowest = s
        .initial
        .iter()
        .map(|b| b.r.z)
        .fold(f64::INFINITY, f64::min);
    assert!((0.55..0.6).contains(&lowest), "{lowest}");
}

#[test]
fn panels_set_the_drive_and_a_drive_by_hand_drops_the_panel() {
    let s = setup("layer", &["case=a"]);
    assert_eq!(s.params.case, Some(LayerCase::A));
    assert_eq!((s.params.gamma, s.params.f_star), (3.0, Some(0.27)));
    assert_eq!(s.params.cycles, 684);
    let s = setup("layer", &["case=a", "cycles=10"]);
    assert_eq!(s.params.cycles, 10);
    let s = setup("layer", &["gamma=5.5"]);
    assert_eq!(s.params.case, None);
    assert_eq!(s.params.f_star, Some(0.75));
    let s = setup("layer", &["frequency=30"]);
    assert_eq!((s.params.case, s.params.f_star), (None, None));
    assert_eq!(s.params.frequency, 30.0);
}

#[test]
fn a_small_layer_keeps_its_books() {
    let base = reduced(1000);
    let s = setup("layer", &sets(&base, &["cycles=2"]));
    let summary = run_ok(&s, &options(2.0 / s.params.frequency, 0.0), &mut []);
    assert_eq!(summary.escapes, 0);
    assert!(summary.min_gap_d > -1e-9, "overlap {}", summary.min_gap_d);
    assert!(summary.energy_ledger_max_rel_error < 1e-9);
    // Every ball collides, mostly with other balls; the lid is out of reach.
    let e = &summary.events;
    assert!(e.ball_ball > 20 * 1000, "{e:?}");
    assert!(
        e.ball_bottom > 1000 && e.ball_sidewall > 0 && e.ball_endwall > 0,
        "{e:?}"
    );
    assert_eq!(e.ball_lid, 0);
    // Deterministic for a fixed seed.
    let again = run_ok(&s, &options(2.0 / s.params.frequency, 0.0), &mut []);
    assert_eq!(summary.without_timings(), again.without_timings());
}

/// A bed of 2000 spheres at rest on a static plate settles to the layer's depth H = 5.42 d:
/// its bulk packing fraction is that of a random packing of frictional spheres. TC (contact
/// time 5e-4 s, 0.05 sqrt(d/g)) keeps the resting contacts from an inelastic collapse, which
/// the event-driven model cannot pass without it (docs/physics.md §9.3).
#[test]
#[ignore = "seconds in release: CI runs it"]
fn a_bed_at_rest_settles_to_the_layer_depth() {
    let base = reduced(2000);
    let s = setup("layer", &sets(&base, &["gamma=0", "tc=5e-4"]));
    let side = s.world.container.width;
    let mut heights = Vec::new();
    let mut last = OnObserve(|obs: &Observation<'_>| {
        heights = obs.states.iter().map(|b| b.r.z).collect();
    });
    let mut sim = s.simulation().unwrap();
    // Settled after about 1 s (100 sqrt(d/g)): the packing fraction stays within 0.001 from
    // 1.2 s to 2.4 s.
    let summary = run_sim(
        &s,
        &mut sim,
        None,
        &options(1.2, 10.0),
        &mut [&mut last],
        None,
    );
    assert!(summary.error.is_none(), "{:?}", summary.error);
    assert_eq!(heights.len(), 2000);
    // Bulk packing fraction between 1.5 d above the plate and 1.5 d below the free surface.
    let mut z = heights.clone();
    z.sort_by(f64::total_cmp);
    let top = z[(0.98 * z.len() as f64) as usize];
    let (lo, hi) = (1.5, top - 1.5);
    let inside = z.iter().filter(|&&h| h >= lo && h < hi).count();
    let phi = inside as f64 * std::f64::consts::PI / 6.0 / (side * side * (hi - lo));
    // Between random loose (0.55) and random close packing (0.64).
    assert!((0.55..0.64).contains(&phi), "bulk packing fraction {phi}");
    let depth = 2000.0 * std::f64::consts::PI / 6.0 / (side * side * phi);
    eprintln!("bed at rest: bulk packing fraction {phi:.4}, depth {depth:.3} d (H = 5.42 d)");
    assert!(
        (depth / 5.42 - 1.0).abs() < 0.08,
        "depth {depth} d at packing {phi}"
    );
}

mod export {
    use std::sync::atomic::Ordering;

    use super::*;
    use sidewall::plan::{self, execute, Checkpointing, RunLength, RunPlan, Start, TrajectoryPlan};
    use sidewall::run::Observer;
    use sidewall::trajectory;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("sidewall-layer-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Every sample of the run's last cycles, as the engine had them.
    #[derive(Default)]
    struct Samples(Vec<(u64, u32, Vec<[f64; 9]>)>);

    impl Observer for Samples {
        fn observe(&mut self, obs: &Observation<'_>) {
            if let Some(j) = obs.phase {
                let s = obs.states.iter().map(|b| {
                    [
                        b.r.x, b.r.y, b.r.z, b.v.x, b.v.y, b.v.z, b.w.x, b.w.y, b.w.z,
                    ]
                });
                self.0.push((obs.time.cycle, j, s.collect()));
            }
        }
    }

    /// The NPZ holds exactly the states the run had at the 32 phases of its last 2 cycles, the
    /// endpoint, the plate and the collision counts between frames; a run killed in the window
    /// and resumed from its checkpoint writes the same arrays.
    #[test]
    fn the_trajectory_round_trips_and_survives_a_resume() {
        let base = reduced(300);
        let s = setup("layer", &sets(&base, &[]));
        let d = dir("export");
        let path = d.join("t.npz");
        let mut samples = Samples::default();
        let plan = RunPlan {
            trajectory: Some(TrajectoryPlan {
                path: path.clone(),
                cycles: 2,
            }),
            ..RunPlan::new(s.clone(), RunLength::Cycles(3))
        };
        let done = execute(plan, &mut [&mut samples]).unwrap();
        assert!(done.trajectory_written && done.summary.error.is_none());
        let t = trajectory::read(&path).unwrap();
        let n = 300u64;
        let (shape, pos) = t.get("positions").unwrap();
        assert_eq!(shape, [65, n, 3]);
        let (_, vel) = t.get("velocities").unwrap();
        let (_, spin) = t.get("angular_velocities").unwrap();
        // Frames 0..63 are the samples of cycles 1 and 2.
        let window: Vec<_> = samples.0.iter().filter(|(c, _, _)| *c >= 1).collect();
        assert_eq!(window.len(), 64);
        for (k, (_, j, states)) in window.iter().enumerate() {
            assert_eq!(*j as usize, k % 32);
            for (i, b) in states.iter().enumerate() {
                let at = (k * n as usize + i) * 3;
                assert_eq!(&pos[at..at + 3], &b[0..3]);
                assert_eq!(&vel[at..at + 3], &b[3..6]);
                assert_eq!(&spin[at..at + 3], &b[6..9]);
            }
        }
        let (_, phase) = t.get("drive_phase").unwrap();
        assert_eq!(phase[0], 0.0);
        assert_eq!(phase[33], 1.0 / 32.0);
        assert_eq!(phase[64], 0.0);
        let (_, time) = t.get("time").unwrap();
        let period = s.world.period;
        assert!((time[64] - time[0] - 2.0 * period).abs() < 1e-12);
        let (_, z) = t.get("plate_z").unwrap();
        let (_, vz) = t.get("plate_vz").unwrap();
        let c = s.world.container;
        assert!(z[0].abs() < 1e-12 && (vz[0] - c.amp * c.omega).abs() < 1e-12);
        assert!((z[8] - c.amp).abs() < 1e-12, "a quarter cycle up: {}", z[8]);
        let (_, diam) = t.get("diameters").unwrap();
        assert_eq!(diam, s.radii.iter().map(|r| 2.0 * r).collect::<Vec<_>>());
        // Counts between frames add up to the window's collisions of each kind.
        assert_eq!(t.collision_counts.len(), 64 * 3);
        assert!(t.collision_counts.iter().all(|&c| c >= 0));
        let bb: i64 = t.collision_counts.iter().step_by(3).sum();
        assert!(bb > 0);
        // The pattern's phase averages are over the window's two whole cycles: the export's
        // endpoint (frame 64, phase 0 of the end cycle) is in the window, not in phase 0's mean.
        let p = done.summary.patterns.as_ref().unwrap();
        assert_eq!(p["window_frames"], 65);
        let per_phase = p["per_phase"].as_array().unwrap();
        assert_eq!(per_phase.len(), 32);
        assert!(
            per_phase.iter().all(|ph| ph["frames"] == 2),
            "{per_phase:?}"
        );
        assert!(per_phase.iter().all(|ph| ph["wavelength_mean"].is_f64()));

        // Killed at the start of cycle 2 (in the window) right after its checkpoint, resumed.
        let path2 = d.join("t2.npz");
        let ckpt = d.join("c.toml");
        struct StopAt(std::sync::Arc<std::sync::atomic::AtomicBool>);
        impl Observer for StopAt {
            fn observe(&mut self, obs: &Observation<'_>) {
                if obs.time.cycle == 2 && obs.phase == Some(0) {
                    self.0.store(true, Ordering::Relaxed);
                }
            }
        }
        let first = RunPlan {
            trajectory: Some(TrajectoryPlan {
                path: path2.clone(),
                cycles: 2,
            }),
            checkpoint: Some(Checkpointing {
                path: ckpt.clone(),
                every: 1,
            }),
            ..RunPlan::new(s.clone(), RunLength::Cycles(3))
        };
        let mut stop = StopAt(first.stop.clone());
        let part = execute(first, &mut [&mut stop]).unwrap();
        assert!(part.summary.interrupted && !part.trajectory_written);
        assert!(!path2.exists());
        let (s2, start, length) = plan::resume(&ckpt, None, None, 0.0).unwrap();
        assert!(matches!(start, Start::Resume { .. }));
        let second = RunPlan {
            start,
            trajectory: Some(TrajectoryPlan {
                path: path2.clone(),
                cycles: 2,
            }),
            ..RunPlan::new(s2, length)
        };
        let rest = execute(second, &mut []).unwrap();
        assert!(rest.trajectory_written, "{:?}", rest.summary.error);
        assert_eq!(trajectory::read(&path2).unwrap(), t);
        assert_eq!(rest.summary.patterns, done.summary.patterns);
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A finished run continued past the end of its export, with a window that starts where
    /// the old one ended, writes a new export: the states a straight run to the new end has in
    /// the same window. A window that would overlap the finished one is refused, saying so.
    #[test]
    fn a_finished_run_continued_writes_a_new_window() {
        let base = reduced(300);
        let s = setup("layer", &sets(&base, &[]));
        let d = dir("continued");
        let window = |path: &std::path::Path| {
            Some(TrajectoryPlan {
                path: path.to_path_buf(),
                cycles: 2,
            })
        };
        let straight = d.join("straight.npz");
        let plan = RunPlan {
            trajectory: window(&straight),
            ..RunPlan::new(s.clone(), RunLength::Cycles(5))
        };
        assert!(execute(plan, &mut []).unwrap().trajectory_written);

        let ckpt = d.join("c.toml");
        let first = RunPlan {
            trajectory: window(&d.join("first.npz")),
            checkpoint: Some(Checkpointing {
                path: ckpt.clone(),
                every: 1,
            }),
            ..RunPlan::new(s.clone(), RunLength::Cycles(3))
        };
        assert!(execute(first, &mut []).unwrap().trajectory_written);
        let continued = |cycles: u64, npz_cycles: u64, path: &std::path::Path| {
            let (s2, start, length) = plan::resume(&ckpt, Some(cycles), None, 0.0).unwrap();
            let plan = RunPlan {
                start,
                trajectory: Some(TrajectoryPlan {
                    path: path.to_path_buf(),
                    cycles: npz_cycles,
                }),
                ..RunPlan::new(s2, length)
            };
            execute(plan, &mut [])
        };
        let later = d.join("later.npz");
        let run = continued(5, 2, &later).unwrap();
        assert!(run.trajectory_written, "{:?}", run.summary.error);
        assert_eq!(
            trajectory::read(&later).unwrap(),
            trajectory::read(&straight).unwrap()
        );
        let overlapping = continued(5, 3, &d.join("overlap.npz"));
        let message = match overlapping {
            Err(e) => e.to_string(),
            Ok(done) => format!("{:?}", done.summary.error),
        };
        assert!(message.contains("starts at cycle 3 or later"), "{message}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
