//! A learned background: the colour a ray sees when it leaves the scene box, as a function of
//! its direction alone (an environment map at infinity).
//!
//! Why: in a real capture the box holds the object, and the room around it (the tumbler's
//! white wall, the fox's room) lies outside. With a fixed background colour behind the box,
//! the only way the field can show that wall is to paint it as faint fog inside the box, and
//! every ray then crosses that fog to the box's far side: slow to render, and fog that a
//! looser render grid shows. Instant-ngp trains such an environment map for its captures.
//! Here it is a small hash grid over the unit sphere of directions (a point `d` with
//! `|d| = 1` inside the cube `[-1, 1]^3`) and a one-hidden-layer network with a sigmoid
//! output, evaluated once per ray, not per sample. A ray's colour is
//! `C = sum_i w_i c_i + T b(d)` with `T = 1 - opacity`, so `dL/db = T dL/dC`.

use camera::Aabb;
use encoding::{Encoding, HashGrid, HashGridConfig};
use mlp::{Activation, Cache, Mlp, MlpConfig};

use crate::error::{Error, Result};

/// Hash-grid levels of the background.
pub const BACKGROUND_LEVELS: usize = 8;
/// `log2` of the entries per hashed level of the background's grid.
pub const BACKGROUND_LOG2_TABLE: u32 = 15;
/// Cells per axis of the background's coarsest level (over the cube `[-1, 1]^3`).
pub const BACKGROUND_BASE: u32 = 4;
/// Cells per axis of its finest level: 256 across the sphere's diameter, about 800 around
/// its equator (a cell of about 0.45 degrees).
pub const BACKGROUND_FINEST: u32 = 256;
/// Width of the background network's hidden layer.
pub const BACKGROUND_HIDDEN: usize = 32;

/// The learned background: direction -> RGB in `(0, 1)`.
#[derive(Debug, Clone)]
pub struct BackgroundField {
    grid: HashGrid,
    net: Mlp,
}

/// What a training forward of the background keeps for its backward.
#[derive(Debug, Clone, Default)]
pub struct BackgroundCache {
    dirs: Vec<f32>,
    enc: Vec<f32>,
    net: Cache,
    d_enc: Vec<f32>,
}

impl BackgroundField {
    /// The fast preset's background: [`BACKGROUND_LEVELS`] levels of `2^`
    /// [`BACKGROUND_LOG2_TABLE`] entries, 2 features each, from [`BACKGROUND_BASE`] to
    /// [`BACKGROUND_FINEST`] cells; a [`BACKGROUND_HIDDEN`]-wide network (the grid from
    /// `seed`, the network from `seed + 1`).
    pub fn new(seed: u64) -> Result<Self> {
        BackgroundField::with_sizes(
            HashGridConfig {
                levels: BACKGROUND_LEVELS,
                log2_table_size: BACKGROUND_LOG2_TABLE,
                features_per_level: 2,
                base_resolution: BACKGROUND_BASE,
                finest_resolution: BACKGROUND_FINEST,
                seed,
            },
            BACKGROUND_HIDDEN,
        )
    }

    /// A background of other sizes (a tiny one for gradient checks): the grid `grid` over
    /// `[-1, 1]^3`, a network `hidden` wide seeded from `grid.seed + 1`.
    pub fn with_sizes(grid: HashGridConfig, hidden: usize) -> Result<Self> {
        let seed = grid.seed;
        let grid = HashGrid::new(grid, Aabb::new([-1.0; 3], [1.0; 3])?)?;
        let net = Mlp::new(
            &MlpConfig::new(vec![grid.output_dim(), hidden, 3])
                .with_hidden(Activation::Relu)
                .with_output(Activation::Sigmoid)
                .with_seed(seed.wrapping_add(1)),
        )?;
        Ok(BackgroundField { grid, net })
    }

    /// The grid's tables.
    pub fn tables(&self) -> &[f32] {
        self.grid.params()
    }

    /// The network.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// The parameters: the grid's tables, then the network's.
    pub fn params(&self) -> [&[f32]; 2] {
        [self.grid.params(), self.net.params()]
    }

    /// The parameters, mutable, in the order of [`BackgroundField::params`].
    pub fn params_mut(&mut self) -> [&mut [f32]; 2] {
        [self.grid.params_mut(), self.net.params_mut()]
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.grid.num_params() + self.net.num_params()
    }

    /// Inference: the colours `[r, 3]` seen along unit directions `dirs: [r, 3]`.
    pub fn colour(&self, dirs: &[f32]) -> Result<Vec<f32>> {
        let r = dirs.len() / 3;
        let mut enc = vec![0.0; r * self.grid.output_dim()];
        self.grid.forward(&clamped(dirs)?, &mut enc)?;
        Ok(self.net.forward_inference(&enc, r)?)
    }

    /// Training forward: the colours `[r, 3]` along `dirs: [r, 3]`, keeping in `cache` what
    /// [`BackgroundField::backward`] needs.
    pub fn forward_train(&self, dirs: &[f32], cache: &mut BackgroundCache) -> Result<Vec<f32>> {
        let r = dirs.len() / 3;
        cache.dirs = clamped(dirs)?;
        cache.enc.resize(r * self.grid.output_dim(), 0.0);
        self.grid.forward(&cache.dirs, &mut cache.enc)?;
        Ok(self
            .net
            .forward_train(&cache.enc, r, &mut cache.net)?
            .to_vec())
    }

    /// Backward of the last [`BackgroundField::forward_train`] from `d_rgb: [r, 3]`: ADDS the
    /// gradients of the tables into `d_tables` and of the network into `d_net`.
    pub fn backward(
        &self,
        d_rgb: &[f32],
        cache: &mut BackgroundCache,
        d_tables: &mut [f32],
        d_net: &mut [f32],
    ) -> Result<()> {
        cache.d_enc.resize(cache.enc.len(), 0.0);
        self.net
            .backward(&mut cache.net, d_rgb, d_net, Some(&mut cache.d_enc))?;
        self.grid
            .backward(&cache.dirs, &cache.d_enc, None, d_tables)?;
        Ok(())
    }
}

/// `dirs` with every coordinate clamped into `[-1, 1]` (unit directions are already; a
/// rounding error past 1 would leave the grid's cube), refusing non-finite ones.
fn clamped(dirs: &[f32]) -> Result<Vec<f32>> {
    if !dirs.len().is_multiple_of(3) {
        return Err(Error::config(
            "background directions",
            "[r, 3]",
            format!("{} values", dirs.len()),
        ));
    }
    if let Some(v) = dirs.iter().find(|v| !v.is_finite()) {
        return Err(Error::config("background direction", "finite", v));
    }
    Ok(dirs.iter().map(|v| v.clamp(-1.0, 1.0)).collect())
}

/// The background's part of a ray colour's gradient: `dL/db = (1 - opacity) dL/dC` for each
/// ray (`d_rgb` `[r, 3]`, `opacity` `[r]`).
pub fn background_grad(d_rgb: &[f32], opacity: &[f32]) -> Vec<f32> {
    d_rgb
        .chunks_exact(3)
        .zip(opacity)
        .flat_map(|(g, &a)| g.iter().map(move |&g| g * (1.0 - a)))
        .collect()
}
