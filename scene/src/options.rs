//! How a dataset is read: [`LoadOptions`] (background, downscale, frames, hold-out), shared by
//! every loader.

use crate::background::Background;

/// Every `N`-th frame (0, N, 2N, ...) goes to validation when a dataset has no val split, as
/// in the NeRF / mip-NeRF convention for LLFF scenes.
pub const DEFAULT_HOLDOUT_EVERY: usize = 8;

/// How [`crate::load`] reads a dataset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadOptions {
    /// The scene's background: RGBA images are composited on [`Background::rgb`] (black for
    /// [`Background::Random`]) and each pixel's alpha is kept ([`crate::Split::transparency`]).
    /// The course npz is stored on black and accepts only black and random.
    pub background: Background,
    /// Integer downscale factor (1 = full size) with area averaging; image sizes must be
    /// divisible by it. The course npz accepts only 1.
    pub downscale: u32,
    /// Load at most this many frames per split (the first ones), e.g. for quick tests.
    pub max_frames: Option<usize>,
    /// For datasets without a val split (a single `transforms.json`, a Blender folder without
    /// `transforms_val.json`): frames 0, N, 2N, ... go to val ([`crate::holdout_split`]);
    /// 0 = no val split. Ignored where the data has its own val split.
    pub holdout_every: usize,
}

impl Default for LoadOptions {
    /// Black background, full size, every frame, every 8th frame held out.
    fn default() -> Self {
        Self {
            background: Background::Black,
            downscale: 1,
            max_frames: None,
            holdout_every: DEFAULT_HOLDOUT_EVERY,
        }
    }
}
