//! Figures 2 and 3: s̈ with its PVC bounds, ṡ with ṡ_r, and the commanded torques against their limits.

use super::*;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::{Path, PathBuf};
use tspvc_controller::controller::Phase;
use tspvc_plant_sim::run::TickRecord;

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
    ) -> Drawn {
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
    fn shade(&mut self, ts: &[f64], lower: &[f64], upper: &[f64]) -> Drawn {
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

    fn finish(self) -> Drawn {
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
    ) -> Drawn {
        let taus = || {
            self.records
                .iter()
                .flat_map(|r| joints.clone().map(move |j| r.command.diag.tau_law[j]))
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
                    .map(|r| (r.command.diag.t, r.command.diag.tau_law[j])),
                JOINT_COLORS[j % JOINT_COLORS.len()],
                2,
                false,
                Some(&format!("τ{} of the law", j + 1)),
            )?;
        }
        p.finish()
    }
}

impl Figure for SignalsFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Drawn {
        let area = titled(root, self.title)?;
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
