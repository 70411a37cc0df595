//! [`PatternWatch`], the observer of a layer run's patterns (docs/physics.md §9.4): the metrics
//! of the top surface at phase 0 of every cycle (the settling history) and at every sampled
//! phase of the run's last cycles (the window), and from the window the clearest phase, the
//! temporal period and the class: the summary's `patterns` object.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::field::{smooth, top_heights, Field};
use super::spectrum::{metrics, PatternMetrics};
use super::temporal::{classify, correlations, period, LagCorrelation, PatternClass};
use super::{grid_for, SMOOTHING};
use crate::engine::Container;
use crate::run::{Observation, Observer};
use crate::scene::Setup;

/// The metrics of one sampled instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameMetrics {
    pub cycle: u64,
    pub phase: u32,
    #[serde(flatten)]
    pub metrics: PatternMetrics,
}

/// Means and spreads over the window's cycles at one phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseMetrics {
    pub phase: u32,
    /// Frames averaged.
    pub frames: usize,
    pub contrast: f64,
    pub contrast_sd: f64,
    /// The most frequent wavelength over those frames (ties: the longest), d.
    pub wavelength: f64,
    /// The mean wavelength over those frames, d, as the benchmark's `phase_conditioned`
    /// averages it (between the discrete shells when they vary). Absent in summaries written
    /// before it existed.
    #[serde(default)]
    pub wavelength_mean: Option<f64>,
    pub q2: f64,
    pub q4: f64,
    pub q6: f64,
}

/// The summary's `patterns` object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatternSummary {
    /// Cells per side of the height field (cells of about one diameter: 100 for the 100 d box,
    /// the benchmark's grid) and the Gaussian smoothing in cells.
    pub grid: usize,
    pub smoothing_cells: f64,
    /// The window: the first cycle, its length in cycles, samples per cycle.
    pub window_first_cycle: u64,
    pub window_cycles: u64,
    pub phases: u32,
    /// Frames the window holds: `window_cycles * phases + 1` when complete.
    pub window_frames: usize,
    /// The phase of largest mean contrast, and the metrics there.
    pub clearest: PhaseMetrics,
    pub per_phase: Vec<PhaseMetrics>,
    pub correlations: Vec<LagCorrelation>,
    /// Drive cycles after which the pattern repeats (null: nothing persists).
    pub temporal_period: Option<u32>,
    pub class: PatternClass,
    /// Phase 0 of every cycle before the window.
    pub history: Vec<FrameMetrics>,
}

/// What a checkpoint keeps of a [`PatternWatch`].
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Saved {
    window_first_cycle: u64,
    window_cycles: u64,
    history: Vec<FrameMetrics>,
    window: Vec<FrameMetrics>,
    /// The window's smoothed fields, in the order of `window` (packed: 257 fields of 10^4
    /// values at the end of a window).
    #[serde(with = "crate::packed")]
    fields: Vec<Vec<f64>>,
}

/// The observer. Needs the run's samples (`phases` per cycle).
pub struct PatternWatch {
    container: Container,
    radii: Vec<f64>,
    grid: usize,
    phases: u32,
    window_first_cycle: u64,
    window_cycles: u64,
    history: Vec<FrameMetrics>,
    window: Vec<FrameMetrics>,
    fields: Vec<Field>,
    positions: Vec<DVec3>,
}

impl PatternWatch {
    /// The patterns of `setup`'s layer, with a window of the `window_cycles` cycles that end at
    /// `end_cycle` (fewer if the run is shorter).
    pub fn new(setup: &Setup, end_cycle: u64, window_cycles: u64) -> PatternWatch {
        let c = setup.world.container;
        let window_cycles = window_cycles.min(end_cycle);
        PatternWatch {
            container: c,
            radii: setup.radii.clone(),
            grid: grid_for(c.width),
            phases: setup.params.phases,
            window_first_cycle: end_cycle - window_cycles,
            window_cycles,
            history: Vec::new(),
            window: Vec::new(),
            fields: Vec::new(),
            positions: Vec::new(),
        }
    }

    /// The smoothed height field and its metrics for the states of `obs`.
    fn field(&mut self, obs: &Observation<'_>) -> Option<(Field, PatternMetrics)> {
        let c = &self.container;
        let plate_z = c.z_box(c.omega * obs.time.tau);
        self.positions.clear();
        self.positions.extend(obs.states.iter().map(|s| s.r));
        let raw = top_heights(&self.positions, &self.radii, plate_z, c.width, self.grid)?;
        let smoothed = smooth(&raw, SMOOTHING);
        let m = metrics(&smoothed, c.width);
        Some((smoothed, m))
    }

    /// Take the run's end (phase 0 of the end cycle), which the run's samples leave out.
    pub fn end(&mut self, obs: &Observation<'_>) {
        self.take(obs, 0);
    }

    fn take(&mut self, obs: &Observation<'_>, phase: u32) {
        let cycle = obs.time.cycle;
        let in_window = cycle >= self.window_first_cycle;
        if !in_window && phase != 0 {
            return;
        }
        let Some((field, metrics)) = self.field(obs) else {
            return;
        };
        let fm = FrameMetrics {
            cycle,
            phase,
            metrics,
        };
        if in_window {
            self.window.push(fm);
            self.fields.push(field);
        } else {
            self.history.push(fm);
        }
    }

    /// The summary, once the window has frames.
    pub fn summary(&self) -> Option<PatternSummary> {
        if self.window.is_empty() {
            return None;
        }
        // Phase by phase over the window's whole cycles: the endpoint (phase 0 of the end
        // cycle, which the export carries) is left out, as the benchmark's
        // `phase_conditioned` leaves out a profile's last frame.
        let end = self.window_first_cycle + self.window_cycles;
        let per_phase: Vec<PhaseMetrics> = (0..self.phases)
            .filter_map(|j| {
                let frames: Vec<&PatternMetrics> = self
                    .window
                    .iter()
                    .filter(|f| f.phase == j && f.cycle < end)
                    .map(|f| &f.metrics)
                    .collect();
                phase_metrics(j, &frames)
            })
            .collect();
        let clearest = *per_phase
            .iter()
            .max_by(|a, b| a.contrast.total_cmp(&b.contrast))?;
        let frames: Vec<(u64, u32, &Field)> = self
            .window
            .iter()
            .zip(&self.fields)
            .map(|(f, field)| (f.cycle, f.phase, field))
            .collect();
        let correlations = correlations(&frames);
        let temporal_period = period(&correlations);
        let clearest_metrics = PatternMetrics {
            contrast: clearest.contrast,
            wavelength: clearest.wavelength,
            q2: clearest.q2,
            q4: clearest.q4,
            q6: clearest.q6,
        };
        Some(PatternSummary {
            grid: self.grid,
            smoothing_cells: SMOOTHING,
            window_first_cycle: self.window_first_cycle,
            window_cycles: self.window_cycles,
            phases: self.phases,
            window_frames: self.window.len(),
            clearest,
            class: classify(&clearest_metrics, temporal_period),
            per_phase,
            correlations,
            temporal_period,
            history: self.history.clone(),
        })
    }

    /// The smoothed fields of the window with their cycle and phase (for the montage).
    pub fn window_fields(&self) -> impl Iterator<Item = (&FrameMetrics, &Field)> {
        self.window.iter().zip(&self.fields)
    }
}

/// Means over `frames` at phase `j` (`None` without frames).
fn phase_metrics(j: u32, frames: &[&PatternMetrics]) -> Option<PhaseMetrics> {
    if frames.is_empty() {
        return None;
    }
    let n = frames.len() as f64;
    let mean = |f: fn(&PatternMetrics) -> f64| frames.iter().map(|m| f(m)).sum::<f64>() / n;
    let contrast = mean(|m| m.contrast);
    let sd = (frames
        .iter()
        .map(|m| (m.contrast - contrast).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    // The modal wavelength: the shells are discrete, so a mean would fall between them.
    let mut wavelengths: Vec<f64> = frames.iter().map(|m| m.wavelength).collect();
    wavelengths.sort_by(f64::total_cmp);
    let mut best = (0, 0.0);
    let mut i = 0;
    while i < wavelengths.len() {
        let run = wavelengths[i..]
            .iter()
            .take_while(|&&w| w == wavelengths[i])
            .count();
        if run >= best.0 {
            best = (run, wavelengths[i]);
        }
        i += run;
    }
    Some(PhaseMetrics {
        phase: j,
        frames: frames.len(),
        contrast,
        contrast_sd: sd,
        wavelength: best.1,
        wavelength_mean: Some(mean(|m| m.wavelength)),
        q2: mean(|m| m.q2),
        q4: mean(|m| m.q4),
        q6: mean(|m| m.q6),
    })
}

impl Observer for PatternWatch {
    fn observe(&mut self, obs: &Observation<'_>) {
        if let Some(j) = obs.phase {
            self.take(obs, j);
        }
    }

    fn save(&self) -> Option<(String, toml::Value)> {
        let saved = Saved {
            window_first_cycle: self.window_first_cycle,
            window_cycles: self.window_cycles,
            history: self.history.clone(),
            window: self.window.clone(),
            fields: self.fields.iter().map(|f| f.values.clone()).collect(),
        };
        toml::Value::try_from(saved)
            .ok()
            .map(|v| ("patterns".to_string(), v))
    }

    fn load(&mut self, _name: &str, state: &toml::Value) -> Result<(), String> {
        let saved: Saved = state.clone().try_into().map_err(|e| format!("{e}"))?;
        if saved.fields.len() != saved.window.len()
            || saved
                .fields
                .iter()
                .any(|f| f.len() != self.grid * self.grid)
        {
            return Err(format!(
                "the saved pattern fields do not match a {0} x {0} grid",
                self.grid
            ));
        }
        self.history = saved.history;
        if (saved.window_first_cycle, saved.window_cycles)
            != (self.window_first_cycle, self.window_cycles)
        {
            // A resumed run with another end: the saved window is not this run's; its frames
            // before the checkpoint are lost (the summary's `window_frames` shows it), and the
            // saved frames of the old window that precede the new one are settling history.
            self.history.extend(
                saved
                    .window
                    .iter()
                    .filter(|f| f.phase == 0 && f.cycle < self.window_first_cycle),
            );
            return Ok(());
        }
        self.window = saved.window;
        self.fields = saved
            .fields
            .into_iter()
            .map(|values| Field {
                n: self.grid,
                values,
            })
            .collect();
        Ok(())
    }
}
