//! The field's hyper-parameters and their validation.

use encoding::MAX_FREQS;
use mlp::{Activation, MlpConfig};
use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Everything that defines a fit: the model (`freqs`, `width`, `depth`), the optimiser (`lr`),
/// the batch and the seed. Serialisable (`config.json` of a run).
///
/// The model is a positional encoding of the 2D coordinate with `freqs` frequencies
/// (`2 (1 + 2 freqs)` features, the raw coordinate included) followed by an MLP of `depth`
/// linear layers: `depth - 1` hidden layers of `width` units with ReLU, then a linear layer
/// to 3 with a sigmoid. The spec ([`FieldConfig::spec`]) is `L = 10`, Linear 42-256, 256-256,
/// 256-256, 256-3.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldConfig {
    /// Number of positional-encoding frequencies `L` (0 = the raw coordinate only), at most
    /// [`encoding::MAX_FREQS`].
    pub freqs: usize,
    /// Units of each hidden layer (>= 1).
    pub width: usize,
    /// Number of linear layers (>= 1; 1 is a linear map of the encoding to the colour).
    pub depth: usize,
    /// Adam's learning rate (finite, > 0); the other Adam settings are PyTorch's defaults.
    pub lr: f32,
    /// Pixels per training step (>= 1).
    pub batch: usize,
    /// Seed of the initialisation and of the pixel sampler.
    pub seed: u64,
}

impl Default for FieldConfig {
    /// [`FieldConfig::spec`].
    fn default() -> Self {
        FieldConfig::spec()
    }
}

impl FieldConfig {
    /// The course's settings: `L = 10`, 4 layers of width 256, lr 1e-2, 10,000 pixels a step,
    /// seed 0.
    pub fn spec() -> Self {
        FieldConfig {
            freqs: 10,
            width: 256,
            depth: 4,
            lr: 1e-2,
            batch: 10_000,
            seed: 0,
        }
    }

    /// The same config with another number of frequencies.
    pub fn with_freqs(mut self, freqs: usize) -> Self {
        self.freqs = freqs;
        self
    }

    /// The same config with another hidden width.
    pub fn with_width(mut self, width: usize) -> Self {
        self.width = width;
        self
    }

    /// The same config with another number of linear layers.
    pub fn with_depth(mut self, depth: usize) -> Self {
        self.depth = depth;
        self
    }

    /// The same config with another learning rate.
    pub fn with_lr(mut self, lr: f32) -> Self {
        self.lr = lr;
        self
    }

    /// The same config with another batch size.
    pub fn with_batch(mut self, batch: usize) -> Self {
        self.batch = batch;
        self
    }

    /// The same config with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Checks every value's domain: `freqs <= MAX_FREQS`, `width >= 1`, `depth >= 1`,
    /// `batch >= 1`, `lr` finite and > 0.
    ///
    /// ```
    /// use field2d::FieldConfig;
    /// let err = FieldConfig::spec().with_lr(-1.0).validate().unwrap_err();
    /// assert_eq!(err.to_string(), "lr must be finite and > 0, got -1");
    /// ```
    pub fn validate(&self) -> Result<(), Error> {
        if self.freqs > MAX_FREQS {
            return Err(Error::config(
                "freqs",
                format!("at most {MAX_FREQS}"),
                self.freqs,
            ));
        }
        if self.width == 0 {
            return Err(Error::config("width", ">= 1", 0));
        }
        if self.depth == 0 {
            return Err(Error::config("depth", ">= 1", 0));
        }
        if self.batch == 0 {
            return Err(Error::config("batch", ">= 1", 0));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::config("lr", "finite and > 0", self.lr));
        }
        Ok(())
    }

    /// Features of the encoded coordinate: `2 (1 + 2 freqs)` (42 for `L = 10`).
    pub fn encoded_dims(&self) -> usize {
        2 * (1 + 2 * self.freqs)
    }

    /// The layer widths `[encoded, width x (depth - 1), 3]`.
    pub fn widths(&self) -> Vec<usize> {
        let mut w = Vec::with_capacity(self.depth + 1);
        w.push(self.encoded_dims());
        w.extend(std::iter::repeat_n(
            self.width,
            self.depth.saturating_sub(1),
        ));
        w.push(3);
        w
    }

    /// The MLP's configuration: [`FieldConfig::widths`], ReLU hidden, sigmoid output, no
    /// skips, initialised from `seed`.
    pub fn mlp_config(&self) -> MlpConfig {
        MlpConfig::new(self.widths())
            .with_hidden(Activation::Relu)
            .with_output(Activation::Sigmoid)
            .with_seed(self.seed)
    }

    /// Number of parameters of the model, `sum_l (in_l + 1) out_l` (143,363 for the spec:
    /// `43 * 256 + 2 * 257 * 256 + 257 * 3`).
    pub fn num_params(&self) -> usize {
        self.widths().windows(2).map(|p| (p[0] + 1) * p[1]).sum()
    }
}
