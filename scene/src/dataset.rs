//! The loaded dataset: splits of posed images plus the scene's bounds.

use camera::{Aabb, Distortion, Intrinsics, Pose, Rays};

use crate::background::Background;
use crate::error::{Error, Result};

/// One split (train or val) of a dataset: `n` images of `width x height` pixels with their
/// shared intrinsics and camera-to-world poses (OpenCV convention, see the `camera` crate),
/// and each pixel's transparency where the images had alpha.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    intrinsics: Intrinsics,
    poses: Vec<Pose>,
    images: Vec<f32>,
    distortion: Option<Distortion>,
    /// Each view's own camera, when the views' cameras differ (see [`Split::with_view_cameras`]).
    per_view: Option<Vec<ViewCamera>>,
    transparency: Option<Vec<f32>>,
}

/// One view's camera: its intrinsics and lens distortion (none for a pinhole).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewCamera {
    /// Pinhole intrinsics (the split's size).
    pub intrinsics: Intrinsics,
    /// Lens distortion, `None` for a pinhole (never an identity one).
    pub distortion: Option<Distortion>,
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
            per_view: None,
            transparency: None,
        })
    }

    /// The same split with one camera per view (a capture whose focal length was estimated per
    /// photo, or several physical cameras): [`Split::rays`] and [`Split::image_rays`] then use
    /// view `i`'s, while [`Split::intrinsics`] and [`Split::distortion`] (and so novel views,
    /// [`Split::pose_rays`]) keep the first view's. Identity distortions are stored as none;
    /// when every view has the same camera the split keeps just one.
    ///
    /// Errors: [`Error::ViewCameras`] (not one camera per view, or one of another size than
    /// the split's), [`Error::Camera`] when a border pixel of a view cannot be undistorted.
    pub fn with_view_cameras(mut self, cameras: Vec<ViewCamera>) -> Result<Self> {
        if cameras.len() != self.len() {
            return Err(Error::ViewCameras {
                reason: format!("{} cameras for {} views", cameras.len(), self.len()),
            });
        }
        let size = (self.width(), self.height());
        let mut cameras = cameras;
        for (i, c) in cameras.iter_mut().enumerate() {
            let k = c.intrinsics;
            if (k.width(), k.height()) != size {
                return Err(Error::ViewCameras {
                    reason: format!(
                        "view {i}'s camera is {}x{}, the split's images {}x{}",
                        k.width(),
                        k.height(),
                        size.0,
                        size.1
                    ),
                });
            }
            c.distortion = c.distortion.filter(|d| !d.is_identity());
            if let Some(d) = c.distortion {
                check_border(&k, &d)?;
            }
        }
        let Some(first) = cameras.first().copied() else {
            return Ok(self);
        };
        self.intrinsics = first.intrinsics;
        self.distortion = first.distortion;
        self.per_view = if cameras.iter().all(|c| *c == first) {
            None
        } else {
            Some(cameras)
        };
        Ok(self)
    }

    /// View `view`'s camera (its own when the split has one per view, else the shared one).
    /// Panics if `view >= len()`.
    pub fn view_camera(&self, view: usize) -> ViewCamera {
        match &self.per_view {
            Some(c) => c[view],
            None => {
                assert!(view < self.len(), "view {view} of {}", self.len());
                ViewCamera {
                    intrinsics: self.intrinsics,
                    distortion: self.distortion,
                }
            }
        }
    }

    /// Whether the views have cameras of their own ([`Split::with_view_cameras`]).
    pub fn has_view_cameras(&self) -> bool {
        self.per_view.is_some()
    }

    /// The same split with the transparency `1 - alpha` of every pixel, `[n, height, width]`
    /// in `[0, 1]` (as the loaders keep it for images with alpha: [`Split::transparency`]).
    ///
    /// Errors: [`Error::TransparencyLength`], [`Error::TransparencyValue`] (outside `[0, 1]`).
    pub fn with_transparency(mut self, transparency: Vec<f32>) -> Result<Self> {
        let expected = self.len() * self.pixels_per_image();
        if transparency.len() != expected {
            return Err(Error::TransparencyLength {
                len: transparency.len(),
                expected,
            });
        }
        if let Some(index) = transparency.iter().position(|t| !(0.0..=1.0).contains(t)) {
            return Err(Error::TransparencyValue {
                index,
                value: transparency[index],
            });
        }
        self.transparency = Some(transparency);
        Ok(self)
    }

    /// The transparency `1 - alpha` of every pixel, `[n, height, width]` in `[0, 1]`, where the
    /// images had alpha (the loaders of image files keep it, with 0 for the pixels of frames
    /// without an alpha channel; the built-in scene keeps its coverage's): with the colours
    /// composited on black, a pixel on another background `bg` is `c + t bg`. `None` when no
    /// image of the split had alpha (every pixel opaque) and where it is not known (the
    /// course npz stores composites on black).
    ///
    /// Loaders compute it as [`split_transparency`] does, from the images composited on black
    /// and on white (after the area downscale), whatever background they composite on.
    pub fn transparency(&self) -> Option<&[f32]> {
        self.transparency.as_deref()
    }

    /// The same split with a lens distortion shared by every view (OpenCV `k1, k2, p1, p2`,
    /// see [`camera::Distortion`]); [`Split::rays`] then undistorts before forming directions.
    /// An identity distortion is stored as none.
    ///
    /// Errors: [`Error::Camera`] when a pixel centre on the image border cannot be undistorted
    /// (the radius, and so the risk of a fold, is largest there).
    pub fn with_distortion(mut self, distortion: Distortion) -> Result<Self> {
        let distortion = if distortion.is_identity() {
            None
        } else {
            check_border(&self.intrinsics, &distortion)?;
            Some(distortion)
        };
        self.distortion = distortion;
        if let Some(cameras) = &mut self.per_view {
            for c in cameras {
                c.distortion = distortion;
            }
        }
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
        self.rays_through(&self.view_camera(view), pose, &uv)
    }

    /// The rays of every pixel of view `view`, in [`Split::image`] order (ray `v * width + u`
    /// belongs to pixel `(u, v)`), as [`Split::rays`] of all pixel indices.
    ///
    /// Errors: [`Error::ViewIndex`], [`Error::Camera`] (a pixel that cannot be undistorted).
    pub fn image_rays(&self, view: usize) -> Result<Rays> {
        let pose = self.pose(view)?;
        let c = self.view_camera(view);
        match &c.distortion {
            None => Ok(camera::image_rays(&c.intrinsics, pose)),
            Some(d) => camera::image_rays_distorted(&c.intrinsics, d, pose).map_err(Error::Camera),
        }
    }

    /// The rays of every pixel of a novel view: this split's camera (intrinsics and lens
    /// distortion) placed at `pose`, in image order ([`camera::image_rays`], or
    /// [`camera::image_rays_distorted`] when the split has a distortion).
    ///
    /// Errors: [`Error::Camera`] (a pixel that cannot be undistorted).
    pub fn pose_rays(&self, pose: &Pose) -> Result<Rays> {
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

    fn rays_through(&self, c: &ViewCamera, pose: &Pose, uv: &[f32]) -> Result<Rays> {
        match &c.distortion {
            None => camera::pixel_to_ray(&c.intrinsics, pose, uv),
            Some(d) => camera::pixel_to_ray_distorted(&c.intrinsics, d, pose, uv),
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
        let p = self.pixels_per_image();
        Split {
            intrinsics: self.intrinsics,
            poses: indices.iter().map(|&i| self.poses[i]).collect(),
            images,
            distortion: self.distortion,
            per_view: self
                .per_view
                .as_ref()
                .map(|c| indices.iter().map(|&i| c[i]).collect()),
            transparency: self.transparency.as_ref().map(|t| {
                indices
                    .iter()
                    .flat_map(|&i| &t[i * p..(i + 1) * p])
                    .copied()
                    .collect()
            }),
        }
    }

    /// The intrinsics shared by every view (the first view's when they have their own:
    /// [`Split::view_camera`]).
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

/// The split of views `idx` of a capture: their decoded images (RGB and, for a file with
/// alpha, each pixel's transparency; in `idx` order), poses and cameras (indexed like the
/// capture's views). A camera whose border cannot be undistorted is [`Error::Distortion`]
/// naming `cameras_file`.
pub(crate) fn capture_split(
    idx: &[usize],
    poses: &[Pose],
    cameras: &[ViewCamera],
    images: Vec<(Vec<f32>, Option<Vec<f32>>)>,
    cameras_file: &std::path::Path,
) -> Result<Split> {
    let (rgb, transparency): (Vec<_>, Vec<_>) = images.into_iter().unzip();
    let k = cameras[idx[0]].intrinsics;
    let split = Split::new(k, idx.iter().map(|&i| poses[i]).collect(), rgb.concat())?;
    let split = match crate::image_ops::split_transparency_of(transparency, k.num_pixels()) {
        Some(t) => split.with_transparency(t)?,
        None => split,
    };
    split
        .with_view_cameras(idx.iter().map(|&i| cameras[i]).collect())
        .map_err(|e| match e {
            Error::Camera(source) => Error::Distortion {
                path: cameras_file.to_path_buf(),
                source,
            },
            e => e,
        })
}

/// Checks that every border pixel centre of a `k`-sized image can be undistorted (the radius,
/// and so the risk of a fold, is largest there).
fn check_border(k: &Intrinsics, distortion: &Distortion) -> Result<()> {
    let (w, h) = (k.width(), k.height());
    let mut border = Vec::with_capacity(4 * (w + h) as usize);
    for u in 0..w {
        border.extend([u as f32 + 0.5, 0.5, u as f32 + 0.5, h as f32 - 0.5]);
    }
    for v in 0..h {
        border.extend([0.5, v as f32 + 0.5, w as f32 - 0.5, v as f32 + 0.5]);
    }
    camera::pixel_to_ray_distorted(k, distortion, &Pose::identity(), &border)
        .map_err(Error::Camera)?;
    Ok(())
}

/// A NeRF dataset: training views, optional validation views, the poses of a novel-view
/// (test) trajectory, the ray bounds `[near, far]` and the scene's background.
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
    /// The scene's background: the images are composited on [`Background::rgb`] (black for
    /// [`Background::Random`], whose training colours are drawn per ray with each pixel's
    /// [`Split::transparency`]).
    pub background: Background,
    /// The scene's bounding box, when the dataset states one (instant-ngp's `aabb_scale`,
    /// `scale`, `offset` or `aabb`, see [`crate::ngp_box_from`]) or it is made from the data (a
    /// COLMAP capture's sparse points, [`crate::load_colmap`]); `None` for the course npz and
    /// the Blender scenes, whose bounds are only `[near, far]`.
    pub aabb: Option<Aabb>,
    /// The instant-ngp `aabb_scale` the box was made from, if any.
    pub aabb_scale: Option<f32>,
    /// One line per kind of pixel-format conversion done on load, naming the first file and
    /// what was done (`.../r_0.png and 99 more frames of transforms_train.json: converted
    /// 8-bit RGBA to RGB (alpha composited on black)`); empty when every image was 8-bit RGB.
    /// A command line prints each as a `note:`.
    pub notes: Vec<String>,
}

impl Dataset {
    /// Its split `which`: the training views, or the validation views when there are any;
    /// `None` for a missing or empty val split and for test (a dataset holds test poses only:
    /// [`crate::load_test_split`] reads a Blender folder's test images).
    pub fn into_split(self, which: crate::SplitKind) -> Option<Split> {
        match which {
            crate::SplitKind::Train => Some(self.train),
            crate::SplitKind::Val => self.val.filter(|v| !v.is_empty()),
            crate::SplitKind::Test => None,
        }
    }
}

/// The transparency `1 - alpha` of every pixel of a split, `[views * pixels]`, from the same
/// images composited on black and on white: compositing `c = a rgb + (1 - a) bg` is linear in
/// `bg` (and so is the area downscale), so `white - black = 1 - a` exactly, up to rounding
/// (the mean of the three channels, clamped to `[0, 1]`). The loaders keep this per pixel
/// ([`Split::transparency`]).
///
/// Errors: [`Error::SplitsDiffer`] (not the same views and size).
pub fn split_transparency(black: &Split, white: &Split) -> Result<Vec<f32>> {
    let (b, w) = (black.images(), white.images());
    if b.len() != w.len() {
        return Err(Error::SplitsDiffer {
            black: b.len(),
            white: w.len(),
        });
    }
    Ok(crate::image_ops::transparency_between(b, w))
}
