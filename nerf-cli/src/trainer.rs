//! The trainer of either preset, as the training loop of `nerf train` and `nerf demo` drives
//! it: a step, the model to evaluate and save, checkpoints.

use std::path::Path;

use nerf::fast::{save_fast, FastTrainer};
use nerf::{checkpoint, Model, Snapshot, Trainer};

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
    /// PSNR of the batch.
    pub psnr: f64,
}

/// `$body` with `$t` bound to the trainer of either preset (the two have the same methods).
macro_rules! either {
    ($self:expr, $t:ident => $body:expr) => {
        match $self {
            AnyTrainer::Spec($t) => $body,
            AnyTrainer::Fast($t) => $body,
        }
    };
}

impl AnyTrainer {
    /// One training step.
    pub fn step(&mut self) -> nerf::Result<Stepped> {
        let psnr = match self {
            AnyTrainer::Spec(t) => t.step()?.psnr,
            AnyTrainer::Fast(t) => t.step()?.psnr,
        };
        Ok(Stepped { psnr })
    }

    /// Passes over a step that failed (see `nerf::Trainer::skip_step`).
    pub fn skip_step(&mut self) {
        either!(self, t => t.skip_step())
    }

    /// Sets the factor on the learning rate, in (0, 1].
    pub fn set_lr_scale(&mut self, scale: f64) -> nerf::Result<()> {
        either!(self, t => t.set_lr_scale(scale))
    }

    /// Whether every parameter is finite.
    pub fn params_finite(&self) -> bool {
        either!(self, t => t.params_finite())
    }

    /// The parameters and optimiser state now.
    pub fn snapshot(&self) -> Snapshot {
        either!(self, t => t.snapshot())
    }

    /// Goes back to a snapshot's parameters and optimiser state (keeping the step count).
    pub fn restore(&mut self, snapshot: &Snapshot) -> nerf::Result<()> {
        either!(self, t => t.restore(snapshot))
    }

    /// Testing: the loss of these steps is taken as NaN.
    pub fn inject_nan_loss_at(&mut self, steps: Vec<u64>) {
        either!(self, t => t.inject_nan_loss_at(steps))
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        either!(self, t => t.step_count())
    }

    /// Parameters of the model.
    pub fn num_params(&self) -> usize {
        either!(self, t => t.field().num_params())
    }

    /// The colour behind the scene.
    pub fn background(&self) -> [f32; 3] {
        match self {
            AnyTrainer::Spec(t) => t.config().render.background,
            AnyTrainer::Fast(t) => t.config().background,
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
