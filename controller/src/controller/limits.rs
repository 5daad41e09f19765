//! The robot's limits in PVC (docs/controller.md, "The robot's limits"): the s̈ intervals of the torque-rate
//! and joint-velocity bounds, the rate band's reference, the velocity limits in force.

use super::{Controller, Measurement, RefOffset, TorqueMap};
use crate::model::Vector7;
use crate::topp::interval_with_skip;

/// The s̈ intervals of the robot's limits at a state ([`Controller::robot_limit_intervals_at`]): (lo, hi),
/// empty when lo > hi, (−∞, ∞) for a bound that is off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitIntervals {
    pub rate: (f64, f64),
    pub velocity: (f64, f64),
}

/// A torque moved by less than this (N m) to enter the rate band does not count as clipped (rounding).
pub(super) const RATE_CLIP_TOLERANCE: f64 = 1e-9;

impl Controller {
    /// The velocity limits the velocity bounds keep: (1 − margin)·q̇_max.
    pub(super) fn velocity_limits(&self) -> Vector7 {
        self.plan.model.limits.qd_max * (1.0 - self.cfg.velocity_margin)
    }

    /// The torque the rate band is centred on: the last command, or at the first tick the model's gravity
    /// torque at the measured pose (what holds the arm at rest).
    pub(super) fn rate_reference(&mut self, m: &Measurement) -> Vector7 {
        if self.state.ticks == 0 {
            crate::model::gravity(&self.plan.model, &mut self.data, &m.q) - self.disturbance
        } else {
            self.last_tau
        }
    }

    /// The s̈ intervals of the robot's limits at this tick (docs/controller.md, "The robot's limits"):
    /// (a) every torque β1 s̈ + β2 within `dtau_max`·Δt of the last command, (b) every joint velocity
    /// q̇ + Δt (q̈1 s̈ + q̈2) predicted through the model within (1 − margin)·q̇_max. An interval that is off
    /// is (−∞, ∞); a joint whose torque or velocity s̈ barely moves is left out, as in the torque bounds.
    pub(super) fn robot_limit_intervals(
        &self,
        map: &TorqueMap,
        dq: &Vector7,
        prev: &Vector7,
    ) -> ((f64, f64), (f64, f64)) {
        let full = (f64::NEG_INFINITY, f64::INFINITY);
        let dt = self.cfg.dt;
        let (u_scale, skip) = (self.plan.sddot_scale, self.cfg.bound_skip_ratio);
        let rate = if self.cfg.torque_rate_bounds {
            let lim = &self.plan.model.limits;
            let band = lim.dtau_max * dt;
            let lo = (prev - band).sup(&lim.tau_min);
            let hi = (prev + band).inf(&lim.tau_max);
            let iv = interval_with_skip(
                map.beta1.as_slice(),
                map.beta2.as_slice(),
                lo.as_slice(),
                hi.as_slice(),
                u_scale,
                skip,
            );
            (iv.lo, iv.hi)
        } else {
            full
        };
        let vel = if self.cfg.velocity_bounds {
            let v = self.velocity_limits();
            let a = map.qdd1 * dt;
            let b = dq + map.qdd2 * dt;
            // Every joint s̈ moves at all enters (the planner's threshold, not `bound_skip_ratio`): one
            // tick moves a velocity by a small fraction of its band, and the row matters only near the
            // limit, where that fraction is all there is.
            let iv = interval_with_skip(
                a.as_slice(),
                b.as_slice(),
                (-v).as_slice(),
                v.as_slice(),
                u_scale,
                crate::topp::EPS_SKIP,
            );
            (iv.lo, iv.hi)
        } else {
            full
        };
        (rate, vel)
    }

    /// The torque map at a state and the s̈ intervals of the robot's limits there, for tests and tools (does
    /// not advance the controller): the torque-rate interval around `tau_prev` and the velocity interval
    /// for the measured q̇ ([`crate::config::ControllerConfig::torque_rate_bounds`], [`crate::config::ControllerConfig::velocity_bounds`];
    /// (−∞, ∞) for one that is off).
    pub fn robot_limit_intervals_at(
        &mut self,
        m: &Measurement,
        s: f64,
        s_dot: f64,
        tau_prev: &Vector7,
    ) -> Option<(TorqueMap, LimitIntervals)> {
        let map = self.torque_map(m, s, s_dot, &RefOffset::NONE, false)?.0;
        let (rate, velocity) = self.robot_limit_intervals(&map, &m.dq, tau_prev);
        Some((map, LimitIntervals { rate, velocity }))
    }
}
