//! Image and depth quality metrics for evaluating renders against ground truth:
//!
//! | metric | function | convention |
//! | --- | --- | --- |
//! | mean squared error | [`mse`] | f64 accumulation |
//! | PSNR (dB) | [`psnr`], [`psnr_from_mse`] | data range 1: `-10 log10(MSE)`, `+inf` for identical images |
//! | SSIM | [`ssim`], [`ssim_map`] | Wang et al. 2004; 11 x 11 Gaussian window, sigma 1.5, `K1 = 0.01`, `K2 = 0.03`, valid windows, mean over channels (mip-NeRF's `compute_ssim`, = scikit-image with `gaussian_weights=True, use_sample_covariance=False, data_range=1`) |
//! | depth error | [`depth_mae`], [`opacity_mask`] | mean absolute error on masked pixels |
//! | per split | [`ViewMetrics`], [`Summary`], [`Means`] | mean of per-view PSNRs (and PSNR of the mean MSE) |
//!
//! Images are `[height, width, channels]` row-major `f32` in `[0, 1]`. Every function checks
//! its input (lengths, shapes, finiteness, a size of at least one SSIM window) and returns an
//! [`Error`] that says what was wrong.
//!
//! ```
//! let (w, h) = (16, 12);
//! let target: Vec<f32> = (0..w * h * 3).map(|i| (i % 7) as f32 / 7.0).collect();
//! let pred: Vec<f32> = target.iter().map(|v| 0.9 * v + 0.05).collect();
//! let psnr = metrics::psnr(&pred, &target).unwrap();
//! let ssim = metrics::ssim(&pred, &target, w, h, 3).unwrap();
//! assert!(psnr > 20.0 && psnr < 40.0);
//! assert!(ssim > 0.9 && ssim < 1.0);
//! assert_eq!(metrics::ssim(&target, &target, w, h, 3).unwrap(), 1.0);
//! ```
#![deny(missing_docs)]

mod depth;
mod error;
mod psnr;
mod ssim;
mod summary;

pub use crate::depth::{depth_mae, opacity_mask};
pub use crate::error::{Error, Result};
pub use crate::psnr::{mse, psnr, psnr_from_mse};
pub use crate::ssim::{
    ssim, ssim_gaussian_window, ssim_map, SSIM_K1, SSIM_K2, SSIM_SIGMA, SSIM_WINDOW,
};
pub use crate::summary::{Means, Summary, ViewMetrics};
