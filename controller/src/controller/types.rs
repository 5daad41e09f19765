//! The plain values of a tick: what goes in ([`Measurement`]), what comes out ([`Command`] with its
//! [`Diagnostics`]), and the path state carried between ticks ([`PathState`]).

use crate::model::{Data, Vector7};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The measured TCP pose and twist (base frame), e.g. from a workspace sensor or the true kinematics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TcpMeasurement {
    pub p: Vector3<f64>,
    pub r: Matrix3<f64>,
    pub v: Vector3<f64>,
    pub w: Vector3<f64>,
}

/// One tick's input.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    pub q: Vector7,
    pub dq: Vector7,
    /// The measured TCP; used when [`crate::config::ControllerConfig::measured_pose`] is set, else the controller's model
    /// computes it from q, q̇.
    pub tcp: Option<TcpMeasurement>,
}

impl Measurement {
    /// The measurement of a robot described by `model` at (q, q̇): its TCP pose and twist from that model's
    /// kinematics (what a simulated plant or a perfect workspace sensor reports).
    pub fn from_model(
        model: &crate::model::Model,
        data: &mut Data,
        q: &Vector7,
        dq: &Vector7,
    ) -> Measurement {
        let k = crate::model::tcp_kinematics(model, data, q, dq);
        Measurement {
            q: *q,
            dq: *dq,
            tcp: Some(TcpMeasurement {
                p: k.pose.p,
                r: k.pose.r,
                v: k.twist.fixed_rows::<3>(0).into_owned(),
                w: k.twist.fixed_rows::<3>(3).into_owned(),
            }),
        }
    }
}

/// The phase of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Regulating at s = 0 until the robot has settled; the path clock has not started.
    Settling = 0,
    /// Following the path; the clock runs.
    Path = 1,
    /// s reached 1; regulating at the end pose.
    Done = 2,
}

/// What happened in a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StepStatus {
    Ok,
    /// A measurement field was not finite (named); the previous torque is held and the state does not advance.
    InvalidMeasurement(&'static str),
    /// A factorisation of B̂ or Λ⁻¹ failed; the previous torque is held.
    Singular,
}

/// Diagnostics of a tick, from the same call as the torque.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Time on the path clock (0 while settling).
    pub t: f64,
    pub s: f64,
    pub s_dot: f64,
    pub s_ddot: f64,
    pub gamma: f64,
    pub s_ddot_min: f64,
    pub s_ddot_max: f64,
    /// s̈_min ≤ s̈_max (always true without PVC, where no bounds are applied).
    pub feasible: bool,
    pub phase: Phase,
    /// The nominal ṡ_r(s), s̈_r(s).
    pub s_dot_r: f64,
    pub s_ddot_r: f64,
    pub p_d: Vector3<f64>,
    /// ‖Δp‖ (m) against the TCP the controller used.
    pub position_error: f64,
    /// 2·atan2(‖ε‖, |η|) (rad).
    pub angle_error: f64,
    /// Largest amount by which the law's torque β1 s̈ + β2 leaves its limit (N m, 0 when inside), before
    /// the output is saturated.
    pub torque_excess: f64,
    /// The law's torque left a limit and the output was saturated.
    pub saturated: bool,
    /// The law's torque β1 s̈ + β2 before saturation (equal to [`Command::tau`] when not saturated).
    pub tau_law: Vector7,
    /// The look-ahead's cap on s̈ (+∞ when none; [`crate::lookahead`]).
    pub s_ddot_cap: f64,
    /// With `torque_rate_bounds`: the torque had to be clipped to the rate band of the last command.
    #[serde(default)]
    pub rate_clipped: bool,
}

impl Diagnostics {
    /// The diagnostics of a path state before the tick computes anything: no bounds, no errors.
    pub fn of_state(st: &PathState, dt: f64) -> Diagnostics {
        Diagnostics {
            t: st.path_ticks as f64 * dt,
            s: st.s,
            s_dot: st.s_dot,
            s_ddot: 0.0,
            gamma: st.gamma,
            s_ddot_min: f64::NEG_INFINITY,
            s_ddot_max: f64::INFINITY,
            feasible: true,
            phase: st.phase,
            s_dot_r: 0.0,
            s_ddot_r: 0.0,
            p_d: Vector3::zeros(),
            position_error: 0.0,
            angle_error: 0.0,
            torque_excess: 0.0,
            saturated: false,
            tau_law: Vector7::zeros(),
            s_ddot_cap: f64::INFINITY,
            rate_clipped: false,
        }
    }
}

/// One tick's output.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Command {
    /// The commanded joint torques, inside [τ_min, τ_max] of the controller's model: the law's torque,
    /// saturated joint by joint where it leaves a limit ([`Diagnostics::saturated`]).
    pub tau: Vector7,
    pub status: StepStatus,
    pub diag: Diagnostics,
}

/// The path state carried between ticks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathState {
    pub s: f64,
    pub s_dot: f64,
    pub gamma: f64,
    pub phase: Phase,
    /// Ticks since the first call.
    pub ticks: u64,
    /// Ticks on the path clock.
    pub path_ticks: u64,
    /// Ticks with s̈_min > s̈_max.
    pub infeasible_ticks: u64,
    /// Ticks whose torque was saturated.
    #[serde(default)]
    pub saturated_ticks: u64,
    /// With `torque_rate_bounds`: ticks whose torque had to be clipped to the rate band.
    #[serde(default)]
    pub rate_clipped_ticks: u64,
    /// With the robot-limit bounds: path ticks where their intersection with the torque bounds was empty and
    /// the rate bound (`rate_relaxed_ticks`) or the velocity bound too (`velocity_relaxed_ticks`) was dropped.
    #[serde(default)]
    pub rate_relaxed_ticks: u64,
    #[serde(default)]
    pub velocity_relaxed_ticks: u64,
    /// Time from the clock start to s = 1, once reached (interpolated inside the last tick).
    pub t_end: Option<f64>,
    /// p_d(0) minus the first measured TCP position: the start phase blends this offset away.
    pub start_offset: Option<Vector3<f64>>,
}

impl PathState {
    /// At rest at s = 0, settling, γ = 1.
    pub fn start() -> Self {
        PathState {
            s: 0.0,
            s_dot: 0.0,
            gamma: 1.0,
            phase: Phase::Settling,
            ticks: 0,
            path_ticks: 0,
            infeasible_ticks: 0,
            saturated_ticks: 0,
            rate_clipped_ticks: 0,
            rate_relaxed_ticks: 0,
            velocity_relaxed_ticks: 0,
            t_end: None,
            start_offset: None,
        }
    }
}
