//! Small rotation helpers (rotation matrices, column vectors, right-handed).

use nalgebra::{Matrix3, Vector3};

/// Rotation by `angle` \[rad\] about the unit axis `axis` (Rodrigues' formula).
#[inline]
#[must_use]
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// Body-fixed X-Y-Z Euler angles \[rad\] to a rotation matrix: `Rx(a)·Ry(b)·Rz(c)`
/// (OpenSim's convention for offset frame `orientation`).
#[must_use]
pub fn body_xyz(angles: [f64; 3]) -> Matrix3<f64> {
    axis_angle(&Vector3::x(), angles[0]) * axis_angle(&Vector3::y(), angles[1]) * axis_angle(&Vector3::z(), angles[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_angle_is_a_rotation() {
        let a = Vector3::new(1.0, -2.0, 0.5).normalize();
        let r = axis_angle(&a, 0.7);
        assert!((r * r.transpose() - Matrix3::identity()).norm() < 1e-15);
        assert!((r.determinant() - 1.0).abs() < 1e-15);
        assert!((r * a - a).norm() < 1e-15);
        let rz = axis_angle(&Vector3::z(), std::f64::consts::FRAC_PI_2);
        assert!((rz * Vector3::x() - Vector3::y()).norm() < 1e-15);
    }
}
