//! The `tspvc` application: the command-line tool ([`cli`]), the paper's simulation study ([`study`]), its
//! report ([`report`]), plots ([`plots`]) and files ([`artifacts`]). Nothing depends on this crate.

pub mod artifacts;
pub mod cli;
pub mod experiment;
pub mod job;
pub mod plots;
pub mod report;
pub mod robustness;
pub mod study;
pub mod timing;
