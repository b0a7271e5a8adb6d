//! Shape and value checks shared by the encodings (public boundaries validate, hot loops trust).

use rayon::prelude::*;

use crate::Error;

/// Values per parallel task when scanning for non-finite inputs.
const SCAN_CHUNK: usize = 1 << 14;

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
