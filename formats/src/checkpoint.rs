//! Model checkpoints as safetensors: named f32 tensors with shapes plus string metadata.
//!
//! The file is a standard safetensors file (8-byte little-endian header length, a JSON header
//! with `dtype`, `shape`, `data_offsets` per tensor and a `__metadata__` map of strings, then
//! the raw little-endian data), so Python reads it with
//! `safetensors.numpy.load_file("checkpoint.safetensors")` and its metadata with
//! `safetensors.safe_open(path, "np").metadata()`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::atomic::write_atomic;
use crate::error::{Error, Result};

/// The metadata key under which a run stores its JSON configuration, by convention.
pub const CONFIG_KEY: &str = "config";

/// A borrowed tensor to save: `data` is row-major with `shape.iter().product()` elements.
#[derive(Debug, Clone, Copy)]
pub struct TensorRef<'a> {
    /// Unique name, e.g. `"layers.0.weight"`.
    pub name: &'a str,
    /// Dimensions, outermost first (`[]` for a scalar).
    pub shape: &'a [usize],
    /// Values, row-major.
    pub data: &'a [f32],
}

/// An owned tensor read from a checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// Name in the file.
    pub name: String,
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Values, row-major.
    pub data: Vec<f32>,
}

/// A checkpoint read back: its tensors and its string metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// Tensors: in the order asked for by [`load_checkpoint`], by name for
    /// [`load_checkpoint_any`].
    pub tensors: Vec<Tensor>,
    /// The `__metadata__` map (empty when the file has none).
    pub metadata: BTreeMap<String, String>,
}

impl Checkpoint {
    /// The tensor called `name`, if present.
    pub fn tensor(&self, name: &str) -> Option<&Tensor> {
        self.tensors.iter().find(|t| t.name == name)
    }

    /// The JSON configuration stored under [`CONFIG_KEY`], if present.
    pub fn config(&self) -> Option<&str> {
        self.metadata.get(CONFIG_KEY).map(String::as_str)
    }
}

fn ckpt_err(path: &Path, tensor: Option<&str>, reason: impl Into<String>) -> Error {
    Error::Checkpoint {
        path: path.to_path_buf(),
        tensor: tensor.map(str::to_string),
        reason: reason.into(),
    }
}

fn first_non_finite(data: &[f32]) -> Option<(usize, f32)> {
    data.iter()
        .position(|v| !v.is_finite())
        .map(|i| (i, data[i]))
}

/// Save `tensors` and `metadata` (e.g. `[(CONFIG_KEY, config_json)]`) as a safetensors file,
/// atomically.
///
/// Refused, with nothing written: an empty or repeated tensor name, a data length that does
/// not match the shape, a NaN or infinite value (a diverged model is not worth resuming), a
/// repeated metadata key.
///
/// ```
/// use formats::{save_checkpoint, load_checkpoint, TensorRef, CONFIG_KEY};
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("checkpoint.safetensors");
/// let w = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0];
/// let t = [TensorRef { name: "w", shape: &[2, 3], data: &w }];
/// save_checkpoint(&path, &t, &[(CONFIG_KEY, r#"{"width":3}"#)]).unwrap();
/// let ck = load_checkpoint(&path, &[("w", &[2, 3])]).unwrap();
/// assert_eq!(ck.tensors[0].data, w);
/// assert_eq!(ck.config(), Some(r#"{"width":3}"#));
/// ```
pub fn save_checkpoint(
    path: impl AsRef<Path>,
    tensors: &[TensorRef<'_>],
    metadata: &[(&str, &str)],
) -> Result<()> {
    let path = path.as_ref();
    let mut buffers: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::with_capacity(tensors.len());
    for (i, t) in tensors.iter().enumerate() {
        if t.name.is_empty() {
            return Err(ckpt_err(
                path,
                None,
                format!("tensor {i} has an empty name"),
            ));
        }
        if tensors[..i].iter().any(|o| o.name == t.name) {
            return Err(ckpt_err(path, Some(t.name), "the name appears twice"));
        }
        let n: usize = t.shape.iter().product();
        if n != t.data.len() {
            return Err(ckpt_err(
                path,
                Some(t.name),
                format!("shape {:?} needs {n} values, got {}", t.shape, t.data.len()),
            ));
        }
        if let Some((j, v)) = first_non_finite(t.data) {
            return Err(ckpt_err(
                path,
                Some(t.name),
                format!("value {j} is {v}; refusing to save a non-finite model"),
            ));
        }
        let bytes: Vec<u8> = t.data.iter().flat_map(|v| v.to_le_bytes()).collect();
        buffers.push((t.name.to_string(), t.shape.to_vec(), bytes));
    }
    let mut meta = HashMap::new();
    for (k, v) in metadata {
        if meta.insert(k.to_string(), v.to_string()).is_some() {
            return Err(ckpt_err(
                path,
                None,
                format!("metadata key {k:?} appears twice"),
            ));
        }
    }
    let views = buffers
        .iter()
        .map(|(name, shape, bytes)| {
            safetensors::tensor::TensorView::new(Dtype::F32, shape.clone(), bytes)
                .map(|v| (name.as_str(), v))
                .map_err(|e| ckpt_err(path, Some(name), e.to_string()))
        })
        .collect::<Result<Vec<_>>>()?;
    let meta = if meta.is_empty() { None } else { Some(meta) };
    let bytes = safetensors::serialize(views, &meta).map_err(|e| Error::encode(path, e))?;
    write_atomic(path, &bytes)
}

/// Parse and validate the file; `expected: None` accepts any set of tensors.
fn load(path: &Path, expected: Option<&[(&str, &[usize])]>) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| {
        ckpt_err(
            path,
            None,
            format!("not a valid safetensors file (truncated or corrupt?): {e}"),
        )
    })?;
    let (_, header) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| ckpt_err(path, None, format!("unreadable header: {e}")))?;
    let metadata: BTreeMap<String, String> = header
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();

    let mut names: Vec<String> = st.names().into_iter().cloned().collect();
    names.sort();
    let wanted: Vec<(String, Option<Vec<usize>>)> = match expected {
        Some(list) => {
            for (i, (name, _)) in list.iter().enumerate() {
                if list[..i].iter().any(|(o, _)| o == name) {
                    return Err(Error::input(format!("tensor {name:?} is expected twice")));
                }
            }
            if let Some(extra) = names.iter().find(|n| !list.iter().any(|(e, _)| e == n)) {
                return Err(ckpt_err(
                    path,
                    Some(extra),
                    "the file holds this tensor but the model has no such parameter (a different model?)",
                ));
            }
            list.iter()
                .map(|(n, s)| (n.to_string(), Some(s.to_vec())))
                .collect()
        }
        None => names.iter().map(|n| (n.clone(), None)).collect(),
    };

    let mut tensors = Vec::with_capacity(wanted.len());
    for (name, shape) in wanted {
        let view = st.tensor(&name).map_err(|_| {
            ckpt_err(
                path,
                Some(&name),
                format!("missing (the file holds: {})", names.join(", ")),
            )
        })?;
        if view.dtype() != Dtype::F32 {
            return Err(ckpt_err(
                path,
                Some(&name),
                format!("dtype is {:?}, expected F32", view.dtype()),
            ));
        }
        if let Some(shape) = &shape {
            if view.shape() != shape.as_slice() {
                return Err(ckpt_err(
                    path,
                    Some(&name),
                    format!("shape is {:?}, expected {:?}", view.shape(), shape),
                ));
            }
        }
        let data: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if let Some((j, v)) = first_non_finite(&data) {
            return Err(ckpt_err(
                path,
                Some(&name),
                format!("value {j} is {v} (not finite)"),
            ));
        }
        tensors.push(Tensor {
            name,
            shape: view.shape().to_vec(),
            data,
        });
    }
    Ok(Checkpoint { tensors, metadata })
}

/// Load a checkpoint that must hold exactly the tensors `expected` (name and shape each),
/// all F32 and finite. Returns them in the order of `expected`.
///
/// Every failure is an [`Error::Checkpoint`] naming the file and, where it is about one
/// tensor, the tensor: unreadable file, not safetensors (e.g. truncated), a missing or
/// unexpected tensor, a wrong shape or dtype, a NaN or infinite value.
pub fn load_checkpoint(
    path: impl AsRef<Path>,
    expected: &[(&str, &[usize])],
) -> Result<Checkpoint> {
    let path = path.as_ref();
    load(path, Some(expected)).map_err(|e| e.at(path))
}

/// Read only the `__metadata__` map of a checkpoint (the 8-byte length and the JSON header,
/// not the tensors), e.g. to learn from a stored configuration which tensors to expect before
/// [`load_checkpoint`]. Errors name the file: unreadable, a header that is cut short or is not
/// JSON, metadata values that are not strings.
pub fn load_checkpoint_metadata(path: impl AsRef<Path>) -> Result<BTreeMap<String, String>> {
    use std::io::Read;
    let path = path.as_ref();
    let mut file = std::fs::File::open(path).map_err(|e| Error::io("read", path, e))?;
    let file_len = file
        .metadata()
        .map_err(|e| Error::io("read", path, e))?
        .len();
    let mut len = [0u8; 8];
    file.read_exact(&mut len).map_err(|_| {
        ckpt_err(
            path,
            None,
            "not a valid safetensors file (shorter than 8 bytes)",
        )
    })?;
    let n = u64::from_le_bytes(len);
    if n > file_len.saturating_sub(8) {
        return Err(ckpt_err(
            path,
            None,
            format!("not a valid safetensors file (truncated or corrupt?): a {n}-byte header in a {file_len}-byte file"),
        ));
    }
    let mut header = vec![0u8; n as usize];
    file.read_exact(&mut header)
        .map_err(|e| Error::io("read", path, e))?;
    let json: serde_json::Value = serde_json::from_slice(&header)
        .map_err(|e| ckpt_err(path, None, format!("unreadable header: {e}")))?;
    let mut out = BTreeMap::new();
    if let Some(meta) = json.get("__metadata__") {
        let map = meta
            .as_object()
            .ok_or_else(|| ckpt_err(path, None, "`__metadata__` is not a map"))?;
        for (k, v) in map {
            let v = v
                .as_str()
                .ok_or_else(|| ckpt_err(path, None, format!("metadata `{k}` is not a string")))?;
            out.insert(k.clone(), v.to_string());
        }
    }
    Ok(out)
}

/// Load every tensor of a checkpoint, whatever their names and shapes (sorted by name); the
/// dtype (F32) and finiteness are still checked. For inspection and tools.
pub fn load_checkpoint_any(path: impl AsRef<Path>) -> Result<Checkpoint> {
    load(path.as_ref(), None)
}
