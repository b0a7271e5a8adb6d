//! Look-at and orbit poses.

use crate::error::{Error, Result};
use crate::pose::{vec3_f64, Pose};

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    a.map(|x| x * s)
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Sine of the angle below which `up` counts as parallel to the view direction.
const PARALLEL_SIN: f64 = 1e-6;

impl Pose {
    /// The OpenCV camera-to-world pose of a camera at `eye` looking at `target`, with image "up"
    /// (camera -y) as close to `up` as possible:
    /// `z = normalize(target - eye)`, `x = normalize(z x up)`, `y = z x x`, `R = [x y z]`
    /// (columns), `t = eye`.
    ///
    /// Errors: non-finite arguments, `eye == target`, `up` zero or parallel to the view
    /// direction (sine of the angle below 1e-6).
    ///
    /// ```
    /// use camera::Pose;
    /// let p = Pose::look_at([0.0, -4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])?;
    /// assert_eq!(p.forward(), [0.0, 1.0, 0.0]);
    /// assert_eq!(p.down(), [0.0, 0.0, -1.0]);
    /// assert!(Pose::look_at([0.0, 0.0, 4.0], [0.0; 3], [0.0, 0.0, 1.0]).is_err());
    /// # Ok::<(), camera::Error>(())
    /// ```
    pub fn look_at(eye: [f32; 3], target: [f32; 3], up: [f32; 3]) -> Result<Self> {
        let e = vec3_f64("eye", eye)?;
        let g = vec3_f64("target", target)?;
        let u = vec3_f64("up", up)?;
        let view = sub(g, e);
        let dist = norm(view);
        if dist == 0.0 || !dist.is_finite() {
            return Err(Error::EyeAtTarget { eye });
        }
        let z = scale(view, 1.0 / dist);
        let up_norm = norm(u);
        let xr = cross(z, u);
        let xn = norm(xr);
        if up_norm == 0.0 || !up_norm.is_finite() || xn <= PARALLEL_SIN * up_norm {
            return Err(Error::DegenerateUp {
                up,
                forward: z.map(|v| v as f32),
            });
        }
        let x = scale(xr, 1.0 / xn);
        let y = cross(z, x);
        let r = [
            [x[0] as f32, y[0] as f32, z[0] as f32],
            [x[1] as f32, y[1] as f32, z[1] as f32],
            [x[2] as f32, y[2] as f32, z[2] as f32],
        ];
        Pose::from_rotation_translation(r, eye)
    }

    /// `n` cameras on a circle around `target`, all looking at it ([`Pose::look_at`] with `up`):
    /// camera `i` sits at
    /// `target + radius (cos(el) (cos(a_i) e1 + sin(a_i) e2) + sin(el) u)` with
    /// `a_i = 2 pi i / n`, `u = normalize(up)` and `(e1, e2, u)` a right-handed orthonormal basis
    /// (`e1` is the world axis least aligned with `u`, made orthogonal to it; for `up = +z`,
    /// `e1 = +x` and `e2 = +y`). `elevation` (radians) is the angle above the plane through the
    /// target orthogonal to `up`.
    ///
    /// The lego test orbit is `Pose::orbit(4.0, 30f32.to_radians(), n, [0.0; 3], [0.0, 0.0, 1.0])`.
    ///
    /// Errors: `radius` not finite or `<= 0`, `elevation` not finite or not strictly within
    /// `(-pi/2, pi/2)`, `n == 0`, non-finite or zero `up`, non-finite `target`.
    pub fn orbit(
        radius: f32,
        elevation: f32,
        n: usize,
        target: [f32; 3],
        up: [f32; 3],
    ) -> Result<Vec<Self>> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(Error::InvalidRadius(radius));
        }
        if !(elevation.is_finite() && elevation.abs() < std::f32::consts::FRAC_PI_2) {
            return Err(Error::InvalidElevation(elevation));
        }
        if n == 0 {
            return Err(Error::ZeroPoses);
        }
        let g = vec3_f64("target", target)?;
        let u = vec3_f64("up", up)?;
        let un = norm(u);
        if un == 0.0 || !un.is_finite() {
            return Err(Error::DegenerateUp {
                up,
                forward: [0.0; 3],
            });
        }
        let u = scale(u, 1.0 / un);
        let mut axis = 0;
        for k in 1..3 {
            if u[k].abs() < u[axis].abs() {
                axis = k;
            }
        }
        let mut a = [0.0; 3];
        a[axis] = 1.0;
        let e1 = sub(a, scale(u, dot(a, u)));
        let e1 = scale(e1, 1.0 / norm(e1));
        let e2 = cross(u, e1);
        let (r, el) = (radius as f64, elevation as f64);
        (0..n)
            .map(|i| {
                let az = std::f64::consts::TAU * i as f64 / n as f64;
                let (c, s) = (el.cos() * az.cos(), el.cos() * az.sin());
                let mut eye = [0.0f32; 3];
                for k in 0..3 {
                    eye[k] = (g[k] + r * (c * e1[k] + s * e2[k] + el.sin() * u[k])) as f32;
                }
                Pose::look_at(eye, target, up)
            })
            .collect()
    }

    /// `n` poses on an orbit around the world origin (world +z up, [`Pose::orbit`]) at the mean
    /// distance from the origin and the mean elevation of `cameras` (elevation clamped to
    /// +-80 degrees so that the orbit is defined): a camera path like the data's cameras, for
    /// data that brings no test poses.
    ///
    /// ```
    /// use camera::Pose;
    /// let cams = Pose::orbit(3.0, 0.4, 7, [0.0; 3], [0.0, 0.0, 1.0])?;
    /// let path = Pose::orbit_like(&cams, 5)?;
    /// let [x, y, z] = path[0].origin();
    /// assert!(((x * x + y * y + z * z).sqrt() - 3.0).abs() < 1e-4);
    /// # Ok::<(), camera::Error>(())
    /// ```
    ///
    /// Errors: [`Error::NoCameras`] for no cameras, and those of [`Pose::orbit`] (`n == 0`, the
    /// cameras' mean distance 0).
    pub fn orbit_like(cameras: &[Pose], n: usize) -> Result<Vec<Self>> {
        let (radius, elevation) = Pose::mean_orbit(cameras)?;
        Pose::orbit(radius, elevation, n, [0.0; 3], [0.0, 0.0, 1.0])
    }

    /// The mean distance from the origin of `cameras` and their mean elevation above the xy
    /// plane (radians, clamped to +-80 degrees): the orbit [`Pose::orbit_like`] follows.
    ///
    /// Errors: [`Error::NoCameras`] for no cameras.
    pub fn mean_orbit(cameras: &[Pose]) -> Result<(f32, f32)> {
        if cameras.is_empty() {
            return Err(Error::NoCameras);
        }
        let (mut radius, mut elevation) = (0.0f64, 0.0f64);
        for p in cameras {
            let [x, y, z] = p.origin().map(f64::from);
            let r = (x * x + y * y + z * z).sqrt();
            radius += r;
            if r > 0.0 {
                elevation += (z / r).clamp(-1.0, 1.0).asin();
            }
        }
        let m = cameras.len() as f64;
        let limit = 80f64.to_radians();
        Ok((
            (radius / m) as f32,
            (elevation / m).clamp(-limit, limit) as f32,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_z_up_starts_on_x() {
        // el = 30 deg: eye_0 = 4 (cos 30, 0, sin 30) = (3.4641, 0, 2).
        let poses = Pose::orbit(4.0, 30f32.to_radians(), 4, [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
        assert_eq!(poses.len(), 4);
        let o = poses[0].origin();
        assert!((o[0] - 3.464_102).abs() < 1e-5 && o[1].abs() < 1e-6 && (o[2] - 2.0).abs() < 1e-6);
        // a = 90 deg: eye_1 = (0, 3.4641, 2).
        let o = poses[1].origin();
        assert!(o[0].abs() < 1e-5 && (o[1] - 3.464_102).abs() < 1e-5);
    }

    #[test]
    fn degenerate_arguments_are_refused() {
        assert!(matches!(
            Pose::look_at([1.0; 3], [1.0; 3], [0.0, 0.0, 1.0]),
            Err(Error::EyeAtTarget { .. })
        ));
        assert!(matches!(
            Pose::look_at([0.0; 3], [1.0, 0.0, 0.0], [0.0; 3]),
            Err(Error::DegenerateUp { .. })
        ));
        assert!(matches!(
            Pose::look_at([0.0; 3], [f32::NAN, 0.0, 0.0], [0.0, 0.0, 1.0]),
            Err(Error::NonFiniteVector { name: "target", .. })
        ));
        let z = [0.0, 0.0, 1.0];
        assert_eq!(
            Pose::orbit(0.0, 0.0, 1, [0.0; 3], z),
            Err(Error::InvalidRadius(0.0))
        );
        assert!(matches!(
            Pose::orbit(1.0, 1.6, 1, [0.0; 3], z),
            Err(Error::InvalidElevation(_))
        ));
        assert_eq!(Pose::orbit(1.0, 0.0, 0, [0.0; 3], z), Err(Error::ZeroPoses));
        assert!(Pose::orbit(1.0, 0.0, 3, [0.0; 3], [0.0; 3]).is_err());
    }

    #[test]
    fn orbit_like_matches_the_radius_and_elevation_of_an_orbit() {
        let cams = Pose::orbit(3.0, 0.4, 7, [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
        let orbit = Pose::orbit_like(&cams, 5).unwrap();
        assert_eq!(orbit.len(), 5);
        for p in &orbit {
            let [x, y, z] = p.origin();
            let r = (x * x + y * y + z * z).sqrt();
            assert!((r - 3.0).abs() < 1e-4, "radius {r}");
            assert!(((z / r).asin() - 0.4).abs() < 1e-4, "elevation");
        }
        assert!(Pose::orbit_like(&[], 3).is_err());
    }
}
