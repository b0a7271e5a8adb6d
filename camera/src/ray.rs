//! Pixels to camera-frame points and to world-space rays, batched.

use crate::error::{check_finite, rows, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Pose;

/// A batch of rays: `origins: [n, 3]` and unit `directions: [n, 3]`, row-major, in world
/// coordinates. Ray `i` is `r_i(t) = o_i + t d_i`, with `t` the Euclidean distance from the
/// origin (because `|d_i| = 1`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rays {
    /// Ray origins `o: [n, 3]` (the camera centre, repeated).
    pub origins: Vec<f32>,
    /// Unit ray directions `d: [n, 3]`.
    pub directions: Vec<f32>,
}

impl Rays {
    /// An empty batch.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of rays `n` (`origins.len() / 3`).
    pub fn len(&self) -> usize {
        self.origins.len() / 3
    }

    /// Whether the batch holds no ray.
    pub fn is_empty(&self) -> bool {
        self.origins.is_empty()
    }

    /// Origin of ray `i`. Panics if `i >= len()`, like slice indexing.
    pub fn origin(&self, i: usize) -> [f32; 3] {
        [
            self.origins[3 * i],
            self.origins[3 * i + 1],
            self.origins[3 * i + 2],
        ]
    }

    /// Unit direction of ray `i`. Panics if `i >= len()`, like slice indexing.
    pub fn direction(&self, i: usize) -> [f32; 3] {
        [
            self.directions[3 * i],
            self.directions[3 * i + 1],
            self.directions[3 * i + 2],
        ]
    }

    /// The point `o_i + t d_i` on ray `i`. Panics if `i >= len()`, like slice indexing.
    pub fn point_at(&self, i: usize, t: f32) -> [f32; 3] {
        let (o, d) = (self.origin(i), self.direction(i));
        [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]]
    }

    /// Makes room for `n` rays, reusing the allocation.
    fn reset(&mut self, n: usize) {
        self.origins.clear();
        self.origins.resize(3 * n, 0.0);
        self.directions.clear();
        self.directions.resize(3 * n, 0.0);
    }
}

/// Unprojects continuous image coordinates at z-depths: `x_c = s K^-1 [u, v, 1]`, i.e.
/// `x_c = ((u - cx) s / fx, (v - cy) s / fy, s)` in the OpenCV camera frame.
///
/// `uv: [n, 2]` (column, row; the centre of integer pixel `(u, v)` is `(u + 0.5, v + 0.5)`),
/// `s: [n]` depths along the camera's +z axis (not distances along the ray). Returns `[n, 3]`.
///
/// Errors: `uv` length odd, `s.len() != n`, non-finite `uv`, `s` negative or non-finite.
///
/// ```
/// use camera::{pixel_to_camera, Intrinsics};
/// let k = Intrinsics::from_focal(100.0, 200, 100)?;
/// // ((150 - 100) 2 / 100, (25 - 50) 2 / 100, 2)
/// assert_eq!(pixel_to_camera(&k, &[150.0, 25.0], &[2.0])?, vec![1.0, -0.5, 2.0]);
/// # Ok::<(), camera::Error>(())
/// ```
pub fn pixel_to_camera(k: &Intrinsics, uv: &[f32], s: &[f32]) -> Result<Vec<f32>> {
    let n = rows("uv", uv.len(), 2)?;
    if s.len() != n {
        return Err(Error::LengthMismatch {
            name: "s",
            expected: n,
            got: s.len(),
        });
    }
    check_finite("uv", uv)?;
    if let Some(index) = s.iter().position(|d| !(d.is_finite() && *d >= 0.0)) {
        return Err(Error::InvalidDepth {
            index,
            value: s[index],
        });
    }
    let (ifx, ify) = (1.0 / k.fx(), 1.0 / k.fy());
    let (cx, cy) = (k.cx(), k.cy());
    let mut out = Vec::with_capacity(3 * n);
    for (p, &d) in uv.chunks_exact(2).zip(s) {
        out.push((p[0] - cx) * ifx * d);
        out.push((p[1] - cy) * ify * d);
        out.push(d);
    }
    Ok(out)
}

/// What the per-ray kernel needs: `R`, `t`, `cx`, `cy`, `1 / fx`, `1 / fy` (and the same in f64
/// for the rare rays whose f32 norm overflows).
///
/// The kernel computes `(u - cx) / fx` first rather than folding `K^-1` into `R`: the
/// subtraction of two pixel coordinates is exact, so the direction keeps full f32 precision even
/// for wide fields of view (folding loses about `|u| / fx` ulps to cancellation).
struct RayKernel {
    r: [[f32; 3]; 3],
    t: [f32; 3],
    c: [f32; 2],
    inv_f: [f32; 2],
    inv_f64: [f64; 2],
}

impl RayKernel {
    fn new(k: &Intrinsics, c2w: &Pose) -> Self {
        Self {
            r: c2w.rotation(),
            t: c2w.translation(),
            c: [k.cx(), k.cy()],
            inv_f: [1.0 / k.fx(), 1.0 / k.fy()],
            inv_f64: [1.0 / f64::from(k.fx()), 1.0 / f64::from(k.fy())],
        }
    }

    /// Writes the ray of `(u, v)` into `o` and `d` (both of length 3).
    ///
    /// The f32 path is taken when `x^2 + y^2 + z^2` is finite; it cannot underflow, because
    /// `|(x, y, z)| = |(a, b, 1)| >= 1` (a rotation keeps the norm). For huge but finite `uv`
    /// (`|u - cx| / fx` above about `1e19`), a tiny focal length or a huge principal point, the
    /// squares (or `u - cx` itself) overflow f32; then the direction is recomputed in f64,
    /// whose range holds every such value (`|a| <= 2 f32::MAX / f32 min subnormal ~ 5e83`,
    /// squared ~ 2e167), so the direction is unit for every finite input.
    #[inline(always)]
    fn write(&self, u: f32, v: f32, o: &mut [f32], d: &mut [f32]) {
        let a = (u - self.c[0]) * self.inv_f[0];
        let b = (v - self.c[1]) * self.inv_f[1];
        let r = &self.r;
        let x = r[0][0] * a + r[0][1] * b + r[0][2];
        let y = r[1][0] * a + r[1][1] * b + r[1][2];
        let z = r[2][0] * a + r[2][1] * b + r[2][2];
        let sq = x * x + y * y + z * z;
        o[0] = self.t[0];
        o[1] = self.t[1];
        o[2] = self.t[2];
        if sq.is_finite() {
            let inv = 1.0 / sq.sqrt();
            d[0] = x * inv;
            d[1] = y * inv;
            d[2] = z * inv;
        } else {
            self.write_direction_f64(u, v, d);
        }
    }

    /// The direction of `(u, v)` computed in f64 (the overflow fallback of [`Self::write`]).
    #[cold]
    #[inline(never)]
    fn write_direction_f64(&self, u: f32, v: f32, d: &mut [f32]) {
        let a = (f64::from(u) - f64::from(self.c[0])) * self.inv_f64[0];
        let b = (f64::from(v) - f64::from(self.c[1])) * self.inv_f64[1];
        let w: [f64; 3] = std::array::from_fn(|i| {
            let ri = self.r[i].map(f64::from);
            ri[0] * a + ri[1] * b + ri[2]
        });
        let inv = 1.0 / (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        for (di, wi) in d.iter_mut().zip(w) {
            *di = (wi * inv) as f32;
        }
    }
}

/// World-space rays through continuous image coordinates: origin `o = t` (the camera centre) and
/// unit direction `d = normalize(R K^-1 [u, v, 1])` for each row of `uv: [n, 2]`.
///
/// The ray passes through every unprojected point of its pixel:
/// `o + |x_c| d = c2w(pixel_to_camera(uv, s))` with `x_c = pixel_to_camera(uv, s)`.
/// Each ray costs two subtractions, 8 multiply-adds and a normalisation, with no allocation
/// beyond the two output vectors (see [`pixel_to_ray_into`] to reuse those too).
///
/// Errors: `uv` length odd, non-finite `uv`.
///
/// ```
/// use camera::{pixel_to_ray, Intrinsics, Pose};
/// let k = Intrinsics::from_focal(100.0, 200, 100)?;
/// let rays = pixel_to_ray(&k, &Pose::identity(), &[100.0, 50.0, 200.0, 50.0])?;
/// assert_eq!(rays.len(), 2);
/// assert_eq!(rays.direction(0), [0.0, 0.0, 1.0]); // the principal point looks along +z
/// let d = rays.direction(1); // (1, 0, 1) / sqrt(2)
/// assert!((d[0] - 0.5f32.sqrt()).abs() < 1e-6 && (d[2] - 0.5f32.sqrt()).abs() < 1e-6);
/// # Ok::<(), camera::Error>(())
/// ```
pub fn pixel_to_ray(k: &Intrinsics, c2w: &Pose, uv: &[f32]) -> Result<Rays> {
    let mut rays = Rays::new();
    pixel_to_ray_into(k, c2w, uv, &mut rays)?;
    Ok(rays)
}

/// As [`pixel_to_ray`], writing into `out` (resized to `n` rays, its allocation reused), for a
/// training loop that makes a batch of rays every step.
///
/// Errors: `uv` length odd, non-finite `uv` (then `out` is left unchanged).
pub fn pixel_to_ray_into(k: &Intrinsics, c2w: &Pose, uv: &[f32], out: &mut Rays) -> Result<()> {
    let n = rows("uv", uv.len(), 2)?;
    check_finite("uv", uv)?;
    out.reset(n);
    let kernel = RayKernel::new(k, c2w);
    for ((p, o), d) in uv
        .chunks_exact(2)
        .zip(out.origins.chunks_exact_mut(3))
        .zip(out.directions.chunks_exact_mut(3))
    {
        kernel.write(p[0], p[1], o, d);
    }
    Ok(())
}

/// Rays through the centres of integer pixels `pixels: [n, 2]` (column `u`, row `v`): the same
/// as [`pixel_to_ray`] at `(u + 0.5, v + 0.5)`.
///
/// Errors: `pixels` length odd, a pixel with `u >= width` or `v >= height`.
pub fn pixel_centers_to_rays(k: &Intrinsics, c2w: &Pose, pixels: &[u32]) -> Result<Rays> {
    let n = rows("pixels", pixels.len(), 2)?;
    let (w, h) = (k.width(), k.height());
    if let Some(p) = pixels.chunks_exact(2).find(|p| p[0] >= w || p[1] >= h) {
        return Err(Error::PixelOutOfBounds {
            u: p[0],
            v: p[1],
            width: w,
            height: h,
        });
    }
    let mut rays = Rays::new();
    rays.reset(n);
    let kernel = RayKernel::new(k, c2w);
    for ((p, o), d) in pixels
        .chunks_exact(2)
        .zip(rays.origins.chunks_exact_mut(3))
        .zip(rays.directions.chunks_exact_mut(3))
    {
        kernel.write(p[0] as f32 + 0.5, p[1] as f32 + 0.5, o, d);
    }
    Ok(rays)
}

/// The centres of all pixels of a `width x height` image, `[width * height, 2]`, in row-major
/// image order (row `v` outer, column `u` inner): `(u + 0.5, v + 0.5)`. Empty if either size is 0.
///
/// ```
/// assert_eq!(camera::pixel_centers(2, 1), vec![0.5, 0.5, 1.5, 0.5]);
/// ```
pub fn pixel_centers(width: u32, height: u32) -> Vec<f32> {
    let mut out = Vec::with_capacity(2 * width as usize * height as usize);
    for v in 0..height {
        for u in 0..width {
            out.push(u as f32 + 0.5);
            out.push(v as f32 + 0.5);
        }
    }
    out
}

/// The rays of every pixel of the image described by `k`, through the pixel centres, in the
/// order of [`pixel_centers`] (ray `v * width + u` belongs to pixel `(u, v)`): equal to
/// `pixel_to_ray(k, c2w, &pixel_centers(k.width(), k.height()))` without the intermediate array.
pub fn image_rays(k: &Intrinsics, c2w: &Pose) -> Rays {
    let (w, h) = (k.width() as usize, k.height() as usize);
    let mut rays = Rays::new();
    rays.reset(w * h);
    let kernel = RayKernel::new(k, c2w);
    for (v, (orow, drow)) in rays
        .origins
        .chunks_exact_mut(3 * w)
        .zip(rays.directions.chunks_exact_mut(3 * w))
        .enumerate()
    {
        let vc = v as f32 + 0.5;
        for (u, (o, d)) in orow
            .chunks_exact_mut(3)
            .zip(drow.chunks_exact_mut(3))
            .enumerate()
        {
            kernel.write(u as f32 + 0.5, vc, o, d);
        }
    }
    rays
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_shapes_are_refused() {
        let k = Intrinsics::from_focal(10.0, 4, 4).unwrap();
        let p = Pose::identity();
        assert_eq!(
            pixel_to_ray(&k, &p, &[1.0, 2.0, 3.0]),
            Err(Error::BadShape {
                name: "uv",
                len: 3,
                width: 2
            })
        );
        assert_eq!(
            pixel_to_ray(&k, &p, &[1.0, f32::INFINITY]),
            Err(Error::NonFinite {
                name: "uv",
                index: 1,
                value: f32::INFINITY
            })
        );
        assert_eq!(
            pixel_to_camera(&k, &[1.0, 2.0], &[1.0, 2.0]),
            Err(Error::LengthMismatch {
                name: "s",
                expected: 1,
                got: 2
            })
        );
        assert!(matches!(
            pixel_to_camera(&k, &[1.0, 2.0], &[-1.0]),
            Err(Error::InvalidDepth { index: 0, .. })
        ));
        assert!(matches!(
            pixel_to_camera(&k, &[f32::NAN, 2.0], &[1.0]),
            Err(Error::NonFinite { .. })
        ));
        assert_eq!(
            pixel_centers_to_rays(&k, &p, &[4, 0]),
            Err(Error::PixelOutOfBounds {
                u: 4,
                v: 0,
                width: 4,
                height: 4
            })
        );
        assert!(pixel_centers_to_rays(&k, &p, &[1]).is_err());
    }

    #[test]
    fn into_reuses_and_resizes() {
        let k = Intrinsics::from_focal(10.0, 4, 4).unwrap();
        let p = Pose::identity();
        let mut rays = pixel_to_ray(&k, &p, &[0.0; 8]).unwrap();
        pixel_to_ray_into(&k, &p, &[2.0, 2.0], &mut rays).unwrap();
        assert_eq!(rays.len(), 1);
        assert_eq!(rays.direction(0), [0.0, 0.0, 1.0]);
        assert_eq!(rays.point_at(0, 2.0), [0.0, 0.0, 2.0]);
        assert!(pixel_to_ray(&k, &p, &[]).unwrap().is_empty());
    }
}
