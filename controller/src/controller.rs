//! The TS-PVC controller: Cartesian inverse-dynamics control with nullspace control (eqs. (9)–(15),
//! (24)–(26)), parameterised in (s, ṡ, s̈) as τ = β1 s̈ + β2 (16)–(18), with the path acceleration chosen
//! online by path-velocity control (21)–(23). One call of [`Controller::step`] is one control tick
//! (notes §3.3). The tick allocates nothing and cannot panic on any input.

use crate::config::{ConfigError, ControllerConfig, Feedforward, InfeasiblePolicy, Nullspace};
use crate::geometry::quaternion_error;
use crate::lookahead::{sddot_cap, LookaheadInput};
use crate::model::{tick_terms, Data, Matrix6x7, Vector7, NJ};
use crate::plan::Plan;
use crate::topp::interval_with_skip;
use nalgebra::{Matrix3, Matrix6, Matrix6x2, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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
    /// The measured TCP; used when [`ControllerConfig::measured_pose`] is set, else the controller's model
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
    /// Largest amount by which a commanded torque leaves its limit (N m, 0 when inside).
    pub torque_excess: f64,
    /// The look-ahead's cap on s̈ (+∞ when none; [`crate::lookahead`]).
    pub s_ddot_cap: f64,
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
            s_ddot_cap: f64::INFINITY,
        }
    }
}

/// One tick's output.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Command {
    /// The commanded joint torques (not clipped; the actuator saturates).
    pub tau: Vector7,
    pub status: StepStatus,
    pub diag: Diagnostics,
}

/// The task-space controller terms of one tick: τ = β1 s̈ + β2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueMap {
    pub beta1: Vector7,
    pub beta2: Vector7,
}

/// A time-domain offset of the position reference (start phase): p_ref = p_d + p, with velocity v and
/// acceleration a.
#[derive(Clone, Copy, Debug, PartialEq)]
struct RefOffset {
    p: Vector3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
}

impl RefOffset {
    const NONE: RefOffset = RefOffset {
        p: Vector3::new(0.0, 0.0, 0.0),
        v: Vector3::new(0.0, 0.0, 0.0),
        a: Vector3::new(0.0, 0.0, 0.0),
    };

    /// −(1 − σ(t/T)) Δ0 with the quintic blend σ: from the first measured position to p_d(0) in T.
    fn blend(delta0: &Vector3<f64>, t: f64, ramp: f64) -> RefOffset {
        if ramp <= 0.0 || t >= ramp {
            return RefOffset::NONE;
        }
        let x = (t / ramp).max(0.0);
        let sigma = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
        let dsigma = 30.0 * x * x * (1.0 - x) * (1.0 - x);
        let ddsigma = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x);
        RefOffset {
            p: -delta0 * (1.0 - sigma),
            v: delta0 * (dsigma / ramp),
            a: delta0 * (ddsigma / (ramp * ramp)),
        }
    }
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
            t_end: None,
            start_offset: None,
        }
    }
}

/// The TS-PVC controller of one planned path.
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    plan: Arc<Plan>,
    data: Data,
    k_gamma: f64,
    k_q: f64,
    d_q: f64,
    /// Controller 1's equilibrium ½(q_min + q_max).
    q0: Vector7,
    state: PathState,
    last_tau: Vector7,
}

impl Controller {
    /// A controller on a plan; checks the configuration.
    pub fn new(plan: Arc<Plan>, cfg: ControllerConfig) -> Result<Controller, ConfigError> {
        cfg.validate()?;
        let q0 = plan.model.q_mid();
        Ok(Controller {
            k_gamma: cfg.k_gamma(),
            k_q: cfg.k_q(),
            d_q: cfg.d_q(),
            q0,
            cfg,
            plan,
            data: Data::new(),
            state: PathState::start(),
            last_tau: Vector7::zeros(),
        })
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    pub fn plan(&self) -> &Arc<Plan> {
        &self.plan
    }

    pub fn state(&self) -> &PathState {
        &self.state
    }

    /// Back to the start: s = 0, settling, γ = 1.
    pub fn reset(&mut self) {
        self.state = PathState::start();
        self.last_tau = Vector7::zeros();
    }

    fn invalid(m: &Measurement, use_tcp: bool) -> Option<&'static str> {
        if m.q.iter().any(|v| !v.is_finite()) {
            return Some("q");
        }
        if m.dq.iter().any(|v| !v.is_finite()) {
            return Some("dq");
        }
        if use_tcp {
            match &m.tcp {
                None => return Some("tcp (measured_pose is set but no TCP measurement was given)"),
                Some(t) => {
                    if t.p.iter().any(|v| !v.is_finite()) {
                        return Some("tcp.p");
                    }
                    if t.r.iter().any(|v| !v.is_finite()) {
                        return Some("tcp.r");
                    }
                    if t.v.iter().chain(t.w.iter()).any(|v| !v.is_finite()) {
                        return Some("tcp twist");
                    }
                }
            }
        }
        None
    }

    /// The torque map β1, β2 at the measured state and the current (s, ṡ), with the errors it saw.
    /// Returns None when a factorisation fails.
    fn torque_map(
        &mut self,
        m: &Measurement,
        s: f64,
        sd: f64,
        offset: &RefOffset,
    ) -> Option<(TorqueMap, Vector3<f64>, f64, Vector3<f64>)> {
        let c = &self.cfg;
        let plan = &*self.plan;
        let (k, b, n) = tick_terms(&plan.model, &mut self.data, &m.q, &m.dq);
        let (pe, re, ve, we) = match (&m.tcp, c.measured_pose) {
            (Some(t), true) => (t.p, t.r, t.v, t.w),
            _ => (
                k.pose.p,
                k.pose.r,
                k.twist.fixed_rows::<3>(0).into_owned(),
                k.twist.fixed_rows::<3>(3).into_owned(),
            ),
        };
        let pt = plan.path.eval(s);
        // Errors (6)–(8), notes §3.2.
        let p_ref = pt.p + offset.p;
        let dp = p_ref - pe;
        let dpd = pt.dp * sd + offset.v - ve;
        let a_dp = pt.ra.tr_mul(&dp);
        let a_dpd = pt.ra.tr_mul(&(dpd - pt.wa.cross(&dp) * sd));
        let (eps, angle) = quaternion_error(&re.tr_mul(&pt.r));
        let dw = pt.w * sd - we;
        let e_dw = re.tr_mul(&dw);
        // Resolved acceleration u = π1 s̈ + π2, the corrected (14).
        let pi1_p = pt.dp - pt.wa.cross(&dp);
        let pi2_p = (pt.ddp - pt.dwa.cross(&dp) + pt.wa.cross(&pt.wa.cross(&dp))) * (sd * sd)
            - pt.wa.cross(&dpd) * (2.0 * sd)
            + offset.a
            + pt.ra * (a_dpd * c.d_p + a_dp * c.k_p);
        let pi2_o = pt.dw * (sd * sd) + dw.cross(&we) + re * (e_dw * c.d_o + eps * c.k_o);
        let pi1 = Vector6::new(pi1_p.x, pi1_p.y, pi1_p.z, pt.w.x, pt.w.y, pt.w.z);
        let pi2 = Vector6::new(pi2_p.x, pi2_p.y, pi2_p.z, pi2_o.x, pi2_o.y, pi2_o.z);
        // Nullspace q̈_n = Γ1 s̈ + Γ2, (24)–(26).
        let (g1, g2) = match c.controller {
            Nullspace::Equilibrium => (
                Vector7::zeros(),
                -m.dq * self.d_q + (self.q0 - m.q) * self.k_q,
            ),
            Nullspace::Damping => (Vector7::zeros(), -m.dq * self.d_q),
            Nullspace::JointPath => {
                let j = plan.joint_path.eval(s);
                (
                    j.dq,
                    j.ddq * (sd * sd) + (j.dq * sd - m.dq) * self.d_q + (j.q - m.q) * self.k_q,
                )
            }
        };
        // β1 = ĴᵀΛ(π1 − ĴΓ1) + B̂Γ1, β2 = ĴᵀΛ(π2 − J̇q̇ − ĴΓ2) + B̂Γ2 + n̂, Λ = (ĴB̂⁻¹Ĵᵀ)⁻¹ (notes §3.2).
        let jac: &Matrix6x7 = &k.jacobian;
        // Λ⁻¹ = YᵀY with Y = L⁻¹Ĵᵀ, B̂ = LLᵀ: one triangular solve.
        let chol_b = b.cholesky()?;
        let y = chol_b.l_dirty().solve_lower_triangular(&jac.transpose())?;
        let lambda_inv: Matrix6<f64> = y.tr_mul(&y) + Matrix6::identity() * c.singular_damping;
        let chol_l = lambda_inv.cholesky()?;
        // Both right-hand sides in one solve.
        let mut r = Matrix6x2::from_columns(&[pi1 - jac * g1, pi2 - k.jdot_qdot - jac * g2]);
        chol_l.solve_mut(&mut r);
        let jr = jac.transpose() * r;
        let beta1 = jr.column(0) + b * g1;
        let beta2 = jr.column(1) + b * g2 + n;
        Some((TorqueMap { beta1, beta2 }, p_ref, angle, dp))
    }

    /// s̈ in the infeasible case (s̈_min > s̈_max), by the configured policy.
    fn infeasible_choice(&self, map: &TorqueMap, lo: f64, hi: f64) -> f64 {
        match self.cfg.infeasible_policy {
            InfeasiblePolicy::PreferLower => lo,
            InfeasiblePolicy::PreferUpper => hi,
            InfeasiblePolicy::LeastViolation => {
                let l = &self.plan.model.limits;
                // The largest relative violation is convex piecewise-linear in s̈: ternary search on [hi, lo].
                let f = |v: f64| {
                    let mut worst = 0.0f64;
                    for i in 0..NJ {
                        let t = map.beta1[i] * v + map.beta2[i];
                        let viol = (t - l.tau_max[i]).max(l.tau_min[i] - t).max(0.0);
                        worst = worst.max(viol / (l.tau_max[i] - l.tau_min[i]));
                    }
                    worst
                };
                let (mut a, mut b) = (hi, lo);
                for _ in 0..100 {
                    let m1 = a + (b - a) / 3.0;
                    let m2 = b - (b - a) / 3.0;
                    if f(m1) <= f(m2) {
                        b = m2;
                    } else {
                        a = m1;
                    }
                }
                0.5 * (a + b)
            }
        }
    }

    /// One control tick: reads the measurement, returns the torque and the diagnostics, and advances the
    /// path state by Δt.
    pub fn step(&mut self, m: &Measurement) -> Command {
        let st = self.state;
        let mut diag = Diagnostics::of_state(&st, self.cfg.dt);
        if let Some(field) = Self::invalid(m, self.cfg.measured_pose) {
            return Command {
                tau: self.last_tau,
                status: StepStatus::InvalidMeasurement(field),
                diag,
            };
        }
        let (s, sd) = (st.s, st.s_dot);
        let dt = self.cfg.dt;
        let mut next = st;
        let offset = if st.phase == Phase::Settling {
            let pe = match (&m.tcp, self.cfg.measured_pose) {
                (Some(t), true) => t.p,
                _ => crate::model::forward_kinematics(&self.plan.model, &mut self.data, &m.q).p,
            };
            let delta0 = *next
                .start_offset
                .get_or_insert_with(|| self.plan.path.eval(0.0).p - pe);
            RefOffset::blend(&delta0, st.ticks as f64 * dt, self.cfg.settle_ramp_time)
        } else {
            RefOffset::NONE
        };
        let Some((map, p_d, angle, dp)) = self.torque_map(m, s, sd, &offset) else {
            return Command {
                tau: self.last_tau,
                status: StepStatus::Singular,
                diag,
            };
        };
        diag.p_d = p_d;
        diag.position_error = dp.norm();
        diag.angle_error = angle;
        let profile = &self.plan.profile;
        let (sd_r, sdd_r) = profile.eval(s);
        diag.s_dot_r = sd_r;
        diag.s_ddot_r = sdd_r;
        let lim = &self.plan.model.limits;
        next.ticks += 1;
        // The largest s̈ the torque bounds allow this tick (PVC only), for the end rule.
        let mut upper = f64::INFINITY;
        let mut sdd = match st.phase {
            Phase::Settling | Phase::Done => 0.0,
            Phase::Path if !self.cfg.pvc => {
                let ff = self.secant_sddot_r(s, sd, sdd_r, 1.0);
                ff + 0.5 * self.cfg.alpha * (sd_r * sd_r - sd * sd)
            }
            Phase::Path => {
                let g2 = st.gamma * st.gamma;
                let ff = self.secant_sddot_r(s, sd, sdd_r, g2);
                let u_r = g2 * ff + 0.5 * self.cfg.alpha * (g2 * sd_r * sd_r - sd * sd);
                let iv = interval_with_skip(
                    map.beta1.as_slice(),
                    map.beta2.as_slice(),
                    lim.tau_min.as_slice(),
                    lim.tau_max.as_slice(),
                    self.plan.sddot_scale,
                    self.cfg.bound_skip_ratio,
                );
                diag.s_ddot_min = iv.lo;
                diag.s_ddot_max = iv.hi;
                if iv.lo <= iv.hi {
                    let mut hi = iv.hi;
                    if self.cfg.lookahead_ticks > 0 {
                        let inp = LookaheadInput {
                            table: &self.plan.torque_table,
                            s,
                            s_dot: sd,
                            dt,
                            beta1: map.beta1.as_ref(),
                            beta2: map.beta2.as_ref(),
                            tau_min: lim.tau_min.as_ref(),
                            tau_max: lim.tau_max.as_ref(),
                            lo: iv.lo,
                            hi: iv.hi,
                            u_scale: self.plan.sddot_scale,
                            skip_ratio: self.cfg.bound_skip_ratio,
                            horizon: self.cfg.lookahead_ticks,
                        };
                        if let Some(cap) = sddot_cap(&inp) {
                            diag.s_ddot_cap = cap;
                            hi = hi.min(cap).max(iv.lo);
                        }
                    }
                    upper = iv.hi;
                    u_r.max(iv.lo).min(hi)
                } else {
                    diag.feasible = false;
                    next.infeasible_ticks += 1;
                    let v = self.infeasible_choice(&map, iv.lo, iv.hi);
                    upper = v;
                    v
                }
            }
        };
        if st.phase == Phase::Path && s > 1.0 - self.cfg.end_window {
            // End rule: keep ṡ at least at a fraction of the (scaled) reference where the torque bounds allow
            // it, and at least at the creep speed in any case, consistently in τ and in the integration.
            let g = if self.cfg.pvc { st.gamma } else { 1.0 };
            let floor_ref = (self.cfg.end_speed_fraction * g * sd_r - sd) / dt;
            sdd = sdd
                .max(floor_ref.min(upper))
                .max((self.cfg.creep_speed - sd) / dt);
        }
        let tau = map.beta1 * sdd + map.beta2;
        diag.s_ddot = sdd;
        diag.torque_excess = lim.torque_excess(&tau);
        match st.phase {
            Phase::Settling => {
                let ve = m
                    .tcp
                    .filter(|_| self.cfg.measured_pose)
                    .map(|t| t.v.norm().max(t.w.norm()));
                let speed = ve.unwrap_or_else(|| m.dq.norm());
                let settled = diag.position_error < self.cfg.settle_tol_position
                    && angle < self.cfg.settle_tol_angle
                    && speed < self.cfg.settle_tol_speed;
                let ramp_over = (next.ticks as f64) * dt >= self.cfg.settle_ramp_time;
                if (settled && ramp_over) || (next.ticks as f64) * dt >= self.cfg.settle_max_time {
                    next.phase = Phase::Path;
                }
            }
            Phase::Path => {
                // γ law (23), exact one-step solution with ṡ and ṡ_r frozen over the tick (notes §2.3).
                if self.cfg.pvc && sd_r > 1e-6 && st.gamma * sd_r >= sd {
                    let target = sd / sd_r;
                    let g = target + (st.gamma - target) * (-self.k_gamma * sd * dt).exp();
                    next.gamma = g.clamp(self.cfg.gamma_min, 1.0);
                }
                // Zero-order hold on s̈ (notes §2.5).
                let mut s_new = s + sd * dt + 0.5 * sdd * dt * dt;
                let mut sd_new = (sd + sdd * dt).max(0.0);
                next.path_ticks += 1;
                if s_new >= 1.0 {
                    // The fraction of the tick at which s crossed 1.
                    let frac = crossing_fraction(1.0 - s, sd, sdd, dt);
                    next.t_end = Some((st.path_ticks as f64 + frac) * dt);
                    next.phase = Phase::Done;
                    s_new = 1.0;
                    sd_new = 0.0;
                }
                next.s = s_new.max(0.0);
                next.s_dot = sd_new;
            }
            Phase::Done => {}
        }
        self.state = next;
        self.last_tau = tau;
        Command {
            tau,
            status: StepStatus::Ok,
            diag,
        }
    }

    /// The feedforward path acceleration over the coming tick ([`Feedforward`]): s̈_r(s), or the secant of ṡ_r² over the span the tick
    /// will cover, (x_r(s + Δ) − x_r(s)) / (2Δ) with Δ = ṡΔt + ½s̈Δt². It equals s̈_r(s) when the span stays in
    /// one TOPP interval, and keeps the zero-order-hold integration on the profile when a tick spans several
    /// (a fixed point of the discrete loop: ṡ² = x_r(s) at a tick start gives ṡ² = x_r(s + Δ) at the next).
    fn secant_sddot_r(&self, s: f64, sd: f64, sdd_r: f64, g2: f64) -> f64 {
        if self.cfg.feedforward == Feedforward::Pointwise {
            return sdd_r;
        }
        let dt = self.cfg.dt;
        let p = &self.plan.profile;
        let x0 = {
            let v = p.eval(s).0;
            v * v
        };
        let mut ff = sdd_r;
        for _ in 0..3 {
            let span = sd * dt + 0.5 * g2 * ff * dt * dt;
            if !(span > 1e-12) {
                return ff;
            }
            let v = p.eval((s + span).min(1.0)).0;
            ff = (v * v - x0) / (2.0 * ((s + span).min(1.0) - s).max(1e-15));
        }
        ff
    }

    /// The torque map at a state, for tests and tools (does not advance the controller).
    pub fn torque_map_at(&mut self, m: &Measurement, s: f64, s_dot: f64) -> Option<TorqueMap> {
        self.torque_map(m, s, s_dot, &RefOffset::NONE).map(|r| r.0)
    }
}

/// The fraction θ ∈ [0, 1] of the tick with s + ṡθΔt + ½s̈(θΔt)² = s + remaining.
fn crossing_fraction(remaining: f64, sd: f64, sdd: f64, dt: f64) -> f64 {
    let (a, b, c) = (0.5 * sdd * dt * dt, sd * dt, -remaining.max(0.0));
    let theta = if a.abs() < 1e-15 {
        if b > 0.0 {
            -c / b
        } else {
            1.0
        }
    } else {
        let disc = (b * b - 4.0 * a * c).max(0.0);
        // The root of the increasing branch, written to avoid cancellation.
        (2.0 * -c) / (b + disc.sqrt()).max(1e-300)
    };
    theta.clamp(0.0, 1.0)
}
