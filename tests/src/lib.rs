//! Cross-crate test support of tspvc.
//!
//! - [`host`]: the FMI 2.0 Co-Simulation importer `tspvc-fmi-host` (on `libloading`, with the C logger of
//!   `fmi-host/src/logger_shim.c`) that unpacks an `.fmu`, resolves
//!   all 34 functions and drives instances, wrapped with panicking look-ups for the tests;
//! - [`reference`]: the in-process closed loop the FMU co-simulation must reproduce (the study's Controller 3
//!   + PVC run of scenario 1), and helpers that step the FMUs against each other and the libraries;
//! - [`paths`]: where the repository, the target folder and the built FMUs are.

#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

pub mod host;
pub mod paths;
pub mod reference;
