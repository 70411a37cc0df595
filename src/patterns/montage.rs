//! `montage.png`: the cases' smoothed surfaces laid out as the 1998 paper's Fig. 1 (panels a, b,
//! c, d in the left column, e, f, g, h in the right; c and d are case cd one cycle apart), each
//! labelled with the panel's drive and pattern and what was measured.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::report::Pending;
use super::{CaseRecord, Panels};
use crate::config::LayerCase;
use crate::pattern::ramp;
use crate::reproduce::plot::{font, render_png, Figure};

/// Pixels of a panel's field, of the label above it, and of the margins.
const SIDE: u32 = 300;
const LABEL: u32 = 58;
const MARGIN: u32 = 16;

/// The panels in Fig. 1's order: (column, row) -> (panel letter, case, which of its fields).
const LAYOUT: [(&str, LayerCase, usize); 8] = [
    ("a", LayerCase::A, 0),
    ("b", LayerCase::B, 0),
    ("c", LayerCase::Cd, 0),
    ("d", LayerCase::Cd, 1),
    ("e", LayerCase::E, 0),
    ("f", LayerCase::F, 0),
    ("g", LayerCase::G, 0),
    ("h", LayerCase::H, 0),
];

struct Montage<'a> {
    cases: &'a [(CaseRecord, Option<Panels>)],
    pending: &'a [Pending],
}

pub(super) fn write(
    path: &Path,
    cases: &[(CaseRecord, Option<Panels>)],
    pending: &[Pending],
) -> Result<(), String> {
    render_png(&Montage { cases, pending }, path)
}

impl Figure for Montage<'_> {
    fn size(&self) -> (u32, u32) {
        (
            2 * (SIDE + 2 * MARGIN),
            4 * (SIDE + LABEL + MARGIN) + MARGIN,
        )
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), Box<dyn std::error::Error>>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        for (k, (letter, case, which)) in LAYOUT.iter().enumerate() {
            let (col, row) = ((k / 4) as u32, (k % 4) as u32);
            let x0 = (col * (SIDE + 2 * MARGIN) + MARGIN) as i32;
            let y0 = (row * (SIDE + LABEL + MARGIN) + MARGIN) as i32;
            let info = case.info();
            let rec = self.cases.iter().find(|(r, _)| r.case == *case);
            let title = format!(
                "({letter}) Gamma = {}, f* = {}: {} at f/{}",
                info.gamma, info.f_star, info.pattern, info.temporal_period
            );
            root.draw(&Text::new(title, (x0, y0), font(14)))?;
            let field = rec.and_then(|(_, p)| {
                p.as_ref()
                    .and_then(|p| p.fields.get(*which).map(|(c, f)| (p.grid, *c, f)))
            });
            let measured = match rec.and_then(|(r, _)| r.patterns()) {
                Some(s) => format!(
                    "ours: {}, {}, wavelength {:.1} d",
                    s.class.name(),
                    s.temporal_period
                        .map_or("no period".into(), |t| format!("f/{t}")),
                    s.clearest.wavelength
                ),
                None => self
                    .pending
                    .iter()
                    .find(|p| p.case == *case)
                    .map_or_else(|| "not run yet".into(), |p| p.state.clone()),
            };
            let cycle = field.map_or(String::new(), |(_, c, _)| format!(" (cycle {c})"));
            root.draw(&Text::new(
                format!("{measured}{cycle}"),
                (x0, y0 + 20),
                font(13),
            ))?;
            let top = y0 + LABEL as i32 - 12;
            match field {
                Some((n, _, values)) if n > 0 && values.len() == n * n => {
                    draw_field(root, (x0, top), n, values)?;
                }
                _ => {
                    root.draw(&Rectangle::new(
                        [(x0, top), (x0 + SIDE as i32, top + SIDE as i32)],
                        RGBColor(220, 220, 220).filled(),
                    ))?;
                }
            }
        }
        Ok(())
    }
}

/// The field seen from above (x right, y up), colours from its mean - 2.5 sd to mean + 2.5 sd.
fn draw_field<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    n: usize,
    values: &[f64],
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let len = values.len() as f64;
    let mean = values.iter().sum::<f64>() / len;
    let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / len).sqrt();
    let (lo, span) = (mean - 2.5 * sd, (5.0 * sd).max(1e-12));
    let cell = SIDE as f64 / n as f64;
    for iy in 0..n {
        for ix in 0..n {
            let x = ((values[iy * n + ix] - lo) / span) as f32;
            let [r, g, b] = ramp(x);
            let px = x0 + (ix as f64 * cell) as i32;
            let py = y0 + ((n - 1 - iy) as f64 * cell) as i32;
            let (qx, qy) = (
                x0 + ((ix + 1) as f64 * cell) as i32,
                y0 + ((n - iy) as f64 * cell) as i32,
            );
            root.draw(&Rectangle::new(
                [(px, py), (qx, qy)],
                RGBColor(r, g, b).filled(),
            ))?;
        }
    }
    Ok(())
}
