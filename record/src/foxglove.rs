//! The JSON messages of the recordings: Foxglove's `PoseInFrame` and `FrameTransform`, the tick channels'
//! joint messages, and their JSON Schemas (draft 2020-12, self-contained).

use crate::diagnostics::{JsonTime, Xyz, Xyzw};
use crate::*;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use serde_json::{json, Value};
use tspvc_controller::geometry::xyzw;

#[derive(Serialize)]
pub(crate) struct Pose {
    pub(crate) position: Xyz,
    pub(crate) orientation: Xyzw,
}

#[derive(Serialize)]
pub(crate) struct JointStateMsg<'a> {
    pub(crate) timestamp: JsonTime,
    pub(crate) position: &'a [f64],
    pub(crate) velocity: &'a [f64],
    pub(crate) effort_applied: &'a [f64],
}

#[derive(Serialize)]
pub(crate) struct EffortMsg<'a> {
    pub(crate) timestamp: JsonTime,
    pub(crate) effort: &'a [f64],
}

#[derive(Serialize)]
pub(crate) struct PoseInFrameMsg<'a> {
    pub(crate) timestamp: JsonTime,
    pub(crate) frame_id: &'a str,
    pub(crate) pose: Pose,
}

#[derive(Serialize)]
pub(crate) struct FrameTransformMsg<'a> {
    pub(crate) timestamp: JsonTime,
    pub(crate) parent_frame_id: &'a str,
    pub(crate) child_frame_id: &'a str,
    pub(crate) translation: Xyz,
    pub(crate) rotation: Xyzw,
}

/// Foxglove's `Log` message (level 1 debug, 2 info, 3 warning, 4 error, 5 fatal).
#[derive(Serialize)]
pub(crate) struct LogMsg<'a> {
    pub(crate) timestamp: JsonTime,
    pub(crate) level: u8,
    pub(crate) message: &'a str,
    pub(crate) name: &'a str,
    pub(crate) file: &'a str,
    pub(crate) line: u32,
}

/// Seconds to MCAP nanoseconds (negative and non-finite times map to 0).
pub fn time_to_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

pub(crate) fn stamp(ns: u64) -> JsonTime {
    JsonTime::from_ns(ns.min(i64::MAX as u64) as i64)
}

pub(crate) fn xyz(v: &Vector3<f64>) -> Xyz {
    Xyz::from(v)
}

/// The unit quaternion of a rotation matrix, with w ≥ 0.
pub(crate) fn quat(r: &Matrix3<f64>) -> Xyzw {
    Xyzw::from(xyzw(r))
}

/// A serialised JSON message.
pub type Json = Result<Vec<u8>, serde_json::Error>;

impl<'a> PoseInFrameMsg<'a> {
    /// The pose (p, q) in `frame_id` at `ns`.
    pub(crate) fn new(ns: u64, frame_id: &'a str, p: &Vector3<f64>, q: Xyzw) -> Self {
        let pose = Pose {
            position: xyz(p),
            orientation: q,
        };
        PoseInFrameMsg {
            timestamp: stamp(ns),
            frame_id,
            pose,
        }
    }
}

impl<'a> FrameTransformMsg<'a> {
    /// The transform parent → child (translation p, rotation q) at `ns`.
    pub(crate) fn new(ns: u64, parent: &'a str, child: &'a str, p: &Vector3<f64>, q: Xyzw) -> Self {
        FrameTransformMsg {
            timestamp: stamp(ns),
            parent_frame_id: parent,
            child_frame_id: child,
            translation: xyz(p),
            rotation: q,
        }
    }
}

/// A `foxglove.PoseInFrame` JSON message (schema [`tick_schema`]`(SCHEMA_POSE_IN_FRAME)`) at `ns`, for
/// recorders of other sources (the zenoh bridge) that hold a position and a unit quaternion `[x, y, z, w]`.
pub fn pose_in_frame_json(ns: u64, frame: &str, p: &Vector3<f64>, q: [f64; 4]) -> Json {
    serde_json::to_vec(&PoseInFrameMsg::new(ns, frame, p, Xyzw::from(q)))
}

/// A `foxglove.FrameTransform` JSON message (schema [`tick_schema`]`(SCHEMA_FRAME_TRANSFORM)`) at `ns`;
/// `q` is a unit quaternion `[x, y, z, w]`.
pub fn frame_transform_json(
    ns: u64,
    parent: &str,
    child: &str,
    p: &Vector3<f64>,
    q: [f64; 4],
) -> Json {
    serde_json::to_vec(&FrameTransformMsg::new(ns, parent, child, p, Xyzw::from(q)))
}

const JSON_SCHEMA_DIALECT: &str = "https://json-schema.org/draft/2020-12/schema";

fn time_schema() -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": "Simulated time since the start of the run",
        "properties": {
            "sec": {"type": "integer", "minimum": 0, "description": "Whole seconds"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999,
                     "description": "Nanoseconds within the second"}
        },
        "required": ["sec", "nsec"]
    })
}

fn joints_schema(description: &str) -> Value {
    json!({
        "type": "array",
        "description": description,
        "items": {"type": "number"},
        "minItems": 7,
        "maxItems": 7
    })
}

/// An object of number fields `names` (all required).
fn numbers_schema(description: &str, names: &[&str]) -> Value {
    let properties: serde_json::Map<String, Value> = names
        .iter()
        .map(|n| (n.to_string(), json!({"type": "number"})))
        .collect();
    json!({
        "type": "object",
        "description": description,
        "properties": properties,
        "required": names
    })
}

fn vector3_schema(description: &str) -> Value {
    numbers_schema(description, &["x", "y", "z"])
}

fn quaternion_schema(description: &str) -> Value {
    numbers_schema(description, &["x", "y", "z", "w"])
}

fn object_schema(title: &str, description: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "$schema": JSON_SCHEMA_DIALECT,
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required
    })
}

fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

fn nullable_number(description: &str) -> Value {
    json!({"type": ["number", "null"], "description": description})
}

/// The JSON Schema of `schema_name` (one of the `SCHEMA_*` constants), or `None`.
pub fn tick_schema(schema_name: &str) -> Option<Value> {
    let v = match schema_name {
        SCHEMA_JOINT_STATE => object_schema(
            SCHEMA_JOINT_STATE,
            "Joint state of the 7-joint arm",
            json!({
                "timestamp": time_schema(),
                "position": joints_schema("Joint positions q (rad)"),
                "velocity": joints_schema("Joint velocities dq (rad/s)"),
                "effort_applied": joints_schema("Applied (saturated) joint torques (N m)")
            }),
        ),
        SCHEMA_EFFORT_COMMAND => object_schema(
            SCHEMA_EFFORT_COMMAND,
            "Commanded joint torques, before actuator saturation",
            json!({
                "timestamp": time_schema(),
                "effort": joints_schema("Commanded joint torques (N m)")
            }),
        ),
        SCHEMA_POSE_IN_FRAME => object_schema(
            SCHEMA_POSE_IN_FRAME,
            "A timestamped pose in a named coordinate frame",
            json!({
                "timestamp": time_schema(),
                "frame_id": {"type": "string", "description": "Frame of reference for the pose"},
                "pose": {
                    "type": "object",
                    "description": "Pose in the frame",
                    "properties": {
                        "position": vector3_schema("Position (m)"),
                        "orientation": quaternion_schema("Orientation as a unit quaternion")
                    },
                    "required": ["position", "orientation"]
                }
            }),
        ),
        SCHEMA_FRAME_TRANSFORM => object_schema(
            SCHEMA_FRAME_TRANSFORM,
            "A transform between two reference frames",
            json!({
                "timestamp": time_schema(),
                "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
                "child_frame_id": {"type": "string", "description": "Name of the child frame"},
                "translation": vector3_schema("Child frame origin in the parent frame (m)"),
                "rotation": quaternion_schema("Child frame orientation in the parent frame")
            }),
        ),
        SCHEMA_DIAGNOSTICS => object_schema(
            SCHEMA_DIAGNOSTICS,
            "TS-PVC controller diagnostics of one tick",
            json!({
                "timestamp": time_schema(),
                "stage": {"type": "string", "enum": ["approach", "path"],
                          "description": "approach: the joint-space move to the path start; path: on the path"},
                "status": {"type": "string", "description": "ok, or why the tick failed"},
                "t": number("Time on the path clock (s), 0 while settling"),
                "s": number("Path parameter"),
                "s_dot": number("Path velocity (1/s)"),
                "s_ddot": number("Path acceleration (1/s^2)"),
                "gamma": number("PVC scaling factor"),
                "s_ddot_min": nullable_number("Lower bound of the path acceleration (1/s^2); null when unbounded"),
                "s_ddot_max": nullable_number("Upper bound of the path acceleration (1/s^2); null when unbounded"),
                "s_ddot_cap": nullable_number("Cap on the path acceleration from the PVC look-ahead (1/s^2); null when none"),
                "feasible": {"type": "boolean", "description": "s_ddot_min <= s_ddot_max"},
                "phase": {"type": "string", "enum": ["settling", "path", "done"],
                          "description": "Phase of the run"},
                "s_dot_r": number("Nominal path velocity (1/s)"),
                "s_ddot_r": number("Nominal path acceleration (1/s^2)"),
                "p_d": vector3_schema("Desired TCP position (m)"),
                "q_d": quaternion_schema("Desired TCP orientation R_d(s), unit quaternion with w >= 0"),
                "position_error": number("Position error norm (m)"),
                "angle_error": number("Orientation error angle (rad)"),
                "torque_excess": number("Largest amount by which a commanded torque leaves its limit (N m)")
            }),
        ),
        SCHEMA_LOG => object_schema(
            SCHEMA_LOG,
            "A log message",
            json!({
                "timestamp": time_schema(),
                "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5],
                          "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
                "message": {"type": "string", "description": "The event"},
                "name": {"type": "string", "description": "What logged it"},
                "file": {"type": "string", "description": "Source file, empty"},
                "line": {"type": "integer", "minimum": 0, "description": "Source line, 0"}
            }),
        ),
        _ => return None,
    };
    Some(v)
}

#[cfg(test)]
mod foxglove_json_tests {
    use super::*;

    #[test]
    fn pose_and_transform_messages_have_the_schema_fields() {
        let p = Vector3::new(0.5, -0.25, 0.125);
        let q = [0.0, 1.0, 0.0, 0.0];
        let v: Value =
            serde_json::from_slice(&pose_in_frame_json(1_500_000_000, FRAME_BASE, &p, q).unwrap())
                .unwrap();
        assert_eq!(v["timestamp"], json!({"sec": 1, "nsec": 500_000_000}));
        assert_eq!(v["frame_id"], FRAME_BASE);
        assert_eq!(v["pose"]["position"]["y"], -0.25);
        assert_eq!(v["pose"]["orientation"]["y"], 1.0);
        let t: Value = serde_json::from_slice(
            &frame_transform_json(7, FRAME_BASE, FRAME_TCP_MEASURED, &p, q).unwrap(),
        )
        .unwrap();
        assert_eq!(t["child_frame_id"], FRAME_TCP_MEASURED);
        assert_eq!(t["translation"]["x"], 0.5);
        assert_eq!(t["rotation"]["w"], 0.0);
        for (msg, schema) in [(&v, SCHEMA_POSE_IN_FRAME), (&t, SCHEMA_FRAME_TRANSFORM)] {
            let s = tick_schema(schema).unwrap();
            for k in s["required"].as_array().unwrap() {
                assert!(msg.get(k.as_str().unwrap()).is_some(), "{schema}: {k}");
            }
        }
    }
}
