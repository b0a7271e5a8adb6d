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

/// Columns per strip of [`grad_rows`]: their f64 sums stay in registers over the block's rows.
const STRIP: usize = 16;

/// `g <- d(g, y)` and `partial[j] = sum over rows of g[., j]` (from zero, rows in order) for a
/// block of rows. Column strips of [`STRIP`] run over all the block's rows with their sums in
/// registers (rather than row by row through the `partial` array in memory): the same additions
/// in the same order, so the same bits.
#[inline(always)]
fn grad_rows(g: &mut [f32], y: &[f32], partial: &mut [f64], d: impl Fn(f32, f32) -> f32) {
    let w = partial.len();
    let rows = g.len() / w;
    let strips = w / STRIP;
    for s in 0..strips {
        let j0 = s * STRIP;
        let mut acc = [0.0f64; STRIP];
        for r in 0..rows {
            let gr: &mut [f32; STRIP] = (&mut g[r * w + j0..r * w + j0 + STRIP])
                .try_into()
                .expect("STRIP values");
            let yr: &[f32; STRIP] = y[r * w + j0..r * w + j0 + STRIP]
                .try_into()
                .expect("STRIP values");
            for c in 0..STRIP {
                let v = d(gr[c], yr[c]);
                gr[c] = v;
                acc[c] += v as f64;
            }
        }
        partial[j0..j0 + STRIP].copy_from_slice(&acc);
    }
    for j in strips * STRIP..w {
        let mut acc = 0.0f64;
        for r in 0..rows {
            let v = d(g[r * w + j], y[r * w + j]);
            g[r * w + j] = v;
            acc += v as f64;
        }
        partial[j] = acc;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The plain row-by-row form of the backward pass (what [`grad_rows`] reorders).
    fn reference(act: Activation, g: &mut [f32], y: &[f32], w: usize, colsum: &mut [f64]) {
        for (gb, yb) in g.chunks_mut(SUB_ROWS * w).zip(y.chunks(SUB_ROWS * w)) {
            let mut partial = vec![0.0f64; w];
            for (grow, yrow) in gb.chunks_exact_mut(w).zip(yb.chunks_exact(w)) {
                for j in 0..w {
                    let v = match act {
                        Activation::Relu => {
                            if yrow[j] > 0.0 {
                                grow[j]
                            } else {
                                0.0
                            }
                        }
                        Activation::Sigmoid => grow[j] * (yrow[j] * (1.0 - yrow[j])),
                        _ => grow[j],
                    };
                    grow[j] = v;
                    partial[j] += v as f64;
                }
            }
            for (c, p) in colsum.iter_mut().zip(&partial) {
                *c += p;
            }
        }
    }

    #[test]
    fn column_strips_give_the_bits_of_the_row_by_row_pass() {
        for &(rows, w) in &[(300, 256), (129, 37), (5, 3), (260, 64), (128, 16), (1, 1)] {
            for act in [Activation::Relu, Activation::Sigmoid, Activation::Identity] {
                let mut s = 7u64 + (rows * w) as u64;
                let mut next = || {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
                };
                let g0: Vec<f32> = (0..rows * w).map(|_| next()).collect();
                let y: Vec<f32> = (0..rows * w).map(|_| next().abs() - 0.3).collect();
                let (mut g1, mut g2) = (g0.clone(), g0);
                let (mut c1, mut c2) = (vec![0.5f64; w], vec![0.5f64; w]);
                let mut partials = vec![0.0f64; w];
                activation_grad_colsum_serial(act, &mut g1, &y, w, &mut partials, &mut c1);
                reference(act, &mut g2, &y, w, &mut c2);
                let bad = g1
                    .iter()
                    .zip(&g2)
                    .position(|(a, b)| a.to_bits() != b.to_bits());
                assert_eq!(
                    bad,
                    None,
                    "{act:?} rows={rows} w={w}: {:?}",
                    bad.map(|i| (g1[i], g2[i]))
                );
                assert!(c1.iter().zip(&c2).all(|(a, b)| a.to_bits() == b.to_bits()));
                assert!(
                    rows * w < 10 || c1.iter().any(|&c| c != 0.5),
                    "{act:?}: no-op"
                );
            }
        }
    }
}
