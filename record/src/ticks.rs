//! The project's tick channels (one [`TickRecord`] = seven messages), a recorder with them registered, and a
//! writer thread fed by a bounded channel so that a control loop pays only for a copy.

use crate::diagnostics::{DiagnosticsMsg, Stage};
use crate::error::RecorderError;
use crate::foxglove::*;
use crate::mcap::{ChannelId, McapRecorder, RecorderOptions, RecorderStats};
use crate::*;
use nalgebra::Vector3;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use tspvc_controller::model::{forward_kinematics, urdf, Data, Model, Pose};
use tspvc_plant_sim::run::TickRecord;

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
        let mut add = |topic: &str, schema: &str| rec.add_json_channel(topic, schema);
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
            path: rec.path().to_path_buf(),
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
        let joints = JointStateMsg {
            timestamp: stamp(ns),
            position: r.q.as_slice(),
            velocity: r.dq.as_slice(),
            effort_applied: r.tau_applied.as_slice(),
        };
        self.put(rec, self.joint_states, TOPIC_JOINT_STATES, ns, &joints)?;
        let effort = r.command.tau.as_slice();
        let command = EffortMsg {
            timestamp: stamp(ns),
            effort,
        };
        self.put(rec, self.effort_command, TOPIC_EFFORT_COMMAND, ns, &command)?;
        let desired = PoseInFrameMsg::new(ns, FRAME_BASE, &d.p_d, quat(&r.r_d));
        self.put(rec, self.tcp_desired, TOPIC_TCP_DESIRED, ns, &desired)?;
        let measured = PoseInFrameMsg::new(ns, FRAME_BASE, &r.p_e, quat(&r.r_e));
        self.put(rec, self.tcp_measured, TOPIC_TCP_MEASURED, ns, &measured)?;
        let diag = DiagnosticsMsg::new(ns as i64, Stage::Path, &r.command, &r.r_d);
        self.put(rec, self.diagnostics, TOPIC_DIAGNOSTICS, ns, &diag)?;
        // Both TCP frames on /tf, so that Foxglove's 3D panel shows them.
        for (child, pose) in [
            (FRAME_TCP_MEASURED, &measured),
            (FRAME_TCP_DESIRED, &desired),
        ] {
            let p = Vector3::new(
                pose.pose.position.x,
                pose.pose.position.y,
                pose.pose.position.z,
            );
            let tf = FrameTransformMsg::new(ns, FRAME_BASE, child, &p, pose.pose.orientation);
            self.put(rec, self.tf, TOPIC_TF, ns, &tf)?;
        }
        Ok(())
    }
}

/// The arm for a viewer (Foxglove's 3D panel): the model as URDF on `/robot_description`, once, as ROS 2
/// publishes it (`std_msgs/msg/String`, CDR), and every tick the pose of each link of that URDF on `/tf`.
#[derive(Debug)]
struct Robot {
    model: Model,
    data: Data,
    /// The URDF's link frames (`urdf::link_names`): one per joint, then the flange.
    links: Vec<String>,
}

/// The ROS 2 message definition of `std_msgs/msg/String`.
const STRING_MSG: &str = "string data\n";

/// A [`McapRecorder`] with the tick channels registered.
#[derive(Debug)]
pub struct TickRecorder {
    recorder: McapRecorder,
    channels: TickChannels,
    /// `/tspvc/events`, registered with the first event.
    events: Option<ChannelId>,
    robot: Option<Robot>,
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
        Ok(TickRecorder {
            recorder,
            channels,
            events: None,
            robot: None,
        })
    }

    /// Draws `model` too: writes its URDF ([`urdf::to_urdf`]) on `/robot_description` (log time 0) and, with
    /// every tick, the pose of each of its links in the base frame on `/tf`, from the tick's joint positions.
    pub fn with_robot(mut self, model: &Model) -> Result<Self, RecorderError> {
        let schema = Schema {
            name: "std_msgs/msg/String",
            encoding: SCHEMA_ENCODING_ROS2MSG,
            data: STRING_MSG.as_bytes(),
        };
        let ch =
            self.recorder
                .add_channel(TOPIC_ROBOT_DESCRIPTION, schema, MESSAGE_ENCODING_CDR)?;
        let mut w = crate::cdr::CdrWriter::new();
        w.string(&urdf::to_urdf(model));
        self.recorder.write(ch, 0, 0, w.bytes())?;
        self.robot = Some(Robot {
            model: model.clone(),
            data: Data::new(),
            links: urdf::link_names(model),
        });
        Ok(self)
    }

    /// Writes an event of the run at `time` (s) on `/tspvc/events` as a Foxglove `Log` message (`level`: 2
    /// info, 3 warning, 4 error) from `name`.
    pub fn write_event(
        &mut self,
        time: f64,
        level: u8,
        name: &str,
        message: &str,
    ) -> Result<(), RecorderError> {
        let ch = match self.events {
            Some(c) => c,
            None => {
                let c = self.recorder.add_json_channel(TOPIC_EVENTS, SCHEMA_LOG)?;
                self.events = Some(c);
                c
            }
        };
        let ns = time_to_ns(time);
        let msg = LogMsg {
            timestamp: stamp(ns),
            level,
            message,
            name,
            file: "",
            line: 0,
        };
        let path = self.recorder.path().to_path_buf();
        let buf = serde_json::to_vec(&msg).map_err(|source| RecorderError::Serialize {
            path,
            topic: TOPIC_EVENTS.to_owned(),
            source,
        })?;
        self.recorder.write(ch, ns, ns, &buf)
    }

    /// Writes one tick (seven messages; with [`TickRecorder::with_robot`] one more `/tf` per link).
    pub fn write_tick(&mut self, r: &TickRecord) -> Result<(), RecorderError> {
        self.channels.write_tick(&mut self.recorder, r)?;
        if let Some(robot) = &mut self.robot {
            forward_kinematics(&robot.model, &mut robot.data, &r.q);
            let ns = time_to_ns(r.time);
            // Each link in its parent link, the tree of the URDF (base, then link by link, the flange last).
            let d = &robot.data;
            let frames = d.o_m.iter().chain([&d.flange]);
            let mut parent: (&str, Pose) = (FRAME_BASE, Pose::default());
            for (link, pose) in robot.links.iter().zip(frames) {
                let inv_r = parent.1.r.transpose();
                let rel = Pose {
                    r: inv_r * pose.r,
                    p: inv_r * (pose.p - parent.1.p),
                };
                let tf = FrameTransformMsg::new(ns, parent.0, link, &rel.p, quat(&rel.r));
                parent = (link, *pose);
                let tf_channel = self.channels.tf;
                self.channels
                    .put(&mut self.recorder, tf_channel, TOPIC_TF, ns, &tf)?;
            }
        }
        Ok(())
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

/// Ticks the writer thread's queue holds (4 s at 1 kHz); a tick sent to a full queue is dropped and counted
/// rather than blocking the control loop.
pub const TICK_QUEUE: usize = 4096;

/// The sending end of [`spawn_tick_writer`]. Cloning gives further producers; the file is finalised when
/// the last sender is dropped (or [`TickSender::finish`]ed).
#[derive(Clone, Debug)]
pub struct TickSender {
    tx: mpsc::SyncSender<TickRecord>,
    dropped: Arc<AtomicU64>,
    path: PathBuf,
}

impl TickSender {
    /// Queues one tick (a copy of `r` into the preallocated queue: no allocation, never blocks). A full queue
    /// drops the tick and counts it ([`RecorderStats::dropped`]); fails only when the writer thread has
    /// stopped (after a write error, which its join handle returns).
    pub fn send(&self, r: &TickRecord) -> Result<(), RecorderError> {
        match self.tx.try_send(*r) {
            Ok(()) => Ok(()),
            Err(mpsc::TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Err(mpsc::TrySendError::Disconnected(_)) => Err(RecorderError::WriterStopped {
                path: self.path.clone(),
            }),
        }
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
/// moves a [`TickRecorder`] into a new thread that writes every tick sent to it (a bounded queue of
/// [`TICK_QUEUE`] ticks).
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
    spawn_tick_writer_drawing(path, options, None)
}

/// [`spawn_tick_writer_with`], the file drawing `robot` too ([`TickRecorder::with_robot`]).
pub fn spawn_tick_writer_drawing(
    path: impl AsRef<Path>,
    options: &RecorderOptions,
    robot: Option<&Model>,
) -> Result<(TickSender, TickWriterHandle), RecorderError> {
    let mut rec = TickRecorder::create_with(path, options)?;
    if let Some(m) = robot {
        rec = rec.with_robot(m)?;
    }
    let path = rec.recorder.path().to_path_buf();
    let (tx, rx) = mpsc::sync_channel::<TickRecord>(TICK_QUEUE);
    let dropped = Arc::new(AtomicU64::new(0));
    let counted = dropped.clone();
    let handle = std::thread::Builder::new()
        .name("tspvc-mcap-writer".into())
        .spawn(move || {
            for r in rx {
                rec.write_tick(&r)?;
            }
            let mut stats = rec.finish()?;
            stats.dropped = counted.load(Ordering::Relaxed);
            Ok(stats)
        })
        .map_err(|source| RecorderError::Io {
            path: path.clone(),
            action: "starting the writer thread".into(),
            source,
        })?;
    Ok((TickSender { tx, dropped, path }, handle))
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
