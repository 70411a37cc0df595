//! Property tests (proptest) of the collision operator and the contact predictions: random
//! pairs and wall states must conserve what the physics conserves (docs/physics.md §1.5), obey the
//! restitution and Coulomb bounds, and predicted contacts must be in the future and at contact.

use glam::DVec3;
use proptest::prelude::*;
use sidewall::physics::collision::{
    collide_pair, collide_wall, kinetic_energy, Body, Sphere, Tangential, Q,
};
use sidewall::predict::{pair_time, quadratic_gap_time};

fn vec3(m: f64) -> impl Strategy<Value = DVec3> {
    (-m..m, -m..m, -m..m).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn unit() -> impl Strategy<Value = DVec3> {
    (0.0..std::f64::consts::TAU, -1.0f64..1.0).prop_map(|(phi, c)| {
        let s = (1.0 - c * c).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), c)
    })
}

fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
    (a - b).length() <= tol * (1.0 + a.length().max(b.length()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn pair_collision_invariants(
        vi in vec3(3.0), vj in vec3(3.0), wi in vec3(6.0), wj in vec3(6.0), n in unit(),
        e in 0.1f64..=1.0, mu in 0.0f64..2.0, beta0 in -1.0f64..=1.0,
        ra in 0.4f64..0.6, rb in 0.4f64..0.6, ma in 0.3f64..3.0, mb in 0.3f64..3.0,
        equal in any::<bool>(),
    ) {
        // Equal unit spheres in half the cases (the monodisperse arithmetic), else any two.
        let (sa, sb) = if equal {
            (Sphere::UNIT, Sphere::UNIT)
        } else {
            (Sphere { radius: ra, mass: ma }, Sphere { radius: rb, mass: mb })
        };
        // Orient the normal so that the pair approaches (u.n = (v_i - v_j).n).
        let n = if (vi - vj).dot(n) < 0.0 { n } else { -n };
        let u = (vi - vj) - (sa.radius * wi + sb.radius * wj).cross(n);
        prop_assume!(u.dot(n) < -1e-9);
        let (mut a, mut b) = (Body { v: vi, w: wi }, Body { v: vj, w: wj });
        let o = collide_pair(&mut a, &mut b, sa, sb, n, |_| e, Tangential::Walton { mu, beta0 })
            .unwrap();
        // Momentum, and angular momentum about the contact point (r_i = R_i n, r_j = -R_j n).
        prop_assert!(close(sa.mass * a.v + sb.mass * b.v, sa.mass * vi + sb.mass * vj, 1e-13));
        let (ri, rj) = (sa.radius * n, -sb.radius * n);
        let spin = |s: Sphere, w: DVec3| Q * s.mass * s.radius * s.radius * w;
        let l0 = sa.mass * ri.cross(vi) + spin(sa, wi) + sb.mass * rj.cross(vj) + spin(sb, wj);
        let l1 = sa.mass * ri.cross(a.v) + spin(sa, a.w) + sb.mass * rj.cross(b.v) + spin(sb, b.w);
        prop_assert!(close(l0, l1, 1e-13));
        // Restitution: u'.n = -e u.n ; u'_t = -beta u_t.
        let u1 = (a.v - b.v) - (sa.radius * a.w + sb.radius * b.w).cross(n);
        let (un, ut) = (u.dot(n), u - u.dot(n) * n);
        prop_assert!((u1.dot(n) + e * un).abs() <= 1e-12 * (1.0 + un.abs()));
        prop_assert!(close(u1 - u1.dot(n) * n, -o.beta * ut, 1e-12));
        prop_assert!(o.beta >= -1.0 && o.beta <= beta0.max(-1.0) + 1e-15);
        // Coulomb: |J_t| <= mu |J_n| (J = change of momentum of i).
        let j = sa.mass * (a.v - vi);
        let jn = j.dot(n).abs();
        let jt = (j - j.dot(n) * n).length();
        prop_assert!(jt <= mu * jn * (1.0 + 1e-12) + 1e-14);
        // Energy change equals the closed form of docs/physics.md §1.5.
        let e0 = kinetic_energy(vi, wi, sa) + kinetic_energy(vj, wj, sb);
        let e1 = kinetic_energy(a.v, a.w, sa) + kinetic_energy(b.v, b.w, sb);
        prop_assert!(((e1 - e0) - o.d_energy).abs() <= 1e-12 * (1.0 + e0));
        prop_assert!(o.d_energy <= 1e-15);
    }

    #[test]
    fn wall_collision_invariants(
        v in vec3(3.0), w in vec3(6.0), n in unit(), vz in -5.0f64..5.0,
        e in 0.1f64..=1.0, mu in 0.0f64..2.0, beta0 in -1.0f64..=1.0,
        radius in 0.4f64..0.6, mass in 0.3f64..3.0,
    ) {
        let s = Sphere { radius, mass };
        let r = s.radius;
        let n = if v.dot(n) < 0.0 { n } else { -n };
        let wall_v = DVec3::new(0.0, 0.0, vz) - DVec3::new(0.0, 0.0, vz).dot(n) * n; // tangential wall motion
        let u = (v - wall_v) - r * w.cross(n);
        prop_assume!(u.dot(n) < -1e-9);
        let mut a = Body { v, w };
        let o = collide_wall(&mut a, s, n, wall_v, |_| e, Tangential::Walton { mu, beta0 }).unwrap();
        // Angular momentum about the contact point is conserved (the impulse acts there).
        let i_mom = Q * s.mass * r * r;
        let l0 = s.mass * (r * n).cross(v) + i_mom * w;
        let l1 = s.mass * (r * n).cross(a.v) + i_mom * a.w;
        prop_assert!(close(l0, l1, 1e-13));
        let u1 = (a.v - wall_v) - r * a.w.cross(n);
        let (un, ut) = (u.dot(n), u - u.dot(n) * n);
        prop_assert!((u1.dot(n) + e * un).abs() <= 1e-12 * (1.0 + un.abs()));
        prop_assert!(close(u1 - u1.dot(n) * n, -o.beta * ut, 1e-12));
        let j = a.v - v;
        prop_assert!((j - j.dot(n) * n).length() <= mu * j.dot(n).abs() * (1.0 + 1e-12) + 1e-14);
        // Energy in the wall frame.
        let e0 = kinetic_energy(v - wall_v, w, s);
        let e1 = kinetic_energy(a.v - wall_v, a.w, s);
        prop_assert!(((e1 - e0) - o.d_energy).abs() <= 1e-12 * (1.0 + e0));
    }

    #[test]
    fn predicted_pair_contacts_are_future_and_at_contact(dr in vec3(6.0), dv in vec3(4.0)) {
        prop_assume!(dr.length() > 1.0 + 1e-9);
        if let Some(s) = pair_time(dr, dv, 1.0) {
            prop_assert!(s >= 0.0);
            let at = dr + dv * s;
            prop_assert!((at.length() - 1.0).abs() < 1e-10 * (1.0 + dr.length()), "distance {}", at.length());
            prop_assert!(at.dot(dv) <= 0.0, "not approaching at contact");
        } else {
            // No contact: the closest approach stays outside contact distance, or they separate.
            let s_min = (-dr.dot(dv) / dv.length_squared()).max(0.0);
            prop_assert!((dr + dv * s_min).length() >= 1.0 - 1e-9);
        }
    }

    #[test]
    fn predicted_wall_contacts_are_future_and_at_contact(h0 in 0.0f64..5.0, h1 in -4.0f64..4.0, h2 in -2.0f64..2.0) {
        if let Some(s) = quadratic_gap_time(h0, h1, h2) {
            prop_assert!(s >= 0.0);
            let h = h0 + h1 * s + 0.5 * h2 * s * s;
            prop_assert!(h.abs() < 1e-9 * (1.0 + h0 + h1.abs() * s + h2.abs() * s * s), "gap {h} at {s}");
            prop_assert!(h1 + h2 * s <= 1e-9, "not approaching at contact");
            // ... and the gap was positive before it.
            for k in 1..20 {
                let t = s * k as f64 / 20.0;
                prop_assert!(h0 + h1 * t + 0.5 * h2 * t * t > -1e-9);
            }
        } else {
            for k in 0..200 {
                let t = k as f64 * 0.1;
                prop_assert!(h0 + h1 * t + 0.5 * h2 * t * t > -1e-9, "missed a contact near {t}");
            }
        }
    }
}
