//! What the bridge's integration tests share: the built binary as a child process with its stdout and
//! stderr in files, bounded waits, the plant and controller nodes on a loopback port.

#![allow(dead_code)]

use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_tspvc-bridge");
/// Upper bound of any single wait of a test.
pub const LONG: Duration = Duration::from_secs(90);

pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

pub fn scratch(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("bridge")
        .join(test);
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// A node process: stdout and stderr go to files; killed when dropped.
pub struct Node {
    pub name: String,
    child: Option<Child>,
    out: PathBuf,
    err: PathBuf,
    status: Option<ExitStatus>,
}

impl Node {
    pub fn spawn(dir: &Path, name: &str, args: &[&str]) -> Node {
        let out = dir.join(format!("{name}.out"));
        let err = dir.join(format!("{name}.err"));
        let child = Command::new(BIN)
            .args(args)
            .stdin(Stdio::null())
            .stdout(fs::File::create(&out).unwrap())
            .stderr(fs::File::create(&err).unwrap())
            .spawn()
            .unwrap_or_else(|e| panic!("starting {BIN}: {e}"));
        Node {
            name: name.into(),
            child: Some(child),
            out,
            err,
            status: None,
        }
    }

    pub fn stderr(&self) -> String {
        fs::read_to_string(&self.err).unwrap_or_default()
    }

    pub fn stdout(&self) -> String {
        fs::read_to_string(&self.out).unwrap_or_default()
    }

    /// Waits until stderr contains `text`; false after `timeout` or when the process ended without it.
    pub fn wait_for(&mut self, text: &str, timeout: Duration) -> bool {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if self.stderr().contains(text) {
                return true;
            }
            if self.try_status().is_some() {
                return self.stderr().contains(text);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }

    pub fn try_status(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Some(c) = self.child.as_mut() {
                self.status = c.try_wait().ok().flatten();
            }
        }
        self.status
    }

    /// Waits for the exit (killing the process after `timeout`, which fails the test).
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(s) = self.try_status() {
                return s;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.kill();
        panic!(
            "{} did not exit within {timeout:?}; stderr:\n{}",
            self.name,
            self.stderr()
        );
    }

    pub fn interrupt(&mut self) {
        if let Some(c) = self.child.as_ref() {
            if self.status.is_none() {
                // SAFETY: kill(2) on our own child's pid.
                unsafe {
                    libc::kill(c.id() as libc::pid_t, libc::SIGINT);
                }
            }
        }
    }

    /// SIGINT, then the exit status.
    pub fn stop(&mut self) -> ExitStatus {
        self.interrupt();
        self.wait(Duration::from_secs(20))
    }

    pub fn kill(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Waits for the exit (`timeout` at the most), which must be a success, and returns [`Node::json`].
    pub fn success_report(&mut self, timeout: Duration) -> Value {
        let status = self.wait(timeout);
        assert!(
            status.success(),
            "{} exited with {status}:\n{}",
            self.name,
            self.stderr()
        );
        self.json()
    }

    /// The last JSON line (plant, record) or the whole stdout (controller --json) as JSON.
    pub fn json(&self) -> Value {
        let out = self.stdout();
        serde_json::from_str(out.trim())
            .or_else(|_| {
                let line = out.lines().rev().find(|l| l.starts_with('{')).unwrap_or("");
                serde_json::from_str(line)
            })
            .unwrap_or_else(|e| {
                panic!(
                    "{}: stdout is not JSON ({e}):\n{out}\nstderr:\n{}",
                    self.name,
                    self.stderr()
                )
            })
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        if self.try_status().is_none() {
            self.kill();
        }
    }
}

pub fn plant(dir: &Path, port: u16, extra: &[&str]) -> Node {
    let ep = endpoint(port);
    let mut a = vec!["plant", "--listen", ep.as_str()];
    a.extend_from_slice(extra);
    Node::spawn(dir, "plant", &a)
}

pub fn controller(dir: &Path, port: u16, extra: &[&str]) -> Node {
    let ep = endpoint(port);
    let mut a = vec!["controller", "--connect", ep.as_str(), "--json"];
    a.extend_from_slice(extra);
    Node::spawn(dir, "controller", &a)
}

pub fn counter(v: &Value, name: &str) -> u64 {
    v["counters"][name]
        .as_u64()
        .unwrap_or_else(|| panic!("no counter {name} in {v}"))
}

/// Puts `garbage` on the command key and on the state key, as a stranger could.
pub fn put_on_the_command_and_state_keys(s: &zenoh::Session, garbage: &[u8]) {
    use zenoh::Wait;
    for key in ["tspvc/panda/effort_command", "tspvc/panda/joint_states"] {
        s.put(key, garbage.to_vec()).wait().unwrap();
    }
}

/// A zenoh peer session of the test's own, connected to `endpoints`, listening nowhere, without scouting.
pub fn peer_session(endpoints: &[String]) -> zenoh::Session {
    use zenoh::Wait;
    let mut cfg = zenoh::Config::default();
    cfg.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    cfg.insert_json5("listen/endpoints", "[]").unwrap();
    cfg.insert_json5(
        "connect/endpoints",
        &serde_json::to_string(endpoints).unwrap(),
    )
    .unwrap();
    zenoh::open(cfg).wait().unwrap()
}
