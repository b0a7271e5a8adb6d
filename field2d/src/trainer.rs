//! The training loop: sample a batch of pixels, encode, forward, MSE, backward, Adam.

use encoding::Encoding;
use image::RgbImage;
use mlp::{Adam, AdamConfig, Cache};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::FieldConfig;
use crate::error::Error;
use crate::model::Field2d;
use crate::sampler::PixelSampler;
use crate::target::{sum_sq_diff, Target};

/// The ChaCha stream of the pixel sampler (the MLP's initialisation draws from stream 0 of the
/// same seed).
const SAMPLER_STREAM: u64 = 1;

/// What one training step measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepStats {
    /// Steps taken so far, this one included (1 after the first).
    pub step: u64,
    /// The batch MSE before the update: mean over the `batch * 3` values, as PyTorch's
    /// `MSELoss()`.
    pub loss: f64,
    /// The batch PSNR in dB, `-10 log10(loss)`.
    pub psnr: f64,
}

/// The parameters and optimiser state of a fit at one step, copied out, to go back to when its
/// steps keep failing ([`Trainer::snapshot`], [`Trainer::restore`]).
#[derive(Clone, Debug)]
pub struct Snapshot {
    step: u64,
    params: Vec<f32>,
    adam: Adam,
}

impl Snapshot {
    /// The step the snapshot was taken at.
    pub fn step(&self) -> u64 {
        self.step
    }
}

/// A fit in progress: the target, the model, Adam, the pixel sampler and every buffer a step
/// needs, allocated once (a step allocates nothing).
///
/// One [`Trainer::step`]:
///
/// ```text
/// batch of B pixels (xy: [B, 2], rgb: [B, 3])   PixelSampler, seeded
/// gamma = PE_L(xy): [B, 2 (1 + 2L)]             encoding
/// pred = sigmoid(MLP(gamma)): [B, 3]            forward_train
/// loss = (1 / 3B) sum (pred - rgb)^2            MSE, f64
/// dL/dpred = 2 (pred - rgb) / 3B -> backward -> Adam (lr, betas 0.9, 0.999, eps 1e-8)
/// ```
///
/// The same config (seed included) and thread count give bit-identical results.
#[derive(Clone, Debug)]
pub struct Trainer {
    target: Target,
    model: Field2d,
    adam: Adam,
    sampler: PixelSampler,
    encoded: Vec<f32>,
    cache: Cache,
    grads: Vec<f32>,
    grad_out: Vec<f32>,
    step: u64,
    nan_steps: Vec<u64>,
}

impl Trainer {
    /// A fresh fit of `config` to an 8-bit RGB image.
    ///
    /// Errors: an empty image, an invalid config.
    pub fn new(image: &RgbImage, config: FieldConfig) -> Result<Trainer, Error> {
        Trainer::from_target(Target::from_rgb(image)?, config)
    }

    /// A fresh fit of `config` to a target. The model is initialised from
    /// `ChaCha8Rng::seed_from_u64(seed)` (stream 0), the sampler draws from stream 1 of the
    /// same seed.
    ///
    /// Errors: an invalid config.
    pub fn from_target(target: Target, config: FieldConfig) -> Result<Trainer, Error> {
        let model = Field2d::new(&config)?;
        let adam = Adam::new(AdamConfig::with_lr(config.lr), model.num_params())?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(SAMPLER_STREAM);
        let sampler = PixelSampler::from_rng(target.width(), target.height(), config.batch, rng)?;
        let b = config.batch;
        Ok(Trainer {
            encoded: vec![0.0; b * model.mlp().input_width()],
            grads: model.mlp().zero_grads(),
            grad_out: vec![0.0; 3 * b],
            cache: Cache::new(),
            step: 0,
            nan_steps: Vec::new(),
            target,
            model,
            adam,
            sampler,
        })
    }

    /// One training step (see the type's docs); returns the step number and the batch loss
    /// and PSNR measured before the update.
    ///
    /// Errors: [`Error::Diverged`] if the loss is not finite, [`Error::NonFiniteGradient`] if a
    /// gradient is not (the parameters and the optimiser are then left as they were; the next
    /// step draws a new batch).
    pub fn step(&mut self) -> Result<StepStats, Error> {
        let n = self.sampler.batch();
        let batch = self.sampler.sample(&self.target)?;
        self.model
            .encoding()
            .forward(batch.coords, &mut self.encoded)?;
        let mlp = self.model.mlp();
        let pred = mlp.forward_train(&self.encoded, n, &mut self.cache)?;
        let mut loss = mlp::mse_chunk(pred, batch.colors, 3 * n, &mut self.grad_out)?;
        if self.nan_steps.contains(&(self.step + 1)) {
            loss = f64::NAN;
        }
        if !loss.is_finite() {
            return Err(Error::Diverged {
                step: self.step + 1,
                loss,
            });
        }
        self.grads.fill(0.0);
        mlp.backward(&mut self.cache, &self.grad_out, &mut self.grads, None)?;
        if !self.grads.iter().all(|g| g.is_finite()) {
            return Err(Error::NonFiniteGradient {
                step: self.step + 1,
                loss,
            });
        }
        self.adam
            .step(self.model.mlp_mut().params_mut(), &self.grads)?;
        self.step += 1;
        Ok(StepStats {
            step: self.step,
            loss,
            psnr: metrics::psnr_from_mse(loss).unwrap_or(f64::NAN),
        })
    }

    /// Test hook: the loss of these 1-based steps is taken as NaN (to exercise the guard of
    /// `nerf fit-image`; its hidden `--inject-nan-steps`).
    #[doc(hidden)]
    pub fn inject_nan_loss_at(&mut self, steps: Vec<u64>) {
        self.nan_steps = steps;
    }

    /// Passes over a step that failed (its parameters and optimiser are as they were): the
    /// count goes on, so that a run's budget of steps includes the skipped ones.
    pub fn skip_step(&mut self) {
        self.step += 1;
    }

    /// The parameters and optimiser state now.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            step: self.step,
            params: self.params().to_vec(),
            adam: self.adam.clone(),
        }
    }

    /// Goes back to the parameters and the optimiser's moments and step count of `snapshot`,
    /// keeping the step count of the fit and the learning rate it has now.
    ///
    /// Errors: a snapshot of a model of another size.
    pub fn restore(&mut self, snapshot: &Snapshot) -> Result<(), Error> {
        let params = self.model.mlp_mut().params_mut();
        if params.len() != snapshot.params.len() || self.adam.m.len() != snapshot.adam.m.len() {
            return Err(Error::config(
                "snapshot",
                "taken from a model of this size",
                snapshot.params.len(),
            ));
        }
        params.copy_from_slice(&snapshot.params);
        self.adam.m.copy_from_slice(&snapshot.adam.m);
        self.adam.v.copy_from_slice(&snapshot.adam.v);
        self.adam.t = snapshot.adam.t;
        Ok(())
    }

    /// Sets Adam's learning rate to `scale` times the configured one (a guard backing off).
    ///
    /// Errors: a scale outside (0, 1].
    pub fn set_lr_scale(&mut self, scale: f64) -> Result<(), Error> {
        if !(scale > 0.0 && scale <= 1.0) {
            return Err(Error::config("learning-rate scale", "in (0, 1]", scale));
        }
        self.adam.config.lr = (self.config().lr as f64 * scale) as f32;
        Ok(())
    }

    /// Whether every parameter is finite.
    pub fn params_finite(&self) -> bool {
        self.params().iter().all(|v| v.is_finite())
    }

    /// Steps taken so far (skipped ones included).
    pub fn steps_done(&self) -> u64 {
        self.step
    }

    /// The model's image at the training resolution, `[h, w, 3]`, computed in chunks of rows
    /// with the inference forward (see [`Field2d::render`]).
    pub fn reconstruct(&self) -> Vec<f32> {
        self.model
            .render(self.target.width(), self.target.height())
            .expect("the target's size was validated (>= 1 x 1) at construction")
    }

    /// The full-image MSE of the model against the target over all `h * w * 3` values
    /// (f64), computed chunk by chunk without holding the whole reconstruction.
    pub fn mse_full(&self) -> f64 {
        let (w, h) = (self.target.width(), self.target.height());
        let data = self.target.data();
        let mut sum = 0.0;
        self.model
            .render_chunks(w, h, |v0, colors| {
                let start = v0 as usize * w as usize * 3;
                sum += sum_sq_diff(colors, &data[start..start + colors.len()]);
            })
            .expect("the target's size was validated (>= 1 x 1) at construction");
        sum / data.len() as f64
    }

    /// The full-image PSNR in dB, `-10 log10(mse_full)` ([`metrics::psnr_from_mse`]; NaN for
    /// a non-finite MSE).
    pub fn psnr_full(&self) -> f64 {
        metrics::psnr_from_mse(self.mse_full()).unwrap_or(f64::NAN)
    }

    /// The model.
    pub fn model(&self) -> &Field2d {
        &self.model
    }

    /// The model, mutable (e.g. to load parameters from a checkpoint).
    pub fn model_mut(&mut self) -> &mut Field2d {
        &mut self.model
    }

    /// The parameters, flat (see [`Field2d::tensors`] for names and shapes).
    pub fn params(&self) -> &[f32] {
        self.model.params()
    }

    /// The optimiser (its moments and step count, for a checkpoint).
    pub fn adam(&self) -> &Adam {
        &self.adam
    }

    /// The optimiser, mutable (to restore its state or change the learning rate).
    pub fn adam_mut(&mut self) -> &mut Adam {
        &mut self.adam
    }

    /// The config the fit was started with.
    pub fn config(&self) -> &FieldConfig {
        self.model.config()
    }

    /// The target image.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// The pixel sampler (its last batch is the one the last step trained on).
    pub fn sampler(&self) -> &PixelSampler {
        &self.sampler
    }
}
