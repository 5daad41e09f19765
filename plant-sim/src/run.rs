//! One closed-loop run: a controller on a plan against the plant, with the metrics of the paper's tables.

use crate::plant::{Plant, PlantConfig, PlantCounters, PlantError};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use tspvc::config::{ConfigError, ControllerConfig};
use tspvc::controller::{Command, Controller, Measurement, Phase, StepStatus};
use tspvc::model::{Model, Vector7, NJ};
use tspvc::plan::Plan;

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

/// The metrics of a run (the columns of Tables I and II, and ours).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// s reached 1 within the time limit.
    pub completed: bool,
    /// Path traversal time from the clock start to s = 1 (s); the time limit when not completed.
    pub t: f64,
    /// (T − T_nom)/T_nom.
    pub dp: f64,
    pub rmse_pos_mm: f64,
    pub rmse_angle_rad: f64,
    pub emax_pos_mm: f64,
    pub emax_angle_rad: f64,
    /// Path ticks with a commanded torque beyond a limit.
    pub torque_violation_ticks: u64,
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
}

/// A finished run.
#[derive(Debug)]
pub struct RunOutcome {
    pub metrics: RunMetrics,
    pub records: Vec<TickRecord>,
    pub counters: PlantCounters,
}

/// A run failure (configuration or a diverging plant).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] ConfigError),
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

impl Default for RunLimits {
    fn default() -> Self {
        RunLimits {
            time_factor: 5.0,
            tail_ticks: 100,
            stop_on_violation: false,
        }
    }
}

/// The angle 2·atan2(‖ε‖, |η|) of R_eᵀ R_d.
pub fn angle_between(r_e: &Matrix3<f64>, r_d: &Matrix3<f64>) -> f64 {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(
        &nalgebra::Rotation3::from_matrix_unchecked(r_e.tr_mul(r_d)),
    );
    2.0 * q.imag().norm().atan2(q.w.abs())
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
    let mut controller = Controller::new(plan.clone(), ctrl.clone())?;
    let mut plant = Plant::new(nominal, plant_cfg.clone(), plan.q_start())?;
    let t_nom = plan.t_nom();
    let dt = ctrl.dt;
    let max_path_ticks = (limits.time_factor * t_nom / dt).ceil() as u64;
    let max_settle = (ctrl.settle_max_time / dt).ceil() as u64 + 1;
    let lim = plan.model.limits;
    let mut records = Vec::new();
    let (mut sum_p2, mut sum_a2, mut emax_p, mut emax_a) = (0.0, 0.0, 0.0f64, 0.0f64);
    let (mut viol_ticks, mut max_excess, mut min_gamma) = (0u64, 0.0f64, 1.0f64);
    let mut path_ticks = 0u64;
    let (mut vel_ticks, mut pos_ticks) = (0u64, 0u64);
    let mut settle_ticks = 0u64;
    let mut tail = 0u64;
    loop {
        let m: Measurement = plant.measure();
        let cmd = controller.step(&m);
        if cmd.status != StepStatus::Ok {
            break;
        }
        let tcp = m.tcp.unwrap_or(tspvc::controller::TcpMeasurement {
            p: Vector3::zeros(),
            r: Matrix3::identity(),
            v: Vector3::zeros(),
            w: Vector3::zeros(),
        });
        let r_d = plan.path.eval(cmd.diag.s).r;
        match cmd.diag.phase {
            Phase::Settling => settle_ticks += 1,
            Phase::Path => {
                path_ticks += 1;
                let ep = (cmd.diag.p_d - tcp.p).norm();
                let ea = angle_between(&tcp.r, &r_d);
                sum_p2 += ep * ep;
                sum_a2 += ea * ea;
                emax_p = emax_p.max(ep);
                emax_a = emax_a.max(ea);
                let excess = (0..NJ)
                    .map(|i| (cmd.tau[i] - lim.tau_max[i]).max(lim.tau_min[i] - cmd.tau[i]))
                    .fold(0.0, f64::max);
                if excess > 1e-9 {
                    viol_ticks += 1;
                }
                max_excess = max_excess.max(excess);
                min_gamma = min_gamma.min(cmd.diag.gamma);
                if (0..NJ).any(|i| m.dq[i].abs() > lim.qd_max[i]) {
                    vel_ticks += 1;
                }
                if (0..NJ).any(|i| m.q[i] < lim.q_min[i] || m.q[i] > lim.q_max[i]) {
                    pos_ticks += 1;
                }
            }
            Phase::Done => tail += 1,
        }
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
        let stop = limits.stop_on_violation && viol_ticks > 0;
        let done = controller.state().phase == Phase::Done && tail >= limits.tail_ticks;
        if stop || done || path_ticks >= max_path_ticks || settle_ticks > max_settle {
            break;
        }
    }
    let st = controller.state();
    let completed = st.t_end.is_some();
    let t = st.t_end.unwrap_or(path_ticks as f64 * dt);
    let n = path_ticks.max(1) as f64;
    Ok(RunOutcome {
        metrics: RunMetrics {
            completed,
            t,
            dp: (t - t_nom) / t_nom,
            rmse_pos_mm: (sum_p2 / n).sqrt() * 1e3,
            rmse_angle_rad: (sum_a2 / n).sqrt(),
            emax_pos_mm: emax_p * 1e3,
            emax_angle_rad: emax_a,
            torque_violation_ticks: viol_ticks,
            max_torque_excess_nm: max_excess,
            infeasible_ticks: st.infeasible_ticks,
            min_gamma,
            velocity_limit_ticks: vel_ticks,
            position_limit_ticks: pos_ticks,
            ticks: path_ticks,
            settle_ticks,
        },
        records,
        counters: plant.counters,
    })
}
