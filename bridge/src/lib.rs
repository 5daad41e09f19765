//! The zenoh bridge of TS-PVC: the simulated plant, the controller and an MCAP recorder as network nodes
//! that speak ROS 2 CDR messages over zenoh (`docs/bridge.md`). The bridge moves messages; the control laws
//! are the library's (`tspvc_controller::controller::Controller`, the approach move) or an FMU's.
//!
//! - [`cdr`], [`msgs`]: the CDR encoding and the ROS 2 messages (plain structs, no zenoh), with
//!   allocation-free codecs for the nodes' hot path;
//! - [`protocol`]: the key expressions, encodings and QoS of one robot; [`session`]: opening a session
//!   (TLS and access control under `--tls`); [`certs`]: the test certificates it uses;
//! - [`nodes`]: the plant, controller and recorder nodes; [`rt`]: the real-time thread and its lock-free
//!   hand-offs; [`bench`]: the benchmark;
//! - [`error`]: why a node could not run, with its exit code.

#![deny(unsafe_op_in_unsafe_fn)]

pub mod bench;
/// Test certificates for `--tls`.
pub mod certs;
/// CDR lives in the recorder (the MCAP files carry ROS 2 messages too); re-exported for the nodes.
pub use tspvc_record::cdr;
pub mod error;
pub mod msgs;
pub mod nodes;
pub mod protocol;
pub mod rt;
pub mod session;
pub mod util;
