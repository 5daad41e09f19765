//! The nodes under `--tls` on 127.0.0.1 (docs/security.md): mutual TLS keeps out peers without a
//! certificate of the CA, and the shipped access control keeps peers with a certificate of another role from
//! commanding the plant, resetting it, or feeding states to the controller. The attacker is a zenoh session
//! of the test process; each attack is paired with the same messages sent under the role that may send
//! them, so that a blocked attack is not merely a malformed one. Ports 17200-17299; every wait is bounded.

mod common;

use common::{counter, scratch, Node, BIN};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use tspvc_bridge::msgs::{JointState, Time};
use zenoh::Wait;

/// Upper bound of a node's run.
const LONG: Duration = Duration::from_secs(30);
/// How long a blocked peer is given to receive something it must not.
const QUIET: Duration = Duration::from_secs(3);
/// How long a peer may take to learn of another's subscriber or queryable.
const MATCHING: Duration = Duration::from_secs(10);

fn tls_ep(port: u16) -> String {
    format!("tls/127.0.0.1:{port}")
}

/// `tspvc-bridge certs --out dir/<name>`: the folder.
fn certs(dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    let o = Command::new(BIN)
        .args(["certs", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// `tspvc-bridge CMD --tls CERTS` with the whitespace-separated `words`, then `paths`.
fn node(dir: &Path, certs: &Path, cmd: &str, words: &str, paths: &[&Path]) -> Node {
    let mut a = vec![cmd, "--tls", certs.to_str().unwrap()];
    a.extend(words.split_whitespace());
    a.extend(paths.iter().map(|p| p.to_str().unwrap()));
    Node::spawn(dir, cmd, &a)
}

/// How the test's own session links.
enum Link<'a> {
    /// Plain TCP to a TLS endpoint.
    Tcp,
    /// TLS trusting `ca`, without a client certificate.
    NoClientCert { ca: &'a Path },
    /// Mutual TLS trusting `ca`, presenting `role`'s certificate from `dir`.
    Cert {
        ca: &'a Path,
        dir: &'a Path,
        role: &'a str,
    },
}

/// A session of the test process, connecting to `ports` only (it listens nowhere and takes no part in
/// gossip).
fn session(link: Link, ports: &[u16]) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    let mut set = |k: &str, v: String| c.insert_json5(k, &v).unwrap();
    let q = |p: &Path| serde_json::to_string(p.to_str().unwrap()).unwrap();
    set("mode", "\"peer\"".into());
    set("scouting/multicast/enabled", "false".into());
    set("scouting/gossip/enabled", "false".into());
    set("listen/endpoints", "[]".into());
    let (proto, eps): (&str, Vec<String>) = match link {
        Link::Tcp => (
            "tcp",
            ports.iter().map(|p| format!("tcp/127.0.0.1:{p}")).collect(),
        ),
        _ => ("tls", ports.iter().map(|p| tls_ep(*p)).collect()),
    };
    set("connect/endpoints", serde_json::to_string(&eps).unwrap());
    set("transport/link/protocols", format!("[\"{proto}\"]"));
    let tls = "transport/link/tls";
    match link {
        Link::Tcp => {}
        Link::NoClientCert { ca } => {
            set(&format!("{tls}/root_ca_certificate"), q(ca));
        }
        Link::Cert { ca, dir, role } => {
            set(&format!("{tls}/root_ca_certificate"), q(ca));
            set(&format!("{tls}/enable_mtls"), "true".into());
            let cert = dir.join(format!("{role}.pem"));
            let key = dir.join(format!("{role}-key.pem"));
            set(&format!("{tls}/connect_certificate"), q(&cert));
            set(&format!("{tls}/connect_private_key"), q(&key));
        }
    }
    zenoh::open(c).wait().unwrap()
}

fn as_role(certs: &Path, role: &str, ports: &[u16]) -> zenoh::Session {
    session(
        Link::Cert {
            ca: &certs.join("ca.pem"),
            dir: certs,
            role,
        },
        ports,
    )
}

/// A subscriber that keeps the newest samples (a full FIFO would stall the session's receiving side).
type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

fn subscribe(s: &zenoh::Session, key: &str) -> Sub {
    s.declare_subscriber(key.to_owned())
        .with(zenoh::handlers::RingChannel::new(64))
        .wait()
        .unwrap()
}

/// The newest sample of `sub` (waiting up to `timeout` for one when none is queued).
fn newest(sub: &Sub, timeout: Duration) -> Option<Vec<u8>> {
    let mut last = None;
    while let Ok(Some(s)) = sub.try_recv() {
        last = Some(s.payload().to_bytes().to_vec());
    }
    last.or_else(|| {
        sub.recv_timeout(timeout)
            .ok()
            .flatten()
            .map(|s| s.payload().to_bytes().to_vec())
    })
}

fn newest_state(sub: &Sub) -> JointState {
    let b = newest(sub, Duration::from_secs(10)).expect("no joint_states");
    JointState::decode(&b).unwrap()
}

fn newest_status(sub: &Sub) -> Value {
    let b = newest(sub, Duration::from_secs(5)).expect("no status/plant");
    serde_json::from_slice(&b).unwrap()
}

/// A well-formed command with seven torques answering the state stamped `stamp`.
fn command(stamp: Time) -> Vec<u8> {
    let mut c = JointState {
        effort: vec![3.0; 7],
        ..Default::default()
    };
    c.header.stamp = stamp;
    c.encode()
}

/// A reset request to `q` with joint 1 moved by 0.1 rad.
fn reset_request(q: &[f64]) -> Vec<u8> {
    let mut position = q.to_vec();
    position[0] += 0.1;
    JointState {
        position,
        ..Default::default()
    }
    .encode()
}

/// The replies to a reset query on `selector` (Ok: a sample; Err: an error reply).
fn query_reset(s: &zenoh::Session, selector: &str, payload: Vec<u8>) -> Vec<Result<(), String>> {
    let replies = s
        .get(selector)
        .payload(payload)
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    let mut out = Vec::new();
    while let Ok(r) = replies.recv() {
        out.push(match r.result() {
            Ok(_) => Ok(()),
            Err(e) => Err(format!("{:?}", e.payload().to_bytes())),
        });
    }
    out
}

/// Waits until a publisher of `s` on `key` sees a subscriber (so puts on it are sent).
fn wait_matching(s: &zenoh::Session, key: &str) -> zenoh::pubsub::Publisher<'static> {
    let p = s.declare_publisher(key.to_owned()).wait().unwrap();
    wait_until(&format!("no subscriber of {key} known"), MATCHING, || {
        p.matching_status().wait().unwrap().matching()
    });
    p
}

/// Waits until `done()` holds, `within` at the most (`what` is the failure's message).
fn wait_until(what: &str, within: Duration, done: impl Fn() -> bool) {
    let t0 = Instant::now();
    while !done() {
        assert!(t0.elapsed() < within, "{what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn secured_lockstep_run_completes_and_the_recorder_records_it() {
    let dir = scratch("lockstep");
    let c = certs(&dir, "certs");
    let ep = tls_ep(17201);
    let mcap = dir.join("run.mcap");
    let mut p = node(&dir, &c, "plant", &format!("--listen {ep}"), &[]);
    let words = format!("--connect {ep} --out");
    let mut r = node(&dir, &c, "record", &words, &[&mcap]);
    assert!(r.wait_for("recording", LONG), "{}", r.stderr());
    let words = format!("--connect {ep} --json");
    let mut ctl = node(&dir, &c, "controller", &words, &[]);
    let rep = ctl.success_report(LONG);
    assert_eq!(rep["metrics"]["completed"], true, "{rep}");
    assert!(rep["aborted"].is_null(), "{rep}");
    assert_eq!(counter(&rep, "malformed"), 0, "{rep}");
    assert_eq!(counter(&rep, "out_of_sequence"), 0, "{rep}");
    std::thread::sleep(Duration::from_millis(300));
    assert!(r.stop().success(), "recorder:\n{}", r.stderr());
    assert!(p.stop().success(), "plant:\n{}", p.stderr());
    let ps = p.json();
    assert_eq!(counter(&ps, "commands"), counter(&rep, "commands"), "{ps}");
    let rs = r.json();
    let n = |topic: &str| rs["messages"][topic].as_u64().unwrap_or(0);
    for leaf in ["joint_states", "tcp_pose", "effort_command", "diagnostics"] {
        assert!(n(&format!("/tspvc/panda/{leaf}")) > 100, "{leaf}: {rs}");
    }
    assert!(mcap.is_file());
}

#[test]
fn peers_without_a_certificate_of_the_ca_receive_nothing() {
    let dir = scratch("no_cert");
    let c = certs(&dir, "certs");
    let stranger = certs(&dir, "stranger");
    let ep = tls_ep(17211);
    let _p = node(&dir, &c, "plant", &format!("--listen {ep}"), &[]);
    std::thread::sleep(Duration::from_millis(300));
    let ca = c.join("ca.pem");
    // Plain TCP; TLS without a client certificate; a "controller" certificate of another CA.
    let blocked = [
        session(Link::Tcp, &[17211]),
        session(Link::NoClientCert { ca: &ca }, &[17211]),
        session(
            Link::Cert {
                ca: &ca,
                dir: &stranger,
                role: "controller",
            },
            &[17211],
        ),
    ];
    let subs: Vec<Sub> = blocked.iter().map(|s| subscribe(s, "tspvc/**")).collect();
    // The same subscription with a certificate of the CA receives the state.
    let obs = as_role(&c, "observer", &[17211]);
    let ok = subscribe(&obs, "tspvc/panda/joint_states");
    assert!(
        newest(&ok, Duration::from_secs(10)).is_some(),
        "the observer receives nothing"
    );
    std::thread::sleep(QUIET);
    for (i, sub) in subs.iter().enumerate() {
        assert!(
            sub.try_recv().unwrap().is_none(),
            "blocked peer {i} received a sample"
        );
    }
    for s in blocked {
        s.close().wait().unwrap();
    }
    obs.close().wait().unwrap();
}

#[test]
fn an_observer_can_neither_command_nor_reset_the_plant() {
    let dir = scratch("observer_plant");
    let c = certs(&dir, "certs");
    let port = 17221;
    let words = format!("--listen {} --command-timeout-ms 20000", tls_ep(port));
    let mut p = node(&dir, &c, "plant", &words, &[]);
    // One observer session watches (its own puts would reach its own subscribers), another attacks.
    let watch = as_role(&c, "observer", &[port]);
    let js = subscribe(&watch, "tspvc/panda/joint_states");
    let st = subscribe(&watch, "tspvc/panda/status/plant");
    let start = newest_state(&js);
    let obs = as_role(&c, "observer", &[port]);
    // The observer knows the plant's subscriber and queryable (its puts and queries are sent, and dropped by
    // the plant).
    let cmd = wait_matching(&obs, "tspvc/panda/effort_command");
    let querier = obs.declare_querier("tspvc/panda/reset").wait().unwrap();
    wait_until("no reset queryable known", MATCHING, || {
        querier.matching_status().wait().unwrap().matching()
    });
    for _ in 0..20 {
        let stamp = newest_state(&js).header.stamp;
        cmd.put(command(stamp)).wait().unwrap();
        // The same on wider key expressions, and garbage.
        for key in ["tspvc/**", "tspvc/panda/*", "tspvc/*/effort_command"] {
            obs.put(key, command(stamp)).wait().unwrap();
        }
        cmd.put(b"not cdr".to_vec()).wait().unwrap();
        cmd.delete().wait().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    for selector in ["tspvc/panda/reset", "tspvc/**"] {
        let replies = query_reset(&obs, selector, reset_request(&start.position));
        assert!(
            replies.is_empty(),
            "the observer's reset on {selector} was answered: {replies:?}"
        );
    }
    std::thread::sleep(Duration::from_millis(300));
    let s = newest_status(&st);
    for k in [
        "commands",
        "malformed",
        "out_of_sequence",
        "resets",
        "resets_refused",
        "steps",
    ] {
        assert_eq!(counter(&s, k), 0, "{k}: {s}");
    }
    let now = newest_state(&js);
    assert_eq!(now.header.stamp, start.header.stamp);
    assert_eq!(now.position, start.position, "the arm moved");

    // The same command and reset under the controller's certificate are applied.
    let ctl = as_role(&c, "controller", &[port]);
    let ctl_cmd = wait_matching(&ctl, "tspvc/panda/effort_command");
    ctl_cmd
        .put(command(newest_state(&js).header.stamp))
        .wait()
        .unwrap();
    wait_until(
        "the controller's command was not applied",
        Duration::from_secs(5),
        || counter(&newest_status(&st), "commands") > 0,
    );
    let replies = query_reset(&ctl, "tspvc/panda/reset", reset_request(&start.position));
    assert_eq!(replies, [Ok(())], "the controller's reset");
    drop(ctl_cmd);
    ctl.close().wait().unwrap();
    drop(cmd);
    drop(querier);
    obs.close().wait().unwrap();
    drop((js, st));
    watch.close().wait().unwrap();
    assert!(p.stop().success(), "plant:\n{}", p.stderr());
    let ps = p.json();
    assert_eq!(counter(&ps, "commands"), 1, "{ps}");
    assert_eq!(counter(&ps, "resets"), 1, "{ps}");
    for k in ["malformed", "out_of_sequence", "resets_refused"] {
        assert_eq!(counter(&ps, k), 0, "{k}: {ps}");
    }
}

#[test]
fn an_observer_cannot_feed_states_to_a_running_controller() {
    let dir = scratch("observer_controller");
    let c = certs(&dir, "certs");
    let (port, cport) = (17231, 17232);
    let (ep, cep) = (tls_ep(port), tls_ep(cport));
    let words = format!("--listen {ep} --command-timeout-ms 20000");
    let mut p = node(&dir, &c, "plant", &words, &[]);
    let words =
        format!("--connect {ep} --listen {cep} --json --duration 30 --state-timeout-ms 20000");
    let mut ctl = node(&dir, &c, "controller", &words, &[]);
    assert!(
        ctl.wait_for("path controller started", LONG),
        "{}",
        ctl.stderr()
    );
    let obs = as_role(&c, "observer", &[port, cport]);
    let diag = subscribe(&obs, "tspvc/panda/diagnostics");
    let js = subscribe(&obs, "tspvc/panda/joint_states");
    assert!(
        newest(&diag, Duration::from_secs(10)).is_some(),
        "no diagnostics"
    );
    let mut s = newest_state(&js);
    drop(js);
    let bad_state = wait_matching(&obs, "tspvc/panda/joint_states");
    let garbage: [&[u8]; 4] = [
        b"",
        b"\x00\x01\x00\x00\xff\xff\xff\xff",
        b"not cdr at all",
        &[0; 16],
    ];
    for g in garbage {
        bad_state.put(g.to_vec()).wait().unwrap();
        obs.put("tspvc/panda/tcp_pose", g.to_vec()).wait().unwrap();
    }
    // Well-formed states: the newest one again, and one from the future.
    bad_state.put(s.encode()).wait().unwrap();
    s.header.stamp.sec += 100;
    bad_state.put(s.encode()).wait().unwrap();
    obs.put("tspvc/**", s.encode()).wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    // The same garbage under the plant's certificate reaches the controller and is counted.
    let plant_cert = as_role(&c, "plant", &[cport]);
    let control = wait_matching(&plant_cert, "tspvc/panda/joint_states");
    for g in garbage {
        control.put(g.to_vec()).wait().unwrap();
    }
    std::thread::sleep(Duration::from_millis(300));
    drop(control);
    plant_cert.close().wait().unwrap();
    drop(bad_state);
    obs.close().wait().unwrap();
    let rep = ctl.success_report(LONG);
    assert!(rep["aborted"].is_null(), "{rep}");
    assert_eq!(counter(&rep, "malformed"), garbage.len() as u64, "{rep}");
    for k in ["out_of_sequence", "duplicates"] {
        assert_eq!(counter(&rep, k), 0, "{k}: {rep}");
    }
    assert!(p.stop().success(), "plant:\n{}", p.stderr());
}

#[test]
fn misconfigured_tls_is_a_named_error_and_certs_keep_existing_files() {
    let dir = scratch("misconfigured");
    let c = certs(&dir, "certs");
    let cdir = c.to_str().unwrap();
    // Runs `tspvc-bridge WORDS`, expects exit code `code` and `text` on stderr.
    let expect = |words: &str, code: i32, text: &str| {
        let o = Command::new(BIN)
            .args(words.split_whitespace())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{words}: {err}");
        assert!(err.contains(text), "{words}: {err}");
    };
    let tcp = "tcp/127.0.0.1:17241";
    expect(
        &format!("plant --tls {cdir} --listen {tcp}"),
        2,
        &format!("--listen {tcp}"),
    );
    expect(
        &format!("controller --tls {cdir} --connect {tcp}"),
        2,
        "--connect",
    );
    fs::remove_file(c.join("recorder-key.pem")).unwrap();
    let out = dir.join("x.mcap");
    let words = format!("record --tls {cdir} --out {}", out.display());
    expect(&words, 2, "recorder-key.pem is missing");
    // A second run into the same folder refuses; --force replaces.
    let before = fs::read(c.join("ca.pem")).unwrap();
    expect(&format!("certs --out {cdir}"), 2, "--force");
    assert_eq!(fs::read(c.join("ca.pem")).unwrap(), before);
    expect(
        &format!("certs --out {cdir} --force --host 10.0.0.7"),
        0,
        "",
    );
    assert_ne!(fs::read(c.join("ca.pem")).unwrap(), before);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        for role in ["ca", "plant", "controller", "recorder", "observer"] {
            let f = c.join(format!("{role}-key.pem"));
            let mode = fs::metadata(&f).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600, "{}", f.display());
        }
    }
}
