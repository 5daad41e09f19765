//! With no model error at all, Controller 3 + PVC tracks the circle closely (issue 4 acceptance).

use std::sync::Arc;
use tspvc::config::Nullspace;
use tspvc::model::Model;
use tspvc::path::PathDescription;
use tspvc::plan::{Plan, PlanConfig};
use tspvc_sim::plant::PlantConfig;
use tspvc_sim::run::{run, RunLimits};
use tspvc_sim::study::study_controller;
use tspvc_sim::tune::tune;

#[test]
fn controller_3_with_pvc_and_an_exact_model_tracks_within_a_millimetre() {
    let nominal = Model::panda();
    let plan = Arc::new(
        Plan::new(
            nominal.clone(),
            PathDescription::paper_circle(),
            PlanConfig::default(),
        )
        .unwrap(),
    );
    let plant = PlantConfig::default();
    // The paper's procedure picks k_gamma; with it the run has no violation and tracks within 1 mm.
    let t = tune(
        &plan,
        &nominal,
        &study_controller(Nullspace::JointPath, true, None),
        &plant,
        2,
    )
    .unwrap();
    let k = t.k_gamma.expect("some k_gamma removes the violations");
    let r = run(
        &plan,
        &nominal,
        &study_controller(Nullspace::JointPath, true, Some(k)),
        &plant,
        &RunLimits::default(),
        false,
    )
    .unwrap();
    let m = r.metrics;
    assert!(m.completed);
    assert_eq!(m.torque_violation_ticks, 0);
    assert!(
        m.rmse_pos_mm <= 1.0,
        "RMSE {} mm with k_gamma {k}",
        m.rmse_pos_mm
    );
    assert!(m.dp.abs() < 0.05, "dP {}", m.dp);
}
