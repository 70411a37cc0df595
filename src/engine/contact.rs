//! One contact as the engine resolves it: which restitution and tangential rule apply (the
//! material, the TC model, the model's variants), the contact slip and the spin coupling, and
//! the impulse (docs/physics.md §1-2).
//!
//! Owns the choice of the collision rule for a contact of a given kind at a given time; pure
//! functions of the world and the bodies' states, so that tests (and comparisons with other
//! codes) drive exactly what the engine does. The impulse algebra is `physics::collision`.

use glam::DVec3;

use super::world::{WallId, World};
use crate::physics::collision::{self, Body, Outcome, Sphere};
use crate::physics::model::{resolve, Contact};

/// What a wall contact did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallContact {
    /// The ball after the contact (unchanged if not approaching).
    pub body: Body,
    /// `None` if the ball was not approaching (no impulse: a graze).
    pub outcome: Option<Outcome>,
    /// Whether the TC model made it elastic.
    pub tc: bool,
    /// Whether the recoil was raised to the minimum recoil speed.
    pub floored: bool,
    /// The wall velocity used in the slip (for the wall's work).
    pub wall_v: DVec3,
}

/// The kind of contact TC sees at wall `w`.
fn contact_of(w: WallId) -> Contact {
    match w {
        WallId::Bottom => Contact::Bottom,
        WallId::Lid => Contact::Lid,
        _ => Contact::Side,
    }
}

/// Ball `body` (of size and mass `sphere`) hits wall `w` at clock time `t`, drive phase
/// `phase`; it last collided at `t_last`.
#[inline]
pub fn wall_contact(
    world: &World,
    w: WallId,
    body: Body,
    sphere: Sphere,
    phase: f64,
    t: f64,
    t_last: f64,
) -> WallContact {
    let c = world.container;
    let n = w.normal();
    // A moving bottom or lid moves along its normal; moving side and end walls across it.
    let side_or_end = !matches!(w, WallId::Bottom | WallId::Lid);
    let moves = c.moves(w);
    let wall_v = if !moves || (side_or_end && !world.moving_wall_slip) {
        DVec3::ZERO
    } else {
        DVec3::new(0.0, 0.0, c.v_box(phase))
    };
    // The wall pushes the ball back if the gap's acceleration n.(g - a_wall) is negative.
    // The box accelerates along z only, so only a moving bottom or lid needs a_wall.
    let wall_a_n = if side_or_end || !moves {
        0.0
    } else {
        n.z * c.a_box(phase)
    };
    let pushing = n.dot(world.gravity) - wall_a_n < 0.0;
    let contact = contact_of(w);
    let tc = world.tc.engaged(contact, t, t_last);
    let material = if w == WallId::Bottom {
        world.bottom
    } else {
        world.wall
    };
    let (e_fixed, tangential) = resolve(&material, &world.tc, contact, tc);
    // The 1998 code's contact vector at the walls points from the contact into the ball (-n
    // with its outward normals), which reverses the spin coupling of wall friction. That
    // operator equals the physical one applied to the opposite spin: negate the spin before
    // the collision and the result after it (rotational energy is even in the spin).
    let spin_sign = if w == WallId::Bottom {
        world.bottom_spin_sign
    } else {
        world.wall_spin_sign
    };
    let law = material.restitution;
    let v_floor = world.v_floor;
    let mut floored = false;
    let e_of = |vn: f64| {
        let e = e_fixed.unwrap_or_else(|| law.e(vn));
        if pushing && e * vn < v_floor {
            floored = true;
            v_floor / vn
        } else {
            e
        }
    };
    let mut a = Body {
        v: body.v,
        w: spin_sign * body.w,
    };
    let un = (body.v - wall_v).dot(n);
    let outcome = if un >= 0.0 && pushing && un < v_floor {
        // Resting contact: the ball touches a wall that pushes it back (a ball lying on the
        // plate while the plate accelerates upward faster than -g) but is not approaching, so
        // there is no impulse and the same contact would be predicted again at once. Give it
        // the minimum recoil speed along the normal, without friction; the energy this adds is
        // booked in the ledger like any collisional change.
        a.v += (v_floor - un) * n;
        floored = true;
        Some(Outcome {
            e: 1.0,
            beta: -1.0,
            vn: 0.0,
            slip: 0.0,
            d_energy: 0.5 * sphere.mass * (v_floor * v_floor - un * un),
        })
    } else {
        collision::collide_wall(&mut a, sphere, n, wall_v, e_of, tangential)
    };
    a.w *= spin_sign;
    WallContact {
        body: a,
        outcome,
        tc,
        floored,
        wall_v,
    }
}

/// Balls `a` and `b` (of sizes and masses `spheres`) collide at clock time `t` along the unit
/// normal `n` from b to a; the later of their last collisions was at `t_last`. Returns the
/// bodies after it, the outcome (`None` if not approaching) and whether TC made it elastic.
#[inline]
pub fn pair_contact(
    world: &World,
    mut a: Body,
    mut b: Body,
    (sa, sb): (Sphere, Sphere),
    n: DVec3,
    t: f64,
    t_last: f64,
) -> (Body, Body, Option<Outcome>, bool) {
    let tc = world.tc.engaged(Contact::Pair, t, t_last);
    let material = world.ball;
    let (e_fixed, tangential) = resolve(&material, &world.tc, Contact::Pair, tc);
    let law = material.restitution;
    let out = collision::collide_pair(
        &mut a,
        &mut b,
        sa,
        sb,
        n,
        |vn| e_fixed.unwrap_or_else(|| law.e(vn)),
        tangential,
    );
    (a, b, out, tc)
}
