//! The built-in procedural scene: a few analytic solids ray-traced with Lambertian shading,
//! photographed from cameras on a hemisphere around the origin, with exact depth maps.
//!
//! The scene ([`AnalyticScene::builtin`], world +z up, everything inside `[-1, 1]^3`):
//!
//! | object | shape | albedo (RGB) |
//! | --- | --- | --- |
//! | `ground` | z-axis cylinder (a disk slab), centre `(0, 0, -0.55)`, radius 1, half height 0.05 (top at z = -0.5) | `(0.70, 0.70, 0.65)` |
//! | `red sphere` | sphere, centre `(0.35, -0.25, -0.1)`, radius 0.4 | `(0.85, 0.20, 0.15)` |
//! | `blue sphere` | sphere, centre `(0.3, 0.5, -0.28)`, radius 0.22 | `(0.15, 0.35, 0.85)` |
//! | `green box` | box, centre `(-0.45, 0, -0.15)`, half extents `(0.22, 0.3, 0.35)`, turned 30 degrees about +z | `(0.20, 0.70, 0.25)` |
//! | `yellow sphere` | sphere on the box, centre `(-0.45, 0, 0.4)`, radius 0.2 | `(0.90, 0.80, 0.20)` |
//!
//! Shading is view-independent (radiance depends on the surface point only):
//! `c = albedo * (ambient + (1 - ambient) * max(0, n . l))` with ambient 0.3 and the unit
//! direction towards a white directional light `l = normalize(-0.3, -0.5, 0.8)`; no shadows,
//! no texture. Colours therefore lie in `[0, 1]`. Rays that hit nothing are black and fully
//! transparent (the dataset's background is [`Background::Black`]).
//!
//! A pixel's colour is the mean radiance of `s x s` rays through the sub-pixel points
//! `(u + (i + 0.5) / s, v + (j + 0.5) / s)` (area averaging, like a photograph's edges); its
//! depth is the exact distance `t` to the first hit of the pixel-centre ray
//! `o + t d` of [`camera::image_rays`] (`|d| = 1`, so `t = |hit - o|`), `f32::INFINITY` when that
//! ray hits nothing; its coverage is the fraction of the `s x s` rays that hit something (the
//! photograph's alpha).

use std::f64::consts::PI;
use std::path::PathBuf;

use camera::{image_rays, pixel_to_ray_into, Intrinsics, Pose, Rays};
use rayon::prelude::*;

use crate::background::Background;
use crate::dataset::{Dataset, Split};
use crate::error::{Error, Result};

/// Distance of every camera of the procedural scene from the origin (scene units).
pub const PROCEDURAL_RADIUS: f32 = 4.0;
/// Near bound of the procedural scene's rays: `radius - 2`, like the course lego.
pub const PROCEDURAL_NEAR: f32 = 2.0;
/// Far bound of the procedural scene's rays: `radius + 2`, like the course lego.
pub const PROCEDURAL_FAR: f32 = 6.0;
/// Lowest elevation of the train and val cameras, degrees above the z = 0 plane.
pub const PROCEDURAL_MIN_ELEVATION_DEG: f32 = 10.0;
/// Highest elevation of the train and val cameras, degrees.
pub const PROCEDURAL_MAX_ELEVATION_DEG: f32 = 70.0;
/// Elevation of the test orbit, degrees (as the course lego's).
pub const PROCEDURAL_TEST_ELEVATION_DEG: f32 = 30.0;
/// Largest accepted supersampling factor (`s x s` rays per pixel).
pub const MAX_SUPERSAMPLE: u32 = 16;

/// The pseudo path that the procedural scene's errors name.
const SOURCE: &str = "<procedural scene>";

/// Smallest ray distance that counts as a hit (rejects self-intersections at `t = 0`).
const T_MIN: f64 = 1e-6;

/// An analytic solid. Cameras are assumed to be outside every solid: a ray reports the point
/// where it enters a solid, never where it leaves one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// The ball `|x - center| <= radius`.
    Sphere {
        /// Centre (world).
        center: [f32; 3],
        /// Radius (> 0).
        radius: f32,
    },
    /// A box `|R_z(-yaw) (x - center)|_i <= half_extents_i`: axis-aligned, then turned by `yaw`
    /// radians about the world +z axis through its centre.
    Cuboid {
        /// Centre (world).
        center: [f32; 3],
        /// Half side lengths along the box's own x, y, z axes (each > 0).
        half_extents: [f32; 3],
        /// Rotation about +z, radians (counter-clockwise seen from +z).
        yaw: f32,
    },
    /// A solid cylinder with its axis along world +z:
    /// `(x - cx)^2 + (y - cy)^2 <= radius^2` and `|z - cz| <= half_height`.
    Cylinder {
        /// Centre (world), half-way up the axis.
        center: [f32; 3],
        /// Radius (> 0).
        radius: f32,
        /// Half the height (> 0).
        half_height: f32,
    },
}

impl Shape {
    /// The smallest axis-aligned box `(min, max)` holding the solid.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let (c, h) = match *self {
            Shape::Sphere { center, radius } => (center, [radius; 3]),
            Shape::Cuboid {
                center,
                half_extents: e,
                yaw,
            } => {
                // A turned rectangle's x extent is |cos| ex + |sin| ey, its y extent
                // |sin| ex + |cos| ey.
                let (s, co) = (yaw.sin().abs(), yaw.cos().abs());
                (center, [co * e[0] + s * e[1], s * e[0] + co * e[1], e[2]])
            }
            Shape::Cylinder {
                center,
                radius,
                half_height,
            } => (center, [radius, radius, half_height]),
        };
        (
            std::array::from_fn(|i| c[i] - h[i]),
            std::array::from_fn(|i| c[i] + h[i]),
        )
    }
}

impl Shape {
    /// The signed distance from `p` to the solid's surface: negative inside, exact everywhere
    /// (box and cylinder by their per-axis excess: the outside part's length plus the inside
    /// part's largest excess). Computed in f64.
    pub fn signed_distance(&self, p: [f32; 3]) -> f64 {
        let p = p.map(f64::from);
        // The distance of a box of half sides `h` centred at the origin from `q`.
        let boxed = |q: &[f64], h: &[f64]| {
            let e: Vec<f64> = q.iter().zip(h).map(|(q, h)| q.abs() - h).collect();
            let out = e.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
            out + e.iter().copied().fold(f64::NEG_INFINITY, f64::max).min(0.0)
        };
        match *self {
            Shape::Sphere { center, radius } => {
                let d: f64 = (0..3).map(|i| (p[i] - center[i] as f64).powi(2)).sum();
                d.sqrt() - radius as f64
            }
            Shape::Cuboid {
                center,
                half_extents,
                yaw,
            } => {
                let q: [f64; 3] = std::array::from_fn(|i| p[i] - center[i] as f64);
                let (s, c) = (yaw as f64).sin_cos();
                // Into the box's own axes: R_z(-yaw) q.
                let local = [c * q[0] + s * q[1], -s * q[0] + c * q[1], q[2]];
                boxed(&local, &half_extents.map(f64::from))
            }
            Shape::Cylinder {
                center,
                radius,
                half_height,
            } => {
                let r =
                    ((p[0] - center[0] as f64).powi(2) + (p[1] - center[1] as f64).powi(2)).sqrt();
                boxed(
                    &[r, p[2] - center[2] as f64],
                    &[radius as f64, half_height as f64],
                )
            }
        }
    }
}

/// One object of the scene: a named solid with a uniform diffuse colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Object {
    /// A short name for documentation (`"red sphere"`).
    pub name: &'static str,
    /// Its geometry.
    pub shape: Shape,
    /// Diffuse reflectance, RGB in `[0, 1]`.
    pub albedo: [f32; 3],
}

/// A white directional light plus ambient light:
/// `c = albedo * (ambient + (1 - ambient) * max(0, n . direction))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Unit vector from the surface towards the light (world).
    pub direction: [f32; 3],
    /// Fraction of the albedo seen by surfaces facing away from the light, in `[0, 1]`.
    pub ambient: f32,
}

/// The first surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray: the hit point is `o + t d` (`t = |hit - o|` for unit `d`).
    pub t: f32,
    /// Index of the object hit in [`AnalyticScene::objects`].
    pub object: usize,
    /// Unit outward surface normal at the hit point (world).
    pub normal: [f32; 3],
}

/// Ray-traced images of one or more views, all of the same intrinsics.
#[derive(Debug, Clone, PartialEq)]
pub struct Renders {
    /// Pixel colours `[n, height, width, 3]`, the mean radiance of each pixel's `s x s` rays
    /// (black where they miss).
    pub rgb: Vec<f32>,
    /// Exact depth `[n, height, width]`: distance to the first hit of the pixel-centre ray,
    /// `f32::INFINITY` where it hits nothing.
    pub depth: Vec<f32>,
    /// Coverage (alpha) `[n, height, width]`: fraction of the `s x s` rays that hit an object.
    pub coverage: Vec<f32>,
}

/// The built-in scene's geometry, colours and light (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct AnalyticScene {
    objects: Vec<Object>,
    light: Light,
}

impl Default for AnalyticScene {
    fn default() -> Self {
        Self::builtin()
    }
}

impl AnalyticScene {
    /// The built-in layout: a ground disk, three spheres and a turned box, lit from above.
    pub fn builtin() -> Self {
        let l = [-0.3f32, -0.5, 0.8];
        let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        Self {
            objects: vec![
                Object {
                    name: "ground",
                    shape: Shape::Cylinder {
                        center: [0.0, 0.0, -0.55],
                        radius: 1.0,
                        half_height: 0.05,
                    },
                    albedo: [0.70, 0.70, 0.65],
                },
                Object {
                    name: "red sphere",
                    shape: Shape::Sphere {
                        center: [0.35, -0.25, -0.1],
                        radius: 0.4,
                    },
                    albedo: [0.85, 0.20, 0.15],
                },
                Object {
                    name: "blue sphere",
                    shape: Shape::Sphere {
                        center: [0.3, 0.5, -0.28],
                        radius: 0.22,
                    },
                    albedo: [0.15, 0.35, 0.85],
                },
                Object {
                    name: "green box",
                    shape: Shape::Cuboid {
                        center: [-0.45, 0.0, -0.15],
                        half_extents: [0.22, 0.3, 0.35],
                        yaw: 30f32.to_radians(),
                    },
                    albedo: [0.20, 0.70, 0.25],
                },
                Object {
                    name: "yellow sphere",
                    shape: Shape::Sphere {
                        center: [-0.45, 0.0, 0.4],
                        radius: 0.2,
                    },
                    albedo: [0.90, 0.80, 0.20],
                },
            ],
            light: Light {
                direction: l.map(|x| x / n),
                ambient: 0.3,
            },
        }
    }

    /// The smallest axis-aligned box `(min, max)` holding every object (world units).
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for obj in &self.objects {
            let (a, b) = obj.shape.bounds();
            for i in 0..3 {
                lo[i] = lo[i].min(a[i]);
                hi[i] = hi[i].max(b[i]);
            }
        }
        (lo, hi)
    }

    /// The signed distance from `p` to the surface of the union of the objects (negative
    /// inside one): the smallest of the objects' signed distances, exact outside every object
    /// and at most the true depth inside.
    pub fn signed_distance(&self, p: [f32; 3]) -> f64 {
        self.objects
            .iter()
            .map(|o| o.shape.signed_distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// The objects, in the order [`Hit::object`] indexes them.
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// The light.
    pub fn light(&self) -> &Light {
        &self.light
    }

    /// The first object that the ray `o + t d` (`t > 0`) enters, or `None`. `d` need not be
    /// unit; `t` is measured in units of `|d|`. Computed in f64.
    pub fn intersect(&self, origin: [f32; 3], direction: [f32; 3]) -> Option<Hit> {
        let o = origin.map(f64::from);
        let d = direction.map(f64::from);
        let mut best: Option<(f64, usize, [f64; 3])> = None;
        for (i, obj) in self.objects.iter().enumerate() {
            if let Some((t, n)) = enter(&obj.shape, o, d) {
                if best.is_none_or(|b| t < b.0) {
                    best = Some((t, i, n));
                }
            }
        }
        best.map(|(t, object, n)| Hit {
            t: t as f32,
            object,
            normal: n.map(|x| x as f32),
        })
    }

    /// The (view-independent) radiance leaving a hit:
    /// `albedo * (ambient + (1 - ambient) * max(0, n . l))`, RGB in `[0, 1]`.
    pub fn shade(&self, hit: &Hit) -> [f32; 3] {
        let n = hit.normal;
        let l = self.light.direction;
        let cos = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
        let k = self.light.ambient + (1.0 - self.light.ambient) * cos;
        self.objects[hit.object]
            .albedo
            .map(|a| (a * k).clamp(0.0, 1.0))
    }

    /// The radiance seen along a ray: [`Self::shade`] of its first hit, black when it misses.
    pub fn radiance(&self, origin: [f32; 3], direction: [f32; 3]) -> [f32; 3] {
        self.intersect(origin, direction)
            .map_or([0.0; 3], |h| self.shade(&h))
    }

    /// Ray-traces one view: colour with `supersample x supersample` rays per pixel, exact depth
    /// and coverage of the pixel-centre rays (see [`Renders`]; `n = 1`). Rows run in parallel.
    ///
    /// Errors: `supersample` not in `1..=MAX_SUPERSAMPLE`.
    pub fn render(&self, k: &Intrinsics, pose: &Pose, supersample: u32) -> Result<Renders> {
        self.render_views(k, std::slice::from_ref(pose), supersample)
    }

    /// Ray-traces several views of the same intrinsics into `[n, h, w, ...]` buffers (see
    /// [`Self::render`]). Views and rows run in parallel; the result does not depend on the
    /// thread count.
    ///
    /// Errors: `supersample` not in `1..=MAX_SUPERSAMPLE`.
    pub fn render_views(
        &self,
        k: &Intrinsics,
        poses: &[Pose],
        supersample: u32,
    ) -> Result<Renders> {
        check_supersample(k, supersample)?;
        let np = k.num_pixels();
        let mut out = Renders {
            rgb: vec![0.0; poses.len() * np * 3],
            depth: vec![0.0; poses.len() * np],
            coverage: vec![0.0; poses.len() * np],
        };
        out.rgb
            .par_chunks_mut(np * 3)
            .zip(out.depth.par_chunks_mut(np))
            .zip(out.coverage.par_chunks_mut(np))
            .zip(poses.par_iter())
            .for_each(|(((rgb, depth), coverage), pose)| {
                self.render_into(k, pose, supersample, rgb, depth, coverage)
            });
        Ok(out)
    }

    /// One view into `rgb: [h, w, 3]`, `depth: [h, w]`, `coverage: [h, w]`; `s` validated.
    fn render_into(
        &self,
        k: &Intrinsics,
        pose: &Pose,
        s: u32,
        rgb: &mut [f32],
        depth: &mut [f32],
        coverage: &mut [f32],
    ) {
        let w = k.width() as usize;
        let centres = image_rays(k, pose);
        let inv = 1.0 / (s * s) as f32;
        rgb.par_chunks_mut(3 * w)
            .zip(depth.par_chunks_mut(w))
            .zip(coverage.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, ((rgb_row, depth_row), cov_row))| {
                // Sub-pixel points of this row: pixel u's s x s rays are contiguous.
                let mut uv = Vec::with_capacity(2 * w * (s * s) as usize);
                for u in 0..w {
                    for j in 0..s {
                        for i in 0..s {
                            uv.push(u as f32 + (i as f32 + 0.5) / s as f32);
                            uv.push(v as f32 + (j as f32 + 0.5) / s as f32);
                        }
                    }
                }
                let mut rays = Rays::new();
                pixel_to_ray_into(k, pose, &uv, &mut rays)
                    .expect("sub-pixel coordinates of a valid image are finite");
                let per_pixel = (s * s) as usize;
                for u in 0..w {
                    let mut sum = [0.0f32; 3];
                    let mut hits = 0u32;
                    for r in u * per_pixel..(u + 1) * per_pixel {
                        if let Some(h) = self.intersect(rays.origin(r), rays.direction(r)) {
                            let c = self.shade(&h);
                            for ch in 0..3 {
                                sum[ch] += c[ch];
                            }
                            hits += 1;
                        }
                    }
                    for ch in 0..3 {
                        rgb_row[3 * u + ch] = (sum[ch] * inv).min(1.0);
                    }
                    cov_row[u] = hits as f32 * inv;
                    let ray = v * w + u;
                    depth_row[u] = self
                        .intersect(centres.origin(ray), centres.direction(ray))
                        .map_or(f32::INFINITY, |h| h.t);
                }
            });
    }
}

fn check_supersample(k: &Intrinsics, supersample: u32) -> Result<()> {
    if (1..=MAX_SUPERSAMPLE).contains(&supersample) {
        return Ok(());
    }
    Err(Error::ImageSize {
        path: PathBuf::from(SOURCE),
        width: k.width(),
        height: k.height(),
        reason: format!(
            "supersampling factor must be in 1..={MAX_SUPERSAMPLE} rays per side, got {supersample}"
        ),
    })
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Where the ray `o + t d` enters `shape` (`t > T_MIN`) and the outward normal there.
fn enter(shape: &Shape, o: [f64; 3], d: [f64; 3]) -> Option<(f64, [f64; 3])> {
    match *shape {
        Shape::Sphere { center, radius } => {
            let c = center.map(f64::from);
            let r = f64::from(radius);
            // |o + t d - c|^2 = r^2: a t^2 + 2 b t + q = 0 with a = d.d, b = d.(o - c).
            let oc = sub(o, c);
            let a = dot(d, d);
            let b = dot(d, oc);
            let q = dot(oc, oc) - r * r;
            let disc = b * b - a * q;
            if a == 0.0 || disc < 0.0 {
                return None;
            }
            // The smaller root, in the cancellation-free form when b < 0 (ray heading in).
            let sq = disc.sqrt();
            let t = if b < 0.0 {
                q / (-b + sq)
            } else {
                (-b - sq) / a
            };
            if t <= T_MIN {
                return None;
            }
            let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
            Some((t, sub(p, c).map(|x| x / r)))
        }
        Shape::Cuboid {
            center,
            half_extents,
            yaw,
        } => {
            let c = center.map(f64::from);
            let h = half_extents.map(f64::from);
            let (sy, cy) = f64::from(yaw).sin_cos();
            // Into the box frame: x_l = R_z(-yaw) (x - c).
            let to_local = |v: [f64; 3]| [cy * v[0] + sy * v[1], -sy * v[0] + cy * v[1], v[2]];
            let ol = to_local(sub(o, c));
            let dl = to_local(d);
            let (t0, axis, sign) = slabs(ol, dl, h)?;
            let mut nl = [0.0; 3];
            nl[axis] = sign;
            let n = [cy * nl[0] - sy * nl[1], sy * nl[0] + cy * nl[1], nl[2]];
            Some((t0, n))
        }
        Shape::Cylinder {
            center,
            radius,
            half_height,
        } => {
            let c = center.map(f64::from);
            let (r, hh) = (f64::from(radius), f64::from(half_height));
            let oc = sub(o, c);
            // Side: (ox + t dx)^2 + (oy + t dy)^2 = r^2.
            let a = d[0] * d[0] + d[1] * d[1];
            let b = d[0] * oc[0] + d[1] * oc[1];
            let q = oc[0] * oc[0] + oc[1] * oc[1] - r * r;
            let (side_in, side_out) = if a == 0.0 {
                if q > 0.0 {
                    return None;
                }
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                let disc = b * b - a * q;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                ((-b - sq) / a, (-b + sq) / a)
            };
            // Caps: |oz + t dz| <= hh.
            let (cap_in, cap_out, cap_sign) = if d[2] == 0.0 {
                if oc[2].abs() > hh {
                    return None;
                }
                (f64::NEG_INFINITY, f64::INFINITY, 0.0)
            } else {
                let t1 = (-hh - oc[2]) / d[2];
                let t2 = (hh - oc[2]) / d[2];
                if t1 < t2 {
                    (t1, t2, -1.0)
                } else {
                    (t2, t1, 1.0)
                }
            };
            let t_in = side_in.max(cap_in);
            let t_out = side_out.min(cap_out);
            if !(t_in <= t_out && t_in > T_MIN) {
                return None;
            }
            let n = if cap_in >= side_in {
                [0.0, 0.0, cap_sign]
            } else {
                let p = [oc[0] + t_in * d[0], oc[1] + t_in * d[1]];
                [p[0] / r, p[1] / r, 0.0]
            };
            Some((t_in, n))
        }
    }
}

/// Slab test of the ray `o + t d` against the box `|x_i| <= h_i`: the entry distance, the axis
/// of the entering face and the sign of its outward normal.
fn slabs(o: [f64; 3], d: [f64; 3], h: [f64; 3]) -> Option<(f64, usize, f64)> {
    let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut axis, mut sign) = (0, 0.0);
    for i in 0..3 {
        if d[i] == 0.0 {
            if o[i].abs() > h[i] {
                return None;
            }
            continue;
        }
        let t1 = (-h[i] - o[i]) / d[i];
        let t2 = (h[i] - o[i]) / d[i];
        let (near, far, s) = if t1 < t2 {
            (t1, t2, -1.0)
        } else {
            (t2, t1, 1.0)
        };
        if near > t_in {
            t_in = near;
            axis = i;
            sign = s;
        }
        t_out = t_out.min(far);
    }
    (t_in <= t_out && t_in > T_MIN).then_some((t_in, axis, sign))
}

/// Settings of [`procedural_scene`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProceduralOptions {
    /// Image width in pixels (default 64).
    pub width: u32,
    /// Image height in pixels (default 64).
    pub height: u32,
    /// Horizontal field of view, radians (default 40 degrees: focal 87.9 px at width 64).
    pub fov_x: f32,
    /// Number of training views (default 100, at least 1).
    pub train_views: usize,
    /// Number of validation views (default 10; 0 gives `val: None`).
    pub val_views: usize,
    /// Number of poses of the test orbit (default 40; may be 0).
    pub test_views: usize,
    /// Rays per pixel side for anti-aliasing: `s x s` rays per pixel (default 3).
    pub supersample: u32,
}

impl Default for ProceduralOptions {
    fn default() -> Self {
        Self {
            width: 64,
            height: 64,
            fov_x: 40f32.to_radians(),
            train_views: 100,
            val_views: 10,
            test_views: 40,
            supersample: 3,
        }
    }
}

/// The built-in scene as a [`Dataset`] plus what a loaded dataset cannot have: exact depth and
/// coverage per pixel, and the scene description.
#[derive(Debug, Clone, PartialEq)]
pub struct ProceduralScene {
    /// Train and val views, the test orbit, `near = 2`, `far = 6`, black background.
    pub dataset: Dataset,
    /// Exact depth of the train views, `[n_train, h, w]` (`f32::INFINITY` where the
    /// pixel-centre ray misses).
    pub train_depth: Vec<f32>,
    /// Exact depth of the val views, `[n_val, h, w]` (empty when there are none).
    pub val_depth: Vec<f32>,
    /// Coverage (alpha) of the train views, `[n_train, h, w]` (the splits keep `1 - coverage`
    /// as their [`Split::transparency`]).
    pub train_coverage: Vec<f32>,
    /// Coverage (alpha) of the val views, `[n_val, h, w]`.
    pub val_coverage: Vec<f32>,
    /// The shapes and light that were rendered.
    pub scene: AnalyticScene,
    /// The options used.
    pub options: ProceduralOptions,
}

impl ProceduralScene {
    /// Ray-traces the scene from `pose` with the dataset's intrinsics and supersampling (for the
    /// test orbit or any novel view), e.g. to compare a NeRF's depth with the exact one.
    pub fn render(&self, pose: &Pose) -> Result<Renders> {
        self.scene.render(
            self.dataset.train.intrinsics(),
            pose,
            self.options.supersample,
        )
    }
}

/// Positions on a golden-angle (Fibonacci) spiral over the band of elevations
/// `[min, max]` of the sphere of radius `r`: point `i` of `n` has
/// `sin(el_i) = sin(min) + (sin(max) - sin(min)) (i + 0.5) / n` (equal areas per point) and
/// azimuth `a_i = i * pi (3 - sqrt 5)`.
fn spiral(n: usize, r: f64, min: f64, max: f64) -> Vec<[f32; 3]> {
    let golden = PI * (3.0 - 5f64.sqrt());
    let (s0, s1) = (min.sin(), max.sin());
    (0..n)
        .map(|i| {
            let sz = s0 + (s1 - s0) * (i as f64 + 0.5) / n as f64;
            let cz = (1.0 - sz * sz).sqrt();
            let az = golden * i as f64;
            [
                (r * cz * az.cos()) as f32,
                (r * cz * az.sin()) as f32,
                (r * sz) as f32,
            ]
        })
        .collect()
}

/// The train and val camera poses of [`procedural_scene`]: one golden-angle spiral of
/// `n_train + n_val` points at radius 4 over elevations 10 to 70 degrees, all looking at the
/// origin with world +z up; val takes the points `floor((j + 0.5) (n_train + n_val) / n_val)`,
/// `j < n_val` (spread over the whole spiral), train the others. So no val pose is a train pose.
///
/// Errors: none for `n_train + n_val >= 1` (the poses are rigid by construction).
pub fn procedural_poses(n_train: usize, n_val: usize) -> Result<(Vec<Pose>, Vec<Pose>)> {
    let total = n_train + n_val;
    let eyes = spiral(
        total,
        f64::from(PROCEDURAL_RADIUS),
        f64::from(PROCEDURAL_MIN_ELEVATION_DEG).to_radians(),
        f64::from(PROCEDURAL_MAX_ELEVATION_DEG).to_radians(),
    );
    let mut is_val = vec![false; total];
    for j in 0..n_val {
        is_val[((j as f64 + 0.5) * total as f64 / n_val as f64) as usize] = true;
    }
    let (mut train, mut val) = (Vec::with_capacity(n_train), Vec::with_capacity(n_val));
    for (index, eye) in eyes.into_iter().enumerate() {
        let pose = Pose::look_at(eye, [0.0; 3], [0.0, 0.0, 1.0]).map_err(|source| Error::Pose {
            path: PathBuf::from(SOURCE),
            what: "camera spiral".into(),
            index,
            source,
        })?;
        if is_val[index] {
            val.push(pose);
        } else {
            train.push(pose);
        }
    }
    Ok((train, val))
}

/// Builds the built-in procedural dataset: [`AnalyticScene::builtin`] ray-traced from the
/// cameras of [`procedural_poses`], with the test orbit
/// `Pose::orbit(4, 30 deg, test_views, origin, +z)`, `near = 2`, `far = 6` and a black
/// background. Deterministic (no randomness); the defaults take a fraction of a second.
///
/// Errors (naming `<procedural scene>`): zero width or height or a field of view outside
/// `(0, pi)` ([`Error::Intrinsics`]), `supersample` outside `1..=16` ([`Error::ImageSize`]),
/// `train_views == 0` ([`Error::EmptySplit`]).
///
/// ```
/// use scene::{procedural_scene, ProceduralOptions};
/// let opts = ProceduralOptions { width: 16, height: 12, train_views: 4, val_views: 2,
///                                test_views: 3, ..Default::default() };
/// let s = procedural_scene(&opts)?;
/// assert_eq!((s.dataset.train.len(), s.dataset.test_poses.len()), (4, 3));
/// assert_eq!(s.val_depth.len(), 2 * 12 * 16);
/// assert!(s.train_depth.iter().any(|d| d.is_finite()));
/// # Ok::<(), scene::Error>(())
/// ```
pub fn procedural_scene(options: &ProceduralOptions) -> Result<ProceduralScene> {
    let k =
        Intrinsics::from_fov_x(options.fov_x, options.width, options.height).map_err(|source| {
            Error::Intrinsics {
                path: PathBuf::from(SOURCE),
                source,
            }
        })?;
    check_supersample(&k, options.supersample)?;
    if options.train_views == 0 {
        return Err(Error::EmptySplit {
            path: PathBuf::from(SOURCE),
            split: "train".into(),
        });
    }
    let scene = AnalyticScene::builtin();
    let (train_poses, val_poses) = procedural_poses(options.train_views, options.val_views)?;
    let test_poses = if options.test_views == 0 {
        Vec::new()
    } else {
        Pose::orbit(
            PROCEDURAL_RADIUS,
            PROCEDURAL_TEST_ELEVATION_DEG.to_radians(),
            options.test_views,
            [0.0; 3],
            [0.0, 0.0, 1.0],
        )
        .map_err(|source| Error::Pose {
            path: PathBuf::from(SOURCE),
            what: "test orbit".into(),
            index: 0,
            source,
        })?
    };
    let train = scene.render_views(&k, &train_poses, options.supersample)?;
    let val = scene.render_views(&k, &val_poses, options.supersample)?;
    // Each split keeps its transparency, 1 - coverage.
    let transparency = |coverage: &[f32]| coverage.iter().map(|a| 1.0 - a).collect::<Vec<_>>();
    let val_split = if val_poses.is_empty() {
        None
    } else {
        Some(Split::new(k, val_poses, val.rgb)?.with_transparency(transparency(&val.coverage))?)
    };
    let dataset = Dataset {
        train: Split::new(k, train_poses, train.rgb)?
            .with_transparency(transparency(&train.coverage))?,
        val: val_split,
        test_poses,
        near: PROCEDURAL_NEAR,
        far: PROCEDURAL_FAR,
        background: Background::Black,
        // Neutral, as the course npz; the true box is `scene.bounds()` (inside [-1, 1]^3).
        aabb: None,
        aabb_scale: None,
        notes: Vec::new(),
    };
    Ok(ProceduralScene {
        dataset,
        train_depth: train.depth,
        val_depth: val.depth,
        train_coverage: train.coverage,
        val_coverage: val.coverage,
        scene,
        options: *options,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_distances_vanish_at_hits_and_bound_the_way_to_them() {
        let s = AnalyticScene::builtin();
        // By hand: the red sphere's centre is its radius deep; the box's top face centre 0.
        assert!((s.objects()[1].shape.signed_distance([0.35, -0.25, -0.1]) + 0.4).abs() < 1e-6);
        assert!(
            s.objects()[3]
                .shape
                .signed_distance([-0.45, 0.0, 0.2])
                .abs()
                < 1e-6
        );
        let mut hits = 0;
        for i in 0..400 {
            let (a, b) = (i as f32 * 0.37, (i % 23) as f32 * 0.13 - 1.2);
            let o = [3.0 * a.cos(), 3.0 * a.sin(), 2.0 * b.sin() + 0.5];
            let target = [0.4 * (3.0 * a).sin(), 0.4 * (2.0 * a).cos(), -0.3 + 0.2 * b];
            let d: [f32; 3] = std::array::from_fn(|k| target[k] - o[k]);
            let Some(h) = s.intersect(o, d) else { continue };
            let t = h.t as f64;
            hits += 1;
            let len = d.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
            let at = |t: f64| std::array::from_fn(|k| (o[k] as f64 + t * d[k] as f64) as f32);
            assert!(s.signed_distance(at(t)).abs() < 1e-5, "ray {i}");
            for f in [0.2, 0.6, 0.95] {
                // Before the hit: outside, and no farther from the surface than the hit is.
                let sd = s.signed_distance(at(f * t));
                assert!(
                    sd > 0.0 && sd <= (1.0 - f) * t * len + 1e-5,
                    "ray {i} at {f}: {sd}"
                );
            }
            assert!(
                s.signed_distance(at(t + 1e-3 / len)) < 0.0,
                "ray {i}: inside after the hit"
            );
        }
        assert!(hits > 300, "{hits} rays hit");
    }

    #[test]
    fn box_face_hit_by_hand() {
        // Box centre (-0.45, 0, -0.15), half (0.22, 0.3, 0.35), yaw 30 deg. A ray from
        // (-0.45, 0, 3) straight down enters the top face z = -0.15 + 0.35 = 0.2 at t = 2.8,
        // but the yellow sphere (centre z 0.4, r 0.2) sits on it: t = 3 - 0.6 = 2.4.
        let s = AnalyticScene::builtin();
        let h = s.intersect([-0.45, 0.0, 3.0], [0.0, 0.0, -1.0]).unwrap();
        assert_eq!(s.objects()[h.object].name, "yellow sphere");
        assert!((h.t - 2.4).abs() < 1e-6);
        // 0.25 along the box's own y axis (inside its half width 0.3, outside the sphere's
        // radius 0.2): box frame (0, 0.25) -> world (-0.45 - 0.25 sin 30, 0.25 cos 30)
        // = (-0.575, 0.2165), which meets the top face z = 0.2 at t = 3 - 0.2 = 2.8.
        let h = s
            .intersect([-0.575, 0.216_506_35, 3.0], [0.0, 0.0, -1.0])
            .unwrap();
        assert_eq!(s.objects()[h.object].name, "green box");
        assert!((h.t - 2.8).abs() < 1e-6, "{}", h.t);
        assert!((h.normal[2] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn cylinder_side_hit_by_hand() {
        // Ground: radius 1 about the z axis, z in [-0.6, -0.5]. A ray from (3, 0, -0.55) along
        // -x meets the side x = 1 at t = 2, normal +x.
        let s = AnalyticScene::builtin();
        let h = s.intersect([3.0, 0.0, -0.55], [-1.0, 0.0, 0.0]).unwrap();
        assert_eq!(s.objects()[h.object].name, "ground");
        assert!((h.t - 2.0).abs() < 1e-6);
        assert!((h.normal[0] - 1.0).abs() < 1e-6 && h.normal[2].abs() < 1e-6);
        // Parallel to the axis and outside the radius: a miss.
        assert!(s.intersect([1.5, 0.0, 3.0], [0.0, 0.0, -1.0]).is_none());
    }
}
