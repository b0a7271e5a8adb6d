//! The loaded dataset: splits of posed images plus the scene's bounds.

use camera::{Intrinsics, Pose};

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
        })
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
}
