//! One closed-loop run: a controller on a plan against the plant, with the metrics of the paper's tables.

use crate::plant::{Plant, PlantConfig, PlantCounters, PlantError, SafetyStop};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use tspvc_controller::config::{ConfigError, ControllerConfig};
use tspvc_controller::controller::{
    Command, Controller, LoadIdentification, Measurement, Phase, StepStatus,
};
use tspvc_controller::geometry::angle_between;
use tspvc_controller::model::{Limits, Model, Vector7, NJ};
use tspvc_controller::options::within;
use tspvc_controller::plan::Plan;

/// One tick as recorded: the controller's measurement, command and diagnostics, and the plant's truth.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct TickRecord {
    /// Simulated time since the start of the run (s).
    pub time: f64,
    pub q: Vector7,
    pub dq: Vector7,
    pub tau_applied: Vector7,
    pub command: Command,
    /// The true TCP pose.
    pub p_e: Vector3<f64>,
    pub r_e: Matrix3<f64>,
    /// The desired orientation R_d(s).
    pub r_d: Matrix3<f64>,
}

/// The metrics of a run (the columns of Tables I and II, and ours). This one record, with these key
/// spellings (the paper's `T`, `dP`), is what every JSON file and report of the project writes: `study.json`,
/// `tspvc run --json`, the bridge's controller report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// s reached 1 within the time limit.
    pub completed: bool,
    /// Path traversal time from the clock start to s = 1 (s); the time limit when not completed.
    #[serde(rename = "T")]
    pub t: f64,
    /// (T − T_nom)/T_nom.
    #[serde(rename = "dP")]
    pub dp: f64,
    pub rmse_pos_mm: f64,
    pub rmse_angle_rad: f64,
    pub emax_pos_mm: f64,
    pub emax_angle_rad: f64,
    /// Path ticks with a commanded torque beyond a limit.
    pub torque_violation_ticks: u64,
    #[serde(rename = "max_torque_excess_Nm")]
    pub max_torque_excess_nm: f64,
    /// Path ticks with s̈_min > s̈_max.
    pub infeasible_ticks: u64,
    pub min_gamma: f64,
    /// Path ticks with a joint beyond its velocity limit.
    pub velocity_limit_ticks: u64,
    /// Path ticks with a joint beyond its position limit.
    pub position_limit_ticks: u64,
    /// Path ticks (clock start to s = 1).
    pub ticks: u64,
    /// Ticks spent settling at s = 0 before the clock started.
    pub settle_ticks: u64,
    /// The robot's limits in the controller (`torque_rate_bounds`, `velocity_bounds`): ticks whose torque it
    /// clipped to the rate band, and path ticks where it dropped the rate or the velocity bound because
    /// they left no s̈ inside the torque bounds. Left out of the JSON when zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rate_clipped_ticks: u64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rate_relaxed_ticks: u64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub velocity_relaxed_ticks: u64,
    /// Steps in which the plant's torque-rate limiter clipped the applied torque
    /// ([`PlantConfig::torque_rate_limit`]). Left out of the JSON when zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub plant_rate_limited_steps: u64,
    /// The plant's safety stop, when it stopped the run ([`PlantConfig::safety_stop`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<StopReport>,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// A safety stop as the metrics record it: where on the path, and the line a log prints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StopReport {
    #[serde(flatten)]
    pub stop: SafetyStop,
    /// The path parameter of the tick whose step ended in the stop.
    pub s: f64,
    /// "stopped: joint 4 velocity 2.310 > 2.175 rad/s at t = 0.730 s, s = 0.341".
    pub message: String,
}

impl StopReport {
    pub fn new(stop: SafetyStop, s: f64) -> StopReport {
        StopReport {
            message: format!("stopped: {}, s = {s:.3}", stop.describe()),
            stop,
            s,
        }
    }
}

/// An event of a run, for its log and its recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunEvent {
    /// Simulated time since the start of the run (s).
    pub time: f64,
    /// Foxglove's log levels: 2 info, 3 warning, 4 error.
    pub level: u8,
    pub message: String,
}

/// A finished run.
#[derive(Debug)]
pub struct RunOutcome {
    pub metrics: RunMetrics,
    pub records: Vec<TickRecord>,
    pub counters: PlantCounters,
    /// What the controller's load identification found at the end of the settle phase (when on), or why
    /// its replanning failed (the run went on with the plan it had).
    pub identification: Option<Result<LoadIdentification, String>>,
    /// The load identification's line and the safety stop, in time order.
    pub events: Vec<RunEvent>,
}

/// A run failure (configuration or a diverging plant).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A run limit out of its range.
    #[error("run limits: {0}")]
    Limits(String),
    #[error(transparent)]
    Plant(#[from] PlantError),
}

/// The run's limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunLimits {
    /// The path must be done within this many times T_nom after the clock starts.
    pub time_factor: f64,
    /// Ticks recorded after s = 1 (the robot regulating at the end pose).
    pub tail_ticks: u64,
    /// Stop at the first commanded-torque violation on the path (for tuning).
    pub stop_on_violation: bool,
}

/// The largest `time_factor` and `tail_ticks` a run takes (a run of 1e3 × T_nom, or 1e7 ticks after the
/// path, is already hours).
pub const MAX_TIME_FACTOR: f64 = 1e3;
pub const MAX_TAIL_TICKS: u64 = 10_000_000;

impl RunLimits {
    /// Checks the limits: `time_factor` in (0, 1e3], `tail_ticks` at most 1e7.
    pub fn validate(&self) -> Result<(), RunError> {
        if !(self.time_factor.is_finite() && self.time_factor > 0.0)
            || self.time_factor > MAX_TIME_FACTOR
        {
            return Err(RunError::Limits(format!(
                "time_factor must be in (0, {MAX_TIME_FACTOR}], got {}",
                self.time_factor
            )));
        }
        within("tail_ticks", self.tail_ticks, 0, MAX_TAIL_TICKS).map_err(RunError::Limits)
    }
}

impl Default for RunLimits {
    fn default() -> Self {
        RunLimits {
            time_factor: 5.0,
            tail_ticks: 100,
            stop_on_violation: false,
        }
    }
}

/// Runs `ctrl` on `plan` against the plant `plant_cfg` of the nominal model, starting at rest at the planned
/// start configuration. `record` keeps every tick.
pub fn run(
    plan: &Arc<Plan>,
    nominal: &Model,
    ctrl: &ControllerConfig,
    plant_cfg: &PlantConfig,
    limits: &RunLimits,
    record: bool,
) -> Result<RunOutcome, RunError> {
    limits.validate()?;
    let mut controller = Controller::new(plan.clone(), ctrl.clone())?;
    let mut plant = Plant::new(nominal, plant_cfg.clone(), plan.q_start())?;
    let dt = ctrl.dt;
    let mut acc = MetricsAccumulator::new(
        plan.model.limits,
        *limits,
        plan.t_nom(),
        dt,
        ctrl.settle_max_time,
    );
    let mut records = Vec::new();
    let mut identification = None;
    let mut stopped = None;
    let mut events = Vec::new();
    loop {
        let m: Measurement = plant.measure();
        let cmd = controller.step(&m);
        if cmd.status != StepStatus::Ok {
            break;
        }
        if controller.identification_pending() {
            let id = controller.identify_load();
            let line = match &id {
                Ok(id) => id.as_ref().map(|id| (2, id.describe())),
                Err(e) => Some((3, LoadIdentification::failed(e))),
            };
            if let Some((level, message)) = line {
                events.push(RunEvent {
                    time: plant.t,
                    level,
                    message,
                });
            }
            identification = id.map_err(|e| e.to_string()).transpose();
        }
        let tcp = m
            .tcp
            .unwrap_or(tspvc_controller::controller::TcpMeasurement {
                p: Vector3::zeros(),
                r: Matrix3::identity(),
                v: Vector3::zeros(),
                w: Vector3::zeros(),
            });
        let r_d = controller.plan().path.eval(cmd.diag.s).r;
        acc.push(&m, &tcp.p, &tcp.r, &cmd, &r_d);
        plant.step(&cmd.tau)?;
        if record {
            records.push(TickRecord {
                time: plant.t - dt,
                q: m.q,
                dq: m.dq,
                tau_applied: plant.tau_applied,
                command: cmd,
                p_e: tcp.p,
                r_e: tcp.r,
                r_d,
            });
        }
        if let Some(stop) = plant.stopped {
            let report = StopReport::new(stop, cmd.diag.s);
            events.push(RunEvent {
                time: plant.t,
                level: 4,
                message: report.message.clone(),
            });
            stopped = Some(report);
            break;
        }
        if acc.should_stop(controller.state().phase) {
            break;
        }
    }
    let st = controller.state();
    let mut metrics = acc.finish(st.t_end, st.infeasible_ticks);
    metrics.stopped = stopped;
    metrics.rate_clipped_ticks = st.rate_clipped_ticks;
    metrics.rate_relaxed_ticks = st.rate_relaxed_ticks;
    metrics.velocity_relaxed_ticks = st.velocity_relaxed_ticks;
    metrics.plant_rate_limited_steps = plant.counters.rate_limited_steps;
    Ok(RunOutcome {
        metrics,
        records,
        counters: plant.counters,
        identification,
        events,
    })
}

/// The metrics of a run, accumulated tick by tick: [`run`] uses it, and so does the zenoh bridge's controller
/// node, so a lockstep network run gives the same [`RunMetrics`], bit for bit.
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    lim: Limits,
    limits: RunLimits,
    t_nom: f64,
    dt: f64,
    max_path_ticks: u64,
    max_settle: u64,
    sum_p2: f64,
    sum_a2: f64,
    emax_p: f64,
    emax_a: f64,
    viol_ticks: u64,
    max_excess: f64,
    min_gamma: f64,
    path_ticks: u64,
    vel_ticks: u64,
    pos_ticks: u64,
    settle_ticks: u64,
    tail: u64,
}

impl MetricsAccumulator {
    /// `lim`: the controller model's limits; `t_nom`: the plan's T_nom; `dt`: the control interval;
    /// `settle_max_time`: the controller's.
    pub fn new(lim: Limits, limits: RunLimits, t_nom: f64, dt: f64, settle_max_time: f64) -> Self {
        MetricsAccumulator {
            lim,
            limits,
            t_nom,
            dt,
            max_path_ticks: (limits.time_factor * t_nom / dt).ceil() as u64,
            max_settle: (settle_max_time / dt).ceil() as u64 + 1,
            sum_p2: 0.0,
            sum_a2: 0.0,
            emax_p: 0.0,
            emax_a: 0.0,
            viol_ticks: 0,
            max_excess: 0.0,
            min_gamma: 1.0,
            path_ticks: 0,
            vel_ticks: 0,
            pos_ticks: 0,
            settle_ticks: 0,
            tail: 0,
        }
    }

    /// One tick: the measurement, the TCP it reported (p_e, R_e: the plant's truth), the command, and R_d(s).
    pub fn push(
        &mut self,
        m: &Measurement,
        p_e: &Vector3<f64>,
        r_e: &Matrix3<f64>,
        cmd: &Command,
        r_d: &Matrix3<f64>,
    ) {
        let lim = &self.lim;
        match cmd.diag.phase {
            Phase::Settling => self.settle_ticks += 1,
            Phase::Path => {
                self.path_ticks += 1;
                let ep = (cmd.diag.p_d - p_e).norm();
                let ea = angle_between(r_e, r_d);
                self.sum_p2 += ep * ep;
                self.sum_a2 += ea * ea;
                self.emax_p = self.emax_p.max(ep);
                self.emax_a = self.emax_a.max(ea);
                // The law's torque before saturation (the paper's violation metric).
                let excess = cmd.diag.torque_excess;
                if excess > 1e-9 {
                    self.viol_ticks += 1;
                }
                self.max_excess = self.max_excess.max(excess);
                self.min_gamma = self.min_gamma.min(cmd.diag.gamma);
                if (0..NJ).any(|i| m.dq[i].abs() > lim.qd_max[i]) {
                    self.vel_ticks += 1;
                }
                if (0..NJ).any(|i| m.q[i] < lim.q_min[i] || m.q[i] > lim.q_max[i]) {
                    self.pos_ticks += 1;
                }
            }
            Phase::Done => self.tail += 1,
        }
    }

    /// The stop rule of `run` after the command of a tick was applied; `phase_after` is the controller's
    /// phase after the tick.
    pub fn should_stop(&self, phase_after: Phase) -> bool {
        let stop = self.limits.stop_on_violation && self.viol_ticks > 0;
        let done = phase_after == Phase::Done && self.tail >= self.limits.tail_ticks;
        stop || done
            || self.path_ticks >= self.max_path_ticks
            || self.settle_ticks > self.max_settle
    }

    /// The metrics; `t_end` and `infeasible_ticks` come from the controller's state.
    pub fn finish(&self, t_end: Option<f64>, infeasible_ticks: u64) -> RunMetrics {
        let completed = t_end.is_some();
        let t = t_end.unwrap_or(self.path_ticks as f64 * self.dt);
        let n = self.path_ticks.max(1) as f64;
        RunMetrics {
            completed,
            t,
            dp: (t - self.t_nom) / self.t_nom,
            rmse_pos_mm: (self.sum_p2 / n).sqrt() * 1e3,
            rmse_angle_rad: (self.sum_a2 / n).sqrt(),
            emax_pos_mm: self.emax_p * 1e3,
            emax_angle_rad: self.emax_a,
            torque_violation_ticks: self.viol_ticks,
            max_torque_excess_nm: self.max_excess,
            infeasible_ticks,
            min_gamma: self.min_gamma,
            velocity_limit_ticks: self.vel_ticks,
            position_limit_ticks: self.pos_ticks,
            ticks: self.path_ticks,
            settle_ticks: self.settle_ticks,
            rate_clipped_ticks: 0,
            rate_relaxed_ticks: 0,
            velocity_relaxed_ticks: 0,
            plant_rate_limited_steps: 0,
            stopped: None,
        }
    }
}
