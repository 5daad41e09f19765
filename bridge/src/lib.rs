//! The zenoh bridge of TS-PVC: the simulated plant, the controller and an MCAP recorder as network nodes
//! that speak ROS 2 CDR messages over zenoh (README, section "The zenoh bridge").
//!
//! - [`cdr`], [`msgs`]: the CDR encoding and the ROS 2 messages (plain structs, no zenoh);
//! - [`protocol`]: the key expressions, encodings and QoS of one robot; [`session`]: opening a session;
//! - [`plant_node`], [`controller_node`], [`record_node`]: one loop per node; [`bench`]: the benchmark;
//! - [`approach`]: the joint-space move to the planned start against a plant that refuses reset;
//!
//! The bridge moves messages; the control laws are `tspvc::controller::Controller` and [`approach`].

pub mod approach;
pub mod bench;
pub mod cdr;
pub mod controller_node;
pub mod msgs;
pub mod plant_node;
pub mod protocol;
pub mod record_node;
pub mod session;
pub mod util;
