//! The end-effector load from the torque residual at rest (ours, beyond the paper).
//!
//! At rest the disturbance observer's estimate d̂ = ĝ(q) − τ is the gravity torque the controller's model
//! does not explain. A load of mass m whose centre of mass lies at c in the flange frame needs the joint
//! torque τ_load = A(q) θ to be held, linear in θ = (m, m c):
//!
//! - column 0, per joint i with axis z_i through o_i: z_i · ((p_f − o_i) × (−g)) (the mass at the flange);
//! - columns 1–3: R_fᵀ ((−g) × z_i) (the first moment m c, flange axes).
//!
//! A fifth column, the links' own gravity torque ĝ_links(q), takes a common error κ of the link masses
//! (link-mass scale 1 + κ). So [A ĝ_links] (θ, κ) = −d̂: seven equations in five unknowns at one pose. The
//! first moment along the world vertical moves no gravity torque, so that direction is not observable from
//! a pose at rest; a ridge prior closes it: the centre of mass on the flange's z axis, where a tool mounted on
//! the flange usually has it (penalty weights [`RIDGE_XY`], [`RIDGE_Z`] of the load columns' scale on m c_x,
//! m c_y and m c_z; [`RIDGE_Z`] of ‖ĝ_links‖² on κ). Where the
//! flange axis is not vertical (the paper's circle holds it at 45°) this recovers a load on the axis
//! exactly; elsewhere the prior decides what the pose cannot.
//!
//! The fit explains the whole residual, not only a load: heavier links or wrong lengths show up in it too,
//! and the fit returns the load that explains the residual best, in the model's terms (an *effective*
//! load). `docs/controller.md`, "Load identification", shows what that is worth on the sweep.

use crate::model::gravity;
use crate::model::{forward_kinematics, Data, Model, PayloadDescription, Vector7, NJ};
use nalgebra::{Matrix5, SMatrix, Vector3, Vector4, Vector5};

/// Ridge weight on the first moment across the flange axis (m c_x, m c_y), relative to the regressor's scale.
pub const RIDGE_XY: f64 = 1e-2;
/// Ridge weight on the first moment along the flange axis (m c_z), relative to the regressor's scale.
pub const RIDGE_Z: f64 = 1e-6;
/// A total load below this mass (kg) is no load.
pub const MIN_LOAD_MASS: f64 = 0.01;

/// The fitted load and how well it explains the residual.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadFit {
    /// The load on the flange the fit finds: the model's own load plus the fitted change (`None`: below
    /// [`MIN_LOAD_MASS`]). Its inertia about its centre of mass is the model's load's (a point mass when the
    /// model has none): a pose at rest does not show it.
    pub payload: Option<PayloadDescription>,
    /// The fitted change of mass (kg) and of first moment m c (kg m, flange frame) against the model's load.
    pub delta_mass: f64,
    pub delta_moment: [f64; 3],
    /// The links' masses and inertias × this explain the rest of the residual.
    pub link_mass_scale: f64,
    /// ‖d̂‖ (N m) before the fit and the part the fitted change leaves unexplained.
    pub residual_before: f64,
    pub residual_after: f64,
    /// The flange axis was within 10° of the vertical: how far along it the load sits cannot be seen at
    /// rest, and the fit puts the centre of mass at the flange plane.
    pub axis_vertical: bool,
}

/// A fitted change below all three is not worth a replanning: load mass (kg), load first moment (kg m),
/// link-mass scale.
pub const SIGNIFICANT_MASS: f64 = 0.05;
pub const SIGNIFICANT_MOMENT: f64 = 0.005;
pub const SIGNIFICANT_SCALE: f64 = 0.02;

/// The largest distance (m) of a fitted centre of mass from the flange that is taken as a load.
pub const MAX_LOAD_DISTANCE: f64 = 0.5;
/// The range of a fitted link-mass scale that is taken as one.
pub const LINK_MASS_SCALE_RANGE: (f64, f64) = (0.5, 2.0);

impl LoadFit {
    /// The fitted change is worth a replanning: |Δm| ≥ [`SIGNIFICANT_MASS`] kg, |Δ(m c)| ≥
    /// [`SIGNIFICANT_MOMENT`] kg m or |κ| ≥ [`SIGNIFICANT_SCALE`] for the link-mass scale 1 + κ.
    pub fn significant(&self) -> bool {
        self.delta_mass.abs() >= SIGNIFICANT_MASS
            || Vector3::from(self.delta_moment).norm() >= SIGNIFICANT_MOMENT
            || (self.link_mass_scale - 1.0).abs() >= SIGNIFICANT_SCALE
    }

    /// Why the fit is not taken as a model of the arm: a centre of mass farther than [`MAX_LOAD_DISTANCE`]
    /// from the flange, or a link-mass scale outside [`LINK_MASS_SCALE_RANGE`] (the residual has another
    /// cause: a contact, a wrong model file).
    pub fn implausible(&self) -> Option<String> {
        if let Some(p) = &self.payload {
            let d = p.com().norm();
            if d > MAX_LOAD_DISTANCE {
                return Some(format!(
                    "the fitted load's centre of mass lies {d:.2} m from the flange (more than {MAX_LOAD_DISTANCE} m)"
                ));
            }
        }
        let (lo, hi) = LINK_MASS_SCALE_RANGE;
        if !(lo..=hi).contains(&self.link_mass_scale) {
            return Some(format!(
                "the fitted link-mass scale {:.3} is outside [{lo}, {hi}]",
                self.link_mass_scale
            ));
        }
        None
    }
}

/// The regressor A(q) (7 × 4) of a load's holding torque, A θ with θ = (m, m c) in the flange frame.
pub fn load_regressor(model: &Model, data: &mut Data, q: &Vector7) -> SMatrix<f64, NJ, 4> {
    forward_kinematics(model, data, q);
    let up = -model.gravity;
    let f = data.flange;
    let mut a = SMatrix::<f64, NJ, 4>::zeros();
    for i in 0..NJ {
        let o = &data.o_m[i];
        let z: Vector3<f64> = o.r.column(2).into();
        a[(i, 0)] = z.dot(&(f.p - o.p).cross(&up));
        let m = f.r.transpose() * up.cross(&z);
        for k in 0..3 {
            a[(i, 1 + k)] = m[k];
        }
    }
    a
}

/// Fits the load that explains the observer's residual `residual` (d̂ = ĝ(q) − τ, N m) at rest at `q`, on
/// top of the load `model` already has. Non-finite inputs give `None`.
pub fn fit_load_at_rest(model: &Model, q: &Vector7, residual: &Vector7) -> Option<LoadFit> {
    if !(q.iter().chain(residual.iter()).all(|v| v.is_finite())) {
        return None;
    }
    let mut data = Data::new();
    let a4 = load_regressor(model, &mut data, q);
    // The flange axis within 10° of the vertical: the load's distance along it moves no gravity torque.
    let z_f: Vector3<f64> = data.flange.r.column(2).into();
    let axis_vertical = z_f.dot(&model.gravity.normalize()).abs() > 10f64.to_radians().cos();
    // Column 4: the links' own gravity torque, for a common error κ of the link masses.
    let links = model.with_payload(None).ok()?;
    let g_links = gravity(&links, &mut data, q);
    let mut a = SMatrix::<f64, NJ, 5>::zeros();
    a.fixed_view_mut::<NJ, 4>(0, 0).copy_from(&a4);
    a.set_column(4, &g_links);
    let ata: Matrix5<f64> = a.transpose() * a;
    let scale = a4.norm_squared() / 4.0;
    if !(scale > 0.0) {
        return None;
    }
    let mut reg = ata;
    reg[(1, 1)] += RIDGE_XY * scale;
    reg[(2, 2)] += RIDGE_XY * scale;
    reg[(3, 3)] += RIDGE_Z * scale;
    reg[(4, 4)] += RIDGE_Z * g_links.norm_squared();
    let rhs: Vector5<f64> = a.transpose() * (-residual);
    let mut theta = reg.cholesky()?.solve(&rhs);
    if !theta.iter().all(|v| v.is_finite()) {
        return None;
    }
    let own = model.payload().copied().unwrap_or(PayloadDescription::NONE);
    let own_moment = own.com().scale(own.mass);
    if own.mass + theta[0] < MIN_LOAD_MASS {
        // No load can explain it: fit with none (the model's own load removed) and the link-mass scale
        // alone, so that the scale is the one of the model that will be planned.
        theta[0] = -own.mass;
        for k in 0..3 {
            theta[1 + k] = -own_moment[k];
        }
        let rest = residual + a4 * Vector4::new(theta[0], theta[1], theta[2], theta[3]);
        let gg = g_links.norm_squared();
        theta[4] = if gg > 0.0 {
            -g_links.dot(&rest) / gg
        } else {
            0.0
        };
    }
    let after = (a * theta + residual).norm();
    let mass = own.mass + theta[0];
    let moment = own_moment + Vector3::new(theta[1], theta[2], theta[3]);
    let payload = (mass >= MIN_LOAD_MASS).then(|| {
        let c = moment / mass;
        PayloadDescription {
            mass,
            com: [c.x, c.y, c.z],
            inertia: own.inertia,
        }
    });
    Some(LoadFit {
        payload,
        delta_mass: theta[0],
        delta_moment: [theta[1], theta[2], theta[3]],
        link_mass_scale: 1.0 + theta[4],
        residual_before: residual.norm(),
        residual_after: after,
        axis_vertical,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    fn panda() -> Model {
        Model::panda()
    }

    /// The regressor is the gravity torque's own dependence on a point load: g(with load) − g(without).
    #[test]
    fn regressor_matches_gravity_of_a_point_load() {
        let bare = panda();
        let q = Vector7::from([0.2, 0.1, -0.5, -1.9, 0.8, 1.66, -0.47]);
        let mut d = Data::new();
        let a = load_regressor(&bare, &mut d, &q);
        let (m, c) = (1.3, Vector3::new(0.02, -0.03, 0.11));
        let loaded = bare
            .with_payload(Some(PayloadDescription::NONE.with_parts(
                Some(m),
                Some([c.x, c.y, c.z]),
                None,
            )))
            .unwrap();
        let dg = gravity(&loaded, &mut d, &q) - gravity(&bare, &mut d, &q);
        let theta = Vector4::new(m, m * c.x, m * c.y, m * c.z);
        let err = (a * theta - dg).norm();
        assert!(err < 1e-9 * dg.norm(), "{err} vs {}", dg.norm());
    }

    /// A load on the flange axis is found exactly from a pose whose flange axis is not vertical, and the
    /// model's own load is added to.
    #[test]
    fn finds_a_load_on_the_flange_axis() {
        let q = Vector7::from([0.2, 0.1, -0.5, -1.9, 0.8, 1.66, -0.47]);
        let mut d = Data::new();
        for own in [None, Some(PayloadDescription::franka_hand())] {
            let model = panda().with_payload(own).unwrap();
            let base = own.unwrap_or(PayloadDescription::NONE);
            // The truth: the model's load plus 1 kg 0.1 m along the axis, as one body.
            let (m1, z1) = (1.0, 0.1);
            let mass = base.mass + m1;
            let com = (base.com().scale(base.mass) + Vector3::new(0.0, 0.0, z1 * m1)) / mass;
            let truth = model
                .with_payload(Some(PayloadDescription {
                    mass,
                    com: [com.x, com.y, com.z],
                    inertia: base.inertia,
                }))
                .unwrap();
            // At rest the observer sees d̂ = ĝ − τ with τ = g_true.
            let residual = gravity(&model, &mut d, &q) - gravity(&truth, &mut d, &q);
            let fit = fit_load_at_rest(&model, &q, &residual).unwrap();
            let p = fit.payload.unwrap();
            assert!((p.mass - mass).abs() < 1e-3, "{own:?}: mass {}", p.mass);
            for k in 0..3 {
                assert!((p.com[k] - com[k]).abs() < 1e-3, "{own:?}: com {:?}", p.com);
            }
            assert!(fit.residual_after < 1e-3 * fit.residual_before);
        }
    }

    /// Links 20 % heavier than the model's and an unmodelled 1 kg on the flange axis: both are found.
    #[test]
    fn separates_the_links_mass_error_from_the_load() {
        let q = Vector7::from([0.2, 0.1, -0.5, -1.9, 0.8, 1.66, -0.47]);
        let mut d = Data::new();
        let model = panda();
        let truth = panda()
            .perturbed(1.0, 1.2)
            .unwrap()
            .with_payload(Some(PayloadDescription::NONE.with_parts(
                Some(1.0),
                Some([0.0, 0.0, 0.1]),
                None,
            )))
            .unwrap();
        let residual = gravity(&model, &mut d, &q) - gravity(&truth, &mut d, &q);
        let fit = fit_load_at_rest(&model, &q, &residual).unwrap();
        let p = fit.payload.unwrap();
        assert!(
            (fit.link_mass_scale - 1.2).abs() < 1e-3,
            "{}",
            fit.link_mass_scale
        );
        assert!((p.mass - 1.0).abs() < 1e-2, "{}", p.mass);
        assert!((p.com[2] - 0.1).abs() < 1e-2, "{:?}", p.com);
        assert!(fit.significant());
    }

    /// No residual: no change; a residual that removes more than the model's load: no load; NaN: none.
    #[test]
    fn edge_cases() {
        let q = Vector7::from([0.0, -0.78, 0.0, -2.36, 0.0, 1.57, 0.78]);
        let model = panda();
        let fit = fit_load_at_rest(&model, &q, &Vector7::zeros()).unwrap();
        assert!(fit.payload.is_none() && fit.delta_mass.abs() < 1e-12);
        let mut d = Data::new();
        let lighter = panda()
            .with_payload(Some(PayloadDescription::NONE.with_parts(
                Some(2.0),
                None,
                None,
            )))
            .unwrap();
        // The model carries 2 kg the arm does not.
        let residual = gravity(&lighter, &mut d, &q) - gravity(&model, &mut d, &q);
        let fit = fit_load_at_rest(&lighter, &q, &residual).unwrap();
        assert!(fit.payload.is_none(), "{:?}", fit.payload);
        assert!((fit.delta_mass + 2.0).abs() < 1e-12);
        // Refitted without a load: the links' scale is theirs, and the residual is explained.
        assert!(
            (fit.link_mass_scale - 1.0).abs() < 1e-6,
            "{}",
            fit.link_mass_scale
        );
        assert!(fit.residual_after < 1e-6 * fit.residual_before);
        // The ready pose holds the flange axis vertical.
        assert!(fit.axis_vertical);
        // An arm 30 % lighter than the model and no load: no load, and the scale found.
        let light = panda().perturbed(1.0, 0.7).unwrap();
        let residual = gravity(&model, &mut d, &q) - gravity(&light, &mut d, &q);
        let fit = fit_load_at_rest(&model, &q, &residual).unwrap();
        assert!(fit.payload.is_none(), "{:?}", fit.payload);
        assert!(
            (fit.link_mass_scale - 0.7).abs() < 1e-6,
            "{}",
            fit.link_mass_scale
        );
        assert!(fit.implausible().is_none());
        // A residual four times the arm's own weight is no load.
        let residual = gravity(&model, &mut d, &q) * 4.0;
        let fit = fit_load_at_rest(&model, &q, &residual).unwrap();
        assert!(
            fit.implausible().unwrap().contains("link-mass scale"),
            "{fit:?}"
        );
        let mut bad = Vector7::zeros();
        bad[3] = f64::NAN;
        assert!(fit_load_at_rest(&model, &q, &bad).is_none());
    }
}
