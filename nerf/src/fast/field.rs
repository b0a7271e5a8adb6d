//! The fast field: hash grid -> density network -> (with spherical harmonics) colour network.

use encoding::{Encoding, HashGrid, SphericalHarmonics};
use mlp::{Activation, Cache, Mlp, MlpConfig};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::fast::background::BackgroundField;
use crate::fast::config::FastConfig;

/// Outputs of the density network: the log-density and 15 more features (16 in all, all of
/// which feed the colour network, as in Instant-NGP).
pub const GEO: usize = 16;
/// Spherical-harmonics coefficients of the view direction (degree 4).
pub const SH: usize = 16;
/// Points per block of inference ([`FastField::density_and_features`]).
pub const INFERENCE_BLOCK: usize = 1 << 16;
/// The log-density is clamped to this before `exp` (so `sigma <= e^15`, about 3.3e6).
pub const MAX_LOG_DENSITY: f32 = 15.0;

/// `sigma = exp(min(x, 15))`.
#[inline]
pub fn density_activation(x: f32) -> f32 {
    x.min(MAX_LOG_DENSITY).exp()
}

/// `sigma[i] = density_activation(h[i, 0])` for density-network outputs `h: [m, 16]`.
fn sigma_of(h: &[f32], sigma: &mut [f32]) {
    sigma
        .par_iter_mut()
        .zip(h.par_chunks(GEO))
        .with_min_len(1024)
        .for_each(|(s, r)| *s = density_activation(r[0]));
}

/// The Instant-NGP field, with its learned background when the config asks for one
/// ([`FastConfig::learned_background`]).
#[derive(Debug, Clone)]
pub struct FastField {
    grid: HashGrid,
    sh: SphericalHarmonics,
    density: Mlp,
    colour: Mlp,
    background: Option<Box<BackgroundField>>,
}

/// Gradients of a [`FastField`]'s parameters: the hash tables, the density network and the
/// colour network, in their parameter layouts, and the learned background's (its tables and
/// its network; empty without one).
#[derive(Debug, Clone)]
pub struct FastGrads {
    /// Of the hash tables.
    pub grid: Vec<f32>,
    /// Of the density network.
    pub density: Vec<f32>,
    /// Of the colour network.
    pub colour: Vec<f32>,
    /// Of the learned background's tables and network (none without one).
    pub background: Vec<Vec<f32>>,
}

impl FastGrads {
    /// Sets every gradient to 0.
    pub fn zero(&mut self) {
        for p in [&mut self.grid, &mut self.density, &mut self.colour]
            .into_iter()
            .chain(self.background.iter_mut())
        {
            p.par_chunks_mut(1 << 16).for_each(|c| c.fill(0.0));
        }
    }

    /// Whether every gradient is finite.
    pub fn all_finite(&self) -> bool {
        self.parts()
            .iter()
            .all(|p| p.par_iter().all(|v| v.is_finite()))
    }

    /// The gradients in the order of [`FastField::params_mut`].
    pub fn parts(&self) -> Vec<&[f32]> {
        let mut p: Vec<&[f32]> = vec![&self.grid, &self.density, &self.colour];
        p.extend(self.background.iter().map(Vec::as_slice));
        p
    }
}

/// What a training forward keeps for the backward (buffers reused across steps).
#[derive(Debug, Clone, Default)]
pub struct FastCache {
    n: usize,
    points: Vec<f32>,
    enc: Vec<f32>,
    dcache: Cache,
    cin: Vec<f32>,
    ccache: Cache,
    sigma: Vec<f32>,
    rgb: Vec<f32>,
    d_cin: Vec<f32>,
    d_h: Vec<f32>,
    d_enc: Vec<f32>,
}

impl FastCache {
    /// The densities of the last forward, `[n]`.
    pub fn sigma(&self) -> &[f32] {
        &self.sigma[..self.n]
    }

    /// The colours of the last forward, `[n, 3]`.
    pub fn rgb(&self) -> &[f32] {
        &self.rgb[..3 * self.n]
    }
}

fn resize(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

impl FastField {
    /// A freshly initialised field for `config` (tables from `seed`, the density network from
    /// `seed + 1`, the colour network from `seed + 2`).
    pub fn new(config: &FastConfig) -> Result<Self> {
        config.validate()?;
        let grid = HashGrid::new(config.hash_grid(), config.aabb)?;
        let sh = SphericalHarmonics::new(4)?;
        let density = Mlp::new(
            &MlpConfig::new(vec![grid.output_dim(), config.hidden, GEO])
                .with_hidden(Activation::Relu)
                .with_seed(config.seed.wrapping_add(1)),
        )?;
        let mut widths = vec![SH + GEO];
        widths.extend(std::iter::repeat_n(config.hidden, config.colour_layers));
        widths.push(3);
        let colour = Mlp::new(
            &MlpConfig::new(widths)
                .with_hidden(Activation::Relu)
                .with_output(Activation::Sigmoid)
                .with_seed(config.seed.wrapping_add(2)),
        )?;
        let background = if config.learned_background {
            Some(Box::new(BackgroundField::new(config.seed.wrapping_add(3))?))
        } else {
            None
        };
        Ok(FastField {
            grid,
            sh,
            density,
            colour,
            background,
        })
    }

    /// The learned background, if the config asked for one.
    pub fn background(&self) -> Option<&BackgroundField> {
        self.background.as_deref()
    }

    /// The hash grid.
    pub fn hash_grid(&self) -> &HashGrid {
        &self.grid
    }

    /// The density network.
    pub fn density_net(&self) -> &Mlp {
        &self.density
    }

    /// The colour network.
    pub fn colour_net(&self) -> &Mlp {
        &self.colour
    }

    /// The parameters: tables, density network, colour network, and with a learned
    /// background its tables and its network (3 or 5 parts).
    pub fn params(&self) -> Vec<&[f32]> {
        let mut p = vec![
            self.grid.params(),
            self.density.params(),
            self.colour.params(),
        ];
        if let Some(b) = &self.background {
            p.extend(b.params());
        }
        p
    }

    /// The parameters, mutable, in the order of [`FastField::params`].
    pub fn params_mut(&mut self) -> Vec<&mut [f32]> {
        let mut p = vec![
            self.grid.params_mut(),
            self.density.params_mut(),
            self.colour.params_mut(),
        ];
        if let Some(b) = &mut self.background {
            p.extend(b.params_mut());
        }
        p
    }

    /// The named tensors of the parameters, with the part they belong to (0 tables,
    /// 1 density network, 2 colour network, 3 and 4 the learned background's tables and
    /// network): `grid.tables` `[entries * F]` (level after level), then
    /// `density.layers.0.weight` ... and `colour.layers.0.weight` ..., then
    /// `background.grid.tables` and `background.layers.0.weight` ...
    pub fn tensors(&self) -> Vec<(usize, mlp::TensorInfo)> {
        let table = |name: &str, n: usize| mlp::TensorInfo {
            name: name.into(),
            shape: vec![n],
            range: 0..n,
        };
        let mut out = vec![(0, table("grid.tables", self.grid.num_params()))];
        let mut nets = vec![(1, "density", &self.density), (2, "colour", &self.colour)];
        if let Some(b) = &self.background {
            out.push((3, table("background.grid.tables", b.tables().len())));
            nets.push((4, "background", b.net()));
        }
        for (i, name, net) in nets {
            for mut t in net.tensors() {
                t.name = format!("{name}.{}", t.name);
                out.push((i, t));
            }
        }
        out
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params().iter().map(|p| p.len()).sum()
    }

    /// Zero gradients in the parameter layouts.
    pub fn zero_grads(&self) -> FastGrads {
        FastGrads {
            grid: encoding::huge_page_buffer(self.grid.num_params()),
            density: vec![0.0; self.density.num_params()],
            colour: vec![0.0; self.colour.num_params()],
            background: self
                .background
                .iter()
                .flat_map(|b| b.params().map(|p| vec![0.0; p.len()]))
                .collect(),
        }
    }

    /// Network FLOPs per sample of a training step (forward + backward of both networks; the
    /// hash grid's interpolation is memory-bound and not counted).
    pub fn mlp_flops_per_sample(&self) -> u64 {
        self.density.forward_flops_per_row()
            + self.density.backward_flops_per_row(true)
            + self.colour.forward_flops_per_row()
            + self.colour.backward_flops_per_row(true)
    }

    /// The spherical harmonics of unit directions `dirs: [r, 3]`, `[r, 16]`.
    pub fn direction_encoding(&self, dirs: &[f32]) -> Result<Vec<f32>> {
        let mut out = vec![0.0; dirs.len() / 3 * SH];
        self.sh.forward(dirs, &mut out)?;
        Ok(out)
    }

    /// Training forward over `points: [n, 3]` whose view encodings are rows `ray_of[i]` of
    /// `ray_sh: [rays, 16]`; the densities and colours are in the cache afterwards.
    pub fn forward_train(
        &self,
        points: &[f32],
        ray_sh: &[f32],
        ray_of: &[u32],
        cache: &mut FastCache,
    ) -> Result<()> {
        let n = points.len() / 3;
        let od = self.grid.output_dim();
        cache.n = n;
        resize(&mut cache.points, 3 * n);
        cache.points[..3 * n].copy_from_slice(points);
        resize(&mut cache.enc, n * od);
        self.grid.forward(points, &mut cache.enc[..n * od])?;
        let h = self
            .density
            .forward_train(&cache.enc[..n * od], n, &mut cache.dcache)?;
        resize(&mut cache.sigma, n);
        resize(&mut cache.cin, n * (SH + GEO));
        cache.sigma[..n]
            .par_iter_mut()
            .zip(cache.cin[..n * (SH + GEO)].par_chunks_mut(SH + GEO))
            .zip(h.par_chunks(GEO))
            .zip(ray_of.par_iter())
            .for_each(|(((s, c), hr), &r)| {
                *s = density_activation(hr[0]);
                let r = r as usize;
                c[..SH].copy_from_slice(&ray_sh[r * SH..(r + 1) * SH]);
                c[SH..].copy_from_slice(hr);
            });
        let rgb = self
            .colour
            .forward_train(&cache.cin[..n * (SH + GEO)], n, &mut cache.ccache)?;
        resize(&mut cache.rgb, 3 * n);
        cache.rgb[..3 * n].copy_from_slice(rgb);
        Ok(())
    }

    /// Backward of the last [`FastField::forward_train`] from `d_sigma: [n]` and
    /// `d_rgb: [n, 3]`; ADDS into `grads`.
    pub fn backward(
        &self,
        d_sigma: &[f32],
        d_rgb: &[f32],
        cache: &mut FastCache,
        grads: &mut FastGrads,
    ) -> Result<()> {
        let n = cache.n;
        let od = self.grid.output_dim();
        resize(&mut cache.d_cin, n * (SH + GEO));
        self.colour.backward(
            &mut cache.ccache,
            &d_rgb[..3 * n],
            &mut grads.colour,
            Some(&mut cache.d_cin[..n * (SH + GEO)]),
        )?;
        resize(&mut cache.d_h, n * GEO);
        let h = &cache.dcache.output()[..n * GEO];
        cache.d_h[..n * GEO]
            .par_chunks_mut(GEO)
            .zip(cache.d_cin[..n * (SH + GEO)].par_chunks(SH + GEO))
            .zip(h.par_chunks(GEO))
            .zip(d_sigma[..n].par_iter().zip(cache.sigma[..n].par_iter()))
            .for_each(|(((dh, dc), hr), (&ds, &s))| {
                dh.copy_from_slice(&dc[SH..]);
                if hr[0] < MAX_LOG_DENSITY {
                    dh[0] += ds * s;
                }
            });
        resize(&mut cache.d_enc, n * od);
        self.density.backward(
            &mut cache.dcache,
            &cache.d_h[..n * GEO],
            &mut grads.density,
            Some(&mut cache.d_enc[..n * od]),
        )?;
        self.grid.backward(
            &cache.points[..3 * n],
            &cache.d_enc[..n * od],
            None,
            &mut grads.grid,
        )?;
        Ok(())
    }

    /// Inference: densities `[n]` and the density network's outputs `[n, 16]` at `points`,
    /// in blocks of [`INFERENCE_BLOCK`] points (memory: the outputs and one block's encoding).
    pub fn density_and_features(&self, points: &[f32]) -> Result<(Vec<f32>, Vec<f32>)> {
        let n = points.len() / 3;
        let (mut sigma, mut h) = (vec![0.0; n], vec![0.0; n * GEO]);
        self.density_and_features_into(points, &mut sigma, &mut h)?;
        Ok((sigma, h))
    }

    /// [`FastField::density_and_features`] into `sigma: [n]` and `h: [n, 16]`.
    pub fn density_and_features_into(
        &self,
        points: &[f32],
        sigma: &mut [f32],
        h: &mut [f32],
    ) -> Result<()> {
        let n = points.len() / 3;
        if sigma.len() != n || h.len() != n * GEO {
            return Err(Error::config(
                "density_and_features_into outputs",
                "[n] densities and [n, 16] features for n points",
                format!("{} and {} values for {n} points", sigma.len(), h.len()),
            ));
        }
        self.infer(points, sigma, Some(h))
    }

    /// Inference: densities at `points: [n, 3]` (the network's other outputs are dropped block
    /// by block, never held for all points).
    pub fn density(&self, points: &[f32]) -> Result<Vec<f32>> {
        let mut sigma = vec![0.0; points.len() / 3];
        self.density_into(points, &mut sigma)?;
        Ok(sigma)
    }

    /// [`FastField::density`] into `sigma: [n]`.
    pub fn density_into(&self, points: &[f32], sigma: &mut [f32]) -> Result<()> {
        if sigma.len() != points.len() / 3 {
            return Err(Error::config(
                "density_into output",
                "[n] densities for n points",
                format!("{} values for {} points", sigma.len(), points.len() / 3),
            ));
        }
        self.infer(points, sigma, None)
    }

    /// The hash grid and the density network over `points` in blocks of [`INFERENCE_BLOCK`]:
    /// densities into `sigma: [n]`, the network's outputs into `h: [n, 16]` when given (else
    /// into one block's scratch).
    fn infer(&self, points: &[f32], sigma: &mut [f32], mut h: Option<&mut [f32]>) -> Result<()> {
        let n = points.len() / 3;
        let od = self.grid.output_dim();
        let rows = INFERENCE_BLOCK.min(n);
        let mut enc = vec![0.0; rows * od];
        let mut scratch = if h.is_none() {
            vec![0.0; rows * GEO]
        } else {
            Vec::new()
        };
        for (b, (p, sb)) in points
            .chunks(3 * INFERENCE_BLOCK)
            .zip(sigma.chunks_mut(INFERENCE_BLOCK))
            .enumerate()
        {
            let m = p.len() / 3;
            let hb = match h.as_deref_mut() {
                Some(h) => &mut h[b * GEO * INFERENCE_BLOCK..][..m * GEO],
                None => &mut scratch[..m * GEO],
            };
            self.grid.forward(p, &mut enc[..m * od])?;
            self.density.forward_inference_into(&enc[..m * od], m, hb)?;
            sigma_of(hb, sb);
        }
        Ok(())
    }

    /// Inference: colours `[n, 3]` from density features `h: [n, 16]` and view encodings
    /// `ray_sh[ray_of[i]]`.
    pub fn colour(&self, h: &[f32], ray_sh: &[f32], ray_of: &[u32]) -> Result<Vec<f32>> {
        let n = h.len() / GEO;
        let mut cin = vec![0.0; n * (SH + GEO)];
        cin.par_chunks_mut(SH + GEO)
            .zip(h.par_chunks(GEO))
            .zip(ray_of.par_iter())
            .for_each(|((c, hr), &r)| {
                let r = r as usize;
                c[..SH].copy_from_slice(&ray_sh[r * SH..(r + 1) * SH]);
                c[SH..].copy_from_slice(hr);
            });
        Ok(self.colour.forward_inference(&cin, n)?)
    }
}
