//! Contact models: the velocity-dependent restitution e(v_n), the materials of ball-ball and
//! ball-container contacts, and the TC model of Luding and McNamara (physics.md §2).
//!
//! Owns the choice of (e, beta) for one contact; the impulse algebra lives in
//! `physics::collision`. All quantities are in the engine's reduced units.

use serde::{Deserialize, Serialize};

use super::collision::Tangential;

/// How the normal restitution depends on the normal approach speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestitutionLaw {
    /// Bizon et al.: `e(v) = max(e_min, 1 - (1 - e_min)(v / sqrt(g d))^(3/4))` (physics.md §2.1).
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
    /// e for normal approach speed `vn >= 0` (physics.md §2.1).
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
    /// Every collision, with balls and with the container (default; physics.md §2.2).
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

/// The TC model: a collision within `tc` of a participant's previous collision is elastic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcModel {
    /// Contact duration t_c in reduced time; 0 switches TC off.
    pub tc: f64,
    pub scope: TcScope,
    pub tangential: TcTangential,
}

impl TcModel {
    /// Whether TC applies to a collision at time `t` whose participants last collided at `last`.
    #[inline]
    pub fn triggered(&self, is_pair: bool, t: f64, last: f64) -> bool {
        self.tc > 0.0 && (is_pair || self.scope == TcScope::All) && t - last < self.tc
    }
}

/// The (e, beta-rule) pair for one contact: TC-elastic or the material's own (physics.md §2.3).
#[inline]
pub fn resolve(material: &Material, tc: &TcModel, tc_engaged: bool) -> (Option<f64>, Tangential) {
    if tc_engaged {
        let tangential = match tc.tangential {
            TcTangential::Smooth => Tangential::Fixed(-1.0),
            TcTangential::Rough => Tangential::Fixed(1.0),
            TcTangential::Walton => Tangential::Walton {
                mu: material.mu,
                beta0: material.beta0,
            },
        };
        (Some(1.0), tangential)
    } else {
        (
            None,
            Tangential::Walton {
                mu: material.mu,
                beta0: material.beta0,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// physics.md §2.1 table: e(0.01) = 0.99051, e(0.1) = 0.94665, e(0.5) = 0.82162, e(>=1) = 0.7.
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
        };
        assert!(tc.triggered(true, 1.0, 0.98));
        assert!(!tc.triggered(true, 1.0, 0.96));
        assert!(
            !tc.triggered(false, 1.0, 0.99),
            "pairs-only scope ignores walls"
        );
        let off = TcModel { tc: 0.0, ..tc };
        assert!(!off.triggered(true, 1.0, 1.0));
    }
}
