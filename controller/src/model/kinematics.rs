//! Forward kinematics, the geometric Jacobian of the TCP and its drift term J̇q̇.
//!
//! Everything is computed in the base frame ("world-aligned"): frame i has orientation `o_m[i].r` and
//! origin `o_m[i].p`; joint i turns about `z_i`, the third column of `o_m[i].r`, through `o_m[i].p`.

use super::{Data, Matrix6x7, Model, Vector7, NJ};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector6};

/// A rigid transform: rotation `r` and translation `p` (frame expressed in its parent, or in the base).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub r: Matrix3<f64>,
    pub p: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Pose {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }
}

impl Pose {
    /// The 4×4 homogeneous matrix.
    pub fn to_homogeneous(&self) -> Matrix4<f64> {
        let mut h = Matrix4::identity();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        h.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.p);
        h
    }

    /// Composition `self · other`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            r: self.r * other.r,
            p: self.p + self.r * other.p,
        }
    }
}

/// Everything the controller needs about the TCP at (q, q̇), from one forward pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TcpKinematics {
    pub pose: Pose,
    /// Geometric Jacobian, rows [linear; angular], base frame.
    pub jacobian: Matrix6x7,
    /// Twist J q̇ = [ṗ; ω].
    pub twist: Vector6<f64>,
    /// J̇ q̇: classical acceleration of the TCP point and angular acceleration at q̈ = 0.
    pub jdot_qdot: Vector6<f64>,
}

/// Forward kinematics: the pose of every link frame (`data.o_m`), the flange and the TCP in the base frame.
/// Returns the TCP pose.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &Vector7) -> Pose {
    let mut r = Matrix3::identity();
    let mut p = Vector3::zeros();
    for i in 0..NJ {
        p += r * model.translations[i];
        // r · R_i · RotZ(q_i): RotZ only mixes the first two columns.
        let w = model.rotations[i].right_mul(&r);
        let (s, c) = q[i].sin_cos();
        let c0 = w.column(0) * c + w.column(1) * s;
        let c1 = w.column(1) * c - w.column(0) * s;
        r = Matrix3::from_columns(&[c0, c1, w.column(2).into_owned()]);
        data.o_m[i] = Pose { r, p };
    }
    let last = data.o_m[NJ - 1];
    data.flange = last.compose(&model.flange);
    data.tcp = last.compose(&model.tcp);
    data.tcp
}

/// Geometric Jacobian of the TCP from the frames of the last [`forward_kinematics`] call.
#[inline]
pub(crate) fn jacobian_from_frames(data: &Data) -> Matrix6x7 {
    let pt = data.tcp.p;
    let mut j = Matrix6x7::zeros();
    for i in 0..NJ {
        let z = data.o_m[i].r.column(2).into_owned();
        let v = z.cross(&(pt - data.o_m[i].p));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}

/// The 6×7 geometric Jacobian of the TCP at q, rows [linear; angular] in the base frame.
pub fn tcp_jacobian(model: &Model, data: &mut Data, q: &Vector7) -> Matrix6x7 {
    forward_kinematics(model, data, q);
    jacobian_from_frames(data)
}

/// Velocity recursion at q̈ = 0 and no gravity, from the frames of the last [`forward_kinematics`] call:
/// returns (ω_7, ω̇_7, acceleration of the frame-7 origin).
#[inline]
fn drift_recursion(data: &Data, qd: &Vector7) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let mut w = Vector3::zeros();
    let mut wd = Vector3::zeros();
    let mut a = Vector3::zeros();
    let mut p_prev = Vector3::zeros();
    for i in 0..NJ {
        let f = &data.o_m[i];
        let r = f.p - p_prev;
        // The origin of frame i is fixed in link i-1.
        a += wd.cross(&r) + w.cross(&w.cross(&r));
        let zq = f.r.column(2) * qd[i];
        wd += w.cross(&zq);
        w += zq;
        p_prev = f.p;
    }
    (w, wd, a)
}

/// J̇q̇ of the TCP at (q, q̇): the classical linear acceleration of the TCP point and the angular
/// acceleration when q̈ = 0 (rows [linear; angular], base frame).
pub fn tcp_jdot_qdot(model: &Model, data: &mut Data, q: &Vector7, qd: &Vector7) -> Vector6<f64> {
    forward_kinematics(model, data, q);
    jdot_qdot_from_frames(data, qd)
}

#[inline]
fn jdot_qdot_from_frames(data: &Data, qd: &Vector7) -> Vector6<f64> {
    let (w, wd, a7) = drift_recursion(data, qd);
    let r = data.tcp.p - data.o_m[NJ - 1].p;
    let a = a7 + wd.cross(&r) + w.cross(&w.cross(&r));
    Vector6::new(a.x, a.y, a.z, wd.x, wd.y, wd.z)
}

/// Pose, Jacobian, twist and J̇q̇ of the TCP at (q, q̇) from one forward pass.
pub fn tcp_kinematics(model: &Model, data: &mut Data, q: &Vector7, qd: &Vector7) -> TcpKinematics {
    let pose = forward_kinematics(model, data, q);
    let jacobian = jacobian_from_frames(data);
    TcpKinematics {
        pose,
        jacobian,
        twist: jacobian * qd,
        jdot_qdot: jdot_qdot_from_frames(data, qd),
    }
}
