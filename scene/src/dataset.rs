//! The loaded dataset: splits of posed images plus the scene's bounds.

use camera::{Distortion, Intrinsics, Pose, Rays};

use crate::error::{Error, Result};

/// The colour transparent pixels are composited on (`c = a rgb + (1 - a) bg`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Background {
    /// `bg = (0, 0, 0)`: premultiplied alpha, as the course npz.
    #[default]
    Black,
    /// `bg = (1, 1, 1)`.
    White,
}

impl Background {
    /// The background colour, RGB in `[0, 1]`.
    pub fn rgb(self) -> [f32; 3] {
        match self {
            Background::Black => [0.0; 3],
            Background::White => [1.0; 3],
        }
    }
}

/// One split (train or val) of a dataset: `n` images of `width x height` pixels with their
/// shared intrinsics and camera-to-world poses (OpenCV convention, see the `camera` crate).
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    intrinsics: Intrinsics,
    poses: Vec<Pose>,
    images: Vec<f32>,
    distortion: Option<Distortion>,
}

impl Split {
    /// A split from its parts. `images: [n, height, width, 3]` row-major RGB in `[0, 1]`, with
    /// `n = poses.len()` and the size taken from `intrinsics`.
    ///
    /// Errors: [`Error::ImageBufferLength`] when `images.len() != n * height * width * 3`.
    pub fn new(intrinsics: Intrinsics, poses: Vec<Pose>, images: Vec<f32>) -> Result<Self> {
        let (width, height) = (intrinsics.width(), intrinsics.height());
        let expected = poses.len() * intrinsics.num_pixels() * 3;
        if images.len() != expected {
            return Err(Error::ImageBufferLength {
                len: images.len(),
                n: poses.len(),
                height,
                width,
                expected,
            });
        }
        Ok(Self {
            intrinsics,
            poses,
            images,
            distortion: None,
        })
    }

    /// The same split with a lens distortion shared by every view (OpenCV `k1, k2, p1, p2`,
    /// see [`camera::Distortion`]); [`Split::rays`] then undistorts before forming directions.
    /// An identity distortion is stored as none.
    ///
    /// Errors: [`Error::Camera`] when a pixel centre on the image border cannot be undistorted
    /// (the radius, and so the risk of a fold, is largest there).
    pub fn with_distortion(mut self, distortion: Distortion) -> Result<Self> {
        if distortion.is_identity() {
            self.distortion = None;
            return Ok(self);
        }
        let (w, h) = (self.width(), self.height());
        let mut border = Vec::with_capacity(4 * (w + h) as usize);
        for u in 0..w {
            border.extend([u as f32 + 0.5, 0.5, u as f32 + 0.5, h as f32 - 0.5]);
        }
        for v in 0..h {
            border.extend([0.5, v as f32 + 0.5, w as f32 - 0.5, v as f32 + 0.5]);
        }
        camera::pixel_to_ray_distorted(&self.intrinsics, &distortion, &Pose::identity(), &border)
            .map_err(Error::Camera)?;
        self.distortion = Some(distortion);
        Ok(self)
    }

    /// The lens distortion of the views, if any (never an identity one).
    pub fn distortion(&self) -> Option<&Distortion> {
        self.distortion.as_ref()
    }

    /// The rays of pixels of view `view`, one per entry of `pixel_indices` (flat indices
    /// `v * width + u`, as in [`Split::image`]), through the pixel centres `(u + 0.5, v + 0.5)`:
    /// [`camera::pixel_to_ray_distorted`] when the split has a distortion, else
    /// [`camera::pixel_to_ray`]. Origins and unit directions `[n, 3]`, world frame.
    ///
    /// Errors: [`Error::ViewIndex`], [`Error::PixelIndex`], [`Error::Camera`] (a pixel that
    /// cannot be undistorted).
    pub fn rays(&self, view: usize, pixel_indices: &[u32]) -> Result<Rays> {
        let pose = self.pose(view)?;
        let w = self.width();
        let pixels = self.pixels_per_image();
        let mut uv = Vec::with_capacity(2 * pixel_indices.len());
        for &i in pixel_indices {
            if i as usize >= pixels {
                return Err(Error::PixelIndex { index: i, pixels });
            }
            uv.push((i % w) as f32 + 0.5);
            uv.push((i / w) as f32 + 0.5);
        }
        self.rays_through(pose, &uv)
    }

    /// The rays of every pixel of view `view`, in [`Split::image`] order (ray `v * width + u`
    /// belongs to pixel `(u, v)`), as [`Split::rays`] of all pixel indices.
    ///
    /// Errors: [`Error::ViewIndex`], [`Error::Camera`] (a pixel that cannot be undistorted).
    pub fn image_rays(&self, view: usize) -> Result<Rays> {
        let pose = self.pose(view)?;
        match &self.distortion {
            None => Ok(camera::image_rays(&self.intrinsics, pose)),
            Some(d) => {
                camera::image_rays_distorted(&self.intrinsics, d, pose).map_err(Error::Camera)
            }
        }
    }

    fn pose(&self, view: usize) -> Result<&Pose> {
        self.poses.get(view).ok_or(Error::ViewIndex {
            view,
            len: self.poses.len(),
        })
    }

    fn rays_through(&self, pose: &Pose, uv: &[f32]) -> Result<Rays> {
        match &self.distortion {
            None => camera::pixel_to_ray(&self.intrinsics, pose, uv),
            Some(d) => camera::pixel_to_ray_distorted(&self.intrinsics, d, pose, uv),
        }
        .map_err(Error::Camera)
    }

    /// The views at `indices` (in that order), with the same intrinsics and distortion.
    /// Panics if an index is out of range (internal use with checked indices).
    pub(crate) fn select(&self, indices: &[usize]) -> Split {
        let n = self.pixels_per_image() * 3;
        let mut images = Vec::with_capacity(indices.len() * n);
        for &i in indices {
            images.extend_from_slice(self.image(i));
        }
        Split {
            intrinsics: self.intrinsics,
            poses: indices.iter().map(|&i| self.poses[i]).collect(),
            images,
            distortion: self.distortion,
        }
    }

    /// The intrinsics shared by every view.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Camera-to-world poses, one per view (OpenCV: +x right, +y down, +z forward).
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// All images, `[n, height, width, 3]` row-major RGB in `[0, 1]`.
    pub fn images(&self) -> &[f32] {
        &self.images
    }

    /// Image `i`, `[height, width, 3]`. Panics if `i >= len()`.
    pub fn image(&self, i: usize) -> &[f32] {
        let n = self.pixels_per_image() * 3;
        &self.images[i * n..(i + 1) * n]
    }

    /// Number of views.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether the split holds no views.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.intrinsics.width()
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.intrinsics.height()
    }

    /// `width * height`.
    pub fn pixels_per_image(&self) -> usize {
        self.intrinsics.num_pixels()
    }
}

/// A NeRF dataset: training views, optional validation views, the poses of a novel-view
/// (test) trajectory, the ray bounds `[near, far]` and the background the images were
/// composited on.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Training views.
    pub train: Split,
    /// Validation views, if the dataset has them.
    pub val: Option<Split>,
    /// Test poses (OpenCV camera-to-world), e.g. an orbit for a video; may be empty. They use
    /// the training intrinsics.
    pub test_poses: Vec<Pose>,
    /// Near bound of the rays (scene units).
    pub near: f32,
    /// Far bound of the rays (scene units).
    pub far: f32,
    /// The background the images were composited on.
    pub background: Background,
    /// The scene's bounding box, when the dataset states one (instant-ngp's `aabb_scale`, see
    /// [`Aabb::from_ngp_scale`]); `None` for the course npz and the Blender scenes, whose
    /// bounds are only `[near, far]`.
    pub aabb: Option<Aabb>,
    /// One line per kind of pixel-format conversion done on load, naming the first file and
    /// what was done (`.../r_0.png and 99 more frames of transforms_train.json: converted
    /// 8-bit RGBA to RGB (alpha composited on black)`); empty when every image was 8-bit RGB.
    /// A command line prints each as a `note:`.
    pub notes: Vec<String>,
}

/// An axis-aligned box in world units: `min <= x <= max` per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: [f32; 3],
    /// Upper corner.
    pub max: [f32; 3],
    /// The instant-ngp `aabb_scale` the box was made from, if any.
    pub aabb_scale: Option<f32>,
}

/// instant-ngp's default `scale`: it maps a transforms.json world point `x` to
/// `0.33 x + 0.5`, so that its unit cube `[0, 1]^3` is `[-0.5 / 0.33, 0.5 / 0.33]^3`
/// (about `[-1.515, 1.515]^3`) in the file's units.
pub const NGP_SCALE: f32 = 0.33;

impl Aabb {
    /// instant-ngp's scene box for `aabb_scale` in the file's world units: its unit cube
    /// scaled by `aabb_scale` about its centre (the world origin), i.e.
    /// `[-h, h]^3` with `h = 0.5 aabb_scale / 0.33` ([`NGP_SCALE`]).
    ///
    /// ```
    /// let b = scene::Aabb::from_ngp_scale(1.0);
    /// assert!((b.max[0] - 1.5151515).abs() < 1e-6 && b.min == [-b.max[0]; 3]);
    /// ```
    pub fn from_ngp_scale(aabb_scale: f32) -> Self {
        let h = 0.5 * aabb_scale / NGP_SCALE;
        Self {
            min: [-h; 3],
            max: [h; 3],
            aabb_scale: Some(aabb_scale),
        }
    }

    /// The distance from `p` to the box (0 inside).
    pub fn distance_to(&self, p: [f32; 3]) -> f32 {
        let mut sq = 0.0f32;
        for i in 0..3 {
            let d = (self.min[i] - p[i]).max(p[i] - self.max[i]).max(0.0);
            sq += d * d;
        }
        sq.sqrt()
    }

    /// The distance from `p` to the farthest corner of the box.
    pub fn farthest_distance(&self, p: [f32; 3]) -> f32 {
        let mut sq = 0.0f32;
        for i in 0..3 {
            let d = (p[i] - self.min[i]).abs().max((self.max[i] - p[i]).abs());
            sq += d * d;
        }
        sq.sqrt()
    }
}
