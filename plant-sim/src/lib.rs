//! The simulated plant and closed-loop runs of TS-PVC.
//!
//! - [`plant`]: the true Panda (nominal model × perturbation), RK4 forward dynamics with the torque held,
//!   actuator saturation, optional Gaz et al. friction, joint-limit monitoring;
//! - [`run`]: one closed-loop run of a controller against the plant, and the metrics of the paper's tables;
//! - [`tune`]: the paper's tuning of k_γ (the smallest value without torque violations);
//! - [`parallel`]: a small work-sharing parallel map used by the tuning and the study.
//!
//! Depends on the controller library and nalgebra only (plus serde and thiserror, which the library uses).

pub mod parallel;
pub mod plant;
pub mod run;
pub mod tune;
