//! Per-view metrics and their means over a split (what `nerf eval` prints and writes).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::psnr::{mse, psnr_from_mse};
use crate::ssim::ssim;

/// The metrics of one rendered view against its ground truth.
///
/// Serialises with serde; note that `serde_json` writes an infinite PSNR (a perfect view)
/// as `null`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ViewMetrics {
    /// The view's index in its split.
    pub view: usize,
    /// Mean squared error over all pixels and channels.
    pub mse: f64,
    /// PSNR in dB, `-10 log10(mse)` (data range 1; `+inf` for a perfect view).
    pub psnr: f64,
    /// Mean SSIM (see [`ssim`](crate::ssim)).
    pub ssim: f64,
    /// Mean absolute depth error on the masked pixels, when an exact depth is known.
    pub depth_mae: Option<f64>,
}

impl ViewMetrics {
    /// MSE, PSNR and SSIM of `pred` against `target`, both `[height, width, channels]` in
    /// `[0, 1]`; `depth_mae` is left `None` (see [`with_depth_mae`](Self::with_depth_mae)).
    /// Errors: as [`ssim`] and [`mse`](crate::mse).
    pub fn evaluate(
        view: usize,
        pred: &[f32],
        target: &[f32],
        width: usize,
        height: usize,
        channels: usize,
    ) -> Result<Self> {
        let ssim = ssim(pred, target, width, height, channels)?;
        let mse = mse(pred, target)?;
        Ok(ViewMetrics {
            view,
            mse,
            psnr: psnr_from_mse(mse)?,
            ssim,
            depth_mae: None,
        })
    }

    /// The same metrics with a depth error attached (e.g. from [`depth_mae`](crate::depth_mae)).
    pub fn with_depth_mae(self, depth_mae: f64) -> Self {
        ViewMetrics {
            depth_mae: Some(depth_mae),
            ..self
        }
    }
}

/// The means over a set of views. See [`Summary::means`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Means {
    /// Number of views averaged.
    pub views: usize,
    /// Mean of the per-view MSEs.
    pub mse: f64,
    /// Mean of the per-view PSNRs in dB: the convention of NeRF papers' tables. It is `+inf`
    /// if any view is perfect.
    pub psnr: f64,
    /// PSNR of the mean MSE, `-10 log10(mean mse)`: never above [`psnr`](Self::psnr) (Jensen),
    /// and finite unless every view is perfect.
    pub psnr_of_mean_mse: f64,
    /// Mean of the per-view SSIMs.
    pub ssim: f64,
    /// Mean of the per-view depth errors, when every view has one; `None` otherwise.
    pub depth_mae: Option<f64>,
}

/// The per-view metrics of a split, in the order they were added, and their means.
///
/// ```
/// use metrics::{Summary, ViewMetrics};
/// let target = vec![0.5f32; 16 * 16 * 3];
/// let mut summary = Summary::new();
/// for (view, offset) in [0.1f32, 0.01].into_iter().enumerate() {
///     let pred: Vec<f32> = target.iter().map(|v| v + offset).collect();
///     summary.push(ViewMetrics::evaluate(view, &pred, &target, 16, 16, 3).unwrap());
/// }
/// let means = summary.means().unwrap();
/// // per-view PSNRs 20 dB and 40 dB: their mean is 30 dB
/// assert!((means.psnr - 30.0).abs() < 1e-3);
/// assert_eq!(means.views, 2);
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The views, in the order they were added.
    pub views: Vec<ViewMetrics>,
}

impl Summary {
    /// An empty summary.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add one view.
    pub fn push(&mut self, view: ViewMetrics) {
        self.views.push(view);
    }

    /// Number of views.
    pub fn len(&self) -> usize {
        self.views.len()
    }

    /// Whether there are no views.
    pub fn is_empty(&self) -> bool {
        self.views.is_empty()
    }

    /// The means over all views (sums in f64). Errors: an empty summary, or a view whose MSE
    /// is negative or not finite (which [`ViewMetrics::evaluate`] never produces).
    pub fn means(&self) -> Result<Means> {
        if self.views.is_empty() {
            return Err(Error::Empty { what: "summary" });
        }
        let n = self.views.len() as f64;
        let mean = |f: fn(&ViewMetrics) -> f64| self.views.iter().map(f).sum::<f64>() / n;
        let mse = mean(|v| v.mse);
        let depth_mae = self
            .views
            .iter()
            .map(|v| v.depth_mae)
            .sum::<Option<f64>>()
            .map(|s| s / n);
        Ok(Means {
            views: self.views.len(),
            mse,
            psnr: mean(|v| v.psnr),
            psnr_of_mean_mse: psnr_from_mse(mse)?,
            ssim: mean(|v| v.ssim),
            depth_mae,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(i: usize, mse: f64, depth: Option<f64>) -> ViewMetrics {
        ViewMetrics {
            view: i,
            mse,
            psnr: psnr_from_mse(mse).unwrap(),
            ssim: 0.5 + 0.1 * i as f64,
            depth_mae: depth,
        }
    }

    #[test]
    fn means_are_hand_worked() {
        // MSEs 1e-2 and 1e-4: PSNRs 20 and 40, mean 30; mean MSE 5.05e-3 -> 22.967 dB.
        // SSIMs 0.5 and 0.6 -> 0.55; depth errors 0.2 and 0.4 -> 0.3.
        let s = Summary {
            views: vec![view(0, 1e-2, Some(0.2)), view(1, 1e-4, Some(0.4))],
        };
        let m = s.means().unwrap();
        assert!((m.psnr - 30.0).abs() < 1e-12);
        assert!((m.mse - 5.05e-3).abs() < 1e-15);
        assert!((m.psnr_of_mean_mse - -10.0 * 5.05e-3f64.log10()).abs() < 1e-12);
        assert!((m.psnr_of_mean_mse - 22.967).abs() < 1e-3);
        assert!((m.ssim - 0.55).abs() < 1e-12);
        assert!((m.depth_mae.unwrap() - 0.3).abs() < 1e-12);
    }

    #[test]
    fn depth_mean_needs_every_view() {
        let s = Summary {
            views: vec![view(0, 1e-2, Some(0.2)), view(1, 1e-4, None)],
        };
        assert_eq!(s.means().unwrap().depth_mae, None);
    }

    #[test]
    fn empty_summary_is_an_error() {
        assert!(matches!(Summary::new().means(), Err(Error::Empty { .. })));
    }
}
