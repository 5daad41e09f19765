//! Acceptance of the study (issue 4) on the study's own numbers: the whole study runs once per test binary.

use std::sync::OnceLock;
use tspvc_app::study::*;

fn study() -> &'static StudyJson {
    static S: OnceLock<StudyJson> = OnceLock::new();
    S.get_or_init(|| {
        let opts = StudyOptions {
            record: false,
            job: tspvc_app::job::Job::quiet(),
            ..StudyOptions::default()
        };
        run_study(&opts).expect("the study runs").json
    })
}

fn run(s: usize, controller: u8, pvc: bool) -> &'static RunJson {
    study().scenarios[s]
        .runs
        .iter()
        .find(|r| r.controller == controller && r.pvc == pvc)
        .unwrap()
}

#[test]
fn t_nom_of_the_paper_circle_is_within_2_percent_of_0_586() {
    for sc in &study().scenarios {
        assert!(
            ((sc.t_nom - 0.586) / 0.586).abs() < 0.02,
            "T_nom = {}",
            sc.t_nom
        );
    }
}

#[test]
fn without_pvc_every_controller_violates_and_t_equals_t_nom() {
    for (s, sc) in study().scenarios.iter().enumerate() {
        for c in 1..=3 {
            let r = run(s, c, false);
            assert!(r.metrics.completed);
            assert!(
                r.metrics.torque_violation_ticks > 0,
                "scenario {s} C{c}: no violation without PVC"
            );
            assert!(
                ((r.metrics.t - sc.t_nom) / sc.t_nom).abs() < 5e-3,
                "scenario {s} C{c}: T = {} vs T_nom = {}",
                r.metrics.t,
                sc.t_nom
            );
        }
    }
}

#[test]
fn controllers_2_and_3_with_pvc_track_within_the_limits() {
    for s in 0..2 {
        for c in [2u8, 3] {
            let r = run(s, c, true);
            let who = format!("scenario {} C{c}+PVC", s + 1);
            assert!(r.metrics.completed, "{who}");
            assert!(
                r.metrics.rmse_pos_mm <= 3.0,
                "{who}: RMSE {}",
                r.metrics.rmse_pos_mm
            );
            assert!(
                r.metrics.emax_pos_mm <= 5.0,
                "{who}: e_max {}",
                r.metrics.emax_pos_mm
            );
            assert!(
                r.metrics.rmse_angle_rad <= 0.01,
                "{who}: angle RMSE {}",
                r.metrics.rmse_angle_rad
            );
            assert!(
                r.metrics.dp > 0.0 && r.metrics.dp <= 0.20,
                "{who}: dP {}",
                r.metrics.dp
            );
            assert_eq!(
                r.metrics.torque_violation_ticks, 0,
                "{who}: commanded torque beyond a limit"
            );
            assert_eq!(r.metrics.infeasible_ticks, 0, "{who}: infeasible ticks");
            // A torque saturated exactly at its bound may exceed it by round-off only.
            assert!(
                r.metrics.max_torque_excess_nm <= 1e-9,
                "{who}: torque excess {} N m",
                r.metrics.max_torque_excess_nm
            );
        }
        // The mass error increases dP.
    }
    for c in [2u8, 3] {
        assert!(
            run(1, c, true).metrics.dp > run(0, c, true).metrics.dp,
            "C{c}: dP does not grow with the mass error"
        );
    }
}

#[test]
fn findings_are_computed_from_the_numbers() {
    let j = study();
    assert_eq!(j.findings.len(), 6);
    // Re-derive two findings independently and compare the verdicts.
    let mass = j
        .findings
        .iter()
        .find(|f| f.claim.contains("mass error increases"))
        .unwrap();
    let expect = (2..=3).all(|c| run(1, c, true).metrics.dp > run(0, c, true).metrics.dp);
    assert_eq!(mass.reproduced, expect);
    let c1 = j
        .findings
        .iter()
        .find(|f| f.claim.contains("Controller 1 + PVC still violates"))
        .unwrap();
    assert_eq!(
        c1.reproduced,
        run(0, 1, true).metrics.torque_violation_ticks > 0
            && run(1, 1, true).metrics.torque_violation_ticks > 0
    );
    for f in &j.findings {
        assert!(
            f.evidence.contains("scenario") || f.evidence.contains("dP"),
            "{}: no numbers",
            f.claim
        );
    }
}

/// Every one of `keys` is in `v` (the `what` of the message).
fn assert_has_keys(v: &serde_json::Value, what: &str, keys: &[&str]) {
    for k in keys {
        assert!(v.get(k).is_some(), "{what} key {k}");
    }
}

#[test]
fn study_json_has_the_documented_shape() {
    let v = serde_json::to_value(study()).unwrap();
    let sc = &v["scenarios"][0];
    assert_has_keys(
        sc,
        "scenario",
        &[
            "name",
            "model_length_scale",
            "plant_mass_scale",
            "T_nom",
            "runs",
        ],
    );
    let r = &sc["runs"][0];
    assert_has_keys(
        r,
        "run",
        &[
            "controller",
            "pvc",
            "k_gamma",
            "alpha",
            "K_q",
            "D_q",
            "completed",
            "T",
            "dP",
            "rmse_pos_mm",
            "rmse_angle_rad",
            "emax_pos_mm",
            "emax_angle_rad",
            "torque_violation_ticks",
            "max_torque_excess_Nm",
            "infeasible_ticks",
            "min_gamma",
            "velocity_limit_ticks",
            "ticks",
        ],
    );
    assert_eq!(sc["runs"].as_array().unwrap().len(), 6);
    assert_eq!(
        v["lookahead_ticks"],
        tspvc_controller::config::ControllerConfig::default().lookahead_ticks
    );
    let md = tspvc_app::report::markdown(study());
    let line = format!(
        "PVC look-ahead (ours, not in the paper): {} ticks",
        v["lookahead_ticks"]
    );
    assert!(md.contains(&line), "{md}");
    assert_eq!(v["scenarios"][1]["plant_mass_scale"], 1.1);
}
