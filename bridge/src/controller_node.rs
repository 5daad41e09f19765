//! `tspvc-bridge controller`: the TS-PVC controller as a zenoh node. It subscribes to the state
//! (joint_states, and tcp_pose + tcp_twist in measured-pose mode), publishes effort_command (stamped with the
//! state it answers) and diagnostics, and stops after s = 1 plus a tail (or `--duration`).
//!
//! Start-up: it asks the plant's reset queryable to put the arm at the planned start q̂_d(0). A plant that
//! refuses (a real robot's gateway, or `plant --refuse-reset`), or that serves no reset queryable at all, gets
//! the [`crate::approach`] move first: a quintic in joint space tracked with computed torque, then the path.
//!
//! `--fmu FILE` runs any FMI 2.0 Co-Simulation FMU as the path controller instead of the built-in one
//! ([`crate::fmu_law`]): its variables are mapped to the state and the command by name.
//!
//! Faults: no new complete state within `--state-timeout-ms` (stale) or, in lockstep, a state that skips
//! ahead of the command just sent (out of sequence) stops the commands, is reported on stderr and on
//! status/controller, and ends the node with exit code 3. Older and malformed states are dropped and counted.

use crate::approach::{Approach, ApproachConfig};
use crate::cdr::CdrWriter;
use crate::fmu_law::{FmuLaw, ParamValue};
use crate::msgs::{
    parse_rotation_attachment, DiagnosticsMsg, Header, JointState, PoseStamped, Stage, Time,
    TwistStamped, TYPE_JOINT_STATE,
};
use crate::protocol::{cdr_encoding, json_encoding, Keys};
use crate::session::{self, CommonArgs, Role};
use crate::util::{clamp_torque, joint_names, stop_flag, LatencyStats, RateLog};
use anyhow::{anyhow, Context};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tspvc::config::{ControllerConfig, Nullspace};
use tspvc::controller::{
    Command, Controller, Diagnostics, Measurement, PathState, Phase, StepStatus, TcpMeasurement,
};
use tspvc::model::{Data, Model, Vector7, NJ};
use tspvc::path::PathDescription;
use tspvc::plan::{Plan, PlanConfig};
use tspvc_sim::recorder::{join_tick_writer, spawn_tick_writer, TickSender, TickWriterHandle};
use tspvc_sim::run::MetricsAccumulator;
use tspvc_sim::run::{RunLimits, RunMetrics, TickRecord};
use tspvc_sim::study::study_controller;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

const NODE: &str = "tspvc-bridge controller";

/// Where the controller takes the TCP pose and twist from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TcpSource {
    /// The measured TCP: tcp_pose and tcp_twist of the same stamp as joint_states (the study's setting).
    Measured,
    /// The controller's own model from q, q̇ (`measured_pose = false`); only joint_states is needed.
    Model,
}

/// The controller node's options.
#[derive(Clone, Debug, clap::Args)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Lockstep plant (default): every state must answer the previous command; a gap is out of sequence.
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// Realtime plant: step on the newest state; skipped states are counted.
    #[arg(long)]
    pub realtime: bool,
    /// Nullspace design: 1 (equilibrium), 2 (damping), 3 (joint path).
    #[arg(long, default_value_t = 3)]
    pub controller: u8,
    /// Path-velocity control on (true) or off (false).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub pvc: bool,
    /// k_γ; the paper's value of the controller and scenario when absent.
    #[arg(long)]
    pub k_gamma: Option<f64>,
    /// The paper's scenario (1 or 2): picks the paper's k_γ; the plant's masses are the plant's option.
    #[arg(long)]
    pub scenario: Option<u8>,
    /// Lengths of the controller's model x this (the paper: 1.05).
    #[arg(long, default_value_t = 1.05)]
    pub model_length_scale: f64,
    /// TCP source: measured (tcp_pose + tcp_twist) or model (from q, q̇ with the controller's model).
    #[arg(long, value_enum, default_value = "measured")]
    pub tcp: TcpSource,
    /// Ticks after s = 1 before stopping.
    #[arg(long, default_value_t = 100)]
    pub tail_ticks: u64,
    /// Give up when the path is not done within this many T_nom.
    #[arg(long, default_value_t = 5.0)]
    pub time_factor: f64,
    /// Run this long (s of state time after the path controller starts) instead of the stop rule.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Stop commanding when no new state arrives for this long (ms).
    #[arg(long, default_value_t = 200.0)]
    pub state_timeout_ms: f64,
    /// Give up when no plant answers for this long (s).
    #[arg(long, default_value_t = 60.0)]
    pub startup_timeout: f64,
    /// Print the report (run metrics and counters) as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write every tick (stamp, q, q̇, reported effort, commanded and sent torque) as CSV.
    #[arg(long, value_name = "FILE")]
    pub ticks_out: Option<PathBuf>,
    /// Record the path run as MCAP with the study's tick channels (plant-sim's recorder).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Host this FMI 2.0 Co-Simulation FMU (.fmu file or unpacked folder) as the path controller instead of
    /// the built-in one; its variables are mapped to the topics by name (q[1..7], dq, p_e, quat_e, v_e,
    /// w_e in; tau[1..7] and the diagnostics out), the options above set its parameters of the same name.
    #[arg(long, value_name = "FILE")]
    pub fmu: Option<PathBuf>,
}

/// A bad command-line argument found after parsing (such as an `--fmu` that does not load): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadArgument(pub String);

/// Counters of the controller node.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ControllerCounters {
    /// Complete states stepped on.
    pub states: u64,
    /// Re-published states (same stamp as the last one stepped on), ignored.
    pub duplicates: u64,
    /// States older than the last one stepped on, dropped.
    pub out_of_sequence: u64,
    /// Messages on joint_states, tcp_pose or tcp_twist that did not decode or had the wrong shape.
    pub malformed: u64,
    /// Realtime: states skipped because a newer one was there.
    pub skipped: u64,
    pub commands: u64,
    /// Commands clamped to the torque limits before sending.
    pub clamped: u64,
}

/// The approach move, when there was one.
#[derive(Clone, Debug, Serialize)]
pub struct ApproachReport {
    pub from: Vec<f64>,
    pub to: Vec<f64>,
    /// Duration of the quintic (s) and ticks until settled.
    pub duration: f64,
    pub ticks: u64,
}

/// What the controller node did (printed with `--json`).
#[derive(Clone, Debug, Serialize)]
pub struct ControllerReport {
    pub node: &'static str,
    pub robot: String,
    pub controller: u8,
    pub pvc: bool,
    pub k_gamma: f64,
    pub tcp: TcpSource,
    pub t_nom: f64,
    /// reset (the plant accepted the reset), refused, or no_reset_service.
    pub start: String,
    pub approach: Option<ApproachReport>,
    pub path_started: bool,
    /// The run metrics of the path (as `tspvc run`), when the path was started.
    pub metrics: Option<RunMetrics>,
    pub counters: ControllerCounters,
    /// Wall time of `Controller::step` per tick.
    pub step_time: LatencyStats,
    /// Path ticks per second of wall clock (lockstep: the network loop's rate).
    pub path_steps_per_second: f64,
    /// Why the run stopped early (stale state, out of sequence, interrupted, controller status), or null.
    pub aborted: Option<String>,
}

/// The control law the node runs on the path: the built-in [`Controller`], or an FMU (`--fmu FILE`,
/// [`FmuLaw`]); [`make_law`] builds it. The node, the reset and approach logic, the metrics and the protocol
/// are the same for both.
pub trait ControlLaw {
    /// One tick; an error (an FMU that failed, with its reason) stops the commands.
    fn step(&mut self, m: &Measurement) -> Result<Command, String>;
    fn phase(&self) -> Phase;
    fn t_end(&self) -> Option<f64>;
    fn infeasible_ticks(&self) -> u64;
}

impl ControlLaw for Controller {
    fn step(&mut self, m: &Measurement) -> Result<Command, String> {
        Ok(Controller::step(self, m))
    }
    fn phase(&self) -> Phase {
        self.state().phase
    }
    fn t_end(&self) -> Option<f64> {
        self.state().t_end
    }
    fn infeasible_ticks(&self) -> u64 {
        self.state().infeasible_ticks
    }
}

/// The path controller: the FMU loaded by [`load_fmu`] when there is one (it is taken from `fmu`), else
/// TS-PVC in process.
pub fn make_law(
    plan: &Arc<Plan>,
    cfg: &ControllerConfig,
    fmu: &mut Option<FmuLaw>,
) -> anyhow::Result<Box<dyn ControlLaw>> {
    if let Some(f) = fmu.take() {
        return Ok(Box::new(f));
    }
    Ok(Box::new(
        Controller::new(plan.clone(), cfg.clone()).map_err(|e| anyhow!("{e}"))?,
    ))
}

/// The parameters the node's options give an FMU (set where it has them by name).
pub fn fmu_params(a: &ControllerArgs, cfg: &ControllerConfig) -> Vec<(&'static str, ParamValue)> {
    vec![
        ("controller", ParamValue::Integer(a.controller as i64)),
        ("pvc", ParamValue::Boolean(a.pvc)),
        ("k_gamma", ParamValue::Real(cfg.k_gamma())),
        ("model_length_scale", ParamValue::Real(a.model_length_scale)),
        ("measured_pose", ParamValue::Boolean(cfg.measured_pose)),
        ("dt", ParamValue::Real(cfg.dt)),
    ]
}

/// Loads `--fmu FILE` (instantiated, parameters set, initialised); an error is a [`BadArgument`].
pub fn load_fmu(a: &ControllerArgs, cfg: &ControllerConfig) -> anyhow::Result<Option<FmuLaw>> {
    let Some(p) = &a.fmu else {
        return Ok(None);
    };
    FmuLaw::load(p, &fmu_params(a, cfg), cfg.dt, cfg.measured_pose)
        .map(Some)
        .map_err(|e| {
            let path = p.display().to_string();
            let msg = if e.starts_with(&path) {
                format!("--fmu {e}")
            } else {
                format!("--fmu {path}: {e}")
            };
            anyhow::Error::new(BadArgument(msg))
        })
}

/// The plan and controller configuration of the options.
pub fn settings(a: &ControllerArgs) -> anyhow::Result<(Arc<Plan>, ControllerConfig)> {
    let nullspace = Nullspace::try_from(a.controller).map_err(|m| anyhow!("--controller: {m}"))?;
    let mass_error = match a.scenario {
        None | Some(1) => false,
        Some(2) => true,
        Some(n) => return Err(anyhow!("--scenario: unknown scenario {n} (use 1 or 2)")),
    };
    let k_gamma = a
        .k_gamma
        .unwrap_or_else(|| nullspace.paper_k_gamma(mass_error));
    let mut cfg = study_controller(nullspace, a.pvc, Some(k_gamma));
    cfg.measured_pose = a.tcp == TcpSource::Measured;
    cfg.validate().map_err(|e| anyhow!("{e}"))?;
    if !(a.model_length_scale.is_finite() && a.model_length_scale > 0.0) {
        return Err(anyhow!(
            "--model-length-scale: must be a positive number, got {}",
            a.model_length_scale
        ));
    }
    for (name, v) in [
        ("--state-timeout-ms", a.state_timeout_ms),
        ("--startup-timeout", a.startup_timeout),
        ("--time-factor", a.time_factor),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(anyhow!("{name}: must be a positive number, got {v}"));
        }
    }
    let model = Model::panda()
        .perturbed(a.model_length_scale, 1.0)
        .map_err(|e| anyhow!("{e}"))?;
    let plan = Plan::new(
        model,
        PathDescription::paper_circle(),
        PlanConfig::default(),
    )
    .context("planning the paper's circle")?;
    Ok((Arc::new(plan), cfg))
}

enum Inbox {
    Joint(Vec<u8>),
    Pose(Vec<u8>, Option<Vec<u8>>),
    Twist(Vec<u8>),
}

/// One complete state.
#[derive(Clone, Copy, Debug)]
struct Sample {
    stamp: i64,
    m: Measurement,
    /// The applied torque the plant reported (of its previous step).
    effort: Vector7,
    /// The TCP the plant reported (for the metrics); the model's FK in model mode when no pose came.
    p_e: Vector3<f64>,
    r_e: Matrix3<f64>,
}

#[derive(Default)]
struct Latest {
    joint: Option<(i64, Vector7, Vector7, Vector7)>,
    pose: Option<(i64, Vector3<f64>, Matrix3<f64>)>,
    twist: Option<(i64, Vector3<f64>, Vector3<f64>)>,
}

// Returned once per tick; boxing the sample would allocate in the control loop.
#[allow(clippy::large_enum_variant)]
enum Next {
    Got(Sample),
    Timeout,
    Stopped,
}

struct Inputs {
    rx: mpsc::Receiver<Inbox>,
    latest: Latest,
    need_tcp: bool,
    c: ControllerCounters,
    log: RateLog,
    /// The stamp of the last sample stepped on.
    last: Option<i64>,
}

fn vec7(v: &[f64], what: &str) -> Result<Vector7, String> {
    if v.len() != NJ {
        return Err(format!("{what} has {} entries, expected {NJ}", v.len()));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("{what} is not finite"));
    }
    Ok(Vector7::from_column_slice(v))
}

impl Inputs {
    fn take(&mut self, msg: Inbox) {
        let r: Result<(), String> = (|| {
            match msg {
                Inbox::Joint(b) => {
                    let js = JointState::decode(&b).map_err(|e| e.to_string())?;
                    let q = vec7(&js.position, "position")?;
                    let dq = vec7(&js.velocity, "velocity")?;
                    let effort = if js.effort.is_empty() {
                        Vector7::zeros()
                    } else {
                        vec7(&js.effort, "effort")?
                    };
                    let stamp = js.header.stamp.ns();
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
                    self.latest.joint = Some((stamp, q, dq, effort));
                }
                Inbox::Pose(b, att) => {
                    let p = PoseStamped::decode(&b).map_err(|e| e.to_string())?;
                    let r = match att.as_deref().and_then(parse_rotation_attachment) {
                        Some(r) => r,
                        None => p
                            .rotation()
                            .ok_or_else(|| "tcp_pose orientation is not a rotation".to_string())?,
                    };
                    let pos = Vector3::from(p.position);
                    if pos.iter().any(|v| !v.is_finite()) {
                        return Err("tcp_pose position is not finite".into());
                    }
                    let stamp = p.header.stamp.ns();
                    if self.latest.pose.is_none_or_older(stamp) {
                        self.latest.pose = Some((stamp, pos, r));
                    }
                }
                Inbox::Twist(b) => {
                    let t = TwistStamped::decode(&b).map_err(|e| e.to_string())?;
                    let (v, w) = (Vector3::from(t.linear), Vector3::from(t.angular));
                    if v.iter().chain(w.iter()).any(|x| !x.is_finite()) {
                        return Err("tcp_twist is not finite".into());
                    }
                    let stamp = t.header.stamp.ns();
                    if self.latest.twist.is_none_or_older(stamp) {
                        self.latest.twist = Some((stamp, v, w));
                    }
                }
            }
            Ok(())
        })();
        if let Err(e) = r {
            self.c.malformed += 1;
            self.log
                .log(NODE, &format!("malformed state message dropped: {e}"));
        }
    }

    fn complete(&self, model: &Model, data: &mut Data) -> Option<Sample> {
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
                let f = tspvc::model::forward_kinematics(model, data, &q);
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

    /// The next complete state newer than the last one stepped on, waiting until `deadline`.
    fn next(
        &mut self,
        deadline: Instant,
        stop: &AtomicBool,
        model: &Model,
        data: &mut Data,
    ) -> Next {
        loop {
            // Take everything that is there, so that the newest state is used.
            while let Ok(msg) = self.rx.try_recv() {
                self.take(msg);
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
            match self
                .rx
                .recv_timeout((deadline - now).min(Duration::from_millis(20)))
            {
                Ok(msg) => self.take(msg),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Next::Stopped,
            }
        }
    }

    /// Forgets everything received (after a reset).
    fn clear(&mut self) {
        while self.rx.try_recv().is_ok() {}
        self.latest = Latest::default();
        self.last = None;
    }

    fn any_state(&self) -> bool {
        self.latest.joint.is_some()
    }
}

trait OlderThan {
    fn is_none_or_older(&self, stamp: i64) -> bool;
}

impl<A, B> OlderThan for Option<(i64, A, B)> {
    fn is_none_or_older(&self, stamp: i64) -> bool {
        match self {
            None => true,
            Some(x) => x.0 <= stamp,
        }
    }
}

struct Outputs {
    command: Publisher<'static>,
    diagnostics: Publisher<'static>,
    status: Publisher<'static>,
    names: Vec<String>,
    w: CdrWriter,
}

impl Outputs {
    fn command(&mut self, stamp: i64, tau: &Vector7) -> anyhow::Result<()> {
        JointState {
            header: Header {
                stamp: Time::from_ns(stamp),
                frame_id: String::new(),
            },
            name: self.names.clone(),
            position: vec![],
            velocity: vec![],
            effort: tau.as_slice().to_vec(),
        }
        .encode_into(&mut self.w);
        self.command
            .put(self.w.bytes().to_vec())
            .wait()
            .map_err(|e| anyhow!("publishing the command: {e}"))
    }

    fn diagnostics(&self, d: &DiagnosticsMsg) {
        if let Ok(b) = serde_json::to_vec(d) {
            let _ = self.diagnostics.put(b).wait();
        }
    }

    fn status(&self, state: &str, message: &str) {
        let v = serde_json::json!({"node": "controller", "state": state, "message": message});
        let _ = self.status.put(v.to_string()).wait();
    }
}

/// One line of `--ticks-out`.
struct TickLine {
    stamp: i64,
    stage: Stage,
    phase: Phase,
    q: Vector7,
    dq: Vector7,
    effort: Vector7,
    tau_cmd: Vector7,
    tau_sent: Vector7,
}

fn write_ticks(path: &PathBuf, lines: &[TickLine]) -> anyhow::Result<()> {
    let f =
        std::fs::File::create(path).with_context(|| format!("--ticks-out {}", path.display()))?;
    let mut w = std::io::BufWriter::new(f);
    let cols = |p: &str| {
        (1..=NJ)
            .map(|i| format!("{p}{i}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    writeln!(
        w,
        "stamp_ns,stage,phase,{},{},{},{},{}",
        cols("q"),
        cols("dq"),
        cols("effort"),
        cols("tau_cmd"),
        cols("tau_sent")
    )?;
    // Rust's float formatting is the shortest text that parses back to the same bits.
    let j = |v: &Vector7| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(",")
    };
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
        writeln!(
            w,
            "{},{stage},{phase},{},{},{},{},{}",
            l.stamp,
            j(&l.q),
            j(&l.dq),
            j(&l.effort),
            j(&l.tau_cmd),
            j(&l.tau_sent)
        )?;
    }
    w.flush()?;
    Ok(())
}

/// Runs the controller node; the report says how it went (`aborted` is set on a fault or SIGINT).
pub fn run(a: &ControllerArgs) -> anyhow::Result<ControllerReport> {
    let stop = stop_flag();
    let (plan, cfg) = settings(a)?;
    let fmu = load_fmu(a, &cfg)?;
    let session = session::open(&a.common, Role::Client)?;
    let r = drive(a, &session, &plan, &cfg, &stop, fmu);
    session::close(session);
    r
}

fn drive(
    a: &ControllerArgs,
    session: &zenoh::Session,
    plan: &Arc<Plan>,
    cfg: &ControllerConfig,
    stop: &AtomicBool,
    fmu: Option<FmuLaw>,
) -> anyhow::Result<ControllerReport> {
    let keys = Keys::new(&a.common.robot);
    let lockstep = !a.realtime;
    let cc = if lockstep {
        CongestionControl::Block
    } else {
        CongestionControl::Drop
    };
    let (tx, rx) = mpsc::channel::<Inbox>();
    let (t1, t2, t3) = (tx.clone(), tx.clone(), tx);
    let sub_js = session
        .declare_subscriber(keys.joint_states.clone())
        .callback(move |s| {
            let _ = t1.send(Inbox::Joint(s.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(|e| anyhow!("subscribing to {}: {e}", keys.joint_states))?;
    let sub_pose = session
        .declare_subscriber(keys.tcp_pose.clone())
        .callback(move |s| {
            let att = s.attachment().map(|a| a.to_bytes().into_owned());
            let _ = t2.send(Inbox::Pose(s.payload().to_bytes().into_owned(), att));
        })
        .wait()
        .map_err(|e| anyhow!("subscribing to {}: {e}", keys.tcp_pose))?;
    let sub_twist = session
        .declare_subscriber(keys.tcp_twist.clone())
        .callback(move |s| {
            let _ = t3.send(Inbox::Twist(s.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(|e| anyhow!("subscribing to {}: {e}", keys.tcp_twist))?;
    let mut out = Outputs {
        command: session
            .declare_publisher(keys.effort_command.clone())
            .encoding(cdr_encoding(TYPE_JOINT_STATE))
            .priority(Priority::RealTime)
            .express(true)
            .congestion_control(cc)
            .wait()
            .map_err(|e| anyhow!("declaring {}: {e}", keys.effort_command))?,
        diagnostics: session
            .declare_publisher(keys.diagnostics.clone())
            .encoding(json_encoding())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| anyhow!("declaring {}: {e}", keys.diagnostics))?,
        status: session
            .declare_publisher(keys.status_controller.clone())
            .encoding(json_encoding())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| anyhow!("declaring {}: {e}", keys.status_controller))?,
        names: joint_names(&plan.model),
        w: CdrWriter::new(),
    };
    let mut inp = Inputs {
        rx,
        latest: Latest::default(),
        need_tcp: a.tcp == TcpSource::Measured,
        c: ControllerCounters::default(),
        log: RateLog::new(20),
        last: None,
    };
    let mut report = ControllerReport {
        node: "controller",
        robot: keys.robot.clone(),
        controller: cfg.controller.number(),
        pvc: cfg.pvc,
        k_gamma: cfg.k_gamma(),
        tcp: a.tcp,
        t_nom: fmu.as_ref().and_then(|f| f.t_nom).unwrap_or(plan.t_nom()),
        start: String::new(),
        approach: None,
        path_started: false,
        metrics: None,
        counters: ControllerCounters::default(),
        step_time: LatencyStats::default(),
        path_steps_per_second: 0.0,
        aborted: None,
    };
    let r = control(
        a,
        session,
        plan,
        cfg,
        stop,
        &keys,
        &mut inp,
        &mut out,
        &mut report,
        fmu,
    );
    let _ = sub_js.undeclare().wait();
    let _ = sub_pose.undeclare().wait();
    let _ = sub_twist.undeclare().wait();
    report.counters = inp.c.clone();
    if let Err(e) = r {
        out.status("error", &format!("{e:#}"));
        return Err(e);
    }
    match &report.aborted {
        Some(why) => out.status("stopped", why),
        None => out.status("finished", "the run is over"),
    }
    Ok(report)
}

/// How the run starts.
enum Start {
    /// The plant accepted the reset and reported this state.
    Reset(i64, Vector7),
    /// The plant refused, or serves no reset: approach from where it is.
    Approach(&'static str),
}

fn ask_reset(
    session: &zenoh::Session,
    keys: &Keys,
    q_start: &Vector7,
    names: &[String],
) -> anyhow::Result<Option<Result<JointState, String>>> {
    let req = JointState {
        header: Header::default(),
        name: names.to_vec(),
        position: q_start.as_slice().to_vec(),
        velocity: vec![0.0; NJ],
        effort: vec![],
    }
    .encode();
    let replies = session
        .get(keys.reset.clone())
        .payload(req)
        .encoding(cdr_encoding(TYPE_JOINT_STATE))
        .timeout(Duration::from_millis(1000))
        .wait()
        .map_err(|e| anyhow!("querying {}: {e}", keys.reset))?;
    let mut refused = None;
    while let Ok(reply) = replies.recv() {
        match reply.result() {
            Ok(sample) => match JointState::decode(&sample.payload().to_bytes()) {
                Ok(js) => return Ok(Some(Ok(js))),
                Err(e) => refused = Some(format!("unreadable reset reply: {e}")),
            },
            Err(err) => {
                let text = err
                    .payload()
                    .try_to_string()
                    .map(|s| s.into_owned())
                    .unwrap_or_else(|_| "(binary error payload)".into());
                refused = Some(text);
            }
        }
    }
    Ok(refused.map(Err))
}

#[allow(clippy::too_many_arguments)]
fn control(
    a: &ControllerArgs,
    session: &zenoh::Session,
    plan: &Arc<Plan>,
    cfg: &ControllerConfig,
    stop: &AtomicBool,
    keys: &Keys,
    inp: &mut Inputs,
    out: &mut Outputs,
    report: &mut ControllerReport,
    mut fmu: Option<FmuLaw>,
) -> anyhow::Result<()> {
    let model = &plan.model;
    // The FMU's planned start and T_nom where it reports them (it plans on its own model), else the plan's.
    let q_start = fmu
        .as_ref()
        .and_then(|f| f.q_start)
        .unwrap_or_else(|| plan.q_start());
    let t_nom = fmu.as_ref().and_then(|f| f.t_nom).unwrap_or(plan.t_nom());
    if let Some(f) = &fmu {
        eprintln!("{NODE}: hosting the FMU {} as the path controller", f.name);
    }
    let mut data = Data::new();
    let t0 = Instant::now();
    let startup = Duration::from_secs_f64(a.startup_timeout);
    let state_timeout = Duration::from_secs_f64(a.state_timeout_ms * 1e-3);
    let dt_ns = (cfg.dt * 1e9).round() as i64;
    let lockstep = !a.realtime;
    out.status(
        "starting",
        "asking the plant for a reset to the planned start",
    );
    eprintln!(
        "{NODE}: {}{} (k_gamma {}), T_nom = {:.4} s, q_start = {:?}",
        cfg.controller,
        if cfg.pvc { " + PVC" } else { "" },
        cfg.k_gamma(),
        t_nom,
        q_start
            .as_slice()
            .iter()
            .map(|v| (v * 1e4).round() / 1e4)
            .collect::<Vec<_>>()
    );
    // 1. Start-up: reset, or find out that there is none.
    let mut states_seen_at: Option<Instant> = None;
    let start = loop {
        if stop.load(Ordering::SeqCst) {
            report.aborted = Some("interrupted (SIGINT) before the plant was found".into());
            return Ok(());
        }
        if t0.elapsed() > startup {
            report.aborted = Some(format!(
                "no plant answered within {:.0} s (startup timeout)",
                a.startup_timeout
            ));
            eprintln!("{NODE}: {}", report.aborted.as_deref().unwrap_or(""));
            return Ok(());
        }
        match ask_reset(session, keys, &q_start, &out.names)? {
            Some(Ok(js)) => match vec7(&js.position, "reset reply position") {
                Ok(q) => break Start::Reset(js.header.stamp.ns(), q),
                Err(e) => eprintln!("{NODE}: bad reset reply: {e}"),
            },
            Some(Err(why)) => {
                eprintln!("{NODE}: the plant refused the reset ({why}); approaching the start");
                break Start::Approach("refused");
            }
            None => {}
        }
        // No queryable answered: a gateway without reset, or no plant yet.
        while let Ok(m) = inp.rx.try_recv() {
            inp.take(m);
        }
        if inp.any_state() {
            let since = *states_seen_at.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_secs(1) {
                eprintln!("{NODE}: the plant serves no reset; approaching the start");
                break Start::Approach("no_reset_service");
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    // 2. The first state.
    let first = match start {
        Start::Reset(stamp, q) => {
            report.start = "reset".into();
            inp.clear();
            loop {
                match inp.next(t0 + startup, stop, model, &mut data) {
                    // The reset state itself (lockstep re-publishes it), or a later one (realtime).
                    Next::Got(s) if s.stamp > stamp || (s.stamp == stamp && s.m.q == q) => break s,
                    Next::Got(_) => {
                        // A state from before the reset: wait for the reset one (re-published).
                        inp.latest = Latest::default();
                    }
                    Next::Timeout => {
                        report.aborted = Some("the plant reset but its state never came".into());
                        return Ok(());
                    }
                    Next::Stopped => {
                        report.aborted = Some("interrupted (SIGINT)".into());
                        return Ok(());
                    }
                }
            }
        }
        Start::Approach(why) => {
            report.start = why.into();
            match inp.next(t0 + startup, stop, model, &mut data) {
                Next::Got(s) => s,
                Next::Timeout => {
                    report.aborted = Some("no complete state came from the plant".into());
                    return Ok(());
                }
                Next::Stopped => {
                    report.aborted = Some("interrupted (SIGINT)".into());
                    return Ok(());
                }
            }
        }
    };
    let mut approach = if report.start == "reset" {
        None
    } else {
        let ap = Approach::plan(
            model,
            &mut data,
            &first.m.q,
            &q_start,
            ApproachConfig::default(),
            cfg.dt,
        )
        .map_err(|e| anyhow!("{e}"))?;
        eprintln!(
            "{NODE}: approach move of {:.2} s to the planned start",
            ap.duration
        );
        out.status("approach", "moving to the planned start configuration");
        Some(ap)
    };
    // 3. The loop: approach (when needed), then the path.
    let start_pt = plan.path.eval(0.0);
    let limits = RunLimits {
        time_factor: a.time_factor,
        tail_ticks: a.tail_ticks,
        stop_on_violation: false,
    };
    let mut law: Option<Box<dyn ControlLaw>> = None;
    let mut acc: Option<MetricsAccumulator> = None;
    let mut path_start: Option<(i64, Instant)> = None;
    let mut step_us: Vec<f64> = Vec::new();
    let mut lines: Vec<TickLine> = Vec::new();
    let mut recorder: Option<(TickSender, TickWriterHandle)> = match &a.record {
        Some(p) => Some(spawn_tick_writer(p).map_err(|e| anyhow!("{e}"))?),
        None => None,
    };
    let mut pending: Option<TickRecord> = None;
    let mut next_sample = Some(first);
    if approach.is_none() {
        law = Some(make_law(plan, cfg, &mut fmu)?);
        acc = Some(MetricsAccumulator::new(
            model.limits,
            limits,
            t_nom,
            cfg.dt,
            cfg.settle_max_time,
        ));
    }
    let abort = |report: &mut ControllerReport, out: &Outputs, why: String| {
        eprintln!("{NODE}: {why}; commands stopped");
        out.status("stopped", &why);
        report.aborted = Some(why);
    };
    let mut finished = false;
    while !finished {
        let s = match next_sample.take() {
            Some(s) => s,
            None => match inp.next(Instant::now() + state_timeout, stop, model, &mut data) {
                Next::Got(s) => s,
                Next::Timeout => {
                    let why = format!(
                        "stale state: no new state for {:.0} ms (last stamp {} ns)",
                        a.state_timeout_ms,
                        inp.last.unwrap_or(0)
                    );
                    abort(report, out, why);
                    break;
                }
                Next::Stopped => {
                    abort(report, out, "interrupted (SIGINT)".into());
                    break;
                }
            },
        };
        if let Some(l) = inp.last {
            let gap = s.stamp - l;
            if lockstep && gap > dt_ns + dt_ns / 2 {
                inp.c.out_of_sequence += 1;
                let why = format!(
                    "out of sequence: the state jumped from {l} ns to {} ns without our command (is the plant in realtime or safe mode?)",
                    s.stamp
                );
                abort(report, out, why);
                break;
            }
            if !lockstep && dt_ns > 0 && gap > dt_ns + dt_ns / 2 {
                inp.c.skipped += (gap / dt_ns - 1).max(0) as u64;
            }
        }
        inp.last = Some(s.stamp);
        inp.c.states += 1;
        if let Some(p) = pending.as_mut() {
            p.tau_applied = s.effort;
            if let Some((tx, _)) = &recorder {
                let _ = tx.send(p);
            }
            pending = None;
        }
        if let Some(ap) = approach.as_mut() {
            let tick = ap.step(model, &mut data, &s.m);
            out.command(s.stamp, &tick.tau)?;
            inp.c.commands += 1;
            let mut cmd = Command {
                tau: tick.tau,
                status: StepStatus::Ok,
                diag: Diagnostics::of_state(&PathState::start(), 0.0),
            };
            cmd.diag.p_d = start_pt.p;
            let mut d =
                DiagnosticsMsg::new(Time::from_ns(s.stamp), Stage::Approach, &cmd, &start_pt.r);
            d.position_error = (s.m.q - ap.q_to).amax();
            out.diagnostics(&d);
            lines.push(TickLine {
                stamp: s.stamp,
                stage: Stage::Approach,
                phase: Phase::Settling,
                q: s.m.q,
                dq: s.m.dq,
                effort: s.effort,
                tau_cmd: tick.tau,
                tau_sent: tick.tau,
            });
            if tick.done {
                report.approach = Some(ApproachReport {
                    from: ap.q_from.as_slice().to_vec(),
                    to: ap.q_to.as_slice().to_vec(),
                    duration: ap.duration,
                    ticks: ap.ticks(),
                });
                eprintln!(
                    "{NODE}: approach done after {} ticks; starting the path",
                    ap.ticks()
                );
                approach = None;
                law = Some(make_law(plan, cfg, &mut fmu)?);
                acc = Some(MetricsAccumulator::new(
                    model.limits,
                    limits,
                    t_nom,
                    cfg.dt,
                    cfg.settle_max_time,
                ));
            }
            continue;
        }
        let (Some(law), Some(acc)) = (law.as_mut(), acc.as_mut()) else {
            return Err(anyhow!("internal: no control law on the path"));
        };
        if path_start.is_none() {
            path_start = Some((s.stamp, Instant::now()));
            report.path_started = true;
            eprintln!("{NODE}: path controller started");
            out.status("path", "path controller started");
        }
        let t_step = Instant::now();
        let cmd = match law.step(&s.m) {
            Ok(c) => c,
            Err(why) => {
                abort(report, out, why);
                break;
            }
        };
        step_us.push(t_step.elapsed().as_secs_f64() * 1e6);
        if cmd.status != StepStatus::Ok {
            abort(report, out, format!("controller status {:?}", cmd.status));
            break;
        }
        let r_d = plan.path.eval(cmd.diag.s).r;
        let mut tau = cmd.tau;
        if clamp_torque(&mut tau, &model.limits) {
            inp.c.clamped += 1;
        }
        out.command(s.stamp, &tau)?;
        inp.c.commands += 1;
        out.diagnostics(&DiagnosticsMsg::new(
            Time::from_ns(s.stamp),
            Stage::Path,
            &cmd,
            &r_d,
        ));
        acc.push(&s.m, &s.p_e, &s.r_e, &cmd, &r_d);
        if a.ticks_out.is_some() {
            lines.push(TickLine {
                stamp: s.stamp,
                stage: Stage::Path,
                phase: cmd.diag.phase,
                q: s.m.q,
                dq: s.m.dq,
                effort: s.effort,
                tau_cmd: cmd.tau,
                tau_sent: tau,
            });
        }
        if recorder.is_some() {
            let base = path_start.map_or(s.stamp, |p| p.0);
            pending = Some(TickRecord {
                time: (s.stamp - base) as f64 * 1e-9,
                q: s.m.q,
                dq: s.m.dq,
                tau_applied: tau,
                command: cmd,
                p_e: s.p_e,
                r_e: s.r_e,
                r_d,
            });
        }
        finished = match a.duration {
            Some(d) => {
                let base = path_start.map_or(s.stamp, |p| p.0);
                (s.stamp - base + dt_ns) as f64 * 1e-9 >= d
            }
            None => acc.should_stop(law.phase()),
        };
    }
    if let (Some(law), Some(acc)) = (law.as_ref(), acc.as_ref()) {
        if report.path_started {
            report.metrics = Some(acc.finish(law.t_end(), law.infeasible_ticks()));
        }
    }
    if let Some((_, t)) = path_start {
        let secs = t.elapsed().as_secs_f64();
        if secs > 0.0 {
            report.path_steps_per_second = step_us.len() as f64 / secs;
        }
    }
    report.step_time = LatencyStats::of(&step_us);
    if let Some((tx, handle)) = recorder.take() {
        if let Some(p) = pending.take() {
            let _ = tx.send(&p);
        }
        let path = tx.path().to_path_buf();
        drop(tx);
        let stats = join_tick_writer(handle, &path).map_err(|e| anyhow!("{e}"))?;
        eprintln!(
            "{NODE}: recorded {} messages to {}",
            stats.total_messages,
            stats.path.display()
        );
    }
    if let Some(p) = &a.ticks_out {
        write_ticks(p, &lines)?;
    }
    if report.aborted.is_none() {
        eprintln!("{NODE}: run finished");
    }
    Ok(())
}
