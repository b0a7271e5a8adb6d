//! The fused elementwise passes around the matrix products (private), run on the calling
//! thread: the network runs one task per chunk of rows in parallel, and each task calls these.
//!
//! Forward: `y <- act(y)` in one pass over a chunk of rows that the GEMM has just written (so it
//! is still in cache), for the activations the GEMM's epilogue does not apply (sigmoid,
//! softplus; bias and ReLU are fused into the GEMM). Backward: `g <- g * act'(y)` together with
//! the column sums of the result (the bias gradient), again in one pass, in fixed blocks of
//! [`SUB_ROWS`] rows whose partial sums (in `f64`) are added in block order.

use crate::activation::Activation;

/// Rows per block of the backward pass (the granularity of the bias-gradient partial sums).
pub(crate) const SUB_ROWS: usize = 128;

fn activation_block(act: Activation, blk: &mut [f32]) {
    match act {
        Activation::Identity => {}
        Activation::Relu => blk.iter_mut().for_each(|v| *v = v.max(0.0)),
        a => blk.iter_mut().for_each(|v| *v = a.apply(*v)),
    }
}

/// `y <- act(y)` elementwise (the bias is added by the GEMM's epilogue).
pub(crate) fn activation_in_place_serial(act: Activation, y: &mut [f32]) {
    if act != Activation::Identity {
        activation_block(act, y);
    }
}

#[inline(always)]
fn grad_rows(g: &mut [f32], y: &[f32], partial: &mut [f64], d: impl Fn(f32, f32) -> f32) {
    let w = partial.len();
    partial.fill(0.0);
    for (grow, yrow) in g.chunks_exact_mut(w).zip(y.chunks_exact(w)) {
        for ((gv, &yv), p) in grow.iter_mut().zip(yrow).zip(partial.iter_mut()) {
            let v = d(*gv, yv);
            *gv = v;
            *p += v as f64;
        }
    }
}

fn grad_block(act: Activation, g: &mut [f32], y: &[f32], partial: &mut [f64]) {
    match act {
        Activation::Identity => grad_rows(g, y, partial, |g, _| g),
        Activation::Relu => grad_rows(g, y, partial, |g, y| if y > 0.0 { g } else { 0.0 }),
        Activation::Sigmoid => grad_rows(g, y, partial, |g, y| g * (y * (1.0 - y))),
        a => grad_rows(g, y, partial, |g, y| g * a.derivative_from_output(y)),
    }
}

/// `g <- g * act'(y)` elementwise (g, y: [rows, w]), and `colsum += sum over rows of g`, by
/// blocks of [`SUB_ROWS`] rows whose partial sums are added in block order.
///
/// `partials` is scratch of at least `w` values.
pub(crate) fn activation_grad_colsum_serial(
    act: Activation,
    g: &mut [f32],
    y: &[f32],
    w: usize,
    partials: &mut [f64],
    colsum: &mut [f64],
) {
    if w == 0 {
        return;
    }
    let partial = &mut partials[..w];
    for (g, y) in g.chunks_mut(SUB_ROWS * w).zip(y.chunks(SUB_ROWS * w)) {
        grad_block(act, g, y, partial);
        for (c, &v) in colsum.iter_mut().zip(partial.iter()) {
            *c += v;
        }
    }
}
