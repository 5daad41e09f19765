//! Orientation descriptions and the SO(3) exponential and logarithm.

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The skew matrix S(w), S(w) x = w × x.
pub fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// exp(S(φ)): the rotation by |φ| about φ/|φ|.
pub fn exp_so3(phi: &Vector3<f64>) -> Matrix3<f64> {
    *Rotation3::new(*phi).matrix()
}

/// The rotation vector φ with exp(S(φ)) = R, |φ| ≤ π.
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)).scaled_axis()
}

/// A rotation about a base axis: `{ axis = "x", deg = 45.0 }` or `{ axis = "z", rad = 0.5 }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElementaryRotation {
    pub axis: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rad: Option<f64>,
}

impl ElementaryRotation {
    pub fn deg(axis: char, deg: f64) -> Self {
        ElementaryRotation {
            axis: axis.to_string(),
            deg: Some(deg),
            rad: None,
        }
    }

    fn matrix(&self) -> Result<Matrix3<f64>, OrientationError> {
        let angle = match (self.deg, self.rad) {
            (Some(d), None) => d.to_radians(),
            (None, Some(r)) => r,
            _ => return Err(OrientationError::DegOrRad(self.axis.clone())),
        };
        if !angle.is_finite() {
            return Err(OrientationError::NotFinite(self.axis.clone()));
        }
        // exp(S(axis · angle)) without the rotation vector, whose norm overflows for a huge finite angle (its
        // exponential is then NaN): the unit axis signed as the angle, and |angle|, as `exp_so3` takes them.
        let s = angle.signum();
        let axis = match self.axis.as_str() {
            "x" => Vector3::x() * s,
            "y" => Vector3::y() * s,
            "z" => Vector3::z() * s,
            other => return Err(OrientationError::UnknownAxis(other.to_owned())),
        };
        Ok(*Rotation3::from_axis_angle(&Unit::new_unchecked(axis), angle.abs()).matrix())
    }
}

/// An orientation in a path file: a product of elementary rotations (applied left to right, as written:
/// `[rot(x, π), rot(x, π/4)]` is rot(x, π)·rot(x, π/4)), a unit quaternion `{ quat = [w, x, y, z] }`, or a
/// rotation matrix `{ matrix = [[...], [...], [...]] }` (rows).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OrientationDescription {
    Rotations(Vec<ElementaryRotation>),
    Quaternion { quat: [f64; 4] },
    Matrix { matrix: [[f64; 3]; 3] },
}

/// An orientation description that is not a rotation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrientationError {
    #[error("rotation about {0}: give exactly one of deg, rad")]
    DegOrRad(String),
    #[error("rotation about {0}: angle must be finite")]
    NotFinite(String),
    #[error("unknown rotation axis \"{0}\" (use x, y or z)")]
    UnknownAxis(String),
    #[error("quaternion {quat:?} is not a unit quaternion (norm {norm})")]
    NotUnit { quat: [f64; 4], norm: f64 },
    #[error("matrix {matrix:?} is not a rotation (|RᵀR − I| = {err})")]
    NotRotation { matrix: [[f64; 3]; 3], err: f64 },
}

impl OrientationDescription {
    pub fn matrix(&self) -> Result<Matrix3<f64>, OrientationError> {
        match self {
            OrientationDescription::Rotations(list) => {
                let mut r = Matrix3::identity();
                for e in list {
                    r *= e.matrix()?;
                }
                Ok(r)
            }
            OrientationDescription::Quaternion { quat } => {
                let n = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
                if !n.is_finite() || (n - 1.0).abs() > 1e-6 {
                    return Err(OrientationError::NotUnit {
                        quat: *quat,
                        norm: n,
                    });
                }
                let q = nalgebra::Quaternion::new(quat[0], quat[1], quat[2], quat[3]);
                Ok(*UnitQuaternion::from_quaternion(q)
                    .to_rotation_matrix()
                    .matrix())
            }
            OrientationDescription::Matrix { matrix } => {
                let m = Matrix3::from_fn(|i, j| matrix[i][j]);
                let err = (m.transpose() * m - Matrix3::identity()).abs().max();
                // `max` passes over NaN entries: a matrix with one is refused here, not by `err`.
                if m.iter().any(|x| !x.is_finite())
                    || !err.is_finite()
                    || err > 1e-6
                    || m.determinant() < 0.0
                {
                    return Err(OrientationError::NotRotation {
                        matrix: *matrix,
                        err,
                    });
                }
                Ok(m)
            }
        }
    }
}
