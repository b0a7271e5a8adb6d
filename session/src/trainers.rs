//! [`Train`] for the workspace's three trainers: the 2D field's ([`field2d::Trainer`]), the
//! spec NeRF's ([`nerf::Trainer`]) and the fast preset's ([`nerf::fast::FastTrainer`]).

use anyhow::Result;

use crate::engine::{NonFinite, StepError, Train};

/// A NeRF trainer's error as the loop sees it.
fn nerf_step_error(e: nerf::Error) -> StepError {
    match e {
        nerf::Error::NonFinite { what, step } => StepError::NonFinite(NonFinite {
            step,
            message: format!("step {step}: the {what} is not finite"),
            persisting: format!("step {step}: the {what} is still not finite"),
        }),
        other => StepError::Other(other.into()),
    }
}

/// `Train` for a NeRF trainer: both have the same methods.
macro_rules! nerf_train {
    ($t:ty) => {
        impl Train for $t {
            type Snapshot = nerf::Snapshot;

            fn step(&mut self) -> std::result::Result<f64, StepError> {
                <$t>::step(self).map(|s| s.psnr).map_err(nerf_step_error)
            }

            fn skip_step(&mut self) {
                <$t>::skip_step(self)
            }

            fn step_count(&self) -> u64 {
                <$t>::step_count(self)
            }

            fn set_lr_scale(&mut self, scale: f64) -> Result<()> {
                Ok(<$t>::set_lr_scale(self, scale)?)
            }

            fn lr_words(&self, scale: f64) -> String {
                format!("x{scale}")
            }

            fn params_finite(&self) -> bool {
                <$t>::params_finite(self)
            }

            fn snapshot(&self) -> nerf::Snapshot {
                <$t>::snapshot(self)
            }

            fn snapshot_step(snapshot: &nerf::Snapshot) -> u64 {
                snapshot.step()
            }

            fn restore(&mut self, snapshot: &nerf::Snapshot) -> Result<()> {
                Ok(<$t>::restore(self, snapshot)?)
            }

            fn num_params(&self) -> usize {
                self.field().num_params()
            }

            fn inject_nan_loss_at(&mut self, steps: Vec<u64>) {
                <$t>::inject_nan_loss_at(self, steps)
            }
        }
    };
}

nerf_train!(nerf::Trainer);
nerf_train!(nerf::fast::FastTrainer);

impl Train for field2d::Trainer {
    type Snapshot = field2d::Snapshot;

    fn step(&mut self) -> std::result::Result<f64, StepError> {
        match field2d::Trainer::step(self) {
            Ok(s) => Ok(s.psnr),
            Err(
                e @ (field2d::Error::Diverged { step, .. }
                | field2d::Error::NonFiniteGradient { step, .. }),
            ) => Err(StepError::NonFinite(NonFinite {
                step,
                message: e.to_string(),
                persisting: format!("{e}, still"),
            })),
            Err(other) => Err(StepError::Other(other.into())),
        }
    }

    fn skip_step(&mut self) {
        field2d::Trainer::skip_step(self)
    }

    fn step_count(&self) -> u64 {
        self.steps_done()
    }

    fn set_lr_scale(&mut self, scale: f64) -> Result<()> {
        Ok(field2d::Trainer::set_lr_scale(self, scale)?)
    }

    fn lr_words(&self, _scale: f64) -> String {
        format!("{:e}", self.adam().config.lr)
    }

    fn params_finite(&self) -> bool {
        field2d::Trainer::params_finite(self)
    }

    fn snapshot(&self) -> field2d::Snapshot {
        field2d::Trainer::snapshot(self)
    }

    fn snapshot_step(snapshot: &field2d::Snapshot) -> u64 {
        snapshot.step()
    }

    fn restore(&mut self, snapshot: &field2d::Snapshot) -> Result<()> {
        Ok(field2d::Trainer::restore(self, snapshot)?)
    }

    fn num_params(&self) -> usize {
        self.model().num_params()
    }

    fn inject_nan_loss_at(&mut self, steps: Vec<u64>) {
        field2d::Trainer::inject_nan_loss_at(self, steps)
    }
}
