//! `tspvc-bridge plant`: the simulated Panda as a zenoh node. It publishes its state (joint_states,
//! tcp_pose, tcp_twist), applies the torques of effort_command, serves the reset queryable, and falls back to
//! the safe command (gravity compensation with joint damping) when commands stop.
//!
//! * `--lockstep` (default): one plant step per command that answers the current state (its stamp equals the
//!   state's). Simulated time stands still between commands; the state is re-published every
//!   `--republish-ms` while no command comes, so a controller that starts later finds it.
//! * `--realtime`: one step per millisecond of wall clock; the latest command is held. Commands answering an
//!   older state than the last published are counted late; ticks whose command did not arrive in time are
//!   counted missed; ticks that started more than one period late are counted overruns.
//!
//! Both modes apply the safe command τ = ĝ(q) − D q̇ (ĝ on the nominal model, clamped to the torque limits)
//! once commands have flowed and none has come for `--command-timeout-ms`, and report it (stderr and
//! status/plant); in lockstep the plant then runs at 1 kHz wall clock until commands answer its state again.

use crate::cdr::CdrWriter;
use crate::msgs::{
    rotation_attachment, Header, JointState, PoseStamped, Time, TwistStamped, TYPE_JOINT_STATE,
    TYPE_POSE_STAMPED, TYPE_TWIST_STAMPED,
};
use crate::protocol::{cdr_encoding, json_encoding, Keys, FRAME_BASE};
use crate::session::{self, CommonArgs, Role};
use crate::util::{clamp_torque, joint_names, stop_flag, wall_ns, LatencyStats, RateLog};
use anyhow::{anyhow, Context};
use serde::Serialize;
use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};
use tspvc::ik::PANDA_QR;
use tspvc::model::{gravity, Data, Model, Vector7, NJ};
use tspvc_sim::plant::{Plant, PlantConfig};
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::Wait;

const NODE: &str = "tspvc-bridge plant";
const PERIOD: Duration = Duration::from_millis(1);
const STATUS_PERIOD: Duration = Duration::from_millis(100);
/// How many published states are remembered to match commands to (RTT, lateness).
const HISTORY: usize = 2048;

/// The plant node's options.
#[derive(Clone, Debug, clap::Args)]
pub struct PlantArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// One step per command (deterministic; the default).
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// One step per millisecond of wall clock, the latest command held.
    #[arg(long)]
    pub realtime: bool,
    /// The paper's scenario: 1 (plant masses nominal) or 2 (masses x 1.1).
    #[arg(long)]
    pub scenario: Option<u8>,
    /// Plant masses and inertias x this (overrides --scenario).
    #[arg(long)]
    pub mass_scale: Option<f64>,
    /// Plant lengths x this.
    #[arg(long)]
    pub length_scale: Option<f64>,
    /// Add Gaz et al. joint friction.
    #[arg(long)]
    pub friction: bool,
    /// Start configuration, seven comma-separated angles (rad); the Panda's ready pose `qr` when absent.
    #[arg(long, value_name = "Q1,..,Q7", allow_hyphen_values = true)]
    pub q0: Option<String>,
    /// Refuse reset requests (answer them with an error, as a real robot's gateway may).
    #[arg(long)]
    pub refuse_reset: bool,
    /// Serve no reset queryable at all (a gateway that knows nothing of reset).
    #[arg(long, conflicts_with = "refuse_reset")]
    pub no_reset_service: bool,
    /// Apply the safe command when no command arrived for this long (ms).
    #[arg(long, default_value_t = 100.0)]
    pub command_timeout_ms: f64,
    /// Joint damping D of the safe command (N m s/rad).
    #[arg(long, default_value_t = 5.0)]
    pub safe_damping: f64,
    /// Lockstep: re-publish the state this often (ms) while no command comes.
    #[arg(long, default_value_t = 50.0)]
    pub republish_ms: f64,
    /// Stop after this many seconds of wall clock (default: run until SIGINT).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// The counters of the plant node (printed as JSON at exit and published on status/plant).
#[derive(Clone, Debug, Default, Serialize)]
pub struct PlantCountersJson {
    pub steps: u64,
    /// Commands applied.
    pub commands: u64,
    /// Commands clamped to the torque limits.
    pub clamped: u64,
    /// Messages on effort_command that did not decode or were not 7 finite torques.
    pub malformed: u64,
    /// Commands answering no state the plant published recently (lockstep: not the current one).
    pub out_of_sequence: u64,
    /// Realtime: commands that answered an older state than the latest published.
    pub late: u64,
    /// Realtime: ticks at which the command answering the previous state had not arrived.
    pub missed: u64,
    /// Realtime: ticks that started more than one period late.
    pub overruns: u64,
    /// Times the safe command was engaged, and steps run with it.
    pub safe_events: u64,
    pub safe_steps: u64,
    pub resets: u64,
    pub resets_refused: u64,
    pub republished: u64,
    /// Steps whose commanded torque the actuator saturated (plant-sim's counter).
    pub saturated_steps: u64,
}

/// The plant node's status message and exit summary.
#[derive(Clone, Debug, Serialize)]
pub struct PlantStatus {
    pub node: &'static str,
    pub robot: String,
    pub mode: &'static str,
    /// waiting (no command yet), running, safe.
    pub state: &'static str,
    /// The current state's stamp (ns).
    pub stamp_ns: i64,
    pub counters: PlantCountersJson,
    /// State published → command answering it received (wall clock).
    pub rtt: LatencyStats,
    /// Set when the node stopped on an error.
    pub error: Option<String>,
}

enum Inbox {
    Command(Vec<u8>),
    Reset(Query),
}

struct Pubs {
    joint_states: Publisher<'static>,
    tcp_pose: Publisher<'static>,
    tcp_twist: Publisher<'static>,
    status: Publisher<'static>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    Lockstep,
    Realtime,
}

struct Node {
    keys: Keys,
    mode: Mode,
    plant: Plant,
    nominal: Model,
    data: Data,
    names: Vec<String>,
    pubs: Pubs,
    w: CdrWriter,
    stamp_ns: i64,
    /// (stamp, when published) of recent states, oldest first.
    history: VecDeque<(i64, Instant)>,
    rtt_us: Vec<f64>,
    c: PlantCountersJson,
    /// Commands have flowed since the start or the last reset.
    flowing: bool,
    safe: bool,
    last_command: Instant,
    refuse_reset: bool,
    timeout: Duration,
    damping: f64,
    log_bad: RateLog,
    log_seq: RateLog,
    last_status: Instant,
}

/// A command decoded and checked: the stamp it answers and τ in the plant's joint order.
fn parse_command(bytes: &[u8], names: &[String]) -> Result<(i64, Vector7), String> {
    let m = JointState::decode(bytes).map_err(|e| e.to_string())?;
    if m.effort.len() != NJ {
        return Err(format!(
            "effort has {} entries, expected {NJ}",
            m.effort.len()
        ));
    }
    let mut tau = Vector7::zeros();
    if m.name.is_empty() {
        tau.copy_from_slice(&m.effort);
    } else {
        if m.name.len() != NJ {
            return Err(format!("name has {} entries, expected {NJ}", m.name.len()));
        }
        let mut seen = [false; NJ];
        for (k, n) in m.name.iter().enumerate() {
            let i = names
                .iter()
                .position(|x| x == n)
                .ok_or_else(|| format!("unknown joint name \"{n}\""))?;
            if seen[i] {
                return Err(format!("joint name \"{n}\" given twice"));
            }
            seen[i] = true;
            tau[i] = m.effort[k];
        }
    }
    if let Some(i) = (0..NJ).find(|&i| !tau[i].is_finite()) {
        return Err(format!(
            "torque of joint {} is not finite ({})",
            i + 1,
            tau[i]
        ));
    }
    Ok((m.header.stamp.ns(), tau))
}

/// The reset request: position (7, inside the limits), velocity (empty or 7).
fn parse_reset(bytes: &[u8], model: &Model) -> Result<(Vector7, Vector7), String> {
    let m = JointState::decode(bytes).map_err(|e| e.to_string())?;
    if m.position.len() != NJ {
        return Err(format!(
            "position has {} entries, expected {NJ}",
            m.position.len()
        ));
    }
    let q = Vector7::from_column_slice(&m.position);
    let dq = match m.velocity.len() {
        0 => Vector7::zeros(),
        NJ => Vector7::from_column_slice(&m.velocity),
        n => return Err(format!("velocity has {n} entries, expected 0 or {NJ}")),
    };
    if q.iter().chain(dq.iter()).any(|v| !v.is_finite()) {
        return Err("position and velocity must be finite".into());
    }
    if let Some((i, v)) = model.first_outside_limits(&q) {
        return Err(format!("joint {} at {v} rad is outside its limits", i + 1));
    }
    Ok((q, dq))
}

impl Node {
    fn state_msg(&self) -> JointState {
        JointState {
            header: Header {
                stamp: Time::from_ns(self.stamp_ns),
                frame_id: String::new(),
            },
            name: self.names.clone(),
            position: self.plant.q.as_slice().to_vec(),
            velocity: self.plant.dq.as_slice().to_vec(),
            effort: self.plant.tau_applied.as_slice().to_vec(),
        }
    }

    /// Publishes joint_states, tcp_pose (with the exact rotation as attachment) and tcp_twist.
    fn publish_state(&mut self) -> anyhow::Result<()> {
        let m = self.plant.measure();
        let Some(tcp) = m.tcp else {
            return Err(anyhow!("the plant measured no TCP"));
        };
        let header = Header {
            stamp: Time::from_ns(self.stamp_ns),
            frame_id: FRAME_BASE.into(),
        };
        self.state_msg().encode_into(&mut self.w);
        let put = |p: &Publisher<'static>, b: &[u8]| p.put(b.to_vec()).wait();
        put(&self.pubs.joint_states, self.w.bytes()).map_err(|e| anyhow!("{e}"))?;
        PoseStamped::from_matrix(header.clone(), &tcp.p, &tcp.r).encode_into(&mut self.w);
        self.pubs
            .tcp_pose
            .put(self.w.bytes().to_vec())
            .attachment(rotation_attachment(&tcp.r).to_vec())
            .wait()
            .map_err(|e| anyhow!("{e}"))?;
        TwistStamped {
            header,
            linear: [tcp.v.x, tcp.v.y, tcp.v.z],
            angular: [tcp.w.x, tcp.w.y, tcp.w.z],
        }
        .encode_into(&mut self.w);
        put(&self.pubs.tcp_twist, self.w.bytes()).map_err(|e| anyhow!("{e}"))?;
        // The round-trip time counts from the latest publication of a state (re-publications included).
        match self.history.back_mut() {
            Some(h) if h.0 == self.stamp_ns => h.1 = Instant::now(),
            _ => {
                if self.history.len() == HISTORY {
                    self.history.pop_front();
                }
                self.history.push_back((self.stamp_ns, Instant::now()));
            }
        }
        Ok(())
    }

    fn safe_torque(&mut self) -> Vector7 {
        let mut tau =
            gravity(&self.nominal, &mut self.data, &self.plant.q) - self.plant.dq * self.damping;
        if tau.iter().any(|v| !v.is_finite()) {
            tau = Vector7::zeros();
        }
        clamp_torque(&mut tau, &self.nominal.limits);
        tau
    }

    fn step(&mut self, tau: &Vector7) -> anyhow::Result<()> {
        self.plant.step(tau).context("plant step")?;
        self.c.steps += 1;
        self.c.saturated_steps = self.plant.counters.saturated_steps;
        self.stamp_ns = match self.mode {
            Mode::Lockstep => Time::from_secs(self.plant.t).ns(),
            Mode::Realtime => wall_ns().max(self.stamp_ns + 1),
        };
        self.publish_state()
    }

    fn state_name(&self) -> &'static str {
        if self.safe {
            "safe"
        } else if self.flowing {
            "running"
        } else {
            "waiting"
        }
    }

    fn status(&self, error: Option<String>) -> PlantStatus {
        PlantStatus {
            node: "plant",
            robot: self.keys.robot.clone(),
            mode: match self.mode {
                Mode::Lockstep => "lockstep",
                Mode::Realtime => "realtime",
            },
            state: self.state_name(),
            stamp_ns: self.stamp_ns,
            counters: self.c.clone(),
            rtt: LatencyStats::of(&self.rtt_us),
            error,
        }
    }

    fn publish_status(&mut self) {
        self.last_status = Instant::now();
        let mut s = self.status(None);
        // The periodic status carries no latency statistics (sorting every 100 ms is not free).
        s.rtt = LatencyStats::default();
        if let Ok(text) = serde_json::to_vec(&s) {
            let _ = self.pubs.status.put(text).wait();
        }
    }

    fn engage_safe(&mut self, why: &str) {
        if !self.safe {
            self.safe = true;
            self.c.safe_events += 1;
            eprintln!(
                "{NODE}: safe command engaged (gravity compensation, damping {} N m s/rad): {why}",
                self.damping
            );
            self.publish_status();
        }
    }

    fn leave_safe(&mut self) {
        if self.safe {
            self.safe = false;
            eprintln!("{NODE}: commands flow; safe command released");
            self.publish_status();
        }
    }

    fn handle_reset(&mut self, q: Query) -> anyhow::Result<()> {
        let payload = q
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        if self.refuse_reset {
            self.c.resets_refused += 1;
            eprintln!("{NODE}: reset request refused (--refuse-reset)");
            let _ = q
                .reply_err("reset refused: this plant does not accept reset requests")
                .wait();
            return Ok(());
        }
        match parse_reset(&payload, &self.plant.model) {
            Err(e) => {
                self.c.malformed += 1;
                eprintln!("{NODE}: bad reset request: {e}");
                let _ = q.reply_err(format!("bad reset request: {e}")).wait();
            }
            Ok((pos, vel)) => {
                self.plant.reset(pos, vel);
                self.c.resets += 1;
                self.stamp_ns = match self.mode {
                    Mode::Lockstep => Time::from_secs(self.plant.t).ns(),
                    Mode::Realtime => wall_ns().max(self.stamp_ns + 1),
                };
                self.history.clear();
                self.flowing = false;
                self.safe = self.mode == Mode::Realtime;
                eprintln!(
                    "{NODE}: reset to q = {:?}",
                    self.plant
                        .q
                        .as_slice()
                        .iter()
                        .map(|v| (v * 1e4).round() / 1e4)
                        .collect::<Vec<_>>()
                );
                self.state_msg().encode_into(&mut self.w);
                let _ = q
                    .reply(q.key_expr().clone(), self.w.bytes().to_vec())
                    .encoding(cdr_encoding(TYPE_JOINT_STATE))
                    .wait();
                self.publish_state()?;
                self.publish_status();
            }
        }
        Ok(())
    }

    /// A command: decoded, matched to a published state, clamped. Returns τ and the age of the state it
    /// answers in published states (0: the latest).
    fn accept_command(&mut self, bytes: &[u8]) -> Option<(i64, Vector7, usize)> {
        let (stamp, mut tau) = match parse_command(bytes, &self.names) {
            Ok(v) => v,
            Err(e) => {
                self.c.malformed += 1;
                self.log_bad
                    .log(NODE, &format!("malformed command dropped: {e}"));
                return None;
            }
        };
        let Some(pos) = self.history.iter().rposition(|h| h.0 == stamp) else {
            self.c.out_of_sequence += 1;
            self.log_seq.log(
                NODE,
                &format!(
                    "command for stamp {stamp} ns dropped: it answers no recent state (current {} ns)",
                    self.stamp_ns
                ),
            );
            return None;
        };
        let age = self.history.len() - 1 - pos;
        if self.mode == Mode::Lockstep && age != 0 {
            self.c.out_of_sequence += 1;
            self.log_seq.log(
                NODE,
                &format!(
                    "command for stamp {stamp} ns dropped: the current state is {} ns",
                    self.stamp_ns
                ),
            );
            return None;
        }
        self.rtt_us
            .push(self.history[pos].1.elapsed().as_secs_f64() * 1e6);
        if clamp_torque(&mut tau, &self.plant.model.limits) {
            self.c.clamped += 1;
        }
        self.c.commands += 1;
        Some((stamp, tau, age))
    }
}

/// Runs the plant node until SIGINT (or `--duration`); prints the summary JSON on stdout.
pub fn run(a: &PlantArgs) -> anyhow::Result<PlantStatus> {
    let stop = stop_flag();
    let mode = if a.realtime {
        Mode::Realtime
    } else {
        Mode::Lockstep
    };
    let mass_error = match a.scenario {
        None | Some(1) => false,
        Some(2) => true,
        Some(n) => return Err(anyhow!("--scenario: unknown scenario {n} (use 1 or 2)")),
    };
    let mut cfg = PlantConfig::default();
    if mass_error {
        cfg.mass_scale = 1.1;
    }
    if let Some(v) = a.mass_scale {
        cfg.mass_scale = v;
    }
    if let Some(v) = a.length_scale {
        cfg.length_scale = v;
    }
    cfg.friction = a.friction;
    for (name, v) in [
        ("--command-timeout-ms", a.command_timeout_ms),
        ("--republish-ms", a.republish_ms),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(anyhow!("{name}: must be a positive number, got {v}"));
        }
    }
    if !(a.safe_damping.is_finite() && a.safe_damping >= 0.0) {
        return Err(anyhow!(
            "--safe-damping: must be a non-negative number, got {}",
            a.safe_damping
        ));
    }
    let q0 = match &a.q0 {
        Some(t) => crate::util::parse_joints(t, "--q0").map_err(|e| anyhow!(e))?,
        None => Vector7::from(PANDA_QR),
    };
    let nominal = Model::panda();
    let plant = Plant::new(&nominal, cfg, q0).map_err(|e| anyhow!("{e}"))?;
    if let Some((i, v)) = plant.model.first_outside_limits(&q0) {
        return Err(anyhow!(
            "--q0: joint {} at {v} rad is outside its limits",
            i + 1
        ));
    }
    let keys = Keys::new(&a.common.robot);
    let session = session::open(&a.common, Role::Plant)?;
    let result = serve(a, mode, &session, keys, plant, nominal, &stop);
    session::close(session);
    let status = result?;
    println!("{}", serde_json::to_string(&status)?);
    Ok(status)
}

fn serve(
    a: &PlantArgs,
    mode: Mode,
    session: &zenoh::Session,
    keys: Keys,
    plant: Plant,
    nominal: Model,
    stop: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<PlantStatus> {
    let cc = match mode {
        Mode::Lockstep => CongestionControl::Block,
        Mode::Realtime => CongestionControl::Drop,
    };
    let state_pub = |key: &str, ty: &str| {
        session
            .declare_publisher(key.to_owned())
            .encoding(cdr_encoding(ty))
            .priority(Priority::RealTime)
            .express(true)
            .congestion_control(cc)
            .wait()
            .map_err(|e| anyhow!("declaring the publisher {key}: {e}"))
    };
    let pubs = Pubs {
        joint_states: state_pub(&keys.joint_states, TYPE_JOINT_STATE)?,
        tcp_pose: state_pub(&keys.tcp_pose, TYPE_POSE_STAMPED)?,
        tcp_twist: state_pub(&keys.tcp_twist, TYPE_TWIST_STAMPED)?,
        status: session
            .declare_publisher(keys.status_plant.clone())
            .encoding(json_encoding())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| anyhow!("declaring the publisher {}: {e}", keys.status_plant))?,
    };
    let (tx, rx) = mpsc::channel::<Inbox>();
    let txc = tx.clone();
    let sub = session
        .declare_subscriber(keys.effort_command.clone())
        .callback(move |s| {
            let _ = txc.send(Inbox::Command(s.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(|e| anyhow!("declaring the subscriber {}: {e}", keys.effort_command))?;
    let txr = tx;
    let queryable = if a.no_reset_service {
        None
    } else {
        Some(
            session
                .declare_queryable(keys.reset.clone())
                .callback(move |q| {
                    let _ = txr.send(Inbox::Reset(q));
                })
                .wait()
                .map_err(|e| anyhow!("declaring the queryable {}: {e}", keys.reset))?,
        )
    };
    let names = joint_names(&nominal);
    let mut n = Node {
        keys,
        mode,
        plant,
        nominal,
        data: Data::new(),
        names,
        pubs,
        w: CdrWriter::new(),
        stamp_ns: match mode {
            Mode::Lockstep => 0,
            Mode::Realtime => wall_ns(),
        },
        history: VecDeque::with_capacity(HISTORY),
        rtt_us: Vec::with_capacity(1 << 16),
        c: PlantCountersJson::default(),
        flowing: false,
        safe: mode == Mode::Realtime,
        last_command: Instant::now(),
        refuse_reset: a.refuse_reset,
        timeout: Duration::from_secs_f64(a.command_timeout_ms * 1e-3),
        damping: a.safe_damping,
        log_bad: RateLog::new(20),
        log_seq: RateLog::new(20),
        last_status: Instant::now(),
    };
    eprintln!(
        "{NODE}: robot {}, {} mode, plant masses x {}, lengths x {}{}",
        n.keys.robot,
        if mode == Mode::Lockstep {
            "lockstep"
        } else {
            "realtime (1 kHz)"
        },
        n.plant.config().mass_scale,
        n.plant.config().length_scale,
        if a.refuse_reset {
            ", refusing reset"
        } else if a.no_reset_service {
            ", no reset service"
        } else {
            ""
        }
    );
    let res = match mode {
        Mode::Lockstep => lockstep(&mut n, &rx, a, stop),
        Mode::Realtime => realtime(&mut n, &rx, a, stop),
    };
    let _ = sub.undeclare().wait();
    if let Some(q) = queryable {
        let _ = q.undeclare().wait();
    }
    let err = res.err().map(|e| format!("{e:#}"));
    if let Some(e) = &err {
        eprintln!("{NODE}: stopped on an error: {e}");
    }
    n.publish_status();
    Ok(n.status(err))
}

fn lockstep(
    n: &mut Node,
    rx: &mpsc::Receiver<Inbox>,
    a: &PlantArgs,
    stop: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<()> {
    let start = Instant::now();
    let republish = Duration::from_secs_f64(a.republish_ms * 1e-3);
    n.publish_state()?;
    n.publish_status();
    let mut last_pub = Instant::now();
    let mut next_tick = Instant::now();
    loop {
        if stop.load(Ordering::SeqCst)
            || a.duration
                .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            return Ok(());
        }
        let now = Instant::now();
        let deadline = if n.safe {
            next_tick
        } else if n.flowing {
            (n.last_command + n.timeout).min(last_pub + republish)
        } else {
            last_pub + republish
        }
        .min(now + Duration::from_millis(50))
        .min(n.last_status + STATUS_PERIOD);
        match rx.recv_timeout(deadline.saturating_duration_since(now)) {
            Ok(Inbox::Command(b)) => {
                if let Some((_, tau, _)) = n.accept_command(&b) {
                    n.last_command = Instant::now();
                    n.flowing = true;
                    n.leave_safe();
                    n.step(&tau)?;
                    last_pub = Instant::now();
                }
            }
            Ok(Inbox::Reset(q)) => {
                n.handle_reset(q)?;
                last_pub = Instant::now();
            }
            Err(RecvTimeoutError::Disconnected) => return Ok(()),
            Err(RecvTimeoutError::Timeout) => {}
        }
        let now = Instant::now();
        if n.safe {
            // Safe mode runs the simulation at 1 kHz wall clock.
            while now >= next_tick {
                let tau = n.safe_torque();
                n.step(&tau)?;
                n.c.safe_steps += 1;
                next_tick += PERIOD;
                if now > next_tick + PERIOD * 10 {
                    next_tick = now + PERIOD;
                }
            }
            last_pub = now;
        } else if n.flowing && now >= n.last_command + n.timeout {
            let ms = n.timeout.as_secs_f64() * 1e3;
            n.engage_safe(&format!("no command for {ms:.0} ms"));
            next_tick = now;
        } else if now >= last_pub + republish {
            n.publish_state()?;
            n.c.republished += 1;
            last_pub = now;
        }
        if now >= n.last_status + STATUS_PERIOD {
            n.publish_status();
        }
    }
}

fn realtime(
    n: &mut Node,
    rx: &mpsc::Receiver<Inbox>,
    a: &PlantArgs,
    stop: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<()> {
    let start = Instant::now();
    n.publish_state()?;
    n.publish_status();
    let mut held = n.safe_torque();
    let mut held_stamp: Option<i64> = None;
    let mut next = Instant::now() + PERIOD;
    loop {
        if stop.load(Ordering::SeqCst)
            || a.duration
                .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            return Ok(());
        }
        // Until the tick: take every command and request that arrives.
        loop {
            let now = Instant::now();
            if now >= next {
                break;
            }
            match rx.recv_timeout(next - now) {
                Ok(Inbox::Command(b)) => {
                    if let Some((stamp, tau, age)) = n.accept_command(&b) {
                        if age > 0 {
                            n.c.late += 1;
                        }
                        if held_stamp.map_or(true, |h| stamp > h) {
                            held = tau;
                            held_stamp = Some(stamp);
                            n.last_command = Instant::now();
                            n.flowing = true;
                            n.leave_safe();
                        }
                    }
                }
                Ok(Inbox::Reset(q)) => {
                    n.handle_reset(q)?;
                    held_stamp = None;
                }
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
        }
        let now = Instant::now();
        if now >= next + PERIOD {
            n.c.overruns += 1;
        }
        if n.flowing && !n.safe {
            if held_stamp != Some(n.stamp_ns) {
                n.c.missed += 1;
            }
            if now >= n.last_command + n.timeout {
                let ms = n.timeout.as_secs_f64() * 1e3;
                n.engage_safe(&format!("no command for {ms:.0} ms"));
            }
        }
        let tau = if n.safe {
            n.c.safe_steps += 1;
            n.safe_torque()
        } else {
            held
        };
        n.step(&tau)?;
        next += PERIOD;
        if now > next + PERIOD * 100 {
            // A long stall (the process was stopped): resynchronise instead of catching up.
            next = now + PERIOD;
        }
        if now >= n.last_status + STATUS_PERIOD {
            n.publish_status();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Vec<String> {
        joint_names(&Model::panda())
    }

    #[test]
    fn commands_are_checked_and_reordered_by_name() {
        let mut m = JointState {
            header: Header {
                stamp: Time::from_ns(5_000_000),
                frame_id: String::new(),
            },
            name: names(),
            effort: (0..7).map(|i| i as f64).collect(),
            ..Default::default()
        };
        let (stamp, tau) = parse_command(&m.encode(), &names()).unwrap();
        assert_eq!(stamp, 5_000_000);
        assert_eq!(tau[6], 6.0);
        m.name.reverse();
        let (_, tau) = parse_command(&m.encode(), &names()).unwrap();
        assert_eq!(tau[0], 6.0);
        m.name[0] = "elbow".into();
        assert!(parse_command(&m.encode(), &names())
            .unwrap_err()
            .contains("elbow"));
        m.name.clear();
        m.effort[2] = f64::NAN;
        assert!(parse_command(&m.encode(), &names())
            .unwrap_err()
            .contains("joint 3"));
        m.effort.pop();
        assert!(parse_command(&m.encode(), &names()).is_err());
        assert!(parse_command(b"\x00\x01\x00\x00garbage", &names()).is_err());
    }

    #[test]
    fn reset_requests_must_be_inside_the_limits() {
        let model = Model::panda();
        let mut m = JointState {
            position: PANDA_QR.to_vec(),
            ..Default::default()
        };
        assert!(parse_reset(&m.encode(), &model).is_ok());
        m.position[3] = 1.0;
        assert!(parse_reset(&m.encode(), &model)
            .unwrap_err()
            .contains("joint 4"));
        m.position.pop();
        assert!(parse_reset(&m.encode(), &model).is_err());
    }
}
