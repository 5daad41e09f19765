//! Figures: both functions on synthetic data write an SVG and a PNG of the requested size; a missing
//! output directory and empty data are errors naming the file.

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use tspvc_app::plots::*;
use tspvc_controller::controller::{Command, Diagnostics, PathState, Phase, StepStatus};
use tspvc_controller::model::Vector7;
use tspvc_plant_sim::run::TickRecord;

const TAU_MAX: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
const TAU_MIN: [f64; 7] = [-87.0, -87.0, -87.0, -87.0, -12.0, -12.0, -12.0];

fn out_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("plots");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn circle(n: usize, r: f64, wobble: f64, phase: f64) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|k| {
            let a = 2.0 * PI * k as f64 / n as f64;
            let rr = r + wobble * (5.0 * a + phase).sin();
            (0.45 + rr * a.cos(), 0.05 + rr * a.sin())
        })
        .collect()
}

fn runs() -> Vec<PathRun> {
    let mut v = Vec::new();
    for c in 1..=3u8 {
        for pvc in [true, false] {
            let w = if pvc { 0.0015 } else { 0.006 } * c as f64;
            v.push(PathRun {
                label: format!("Controller {c}, {}", if pvc { "PVC" } else { "no PVC" }),
                controller: c,
                pvc,
                xy: circle(600, 0.1, w, c as f64),
            });
        }
    }
    v
}

/// A synthetic run: 50 settling ticks (path time 0), 2 s of path, 0.2 s done.
fn records() -> Vec<TickRecord> {
    let dt = 0.002;
    let mut out = Vec::new();
    for i in 0..1150 {
        let (phase, t) = if i < 50 {
            (Phase::Settling, 0.0)
        } else if i < 1050 {
            (Phase::Path, (i - 50) as f64 * dt)
        } else {
            (Phase::Done, (i - 50) as f64 * dt)
        };
        let smax = if t < 0.1 {
            f64::INFINITY
        } else {
            2.0 + 1.5 * (3.0 * t).sin()
        };
        let smin = if t < 0.1 || (0.9..1.0).contains(&t) {
            f64::NEG_INFINITY
        } else {
            -2.5 + (2.0 * t).cos()
        };
        let s_ddot = (1.2 * (4.0 * t).sin()).clamp(smin, smax);
        let tau = Vector7::from_fn(|j, _| {
            let amp = if j < 4 {
                95.0 - 10.0 * j as f64
            } else {
                13.0 - j as f64
            };
            amp * (2.0 * t + j as f64).sin()
        });
        out.push(TickRecord {
            time: i as f64 * dt,
            q: Vector7::zeros(),
            dq: Vector7::zeros(),
            tau_applied: tau,
            command: Command {
                tau,
                status: StepStatus::Ok,
                diag: Diagnostics {
                    t,
                    s: (t / 2.0).min(1.0),
                    s_dot: 0.5 + 0.1 * (5.0 * t).sin(),
                    s_ddot,
                    s_ddot_min: smin,
                    s_ddot_max: smax,
                    phase,
                    s_dot_r: 0.5,
                    s_ddot_cap: if t > 0.5 && t < 0.7 {
                        smax - 1.0
                    } else {
                        f64::INFINITY
                    },
                    ..Diagnostics::of_state(&PathState::start(), 0.0)
                },
            },
            p_e: Vector3::zeros(),
            r_e: Matrix3::identity(),
            r_d: Matrix3::identity(),
        });
    }
    out
}

fn check_outputs(paths: &[PathBuf], base: &Path) -> String {
    assert_eq!(paths.len(), 2);
    let svg = &paths[0];
    let png = &paths[1];
    assert_eq!(svg, &PathBuf::from(format!("{}.svg", base.display())));
    assert_eq!(png, &PathBuf::from(format!("{}.png", base.display())));

    let p = std::fs::read(png).unwrap();
    assert!(p.len() > 10_000, "PNG is {} bytes", p.len());
    assert_eq!(&p[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&p[12..16], b"IHDR");
    let w = u32::from_be_bytes(p[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(p[20..24].try_into().unwrap());
    assert_eq!((w, h), FIGURE_SIZE);
    assert_eq!(FIGURE_SIZE, (1200, 900));

    let s = std::fs::read_to_string(svg).unwrap();
    assert!(s.len() > 1000);
    assert!(s.contains("<svg"));
    assert!(s.trim_end().ends_with("</svg>"));
    assert!(s.contains(r#"width="1200""#) && s.contains(r#"height="900""#));
    assert!(s.contains("<polyline") || s.contains("<path"));
    s
}

#[test]
fn path_figure_writes_svg_and_png() {
    let base = out_dir().join("figure1");
    let reference = circle(400, 0.1, 0.0, 0.0);
    let paths = path_figure(
        &base,
        "Figure 1: circle path, x–y plane",
        &reference,
        &runs(),
    )
    .unwrap();
    let svg = check_outputs(&paths, &base);
    assert!(svg.contains("Figure 1"));
    assert!(svg.contains("x (mm)") && svg.contains("y (mm)"));
    assert!(svg.contains("Controller 2, no PVC"));
    // Legend text for all seven series.
    assert!(svg.contains("reference"));
    assert_eq!(svg.matches("Controller ").count(), 6);
}

#[test]
fn no_pvc_runs_are_dashed_pvc_runs_solid() {
    let dir = out_dir();
    let reference = circle(400, 0.1, 0.0, 0.0);
    let solid: Vec<_> = runs().into_iter().filter(|r| r.pvc).collect();
    let dashed: Vec<_> = runs().into_iter().filter(|r| !r.pvc).collect();
    let polylines = |base: &str, runs: &[PathRun]| {
        let paths = path_figure(dir.join(base), "t", &reference, runs).unwrap();
        std::fs::read_to_string(&paths[0])
            .unwrap()
            .matches("<polyline")
            .count()
    };
    let n_solid = polylines("solid", &solid);
    let n_dashed = polylines("dashed", &dashed);
    // A dashed circle of 0.1 m radius is dozens of separate segments per run.
    assert!(
        n_dashed > n_solid + 3 * 30,
        "solid {n_solid}, dashed {n_dashed}"
    );
    // The colours of controllers 1, 2, 3.
    let svg = std::fs::read_to_string(dir.join("solid.svg")).unwrap();
    for c in 1..=3 {
        let k = controller_color(c);
        let hex = format!("#{:02x}{:02x}{:02x}", k.0, k.1, k.2);
        assert!(svg.to_lowercase().contains(&hex), "controller {c}: {hex}");
    }
}

#[test]
fn signals_figure_writes_svg_and_png() {
    let base = out_dir().join("figure2");
    let paths = signals_figure(
        &base,
        "Figure 2: PVC, controller 1",
        &records(),
        &TAU_MIN,
        &TAU_MAX,
    )
    .unwrap();
    let svg = check_outputs(&paths, &base);
    assert!(svg.contains("Figure 2"));
    for label in [
        "(1/s²)",
        "(1/s)",
        "τ (N m)",
        "path time t (s)",
        "τ1",
        "τ4",
        "τ5",
        "τ7",
    ] {
        assert!(svg.contains(label), "missing {label}");
    }
    assert!(svg.contains("±87") && svg.contains("±12"));
    // Shaded regions are filled polygons or rectangles.
    assert!(svg.contains("<polygon") || svg.contains("<rect"));
}

#[test]
fn signals_figure_uses_only_path_and_done_records() {
    let base = out_dir().join("settling_only");
    let settling: Vec<_> = records()
        .into_iter()
        .filter(|r| r.command.diag.phase == Phase::Settling)
        .collect();
    let e = signals_figure(&base, "x", &settling, &TAU_MIN, &TAU_MAX).unwrap_err();
    assert!(matches!(e, PlotError::NoData { .. }), "{e:?}");
    assert!(e.to_string().contains("settling_only.svg"), "{e}");
    let e = path_figure(&base, "x", &[], &[]).unwrap_err();
    assert!(matches!(e, PlotError::NoData { .. }), "{e:?}");
}

#[test]
fn a_missing_output_directory_is_an_error_naming_it() {
    let dir = out_dir().join("does_not_exist");
    let reference = circle(100, 0.1, 0.0, 0.0);
    let e = path_figure(dir.join("fig1"), "x", &reference, &runs()).unwrap_err();
    assert!(matches!(e, PlotError::MissingDirectory { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains(&dir.display().to_string()), "{msg}");
    assert!(msg.contains("does not exist"), "{msg}");
    let e = signals_figure(dir.join("fig2"), "x", &records(), &TAU_MIN, &TAU_MAX).unwrap_err();
    assert!(e.to_string().contains(&dir.display().to_string()), "{e}");
    assert!(!dir.exists());
}
