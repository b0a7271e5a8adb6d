//! Rigid camera-to-world poses: construction (checked), composition, inversion, transforms and
//! the OpenGL <-> OpenCV convention change.

use crate::error::{check_finite, check_vec3, rows, Error, Result};

/// Tolerance of the rigidity check of [`Pose`] constructors: the largest absolute entry of
/// `R^T R - I` and of `bottom_row - (0, 0, 0, 1)` may be at most this.
///
/// `1e-3` is loose enough for poses stored in `f32` or printed with a few digits in JSON
/// (their errors are around `1e-7` to `1e-5`) and tight enough to refuse any matrix with a real
/// scale or shear (a 0.1 % scale is already refused).
pub const RIGIDITY_TOLERANCE: f64 = 1e-3;

/// A rigid camera-to-world transform `x_w = R x_c + t` (rotation `R` with det +1, translation
/// `t`), in `f32`.
///
/// The camera frame is OpenCV's (+x right, +y down, +z forward); `t` is the camera centre in
/// world coordinates and the columns of `R` are the camera axes in world coordinates.
///
/// Every constructor checks rigidity (finite entries, `R` orthonormal within
/// [`RIGIDITY_TOLERANCE`], det +1, bottom row (0, 0, 0, 1)) and then snaps `R` to the nearest
/// rotation (polar decomposition by Newton-Schulz iterations in `f64`), so that
/// [`Pose::inverse`] (`R^T`) is exact to `f32` rounding. A matrix that was already orthonormal
/// in `f32` is changed by at most a few ulps.
///
/// ```
/// use camera::Pose;
/// // A camera at (1, 2, 3) looking along world +x, with world +z up (camera +y = world -z).
/// let c2w = Pose::from_matrix([
///     [0.0, 0.0, 1.0, 1.0],
///     [-1.0, 0.0, 0.0, 2.0],
///     [0.0, -1.0, 0.0, 3.0],
///     [0.0, 0.0, 0.0, 1.0],
/// ])?;
/// assert_eq!(c2w.transform_point([1.0, -0.5, 2.0]), [3.0, 1.0, 3.5]);
/// assert_eq!(c2w.inverse().transform_point([3.0, 1.0, 3.5]), [1.0, -0.5, 2.0]);
/// assert!(Pose::from_matrix([[2.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0],
///                            [0.0, 0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 1.0]]).is_err());
/// # Ok::<(), camera::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    rotation: [[f32; 3]; 3],
    translation: [f32; 3],
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

/// `diag(1, -1, -1)`: the change between OpenGL (+y up, looking along -z) and OpenCV camera
/// axes. Right-multiplying a camera-to-world rotation by it negates its second and third columns.
const FLIP_YZ: [f32; 3] = [1.0, -1.0, -1.0];

impl Pose {
    /// The identity pose: camera at the world origin, axes aligned with the world's.
    pub fn identity() -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: [0.0; 3],
        }
    }

    /// A pose from a rotation `r` (row-major 3x3) and translation `t`, checked as described on
    /// [`Pose`].
    pub fn from_rotation_translation(r: [[f32; 3]; 3], t: [f32; 3]) -> Result<Self> {
        let mut m = [[0.0f64; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = r[i][j] as f64;
            }
            m[i][3] = t[i] as f64;
        }
        m[3][3] = 1.0;
        Self::checked(m, true)
    }

    /// A pose from a 4x4 camera-to-world matrix (`m[row][col]`), checked as described on
    /// [`Pose`].
    pub fn from_matrix(m: [[f32; 4]; 4]) -> Result<Self> {
        Self::checked(m.map(|r| r.map(f64::from)), true)
    }

    /// A pose from a 4x4 camera-to-world matrix in `f64` (as read from JSON or npz), checked as
    /// described on [`Pose`].
    pub fn from_matrix_f64(m: [[f64; 4]; 4]) -> Result<Self> {
        Self::checked(m, true)
    }

    /// A pose from a row-major flat matrix of 16 values (4x4) or 12 values (3x4, the bottom row
    /// implied), checked as described on [`Pose`].
    pub fn from_slice(m: &[f32]) -> Result<Self> {
        let v: Vec<f64> = m.iter().map(|&x| x as f64).collect();
        Self::from_slice_f64(&v)
    }

    /// As [`Pose::from_slice`], for `f64` values.
    pub fn from_slice_f64(m: &[f64]) -> Result<Self> {
        let full = match m.len() {
            16 => true,
            12 => false,
            n => return Err(Error::BadPoseLength(n)),
        };
        let mut a = [[0.0f64; 4]; 4];
        for (i, row) in m.chunks_exact(4).enumerate() {
            a[i].copy_from_slice(row);
        }
        if !full {
            a[3] = [0.0, 0.0, 0.0, 1.0];
        }
        Self::checked(a, full)
    }

    fn checked(m: [[f64; 4]; 4], check_bottom: bool) -> Result<Self> {
        for (row, r) in m.iter().enumerate() {
            for (col, &value) in r.iter().enumerate() {
                if !value.is_finite() {
                    return Err(Error::NonFinitePose { row, col, value });
                }
            }
        }
        if check_bottom {
            let want = [0.0, 0.0, 0.0, 1.0];
            if (0..4).any(|j| (m[3][j] - want[j]).abs() > RIGIDITY_TOLERANCE) {
                return Err(Error::BadBottomRow {
                    row: m[3],
                    tolerance: RIGIDITY_TOLERANCE,
                });
            }
        }
        let mut r = [[0.0f64; 3]; 3];
        for i in 0..3 {
            r[i].copy_from_slice(&m[i][..3]);
        }
        let det = det3(&r);
        if det <= 0.0 {
            return Err(Error::NotProperRotation { det });
        }
        let deviation = orthonormality_error(&r);
        if deviation > RIGIDITY_TOLERANCE {
            return Err(Error::NotOrthonormal {
                deviation,
                tolerance: RIGIDITY_TOLERANCE,
            });
        }
        // Newton-Schulz iteration towards the polar factor: R <- R (3 I - R^T R) / 2.
        // The error squares each step: 1e-3 -> 1e-6 -> 1e-12 -> below f64 rounding.
        for _ in 0..6 {
            if orthonormality_error(&r) < 1e-15 {
                break;
            }
            let rtr = mul3(&transpose3(&r), &r);
            let mut s = [[0.0f64; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    s[i][j] = (if i == j { 3.0 } else { 0.0 } - rtr[i][j]) * 0.5;
                }
            }
            r = mul3(&r, &s);
        }
        Ok(Self {
            rotation: r.map(|row| row.map(|x| x as f32)),
            translation: [m[0][3] as f32, m[1][3] as f32, m[2][3] as f32],
        })
    }

    /// The rotation `R` (row-major); its columns are the camera axes in world coordinates.
    pub fn rotation(&self) -> [[f32; 3]; 3] {
        self.rotation
    }

    /// The translation `t` (the camera centre in world coordinates).
    pub fn translation(&self) -> [f32; 3] {
        self.translation
    }

    /// The camera centre in world coordinates (`c2w` applied to the camera origin, `= t`).
    pub fn origin(&self) -> [f32; 3] {
        self.translation
    }

    /// The viewing direction in world coordinates: the camera's +z axis, `R (0, 0, 1)`.
    pub fn forward(&self) -> [f32; 3] {
        self.column(2)
    }

    /// The camera's +x axis (image right) in world coordinates, `R (1, 0, 0)`.
    pub fn right(&self) -> [f32; 3] {
        self.column(0)
    }

    /// The camera's +y axis (image down) in world coordinates, `R (0, 1, 0)`.
    pub fn down(&self) -> [f32; 3] {
        self.column(1)
    }

    fn column(&self, j: usize) -> [f32; 3] {
        [
            self.rotation[0][j],
            self.rotation[1][j],
            self.rotation[2][j],
        ]
    }

    /// The 4x4 matrix `[[R, t], [0, 0, 0, 1]]` (`m[row][col]`).
    pub fn to_matrix(&self) -> [[f32; 4]; 4] {
        let (r, t) = (&self.rotation, &self.translation);
        [
            [r[0][0], r[0][1], r[0][2], t[0]],
            [r[1][0], r[1][1], r[1][2], t[1]],
            [r[2][0], r[2][1], r[2][2], t[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// The inverse transform (world-to-camera for a camera-to-world pose):
    /// `x_c = R^T (x_w - t)`, i.e. rotation `R^T` and translation `-R^T t`.
    pub fn inverse(&self) -> Self {
        let r = &self.rotation;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let t = self.translation;
        let mut ti = [0.0f32; 3];
        for i in 0..3 {
            ti[i] = -(rt[i][0] * t[0] + rt[i][1] * t[1] + rt[i][2] * t[2]);
        }
        Self {
            rotation: rt,
            translation: ti,
        }
    }

    /// The composition `self * other` (apply `other` first): rotation `R_a R_b`, translation
    /// `R_a t_b + t_a`.
    pub fn compose(&self, other: &Pose) -> Self {
        let (a, b) = (&self.rotation, &other.rotation);
        let mut r = [[0.0f32; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
            }
        }
        Self {
            rotation: r,
            translation: self.transform_point(other.translation),
        }
    }

    /// Transforms one point: `R p + t`. Non-finite input gives non-finite output; use
    /// [`Pose::transform_points`] for checked batches.
    #[inline]
    pub fn transform_point(&self, p: [f32; 3]) -> [f32; 3] {
        let v = self.rotate_vector(p);
        [
            v[0] + self.translation[0],
            v[1] + self.translation[1],
            v[2] + self.translation[2],
        ]
    }

    /// Rotates one vector (a direction; no translation): `R v`.
    #[inline]
    pub fn rotate_vector(&self, v: [f32; 3]) -> [f32; 3] {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }

    /// Transforms points `p: [n, 3]` to `[n, 3]`: each row becomes `R p + t`.
    ///
    /// Errors: length not a multiple of 3, non-finite entries.
    pub fn transform_points(&self, p: &[f32]) -> Result<Vec<f32>> {
        rows("points", p.len(), 3)?;
        check_finite("points", p)?;
        let mut out = Vec::with_capacity(p.len());
        for q in p.chunks_exact(3) {
            out.extend_from_slice(&self.transform_point([q[0], q[1], q[2]]));
        }
        Ok(out)
    }

    /// Rotates vectors `v: [n, 3]` to `[n, 3]`: each row becomes `R v`.
    ///
    /// Errors: length not a multiple of 3, non-finite entries.
    pub fn rotate_vectors(&self, v: &[f32]) -> Result<Vec<f32>> {
        rows("vectors", v.len(), 3)?;
        check_finite("vectors", v)?;
        let mut out = Vec::with_capacity(v.len());
        for q in v.chunks_exact(3) {
            out.extend_from_slice(&self.rotate_vector([q[0], q[1], q[2]]));
        }
        Ok(out)
    }

    /// Converts an OpenGL/Blender camera-to-world pose (camera +x right, +y up, looking along
    /// -z) to the OpenCV convention used in this crate (+x right, +y down, looking along +z):
    /// `c2w_cv = c2w_gl * diag(1, -1, -1, 1)`. The camera centre is unchanged, the view direction
    /// `R_cv (0, 0, 1)` equals the OpenGL view direction `R_gl (0, 0, -1)`.
    ///
    /// The change is its own inverse, so this equals [`Pose::opencv_to_opengl`].
    pub fn opengl_to_opencv(&self) -> Self {
        let mut rotation = self.rotation;
        for row in rotation.iter_mut() {
            for (x, s) in row.iter_mut().zip(FLIP_YZ) {
                *x *= s;
            }
        }
        Self {
            rotation,
            translation: self.translation,
        }
    }

    /// Converts an OpenCV camera-to-world pose to the OpenGL convention:
    /// `c2w_gl = c2w_cv * diag(1, -1, -1, 1)` (the same operation as
    /// [`Pose::opengl_to_opencv`]).
    pub fn opencv_to_opengl(&self) -> Self {
        self.opengl_to_opencv()
    }
}

impl std::ops::Mul for Pose {
    type Output = Pose;

    /// `a * b` = [`Pose::compose`]`(a, b)`: apply `b` first.
    fn mul(self, rhs: Pose) -> Pose {
        self.compose(&rhs)
    }
}

impl TryFrom<[[f32; 4]; 4]> for Pose {
    type Error = Error;

    fn try_from(m: [[f32; 4]; 4]) -> Result<Self> {
        Self::from_matrix(m)
    }
}

impl TryFrom<[[f64; 4]; 4]> for Pose {
    type Error = Error;

    fn try_from(m: [[f64; 4]; 4]) -> Result<Self> {
        Self::from_matrix_f64(m)
    }
}

/// Camera-to-world transform of camera-frame points `x_c: [n, 3]`: each row becomes
/// `R x_c + t`. The design's name for [`Pose::transform_points`].
///
/// Errors: length not a multiple of 3, non-finite entries.
pub fn transform(c2w: &Pose, x_c: &[f32]) -> Result<Vec<f32>> {
    c2w.transform_points(x_c)
}

/// Checks a 3-vector and returns it in f64.
pub(crate) fn vec3_f64(name: &'static str, v: [f32; 3]) -> Result<[f64; 3]> {
    check_vec3(name, v)?;
    Ok(v.map(f64::from))
}

fn det3(r: &[[f64; 3]; 3]) -> f64 {
    r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
}

fn transpose3(r: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = r[j][i];
        }
    }
    t
}

fn mul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

/// Largest absolute entry of `R^T R - I`.
fn orthonormality_error(r: &[[f64; 3]; 3]) -> f64 {
    let rtr = mul3(&transpose3(r), r);
    let mut e = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let want = if i == j { 1.0 } else { 0.0 };
            e = e.max((rtr[i][j] - want).abs());
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_of_12_and_16_agree() {
        let m12 = [
            0.0f32, 0.0, 1.0, 1.0, -1.0, 0.0, 0.0, 2.0, 0.0, -1.0, 0.0, 3.0,
        ];
        let mut m16 = m12.to_vec();
        m16.extend_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        let a = Pose::from_slice(&m12).unwrap();
        let b = Pose::from_slice(&m16).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.origin(), [1.0, 2.0, 3.0]);
        assert_eq!(a.forward(), [1.0, 0.0, 0.0]);
        assert_eq!(Pose::from_slice(&m16[..15]), Err(Error::BadPoseLength(15)));
    }

    #[test]
    fn near_orthonormal_is_snapped() {
        // Rotation about z by 0.3 rad, perturbed by 5e-4 in one entry.
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let m = [
            [c + 5e-4, -s, 0.0, 0.0],
            [s, c, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let p = Pose::from_matrix_f64(m).unwrap();
        let r = p.rotation().map(|row| row.map(f64::from));
        assert!(orthonormality_error(&r) < 1e-6);
        assert!((r[0][0] - c).abs() < 5e-4);
    }

    #[test]
    fn bad_bottom_row_is_refused() {
        let mut m = Pose::identity().to_matrix();
        m[3][0] = 0.5;
        assert!(matches!(
            Pose::from_matrix(m),
            Err(Error::BadBottomRow { .. })
        ));
    }

    #[test]
    fn error_message_names_the_value() {
        let mut m = Pose::identity().to_matrix();
        m[1][2] = f32::NAN;
        let e = Pose::from_matrix(m).unwrap_err();
        assert_eq!(
            e.to_string(),
            "pose matrix entry (1, 2) must be finite, got NaN"
        );
    }
}
