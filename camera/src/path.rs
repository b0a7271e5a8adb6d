//! A smooth camera path through key poses: positions on a Catmull-Rom spline, orientations
//! by spherical interpolation, the way a video through a capture's cameras is made.

use crate::error::{Error, Result};
use crate::pose::Pose;
use crate::quaternion::{quaternion_from_rotation, rotation_from_quaternion, slerp};

/// `n` poses along a smooth path through `keys`, in order: the first frame is `keys[0]`, the
/// last `keys[last]`, and the frames in between are spaced evenly in the spline's parameter
/// (one unit per key interval). Camera centres follow a uniform Catmull-Rom spline (it passes
/// through every key, with the end tangents taken from the nearest pair); rotations are
/// slerped between neighbouring keys. One key gives `n` copies of it.
///
/// Errors: [`Error::NoCameras`] for no keys; `n == 0` gives an empty path.
///
/// ```
/// use camera::Pose;
/// let a = Pose::look_at([3.0, 0.0, 1.0], [0.0; 3], [0.0, 0.0, 1.0])?;
/// let b = Pose::look_at([0.0, 3.0, 1.0], [0.0; 3], [0.0, 0.0, 1.0])?;
/// let path = camera::smooth_path(&[a, b], 5)?;
/// assert_eq!(path.len(), 5);
/// assert_eq!(path[0].origin(), a.origin());
/// assert!((path[4].origin()[1] - 3.0).abs() < 1e-5);
/// # Ok::<(), camera::Error>(())
/// ```
pub fn smooth_path(keys: &[Pose], n: usize) -> Result<Vec<Pose>> {
    if keys.is_empty() {
        return Err(Error::NoCameras);
    }
    if keys.len() == 1 || n <= 1 {
        return Ok(vec![keys[0]; n]);
    }
    let centres: Vec<[f64; 3]> = keys.iter().map(|p| p.origin().map(f64::from)).collect();
    let quats: Vec<[f64; 4]> = keys
        .iter()
        .map(|p| quaternion_from_rotation(p.rotation().map(|r| r.map(f64::from))))
        .collect();
    let segments = keys.len() - 1;
    let mut out = Vec::with_capacity(n);
    for f in 0..n {
        let s = f as f64 * segments as f64 / (n - 1) as f64;
        let i = (s.floor() as usize).min(segments - 1);
        let t = s - i as f64;
        let p1 = centres[i];
        let p2 = centres[i + 1];
        // Neighbours beyond the ends are reflected so the end tangents follow the end pair.
        let p0 = if i > 0 {
            centres[i - 1]
        } else {
            std::array::from_fn(|a| 2.0 * p1[a] - p2[a])
        };
        let p3 = if i + 2 < centres.len() {
            centres[i + 2]
        } else {
            std::array::from_fn(|a| 2.0 * p2[a] - p1[a])
        };
        let (t2, t3) = (t * t, t * t * t);
        let c: [f64; 3] = std::array::from_fn(|a| {
            0.5 * (2.0 * p1[a]
                + (p2[a] - p0[a]) * t
                + (2.0 * p0[a] - 5.0 * p1[a] + 4.0 * p2[a] - p3[a]) * t2
                + (3.0 * p1[a] - p0[a] - 3.0 * p2[a] + p3[a]) * t3)
        });
        let r = rotation_from_quaternion(slerp(quats[i], quats[i + 1], t))?;
        let mut m = [[0.0f64; 4]; 4];
        for row in 0..3 {
            m[row][..3].copy_from_slice(&r[row]);
            m[row][3] = c[row];
        }
        m[3][3] = 1.0;
        out.push(Pose::from_matrix_f64(m)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_path_passes_through_every_key_and_moves_smoothly() {
        let up = [0.0, 0.0, 1.0];
        let keys: Vec<Pose> = (0..5)
            .map(|i| {
                let a = i as f32 * 0.7;
                Pose::look_at([3.0 * a.cos(), 3.0 * a.sin(), 1.0], [0.0; 3], up).unwrap()
            })
            .collect();
        // 4 segments, 4 frames each: keys at frames 0, 4, 8, 12, 16.
        let path = smooth_path(&keys, 17).unwrap();
        for (k, key) in keys.iter().enumerate() {
            let p = path[4 * k];
            for a in 0..3 {
                assert!((p.origin()[a] - key.origin()[a]).abs() < 1e-5);
                for b in 0..3 {
                    assert!((p.rotation()[a][b] - key.rotation()[a][b]).abs() < 1e-5);
                }
            }
        }
        // No frame jumps: consecutive centres are about as far apart as the keys' spacing / 4.
        let step = |a: &Pose, b: &Pose| {
            let (x, y) = (a.origin(), b.origin());
            ((0..3).map(|i| (x[i] - y[i]).powi(2)).sum::<f32>()).sqrt()
        };
        let chord = step(&keys[0], &keys[1]) / 4.0;
        for w in path.windows(2) {
            let d = step(&w[0], &w[1]);
            assert!(d > 0.7 * chord && d < 1.3 * chord, "{d} vs {chord}");
        }
        assert!(smooth_path(&[], 3).is_err());
        assert_eq!(smooth_path(&keys[..1], 3).unwrap(), vec![keys[0]; 3]);
    }
}
