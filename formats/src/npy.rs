//! `.npy` arrays (NumPy's format, version 1.0) of float32, for raw per-pixel data such as the
//! depth and opacity of rendered frames: `numpy.load` reads them as they are.

use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::{Error, Result};

/// The bytes of a version-1.0 `.npy` file holding `data`, little-endian float32 in C order, of
/// shape `shape`: the magic, the header dict padded with spaces to a multiple of 64 bytes and
/// ended by a newline (as NumPy writes it), then the values.
///
/// Errors: the element count of `shape` is not `data.len()`, or a value is NaN or infinite
/// (nothing non-finite is written to disk).
///
/// ```
/// let bytes = formats::npy_f32_bytes(&[2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
/// assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
/// let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
/// assert_eq!((10 + header_len) % 64, 0);
/// let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
/// assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"));
/// assert_eq!(bytes.len(), 10 + header_len + 6 * 4);
/// ```
pub fn npy_f32_bytes(shape: &[usize], data: &[f32]) -> Result<Vec<u8>> {
    let count = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| Error::input(format!("npy shape {shape:?} overflows")))?;
    if count != data.len() {
        return Err(Error::input(format!(
            "npy shape {shape:?} holds {count} values, got {}",
            data.len()
        )));
    }
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(Error::input(format!(
            "value {i} is {} (not finite)",
            data[i]
        )));
    }
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {tuple}, }}");
    // Magic (6) + version (2) + header length (2) + header, a multiple of 64, ending in '\n'.
    let total = (10 + header.len() + 1).div_ceil(64) * 64;
    header.extend(std::iter::repeat_n(' ', total - 10 - header.len() - 1));
    header.push('\n');
    let header_len = u16::try_from(header.len())
        .map_err(|_| Error::input(format!("npy shape {shape:?} makes too long a header")))?;
    let mut bytes = Vec::with_capacity(total + 4 * data.len());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&header_len.to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    Ok(bytes)
}

/// Writes `data` of shape `shape` as a float32 `.npy` file ([`npy_f32_bytes`]), atomically;
/// on an error nothing is written.
pub fn write_npy_f32(path: impl AsRef<Path>, shape: &[usize], data: &[f32]) -> Result<()> {
    let path = path.as_ref();
    let bytes = npy_f32_bytes(shape, data).map_err(|e| e.at(path))?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(bytes: &[u8]) -> &str {
        let n = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        std::str::from_utf8(&bytes[10..10 + n]).unwrap()
    }

    #[test]
    fn the_header_is_aligned_and_the_values_follow_little_endian() {
        for shape in [
            vec![0],
            vec![1],
            vec![7],
            vec![3, 5],
            vec![2, 3, 4],
            vec![100, 200],
        ] {
            let n: usize = shape.iter().product();
            let data: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 - 3.0).collect();
            let bytes = npy_f32_bytes(&shape, &data).unwrap();
            let h = header(&bytes);
            assert_eq!((10 + h.len()) % 64, 0, "{h:?}");
            assert!(h.ends_with('\n'), "{h:?}");
            let want = match shape.len() {
                1 => format!("'shape': ({},), }}", shape[0]),
                _ => format!(
                    "'shape': ({}), }}",
                    shape
                        .iter()
                        .map(|d| d.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            assert!(h.contains(&want), "{h:?} lacks {want:?}");
            let body = &bytes[10 + h.len()..];
            assert_eq!(body.len(), 4 * n);
            let back: Vec<f32> = body
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            assert_eq!(back, data);
        }
    }

    #[test]
    fn a_wrong_count_or_a_non_finite_value_is_refused_and_nothing_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("depth.npy");
        let e = write_npy_f32(&path, &[2, 2], &[1.0; 3])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("depth.npy") && e.contains("holds 4 values, got 3"),
            "{e}"
        );
        let e = write_npy_f32(&path, &[2], &[1.0, f32::NAN])
            .unwrap_err()
            .to_string();
        assert!(e.contains("value 1 is NaN"), "{e}");
        assert!(npy_f32_bytes(&[usize::MAX, 2], &[]).is_err());
        assert!(!path.exists());
    }
}
