//! The simulated plant: the true Panda (nominal model × perturbation, with the load it carries), forward dynamics integrated with RK4
//! over each control interval with the torque held, actuator saturation, optional Gaz et al. friction, joint
//! limit monitoring, and the measured TCP pose and twist from the true kinematics. Switchable, as the real
//! robot behaves: the torque-rate limiter of libfranka 0.9, the safety stop on a joint velocity or position
//! limit, Gaussian noise on the measured joint velocity, a true TCP other than the nominal one.

use serde::{Deserialize, Serialize};
use tspvc_controller::controller::Measurement;
use tspvc_controller::model::{
    forward_dynamics, friction_torque, gravity, rk4_increment, Data, Model, PayloadDescription,
    Vector7, NJ,
};
use tspvc_controller::options::UsageError;

/// Settings of the plant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Scale of the true masses and inertias against the nominal model (scenario 2: 1.1).
    pub mass_scale: f64,
    /// Scale of the true lengths against the nominal model.
    pub length_scale: f64,
    /// The step of the plant (s); the torque is held over it.
    pub dt: f64,
    /// RK4 sub-steps per step.
    pub substeps: usize,
    /// Clip the applied torque at the actuator limits.
    pub saturate_torque: bool,
    /// Add Gaz et al. (2019) joint friction.
    pub friction: bool,
    /// The load the robot really carries (mass, centre of mass in the flange frame, inertia about it),
    /// replacing the nominal robot's; taken as given (the scales above do not apply to it). The nominal
    /// robot's load, scaled, when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadDescription>,
    /// The torque-rate limiter of libfranka 0.9 (`limitRate`): the applied torque moves at most
    /// `dtau_max`·dt per step from the last applied one (the model file's `dtau_max`; from the gravity torque
    /// of the start pose, which the robot holds before control starts). Clipped steps are counted.
    pub torque_rate_limit: bool,
    /// The robot's reflex: a step that ends with a joint beyond its velocity or position limit stops the
    /// robot (brakes: the state freezes at rest); [`Plant::stopped`] says where.
    pub safety_stop: bool,
    /// Standard deviation (rad/s) of the Gaussian noise on the measured joint velocity; 0: none.
    pub dq_noise_std: f64,
    /// Seed of that noise.
    pub noise_seed: u64,
    /// The true TCP offset along the flange z axis (m), replacing the nominal robot's (a tool longer than
    /// the model's); the measured TCP pose is at it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tcp_offset: Option<f64>,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            mass_scale: 1.0,
            length_scale: 1.0,
            dt: 1e-3,
            substeps: 1,
            saturate_torque: true,
            friction: false,
            payload: None,
            torque_rate_limit: false,
            safety_stop: false,
            dq_noise_std: 0.0,
            noise_seed: 1,
            tcp_offset: None,
        }
    }
}

/// The robot's behaviours as a tool's flags give them (`tspvc run`, the bridge's plant node): each set one
/// `[plant]` key as an override ([`PlantConfig::friction`], `torque_rate_limit`, `safety_stop`,
/// `dq_noise_std`, `noise_seed`, `tcp_offset`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BehaviourFlags<'a> {
    pub friction: bool,
    pub torque_rate_limit: bool,
    pub safety_stop: bool,
    pub dq_noise: Option<f64>,
    pub noise_seed: Option<u64>,
    /// The true TCP offset, and the flag's name for its error.
    pub tcp_offset: Option<(f64, &'a str)>,
}

impl BehaviourFlags<'_> {
    /// Sets the overrides; a bad value is an error naming its flag.
    pub fn set(&self, o: &mut tspvc_controller::setup::Overrides) -> Result<(), UsageError> {
        if self.friction {
            o.set("plant.friction", true);
        }
        if self.torque_rate_limit {
            o.set("plant.torque_rate_limit", true);
        }
        if self.safety_stop {
            o.set("plant.safety_stop", true);
        }
        if let Some(v) = self.dq_noise {
            if !(v.is_finite() && v >= 0.0) {
                return Err(UsageError(format!(
                    "--dq-noise: must be a finite non-negative number, got {v}"
                )));
            }
            o.set("plant.dq_noise_std", v);
        }
        if let Some(v) = self.noise_seed {
            o.set("plant.noise_seed", v as i64);
        }
        if let Some((v, flag)) = self.tcp_offset {
            if !v.is_finite() {
                return Err(UsageError(format!(
                    "{flag}: must be a finite number, got {v}"
                )));
            }
            o.set("plant.tcp_offset", v);
        }
        Ok(())
    }
}

/// Which limit a safety stop was for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopKind {
    Velocity,
    Position,
}

/// Where and why the robot stopped (the safety stop of [`PlantConfig::safety_stop`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SafetyStop {
    /// 1-based joint number.
    pub joint: usize,
    pub kind: StopKind,
    /// The joint's velocity (rad/s) or position (rad) at the stop, and the limit it passed.
    pub value: f64,
    pub limit: f64,
    /// Plant time at the end of the step (s).
    pub t: f64,
}

impl SafetyStop {
    /// "joint 4 velocity 2.310 > 2.175 rad/s at t = 0.730 s" (the speed, its sign dropped), or "joint 2
    /// position -1.770 < -1.763 rad at …".
    pub fn describe(&self) -> String {
        let (what, unit, value, cmp) = match self.kind {
            StopKind::Velocity => ("velocity", "rad/s", self.value.abs(), ">"),
            StopKind::Position if self.value < self.limit => ("position", "rad", self.value, "<"),
            StopKind::Position => ("position", "rad", self.value, ">"),
        };
        format!(
            "joint {} {what} {value:.3} {cmp} {:.3} {unit} at t = {:.3} s",
            self.joint, self.limit, self.t
        )
    }
}

/// A plant failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("plant: commanded torque of joint {joint} is not finite ({value})")]
    BadTorque { joint: usize, value: f64 },
    #[error("plant: the state became non-finite at t = {t:.4} s (forward dynamics failed)")]
    Diverged { t: f64 },
    #[error("plant configuration: {0}")]
    Config(String),
}

/// Counters of limit events, one count per step in which it happened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantCounters {
    pub steps: u64,
    /// Steps in which the commanded torque was clipped at an actuator limit.
    pub saturated_steps: u64,
    /// Steps ending with some joint outside its position limits.
    pub position_limit_steps: u64,
    /// Steps ending with some joint faster than its velocity limit.
    pub velocity_limit_steps: u64,
    /// Steps in which the torque-rate limiter clipped the torque.
    #[serde(default)]
    pub rate_limited_steps: u64,
}

/// The simulated robot.
#[derive(Clone, Debug)]
pub struct Plant {
    pub model: Model,
    cfg: PlantConfig,
    data: Data,
    pub q: Vector7,
    pub dq: Vector7,
    pub t: f64,
    /// The torque applied in the last step (after saturation).
    pub tau_applied: Vector7,
    pub counters: PlantCounters,
    /// The safety stop, once it happened.
    pub stopped: Option<SafetyStop>,
    /// The torque the rate limiter moves from (the last applied one).
    rate_ref: Vector7,
    noise: u64,
}

/// The most integration substeps per control step (more is a typo, and a step that never ends).
pub const MAX_SUBSTEPS: usize = 10_000;
/// The largest velocity-noise standard deviation (rad/s): beyond any sensor's.
pub const MAX_DQ_NOISE_STD: f64 = 1e3;

fn check_substeps(n: usize) -> Result<(), PlantError> {
    if !(1..=MAX_SUBSTEPS).contains(&n) {
        return Err(PlantError::Config(format!(
            "substeps must be in 1..={MAX_SUBSTEPS}, got {n}"
        )));
    }
    Ok(())
}

impl Plant {
    /// The true robot: `nominal` perturbed by the configuration's scales, at rest at `q0`.
    pub fn new(nominal: &Model, cfg: PlantConfig, q0: Vector7) -> Result<Plant, PlantError> {
        if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
            return Err(PlantError::Config(format!(
                "dt must be positive, got {}",
                cfg.dt
            )));
        }
        check_substeps(cfg.substeps)?;
        if q0.iter().any(|v| !v.is_finite()) {
            return Err(PlantError::Config(format!(
                "q0 must be finite, got {:?}",
                q0.as_slice()
            )));
        }
        let mut model = nominal
            .perturbed(cfg.length_scale, cfg.mass_scale)
            .map_err(|e| PlantError::Config(e.to_string()))?;
        if let Some(p) = cfg.payload {
            model = model
                .with_payload(Some(p))
                .map_err(|e| PlantError::Config(e.to_string()))?;
        }
        if let Some(o) = cfg.tcp_offset {
            model = model
                .with_tcp_offset(o)
                .map_err(|e| PlantError::Config(format!("tcp_offset: {e}")))?;
        }
        if !(cfg.dq_noise_std.is_finite() && (0.0..=MAX_DQ_NOISE_STD).contains(&cfg.dq_noise_std)) {
            return Err(PlantError::Config(format!(
                "dq_noise_std must be in [0, {MAX_DQ_NOISE_STD}] rad/s, got {}",
                cfg.dq_noise_std
            )));
        }
        if cfg.torque_rate_limit {
            if let Some(i) = (0..NJ).find(|&i| !model.limits.dtau_max[i].is_finite()) {
                return Err(PlantError::Config(format!(
                    "torque_rate_limit needs dtau_max in the model file; joint {} ({}) has none",
                    i + 1,
                    model.joint_names()[i]
                )));
            }
        }
        let mut data = Data::new();
        let rate_ref = gravity(&model, &mut data, &q0);
        Ok(Plant {
            model,
            // Zero would make the stream of a zero seed constant.
            noise: cfg.noise_seed.max(1),
            cfg,
            data,
            q: q0,
            dq: Vector7::zeros(),
            t: 0.0,
            tau_applied: Vector7::zeros(),
            counters: PlantCounters::default(),
            stopped: None,
            rate_ref,
        })
    }

    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// Another step and RK4 sub-step count for the steps to come; the robot, its state, counters, safety stop,
    /// rate limiter and noise stream are kept (an FMU's communication step may vary).
    pub fn set_step(&mut self, dt: f64, substeps: usize) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PlantError::Config(format!("dt must be positive, got {dt}")));
        }
        check_substeps(substeps)?;
        self.cfg.dt = dt;
        self.cfg.substeps = substeps;
        Ok(())
    }

    /// Puts the robot at (q, q̇) and clears time and counters.
    pub fn reset(&mut self, q: Vector7, dq: Vector7) {
        self.q = q;
        self.dq = dq;
        self.t = 0.0;
        self.tau_applied = Vector7::zeros();
        self.counters = PlantCounters::default();
        self.stopped = None;
        self.rate_ref = gravity(&self.model, &mut self.data, &q);
    }

    /// The measurement: joint state and the TCP pose and twist from the true kinematics (the TCP twist from
    /// the true q̇; the noise of [`PlantConfig::dq_noise_std`] is on the measured q̇ only).
    pub fn measure(&mut self) -> Measurement {
        let mut m = Measurement::from_model(&self.model, &mut self.data, &self.q, &self.dq);
        if self.cfg.dq_noise_std > 0.0 {
            for i in 0..NJ {
                m.dq[i] += self.cfg.dq_noise_std * self.gaussian();
            }
        }
        m
    }

    /// A standard normal sample (xorshift64* and Box–Muller; deterministic from the seed).
    fn gaussian(&mut self) -> f64 {
        let mut uniform = || {
            let x = &mut self.noise;
            *x ^= *x >> 12;
            *x ^= *x << 25;
            *x ^= *x >> 27;
            ((x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (u1, u2) = (uniform(), uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn accel(&mut self, q: &Vector7, dq: &Vector7, tau: &Vector7) -> Option<Vector7> {
        let mut t = *tau;
        if self.cfg.friction {
            t -= friction_torque(&self.model, dq);
        }
        forward_dynamics(&self.model, &mut self.data, q, dq, &t)
    }

    /// Applies `tau` (clipped at the actuator limits when configured) for one step.
    pub fn step(&mut self, tau: &Vector7) -> Result<(), PlantError> {
        if let Some(i) = (0..NJ).find(|&i| !tau[i].is_finite()) {
            return Err(PlantError::BadTorque {
                joint: i + 1,
                value: tau[i],
            });
        }
        let lim = self.model.limits;
        if self.stopped.is_some() {
            // Stopped: the brakes hold the arm; time goes on.
            self.dq = Vector7::zeros();
            self.t += self.cfg.dt;
            self.tau_applied = Vector7::zeros();
            self.counters.steps += 1;
            return Ok(());
        }
        let mut applied = *tau;
        if self.cfg.torque_rate_limit {
            let mut clipped = false;
            for i in 0..NJ {
                let d = lim.dtau_max[i] * self.cfg.dt;
                let c = applied[i].clamp(self.rate_ref[i] - d, self.rate_ref[i] + d);
                clipped |= c != applied[i];
                applied[i] = c;
            }
            if clipped {
                self.counters.rate_limited_steps += 1;
            }
        }
        if self.cfg.saturate_torque {
            let before = applied;
            for i in 0..NJ {
                applied[i] = applied[i].clamp(lim.tau_min[i], lim.tau_max[i]);
            }
            if applied != before {
                self.counters.saturated_steps += 1;
            }
        }
        let h = self.cfg.dt / self.cfg.substeps as f64;
        let fail = PlantError::Diverged { t: self.t };
        for _ in 0..self.cfg.substeps {
            let (q, v) = (self.q, self.dq);
            let (dq, ddq) =
                rk4_increment(&q, &v, h, |q, v| self.accel(q, v, &applied)).ok_or(fail.clone())?;
            self.q += dq;
            self.dq += ddq;
        }
        if self.q.iter().chain(self.dq.iter()).any(|v| !v.is_finite()) {
            return Err(fail);
        }
        self.t += self.cfg.dt;
        self.tau_applied = applied;
        self.rate_ref = applied;
        self.counters.steps += 1;
        let pos = (0..NJ).find(|&i| self.q[i] < lim.q_min[i] || self.q[i] > lim.q_max[i]);
        let vel = (0..NJ).find(|&i| self.dq[i].abs() > lim.qd_max[i]);
        if pos.is_some() {
            self.counters.position_limit_steps += 1;
        }
        if vel.is_some() {
            self.counters.velocity_limit_steps += 1;
        }
        if self.cfg.safety_stop {
            self.stopped = match (vel, pos) {
                (Some(i), _) => Some(SafetyStop {
                    joint: i + 1,
                    kind: StopKind::Velocity,
                    value: self.dq[i],
                    limit: lim.qd_max[i],
                    t: self.t,
                }),
                (None, Some(i)) => Some(SafetyStop {
                    joint: i + 1,
                    kind: StopKind::Position,
                    value: self.q[i],
                    limit: if self.q[i] < lim.q_min[i] {
                        lim.q_min[i]
                    } else {
                        lim.q_max[i]
                    },
                    t: self.t,
                }),
                (None, None) => None,
            };
        }
        Ok(())
    }
}
