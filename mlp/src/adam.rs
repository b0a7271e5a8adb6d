//! Adam (Kingma & Ba 2015) with bias correction, over one flat parameter buffer.
//!
//! For step `t = 1, 2, ...` and each parameter, with `g` its gradient (plus
//! `weight_decay * p`, PyTorch's L2 form, when the decay is > 0):
//!
//! ```text
//! m <- beta1 m + (1 - beta1) g
//! v <- beta2 v + (1 - beta2) g^2
//! p <- p - (lr / (1 - beta1^t)) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
//! ```
//!
//! the formula of `torch.optim.Adam` (its default single-tensor update: `denom = sqrt(v) /
//! sqrt(bias_correction2) + eps`, `p -= step_size * (m / denom)` with `step_size = lr /
//! bias_correction1`), with the bias corrections and the step size computed in f64 and the
//! per-element arithmetic in f32. It agrees with PyTorch to f32 rounding, not bit for bit:
//! PyTorch updates `m` with `lerp` (`m + (1 - beta1) (g - m)`) where this uses
//! `beta1 m + (1 - beta1) g`, and its betas are f64 Python floats where these are f32. The
//! state (`m`, `v`, `t`) is public so a checkpoint can save and restore it; [`Adam::step`]
//! checks that `m`, `v`, the parameters and the gradients all have the same length.

use rayon::prelude::*;

use crate::error::{check_len, Error};

/// Elements per parallel block of an Adam step.
const BLOCK: usize = 1 << 14;

/// Adam's hyper-parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    /// Learning rate (> 0).
    pub lr: f32,
    /// Decay of the first moment, in [0, 1).
    pub beta1: f32,
    /// Decay of the second moment, in [0, 1).
    pub beta2: f32,
    /// Added to the denominator (> 0).
    pub eps: f32,
    /// L2 penalty added to the gradient (>= 0).
    pub weight_decay: f32,
}

impl Default for AdamConfig {
    /// PyTorch's defaults: lr 1e-3, betas (0.9, 0.999), eps 1e-8, no weight decay.
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }
}

impl AdamConfig {
    /// The defaults with another learning rate.
    pub fn with_lr(lr: f32) -> Self {
        AdamConfig {
            lr,
            ..AdamConfig::default()
        }
    }

    /// Checks every hyper-parameter's domain.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |what, requirement, value: f32| {
            Err(Error::InvalidParameter {
                what,
                requirement,
                value: value as f64,
            })
        };
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("Adam lr", "finite and > 0", self.lr);
        }
        if !(0.0..1.0).contains(&self.beta1) {
            return bad("Adam beta1", "in [0, 1)", self.beta1);
        }
        if !(0.0..1.0).contains(&self.beta2) {
            return bad("Adam beta2", "in [0, 1)", self.beta2);
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return bad("Adam eps", "finite and > 0", self.eps);
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad("Adam weight_decay", "finite and >= 0", self.weight_decay);
        }
        Ok(())
    }
}

/// The optimiser and its state.
#[derive(Clone, Debug)]
pub struct Adam {
    /// Hyper-parameters (the learning rate may be changed between steps, for a schedule).
    pub config: AdamConfig,
    /// First moments, one per parameter.
    pub m: Vec<f32>,
    /// Second moments, one per parameter.
    pub v: Vec<f32>,
    /// Steps taken so far.
    pub t: u64,
}

impl Adam {
    /// A fresh optimiser for `num_params` parameters (moments zero, `t = 0`).
    pub fn new(config: AdamConfig, num_params: usize) -> Result<Adam, Error> {
        config.validate()?;
        Ok(Adam {
            config,
            m: vec![0.0; num_params],
            v: vec![0.0; num_params],
            t: 0,
        })
    }

    /// Restores a saved state; `m` and `v` must have the same length.
    pub fn from_state(config: AdamConfig, m: Vec<f32>, v: Vec<f32>, t: u64) -> Result<Adam, Error> {
        config.validate()?;
        check_len("Adam v", v.len(), m.len())?;
        Ok(Adam { config, m, v, t })
    }

    /// One step: updates `params` in place from `grads`; `params`, `grads`, `m` and `v` must
    /// all have the same length (an error otherwise, before anything changes).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) -> Result<(), Error> {
        self.config.validate()?;
        check_len("Adam grads", grads.len(), params.len())?;
        check_len("Adam first moments m", self.m.len(), params.len())?;
        check_len("Adam second moments v", self.v.len(), params.len())?;
        self.t += 1;
        let c = self.config;
        let t = self.t.min(i32::MAX as u64) as i32;
        let bc1 = 1.0 - (c.beta1 as f64).powi(t);
        let bc2 = 1.0 - (c.beta2 as f64).powi(t);
        let step_size = (c.lr as f64 / bc1) as f32;
        let sqrt_bc2 = bc2.sqrt() as f32;
        let (b1, b2, eps, wd) = (c.beta1, c.beta2, c.eps, c.weight_decay);
        params
            .par_chunks_mut(BLOCK)
            .zip(grads.par_chunks(BLOCK))
            .zip(self.m.par_chunks_mut(BLOCK))
            .zip(self.v.par_chunks_mut(BLOCK))
            .for_each(|(((p, g), m), v)| {
                for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m).zip(v) {
                    let g = if wd > 0.0 { g + wd * *p } else { g };
                    *m = b1 * *m + (1.0 - b1) * g;
                    *v = b2 * *v + (1.0 - b2) * g * g;
                    *p -= step_size * (*m / (v.sqrt() / sqrt_bc2 + eps));
                }
            });
        Ok(())
    }
}
