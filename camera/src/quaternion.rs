//! Unit quaternions `(w, x, y, z)` for rotations: to and from 3x3 matrices, and spherical
//! interpolation. COLMAP stores world-to-camera rotations this way (Hamilton convention,
//! scalar first); camera paths interpolate them.

use crate::error::{Error, Result};

/// The rotation matrix (row-major, `r[row][col]`) of the quaternion `q = (w, x, y, z)`,
/// normalised first (Hamilton convention: `r v` is `q v q*`).
///
/// Errors: [`Error::InvalidQuaternion`] for a non-finite entry or a norm below `1e-12`.
///
/// ```
/// // 90 degrees about +z takes +x to +y.
/// let h = std::f64::consts::FRAC_1_SQRT_2;
/// let r = camera::rotation_from_quaternion([h, 0.0, 0.0, h])?;
/// assert!((r[1][0] - 1.0).abs() < 1e-12 && r[0][0].abs() < 1e-12);
/// # Ok::<(), camera::Error>(())
/// ```
pub fn rotation_from_quaternion(q: [f64; 4]) -> Result<[[f64; 3]; 3]> {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !n.is_finite() || n < 1e-12 {
        return Err(Error::InvalidQuaternion(q));
    }
    let [w, x, y, z] = q.map(|v| v / n);
    Ok([
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ])
}

/// The unit quaternion `(w, x, y, z)` with `w >= 0` of a rotation matrix (Shepperd's method:
/// the largest of the four diagonal combinations is divided by, so it is stable for every
/// angle). The inverse of [`rotation_from_quaternion`] up to the sign of `q`.
pub fn quaternion_from_rotation(r: [[f64; 3]; 3]) -> [f64; 4] {
    let trace = r[0][0] + r[1][1] + r[2][2];
    let q = if trace > r[0][0].max(r[1][1]).max(r[2][2]) {
        let s = 2.0 * (1.0 + trace).sqrt();
        [
            0.25 * s,
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
        ]
    } else if r[0][0] >= r[1][1] && r[0][0] >= r[2][2] {
        let s = 2.0 * (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt();
        [
            (r[2][1] - r[1][2]) / s,
            0.25 * s,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
        ]
    } else if r[1][1] >= r[2][2] {
        let s = 2.0 * (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt();
        [
            (r[0][2] - r[2][0]) / s,
            (r[0][1] + r[1][0]) / s,
            0.25 * s,
            (r[1][2] + r[2][1]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt();
        [
            (r[1][0] - r[0][1]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    q.map(|v| sign * v / n)
}

/// Spherical linear interpolation from unit quaternion `a` (`t = 0`) to `b` (`t = 1`) along
/// the shorter arc (`b` is negated when `a . b < 0`, since `q` and `-q` are one rotation);
/// nearly equal quaternions are interpolated linearly and renormalised.
pub fn slerp(a: [f64; 4], b: [f64; 4], t: f64) -> [f64; 4] {
    let mut dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    let b = if dot < 0.0 {
        dot = -dot;
        b.map(|v| -v)
    } else {
        b
    };
    let (wa, wb) = if dot > 0.9995 {
        (1.0 - t, t)
    } else {
        let theta = dot.min(1.0).acos();
        let s = theta.sin();
        (((1.0 - t) * theta).sin() / s, (t * theta).sin() / s)
    };
    let q: [f64; 4] = std::array::from_fn(|i| wa * a[i] + wb * b[i]);
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> bool {
        (0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() < 1e-12))
    }

    #[test]
    fn matrices_round_trip_through_quaternions_at_every_branch() {
        // Angles near 0, 90, 180 degrees about each axis hit all four branches of Shepperd.
        for axis in [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.6, -0.48, 0.64],
        ] {
            for angle in [
                0.0,
                0.3,
                std::f64::consts::FRAC_PI_2,
                3.0,
                std::f64::consts::PI - 1e-7,
            ] {
                let (s, c) = (0.5f64 * angle).sin_cos();
                let q = [c, s * axis[0], s * axis[1], s * axis[2]];
                let r = rotation_from_quaternion(q).unwrap();
                let back = rotation_from_quaternion(quaternion_from_rotation(r)).unwrap();
                assert!(close(r, back), "axis {axis:?} angle {angle}");
            }
        }
    }

    #[test]
    fn slerp_halves_the_angle_and_takes_the_short_arc() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let (id, z90) = ([1.0, 0.0, 0.0, 0.0], [h, 0.0, 0.0, h]);
        let mid = slerp(id, z90, 0.5);
        let want = [(0.25f64 * std::f64::consts::FRAC_PI_2).cos(), 0.0, 0.0, 0.0];
        assert!((mid[0] - want[0].abs()).abs() < 1e-12);
        // -z90 is the same rotation: the path must not go the long way round.
        let mid2 = slerp(id, z90.map(|v| -v), 0.5);
        assert!((mid2[0].abs() - mid[0]).abs() < 1e-12);
        assert!(rotation_from_quaternion([0.0; 4]).is_err());
        assert!(rotation_from_quaternion([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }
}
