//! Shape and value checks shared by the public functions.
//!
//! The hot kernels check values on the fly (a few compares per sample, fused into the loop
//! that reads them) and only report *whether* something was wrong; the functions here then
//! find the first offending element sequentially, so the error is the same whatever the
//! thread count.

use crate::Error;

pub(crate) const NON_NEG: &str = "finite and >= 0";
pub(crate) const FINITE: &str = "finite";

/// `true` when `x` is finite and `>= 0` (false for NaN).
#[inline(always)]
pub(crate) fn non_neg(x: f32) -> bool {
    (0.0..=f32::MAX).contains(&x)
}

/// `true` when `x` is finite (false for NaN).
#[inline(always)]
pub(crate) fn finite(x: f32) -> bool {
    (-f32::MAX..=f32::MAX).contains(&x)
}

/// The number of rays of a `[rays, samples]` array.
pub(crate) fn rays_of(name: &'static str, len: usize, samples: usize) -> Result<usize, Error> {
    if samples == 0 {
        return Err(Error::ZeroSamples);
    }
    let rays = len / samples;
    if rays * samples != len {
        return Err(Error::NotWholeRays { name, len, samples });
    }
    Ok(rays)
}

pub(crate) fn check_len(
    name: &'static str,
    got: usize,
    expected: usize,
    shape: &'static str,
) -> Result<(), Error> {
    if got == expected {
        Ok(())
    } else {
        Err(Error::Length {
            name,
            got,
            expected,
            shape,
        })
    }
}

/// The first element of `xs` for which `ok` fails, as an error.
pub(crate) fn check_values(
    name: &'static str,
    xs: &[f32],
    ok: fn(f32) -> bool,
    requirement: &'static str,
) -> Result<(), Error> {
    match xs.iter().position(|&x| !ok(x)) {
        None => Ok(()),
        Some(index) => Err(Error::Value {
            name,
            index,
            value: xs[index],
            requirement,
        }),
    }
}
