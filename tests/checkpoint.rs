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
    resume_matches_from(scene, sets, cycles, false);
}

/// [`resume_matches`]; with `format_2`, through the checkpoint rewritten as format 2 wrote it
/// (the engine's state written out in TOML, not packed).
fn resume_matches_from(scene: &str, sets: &[&str], cycles: u64, format_2: bool) {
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
    let path = std::env::temp_dir().join(format!(
        "sidewall-ckpt-{}-{scene}{}.toml",
        std::process::id(),
        if format_2 { "-format-2" } else { "" }
    ));
    let mut first = Collisions::default();
    let mut sim = s.simulation().unwrap();
    let mut half_opts = options(full_opts.duration_s, 200.0);
    half_opts.checkpoint_every = cycles;
    let stop = half_opts.stop.clone();
    let mut written = 0;
    let mut engine_written_out = None;
    let mut write = |sim: &Simulation, sched: &Schedule, obs: &[&mut dyn Observer]| {
        engine_written_out = Some(toml::Value::try_from(sim.save_state()).unwrap());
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
    let text = std::fs::read_to_string(&path).unwrap();
    let mut table: toml::Table = toml::from_str(&text).unwrap();
    assert!(table["engine"].is_str(), "the engine's state is not packed");
    if format_2 {
        table.insert("format".into(), "sidewall-checkpoint/2".into());
        table.insert("engine".into(), engine_written_out.unwrap());
        std::fs::write(&path, toml::to_string(&table).unwrap()).unwrap();
    }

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

/// A damaged or edited engine state is refused on restore with an error that names what is
/// wrong, never a panic later (an event naming particle 7000000 of 130 used to index past the
/// queue) nor a run that goes on with a NaN until the escape check stops it.
#[test]
fn damaged_engine_states_are_refused_naming_the_fault() {
    use sidewall::engine::EngineState;
    use toml::Value;
    let s = setup("monolayer", &[]);
    let mut sim = s.simulation().unwrap();
    // A few cycles in, so that particles have moved between cells and events of every kind
    // are queued.
    let opts = options(3.0 / s.params.frequency, 0.0);
    assert!(run_sim(&s, &mut sim, None, &opts, &mut [], None)
        .error
        .is_none());
    let good = Value::try_from(sim.save_state()).unwrap();
    let n = sim.len() as i64;
    fn particle(v: &mut Value, i: usize) -> &mut toml::Table {
        v["state"]["particles"][i].as_table_mut().unwrap()
    }
    fn event(v: &mut Value, i: usize) -> &mut toml::Table {
        v["events"][i].as_table_mut().unwrap()
    }
    fn first_pair(v: &Value) -> usize {
        v["events"]
            .as_array()
            .unwrap()
            .iter()
            .position(|e| e["kind"].get("Pair").is_some())
            .expect("a queued pair collision")
    }
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "an event of a particle that does not exist",
            Box::new(|v| {
                event(v, 0).insert("i".into(), Value::Integer(7_000_000));
            }),
            "names particle 7000000; there are 130",
        ),
        (
            "a NaN position",
            Box::new(|v| {
                particle(v, 3)["r"].as_array_mut().unwrap()[0] = Value::Float(f64::NAN);
            }),
            "particle 3 has a non-finite position",
        ),
        (
            "an infinite spin",
            Box::new(|v| {
                particle(v, 5)["w"].as_array_mut().unwrap()[2] = Value::Float(f64::INFINITY);
            }),
            "particle 5 has a non-finite",
        ),
        (
            "a zero radius",
            Box::new(|v| {
                particle(v, 2).insert("radius".into(), Value::Float(0.0));
            }),
            "particle 2 has radius 0",
        ),
        (
            "one particle fewer than the grid has lists for",
            Box::new(|v| {
                v["state"]["particles"].as_array_mut().unwrap().pop();
            }),
            "129",
        ),
        (
            "a particle recorded in another cell than its list",
            Box::new(|v| {
                let c = particle(v, 0)["cell"].as_array_mut().unwrap();
                let x = c[0].as_integer().unwrap();
                c[0] = Value::Integer(if x > 0 { x - 1 } else { x + 1 });
            }),
            "records cell",
        ),
        (
            "a cell outside the grid",
            Box::new(|v| {
                particle(v, 0)["cell"].as_array_mut().unwrap()[2] = Value::Integer(100_000);
            }),
            "outside the grid",
        ),
        (
            "two events of one particle",
            Box::new(|v| {
                let i = v["events"][0]["i"].clone();
                event(v, 1).insert("i".into(), i);
            }),
            "has two queued events",
        ),
        (
            "a collision partner that does not exist",
            Box::new(move |v| {
                let k = first_pair(v);
                let kind = event(v, k)["kind"].as_table_mut().unwrap();
                kind["Pair"]
                    .as_table_mut()
                    .unwrap()
                    .insert("j".into(), Value::Integer(n));
            }),
            "names partner 130",
        ),
        (
            "a particle order that is not a permutation",
            Box::new(move |v| {
                let ids: Vec<Value> = (0..n).map(|k| Value::Integer(k.min(n - 2))).collect();
                v["state"]
                    .as_table_mut()
                    .unwrap()
                    .insert("ids".into(), Value::Array(ids));
            }),
            "not a permutation",
        ),
        (
            "a particle order of another length",
            Box::new(|v| {
                let ids: Vec<Value> = (0..7).map(Value::Integer).collect();
                v["state"]
                    .as_table_mut()
                    .unwrap()
                    .insert("ids".into(), Value::Array(ids));
            }),
            "lists 7 particles, not 130",
        ),
        (
            "a NaN clock",
            Box::new(|v| {
                v["state"]
                    .as_table_mut()
                    .unwrap()
                    .insert("now".into(), Value::Float(f64::NAN));
            }),
            "the clock reads NaN",
        ),
    ];
    for (what, edit, needle) in cases {
        let mut v = good.clone();
        edit(&mut v);
        let saved: EngineState = v.try_into().unwrap();
        let err = match Simulation::restore(s.world.clone(), saved) {
            Ok(_) => panic!("{what}: restored"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains(needle),
            "{what}: `{err}` does not say `{needle}`"
        );
    }
    // The unedited state restores and continues.
    let saved: EngineState = good.try_into().unwrap();
    let mut again = Simulation::restore(s.world.clone(), saved).unwrap();
    let opts = options(4.0 / s.params.frequency, 0.0);
    assert!(run_sim(&s, &mut again, None, &opts, &mut [], None)
        .error
        .is_none());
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

/// A checkpoint of format 2 (the engine's state written out, before it was packed) still
/// resumes, bitwise: the layer's radii and Morton order included.
#[test]
fn a_checkpoint_of_format_2_resumes_bitwise() {
    resume_matches_from(
        "layer",
        &["n=600", "box_width=10", "polydispersity=0.05"],
        1,
        true,
    );
}
