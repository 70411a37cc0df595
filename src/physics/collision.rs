//! The collision operator: Walton's three-parameter model (e, mu, beta0) for rough inelastic
//! spheres, for sphere-sphere and sphere-wall contacts (docs/physics.md §1).
//!
//! Owns the impulse algebra only: it takes velocities, spins and a contact normal and returns the
//! post-collision state together with the coefficients actually used and the exact energy change.
//! It knows nothing about time, walls' positions, TC or the event queue (see `physics::model`).
//!
//! Conventions (docs/physics.md §1.1, §1.4): for a pair, `n` points from j to i and the contact-point
//! relative velocity is `u = (v_i - v_j) - R (w_i + w_j) x n`; for a wall, `n` points from the wall
//! into the sphere and `u = (v - V_w) - R w x n`. Approaching means `u.n < 0`. Each sphere has
//! its own radius R and mass m ([`Sphere`]), and the moment of inertia `Q m R^2` (solid sphere,
//! `Q = 2/5`); for two spheres `u = (v_i - v_j) - (R_i w_i + R_j w_j) x n` (docs/physics.md §1.3).
//! Equal spheres take exactly the arithmetic of the equal-mass formulas (every mass ratio is
//! then exactly 1), so a monodisperse run is bitwise what it was before spheres had sizes.

use glam::DVec3;

/// Moment-of-inertia factor of a solid sphere, `I = Q m R^2`.
pub const Q: f64 = 0.4;
/// `1 + 1/Q = 7/2`, the factor in Walton's sliding criterion (docs/physics.md §1.2).
const ONE_PLUS_INV_Q: f64 = 1.0 + 1.0 / Q;

/// What a collision used and what it did, for the event stream and the energy ledger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Normal restitution actually applied.
    pub e: f64,
    /// Tangential restitution actually applied, in [-1, beta0].
    pub beta: f64,
    /// Normal approach speed `-(u.n)` before the collision (>= 0 for a real collision).
    pub vn: f64,
    /// `|u_t|` before the collision.
    pub slip: f64,
    /// Energy change (translational + rotational) in the frame of the contact partner
    /// (pair: exact, frame independent; wall: wall frame). Negative or zero for e, |beta| <= 1.
    pub d_energy: f64,
}

/// How the coefficients of one contact are chosen: the caller resolves e (restitution law, TC)
/// and hands the friction parameters here, because beta depends on e (docs/physics.md §2.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tangential {
    /// Walton's rule `beta = min(beta0, -1 + mu (1+e)(7/2)|u.n|/|u_t|)` (docs/physics.md §1.2).
    Walton { mu: f64, beta0: f64 },
    /// A fixed beta (TC's "elastic" variants: -1 smooth, +1 perfectly rough).
    Fixed(f64),
}

impl Tangential {
    /// beta for a contact with normal approach speed `vn >= 0` and slip `slip = |u_t|`.
    #[inline]
    pub fn beta(self, e: f64, vn: f64, slip: f64) -> f64 {
        match self {
            Tangential::Fixed(b) => b,
            Tangential::Walton { mu, beta0 } => {
                // [BZ] and docs/physics.md §1.2: no slip means no tangential impulse.
                if slip <= 0.0 || mu <= 0.0 {
                    -1.0
                } else {
                    beta0.min(-1.0 + mu * (1.0 + e) * ONE_PLUS_INV_Q * vn / slip)
                }
            }
        }
    }
}

/// State of one sphere entering a collision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    pub v: DVec3,
    pub w: DVec3,
}

/// A sphere's size and mass (reduced units: length d, the mean diameter; mass m, the mass of a
/// sphere of diameter d unless the mass law says otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    pub radius: f64,
    pub mass: f64,
}

impl Sphere {
    /// The reference sphere: diameter 1, mass 1.
    pub const UNIT: Sphere = Sphere {
        radius: 0.5,
        mass: 1.0,
    };
}

/// Pair collision (docs/physics.md §1.3). `n` is the unit normal from j to i; `sa` and `sb`
/// are the two spheres' sizes and masses. `e_of_vn` maps the normal approach speed to the
/// restitution to use. Returns `None` when the pair is not approaching (`u.n >= 0`): no
/// impulse is applied.
#[inline]
pub fn collide_pair(
    a: &mut Body,
    b: &mut Body,
    sa: Sphere,
    sb: Sphere,
    n: DVec3,
    e_of_vn: impl FnOnce(f64) -> f64,
    tangential: Tangential,
) -> Option<Outcome> {
    // Equal radii: R (w_i + w_j), the arithmetic of the equal-sphere formula.
    let lever = if sa.radius == sb.radius {
        sa.radius * (a.w + b.w)
    } else {
        sa.radius * a.w + sb.radius * b.w
    };
    let u = (a.v - b.v) - lever.cross(n);
    let un = u.dot(n);
    if un >= 0.0 {
        return None;
    }
    let ut = u - un * n;
    let vn = -un;
    let slip = ut.length();
    let e = e_of_vn(vn);
    let beta = tangential.beta(e, vn, slip);
    // The impulse on i is J = 2 m_eff dv with m_eff = m_i m_j / (m_i + m_j) and dv the velocity
    // change of equal spheres, -(1+e)/2 (u.n) n - q(1+beta)/(2(1+q)) u_t (§1.3); so
    // v_i' = v_i - k_i dv and v_j' = v_j + k_j dv with k_i = 2 m_j/(m_i + m_j) (exactly 1 for
    // equal masses). The tangential effective mass is m_eff q/(1+q) whatever the radii,
    // because I = q m R^2.
    let total = sa.mass + sb.mass;
    let (ka, kb) = (2.0 * sb.mass / total, 2.0 * sa.mass / total);
    let eta = Q * (1.0 + beta) / (2.0 * (1.0 + Q));
    let dv = 0.5 * (1.0 + e) * un * n + eta * ut;
    a.v -= ka * dv;
    b.v += kb * dv;
    if beta > -1.0 {
        // Each spin changes by k (1+beta)/(2(1+q)R) n x u_t with its own k and R.
        let turn = n.cross(ut);
        let c = (1.0 + beta) / (2.0 * (1.0 + Q) * sa.radius);
        a.w += (ka * c) * turn;
        let c = (1.0 + beta) / (2.0 * (1.0 + Q) * sb.radius);
        b.w += (kb * c) * turn;
    }
    let m_eff = sa.mass * sb.mass / total;
    let d_energy = -(0.5 * m_eff)
        * ((1.0 - e * e) * un * un + Q / (1.0 + Q) * (1.0 - beta * beta) * slip * slip);
    Some(Outcome {
        e,
        beta,
        vn,
        slip,
        d_energy,
    })
}

/// Sphere-wall collision (docs/physics.md §1.4). `n` points from the wall into the sphere,
/// `wall_v` is the wall's velocity (the wall's mass is infinite, so the velocity change does not
/// depend on the sphere's mass, only the energy change does). `e_of_vn` maps the normal
/// approach speed (relative to the wall) to e. Returns `None` when the sphere is not
/// approaching the wall.
#[inline]
pub fn collide_wall(
    a: &mut Body,
    s: Sphere,
    n: DVec3,
    wall_v: DVec3,
    e_of_vn: impl FnOnce(f64) -> f64,
    tangential: Tangential,
) -> Option<Outcome> {
    let u = (a.v - wall_v) - s.radius * a.w.cross(n);
    let un = u.dot(n);
    if un >= 0.0 {
        return None;
    }
    let ut = u - un * n;
    let vn = -un;
    let slip = ut.length();
    let e = e_of_vn(vn);
    let beta = tangential.beta(e, vn, slip);
    let eta = Q * (1.0 + beta) / (1.0 + Q);
    a.v -= (1.0 + e) * un * n + eta * ut;
    if beta > -1.0 {
        a.w += ((1.0 + beta) / ((1.0 + Q) * s.radius)) * n.cross(ut);
    }
    let d_energy = -(0.5 * s.mass)
        * ((1.0 - e * e) * un * un + Q / (1.0 + Q) * (1.0 - beta * beta) * slip * slip);
    Some(Outcome {
        e,
        beta,
        vn,
        slip,
        d_energy,
    })
}

/// Kinetic energy of sphere `s`, translation plus rotation.
#[inline]
pub fn kinetic_energy(v: DVec3, w: DVec3, s: Sphere) -> f64 {
    s.mass * (0.5 * v.length_squared() + 0.5 * Q * s.radius * s.radius * w.length_squared())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }
    fn vclose(a: DVec3, b: DVec3, tol: f64) -> bool {
        close(a.x, b.x, tol) && close(a.y, b.y, tol) && close(a.z, b.z, tol)
    }
    const E07: fn(f64) -> f64 = |_| 0.7;

    /// docs/physics.md §1.6, pair, mu = 0.5 (sticking branch).
    #[test]
    fn worked_pair_sticking() {
        let mut a = Body {
            v: DVec3::new(-1.0, 0.5, 0.0),
            w: DVec3::ZERO,
        };
        let mut b = Body {
            v: DVec3::ZERO,
            w: DVec3::ZERO,
        };
        let o = collide_pair(
            &mut a,
            &mut b,
            Sphere::UNIT,
            Sphere::UNIT,
            DVec3::X,
            E07,
            Tangential::Walton {
                mu: 0.5,
                beta0: 0.35,
            },
        )
        .expect("approaching");
        assert!(close(o.beta, 0.35, 1e-12));
        assert!(vclose(a.v, DVec3::new(-0.15, 0.4035714286, 0.0), 1e-9));
        assert!(vclose(b.v, DVec3::new(-0.85, 0.0964285714, 0.0), 1e-9));
        assert!(vclose(a.w, DVec3::new(0.0, 0.0, 0.4821428571), 1e-9));
        assert!(vclose(b.w, a.w, 1e-15));
        assert!(close(o.d_energy, -0.1431696429, 1e-9));
        let e_after =
            kinetic_energy(a.v, a.w, Sphere::UNIT) + kinetic_energy(b.v, b.w, Sphere::UNIT);
        assert!(close(e_after - 0.625, o.d_energy, 1e-12));
    }

    /// docs/physics.md §1.6, pair, mu = 0.1 (sliding branch).
    #[test]
    fn worked_pair_sliding() {
        let mut a = Body {
            v: DVec3::new(-1.0, 0.5, 0.0),
            w: DVec3::ZERO,
        };
        let mut b = Body {
            v: DVec3::ZERO,
            w: DVec3::ZERO,
        };
        let o = collide_pair(
            &mut a,
            &mut b,
            Sphere::UNIT,
            Sphere::UNIT,
            DVec3::X,
            E07,
            Tangential::Walton {
                mu: 0.1,
                beta0: 0.35,
            },
        )
        .expect("approaching");
        assert!(close(o.beta, 0.19, 1e-12));
        assert!(vclose(a.v, DVec3::new(-0.15, 0.415, 0.0), 1e-12));
        assert!(vclose(b.v, DVec3::new(-0.85, 0.085, 0.0), 1e-12));
        assert!(vclose(a.w, DVec3::new(0.0, 0.0, 0.425), 1e-12));
        assert!(close(o.d_energy, -0.1447125, 1e-12));
    }

    /// docs/physics.md §1.6, moving sidewall, mu_w = 0.5 and 0.1.
    #[test]
    fn worked_moving_sidewall() {
        for (mu, beta, v, w, de) in [
            (
                0.5,
                -0.0539518921,
                DVec3::new(0.5837604325, 0.21, 0.2351497297),
                DVec3::new(-0.6757486485, 0.0, -1.0811978376),
                -0.1497227689,
            ),
            (
                0.1,
                -0.8107903784,
                DVec3::new(0.7567520865, 0.21, 0.1270299459),
                DVec3::new(-0.1351497297, 0.0, -0.2162395675),
                -0.0665115538,
            ),
        ] {
            let mut a = Body {
                v: DVec3::new(0.8, -0.3, 0.1),
                w: DVec3::ZERO,
            };
            let vw = DVec3::new(0.0, 0.0, 0.6);
            let e0 = 0.5 * (a.v - vw).length_squared();
            let o = collide_wall(
                &mut a,
                Sphere::UNIT,
                DVec3::Y,
                vw,
                E07,
                Tangential::Walton { mu, beta0: 0.35 },
            )
            .expect("approaching");
            assert!(close(o.beta, beta, 1e-9), "beta {} vs {beta}", o.beta);
            assert!(vclose(a.v, v, 1e-9), "{:?}", a.v);
            assert!(vclose(a.w, w, 1e-9), "{:?}", a.w);
            assert!(close(o.d_energy, de, 1e-9));
            let e1 = 0.5 * (a.v - vw).length_squared() + 0.5 * Q * 0.25 * a.w.length_squared();
            assert!(close(e1 - e0, o.d_energy, 1e-12));
        }
    }

    /// docs/physics.md §1.4 sign check: sliding in +x on the floor gives omega_y > 0.
    #[test]
    fn floor_spin_sign() {
        let mut a = Body {
            v: DVec3::new(1.0, 0.0, -1.0),
            w: DVec3::ZERO,
        };
        collide_wall(
            &mut a,
            Sphere::UNIT,
            DVec3::Z,
            DVec3::ZERO,
            E07,
            Tangential::Walton {
                mu: 0.5,
                beta0: 0.35,
            },
        )
        .expect("approaching");
        assert!(a.w.y > 0.0);
        assert!(a.w.x.abs() < 1e-15 && a.w.z.abs() < 1e-15);
    }

    /// Exact rolling on the floor: no slip, so beta = -1 and the tangential state is unchanged.
    #[test]
    fn exact_roll_is_unchanged() {
        let r = 0.5;
        let mut a = Body {
            v: DVec3::new(1.0, 0.0, -1.0),
            w: DVec3::new(0.0, 1.0 / r, 0.0),
        };
        let o = collide_wall(
            &mut a,
            Sphere {
                radius: r,
                mass: 1.0,
            },
            DVec3::Z,
            DVec3::ZERO,
            E07,
            Tangential::Walton {
                mu: 0.5,
                beta0: 0.35,
            },
        )
        .expect("approaching");
        assert_eq!(o.beta, -1.0);
        assert_eq!(a.v.x, 1.0);
        assert_eq!(a.w, DVec3::new(0.0, 2.0, 0.0));
        assert!(close(a.v.z, 0.7, 1e-15));
    }

    #[test]
    fn receding_is_no_collision() {
        let mut a = Body {
            v: DVec3::new(1.0, 0.0, 0.0),
            w: DVec3::ZERO,
        };
        let mut b = Body {
            v: DVec3::ZERO,
            w: DVec3::ZERO,
        };
        assert!(collide_pair(
            &mut a,
            &mut b,
            Sphere::UNIT,
            Sphere::UNIT,
            DVec3::X,
            E07,
            Tangential::Fixed(-1.0)
        )
        .is_none());
        assert!(collide_wall(
            &mut a,
            Sphere::UNIT,
            DVec3::X,
            DVec3::ZERO,
            E07,
            Tangential::Fixed(-1.0)
        )
        .is_none());
    }

    /// Unequal spheres: a head-on elastic smooth collision gives the textbook 1-D result
    /// v_i' = ((m_i - m_j) v_i + 2 m_j v_j) / (m_i + m_j).
    #[test]
    fn unequal_head_on_elastic_is_the_textbook_result() {
        let (sa, sb) = (
            Sphere {
                radius: 0.6,
                mass: 1.728,
            },
            Sphere {
                radius: 0.45,
                mass: 0.729,
            },
        );
        let (v1, v2) = (-1.3, 0.4);
        let mut a = Body {
            v: DVec3::new(v1, 0.0, 0.0),
            w: DVec3::ZERO,
        };
        let mut b = Body {
            v: DVec3::new(v2, 0.0, 0.0),
            w: DVec3::ZERO,
        };
        let o = collide_pair(
            &mut a,
            &mut b,
            sa,
            sb,
            DVec3::X,
            |_| 1.0,
            Tangential::Fixed(-1.0),
        )
        .expect("approaching");
        let (m1, m2) = (sa.mass, sb.mass);
        assert!(close(
            a.v.x,
            ((m1 - m2) * v1 + 2.0 * m2 * v2) / (m1 + m2),
            1e-14
        ));
        assert!(close(
            b.v.x,
            ((m2 - m1) * v2 + 2.0 * m1 * v1) / (m1 + m2),
            1e-14
        ));
        assert!(o.d_energy.abs() < 1e-15);
    }

    /// Unequal spheres, Walton's rule in both branches: momentum and angular momentum about the
    /// contact point are conserved, the normal and tangential contact velocities become
    /// -e u_n and -beta u_t, and the energy changes by exactly `d_energy` (§1.3, §1.5).
    #[test]
    fn unequal_pair_conserves_momenta_and_books_its_energy() {
        let sa = Sphere {
            radius: 0.505,
            mass: 1.030_301,
        };
        let sb = Sphere {
            radius: 0.4952,
            mass: 0.4,
        };
        let n = DVec3::new(0.3, -0.5, 0.8).normalize();
        for mu in [0.5, 0.05] {
            let a0 = Body {
                v: DVec3::new(-0.7, 0.9, -1.1),
                w: DVec3::new(0.4, -2.0, 1.3),
            };
            let b0 = Body {
                v: DVec3::new(0.2, -0.3, 0.5),
                w: DVec3::new(-1.5, 0.6, 0.9),
            };
            let (mut a, mut b) = (a0, b0);
            let o = collide_pair(
                &mut a,
                &mut b,
                sa,
                sb,
                n,
                |_| 0.7,
                Tangential::Walton { mu, beta0: 0.35 },
            )
            .expect("approaching");
            let p = |x: &Body, y: &Body| sa.mass * x.v + sb.mass * y.v;
            assert!(vclose(p(&a, &b), p(&a0, &b0), 1e-14));
            // Angular momentum about the contact point c: the centres are at c + R_i n and
            // c - R_j n.
            let l = |x: &Body, y: &Body| {
                sa.mass * (sa.radius * n).cross(x.v)
                    + Q * sa.mass * sa.radius * sa.radius * x.w
                    + sb.mass * (-sb.radius * n).cross(y.v)
                    + Q * sb.mass * sb.radius * sb.radius * y.w
            };
            assert!(vclose(l(&a, &b), l(&a0, &b0), 1e-14));
            let u = |x: &Body, y: &Body| (x.v - y.v) - (sa.radius * x.w + sb.radius * y.w).cross(n);
            let (u0, u1) = (u(&a0, &b0), u(&a, &b));
            assert!(close(u1.dot(n), -0.7 * u0.dot(n), 1e-13));
            let t0 = u0 - u0.dot(n) * n;
            let t1 = u1 - u1.dot(n) * n;
            assert!(
                vclose(t1, -o.beta * t0, 1e-13),
                "mu {mu}: {t1:?} vs {:?}",
                -o.beta * t0
            );
            let e =
                |x: &Body, y: &Body| kinetic_energy(x.v, x.w, sa) + kinetic_energy(y.v, y.w, sb);
            assert!(close(e(&a, &b) - e(&a0, &b0), o.d_energy, 1e-13));
        }
    }

    /// Equal spheres of any size and mass give the equal-mass formula bit for bit.
    #[test]
    fn equal_spheres_take_the_equal_mass_arithmetic() {
        let s = Sphere::UNIT;
        let big = Sphere {
            radius: 0.5,
            mass: 3.0,
        };
        let run = |sa, sb| {
            let mut a = Body {
                v: DVec3::new(-0.7, 0.9, -1.1),
                w: DVec3::new(0.4, -2.0, 1.3),
            };
            let mut b = Body {
                v: DVec3::new(0.2, -0.3, 0.5),
                w: DVec3::new(-1.5, 0.6, 0.9),
            };
            let n = DVec3::new(0.3, -0.5, 0.8).normalize();
            let t = Tangential::Walton {
                mu: 0.5,
                beta0: 0.35,
            };
            let o = collide_pair(&mut a, &mut b, sa, sb, n, |_| 0.7, t).expect("approaching");
            (a, b, o)
        };
        let (a1, b1, o1) = run(s, s);
        let (a3, b3, o3) = run(big, big);
        assert_eq!((a1, b1), (a3, b3));
        assert_eq!(o3.d_energy, 3.0 * o1.d_energy);
    }
}
