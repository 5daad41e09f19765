//! The simulated plant: the true Panda (nominal model × perturbation, with the load it carries), forward dynamics integrated with RK4
//! over each control interval with the torque held, actuator saturation, optional Gaz et al. friction, joint
//! limit monitoring, and the measured TCP pose and twist from the true kinematics.

use serde::{Deserialize, Serialize};
use tspvc_controller::controller::Measurement;
use tspvc_controller::model::{
    forward_dynamics, friction_torque, rk4_increment, Data, Model, PayloadDescription, Vector7, NJ,
};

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
        }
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
        if cfg.substeps == 0 {
            return Err(PlantError::Config("substeps must be at least 1".into()));
        }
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
        Ok(Plant {
            model,
            cfg,
            data: Data::new(),
            q: q0,
            dq: Vector7::zeros(),
            t: 0.0,
            tau_applied: Vector7::zeros(),
            counters: PlantCounters::default(),
        })
    }

    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// Puts the robot at (q, q̇) and clears time and counters.
    pub fn reset(&mut self, q: Vector7, dq: Vector7) {
        self.q = q;
        self.dq = dq;
        self.t = 0.0;
        self.tau_applied = Vector7::zeros();
        self.counters = PlantCounters::default();
    }

    /// The measurement: joint state and the TCP pose and twist from the true kinematics.
    pub fn measure(&mut self) -> Measurement {
        Measurement::from_model(&self.model, &mut self.data, &self.q, &self.dq)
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
        let mut applied = *tau;
        if self.cfg.saturate_torque {
            for i in 0..NJ {
                applied[i] = applied[i].clamp(lim.tau_min[i], lim.tau_max[i]);
            }
            if applied != *tau {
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
        self.counters.steps += 1;
        if (0..NJ).any(|i| self.q[i] < lim.q_min[i] || self.q[i] > lim.q_max[i]) {
            self.counters.position_limit_steps += 1;
        }
        if (0..NJ).any(|i| self.dq[i].abs() > lim.qd_max[i]) {
            self.counters.velocity_limit_steps += 1;
        }
        Ok(())
    }
}
