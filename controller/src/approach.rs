//! The approach move: against a plant that refuses reset (a real robot), the controller node first drives the
//! arm from wherever it is to the planned start configuration q̂_d(0) along a quintic in joint space
//! (rest to rest), tracked with computed torque on the controller's model, torques clamped, then holds there
//! until the arm has settled. Pure maths, no I/O: one [`Approach::step`] per control tick.
//!
//! Duration: T = max(T_min, maxᵢ 15/8·|Δqᵢ| / (f·q̇_max,i)) so that the quintic's peak speed 15/8·Δq/T stays
//! within the fraction f of every velocity limit; T is then stretched by 25 % steps until the feedforward
//! torque RNEA(q_d, q̇_d, q̈_d) of the model stays within `torque_fraction` of every torque limit. The quintic is
//! monotone per joint, so a path between two configurations inside the position limits stays inside them.

use crate::controller::Measurement;
use crate::model::{rnea, Data, Model, Vector7, NJ};

/// Settings of the approach move.
#[derive(Clone, Debug, PartialEq)]
pub struct ApproachConfig {
    /// Fraction f of the velocity limits the quintic's peak speed may use.
    pub speed_fraction: f64,
    /// Fraction of the torque limits the feedforward torque may use.
    pub torque_fraction: f64,
    /// Shortest duration (s).
    pub min_duration: f64,
    /// Joint stiffness (1/s²), damping (1/s) and integral gain (1/s³) of the computed-torque tracking law;
    /// the integral removes the steady-state error that the model's gravity error leaves.
    pub kp: f64,
    pub kd: f64,
    pub ki: f64,
    /// Anti-windup: |∫(q_d − q) dt| ≤ this per joint (rad s).
    pub integral_max: f64,
    /// Settled: max |q − q̂_d(0)| (rad) and max |q̇| (rad/s) below these after T ...
    pub tol_q: f64,
    pub tol_dq: f64,
    /// ... or this long (s) after T.
    pub hold_max: f64,
}

impl Default for ApproachConfig {
    fn default() -> Self {
        ApproachConfig {
            speed_fraction: 0.5,
            torque_fraction: 0.8,
            min_duration: 1.0,
            kp: 400.0,
            kd: 40.0,
            ki: 2000.0,
            integral_max: 0.02,
            tol_q: 2e-3,
            tol_dq: 1e-2,
            hold_max: 2.0,
        }
    }
}

/// Why an approach cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ApproachError {
    #[error("approach: {what} is not finite")]
    NotFinite { what: &'static str },
    #[error("approach: {what}: joint {joint} at {value:.4} rad is outside its limits [{min:.4}, {max:.4}]")]
    OutsideLimits {
        what: &'static str,
        joint: usize,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("approach: no duration up to {0:.1} s keeps the feedforward torque within the limits")]
    TooHeavy(f64),
}

/// The quintic blend σ(x) = 10x³ − 15x⁴ + 6x⁵ and its first two derivatives in x.
fn quintic(x: f64) -> (f64, f64, f64) {
    let x = x.clamp(0.0, 1.0);
    (
        x * x * x * (10.0 - 15.0 * x + 6.0 * x * x),
        30.0 * x * x * (1.0 - x) * (1.0 - x),
        60.0 * x * (1.0 - x) * (1.0 - 2.0 * x),
    )
}

/// One approach move.
#[derive(Clone, Debug)]
pub struct Approach {
    pub q_from: Vector7,
    pub q_to: Vector7,
    /// Duration T of the quintic (s).
    pub duration: f64,
    pub dt: f64,
    pub cfg: ApproachConfig,
    ticks: u64,
    integral: Vector7,
}

/// One tick of the approach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachTick {
    /// The commanded torque, clamped to the limits.
    pub tau: Vector7,
    /// The reference of this tick.
    pub q_ref: Vector7,
    /// Time since the start of the approach (s).
    pub t: f64,
    /// The arm has reached and settled at q̂_d(0) (or the hold time is over): the path can start.
    pub done: bool,
}

fn check_inside(m: &Model, q: &Vector7, what: &'static str) -> Result<(), ApproachError> {
    if q.iter().any(|v| !v.is_finite()) {
        return Err(ApproachError::NotFinite { what });
    }
    let l = &m.limits;
    for i in 0..NJ {
        if q[i] < l.q_min[i] || q[i] > l.q_max[i] {
            return Err(ApproachError::OutsideLimits {
                what,
                joint: i + 1,
                value: q[i],
                min: l.q_min[i],
                max: l.q_max[i],
            });
        }
    }
    Ok(())
}

impl Approach {
    /// Plans the move from `q_from` (the measured configuration) to `q_to` on the controller's model.
    pub fn plan(
        model: &Model,
        data: &mut Data,
        q_from: &Vector7,
        q_to: &Vector7,
        cfg: ApproachConfig,
        dt: f64,
    ) -> Result<Approach, ApproachError> {
        check_inside(model, q_from, "the measured configuration")?;
        check_inside(model, q_to, "the planned start configuration")?;
        let l = &model.limits;
        let mut t = cfg.min_duration;
        for i in 0..NJ {
            let dq = (q_to[i] - q_from[i]).abs();
            t = t.max(15.0 / 8.0 * dq / (cfg.speed_fraction * l.qd_max[i]));
        }
        let mut a = Approach {
            q_from: *q_from,
            q_to: *q_to,
            duration: t,
            dt,
            cfg,
            ticks: 0,
            integral: Vector7::zeros(),
        };
        for _ in 0..20 {
            if a.feedforward_fits(model, data) {
                return Ok(a);
            }
            a.duration *= 1.25;
        }
        Err(ApproachError::TooHeavy(a.duration))
    }

    fn feedforward_fits(&self, model: &Model, data: &mut Data) -> bool {
        let l = &model.limits;
        (0..=100).all(|k| {
            let (q, dq, ddq) = self.reference(self.duration * k as f64 / 100.0);
            let tau = rnea(model, data, &q, &dq, &ddq);
            (0..NJ).all(|i| {
                tau[i] <= self.cfg.torque_fraction * l.tau_max[i]
                    && tau[i] >= self.cfg.torque_fraction * l.tau_min[i]
            })
        })
    }

    /// q_d(t), q̇_d(t), q̈_d(t); at rest at q_to after T.
    pub fn reference(&self, t: f64) -> (Vector7, Vector7, Vector7) {
        let tt = self.duration;
        let (s, ds, dds) = quintic(t / tt);
        let delta = self.q_to - self.q_from;
        if t >= tt {
            return (self.q_to, Vector7::zeros(), Vector7::zeros());
        }
        (
            self.q_from + delta * s,
            delta * (ds / tt),
            delta * (dds / (tt * tt)),
        )
    }

    /// Ticks stepped so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// One tick: τ = RNEA(q, q̇, q̈_d + K_d(q̇_d − q̇) + K_p(q_d − q) + K_i∫(q_d − q)dt) on the model, clamped
    /// to the limits.
    pub fn step(&mut self, model: &Model, data: &mut Data, m: &Measurement) -> ApproachTick {
        let t = self.ticks as f64 * self.dt;
        let (q_d, dq_d, ddq_d) = self.reference(t);
        let e = q_d - m.q;
        let lim = self.cfg.integral_max;
        self.integral = (self.integral + e * self.dt).map(|v| v.clamp(-lim, lim));
        let a = ddq_d + (dq_d - m.dq) * self.cfg.kd + e * self.cfg.kp + self.integral * self.cfg.ki;
        let mut tau = rnea(model, data, &m.q, &m.dq, &a);
        if tau.iter().any(|v| !v.is_finite()) {
            tau = Vector7::zeros();
        }
        model.limits.clamp_torque(&mut tau);
        self.ticks += 1;
        let settled = (m.q - self.q_to).amax() < self.cfg.tol_q && m.dq.amax() < self.cfg.tol_dq;
        let done = t >= self.duration && (settled || t >= self.duration + self.cfg.hold_max);
        ApproachTick {
            tau,
            q_ref: q_d,
            t,
            done,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_is_rest_to_rest() {
        assert_eq!(quintic(0.0), (0.0, 0.0, 0.0));
        let (s, ds, dds) = quintic(1.0);
        assert!((s - 1.0).abs() < 1e-15 && ds.abs() < 1e-15 && dds.abs() < 1e-12);
        assert!((quintic(0.5).1 - 15.0 / 8.0).abs() < 1e-12);
    }

    #[test]
    fn a_start_outside_the_limits_is_refused() {
        let m = Model::panda();
        let mut q = m.ready;
        q[3] = 1.0; // joint 4 of the Panda must be negative
        let e = Approach::plan(
            &m,
            &mut Data::new(),
            &q,
            &m.ready,
            ApproachConfig::default(),
            1e-3,
        )
        .unwrap_err();
        assert!(matches!(e, ApproachError::OutsideLimits { joint: 4, .. }));
    }
}
