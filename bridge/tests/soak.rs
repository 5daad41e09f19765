//! The soak test with faults, on loopback and bounded (about a minute): a realtime plant that refuses
//! resets (as a real robot's gateway) and a recorder run throughout; a realtime controller is killed twice
//! (on the path, then during its approach) and started a third time, which approaches and finishes the path;
//! meanwhile a peer of the test's own puts garbage and out-of-sequence commands and garbage states.
//!
//! Afterwards: the plant never applied a torque beyond a limit (every joint_states effort the recorder
//! holds), went to the safe command within the command timeout of each kill (the robot's
//! communication_constraints_violation after 20 missed ticks, status/plant says "safe"), the third
//! controller completed, and the MCAP file holds every state message the plant counted as published.

mod common;

use common::*;
use std::collections::HashSet;
use std::time::{Duration, Instant};
use tspvc_bridge::msgs::JointState;
use tspvc_bridge::util::wall_ns;
use tspvc_controller::model::Model;
use zenoh::Wait;

const PORT: u16 = 17141;
/// The plant's command timeout (ms): the safe command comes at the latest this long after a kill.
const TIMEOUT_MS: u64 = 100;

/// The test's own peer: garbage on the command and state keys, and well-formed commands for stamps the
/// plant never published, every 20 ms until `stop`.
fn inject(stop: &std::sync::atomic::AtomicBool) -> (u64, u64) {
    let s = peer_session(&[endpoint(PORT)]);
    let js = s
        .declare_subscriber("tspvc/panda/joint_states")
        .wait()
        .unwrap();
    let names = Model::panda().joint_names();
    let (mut garbage, mut bogus) = (0, 0);
    let mut k = 0u32;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let g: &[u8] = match k % 3 {
            0 => b"",
            1 => b"\x00\x01\x00\x00\xff\xff\xff\xff",
            _ => b"not cdr at all",
        };
        put_on_the_command_and_state_keys(&s, g);
        garbage += 1;
        // The newest state's stamp minus 1 ns: a command that answers no state.
        let mut last = None;
        while let Ok(Some(m)) = js.try_recv() {
            last = JointState::decode(&m.payload().to_bytes()).ok();
        }
        if let Some(st) = last {
            let mut cmd = JointState {
                name: names.clone(),
                effort: vec![50.0; 7],
                ..Default::default()
            };
            cmd.header.stamp = tspvc_bridge::msgs::Time::from_ns(st.header.stamp.ns() - 1);
            s.put("tspvc/panda/effort_command", cmd.encode())
                .wait()
                .unwrap();
            bogus += 1;
        }
        k += 1;
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(js);
    s.close().wait().unwrap();
    (garbage, bogus)
}

/// The messages of one topic: (log time ns, payload).
fn topic(msgs: &[(String, u64, Vec<u8>)], name: &str) -> Vec<(u64, Vec<u8>)> {
    msgs.iter()
        .filter(|m| m.0 == name)
        .map(|m| (m.1, m.2.clone()))
        .collect()
}

#[test]
fn the_plant_survives_killed_controllers_garbage_and_a_recorder_throughout() {
    let dir = scratch("soak");
    let ep = endpoint(PORT);
    let mcap_path = dir.join("soak.mcap");
    let mcap_arg = mcap_path.to_str().unwrap().to_owned();
    let mut p = plant(
        &dir,
        PORT,
        &[
            "--realtime",
            "--refuse-reset",
            "--command-timeout-ms",
            &TIMEOUT_MS.to_string(),
        ],
    );
    let mut rec = Node::spawn(
        &dir,
        "record",
        &[
            "record",
            "--connect",
            &ep,
            "--out",
            &mcap_arg,
            "--compression",
            "none",
        ],
    );
    assert!(rec.wait_for("recording", LONG), "{}", rec.stderr());
    std::thread::sleep(Duration::from_millis(1500));
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut kills = Vec::new();
    let (garbage, bogus) = std::thread::scope(|sc| {
        let injector = sc.spawn(|| inject(&stop));
        let run = |name: &str, extra: &[&str]| {
            let mut a = vec![
                "controller",
                "--realtime",
                "--connect",
                ep.as_str(),
                "--json",
                "--state-timeout-ms",
                "5000",
            ];
            a.extend_from_slice(extra);
            Node::spawn(&dir, name, &a)
        };
        // 1: killed on the path.
        let mut c1 = run("controller1", &[]);
        assert!(
            c1.wait_for("path controller started", LONG),
            "{}",
            c1.stderr()
        );
        std::thread::sleep(Duration::from_millis(250));
        kills.push(wall_ns());
        c1.kill();
        assert!(
            p.wait_for(
                "communication_constraints_violation",
                Duration::from_secs(10)
            ),
            "plant:\n{}",
            p.stderr()
        );
        // 2: killed during its approach (the plant refuses resets: every controller approaches).
        let mut c2 = run("controller2", &[]);
        assert!(c2.wait_for("approach move of", LONG), "{}", c2.stderr());
        std::thread::sleep(Duration::from_millis(400));
        kills.push(wall_ns());
        c2.kill();
        let t0 = Instant::now();
        while p
            .stderr()
            .matches("communication_constraints_violation")
            .count()
            < 2
        {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "plant:\n{}",
                p.stderr()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        // 3: the path, then holding its end, 40 s in all.
        let mut c3 = run("controller3", &["--duration", "40"]);
        let st = c3.wait(LONG);
        assert!(st.success(), "controller 3:\n{}", c3.stderr());
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let r = c3.json();
        assert_eq!(r["start"], "refused", "{r}");
        assert!(r["approach"].is_object(), "it approached: {r}");
        assert_eq!(r["metrics"]["completed"], true, "{r}");
        injector.join().unwrap()
    });
    std::thread::sleep(Duration::from_millis(300));
    assert!(p.stop().success(), "plant:\n{}", p.stderr());
    // The plant's last messages reach the recorder before it stops.
    std::thread::sleep(Duration::from_millis(500));
    assert!(rec.stop().success(), "recorder:\n{}", rec.stderr());
    let ps = p.json();
    let rt = &ps["realtime"];
    // Two kills; a stall of this machine longer than 20 ms (its kernel is not preemptible) is one more, as it
    // would be for the robot.
    let comm_errors = rt["communication_errors"].as_u64().unwrap();
    assert!(comm_errors >= 2, "two kills: {ps}");
    // Every command zenoh delivered is accounted for: applied (late ones included), out of sequence,
    // malformed, or superseded by a newer one before a tick read it (at most one still unread at the end).
    let accounted = counter(&ps, "commands")
        + counter(&ps, "out_of_sequence")
        + counter(&ps, "malformed")
        + rt["superseded"].as_u64().unwrap();
    let received = rt["received"].as_u64().unwrap();
    assert!(
        received >= accounted && received <= accounted + 1,
        "{received} received, {accounted} accounted for: {ps}"
    );
    assert!(counter(&ps, "malformed") >= garbage / 2, "{ps}");
    assert!(counter(&ps, "out_of_sequence") >= bogus / 2, "{ps}");
    assert!(
        bogus > 10 && garbage > 10,
        "{garbage} garbage, {bogus} bogus"
    );
    assert!(counter(&ps, "resets_refused") >= 3, "{ps}");

    let bytes = std::fs::read(&mcap_path).unwrap();
    let msgs: Vec<(String, u64, Vec<u8>)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.to_vec())
        })
        .collect();
    // Every state the plant counted as published is in the file (the injector's garbage on joint_states
    // is recorded too, raw: only the plant's states count).
    let published = &ps["published"];
    for key in ["joint_states", "tcp_pose", "tcp_twist"] {
        let n = msgs
            .iter()
            .filter(|m| m.0 == format!("/tspvc/panda/{key}"))
            .filter(|m| {
                key != "joint_states" || JointState::decode(&m.2).is_ok_and(|j| j.effort.len() == 7)
            })
            .count() as u64;
        let want = published[key].as_u64().unwrap();
        assert_eq!(n, want, "{key}: {n} recorded, {want} published");
    }
    // No applied torque beyond a limit: the effort of every state.
    let limits = Model::panda().limits;
    let mut stamps = HashSet::new();
    let mut states = 0;
    for (_, b) in topic(&msgs, "/tspvc/panda/joint_states") {
        let Ok(js) = JointState::decode(&b) else {
            continue;
        };
        if js.effort.len() != 7 {
            continue;
        }
        states += 1;
        stamps.insert(js.header.stamp.ns());
        for (i, t) in js.effort.iter().enumerate() {
            assert!(
                t.abs() <= limits.tau_max[i] + 1e-9,
                "joint {} applied {t} N m",
                i + 1
            );
        }
    }
    assert!(states > 5000, "{states} states recorded");
    // The safe command within the timeout of each kill: the last command that answered a state, then
    // status/plant "safe".
    let commands: Vec<u64> = topic(&msgs, "/tspvc/panda/effort_command")
        .into_iter()
        .filter(|(_, b)| JointState::decode(b).is_ok_and(|c| stamps.contains(&c.header.stamp.ns())))
        .map(|(t, _)| t)
        .collect();
    let statuses: Vec<(u64, bool)> = topic(&msgs, "/tspvc/panda/status/plant")
        .into_iter()
        .map(|(t, b)| {
            let v: serde_json::Value = serde_json::from_slice(&b).unwrap();
            (t, v["state"] == "safe")
        })
        .collect();
    let mut safe_after = Vec::new();
    for &k in &kills {
        let k = k as u64;
        let (t, _) = *statuses
            .iter()
            .find(|&&(t, safe)| safe && t > k)
            .unwrap_or_else(|| panic!("no safe status after the kill at {k} ns"));
        let last = commands.iter().rev().find(|&&c| c <= t).copied().unwrap();
        assert!(last <= k + 5_000_000, "a command after the kill");
        safe_after.push((t - last) as f64 * 1e-6);
    }
    for ms in &safe_after {
        assert!(
            *ms <= TIMEOUT_MS as f64,
            "the safe command {ms:.1} ms after the last command"
        );
    }
    eprintln!(
        "soak: safe command {safe_after:?} ms after the last command; {comm_errors} communication errors \
         ({} beyond the two kills); {states} states, {} commands recorded; {garbage} garbage and {bogus} \
         out-of-sequence messages injected",
        comm_errors - 2,
        commands.len()
    );
}
