//! NeRF datasets: posed images loaded from the course npz ([`load_npz`]), the Blender
//! `nerf_synthetic` layout ([`load_blender`]), the instant-ngp / nerfstudio layout
//! ([`load_ngp`]) or a COLMAP capture ([`load_colmap`]), as a [`Dataset`] of [`Split`]s. [`load`] detects the layout of a path;
//! [`load_split`] reads one split by name ([`SplitKind`]).
//!
//! # Conventions
//! - Poses are camera-to-world in the OpenCV convention (+x right, +y down, +z forward), as
//!   the `camera` crate expects; Blender's OpenGL poses are converted on load.
//! - Images are `[n, height, width, 3]` row-major `f32` RGB in `[0, 1]`, composited on the
//!   dataset's [`Background`] (`c = a rgb + (1 - a) bg`, `bg` = [`Background::rgb`]); where
//!   they had alpha, the split keeps each pixel's [`Split::transparency`] `1 - a`.
//! - Every view of a split has one image size; its views share one [`camera::Intrinsics`] and
//!   lens [`camera::Distortion`], or, where a capture's photos were taken with different
//!   cameras or focal lengths (instant-ngp per-frame intrinsics, COLMAP), each view has its own
//!   ([`Split::view_camera`]); [`Split::rays`] and [`Split::image_rays`] apply each view's,
//!   [`Split::pose_rays`] (a novel view) the first view's.
//! - Scene boxes are [`camera::Aabb`]s ([`Dataset::aabb`], instant-ngp's [`ngp_box`]).
//! - A dataset without a val split holds out every [`DEFAULT_HOLDOUT_EVERY`]-th frame
//!   ([`LoadOptions::holdout_every`], [`holdout_split`]).
//! - Errors are typed ([`Error`]) and name the file and what was wrong with it: a missing
//!   array or field, a wrong dtype or shape, a count mismatch, a non-rigid pose and its index.
//!
//! # Example
//! ```
//! use camera::{Intrinsics, Pose};
//! use scene::{Background, Split};
//!
//! // A 2x1 split of one view: a red pixel and a white one.
//! let k = Intrinsics::from_focal(2.0, 2, 1)?;
//! let split = Split::new(k, vec![Pose::identity()], vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0])?;
//! assert_eq!((split.len(), split.width(), split.height()), (1, 2, 1));
//! assert_eq!(split.image(0)[3..], [1.0, 1.0, 1.0]);
//! assert_eq!(Background::White.rgb(), [1.0; 3]);
//!
//! // Loading the real data (paths as in the workspace's shared data folder):
//! let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
//! if dir.join("lego_200x200.npz").exists() {
//!     let data = scene::load_npz(dir.join("lego_200x200.npz"))?;
//!     assert_eq!(data.train.len(), 100);
//!     let opts = scene::BlenderOptions { downscale: 2, max_frames: Some(1), ..Default::default() };
//!     let blender = scene::load_blender_split(dir.join("nerf_synthetic/lego"), "train", &opts)?;
//!     assert_eq!(blender.width(), data.train.width());
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod background;
mod blender;
mod camera_path;
mod colmap;
mod dataset;
mod decode;
mod error;
mod image_ops;
mod load;
mod ngp;
mod npy;
mod npz;
mod options;
mod poses;
mod procedural;

pub use background::Background;
pub use blender::{load_blender, load_blender_split, BlenderOptions, BLENDER_FAR, BLENDER_NEAR};
pub use camera_path::{load_camera_path, CameraPath, MAX_PATH_SIDE};
pub use colmap::{
    colmap_model_dir, colmap_photo_size, load_colmap, parse_cameras_bin, parse_cameras_txt,
    parse_images_bin, parse_images_txt, parse_points_bin, parse_points_txt, CameraModel,
    ColmapCamera, ColmapImage, ColmapModel, ColmapPoint, ModelFiles, PhotoSize, BOX_MARGIN,
};
pub use dataset::{split_transparency, Dataset, Split, ViewCamera};
pub use decode::{decode_image, decode_image_bytes, DecodedImage};
pub use error::{Error, Result};
pub use load::{capture_photo_size, load, load_split, load_test_split, SplitKind};
pub use ngp::{holdout_split, load_ngp, ngp_box, ngp_box_from, NEAR_FLOOR_FRACTION, NGP_SCALE};
pub use npz::{load_npz, COURSE_FAR, COURSE_NEAR};
pub use options::{LoadOptions, DEFAULT_HOLDOUT_EVERY};
pub use poses::load_poses_npz;
pub use procedural::{
    procedural_poses, procedural_scene, AnalyticScene, Hit, Light, Object, ProceduralOptions,
    ProceduralScene, Renders, Shape, MAX_SUPERSAMPLE, PROCEDURAL_FAR, PROCEDURAL_MAX_ELEVATION_DEG,
    PROCEDURAL_MIN_ELEVATION_DEG, PROCEDURAL_NEAR, PROCEDURAL_RADIUS,
    PROCEDURAL_TEST_ELEVATION_DEG,
};
