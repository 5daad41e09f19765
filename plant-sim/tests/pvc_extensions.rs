//! Our two additions to the paper's PVC, each against the behaviour without it on the study's scenario 1
//! (controller model lengths × 1.05, Controller 3 + PVC): the look-ahead on the s̈ bounds, and the end rule's
//! floor at a fraction of the reference speed.

use std::sync::{Arc, OnceLock};
use tspvc_controller::config::{ControllerConfig, Nullspace};
use tspvc_controller::model::Model;
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::{run, RunLimits, RunMetrics};

fn plan() -> Arc<Plan> {
    static P: OnceLock<Arc<Plan>> = OnceLock::new();
    P.get_or_init(|| Arc::new(paper::plan(&Model::panda(), PlanConfig::default()).unwrap()))
        .clone()
}

fn c3(k_gamma: f64, edit: impl Fn(&mut ControllerConfig)) -> RunMetrics {
    let mut cfg = paper::controller_config(Nullspace::JointPath, true, Some(k_gamma));
    edit(&mut cfg);
    let m = run(
        &plan(),
        &Model::panda(),
        &cfg,
        &PlantConfig::default(),
        &RunLimits::default(),
        false,
    )
    .unwrap()
    .metrics;
    assert!(m.completed);
    m
}

#[test]
fn the_look_ahead_removes_the_infeasible_ticks_the_papers_pvc_meets_near_s_0_87() {
    // The paper's PVC (bounds of the current tick only) rides s̈_max into a dip of the true robot's MVC for
    // every k_gamma; the look-ahead brakes before it.
    for k in [12.0, 3000.0] {
        let without = c3(k, |c| c.lookahead_ticks = 0);
        assert!(
            without.infeasible_ticks > 0 && without.torque_violation_ticks > 0,
            "k_gamma {k}: the paper's PVC has no infeasible tick here any more: {without:?}"
        );
        let with = c3(k, |_| {});
        assert_eq!(with.infeasible_ticks, 0, "k_gamma {k}: {with:?}");
        assert_eq!(with.torque_violation_ticks, 0, "k_gamma {k}: {with:?}");
        // The price is a few percent of traversal time at most.
        assert!(
            with.dp - without.dp < 0.03,
            "k_gamma {k}: dP {} with, {} without",
            with.dp,
            without.dp
        );
    }
}

#[test]
fn the_end_rule_keeps_a_lagging_state_from_stopping_short_of_s_1() {
    // With k_gamma = 0, γ stays 1 and the state, slowed by the bounds, lags the reference to the end; under
    // (22) it comes to rest just short of s = 1, where ṡ_r → 0, and only the creep speed finishes the path.
    let creep_only = c3(0.0, |c| c.end_speed_fraction = 0.0);
    let floor = c3(0.0, |_| {});
    assert!(creep_only.dp > 0.15, "creep only: dP {}", creep_only.dp);
    assert!(floor.dp < 0.08, "with the floor: dP {}", floor.dp);
    assert_eq!(floor.torque_violation_ticks, 0, "{floor:?}");
}
