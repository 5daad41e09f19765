//! What the controller node did: its counters, the approach move, the run's metrics, and why it stopped
//! early when it did ([`Abort`], with the exit code of each reason).

use super::args::TcpSource;
use crate::util::LatencyStats;
use serde::{Serialize, Serializer};
use tspvc_plant_sim::run::RunMetrics;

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
    /// Realtime: states answered with the held torque while the law worked between ticks (the replanning
    /// after the load identification).
    pub held_during_work: u64,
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

/// Why the run stopped before its end.
#[derive(Clone, Debug, PartialEq)]
pub enum Abort {
    /// SIGINT (before or after the plant was found).
    Interrupted { before_plant: bool },
    /// No plant answered within the startup timeout (s).
    NoPlant { timeout_s: f64 },
    /// The plant accepted the reset but its state never came.
    ResetStateNeverCame,
    /// The plant serves no reset and no complete state came.
    NoCompleteState,
    /// No new state for `ms` (the last one stepped on had this stamp).
    Stale { ms: f64, last_ns: i64 },
    /// Lockstep: the state jumped ahead of the command just sent.
    OutOfSequence { from_ns: i64, to_ns: i64 },
    /// The control law failed (an FMU that returned an error, with its reason).
    Law(String),
    /// The controller's tick did not succeed (a non-finite measurement, a singular factorisation).
    Status(String),
}

impl std::fmt::Display for Abort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Abort::Interrupted { before_plant: true } => {
                write!(f, "interrupted (SIGINT) before the plant was found")
            }
            Abort::Interrupted { .. } => write!(f, "interrupted (SIGINT)"),
            Abort::NoPlant { timeout_s } => {
                write!(f, "no plant answered within {timeout_s:.0} s (startup timeout)")
            }
            Abort::ResetStateNeverCame => write!(f, "the plant reset but its state never came"),
            Abort::NoCompleteState => write!(f, "no complete state came from the plant"),
            Abort::Stale { ms, last_ns } => write!(
                f,
                "stale state: no new state for {ms:.0} ms (last stamp {last_ns} ns)"
            ),
            Abort::OutOfSequence { from_ns, to_ns } => write!(
                f,
                "out of sequence: the state jumped from {from_ns} ns to {to_ns} ns without our command (is the plant in realtime or safe mode?)"
            ),
            Abort::Law(why) => write!(f, "{why}"),
            Abort::Status(why) => write!(f, "controller status {why}"),
        }
    }
}

impl Abort {
    /// The process's exit code: 0 after SIGINT, 4 when no plant was found, 3 for a fault of the run.
    pub fn exit_code(&self) -> u8 {
        match self {
            Abort::Interrupted { .. } => 0,
            Abort::NoPlant { .. } => 4,
            _ => 3,
        }
    }
}

fn as_text<S: Serializer>(a: &Option<Abort>, s: S) -> Result<S::Ok, S::Error> {
    match a {
        Some(a) => s.serialize_str(&a.to_string()),
        None => s.serialize_none(),
    }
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
    /// The run metrics of the path (the record every tool writes), when the path was started.
    pub metrics: Option<RunMetrics>,
    pub counters: ControllerCounters,
    /// Wall time of the control law's step per tick (the most recent ticks).
    pub step_time: LatencyStats,
    /// Path ticks per second of wall clock (lockstep: the network loop's rate).
    pub path_steps_per_second: f64,
    /// Why the run stopped early (stale state, out of sequence, interrupted, controller status), or null.
    #[serde(serialize_with = "as_text")]
    pub aborted: Option<Abort>,
    /// Realtime: the scheduling the 1 kHz thread obtained.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scheduling: Option<crate::rt::RtReport>,
}

impl ControllerReport {
    /// The process's exit code for this report (0 when the run ended normally).
    pub fn exit_code(&self) -> u8 {
        self.aborted.as_ref().map_or(0, Abort::exit_code)
    }
}
