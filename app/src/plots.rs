//! The paper's figures, drawn with plotters: each figure is written as `<base>.svg` and `<base>.png`
//! ([`FIGURE_SIZE`] pixels; fonts from the system through fontconfig, DejaVu Sans on our machines).
//!
//! * [`path_figure`] (Figure 1): TCP paths in the x–y plane (mm, equal aspect) against the reference.
//! * [`signals_figure`] (Figures 2 and 3): s̈ with its PVC bounds, ṡ with the nominal ṡ_r, and the commanded
//!   torques against their limits, over path time.
//!
//! The output directory must exist: a missing one is a [`PlotError::MissingDirectory`] naming it (the
//! figures are never written to a place the caller did not create).

use plotters::coord::Shift;
use plotters::prelude::*;
use std::ffi::OsString;
use std::ops::Range;
use std::path::{Path, PathBuf};
use tspvc_controller::controller::Phase;
use tspvc_plant_sim::run::TickRecord;

/// Width and height of every figure (pixels; the SVG uses the same user units).
pub const FIGURE_SIZE: (u32, u32) = (1200, 900);

/// A figure failure. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("figure {}: the output directory {} does not exist", path.display(), dir.display())]
    MissingDirectory { path: PathBuf, dir: PathBuf },
    #[error("figure {}: nothing to plot: {what}", path.display())]
    NoData { path: PathBuf, what: String },
    #[error("figure {}: drawing failed: {message}", path.display())]
    Draw { path: PathBuf, message: String },
}

/// One run in [`path_figure`].
#[derive(Clone, Debug, PartialEq)]
pub struct PathRun {
    /// Legend text.
    pub label: String,
    /// Controller 1, 2 or 3 (blue, green, red; anything else is grey).
    pub controller: u8,
    /// PVC runs are drawn solid, runs without PVC dashed.
    pub pvc: bool,
    /// TCP positions in the x–y plane (m).
    pub xy: Vec<(f64, f64)>,
}

/// The colour of controller 1, 2, 3 (blue, green, red) and of anything else (grey).
pub fn controller_color(controller: u8) -> RGBColor {
    match controller {
        1 => RGBColor(0, 90, 200),
        2 => RGBColor(0, 150, 40),
        3 => RGBColor(210, 20, 20),
        _ => RGBColor(110, 110, 110),
    }
}

const FONT: &str = "sans-serif";
const TITLE_SIZE: u32 = 28;
const LABEL_SIZE: u32 = 20;
const TICK_SIZE: u32 = 16;
const LEGEND_SIZE: u32 = 16;
/// Light red of the inadmissible regions.
const INADMISSIBLE: RGBAColor = RGBAColor(230, 40, 40, 0.18);
const LIMIT_LINE: RGBColor = RGBColor(190, 30, 30);

type DrawResult = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn with_suffix(base: &Path, suffix: &str) -> PathBuf {
    let mut s: OsString = base.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

fn check_dir(path: &Path) -> Result<(), PlotError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => return Ok(()),
    };
    if dir.is_dir() {
        Ok(())
    } else {
        Err(PlotError::MissingDirectory {
            path: path.to_path_buf(),
            dir: dir.to_path_buf(),
        })
    }
}

/// A drawing closure usable with both backends (Rust closures cannot be generic, so a small trait).
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult;
}

fn render_figure<T: Figure>(base: &Path, fig: &T) -> Result<Vec<PathBuf>, PlotError> {
    let svg = with_suffix(base, ".svg");
    let png = with_suffix(base, ".png");
    check_dir(&svg)?;
    {
        let root = SVGBackend::new(&svg, FIGURE_SIZE).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present().map_err(err))
            .map_err(|message| PlotError::Draw {
                path: svg.clone(),
                message,
            })?;
    }
    {
        let root = BitMapBackend::new(&png, FIGURE_SIZE).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present().map_err(err))
            .map_err(|message| PlotError::Draw {
                path: png.clone(),
                message,
            })?;
    }
    Ok(vec![svg, png])
}

/// Range of finite values, or `None`.
fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `lo..hi` widened by `frac` of the span on each side (and made non-empty).
fn padded(lo: f64, hi: f64, frac: f64) -> Range<f64> {
    let span = hi - lo;
    let span = if span > 1e-12 {
        span
    } else {
        (lo.abs().max(hi.abs()) * 0.1).max(1e-3)
    };
    (lo - frac * span)..(hi + frac * span)
}

/// Splits a polyline into dashes of `dash` length separated by `gap` (same units as the points).
fn dashes(points: &[(f64, f64)], dash: f64, gap: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    if points.len() < 2 || dash <= 0.0 || gap < 0.0 {
        return out;
    }
    let mut on = true;
    let mut left = dash;
    let mut cur = vec![points[0]];
    for w in points.windows(2) {
        let (mut a, b) = (w[0], w[1]);
        let mut len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        if !len.is_finite() {
            continue;
        }
        while len > left {
            let f = left / len;
            let p = (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
            if on {
                cur.push(p);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![p];
            }
            len -= left;
            a = p;
            on = !on;
            left = if on { dash } else { gap };
        }
        left -= len;
        if on {
            cur.push(b);
        }
    }
    if on && cur.len() >= 2 {
        out.push(cur);
    }
    out
}

fn text_style(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// Decimals for tick labels `step` apart.
fn decimals(step: f64) -> usize {
    if step.is_finite() && step > 0.0 {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        1
    }
}

/// A tick label with `dec` decimals, without "-0".
fn tick_label(v: f64, dec: usize) -> String {
    let half = 0.5 * 10f64.powi(-(dec as i32));
    format!("{:.*}", dec, if v.abs() < half { 0.0 } else { v })
}

/// The sample drawn beside a legend label.
#[derive(Clone, Copy, Debug)]
enum Sample {
    Line {
        color: RGBColor,
        width: u32,
        dashed: bool,
    },
    Fill(RGBAColor),
}

type Legend = Vec<(String, Sample)>;

fn line(color: RGBColor, width: u32, dashed: bool) -> Sample {
    Sample::Line {
        color,
        width,
        dashed,
    }
}

/// A legend box at (`left`, `top`) of `area`, as wide as the area allows: one row per entry.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Sample)],
    left: i32,
    top: i32,
) -> DrawResult {
    if entries.is_empty() {
        return Ok(());
    }
    let style = text_style(LEGEND_SIZE);
    let row = LEGEND_SIZE as i32 + 9;
    let (w, _) = area.dim_in_pixel();
    let (x0, x1) = (left, w as i32 - 6);
    let y1 = top + 6 + row * entries.len() as i32;
    area.draw(&Rectangle::new([(x0, top), (x1, y1)], WHITE.filled()))
        .map_err(err)?;
    area.draw(&Rectangle::new(
        [(x0, top), (x1, y1)],
        RGBColor(160, 160, 160).stroke_width(1),
    ))
    .map_err(err)?;
    for (i, (label, sample)) in entries.iter().enumerate() {
        let y = top + 3 + row * i as i32 + row / 2;
        let (a, b) = (x0 + 8, x0 + 44);
        match *sample {
            Sample::Line {
                color,
                width,
                dashed: true,
            } => {
                for k in 0..3 {
                    let s = a + k * 13;
                    area.draw(&PathElement::new(
                        vec![(s, y), (s + 8, y)],
                        color.stroke_width(width),
                    ))
                    .map_err(err)?;
                }
            }
            Sample::Line { color, width, .. } => {
                area.draw(&PathElement::new(
                    vec![(a, y), (b, y)],
                    color.stroke_width(width),
                ))
                .map_err(err)?;
            }
            Sample::Fill(color) => {
                area.draw(&Rectangle::new([(a, y - 6), (b, y + 6)], color.filled()))
                    .map_err(err)?;
            }
        }
        area.draw(&Text::new(
            label.clone(),
            (b + 8, y - LEGEND_SIZE as i32 / 2 - 1),
            style.clone(),
        ))
        .map_err(err)?;
    }
    Ok(())
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws a polyline of data points, solid or dashed (dashes of 12 px with 7 px gaps, cut in pixel space
/// so that they look the same in any direction and on any scale). Points closer than 1.5 px to the last
/// drawn one are skipped: thick lines of sub-pixel segments render unevenly, and a 1 kHz record would
/// make a needlessly large SVG.
fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: &[(f64, f64)],
    style: ShapeStyle,
    dashed: bool,
) -> DrawResult {
    let area = chart.plotting_area();
    let (bx, by) = area.get_base_pixel();
    let mut px: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for (k, p) in points.iter().enumerate() {
        let (x, y) = chart.backend_coord(p);
        let q = ((x - bx) as f64, (y - by) as f64);
        let keep = match px.last() {
            None => true,
            Some(l) => k + 1 == points.len() || (q.0 - l.0).hypot(q.1 - l.1) >= 1.5,
        };
        if keep {
            px.push(q);
        }
    }
    if px.len() < 2 {
        return Ok(());
    }
    let pixels = area.strip_coord_spec();
    let to_i = |v: &[(f64, f64)]| -> Vec<(i32, i32)> {
        v.iter()
            .map(|p| (p.0.round() as i32, p.1.round() as i32))
            .collect()
    };
    if dashed {
        for dash in dashes(&px, 12.0, 7.0) {
            pixels
                .draw(&PathElement::new(to_i(&dash), style))
                .map_err(err)?;
        }
    } else {
        pixels
            .draw(&PathElement::new(to_i(&px), style))
            .map_err(err)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------------------
// Figure 1.

struct PathFigure<'a> {
    title: &'a str,
    reference: Vec<(f64, f64)>,
    runs: Vec<(&'a PathRun, Vec<(f64, f64)>)>,
    /// Data bounds (mm).
    x: (f64, f64),
    y: (f64, f64),
}

const PATH_MARGIN: u32 = 20;
const PATH_X_LABEL: u32 = 60;
const PATH_Y_LABEL: u32 = 90;
const PATH_LEGEND_W: u32 = 270;

impl Figure for PathFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        root.fill(&WHITE).map_err(err)?;
        let area = root
            .titled(self.title, text_style(TITLE_SIZE))
            .map_err(err)?;
        // The legend sits in a column right of the plot, so it never hides a path.
        let (aw, ah) = area.dim_in_pixel();
        let (plot_area, legend_area) = area.split_horizontally(aw.saturating_sub(PATH_LEGEND_W));
        let (pw, _) = plot_area.dim_in_pixel();
        // Plotting-area pixels: the area less the margins and the label areas.
        let px = pw.saturating_sub(2 * PATH_MARGIN + PATH_Y_LABEL).max(1) as f64;
        let py = ah.saturating_sub(2 * PATH_MARGIN + PATH_X_LABEL).max(1) as f64;
        // Equal aspect: one mm is the same number of pixels on both axes.
        let xr = padded(self.x.0, self.x.1, 0.06);
        let yr = padded(self.y.0, self.y.1, 0.06);
        let scale = ((xr.end - xr.start) / px).max((yr.end - yr.start) / py); // mm per pixel
        let (cx, cy) = ((xr.start + xr.end) / 2.0, (yr.start + yr.end) / 2.0);
        let (hx, hy) = (scale * px / 2.0, scale * py / 2.0);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(PATH_MARGIN)
            .x_label_area_size(PATH_X_LABEL)
            .y_label_area_size(PATH_Y_LABEL)
            .build_cartesian_2d((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))
            .map_err(err)?;
        let dec = decimals(2.0 * hx.max(hy) / 10.0);
        let fmt = move |v: &f64| tick_label(*v, dec);
        chart
            .configure_mesh()
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .axis_desc_style(text_style(LABEL_SIZE))
            .label_style(text_style(TICK_SIZE))
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_label_formatter(&fmt)
            .y_label_formatter(&fmt)
            .draw()
            .map_err(err)?;

        // The reference goes on top (thinner), so that it stays visible where runs track it closely.
        let mut legend = Legend::new();
        if self.reference.len() >= 2 {
            legend.push(("reference".into(), line(BLACK, 2, false)));
        }
        for (run, xy) in &self.runs {
            let color = controller_color(run.controller);
            draw_line(&mut chart, xy, color.stroke_width(3), !run.pvc)?;
            legend.push((run.label.clone(), line(color, 3, !run.pvc)));
        }
        draw_line(&mut chart, &self.reference, BLACK.stroke_width(2), false)?;
        draw_legend(&legend_area, &legend, 4, PATH_MARGIN as i32)
    }
}

/// Figure 1: the reference path (solid black) and each run's TCP path in the x–y plane, in mm with equal
/// aspect; controller 1 blue, 2 green, 3 red; PVC runs solid, runs without PVC dashed; a legend right of
/// the plot. Points are in metres. Writes `<base>.svg` and `<base>.png` and returns their paths.
pub fn path_figure(
    base: impl AsRef<Path>,
    title: &str,
    reference_xy: &[(f64, f64)],
    runs: &[PathRun],
) -> Result<Vec<PathBuf>, PlotError> {
    let base = base.as_ref();
    let mm = |xy: &[(f64, f64)]| -> Vec<(f64, f64)> {
        xy.iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|p| (p.0 * 1e3, p.1 * 1e3))
            .collect()
    };
    let reference = mm(reference_xy);
    let runs: Vec<_> = runs.iter().map(|r| (r, mm(&r.xy))).collect();
    let all = || {
        reference
            .iter()
            .chain(runs.iter().flat_map(|(_, xy)| xy.iter()))
    };
    let (Some(x), Some(y)) = (
        finite_range(all().map(|p| p.0)),
        finite_range(all().map(|p| p.1)),
    ) else {
        return Err(PlotError::NoData {
            path: with_suffix(base, ".svg"),
            what: "no finite point in the reference or any run".into(),
        });
    };
    render_figure(
        base,
        &PathFigure {
            title,
            reference,
            runs,
            x,
            y,
        },
    )
}

// ---------------------------------------------------------------------------------------------------------
// Figures 2 and 3.

struct SignalsFigure<'a> {
    title: &'a str,
    records: Vec<&'a TickRecord>,
    tau_min: [f64; 7],
    tau_max: [f64; 7],
    t: Range<f64>,
}

const SIG_MARGIN_TOP: u32 = 10;
const SIG_MARGIN_LEFT: u32 = 15;
const SIG_MARGIN_RIGHT: u32 = 15;
const SIG_Y_LABEL: u32 = 95;
const SIG_LEGEND_W: u32 = 190;

/// Joint colours (τ1…τ4; τ5…τ7 reuse the first three).
const JOINT_COLORS: [RGBColor; 4] = [
    RGBColor(0, 90, 200),
    RGBColor(230, 120, 0),
    RGBColor(0, 150, 40),
    RGBColor(140, 40, 170),
];

/// Consecutive runs of finite values as polylines, clamped to `y`.
fn finite_runs(points: impl Iterator<Item = (f64, f64)>, y: &Range<f64>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for (t, v) in points {
        if v.is_finite() && t.is_finite() {
            cur.push((t, v.clamp(y.start, y.end)));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// One panel: its chart and the legend entries drawn right of it.
struct Panel<'a, DB: DrawingBackend> {
    chart: Chart<'a, DB>,
    legend_area: DrawingArea<DB, Shift>,
    legend: Legend,
}

impl<'a, DB: DrawingBackend + 'a> Panel<'a, DB> {
    /// Draws the finite stretches of `points` (clamped to the y range) and adds a legend entry.
    fn series(
        &mut self,
        points: impl Iterator<Item = (f64, f64)>,
        color: RGBColor,
        width: u32,
        dashed: bool,
        label: Option<&str>,
    ) -> DrawResult {
        let y = self.chart.y_range();
        for run in finite_runs(points, &y) {
            draw_line(&mut self.chart, &run, color.stroke_width(width), dashed)?;
        }
        if let Some(label) = label {
            self.legend
                .push((label.to_owned(), line(color, width, dashed)));
        }
        Ok(())
    }

    /// Shades `y > upper(t)` and `y < lower(t)` wherever the bound is finite.
    fn shade(&mut self, ts: &[f64], lower: &[f64], upper: &[f64]) -> DrawResult {
        let y = self.chart.y_range();
        let mut polys = Vec::new();
        for (bound, edge) in [(upper, y.end), (lower, y.start)] {
            for run in finite_runs(ts.iter().copied().zip(bound.iter().copied()), &y) {
                if run.len() < 2 {
                    continue;
                }
                let (t0, t1) = (run[0].0, run[run.len() - 1].0);
                let mut poly = run;
                poly.push((t1, edge));
                poly.push((t0, edge));
                polys.push(poly);
            }
        }
        self.chart
            .draw_series(
                polys
                    .into_iter()
                    .map(|p| Polygon::new(p, INADMISSIBLE.filled())),
            )
            .map_err(err)?;
        Ok(())
    }

    fn finish(self) -> DrawResult {
        draw_legend(&self.legend_area, &self.legend, 0, SIG_MARGIN_TOP as i32)
    }
}

impl SignalsFigure<'_> {
    fn panel<'a, DB: DrawingBackend + 'a>(
        &self,
        area: &'a DrawingArea<DB, Shift>,
        y: Range<f64>,
        y_desc: &str,
        bottom: bool,
    ) -> Result<Panel<'a, DB>, String> {
        let (w, _) = area.dim_in_pixel();
        // The chart keeps the legend column as its right margin; the legend is drawn there.
        let (_, legend_area) = area.split_horizontally(w.saturating_sub(SIG_LEGEND_W));
        let dec = decimals((y.end - y.start) / 5.0);
        let tdec = decimals((self.t.end - self.t.start) / 12.0);
        let mut chart = ChartBuilder::on(area)
            .margin_top(SIG_MARGIN_TOP)
            .margin_left(SIG_MARGIN_LEFT)
            .margin_right(SIG_MARGIN_RIGHT + SIG_LEGEND_W)
            .margin_bottom(if bottom { 5 } else { 2 })
            .x_label_area_size(if bottom { 55 } else { 28 })
            .y_label_area_size(SIG_Y_LABEL)
            .build_cartesian_2d(self.t.clone(), y)
            .map_err(err)?;
        let yfmt = move |v: &f64| tick_label(*v, dec);
        let xfmt = move |v: &f64| tick_label(*v, tdec);
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(y_desc)
            .axis_desc_style(text_style(LABEL_SIZE))
            .label_style(text_style(TICK_SIZE))
            .light_line_style(RGBColor(242, 242, 242))
            .bold_line_style(RGBColor(212, 212, 212))
            .y_labels(5)
            .x_labels(12)
            .y_label_formatter(&yfmt)
            .x_label_formatter(&xfmt);
        if bottom {
            mesh.x_desc("path time t (s)");
        }
        mesh.draw().map_err(err)?;
        Ok(Panel {
            chart,
            legend_area,
            legend: Legend::new(),
        })
    }

    fn torque_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        joints: Range<usize>,
        bottom: bool,
    ) -> DrawResult {
        let taus = || {
            self.records
                .iter()
                .flat_map(|r| joints.clone().map(move |j| r.command.tau[j]))
        };
        let lims = joints
            .clone()
            .flat_map(|j| [self.tau_min[j], self.tau_max[j]]);
        let (lo, hi) = finite_range(taus().chain(lims)).unwrap_or((-1.0, 1.0));
        let mut p = self.panel(area, padded(lo, hi, 0.12), "τ (N m)", bottom)?;
        // Distinct limit pairs of these joints: one band and one pair of lines each.
        let mut pairs: Vec<(f64, f64)> = Vec::new();
        for j in joints.clone() {
            let l = (self.tau_min[j], self.tau_max[j]);
            if !pairs.contains(&l) {
                pairs.push(l);
            }
        }
        let y = p.chart.y_range();
        let (t0, t1) = (self.t.start, self.t.end);
        for (k, &(tmin, tmax)) in pairs.iter().enumerate() {
            let mut bands = Vec::new();
            if tmax.is_finite() && tmax < y.end {
                bands.push([(t0, tmax.max(y.start)), (t1, y.end)]);
            }
            if tmin.is_finite() && tmin > y.start {
                bands.push([(t0, y.start), (t1, tmin.min(y.end))]);
            }
            p.chart
                .draw_series(
                    bands
                        .into_iter()
                        .map(|b| Rectangle::new(b, INADMISSIBLE.filled())),
                )
                .map_err(err)?;
            for v in [tmin, tmax] {
                p.series([(t0, v), (t1, v)].into_iter(), LIMIT_LINE, 1, false, None)?;
            }
            if k == 0 {
                let label = if pairs.len() == 1 && tmin == -tmax {
                    format!("beyond ±{} N m", tick_label(tmax, decimals(tmax.abs())))
                } else {
                    "beyond the limits".to_string()
                };
                p.legend.push((label, Sample::Fill(INADMISSIBLE)));
            }
        }
        for j in joints {
            p.series(
                self.records
                    .iter()
                    .map(|r| (r.command.diag.t, r.command.tau[j])),
                JOINT_COLORS[j % JOINT_COLORS.len()],
                2,
                false,
                Some(&format!("τ{} commanded", j + 1)),
            )?;
        }
        p.finish()
    }
}

impl Figure for SignalsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        root.fill(&WHITE).map_err(err)?;
        let area = root
            .titled(self.title, text_style(TITLE_SIZE))
            .map_err(err)?;
        let (_, h) = area.dim_in_pixel();
        // The bottom panel also holds the time axis title.
        let ph = (h as i32 - 27) / 4;
        let (p1, rest) = area.split_vertically(ph);
        let (p2, rest) = rest.split_vertically(ph);
        let (p3, p4) = rest.split_vertically(ph);
        let ts: Vec<f64> = self.records.iter().map(|r| r.command.diag.t).collect();
        let col =
            |f: fn(&TickRecord) -> f64| -> Vec<f64> { self.records.iter().map(|r| f(r)).collect() };
        let zip = |v: &[f64]| {
            ts.iter()
                .copied()
                .zip(v.iter().copied())
                .collect::<Vec<_>>()
        };

        // (1) s̈ with its bounds; the y range follows s̈ and the bounds near it.
        let sdd = col(|r| r.command.diag.s_ddot);
        let smin = col(|r| r.command.diag.s_ddot_min);
        let smax = col(|r| r.command.diag.s_ddot_max);
        let (lo, hi) = finite_range(sdd.iter().copied()).unwrap_or((-1.0, 1.0));
        let span = (hi - lo).max(0.1 * lo.abs().max(hi.abs())).max(1e-3);
        let (blo, bhi) = (lo - 1.5 * span, hi + 1.5 * span);
        let near = smin
            .iter()
            .chain(smax.iter())
            .copied()
            .filter(|v| (blo..=bhi).contains(v));
        let (lo, hi) = finite_range(sdd.iter().copied().chain(near)).unwrap_or((lo, hi));
        let mut p = self.panel(&p1, padded(lo, hi, 0.08), "d²s/dt² (1/s²)", false)?;
        if smin.iter().chain(smax.iter()).any(|v| v.is_finite()) {
            p.shade(&ts, &smin, &smax)?;
            p.legend
                .push(("inadmissible".into(), Sample::Fill(INADMISSIBLE)));
            p.series(
                zip(&smax).into_iter(),
                LIMIT_LINE,
                1,
                false,
                Some("bounds min, max"),
            )?;
            p.series(zip(&smin).into_iter(), LIMIT_LINE, 1, false, None)?;
        }
        // The look-ahead's cap where it is below the upper bound (where it binds or may bind).
        let cap: Vec<f64> = self
            .records
            .iter()
            .map(|r| {
                let d = &r.command.diag;
                if d.s_ddot_cap < d.s_ddot_max {
                    d.s_ddot_cap.max(d.s_ddot_min)
                } else {
                    f64::NAN
                }
            })
            .collect();
        if cap.iter().any(|v| v.is_finite()) {
            p.series(
                zip(&cap).into_iter(),
                RGBColor(40, 90, 200),
                2,
                true,
                Some("look-ahead cap"),
            )?;
        }
        p.series(zip(&sdd).into_iter(), BLACK, 2, false, Some("d²s/dt²"))?;
        p.finish()?;

        // (2) ṡ and ṡ_r.
        let sd = col(|r| r.command.diag.s_dot);
        let sdr = col(|r| r.command.diag.s_dot_r);
        let (lo, hi) =
            finite_range(sd.iter().chain(sdr.iter()).copied().chain([0.0])).unwrap_or((0.0, 1.0));
        let mut p = self.panel(&p2, padded(lo, hi, 0.08), "ds/dt (1/s)", false)?;
        // ṡ first, the dashed nominal on top: without PVC the two coincide.
        p.series(zip(&sd).into_iter(), BLACK, 2, false, Some("ṡ"))?;
        p.series(
            zip(&sdr).into_iter(),
            RGBColor(150, 150, 150),
            2,
            true,
            Some("nominal ṡ_r"),
        )?;
        p.finish()?;

        // (3), (4) commanded torques.
        self.torque_panel(&p3, 0..4, false)?;
        self.torque_panel(&p4, 4..7, true)
    }
}

/// Figures 2/3: four stacked panels over path time `command.diag.t` (records in phase Path and Done only):
/// s̈ with the bounds s̈_min, s̈_max (non-finite values skipped) and the inadmissible region outside them
/// shaded light red, and the look-ahead's cap (dashed blue) where it is below s̈_max; ṡ and the nominal ṡ_r (dashed); commanded τ1–τ4 and τ5–τ7, each with the region
/// beyond the limits `tau_min`, `tau_max` shaded. Writes `<base>.svg` and `<base>.png` and returns their
/// paths.
pub fn signals_figure(
    base: impl AsRef<Path>,
    title: &str,
    records: &[TickRecord],
    tau_min: &[f64; 7],
    tau_max: &[f64; 7],
) -> Result<Vec<PathBuf>, PlotError> {
    let base = base.as_ref();
    let records: Vec<&TickRecord> = records
        .iter()
        .filter(|r| matches!(r.command.diag.phase, Phase::Path | Phase::Done))
        .filter(|r| r.command.diag.t.is_finite())
        .collect();
    let Some((t0, t1)) = finite_range(records.iter().map(|r| r.command.diag.t)) else {
        return Err(PlotError::NoData {
            path: with_suffix(base, ".svg"),
            what: "no record in phase Path or Done".into(),
        });
    };
    let t = if t1 > t0 { t0..t1 } else { t0..t0 + 1.0 };
    render_figure(
        base,
        &SignalsFigure {
            title,
            records,
            tau_min: *tau_min,
            tau_max: *tau_max,
            t,
        },
    )
}
