//! `tspvc-bridge record`: subscribes to everything under `tspvc/<robot>/` and writes an MCAP file with
//! tspvc-record's [`McapRecorder`] (the recorder of the study runs), on a writer thread fed by the zenoh
//! callback.
//!
//! Channels (topic = `/` + key expression):
//!
//! | topic | schema (encoding) | message encoding |
//! |---|---|---|
//! | `/tspvc/<robot>/joint_states`, `/effort_command` | `sensor_msgs/msg/JointState` (`ros2msg`) | `cdr` (the payload as received) |
//! | `/tspvc/<robot>/tcp_pose` | `geometry_msgs/msg/PoseStamped` (`ros2msg`) | `cdr` |
//! | `/tspvc/<robot>/tcp_twist` | `geometry_msgs/msg/TwistStamped` (`ros2msg`) | `cdr` |
//! | `/tspvc/<robot>/diagnostics` | `tspvc.Diagnostics` (`jsonschema`) | `json` |
//! | `/tspvc/<robot>/status/plant`, `/status/controller` | none | `json` |
//! | `/tspvc/<robot>/tcp_measured`, `/tcp_desired` | `foxglove.PoseInFrame` (`jsonschema`) | `json`, derived |
//! | `/tf` | `foxglove.FrameTransform` (`jsonschema`) | `json`: `base`→`tcp_measured`, `base`→`tcp_desired` |
//!
//! The derived Foxglove channels come from tcp_pose (measured TCP) and from the diagnostics' `p_d`, `q_d`
//! (desired TCP). Any other key is recorded schemaless with its zenoh encoding as message encoding. Log and
//! publish time of every message is the wall-clock receive time (ns since the UNIX epoch); the CDR payloads
//! keep their own header stamps. A message that does not decode is still recorded raw, and counted.

use crate::error::NodeError;
use crate::msgs::{
    decode_pose, ros2msg_definition, TYPE_JOINT_STATE, TYPE_POSE_STAMPED, TYPE_TWIST_STAMPED,
};
use crate::protocol::Keys;
use crate::session::{self, CommonArgs, Role};
use crate::util::wall_ns;
use nalgebra::Vector3;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tspvc_record::{
    frame_transform_json, pose_in_frame_json, ChannelId, Compression, DiagnosticsMsg, McapRecorder,
    RecorderError, RecorderOptions, RecorderStats, Schema, FRAME_BASE, FRAME_TCP_DESIRED,
    FRAME_TCP_MEASURED, MESSAGE_ENCODING_CDR, MESSAGE_ENCODING_JSON, SCHEMA_DIAGNOSTICS,
    SCHEMA_ENCODING_ROS2MSG, SCHEMA_FRAME_TRANSFORM, SCHEMA_POSE_IN_FRAME, TOPIC_TF,
};
use zenoh::Wait;

const NODE: &str = "tspvc-bridge record";

/// The recorder node's options.
#[derive(Clone, Debug, clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Chunk compression: zstd or none.
    #[arg(long, default_value = "zstd")]
    pub compression: String,
    /// Stop after this many seconds (default: run until SIGINT).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// What the recorder wrote (printed as JSON at exit).
#[derive(Clone, Debug, Serialize)]
pub struct RecordSummary {
    pub node: &'static str,
    pub path: PathBuf,
    pub messages: BTreeMap<String, u64>,
    pub total_messages: u64,
    pub bytes: u64,
    /// Samples whose derived Foxglove message could not be made (undecodable payload).
    pub undecodable: u64,
}

enum Item {
    Sample {
        key: String,
        encoding: String,
        payload: Vec<u8>,
        ns: u64,
    },
    Stop,
}

/// The channel kinds by key.
struct Channels {
    robot_prefix: String,
    by_topic: HashMap<String, ChannelId>,
    tcp_measured: Option<ChannelId>,
    tcp_desired: Option<ChannelId>,
    tf: Option<ChannelId>,
    undecodable: u64,
}

fn foxglove(rec: &mut McapRecorder, topic: &str, schema: &str) -> Result<ChannelId, RecorderError> {
    rec.add_json_channel(topic, schema)
}

impl Channels {
    fn channel(
        &mut self,
        rec: &mut McapRecorder,
        key: &str,
        encoding: &str,
    ) -> Result<ChannelId, RecorderError> {
        let topic = format!("/{key}");
        if let Some(c) = self.by_topic.get(&topic) {
            return Ok(*c);
        }
        let leaf = key.strip_prefix(&self.robot_prefix).unwrap_or("");
        let ros = match leaf {
            "joint_states" | "effort_command" => Some(TYPE_JOINT_STATE),
            "tcp_pose" => Some(TYPE_POSE_STAMPED),
            "tcp_twist" => Some(TYPE_TWIST_STAMPED),
            _ => None,
        };
        let r = if let Some(ty) = ros {
            let def = ros2msg_definition(ty).unwrap_or_default();
            let mut meta = BTreeMap::new();
            meta.insert("zenoh_key_expr".to_owned(), key.to_owned());
            let schema = Schema {
                name: ty,
                encoding: SCHEMA_ENCODING_ROS2MSG,
                data: def.as_bytes(),
            };
            rec.add_channel_with_metadata(&topic, schema, MESSAGE_ENCODING_CDR, &meta)
        } else if leaf == "diagnostics" {
            rec.add_json_channel(&topic, SCHEMA_DIAGNOSTICS)
        } else if encoding.starts_with("application/json") {
            rec.add_channel(&topic, Schema::NONE, MESSAGE_ENCODING_JSON)
        } else {
            rec.add_channel(&topic, Schema::NONE, encoding)
        };
        let id = r?;
        self.by_topic.insert(topic, id);
        Ok(id)
    }

    fn derived(
        &mut self,
        rec: &mut McapRecorder,
        key: &str,
        payload: &[u8],
        ns: u64,
    ) -> Result<(), RecorderError> {
        let leaf = key.strip_prefix(&self.robot_prefix).unwrap_or("");
        let (child, p, q) = match leaf {
            "tcp_pose" => match decode_pose(payload) {
                Ok((_, p, q)) => (FRAME_TCP_MEASURED, Vector3::from(p), q),
                Err(_) => {
                    self.undecodable += 1;
                    return Ok(());
                }
            },
            "diagnostics" => match serde_json::from_slice::<DiagnosticsMsg>(payload) {
                Ok(d) => (FRAME_TCP_DESIRED, Vector3::from(&d.p_d), d.q_d.to_array()),
                Err(_) => {
                    self.undecodable += 1;
                    return Ok(());
                }
            },
            _ => return Ok(()),
        };
        let prefix = format!("/{}", self.robot_prefix);
        let pose_ch = if child == FRAME_TCP_MEASURED {
            match self.tcp_measured {
                Some(c) => c,
                None => {
                    let c = foxglove(rec, &format!("{prefix}tcp_measured"), SCHEMA_POSE_IN_FRAME)?;
                    self.tcp_measured = Some(c);
                    c
                }
            }
        } else {
            match self.tcp_desired {
                Some(c) => c,
                None => {
                    let c = foxglove(rec, &format!("{prefix}tcp_desired"), SCHEMA_POSE_IN_FRAME)?;
                    self.tcp_desired = Some(c);
                    c
                }
            }
        };
        let tf = match self.tf {
            Some(c) => c,
            None => {
                let c = foxglove(rec, TOPIC_TF, SCHEMA_FRAME_TRANSFORM)?;
                self.tf = Some(c);
                c
            }
        };
        let file = rec.path().to_path_buf();
        let json = |e: serde_json::Error| RecorderError::Serialize {
            path: file.clone(),
            topic: child.to_owned(),
            source: e,
        };
        let m = pose_in_frame_json(ns, FRAME_BASE, &p, q).map_err(json)?;
        rec.write(pose_ch, ns, ns, &m)?;
        let t = frame_transform_json(ns, FRAME_BASE, child, &p, q).map_err(json)?;
        rec.write(tf, ns, ns, &t)?;
        Ok(())
    }
}

/// Runs the recorder until `stop` (SIGINT) or `--duration`; prints the summary JSON on stdout.
pub fn run(a: &RecordArgs, stop: &AtomicBool) -> Result<RecordSummary, NodeError> {
    let compression = match a.compression.as_str() {
        "zstd" => Compression::Zstd,
        "none" => Compression::None,
        other => {
            return Err(NodeError::argument(format!(
                "--compression: unknown \"{other}\" (use zstd or none)"
            )))
        }
    };
    let options = RecorderOptions {
        compression,
        ..RecorderOptions::default()
    };
    // Created here, so that a bad path fails before anything else.
    let mut rec = McapRecorder::create_with(&a.out, &options)?;
    let keys = Keys::new(&a.common.robot);
    let session = session::open(&a.common, Role::Recorder)?;
    let (tx, rx) = mpsc::channel::<Item>();
    let mut ch = Channels {
        robot_prefix: format!("{}/{}/", crate::protocol::PREFIX, keys.robot),
        by_topic: HashMap::new(),
        tcp_measured: None,
        tcp_desired: None,
        tf: None,
        undecodable: 0,
    };
    let writer = std::thread::Builder::new()
        .name("tspvc-bridge-mcap".into())
        .spawn(move || -> Result<(RecorderStats, u64), RecorderError> {
            for item in rx {
                let Item::Sample {
                    key,
                    encoding,
                    payload,
                    ns,
                } = item
                else {
                    break;
                };
                let id = ch.channel(&mut rec, &key, &encoding)?;
                rec.write(id, ns, ns, &payload)?;
                ch.derived(&mut rec, &key, &payload, ns)?;
            }
            let stats = rec.finish()?;
            Ok((stats, ch.undecodable))
        })
        .map_err(NodeError::io("starting the MCAP writer thread"))?;
    let txs = tx.clone();
    let sub = session
        .declare_subscriber(keys.all.clone())
        .callback(move |s| {
            let _ = txs.send(Item::Sample {
                key: s.key_expr().as_str().to_owned(),
                encoding: s.encoding().to_string(),
                payload: s.payload().to_bytes().into_owned(),
                ns: wall_ns().max(0) as u64,
            });
        })
        .wait();
    let sub = match sub {
        Ok(s) => s,
        Err(e) => {
            let _ = tx.send(Item::Stop);
            let _ = writer.join();
            session::close(session);
            return Err(NodeError::Zenoh {
                what: format!("subscribing to {}", keys.all),
                source: e,
            });
        }
    };
    eprintln!("{NODE}: recording {} to {}", keys.all, a.out.display());
    let t0 = Instant::now();
    while !stop.load(Ordering::SeqCst)
        && !a.duration.is_some_and(|d| t0.elapsed().as_secs_f64() >= d)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = sub.undeclare().wait();
    let _ = tx.send(Item::Stop);
    drop(tx);
    session::close(session);
    let (stats, undecodable) = writer.join().map_err(|_| {
        NodeError::Record(RecorderError::WriterPanicked {
            path: a.out.clone(),
        })
    })??;
    let summary = RecordSummary {
        node: "record",
        path: stats.path.clone(),
        total_messages: stats.total_messages,
        messages: stats.messages.clone(),
        bytes: stats.bytes,
        undecodable,
    };
    eprintln!(
        "{NODE}: wrote {} messages ({} bytes) to {}",
        summary.total_messages,
        summary.bytes,
        summary.path.display()
    );
    let text = serde_json::to_string(&summary).map_err(|source| NodeError::Json {
        what: "the summary".into(),
        source,
    })?;
    println!("{text}");
    Ok(summary)
}
