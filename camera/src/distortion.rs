//! Lens distortion: OpenCV's radial-tangential model (`k1, k2, p1, p2`) on normalised camera
//! coordinates, its inverse by Newton's method, and rays through distorted pixels.

use crate::error::{check_finite, rows, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Pose;
use crate::ray::{pixel_to_ray, Rays};

/// Most Newton iterations [`Distortion::undistort`] takes before it gives up.
pub const UNDISTORT_MAX_ITERATIONS: usize = 50;

/// OpenCV's radial-tangential lens distortion (the `OPENCV` camera model of COLMAP,
/// instant-ngp and nerfstudio), acting on normalised camera coordinates
/// `(x, y) = (X / Z, Y / Z)`:
///
/// ```text
/// r2 = x^2 + y^2
/// xd = x (1 + k1 r2 + k2 r2^2) + 2 p1 x y + p2 (r2 + 2 x^2)
/// yd = y (1 + k1 r2 + k2 r2^2) + p1 (r2 + 2 y^2) + 2 p2 x y
/// ```
///
/// A pixel is then `(u, v) = (fx xd + cx, fy yd + cy)`. [`Distortion::distort`] is the forward
/// map above; [`Distortion::undistort`] inverts it by Newton's method.
///
/// The fields are private so that every value is finite ([`Distortion::new`]).
///
/// ```
/// use camera::Distortion;
/// let d = Distortion::new(0.1, 0.0, 0.0, 0.0)?;
/// // r2 = 0.25, radial factor 1 + 0.1 * 0.25 = 1.025: (0.5, 0) -> (0.5125, 0).
/// let pd = d.distort([0.5, 0.0]);
/// assert!((pd[0] - 0.5125).abs() < 1e-7 && pd[1] == 0.0);
/// let p = d.undistort(pd)?;
/// assert!((p[0] - 0.5).abs() < 1e-6 && p[1].abs() < 1e-7);
/// assert!(Distortion::NONE.is_identity());
/// # Ok::<(), camera::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    k1: f32,
    k2: f32,
    p1: f32,
    p2: f32,
}

impl Distortion {
    /// No distortion: every coefficient 0.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
    };

    /// Radial `k1, k2` and tangential `p1, p2` coefficients (OpenCV's order and signs).
    ///
    /// Errors: [`Error::InvalidDistortion`] when one is NaN or infinite.
    pub fn new(k1: f32, k2: f32, p1: f32, p2: f32) -> Result<Self> {
        for (name, value) in [("k1", k1), ("k2", k2), ("p1", p1), ("p2", p2)] {
            if !value.is_finite() {
                return Err(Error::InvalidDistortion { name, value });
            }
        }
        Ok(Self { k1, k2, p1, p2 })
    }

    /// First radial coefficient.
    pub fn k1(&self) -> f32 {
        self.k1
    }

    /// Second radial coefficient.
    pub fn k2(&self) -> f32 {
        self.k2
    }

    /// First tangential coefficient.
    pub fn p1(&self) -> f32 {
        self.p1
    }

    /// Second tangential coefficient.
    pub fn p2(&self) -> f32 {
        self.p2
    }

    /// `[k1, k2, p1, p2]`.
    pub fn coefficients(&self) -> [f32; 4] {
        [self.k1, self.k2, self.p1, self.p2]
    }

    /// Whether every coefficient is 0 (then `distort` and `undistort` are the identity).
    pub fn is_identity(&self) -> bool {
        self.coefficients().iter().all(|&c| c == 0.0)
    }

    /// The distorted normalised point of `p = [x, y]` (formula on [`Distortion`]), evaluated
    /// in `f64` and rounded to `f32`.
    pub fn distort(&self, p: [f32; 2]) -> [f32; 2] {
        let (xd, yd) = self.distort64(f64::from(p[0]), f64::from(p[1]));
        [xd as f32, yd as f32]
    }

    /// The undistorted normalised point `[x, y]` whose [`distort`](Self::distort) is
    /// `pd = [xd, yd]`.
    ///
    /// Newton's method in `f64` on `F(x, y) = distort(x, y) - pd`, started at `pd`, with step
    /// halving when a full step does not reduce `|F|`; it stops when `max |F| <= 1e-13 (1 +
    /// max |pd|)` (converged well below `f32` resolution) and accepts a final `max |F| <= 1e-9
    /// (1 + max |pd|)`. The solution must be on the invertible branch of the model: the
    /// Jacobian determinant there is > 0 and the radial profile `r (1 + k1 r^2 + k2 r^4)` is
    /// increasing on `[0, r]` (else a pixel beyond the fold of a strong barrel distortion would
    /// map to a point of the wrong ray).
    ///
    /// Errors: [`Error::NonFinite`] for a non-finite `pd`; [`Error::UndistortFailed`] when the
    /// iteration does not converge within [`UNDISTORT_MAX_ITERATIONS`], meets a singular
    /// Jacobian, or converges beyond the fold (extreme coefficients or points far outside the
    /// image).
    pub fn undistort(&self, pd: [f32; 2]) -> Result<[f32; 2]> {
        check_finite("pd", &pd)?;
        let (xd, yd) = (f64::from(pd[0]), f64::from(pd[1]));
        let scale = 1.0 + xd.abs().max(yd.abs());
        let fail = |reason: String| Error::UndistortFailed {
            xd: pd[0],
            yd: pd[1],
            k1: self.k1,
            k2: self.k2,
            p1: self.p1,
            p2: self.p2,
            reason,
        };
        let residual = |x: f64, y: f64| {
            let (fx, fy) = self.distort64(x, y);
            (fx - xd, fy - yd)
        };
        let norm = |r: (f64, f64)| r.0.abs().max(r.1.abs());
        let (mut x, mut y) = (xd, yd);
        let mut f = residual(x, y);
        let mut iterations = 0;
        while norm(f) > 1e-13 * scale && iterations < UNDISTORT_MAX_ITERATIONS {
            iterations += 1;
            let j = self.jacobian64(x, y);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !det.is_finite() || det.abs() < 1e-300 {
                return Err(fail(format!(
                    "singular Jacobian (det = {det:e}) at ({x}, {y}) after {iterations} iterations"
                )));
            }
            // Newton step: J^-1 F.
            let sx = (j[1][1] * f.0 - j[0][1] * f.1) / det;
            let sy = (-j[1][0] * f.0 + j[0][0] * f.1) / det;
            let mut lambda = 1.0;
            let mut improved = false;
            for _ in 0..30 {
                let (nx, ny) = (x - lambda * sx, y - lambda * sy);
                let nf = residual(nx, ny);
                if norm(nf) < norm(f) {
                    (x, y, f) = (nx, ny, nf);
                    improved = true;
                    break;
                }
                lambda *= 0.5;
            }
            if !improved {
                break;
            }
        }
        let r = norm(f);
        if r.is_nan() || r > 1e-9 * scale {
            return Err(fail(format!(
                "Newton's method did not converge after {iterations} iterations (residual {r:e})"
            )));
        }
        let j = self.jacobian64(x, y);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if det.is_nan() || det <= 0.0 {
            return Err(fail(format!(
                "the solution ({x}, {y}) lies beyond the fold of the distortion (Jacobian det = {det:e})"
            )));
        }
        if !self.radial_increasing_up_to(x * x + y * y) {
            return Err(fail(format!(
                "the solution ({x}, {y}) lies beyond the fold of the radial profile r (1 + k1 r^2 + k2 r^4)"
            )));
        }
        Ok([x as f32, y as f32])
    }

    /// `distort` in `f64`.
    #[inline]
    fn distort64(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2] = self.coefficients().map(f64::from);
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (xd, yd)
    }

    /// `d(xd, yd) / d(x, y)`, row-major: `[[dxd/dx, dxd/dy], [dyd/dx, dyd/dy]]`.
    #[inline]
    fn jacobian64(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let [k1, k2, p1, p2] = self.coefficients().map(f64::from);
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        // d radial / d x = 2 x (k1 + 2 k2 r2), likewise for y.
        let g = 2.0 * (k1 + 2.0 * k2 * r2);
        [
            [
                radial + x * x * g + 2.0 * p1 * y + 6.0 * p2 * x,
                x * y * g + 2.0 * p1 * x + 2.0 * p2 * y,
            ],
            [
                x * y * g + 2.0 * p1 * x + 2.0 * p2 * y,
                radial + y * y * g + 6.0 * p1 * y + 2.0 * p2 * x,
            ],
        ]
    }

    /// Whether `d/dr [r (1 + k1 r^2 + k2 r^4)] = 1 + 3 k1 s + 5 k2 s^2` (with `s = r^2`) is
    /// > 0 for every `s` in `[0, s_max]`.
    fn radial_increasing_up_to(&self, s_max: f64) -> bool {
        let (a, b) = (3.0 * f64::from(self.k1), 5.0 * f64::from(self.k2));
        let g = |s: f64| 1.0 + a * s + b * s * s;
        if g(s_max) <= 0.0 {
            return false;
        }
        // g(0) = 1 > 0 and g(s_max) > 0: a root inside needs the minimum of the parabola
        // (b > 0, at s = -a / 2b) to lie inside and to be <= 0.
        if b > 0.0 {
            let s = -a / (2.0 * b);
            if s > 0.0 && s < s_max && g(s) <= 0.0 {
                return false;
            }
        }
        true
    }
}

/// World-space rays through continuous image coordinates of a distorted camera: for each row
/// `(u, v)` of `uv: [n, 2]`, the distorted normalised point `pd = ((u - cx) / fx, (v - cy) /
/// fy)` is undistorted to `(x, y)` ([`Distortion::undistort`]), and the ray has origin `t` and
/// unit direction `d = normalize(R [x, y, 1])`.
///
/// With [`Distortion::NONE`] (or any identity) this is exactly [`pixel_to_ray`].
///
/// Errors: `uv` length odd, non-finite `uv`, a point that cannot be undistorted
/// ([`Error::UndistortFailed`]).
///
/// ```
/// use camera::{pixel_to_ray, pixel_to_ray_distorted, Distortion, Intrinsics, Pose};
/// let k = Intrinsics::from_focal(100.0, 200, 100)?;
/// let d = Distortion::new(-0.2, 0.05, 0.001, -0.002)?;
/// // The pixel where the undistorted point (0.4, 0.3) lands after distortion.
/// let pd = d.distort([0.4, 0.3]);
/// let uv = [100.0 * pd[0] + 100.0, 100.0 * pd[1] + 50.0];
/// let ray = pixel_to_ray_distorted(&k, &d, &Pose::identity(), &uv)?;
/// let want = 1.0 / (0.4f32 * 0.4 + 0.3 * 0.3 + 1.0).sqrt(); // normalize(0.4, 0.3, 1)
/// assert!((ray.direction(0)[2] - want).abs() < 1e-5);
/// // Identity distortion: the pinhole rays.
/// let plain = pixel_to_ray(&k, &Pose::identity(), &uv)?;
/// assert_eq!(pixel_to_ray_distorted(&k, &Distortion::NONE, &Pose::identity(), &uv)?, plain);
/// # Ok::<(), camera::Error>(())
/// ```
pub fn pixel_to_ray_distorted(
    k: &Intrinsics,
    distortion: &Distortion,
    c2w: &Pose,
    uv: &[f32],
) -> Result<Rays> {
    if distortion.is_identity() {
        return pixel_to_ray(k, c2w, uv);
    }
    distorted_rays(k, distortion, c2w, uv)
}

/// The rays of every pixel centre of a distorted camera, in the order of
/// [`crate::pixel_centers`] (ray `v * width + u` belongs to pixel `(u, v)`): equal to
/// `pixel_to_ray_distorted(k, distortion, c2w, &pixel_centers(k.width(), k.height()))`.
///
/// Errors: a pixel centre that cannot be undistorted ([`Error::UndistortFailed`]).
pub fn image_rays_distorted(k: &Intrinsics, distortion: &Distortion, c2w: &Pose) -> Result<Rays> {
    if distortion.is_identity() {
        return Ok(crate::ray::image_rays(k, c2w));
    }
    distorted_rays(
        k,
        distortion,
        c2w,
        &crate::ray::pixel_centers(k.width(), k.height()),
    )
}

/// The general path of [`pixel_to_ray_distorted`] (no identity shortcut). Its `(u - cx) / fx`
/// and normalisation round exactly as the pinhole kernel of [`pixel_to_ray`] does, so that zero
/// coefficients give the pinhole rays bit for bit.
fn distorted_rays(k: &Intrinsics, distortion: &Distortion, c2w: &Pose, uv: &[f32]) -> Result<Rays> {
    let n = rows("uv", uv.len(), 2)?;
    check_finite("uv", uv)?;
    let r = c2w.rotation();
    let t = c2w.translation();
    let (cx, cy) = (k.cx(), k.cy());
    let (ifx, ify) = (1.0 / k.fx(), 1.0 / k.fy());
    let mut rays = Rays {
        origins: Vec::with_capacity(3 * n),
        directions: Vec::with_capacity(3 * n),
    };
    for p in uv.chunks_exact(2) {
        let a = (p[0] - cx) * ifx;
        let b = (p[1] - cy) * ify;
        let [a, b] = distortion.undistort([a, b])?;
        let x = r[0][0] * a + r[0][1] * b + r[0][2];
        let y = r[1][0] * a + r[1][1] * b + r[1][2];
        let z = r[2][0] * a + r[2][1] * b + r[2][2];
        let sq = x * x + y * y + z * z;
        let d = if sq.is_finite() {
            let inv = 1.0 / sq.sqrt();
            [x * inv, y * inv, z * inv]
        } else {
            let w = [x, y, z].map(f64::from);
            let inv = 1.0 / (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
            w.map(|c| (c * inv) as f32)
        };
        rays.origins.extend_from_slice(&t);
        rays.directions.extend_from_slice(&d);
    }
    Ok(rays)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_coefficients_follow_the_pinhole_kernel_bit_for_bit() {
        // The general path, not the identity shortcut.
        let k = Intrinsics::new(120.0, 90.0, 31.5, 20.25, 64, 48).unwrap();
        let c2w = Pose::look_at([1.0, -3.0, 2.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        let uv: Vec<f32> = (0..200)
            .flat_map(|i| [(i % 64) as f32 + 0.37, (i / 5) as f32 * 1.1])
            .collect();
        let a = distorted_rays(&k, &Distortion::NONE, &c2w, &uv).unwrap();
        let b = pixel_to_ray(&k, &c2w, &uv).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let d = Distortion::new(-0.3, 0.12, 0.01, -0.02).unwrap();
        let (x, y, h) = (0.4, -0.25, 1e-6);
        let j = d.jacobian64(x, y);
        let (a, b) = (d.distort64(x + h, y), d.distort64(x - h, y));
        let (c, e) = (d.distort64(x, y + h), d.distort64(x, y - h));
        let fd = [
            [(a.0 - b.0) / (2.0 * h), (c.0 - e.0) / (2.0 * h)],
            [(a.1 - b.1) / (2.0 * h), (c.1 - e.1) / (2.0 * h)],
        ];
        for i in 0..2 {
            for l in 0..2 {
                assert!((j[i][l] - fd[i][l]).abs() < 1e-8, "J[{i}][{l}]");
            }
        }
    }

    #[test]
    fn radial_fold_is_detected() {
        // k1 = -1: 1 - 3 s > 0 only for s < 1/3.
        let d = Distortion::new(-1.0, 0.0, 0.0, 0.0).unwrap();
        assert!(d.radial_increasing_up_to(0.3));
        assert!(!d.radial_increasing_up_to(0.34));
        // k1 = -1, k2 = 0.5: 1 - 3 s + 2.5 s^2 has no real root (9 - 10 < 0): always increasing.
        let d = Distortion::new(-1.0, 0.5, 0.0, 0.0).unwrap();
        assert!(d.radial_increasing_up_to(100.0));
        // k1 = -1, k2 = 0.4: 1 - 3 s + 2 s^2 = (1 - s)(1 - 2 s) < 0 on (0.5, 1), > 0 after.
        let d = Distortion::new(-1.0, 0.4, 0.0, 0.0).unwrap();
        assert!(!d.radial_increasing_up_to(4.0));
        assert!(d.radial_increasing_up_to(0.45));
    }
}
