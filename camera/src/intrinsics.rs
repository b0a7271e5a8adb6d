//! Pinhole intrinsics `K`.

use crate::error::{Error, Result};

/// Pinhole camera intrinsics: focal lengths and principal point in pixels, and the image size.
///
/// `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` maps a camera-frame point `(x, y, z)` (OpenCV:
/// +x right, +y down, +z forward) to continuous image coordinates
/// `(u, v) = (fx x / z + cx, fy y / z + cy)`, where `u` runs along columns and `v` along rows,
/// the image spans `[0, width] x [0, height]` and the integer pixel `(u, v)` has its centre at
/// `(u + 0.5, v + 0.5)`.
///
/// The fields are private so that every value is valid: `fx, fy > 0`, all finite, and the size at
/// least 1x1.
///
/// ```
/// use camera::Intrinsics;
/// let k = Intrinsics::from_focal(100.0, 200, 100)?;
/// assert_eq!(k.matrix(), [[100.0, 0.0, 100.0], [0.0, 100.0, 50.0], [0.0, 0.0, 1.0]]);
/// assert_eq!(k.project([1.0, -0.5, 2.0])?, [150.0, 25.0]);
/// # Ok::<(), camera::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    width: u32,
    height: u32,
}

impl Intrinsics {
    /// Intrinsics from `fx, fy, cx, cy` (pixels) and the image size.
    ///
    /// Errors: `fx` or `fy` not finite or `<= 0`, `cx` or `cy` not finite, zero width or height.
    pub fn new(fx: f32, fy: f32, cx: f32, cy: f32, width: u32, height: u32) -> Result<Self> {
        for (name, value) in [("fx", fx), ("fy", fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::InvalidFocal { name, value });
            }
        }
        for (name, value) in [("cx", cx), ("cy", cy)] {
            if !value.is_finite() {
                return Err(Error::InvalidPrincipalPoint { name, value });
            }
        }
        if width == 0 || height == 0 {
            return Err(Error::InvalidImageSize { width, height });
        }
        Ok(Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        })
    }

    /// Square pixels of focal `f` with the principal point at the image centre, as the course:
    /// `fx = fy = f`, `cx = width / 2`, `cy = height / 2`.
    pub fn from_focal(f: f32, width: u32, height: u32) -> Result<Self> {
        if !(f.is_finite() && f > 0.0) {
            return Err(Error::InvalidFocal {
                name: "f",
                value: f,
            });
        }
        Self::new(f, f, width as f32 / 2.0, height as f32 / 2.0, width, height)
    }

    /// Intrinsics from the horizontal field of view (Blender's `camera_angle_x`, radians):
    /// `f = 0.5 width / tan(0.5 fov_x)`, square pixels, principal point at the image centre.
    ///
    /// Errors: `fov_x` not finite or outside `(0, pi)`, zero size.
    pub fn from_fov_x(fov_x: f32, width: u32, height: u32) -> Result<Self> {
        if !(fov_x.is_finite() && fov_x > 0.0 && fov_x < std::f32::consts::PI) {
            return Err(Error::InvalidFov(fov_x));
        }
        if width == 0 || height == 0 {
            return Err(Error::InvalidImageSize { width, height });
        }
        let f = (0.5 * width as f64 / (0.5 * fov_x as f64).tan()) as f32;
        Self::from_focal(f, width, height)
    }

    /// Focal length along u (pixels).
    pub fn fx(&self) -> f32 {
        self.fx
    }

    /// Focal length along v (pixels).
    pub fn fy(&self) -> f32 {
        self.fy
    }

    /// Principal point u coordinate (pixels).
    pub fn cx(&self) -> f32 {
        self.cx
    }

    /// Principal point v coordinate (pixels).
    pub fn cy(&self) -> f32 {
        self.cy
    }

    /// Image width in pixels (number of columns).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels (number of rows).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Number of pixels, `width * height`.
    pub fn num_pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Horizontal field of view in radians, `2 atan(0.5 width / fx)`.
    pub fn fov_x(&self) -> f32 {
        (2.0 * (0.5 * self.width as f64 / self.fx as f64).atan()) as f32
    }

    /// The matrix `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, row-major.
    pub fn matrix(&self) -> [[f32; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }

    /// The inverse `K^-1 = [[1/fx, 0, -cx/fx], [0, 1/fy, -cy/fy], [0, 0, 1]]`, row-major.
    pub fn inverse_matrix(&self) -> [[f32; 3]; 3] {
        [
            [1.0 / self.fx, 0.0, -self.cx / self.fx],
            [0.0, 1.0 / self.fy, -self.cy / self.fy],
            [0.0, 0.0, 1.0],
        ]
    }

    /// Projects a camera-frame point: `(u, v) = (fx x / z + cx, fy y / z + cy)`.
    ///
    /// Errors: a non-finite point ([`Error::NonFiniteVector`]) or `z <= 0`
    /// ([`Error::BehindCamera`]).
    pub fn project(&self, p_cam: [f32; 3]) -> Result<[f32; 2]> {
        crate::error::check_vec3("p_cam", p_cam)?;
        let z = p_cam[2];
        if z <= 0.0 {
            return Err(Error::BehindCamera { index: 0, z });
        }
        Ok([
            self.fx * (p_cam[0] / z) + self.cx,
            self.fy * (p_cam[1] / z) + self.cy,
        ])
    }

    /// Projects camera-frame points `p_cam: [n, 3]` to image coordinates `[n, 2]` (see
    /// [`Intrinsics::project`]).
    ///
    /// Errors: length not a multiple of 3, non-finite entries, any `z <= 0`.
    pub fn project_points(&self, p_cam: &[f32]) -> Result<Vec<f32>> {
        let n = crate::error::rows("p_cam", p_cam.len(), 3)?;
        crate::error::check_finite("p_cam", p_cam)?;
        let mut uv = Vec::with_capacity(2 * n);
        for (index, p) in p_cam.chunks_exact(3).enumerate() {
            let z = p[2];
            if z <= 0.0 {
                return Err(Error::BehindCamera { index, z });
            }
            uv.push(self.fx * (p[0] / z) + self.cx);
            uv.push(self.fy * (p[1] / z) + self.cy);
        }
        Ok(uv)
    }

    /// Intrinsics of the image resized by `factor` (0.5 for a half-size image): `fx, fy, cx, cy`
    /// are multiplied by `factor` (continuous coordinates scale linearly because the image spans
    /// `[0, width]`), and the size becomes `round(width * factor) x round(height * factor)`.
    ///
    /// Errors: `factor` not finite or `<= 0` or overflowing u32, or a size rounding to 0.
    pub fn scaled(&self, factor: f32) -> Result<Self> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(Error::InvalidScale(factor));
        }
        let size = |n: u32| -> Result<u32> {
            let s = (n as f64 * factor as f64).round();
            if s > u32::MAX as f64 {
                return Err(Error::InvalidScale(factor));
            }
            Ok(s as u32)
        };
        Self::new(
            self.fx * factor,
            self.fy * factor,
            self.cx * factor,
            self.cy * factor,
            size(self.width)?,
            size(self.height)?,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_fov_x_matches_blender_lego() {
        // lego: camera_angle_x = 0.6911112070083618, w = 800 -> focal 1111.1110311937682.
        let k = Intrinsics::from_fov_x(0.691_111_2, 800, 800).unwrap();
        assert!((k.fx() - 1111.111).abs() < 1e-2, "{}", k.fx());
        assert_eq!((k.cx(), k.cy()), (400.0, 400.0));
        assert!((k.fov_x() - 0.691_111_2).abs() < 1e-6);
    }

    #[test]
    fn bad_values_are_refused() {
        assert!(matches!(
            Intrinsics::from_focal(-1.0, 10, 10),
            Err(Error::InvalidFocal { value, .. }) if value == -1.0
        ));
        assert!(Intrinsics::from_focal(f32::NAN, 10, 10).is_err());
        assert!(Intrinsics::from_focal(0.0, 10, 10).is_err());
        assert!(matches!(
            Intrinsics::new(1.0, 1.0, f32::INFINITY, 0.0, 10, 10),
            Err(Error::InvalidPrincipalPoint { name: "cx", .. })
        ));
        assert!(matches!(
            Intrinsics::from_focal(1.0, 0, 10),
            Err(Error::InvalidImageSize {
                width: 0,
                height: 10
            })
        ));
        assert!(Intrinsics::from_fov_x(0.0, 10, 10).is_err());
        assert!(Intrinsics::from_fov_x(std::f32::consts::PI, 10, 10).is_err());
        let k = Intrinsics::from_focal(1.0, 10, 10).unwrap();
        assert!(k.scaled(0.0).is_err());
        assert!(k.scaled(0.01).is_err()); // 10 * 0.01 rounds to 0 pixels
        assert!(k.scaled(f32::MAX).is_err());
        assert!(matches!(
            k.project([0.0, 0.0, 0.0]),
            Err(Error::BehindCamera { .. })
        ));
        assert_eq!(
            Error::InvalidFocal {
                name: "f",
                value: -1.0
            }
            .to_string(),
            "focal length f must be finite and > 0, got -1"
        );
    }

    #[test]
    fn scaled_halves_lego() {
        // 800x800, f = 1111.11, cx = 400 -> 400x400, f = 555.555, cx = 200.
        let k = Intrinsics::from_focal(1111.11, 800, 800).unwrap();
        let h = k.scaled(0.5).unwrap();
        assert_eq!((h.width(), h.height()), (400, 400));
        assert_eq!((h.fx(), h.cx(), h.cy()), (555.555, 200.0, 200.0));
    }

    #[test]
    fn inverse_matrix_inverts() {
        let k = Intrinsics::new(120.0, 80.0, 31.0, 17.5, 64, 48).unwrap();
        let (a, b) = (k.matrix(), k.inverse_matrix());
        for i in 0..3 {
            for j in 0..3 {
                let p: f32 = (0..3).map(|l| a[i][l] * b[l][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((p - want).abs() < 1e-6);
            }
        }
    }
}
