//! MCAP recording of closed-loop runs.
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
//! | `/tspvc/diagnostics` | `tspvc.Diagnostics` | every field of the controller's `Diagnostics`; ±∞ as `null` |
//! | `/tf` | `foxglove.FrameTransform` | `base`→`tcp_measured` and `base`→`tcp_desired`, two per tick |
//!
//! All tick channels use schema encoding `jsonschema` and message encoding `json`. The log and publish
//! time of every message is the record's `time` in nanoseconds; the JSON `timestamp` is the same instant as
//! `{sec, nsec}`.

use crate::run::TickRecord;
use mcap::records::MessageHeader;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use tspvc::controller::Phase;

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

/// A recording failure. Every message names the file and what failed.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error("MCAP file {}: cannot create the file: {source}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("MCAP file {}: {action} failed: {source}", path.display())]
    Mcap {
        path: PathBuf,
        action: String,
        source: mcap::McapError,
    },
    #[error("MCAP file {}: {action} failed: {source}", path.display())]
    Io {
        path: PathBuf,
        action: String,
        source: std::io::Error,
    },
    #[error("MCAP file {}: serialising a message for {topic} failed: {source}", path.display())]
    Serialize {
        path: PathBuf,
        topic: String,
        source: serde_json::Error,
    },
    #[error("MCAP file {}: channel id {channel} was not added to this recorder", path.display())]
    UnknownChannel { path: PathBuf, channel: u16 },
    #[error("MCAP file {}: the recorder is already finished", path.display())]
    Finished { path: PathBuf },
    #[error(
        "MCAP file {}: the writer thread has stopped (join its handle for the cause)",
        path.display()
    )]
    WriterStopped { path: PathBuf },
    #[error("MCAP file {}: the writer thread panicked", path.display())]
    WriterPanicked { path: PathBuf },
}

/// A channel registered on a [`McapRecorder`] (the MCAP channel id).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(u16);

impl ChannelId {
    /// The MCAP channel id.
    pub fn get(self) -> u16 {
        self.0
    }
}

/// Chunk compression.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    /// Uncompressed chunks (cheapest per message).
    None,
    /// zstd, single-threaded (about 4× smaller files for the tick channels).
    #[default]
    Zstd,
}

/// Options of a recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecorderOptions {
    pub compression: Compression,
    /// Target uncompressed chunk size (bytes).
    pub chunk_size: u64,
    /// The MCAP header's profile (`""`, or e.g. `"ros2"` for a file of ROS 2 channels).
    pub profile: String,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            compression: Compression::Zstd,
            chunk_size: 1024 * 1024,
            profile: String::new(),
        }
    }
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RecorderStats {
    pub path: PathBuf,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    pub total_messages: u64,
    /// File size (bytes).
    pub bytes: u64,
}

impl RecorderStats {
    /// Messages written on `topic` (0 for an unknown topic).
    pub fn count(&self, topic: &str) -> u64 {
        self.messages.get(topic).copied().unwrap_or(0)
    }
}

struct ChannelState {
    topic: String,
    sequence: u32,
    count: u64,
}

/// A generic MCAP file writer. Finalise it with [`McapRecorder::finish`]; a recorder dropped without it
/// still finalises the file (summary and footer), ignoring errors.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// Indexed by channel id.
    channels: Vec<Option<ChannelState>>,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("channels", &self.channels.iter().flatten().count())
            .finish()
    }
}

impl McapRecorder {
    /// Creates (truncates) `path` with the default options (zstd chunks).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RecorderError> {
        Self::create_with(path, &RecorderOptions::default())
    }

    /// Creates (truncates) `path`.
    pub fn create_with(
        path: impl AsRef<Path>,
        options: &RecorderOptions,
    ) -> Result<Self, RecorderError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| RecorderError::Create {
            path: path.clone(),
            source,
        })?;
        let mut opts = mcap::WriteOptions::new()
            .profile(options.profile.clone())
            .library(concat!("tspvc-plant-sim ", env!("CARGO_PKG_VERSION")))
            .chunk_size(Some(options.chunk_size.max(1)));
        opts = match options.compression {
            Compression::None => opts.compression(None),
            // Single-threaded: the writer already runs off the control loop, and the machine is small.
            Compression::Zstd => opts
                .compression(Some(mcap::Compression::Zstd))
                .compression_threads(0),
        };
        let writer = opts
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                action: "writing the header".into(),
                source,
            })?;
        Ok(McapRecorder {
            path,
            writer: Some(writer),
            channels: Vec::new(),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Registers a channel with its schema. `schema_encoding` is e.g. `jsonschema` (with message encoding
    /// `json`) or `ros2msg` (with `cdr`); an empty `schema_name` and `schema_encoding` register a
    /// schemaless channel (schema id 0, e.g. self-describing JSON). Registering identical content twice
    /// returns the same channel.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        message_encoding: &str,
    ) -> Result<ChannelId, RecorderError> {
        self.add_channel_with_metadata(
            topic,
            schema_name,
            schema_encoding,
            schema_data,
            message_encoding,
            &BTreeMap::new(),
        )
    }

    /// [`McapRecorder::add_channel`] with channel metadata (e.g. ROS 2 QoS profiles).
    pub fn add_channel_with_metadata(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<ChannelId, RecorderError> {
        let path = &self.path;
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| RecorderError::Finished { path: path.clone() })?;
        let schema_id = if schema_name.is_empty() && schema_encoding.is_empty() {
            0
        } else {
            writer
                .add_schema(schema_name, schema_encoding, schema_data)
                .map_err(|source| RecorderError::Mcap {
                    path: path.clone(),
                    action: format!("adding schema {schema_name} ({schema_encoding}) for {topic}"),
                    source,
                })?
        };
        let id = writer
            .add_channel(schema_id, topic, message_encoding, metadata)
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                action: format!("adding channel {topic}"),
                source,
            })?;
        let i = usize::from(id);
        if self.channels.len() <= i {
            self.channels.resize_with(i + 1, || None);
        }
        if self.channels[i].is_none() {
            self.channels[i] = Some(ChannelState {
                topic: topic.to_owned(),
                sequence: 0,
                count: 0,
            });
        }
        Ok(ChannelId(id))
    }

    /// Writes one message on `channel`. Times are nanoseconds (the MCAP convention; for the study runs the
    /// simulated time since the start of the run).
    pub fn write(
        &mut self,
        channel: ChannelId,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecorderError> {
        let path = &self.path;
        let Some(state) = self
            .channels
            .get_mut(usize::from(channel.0))
            .and_then(Option::as_mut)
        else {
            return Err(RecorderError::UnknownChannel {
                path: path.clone(),
                channel: channel.0,
            });
        };
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| RecorderError::Finished { path: path.clone() })?;
        let header = MessageHeader {
            channel_id: channel.0,
            sequence: state.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        writer
            .write_to_known_channel(&header, data)
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                action: format!("writing a message on {}", state.topic),
                source,
            })?;
        state.sequence = state.sequence.wrapping_add(1);
        state.count += 1;
        Ok(())
    }

    /// Messages written so far on `channel`.
    pub fn message_count(&self, channel: ChannelId) -> u64 {
        self.channels
            .get(usize::from(channel.0))
            .and_then(Option::as_ref)
            .map_or(0, |c| c.count)
    }

    /// Writes the summary section and footer, flushes and closes the file.
    pub fn finish(mut self) -> Result<RecorderStats, RecorderError> {
        let path = self.path.clone();
        let mut writer = self
            .writer
            .take()
            .ok_or_else(|| RecorderError::Finished { path: path.clone() })?;
        writer.finish().map_err(|source| RecorderError::Mcap {
            path: path.clone(),
            action: "writing the summary and footer".into(),
            source,
        })?;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| RecorderError::Io {
                path: path.clone(),
                action: "flushing".into(),
                source: e.into_error(),
            })?;
        let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        let mut messages = BTreeMap::new();
        for c in self.channels.iter().flatten() {
            *messages.entry(c.topic.clone()).or_insert(0) += c.count;
        }
        Ok(RecorderStats {
            path,
            total_messages: messages.values().sum(),
            messages,
            bytes,
        })
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        if let Some(mut writer) = self.writer.take() {
            // Best effort: finalise so that the file stays readable; never panic here.
            let _ = std::panic::catch_unwind(AssertUnwindSafe(move || {
                let _ = writer.finish();
                let _ = writer.into_inner().into_inner();
            }));
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// The tick messages.

#[derive(Serialize)]
struct Time {
    sec: u64,
    nsec: u32,
}

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct Pose {
    position: Xyz,
    orientation: Quat,
}

#[derive(Serialize)]
struct JointStateMsg<'a> {
    timestamp: Time,
    position: &'a [f64],
    velocity: &'a [f64],
    effort_applied: &'a [f64],
}

#[derive(Serialize)]
struct EffortMsg<'a> {
    timestamp: Time,
    effort: &'a [f64],
}

#[derive(Serialize)]
struct PoseInFrameMsg<'a> {
    timestamp: Time,
    frame_id: &'a str,
    pose: Pose,
}

#[derive(Serialize)]
struct FrameTransformMsg<'a> {
    timestamp: Time,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: Xyz,
    rotation: Quat,
}

#[derive(Serialize)]
struct DiagnosticsMsg {
    timestamp: Time,
    t: f64,
    s: f64,
    s_dot: f64,
    s_ddot: f64,
    gamma: f64,
    s_ddot_min: Option<f64>,
    s_ddot_max: Option<f64>,
    s_ddot_cap: Option<f64>,
    feasible: bool,
    phase: Phase,
    s_dot_r: f64,
    s_ddot_r: f64,
    p_d: Xyz,
    position_error: f64,
    angle_error: f64,
    torque_excess: f64,
}

/// Seconds to MCAP nanoseconds (negative and non-finite times map to 0).
pub fn time_to_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

fn stamp(ns: u64) -> Time {
    Time {
        sec: ns / 1_000_000_000,
        nsec: (ns % 1_000_000_000) as u32,
    }
}

fn xyz(v: &Vector3<f64>) -> Xyz {
    Xyz {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// The unit quaternion of a rotation matrix, with w ≥ 0.
fn quat(r: &Matrix3<f64>) -> Quat {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    Quat {
        x: s * q.i,
        y: s * q.j,
        z: s * q.k,
        w: s * q.w,
    }
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A `foxglove.PoseInFrame` JSON message (schema [`tick_schema`]`(SCHEMA_POSE_IN_FRAME)`) at `ns`, for
/// recorders of other sources (the zenoh bridge) that hold a position and a unit quaternion `[x, y, z, w]`.
pub fn pose_in_frame_json(
    ns: u64,
    frame_id: &str,
    position: &Vector3<f64>,
    orientation: [f64; 4],
) -> Result<Vec<u8>, serde_json::Error> {
    serde_json::to_vec(&PoseInFrameMsg {
        timestamp: stamp(ns),
        frame_id,
        pose: Pose {
            position: xyz(position),
            orientation: quat_xyzw(orientation),
        },
    })
}

/// A `foxglove.FrameTransform` JSON message (schema [`tick_schema`]`(SCHEMA_FRAME_TRANSFORM)`) at `ns`;
/// `rotation` is a unit quaternion `[x, y, z, w]`.
pub fn frame_transform_json(
    ns: u64,
    parent_frame_id: &str,
    child_frame_id: &str,
    translation: &Vector3<f64>,
    rotation: [f64; 4],
) -> Result<Vec<u8>, serde_json::Error> {
    serde_json::to_vec(&FrameTransformMsg {
        timestamp: stamp(ns),
        parent_frame_id,
        child_frame_id,
        translation: xyz(translation),
        rotation: quat_xyzw(rotation),
    })
}

fn quat_xyzw(q: [f64; 4]) -> Quat {
    Quat {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}

// ---------------------------------------------------------------------------------------------------------
// The JSON Schemas (draft 2020-12, self-contained: no $ref).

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

fn vector3_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "description": description,
        "properties": {
            "x": {"type": "number"},
            "y": {"type": "number"},
            "z": {"type": "number"}
        },
        "required": ["x", "y", "z"]
    })
}

fn quaternion_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "description": description,
        "properties": {
            "x": {"type": "number"},
            "y": {"type": "number"},
            "z": {"type": "number"},
            "w": {"type": "number"}
        },
        "required": ["x", "y", "z", "w"]
    })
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
                "position_error": number("Position error norm (m)"),
                "angle_error": number("Orientation error angle (rad)"),
                "torque_excess": number("Largest amount by which a commanded torque leaves its limit (N m)")
            }),
        ),
        _ => return None,
    };
    Some(v)
}

// ---------------------------------------------------------------------------------------------------------
// The tick channels.

/// The project's channels registered on a [`McapRecorder`], and a reused serialisation buffer.
#[derive(Debug)]
pub struct TickChannels {
    pub joint_states: ChannelId,
    pub effort_command: ChannelId,
    pub tcp_desired: ChannelId,
    pub tcp_measured: ChannelId,
    pub diagnostics: ChannelId,
    pub tf: ChannelId,
    buf: Vec<u8>,
}

impl TickChannels {
    /// Registers the six tick channels (with their JSON Schemas) on `rec`.
    pub fn register(rec: &mut McapRecorder) -> Result<Self, RecorderError> {
        let mut add = |topic: &str, schema: &str| -> Result<ChannelId, RecorderError> {
            // Every name passed below has a schema.
            let data = tick_schema(schema).unwrap_or_else(|| json!({"type": "object"}));
            rec.add_channel(
                topic,
                schema,
                SCHEMA_ENCODING_JSONSCHEMA,
                data.to_string().as_bytes(),
                MESSAGE_ENCODING_JSON,
            )
        };
        Ok(TickChannels {
            joint_states: add(TOPIC_JOINT_STATES, SCHEMA_JOINT_STATE)?,
            effort_command: add(TOPIC_EFFORT_COMMAND, SCHEMA_EFFORT_COMMAND)?,
            tcp_desired: add(TOPIC_TCP_DESIRED, SCHEMA_POSE_IN_FRAME)?,
            tcp_measured: add(TOPIC_TCP_MEASURED, SCHEMA_POSE_IN_FRAME)?,
            diagnostics: add(TOPIC_DIAGNOSTICS, SCHEMA_DIAGNOSTICS)?,
            tf: add(TOPIC_TF, SCHEMA_FRAME_TRANSFORM)?,
            buf: Vec::with_capacity(1024),
        })
    }

    fn put<T: Serialize>(
        &mut self,
        rec: &mut McapRecorder,
        channel: ChannelId,
        topic: &str,
        ns: u64,
        msg: &T,
    ) -> Result<(), RecorderError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|source| RecorderError::Serialize {
            path: rec.path.clone(),
            topic: topic.to_owned(),
            source,
        })?;
        rec.write(channel, ns, ns, &self.buf)
    }

    /// Writes one tick: seven messages (one per channel, two on `/tf`), all at log time `r.time`.
    pub fn write_tick(
        &mut self,
        rec: &mut McapRecorder,
        r: &TickRecord,
    ) -> Result<(), RecorderError> {
        let ns = time_to_ns(r.time);
        let d = &r.command.diag;
        self.put(
            rec,
            self.joint_states,
            TOPIC_JOINT_STATES,
            ns,
            &JointStateMsg {
                timestamp: stamp(ns),
                position: r.q.as_slice(),
                velocity: r.dq.as_slice(),
                effort_applied: r.tau_applied.as_slice(),
            },
        )?;
        self.put(
            rec,
            self.effort_command,
            TOPIC_EFFORT_COMMAND,
            ns,
            &EffortMsg {
                timestamp: stamp(ns),
                effort: r.command.tau.as_slice(),
            },
        )?;
        self.put(
            rec,
            self.tcp_desired,
            TOPIC_TCP_DESIRED,
            ns,
            &PoseInFrameMsg {
                timestamp: stamp(ns),
                frame_id: FRAME_BASE,
                pose: Pose {
                    position: xyz(&d.p_d),
                    orientation: quat(&r.r_d),
                },
            },
        )?;
        self.put(
            rec,
            self.tcp_measured,
            TOPIC_TCP_MEASURED,
            ns,
            &PoseInFrameMsg {
                timestamp: stamp(ns),
                frame_id: FRAME_BASE,
                pose: Pose {
                    position: xyz(&r.p_e),
                    orientation: quat(&r.r_e),
                },
            },
        )?;
        self.put(
            rec,
            self.diagnostics,
            TOPIC_DIAGNOSTICS,
            ns,
            &DiagnosticsMsg {
                timestamp: stamp(ns),
                t: d.t,
                s: d.s,
                s_dot: d.s_dot,
                s_ddot: d.s_ddot,
                gamma: d.gamma,
                s_ddot_min: finite(d.s_ddot_min),
                s_ddot_max: finite(d.s_ddot_max),
                s_ddot_cap: finite(d.s_ddot_cap),
                feasible: d.feasible,
                phase: d.phase,
                s_dot_r: d.s_dot_r,
                s_ddot_r: d.s_ddot_r,
                p_d: xyz(&d.p_d),
                position_error: d.position_error,
                angle_error: d.angle_error,
                torque_excess: d.torque_excess,
            },
        )?;
        self.put(
            rec,
            self.tf,
            TOPIC_TF,
            ns,
            &FrameTransformMsg {
                timestamp: stamp(ns),
                parent_frame_id: FRAME_BASE,
                child_frame_id: FRAME_TCP_MEASURED,
                translation: xyz(&r.p_e),
                rotation: quat(&r.r_e),
            },
        )?;
        self.put(
            rec,
            self.tf,
            TOPIC_TF,
            ns,
            &FrameTransformMsg {
                timestamp: stamp(ns),
                parent_frame_id: FRAME_BASE,
                child_frame_id: FRAME_TCP_DESIRED,
                translation: xyz(&d.p_d),
                rotation: quat(&r.r_d),
            },
        )
    }
}

/// A [`McapRecorder`] with the tick channels registered.
#[derive(Debug)]
pub struct TickRecorder {
    recorder: McapRecorder,
    channels: TickChannels,
}

impl TickRecorder {
    /// Creates `path` with the default options and registers the tick channels.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RecorderError> {
        Self::from_recorder(McapRecorder::create(path)?)
    }

    /// Creates `path` with `options` and registers the tick channels.
    pub fn create_with(
        path: impl AsRef<Path>,
        options: &RecorderOptions,
    ) -> Result<Self, RecorderError> {
        Self::from_recorder(McapRecorder::create_with(path, options)?)
    }

    /// Registers the tick channels on an existing recorder.
    pub fn from_recorder(mut recorder: McapRecorder) -> Result<Self, RecorderError> {
        let channels = TickChannels::register(&mut recorder)?;
        Ok(TickRecorder { recorder, channels })
    }

    /// Writes one tick (seven messages).
    pub fn write_tick(&mut self, r: &TickRecord) -> Result<(), RecorderError> {
        self.channels.write_tick(&mut self.recorder, r)
    }

    /// The tick channels' ids.
    pub fn channels(&self) -> &TickChannels {
        &self.channels
    }

    /// The underlying recorder, e.g. to add and write further channels.
    pub fn recorder_mut(&mut self) -> &mut McapRecorder {
        &mut self.recorder
    }

    /// Finalises the file.
    pub fn finish(self) -> Result<RecorderStats, RecorderError> {
        self.recorder.finish()
    }
}

// ---------------------------------------------------------------------------------------------------------
// The writer thread.

/// The sending end of [`spawn_tick_writer`]. Cloning gives further producers; the file is finalised when
/// the last sender is dropped (or [`TickSender::finish`]ed).
#[derive(Clone, Debug)]
pub struct TickSender {
    tx: mpsc::Sender<TickRecord>,
    path: PathBuf,
}

impl TickSender {
    /// Queues one tick (a copy of `r`); never blocks. Fails only when the writer thread has stopped
    /// (after a write error, which its join handle returns).
    pub fn send(&self, r: &TickRecord) -> Result<(), RecorderError> {
        self.tx.send(*r).map_err(|_| RecorderError::WriterStopped {
            path: self.path.clone(),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Drops this sender; when it was the last, the thread finalises the file and returns its stats.
    pub fn finish(self) {}
}

/// The join handle of a writer thread: the stats of the finished file, or the first error.
pub type TickWriterHandle = JoinHandle<Result<RecorderStats, RecorderError>>;

/// Creates `path` (on the calling thread, so that a bad path fails here) with the default options and
/// moves a [`TickRecorder`] into a new thread that writes every tick sent to it (unbounded
/// `std::sync::mpsc` channel).
pub fn spawn_tick_writer(
    path: impl AsRef<Path>,
) -> Result<(TickSender, TickWriterHandle), RecorderError> {
    spawn_tick_writer_with(path, &RecorderOptions::default())
}

/// [`spawn_tick_writer`] with options.
pub fn spawn_tick_writer_with(
    path: impl AsRef<Path>,
    options: &RecorderOptions,
) -> Result<(TickSender, TickWriterHandle), RecorderError> {
    let mut rec = TickRecorder::create_with(path, options)?;
    let path = rec.recorder.path.clone();
    let (tx, rx) = mpsc::channel::<TickRecord>();
    let handle = std::thread::Builder::new()
        .name("tspvc-mcap-writer".into())
        .spawn(move || {
            for r in rx {
                rec.write_tick(&r)?;
            }
            rec.finish()
        })
        .map_err(|source| RecorderError::Io {
            path: path.clone(),
            action: "starting the writer thread".into(),
            source,
        })?;
    Ok((TickSender { tx, path }, handle))
}

/// Joins a writer thread, turning a panic into [`RecorderError::WriterPanicked`].
pub fn join_tick_writer(
    handle: TickWriterHandle,
    path: impl AsRef<Path>,
) -> Result<RecorderStats, RecorderError> {
    handle.join().unwrap_or_else(|_| {
        Err(RecorderError::WriterPanicked {
            path: path.as_ref().to_path_buf(),
        })
    })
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
