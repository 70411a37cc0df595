//! The figures of `sidewall reproduce` (plotters): each figure is a [`Figure`] drawn once on an
//! SVG backend and once on an RGB buffer that is encoded as PNG. Text uses the DejaVu Sans font
//! committed under `assets/` (registered with plotters' ab_glyph renderer), so PNGs have labels
//! on machines without system fonts.
//!
//! Owns the drawing only; the numbers come from [`super`].

use std::error::Error;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::engine::CollisionKind;

type PlotResult = Result<(), Box<dyn Error>>;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const FONT_NAME: &str = "sans-serif";

pub(crate) const COLORS: [RGBColor; 4] = [
    RGBColor(0, 0, 0),
    RGBColor(200, 30, 30),
    RGBColor(20, 90, 200),
    RGBColor(20, 140, 60),
];

/// The figures' legend box: boxed, semi-transparent, at `position`.
fn legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> PlotResult
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font(font(13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Something drawable on any backend.
pub trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static;
}

/// Register the committed font as plotters' sans-serif.
fn register_font() -> Result<(), String> {
    plotters::style::register_font(FONT_NAME, FontStyle::Normal, FONT)
        .map_err(|_| "the committed font assets/DejaVuSans.ttf is not a valid font".to_string())
}

/// Draw `fig` to `dir/name.svg` and `dir/name.png`.
pub fn render<F: Figure>(fig: &F, dir: &Path, name: &str) -> Result<(), String> {
    register_font()?;
    let (w, h) = fig.size();
    let svg = dir.join(format!("{name}.svg"));
    {
        let root = SVGBackend::new(&svg, (w, h)).into_drawing_area();
        fig.draw(&root)
            .and_then(|_| root.present().map_err(|e| e.into()))
            .map_err(|e| format!("cannot draw {}: {e}", svg.display()))?;
    }
    render_png(fig, &dir.join(format!("{name}.png")))
}

/// Draw `fig` to the PNG file `png_path` only.
pub fn render_png<F: Figure>(fig: &F, png_path: &Path) -> Result<(), String> {
    register_font()?;
    let (w, h) = fig.size();
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let backend =
            BitMapBackend::<plotters::backend::RGBPixel>::with_buffer_and_format(&mut buf, (w, h))
                .map_err(|e| format!("cannot draw {}: {e}", png_path.display()))?;
        let root = backend.into_drawing_area();
        fig.draw(&root)
            .and_then(|_| root.present().map_err(|e| e.into()))
            .map_err(|e| format!("cannot draw {}: {e}", png_path.display()))?;
    }
    write_png(png_path, w, h, &buf).map_err(|e| format!("cannot write {}: {e}", png_path.display()))
}

/// Encode, then write atomically (`output::write_atomic_bytes`): a reader, or another process
/// writing the same figure, never sees half a PNG.
fn write_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<(), Box<dyn Error>> {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    crate::output::write_atomic_bytes(path, &bytes)?;
    Ok(())
}

/// Points of a line.
pub type Curve = Vec<(f64, f64)>;

/// A labelled set of points.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

pub(crate) fn font(size: u32) -> TextStyle<'static> {
    (FONT_NAME, size).into_font().into()
}

/// A chart on `area` with the figures' caption font, margin and label areas.
pub(crate) fn chart_on<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    y_label_area: u32,
) -> ChartBuilder<'a, 'static, DB> {
    let mut b = ChartBuilder::on(area);
    b.caption(caption, font(16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(y_label_area);
    b
}

/// Clear `root`, put the figure's title on it and split the rest into `rows` x `cols` panels.
pub(crate) fn titled_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    (rows, cols): (usize, usize),
) -> Result<Vec<DrawingArea<DB, Shift>>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    Ok(root.titled(title, font(18))?.split_evenly((rows, cols)))
}

fn marker<DB: DrawingBackend>(k: usize, c: (f64, f64)) -> DynElement<'static, DB, (f64, f64)>
where
    DB::ErrorType: 'static,
{
    let col = COLORS[k % COLORS.len()];
    match k % 4 {
        0 => Circle::new(c, 3, col.filled()).into_dyn(),
        1 => TriangleMarker::new(c, 4, col.filled()).into_dyn(),
        2 => Cross::new(c, 4, col.stroke_width(1)).into_dyn(),
        _ => Circle::new(c, 3, col.stroke_width(1)).into_dyn(),
    }
}

fn legend_marker<DB: DrawingBackend>(
    k: usize,
) -> impl Fn((i32, i32)) -> DynElement<'static, DB, (i32, i32)>
where
    DB::ErrorType: 'static,
{
    move |c| {
        let col = COLORS[k % COLORS.len()];
        match k % 4 {
            0 => Circle::new(c, 3, col.filled()).into_dyn(),
            1 => TriangleMarker::new(c, 4, col.filled()).into_dyn(),
            2 => Cross::new(c, 4, col.stroke_width(1)).into_dyn(),
            _ => Circle::new(c, 3, col.stroke_width(1)).into_dyn(),
        }
    }
}

/// Fig. 1: P(v_x / sigma_x), (a) linear and (b) logarithmic, with a reference curve.
pub struct Fig1 {
    pub sets: Vec<Series>,
    /// (label, a, B, alpha) of the dashed reference a exp(-B |c|^alpha).
    pub reference: (String, f64, f64, f64),
    pub title: String,
}

impl Figure for Fig1 {
    fn size(&self) -> (u32, u32) {
        (1100, 500)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        let panels = titled_panels(root, &self.title, (1, 2))?;
        let (rl, ra, rb, ralpha) = &self.reference;
        let refcurve: Vec<(f64, f64)> = (-800..=800)
            .map(|i| {
                let c = i as f64 / 100.0;
                (c, ra * (-rb * c.abs().powf(*ralpha)).exp())
            })
            .collect();
        for (p, log) in panels.iter().zip([false, true]) {
            let xr = if log { -7.0..7.0 } else { -3.5..3.5 };
            let caption = if log { "(b) logarithmic" } else { "(a) linear" };
            let mut b = chart_on(p, caption, 60);
            macro_rules! body {
                ($chart:expr) => {{
                    let mut chart = $chart;
                    chart
                        .configure_mesh()
                        .disable_mesh()
                        .x_desc("v_x / σ_x")
                        .y_desc("P(v_x / σ_x)")
                        .label_style(font(13))
                        .axis_desc_style(font(15))
                        .draw()?;
                    for (k, s) in self.sets.iter().enumerate() {
                        let pts: Vec<(f64, f64)> = s
                            .points
                            .iter()
                            .copied()
                            .filter(|&(x, y)| xr.contains(&x) && (!log || y > 0.0))
                            .collect();
                        chart
                            .draw_series(pts.into_iter().map(|c| marker::<DB>(k, c)))?
                            .label(s.label.clone())
                            .legend(legend_marker::<DB>(k));
                    }
                    chart
                        .draw_series(DashedLineSeries::new(
                            refcurve.iter().copied().filter(|(x, _)| xr.contains(x)),
                            6,
                            4,
                            BLACK.stroke_width(1),
                        ))?
                        .label(rl.clone())
                        .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], BLACK));
                    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
                }};
            }
            if log {
                body!(b.build_cartesian_2d(xr.clone(), (1e-5f64..3.0f64).log_scale())?);
            } else {
                body!(b.build_cartesian_2d(xr.clone(), 0.0f64..1.0f64)?);
            }
        }
        Ok(())
    }
}

/// A double-log tail plot: -ln(P / a) against |c| on log-log axes (a stretched exponential is
/// a line of slope alpha), data sets multiplied by offsets, guide lines of slope 3/2 (dashed)
/// and 2 (solid), and the local-alpha window marked.
pub struct Tails {
    pub sets: Vec<(Series, f64)>,
    pub title: String,
    /// |c| range of the local exponent (dotted vertical lines).
    pub window: Option<(f64, f64)>,
    /// Guide line prefactors: y = g c^alpha.
    pub guide: f64,
}

impl Tails {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        let mut chart = chart_on(area, &self.title, 60).build_cartesian_2d(
            (0.5f64..8.0f64).log_scale(),
            (0.05f64..300.0f64).log_scale(),
        )?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("|v_x| / σ_x")
            .y_desc("−ln(P / a)  (offset)")
            .label_style(font(13))
            .axis_desc_style(font(15))
            .draw()?;
        for (k, (s, off)) in self.sets.iter().enumerate() {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|&&(x, y)| (0.5..8.0).contains(&x) && y > 0.0)
                .map(|&(x, y)| (x, y * off))
                .collect();
            chart
                .draw_series(pts.into_iter().map(|c| marker::<DB>(k, c)))?
                .label(if *off != 1.0 {
                    format!("{} (×{off})", s.label)
                } else {
                    s.label.clone()
                })
                .legend(legend_marker::<DB>(k));
        }
        let g = self.guide;
        let guide = |alpha: f64| {
            (0..=60).map(move |i| {
                let c = 0.5 * (16f64).powf(i as f64 / 60.0);
                (c, g * c.powf(alpha))
            })
        };
        chart
            .draw_series(DashedLineSeries::new(
                guide(1.5),
                6,
                4,
                BLACK.stroke_width(1),
            ))?
            .label("α = 3/2 (dashed)")
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], BLACK));
        chart
            .draw_series(LineSeries::new(guide(2.0), BLACK.stroke_width(1)))?
            .label("α = 2 (solid)")
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], BLACK));
        if let Some((lo, hi)) = self.window {
            for x in [lo, hi] {
                chart.draw_series(DashedLineSeries::new(
                    [(x, 0.05), (x, 300.0)],
                    2,
                    3,
                    RGBColor(120, 120, 120).stroke_width(1),
                ))?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }
}

impl Figure for Tails {
    fn size(&self) -> (u32, u32) {
        (700, 560)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        self.draw_on(root)
    }
}

/// One collision of the single ball: time (s), kind, v_x after it (m/s).
#[derive(Debug, Clone, Copy)]
pub struct TracePoint {
    pub t: f64,
    pub kind: CollisionKind,
    pub vx: f64,
}

/// Fig. 3: v_x of a single ball against time, bottom collisions dotted, sidewall collisions
/// marked; (b) an enlargement.
pub struct Fig3 {
    pub v0: f64,
    pub end: f64,
    pub trace: Vec<TracePoint>,
    pub zoom: (f64, f64),
    pub title: String,
}

impl Fig3 {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        t0: f64,
        t1: f64,
        caption: &str,
        bottom_lines: bool,
    ) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        // The step curve: v_x is constant between collisions (no horizontal force in flight).
        let mut steps = vec![(0.0, self.v0)];
        let mut v = self.v0;
        for p in &self.trace {
            steps.push((p.t, v));
            steps.push((p.t, p.vx));
            v = p.vx;
        }
        steps.push((self.end, v));
        let inside: Vec<(f64, f64)> = steps
            .iter()
            .copied()
            .filter(|&(t, _)| t >= t0 && t <= t1)
            .collect();
        let (mut lo, mut hi) = inside
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, y)| {
                (a.min(y), b.max(y))
            });
        if !(lo.is_finite() && hi.is_finite()) {
            lo = -1.0;
            hi = 1.0;
        }
        let pad = 0.08 * (hi - lo).max(1e-6);
        let (lo, hi) = (lo - pad, hi + pad);
        let mut chart = chart_on(area, caption, 70).build_cartesian_2d(t0..t1, lo..hi)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("t (s)")
            .y_desc("v_x (m/s)")
            .label_style(font(13))
            .axis_desc_style(font(15))
            .draw()?;
        if bottom_lines {
            for p in self
                .trace
                .iter()
                .filter(|p| p.kind == CollisionKind::BallBottom)
            {
                if p.t >= t0 && p.t <= t1 {
                    chart.draw_series(DashedLineSeries::new(
                        [(p.t, lo), (p.t, hi)],
                        2,
                        3,
                        RGBColor(130, 130, 130).stroke_width(1),
                    ))?;
                }
            }
        }
        chart
            .draw_series(LineSeries::new(inside, COLORS[2].stroke_width(1)))?
            .label("v_x")
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], COLORS[2]));
        chart
            .draw_series(
                self.trace
                    .iter()
                    .filter(|p| p.kind == CollisionKind::BallSidewall && p.t >= t0 && p.t <= t1)
                    .map(|p| Circle::new((p.t, p.vx), 2, COLORS[1].filled())),
            )?
            .label("sidewall collision")
            .legend(|c| Circle::new(c, 2, COLORS[1].filled()));
        chart
            .draw_series(
                self.trace
                    .iter()
                    .filter(|p| p.kind == CollisionKind::BallBottom && p.t >= t0 && p.t <= t1)
                    .map(|p| TriangleMarker::new((p.t, p.vx), 4, COLORS[0].filled())),
            )?
            .label("bottom collision (dotted line)")
            .legend(|c| TriangleMarker::new(c, 4, COLORS[0].filled()));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}

impl Figure for Fig3 {
    fn size(&self) -> (u32, u32) {
        (1100, 800)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        let panels = titled_panels(root, &self.title, (2, 1))?;
        self.panel(&panels[0], 0.0, self.end, "(a) whole run", true)?;
        self.panel(
            &panels[1],
            self.zoom.0,
            self.zoom.1,
            "(b) enlarged: rattling between the sidewalls",
            true,
        )?;
        Ok(())
    }
}

/// Fig. 4: the map model, (a) P(v / sigma) on a log scale with the exact distribution (lines),
/// offset, and (b) its tails.
pub struct Fig4 {
    /// (data, exact curve, offset factor).
    pub sets: Vec<(Series, Curve, f64)>,
    pub tails: Tails,
    pub title: String,
}

impl Figure for Fig4 {
    fn size(&self) -> (u32, u32) {
        (1200, 540)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        let panels = titled_panels(root, &self.title, (1, 2))?;
        let mut chart = chart_on(&panels[0], "(a) P(v/σ), offset", 60)
            .build_cartesian_2d(-6f64..6f64, (1e-6f64..1e3f64).log_scale())?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("v / σ")
            .y_desc("P(v / σ) × offset")
            .label_style(font(13))
            .axis_desc_style(font(15))
            .draw()?;
        for (k, (s, exact, off)) in self.sets.iter().enumerate() {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|&&(x, y)| (-6.0..6.0).contains(&x) && y > 0.0)
                .map(|&(x, y)| (x, y * off))
                .collect();
            chart
                .draw_series(pts.into_iter().map(|c| marker::<DB>(k, c)))?
                .label(format!("{} (×{off})", s.label))
                .legend(legend_marker::<DB>(k));
            chart.draw_series(LineSeries::new(
                exact
                    .iter()
                    .map(|&(x, y)| (x, y * off))
                    .filter(|&(_, y)| y > 1e-6),
                COLORS[k % COLORS.len()].stroke_width(1),
            ))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        self.tails.draw_on(&panels[1])?;
        Ok(())
    }
}
