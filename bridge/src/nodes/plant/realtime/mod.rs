//! The plant's realtime mode: the 1 kHz work on a thread of its own ([`crate::rt`]: SCHED_FIFO where
//! permitted, memory locked, optionally pinned), with the robot's rules for commands that do not come.
//!
//! Three kinds of threads, and no lock between the real-time one and zenoh:
//! - zenoh's callback threads copy each effort_command with its arrival time into a [`Slot`];
//! - the **real-time thread** waits for the absolute deadline of each tick, reads the newest command, steps
//!   the plant, encodes the new state into three slots and rings the publisher;
//! - the **publisher thread** puts those states, the status and the reset replies into zenoh, and prints
//!   the node's events.
//!
//! The rules of the robot's control interface (a Panda under libfranka): the command of a tick answers the
//! state of the previous tick; when it is not there at the tick, the last torque is held and the tick
//! counted missed; 20 missed in a row → the safe stop (gravity compensation with joint damping), reported
//! as the robot's `communication_constraints_violation`; the share of the last 100 ticks whose command came
//! in time is `success_rate` in status/plant (libfranka's `control_command_success_rate`). A new stream of
//! commands after a safe stop is a new control session: the safe command is released by the first command
//! that answers the current state.

mod publisher;

use self::publisher::{publish_loop, Snapshot, SNAPSHOT_BYTES};
use super::core::PlantCore;
use super::{Inbox, Pubs, NODE};
use crate::error::NodeError;
use crate::rt::{self, Doorbell, Record, RtArgs, RtReport, Slot};
use crate::util::Window;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::time::{Duration, Instant};
use tspvc_controller::model::Vector7;
use zenoh::query::Query;

/// The control period of the simulated robot (one for both loops).
pub use super::clock::PERIOD;
/// Missed ticks in a row that stop the robot (libfranka: 20).
pub const MAX_MISSED_IN_A_ROW: u32 = 20;
/// The window of the success rate (libfranka: the last 100 commands).
pub const SUCCESS_WINDOW: u32 = 100;
/// Room for one message in a hand-off slot (a JointState of seven joints with names is ~400 bytes).
pub const SLOT_BYTES: usize = 4096;

/// What the threads share.
pub struct Shared {
    /// The newest effort_command, its arrival (ns since `epoch`) attached.
    pub command: Slot,
    /// Commands received by the callback (some are superseded in the slot before a tick reads them).
    pub received: AtomicU64,
    pub epoch: Instant,
    joint_states: Slot,
    tcp_pose: Slot,
    tcp_twist: Slot,
    /// The status snapshot of the last tick (counters as little-endian words).
    status: Slot,
    /// Rung by the real-time thread after each tick.
    publisher: Doorbell,
    /// Messages put by the publisher thread while a subscriber matched, per state key (joint_states,
    /// tcp_pose, tcp_twist).
    pub published: [AtomicU64; 3],
    /// The real-time thread has ended.
    done: AtomicBool,
    /// The controller said on status/controller that its session is over (finished, stopped, error).
    pub session_ended: AtomicBool,
}

impl Shared {
    pub fn new() -> Shared {
        Shared {
            command: Slot::new(SLOT_BYTES),
            received: AtomicU64::new(0),
            epoch: Instant::now(),
            joint_states: Slot::new(SLOT_BYTES),
            tcp_pose: Slot::new(SLOT_BYTES),
            tcp_twist: Slot::new(SLOT_BYTES),
            status: Slot::new(SLOT_BYTES),
            publisher: Doorbell::default(),
            published: Default::default(),
            done: AtomicBool::new(false),
            session_ended: AtomicBool::new(false),
        }
    }

    /// The callback of status/controller: a controller that ends its session ends the command stream
    /// without a fault (as a libfranka motion that returns `MotionFinished`).
    pub fn controller_status(&self, bytes: &[u8]) {
        let state = serde_json::from_slice::<serde_json::Value>(bytes)
            .ok()
            .and_then(|v| v.get("state").and_then(|s| s.as_str().map(str::to_owned)));
        if matches!(state.as_deref(), Some("finished" | "stopped" | "error")) {
            self.session_ended.store(true, Ordering::Release);
        }
    }

    /// The callback's side: the command bytes and their arrival time into the slot.
    pub fn command_arrived(&self, bytes: &[u8]) {
        let ns = self.epoch.elapsed().as_nanos() as u64;
        self.received.fetch_add(1, Ordering::Relaxed);
        self.command.write(bytes, &ns.to_le_bytes());
    }

    pub fn published(&self) -> Published {
        let n = |i: usize| self.published[i].load(Ordering::Relaxed);
        Published {
            joint_states: n(0),
            tcp_pose: n(1),
            tcp_twist: n(2),
        }
    }
}

impl Default for Shared {
    fn default() -> Self {
        Shared::new()
    }
}

/// What the real-time thread tells the publisher thread, besides the states (rare; printed and put there).
pub enum Event {
    Safe(&'static str),
    Released,
    CommunicationError,
    SessionEnded,
    /// The request, and the position with the reset state's joint_states or why it was refused.
    Reset(Query, Result<(Vector7, Vec<u8>), String>),
}

/// The state messages the publisher thread put (from the first time a subscriber matched each key).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Published {
    pub joint_states: u64,
    pub tcp_pose: u64,
    pub tcp_twist: u64,
}

/// The counters of the realtime rules, beside the plant's.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct RtCounters {
    /// Ticks whose command had not come (the last torque was held).
    pub missed: u64,
    /// The longest run of consecutive missed ticks (a run ends with a command in time, the safe stop, or
    /// the end of the node).
    pub longest_miss_run: u32,
    /// Safe stops for 20 missed ticks in a row (the robot's communication_constraints_violation).
    pub communication_errors: u64,
    /// Share of the last 100 ticks (with a command expected) whose command came in time.
    pub success_rate: f64,
    /// Messages on effort_command that zenoh delivered (each is then applied, late, out of sequence,
    /// malformed, or superseded).
    pub received: u64,
    /// Commands that a newer one replaced in the hand-off slot before a tick read them.
    pub superseded: u64,
    /// States the publisher thread did not put because a newer one was ready (it fell behind).
    pub states_not_published: u64,
}

/// The real-time thread's work of a tick, between the deadline waits: the robot's rules applied to the
/// newest command, the step, the hand-off. Allocation-free (`bridge/tests/tick_alloc.rs`).
pub struct RtPlant {
    held: Vector7,
    held_stamp: Option<i64>,
    flowing: bool,
    safe: bool,
    last_command: Instant,
    in_a_row: u32,
    /// The last 100 ticks with a command expected: bit set = it came in time.
    window: u128,
    window_len: u32,
    rec: Record,
    pub c: RtCounters,
    timeout: Duration,
    refuse_reset: bool,
    events: Sender<Event>,
    /// This tick's event, sent after the hand-off so that the status the publisher then puts is this
    /// tick's.
    pending: Option<Event>,
}

impl RtPlant {
    /// The rules with the safe command engaged until commands flow; `timeout`: no command for this long →
    /// the safe stop too. The receiver gets the events.
    pub fn new(
        core: &mut PlantCore,
        timeout: Duration,
        refuse_reset: bool,
    ) -> (RtPlant, Receiver<Event>) {
        let (events, rx) = mpsc::channel();
        let p = RtPlant {
            held: core.safe_torque(),
            held_stamp: None,
            flowing: false,
            safe: true,
            last_command: Instant::now(),
            in_a_row: 0,
            window: 0,
            window_len: 0,
            rec: Record::with_capacity(SLOT_BYTES),
            c: RtCounters::default(),
            timeout,
            refuse_reset,
            events,
            pending: None,
        };
        (p, rx)
    }

    /// Commands flow and the safe command is off.
    pub fn commanded(&self) -> bool {
        self.flowing && !self.safe
    }

    /// A reset request: the plant put at rest at the requested position (true), or refused. The reply goes
    /// to the publisher thread.
    pub fn reset(&mut self, core: &mut PlantCore, q: Query) -> bool {
        if self.refuse_reset {
            core.c.resets_refused += 1;
            let _ = self
                .events
                .send(Event::Reset(q, Err(super::RESET_REFUSED.into())));
            return false;
        }
        let payload = q
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let r = core.apply_reset(&payload).map(|pos| {
            self.flowing = false;
            self.safe = true;
            self.held_stamp = None;
            self.in_a_row = 0;
            // A reset is rare: the reply's copy of the state may allocate.
            (pos, core.state().joint_states.to_vec())
        });
        let ok = r.is_ok();
        let _ = self.events.send(Event::Reset(q, r));
        ok
    }

    /// One tick at `now`: the newest command, the end of the controller's session, the rules, the step with
    /// the held (or the safe) torque, the new state handed to the publisher.
    pub fn tick(
        &mut self,
        core: &mut PlantCore,
        shared: &Shared,
        now: Instant,
    ) -> Result<(), NodeError> {
        self.take_command(core, shared);
        if shared.session_ended.swap(false, Ordering::Acquire) && self.flowing {
            // The controller ended its session: the safe command holds the arm. The ticks between its last
            // command and this notice were the end of the stream, not missed commands.
            self.c.missed -= self.in_a_row as u64;
            core.c.missed -= self.in_a_row as u64;
            self.window_len = 0;
            self.flowing = false;
            self.safe = true;
            self.in_a_row = 0;
            self.pending = Some(Event::SessionEnded);
        }
        self.rules(core, now);
        let tau = if self.safe {
            core.c.safe_steps += 1;
            core.safe_torque()
        } else {
            self.held
        };
        core.step(&tau)?;
        self.hand_off(core, shared);
        if let Some(e) = self.pending.take() {
            let _ = self.events.send(e);
        }
        Ok(())
    }

    /// The newest command, if one came since the last tick: matched to a published state, held when newer
    /// than the one held.
    fn take_command(&mut self, core: &mut PlantCore, shared: &Shared) {
        let before = self.rec.seq;
        if !shared.command.read_newer(&mut self.rec) {
            return;
        }
        // Sequence numbers advance by 2 per write: the writes between two reads, less the one read.
        self.c.superseded += ((self.rec.seq - before) / 2).saturating_sub(1);
        let arrived_ns = self
            .rec
            .attachment()
            .and_then(|a| <[u8; 8]>::try_from(a).ok())
            .map_or(0, u64::from_le_bytes);
        let arrived = shared.epoch + Duration::from_nanos(arrived_ns);
        let Some((stamp, tau, age)) = core.accept_command_at(self.rec.payload(), arrived) else {
            return;
        };
        if age > 0 {
            core.c.late += 1;
        }
        if self.held_stamp.map_or(true, |h| stamp > h) {
            self.held = tau;
            self.held_stamp = Some(stamp);
            self.last_command = arrived;
            self.flowing = true;
            if self.safe && stamp == core.stamp_ns {
                // A new control session: the first command that answers the current state.
                self.safe = false;
                self.in_a_row = 0;
                self.pending = Some(Event::Released);
            }
        }
    }

    /// The robot's rules at a tick: a missed command counted (the last torque held), 20 in a row or the
    /// command timeout → the safe stop; the success rate.
    fn rules(&mut self, core: &mut PlantCore, now: Instant) {
        if !self.commanded() {
            return;
        }
        let on_time = self.held_stamp == Some(core.stamp_ns);
        self.window = (self.window << 1) | on_time as u128;
        self.window_len = (self.window_len + 1).min(SUCCESS_WINDOW);
        let mask = (1u128 << self.window_len) - 1;
        self.c.success_rate = (self.window & mask).count_ones() as f64 / self.window_len as f64;
        if on_time {
            self.c.longest_miss_run = self.c.longest_miss_run.max(self.in_a_row);
            self.in_a_row = 0;
            return;
        }
        self.c.missed += 1;
        core.c.missed += 1;
        self.in_a_row += 1;
        if self.in_a_row >= MAX_MISSED_IN_A_ROW {
            self.c.longest_miss_run = self.c.longest_miss_run.max(self.in_a_row);
            self.c.communication_errors += 1;
            core.c.safe_events += 1;
            self.safe = true;
            self.pending = Some(Event::CommunicationError);
        } else if now >= self.last_command + self.timeout {
            core.c.safe_events += 1;
            self.safe = true;
            let _ = self
                .events
                .send(Event::Safe("no command within the command timeout"));
        }
    }

    /// The end of the node: a run of misses still going counts too.
    pub fn finish(&mut self) -> RtCounters {
        if self.commanded() {
            self.c.longest_miss_run = self.c.longest_miss_run.max(self.in_a_row);
        }
        self.c
    }

    /// The state and the status snapshot into their slots, the publisher rung.
    pub fn hand_off(&self, core: &mut PlantCore, shared: &Shared) {
        let (tk, c) = (self, &self.c);
        let s = core.state();
        shared.joint_states.write(s.joint_states, b"");
        shared.tcp_pose.write(s.tcp_pose, s.tcp_pose_attachment);
        shared.tcp_twist.write(s.tcp_twist, b"");
        core.published();
        let state = if core.plant.stopped.is_some() {
            3
        } else if tk.safe && tk.flowing {
            2
        } else if tk.flowing {
            1
        } else {
            0
        };
        let snap = Snapshot {
            counters: core.c.clone(),
            rt: *c,
            state,
            stamp_ns: core.stamp_ns,
        };
        let mut words = [0u8; SNAPSHOT_BYTES];
        snap.encode(&mut words);
        shared.status.write(&words, b"");
        shared.publisher.ring();
    }
}

/// Runs the realtime plant until `stop` or `duration`: the real-time thread and the publisher thread,
/// the zenoh callbacks feeding `shared` and `resets`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn serve(
    core: &mut PlantCore,
    pubs: &Pubs,
    shared: &Shared,
    resets: Receiver<Inbox>,
    timeout: Duration,
    refuse_reset: bool,
    rt_args: &RtArgs,
    duration: Option<f64>,
    stop: &AtomicBool,
    robot: &str,
) -> Result<(RtReport, RtCounters, Window), NodeError> {
    let (mut rp, events) = RtPlant::new(core, timeout, refuse_reset);
    std::thread::scope(|s| {
        let publisher = std::thread::Builder::new()
            .name("plant-publisher".into())
            .spawn_scoped(s, || {
                rt::enter_helper(rt_args);
                publish_loop(pubs, shared, events, robot, rt_args)
            })
            .map_err(NodeError::io("starting the publisher thread"))?;
        let r = std::thread::Builder::new()
            .name("plant-rt".into())
            .spawn_scoped(s, move || {
                let report = rt::enter(rt_args, NODE);
                eprintln!("{NODE}: 1 kHz thread: {}", report.line());
                let mut jitter = Window::new(1 << 16);
                let r = rt_loop(&mut rp, core, shared, &resets, duration, stop, &mut jitter);
                shared.done.store(true, Ordering::Release);
                shared.publisher.ring();
                rt::leave(report.clone());
                r.map(|()| (report, rp.finish(), jitter))
            })
            .map_err(NodeError::io("starting the real-time thread"))?
            .join()
            .unwrap_or_else(|_| Err(NodeError::Internal("the real-time thread panicked".into())));
        shared.done.store(true, Ordering::Release);
        shared.publisher.ring();
        let _ = publisher.join();
        r
    })
}

/// The 1 kHz loop: absolute deadlines, the resets, the ticks.
fn rt_loop(
    rp: &mut RtPlant,
    core: &mut PlantCore,
    shared: &Shared,
    resets: &Receiver<Inbox>,
    duration: Option<f64>,
    stop: &AtomicBool,
    jitter: &mut Window,
) -> Result<(), NodeError> {
    let start = Instant::now();
    let mut next = start + PERIOD;
    rp.hand_off(core, shared);
    while !(stop.load(Ordering::Relaxed)
        || duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d))
    {
        let late = rt::wait_until(next);
        let now = Instant::now();
        jitter.push(late.as_secs_f64() * 1e6);
        if late >= PERIOD {
            core.c.overruns += 1;
        }
        let mut was_reset = false;
        while let Ok(Inbox::Reset(q)) = resets.try_recv() {
            was_reset |= rp.reset(core, q);
        }
        if was_reset {
            // The reset state is this tick's state: handed over, no step.
            rp.hand_off(core, shared);
        } else {
            rp.tick(core, shared, now)?;
            if let Some(st) = core.plant.stopped {
                return Err(NodeError::SafetyStop(st.describe()));
            }
        }
        next += PERIOD;
        if now > next + PERIOD * 100 {
            // A long stall (the process was stopped): resynchronise instead of catching up.
            next = now + PERIOD;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::CdrWriter;
    use crate::msgs::{Joints7, Time};
    use crate::nodes::plant::core::Mode;
    use tspvc_controller::model::Model;
    use tspvc_plant_sim::plant::{Plant, PlantConfig};

    fn setup() -> (PlantCore, Shared, RtPlant, Receiver<Event>) {
        let m = Model::panda();
        let plant = Plant::new(&m, PlantConfig::default(), m.ready).unwrap();
        let mut core = PlantCore::new(plant, m, Mode::Realtime, 5.0);
        let (rp, ev) = RtPlant::new(&mut core, Duration::from_millis(100), false);
        (core, Shared::new(), rp, ev)
    }

    /// The controller's answer to the current state: τ = `tau` on every joint.
    fn answer(core: &PlantCore, shared: &Shared, tau: f64) {
        let mut w = CdrWriter::new();
        Joints7 {
            stamp: Time::from_ns(core.stamp_ns),
            position: None,
            velocity: None,
            effort: Some([tau; 7]),
        }
        .encode_into(&mut w, "", core.names());
        shared.command_arrived(w.bytes());
    }

    fn tick(core: &mut PlantCore, shared: &Shared, rp: &mut RtPlant) {
        rp.hand_off(core, shared);
        rp.tick(core, shared, Instant::now()).unwrap();
    }

    #[test]
    fn a_missed_command_holds_the_last_torque_and_twenty_stop_the_robot() {
        let (mut core, shared, mut rp, ev) = setup();
        // Waiting: the safe command, nothing missed.
        tick(&mut core, &shared, &mut rp);
        assert!(!rp.commanded());
        for _ in 0..50 {
            answer(&core, &shared, 1.5);
            tick(&mut core, &shared, &mut rp);
        }
        assert!(rp.commanded());
        assert!(matches!(ev.try_recv(), Ok(Event::Released)));
        assert_eq!((rp.c.missed, rp.c.success_rate), (0, 1.0));
        assert_eq!(core.plant.tau_applied, Vector7::repeat(1.5));
        // Commands stop: 19 ticks hold 1.5 N m, the 20th is the robot's communication error.
        for k in 1..=19 {
            tick(&mut core, &shared, &mut rp);
            assert!(rp.commanded(), "tick {k}");
            assert_eq!(core.plant.tau_applied, Vector7::repeat(1.5), "tick {k}");
        }
        assert_eq!(rp.c.missed, 19);
        assert!((rp.c.success_rate - 50.0 / 69.0).abs() < 1e-12);
        tick(&mut core, &shared, &mut rp);
        assert!(!rp.commanded());
        assert!(matches!(ev.try_recv(), Ok(Event::CommunicationError)));
        assert_eq!((rp.c.missed, rp.c.communication_errors), (20, 1));
        assert_eq!(rp.c.longest_miss_run, 20);
        assert_ne!(
            core.plant.tau_applied,
            Vector7::repeat(1.5),
            "the safe command"
        );
        // A new session: released by the first command answering the current state.
        answer(&core, &shared, -0.5);
        tick(&mut core, &shared, &mut rp);
        assert!(rp.commanded());
        assert_eq!(core.plant.tau_applied, Vector7::repeat(-0.5));
        // A short gap is held and counted; a command in time ends the run.
        tick(&mut core, &shared, &mut rp);
        tick(&mut core, &shared, &mut rp);
        answer(&core, &shared, 0.25);
        tick(&mut core, &shared, &mut rp);
        assert_eq!((rp.c.missed, rp.c.communication_errors), (22, 1));
        assert_eq!(rp.finish().longest_miss_run, 20);
    }

    #[test]
    fn a_command_for_an_older_state_is_late_and_the_end_of_a_session_is_not_missed() {
        let (mut core, shared, mut rp, _ev) = setup();
        for _ in 0..10 {
            answer(&core, &shared, 1.0);
            tick(&mut core, &shared, &mut rp);
        }
        // An answer to the state before the current one: late, and the tick is missed.
        let old = core.stamp_ns;
        tick(&mut core, &shared, &mut rp);
        let mut w = CdrWriter::new();
        Joints7 {
            stamp: Time::from_ns(old),
            position: None,
            velocity: None,
            effort: Some([2.0; 7]),
        }
        .encode_into(&mut w, "", core.names());
        shared.command_arrived(w.bytes());
        tick(&mut core, &shared, &mut rp);
        assert_eq!((core.c.late, rp.c.missed), (1, 2));
        // Garbage is counted and changes nothing.
        shared.command_arrived(b"\x00\x01\x00\x00not a JointState");
        tick(&mut core, &shared, &mut rp);
        assert_eq!((core.c.malformed, rp.c.missed), (1, 3));
        // The controller says it finished: the trailing misses were the end of the stream.
        shared.controller_status(br#"{"node":"controller","state":"finished","message":"x"}"#);
        tick(&mut core, &shared, &mut rp);
        assert!(!rp.commanded());
        assert_eq!(rp.c.missed, 0);
        // A status that is not the end, or not JSON, changes nothing.
        shared.controller_status(br#"{"state":"path"}"#);
        shared.controller_status(b"\xff");
        assert!(!shared.session_ended.load(Ordering::Relaxed));
    }

    #[test]
    fn a_status_snapshot_survives_the_hand_off() {
        let mut s = Snapshot::default();
        s.counters.steps = 12345;
        s.counters.rate_limited_steps = 7;
        s.rt.success_rate = 0.97;
        s.rt.longest_miss_run = 4;
        s.state = 2;
        s.stamp_ns = -5;
        let mut b = [0u8; SNAPSHOT_BYTES];
        s.encode(&mut b);
        let d = Snapshot::decode(&b).unwrap();
        assert_eq!(d.words(), s.words());
        assert_eq!(d.state_name(), "safe");
        assert!(Snapshot::decode(&b[1..]).is_none());
    }
}
