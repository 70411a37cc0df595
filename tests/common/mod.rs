//! Helpers shared by the integration tests: scenes from overrides, runs with observers.
#![allow(dead_code)]

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use sidewall::config::parse_set;
use sidewall::run::{run, Observation, Observer, RunOptions, Summary};
use sidewall::scene::{self, Setup};

/// Build scene `name` with `key=value` overrides.
pub fn setup(name: &str, sets: &[&str]) -> Setup {
    let info = scene::find(name).expect("scene exists");
    let mut t = toml::Table::new();
    for s in sets {
        let (k, v) = parse_set(s).expect("valid --set");
        t.insert(k, v);
    }
    let p = (info.defaults)()
        .with_overrides(&t)
        .expect("valid overrides");
    scene::build(info, &p).expect("scene builds")
}

pub fn options(duration_s: f64, frame_rate: f64) -> RunOptions {
    RunOptions {
        duration_s,
        frame_rate,
        samples: false,
        progress: false,
        stop: Arc::new(AtomicBool::new(false)),
        checkpoint_every: 0,
    }
}

/// Run and return the summary; panics if the run failed.
pub fn run_ok(setup: &Setup, opts: &RunOptions, observers: &mut [&mut dyn Observer]) -> Summary {
    let s = run(setup, opts, observers).expect("valid initial state");
    assert!(s.error.is_none(), "run failed: {:?}", s.error);
    s
}

/// An observer that records every collision.
#[derive(Default)]
pub struct Collisions(pub Vec<sidewall::engine::CollisionRecord>);

impl Observer for Collisions {
    fn collision(&mut self, r: &sidewall::engine::CollisionRecord) {
        self.0.push(*r);
    }
}

/// An observer that calls a closure at every observation.
pub struct OnObserve<F: FnMut(&Observation<'_>)>(pub F);

impl<F: FnMut(&Observation<'_>)> Observer for OnObserve<F> {
    fn observe(&mut self, obs: &Observation<'_>) {
        (self.0)(obs)
    }
}
