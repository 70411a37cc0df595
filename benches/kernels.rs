//! Criterion benches of the engine's hot kernels: pair prediction, the plate root and
//! its pre-filter bound, the Walton collision operator, the event queue, and the cell exit.
//! Each works through a fixed batch of random inputs drawn once from a seeded generator, so
//! that branch prediction sees realistic variety and every run measures the same work.
//!
//! `cargo bench --bench kernels` (whole-scene rates and the accuracy they buy are in
//! `sidewall bench`).

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use sidewall::engine::queue::{EventKind, EventQueue};
use sidewall::physics::collision::{collide_pair, collide_wall, Body, Sphere, Tangential};
use sidewall::predict::plate::{Oscillator, Side};
use sidewall::predict::{interval_exit, pair_time};

const BATCH: usize = 1024;

fn rng() -> Pcg64 {
    Pcg64::seed_from_u64(2004)
}

fn vec3(rng: &mut Pcg64, scale: f64) -> DVec3 {
    DVec3::new(
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
    )
}

fn pair_prediction(c: &mut Criterion) {
    let mut r = rng();
    // Neighbours within a cell or two, about half of them approaching.
    let inputs: Vec<(DVec3, DVec3)> = (0..BATCH)
        .map(|_| {
            let mut dr = vec3(&mut r, 2.5);
            if dr.length() < 1.0 {
                dr = dr.normalize_or(DVec3::X) * 1.01;
            }
            (dr, vec3(&mut r, 1.0))
        })
        .collect();
    let mut g = c.benchmark_group("pair_time");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("random neighbours", |b| {
        b.iter(|| {
            let mut hits = 0.0;
            for &(dr, dv) in &inputs {
                if let Some(s) = pair_time(black_box(dr), black_box(dv), 1.0) {
                    hits += s;
                }
            }
            hits
        })
    });
    g.finish();
}

fn plate_root(c: &mut Criterion) {
    let o = Oscillator::paper(1e-13);
    let mut r = rng();
    // Balls in and just above the plate's band, falling or rising: the states the engine
    // searches from.
    let inputs: Vec<(f64, f64, f64)> = (0..BATCH)
        .map(|_| {
            let phase = r.random_range(0.0..TAU);
            let z = 0.5 + o.amp * phase.sin() + r.random_range(0.0..1.5f64).powi(2);
            (z, r.random_range(-3.0..3.0), phase)
        })
        .collect();
    let mut g = c.benchmark_group("plate");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("first_contact", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for &(z, w, ph) in &inputs {
                if let Some(s) = o.first_contact(Side::Plate, 0.5, black_box(z), w, ph, false) {
                    sum += s;
                }
            }
            sum
        })
    });
    g.bench_function("contact_bound", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for &(z, w, ph) in &inputs {
                sum += o.plate_contact_bound(0.5, black_box(z), w, ph, false);
            }
            sum
        })
    });
    g.finish();
}

fn collision_operator(c: &mut Criterion) {
    let mut r = rng();
    let walton = Tangential::Walton {
        mu: 0.5,
        beta0: 0.35,
    };
    let pairs: Vec<(Body, Body, DVec3)> = (0..BATCH)
        .map(|_| {
            let n = vec3(&mut r, 1.0).normalize_or(DVec3::X);
            let a = Body {
                v: vec3(&mut r, 1.0) - n,
                w: vec3(&mut r, 1.0),
            };
            let b = Body {
                v: vec3(&mut r, 1.0) + n,
                w: vec3(&mut r, 1.0),
            };
            (a, b, n)
        })
        .collect();
    let mut g = c.benchmark_group("collision");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("pair, Walton", |b| {
        b.iter(|| {
            let mut de = 0.0;
            for &(mut a, mut bb, n) in &pairs {
                if let Some(o) = collide_pair(
                    &mut a,
                    &mut bb,
                    Sphere::UNIT,
                    Sphere::UNIT,
                    n,
                    |_| 0.7,
                    walton,
                ) {
                    de += o.d_energy;
                }
            }
            de
        })
    });
    g.bench_function("sidewall, Walton", |b| {
        b.iter(|| {
            let mut de = 0.0;
            for &(mut a, _, _) in &pairs {
                let n = if a.v.y < 0.0 { DVec3::Y } else { -DVec3::Y };
                let wall = DVec3::new(0.0, 0.0, 0.3);
                if let Some(o) = collide_wall(&mut a, Sphere::UNIT, n, wall, |_| 0.7, walton) {
                    de += o.d_energy;
                }
            }
            de
        })
    });
    g.finish();
}

/// The engine's queue pattern: take the first event, set that particle's next one later.
fn queue(c: &mut Criterion) {
    let mut g = c.benchmark_group("queue");
    for n in [130usize, 10_000] {
        let mut r = rng();
        let mut q = EventQueue::with_particles(n);
        for i in 0..n {
            q.push(r.random_range(0.0..1.0), i as u32, EventKind::Recheck);
        }
        // Gaps drawn up front: the bench times the queue, not the generator.
        let gaps: Vec<f64> = (0..BATCH)
            .map(|_| r.random_range(0.0..2.0) / n as f64 * 10.0)
            .collect();
        g.throughput(Throughput::Elements(BATCH as u64));
        g.bench_function(format!("first + replace, N = {n}"), |b| {
            b.iter_batched_ref(
                || q.clone(),
                |q| {
                    for &gap in &gaps {
                        if let Some(ev) = q.first() {
                            q.push(ev.time + gap, ev.i, EventKind::Recheck);
                        }
                    }
                },
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

fn cell_exit(c: &mut Criterion) {
    let mut r = rng();
    let inputs: Vec<(f64, f64)> = (0..BATCH)
        .map(|_| (r.random_range(0.0..1.0), r.random_range(-2.0..2.0)))
        .collect();
    let mut g = c.benchmark_group("cell");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("interval_exit, gravity", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for &(p, v) in &inputs {
                if let Some((s, _)) = interval_exit(black_box(p), v, -1.0, 0.0, 1.0) {
                    sum += s;
                }
            }
            sum
        })
    });
    g.finish();
}

criterion_group!(
    kernels,
    pair_prediction,
    plate_root,
    collision_operator,
    queue,
    cell_exit
);
criterion_main!(kernels);
