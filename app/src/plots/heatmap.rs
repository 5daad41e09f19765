//! Heat maps of the robustness sweep: one panel per (PVC law, controller, k_γ), columns the load × friction
//! cases, rows the model's length scale × the plant's mass scale.

use super::{err, render_figure_sized, text_style, Drawn, Figure, PlotError};
use crate::robustness::{cell_of, panel_title, panels, SweepJson, SweepRow};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// What a heat map shows per cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeatMetric {
    /// Green: passes the criteria; orange: completes but fails one; red: does not complete.
    Success,
    /// RMSE (mm), colour on a log scale from 0.5 mm (green) to 100 mm (red), the value in the cell.
    Rmse,
}

const SIZE: (u32, u32) = (2000, 1250);

struct Heat<'a> {
    j: &'a SweepJson,
    metric: HeatMetric,
}

fn rmse_color(v: f64) -> RGBColor {
    if !v.is_finite() {
        return RGBColor(120, 0, 0);
    }
    let t = ((v.max(0.5) / 0.5).ln() / (100.0f64 / 0.5).ln()).clamp(0.0, 1.0);
    // Green → yellow → red.
    let (r, g) = if t < 0.5 {
        (2.0 * t, 1.0)
    } else {
        (1.0, 2.0 * (1.0 - t))
    };
    RGBColor((60.0 + 190.0 * r) as u8, (60.0 + 170.0 * g) as u8, 60)
}

fn success_color(r: &SweepRow) -> RGBColor {
    if r.passes {
        RGBColor(70, 170, 80)
    } else if r.completed {
        RGBColor(240, 160, 40)
    } else {
        RGBColor(210, 40, 40)
    }
}

impl Figure for Heat<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let j = self.j;
        root.fill(&WHITE).map_err(err)?;
        let title = match self.metric {
            HeatMetric::Success => "Robustness sweep: pass (green), completes but fails a criterion (orange), fails to complete (red)",
            HeatMetric::Rmse => "Robustness sweep: position RMSE [mm]",
        };
        let (top, body) = root.split_vertically(50);
        top.draw(&Text::new(title, (20, 12), text_style(26)))
            .map_err(err)?;
        let cols = j.loads.len() * 2;
        let rows = j.length_scales.len() * j.mass_scales.len();
        let areas = body.split_evenly((2, 4));
        for (area, p) in areas.iter().zip(panels()) {
            let mut chart = ChartBuilder::on(area)
                .caption(panel_title(&p), text_style(20))
                .margin(8)
                .x_label_area_size(105)
                .y_label_area_size(90)
                .build_cartesian_2d(0f64..cols as f64, 0f64..rows as f64)
                .map_err(err)?;
            let loads: Vec<String> = j.loads.iter().map(|l| l.label()).collect();
            let nm = j.mass_scales.len();
            let x_fmt = |x: &f64| {
                let c = x.floor() as usize;
                if (x - x.floor() - 0.5).abs() < 1e-6 && c < cols {
                    format!("{}{}", loads[c / 2], if c % 2 == 1 { " +fr" } else { "" })
                } else {
                    String::new()
                }
            };
            let y_fmt = |y: &f64| {
                let r = y.floor() as usize;
                if (y - y.floor() - 0.5).abs() < 1e-6 && r < rows {
                    format!("l{} m{}", j.length_scales[r / nm], j.mass_scales[r % nm])
                } else {
                    String::new()
                }
            };
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(cols * 2 + 1)
                .y_labels(rows * 2 + 1)
                .x_label_formatter(&x_fmt)
                .y_label_formatter(&y_fmt)
                .x_label_style(text_style(11).transform(FontTransform::Rotate90))
                .y_label_style(text_style(11))
                .draw()
                .map_err(err)?;
            for r in j
                .rows
                .iter()
                .filter(|r| r.pvc_mode == p.0 && r.controller == p.1 && r.k_gamma_case == p.2)
            {
                let (c, w) = cell_of(j, r);
                let (x, y) = (c as f64, w as f64);
                let color = match self.metric {
                    HeatMetric::Success => success_color(r),
                    HeatMetric::Rmse => rmse_color(r.rmse_pos_mm),
                };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x + 0.03, y + 0.03), (x + 0.97, y + 0.97)],
                        color.filled(),
                    )))
                    .map_err(err)?;
                if self.metric == HeatMetric::Rmse {
                    let v = r.rmse_pos_mm;
                    let label = if !v.is_finite() {
                        "NaN".to_string()
                    } else if v < 10.0 {
                        format!("{v:.1}")
                    } else {
                        format!("{v:.0}")
                    };
                    chart
                        .draw_series(std::iter::once(Text::new(
                            label,
                            (x + 0.18, y + 0.7),
                            text_style(11),
                        )))
                        .map_err(err)?;
                }
            }
        }
        Ok(())
    }
}

/// Writes `robustness_success.{svg,png}` and `robustness_rmse.{svg,png}` into `dir` (which must exist).
pub fn robustness_figures(j: &SweepJson, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let mut out = Vec::new();
    for (name, metric) in [
        ("robustness_success", HeatMetric::Success),
        ("robustness_rmse", HeatMetric::Rmse),
    ] {
        if j.rows.is_empty() {
            return Err(PlotError::NoData {
                path: dir.join(name),
                what: "no runs".into(),
            });
        }
        out.extend(render_figure_sized(
            &dir.join(name),
            &Heat { j, metric },
            SIZE,
        )?);
    }
    Ok(out)
}
