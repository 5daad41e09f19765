//! The simulated Panda plant and the `tspvc` command-line tool.

pub mod cli;
