//! The paper's figures, drawn with plotters: each figure is written as `<base>.svg` and `<base>.png`
//! ([`FIGURE_SIZE`] pixels; fonts from the system through fontconfig, DejaVu Sans on our machines).
//!
//! * [`path_figure`] (Figure 1): TCP paths in the x–y plane (mm, equal aspect) against the reference.
//! * [`robustness_figures`]: heat maps of the robustness sweep (pass/fail and RMSE per case).
//! * [`signals_figure`] (Figures 2 and 3): s̈ with its PVC bounds, ṡ with the nominal ṡ_r, and the commanded
//!   torques against their limits, over path time.
//!
//! The output directory must exist: a missing one is a [`PlotError::MissingDirectory`] naming it (the
//! figures are never written to a place the caller did not create).

mod heatmap;
mod path;
mod signals;

pub use heatmap::{robustness_figures, HeatMetric};
pub use path::{path_figure, path_figure_in};
pub use signals::signals_figure;

use plotters::coord::Shift;
use plotters::prelude::*;
use std::ffi::OsString;
use std::ops::Range;
use std::path::{Path, PathBuf};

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

pub(super) const FONT: &str = "sans-serif";
pub(super) const TITLE_SIZE: u32 = 28;
pub(super) const LABEL_SIZE: u32 = 20;
pub(super) const TICK_SIZE: u32 = 16;
pub(super) const LEGEND_SIZE: u32 = 16;
/// Light red of the inadmissible regions.
pub(super) const INADMISSIBLE: RGBAColor = RGBAColor(230, 40, 40, 0.18);
pub(super) const LIMIT_LINE: RGBColor = RGBColor(190, 30, 30);

pub(super) type Drawn = Result<(), String>;

pub(super) fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub(super) fn with_suffix(base: &Path, suffix: &str) -> PathBuf {
    let mut s: OsString = base.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

pub(super) fn check_dir(path: &Path) -> Result<(), PlotError> {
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
pub(super) trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn;
}

pub(super) fn render_figure<T: Figure>(base: &Path, fig: &T) -> Result<Vec<PathBuf>, PlotError> {
    render_figure_sized(base, fig, FIGURE_SIZE)
}

pub(super) fn render_figure_sized<T: Figure>(
    base: &Path,
    fig: &T,
    size: (u32, u32),
) -> Result<Vec<PathBuf>, PlotError> {
    let svg = with_suffix(base, ".svg");
    let png = with_suffix(base, ".png");
    check_dir(&svg)?;
    render(fig, SVGBackend::new(&svg, size).into_drawing_area(), &svg)?;
    render(
        fig,
        BitMapBackend::new(&png, size).into_drawing_area(),
        &png,
    )?;
    Ok(vec![svg, png])
}

/// Draws `fig` on `root` and presents it, which writes the file of `root`'s backend: `path`, which an error
/// names. `root` is dropped before this returns, so one backend is done before the next one starts.
fn render<T: Figure, DB: DrawingBackend>(
    fig: &T,
    root: DrawingArea<DB, Shift>,
    path: &Path,
) -> Result<(), PlotError> {
    fig.draw(&root)
        .and_then(|()| root.present().map_err(err))
        .map_err(|message| PlotError::Draw {
            path: path.to_path_buf(),
            message,
        })
}

/// The start of a figure: `root` filled white with `title` at its top; the area below the title.
pub(super) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>, String> {
    root.fill(&WHITE).map_err(err)?;
    root.titled(title, text_style(TITLE_SIZE)).map_err(err)
}

/// Range of finite values, or `None`.
pub(super) fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `lo..hi` widened by `frac` of the span on each side (and made non-empty).
pub(super) fn padded(lo: f64, hi: f64, frac: f64) -> Range<f64> {
    let span = hi - lo;
    let span = if span > 1e-12 {
        span
    } else {
        (lo.abs().max(hi.abs()) * 0.1).max(1e-3)
    };
    (lo - frac * span)..(hi + frac * span)
}

/// Splits a polyline into dashes of `dash` length separated by `gap` (same units as the points).
pub(super) fn dashes(points: &[(f64, f64)], dash: f64, gap: f64) -> Vec<Vec<(f64, f64)>> {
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

pub(super) fn text_style(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// Decimals for tick labels `step` apart.
pub(super) fn decimals(step: f64) -> usize {
    if step.is_finite() && step > 0.0 {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        1
    }
}

/// A tick label with `dec` decimals, without "-0".
pub(super) fn tick_label(v: f64, dec: usize) -> String {
    let half = 0.5 * 10f64.powi(-(dec as i32));
    format!("{:.*}", dec, if v.abs() < half { 0.0 } else { v })
}

/// The sample drawn beside a legend label.
#[derive(Clone, Copy, Debug)]
pub(super) enum Sample {
    Line {
        color: RGBColor,
        width: u32,
        dashed: bool,
    },
    Fill(RGBAColor),
}

pub(super) type Legend = Vec<(String, Sample)>;

pub(super) fn line(color: RGBColor, width: u32, dashed: bool) -> Sample {
    Sample::Line {
        color,
        width,
        dashed,
    }
}

/// A legend box at (`left`, `top`) of `area`, as wide as the area allows: one row per entry.
pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Sample)],
    left: i32,
    top: i32,
) -> Drawn {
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

pub(super) type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws a polyline of data points, solid or dashed (dashes of 12 px with 7 px gaps, cut in pixel space
/// so that they look the same in any direction and on any scale). Points closer than 1.5 px to the last
/// drawn one are skipped: thick lines of sub-pixel segments render unevenly, and a 1 kHz record would
/// make a needlessly large SVG.
pub(super) fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: &[(f64, f64)],
    style: ShapeStyle,
    dashed: bool,
) -> Drawn {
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
