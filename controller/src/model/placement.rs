//! The rotations the fixed placements of the joint frames are made of: the identity and RotX(±π/2) with
//! their columns fixed (the fast path of the forward kinematics), else a 3×3 matrix.

use nalgebra::{Matrix3, Vector3};

/// A fixed rotation. Most arms (the Panda among them) place their joints with the DH twists 0 and ±π/2 (as
/// URDF: rpy (±π/2, 0, 0) written exactly): then `r · R` picks and negates columns of `r`, no multiplication.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum FixedRotation {
    /// The three rotations of modified-DH twists 0 and ±π/2 (most arms' every joint), with their columns
    /// fixed at compile time.
    Identity,
    XQuarterTurn,
    XMinusQuarterTurn,
    /// Any other rotation (other signed permutations included: picking their columns at run time costs as
    /// much as the product, measured).
    General(Matrix3<f64>),
}

impl FixedRotation {
    /// A rotation within 1e-12 of the identity or of RotX(±π/2) becomes that rotation exactly.
    pub(crate) fn new(m: &Matrix3<f64>) -> FixedRotation {
        let mut from = [0; 3];
        let mut sign = [0.0; 3];
        for k in 0..3 {
            let c = m.column(k);
            let Some(i) = (0..3).find(|&i| (c[i].abs() - 1.0).abs() < 1e-12) else {
                return FixedRotation::General(*m);
            };
            if (0..3).any(|l| l != i && c[l].abs() > 1e-12) {
                return FixedRotation::General(*m);
            }
            from[k] = i;
            sign[k] = c[i].signum();
        }
        match (from, sign) {
            ([0, 1, 2], [1.0, 1.0, 1.0]) => FixedRotation::Identity,
            ([0, 2, 1], [1.0, 1.0, -1.0]) => FixedRotation::XQuarterTurn,
            ([0, 2, 1], [1.0, -1.0, 1.0]) => FixedRotation::XMinusQuarterTurn,
            _ => FixedRotation::General(*m),
        }
    }

    /// `r · R`.
    #[inline(always)]
    pub(crate) fn right_mul(&self, r: &Matrix3<f64>) -> Matrix3<f64> {
        match self {
            FixedRotation::Identity => *r,
            FixedRotation::XQuarterTurn => Matrix3::from_columns(&[
                r.column(0).into_owned(),
                r.column(2).into_owned(),
                -r.column(1),
            ]),
            FixedRotation::XMinusQuarterTurn => Matrix3::from_columns(&[
                r.column(0).into_owned(),
                -r.column(2),
                r.column(1).into_owned(),
            ]),
            FixedRotation::General(m) => r * m,
        }
    }
}

/// A rotation whose third column is the unit `axis`: a signed permutation when the axis is a coordinate
/// axis (the identity for +z), else a frame built about the axis.
pub(crate) fn axis_frame(axis: &Vector3<f64>) -> Matrix3<f64> {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    let near = |v: &Vector3<f64>| (axis - v).norm() < 1e-12;
    let cols = if near(&z) {
        return Matrix3::identity();
    } else if near(&-z) {
        [x, -y, -z]
    } else if near(&x) {
        [y, z, x]
    } else if near(&-x) {
        [-y, z, -x]
    } else if near(&y) {
        [z, x, y]
    } else if near(&-y) {
        [-z, x, -y]
    } else {
        let helper = if axis.x.abs() < 0.9 { x } else { y };
        let u = helper.cross(axis).normalize();
        [u, axis.cross(&u), *axis]
    };
    Matrix3::from_columns(&cols)
}

/// Rotation about x.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y.
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z.
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Origin of frame i in frame i-1: `RotX(alpha)·[a, 0, d]`.
pub(super) fn dh_origin(a: f64, d: f64, alpha: f64) -> Vector3<f64> {
    let (s, c) = alpha.sin_cos();
    Vector3::new(a, -s * d, c * d)
}
