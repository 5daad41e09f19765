//! Orientation on the FMU interface: unit quaternions (w, x, y, z), w ≥ 0.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};

/// The unit quaternion (w, x, y, z) of a rotation matrix, in the hemisphere w ≥ 0.
pub fn wxyz(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// The rotation matrix of a quaternion (w, x, y, z) given by a master; it is normalised, and rejected when
/// its norm is more than 1e-3 away from 1 (not a unit quaternion: a wiring error).
pub fn rotation(q: &[f64; 4]) -> Result<Matrix3<f64>, String> {
    let qq = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = qq.norm();
    if !((n - 1.0).abs() <= 1e-3) {
        return Err(format!(
            "quat_e = [{}, {}, {}, {}] is not a unit quaternion (norm {n})",
            q[0], q[1], q[2], q[3]
        ));
    }
    Ok(UnitQuaternion::from_quaternion(qq)
        .to_rotation_matrix()
        .into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn round_trip() {
        for (axis, angle) in [
            (Vector3::x(), 1.25 * std::f64::consts::PI),
            (Vector3::new(0.3, -0.2, 0.9), 2.0),
            (Vector3::z(), 0.0),
            (Vector3::y(), std::f64::consts::PI),
        ] {
            let r =
                *Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix();
            let q = wxyz(&r);
            assert!(q[0] >= 0.0);
            let back = rotation(&q).unwrap();
            assert!((back - r).abs().max() < 1e-15, "{}", (back - r).abs().max());
        }
        assert!(rotation(&[0.0, 0.0, 0.0, 0.0]).is_err());
        assert!(rotation(&[2.0, 0.0, 0.0, 0.0]).is_err());
        assert!(rotation(&[f64::NAN, 0.0, 0.0, 0.0]).is_err());
    }
}
