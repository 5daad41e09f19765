//! Acceptance of `tspvc experiment` (issue 12) on its own numbers and files: the experiment runs once per
//! test binary.

use std::sync::OnceLock;
use tspvc_app::experiment::*;
use tspvc_plant_sim::plant::StopKind;

fn experiment() -> &'static ExperimentResult {
    static E: OnceLock<ExperimentResult> = OnceLock::new();
    E.get_or_init(|| {
        let opts = ExperimentOptions {
            job: tspvc_app::job::Job::quiet(),
            ..ExperimentOptions::default()
        };
        run_experiment(&opts).expect("the experiment runs")
    })
}

fn run(controller: u8, v: PvcVariant) -> &'static ExperimentRun {
    experiment()
        .json
        .runs
        .iter()
        .find(|r| r.controller == controller && r.pvc == v)
        .unwrap()
}

#[test]
fn t_nom_with_the_robot_limits_is_within_3_percent_of_the_paper_s() {
    let j = &experiment().json;
    assert!(
        ((j.t_nom - 2.126) / 2.126).abs() < 0.03,
        "T_nom = {}",
        j.t_nom
    );
    assert_eq!(j.runs.len(), 9);
}

#[test]
fn without_pvc_each_run_stops_on_a_joint_velocity_limit_before_the_end() {
    for c in 1..=3 {
        let r = run(c, PvcVariant::None);
        let st = r
            .metrics
            .stopped
            .as_ref()
            .unwrap_or_else(|| panic!("C{c} without PVC did not stop"));
        assert_eq!(st.stop.kind, StopKind::Velocity, "C{c}: {}", st.message);
        assert!(st.s < 1.0 && !r.metrics.completed, "C{c}: {}", st.message);
        assert!(st.stop.value.abs() > st.stop.limit, "{}", st.message);
    }
    let f = &experiment().json.findings[0];
    assert!(f.reproduced, "{}: {}", f.claim, f.evidence);
}

#[test]
fn the_robot_limit_pvc_completes_every_controller_within_every_limit() {
    for c in [1u8, 2, 3] {
        let r = run(c, PvcVariant::RobotLimits);
        let m = &r.metrics;
        assert!(m.completed && m.stopped.is_none(), "C{c}: {:?}", m.stopped);
        assert_eq!(m.torque_violation_ticks, 0, "C{c}");
        assert_eq!(m.infeasible_ticks, 0, "C{c}");
        assert_eq!(
            (m.rate_relaxed_ticks, m.velocity_relaxed_ticks),
            (0, 0),
            "C{c}: the extended bounds were empty on some tick"
        );
        assert_eq!(
            (m.rate_clipped_ticks, m.plant_rate_limited_steps),
            (0, 0),
            "C{c}: a torque was clipped to the rate limit"
        );
        assert_eq!(m.velocity_limit_ticks, 0, "C{c}");
        let check = &experiment().json.checks[c as usize - 1];
        assert!(check.reproduced, "{}", check.evidence);
    }
    // Controller 3 is the fastest of them (the paper's finding with its PVC).
    assert!(
        run(3, PvcVariant::RobotLimits).metrics.dp < run(2, PvcVariant::RobotLimits).metrics.dp
    );
}

#[test]
fn the_paper_s_pvc_rows_carry_table_iii_and_the_files_are_written() {
    // Table III as printed: RMSE position, T and k_γ of Controllers 1-3 + PVC.
    for (c, rmse, t, k) in [
        (1u8, 11.88, 2.43, 50.0),
        (2, 13.71, 2.32, 50.0),
        (3, 12.58, 2.20, 5.0),
    ] {
        let r = run(c, PvcVariant::Paper);
        let p = r.paper.expect("Table III row");
        assert_eq!((p.rmse_pos_mm, p.t, p.k_gamma), (rmse, t, Some(k)));
        assert_eq!(r.gains.k_gamma, Some(k), "the run uses Table III's k_gamma");
        assert!(run(c, PvcVariant::None).paper.is_none());
        assert!(run(c, PvcVariant::RobotLimits).paper.is_none());
    }
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("experiment");
    let _ = std::fs::remove_dir_all(&dir);
    // A run of its own: writing fills the `files` lists.
    let mut result = run_experiment(&ExperimentOptions {
        job: tspvc_app::job::Job::quiet(),
        ..ExperimentOptions::default()
    })
    .unwrap();
    write_files(&mut result, &dir, 2).unwrap();
    write_reports(&result.json, &dir).unwrap();
    for r in &result.json.runs {
        assert!(
            r.files.iter().any(|f| f.ends_with(".mcap")),
            "{:?}",
            r.files
        );
        for f in &r.files {
            let len = std::fs::metadata(dir.join(f)).unwrap().len();
            assert!(len > 1000, "{f}: {len} bytes");
        }
    }
    for f in ["fig5_xy.svg", "fig5_xz.png", "report.md", "experiment.json"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("experiment.json")).unwrap())
            .unwrap();
    assert_eq!(j["runs"].as_array().unwrap().len(), 9);
    assert_eq!(j["runs"][2]["pvc"], "robot_limits");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("Table III") && md.contains("(11.88)"), "{md}");
}

#[test]
fn the_study_with_the_robot_limits_shows_what_the_ideal_robot_hides() {
    use tspvc_app::study::{run_study, StudyOptions};
    let j = run_study(&StudyOptions {
        record: false,
        job: tspvc_app::job::Job::quiet(),
        robot_limits: true,
        ..StudyOptions::default()
    })
    .unwrap()
    .json;
    assert!(j.robot_limits);
    let text = serde_json::to_string(&j).unwrap();
    assert!(text.contains("\"robot_limits\":true"));
    // The torque-only profile asks several times the joint velocity limits: every run without PVC stops
    // on one within the first per cent of the path.
    for sc in &j.scenarios {
        for r in sc.runs.iter().filter(|r| !r.pvc) {
            let st = r.metrics.stopped.as_ref().expect("stopped");
            assert_eq!(st.stop.kind, StopKind::Velocity);
            assert!(st.s < 0.01, "{}", st.message);
        }
        // With PVC and the bounds no run completes either (docs/experiment.md): they stop or creep.
        for r in sc.runs.iter().chain(&sc.robust_runs).filter(|r| r.pvc) {
            assert!(
                !r.metrics.completed,
                "C{} {:?} completed",
                r.controller, r.pvc_mode
            );
        }
    }
}
