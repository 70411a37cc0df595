//! Every fast path of the engine against its slow, obviously correct reference: the
//! same scene run both ways must give the same collisions, in the same order, with the same
//! results. Where the fast path only changes when work is done (not the arithmetic), the
//! results are required to be bitwise equal.

mod common;

use common::{options, run_ok, setup, Collisions};
use sidewall::engine::CollisionKind;

/// Every collision of scene `name` with the overrides, run for `seconds`.
fn collisions(name: &str, sets: &[&str], seconds: f64) -> Vec<sidewall::engine::CollisionRecord> {
    let s = setup(name, sets);
    let mut log = Collisions::default();
    run_ok(&s, &options(seconds, 0.0), &mut [&mut log]);
    log.0
}

/// [`collisions`] with the overrides and one more setting.
fn collisions_with(
    name: &str,
    sets: &[&str],
    extra: &str,
    seconds: f64,
) -> Vec<sidewall::engine::CollisionRecord> {
    let mut v = sets.to_vec();
    v.push(extra);
    collisions(name, &v, seconds)
}

fn assert_same(
    fast: &[sidewall::engine::CollisionRecord],
    slow: &[sidewall::engine::CollisionRecord],
) {
    if let Some(k) = (0..fast.len().min(slow.len())).find(|&k| fast[k] != slow[k]) {
        panic!(
            "collision {k} of {} differs:\n fast {:?}\n slow {:?}",
            slow.len(),
            fast[k],
            slow[k]
        );
    }
    assert_eq!(fast.len(), slow.len(), "different numbers of collisions");
}

/// The plate pre-filter (a lower bound on the contact time, the exact root searched only when
/// it could be the ball's next event) against searching the root after every change, on the
/// paper's monolayer (across many clock rebases) and on single balls bouncing on the plate.
#[test]
fn plate_prefilter_changes_nothing() {
    let cases: [(&str, &[&str], f64); 4] = [
        ("monolayer", &[], 3.0),
        ("monolayer", &["gamma=3", "n=300"], 1.0),
        ("plate", &["gamma=5"], 20.0),
        ("plate", &["gamma=20", "restitution=0.9"], 120.0),
    ];
    for (name, sets, seconds) in cases {
        let fast = collisions_with(name, sets, "plate_prefilter=true", seconds);
        let slow = collisions_with(name, sets, "plate_prefilter=false", seconds);
        let bottom = slow
            .iter()
            .filter(|r| r.kind == CollisionKind::BallBottom)
            .count();
        assert!(
            bottom > 100,
            "{name} {sets:?}: only {bottom} plate collisions"
        );
        assert_same(&fast, &slow);
        eprintln!(
            "{name} {sets:?}: {} collisions identical ({bottom} on the plate)",
            slow.len()
        );
    }
}

/// The calendar queue against the plain binary heap: the same events in the same order, so
/// bitwise equal collisions, on the paper's monolayer (calendar forced on, many clock
/// rebases, each of which rebuilds the calendar) and at N = 5000, where `auto` picks it.
#[test]
fn calendar_queue_changes_nothing() {
    let cases: [(&[&str], &str, f64); 2] = [
        (&[], "event_queue=calendar", 3.0),
        (&["n=5000", "box_width=1846"], "event_queue=auto", 0.1),
    ];
    for (sets, fast_flag, seconds) in cases {
        let fast = collisions_with("monolayer", sets, fast_flag, seconds);
        let slow = collisions_with("monolayer", sets, "event_queue=heap", seconds);
        assert!(
            slow.len() > 50_000,
            "{sets:?}: only {} collisions",
            slow.len()
        );
        assert_same(&fast, &slow);
        eprintln!("{sets:?} {fast_flag}: {} collisions identical", slow.len());
    }
}

/// The first `k` collisions of two runs that may differ by round-off: the same collisions (a
/// pair may be found from either side), at the same times, places and outcomes to 1e-9.
fn assert_close_prefix(
    name: &str,
    a_run: &[sidewall::engine::CollisionRecord],
    b_run: &[sidewall::engine::CollisionRecord],
    k: usize,
) {
    assert!(
        a_run.len() >= k && b_run.len() >= k,
        "{name}: too few collisions"
    );
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
    let pair = |r: &sidewall::engine::CollisionRecord| {
        let j = r.j.unwrap_or(r.i);
        (r.i.min(j), r.i.max(j))
    };
    for (n, (a, b)) in a_run.iter().zip(b_run).take(k).enumerate() {
        let mut same = a.kind == b.kind
            && pair(a) == pair(b)
            && a.wall == b.wall
            && a.time.cycle == b.time.cycle
            && close(a.time.tau, b.time.tau)
            && close(a.vn, b.vn)
            && (0..3).all(|c| close(a.point[c], b.point[c]));
        // The post-collision velocity is that of ball i: comparable when both found the pair
        // from the same side.
        if a.i == b.i {
            same &= (0..3).all(|c| close(a.v_i[c], b.v_i[c]) && close(a.w_i[c], b.w_i[c]));
        }
        assert!(same, "{name}: collision {n} differs:\n {a:?}\n {b:?}");
    }
}

/// The cell grid against checking every pair: with `cell_factor` larger than the box there is
/// one cell and no crossing, so every ball is every ball's neighbour. The runs predict at
/// different moments (the grid also at crossings), so pair times agree to round-off, not bit
/// for bit, and chaos amplifies the difference; the comparison covers the first 400
/// collisions (about three per ball), well before it reaches 1e-9 (near 1000 here).
#[test]
fn grid_matches_all_pairs() {
    for (name, sets) in [("monolayer", vec!["n=130"]), ("cooling", vec!["n=300"])] {
        let grid = collisions_with(name, &sets, "cell_factor=1", 0.5);
        let all = collisions_with(name, &sets, "cell_factor=1000", 0.5);
        assert_close_prefix(name, &grid, &all, 400);
    }
}

/// The plate's band-entry events (a ball far above the plate waits for the time it enters the
/// plate's band before its plate root is searched; the event moves its stored state to that
/// time) and the pre-filter, against searching the plate root after every change: the same
/// collisions to round-off, as for the grid. The monolayer for its first 400 collisions; the
/// single ball rattling between the sidewalls, whose sidewall collisions high above the plate
/// make a band entry every flight, for its first 60 (a ball bouncing on a plate at Gamma = 20
/// is chaotic too: the difference reaches 1e-9 near its 90th collision).
#[test]
fn band_entry_matches_searching_every_time() {
    for (scene, seconds, count) in [("monolayer", 1.0, 400), ("single", 20.0, 60)] {
        let fast = collisions(scene, &[], seconds);
        let slow = collisions(
            scene,
            &["plate_band_entry=false", "plate_prefilter=false"],
            seconds,
        );
        let bottom = fast
            .iter()
            .take(count)
            .filter(|r| r.kind == CollisionKind::BallBottom)
            .count();
        eprintln!("{scene}: {count} collisions compared, {bottom} on the plate");
        // Not vacuous: landings on the plate after flights above it are in the window.
        assert!(bottom >= 3, "{scene}: only {bottom} plate collisions");
        assert_close_prefix(scene, &fast, &slow, count);
    }
}

/// After a cell crossing only the cells it made adjacent are searched, and the earliest contact
/// with the rest of the neighbourhood comes from the last search (`crossing_new_cells`),
/// against searching the whole neighbourhood at every crossing: the same collisions to
/// round-off (pair times are computed at different moments), on the monolayer's 2-D grid and
/// on a 3-D grid (the cooling gas, nine new cells per crossing). The runs must not be bitwise
/// equal, or the fast path was never taken.
#[test]
fn crossing_search_of_new_cells_matches_full_search() {
    let cases: [(&str, &[&str], f64, usize); 3] = [
        ("monolayer", &[], 1.0, 400),
        ("monolayer", &["tilt_deg=20", "n=200"], 1.0, 400),
        ("cooling", &["n=400", "packing_fraction=0.2"], 2.0, 400),
    ];
    for (name, sets, seconds, count) in cases {
        let fast = collisions_with(name, sets, "crossing_new_cells=true", seconds);
        let slow = collisions_with(name, sets, "crossing_new_cells=false", seconds);
        assert_close_prefix(name, &fast, &slow, count);
        assert!(fast != slow, "{name} {sets:?}: bitwise equal runs");
        eprintln!(
            "{name} {sets:?}: first {count} of {} collisions agree",
            slow.len()
        );
    }
}

/// Particles stored in Morton order of their cells, renewed at every clock rebase, against the
/// initial state's order: every collision the same, bit for bit, with the same particle indices
/// (a dense layer over several rebases, a cooling box, the monolayer).
#[test]
fn particle_order_changes_nothing() {
    let cases: [(&str, &[&str], f64); 3] = [
        (
            "layer",
            &["n=1500", "box_width=15.8", "cycles=4"],
            4.0 / 31.907_745_823_583_895,
        ),
        ("cooling", &["n=3000", "packing_fraction=0.3"], 3.0),
        ("monolayer", &[], 0.5),
    ];
    for (name, sets, seconds) in cases {
        let fast = collisions_with(name, sets, "particle_order=morton", seconds);
        let slow = collisions_with(name, sets, "particle_order=fixed", seconds);
        assert!(fast.len() > 10_000, "{name}: {} collisions", fast.len());
        assert_same(&fast, &slow);
    }
}
