//! The paper's tuning of k_γ (§VI): the smallest k_γ in [0, 3000] for which no commanded torque leaves its
//! limits, for a given controller and scenario.
//!
//! A grid of candidate values (0, 1, 2, … 3000, including the paper's 12, 750, 2200 and 3000) is evaluated in
//! parallel; the first passing value is then refined by bisection against the largest failing value below
//! it. A run stops at its first violation, so failing candidates are cheap.

use crate::parallel::parallel_map;
use crate::plant::PlantConfig;
use crate::run::{run, RunError, RunLimits};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use tspvc_controller::config::ControllerConfig;
use tspvc_controller::model::Model;
use tspvc_controller::plan::Plan;

/// The candidate grid on [0, 3000].
pub const K_GAMMA_GRID: [f64; 37] = [
    0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0,
    80.0, 100.0, 120.0, 150.0, 200.0, 250.0, 300.0, 400.0, 500.0, 600.0, 750.0, 1000.0, 1250.0,
    1500.0, 1750.0, 2000.0, 2200.0, 2500.0, 2750.0, 3000.0,
];

/// Bisection steps between the last failing and the first passing grid value.
pub const REFINE_STEPS: usize = 6;

/// One evaluated candidate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub k_gamma: f64,
    /// Commanded-torque violation ticks (the run stops at the first one, so 0 or 1).
    pub violations: u64,
    pub completed: bool,
}

/// The outcome of a tuning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuneResult {
    /// The smallest k_γ without violations, None when every candidate up to 3000 violates.
    pub k_gamma: Option<f64>,
    pub candidates: Vec<Candidate>,
}

fn passes(c: &Candidate) -> bool {
    c.violations == 0 && c.completed
}

/// Tunes k_γ of `ctrl` (PVC on) on `plan` against `plant`, with `threads` workers.
pub fn tune(
    plan: &Arc<Plan>,
    nominal: &Model,
    ctrl: &ControllerConfig,
    plant: &PlantConfig,
    threads: usize,
) -> Result<TuneResult, RunError> {
    let limits = RunLimits {
        stop_on_violation: true,
        tail_ticks: 0,
        ..RunLimits::default()
    };
    // One candidate: a run with PVC on and k_γ = k that stops at its first violation.
    let evaluate = |k: f64| -> Result<Candidate, RunError> {
        let cfg = ControllerConfig {
            pvc: true,
            k_gamma: Some(k),
            ..ctrl.clone()
        };
        let r = run(plan, nominal, &cfg, plant, &limits, false)?;
        Ok(Candidate {
            k_gamma: k,
            violations: r.metrics.torque_violation_ticks,
            completed: r.metrics.completed,
        })
    };
    let grid: Vec<f64> = K_GAMMA_GRID.to_vec();
    let evaluated = parallel_map(&grid, threads, |&k| evaluate(k));
    let mut candidates = Vec::with_capacity(grid.len() + REFINE_STEPS);
    for c in evaluated {
        candidates.push(c?);
    }
    let Some(first) = candidates.iter().position(passes) else {
        return Ok(TuneResult {
            k_gamma: None,
            candidates,
        });
    };
    let mut hi = candidates[first].k_gamma;
    if first > 0 {
        let mut lo = candidates[first - 1].k_gamma;
        for _ in 0..REFINE_STEPS {
            let mid = 0.5 * (lo + hi);
            let c = evaluate(mid)?;
            candidates.push(c);
            if passes(&c) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
    }
    Ok(TuneResult {
        k_gamma: Some(hi),
        candidates,
    })
}
