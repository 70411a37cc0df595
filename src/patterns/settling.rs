//! Whether a case had settled: its pattern metrics at phase 0 of every cycle before the export
//! window (the pattern watch's history), as the means of the last two blocks of cycles in
//! `report.md` and as time series in `settling.png`. A pattern that still drifts between the two
//! blocks by more than it scatters within them had not settled.

use std::path::Path;

use std::error::Error;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::CaseRecord;
use crate::pattern::{FrameMetrics, PatternSummary};
use crate::reproduce::plot::{chart_on, font, render_png, titled_panels, Figure, COLORS};

/// Cycles per block: the report compares the last two blocks before the window.
pub const BLOCK_CYCLES: usize = 25;

/// Mean and standard deviation over a block's cycles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stat {
    pub mean: f64,
    pub sd: f64,
}

impl std::fmt::Display for Stat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.2} ± {:.2}", self.mean, self.sd)
    }
}

/// A block of cycles of the history.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    pub first_cycle: u64,
    pub last_cycle: u64,
    pub contrast: Stat,
    pub q2: Stat,
    pub q4: Stat,
    pub q6: Stat,
}

impl Block {
    fn of(frames: &[FrameMetrics]) -> Option<Block> {
        let (first, last) = (frames.first()?, frames.last()?);
        let n = frames.len() as f64;
        let stat = |f: fn(&FrameMetrics) -> f64| {
            let mean = frames.iter().map(f).sum::<f64>() / n;
            let var = frames.iter().map(|m| (f(m) - mean).powi(2)).sum::<f64>() / n;
            Stat {
                mean,
                sd: var.sqrt(),
            }
        };
        Some(Block {
            first_cycle: first.cycle,
            last_cycle: last.cycle,
            contrast: stat(|m| m.metrics.contrast),
            q2: stat(|m| m.metrics.q2),
            q4: stat(|m| m.metrics.q4),
            q6: stat(|m| m.metrics.q6),
        })
    }
}

/// The last two blocks of the history, of [`BLOCK_CYCLES`] cycles each (half the history each
/// when it is shorter than two blocks); `None` for a history of fewer than two cycles.
pub fn last_blocks(history: &[FrameMetrics]) -> Option<(Block, Block)> {
    let k = BLOCK_CYCLES.min(history.len() / 2);
    if k == 0 {
        return None;
    }
    let n = history.len();
    Some((
        Block::of(&history[n - 2 * k..n - k])?,
        Block::of(&history[n - k..])?,
    ))
}

/// The report's line for one case.
pub fn line(rec: &CaseRecord) -> Option<String> {
    let (a, b) = last_blocks(&rec.patterns()?.history)?;
    Some(format!(
        "- {}: cycles {}-{} then {}-{}: Q2 {} then {}, Q4 {} then {}, Q6 {} then {}, contrast {} then {} d",
        rec.case,
        a.first_cycle,
        a.last_cycle,
        b.first_cycle,
        b.last_cycle,
        a.q2,
        b.q2,
        a.q4,
        b.q4,
        a.q6,
        b.q6,
        a.contrast,
        b.contrast
    ))
}

/// Pixels of one case's row.
const ROW: u32 = 230;

/// The cases with a history, each with its patterns (read from its summary once).
struct Settling<'a> {
    cases: Vec<(&'a CaseRecord, PatternSummary)>,
}

/// `settling.png`: per case done, Q2, Q4, Q6 (left) and the contrast (right) at phase 0 of every
/// cycle before its window. Nothing is written when no case has a history.
pub fn write(path: &Path, cases: &[&CaseRecord]) -> Result<(), String> {
    let cases: Vec<(&CaseRecord, PatternSummary)> = cases
        .iter()
        .filter_map(|&r| Some((r, r.patterns().filter(|p| !p.history.is_empty())?)))
        .collect();
    if cases.is_empty() {
        return Ok(());
    }
    render_png(&Settling { cases }, path)
}

/// One panel of the figure: `caption`, the cycles of `history` across, 0 to `y_max` up.
fn panel<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    history: &[FrameMetrics],
    y_max: f64,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let x_max = history.last().map_or(1, |m| m.cycle.max(1)) as f64;
    let mut chart = chart_on(area, caption, 40).build_cartesian_2d(0.0..x_max, 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("cycle")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style(font(12))
        .draw()?;
    Ok(chart)
}

impl Figure for Settling<'_> {
    fn size(&self) -> (u32, u32) {
        (1100, 40 + ROW * self.cases.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), Box<dyn Error>>
    where
        DB::ErrorType: 'static,
    {
        let rows = titled_panels(
            root,
            "Settling: the pattern at phase 0 of every cycle before the export window",
            (self.cases.len(), 2),
        )?;
        for (k, (rec, p)) in self.cases.iter().enumerate() {
            let h = &p.history;
            let info = rec.case.info();
            let caption = format!(
                "{}: Gamma {}, f* {} (paper: {}); Q2 red, Q4 blue, Q6 green",
                rec.case, info.gamma, info.f_star, info.pattern
            );
            let mut q = panel(&rows[2 * k], &caption, h, 1.0)?;
            let pick: [fn(&FrameMetrics) -> f64; 3] =
                [|m| m.metrics.q2, |m| m.metrics.q4, |m| m.metrics.q6];
            for (colour, f) in COLORS[1..].iter().zip(pick) {
                q.draw_series(LineSeries::new(
                    h.iter().map(|m| (m.cycle as f64, f(m))),
                    colour.stroke_width(1),
                ))?;
            }
            let c_max = h.iter().map(|m| m.metrics.contrast).fold(0.0, f64::max);
            let caption = format!("{}: contrast (d)", rec.case);
            let mut c = panel(&rows[2 * k + 1], &caption, h, (1.1 * c_max).max(1e-3))?;
            c.draw_series(LineSeries::new(
                h.iter().map(|m| (m.cycle as f64, m.metrics.contrast)),
                COLORS[0].stroke_width(1),
            ))?;
        }
        Ok(())
    }
}
