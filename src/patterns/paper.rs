//! The 1998 paper's Fig. 1 panels measured as a pattern is measured here: the benchmark's
//! `reference/manifests/figure1-paper.json` (cbizon/granular_benchmark), which applies the
//! metrics of `harness/METRICS.md` to crops of the published figure. Its contrast is of image
//! grey levels, not a height; the wavelength and the orders compare directly.

use crate::config::LayerCase;

/// One published panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperPanel {
    pub panel: &'static str,
    /// Standard deviation of the smoothed grey levels (not calibrated as a height).
    pub contrast: f64,
    /// Dominant wavelength, d (box 100 d).
    pub wavelength: f64,
    pub q2: f64,
    pub q4: f64,
    pub q6: f64,
}

const PANELS: [PaperPanel; 8] = [
    PaperPanel {
        panel: "a",
        contrast: 0.23253754476790534,
        wavelength: 33.333333333333336,
        q2: 0.08653452394263852,
        q4: 0.8333315437499963,
        q6: 0.0635628041151391,
    },
    PaperPanel {
        panel: "b",
        contrast: 0.17106874080988246,
        wavelength: 20.0,
        q2: 0.8511013831510215,
        q4: 0.6742506068306947,
        q6: 0.42925349646425837,
    },
    PaperPanel {
        panel: "c",
        contrast: 0.17803359253037637,
        wavelength: 25.0,
        q2: 0.052270231225867304,
        q4: 0.276677216143993,
        q6: 0.4832651740435959,
    },
    PaperPanel {
        panel: "d",
        contrast: 0.21157087109080372,
        wavelength: 25.0,
        q2: 0.04620556581022307,
        q4: 0.3077705182962863,
        q6: 0.4898349944207206,
    },
    PaperPanel {
        panel: "e",
        contrast: 0.10098453610019971,
        wavelength: 16.666666666666668,
        q2: 0.018088485214631737,
        q4: 0.16501468031782762,
        q6: 0.12035640774466118,
    },
    PaperPanel {
        panel: "f",
        contrast: 0.2017219221633768,
        wavelength: 33.333333333333336,
        q2: 0.046980900562779426,
        q4: 0.7584524765206009,
        q6: 0.028621769803737106,
    },
    PaperPanel {
        panel: "g",
        contrast: 0.16275339129883173,
        wavelength: 20.0,
        q2: 0.8738295703632206,
        q4: 0.7770963657498202,
        q6: 0.632824576578405,
    },
    PaperPanel {
        panel: "h",
        contrast: 0.18871597426821404,
        wavelength: 25.0,
        q2: 0.12830836867183762,
        q4: 0.4769955259191449,
        q6: 0.21958471316499062,
    },
];

/// The published panels of a case (`cd`: c and d, one run at two phases).
pub fn panels(case: LayerCase) -> Vec<PaperPanel> {
    let names: &[&str] = match case {
        LayerCase::Cd => &["c", "d"],
        _ => &[case.name()],
    };
    PANELS
        .iter()
        .filter(|p| names.contains(&p.panel))
        .copied()
        .collect()
}

/// The 1998 code's collision rate in the benchmark's reference run of a case
/// (cbizon/granular_benchmark, `reference/generated-300/CASE/run.log`): the closing line's
/// "total number of collisions/Period", the sum of the balls' counters over the run's last leg
/// divided by its periods, so 2 N_bb + N_wall + N_bottom per period, at N = 60 000 (the
/// values as the logs print them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceRate {
    /// The leg's cycles (its start time times the frequency, from the log's first lines, to
    /// the run's end).
    pub cycles: (u64, u64),
    pub per_period: f64,
}

/// The reference run's rate of a case; none for panel e, on which the 1998 code aborts.
pub fn reference_rate(case: LayerCase) -> Option<ReferenceRate> {
    let r = |first, last, per_period| {
        Some(ReferenceRate {
            cycles: (first, last),
            per_period,
        })
    };
    match case {
        LayerCase::A => r(220, 300, 28211095.7625),
        LayerCase::B => r(220, 300, 13323844.1625),
        LayerCase::Cd => r(270, 300, 14196553.1),
        LayerCase::E => None,
        LayerCase::F => r(294, 300, 22909612.833333),
        LayerCase::G => r(220, 300, 8767415.7),
        LayerCase::H => r(220, 300, 6941813.9125),
    }
}
