//! The sweep's tables and report (`report.md`), and the layout of its heat maps.

use super::{
    KGammaCase, SweepJson, SweepRow, DP_MAX, EMAX_MM, LOAD_MASSES, RMSE_MODELLED_MM,
    RMSE_UNMODELLED_MM,
};
use tspvc_controller::config::{Nullspace, PvcMode};
use tspvc_controller::paper::SCENARIOS;

fn kg_name(k: KGammaCase, c: u8) -> String {
    match k {
        KGammaCase::Paper => format!(
            "paper ({})",
            SCENARIOS[0].k_gamma(Nullspace::ALL[(c as usize).clamp(1, 3) - 1])
        ),
        KGammaCase::Zero => "0".into(),
    }
}

/// The summary table (Markdown).
pub fn summary_table(j: &SweepJson) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| PVC | controller | k_γ | runs | completed | pass | law beyond limits (runs) | output beyond limits (steps) | worst RMSE [mm] | worst e_max [mm] | worst ΔP |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for g in &j.summary {
        let _ = writeln!(
            s,
            "| {} | C{} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.1}% |",
            g.pvc_mode.name(),
            g.controller,
            kg_name(g.k_gamma_case, g.controller),
            g.runs,
            g.completed,
            g.passed,
            g.with_law_beyond_limits,
            g.output_beyond_limits_steps,
            g.worst_rmse_mm,
            g.worst_emax_mm,
            g.worst_dp * 100.0
        );
    }
    s
}

/// The table by load case: pass counts, worst metrics, and the range of what the load identification fitted.
pub fn load_table(j: &SweepJson) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| PVC | load | runs | pass | worst RMSE [mm] | worst e_max [mm] | worst ΔP | fitted load [kg] | fitted link-mass scale |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let range = |v: &[f64], digits: usize| match (
        v.iter().copied().reduce(f64::min),
        v.iter().copied().reduce(f64::max),
    ) {
        (Some(a), Some(b)) => format!("{a:.digits$} – {b:.digits$}"),
        _ => "–".into(),
    };
    for mode in [PvcMode::Paper, PvcMode::Robust] {
        for load in &j.loads {
            let rows: Vec<&SweepRow> = j
                .rows
                .iter()
                .filter(|r| r.pvc_mode == mode && r.load == *load)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let worst = |f: fn(&SweepRow) -> f64| rows.iter().map(|r| f(r)).fold(0.0, f64::max);
            let masses: Vec<f64> = rows.iter().filter_map(|r| r.identified_load_kg).collect();
            let scales: Vec<f64> = rows
                .iter()
                .filter_map(|r| r.identified_link_mass_scale)
                .collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.2} | {:.2} | {:.1}% | {} | {} |",
                mode.name(),
                load.label(),
                rows.len(),
                rows.iter().filter(|r| r.passes).count(),
                worst(|r| r.rmse_pos_mm),
                worst(|r| r.emax_pos_mm),
                worst(|r| r.dp) * 100.0,
                range(&masses, 3),
                range(&scales, 3)
            );
        }
    }
    s
}

/// `report.md`: the criteria, the summary, the failing robust runs and the heat maps.
pub fn markdown(j: &SweepJson, figures: &[String]) -> String {
    use std::fmt::Write;
    let mut s = String::from("# Robustness sweep\n\n");
    let _ = writeln!(
        s,
        "The paper's circle, planned on the controller's model (lengths × {:?}, with the load when it is \
         modelled), run against the simulated Panda (masses × {:?}; a point load of {:?} kg at {:?} m in the \
         flange frame, known to the model or not; friction off/on), for Controllers 2 and 3, the paper's PVC and \
         the robust one, k_γ of the paper and 0. {} runs in {:.1} s on {} threads.\n",
        j.length_scales,
        j.mass_scales,
        LOAD_MASSES,
        j.load_com,
        j.rows.len(),
        j.wall_time,
        j.threads
    );
    let _ = writeln!(
        s,
        "A run passes when it completes, no torque beyond a limit reaches the plant, RMSE ≤ {RMSE_MODELLED_MM} mm \
         (≤ {RMSE_UNMODELLED_MM} mm with an unmodelled load), e_max ≤ {EMAX_MM} mm and ΔP ≤ {:.0} %. \
         \"Law beyond limits\" counts the runs with at least one tick on which the law asked for more than a \
         limit (the output was saturated).\n",
        DP_MAX * 100.0
    );
    s.push_str(&summary_table(j));
    let _ = writeln!(
        s,
        "\n## By load case\n\nThe robust PVC {} its load identification (the load and a common link-mass \
         error fitted to the observer's residual at the end of the settle phase, the profile replanned on \
         them; docs/controller.md). The fitted columns give the range of what it found.\n",
        if j.identify_load { "with" } else { "without" }
    );
    s.push_str(&load_table(j));
    let fails: Vec<&SweepRow> = j
        .rows
        .iter()
        .filter(|r| r.pvc_mode == PvcMode::Robust && !r.passes)
        .collect();
    let _ = writeln!(
        s,
        "\n## Robust-PVC runs that do not pass ({})\n",
        fails.len()
    );
    if !fails.is_empty() {
        let _ = writeln!(
            s,
            "| controller | k_γ | lengths | masses | load | friction | why |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for r in fails {
            let _ = writeln!(
                s,
                "| C{} | {} | {} | {} | {} | {} | {} |",
                r.controller,
                r.k_gamma,
                r.length_scale,
                r.mass_scale,
                r.load.label(),
                if r.friction { "on" } else { "off" },
                r.failed.join("; ")
            );
        }
    }
    if !figures.is_empty() {
        s.push_str("\n## Heat maps\n\n");
        for f in figures.iter().filter(|f| f.ends_with(".png")) {
            let _ = writeln!(s, "![{f}]({f})\n");
        }
    }
    s
}

/// The cell of a row in the heat maps: (column, row) with columns load × friction and rows lengths × masses.
pub fn cell_of(j: &SweepJson, r: &SweepRow) -> (usize, usize) {
    let li = j.loads.iter().position(|l| *l == r.load).unwrap_or(0);
    let col = li * 2 + r.friction as usize;
    let lr = j
        .length_scales
        .iter()
        .position(|&v| v == r.length_scale)
        .unwrap_or(0);
    let mr = j
        .mass_scales
        .iter()
        .position(|&v| v == r.mass_scale)
        .unwrap_or(0);
    (col, lr * j.mass_scales.len() + mr)
}

/// The panels of the heat maps, in drawing order: (PVC law, controller, k_γ case).
pub fn panels() -> Vec<(PvcMode, u8, KGammaCase)> {
    let mut v = Vec::new();
    for mode in [PvcMode::Paper, PvcMode::Robust] {
        for c in [2u8, 3] {
            for k in [KGammaCase::Paper, KGammaCase::Zero] {
                v.push((mode, c, k));
            }
        }
    }
    v
}

/// The panel title.
pub fn panel_title(p: &(PvcMode, u8, KGammaCase)) -> String {
    format!("{} PVC, C{}, k_γ {}", p.0.name(), p.1, kg_name(p.2, p.1))
}
