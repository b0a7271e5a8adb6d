//! Checkpoints: `checkpoint.safetensors` (the parameters of the three networks, named
//! `trunk.layers.0.weight` ..., and the Adam moments `optim.trunk.m` ...) plus `config.json`
//! (the [`NerfConfig`]), both written atomically. The safetensors metadata repeats the
//! configuration and holds the step count and each optimiser's step, so the one file is
//! enough to resume.

use std::path::{Path, PathBuf};

use formats::{load_checkpoint, save_checkpoint, write_json_atomic, TensorRef, CONFIG_KEY};
use mlp::{Adam, AdamConfig};

use crate::config::NerfConfig;
use crate::error::{Error, Result};
use crate::field::RadianceField;
use crate::train::Trainer;

/// File name of the parameters inside a run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
/// File name of the configuration inside a run directory.
pub const CONFIG_FILE: &str = "config.json";
/// The `format` metadata value of the checkpoints this crate writes.
pub const FORMAT: &str = "nerf-rs/radiance-field/1";

const NETS: [&str; 3] = ["trunk", "head", "colour"];

/// A checkpoint read back.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The configuration it was trained with.
    pub config: NerfConfig,
    /// The field with its trained parameters.
    pub field: RadianceField,
    /// The optimisers of the trunk, head and colour networks.
    pub adams: [Adam; 3],
    /// Steps taken.
    pub step: u64,
}

/// Writes `dir/checkpoint.safetensors` and `dir/config.json` (the [`NerfConfig`]) for a
/// trainer (atomically: a reader sees the old file or the new one, never a mix).
pub fn save(dir: impl AsRef<Path>, trainer: &Trainer) -> Result<()> {
    save_with_config_json(dir, trainer, trainer.config())
}

/// [`save`] with another `config.json`: any value that holds the run's settings (a caller's
/// run description with the [`NerfConfig`] flattened in, for example). The checkpoint's own
/// metadata always holds the [`NerfConfig`].
pub fn save_with_config_json(
    dir: impl AsRef<Path>,
    trainer: &Trainer,
    config_file: &impl serde::Serialize,
) -> Result<()> {
    save_parts(
        dir,
        trainer.config(),
        trainer.field(),
        trainer.adams(),
        trainer.step_count(),
        config_file,
    )
}

/// [`save_with_config_json`] from the parts.
pub fn save_parts(
    dir: impl AsRef<Path>,
    config: &NerfConfig,
    field: &RadianceField,
    adams: &[Adam],
    step: u64,
    config_file: &impl serde::Serialize,
) -> Result<()> {
    let dir = dir.as_ref();
    if adams.len() != NETS.len() {
        return Err(Error::config(
            "optimisers",
            "one a network (3)",
            adams.len(),
        ));
    }
    let nets = field.networks();
    let tensors_info = field.tensors();
    let shapes: Vec<Vec<usize>> = (0..3).map(|i| vec![nets[i].1.num_params()]).collect();
    let moment_names: Vec<(String, String)> = NETS
        .iter()
        .map(|n| (format!("optim.{n}.m"), format!("optim.{n}.v")))
        .collect();
    let mut tensors: Vec<TensorRef> = tensors_info
        .iter()
        .map(|(i, t)| TensorRef {
            name: &t.name,
            shape: &t.shape,
            data: &nets[*i].1.params()[t.range.clone()],
        })
        .collect();
    for i in 0..3 {
        tensors.push(TensorRef {
            name: &moment_names[i].0,
            shape: &shapes[i],
            data: &adams[i].m,
        });
        tensors.push(TensorRef {
            name: &moment_names[i].1,
            shape: &shapes[i],
            data: &adams[i].v,
        });
    }
    let config_json = serde_json::to_string(config).map_err(|e| Error::ConfigFile {
        path: dir.join(CONFIG_FILE),
        source: e,
    })?;
    let step_s = step.to_string();
    let adam_t: Vec<String> = adams.iter().map(|a| a.t.to_string()).collect();
    let metadata = [
        ("format", FORMAT),
        (CONFIG_KEY, config_json.as_str()),
        ("step", step_s.as_str()),
        ("optim.trunk.t", adam_t[0].as_str()),
        ("optim.head.t", adam_t[1].as_str()),
        ("optim.colour.t", adam_t[2].as_str()),
    ];
    save_checkpoint(dir.join(CHECKPOINT_FILE), &tensors, &metadata)?;
    write_json_atomic(dir.join(CONFIG_FILE), config_file)?;
    Ok(())
}

/// The checkpoint file of a run directory (or the path itself if it names a file).
pub fn checkpoint_path(dir_or_file: &Path) -> PathBuf {
    if dir_or_file.is_file() {
        dir_or_file.to_path_buf()
    } else {
        dir_or_file.join(CHECKPOINT_FILE)
    }
}

/// Reads a run directory's checkpoint (the configuration from its metadata, which
/// `config.json` repeats for people and tools). Every tensor's name, shape and finiteness is
/// checked against the configuration.
pub fn load(dir_or_file: impl AsRef<Path>) -> Result<Loaded> {
    let path = checkpoint_path(dir_or_file.as_ref());
    // The header only, to know the architecture and so the tensors to expect.
    let header: Header<NerfConfig> = read_header(&path, FORMAT, |c: &NerfConfig| c.validate())?;
    let config = header.config.clone();
    // Before anything is allocated: a configuration the file cannot hold (a corrupt or
    // edited `config`, e.g. width 4096 and depth 4096) is refused from its size.
    header.check_capacity(spec_min_values(&config.model))?;
    let meta_u64 = |key: &str| header.u64(key);
    let step = meta_u64("step")?;
    let mut field = RadianceField::new(&config.model)?;
    let infos = field.tensors();
    let nums: Vec<usize> = field
        .networks()
        .iter()
        .map(|(_, n)| n.num_params())
        .collect();
    let moment_shapes: Vec<[usize; 1]> = nums.iter().map(|&n| [n]).collect();
    let moment_names: Vec<(String, String)> = NETS
        .iter()
        .map(|n| (format!("optim.{n}.m"), format!("optim.{n}.v")))
        .collect();
    let mut expected: Vec<(&str, &[usize])> = infos
        .iter()
        .map(|(_, t)| (t.name.as_str(), t.shape.as_slice()))
        .collect();
    for i in 0..3 {
        expected.push((&moment_names[i].0, &moment_shapes[i]));
        expected.push((&moment_names[i].1, &moment_shapes[i]));
    }
    let ck = load_checkpoint(&path, &expected)?;
    {
        let params = field.params_mut();
        let mut params: Vec<&mut [f32]> = params.into_iter().collect();
        for (k, (i, t)) in infos.iter().enumerate() {
            params[*i][t.range.clone()].copy_from_slice(&ck.tensors[k].data);
        }
    }
    let base = infos.len();
    let mut adams = Vec::with_capacity(3);
    for (i, net) in NETS.iter().enumerate() {
        let m = ck.tensors[base + 2 * i].data.clone();
        let v = ck.tensors[base + 2 * i + 1].data.clone();
        let t = meta_u64(&format!("optim.{net}.t"))?;
        adams.push(Adam::from_state(
            AdamConfig::with_lr(config.train.lr),
            m,
            v,
            t,
        )?);
    }
    let adams: [Adam; 3] = adams.try_into().expect("three optimisers");
    Ok(Loaded {
        config,
        field,
        adams,
        step,
    })
}

/// A configuration read from a checkpoint that needs more than this many bytes of tensors is
/// checked against the file's size before anything is allocated (64 MiB).
pub const CAPACITY_SLACK_BYTES: u64 = 64 << 20;

/// A checkpoint's header read for loading: its metadata, whose `format` was checked, and the
/// configuration parsed from its `config` entry and validated.
pub(crate) struct Header<C> {
    /// The checkpoint file.
    pub path: PathBuf,
    /// Every metadata entry.
    pub metadata: std::collections::BTreeMap<String, String>,
    /// The configuration.
    pub config: C,
    /// The file's length in bytes.
    pub file_len: u64,
}

impl<C> Header<C> {
    /// A [`Error::Checkpoint`] about this file.
    pub fn bad(&self, reason: String) -> Error {
        Error::Checkpoint {
            path: self.path.clone(),
            reason,
        }
    }

    /// Refuses a configuration whose tensors (`values` f32 values at least: parameters and the
    /// two Adam moments) need more than [`CAPACITY_SLACK_BYTES`] and cannot fit in the file,
    /// before any of them is allocated. (A smaller mismatch is left to the tensor-by-tensor
    /// check, whose message names the tensor and both shapes.)
    pub fn check_capacity(&self, values: u128) -> Result<()> {
        let bytes = values.saturating_mul(4);
        if bytes > self.file_len as u128 && bytes > CAPACITY_SLACK_BYTES as u128 {
            return Err(self.bad(format!(
                "its configuration needs at least {values} values ({bytes} bytes), but the file has {} bytes (truncated or corrupt, or written with another configuration?)",
                self.file_len
            )));
        }
        Ok(())
    }

    /// The metadata entry `key` as an integer.
    pub fn u64(&self, key: &str) -> Result<u64> {
        self.metadata
            .get(key)
            .ok_or_else(|| self.bad(format!("no `{key}` metadata")))?
            .parse::<u64>()
            .map_err(|e| self.bad(format!("metadata `{key}` is not an integer: {e}")))
    }
}

/// Reads the header of the checkpoint at `path`: its `format` must be `format`, and its
/// `config` must parse as a `C` that `validate` accepts.
pub(crate) fn read_header<C: serde::de::DeserializeOwned>(
    path: &Path,
    format: &str,
    validate: impl Fn(&C) -> Result<()>,
) -> Result<Header<C>> {
    let bad = |reason: String| Error::Checkpoint {
        path: path.to_path_buf(),
        reason,
    };
    let metadata = formats::load_checkpoint_metadata(path)?;
    let file_len = std::fs::metadata(path)
        .map_err(|e| bad(format!("cannot read: {e}")))?
        .len();
    match metadata.get("format") {
        Some(f) if f == format => {}
        Some(f) => return Err(bad(format!("format `{f}`, expected `{format}`"))),
        None => return Err(bad(format!("no `format` metadata (expected `{format}`)"))),
    }
    let config_json = metadata
        .get(CONFIG_KEY)
        .ok_or_else(|| bad("no `config` metadata".into()))?;
    let config: C = serde_json::from_str(config_json)
        .map_err(|e| bad(format!("its `config` metadata does not parse: {e}")))?;
    validate(&config).map_err(|e| bad(format!("its configuration is invalid: {e}")))?;
    Ok(Header {
        path: path.to_path_buf(),
        metadata,
        config,
        file_len,
    })
}

/// A lower bound of the f32 values a spec checkpoint of `m` holds: the weights of the trunk
/// (`enc x width`, then `depth - 1` of `width x width`), the head (`width x (1 + feature)`)
/// and the colour branch (`feature x colour_width + colour_width x 3`), times 3 (parameters
/// and both Adam moments). Biases, skips and directions only add to it.
pub(crate) fn spec_min_values(m: &crate::config::ModelConfig) -> u128 {
    let (w, d) = (m.width as u128, m.depth as u128);
    let enc = 3 + 6 * m.pos_freqs as u128;
    let (f, c) = (m.feature as u128, m.colour_width as u128);
    let weights = enc * w + d.saturating_sub(1) * w * w + w * (1 + f) + f * c + 3 * c;
    3 * weights
}

/// Resumes training from a run directory on the given training split.
pub fn resume(dir: impl AsRef<Path>, train: &scene::Split) -> Result<Trainer> {
    let l = load(dir)?;
    Trainer::from_parts(l.config, l.field, l.adams, l.step, train)
}
