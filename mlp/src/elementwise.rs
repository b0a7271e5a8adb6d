//! The fused elementwise passes around the matrix products (private).
//!
//! Forward: `y <- act(y)` in one pass over a chunk of rows that the GEMM has just written (so it
//! is still in cache), for the activations the GEMM's epilogue does not apply (sigmoid,
//! softplus; bias and ReLU are fused into the GEMM). Backward: `g <- g * act'(y)` together with the column sums of the
//! result (the bias gradient), again in one pass. The backward splits its rows into fixed blocks of
//! [`SUB_ROWS`] rows processed in parallel with rayon; the column sums are kept per block (in
//! `f64`) and reduced in block order, so the result does not depend on the number of threads.

use crate::activation::Activation;
use rayon::prelude::*;

/// Rows per parallel block of an elementwise pass (also the granularity of the bias-gradient
/// partial sums).
pub(crate) const SUB_ROWS: usize = 128;

/// Elements per parallel block of the forward activation pass.
const BLOCK_ELEMS: usize = 1 << 13;

/// Below this many elements a pass runs on the calling thread (rayon's overhead would dominate).
const PAR_MIN_ELEMS: usize = 1 << 15;

/// Number of [`SUB_ROWS`] blocks covering `rows` rows.
pub(crate) fn blocks(rows: usize) -> usize {
    rows.div_ceil(SUB_ROWS)
}

fn activation_block(act: Activation, blk: &mut [f32]) {
    match act {
        Activation::Identity => {}
        Activation::Relu => blk.iter_mut().for_each(|v| *v = v.max(0.0)),
        a => blk.iter_mut().for_each(|v| *v = a.apply(*v)),
    }
}

/// `y <- act(y)` elementwise (the bias is added by the GEMM's epilogue).
pub(crate) fn activation_in_place(act: Activation, y: &mut [f32]) {
    if act == Activation::Identity {
        return;
    }
    if y.len() >= PAR_MIN_ELEMS {
        y.par_chunks_mut(BLOCK_ELEMS)
            .for_each(|blk| activation_block(act, blk));
    } else {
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

/// `g <- g * act'(y)` elementwise (g, y: [rows, w]), and `colsum += sum over rows of g`.
///
/// `partials` is scratch of at least `blocks(rows) * w` values.
pub(crate) fn activation_grad_colsum(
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
    let rows = g.len() / w;
    let nb = blocks(rows);
    let partials = &mut partials[..nb * w];
    if g.len() >= PAR_MIN_ELEMS {
        g.par_chunks_mut(SUB_ROWS * w)
            .zip(y.par_chunks(SUB_ROWS * w))
            .zip(partials.par_chunks_mut(w))
            .for_each(|((g, y), p)| grad_block(act, g, y, p));
    } else {
        g.chunks_mut(SUB_ROWS * w)
            .zip(y.chunks(SUB_ROWS * w))
            .zip(partials.chunks_mut(w))
            .for_each(|((g, y), p)| grad_block(act, g, y, p));
    }
    for p in partials.chunks_exact(w) {
        for (c, &v) in colsum.iter_mut().zip(p) {
            *c += v;
        }
    }
}
