//! The task-space part of a tick: the errors (6)–(8), the resolved acceleration u = π1 s̈ + π2, the
//! nullspace term q̈_n = Γ1 s̈ + Γ2 and the torque map τ = β1 s̈ + β2 (docs/equations.md §3).

use super::{Controller, Measurement};
use crate::config::Nullspace;
use crate::geometry::quaternion_error;
use crate::model::{tick_terms, Matrix6x7, Vector7};
use nalgebra::{Matrix6, Matrix6x2, Vector3, Vector6};

/// The task-space controller terms of one tick: τ = β1 s̈ + β2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueMap {
    pub beta1: Vector7,
    pub beta2: Vector7,
    /// The joint acceleration the controller's model predicts for that torque, q̈ = B̂⁻¹(τ − n̂ + d̂) =
    /// `qdd1` s̈ + `qdd2` (computed only with `velocity_bounds` on; zeros otherwise).
    pub qdd1: Vector7,
    pub qdd2: Vector7,
}

/// A time-domain offset of the position reference (start phase): p_ref = p_d + p, with velocity v and
/// acceleration a.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct RefOffset {
    p: Vector3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
}

impl RefOffset {
    pub(super) const NONE: RefOffset = RefOffset {
        p: Vector3::new(0.0, 0.0, 0.0),
        v: Vector3::new(0.0, 0.0, 0.0),
        a: Vector3::new(0.0, 0.0, 0.0),
    };

    /// The quintic blend σ(t/T) ∈ [0, 1] (1 from T on, and for T ≤ 0).
    pub(super) fn ramp(t: f64, ramp: f64) -> f64 {
        if ramp <= 0.0 || t >= ramp {
            return 1.0;
        }
        let x = (t / ramp).max(0.0);
        x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
    }

    /// −(1 − σ(t/T)) Δ0 with the quintic blend σ: from the first measured position to p_d(0) in T.
    pub(super) fn blend(delta0: &Vector3<f64>, t: f64, ramp: f64) -> RefOffset {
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

impl Controller {
    /// The torque map β1, β2 at the measured state and the current (s, ṡ), with the errors it saw.
    /// Returns None when a factorisation fails.
    pub(super) fn torque_map(
        &mut self,
        m: &Measurement,
        s: f64,
        sd: f64,
        offset: &RefOffset,
        observe: bool,
    ) -> Option<(TorqueMap, Vector3<f64>, f64, Vector3<f64>)> {
        let (k, b, n) = tick_terms(&self.plan.model, &mut self.data, &m.q, &m.dq);
        if observe {
            self.observe(&b, &n, &m.dq);
        }
        let c = &self.cfg;
        let plan = &*self.plan;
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
        // Errors (6)–(8), docs/equations.md §3.1.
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
        // The velocity bounds' nullspace yield (ours): the nullspace stiffness fades out while a joint
        // nears its velocity limit, from 1 at (1 − 3m)·q̇_max to 0 at (1 − m)·q̇_max (continuous in q̇): a
        // nullspace goal must not drive a joint through its limit, where the path speed has no authority.
        let k_q = if c.velocity_bounds {
            let m_ = c.velocity_margin.max(1e-3);
            let lim = &plan.model.limits;
            let r = (0..crate::model::NJ)
                .map(|i| m.dq[i].abs() / lim.qd_max[i])
                .fold(0.0, f64::max);
            self.k_q * ((1.0 - m_ - r) / (2.0 * m_)).clamp(0.0, 1.0)
        } else {
            self.k_q
        };
        // With the torque-rate bounds the nullspace stiffness ramps in over the settle phase's blend (the
        // quintic of the position offset): at the first tick its pull would step the torque.
        let k_q = if c.torque_rate_bounds && self.state.phase == super::Phase::Settling {
            k_q * RefOffset::ramp(self.state.ticks as f64 * c.dt, c.settle_ramp_time)
        } else {
            k_q
        };
        let (g1, g2) = match c.controller {
            Nullspace::Equilibrium => (Vector7::zeros(), -m.dq * self.d_q + (self.q0 - m.q) * k_q),
            Nullspace::Damping => (Vector7::zeros(), -m.dq * self.d_q),
            Nullspace::JointPath => {
                let j = plan.joint_path.eval(s);
                (
                    j.dq,
                    j.ddq * (sd * sd) + (j.dq * sd - m.dq) * self.d_q + (j.q - m.q) * k_q,
                )
            }
        };
        // β1 = ĴᵀΛ(π1 − ĴΓ1) + B̂Γ1, β2 = ĴᵀΛ(π2 − J̇q̇ − ĴΓ2) + B̂Γ2 + n̂, Λ = (ĴB̂⁻¹Ĵᵀ)⁻¹ (docs/equations.md §3.5).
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
        // The observed torque the model does not explain is compensated (0 without the observer).
        let beta2 = jr.column(1) + b * g2 + n - self.disturbance;
        // q̈ = B̂⁻¹(τ − n̂ + d̂) = B̂⁻¹Ĵᵀr + Γ: the model's prediction, for the velocity bounds.
        let (qdd1, qdd2) = if c.velocity_bounds {
            // B̂⁻¹Ĵᵀr = L⁻ᵀ(Y r): one triangular solve more.
            let a = chol_b.l_dirty().tr_solve_lower_triangular(&(y * r))?;
            (a.column(0) + g1, a.column(1) + g2)
        } else {
            (Vector7::zeros(), Vector7::zeros())
        };
        Some((
            TorqueMap {
                beta1,
                beta2,
                qdd1,
                qdd2,
            },
            p_ref,
            angle,
            dp,
        ))
    }
}
