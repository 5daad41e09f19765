//! The TS-PVC controller: Cartesian inverse-dynamics control with nullspace control (eqs. (9)–(15),
//! (24)–(26)), parameterised in (s, ṡ, s̈) as τ = β1 s̈ + β2 (16)–(18), with the path acceleration chosen
//! online by path-velocity control (21)–(23). One call of [`Controller::step`] is one control tick
//! (docs/equations.md §7). The tick allocates nothing and cannot panic on any input, and its torque is
//! always inside the model's limits.

mod identification;
mod limits;
mod pvc;
mod task_space;
mod types;

pub use identification::LoadIdentification;
pub use limits::LimitIntervals;
use limits::RATE_CLIP_TOLERANCE;
pub use task_space::TorqueMap;
pub use types::{Command, Diagnostics, Measurement, PathState, Phase, StepStatus, TcpMeasurement};

use crate::config::{ConfigError, ControllerConfig, PvcMode};
use crate::lookahead::{sddot_cap, LookaheadInput, TorqueRows, VelocityLimit};
use crate::model::{Data, Vector7, NJ};
use crate::plan::Plan;
use crate::topp::interval_with_skip;
use pvc::crossing_fraction;
use std::sync::Arc;
use task_space::RefOffset;

/// The TS-PVC controller of one planned path.
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    plan: Arc<Plan>,
    data: Data,
    k_gamma: f64,
    observer_gain: f64,
    k_q: f64,
    d_q: f64,
    /// Controller 1's equilibrium ½(q_min + q_max).
    q0: Vector7,
    state: PathState,
    last_tau: Vector7,
    /// The disturbance observer: the estimate d̂ of the joint torque the model does not explain, and the
    /// joint velocity of the previous tick (None before the first).
    disturbance: Vector7,
    last_dq: Option<Vector7>,
    /// Load identification: on, and the pose and residual at the end of the settle phase until the owner
    /// calls [`Controller::identify_load`].
    identify: bool,
    pending_identification: Option<PendingIdentification>,
    /// The sum and count of the observer's estimates since the settle phase's blend ended: their mean is
    /// what the load identification fits (the velocity noise of one estimate averages out).
    settle_sum: Vector7,
    settle_count: u32,
    /// The low-pass filtered joint velocity (`velocity_filter_hz`; None before the first tick).
    dq_filtered: Option<Vector7>,
    /// The velocity bounds' discrepancy δ = q̇ − q̂'(s)ṡ of the measured joint velocity from the joint
    /// path's, low-pass filtered at [`DISCREPANCY_FILTER_HZ`].
    dq_discrepancy: Vector7,
}

/// The cut-off (Hz) of the velocity bounds' discrepancy filter. The filter keeps the measurement noise of
/// q̇ out of the bounds (one tick turns a velocity error e into an s̈ error e/(Δt|q̈1|)); it must still follow
/// the discrepancy a tool or the nullspace motion builds up: at 10 Hz it lagged 3 % behind on the
/// experiment's Controller 2 and the joint passed its limit.
pub const DISCREPANCY_FILTER_HZ: f64 = 60.0;

/// With load identification on, the settle phase holds the arm at least this long (s) after its blend, and
/// the identification fits the mean of the observer's estimates over that hold.
pub const IDENTIFY_HOLD_TIME: f64 = 0.1;

/// What the settle phase left for [`Controller::identify_load`].
#[derive(Clone, Copy, Debug)]
enum PendingIdentification {
    /// The pose and the observer's residual at rest.
    AtRest(Vector7, Vector7),
    /// The settle phase timed out with the arm still moving: nothing to fit.
    TimedOut,
}

impl Controller {
    /// A controller on a plan; checks the configuration.
    pub fn new(plan: Arc<Plan>, cfg: ControllerConfig) -> Result<Controller, ConfigError> {
        cfg.validate()?;
        cfg.check_model(&plan.model.limits)?;
        let q0 = plan.model.q_mid();
        Ok(Controller {
            k_gamma: cfg.k_gamma(),
            observer_gain: cfg.observer_gain(),
            identify: cfg.identify_load(),
            k_q: cfg.k_q(),
            d_q: cfg.d_q(),
            q0,
            cfg,
            plan,
            data: Data::new(),
            state: PathState::start(),
            last_tau: Vector7::zeros(),
            disturbance: Vector7::zeros(),
            last_dq: None,
            pending_identification: None,
            settle_sum: Vector7::zeros(),
            settle_count: 0,
            dq_filtered: None,
            dq_discrepancy: Vector7::zeros(),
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
        self.disturbance = Vector7::zeros();
        self.last_dq = None;
        self.pending_identification = None;
        self.settle_sum = Vector7::zeros();
        self.settle_count = 0;
        self.dq_filtered = None;
        self.dq_discrepancy = Vector7::zeros();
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

    /// One control tick: reads the measurement, returns the torque and the diagnostics, and advances the
    /// path state by Δt.
    pub fn step(&mut self, m: &Measurement) -> Command {
        let st = self.state;
        let mut diag = Diagnostics::of_state(&st, self.cfg.dt);
        if let Some(field) = Self::invalid(m, self.cfg.measured_pose) {
            // The observer's velocity difference would span two ticks: restart it.
            self.last_dq = None;
            return Command {
                tau: self.last_tau,
                status: StepStatus::InvalidMeasurement(field),
                diag,
            };
        }
        let filtered;
        let m = if self.cfg.velocity_filter_hz > 0.0 {
            // First-order low-pass, exact for a held input: q̇_f += (1 − e^(−ωΔt)) (q̇ − q̇_f).
            let w = 1.0
                - (-2.0 * std::f64::consts::PI * self.cfg.velocity_filter_hz * self.cfg.dt).exp();
            let f = match self.dq_filtered {
                Some(prev) => prev + (m.dq - prev) * w,
                None => m.dq,
            };
            self.dq_filtered = Some(f);
            filtered = Measurement { dq: f, ..*m };
            &filtered
        } else {
            m
        };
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
        let Some((map, p_d, angle, dp)) = self.torque_map(m, s, sd, &offset, true) else {
            self.last_dq = None;
            return Command {
                tau: self.last_tau,
                status: StepStatus::Singular,
                diag,
            };
        };
        if st.phase == Phase::Settling && self.identify {
            if (st.ticks as f64) * dt < self.cfg.settle_ramp_time {
                self.settle_sum = Vector7::zeros();
                self.settle_count = 0;
            } else {
                self.settle_sum += self.disturbance;
                self.settle_count = self.settle_count.saturating_add(1);
            }
        }
        diag.p_d = p_d;
        diag.position_error = dp.norm();
        diag.angle_error = angle;
        let profile = &self.plan.profile;
        let (sd_r, sdd_r) = profile.eval(s);
        diag.s_dot_r = sd_r;
        diag.s_ddot_r = sdd_r;
        // The torque the rate band is centred on (the robot's torque-rate limit).
        let rate_prev = if self.cfg.torque_rate_bounds {
            self.rate_reference(m)
        } else {
            Vector7::zeros()
        };
        // The velocity bounds' estimate of the joint velocity now: the joint path's q̂'(s)ṡ (q̂' interpolated
        // in the look-ahead's table, as the look-ahead sees it) plus the filtered discrepancy of the
        // measurement from it.
        let dq_now = if self.cfg.velocity_bounds {
            let dq_path = Vector7::from(self.plan.torque_table.dq_at(s)) * sd;
            let w = 1.0 - (-2.0 * std::f64::consts::PI * DISCREPANCY_FILTER_HZ * dt).exp();
            self.dq_discrepancy += (m.dq - dq_path - self.dq_discrepancy) * w;
            dq_path + self.dq_discrepancy
        } else {
            m.dq
        };
        let lim = &self.plan.model.limits;
        next.ticks += 1;
        // The largest s̈ the torque bounds allow this tick (PVC only), for the end rule.
        let mut upper = f64::INFINITY;
        // The robot-limit interval in force (docs/controller.md, "The robot's limits").
        let mut keep = (f64::NEG_INFINITY, f64::INFINITY);
        // Robust PVC: the bounds held s̈ below the reference this tick (γ may fall), or the reference was
        // inside them (γ may rise).
        let mut limited = false;
        let mut recover = false;
        let mut sdd = match st.phase {
            Phase::Settling => 0.0,
            // With the torque-rate bounds, the path's last s̈ fades to 0 as fast as the rate band allows
            // (a feedforward only: the state stays at s = 1).
            Phase::Done if self.cfg.torque_rate_bounds => {
                let (rate, _) = self.robot_limit_intervals(&map, &dq_now, &rate_prev);
                if rate.0 <= rate.1 {
                    0.0f64.max(rate.0).min(rate.1)
                } else {
                    0.0
                }
            }
            Phase::Done => 0.0,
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
                let robust = self.cfg.pvc_mode == PvcMode::Robust;
                // The robot's limits (ours): the torque-rate and joint-velocity intervals, intersected with
                // the torque interval. When that is empty the velocity bound gives way first (s̈ the point
                // of the torque and rate intervals nearest to it: the margin of the velocity bound takes
                // the overshoot), then the rate bound (the output is then clipped to it); each counted.
                // `keep` is the part that has the last word over the ceiling and the end rule.
                let (mut lo, mut hi) = (iv.lo, iv.hi);
                if self.cfg.robot_limit_bounds() && iv.lo <= iv.hi {
                    let (rate, vel) = self.robot_limit_intervals(&map, &dq_now, &rate_prev);
                    let tr = (iv.lo.max(rate.0), iv.hi.min(rate.1));
                    let all = (tr.0.max(vel.0), tr.1.min(vel.1));
                    if all.0 <= all.1 {
                        (lo, hi) = all;
                        keep = (rate.0.max(vel.0), rate.1.min(vel.1));
                    } else if tr.0 <= tr.1 {
                        // The point of the torque ∩ rate interval nearest to the velocity interval (to
                        // the middle of its crossed ends when two joints' velocity rows conflict).
                        let x = if vel.0 > vel.1 {
                            (0.5 * (vel.0 + vel.1)).max(tr.0).min(tr.1)
                        } else if vel.1 < tr.0 {
                            tr.0
                        } else {
                            tr.1
                        };
                        (lo, hi) = (x, x);
                        keep = (x, x);
                        next.velocity_relaxed_ticks += 1;
                    } else {
                        let tv = (iv.lo.max(vel.0), iv.hi.min(vel.1));
                        if tv.0 <= tv.1 {
                            (lo, hi) = tv;
                            keep = vel;
                        } else {
                            next.velocity_relaxed_ticks += 1;
                        }
                        next.rate_relaxed_ticks += 1;
                    }
                }
                // Robust PVC: the speed ceiling. s̈ may bring ṡ up to (1 + ε)γṡ_r above the reference's own
                // acceleration u_r, whatever the lower bound asks (docs/controller.md, "Robust PVC").
                let v_ref = st.gamma * sd_r;
                let ceiling = if robust {
                    u_r + ((1.0 + self.cfg.speed_tolerance) * v_ref - sd).max(0.0) / dt
                } else {
                    f64::INFINITY
                };
                recover = robust && lo <= u_r && u_r <= hi;
                if iv.lo <= iv.hi {
                    // The largest s̈ the bounds allow, for the end rule.
                    upper = hi;
                    if self.cfg.lookahead_ticks > 0 {
                        let inp = self.lookahead_input(&map, (s, sd), (iv.lo, iv.hi), &dq_now);
                        if let Some(cap) = sddot_cap(&inp) {
                            diag.s_ddot_cap = cap;
                            // The lower bound keeps its precedence over the look-ahead.
                            hi = hi.min(cap).max(lo);
                        }
                    }
                    let v = u_r.max(lo).min(hi).min(ceiling);
                    limited = v < u_r;
                    recover &= !limited;
                    v
                } else {
                    diag.feasible = false;
                    next.infeasible_ticks += 1;
                    let v = if robust {
                        // As near the reference as the crossed bounds allow, under the ceiling.
                        // (max/min, not clamp: no panic whatever the bounds hold.)
                        u_r.max(iv.hi).min(iv.lo).min(ceiling)
                    } else {
                        self.infeasible_choice(&map, iv.lo, iv.hi)
                    };
                    upper = v;
                    limited = true;
                    recover = false;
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
        if keep.0 <= keep.1 {
            sdd = sdd.max(keep.0).min(keep.1);
        }
        let mut tau = map.beta1 * sdd + map.beta2;
        if tau.iter().any(|v| !v.is_finite()) {
            // A torque map the numbers could not hold (a measurement finite but far out of range): hold the
            // last torque, restart the observer, do not advance.
            self.disturbance = Vector7::zeros();
            self.last_dq = None;
            return Command {
                tau: self.last_tau,
                status: StepStatus::Singular,
                diag,
            };
        }
        diag.s_ddot = sdd;
        // The law's torque may leave the limits (an infeasible tick, or no PVC): the excess is reported, the
        // output saturated (docs/controller.md, "Saturation").
        diag.torque_excess = lim.torque_excess(&tau);
        diag.tau_law = tau;
        if lim.clamp_torque(&mut tau) {
            diag.saturated = true;
            next.saturated_ticks += 1;
        }
        if self.cfg.torque_rate_bounds {
            // The output inside the rate band of the last command (what libfranka's limiter would do).
            let prev = rate_prev;
            let mut clipped = false;
            for i in 0..NJ {
                let d = lim.dtau_max[i] * dt;
                let lo = (prev[i] - d).max(lim.tau_min[i]);
                let hi = (prev[i] + d).min(lim.tau_max[i]);
                let c = tau[i].max(lo).min(hi);
                clipped |= (c - tau[i]).abs() > RATE_CLIP_TOLERANCE;
                tau[i] = c;
            }
            if clipped {
                diag.rate_clipped = true;
                next.rate_clipped_ticks += 1;
            }
        }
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
                // The identification's hold: long enough a mean of the observer's estimates at rest.
                let held = !self.identify || (self.settle_count as f64) * dt >= IDENTIFY_HOLD_TIME;
                if (settled && ramp_over && held)
                    || (next.ticks as f64) * dt >= self.cfg.settle_max_time
                {
                    next.phase = Phase::Path;
                    // The residual at rest is the load's weight (and the model's other errors); a settle
                    // phase that timed out while moving says nothing about it.
                    if self.identify {
                        let avg = if self.settle_count > 0 {
                            self.settle_sum / self.settle_count as f64
                        } else {
                            self.disturbance
                        };
                        self.pending_identification = Some(if settled {
                            PendingIdentification::AtRest(m.q, avg)
                        } else {
                            PendingIdentification::TimedOut
                        });
                    }
                }
            }
            Phase::Path => {
                // γ law (23), exact one-step solution with ṡ and ṡ_r frozen over the tick (docs/equations.md §4.6).
                // The robust mode adapts γ down only on ticks where the bounds held s̈ below the reference:
                // a lag the feedback can close is not a reason to slow the whole path.
                let adapt = self.cfg.pvc_mode == PvcMode::Paper || limited;
                if self.cfg.pvc && adapt && sd_r > 1e-6 && st.gamma * sd_r >= sd {
                    let target = sd / sd_r;
                    let g = target + (st.gamma - target) * (-self.k_gamma * sd * dt).exp();
                    next.gamma = g.clamp(self.cfg.gamma_min, 1.0);
                }
                // Robust PVC: γ returns towards 1 while the reference is feasible and followed.
                if recover {
                    let g = 1.0 - (1.0 - next.gamma) * (-self.cfg.gamma_recovery * dt).exp();
                    next.gamma = g.clamp(self.cfg.gamma_min, 1.0);
                }
                // Zero-order hold on s̈ (docs/equations.md §4.7).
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

    /// The look-ahead's input of the tick at `(s, ṡ)` with the torque map `map`, its bounds `[lo, hi]` and the
    /// measured joint velocity `dq` (public for the benchmark of [`sddot_cap`] alone).
    pub fn lookahead_input<'a>(
        &'a self,
        map: &'a TorqueMap,
        (s, s_dot): (f64, f64),
        bounds: (f64, f64),
        dq: &'a Vector7,
    ) -> LookaheadInput<'a> {
        let lim = &self.plan.model.limits;
        // The look-ahead brakes onto a curve one margin lower than the tick's bound: the rate-limited change
        // of s̈ overshoots it into the gap.
        let dq_max = lim.qd_max * (1.0 - 2.0 * self.cfg.velocity_margin);
        let rows = TorqueRows::new(
            map.beta1.as_ref(),
            map.beta2.as_ref(),
            lim.tau_min.as_ref(),
            lim.tau_max.as_ref(),
        );
        let table = &self.plan.torque_table;
        LookaheadInput {
            skip_ratio: self.cfg.bound_skip_ratio,
            horizon: self.cfg.lookahead_ticks,
            velocity: self.cfg.velocity_bounds.then_some(VelocityLimit {
                dq: dq.as_ref(),
                dq_max: dq_max.into(),
            }),
            ..LookaheadInput::new(
                table,
                (s, s_dot, self.cfg.dt),
                rows,
                bounds,
                self.plan.sddot_scale,
            )
        }
    }

    /// The torque map at a state, for tests and tools (does not advance the controller).
    pub fn torque_map_at(&mut self, m: &Measurement, s: f64, s_dot: f64) -> Option<TorqueMap> {
        self.torque_map(m, s, s_dot, &RefOffset::NONE, false)
            .map(|r| r.0)
    }
}
