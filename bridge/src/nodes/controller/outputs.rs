//! The controller node's outputs: the command and diagnostics encoded into reused buffers (no allocation per
//! tick), the zenoh publishers, the status messages, and the `--ticks-out` CSV file.

use crate::cdr::CdrWriter;
use crate::error::NodeError;
use crate::msgs::{Joints7, Time};
use crate::rt::{Doorbell, Record, Slot};
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;
use tspvc_controller::controller::Phase;
use tspvc_controller::model::{Vector7, NJ};
use tspvc_record::{DiagnosticsMsg, Stage};
use zenoh::pubsub::Publisher;
use zenoh::Wait;

/// The encoded outputs of one tick, in buffers reused from tick to tick.
pub struct Encoder {
    names: Vec<String>,
    command: CdrWriter,
    diagnostics: Vec<u8>,
}

impl Encoder {
    /// An encoder for a robot with these joint names.
    pub fn new(names: Vec<String>) -> Encoder {
        Encoder {
            names,
            command: CdrWriter::new(),
            diagnostics: Vec::with_capacity(2048),
        }
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The effort_command JointState of τ, stamped with the state it answers.
    pub fn command(&mut self, stamp: i64, tau: &Vector7) -> &[u8] {
        Joints7 {
            stamp: Time::from_ns(stamp),
            position: None,
            velocity: None,
            effort: Some(std::array::from_fn(|i| tau[i])),
        }
        .encode_into(&mut self.command, "", &self.names);
        self.command.bytes()
    }

    /// The diagnostics JSON (an empty buffer if it could not be written, which a finite message cannot).
    pub fn diagnostics(&mut self, d: &DiagnosticsMsg) -> &[u8] {
        if d.write_json(&mut self.diagnostics).is_err() {
            self.diagnostics.clear();
        }
        &self.diagnostics
    }

    /// The last encoded command and diagnostics.
    pub fn encoded(&self) -> (&[u8], &[u8]) {
        (self.command.bytes(), &self.diagnostics)
    }
}

/// Room for one output message in the realtime hand-off.
pub const OUT_SLOT_BYTES: usize = 8192;

/// Realtime: the outputs of a tick handed from the control thread to the publisher thread (lock-free).
pub struct Handoff {
    command: Slot,
    diagnostics: Slot,
    bell: Doorbell,
    done: AtomicBool,
    /// Commands the publisher thread put.
    pub commands_published: AtomicU64,
}

impl Default for Handoff {
    fn default() -> Self {
        Handoff {
            command: Slot::new(OUT_SLOT_BYTES),
            diagnostics: Slot::new(OUT_SLOT_BYTES),
            bell: Doorbell::default(),
            done: AtomicBool::new(false),
            commands_published: AtomicU64::new(0),
        }
    }
}

impl Handoff {
    /// Ends the publisher thread (after it put what is waiting).
    pub fn finish(&self) {
        self.done.store(true, Ordering::Release);
        self.bell.ring();
    }
}

/// The node's publishers.
pub struct Publishers {
    pub command: Publisher<'static>,
    pub diagnostics: Publisher<'static>,
    pub status: Publisher<'static>,
    /// Realtime: [`Publishers::send`] hands the outputs to the publisher thread ([`Publishers::publish_loop`]).
    pub handoff: Option<Handoff>,
}

impl Publishers {
    /// Publishes the last encoded command and diagnostics. zenoh takes owned payloads: one copy per message,
    /// made here, outside the tick's computation. Realtime: written into the hand-off slots instead (no
    /// allocation, no lock), and the publisher thread rung.
    pub fn send(&self, enc: &Encoder) -> Result<(), NodeError> {
        let (command, diagnostics) = enc.encoded();
        if let Some(h) = &self.handoff {
            if !diagnostics.is_empty() {
                h.diagnostics.write(diagnostics, b"");
            }
            h.command.write(command, b"");
            h.bell.ring();
            return Ok(());
        }
        self.command
            .put(command.to_vec())
            .wait()
            .map_err(NodeError::zenoh("publishing the command"))?;
        if !diagnostics.is_empty() {
            let _ = self.diagnostics.put(diagnostics.to_vec()).wait();
        }
        Ok(())
    }

    /// The realtime publisher thread: puts the newest command (and diagnostics) whenever rung, until
    /// [`Handoff::finish`].
    pub fn publish_loop(&self, rt_args: &crate::rt::RtArgs) {
        let Some(h) = &self.handoff else {
            return;
        };
        h.bell.register();
        let mut last_raise = std::time::Instant::now() - Duration::from_secs(1);
        let mut cmd = Record::with_capacity(OUT_SLOT_BYTES);
        let mut diag = Record::with_capacity(OUT_SLOT_BYTES);
        loop {
            let done = h.done.load(Ordering::Acquire);
            if h.command.read_newer(&mut cmd) {
                if let Err(e) = self.command.put(cmd.payload().to_vec()).wait() {
                    eprintln!("tspvc-bridge controller: publishing the command: {e}");
                } else {
                    h.commands_published.fetch_add(1, Ordering::Relaxed);
                }
            }
            if h.diagnostics.read_newer(&mut diag) {
                let _ = self.diagnostics.put(diag.payload().to_vec()).wait();
            }
            if done {
                return;
            }
            if last_raise.elapsed() >= Duration::from_millis(500) {
                // zenoh starts its link threads as peers connect.
                crate::rt::raise_zenoh_threads(rt_args);
                last_raise = std::time::Instant::now();
            }
            h.bell.wait(Duration::from_millis(10));
        }
    }

    pub fn status(&self, state: &str, message: &str) {
        let v = serde_json::json!({"node": "controller", "state": state, "message": message});
        let _ = self.status.put(v.to_string()).wait();
    }
}

/// One line of `--ticks-out`.
#[derive(Clone, Copy, Debug)]
pub struct TickLine {
    pub stamp: i64,
    pub stage: Stage,
    pub phase: Phase,
    pub q: Vector7,
    pub dq: Vector7,
    pub effort: Vector7,
    pub tau_cmd: Vector7,
    pub tau_sent: Vector7,
}

/// Writes the tick lines as CSV; the numbers are Rust's shortest text that parses back to the same bits.
pub fn write_ticks(path: &Path, lines: &[TickLine]) -> Result<(), NodeError> {
    let what = || format!("--ticks-out {}", path.display());
    let f = std::fs::File::create(path).map_err(NodeError::io(what()))?;
    let mut w = std::io::BufWriter::new(f);
    let cols = |p: &str| {
        (1..=NJ)
            .map(|i| format!("{p}{i}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let j = |v: &Vector7| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut text = format!(
        "stamp_ns,stage,phase,{},{},{},{},{}\n",
        cols("q"),
        cols("dq"),
        cols("effort"),
        cols("tau_cmd"),
        cols("tau_sent")
    );
    for l in lines {
        let stage = match l.stage {
            Stage::Approach => "approach",
            Stage::Path => "path",
        };
        let phase = match l.phase {
            Phase::Settling => "settling",
            Phase::Path => "path",
            Phase::Done => "done",
        };
        text.push_str(&format!(
            "{},{stage},{phase},{},{},{},{},{}\n",
            l.stamp,
            j(&l.q),
            j(&l.dq),
            j(&l.effort),
            j(&l.tau_cmd),
            j(&l.tau_sent)
        ));
    }
    w.write_all(text.as_bytes())
        .and_then(|()| w.flush())
        .map_err(NodeError::io(what()))
}
