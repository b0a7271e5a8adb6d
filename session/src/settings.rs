//! The model and training settings a NeRF run asks for over its preset's defaults (the
//! `nerf train` flags of the same names), turned into the preset's configuration.

use anyhow::{bail, Result};
use nerf::fast::{self, FastConfig, TrainingBudget};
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
    /// Spec: never move past a seed whose ReLU density starts dead; refuse it
    /// (`--course-exact`, see [`live_spec_trainer`](crate::probe::live_spec_trainer)).
    pub course_exact: bool,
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
        set(&mut m.pos_freqs, self.pos_freqs);
        set(&mut m.dir_freqs, self.dir_freqs);
        set(&mut m.width, self.width);
        if let Some(v) = self.depth {
            m.depth = v;
            if m.skip.is_some_and(|s| s >= v) && self.skip.is_none() {
                m.skip = None;
            }
        }
        set(&mut m.skip, self.skip);
        set(&mut m.feature, self.feature);
        set(&mut m.colour_width, self.colour_width);
        set(&mut m.density, self.density);
        if let Some(s) = self.seed {
            m.seed = s;
            c.train.seed = s;
        }
        set(&mut c.train.batch_rays, self.batch_rays);
        set(&mut c.train.chunk_rays, self.chunk_rays);
        set(&mut c.train.lr, self.lr);
        set(&mut c.render.samples, self.samples);
        c.validate().map_err(flag_error)?;
        Ok(c)
    }

    /// The fast preset's settings for a dataset (its box, bounds, background and image sizes)
    /// and a run of `budget` ([`FastConfig::for_scene`]), with these settings applied.
    pub fn fast_config(&self, data: &scene::Dataset, budget: TrainingBudget) -> Result<FastConfig> {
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
            (self.course_exact, "--course-exact"),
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
        let mut c = FastConfig::for_dataset_within(data, budget).map_err(flag_error)?;
        // A size given follows into the sizes the rule derives from it, unless given too: the
        // width from the table size, the levels from the finest level.
        set(&mut c.log2_table_size, self.log2_table_size);
        c.hidden = self.hidden.unwrap_or(fast::hidden_for(c.log2_table_size));
        set(&mut c.finest_resolution, self.finest);
        if c.finest_resolution < c.base_resolution {
            c.base_resolution = c.finest_resolution;
        }
        c.levels = self
            .levels
            .unwrap_or(fast::levels_for(c.base_resolution, c.finest_resolution));
        if c.levels == 1 {
            c.base_resolution = c.finest_resolution;
        }
        set(&mut c.lr, self.lr);
        set(&mut c.seed, self.seed);
        c.validate().map_err(flag_error)?;
        Ok(c)
    }
}

/// `*slot = v` when a setting is given.
fn set<T>(slot: &mut T, v: Option<T>) {
    if let Some(v) = v {
        *slot = v;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_size_given_carries_into_the_sizes_derived_from_it() {
        let options = scene::ProceduralOptions {
            width: 32,
            height: 32,
            train_views: 4,
            val_views: 1,
            test_views: 1,
            ..Default::default()
        };
        let data = scene::procedural_scene(&options).unwrap().dataset;
        let long = TrainingBudget::Open;
        let config = |o: Overrides| o.fast_config(&data, long).unwrap();
        let rule = config(Overrides::default());
        assert_eq!(rule, FastConfig::for_dataset_within(&data, long).unwrap());
        assert_eq!((rule.log2_table_size, rule.hidden), (14, 32));
        // the width follows a table size given, unless given too
        let t17 = config(Overrides {
            log2_table_size: Some(17),
            ..Default::default()
        });
        assert_eq!((t17.log2_table_size, t17.hidden), (17, 64));
        let t17w48 = config(Overrides {
            log2_table_size: Some(17),
            hidden: Some(48),
            ..Default::default()
        });
        assert_eq!(t17w48.hidden, 48);
        // the levels follow a finest level given, unless given too
        let f128 = config(Overrides {
            finest: Some(128),
            ..Default::default()
        });
        assert_eq!((f128.finest_resolution, f128.levels), (128, 10));
        let f128l16 = config(Overrides {
            finest: Some(128),
            levels: Some(16),
            ..Default::default()
        });
        assert_eq!(f128l16.levels, 16);
        let coarse = config(Overrides {
            finest: Some(8),
            ..Default::default()
        });
        assert_eq!((coarse.levels, coarse.base_resolution), (1, 8));
    }
}
