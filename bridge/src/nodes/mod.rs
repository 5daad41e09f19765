//! The bridge's nodes: each parses its options, opens a session, declares, loops, closes.
//!
//! - [`plant`]: the simulated Panda (or the shape of a robot gateway);
//! - [`controller`]: the TS-PVC controller (or any FMU) on the state it receives;
//! - [`record`]: everything under `tspvc/<robot>/` into an MCAP file;

pub mod controller;
pub mod plant;
pub mod record;
