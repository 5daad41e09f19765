//! MCAP recorder: channels, schemas, counts and payloads read back with the mcap crate's reader; the
//! writer thread; finalisation on drop; generic (ros2msg/cdr, schemaless) channels; errors.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;
use tspvc_controller::controller::{Command, Diagnostics, Phase, StepStatus};
use tspvc_controller::model::Vector7;
use tspvc_plant_sim::run::TickRecord;
use tspvc_record::*;

const N: usize = 500;
const DT: f64 = 0.001;

fn out_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("recorder");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn rot(i: usize) -> Matrix3<f64> {
    Rotation3::from_euler_angles(3.0, 0.2 + 1e-3 * i as f64, -0.5)
        .matrix()
        .to_owned()
}

/// Tick i: 20 settling ticks, then the path, the last 30 ticks done; the lower s̈ bound is -∞ on every
/// 10th tick.
fn tick(i: usize) -> TickRecord {
    let x = i as f64;
    let phase = if i < 20 {
        Phase::Settling
    } else if i >= N - 30 {
        Phase::Done
    } else {
        Phase::Path
    };
    let t = if i < 20 { 0.0 } else { (i - 20) as f64 * DT };
    let p_d = Vector3::new(0.5 + 1e-4 * x, -0.1, 0.4);
    let diag = Diagnostics {
        t,
        s: t / 0.5,
        s_dot: 2.0 + 0.01 * x,
        s_ddot: 0.5 - 0.001 * x,
        gamma: 1.0,
        s_ddot_min: if matches!(i % 10, 0) {
            f64::NEG_INFINITY
        } else {
            -3.0 - 1e-3 * x
        },
        s_ddot_max: 4.0 + 1e-3 * x,
        feasible: true,
        phase,
        s_dot_r: 2.0,
        s_ddot_r: 0.25,
        p_d,
        position_error: 1e-4 * x,
        angle_error: 2e-4 * x,
        torque_excess: 0.0,
        saturated: false,
        tau_law: Vector7::zeros(),
        // No cap on every third tick.
        s_ddot_cap: match i % 3 {
            0 => f64::INFINITY,
            _ => 3.5 - 1e-3 * x,
        },
        rate_clipped: false,
    };
    TickRecord {
        time: x * DT,
        q: Vector7::from_fn(|j, _| 0.1 * j as f64 + 1e-3 * x),
        dq: Vector7::from_fn(|j, _| -0.01 * j as f64 + 1e-4 * x),
        tau_applied: Vector7::from_fn(|j, _| 10.0 * j as f64 - 0.1 * x),
        command: Command {
            tau: Vector7::from_fn(|j, _| 10.0 * j as f64 - 0.1 * x + 0.5),
            status: StepStatus::Ok,
            diag,
        },
        p_e: p_d + Vector3::new(1e-3, -2e-3, 5e-4),
        r_e: rot(i),
        r_d: rot(i + 7),
    }
}

/// serde_json's default parser may be one ulp off the exact decimal that the writer (shortest
/// round-trip) produced, so compare to 1e-15 relative.
#[track_caller]
fn assert_close(v: &Value, expected: f64) {
    let got = v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"));
    assert!(
        (got - expected).abs() <= 1e-15 * expected.abs().max(1.0),
        "{got} != {expected}"
    );
}

fn record_file(name: &str) -> (PathBuf, RecorderStats) {
    let path = out_dir().join(name);
    let mut rec = TickRecorder::create(&path).unwrap();
    for i in 0..N {
        rec.write_tick(&tick(i)).unwrap();
    }
    let stats = rec.finish().unwrap();
    (path, stats)
}

/// (topic, schema name)
const CHANNELS: [(&str, &str); 6] = [
    (TOPIC_JOINT_STATES, "tspvc.JointState"),
    (TOPIC_EFFORT_COMMAND, "tspvc.EffortCommand"),
    (TOPIC_TCP_DESIRED, "foxglove.PoseInFrame"),
    (TOPIC_TCP_MEASURED, "foxglove.PoseInFrame"),
    (TOPIC_DIAGNOSTICS, "tspvc.Diagnostics"),
    (TOPIC_TF, "foxglove.FrameTransform"),
];

fn expected_count(topic: &str, ticks: usize) -> u64 {
    if topic == TOPIC_TF {
        2 * ticks as u64
    } else {
        ticks as u64
    }
}

/// Every message of the file: (topic, log_time, publish_time, sequence, data).
fn messages(bytes: &[u8]) -> Vec<(String, u64, u64, u32, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.log_time,
                m.publish_time,
                m.sequence,
                m.data.into_owned(),
            )
        })
        .collect()
}

fn counts(bytes: &[u8]) -> BTreeMap<String, u64> {
    let mut c = BTreeMap::new();
    for (topic, ..) in messages(bytes) {
        *c.entry(topic).or_insert(0) += 1;
    }
    c
}

fn json_of(bytes: &[u8], topic: &str) -> Vec<(u64, Value)> {
    messages(bytes)
        .into_iter()
        .filter(|m| m.0 == topic)
        .map(|m| (m.1, serde_json::from_slice(&m.4).unwrap()))
        .collect()
}

#[test]
fn every_channel_has_its_topic_schema_and_encodings() {
    let (path, _) = record_file("channels.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.channels.len(), CHANNELS.len());
    for (topic, schema_name) in CHANNELS {
        let ch = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(ch.message_encoding, "json", "{topic}");
        let schema = ch.schema.as_ref().expect("a schema");
        assert_eq!(schema.name, schema_name, "{topic}");
        assert_eq!(schema.encoding, "jsonschema", "{topic}");
        let s: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(s["type"], "object", "{topic}");
        assert_eq!(s["title"], schema_name, "{topic}");
        assert!(s["$schema"].as_str().unwrap().contains("json-schema.org"));
        assert!(s["properties"]["timestamp"]["properties"]["nsec"].is_object());
        assert_eq!(Some(&s), tick_schema(schema_name).as_ref());
    }
    // The two pose channels share one schema record.
    assert_eq!(summary.schemas.len(), 5);
    // The schema of the diagnostics channel has exactly the fields the one diagnostics message writes.
    let diag = tick_schema("tspvc.Diagnostics").unwrap();
    let cmd = tick(30).command;
    assert_eq!(cmd.diag.s_ddot_min, f64::NEG_INFINITY);
    let msg = serde_json::to_value(DiagnosticsMsg::new(
        7,
        Stage::Path,
        &cmd,
        &Matrix3::identity(),
    ))
    .unwrap();
    let keys = |v: &Value| -> Vec<String> { v.as_object().unwrap().keys().cloned().collect() };
    assert_eq!(keys(&msg), keys(&diag["properties"]), "schema and message");
    assert_eq!(msg["s_ddot_min"], Value::Null);
    assert_eq!(diag["properties"]["s_ddot_min"]["type"][1], "null");
}

#[test]
fn message_counts_per_channel_are_exact() {
    let (path, stats) = record_file("counts.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let read = counts(&bytes);
    assert_eq!(read.len(), CHANNELS.len());
    for (topic, _) in CHANNELS {
        assert_eq!(read[topic], expected_count(topic, N), "{topic}");
        assert_eq!(stats.count(topic), expected_count(topic, N), "{topic}");
    }
    assert_eq!(stats.total_messages, 7 * N as u64);
    assert_eq!(stats.bytes, bytes.len() as u64);
    assert_eq!(stats.path, path);
    // The summary's statistics record agrees.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let st = summary.stats.unwrap();
    assert_eq!(st.message_count, 7 * N as u64);
    assert_eq!(st.channel_count, 6);
    assert_eq!(st.message_start_time, 0);
    assert_eq!(st.message_end_time, time_to_ns((N - 1) as f64 * DT));
    for (id, n) in &st.channel_message_counts {
        assert_eq!(*n, expected_count(&summary.channels[id].topic, N));
    }
}

#[test]
fn json_payloads_have_the_recorded_values() {
    let (path, _) = record_file("payloads.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let r = tick(17);
    let ns = time_to_ns(r.time);
    assert_eq!(ns, 17_000_000);

    // Log and publish time are the record's time; sequences count up per channel.
    let all = messages(&bytes);
    let js: Vec<_> = all.iter().filter(|m| m.0 == TOPIC_JOINT_STATES).collect();
    assert_eq!(js[17].1, ns);
    assert_eq!(js[17].2, ns);
    assert_eq!(js[17].3, 17);

    let joint = &json_of(&bytes, TOPIC_JOINT_STATES)[17].1;
    assert_close(&joint["position"][3], r.q[3]);
    assert_close(&joint["velocity"][6], r.dq[6]);
    assert_close(&joint["effort_applied"][2], r.tau_applied[2]);
    assert_eq!(joint["position"].as_array().unwrap().len(), 7);
    assert_eq!(joint["timestamp"]["sec"], 0);
    assert_eq!(joint["timestamp"]["nsec"], 17_000_000);

    let effort = &json_of(&bytes, TOPIC_EFFORT_COMMAND)[17].1;
    for j in 0..7 {
        assert_close(&effort["effort"][j], r.command.tau[j]);
    }

    let quat_of = |v: &Value| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            v["w"].as_f64().unwrap(),
            v["x"].as_f64().unwrap(),
            v["y"].as_f64().unwrap(),
            v["z"].as_f64().unwrap(),
        ))
    };
    let check_pose = |v: &Value, p: &Vector3<f64>, rm: &Matrix3<f64>| {
        assert_eq!(v["frame_id"], "base");
        let pos = &v["pose"]["position"];
        assert_close(&pos["x"], p.x);
        assert_close(&pos["y"], p.y);
        assert_close(&pos["z"], p.z);
        let q = quat_of(&v["pose"]["orientation"]);
        assert!((q.to_rotation_matrix().matrix() - rm).norm() < 1e-12);
        assert!(v["pose"]["orientation"]["w"].as_f64().unwrap() >= 0.0);
    };
    check_pose(&json_of(&bytes, TOPIC_TCP_MEASURED)[17].1, &r.p_e, &r.r_e);
    check_pose(
        &json_of(&bytes, TOPIC_TCP_DESIRED)[17].1,
        &r.command.diag.p_d,
        &r.r_d,
    );

    let diags = json_of(&bytes, TOPIC_DIAGNOSTICS);
    let d = &diags[17].1;
    assert_eq!(d["phase"], "settling");
    assert_close(&d["s_ddot_max"], r.command.diag.s_ddot_max);
    assert_close(&d["s_ddot_min"], r.command.diag.s_ddot_min);
    assert_close(&d["s_ddot_cap"], r.command.diag.s_ddot_cap);
    assert!(diags[18].1["s_ddot_cap"].is_null(), "tick 18 has no cap");
    assert_close(&d["p_d"]["x"], r.command.diag.p_d.x);
    assert_eq!(d["feasible"], true);
    let d = &diags[40].1; // a tick with s̈_min = -∞
    assert!(d["s_ddot_min"].is_null());
    assert_eq!(d["phase"], "path");
    assert_close(&d["t"], tick(40).command.diag.t);
    assert_eq!(diags[N - 1].1["phase"], "done");
    for (k, v) in diags.iter().map(|m| &m.1).enumerate() {
        for field in [
            "s_dot",
            "s_ddot",
            "gamma",
            "s_dot_r",
            "s_ddot_r",
            "angle_error",
        ] {
            assert!(v[field].is_number(), "tick {k}: {field}");
        }
    }

    // /tf: both TCP frames each tick, in the base frame, at the tick's time.
    let tf = json_of(&bytes, TOPIC_TF);
    let at: Vec<_> = tf.iter().filter(|m| m.0 == ns).map(|m| &m.1).collect();
    assert_eq!(at.len(), 2);
    let measured = at
        .iter()
        .find(|v| v["child_frame_id"] == "tcp_measured")
        .unwrap();
    let desired = at
        .iter()
        .find(|v| v["child_frame_id"] == "tcp_desired")
        .unwrap();
    for v in [measured, desired] {
        assert_eq!(v["parent_frame_id"], "base");
    }
    assert_close(&measured["translation"]["y"], r.p_e.y);
    assert_close(&desired["translation"]["z"], r.command.diag.p_d.z);
    assert!((quat_of(&measured["rotation"]).to_rotation_matrix().matrix() - r.r_e).norm() < 1e-12);
}

#[test]
fn threaded_writer_gives_the_same_counts() {
    let path = out_dir().join("threaded.mcap");
    let (tx, handle) = spawn_tick_writer(&path).unwrap();
    let tx2 = tx.clone();
    for i in 0..N / 2 {
        tx.send(&tick(i)).unwrap();
    }
    tx.finish();
    for i in N / 2..N {
        tx2.send(&tick(i)).unwrap();
    }
    assert_eq!(tx2.path(), path.as_path());
    drop(tx2);
    let stats = join_tick_writer(handle, &path).unwrap();
    let (_, direct) = record_file("threaded_reference.mcap");
    assert_eq!(stats.messages, direct.messages);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(counts(&bytes), direct.messages);
    // Same payloads in the same order.
    let a = messages(&bytes);
    let b = messages(&std::fs::read(out_dir().join("threaded_reference.mcap")).unwrap());
    assert_eq!(a, b);
}

#[test]
fn a_recorder_dropped_without_finish_is_still_readable() {
    let path = out_dir().join("dropped.mcap");
    {
        let mut rec = TickRecorder::create(&path).unwrap();
        for i in 0..100 {
            rec.write_tick(&tick(i)).unwrap();
        }
    }
    let bytes = std::fs::read(&path).unwrap();
    mcap::read::footer(&bytes).expect("a footer");
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert_eq!(summary.stats.unwrap().message_count, 700);
    let c = counts(&bytes);
    assert_eq!(c[TOPIC_JOINT_STATES], 100);
    assert_eq!(c[TOPIC_TF], 200);

    // The same through the writer thread when the sender is dropped.
    let path = out_dir().join("dropped_threaded.mcap");
    let (tx, handle) = spawn_tick_writer(&path).unwrap();
    for i in 0..50 {
        tx.send(&tick(i)).unwrap();
    }
    drop(tx);
    let stats = handle.join().unwrap().unwrap();
    assert_eq!(stats.total_messages, 350);
    assert_eq!(
        counts(&std::fs::read(&path).unwrap())[TOPIC_DIAGNOSTICS],
        50
    );
}

#[test]
fn creating_in_a_missing_directory_names_the_path() {
    let path = out_dir().join("no_such_dir").join("run.mcap");
    let e = McapRecorder::create(&path).unwrap_err();
    assert!(matches!(e, RecorderError::Create { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains("cannot create"), "{msg}");
    let e = spawn_tick_writer(&path).unwrap_err();
    assert!(e.to_string().contains(&path.display().to_string()));
    let e = TickRecorder::create(&path).unwrap_err();
    assert!(e.to_string().contains("no_such_dir"));
}

#[test]
fn generic_channels_ros2msg_cdr_and_schemaless_round_trip() {
    let path = out_dir().join("generic.mcap");
    let opts = RecorderOptions {
        compression: Compression::None,
        profile: "ros2".into(),
        ..RecorderOptions::default()
    };
    let mut rec = McapRecorder::create_with(&path, &opts).unwrap();
    let msg_def = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
    let joint_states = |rec: &mut McapRecorder| {
        let schema = Schema {
            name: "sensor_msgs/msg/JointState",
            encoding: SCHEMA_ENCODING_ROS2MSG,
            data: msg_def.as_bytes(),
        };
        rec.add_channel("/franka/joint_states", schema, MESSAGE_ENCODING_CDR)
            .unwrap()
    };
    let cdr = joint_states(&mut rec);
    let again = joint_states(&mut rec);
    assert_eq!(cdr, again);
    let free = rec.add_channel("/debug", Schema::NONE, "json").unwrap();
    assert_ne!(cdr, free);
    for k in 0..10u8 {
        rec.write(
            cdr,
            1000 * k as u64,
            1000 * k as u64 + 5,
            &[0, 1, 0, 0, k, k, k],
        )
        .unwrap();
    }
    rec.write(free, 42, 43, br#"{"x":1}"#).unwrap();
    assert_eq!(rec.message_count(cdr), 10);
    assert_eq!(rec.message_count(free), 1);
    let stats = rec.finish().unwrap();
    assert_eq!(stats.count("/franka/joint_states"), 10);
    assert_eq!(stats.count("/debug"), 1);

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ch = summary
        .channels
        .values()
        .find(|c| c.topic == "/franka/joint_states")
        .unwrap();
    assert_eq!(ch.message_encoding, "cdr");
    let schema = ch.schema.as_ref().unwrap();
    assert_eq!(schema.name, "sensor_msgs/msg/JointState");
    assert_eq!(schema.encoding, "ros2msg");
    assert_eq!(&schema.data[..], msg_def.as_bytes());
    let dbg = summary
        .channels
        .values()
        .find(|c| c.topic == "/debug")
        .unwrap();
    assert!(dbg.schema.is_none());
    let all = messages(&bytes);
    let third = all
        .iter()
        .filter(|m| m.0 == "/franka/joint_states")
        .nth(3)
        .unwrap();
    assert_eq!((third.1, third.2, third.3), (3000, 3005, 3));
    assert_eq!(third.4, vec![0, 1, 0, 0, 3, 3, 3]);
    let d = all.iter().find(|m| m.0 == "/debug").unwrap();
    assert_eq!((d.1, d.2, &d.4[..]), (42, 43, &br#"{"x":1}"#[..]));
}

#[test]
fn a_channel_of_another_recorder_is_an_error_naming_the_file() {
    let dir = out_dir();
    let mut a = McapRecorder::create(dir.join("a.mcap")).unwrap();
    let ch = a.add_channel("/x", Schema::NONE, "json").unwrap();
    let mut b = McapRecorder::create(dir.join("b.mcap")).unwrap();
    let e = b.write(ch, 0, 0, b"{}").unwrap_err();
    assert!(matches!(e, RecorderError::UnknownChannel { .. }), "{e:?}");
    assert!(e.to_string().contains("b.mcap"), "{e}");
    a.write(ch, 0, 0, b"{}").unwrap();
    assert_eq!(a.finish().unwrap().total_messages, 1);
    assert_eq!(b.finish().unwrap().total_messages, 0);
}

#[test]
fn time_conversion() {
    assert_eq!(time_to_ns(0.0), 0);
    assert_eq!(time_to_ns(-1.0), 0);
    assert_eq!(time_to_ns(f64::NAN), 0);
    assert_eq!(time_to_ns(1.5), 1_500_000_000);
    assert_eq!(time_to_ns(0.017), 17_000_000);
}

#[test]
fn a_recording_with_the_robot_carries_its_urdf_and_a_transform_per_link() {
    use tspvc_controller::model::{forward_kinematics, urdf, Data, Model};
    let model = Model::panda();
    let path = out_dir().join("robot.mcap");
    let mut rec = TickRecorder::create(&path)
        .unwrap()
        .with_robot(&model)
        .unwrap();
    for i in 0..N {
        rec.write_tick(&tick(i)).unwrap();
    }
    rec.finish().unwrap();
    let all = messages(&std::fs::read(&path).unwrap());
    // /robot_description: one std_msgs/String (CDR) at t = 0 whose URDF is the model's arm.
    let desc: Vec<_> = all
        .iter()
        .filter(|m| m.0 == TOPIC_ROBOT_DESCRIPTION)
        .collect();
    assert_eq!(desc.len(), 1);
    assert_eq!(desc[0].1, 0);
    let mut r = cdr::CdrReader::new(&desc[0].4).unwrap();
    let text = r.string("data").unwrap();
    r.finish().unwrap();
    let read = Model::from_urdf_str(&text, "robot_description", &Default::default()).unwrap();
    assert_eq!(read.joint_names(), model.joint_names());
    // /tf: the two TCP frames and the 7 links + flange each tick, each link in its parent link (the URDF's
    // tree) at the forward kinematics.
    let tf: Vec<Value> = all
        .iter()
        .filter(|m| m.0 == TOPIC_TF)
        .map(|m| serde_json::from_slice(&m.4).unwrap())
        .collect();
    let links = urdf::link_names(&model);
    assert_eq!(tf.len(), N * (2 + links.len()));
    let mut d = Data::new();
    forward_kinematics(&model, &mut d, &tick(0).q);
    for (k, link) in links.iter().enumerate() {
        let m = tf
            .iter()
            .find(|m| m["child_frame_id"] == link.as_str())
            .unwrap_or_else(|| panic!("no transform of {link}"));
        let world = |k: usize| if k < 7 { d.o_m[k] } else { d.flange };
        let (parent, p) = if k == 0 {
            (FRAME_BASE.to_string(), world(0).p)
        } else {
            let up = world(k - 1);
            (links[k - 1].clone(), up.r.transpose() * (world(k).p - up.p))
        };
        assert_eq!(m["parent_frame_id"], parent.as_str());
        let t = &m["translation"];
        for (axis, want) in ["x", "y", "z"].iter().zip(p.iter()) {
            assert_close(&t[axis], *want);
        }
    }
}
