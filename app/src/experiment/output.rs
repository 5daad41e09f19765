//! The experiment's outputs: Table III, the findings and checks as text, `report.md`, `experiment.json`, the
//! MCAP files and Figures 4-5.

use super::{ending, ExperimentJson, ExperimentResult, ExperimentRun, PvcVariant};
use crate::study::KGammaChoice;
use tspvc_controller::controller::Phase;
use tspvc_plant_sim::parallel::parallel_map;
use tspvc_plant_sim::run::RunOutcome;

fn label(r: &ExperimentRun) -> String {
    format!("Controller {}{}", r.controller, r.pvc.suffix())
}

/// Table III in Markdown: ours, and the paper's value in parentheses for the paper's PVC rows.
pub fn table(j: &ExperimentJson) -> String {
    use std::fmt::Write;
    let opt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |x| format!("{x:.d$}"));
    let cell = |ours: f64, paper: Option<f64>, d: usize| match paper {
        Some(p) => format!("{ours:.d$} ({p:.d$})"),
        None => format!("{ours:.d$}"),
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Table III (simulated): T_nom = {:.4} s (Table III implies {:.3} s). Cells: ours (paper, for the paper's PVC rows).\n",
        j.t_nom, j.t_nom_paper
    );
    let _ = writeln!(
        s,
        "| | RMSE pos [mm] | RMSE angle [rad] | e_max pos [mm] | e_max angle [rad] | T [s] | ΔP | k_γ | K_q/D_q | ended | viol. ticks | rate-clipped (ctrl/plant) | γ_end |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &j.runs {
        let p = r.paper.as_ref();
        let m = &r.metrics;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {}/{} | {} | {} | {}/{} | {} |",
            label(r),
            cell(m.rmse_pos_mm, p.map(|p| p.rmse_pos_mm), 2),
            cell(m.rmse_angle_rad, p.map(|p| p.rmse_angle_rad), 3),
            cell(m.emax_pos_mm, p.map(|p| p.emax_pos_mm), 2),
            cell(m.emax_angle_rad, p.map(|p| p.emax_angle_rad), 3),
            if m.completed {
                cell(m.t, p.map(|p| p.t), 2)
            } else {
                "-".into()
            },
            if m.completed {
                match p {
                    Some(p) => format!("{:.1}% ({:.1}%)", m.dp * 100.0, p.dp * 100.0),
                    None => format!("{:.1}%", m.dp * 100.0),
                }
            } else {
                "-".into()
            },
            opt(r.gains.k_gamma, 1),
            opt(r.gains.k_q, 0),
            r.gains.d_q,
            ending(r),
            m.torque_violation_ticks,
            m.rate_clipped_ticks,
            m.plant_rate_limited_steps,
            opt(r.gamma_end, 3),
        );
    }
    s
}

fn findings_text(j: &ExperimentJson) -> String {
    crate::report::paired_findings(
        &j.findings,
        "paper PVC",
        &j.findings_robot_limits,
        "PVC with the robot's limits",
    )
}

fn checks_text(j: &ExperimentJson) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    for c in &j.checks {
        let _ = writeln!(
            s,
            "- [{}] {}: {}",
            if c.reproduced { "pass" } else { "FAIL" },
            c.claim,
            c.evidence
        );
    }
    s
}

/// What `tspvc experiment` prints on stdout.
pub fn terminal(j: &ExperimentJson) -> String {
    use std::fmt::Write;
    let mut s = table(j);
    s.push_str("\nFindings of the paper's experiment (§VII), checked on these numbers:\n");
    s.push_str(&findings_text(j));
    s.push_str("\nThe PVC with the robot's limits (ours):\n");
    s.push_str(&checks_text(j));
    let _ = writeln!(s, "\n{}", j.timings.text(j.threads));
    s
}

/// `report.md` of the experiment.
pub fn markdown(j: &ExperimentJson) -> String {
    use std::fmt::Write;
    let mut s = String::from("# TS-PVC: the paper's experiment in simulation\n\n");
    let _ = writeln!(
        s,
        "§VII of the paper on the simulated Panda: controller model the nominal Panda with a {:.1} mm TCP, \
         the plant's tool {:.0} mm (the measured TCP from the true kinematics), Gaz friction, noise σ = {} rad/s \
         (seed {}) on the measured joint velocity, libfranka's torque-rate limiter (the model file's \
         `dtau_max`: {} N m/s) and the safety stop on a joint velocity or position limit. The plan respects the \
         model file's torque, velocity and acceleration limits. α = 20, K_q/D_q of Table III (100/20, –/40, \
         400/40), k_γ {} (the table's column).\n",
        j.model_tcp * 1e3,
        j.plant_tcp * 1e3,
        j.plant.dq_noise_std,
        j.plant.noise_seed,
        j.dtau_max,
        match j.k_gamma_choice {
            KGammaChoice::Paper => "of Table III (50, 50, 5)",
            KGammaChoice::Tuned => "tuned on this plant (`--k-gamma tuned`)",
        }
    );
    s.push_str(&table(j));
    s.push_str("\n## Findings of §VII\n\n");
    s.push_str(&findings_text(j));
    s.push_str("\n## The PVC with the robot's limits (ours)\n\n");
    s.push_str(&checks_text(j));
    s.push_str("\n## Files\n\n");
    for r in &j.runs {
        if !r.files.is_empty() {
            let _ = writeln!(s, "- {}: {}", label(r), r.files.join(", "));
        }
    }
    s.push_str(
        "- Figure 5: `fig5_xy.svg` (x–y, equal aspect), `fig5_xz.svg` (x–z, z stretched to show the \
         out-of-plane error)\n",
    );
    s
}

/// Writes the MCAP file and the Figure 4 signals of every run, Figure 5 (the PVC paths in the x–y and
/// x–z projections), into `out`, filling the `files` lists.
pub fn write_files(
    result: &mut ExperimentResult,
    out: &std::path::Path,
    threads: usize,
) -> Result<(), crate::artifacts::ArtifactError> {
    use crate::artifacts::{err, write_run_files, ArtifactError};
    use crate::plots::{path_figure_in, PathRun};
    std::fs::create_dir_all(out).map_err(|e| err(out, e))?;
    let idx: Vec<usize> = (0..result.outcomes.len()).collect();
    let outcomes = &result.outcomes;
    let nominal = &result.nominal;
    let runs = &result.json.runs;
    let written = parallel_map(&idx, threads, |&i| -> Result<Vec<String>, ArtifactError> {
        let (o, r) = (&outcomes[i], &runs[i]);
        let stem = format!("exp_c{}{}", r.controller, r.pvc.stem());
        write_run_files(out, &stem, &format!("Figure 4: {}", label(r)), o, nominal)
    });
    for (i, files) in written.into_iter().enumerate() {
        result.json.runs[i].files = files?;
    }
    let on_path = |o: &RunOutcome, f: &dyn Fn(&tspvc_plant_sim::run::TickRecord) -> (f64, f64)| {
        o.records
            .iter()
            .filter(|r| r.command.diag.phase == Phase::Path)
            .map(f)
            .collect::<Vec<_>>()
    };
    for (name, title, axes, equal, f) in [
        (
            "fig5_xy",
            "Figure 5: the PVC paths, x-y",
            ("x (mm)", "y (mm)"),
            true,
            (&|r: &tspvc_plant_sim::run::TickRecord| (r.p_e.x, r.p_e.y))
                as &dyn Fn(&tspvc_plant_sim::run::TickRecord) -> (f64, f64),
        ),
        (
            "fig5_xz",
            "Figure 5: the PVC paths, x-z (z stretched)",
            ("x (mm)", "z (mm)"),
            false,
            &|r: &tspvc_plant_sim::run::TickRecord| (r.p_e.x, r.p_e.z),
        ),
    ] {
        let reference: Vec<(f64, f64)> = (0..=400)
            .map(|k| {
                let p = result.plan.path.eval(k as f64 / 400.0).p;
                if equal {
                    (p.x, p.y)
                } else {
                    (p.x, p.z)
                }
            })
            .collect();
        let paths: Vec<PathRun> = result
            .json
            .runs
            .iter()
            .zip(&result.outcomes)
            .filter(|(r, _)| r.pvc != PvcVariant::None)
            .map(|(r, o)| PathRun {
                label: label(r),
                controller: r.controller,
                // Ours solid, the paper's PVC dashed.
                pvc: r.pvc == PvcVariant::RobotLimits,
                xy: on_path(o, f),
            })
            .collect();
        let base = out.join(name);
        path_figure_in(&base, title, &reference, &paths, axes, equal)
            .map_err(|e| err(&base, &e))?;
    }
    Ok(())
}

/// Writes `experiment.json` and `report.md`.
pub fn write_reports(
    j: &ExperimentJson,
    out: &std::path::Path,
) -> Result<(), crate::artifacts::ArtifactError> {
    use crate::artifacts::err;
    std::fs::create_dir_all(out).map_err(|e| err(out, e))?;
    let path = out.join("experiment.json");
    let text = serde_json::to_string_pretty(j).map_err(|e| err(&path, e))?;
    std::fs::write(&path, text).map_err(|e| err(&path, e))?;
    let md = out.join("report.md");
    std::fs::write(&md, markdown(j)).map_err(|e| err(&md, e))
}
