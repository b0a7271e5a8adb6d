//! The [`Encoding`] trait that every encoding implements.

use crate::{validate, Error};

/// An input encoding `f: R^input_dim -> R^output_dim`, applied row by row to a batch, with its
/// backward and (optionally) trainable parameters.
///
/// Arrays are contiguous row-major `f32`: `x: [n, input_dim]`, `out: [n, output_dim]`.
/// Parameter-free encodings (the positional encoding) keep the default `num_params`, `params`
/// and `params_mut`; parametric ones (a hash grid) expose their flat parameter vector so an
/// optimiser can step it, and *add* their parameter gradients into a caller-owned buffer in
/// [`backward`](Encoding::backward), so gradients of several chunks of a batch accumulate.
///
/// The trait is object safe: `Box<dyn Encoding>` works.
pub trait Encoding: Send + Sync {
    /// Width `d` of an input row.
    fn input_dim(&self) -> usize;

    /// Width of an output row.
    fn output_dim(&self) -> usize;

    /// Number of trainable parameters (0 for parameter-free encodings).
    fn num_params(&self) -> usize {
        0
    }

    /// The trainable parameters, `[num_params]`.
    fn params(&self) -> &[f32] {
        &[]
    }

    /// The trainable parameters, mutable, `[num_params]` (for the optimiser).
    fn params_mut(&mut self) -> &mut [f32] {
        &mut []
    }

    /// Encodes a batch: `x: [n, input_dim]` -> `out: [n, output_dim]` (overwritten).
    ///
    /// Errors: `x.len()` not a multiple of `input_dim`, `out.len() != n * output_dim`, or a
    /// non-finite value in `x`.
    fn forward(&self, x: &[f32], out: &mut [f32]) -> Result<(), Error>;

    /// Backward of [`forward`](Encoding::forward) at the same `x`.
    ///
    /// `grad_out: [n, output_dim]` is dL/d(out). If `grad_x` is given (`[n, input_dim]`), it is
    /// *overwritten* with dL/dx. dL/d(params) is *added* into `grad_params: [num_params]` (an
    /// empty slice for parameter-free encodings).
    ///
    /// Errors: any length mismatch, or a non-finite value in `x`.
    fn backward(
        &self,
        x: &[f32],
        grad_out: &[f32],
        grad_x: Option<&mut [f32]>,
        grad_params: &mut [f32],
    ) -> Result<(), Error>;

    /// Encodes a batch into a new array: `x: [n, input_dim]` -> `[n, output_dim]`.
    fn encode(&self, x: &[f32]) -> Result<Vec<f32>, Error> {
        let n = validate::rows("x", x, self.input_dim())?;
        let mut out = vec![0.0; n * self.output_dim()];
        self.forward(x, &mut out)?;
        Ok(out)
    }
}
