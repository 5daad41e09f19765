//! A smooth path through a list of poses: cubic not-a-knot splines of the position and of the rotation
//! vector φ(s) relative to the first orientation, R_d(s) = exp(S(φ(s))) R_0, on a chord-length parameter.

use super::{clamp01, log_so3, skew, PathPoint, PosePath};
use crate::spline::CubicSpline;
use nalgebra::{Matrix3, Vector3};

/// Weight of one radian of rotation against one metre of travel in the chord-length parameterization.
const ROTATION_LENGTH: f64 = 0.1;

#[derive(Clone, Debug)]
pub struct PoseSpline {
    position: CubicSpline<3>,
    rotation: CubicSpline<3>,
    r0: Matrix3<f64>,
}

/// The left Jacobian of SO(3): d/ds exp(S(φ)) exp(S(φ))ᵀ = S(J_l(φ) φ').
fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let th2 = phi.norm_squared();
    let s = skew(phi);
    let (a, b) = if th2 < 1e-8 {
        (0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0)
    } else {
        let th = th2.sqrt();
        ((1.0 - th.cos()) / th2, (th - th.sin()) / (th2 * th))
    };
    Matrix3::identity() + s * a + s * s * b
}

/// Poses that do not make a smooth path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseSplineError {
    #[error("poses {0} and {1} coincide")]
    Coincide(usize, usize),
    #[error(transparent)]
    Spline(#[from] crate::spline::SplineError),
}

impl PoseSpline {
    pub fn new(p: &[Vector3<f64>], r: &[Matrix3<f64>]) -> Result<Self, PoseSplineError> {
        let n = p.len();
        // Rotation vectors relative to the first pose, unwrapped to be continuous.
        let mut phi = Vec::with_capacity(n);
        phi.push(Vector3::zeros());
        for k in 1..n {
            let mut f = log_so3(&(r[k] * r[0].transpose()));
            let th = f.norm();
            if th > 1e-9 {
                let alt = f * (1.0 - 2.0 * std::f64::consts::PI / th);
                if (alt - phi[k - 1]).norm() < (f - phi[k - 1]).norm() {
                    f = alt;
                }
            }
            phi.push(f);
        }
        let mut knots = Vec::with_capacity(n);
        knots.push(0.0);
        for k in 1..n {
            let d = (p[k] - p[k - 1]).norm() + ROTATION_LENGTH * (phi[k] - phi[k - 1]).norm();
            if d < 1e-9 {
                return Err(PoseSplineError::Coincide(k - 1, k));
            }
            knots.push(knots[k - 1] + d);
        }
        let total = knots[n - 1];
        for k in &mut knots {
            *k /= total;
        }
        knots[n - 1] = 1.0;
        Ok(PoseSpline {
            position: CubicSpline::new(&knots, p)?,
            rotation: CubicSpline::new(&knots, &phi)?,
            r0: r[0],
        })
    }
}

impl PosePath for PoseSpline {
    fn eval(&self, s: f64) -> PathPoint {
        let s = clamp01(s);
        let p = self.position.eval(s);
        let f = self.rotation.eval(s);
        let jl = left_jacobian(&f.y);
        // ω̄' = J_l φ'' + (dJ_l/ds) φ', the derivative of J_l by a central difference along the spline.
        let h = 1e-6;
        let jp = left_jacobian(&self.rotation.eval(s + h).y);
        let jm = left_jacobian(&self.rotation.eval(s - h).y);
        let djl = (jp - jm) / (2.0 * h);
        PathPoint {
            p: p.y,
            dp: p.dy,
            ddp: p.ddy,
            r: super::exp_so3(&f.y) * self.r0,
            w: jl * f.dy,
            dw: jl * f.ddy + djl * f.dy,
            ra: Matrix3::identity(),
            wa: Vector3::zeros(),
            dwa: Vector3::zeros(),
        }
    }
}
