//! Figure 1: the TCP paths in the x–y plane (mm, equal aspect) against the reference.

use super::*;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

struct PathFigure<'a> {
    title: &'a str,
    reference: Vec<(f64, f64)>,
    runs: Vec<(&'a PathRun, Vec<(f64, f64)>)>,
    /// Data bounds (mm).
    x: (f64, f64),
    y: (f64, f64),
    /// The axis descriptions, and whether one mm is the same length on both.
    axes: (&'a str, &'a str),
    equal_aspect: bool,
}

const PATH_MARGIN: u32 = 20;
const PATH_X_LABEL: u32 = 60;
const PATH_Y_LABEL: u32 = 90;
const PATH_LEGEND_W: u32 = 270;

impl Figure for PathFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let area = titled(root, self.title)?;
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
        let (hx, hy) = if self.equal_aspect {
            (scale * px / 2.0, scale * py / 2.0)
        } else {
            ((xr.end - xr.start) / 2.0, (yr.end - yr.start) / 2.0)
        };
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(PATH_MARGIN)
            .x_label_area_size(PATH_X_LABEL)
            .y_label_area_size(PATH_Y_LABEL)
            .build_cartesian_2d((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))
            .map_err(err)?;
        let (dec_x, dec_y) = if self.equal_aspect {
            let d = decimals(2.0 * hx.max(hy) / 10.0);
            (d, d)
        } else {
            (decimals(2.0 * hx / 10.0), decimals(2.0 * hy / 10.0))
        };
        let fmt = move |v: &f64| tick_label(*v, dec_x);
        let fmt_y = move |v: &f64| tick_label(*v, dec_y);
        chart
            .configure_mesh()
            .x_desc(self.axes.0)
            .y_desc(self.axes.1)
            .axis_desc_style(text_style(LABEL_SIZE))
            .label_style(text_style(TICK_SIZE))
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_label_formatter(&fmt)
            .y_label_formatter(&fmt_y)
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
    path_figure_in(base, title, reference_xy, runs, ("x (mm)", "y (mm)"), true)
}

/// [`path_figure`] in another projection: the points of [`PathRun::xy`] and the reference are the
/// projection's two coordinates (m), `axes` their descriptions; without `equal_aspect` each axis spans its
/// own data (to show millimetre deviations across a path half a metre wide).
pub fn path_figure_in(
    base: impl AsRef<Path>,
    title: &str,
    reference_xy: &[(f64, f64)],
    runs: &[PathRun],
    axes: (&str, &str),
    equal_aspect: bool,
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
            axes,
            equal_aspect,
        },
    )
}
