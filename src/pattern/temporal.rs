//! What the paper's classes need beyond one snapshot (docs/physics.md §9.4): the temporal
//! period of a pattern, from the correlation of height fields at the same phase 1, 2 and 4
//! cycles apart, and its class (flat, stripes, squares, hexagons).

use serde::{Deserialize, Serialize};

use super::field::Field;
use super::spectrum::PatternMetrics;

/// The lags tested, in drive cycles.
pub const LAGS: [u32; 3] = [1, 2, 4];
/// A lag is a period if the fields that far apart correlate at least this well.
pub const PERIOD_CORRELATION: f64 = 0.5;
/// Below this Q2 a pattern is not stripes (stripes have Q2 near 1, squares and hexagons near 0).
pub const STRIPES_Q2: f64 = 0.5;

/// The mean correlation of the fields at one lag.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LagCorrelation {
    pub lag: u32,
    /// Mean Pearson correlation of the smoothed fields `lag` cycles apart at the same phase.
    pub correlation: f64,
    /// How many pairs of fields it averages (0: the window is too short for this lag).
    pub pairs: usize,
}

/// Mean correlations at [`LAGS`] of the fields `frames`, each with its cycle and phase: every
/// pair of fields at the same phase `lag` cycles apart.
pub fn correlations(frames: &[(u64, u32, &Field)]) -> Vec<LagCorrelation> {
    let at: std::collections::BTreeMap<(u64, u32), &Field> =
        frames.iter().map(|&(c, j, f)| ((c, j), f)).collect();
    LAGS.iter()
        .map(|&lag| {
            let (mut sum, mut pairs) = (0.0, 0);
            for (&(c, j), a) in &at {
                if let Some(b) = at.get(&(c + u64::from(lag), j)) {
                    sum += a.correlation(b);
                    pairs += 1;
                }
            }
            LagCorrelation {
                lag,
                correlation: if pairs > 0 { sum / pairs as f64 } else { 0.0 },
                pairs,
            }
        })
        .collect()
}

/// The temporal period: the shortest lag at which the fields correlate at least
/// [`PERIOD_CORRELATION`] (`None`: no lag does, nothing persists).
pub fn period(correlations: &[LagCorrelation]) -> Option<u32> {
    correlations
        .iter()
        .filter(|c| c.pairs > 0 && c.correlation >= PERIOD_CORRELATION)
        .map(|c| c.lag)
        .min()
}

/// The paper's pattern classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PatternClass {
    /// Nothing persists from cycle to cycle (no temporal period).
    Flat,
    Stripes,
    Squares,
    Hexagons,
}

impl PatternClass {
    pub fn name(self) -> &'static str {
        match self {
            PatternClass::Flat => "flat",
            PatternClass::Stripes => "stripes",
            PatternClass::Squares => "squares",
            PatternClass::Hexagons => "hexagons",
        }
    }
}

/// The class of a pattern with metrics `m` (at its clearest phase) and temporal period `period`:
/// flat without a period; else stripes if Q2 >= [`STRIPES_Q2`] (two opposite peaks give every
/// even order), else squares or hexagons by the larger of Q4 and Q6.
pub fn classify(m: &PatternMetrics, period: Option<u32>) -> PatternClass {
    match period {
        None => PatternClass::Flat,
        Some(_) if m.q2 >= STRIPES_Q2 => PatternClass::Stripes,
        Some(_) if m.q4 >= m.q6 => PatternClass::Squares,
        Some(_) => PatternClass::Hexagons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(sign: f64, phase: usize) -> Field {
        // A fixed random-looking pattern, its sign flipped on odd "impacts", plus a phase tag.
        let values = (0..64)
            .map(|i| sign * ((i * 37 % 11) as f64 - 5.0) + 0.01 * phase as f64)
            .collect();
        Field { n: 8, values }
    }

    /// A pattern that flips sign every cycle (f/2) has period 2; one that flips every second
    /// cycle (f/4) has period 4; one that never repeats has none.
    fn borrow(v: &[(u64, u32, Field)]) -> Vec<(u64, u32, &Field)> {
        v.iter().map(|(c, j, f)| (*c, *j, f)).collect()
    }

    #[test]
    fn periods_from_alternating_fields() {
        let cycles = |flip_every: u64, k: u64| -> Vec<(u64, u32, Field)> {
            (0..=k)
                .flat_map(|c| {
                    let sign = if (c / flip_every).is_multiple_of(2) {
                        1.0
                    } else {
                        -1.0
                    };
                    (0..4).map(move |j| (c, j, field(sign, j as usize)))
                })
                .collect()
        };
        let h = cycles(1, 4);
        let half = correlations(&borrow(&h));
        assert!((half[0].correlation + 1.0).abs() < 1e-3, "{half:?}");
        assert!((half[1].correlation - 1.0).abs() < 1e-12);
        assert_eq!(period(&half), Some(2));
        let q = cycles(2, 8);
        let quarter = correlations(&borrow(&q));
        assert_eq!(period(&quarter), Some(4));
        assert_eq!(quarter[2].pairs, 5 * 4);
        // Independent fields: no lag correlates.
        let noise: Vec<(u64, u32, Field)> = (0..6u64)
            .map(|c| {
                let values = (0..16u64)
                    .map(|i| (((i + 7 * c) * 2_654_435_761) % 97) as f64)
                    .collect();
                (c, 0, Field { n: 4, values })
            })
            .collect();
        let nc = correlations(&borrow(&noise));
        assert_eq!(period(&nc), None, "{nc:?}");
    }

    #[test]
    fn classes_from_orders() {
        let m = |q2, q4, q6| PatternMetrics {
            contrast: 1.0,
            wavelength: 20.0,
            q2,
            q4,
            q6,
        };
        assert_eq!(classify(&m(0.95, 0.9, 0.8), Some(2)), PatternClass::Stripes);
        assert_eq!(
            classify(&m(0.05, 0.85, 0.05), Some(2)),
            PatternClass::Squares
        );
        assert_eq!(
            classify(&m(0.1, 0.06, 0.84), Some(4)),
            PatternClass::Hexagons
        );
        assert_eq!(classify(&m(0.95, 0.9, 0.8), None), PatternClass::Flat);
    }
}
