//! What a recording of the 1998 layer holds besides the balls (docs/physics.md §9.4): per frame
//! the top surface as an image (`layer/height`, the smoothed height field the pattern metrics
//! use, seen from above with x to the right and y up), the metrics as time series
//! (`pattern/contrast`, `pattern/wavelength`, `pattern/q2`, `pattern/q4`, `pattern/q6`), and
//! the balls coloured by their height above the plate. Computed on the logger thread.

use rerun::{Color, RecordingStream, Rgba32, Scalars, SeriesLines, TimeColumn};

use super::{paths, FrameHead, TIMELINE};
use crate::engine::{Container, ParticleState};
use crate::pattern::field::{smooth, top_heights};
use crate::pattern::spectrum::metrics;
use crate::pattern::{grid_for, ramp, SMOOTHING};
use crate::scene::Setup;

/// The pattern series, their labels and colours (Okabe-Ito: black is invisible on the dark
/// background, so orange, sky blue, bluish green, vermillion, reddish purple).
const SERIES: [(&str, &str, [u8; 3]); 5] = [
    ("contrast", "contrast [d]", [230, 159, 0]),
    ("wavelength", "wavelength [d]", [86, 180, 233]),
    ("q2", "Q2", [0, 158, 115]),
    ("q4", "Q4", [213, 94, 0]),
    ("q6", "Q6", [204, 121, 167]),
];

/// Heights above the plate drawn from the bottom to the top of the colour ramp, d.
pub(crate) const BALL_HEIGHT_RANGE: f64 = 12.0;

/// The layer's part of the logger.
pub(crate) struct LayerView {
    container: Container,
    radii: Vec<f64>,
    grid: usize,
    /// Frames with balls: phase 0 of every this many cycles while settling, every frame from
    /// `dense_from_cycle` on.
    pub(crate) balls_every: u64,
    pub(crate) dense_from_cycle: u64,
    positions: Vec<glam::DVec3>,
}

impl LayerView {
    pub(crate) fn new(setup: &Setup, dense_from_cycle: u64) -> LayerView {
        let c = setup.world.container;
        LayerView {
            container: c,
            radii: setup.radii.clone(),
            grid: grid_for(c.width),
            balls_every: 10,
            dense_from_cycle,
            positions: Vec::new(),
        }
    }

    /// Whether the frame with `head` carries the balls.
    pub(crate) fn has_balls(&self, head: &FrameHead) -> bool {
        head.cycle >= self.dense_from_cycle || head.cycle.is_multiple_of(self.balls_every)
    }

    pub(crate) fn plate_z(&self, tau: f64) -> f64 {
        self.container.z_box(self.container.omega * tau)
    }

    pub(crate) fn log_static(&self, rec: &RecordingStream) -> Result<(), String> {
        for (name, label, [r, g, b]) in SERIES {
            rec.log_static(
                format!("{}/{name}", paths::PATTERN),
                &SeriesLines::new()
                    .with_names([label])
                    .with_colors([Color::from_rgb(r, g, b)]),
            )
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// The height images and the metrics of `frames` (states `n` per frame).
    pub(crate) fn frames(
        &mut self,
        rec: &RecordingStream,
        heads: &[FrameHead],
        states: &[ParticleState],
    ) -> Result<(), String> {
        let k = heads.len();
        if k == 0 {
            return Ok(());
        }
        let n = states.len() / k;
        let mut series: [Vec<f64>; 5] = Default::default();
        let mut times = Vec::with_capacity(k);
        for (i, head) in heads.iter().enumerate() {
            self.positions.clear();
            self.positions
                .extend(states[i * n..(i + 1) * n].iter().map(|s| s.r));
            let plate = self.plate_z(head.tau);
            let Some(raw) = top_heights(
                &self.positions,
                &self.radii,
                plate,
                self.container.width,
                self.grid,
            ) else {
                continue;
            };
            let field = smooth(&raw, SMOOTHING);
            let m = metrics(&field, self.container.width);
            for (s, v) in series
                .iter_mut()
                .zip([m.contrast, m.wavelength, m.q2, m.q4, m.q6])
            {
                s.push(v);
            }
            times.push(head.t_s);
            rec.set_duration_secs(TIMELINE, head.t_s);
            rec.log(paths::HEIGHT, &height_image(&field.values, self.grid))
                .map_err(|e| e.to_string())?;
        }
        for ((name, _, _), values) in SERIES.iter().zip(series) {
            rec.send_columns(
                format!("{}/{name}", paths::PATTERN),
                [TimeColumn::new_duration_secs(
                    TIMELINE,
                    times.iter().copied(),
                )],
                Scalars::new(values)
                    .columns_of_unit_batches()
                    .map_err(|e| e.to_string())?,
            )
            .map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// The field as an RGB image seen from above: row 0 at the top is the largest y; colours from
/// mean - 2.5 sd (dark) to mean + 2.5 sd (bright) of this frame's field.
fn height_image(values: &[f64], n: usize) -> rerun::Image {
    let len = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / len;
    let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / len).sqrt();
    let (lo, span) = (mean - 2.5 * sd, (5.0 * sd).max(1e-12));
    let mut rgb = Vec::with_capacity(3 * n * n);
    for row in (0..n).rev() {
        for col in 0..n {
            let x = ((values[row * n + col] - lo) / span).clamp(0.0, 1.0) as f32;
            rgb.extend_from_slice(&ramp(x));
        }
    }
    rerun::Image::from_rgb24(rgb, [n as u32, n as u32])
}

/// The ball colour of height `h` above the plate (d).
pub(crate) fn height_colour(h: f64) -> Rgba32 {
    let [r, g, b] = ramp((h / BALL_HEIGHT_RANGE) as f32);
    Rgba32::from_rgb(r, g, b)
}
