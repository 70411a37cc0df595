//! The engine's reduced units (length d, mass m, time sqrt(d/g)) and their conversion to SI.

use serde::{Deserialize, Serialize};

use super::{Params, G_STANDARD};

/// Unit conversion between SI and the engine's reduced units (length d, mass m, time sqrt(d/g)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Units {
    /// Length unit, m (the diameter).
    pub length: f64,
    /// Time unit, s.
    pub time: f64,
    /// Mass unit, kg (one sphere).
    pub mass: f64,
}

impl Units {
    pub fn new(p: &Params) -> Units {
        let g = if p.gravity > 0.0 {
            p.gravity
        } else {
            G_STANDARD
        };
        let mass = p.density * std::f64::consts::PI * p.diameter.powi(3) / 6.0;
        Units {
            length: p.diameter,
            time: (p.diameter / g).sqrt(),
            mass,
        }
    }
    pub fn velocity(&self) -> f64 {
        self.length / self.time
    }
    pub fn energy(&self) -> f64 {
        self.mass * self.velocity() * self.velocity()
    }
}
