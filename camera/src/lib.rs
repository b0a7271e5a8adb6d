//! Pinhole camera maths for NeRF: intrinsics `K`, rigid camera-to-world poses, batched
//! pixel-to-ray conversion, and the scene's axis-aligned box ([`Aabb`]) that rays cross.
//!
//! # Conventions
//! - Camera frame: OpenCV, +x right, +y down, +z forward. Loaders of OpenGL/Blender poses
//!   (+y up, looking along -z) convert with [`Pose::opengl_to_opencv`]
//!   (`c2w_cv = c2w_gl * diag(1, -1, -1, 1)`).
//! - Pixel `(u, v)` = (column, row); continuous image coordinates span `[0, width] x [0, height]`
//!   and the integer pixel `(u, v)` has its centre at `(u + 0.5, v + 0.5)`
//!   ([`pixel_centers`], [`image_rays`], [`pixel_centers_to_rays`]).
//! - `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`; a camera-frame point projects to
//!   `(fx x / z + cx, fy y / z + cy)` and unprojects as `x_c = s K^-1 [u, v, 1]`
//!   ([`pixel_to_camera`]).
//! - A [`Pose`] is camera-to-world, `x_w = R x_c + t` ([`transform`]); its
//!   [`inverse`](Pose::inverse) is world-to-camera. Poses are checked to be rigid
//!   ([`RIGIDITY_TOLERANCE`]).
//! - Arrays are contiguous row-major `f32`: `uv: [n, 2]`, points `[n, 3]`, [`Rays`] hold
//!   `origins: [n, 3]` and unit `directions: [n, 3]`.
//! - Bad arguments (non-positive focal, non-rigid pose, mismatched lengths, non-finite values)
//!   are typed [`Error`]s, never panics.
//!
//! # Example
//! ```
//! use camera::{pixel_to_camera, pixel_to_ray, transform, Intrinsics, Pose};
//!
//! // 200x100 image, focal 100 px, principal point (100, 50).
//! let k = Intrinsics::from_focal(100.0, 200, 100)?;
//! // Camera at (0, -4, 1) looking at the origin, world +z up.
//! let c2w = Pose::look_at([0.0, -4.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])?;
//!
//! // Rays through two continuous image points (the principal point and one to its right).
//! let uv = [100.0, 50.0, 150.0, 50.0];
//! let rays = pixel_to_ray(&k, &c2w, &uv)?;
//! assert_eq!(rays.len(), 2);
//! assert_eq!(rays.origin(0), [0.0, -4.0, 1.0]);
//! assert_eq!(rays.direction(0), [0.0, 1.0, 0.0]); // straight at the target
//!
//! // The second ray passes through that pixel's point at depth 4.
//! let x_c = pixel_to_camera(&k, &uv[2..], &[4.0])?; // (2, 0, 4)
//! let x_w = transform(&c2w, &x_c)?; // (2, 0, 1)
//! let dist = (2.0f32 * 2.0 + 4.0 * 4.0).sqrt();
//! let p = rays.point_at(1, dist);
//! assert!((0..3).all(|i| (p[i] - x_w[i]).abs() < 1e-5));
//!
//! // A whole image: one ray per pixel centre, row-major.
//! let all = camera::image_rays(&k, &c2w);
//! assert_eq!(all.len(), 200 * 100);
//! # Ok::<(), camera::Error>(())
//! ```
#![deny(missing_docs)]

mod aabb;
mod distortion;
mod error;
mod intrinsics;
mod look_at;
mod path;
mod pose;
mod quaternion;
mod ray;

pub use aabb::{Aabb, RayBoxHit};
pub use distortion::{
    image_rays_distorted, pixel_to_ray_distorted, Distortion, UNDISTORT_MAX_ITERATIONS,
};
pub use error::{Error, Result};
pub use intrinsics::Intrinsics;
pub use path::smooth_path;
pub use pose::{transform, Pose, RIGIDITY_TOLERANCE};
pub use quaternion::{quaternion_from_rotation, rotation_from_quaternion, slerp};
pub use ray::{
    image_rays, pixel_centers, pixel_centers_to_rays, pixel_to_camera, pixel_to_ray,
    pixel_to_ray_into, Rays,
};
