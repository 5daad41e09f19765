//! MCAP recording of TS-PVC runs (the study, `tspvc run`, the bridge's recorder and controller nodes).
//!
//! Two layers:
//!
//! * [`McapRecorder`]: a generic MCAP file writer. Channels are registered with any schema and message
//!   encoding (`jsonschema` + `json` for Foxglove, `ros2msg` + `cdr` for ROS 2 data, or schemaless), and
//!   messages are written as raw bytes with their log and publish times in nanoseconds. A zenoh bridge can
//!   register its own channels on it and write the payloads it receives unchanged.
//! * [`TickChannels`] / [`TickRecorder`]: the project's channels (see the table below), their JSON Schemas,
//!   and [`TickRecorder::write_tick`], which turns one [`TickRecord`] into seven JSON messages.
//!
//! [`spawn_tick_writer`] moves a [`TickRecorder`] into its own thread fed by a channel, so that a control
//! loop only pays for a channel send; the file is finalised when the last [`TickSender`] is dropped.
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tspvc/joint_states` | `tspvc.JointState` | `timestamp`, `position[7]`, `velocity[7]`, `effort_applied[7]` |
//! | `/tspvc/effort_command` | `tspvc.EffortCommand` | `timestamp`, `effort[7]` (commanded, unclipped) |
//! | `/tspvc/tcp_desired` | `foxglove.PoseInFrame` | p_d, R_d in frame `base` |
//! | `/tspvc/tcp_measured` | `foxglove.PoseInFrame` | p_e, R_e (true TCP) in frame `base` |
//! | `/tspvc/diagnostics` | `tspvc.Diagnostics` | the controller's `Diagnostics` but its flags `saturated`, `rate_clipped` and the law's torque; ±∞ as `null` |
//! | `/tf` | `foxglove.FrameTransform` | `base`→`tcp_measured` and `base`→`tcp_desired`, two per tick |
//!
//! All tick channels use schema encoding `jsonschema` and message encoding `json`. The log and publish
//! time of every message is the record's `time` in nanoseconds; the JSON `timestamp` is the same instant as
//! `{sec, nsec}`.

pub mod cdr;
pub mod diagnostics;
mod error;
pub mod foxglove;
mod mcap;
mod ticks;

pub use diagnostics::{DiagnosticsMsg, JsonTime, Stage, Xyz, Xyzw};
pub use error::RecorderError;
pub use foxglove::{frame_transform_json, pose_in_frame_json, tick_schema, time_to_ns};
pub use mcap::{ChannelId, Compression, McapRecorder, RecorderOptions, RecorderStats, Schema};
pub use ticks::{
    join_tick_writer, spawn_tick_writer, spawn_tick_writer_drawing, spawn_tick_writer_with,
    TickChannels, TickRecorder, TickSender, TickWriterHandle, TICK_QUEUE,
};

/// The schema encoding of a JSON Schema (Foxglove, MCAP registry).
pub const SCHEMA_ENCODING_JSONSCHEMA: &str = "jsonschema";
/// The message encoding of JSON messages.
pub const MESSAGE_ENCODING_JSON: &str = "json";
/// The schema encoding of a ROS 2 `.msg` definition.
pub const SCHEMA_ENCODING_ROS2MSG: &str = "ros2msg";
/// The message encoding of ROS 2 CDR messages.
pub const MESSAGE_ENCODING_CDR: &str = "cdr";

/// Joint positions, velocities and applied (saturated) efforts.
pub const TOPIC_JOINT_STATES: &str = "/tspvc/joint_states";
/// The commanded joint torques.
pub const TOPIC_EFFORT_COMMAND: &str = "/tspvc/effort_command";
/// The desired TCP pose (p_d, R_d).
pub const TOPIC_TCP_DESIRED: &str = "/tspvc/tcp_desired";
/// The true TCP pose (p_e, R_e).
pub const TOPIC_TCP_MEASURED: &str = "/tspvc/tcp_measured";
/// The controller's diagnostics.
pub const TOPIC_DIAGNOSTICS: &str = "/tspvc/diagnostics";
/// Frame transforms for Foxglove's 3D panel.
pub const TOPIC_TF: &str = "/tf";
/// The robot's URDF (`std_msgs/msg/String`, CDR), as ROS 2's robot_state_publisher publishes it.
pub const TOPIC_ROBOT_DESCRIPTION: &str = "/robot_description";
/// Events of a run (the load identification, a safety stop), as Foxglove log messages; only in files that
/// have one.
pub const TOPIC_EVENTS: &str = "/tspvc/events";

/// The frame of all poses and the parent of both TCP frames.
pub const FRAME_BASE: &str = "base";
/// The child frame of the measured TCP transform.
pub const FRAME_TCP_MEASURED: &str = "tcp_measured";
/// The child frame of the desired TCP transform.
pub const FRAME_TCP_DESIRED: &str = "tcp_desired";

/// The schema names of the tick channels.
pub const SCHEMA_JOINT_STATE: &str = "tspvc.JointState";
pub const SCHEMA_EFFORT_COMMAND: &str = "tspvc.EffortCommand";
pub const SCHEMA_POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
pub const SCHEMA_DIAGNOSTICS: &str = "tspvc.Diagnostics";
pub const SCHEMA_FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
pub const SCHEMA_LOG: &str = "foxglove.Log";
