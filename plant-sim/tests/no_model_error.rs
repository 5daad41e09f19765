//! With no model error at all, Controller 3 + PVC tracks the circle closely (issue 4 acceptance).

use std::sync::Arc;
use tspvc_controller::config::{ControllerConfig, Nullspace};
use tspvc_controller::model::Model;
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::{run, RunLimits, RunMetrics};
use tspvc_plant_sim::tune::tune;

/// The metrics of a closed-loop run of `plan` (default limits, nothing recorded).
fn metrics_of(
    plan: &Arc<Plan>,
    nominal: &Model,
    cfg: &ControllerConfig,
    plant: &PlantConfig,
) -> RunMetrics {
    run(plan, nominal, cfg, plant, &RunLimits::default(), false)
        .unwrap()
        .metrics
}

#[test]
fn controller_3_with_pvc_and_an_exact_model_tracks_within_a_millimetre() {
    let nominal = Model::panda();
    let plan =
        Arc::new(Plan::new(nominal.clone(), paper::circle(), PlanConfig::default()).unwrap());
    let plant = PlantConfig::default();
    // The paper's procedure picks k_gamma; with it the run has no violation and tracks within 1 mm.
    let t = tune(
        &plan,
        &nominal,
        &paper::controller_config(Nullspace::JointPath, true, None),
        &plant,
        2,
    )
    .unwrap();
    let k = t.k_gamma.expect("some k_gamma removes the violations");
    let m = metrics_of(
        &plan,
        &nominal,
        &paper::controller_config(Nullspace::JointPath, true, Some(k)),
        &plant,
    );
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
    use tspvc_controller::config::Feedforward;
    let nominal = Model::panda();
    let plan = Arc::new(paper::plan(&nominal, PlanConfig::default()).unwrap());
    let t = |ff: Feedforward| {
        let cfg = ControllerConfig {
            feedforward: ff,
            ..paper::controller_config(Nullspace::JointPath, false, None)
        };
        let m = metrics_of(&plan, &nominal, &cfg, &PlantConfig::default());
        assert!(m.completed);
        m.dp
    };
    let (secant, pointwise) = (t(Feedforward::Secant), t(Feedforward::Pointwise));
    assert!(secant.abs() < 0.005, "secant: dP = {secant}");
    assert!(pointwise < -0.005, "pointwise: dP = {pointwise}");
}

#[test]
fn on_an_exact_model_a_small_torque_margin_in_the_plan_lets_the_papers_k_gamma_track() {
    // With the paper's k_gamma = 12 the exact-model run leaves the nominal profile: in the braking phase after
    // s ≈ 0.29 the profile sits exactly on the model's braking limit, the discretization leaves the state a
    // little above it, and at the zero-inertia point near s = 0.45 the bounds then force acceleration. Planning
    // on 97 % of the torque limits (the controller keeps the full limits) leaves the loop the room it needs.
    let nominal = Model::panda();
    let exact_run = |controller: Nullspace, k_gamma: f64, margin: f64| {
        let plan = Arc::new(
            Plan::new(
                nominal.clone(),
                paper::circle(),
                PlanConfig {
                    torque_margin: margin,
                    ..PlanConfig::default()
                },
            )
            .unwrap(),
        );
        let m = metrics_of(
            &plan,
            &nominal,
            &paper::controller_config(controller, true, Some(k_gamma)),
            &PlantConfig::default(),
        );
        (m, plan.t_nom())
    };
    let c3 = |margin: f64| exact_run(Nullspace::JointPath, 12.0, margin);
    let (without, t0) = c3(0.0);
    assert!(
        without.infeasible_ticks > 0 && without.rmse_pos_mm > 5.0,
        "no margin: {without:?}"
    );
    let (with, t3) = c3(0.03);
    assert!(with.completed);
    assert_eq!(with.torque_violation_ticks, 0, "{with:?}");
    assert!(with.rmse_pos_mm <= 1.0, "RMSE {} mm", with.rmse_pos_mm);
    // A 3 % torque margin costs about 1.5 % of T_nom (T scales as 1/√τ on a torque-limited profile).
    let ratio = t3 / t0;
    assert!(ratio > 1.005 && ratio < 1.03, "T_nom ratio {ratio}");
    // Controller 2 (paper's k_gamma 750): its nullspace drifts off the IK joint path the profile was planned
    // on, and it needs a larger margin.
    let (c2_without, _) = exact_run(Nullspace::Damping, 750.0, 0.0);
    assert!(
        c2_without.infeasible_ticks > 0,
        "C2, no margin: {c2_without:?}"
    );
    let (c2_with, _) = exact_run(Nullspace::Damping, 750.0, 0.1);
    assert_eq!(c2_with.torque_violation_ticks, 0, "C2, 10 %: {c2_with:?}");
    assert!(
        c2_with.rmse_pos_mm <= 1.0,
        "C2, 10 %: RMSE {} mm",
        c2_with.rmse_pos_mm
    );
}
