//! Rotations as unit quaternions, with one convention for the whole project (controller, recorder, FMUs,
//! bridge): a rotation matrix maps to the unit quaternion η + ε of the hemisphere η = w ≥ 0 (of q and −q,
//! which describe the same rotation), and the angle of a rotation is 2·atan2(‖ε‖, |η|) ∈ [0, π]
//! (docs/equations.md §1.4).

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// The unit quaternion of a rotation matrix, with w ≥ 0.
pub fn unit_quaternion(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        q
    }
}

/// (w, x, y, z), w ≥ 0: the order of the FMU interface.
pub fn wxyz(r: &Matrix3<f64>) -> [f64; 4] {
    let q = unit_quaternion(r);
    [q.w, q.i, q.j, q.k]
}

/// (x, y, z, w), w ≥ 0: the order of ROS 2 and Foxglove messages.
pub fn xyzw(r: &Matrix3<f64>) -> [f64; 4] {
    let q = unit_quaternion(r);
    [q.i, q.j, q.k, q.w]
}

/// ε (w ≥ 0) and the angle 2·atan2(‖ε‖, |η|) of a rotation.
pub fn quaternion_error(r: &Matrix3<f64>) -> (Vector3<f64>, f64) {
    let q = unit_quaternion(r);
    let eps = q.imag();
    let angle = 2.0 * eps.norm().atan2(q.w.abs());
    (eps, angle)
}

/// The angle of a rotation, 2·atan2(‖ε‖, |η|) ∈ [0, π].
pub fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    quaternion_error(r).1
}

/// The angle between two orientations: the angle of R_aᵀ R_b.
pub fn angle_between(r_a: &Matrix3<f64>, r_b: &Matrix3<f64>) -> f64 {
    rotation_angle(&r_a.tr_mul(r_b))
}

/// A quaternion given by someone else (an FMI master, a message) that is not a unit quaternion.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} = [{}, {}, {}, {}] is not a unit quaternion (norm {norm})", q[0], q[1], q[2], q[3])]
pub struct NotUnitQuaternion {
    pub what: &'static str,
    /// As given.
    pub q: [f64; 4],
    pub norm: f64,
}

/// How far from 1 the norm of a quaternion someone gives may be; it is normalised.
pub const UNIT_TOLERANCE: f64 = 1e-3;

/// The rotation matrix of a quaternion (w, x, y, z) given by someone else (`what` names it in the error):
/// normalised, and rejected when its norm is more than [`UNIT_TOLERANCE`] away from 1 (a wiring error).
pub fn rotation_from_wxyz(
    q: &[f64; 4],
    what: &'static str,
) -> Result<Matrix3<f64>, NotUnitQuaternion> {
    let qq = Quaternion::new(q[0], q[1], q[2], q[3]);
    let norm = qq.norm();
    if !((norm - 1.0).abs() <= UNIT_TOLERANCE) {
        return Err(NotUnitQuaternion { what, q: *q, norm });
    }
    Ok(UnitQuaternion::from_quaternion(qq)
        .to_rotation_matrix()
        .into_inner())
}

/// The rotation matrix of a quaternion in (x, y, z, w) order, as [`rotation_from_wxyz`].
pub fn rotation_from_xyzw(
    q: &[f64; 4],
    what: &'static str,
) -> Result<Matrix3<f64>, NotUnitQuaternion> {
    rotation_from_wxyz(&[q[3], q[0], q[1], q[2]], what)
        .map_err(|e| NotUnitQuaternion { q: *q, ..e })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    fn rot(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
        *Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle).matrix()
    }

    #[test]
    fn round_trips_in_the_upper_hemisphere() {
        for (axis, angle) in [
            (Vector3::x(), 1.25 * std::f64::consts::PI),
            (Vector3::new(0.3, -0.2, 0.9), 2.0),
            (Vector3::z(), 0.0),
            (Vector3::y(), std::f64::consts::PI),
        ] {
            let r = rot(axis, angle);
            let q = wxyz(&r);
            assert!(q[0] >= 0.0);
            let x = xyzw(&r);
            assert_eq!([x[3], x[0], x[1], x[2]], q);
            let back = rotation_from_wxyz(&q, "q").unwrap();
            assert!((back - r).abs().max() < 1e-15, "{}", (back - r).abs().max());
            let back = rotation_from_xyzw(&x, "q").unwrap();
            assert!((back - r).abs().max() < 1e-15);
        }
    }

    #[test]
    fn angles_are_the_rotation_angles() {
        // 1.25π about x is 0.75π the other way round.
        let r = rot(Vector3::x(), 1.25 * std::f64::consts::PI);
        assert!((rotation_angle(&r) - 0.75 * std::f64::consts::PI).abs() < 1e-12);
        let a = rot(Vector3::new(1.0, 2.0, 3.0), 0.4);
        let b = a * rot(Vector3::new(-1.0, 0.5, 0.2), 0.3);
        assert!((angle_between(&a, &b) - 0.3).abs() < 1e-12);
        assert_eq!(angle_between(&a, &a), 0.0);
    }

    #[test]
    fn non_unit_quaternions_are_named_errors() {
        let e = rotation_from_wxyz(&[0.0; 4], "quat_e").unwrap_err();
        assert_eq!(e.what, "quat_e");
        assert!(e.to_string().contains("not a unit quaternion"));
        assert!(rotation_from_wxyz(&[2.0, 0.0, 0.0, 0.0], "q").is_err());
        assert!(rotation_from_wxyz(&[f64::NAN, 0.0, 0.0, 0.0], "q").is_err());
        assert!(rotation_from_xyzw(&[0.0, 0.0, 0.0, 1.0005], "q").is_ok());
    }
}
