//! The controller node's input assembly: joint_states, tcp_pose and tcp_twist decoded as they come (without
//! allocating), kept per stamp, and combined into one complete [`Sample`] of a stamp newer than the last one
//! stepped on. Older and re-published states are counted and dropped; malformed messages are counted, the
//! first 20 logged.

use super::report::ControllerCounters;
use crate::msgs::{decode_pose, decode_twist, parse_rotation_attachment, Joints7};
use crate::rt::{Doorbell, Record, Slot};
use crate::util::RateLog;
use nalgebra::{Matrix3, Vector3};
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};
use tspvc_controller::controller::{Measurement, TcpMeasurement};
use tspvc_controller::geometry::rotation_from_xyzw;
use tspvc_controller::model::{forward_kinematics, Data, Model, Vector7};

const NODE: &str = "tspvc-bridge controller";

/// What the zenoh callbacks hand to the node.
pub enum Inbox {
    Joint(Vec<u8>),
    /// The pose and its optional attachment (R_e bit for bit).
    Pose(Vec<u8>, Option<Vec<u8>>),
    Twist(Vec<u8>),
}

/// The kind of a state message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Joint,
    Pose,
    Twist,
}

impl Kind {
    pub const ALL: [Kind; 3] = [Kind::Joint, Kind::Pose, Kind::Twist];
}

/// Where the state messages come from: the lockstep node's channel (every message, in order), or the
/// realtime node's lock-free slots (the newest message of each kind).
pub trait Source {
    /// Hands everything waiting to `inp`; false when the source is closed.
    fn drain(&self, inp: &mut Inputs) -> bool;
    /// Waits up to `d` for a message and hands it (and anything else waiting) to `inp`; false when closed.
    fn wait(&self, inp: &mut Inputs, d: Duration) -> bool;
}

impl Source for mpsc::Receiver<Inbox> {
    fn drain(&self, inp: &mut Inputs) -> bool {
        loop {
            match self.try_recv() {
                Ok(m) => inp.take(&m),
                Err(mpsc::TryRecvError::Empty) => return true,
                Err(mpsc::TryRecvError::Disconnected) => return false,
            }
        }
    }

    fn wait(&self, inp: &mut Inputs, d: Duration) -> bool {
        match self.recv_timeout(d) {
            Ok(m) => {
                inp.take(&m);
                true
            }
            Err(RecvTimeoutError::Timeout) => true,
            Err(RecvTimeoutError::Disconnected) => false,
        }
    }
}

/// The realtime node's hand-off: zenoh's callbacks write the newest message of each kind into a slot and
/// ring the control thread.
pub struct StateSlots {
    slots: [Slot; 3],
    bell: Doorbell,
}

/// Room for one state message (with its attachment).
pub const STATE_SLOT_BYTES: usize = 4096;

impl StateSlots {
    pub fn new() -> StateSlots {
        StateSlots {
            slots: std::array::from_fn(|_| Slot::new(STATE_SLOT_BYTES)),
            bell: Doorbell::default(),
        }
    }

    /// The callbacks' side.
    pub fn put(&self, kind: Kind, payload: &[u8], attachment: &[u8]) {
        self.slots[kind as usize].write(payload, attachment);
        self.bell.ring();
    }

    /// A second reader's look at the newest message of `kind` (a seqlock has any number of readers).
    pub fn read_newer(&self, kind: Kind, r: &mut Record) -> bool {
        self.slots[kind as usize].read_newer(r)
    }

    /// Messages refused for their size (counted as malformed by the reader).
    pub fn refused(&self) -> u64 {
        self.slots.iter().map(Slot::refused).sum()
    }
}

impl Default for StateSlots {
    fn default() -> Self {
        StateSlots::new()
    }
}

/// The control thread's side of [`StateSlots`] (create it on that thread: it registers it for the bell).
pub struct SlotReader<'a> {
    slots: &'a StateSlots,
    recs: RefCell<[Record; 3]>,
}

impl<'a> SlotReader<'a> {
    pub fn new(slots: &'a StateSlots) -> SlotReader<'a> {
        slots.bell.register();
        SlotReader {
            slots,
            recs: RefCell::new(std::array::from_fn(|_| {
                Record::with_capacity(STATE_SLOT_BYTES)
            })),
        }
    }
}

impl Source for SlotReader<'_> {
    fn drain(&self, inp: &mut Inputs) -> bool {
        let mut recs = self.recs.borrow_mut();
        for k in Kind::ALL {
            let r = &mut recs[k as usize];
            if self.slots.slots[k as usize].read_newer(r) {
                inp.take_parts(k, r.payload(), r.attachment());
            }
        }
        true
    }

    fn wait(&self, inp: &mut Inputs, d: Duration) -> bool {
        self.slots.bell.wait(d);
        self.drain(inp)
    }
}

/// One complete state.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub stamp: i64,
    pub m: Measurement,
    /// The applied torque the plant reported (of its previous step).
    pub effort: Vector7,
    /// The TCP the plant reported (for the metrics); the model's FK in model mode when no pose came.
    pub p_e: Vector3<f64>,
    pub r_e: Matrix3<f64>,
}

#[derive(Default)]
struct Latest {
    joint: Option<(i64, Vector7, Vector7, Vector7)>,
    pose: Option<(i64, Vector3<f64>, Matrix3<f64>)>,
    twist: Option<(i64, Vector3<f64>, Vector3<f64>)>,
}

/// What [`Inputs::next`] found.
// Returned once per tick; boxing the sample would allocate in the control loop.
#[allow(clippy::large_enum_variant)]
pub enum Next {
    Got(Sample),
    Timeout,
    Stopped,
}

/// Why a state message was dropped.
#[derive(Debug, thiserror::Error)]
enum Malformed {
    #[error(transparent)]
    Joints(#[from] crate::msgs::JointsError),
    #[error(transparent)]
    Cdr(#[from] crate::cdr::CdrError),
    #[error("joint_states has no {0}")]
    Missing(&'static str),
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    #[error(transparent)]
    Rotation(#[from] tspvc_controller::geometry::NotUnitQuaternion),
}

/// The state messages received so far and the counters of the input side.
pub struct Inputs {
    names: Vec<String>,
    latest: Latest,
    need_tcp: bool,
    pub c: ControllerCounters,
    log: RateLog,
    /// The stamp of the last sample stepped on.
    pub last: Option<i64>,
}

fn finite(v: &[f64], what: &'static str) -> Result<(), Malformed> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Malformed::NotFinite(what))
    }
}

impl Inputs {
    /// Inputs of a robot with these joint names; `need_tcp`: a sample needs the measured TCP.
    pub fn new(names: Vec<String>, need_tcp: bool) -> Inputs {
        Inputs {
            names,
            latest: Latest::default(),
            need_tcp,
            c: ControllerCounters::default(),
            log: RateLog::new(20),
            last: None,
        }
    }

    fn joint(&mut self, b: &[u8]) -> Result<(), Malformed> {
        let js = Joints7::decode(b, &self.names)?;
        let q = js.position.ok_or(Malformed::Missing("position"))?;
        let dq = js.velocity.ok_or(Malformed::Missing("velocity"))?;
        let effort = js.effort.unwrap_or([0.0; 7]);
        finite(&q, "position")?;
        finite(&dq, "velocity")?;
        finite(&effort, "effort")?;
        let stamp = js.stamp.ns();
        if let Some(l) = self.last {
            if stamp < l {
                self.c.out_of_sequence += 1;
                return Ok(());
            }
            if stamp == l {
                self.c.duplicates += 1;
                return Ok(());
            }
        }
        if self.latest.joint.is_some_and(|j| stamp < j.0) {
            self.c.out_of_sequence += 1;
            return Ok(());
        }
        self.latest.joint = Some((stamp, q.into(), dq.into(), effort.into()));
        Ok(())
    }

    fn pose(&mut self, b: &[u8], att: Option<&[u8]>) -> Result<(), Malformed> {
        let (stamp, p, q) = decode_pose(b)?;
        let r = match att.and_then(parse_rotation_attachment) {
            Some(r) => r,
            None => rotation_from_xyzw(&q, "tcp_pose orientation")?,
        };
        finite(&p, "tcp_pose position")?;
        let stamp = stamp.ns();
        if self.latest.pose.map_or(true, |x| x.0 <= stamp) {
            self.latest.pose = Some((stamp, p.into(), r));
        }
        Ok(())
    }

    fn twist(&mut self, b: &[u8]) -> Result<(), Malformed> {
        let (stamp, v, w) = decode_twist(b)?;
        finite(&v, "tcp_twist")?;
        finite(&w, "tcp_twist")?;
        let stamp = stamp.ns();
        if self.latest.twist.map_or(true, |x| x.0 <= stamp) {
            self.latest.twist = Some((stamp, v.into(), w.into()));
        }
        Ok(())
    }

    /// Takes one message (no allocation unless it is malformed and logged).
    pub fn take(&mut self, msg: &Inbox) {
        match msg {
            Inbox::Joint(b) => self.take_parts(Kind::Joint, b, None),
            Inbox::Pose(b, att) => self.take_parts(Kind::Pose, b, att.as_deref()),
            Inbox::Twist(b) => self.take_parts(Kind::Twist, b, None),
        }
    }

    /// Takes one message of `kind`: its payload and attachment.
    pub fn take_parts(&mut self, kind: Kind, b: &[u8], att: Option<&[u8]>) {
        let r = match kind {
            Kind::Joint => self.joint(b),
            Kind::Pose => self.pose(b, att),
            Kind::Twist => self.twist(b),
        };
        if let Err(e) = r {
            self.c.malformed += 1;
            self.log
                .log(NODE, || format!("malformed state message dropped: {e}"));
        }
    }

    /// The complete state of the newest joint stamp, if its TCP (when needed) has come too.
    pub fn complete(&self, model: &Model, data: &mut Data) -> Option<Sample> {
        let (stamp, q, dq, effort) = self.latest.joint?;
        if self.last.is_some_and(|l| stamp <= l) {
            return None;
        }
        let pose = self.latest.pose.filter(|p| p.0 == stamp);
        let twist = self.latest.twist.filter(|t| t.0 == stamp);
        let tcp = match (pose, twist) {
            (Some(p), Some(t)) => Some(TcpMeasurement {
                p: p.1,
                r: p.2,
                v: t.1,
                w: t.2,
            }),
            _ => None,
        };
        if self.need_tcp && tcp.is_none() {
            return None;
        }
        let (p_e, r_e) = match (&tcp, pose) {
            (Some(t), _) => (t.p, t.r),
            (None, Some(p)) => (p.1, p.2),
            (None, None) => {
                let f = forward_kinematics(model, data, &q);
                (f.p, f.r)
            }
        };
        Some(Sample {
            stamp,
            m: Measurement {
                q,
                dq,
                tcp: if self.need_tcp { tcp } else { None },
            },
            effort,
            p_e,
            r_e,
        })
    }

    /// The next complete state newer than the last one stepped on, waiting on `rx` until `deadline`.
    pub fn next(
        &mut self,
        rx: &dyn Source,
        deadline: Instant,
        stop: &AtomicBool,
        model: &Model,
        data: &mut Data,
    ) -> Next {
        loop {
            // Take everything that is there, so that the newest state is used.
            if !rx.drain(self) {
                return Next::Stopped;
            }
            if let Some(s) = self.complete(model, data) {
                return Next::Got(s);
            }
            if stop.load(Ordering::SeqCst) {
                return Next::Stopped;
            }
            let now = Instant::now();
            if now >= deadline {
                return Next::Timeout;
            }
            if !rx.wait(self, (deadline - now).min(Duration::from_millis(20))) {
                return Next::Stopped;
            }
        }
    }

    /// Forgets everything received (after a reset), emptying `rx`.
    pub fn clear(&mut self, rx: &dyn Source) {
        rx.drain(self);
        self.latest = Latest::default();
        self.last = None;
    }

    /// Forgets the states received (keeping the stamp of the last one stepped on).
    pub fn forget_states(&mut self) {
        self.latest = Latest::default();
    }

    /// Whether a joint state has come at all.
    pub fn any_state(&self) -> bool {
        self.latest.joint.is_some()
    }
}
