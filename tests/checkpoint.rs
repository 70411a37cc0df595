//! Checkpoints: a run resumed from a checkpoint taken half way gives bitwise the same results as
//! the uninterrupted run (through the checkpoint file, so its f64s must round-trip exactly).

mod common;

use common::{options, setup, Collisions};
use sidewall::checkpoint::Checkpoint;
use sidewall::engine::Simulation;
use sidewall::run::{run_sim, Observer, Schedule};

fn final_states(sim: &Simulation) -> Vec<[f64; 9]> {
    (0..sim.len())
        .map(|i| {
            let s = sim.state(i);
            [
                s.r.x, s.r.y, s.r.z, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y, s.w.z,
            ]
        })
        .collect()
}

fn resume_matches(scene: &str, sets: &[&str], cycles: u64) {
    let s = setup(scene, sets);
    let f = s.params.frequency;
    let full_opts = options(2.0 * cycles as f64 / f, 200.0);
    // Uninterrupted.
    let mut sim = s.simulation().unwrap();
    let mut all = Collisions::default();
    let full = run_sim(&s, &mut sim, None, &full_opts, &mut [&mut all], None);
    assert!(full.error.is_none(), "{:?}", full.error);
    let full_states = final_states(&sim);

    // First half, checkpoint at the end of it (written to a file and read back).
    let path =
        std::env::temp_dir().join(format!("sidewall-ckpt-{}-{scene}.toml", std::process::id()));
    let mut first = Collisions::default();
    let mut sim = s.simulation().unwrap();
    let mut half_opts = options(full_opts.duration_s, 200.0);
    half_opts.checkpoint_every = cycles;
    let stop = half_opts.stop.clone();
    let mut written = 0;
    let mut write = |sim: &Simulation, sched: &Schedule, obs: &[&mut dyn Observer]| {
        Checkpoint::capture(
            &s,
            sim,
            sched,
            obs,
            (full_opts.duration_s, None),
            200.0,
            false,
        )
        .write(&path)
        .map_err(|e| e.to_string())?;
        written += 1;
        // Stop right after the checkpoint, as a killed run would.
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    };
    let half = run_sim(
        &s,
        &mut sim,
        None,
        &half_opts,
        &mut [&mut first],
        Some(&mut write),
    );
    assert!(half.interrupted);
    assert!(written >= 1);

    // Resume to the end.
    let cp = Checkpoint::read(&path).unwrap();
    let mut second = Collisions::default();
    let (s2, mut sim2, sched) = cp.resume(&path, &mut [&mut second]).unwrap();
    let resumed = run_sim(
        &s2,
        &mut sim2,
        Some(sched),
        &full_opts,
        &mut [&mut second],
        None,
    );
    assert!(
        resumed.error.is_none() && !resumed.interrupted,
        "{:?} {}",
        resumed.error,
        resumed.interrupted
    );
    assert_eq!(resumed.without_timings(), full.without_timings());
    assert_eq!(final_states(&sim2), full_states, "final states differ");
    let mut joined = first.0.clone();
    joined.extend_from_slice(&second.0);
    assert_eq!(joined, all.0, "collision streams differ");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn monolayer_resumes_bitwise() {
    resume_matches("monolayer", &[], 30);
}

#[test]
fn single_and_plate_resume_bitwise() {
    resume_matches("single", &[], 20);
    resume_matches("plate", &[], 20);
}

/// The layer: polydisperse spheres (the radii are in the checkpoint), the plate-only drive,
/// particles renumbered in Morton order at every rebase (the order is in the checkpoint).
#[test]
fn a_small_layer_resumes_bitwise() {
    resume_matches(
        "layer",
        &["n=600", "box_width=10", "polydispersity=0.05"],
        1,
    );
}

/// A checkpoint of another format is refused with a message naming both formats, not with
/// whichever field the reader happens to miss first.
#[test]
fn other_formats_are_named() {
    let s = setup("single", &[]);
    let sim = s.simulation().unwrap();
    let sched = Schedule::starting_at(sim.time(), s.world.period, f64::INFINITY, 1);
    let text = toml::to_string(&Checkpoint::capture(
        &s,
        &sim,
        &sched,
        &[],
        (1.0, None),
        0.0,
        false,
    ))
    .unwrap();
    let dir = std::env::temp_dir().join(format!("sidewall-ckpt-format-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("old.toml");
    let old = text.replace(sidewall::checkpoint::FORMAT, "sidewall-checkpoint/1");
    std::fs::write(&path, old).unwrap();
    let err = Checkpoint::read(&path).unwrap_err().to_string();
    assert!(
        err.contains("sidewall-checkpoint/1") && err.contains(sidewall::checkpoint::FORMAT),
        "{err}"
    );
    std::fs::write(&path, &text).unwrap();
    assert!(Checkpoint::read(&path).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A saved engine state whose particle array does not fit its cell grid (a damaged or edited
/// checkpoint) is refused with an error instead of indexing past the particles later.
#[test]
fn engine_state_with_a_grid_for_other_particles_is_refused() {
    let s = setup("monolayer", &[]);
    let sim = s.simulation().unwrap();
    let mut v = serde_json::to_value(sim.save_state()).unwrap();
    let particles = v["state"]["particles"].as_array_mut().unwrap();
    particles.pop();
    let saved = serde_json::from_value(v).unwrap();
    assert!(Simulation::restore(s.world.clone(), saved).is_err());
    // The unedited state restores.
    let saved = serde_json::from_value(serde_json::to_value(sim.save_state()).unwrap()).unwrap();
    assert!(Simulation::restore(s.world, saved).is_ok());
}

/// With the displacement estimator a sample waits for its second frame; a checkpoint taken while
/// samples are open keeps them, so the resumed run measures exactly what the uninterrupted one
/// does.
#[test]
fn open_displacement_samples_survive_a_checkpoint() {
    use sidewall::analysis::{MeasureOptions, Measurement};
    let s = setup(
        "monolayer",
        &["velocity_estimator=displacement", "warmup_cycles=2"],
    );
    let cycles = 20;
    let duration = 2.0 * cycles as f64 / s.params.frequency;
    let mopts = MeasureOptions::for_run(&s, 2 * cycles, 4);
    let with_samples = |mut o: sidewall::run::RunOptions| {
        o.samples = true;
        o
    };
    let mut full_m = Measurement::new(&s, &mopts).unwrap();
    let mut sim = s.simulation().unwrap();
    let full_opts = with_samples(options(duration, 0.0));
    let full = run_sim(&s, &mut sim, None, &full_opts, &mut [&mut full_m], None);
    assert!(full.error.is_none(), "{:?}", full.error);

    let path = std::env::temp_dir().join(format!("sidewall-ckpt-disp-{}.toml", std::process::id()));
    let mut half_opts = with_samples(options(duration, 0.0));
    half_opts.checkpoint_every = cycles;
    let stop = half_opts.stop.clone();
    let mut open_at_checkpoint = 0;
    let mut write = |sim: &Simulation, sched: &Schedule, obs: &[&mut dyn Observer]| {
        // The first checkpoint comes at the start (cycle 0); stop after the one half way.
        if sim.time().cycle < cycles {
            return Ok(());
        }
        open_at_checkpoint = sched.open.len();
        Checkpoint::capture(&s, sim, sched, obs, (duration, None), 0.0, true)
            .write(&path)
            .map_err(|e| e.to_string())?;
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    };
    let mut first_m = Measurement::new(&s, &mopts).unwrap();
    let mut sim = s.simulation().unwrap();
    let half = run_sim(
        &s,
        &mut sim,
        None,
        &half_opts,
        &mut [&mut first_m],
        Some(&mut write),
    );
    assert!(half.interrupted);
    assert!(
        open_at_checkpoint > 0,
        "the checkpoint at a cycle boundary should hold the sample whose first frame came before it"
    );
    let cp = Checkpoint::read(&path).unwrap();
    let mut second_m = Measurement::new(&s, &mopts).unwrap();
    let (s2, mut sim2, sched) = cp.resume(&path, &mut [&mut second_m]).unwrap();
    let resumed = run_sim(
        &s2,
        &mut sim2,
        Some(sched),
        &full_opts,
        &mut [&mut second_m],
        None,
    );
    assert!(resumed.error.is_none(), "{:?}", resumed.error);
    assert_eq!(second_m.result(), full_m.result());
    let _ = std::fs::remove_file(&path);
}
