//! The simulated Panda plant, closed-loop runs and the paper's study, and the `tspvc` command-line tool.

pub mod artifacts;
pub mod cli;
pub mod paper;
pub mod parallel;
pub mod plant;
pub mod plots;
pub mod recorder;
pub mod report;
pub mod run;
pub mod study;
pub mod tune;
