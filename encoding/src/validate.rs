//! Shape and value checks shared by the encodings (public boundaries validate, hot loops trust).

use rayon::prelude::*;

use crate::Error;

/// Values per parallel task when scanning for non-finite inputs.
const SCAN_CHUNK: usize = 1 << 14;

/// The checks every [`Encoding::forward`](crate::Encoding::forward) makes: `x: [n, d]`,
/// `out: [n, od]`, `x` finite. Returns `n`.
pub(crate) fn forward_args(x: &[f32], d: usize, out: &[f32], od: usize) -> Result<usize, Error> {
    let n = rows("x", x, d)?;
    length("out", out, n, od)?;
    finite("x", x)?;
    Ok(n)
}

/// The checks every [`Encoding::backward`](crate::Encoding::backward) makes, in this order:
/// `x: [n, d]`, `grad_out: [n, od]`, `grad_params: [num_params]`, `grad_x: [n, d]` if given,
/// and `x` finite (also without `grad_x`, as the trait documents). Returns `n`.
pub(crate) fn backward_args(
    x: &[f32],
    d: usize,
    grad_out: &[f32],
    od: usize,
    grad_x: Option<&[f32]>,
    grad_params: &[f32],
    num_params: usize,
) -> Result<usize, Error> {
    let n = rows("x", x, d)?;
    length("grad_out", grad_out, n, od)?;
    if grad_params.len() != num_params {
        return Err(Error::ParamsLength {
            expected: num_params,
            got: grad_params.len(),
        });
    }
    if let Some(gx) = grad_x {
        length("grad_x", gx, n, d)?;
    }
    finite("x", x)?;
    Ok(n)
}

/// Runs `f(x_rows, g_rows, gx_rows)` over tasks of `rows_per_task` rows (`x: [n, d]`,
/// `g: [n, od]`, `gx: [n, d]`: the shape of a backward to the input), in parallel when there
/// is more than one task. Each row is computed on its own, so the result does not depend on
/// the thread count.
pub(crate) fn for_row_tasks_backward(
    x: &[f32],
    d: usize,
    g: &[f32],
    od: usize,
    gx: &mut [f32],
    rows_per_task: usize,
    f: impl Fn(&[f32], &[f32], &mut [f32]) + Sync + Send,
) {
    if x.len() <= rows_per_task * d {
        f(x, g, gx);
    } else {
        x.par_chunks(rows_per_task * d)
            .zip(g.par_chunks(rows_per_task * od))
            .zip(gx.par_chunks_mut(rows_per_task * d))
            .for_each(|((xc, gc), gxc)| f(xc, gc, gxc));
    }
}

/// A whole row-wise forward: the checks of [`forward_args`], then `f(x_rows, out_rows)` over
/// tasks of `rows_per_task` rows (`x: [n, d]`, `out: [n, od]`), in parallel when there is more
/// than one task. Each row is computed on its own, so the result does not depend on the thread
/// count.
pub(crate) fn run_forward(
    x: &[f32],
    d: usize,
    out: &mut [f32],
    od: usize,
    rows_per_task: usize,
    f: impl Fn(&[f32], &mut [f32]) + Sync + Send,
) -> Result<(), Error> {
    forward_args(x, d, out, od)?;
    if x.len() <= rows_per_task * d {
        f(x, out);
    } else {
        x.par_chunks(rows_per_task * d)
            .zip(out.par_chunks_mut(rows_per_task * od))
            .for_each(|(xc, oc)| f(xc, oc));
    }
    Ok(())
}

/// A whole backward of a parameter-free row-wise encoding: the checks of [`backward_args`]
/// (no parameters; `x` is checked finite with or without `grad_x`, as the trait documents: a
/// non-finite `x` is an error even when there is nothing to write), then, when `grad_x` is
/// given, `f(x_rows, grad_out_rows, grad_x_rows)` over [`for_row_tasks_backward`] of
/// `rows_per_task` rows.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_backward_to_x(
    x: &[f32],
    d: usize,
    grad_out: &[f32],
    od: usize,
    grad_x: Option<&mut [f32]>,
    grad_params: &[f32],
    rows_per_task: usize,
    f: impl Fn(&[f32], &[f32], &mut [f32]) + Sync + Send,
) -> Result<(), Error> {
    backward_args(x, d, grad_out, od, grad_x.as_deref(), grad_params, 0)?;
    if let Some(gx) = grad_x {
        for_row_tasks_backward(x, d, grad_out, od, gx, rows_per_task, f);
    }
    Ok(())
}

/// Inside the `impl Encoding` of a parameter-free encoding computed row by row by its methods
/// `forward_rows(x, out)` and `backward_rows(x, grad_out, grad_x)`: the trait's `forward` and
/// `backward`, by [`run_forward`] and [`run_backward_to_x`] over tasks of `$rows_per_task` rows
/// of `self.input_dim()` inputs and `self.output_dim()` outputs.
macro_rules! row_wise_forward_backward {
    ($rows_per_task:expr) => {
        fn forward(&self, x: &[f32], out: &mut [f32]) -> Result<(), $crate::Error> {
            let (d, od) = (self.input_dim(), self.output_dim());
            $crate::validate::run_forward(x, d, out, od, $rows_per_task, |xc, oc| {
                self.forward_rows(xc, oc)
            })
        }

        fn backward(
            &self,
            x: &[f32],
            grad_out: &[f32],
            grad_x: Option<&mut [f32]>,
            grad_params: &mut [f32],
        ) -> Result<(), $crate::Error> {
            let (d, od) = (self.input_dim(), self.output_dim());
            $crate::validate::run_backward_to_x(
                x,
                d,
                grad_out,
                od,
                grad_x,
                grad_params,
                $rows_per_task,
                |xc, gc, gxc| self.backward_rows(xc, gc, gxc),
            )
        }
    };
}
pub(crate) use row_wise_forward_backward;

/// Number of rows of `a` (named `name`) with rows of `width` values.
pub(crate) fn rows(name: &'static str, a: &[f32], width: usize) -> Result<usize, Error> {
    if width == 0 || !a.len().is_multiple_of(width) {
        return Err(Error::NotWholeRows {
            name,
            len: a.len(),
            width,
        });
    }
    Ok(a.len() / width)
}

/// Checks that `a` holds exactly `rows * width` values.
pub(crate) fn length(
    name: &'static str,
    a: &[f32],
    rows: usize,
    width: usize,
) -> Result<(), Error> {
    let expected = rows * width;
    if a.len() != expected {
        return Err(Error::WrongLength {
            name,
            expected,
            rows,
            width,
            got: a.len(),
        });
    }
    Ok(())
}

/// Checks that every value of `a` is finite; reports the first offender (deterministically,
/// whatever the thread count).
pub(crate) fn finite(name: &'static str, a: &[f32]) -> Result<(), Error> {
    let bad_chunk = if a.len() <= SCAN_CHUNK {
        a.iter().any(|v| !v.is_finite()).then_some(0)
    } else {
        a.par_chunks(SCAN_CHUNK)
            .position_first(|c| c.iter().any(|v| !v.is_finite()))
    };
    match bad_chunk {
        None => Ok(()),
        Some(c) => {
            let start = c * SCAN_CHUNK;
            let off = a[start..]
                .iter()
                .position(|v| !v.is_finite())
                .expect("chunk holds a non-finite value");
            Err(Error::NonFinite {
                name,
                index: start + off,
                value: a[start + off],
            })
        }
    }
}
