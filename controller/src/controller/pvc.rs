//! The path-velocity side of a tick: the s̈ chosen when the bounds cross, the feedforward of the
//! s-integration, and where inside a tick s crossed 1 (docs/equations.md §4).

use super::{Controller, TorqueMap};
use crate::config::{Feedforward, InfeasiblePolicy};
use crate::model::NJ;

impl Controller {
    /// s̈ in the infeasible case (s̈_min > s̈_max), by the configured policy.
    pub(super) fn infeasible_choice(&self, map: &TorqueMap, lo: f64, hi: f64) -> f64 {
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

    /// The feedforward path acceleration over the coming tick ([`Feedforward`]): s̈_r(s), or the secant of ṡ_r² over the span the tick
    /// will cover, (x_r(s + Δ) − x_r(s)) / (2Δ) with Δ = ṡΔt + ½s̈Δt². It equals s̈_r(s) when the span stays in
    /// one TOPP interval, and keeps the zero-order-hold integration on the profile when a tick spans several
    /// (a fixed point of the discrete loop: ṡ² = x_r(s) at a tick start gives ṡ² = x_r(s + Δ) at the next).
    pub(super) fn secant_sddot_r(&self, s: f64, sd: f64, sdd_r: f64, g2: f64) -> f64 {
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
}

/// The fraction θ ∈ [0, 1] of the tick with s + ṡθΔt + ½s̈(θΔt)² = s + remaining.
pub(super) fn crossing_fraction(remaining: f64, sd: f64, sdd: f64, dt: f64) -> f64 {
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
