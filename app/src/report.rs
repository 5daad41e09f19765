//! The study's tables (the paper's format, our value beside the paper's) and `report.md`.

use crate::study::{Finding, RunJson, ScenarioJson, StudyJson};
use std::fmt::Write;

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

fn cell(ours: f64, paper: Option<f64>, digits: usize) -> String {
    format!("{ours:.digits$} ({})", opt(paper, digits))
}

fn label(r: &RunJson) -> String {
    format!(
        "Controller {}{}",
        r.controller,
        match (r.pvc, r.pvc_mode) {
            (false, _) => "",
            (true, tspvc_controller::config::PvcMode::Paper) => "+PVC",
            (true, tspvc_controller::config::PvcMode::Robust) => "+robust PVC",
        }
    )
}

/// One scenario's table in Markdown, with the paper's value in parentheses after ours.
pub fn scenario_table(index: usize, sc: &ScenarioJson) -> String {
    let mut s = String::new();
    let roman = ["I", "II"].get(index).copied().unwrap_or("?");
    let _ = writeln!(
        s,
        "Table {roman}: {} (T_nom = {:.4} s{}). Each cell: ours (paper).\n",
        sc.name,
        sc.t_nom,
        sc.t_nom_paper
            .map_or(String::new(), |t| format!(", paper {t:.3} s"))
    );
    let _ = writeln!(
        s,
        "| | RMSE pos [mm] | RMSE angle [rad] | e_max pos [mm] | e_max angle [rad] | T [s] | ΔP | α | k_γ | K_q | D_q | viol. ticks | max excess [N m] | infeasible | γ_min | done |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in sc.runs.iter().chain(&sc.robust_runs) {
        let p = r.paper.as_ref();
        let kg = match (r.gains.k_gamma, r.gains.k_gamma_paper) {
            (None, _) => "-".to_string(),
            (Some(k), paper) => format!("{k:.1} ({})", opt(paper, 0)),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.1}% ({}) | {} | {} | {} | {} | {} | {:.1} | {} | {:.3} | {} |",
            label(r),
            cell(r.metrics.rmse_pos_mm, p.map(|p| p.rmse_pos_mm), 3),
            cell(r.metrics.rmse_angle_rad, p.map(|p| p.rmse_angle_rad), 3),
            cell(r.metrics.emax_pos_mm, p.map(|p| p.emax_pos_mm), 3),
            cell(r.metrics.emax_angle_rad, p.map(|p| p.emax_angle_rad), 3),
            cell(r.metrics.t, p.map(|p| p.t), 3),
            r.metrics.dp * 100.0,
            p.map_or("-".into(), |p| format!("{:.1}%", p.dp * 100.0)),
            r.gains.alpha,
            kg,
            opt(r.gains.k_q, 0),
            r.gains.d_q,
            r.metrics.torque_violation_ticks,
            r.metrics.max_torque_excess_nm,
            r.metrics.infeasible_ticks,
            r.metrics.min_gamma,
            if r.metrics.completed { "yes" } else { "no" },
        );
    }
    s
}

/// The findings list, each marked reproduced or not, with the paper's PVC and with the robust one.
pub fn findings_list(j: &StudyJson) -> String {
    paired_findings(&j.findings, "paper PVC", &j.findings_robust, "robust PVC")
}

/// Findings decided twice (`a` and `b`, the same claims in the same order), each verdict with its label.
pub fn paired_findings(a: &[Finding], label_a: &str, b: &[Finding], label_b: &str) -> String {
    let verdict = |ok: bool| if ok { "reproduced" } else { "NOT reproduced" };
    let mut s = String::new();
    for (i, f) in a.iter().enumerate() {
        let _ = writeln!(s, "- {}", f.claim);
        let _ = writeln!(
            s,
            "  - {label_a}: [{}] {}",
            verdict(f.reproduced),
            f.evidence
        );
        if let Some(r) = b.get(i) {
            let _ = writeln!(
                s,
                "  - {label_b}: [{}] {}",
                verdict(r.reproduced),
                r.evidence
            );
        }
    }
    s
}

/// What the study prints on stdout.
pub fn terminal(j: &StudyJson) -> String {
    let mut s = String::new();
    for (i, sc) in j.scenarios.iter().enumerate() {
        s.push_str(&scenario_table(i, sc));
        s.push('\n');
    }
    s.push_str("Findings of the paper, checked on these numbers:\n");
    s.push_str(&findings_list(j));
    let _ = writeln!(
        s,
        "\nPVC look-ahead: {} (ours; --lookahead 0 gives the paper's PVC)",
        match j.lookahead_ticks {
            0 => "off".to_string(),
            h => format!("{h} ticks"),
        }
    );
    let _ = writeln!(s, "{}", j.timings.text(j.threads));
    s
}

/// `report.md`: the tables, the findings and the plots.
pub fn markdown(j: &StudyJson) -> String {
    let mut s = String::from("# TS-PVC simulation study\n\n");
    s.push_str(
        "Reproduction of §VI of Jia, Karayiannidis, Olofsson, *A Study of Task-Space Path-Velocity Control \
         for Torque-Limited Redundant Manipulators under Uncertainties* (2025): the circle on a simulated \
         Franka Emika Panda, controller model with 5 % longer links, plant with the nominal lengths \
         (scenario 1) and 10 % heavier links (scenario 2). Values in parentheses are the paper's.\n\n",
    );
    let _ = writeln!(
        s,
        "k_γ of the PVC runs: {} (the paper's printed value in parentheses).\n",
        match j.k_gamma_choice {
            crate::study::KGammaChoice::Tuned =>
                "tuned on this simulator by the paper's procedure (smallest value in [0, 3000] without torque violations; 3000 when none)",
            crate::study::KGammaChoice::Paper => "the paper's values",
        }
    );
    let _ = writeln!(
        s,
        "PVC look-ahead (ours, not in the paper): {}.\n",
        if j.lookahead_ticks == 0 {
            "off, the paper's PVC (bounds of the current tick only)".to_string()
        } else {
            format!(
                "{} ticks (s̈ capped to keep the next state in the predicted controllable set; \
                 `--lookahead 0` gives the paper's PVC)",
                j.lookahead_ticks
            )
        }
    );
    if let Some(p) = &j.payload {
        let _ = writeln!(
            s,
            "**With an end-effector load** of {} kg at ({}, {}, {}) m in the flange frame, in the controller's \
             model and on the plant (the paper's values in parentheses are for the bare flange).\n",
            p.mass, p.com[0], p.com[1], p.com[2]
        );
    }
    for (i, sc) in j.scenarios.iter().enumerate() {
        let _ = writeln!(s, "## Scenario {}: {}\n", i + 1, sc.name);
        s.push_str(&scenario_table(i, sc));
        s.push('\n');
        for f in sc.files.iter().filter(|f| f.ends_with(".png")) {
            let _ = writeln!(s, "![{f}]({f})\n");
        }
        for r in &sc.runs {
            for f in r.files.iter().filter(|f| f.ends_with(".png")) {
                let _ = writeln!(s, "{}:\n\n![{f}]({f})\n", label(r));
            }
        }
    }
    s.push_str("## Findings of the paper, checked on these numbers\n\n");
    s.push_str(&findings_list(j));
    let _ = writeln!(s, "\n{}", j.timings.text(j.threads));
    s
}
