//! Version-1 `.npy` arrays: the magic, a header padded to 64 bytes, then the data as given.

/// The text of the Python tuple of `shape`: `()`, `(3,)`, `(2, 4, 4)`.
fn tuple(shape: &[usize]) -> String {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    }
}

/// A version-1 `.npy` of `descr` (e.g. `<f8`) whose header states `shape` as the text of a
/// Python tuple (e.g. `(2, 4, 4)`, or anything else: the header is not checked), followed by
/// `body`. The header is padded with spaces and a newline to a multiple of 64 bytes.
pub fn npy_raw(descr: &str, shape: &str, body: &[u8]) -> Vec<u8> {
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    npy_header_text(&h, body)
}

/// A version-1 `.npy` whose header is the text `header`, exactly (any text: e.g. garbage),
/// followed by `body`.
pub fn npy_header_text(header: &str, body: &[u8]) -> Vec<u8> {
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(body);
    out
}

/// A version-1 `.npy` of `descr` (e.g. `|u1`, `<f8`) and `shape` holding `body` (the data's
/// length is not checked against the shape, so truncated and absurd arrays can be written).
pub fn npy(descr: &str, shape: &[usize], body: &[u8]) -> Vec<u8> {
    npy_raw(descr, &tuple(shape), body)
}

/// A `.npy` of little-endian f64 values (`<f8`).
pub fn npy_f64(shape: &[usize], v: &[f64]) -> Vec<u8> {
    let body: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    npy("<f8", shape, &body)
}

/// A `.npy` of little-endian f32 values (`<f4`).
pub fn npy_f32(shape: &[usize], v: &[f32]) -> Vec<u8> {
    let body: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    npy("<f4", shape, &body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_padded_to_64_bytes_and_state_the_shape() {
        for shape in [&[][..], &[3], &[2, 4, 4]] {
            let b = npy("|u1", shape, &[7]);
            let n = u16::from_le_bytes([b[8], b[9]]) as usize;
            assert_eq!((10 + n) % 64, 0);
            assert_eq!(b[10 + n - 1], b'\n');
            assert_eq!(*b.last().unwrap(), 7);
        }
        let h = String::from_utf8(npy_f64(&[3], &[1.0, 2.0, 3.0])[10..74].to_vec()).unwrap();
        assert!(h.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }"));
        assert_eq!(npy_f32(&[], &[1.5]).len(), 128 + 4);
    }
}
