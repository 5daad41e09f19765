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
//!
//! - [`core`]: the work of a tick (decode, step, encode), allocation-free;
//! - [`clock`]: the one loop, with the lockstep or the realtime clock;
//! - this module: the options, the zenoh side and the status.

pub mod clock;
pub mod core;
pub mod realtime;

use self::core::{Mode, PlantCore};
use crate::error::NodeError;
use crate::msgs::{TYPE_JOINT_STATE, TYPE_POSE_STAMPED, TYPE_TWIST_STAMPED};
use crate::protocol::{cdr_encoding, json_encoding, Keys};
use crate::rt::{RtArgs, RtReport};
use crate::session::{self, CommonArgs, Role};
use crate::util::LatencyStats;
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tspvc_cli::{positive, BehaviourArgs, LoadArgs};
use tspvc_controller::model::{Model, PayloadDescription, Vector7};
use tspvc_controller::setup::{parse_joint_vector, NoTable, Overrides, Setup};
use tspvc_plant_sim::plant::{Plant, PlantConfig};
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::Wait;

const NODE: &str = "tspvc-bridge plant";
/// The period of status/plant.
pub(crate) const STATUS_PERIOD: Duration = Duration::from_millis(100);

/// The plant node's options.
#[derive(Clone, Debug, clap::Args)]
pub struct PlantArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// The robot: a model file (TOML, a URDF, or a TOML file for a URDF); the bundled Panda when absent. The
    /// JointState names are its joint names.
    #[arg(long, value_name = "FILE")]
    pub model: Option<std::path::PathBuf>,
    /// The paper's scenario: 1 (plant masses nominal) or 2 (masses x 1.1) [plant.mass_scale].
    #[arg(long)]
    pub scenario: Option<u8>,
    /// Plant masses and inertias x this (overrides --scenario) [plant.mass_scale].
    #[arg(long)]
    pub mass_scale: Option<f64>,
    /// Plant lengths x this [plant.length_scale].
    #[arg(long)]
    pub length_scale: Option<f64>,
    #[command(flatten)]
    pub behaviour: BehaviourArgs,
    /// The true TCP offset along the flange z axis (m), a tool other than the model's [plant.tcp_offset].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub tcp_offset: Option<f64>,
    #[command(flatten)]
    pub load: LoadArgs,
    #[command(flatten)]
    pub rt: RtArgs,
    /// Start configuration, seven comma-separated angles (rad); the model's ready pose when absent.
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
    /// Steps whose commanded torque the actuator saturated (the plant's counter).
    pub saturated_steps: u64,
    /// Steps in which the torque-rate limiter clipped the torque (`--torque-rate-limit`).
    pub rate_limited_steps: u64,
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
    /// Realtime: the rules of the robot's control interface (missed ticks, success rate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<realtime::RtCounters>,
    /// Realtime: the state messages put, from the first time a subscriber matched each key (a recorder
    /// started before the first controller holds exactly these).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub published: Option<realtime::Published>,
    /// Realtime: how late the 1 kHz thread woke for its ticks (µs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tick_jitter: Option<LatencyStats>,
    /// Realtime: the scheduling the 1 kHz thread obtained.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scheduling: Option<RtReport>,
    /// Set when the node stopped on an error.
    pub error: Option<String>,
    /// The safety stop, when the robot stopped (`--safety-stop`): "joint 4 velocity 2.310 > 2.175 rad/s at
    /// t = 0.730 s".
    pub stopped: Option<String>,
}

/// What the zenoh callbacks hand to the loop.
pub enum Inbox {
    Command(Vec<u8>),
    Reset(Query),
}

pub(crate) struct Pubs {
    joint_states: Publisher<'static>,
    tcp_pose: Publisher<'static>,
    tcp_twist: Publisher<'static>,
    status: Publisher<'static>,
}

/// The plant node: the core, its publishers and the command flow's state.
pub struct Node {
    keys: Keys,
    pub core: PlantCore,
    pubs: Pubs,
    /// Commands have flowed since the start or the last reset.
    pub flowing: bool,
    pub safe: bool,
    pub last_command: Instant,
    refuse_reset: bool,
    pub timeout: Duration,
    pub last_status: Instant,
}

impl Node {
    /// Publishes the current state (joint_states, tcp_pose with the exact rotation attached, tcp_twist).
    /// zenoh takes each payload as an owned buffer: one copy per message, made here, outside the core.
    pub fn publish_state(&mut self) -> Result<(), NodeError> {
        let s = self.core.state();
        let put = |p: &Publisher<'static>, b: &[u8]| p.put(b.to_vec()).wait();
        put(&self.pubs.joint_states, s.joint_states)
            .map_err(NodeError::zenoh("publishing joint_states"))?;
        self.pubs
            .tcp_pose
            .put(s.tcp_pose.to_vec())
            .attachment(s.tcp_pose_attachment.to_vec())
            .wait()
            .map_err(NodeError::zenoh("publishing tcp_pose"))?;
        put(&self.pubs.tcp_twist, s.tcp_twist).map_err(NodeError::zenoh("publishing tcp_twist"))?;
        self.core.published();
        Ok(())
    }

    /// Steps with `tau` and publishes the new state.
    pub fn step(&mut self, tau: &tspvc_controller::model::Vector7) -> Result<(), NodeError> {
        self.core.step(tau)?;
        self.publish_state()?;
        if let Some(st) = self.core.plant.stopped {
            // The robot's reflex: the arm stands still, the session ends (the caller reports it).
            return Err(NodeError::SafetyStop(st.describe()));
        }
        Ok(())
    }

    fn state_name(&self) -> &'static str {
        if self.core.plant.stopped.is_some() {
            "stopped"
        } else if self.safe {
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
            mode: match self.core.mode {
                Mode::Lockstep => "lockstep",
                Mode::Realtime => "realtime",
            },
            state: self.state_name(),
            stamp_ns: self.core.stamp_ns,
            counters: self.core.c.clone(),
            rtt: self.core.rtt.stats(),
            realtime: None,
            published: None,
            tick_jitter: None,
            scheduling: None,
            error,
            stopped: self.core.plant.stopped.map(|st| st.describe()),
        }
    }

    /// Publishes status/plant (without the latency statistics: sorting every 100 ms is not free).
    pub fn publish_status(&mut self) {
        self.last_status = Instant::now();
        let mut s = self.status(None);
        s.rtt = LatencyStats::default();
        if let Ok(text) = serde_json::to_vec(&s) {
            let _ = self.pubs.status.put(text).wait();
        }
    }

    pub fn engage_safe(&mut self, why: &str) {
        if !self.safe {
            self.safe = true;
            self.core.c.safe_events += 1;
            eprintln!(
                "{NODE}: safe command engaged (gravity compensation with joint damping): {why}"
            );
            self.publish_status();
        }
    }

    pub fn leave_safe(&mut self) {
        if self.safe {
            self.safe = false;
            eprintln!("{NODE}: commands flow; safe command released");
            self.publish_status();
        }
    }

    /// A command that arrived: flowing, the safe command released.
    pub fn command_arrived(&mut self) {
        self.last_command = Instant::now();
        self.flowing = true;
        self.leave_safe();
    }

    pub fn handle_reset(&mut self, q: Query) -> Result<(), NodeError> {
        if self.refuse_reset {
            self.core.c.resets_refused += 1;
            reply_reset(q, Err(RESET_REFUSED.into()));
            return Ok(());
        }
        let payload = q
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        match self.core.apply_reset(&payload) {
            Ok(pos) => {
                self.flowing = false;
                self.safe = false;
                let js = self.core.state().joint_states.to_vec();
                reply_reset(q, Ok((pos, js)));
                self.publish_state()?;
                self.publish_status();
            }
            Err(e) => reply_reset(q, Err(e)),
        }
        Ok(())
    }
}

/// The answer to a plant that refuses resets (`--refuse-reset`).
pub(crate) const RESET_REFUSED: &str = "reset refused: this plant does not accept reset requests";

/// Replies to a reset request: the state after the reset (its joint_states), or the reason it was refused;
/// logs either.
pub(crate) fn reply_reset(q: Query, r: Result<(Vector7, Vec<u8>), String>) {
    match r {
        Ok((pos, joint_states)) => {
            eprintln!(
                "{NODE}: reset to q = {:?}",
                pos.iter()
                    .map(|v| (v * 1e4).round() / 1e4)
                    .collect::<Vec<_>>()
            );
            let _ = q
                .reply(q.key_expr().clone(), joint_states)
                .encoding(cdr_encoding(TYPE_JOINT_STATE))
                .wait();
        }
        Err(e) => {
            eprintln!("{NODE}: {e}");
            let _ = q.reply_err(e).wait();
        }
    }
}

/// The plant's configuration of the options: the project's setup layer with the `[plant]` table.
pub fn plant_config(a: &PlantArgs) -> Result<PlantConfig, NodeError> {
    let mut o = Overrides::new();
    if let Some(n) = a.scenario {
        let sc = tspvc_controller::paper::Scenario::by_number(n)
            .map_err(|e| NodeError::argument(format!("--scenario: {e}")))?;
        o.set("plant.mass_scale", sc.plant_mass_scale);
    }
    if let Some(v) = a.mass_scale {
        o.set("plant.mass_scale", positive("--mass-scale", v)?);
    }
    if let Some(v) = a.length_scale {
        o.set("plant.length_scale", positive("--length-scale", v)?);
    }
    a.behaviour
        .set(&mut o, a.tcp_offset.map(|v| (v, "--tcp-offset")))?;
    let flags = a.load.flags()?;
    if !flags.is_empty() {
        let base = nominal_of(a)?
            .payload()
            .copied()
            .unwrap_or(PayloadDescription::NONE);
        o.set_serialized("plant.payload", &flags.on(base)?)?;
    }
    Ok(Setup::<PlantConfig, NoTable>::build(None, &o)?.plant)
}

/// The robot of `--model`, or the bundled Panda.
fn nominal_of(a: &PlantArgs) -> Result<Model, NodeError> {
    tspvc_controller::files::read_model_or_panda(a.model.as_deref())
        .map_err(|e| NodeError::argument(format!("--model: {e}")))
}

/// Runs the plant node until `stop` (SIGINT) or `--duration`; prints the summary JSON on stdout.
pub fn run(a: &PlantArgs, stop: &AtomicBool) -> Result<PlantStatus, NodeError> {
    let mode = if a.rt.realtime {
        Mode::Realtime
    } else {
        Mode::Lockstep
    };
    let cfg = plant_config(a)?;
    crate::rt::check(&a.rt).map_err(NodeError::argument)?;
    positive("--command-timeout-ms", a.command_timeout_ms)?;
    positive("--republish-ms", a.republish_ms)?;
    if !(a.safe_damping.is_finite() && a.safe_damping >= 0.0) {
        return Err(NodeError::argument(format!(
            "--safe-damping: must be a non-negative number, got {}",
            a.safe_damping
        )));
    }
    let nominal = nominal_of(a)?;
    let q0 = match &a.q0 {
        Some(t) => parse_joint_vector(t).map_err(|e| NodeError::argument(format!("--q0: {e}")))?,
        None => nominal.ready,
    };
    if let Some((i, v)) = nominal.first_outside_limits(&q0) {
        return Err(NodeError::argument(format!(
            "--q0: joint {} at {v} rad is outside its limits",
            i + 1
        )));
    }
    let load = cfg.payload;
    let plant = Plant::new(&nominal, cfg, q0)?;
    // The safe command compensates the gravity of the load the robot is known to carry (checked by the
    // plant above).
    let nominal = match load {
        Some(p) => nominal.with_payload(Some(p)).unwrap_or(nominal),
        None => nominal,
    };
    let keys = Keys::new(&a.common.robot);
    let session = session::open(&a.common, Role::Plant)?;
    let core = PlantCore::new(plant, nominal, mode, a.safe_damping);
    let result = serve(a, mode, &session, keys, core, stop);
    session::close(session);
    let status = result?;
    match serde_json::to_string(&status) {
        Ok(s) => println!("{s}"),
        Err(source) => {
            return Err(NodeError::Json {
                what: "the status".into(),
                source,
            })
        }
    }
    Ok(status)
}

fn serve(
    a: &PlantArgs,
    mode: Mode,
    session: &zenoh::Session,
    keys: Keys,
    core: PlantCore,
    stop: &AtomicBool,
) -> Result<PlantStatus, NodeError> {
    // Block in both modes: in realtime the publisher thread is the one that may wait, never the 1 kHz thread
    // (a state it could not hand over is skipped in the slot and counted), and every state put is delivered.
    let cc = CongestionControl::Block;
    let state_pub = |key: &str, ty: &str| {
        session
            .declare_publisher(key.to_owned())
            .encoding(cdr_encoding(ty))
            .priority(Priority::RealTime)
            .express(true)
            .congestion_control(cc)
            .wait()
            .map_err(NodeError::zenoh(format!("declaring the publisher {key}")))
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
            .map_err(NodeError::zenoh(format!(
                "declaring the publisher {}",
                keys.status_plant
            )))?,
    };
    let (tx, rx) = mpsc::channel::<Inbox>();
    let txc = tx.clone();
    let shared = std::sync::Arc::new(realtime::Shared::new());
    let sh = shared.clone();
    let sub = session
        .declare_subscriber(keys.effort_command.clone())
        .callback(move |s| match mode {
            // Lockstep: every command, in order, into the loop's inbox.
            Mode::Lockstep => {
                let _ = txc.send(Inbox::Command(s.payload().to_bytes().into_owned()));
            }
            // Realtime: the newest command into the lock-free slot the 1 kHz thread reads.
            Mode::Realtime => sh.command_arrived(&s.payload().to_bytes()),
        })
        .wait()
        .map_err(NodeError::zenoh(format!(
            "declaring the subscriber {}",
            keys.effort_command
        )))?;
    // Realtime: the controller's end of session (status/controller) ends the command stream cleanly.
    let sh = shared.clone();
    let session_end = match mode {
        Mode::Realtime => Some(
            session
                .declare_subscriber(keys.status_controller.clone())
                .callback(move |s| sh.controller_status(&s.payload().to_bytes()))
                .wait()
                .map_err(NodeError::zenoh(format!(
                    "declaring the subscriber {}",
                    keys.status_controller
                )))?,
        ),
        Mode::Lockstep => None,
    };
    let queryable = if a.no_reset_service {
        None
    } else {
        Some(
            session
                .declare_queryable(keys.reset.clone())
                .callback(move |q| {
                    let _ = tx.send(Inbox::Reset(q));
                })
                .wait()
                .map_err(NodeError::zenoh(format!(
                    "declaring the queryable {}",
                    keys.reset
                )))?,
        )
    };
    let mut n = Node {
        keys,
        core,
        pubs,
        flowing: false,
        safe: mode == Mode::Realtime,
        last_command: Instant::now(),
        refuse_reset: a.refuse_reset,
        timeout: Duration::from_secs_f64(a.command_timeout_ms * 1e-3),
        last_status: Instant::now(),
    };
    let cfg = n.core.plant.config().clone();
    eprintln!(
        "{NODE}: robot {}, {} mode, plant masses x {}, lengths x {}{}{}",
        n.keys.robot,
        if mode == Mode::Lockstep {
            "lockstep"
        } else {
            "realtime (1 kHz)"
        },
        cfg.mass_scale,
        cfg.length_scale,
        [
            (cfg.friction, ", friction"),
            (cfg.torque_rate_limit, ", torque-rate limiter"),
            (cfg.safety_stop, ", safety stop"),
            (cfg.dq_noise_std > 0.0, ", velocity noise"),
            (cfg.tcp_offset.is_some(), ", its own TCP"),
        ]
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, t)| *t)
        .collect::<String>(),
        if a.refuse_reset {
            ", refusing reset"
        } else if a.no_reset_service {
            ", no reset service"
        } else {
            ""
        }
    );
    let mut rt_figures = None;
    let res = match mode {
        Mode::Lockstep => {
            let republish = Duration::from_secs_f64(a.republish_ms * 1e-3);
            clock::serve_loop(&mut n, &rx, republish, a.duration, stop)
        }
        Mode::Realtime => realtime::serve(
            &mut n.core,
            &n.pubs,
            &shared,
            rx,
            n.timeout,
            a.refuse_reset,
            &a.rt,
            a.duration,
            stop,
            &n.keys.robot,
        )
        .map(|f| rt_figures = Some(f)),
    };
    let _ = sub.undeclare().wait();
    if let Some(s) = session_end {
        let _ = s.undeclare().wait();
    }
    if let Some(q) = queryable {
        let _ = q.undeclare().wait();
    }
    let err = res.err().map(|e| e.to_string());
    match (&err, n.core.plant.stopped) {
        (Some(_), Some(st)) => eprintln!("{NODE}: stopped: {}", st.describe()),
        (Some(e), None) => eprintln!("{NODE}: stopped on an error: {e}"),
        _ => {}
    }
    let mut status = n.status(err);
    if let Some((sched, mut counters, jitter)) = rt_figures {
        counters.received = shared.received.load(std::sync::atomic::Ordering::Relaxed);
        status.state = if status.stopped.is_some() {
            "stopped"
        } else {
            "finished"
        };
        status.realtime = Some(counters);
        status.published = Some(shared.published());
        status.tick_jitter = Some(jitter.stats());
        status.scheduling = Some(sched);
    } else {
        n.publish_status();
    }
    Ok(status)
}
