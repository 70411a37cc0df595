//! The `bizon1998` model against the 1998 Bizon et al. code itself: single collisions driven
//! through that code's own `ballwall()` and `ballball()` and through sidewall's contact rules
//! (`engine::contact`, what the engine calls), which must agree to 1e-12 relative.
//!
//! How the literals were produced: the code of the public repository cbizon/granular_benchmark
//! (`original/modern-port/` completed from `original_1998/` and `pristine/` with the hunks of
//! `PORT_CHANGES.diff`, as released: no physics fix applied) was built outside this repository
//! with the TC model switched on (`#define LUDING 1`, the `lasttime` and `cutoff` fields added)
//! and a small driver that sets up one ball (and a wall or a second ball), calls the code's
//! collision routine, and prints the states with `%.17g`. The driver works in sidewall's reduced
//! units (ball diameter 1 cell, G = 1, `VMIN = 1`, plate `Ampl`, `Omega` and `cutoff` from
//! d = 1.6 mm, g = 9.81 m/s^2, f = 50 Hz, Gamma = 20, t_c = 3.7e-4 s), so no unit conversion
//! is left but the axes: the code's x (across the gap) is sidewall's y and its y is sidewall's
//! x. That swap is a reflection, under which the spin, an axial vector, also changes sign.
//! Parameters: e = 0.7 with the velocity law for balls and walls, mu_b = 0.5, beta0 = 0.35,
//! mu_w as given per case.

// The literals are the 1998 code's output as printed (`%.17g`), digit for digit.
#![allow(clippy::excessive_precision)]

mod common;

use glam::DVec3;
use sidewall::engine::contact::{pair_contact, wall_contact};
use sidewall::engine::{WallId, World};
use sidewall::physics::collision::{Body, Sphere};

/// A vector of the 1998 code in sidewall's axes.
fn vec_c(v: [f64; 3]) -> DVec3 {
    DVec3::new(v[1], v[0], v[2])
}

/// An angular velocity of the 1998 code in sidewall's axes (the swap of x and y reflects it).
fn spin_c(w: [f64; 3]) -> DVec3 {
    -vec_c(w)
}

fn world(mu_wall: f64) -> World {
    common::setup(
        "monolayer",
        &["compat=bizon1998", &format!("mu_wall={mu_wall}")],
    )
    .world
}

fn assert_close(what: &str, got: DVec3, want: DVec3) {
    let scale = want.abs().max_element().max(1e-300);
    let err = (got - want).abs().max_element() / scale;
    assert!(
        err <= 1e-12,
        "{what}: sidewall {got:?} vs the 1998 code {want:?} (relative error {err:.2e})"
    );
}

/// A long time before anything: no previous collision.
const LONG_AGO: f64 = -1e300;

struct WallCase {
    name: &'static str,
    mu_wall: f64,
    wall: WallId,
    t: f64,
    t_last: f64,
    v: [f64; 3],
    w: [f64; 3],
    v_after: [f64; 3],
    w_after: [f64; 3],
    tc: bool,
}

fn check_wall(c: &WallCase) {
    let world = world(c.mu_wall);
    let phase = world.container.omega * c.t;
    let body = Body {
        v: vec_c(c.v),
        w: spin_c(c.w),
    };
    let out = wall_contact(&world, c.wall, body, Sphere::UNIT, phase, c.t, c.t_last);
    assert!(out.outcome.is_some(), "{}: not approaching", c.name);
    assert_eq!(out.tc, c.tc, "{}: TC", c.name);
    assert_close(
        &format!("{} velocity", c.name),
        out.body.v,
        vec_c(c.v_after),
    );
    assert_close(&format!("{} spin", c.name), out.body.w, spin_c(c.w_after));
}

/// A ball hits a sidewall, sliding: TC makes it elastic (the 1998 code's test always passes at
/// side walls) and keeps Walton's beta; the slip ignores the box motion; the spin coupling is
/// reversed. (The code's wall at low x, normal -x: sidewall's front sidewall.)
#[test]
fn sidewall_sliding_with_spin() {
    check_wall(&WallCase {
        name: "sidewall sliding",
        mu_wall: 0.075,
        wall: WallId::SideFront,
        t: 0.2,
        t_last: LONG_AGO,
        v: [-0.3, 0.8, 0.1],
        w: [0.7, -1.1, 0.4],
        v_after: [0.3, 0.76227003726647136, 0.075475524223206358],
        w_after: [0.7, -0.97737762111603188, 0.21135018633235664],
        tc: true,
    });
}

/// The same in the sticking branch (beta = beta0), at the other sidewall.
#[test]
fn sidewall_sticking_with_spin() {
    check_wall(&WallCase {
        name: "sidewall sticking",
        mu_wall: 1.0,
        wall: WallId::SideBack,
        t: 0.2,
        t_last: LONG_AGO,
        v: [0.25, -0.05, 0.02],
        w: [0.3, 0.2, -0.6],
        v_after: [-0.25, -0.14642857142857146, -0.026285714285714298],
        w_after: [0.3, -0.031428571428571472, -0.11785714285714277],
        tc: true,
    });
}

/// A ball at an end wall (the code's wall at high y: sidewall's right end wall).
#[test]
fn end_wall() {
    check_wall(&WallCase {
        name: "end wall",
        mu_wall: 0.2,
        wall: WallId::EndRight,
        t: 0.1,
        t_last: LONG_AGO,
        v: [0.05, 0.9, -0.7],
        w: [-0.4, 0.9, 1.3],
        v_after: [-0.22000000000000008, -0.9, -0.50714285714285712],
        w_after: [-1.3642857142857143, 0.9, -0.050000000000000266],
        tc: true,
    });
}

/// A ball hits the moving plate 0.01 after its previous collision (within t_c = 0.02897): TC
/// makes it elastic relative to the plate, Walton's beta stays (with e = 1), and the spin
/// coupling is reversed (the code as released, before the physics-fixes patch).
#[test]
fn moving_plate_with_tc() {
    check_wall(&WallCase {
        name: "plate with TC",
        mu_wall: 0.5,
        wall: WallId::Bottom,
        t: 0.3,
        t_last: 0.29,
        v: [0.05, 0.6, -0.4],
        w: [1.2, -0.5, 0.8],
        v_after: [0.12714285714285717, 0.6, 3.9787716802974207],
        w_after: [1.2, -0.11428571428571421, 0.8],
        tc: true,
    });
}

/// The plate again, long after the ball's previous collision: e from the velocity law on the
/// speed relative to the plate.
#[test]
fn moving_plate_without_tc() {
    check_wall(&WallCase {
        name: "plate without TC",
        mu_wall: 0.5,
        wall: WallId::Bottom,
        t: 0.3,
        t_last: -0.2,
        v: [-0.02, -0.3, -1.3],
        w: [0.6, 0.2, -0.9],
        v_after: [
            -0.050857142857142865,
            -0.068571428571428533,
            3.9519559282528078,
        ],
        w_after: [-0.55714285714285727, 0.045714285714285707, -0.9],
        tc: false,
    });
}

struct PairCase {
    t_last: f64,
    ra: [f64; 3],
    rb: [f64; 3],
    va: [f64; 3],
    wa: [f64; 3],
    vb: [f64; 3],
    wb: [f64; 3],
    after: [[f64; 3]; 4],
    tc: bool,
}

fn check_pair(name: &str, c: &PairCase) {
    let world = world(0.075);
    let (ra, rb) = (vec_c(c.ra), vec_c(c.rb));
    let n = (ra - rb).normalize();
    let a = Body {
        v: vec_c(c.va),
        w: spin_c(c.wa),
    };
    let b = Body {
        v: vec_c(c.vb),
        w: spin_c(c.wb),
    };
    let (a, b, out, tc) =
        pair_contact(&world, a, b, (Sphere::UNIT, Sphere::UNIT), n, 1.0, c.t_last);
    assert!(out.is_some(), "{name}: not approaching");
    assert_eq!(tc, c.tc, "{name}: TC");
    assert_close(&format!("{name} v_a"), a.v, vec_c(c.after[0]));
    assert_close(&format!("{name} w_a"), a.w, spin_c(c.after[1]));
    assert_close(&format!("{name} v_b"), b.v, vec_c(c.after[2]));
    assert_close(&format!("{name} w_b"), b.w, spin_c(c.after[3]));
}

const RA: [f64; 3] = [0.52, 10.3, 10.4];
const RB: [f64; 3] = [0.46981396687710286, 11.293683455833365, 10.500372066245795];

/// A pair 0.01 after the balls' previous collisions: TC makes it elastic and smooth
/// (e = 1, beta = -1): the spins do not change.
#[test]
fn pair_with_tc() {
    check_pair(
        "pair with TC",
        &PairCase {
            t_last: 0.99,
            ra: RA,
            rb: RB,
            va: [0.01, 0.5, -0.2],
            wa: [0.3, -0.2, 0.5],
            vb: [-0.02, -0.4, 0.1],
            wb: [-0.1, 0.4, 0.2],
            after: [
                [
                    0.053295385855329426,
                    -0.35724863993552347,
                    -0.28659077171065772,
                ],
                [0.3, -0.2, 0.5],
                [
                    -0.063295385855329428,
                    0.45724863993552345,
                    0.18659077171065772,
                ],
                [-0.1, 0.4, 0.2],
            ],
            tc: true,
        },
    );
}

/// The same pair without TC: e(v) and Walton's beta with mu_b = 0.5.
#[test]
fn pair_without_tc() {
    check_pair(
        "pair without TC",
        &PairCase {
            t_last: 0.5,
            ra: RA,
            rb: RB,
            va: [0.01, 0.5, -0.2],
            wa: [0.3, -0.2, 0.5],
            vb: [-0.02, -0.4, 0.099999999999999978],
            wb: [-0.1, 0.4, 0.2],
            after: [
                [
                    0.098484377250496732,
                    -0.24506578847872451,
                    -0.22053903637712668,
                ],
                [
                    0.5718724601597569,
                    -0.16074706492415061,
                    0.24733217282897013,
                ],
                [
                    -0.10848437725049674,
                    0.34506578847872449,
                    0.12053903637712665,
                ],
                [
                    0.17187246015975691,
                    0.43925293507584939,
                    -0.052667827171029857,
                ],
            ],
            tc: false,
        },
    );
}

/// The stated model differs from the code exactly where the code's behaviours are: with
/// `compat = none` the sidewall case loses normal velocity (no TC at a first collision),
/// feels the box velocity in its slip and turns its spin the physical way.
#[test]
fn the_stated_model_differs_from_the_code() {
    let world = common::setup("monolayer", &["mu_wall=0.075"]).world;
    let body = Body {
        v: vec_c([-0.3, 0.8, 0.1]),
        w: spin_c([0.7, -1.1, 0.4]),
    };
    let out = wall_contact(
        &world,
        WallId::SideFront,
        body,
        Sphere::UNIT,
        0.2 * world.container.omega,
        0.2,
        LONG_AGO,
    );
    assert!(!out.tc);
    let o = out.outcome.expect("approaching");
    assert!(o.e < 0.9, "e(0.3) = {}", o.e);
    assert!((out.body.v.y - o.e * 0.3).abs() < 1e-12);
}

/// `compat = bizon1998` sets the five behaviour keys, a key given explicitly wins, and without
/// `compat` they keep the stated model's values.
#[test]
fn compat_sets_the_behaviour_keys_and_explicit_keys_win() {
    let p = common::setup("monolayer", &["compat=bizon1998"]).params;
    let text = toml::to_string(&p).unwrap();
    for line in [
        "tc_walls = \"always\"",
        "tc_tangential_bottom = \"walton\"",
        "sidewall_slip = \"static\"",
        "sidewall_spin = \"reversed\"",
        "bottom_spin = \"reversed\"",
    ] {
        assert!(text.contains(line), "compat = bizon1998 should set {line}");
    }
    let q = common::setup("monolayer", &["compat=bizon1998", "sidewall_slip=moving"]).params;
    assert_eq!(q.sidewall_slip, sidewall::config::WallSlip::Moving);
    assert_eq!(q.tc_walls, sidewall::physics::model::TcWalls::Always);
    let none = common::setup("monolayer", &[]).params;
    assert_eq!(none.compat, sidewall::config::Compat::Stated);
    assert!(none.tc_tangential_bottom.is_none());
}
