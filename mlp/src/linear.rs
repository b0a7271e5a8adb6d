//! A dense layer `y = x W + b` and its backward.
//!
//! Shapes: x: [n, in], W: [in, out] row-major, b: \[out\], y: [n, out]. The layer owns no storage:
//! its parameters are a slice `[W (in * out values, row-major), b (out values)]`, usually a view
//! into an MLP's one flat parameter buffer. Its forward cache is the input `x` itself
//! (borrowed: [`LinearCache`]).
//!
//! Backward, for `grad_y = dL/dy`: `dW += x^T grad_y`, `db += colsum(grad_y)` (added into the
//! gradient buffer) and `grad_x = grad_y W^T` (overwritten).

use crate::error::{check_len, Error};
use crate::gemm::{sgemm, sgemm_tn_accumulate, sgemm_with, Epilogue, MatRef};
use rand::Rng;

/// The shape of a dense layer `y = x W + b`, x: [n, inputs], W: [inputs, outputs].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Linear {
    /// `in`: features of each input row.
    pub inputs: usize,
    /// `out`: features of each output row.
    pub outputs: usize,
}

/// What [`Linear::backward`] needs from the forward: the input rows (borrowed, not copied).
#[derive(Clone, Copy, Debug)]
pub struct LinearCache<'x> {
    /// The input x: [n, in].
    pub x: &'x [f32],
    /// The number of rows n.
    pub n: usize,
}

impl Linear {
    /// A layer `inputs -> outputs`; both must be >= 1.
    pub fn new(inputs: usize, outputs: usize) -> Result<Self, Error> {
        if inputs == 0 {
            return Err(Error::ZeroWidth { index: 0 });
        }
        if outputs == 0 {
            return Err(Error::ZeroWidth { index: 1 });
        }
        Ok(Linear { inputs, outputs })
    }

    /// Number of parameters: `in * out + out`.
    pub fn num_params(&self) -> usize {
        self.inputs * self.outputs + self.outputs
    }

    /// The bound of PyTorch's default initialisation, `1 / sqrt(in)`.
    ///
    /// `nn.Linear` draws W with `kaiming_uniform_(a = sqrt(5))`, whose bound is
    /// `gain * sqrt(3 / fan_in)` with `gain = sqrt(2 / (1 + a^2)) = sqrt(1/3)`, i.e.
    /// `1 / sqrt(fan_in)`; and b from `U(-1/sqrt(fan_in), 1/sqrt(fan_in))`.
    pub fn init_bound(&self) -> f32 {
        1.0 / (self.inputs as f32).sqrt()
    }

    /// Fills `params` (`[W, b]`, [`Linear::num_params`] values) with PyTorch's default
    /// initialisation: every value ~ `U(-1/sqrt(in), 1/sqrt(in))`, W first (row-major), then b.
    pub fn init(&self, rng: &mut impl Rng, params: &mut [f32]) -> Result<(), Error> {
        check_len("linear params", params.len(), self.num_params())?;
        init_uniform(rng, params, self.init_bound());
        Ok(())
    }

    /// The weight W: [in, out] within `params` (which must hold [`Linear::num_params`]
    /// values).
    pub fn weight<'p>(&self, params: &'p [f32]) -> Result<&'p [f32], Error> {
        check_len("linear params", params.len(), self.num_params())?;
        Ok(&params[..self.inputs * self.outputs])
    }

    /// The bias b: \[out\] within `params` (which must hold [`Linear::num_params`] values).
    pub fn bias<'p>(&self, params: &'p [f32]) -> Result<&'p [f32], Error> {
        check_len("linear params", params.len(), self.num_params())?;
        Ok(&params[self.inputs * self.outputs..])
    }

    /// Forward `y = x W + b`, x: [n, in], returning y: [n, out] and the cache (x, borrowed).
    ///
    /// ```
    /// use mlp::Linear;
    /// let layer = Linear::new(2, 1)?;
    /// // W = [[1], [2]], b = [0.5]: y = 1 * 3 + 2 * 4 + 0.5 = 11.5
    /// let params = [1.0, 2.0, 0.5];
    /// let (y, _cache) = layer.forward(&params, &[3.0, 4.0], 1)?;
    /// assert_eq!(y, vec![11.5]);
    /// # Ok::<(), mlp::Error>(())
    /// ```
    pub fn forward<'x>(
        &self,
        params: &[f32],
        x: &'x [f32],
        n: usize,
    ) -> Result<(Vec<f32>, LinearCache<'x>), Error> {
        let mut y = vec![0.0; n * self.outputs];
        self.forward_into(params, x, n, &mut y)?;
        Ok((y, LinearCache { x, n }))
    }

    /// Forward into a given output y: [n, out] (overwritten).
    pub fn forward_into(
        &self,
        params: &[f32],
        x: &[f32],
        n: usize,
        y: &mut [f32],
    ) -> Result<(), Error> {
        check_len("linear params", params.len(), self.num_params())?;
        check_len("linear input x", x.len(), n * self.inputs)?;
        check_len("linear output y", y.len(), n * self.outputs)?;
        if n == 0 {
            return Ok(());
        }
        let (w, b) = params.split_at(self.inputs * self.outputs);
        sgemm_with(
            1.0,
            MatRef::row_major(x, n, self.inputs),
            MatRef::row_major(w, self.inputs, self.outputs),
            0.0,
            y,
            Epilogue {
                bias: Some(b),
                relu: false,
            },
        );
        Ok(())
    }

    /// Backward: adds `x^T grad_y` to the weight part and `colsum(grad_y)` to the bias part of
    /// `grads` (`[dW, db]`, [`Linear::num_params`] values), and if asked writes
    /// `grad_x = grad_y W^T`: [n, in].
    pub fn backward(
        &self,
        params: &[f32],
        cache: &LinearCache<'_>,
        grad_y: &[f32],
        grads: &mut [f32],
        grad_x: Option<&mut [f32]>,
    ) -> Result<(), Error> {
        let n = cache.n;
        check_len("linear params", params.len(), self.num_params())?;
        check_len("linear grads", grads.len(), self.num_params())?;
        check_len("linear cached x", cache.x.len(), n * self.inputs)?;
        check_len("linear grad_y", grad_y.len(), n * self.outputs)?;
        if let Some(gx) = &grad_x {
            check_len("linear grad_x", gx.len(), n * self.inputs)?;
        }
        if n == 0 {
            return Ok(());
        }
        let (gw, gb) = grads.split_at_mut(self.inputs * self.outputs);
        sgemm_tn_accumulate(
            MatRef::row_major(cache.x, n, self.inputs),
            MatRef::row_major(grad_y, n, self.outputs),
            gw,
        );
        add_column_sums(grad_y, self.outputs, gb);
        if let Some(gx) = grad_x {
            sgemm(
                1.0,
                MatRef::row_major(grad_y, n, self.outputs),
                MatRef::row_major(
                    &params[..self.inputs * self.outputs],
                    self.inputs,
                    self.outputs,
                )
                .t(),
                0.0,
                gx,
            );
        }
        Ok(())
    }
}

/// Every value of `out` ~ U(-bound, bound).
pub(crate) fn init_uniform(rng: &mut impl Rng, out: &mut [f32], bound: f32) {
    for v in out.iter_mut() {
        *v = rng.gen_range(-bound..=bound);
    }
}

/// `out[j] += sum_r g[r, j]`, accumulated in f64 (g: [rows, w]).
fn add_column_sums(g: &[f32], w: usize, out: &mut [f32]) {
    let mut acc = vec![0f64; w];
    for row in g.chunks_exact(w) {
        for (a, &v) in acc.iter_mut().zip(row) {
            *a += v as f64;
        }
    }
    for (o, a) in out.iter_mut().zip(acc) {
        *o = (*o as f64 + a) as f32;
    }
}
