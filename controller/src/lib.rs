//! TS-PVC: task-space path-velocity control for torque-limited redundant manipulators.
//!
//! - [`model`]: the rigid-body model (kinematics and dynamics) described by data;
//! - [`path`]: desired pose paths H_d(s) and their task frames;
//! - [`spline`]: cubic joint-path splines q̂_d(s);
//! - [`ik`]: Levenberg–Marquardt inverse kinematics along a path;
//! - [`topp`]: time-optimal path parameterization (TOPP-RA with exact two-variable LPs);
//! - [`plan`]: the offline plan (IK joint path + TOPP profile) on the controller's model;
//! - [`controller`]: the TS-PVC controller tick; [`config`]: its configuration;
//! - [`lookahead`]: the predicted controllable set that caps s̈ ahead of an MVC dip (ours, beyond the paper).

// NaN-aware comparisons such as `!(x > 0.0)` are deliberate: they treat NaN as failing the test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod config;
pub mod controller;
pub mod ik;
pub mod lookahead;
pub mod model;
pub mod path;
pub mod plan;
pub mod spline;
pub mod topp;
