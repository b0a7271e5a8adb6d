//! The trainer of either preset, as the training loop of `nerf train` and `nerf demo` drives
//! it: a step, the model to evaluate and save, checkpoints.

use std::path::Path;

use nerf::fast::{save_fast, FastTrainer};
use nerf::{checkpoint, Model, Trainer};

/// A training run of the spec or the fast preset (one a process: the size of the larger
/// variant does not matter).
#[allow(clippy::large_enum_variant)]
pub enum AnyTrainer {
    /// The course's model.
    Spec(Trainer),
    /// The hash-grid model with its occupancy grid.
    Fast(FastTrainer),
}

/// What a step reports to the loop.
pub struct Stepped {
    /// Steps taken so far.
    pub step: u64,
    /// PSNR of the batch.
    pub psnr: f64,
}

impl AnyTrainer {
    /// One training step.
    pub fn step(&mut self) -> nerf::Result<Stepped> {
        Ok(match self {
            AnyTrainer::Spec(t) => {
                let s = t.step()?;
                Stepped {
                    step: s.step,
                    psnr: s.psnr,
                }
            }
            AnyTrainer::Fast(t) => {
                let s = t.step()?;
                Stepped {
                    step: s.step,
                    psnr: s.psnr,
                }
            }
        })
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        match self {
            AnyTrainer::Spec(t) => t.step_count(),
            AnyTrainer::Fast(t) => t.step_count(),
        }
    }

    /// Parameters of the model.
    pub fn num_params(&self) -> usize {
        match self {
            AnyTrainer::Spec(t) => t.field().num_params(),
            AnyTrainer::Fast(t) => t.field().num_params(),
        }
    }

    /// The model as it renders now (for the fast preset with its render grid, built afresh
    /// from the field: [`nerf::fast::render_occupancy`]).
    pub fn model(&self) -> nerf::Result<Model> {
        Ok(match self {
            AnyTrainer::Spec(t) => Model::Spec {
                field: t.field().clone(),
                render: t.config().render.clone(),
            },
            AnyTrainer::Fast(t) => Model::Fast {
                field: t.field().clone(),
                grid: t.render_grid()?,
                config: t.config().clone(),
            },
        })
    }

    /// Writes the checkpoint and `config.json` (`config_file`) into `dir`; `model` is
    /// [`AnyTrainer::model`] of this step (its render grid is saved with a fast run).
    pub fn save(
        &self,
        dir: &Path,
        model: &Model,
        config_file: &impl serde::Serialize,
    ) -> nerf::Result<()> {
        match (self, model) {
            (AnyTrainer::Spec(t), _) => checkpoint::save_with_config_json(dir, t, config_file),
            (AnyTrainer::Fast(t), Model::Fast { grid, .. }) => save_fast(dir, t, grid, config_file),
            (AnyTrainer::Fast(t), Model::Spec { .. }) => {
                save_fast(dir, t, &t.render_grid()?, config_file)
            }
        }
    }

    /// How a step samples, in words.
    pub fn batch_description(&self) -> String {
        match self {
            AnyTrainer::Spec(t) => format!(
                "{} rays a step, {} samples a ray",
                t.config().train.batch_rays,
                t.config().render.samples
            ),
            AnyTrainer::Fast(t) => format!(
                "about {} samples a step through a {}^3 occupancy grid, step {:.4}",
                t.config().target_samples,
                t.config().grid_resolution,
                t.config().step_size
            ),
        }
    }
}
