//! The zenoh bridge of TS-PVC: the simulated plant, the controller and an MCAP recorder as network nodes
//! that speak ROS 2 CDR messages over zenoh (README, section "The zenoh bridge").
//!
//! - [`cdr`], [`msgs`]: the CDR encoding and the ROS 2 messages (plain structs, no zenoh);
//! - [`protocol`]: the key expressions, encodings and QoS of one robot; [`session`]: opening a session;
//! - [`plant_node`], [`controller_node`], [`record_node`]: one loop per node; [`bench`]: the benchmark;
//! - [`approach`]: the joint-space move to the planned start against a plant that refuses reset;
//! - [`fmu_host`]: a minimal FMI 2.0 Co-Simulation importer (libloading; also the host of the FMU tests in
//!   `tests/`), and [`fmu_law`]: an FMU as the controller node's control law (`controller --fmu FILE`);
//!
//! The bridge moves messages; the control laws are `tspvc::controller::Controller` (or an FMU) and [`approach`].

pub mod approach;
pub mod bench;
pub mod cdr;
pub mod controller_node;
pub mod fmu_host;
pub mod fmu_law;
pub mod msgs;
pub mod plant_node;
pub mod protocol;
pub mod record_node;
pub mod session;
pub mod util;
