//! A small reader of `.npy` arrays (format versions 1-3) and of `.npz` archives of them.
//!
//! Only what NeRF data needs: C-order arrays of `u1`, `f4` and `f8`, either byte order.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The largest `.npy` member of an npz read (inflated), in bytes: 4 GiB, e.g. 1,000 images of
/// 1000 x 1000 RGB u8 would be 3 GB.
pub(crate) const MAX_MEMBER_BYTES: u64 = 4 << 30;

/// An array's element data.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Data {
    U8(Vec<u8>),
    F32(Vec<f32>),
    F64(Vec<f64>),
    /// A dtype this reader does not decode (its `descr` says which); callers refuse it by name.
    Other,
}

/// A decoded `.npy` array: its numpy `descr`, shape and data (C order).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Array {
    pub descr: String,
    pub shape: Vec<usize>,
    pub data: Data,
}

/// An npz archive read into memory: array name (without `.npy`) -> raw `.npy` bytes, decoded
/// on demand so that errors name the array.
pub(crate) struct Npz {
    path: PathBuf,
    entries: BTreeMap<String, Vec<u8>>,
}

impl Npz {
    /// Reads every `*.npy` member of the archive at `path`.
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let archive_err = |e: zip::result::ZipError| Error::Archive {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let mut zip = zip::ZipArchive::new(std::io::BufReader::new(file)).map_err(archive_err)?;
        let mut entries = BTreeMap::new();
        for i in 0..zip.len() {
            let mut member = zip.by_index(i).map_err(archive_err)?;
            let name = member.name().map_err(archive_err)?;
            let Some(key) = name.strip_suffix(".npy").map(str::to_owned) else {
                continue;
            };
            // The declared size is not trusted for the allocation (a corrupt or hostile
            // header may claim gigabytes): the buffer grows with the bytes actually inflated,
            // up to MAX_MEMBER_BYTES.
            if member.size() > MAX_MEMBER_BYTES {
                return Err(Error::Archive {
                    path: path.to_path_buf(),
                    reason: format!(
                        "member `{key}` declares {} bytes, more than the limit of {MAX_MEMBER_BYTES}",
                        member.size()
                    ),
                });
            }
            let mut bytes = Vec::with_capacity((member.size() as usize).min(1 << 20));
            (&mut member)
                .take(MAX_MEMBER_BYTES + 1)
                .read_to_end(&mut bytes)
                .map_err(|e| Error::Archive {
                    path: path.to_path_buf(),
                    reason: format!("member `{key}`: {e}"),
                })?;
            if bytes.len() as u64 > MAX_MEMBER_BYTES {
                return Err(Error::Archive {
                    path: path.to_path_buf(),
                    reason: format!(
                        "member `{key}` inflates to more than the limit of {MAX_MEMBER_BYTES} bytes"
                    ),
                });
            }
            entries.insert(key, bytes);
        }
        Ok(Self {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// The archive's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the archive holds array `key`.
    pub fn contains(&self, key: &str) -> bool {
        self.entries.contains_key(key)
    }

    /// Decodes array `key`; [`Error::MissingKey`] if absent, [`Error::Npy`] if malformed.
    pub fn array(&self, key: &str) -> Result<Array> {
        let bytes = self.entries.get(key).ok_or_else(|| Error::MissingKey {
            path: self.path.clone(),
            key: key.to_owned(),
            available: self.entries.keys().cloned().collect::<Vec<_>>().join(", "),
        })?;
        parse_npy(bytes).map_err(|reason| Error::Npy {
            path: self.path.clone(),
            key: key.to_owned(),
            reason,
        })
    }
}

/// Parses one `.npy` file image. The error is a reason in words.
pub(crate) fn parse_npy(bytes: &[u8]) -> std::result::Result<Array, String> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("missing the \\x93NUMPY magic".into());
    }
    let major = bytes[6];
    let (header_len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10usize),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated header".into());
            }
            let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (n as usize, 12)
        }
        v => return Err(format!("unsupported format version {v}")),
    };
    let header = bytes
        .get(start..start.saturating_add(header_len))
        .ok_or("truncated header")?;
    let header = std::str::from_utf8(header).map_err(|_| "header is not text")?;
    let descr = dict_value(header, "descr")?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"').to_owned();
    if dict_value(header, "fortran_order")? != "False" {
        return Err("Fortran-order arrays are not supported".into());
    }
    let shape = parse_shape(&dict_value(header, "shape")?)?;
    // Checked: a header may claim a shape whose element count overflows.
    let count = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| format!("shape {shape:?} has more elements than memory can hold"))?;
    let body = &bytes[start + header_len..];

    let (little, kind) = match descr.as_bytes().first() {
        Some(b'<') | Some(b'|') | Some(b'=') => (true, &descr[1..]),
        Some(b'>') => (false, &descr[1..]),
        _ => (true, descr.as_str()),
    };
    let size = match kind {
        "u1" => 1,
        "f4" => 4,
        "f8" => 8,
        // Any other type: report the dtype and let the caller refuse it by name.
        _ => {
            return Ok(Array {
                descr,
                shape,
                data: Data::Other,
            })
        }
    };
    // Checked before anything is allocated: the data must be in the file.
    if count.checked_mul(size).is_none_or(|n| body.len() < n) {
        return Err(format!(
            "truncated data: {} bytes for {count} elements of {size} bytes (shape {shape:?})",
            body.len()
        ));
    }
    let body = &body[..count * size];
    let data = match kind {
        "f4" => Data::F32(
            body.chunks_exact(4)
                .map(|c| {
                    let b = [c[0], c[1], c[2], c[3]];
                    if little {
                        f32::from_le_bytes(b)
                    } else {
                        f32::from_be_bytes(b)
                    }
                })
                .collect(),
        ),
        "f8" => Data::F64(
            body.chunks_exact(8)
                .map(|c| {
                    let b: [u8; 8] = c.try_into().expect("chunk of 8");
                    if little {
                        f64::from_le_bytes(b)
                    } else {
                        f64::from_be_bytes(b)
                    }
                })
                .collect(),
        ),
        _ => Data::U8(body.to_vec()),
    };
    Ok(Array { descr, shape, data })
}

/// The raw text of `'key': value` in a numpy header dict (value up to the next top-level comma).
fn dict_value(header: &str, key: &str) -> std::result::Result<String, String> {
    let pat_a = format!("'{key}'");
    let pat_b = format!("\"{key}\"");
    let at = header
        .find(&pat_a)
        .or_else(|| header.find(&pat_b))
        .ok_or_else(|| format!("header has no `{key}`"))?;
    let rest = &header[at + pat_a.len()..];
    let rest = rest
        .trim_start()
        .strip_prefix(':')
        .ok_or_else(|| format!("header `{key}` has no value"))?
        .trim_start();
    let mut depth = 0i32;
    for (i, c) in rest.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ',' | '}' if depth == 0 => return Ok(rest[..i].trim().to_owned()),
            _ => {}
        }
    }
    Err(format!("header `{key}` is unterminated"))
}

/// Parses a Python tuple of integers: `()`, `(3,)`, `(100, 4, 4)`.
fn parse_shape(s: &str) -> std::result::Result<Vec<usize>, String> {
    let inner = s
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("shape `{s}` is not a tuple"))?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| {
            p.parse()
                .map_err(|_| format!("shape `{s}` is not integers"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy(descr: &str, shape: &str, body: &[u8]) -> Vec<u8> {
        let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(h.len() as u16).to_le_bytes());
        out.extend_from_slice(h.as_bytes());
        out.extend_from_slice(body);
        out
    }

    #[test]
    fn parses_f8_matrix_and_scalar() {
        let body: Vec<u8> = [1.0f64, 2.0, 3.0, 4.0]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let a = parse_npy(&npy("<f8", "(2, 2)", &body)).unwrap();
        assert_eq!(a.shape, vec![2, 2]);
        assert_eq!(a.data, Data::F64(vec![1.0, 2.0, 3.0, 4.0]));
        let s = parse_npy(&npy("<f8", "()", &2.5f64.to_le_bytes())).unwrap();
        assert!(s.shape.is_empty());
        assert_eq!(s.data, Data::F64(vec![2.5]));
    }

    #[test]
    fn parses_big_endian_f4_and_u1() {
        let a = parse_npy(&npy(">f4", "(1,)", &1.5f32.to_be_bytes())).unwrap();
        assert_eq!(a.data, Data::F32(vec![1.5]));
        let b = parse_npy(&npy("|u1", "(3,)", &[0, 128, 255])).unwrap();
        assert_eq!(b.data, Data::U8(vec![0, 128, 255]));
    }

    #[test]
    fn refuses_truncated_data_and_bad_magic() {
        let err = parse_npy(&npy("<f8", "(2,)", &[0u8; 9])).unwrap_err();
        assert!(err.contains("truncated data"), "{err}");
        assert!(parse_npy(b"PK\x03\x04 not npy")
            .unwrap_err()
            .contains("magic"));
    }

    #[test]
    fn reports_unknown_dtype_without_data() {
        let a = parse_npy(&npy("<i8", "(1,)", &[0u8; 8])).unwrap();
        assert_eq!((a.descr.as_str(), a.data), ("<i8", Data::Other));
    }
}
