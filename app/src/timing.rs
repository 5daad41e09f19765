//! Wall-clock times of the planning stages: the library reports when each stage is done
//! ([`tspvc_controller::plan::PlanStage`]), the application takes the clock.

use serde::Serialize;
use std::time::Instant;
use tspvc_controller::plan::PlanStage;

/// Wall-clock times of the planning stages (s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PlanTimings {
    pub ik: f64,
    pub coefficients: f64,
    pub topp: f64,
}

/// Runs `plan` (a call of `Plan::new_observed` or `Setup::plan_observed` with the stage observer it is
/// given) and times its stages.
pub fn timed_plan<T>(plan: impl FnOnce(&mut dyn FnMut(PlanStage)) -> T) -> (T, PlanTimings) {
    let mut t = PlanTimings::default();
    let mut last = Instant::now();
    let out = plan(&mut |stage| {
        let now = Instant::now();
        let dt = (now - last).as_secs_f64();
        last = now;
        match stage {
            PlanStage::JointPath => t.ik = dt,
            PlanStage::Coefficients => t.coefficients = dt,
            PlanStage::Topp => t.topp = dt,
        }
    });
    (out, t)
}
