//! The key expressions of one robot and the zenoh side of the protocol (encodings, QoS, the reset query).
//! docs/bridge.md is the reference a robot gateway implements.

use zenoh::bytes::Encoding;

/// Key expressions under `tspvc/<robot>/`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    pub robot: String,
    /// `tspvc/<robot>/**`, everything of the robot (what the recorder subscribes to).
    pub all: String,
    /// `sensor_msgs/msg/JointState` CDR: q (rad), q̇ (rad/s), applied torque (N m). Plant → controller.
    pub joint_states: String,
    /// `geometry_msgs/msg/PoseStamped` CDR: the measured TCP in frame `base` (m, unit quaternion).
    pub tcp_pose: String,
    /// `geometry_msgs/msg/TwistStamped` CDR: the measured TCP twist in frame `base` (m/s, rad/s).
    pub tcp_twist: String,
    /// `sensor_msgs/msg/JointState` CDR, torques (N m) in `effort`, stamped with the state it answers.
    pub effort_command: String,
    /// JSON diagnostics of each controller tick.
    pub diagnostics: String,
    /// Queryable of simulators: reset to the JointState in the query payload.
    pub reset: String,
    /// JSON status of the plant node (counters, safe command).
    pub status_plant: String,
    /// JSON status of the controller node (stage, stale state).
    pub status_controller: String,
}

/// The first segment of every key.
pub const PREFIX: &str = "tspvc";

/// A robot name that is not one key-expression chunk.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--robot: \"{0}\" is not a valid name (one key-expression chunk: no '/', '*', '$', '?', '#' or spaces)")]
pub struct BadRobotName(pub String);

/// A robot name must be one non-empty key-expression chunk.
pub fn check_robot_name(name: &str) -> Result<(), BadRobotName> {
    if name.is_empty()
        || name
            .chars()
            .any(|c| matches!(c, '/' | '*' | '$' | '?' | '#' | ' ') || c.is_control())
    {
        return Err(BadRobotName(name.to_owned()));
    }
    Ok(())
}

impl Keys {
    pub fn new(robot: &str) -> Keys {
        let k = |s: &str| format!("{PREFIX}/{robot}/{s}");
        Keys {
            robot: robot.to_owned(),
            all: k("**"),
            joint_states: k("joint_states"),
            tcp_pose: k("tcp_pose"),
            tcp_twist: k("tcp_twist"),
            effort_command: k("effort_command"),
            diagnostics: k("diagnostics"),
            reset: k("reset"),
            status_plant: k("status/plant"),
            status_controller: k("status/controller"),
        }
    }
}

/// `application/cdr;<ROS 2 type>`.
pub fn cdr_encoding(type_name: &str) -> Encoding {
    Encoding::APPLICATION_CDR.with_schema(type_name.to_owned())
}

/// `application/json`.
pub fn json_encoding() -> Encoding {
    Encoding::APPLICATION_JSON
}

/// The frame of the TCP pose and twist.
pub const FRAME_BASE: &str = "base";
