//! The model-size study: train a grid of configs for a fixed number of steps each and record
//! PSNR, parameter count and seconds. The Pareto front and the smallest good model are picked
//! from these points by `pictures::{pareto_front, smallest_within}` (the CLI charts them).

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::FieldConfig;
use crate::error::Error;
use crate::target::Target;
use crate::trainer::Trainer;

/// The grid of a sweep: every combination of `freqs x widths x depths` (in that nesting
/// order, depths innermost).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepGrid {
    /// Numbers of frequencies to try (0 = raw coordinates only).
    pub freqs: Vec<usize>,
    /// Hidden widths to try.
    pub widths: Vec<usize>,
    /// Numbers of linear layers to try.
    pub depths: Vec<usize>,
}

impl SweepGrid {
    /// The study of issue 3: `freqs` {0, 4, 10}, `widths` {32, 64, 128, 256}, `depths`
    /// {2, 3, 4}: 36 configs.
    pub fn standard() -> SweepGrid {
        SweepGrid {
            freqs: vec![0, 4, 10],
            widths: vec![32, 64, 128, 256],
            depths: vec![2, 3, 4],
        }
    }

    /// Number of configs.
    pub fn len(&self) -> usize {
        self.freqs.len() * self.widths.len() * self.depths.len()
    }

    /// Whether the grid has no config.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The grid's configs: `base` with each `(freqs, width, depth)` in turn.
    pub fn configs(&self, base: &FieldConfig) -> Vec<FieldConfig> {
        let mut out = Vec::with_capacity(self.len());
        for &freqs in &self.freqs {
            for &width in &self.widths {
                for &depth in &self.depths {
                    out.push(base.with_freqs(freqs).with_width(width).with_depth(depth));
                }
            }
        }
        out
    }
}

/// One trained config of a sweep.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// Frequencies of the encoding.
    pub freqs: usize,
    /// Hidden width.
    pub width: usize,
    /// Number of linear layers.
    pub depth: usize,
    /// Number of parameters.
    pub params: usize,
    /// Wall-clock seconds of the training steps (not of the final evaluation).
    pub seconds: f64,
    /// Full-image PSNR in dB after the last step.
    pub psnr: f64,
}

/// Trains every config of `grid` (each `base` with the grid's `freqs`, `width`, `depth`; the
/// same lr, batch and seed) for `iters` steps on `target`, timing the steps, and returns one
/// point per config in [`SweepGrid::configs`] order. `on_point(index, point)` is called after
/// each config (for a progress display).
///
/// Errors: an empty grid, `iters == 0`, or an invalid config (checked for all configs before
/// any training starts).
pub fn sweep<F>(
    target: &Target,
    grid: &SweepGrid,
    base: &FieldConfig,
    iters: u64,
    mut on_point: F,
) -> Result<Vec<SweepPoint>, Error>
where
    F: FnMut(usize, &SweepPoint),
{
    if grid.is_empty() {
        return Err(Error::config(
            "the sweep grid",
            "non-empty in freqs, widths and depths",
            format!(
                "{} x {} x {} values",
                grid.freqs.len(),
                grid.widths.len(),
                grid.depths.len()
            ),
        ));
    }
    if iters == 0 {
        return Err(Error::config("sweep iterations", ">= 1", 0));
    }
    let configs = grid.configs(base);
    for c in &configs {
        c.validate()?;
    }
    let mut points = Vec::with_capacity(configs.len());
    for (i, config) in configs.into_iter().enumerate() {
        let mut trainer = Trainer::from_target(target.clone(), config)?;
        let start = Instant::now();
        for _ in 0..iters {
            trainer.step()?;
        }
        let seconds = start.elapsed().as_secs_f64();
        let point = SweepPoint {
            freqs: config.freqs,
            width: config.width,
            depth: config.depth,
            params: trainer.model().num_params(),
            seconds,
            psnr: trainer.psnr_full(),
        };
        on_point(i, &point);
        points.push(point);
    }
    Ok(points)
}
