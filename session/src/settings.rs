//! The model and training settings a NeRF run asks for over its preset's defaults (the
//! `nerf train` flags of the same names), turned into the preset's configuration.

use anyhow::{bail, Result};
use nerf::fast::FastConfig;
use nerf::{DensityActivation, ModelConfig, NerfConfig};

/// Settings over a preset's defaults; `None` keeps the preset's. Each applies to one preset
/// (the other refuses it, naming the flag).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Spec: frequencies of the positional encoding of points.
    pub pos_freqs: Option<usize>,
    /// Spec: frequencies of the encoding of view directions (`Some(None)`: no view dependence).
    pub dir_freqs: Option<Option<usize>>,
    /// Spec: width of the trunk's layers.
    pub width: Option<usize>,
    /// Fast: hidden width of the two tiny networks.
    pub hidden: Option<usize>,
    /// Spec: number of trunk layers.
    pub depth: Option<usize>,
    /// Spec: the trunk layer that takes the encoded point again (`Some(None)`: no skip).
    pub skip: Option<Option<usize>>,
    /// Spec: width of the feature.
    pub feature: Option<usize>,
    /// Spec: width of the colour branch's hidden layer.
    pub colour_width: Option<usize>,
    /// Spec: the density activation.
    pub density: Option<DensityActivation>,
    /// Fast: log2 of the hash-table entries per level.
    pub log2_table_size: Option<u32>,
    /// Fast: hash-grid levels.
    pub levels: Option<usize>,
    /// Fast: cells per axis of the finest level.
    pub finest: Option<u32>,
    /// Seed of the initialisation and of the ray and sample draws.
    pub seed: Option<u64>,
    /// Spec: rays per step.
    pub batch_rays: Option<usize>,
    /// Spec: rays per chunk of the gradient accumulation.
    pub chunk_rays: Option<usize>,
    /// Adam's learning rate.
    pub lr: Option<f32>,
    /// Spec: samples per ray.
    pub samples: Option<usize>,
}

impl Overrides {
    /// The spec preset's configuration with these settings (errors name the flags).
    pub fn spec_config(&self) -> Result<NerfConfig> {
        for (given, flag) in [
            (self.log2_table_size.is_some(), "--log2-table-size"),
            (self.levels.is_some(), "--levels"),
            (self.finest.is_some(), "--finest"),
            (self.hidden.is_some(), "--hidden"),
        ] {
            if given {
                bail!("{flag} applies to --preset fast only");
            }
        }
        let mut c = NerfConfig::spec();
        let m: &mut ModelConfig = &mut c.model;
        if let Some(v) = self.pos_freqs {
            m.pos_freqs = v;
        }
        if let Some(v) = self.dir_freqs {
            m.dir_freqs = v;
        }
        if let Some(v) = self.width {
            m.width = v;
        }
        if let Some(v) = self.depth {
            m.depth = v;
            if m.skip.is_some_and(|s| s >= v) && self.skip.is_none() {
                m.skip = None;
            }
        }
        if let Some(v) = self.skip {
            m.skip = v;
        }
        if let Some(v) = self.feature {
            m.feature = v;
        }
        if let Some(v) = self.colour_width {
            m.colour_width = v;
        }
        if let Some(d) = self.density {
            m.density = d;
        }
        if let Some(s) = self.seed {
            m.seed = s;
            c.train.seed = s;
        }
        if let Some(v) = self.batch_rays {
            c.train.batch_rays = v;
        }
        if let Some(v) = self.chunk_rays {
            c.train.chunk_rays = v;
        }
        if let Some(v) = self.lr {
            c.train.lr = v;
        }
        if let Some(v) = self.samples {
            c.render.samples = v;
        }
        c.validate().map_err(flag_error)?;
        Ok(c)
    }

    /// The fast preset's settings for a dataset (its box, bounds, background and image sizes:
    /// [`FastConfig::for_scene`]), with these settings applied.
    pub fn fast_config(&self, data: &scene::Dataset) -> Result<FastConfig> {
        for (given, flag) in [
            (self.pos_freqs.is_some(), "--pos-freqs"),
            (self.dir_freqs.is_some(), "--dir-freqs"),
            (self.depth.is_some(), "--depth"),
            (self.skip.is_some(), "--skip"),
            (self.feature.is_some(), "--feature"),
            (self.colour_width.is_some(), "--colour-width"),
            (self.density.is_some(), "--density"),
            (self.samples.is_some(), "--samples"),
            (self.chunk_rays.is_some(), "--chunk-rays"),
            (self.batch_rays.is_some(), "--batch-rays"),
        ] {
            if given {
                bail!("{flag} applies to --preset spec only");
            }
        }
        if self.width.is_some() {
            bail!(
                "--width applies to --preset spec only (the trunk's width); the fast preset's \
                 tiny networks take --hidden"
            );
        }
        let mut c = FastConfig::for_dataset(data).map_err(flag_error)?;
        if let Some(v) = self.log2_table_size {
            c.log2_table_size = v;
        }
        if let Some(v) = self.levels {
            c.levels = v;
        }
        if let Some(v) = self.finest {
            c.finest_resolution = v;
        }
        if c.finest_resolution < c.base_resolution || c.levels == 1 {
            c.base_resolution = c.finest_resolution;
        }
        if let Some(v) = self.hidden {
            c.hidden = v;
        }
        if let Some(v) = self.lr {
            c.lr = v;
        }
        if let Some(s) = self.seed {
            c.seed = s;
        }
        c.validate().map_err(flag_error)?;
        Ok(c)
    }
}

/// A configuration error in the words of the flags.
fn flag_error(e: nerf::Error) -> anyhow::Error {
    match e {
        nerf::Error::Config {
            what,
            requirement,
            value,
        } => anyhow::anyhow!(
            "--{} must be {requirement}, got {value}",
            what.replace('_', "-")
        ),
        other => other.into(),
    }
}
