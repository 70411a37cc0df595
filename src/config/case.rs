//! The seven simulation panels of Bizon et al., Phys. Rev. Lett. 80, 57 (1998), Fig. 1, as the
//! public benchmark cbizon/granular_benchmark fixes them (`challenge/cases.json`,
//! `reference/manifests/cases.json`): drive strength Gamma, dimensionless frequency f*, the
//! pattern and its temporal period, the cycle at which the reference runs count the layer as
//! settled, and how many cycles the benchmark's trajectory export covers after it
//! (docs/physics.md §9). The `case` key of the `layer` scene selects one.

use serde::{Deserialize, Serialize};

/// A panel of the 1998 paper's Fig. 1 (`c` and `d` are one run at two phases).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LayerCase {
    A,
    B,
    Cd,
    E,
    F,
    G,
    H,
}

/// What a panel fixes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaseInfo {
    /// Gamma = 4 pi^2 f^2 A / g.
    pub gamma: f64,
    /// f* = f sqrt(H / g), H the layer depth.
    pub f_star: f64,
    /// The pattern the paper shows.
    pub pattern: &'static str,
    /// The pattern's period in drive cycles (2: f/2, 4: f/4).
    pub temporal_period: u32,
    /// Cycles from a fresh start to the settled state the benchmark exports from (panel e: the
    /// 1998 code aborts before it settles; 300 is the length the reference run reached).
    pub settled_cycles: u64,
    /// Cycles of the benchmark's trajectory export after the settled state.
    pub export_cycles: u64,
}

impl LayerCase {
    pub const ALL: [LayerCase; 7] = [
        LayerCase::A,
        LayerCase::B,
        LayerCase::Cd,
        LayerCase::E,
        LayerCase::F,
        LayerCase::G,
        LayerCase::H,
    ];

    /// The name used in keys, file names and reports: `a`, `b`, `cd`, ... `h`.
    pub fn name(self) -> &'static str {
        match self {
            LayerCase::A => "a",
            LayerCase::B => "b",
            LayerCase::Cd => "cd",
            LayerCase::E => "e",
            LayerCase::F => "f",
            LayerCase::G => "g",
            LayerCase::H => "h",
        }
    }

    pub fn from_name(name: &str) -> Option<LayerCase> {
        LayerCase::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The panel's values (`challenge/cases.json` and `reference/manifests/cases.json` of the
    /// benchmark).
    pub fn info(self) -> CaseInfo {
        let c = |gamma, f_star, pattern, temporal_period, settled_cycles, export_cycles| CaseInfo {
            gamma,
            f_star,
            pattern,
            temporal_period,
            settled_cycles,
            export_cycles,
        };
        match self {
            LayerCase::A => c(3.0, 0.27, "squares", 2, 680, 4),
            LayerCase::B => c(3.0, 0.44, "stripes", 2, 2700, 4),
            LayerCase::Cd => c(4.0, 0.38, "alternating hexagons", 2, 300, 4),
            LayerCase::E => c(5.0, 0.44, "flat", 2, 300, 4),
            LayerCase::F => c(5.79, 0.47, "squares", 4, 212, 8),
            LayerCase::G => c(6.0, 0.84, "stripes", 4, 300, 8),
            LayerCase::H => c(7.0, 0.75, "hexagons", 4, 300, 8),
        }
    }

    /// The run length a panel asks for: settled, then exported.
    pub fn cycles(self) -> u64 {
        let i = self.info();
        i.settled_cycles + i.export_cycles
    }
}

impl std::fmt::Display for LayerCase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_serialise_as_the_benchmark_keys() {
        for c in LayerCase::ALL {
            assert_eq!(LayerCase::from_name(c.name()), Some(c));
            let v = toml::Value::try_from(c).unwrap();
            assert_eq!(v.as_str(), Some(c.name()));
        }
        assert_eq!(LayerCase::from_name("c"), None);
        assert_eq!(LayerCase::H.cycles(), 308);
        assert_eq!(LayerCase::A.cycles(), 684);
    }
}
