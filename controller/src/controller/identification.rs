//! The controller's disturbance observer and its load identification at the end of the settle phase
//! (docs/controller.md, "Robust PVC" and "Load identification").

use super::{Controller, PendingIdentification};
use crate::identify::{fit_load_at_rest, LoadFit};
use crate::model::{describe_load, Vector7};
use crate::plan::PlanError;
use std::sync::Arc;

/// What [`Controller::identify_load`] found and did.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadIdentification {
    /// The fit (`None`: the settle phase timed out before the arm was at rest, or the residual was not finite).
    pub fit: Option<LoadFit>,
    /// The plan was replaced by one on the fitted load and link-mass scale.
    pub replanned: bool,
    /// Why not, when it was not.
    pub kept_because: Option<String>,
    /// T_nom of the profile before and after (equal when not replanned).
    pub t_nom_before: f64,
    pub t_nom_after: f64,
}

impl LoadIdentification {
    /// The log line of an identification whose replanning failed with `error` (the controller keeps its plan).
    pub fn failed(error: &dyn std::fmt::Display) -> String {
        format!("load identification: the replanning failed ({error}); the plan is kept")
    }

    /// One line for a log: what was found, and whether the plan changed.
    pub fn describe(&self) -> String {
        let what = match (&self.kept_because, self.replanned) {
            (_, true) => format!(
                "replanned: T_nom {:.4} s -> {:.4} s",
                self.t_nom_before, self.t_nom_after
            ),
            (Some(why), false) => format!("plan kept: {why}"),
            (None, false) => "plan kept".into(),
        };
        let Some(f) = &self.fit else {
            return format!("load identification: nothing fitted; {what}");
        };
        let load = describe_load(f.payload.as_ref());
        let axis = if f.axis_vertical && f.payload.is_some() {
            " (the flange axis is vertical: how far along it the load sits cannot be seen at rest, taken at the flange)"
        } else {
            ""
        };
        format!(
            "load identified at rest: {load}{axis}, link masses x {:.3} (residual {:.2} -> {:.2} N m); {what}",
            f.link_mass_scale, f.residual_before, f.residual_after
        )
    }
}

impl Controller {
    /// The settle phase ended with load identification on, and [`Controller::identify_load`] has not been
    /// called yet.
    pub fn identification_pending(&self) -> bool {
        self.pending_identification.is_some()
    }

    /// Load identification (`identify_load`, docs/controller.md "Load identification"): fits the load that
    /// explains the observer's residual at the end of the settle phase and, when it differs significantly
    /// from the model's, replaces the plan by one on the fitted load (same joint path, new TOPP) and moves
    /// the fitted load's weight from the observer into the model. Not a tick: it allocates and takes a few
    /// milliseconds; call it between ticks once [`Controller::identification_pending`] says so (the path
    /// has just started, s = 0, ṡ = 0). `Ok(None)` when nothing is pending; the plan is kept, and
    /// [`LoadIdentification::kept_because`] says why, when the settle phase timed out while the arm moved,
    /// the fit is implausible ([`LoadFit::implausible`]) or changes nothing significant; an error when the
    /// replanning fails (the controller keeps its plan).
    pub fn identify_load(&mut self) -> Result<Option<LoadIdentification>, PlanError> {
        let Some(pending) = self.pending_identification.take() else {
            return Ok(None);
        };
        let t_nom_before = self.plan.t_nom();
        let mut out = LoadIdentification {
            fit: None,
            replanned: false,
            kept_because: None,
            t_nom_before,
            t_nom_after: t_nom_before,
        };
        let PendingIdentification::AtRest(q, residual) = pending else {
            out.kept_because = Some(
                "the settle phase timed out before the arm was at rest, nothing to fit".into(),
            );
            return Ok(Some(out));
        };
        let Some(fit) = fit_load_at_rest(&self.plan.model, &q, &residual) else {
            out.kept_because = Some("the residual at rest was not finite".into());
            return Ok(Some(out));
        };
        out.fit = Some(fit);
        if let Some(why) = fit.implausible() {
            out.kept_because = Some(why);
            return Ok(Some(out));
        }
        if !fit.significant() {
            out.kept_because = Some("no significant change".into());
            return Ok(Some(out));
        }
        let model = self
            .plan
            .model
            .with_payload(None)?
            .perturbed(1.0, fit.link_mass_scale)?
            .with_payload(fit.payload)?;
        let plan = self.plan.replanned(model)?;
        let g_old = crate::model::gravity(&self.plan.model, &mut self.data, &q);
        let g_new = crate::model::gravity(&plan.model, &mut self.data, &q);
        // d̂ = ĝ − τ: the model now holds the load's weight itself.
        self.disturbance += g_new - g_old;
        out.replanned = true;
        out.t_nom_after = plan.t_nom();
        self.plan = Arc::new(plan);
        Ok(Some(out))
    }

    /// One step of the disturbance observer (docs/controller.md, "Robust PVC"): the torque the
    /// model does not explain over the last tick, d = B̂ (q̇ − q̇_prev)/Δt + n̂ − τ_prev, low-pass filtered
    /// with the observer gain (1/s).
    pub(super) fn observe(&mut self, b: &crate::model::Matrix7, n: &Vector7, dq: &Vector7) {
        let k = self.observer_gain;
        if k <= 0.0 {
            return;
        }
        let dt = self.cfg.dt;
        if let Some(prev) = self.last_dq {
            let raw = b * ((dq - prev) / dt) + n - self.last_tau;
            if raw.iter().all(|v| v.is_finite()) {
                let w = k * dt / (1.0 + k * dt);
                self.disturbance += (raw - self.disturbance) * w;
            }
        }
        self.last_dq = Some(*dq);
    }

    /// The observer's estimate d̂ of the joint torque the model does not explain (zeros without it).
    pub fn disturbance(&self) -> &Vector7 {
        &self.disturbance
    }
}
