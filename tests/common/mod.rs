//! Helpers shared by the integration tests: scenes from overrides, runs with observers.
#![allow(dead_code)]

use sidewall::config::parse_set;
use sidewall::engine::World;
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
        frame_rate,
        ..RunOptions::new(duration_s)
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

/// A closed static box without gravity, constant restitution `e`, beta0 = 0.35, TC off, no
/// recoil floor: the bare engine for hand-built initial states. Ball friction `mu_ball`, wall
/// friction `mu_wall`.
pub fn bare_world(
    size: [f64; 3],
    e: f64,
    mu_ball: f64,
    mu_wall: f64,
    pairs: bool,
    period: f64,
) -> World {
    let mut w = World::closed_box(size[0], size[1], size[2]);
    for (material, mu) in [
        (&mut w.ball, mu_ball),
        (&mut w.wall, mu_wall),
        (&mut w.bottom, mu_wall),
    ] {
        material.restitution.e_min = e;
        material.mu = mu;
    }
    World { pairs, period, ..w }
}
