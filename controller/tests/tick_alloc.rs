//! The controller tick allocates nothing (the counting allocator counts this thread's allocations).

use std::sync::Arc;
use tspvc_controller::config::*;
use tspvc_controller::controller::*;
use tspvc_controller::model::*;
use tspvc_controller::paper;
use tspvc_controller::plan::PlanConfig;
use tspvc_controller::testing::{allocations, measure, state_near, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn the_tick_does_not_allocate() {
    let plan = Arc::new(paper::plan(&Model::panda(), PlanConfig::default()).unwrap());
    let truth = Model::panda();
    for controller in Nullspace::ALL {
        for policy in [
            InfeasiblePolicy::PreferLower,
            InfeasiblePolicy::PreferUpper,
            InfeasiblePolicy::LeastViolation,
        ] {
            // The paper's law with this policy, the robust one (observer, ceiling) beside it, and the
            // robust one with the robot's limits (rate and velocity bounds, the velocity filter).
            for (mode, limits) in [
                (PvcMode::Paper, false),
                (PvcMode::Robust, false),
                (PvcMode::Robust, true),
            ] {
                let cfg = ControllerConfig {
                    controller,
                    infeasible_policy: policy,
                    pvc_mode: mode,
                    settle_max_time: 0.01,
                    torque_rate_bounds: limits,
                    velocity_bounds: limits,
                    velocity_filter_hz: if limits { 100.0 } else { 0.0 },
                    ..ControllerConfig::default()
                };
                let mut ctrl = Controller::new(plan.clone(), cfg).unwrap();
                let ms: Vec<Measurement> = (0..200)
                    .map(|k| {
                        let (q, dq) = state_near(&plan, k as f64 / 200.0, k);
                        measure(&truth, &q, &dq)
                    })
                    .collect();
                let (n, sink) = allocations(|| ms.iter().map(|m| ctrl.step(m).tau[0]).sum::<f64>());
                assert!(sink.is_finite());
                assert_eq!(
                    n, 0,
                    "{controller} {policy:?} {mode:?} (robot limits {limits}): the tick allocated"
                );
            }
        }
    }
}
