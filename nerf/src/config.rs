//! Configurations of the model, of rendering and of training, with the course's presets.
//!
//! All three serialise to JSON (they make up a run's `config.json`), so a checkpoint can be
//! rebuilt and rendered exactly as it was trained.

use scene::Background;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The activation that turns the density head's output into `sigma >= 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DensityActivation {
    /// `sigma = max(0, x)` (the course and the original NeRF).
    #[default]
    Relu,
    /// `sigma = ln(1 + e^x)` (smooth, never exactly 0: no dead units at initialisation).
    Softplus,
    /// `sigma = ln(1 + e^(x - 1))`, mip-NeRF's shifted softplus (serde name
    /// `shifted_softplus`): smooth like [`DensityActivation::Softplus`], but a pre-activation
    /// near 0 (as at initialisation) gives `sigma ~ 0.31` instead of 0.69, so a fresh field
    /// starts less foggy. `docs/stability.md` compares the three.
    ShiftedSoftplus,
}

/// `ln(1 + e^x)`, exactly `x` above 15 (where `ln(1 + e^-x) < 3.1e-7` is below half an ulp of
/// `x`), never overflowing; `e^x` underflows harmlessly to 0 for very negative `x`.
#[inline]
fn softplus(x: f32) -> f32 {
    if x > 15.0 {
        x
    } else {
        x.exp().ln_1p()
    }
}

/// `1 / (1 + e^-x)`, the derivative of [`softplus`]: in `[0, 1]` for every `x` (`e^-x = inf`
/// gives exactly 0, never NaN).
#[inline]
fn logistic(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl DensityActivation {
    /// `sigma(x)`.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            DensityActivation::Relu => x.max(0.0),
            DensityActivation::Softplus => softplus(x),
            DensityActivation::ShiftedSoftplus => softplus(x - 1.0),
        }
    }

    /// `d sigma / d x` at the pre-activation `x` (ReLU: 1 for `x > 0`, else 0; softplus:
    /// `1 / (1 + e^-x)`; shifted softplus: `1 / (1 + e^-(x - 1))`).
    #[inline]
    pub fn derivative(self, x: f32) -> f32 {
        match self {
            DensityActivation::Relu => {
                if x > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            DensityActivation::Softplus => logistic(x),
            DensityActivation::ShiftedSoftplus => logistic(x - 1.0),
        }
    }
}

/// The radiance field's architecture.
///
/// `x` (3D) -> PE with `pos_freqs` frequencies (`3 + 6 L` values) -> trunk of `depth` ReLU layers
/// of `width` (the encoded position enters again at layer `skip`, 0-based, i.e. "after the
/// `skip`-th layer") -> head: one linear layer `width -> 1 + feature` whose first output is the
/// density pre-activation and the rest the feature -> colour branch: `[feature, PE(d)]` ->
/// `colour_width` (ReLU) -> 3 (sigmoid).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Frequencies of the positional encoding of points (course: 10).
    pub pos_freqs: usize,
    /// Frequencies of the encoding of view directions (course: 4); `None` makes the colour
    /// independent of the view direction (a Lambertian scene needs no more).
    pub dir_freqs: Option<usize>,
    /// Width of the trunk's layers (course: 256).
    pub width: usize,
    /// Number of trunk layers (course: 8).
    pub depth: usize,
    /// The 0-based trunk layer that takes the encoded position again, `[x, h]` (course: 4,
    /// "concatenated again after the 4th layer"); `None` for no skip.
    pub skip: Option<usize>,
    /// Width of the feature passed from the trunk to the colour branch (course: 256).
    pub feature: usize,
    /// Width of the colour branch's hidden layer (course: 128).
    pub colour_width: usize,
    /// The density activation (course: ReLU).
    pub density: DensityActivation,
    /// Seed of the initialisation.
    pub seed: u64,
}

impl ModelConfig {
    /// The course's NeRF: PE 10 / 4, 8 x 256 with the skip after the 4th layer, ReLU density,
    /// a 256 feature, a colour branch of 128 units and a sigmoid.
    pub fn spec() -> Self {
        ModelConfig {
            pos_freqs: 10,
            dir_freqs: Some(4),
            width: 256,
            depth: 8,
            skip: Some(4),
            feature: 256,
            colour_width: 128,
            density: DensityActivation::Relu,
            seed: 0,
        }
    }

    /// Width of an encoded point, `3 + 6 pos_freqs`.
    pub fn pos_dim(&self) -> usize {
        3 + 6 * self.pos_freqs
    }

    /// Width of an encoded direction, `3 + 6 dir_freqs` (0 without view dependence).
    pub fn dir_dim(&self) -> usize {
        self.dir_freqs.map_or(0, |l| 3 + 6 * l)
    }

    /// Checks every field's domain.
    pub fn validate(&self) -> Result<()> {
        if self.pos_freqs > encoding::MAX_FREQS {
            return Err(Error::config(
                "pos_freqs",
                "at most encoding::MAX_FREQS",
                self.pos_freqs,
            ));
        }
        if let Some(l) = self.dir_freqs {
            if l > encoding::MAX_FREQS {
                return Err(Error::config("dir_freqs", "at most encoding::MAX_FREQS", l));
            }
        }
        for (what, v) in [
            ("width", self.width),
            ("depth", self.depth),
            ("feature", self.feature),
            ("colour_width", self.colour_width),
        ] {
            if v == 0 || v > 4096 {
                return Err(Error::config(what, "in 1..=4096", v));
            }
        }
        if let Some(s) = self.skip {
            if s == 0 || s >= self.depth {
                return Err(Error::config("skip", "in 1..depth (or none)", s));
            }
        }
        Ok(())
    }
}

/// How rays are sampled and composited.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderConfig {
    /// Near bound of every ray (course: 2).
    pub near: f32,
    /// Far bound of every ray (course: 6).
    pub far: f32,
    /// Stratified samples per ray (course: 64).
    pub samples: usize,
    /// What shows behind the last sample ([`Background::rgb`]; the background the images
    /// were composited on: black for the course npz). Random backgrounds train with the fast
    /// preset only. Written as `[r, g, b]`, as `config.json` and checkpoints have always held
    /// it.
    #[serde(with = "background_json::rgb")]
    pub background: Background,
    /// Rays per chunk when rendering full images (bounds the memory of inference).
    pub chunk_rays: usize,
}

impl RenderConfig {
    /// The course's settings: 64 samples in `[2, 6]`, black background, chunks of 1,024 rays.
    pub fn spec() -> Self {
        RenderConfig {
            near: 2.0,
            far: 6.0,
            samples: 64,
            background: Background::Black,
            chunk_rays: 1024,
        }
    }

    /// Checks every field's domain.
    pub fn validate(&self) -> Result<()> {
        if !(self.near.is_finite() && self.near >= 0.0) {
            return Err(Error::config("near", "finite and >= 0", self.near));
        }
        if !(self.far.is_finite() && self.far > self.near) {
            return Err(Error::config("far", "finite and > near", self.far));
        }
        if self.samples == 0 || self.samples > 4096 {
            return Err(Error::config("samples", "in 1..=4096", self.samples));
        }
        if self.chunk_rays == 0 {
            return Err(Error::config("chunk_rays", ">= 1", self.chunk_rays));
        }
        if self.background.is_random() {
            return Err(Error::config(
                "background",
                "a colour (random backgrounds train with the fast preset only)",
                self.background,
            ));
        }
        if self
            .background
            .rgb()
            .iter()
            .any(|c| !(c.is_finite() && (0.0..=1.0).contains(c)))
        {
            return Err(Error::config(
                "background",
                "three values in [0, 1]",
                format!("{:?}", self.background.rgb()),
            ));
        }
        Ok(())
    }
}

/// How the field is trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Rays per step, drawn uniformly over all training pixels (course: 10,000).
    pub batch_rays: usize,
    /// Rays per chunk of the gradient accumulation: the forward caches of one chunk are all
    /// that is kept, so memory grows with this, not with `batch_rays`.
    pub chunk_rays: usize,
    /// Adam's learning rate (course: 5e-4).
    pub lr: f32,
    /// Exponential decay of the learning rate: `lr_t = lr * lr_decay^(t / 1000)` (1 = constant,
    /// the course's setting).
    pub lr_decay: f32,
    /// Seed of the ray and sample draws (each step `k` draws from the stream `k` of a
    /// `ChaCha8Rng` seeded with it, so a resumed run draws what an uninterrupted one would).
    pub seed: u64,
}

impl TrainConfig {
    /// The course's settings: 10,000 rays a step, lr 5e-4, chunks of 1,024 rays.
    pub fn spec() -> Self {
        TrainConfig {
            batch_rays: 10_000,
            chunk_rays: 1024,
            lr: 5e-4,
            lr_decay: 1.0,
            seed: 0,
        }
    }

    /// Checks every field's domain.
    pub fn validate(&self) -> Result<()> {
        if self.batch_rays == 0 {
            return Err(Error::config("batch_rays", ">= 1", self.batch_rays));
        }
        if self.chunk_rays == 0 {
            return Err(Error::config("chunk_rays", ">= 1", self.chunk_rays));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::config("lr", "finite and > 0", self.lr));
        }
        if !(self.lr_decay.is_finite() && self.lr_decay > 0.0 && self.lr_decay <= 1.0) {
            return Err(Error::config("lr_decay", "in (0, 1]", self.lr_decay));
        }
        Ok(())
    }

    /// The learning rate at step `t` (0-based).
    pub fn lr_at(&self, t: u64) -> f32 {
        if self.lr_decay == 1.0 {
            self.lr
        } else {
            (self.lr as f64 * (self.lr_decay as f64).powf(t as f64 / 1000.0)) as f32
        }
    }
}

/// Everything needed to rebuild a trained field and render it: the run's `config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NerfConfig {
    /// The architecture.
    pub model: ModelConfig,
    /// Sampling and compositing.
    pub render: RenderConfig,
    /// Training settings.
    pub train: TrainConfig,
}

impl NerfConfig {
    /// The course's spec preset.
    pub fn spec() -> Self {
        NerfConfig {
            model: ModelConfig::spec(),
            render: RenderConfig::spec(),
            train: TrainConfig::spec(),
        }
    }

    /// The model and settings sized for the built-in procedural scene
    /// (`scene::procedural_scene`), used by `nerf demo`.
    ///
    /// The scene is four solid-coloured shapes on a ground disk, lit by one directional light
    /// without shadows or highlights: its colour depends on the position only (Lambertian), and
    /// its detail is smooth shading plus sharp silhouettes at 64x64 pixels. The course's model
    /// is sized for lego at 200x200 with view-dependent effects; here the colour branch gets no
    /// view direction, and the trunk is 4 layers of 128 (a quarter of the spec's
    /// multiply-adds per layer, half its depth, no skip: about 60 k parameters against 600 k).
    /// Positions keep 8 frequencies, because the silhouettes need them. Every camera is 4 from
    /// the origin and the scene lies within `[-1, 1]^3`, within sqrt(3) of the origin, so rays
    /// are sampled in `[4 - 1.8, 4 + 1.8]` rather than the generic `[2, 6]`, which puts more of
    /// the 48 samples near the surfaces. With a model this small a larger learning rate
    /// (3e-3, decaying 5x per 1,000 steps) is stable and converges faster.
    pub fn builtin_scene(seed: u64) -> Self {
        let mut c = NerfConfig::spec();
        c.model = ModelConfig {
            pos_freqs: 8,
            dir_freqs: None,
            width: 128,
            depth: 4,
            skip: None,
            feature: 64,
            colour_width: 64,
            seed,
            ..ModelConfig::spec()
        };
        c.train.batch_rays = 1024;
        c.train.lr = 3e-3;
        c.train.lr_decay = 0.2;
        c.train.seed = seed;
        c.render.samples = 48;
        c.render.near = scene::PROCEDURAL_RADIUS - 1.8;
        c.render.far = scene::PROCEDURAL_RADIUS + 1.8;
        c
    }

    /// The spec architecture narrowed to 64 (8 layers of 64 with the skip after the 4th, PE
    /// 10 / 4, a 64-wide feature and a 32-wide colour layer) on the built-in scene between
    /// `scene::PROCEDURAL_NEAR` and `scene::PROCEDURAL_FAR`, `samples` a ray and `batch_rays`
    /// a step: the small spec model of the density-stability study (`cargo run -p stability`)
    /// and of this crate's stability tests, cheap enough to train many seeds of.
    pub fn small_spec_on_builtin(
        density: DensityActivation,
        seed: u64,
        samples: usize,
        batch_rays: usize,
    ) -> Self {
        let mut c = NerfConfig::spec();
        c.model = ModelConfig {
            width: 64,
            feature: 64,
            colour_width: 32,
            density,
            seed,
            ..ModelConfig::spec()
        };
        c.render.samples = samples;
        c.render.near = scene::PROCEDURAL_NEAR;
        c.render.far = scene::PROCEDURAL_FAR;
        c.train.batch_rays = batch_rays;
        c.train.seed = seed;
        c
    }

    /// Checks all three parts.
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.render.validate()?;
        self.train.validate()
    }
}

/// How the configurations write a [`Background`], so that the files of earlier runs and the
/// ones written now read alike: a colour `[r, g, b]` (what [`RenderConfig::background`] and
/// the fast preset's `background` have always held), with the fast preset's random
/// background as its own flag `random_background` beside it.
pub(crate) mod background_json {
    /// `[r, g, b]` of [`Background::rgb`](scene::Background::rgb) (`"random"` for a random
    /// background); read back as any spelling [`scene::Background`] reads.
    pub mod rgb {
        use scene::Background;
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        pub fn serialize<S: Serializer>(b: &Background, s: S) -> Result<S::Ok, S::Error> {
            if b.is_random() {
                b.serialize(s)
            } else {
                b.rgb().serialize(s)
            }
        }

        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Background, D::Error> {
            Background::deserialize(d)
        }
    }

    /// `background: [r, g, b]` and `random_background: bool` (absent: false), flattened into
    /// the configuration that holds them.
    pub mod with_random_flag {
        use scene::Background;
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        #[derive(Serialize)]
        struct Out {
            background: [f32; 3],
            random_background: bool,
        }

        #[derive(Deserialize)]
        struct In {
            background: Background,
            #[serde(default)]
            random_background: bool,
        }

        pub fn serialize<S: Serializer>(b: &Background, s: S) -> Result<S::Ok, S::Error> {
            Out {
                background: b.rgb(),
                random_background: b.is_random(),
            }
            .serialize(s)
        }

        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Background, D::Error> {
            let i = In::deserialize(d)?;
            Ok(if i.random_background {
                Background::Random
            } else {
                i.background
            })
        }
    }
}
