//! TS-PVC: task-space path-velocity control for torque-limited redundant manipulators (the pure library:
//! maths on values, no threads, no clocks; file reading only in [`files`]).
//!
//! - [`model`]: the rigid-body model (kinematics and dynamics) described by data;
//! - [`path`]: desired pose paths H_d(s) and their task frames; [`geometry`]: rotations as quaternions;
//! - [`spline`]: cubic joint-path splines q̂_d(s); [`ik`]: Levenberg–Marquardt inverse kinematics along a path;
//! - [`topp`]: time-optimal path parameterization (TOPP-RA with exact two-variable LPs);
//! - [`plan`]: the offline plan (IK joint path + TOPP profile) on the controller's model;
//! - [`controller`]: the TS-PVC controller tick; [`config`]: its configuration; [`law`]: a control law as
//!   nodes and hosts run it;
//! - [`identify`]: the end-effector load from the torque residual at rest (ours);
//! - [`lookahead`]: the predicted controllable set that caps s̈ ahead of an MVC dip (ours, beyond the paper);
//! - [`approach`]: the joint-space move to the planned start against a plant that does not reset;
//! - [`setup`]: one description of what to run (model, path, plan, controller, plant, run) with one override
//!   layer; [`options`]: the options the tools share (joint vectors, loads); [`files`]: reading model,
//!   payload, path and setup files;
//! - [`paper`]: the paper's study as data (scenarios, gains, k_γ, the circle, the published tables);
//! - [`testing`]: a counting allocator and deterministic inputs for tests of control loops.
//!
//! The equations and the one-tick algorithm the code follows: `docs/equations.md`.

// NaN-aware comparisons such as `!(x > 0.0)` are deliberate: they treat NaN as failing the test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod approach;
pub mod config;
pub mod controller;
pub mod files;
pub mod geometry;
pub mod identify;
pub mod ik;
pub mod law;
pub mod lookahead;
pub mod model;
pub mod options;
pub mod paper;
pub mod path;
pub mod plan;
pub mod setup;
pub mod spline;
pub mod testing;
pub mod topp;
