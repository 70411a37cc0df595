//! Contact models: the velocity-dependent restitution e(v_n), the materials of ball-ball and
//! ball-container contacts, and the TC model of Luding and McNamara (docs/physics.md §2).
//!
//! Owns the choice of (e, beta) for one contact; the impulse algebra lives in
//! `physics::collision`. All quantities are in the engine's reduced units.

use serde::{Deserialize, Serialize};

use super::collision::Tangential;

/// How the normal restitution depends on the normal approach speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestitutionLaw {
    /// Bizon et al.: `e(v) = max(e_min, 1 - (1 - e_min)(v / sqrt(g d))^(3/4))` (docs/physics.md §2.1).
    Velocity,
    /// `e(v) = e_min` for every speed.
    Constant,
}

/// Normal restitution of one kind of contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Restitution {
    /// The minimum (high-speed) restitution `e`.
    pub e_min: f64,
    pub law: RestitutionLaw,
    /// The crossover speed `sqrt(g d)` of the velocity law, reduced units.
    pub v_scale: f64,
}

impl Restitution {
    /// e for normal approach speed `vn >= 0` (docs/physics.md §2.1).
    #[inline]
    pub fn e(&self, vn: f64) -> f64 {
        match self.law {
            RestitutionLaw::Constant => self.e_min,
            RestitutionLaw::Velocity => {
                if vn >= self.v_scale {
                    self.e_min
                } else {
                    // powf(0.75) = sqrt(x) * sqrt(sqrt(x)) exactly enough and much cheaper.
                    let x = vn / self.v_scale;
                    let s = x.sqrt();
                    (1.0 - (1.0 - self.e_min) * s * s.sqrt()).max(self.e_min)
                }
            }
        }
    }
}

/// How a sphere's mass follows from its size (with polydispersity; equal spheres have mass 1
/// either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MassLaw {
    /// One material: mass proportional to volume, m = (d_i / d)^3 (default).
    #[default]
    Volume,
    /// Every sphere has mass 1 whatever its size, while its moment of inertia is
    /// (2/5)(d_i/2)^2: the 1998 Bizon et al. code (docs/physics.md §8.3).
    Equal,
}

impl MassLaw {
    /// The mass of a sphere of radius `radius` (reduced units: the sphere of diameter 1 has
    /// mass 1, exactly).
    #[inline]
    pub fn mass(self, radius: f64) -> f64 {
        match self {
            MassLaw::Volume => {
                let d = 2.0 * radius;
                d * d * d
            }
            MassLaw::Equal => 1.0,
        }
    }
}

/// One contact type's material: restitution, Coulomb friction and rotational restitution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub restitution: Restitution,
    pub mu: f64,
    pub beta0: f64,
}

/// Which collisions the TC model may make elastic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TcScope {
    /// Every collision, with balls and with the container (default; docs/physics.md §2.2).
    All,
    /// Ball-ball collisions only (DynamO's choice).
    Pairs,
}

/// What "elastic" means for the tangential part when TC engages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TcTangential {
    /// beta = -1: no tangential impulse, exactly energy conserving (Bizon; default).
    Smooth,
    /// beta = +1: perfectly rough and elastic (DynamO).
    Rough,
    /// beta from Walton's rule with e = 1 (friction still dissipates).
    Walton,
}

/// When TC may make a collision with a side wall, an end wall or the lid elastic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TcWalls {
    /// Within `tc` of the ball's previous collision, like any collision (default).
    #[default]
    Window,
    /// Always, whenever TC is on: the 1998 Bizon et al. code tests the window after it has
    /// already moved the ball's clock to the collision, so the test always passes. Its side and
    /// end walls then keep Walton's beta (with e = 1), its lid is smooth (beta = -1).
    Always,
}

/// The kinds of contact TC treats differently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contact {
    Pair,
    Bottom,
    /// Side walls and end walls.
    Side,
    Lid,
}

/// The TC model: a collision within `tc` of a participant's previous collision is elastic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcModel {
    /// Contact duration t_c in reduced time; 0 switches TC off.
    pub tc: f64,
    pub scope: TcScope,
    /// The tangential rule of TC-elastic pairs and lid contacts, and of the walls unless
    /// overridden below.
    pub tangential: TcTangential,
    /// The tangential rule of TC-elastic bottom contacts.
    pub bottom_tangential: TcTangential,
    pub walls: TcWalls,
}

impl TcModel {
    /// Whether TC applies to a contact of kind `contact` at time `t` whose participants last
    /// collided at `last`.
    #[inline]
    pub fn engaged(&self, contact: Contact, t: f64, last: f64) -> bool {
        if self.tc <= 0.0 {
            return false;
        }
        match contact {
            Contact::Pair => t - last < self.tc,
            _ if self.scope == TcScope::Pairs => false,
            Contact::Side | Contact::Lid if self.walls == TcWalls::Always => true,
            _ => t - last < self.tc,
        }
    }

    /// The tangential rule of a TC-elastic contact of kind `contact`.
    #[inline]
    pub fn tangential_for(&self, contact: Contact) -> TcTangential {
        match (contact, self.walls) {
            (Contact::Side, TcWalls::Always) => TcTangential::Walton,
            (Contact::Lid, TcWalls::Always) => TcTangential::Smooth,
            (Contact::Bottom, _) => self.bottom_tangential,
            _ => self.tangential,
        }
    }
}

/// The (e, beta-rule) pair for one contact: TC-elastic or the material's own (docs/physics.md §2.3).
#[inline]
pub fn resolve(
    material: &Material,
    tc: &TcModel,
    contact: Contact,
    tc_engaged: bool,
) -> (Option<f64>, Tangential) {
    let walton = Tangential::Walton {
        mu: material.mu,
        beta0: material.beta0,
    };
    if tc_engaged {
        let tangential = match tc.tangential_for(contact) {
            TcTangential::Smooth => Tangential::Fixed(-1.0),
            TcTangential::Rough => Tangential::Fixed(1.0),
            TcTangential::Walton => walton,
        };
        (Some(1.0), tangential)
    } else {
        (None, walton)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/physics.md §2.1 table: e(0.01) = 0.99051, e(0.1) = 0.94665, e(0.5) = 0.82162, e(>=1) = 0.7.
    #[test]
    fn velocity_law_values() {
        let r = Restitution {
            e_min: 0.7,
            law: RestitutionLaw::Velocity,
            v_scale: 1.0,
        };
        for (v, e) in [
            (0.01, 0.99051),
            (0.1, 0.94665),
            (0.5, 0.82162),
            (1.0, 0.7),
            (3.0, 0.7),
        ] {
            assert!((r.e(v) - e).abs() < 5e-6, "e({v}) = {}", r.e(v));
        }
        assert_eq!(r.e(0.0), 1.0);
        // The cheap power agrees with powf.
        for v in [1e-9f64, 1e-4, 0.3, 0.999] {
            let exact = 1.0 - 0.3 * v.powf(0.75);
            assert!((r.e(v) - exact).abs() < 1e-15);
        }
    }

    #[test]
    fn tc_window_and_scope() {
        let tc = TcModel {
            tc: 0.03,
            scope: TcScope::Pairs,
            tangential: TcTangential::Smooth,
            bottom_tangential: TcTangential::Smooth,
            walls: TcWalls::Window,
        };
        assert!(tc.engaged(Contact::Pair, 1.0, 0.98));
        assert!(!tc.engaged(Contact::Pair, 1.0, 0.96));
        for c in [Contact::Bottom, Contact::Side, Contact::Lid] {
            assert!(!tc.engaged(c, 1.0, 0.99), "pairs-only scope ignores walls");
        }
        let off = TcModel { tc: 0.0, ..tc };
        assert!(!off.engaged(Contact::Pair, 1.0, 1.0));
    }

    /// The 1998 code's wall TC: side walls, end walls and the lid are elastic whatever the
    /// clock says, with Walton's beta at side and end walls and beta = -1 at the lid; the bottom
    /// keeps the window.
    #[test]
    fn tc_walls_always() {
        let tc = TcModel {
            tc: 0.03,
            scope: TcScope::All,
            tangential: TcTangential::Smooth,
            bottom_tangential: TcTangential::Walton,
            walls: TcWalls::Always,
        };
        assert!(tc.engaged(Contact::Side, 1.0, -1e300));
        assert!(tc.engaged(Contact::Lid, 1.0, 0.0));
        assert!(!tc.engaged(Contact::Bottom, 1.0, 0.5));
        assert!(tc.engaged(Contact::Bottom, 1.0, 0.99));
        assert!(!tc.engaged(Contact::Pair, 1.0, 0.5));
        assert_eq!(tc.tangential_for(Contact::Side), TcTangential::Walton);
        assert_eq!(tc.tangential_for(Contact::Lid), TcTangential::Smooth);
        assert_eq!(tc.tangential_for(Contact::Bottom), TcTangential::Walton);
        assert_eq!(tc.tangential_for(Contact::Pair), TcTangential::Smooth);
        let material = Material {
            restitution: Restitution {
                e_min: 0.7,
                law: RestitutionLaw::Velocity,
                v_scale: 1.0,
            },
            mu: 0.2,
            beta0: 0.35,
        };
        let (e, t) = resolve(&material, &tc, Contact::Side, true);
        assert_eq!(e, Some(1.0));
        assert_eq!(
            t,
            Tangential::Walton {
                mu: 0.2,
                beta0: 0.35
            }
        );
        // TC off: nothing is elastic, whatever `walls` says.
        let off = TcModel { tc: 0.0, ..tc };
        assert!(!off.engaged(Contact::Side, 1.0, 0.0));
        let pairs_only = TcModel {
            scope: TcScope::Pairs,
            ..tc
        };
        assert!(!pairs_only.engaged(Contact::Side, 1.0, 0.0));
    }
}
