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

#[test]
fn the_secant_feedforward_keeps_t_on_t_nom_where_the_pointwise_one_drifts() {
    // Without PVC, a 1 ms zero-order hold of s̈_r(s) lags the profile when a tick spans several TOPP cells;
    // the secant feedforward (the default) removes the drift.
    use tspvc::config::{ControllerConfig, Feedforward};
    let nominal = Model::panda();
    let model = nominal.perturbed(1.05, 1.0).unwrap();
    let plan = Arc::new(
        Plan::new(
            model,
            PathDescription::paper_circle(),
            PlanConfig::default(),
        )
        .unwrap(),
    );
    let t = |ff: Feedforward| {
        let cfg = ControllerConfig {
            feedforward: ff,
            ..study_controller(Nullspace::JointPath, false, None)
        };
        let r = run(
            &plan,
            &nominal,
            &cfg,
            &PlantConfig::default(),
            &RunLimits::default(),
            false,
        )
        .unwrap();
        assert!(r.metrics.completed);
        r.metrics.dp
    };
    let (secant, pointwise) = (t(Feedforward::Secant), t(Feedforward::Pointwise));
    assert!(secant.abs() < 0.005, "secant: dP = {secant}");
    assert!(pointwise < -0.005, "pointwise: dP = {pointwise}");
}
