//! The model: positional encoding of the 2D coordinate, then the MLP; inference over
//! coordinates and over whole images in bounded memory.

use encoding::{Encoding, PositionalEncoding};
use mlp::Mlp;

use crate::config::FieldConfig;
use crate::error::Error;

/// Pixels per chunk of [`Field2d::render`] (and of the full-image PSNR): the encoded chunk is
/// `4 * 32,768 * 42` bytes = 5.5 MB at `L = 10`.
pub(crate) const RENDER_CHUNK_PIXELS: usize = 1 << 15;

/// A named parameter tensor of a [`Field2d`], for checkpoints.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor<'a> {
    /// `layers.{l}.weight` or `layers.{l}.bias` (`l` from 0).
    pub name: String,
    /// `[in, out]` for a weight (transposed relative to PyTorch's `nn.Linear.weight`), `[out]`
    /// for a bias.
    pub shape: Vec<usize>,
    /// The values, row-major.
    pub data: &'a [f32],
}

/// The 2D neural field `rgb = sigmoid(MLP(gamma(x, y)))`: coordinates `[n, 2]` in [0, 1]^2
/// (see [`crate::sampler`] for the pixel convention) to colours `[n, 3]` in (0, 1).
#[derive(Clone, Debug)]
pub struct Field2d {
    config: FieldConfig,
    encoding: PositionalEncoding,
    mlp: Mlp,
}

impl Field2d {
    /// The model of `config`, initialised as PyTorch initialises `nn.Linear` (see
    /// [`Mlp::new`]) from `config.seed`.
    ///
    /// Errors: an invalid config ([`FieldConfig::validate`]).
    pub fn new(config: &FieldConfig) -> Result<Field2d, Error> {
        config.validate()?;
        let encoding = PositionalEncoding::new(2, config.freqs)?;
        let mlp = Mlp::new(&config.mlp_config())?;
        debug_assert_eq!(encoding.output_dim(), mlp.input_width());
        Ok(Field2d {
            config: *config,
            encoding,
            mlp,
        })
    }

    /// The config it was built from.
    pub fn config(&self) -> &FieldConfig {
        &self.config
    }

    /// The positional encoding (2 dims, `freqs` frequencies, raw input kept).
    pub fn encoding(&self) -> &PositionalEncoding {
        &self.encoding
    }

    /// The MLP.
    pub fn mlp(&self) -> &Mlp {
        &self.mlp
    }

    /// The MLP, mutable (for the optimiser).
    pub fn mlp_mut(&mut self) -> &mut Mlp {
        &mut self.mlp
    }

    /// Number of parameters (all in the MLP; the encoding has none).
    pub fn num_params(&self) -> usize {
        self.mlp.num_params()
    }

    /// All parameters, flat, in the order of [`Field2d::tensors`].
    pub fn params(&self) -> &[f32] {
        self.mlp.params()
    }

    /// Replaces all parameters (e.g. from a checkpoint).
    ///
    /// Errors: a length other than [`Field2d::num_params`], or a non-finite value.
    pub fn set_params(&mut self, params: &[f32]) -> Result<(), Error> {
        if params.len() != self.num_params() {
            return Err(Error::Length {
                what: "parameters",
                expected: self.num_params(),
                got: params.len(),
            });
        }
        if let Some(v) = params.iter().find(|v| !v.is_finite()) {
            return Err(Error::config("a parameter", "finite", v));
        }
        self.mlp.params_mut().copy_from_slice(params);
        Ok(())
    }

    /// The parameters as named tensors (`layers.{l}.weight` [in, out], `layers.{l}.bias`
    /// \[out\]), in buffer order; their data tile [`Field2d::params`].
    pub fn tensors(&self) -> Vec<Tensor<'_>> {
        let p = self.mlp.params();
        self.mlp
            .tensors()
            .into_iter()
            .map(|t| Tensor {
                name: t.name,
                shape: t.shape,
                data: &p[t.range],
            })
            .collect()
    }

    /// Colours `[n, 3]` at coordinates `coords: [n, 2]` (inference, bounded scratch).
    ///
    /// Errors: an odd length, or a non-finite coordinate.
    pub fn predict(&self, coords: &[f32]) -> Result<Vec<f32>, Error> {
        if !coords.len().is_multiple_of(2) {
            return Err(Error::Length {
                what: "coordinates",
                expected: coords.len() / 2 * 2,
                got: coords.len(),
            });
        }
        let n = coords.len() / 2;
        let mut out = vec![0.0; 3 * n];
        let chunk = RENDER_CHUNK_PIXELS;
        let mut enc = vec![0.0; chunk.min(n) * self.mlp.input_width()];
        for (c, o) in coords.chunks(2 * chunk).zip(out.chunks_mut(3 * chunk)) {
            let m = c.len() / 2;
            let e = &mut enc[..m * self.mlp.input_width()];
            self.encoding.forward(c, e)?;
            self.mlp.forward_inference_into(e, m, o)?;
        }
        Ok(out)
    }

    /// The field at every pixel centre of a `width x height` grid: `[height, width, 3]`
    /// (pixel (u, v) at `((u + 0.5) / width, (v + 0.5) / height)`), computed in chunks of
    /// whole rows of about 32,768 pixels, so the memory besides the result is a few MB
    /// whatever the size. Rendering at another size than the training image's samples the
    /// same continuous field more or less densely.
    ///
    /// Errors: an empty size.
    pub fn render(&self, width: u32, height: u32) -> Result<Vec<f32>, Error> {
        let mut out = vec![0.0; width as usize * height as usize * 3];
        self.render_chunks(width, height, |v0, colors| {
            let start = v0 as usize * width as usize * 3;
            out[start..start + colors.len()].copy_from_slice(colors);
        })?;
        Ok(out)
    }

    /// Calls `f(first_row, colors)` for consecutive chunks of whole rows of the
    /// `width x height` rendering, `colors: [rows, width, 3]`.
    pub(crate) fn render_chunks<F>(&self, width: u32, height: u32, mut f: F) -> Result<(), Error>
    where
        F: FnMut(u32, &[f32]),
    {
        if width == 0 || height == 0 {
            return Err(Error::EmptyImage { width, height });
        }
        let w = width as usize;
        let rows_per_chunk = (RENDER_CHUNK_PIXELS / w).clamp(1, height as usize) as u32;
        let max_pixels = rows_per_chunk as usize * w;
        let d = self.mlp.input_width();
        let mut coords = vec![0.0f32; 2 * max_pixels];
        let mut enc = vec![0.0f32; d * max_pixels];
        let mut colors = vec![0.0f32; 3 * max_pixels];
        let (wf, hf) = (width as f32, height as f32);
        let mut v0 = 0;
        while v0 < height {
            let rows = rows_per_chunk.min(height - v0);
            let m = rows as usize * w;
            for (i, xy) in coords[..2 * m].chunks_exact_mut(2).enumerate() {
                let (u, v) = (i % w, v0 as usize + i / w);
                xy[0] = (u as f32 + 0.5) / wf;
                xy[1] = (v as f32 + 0.5) / hf;
            }
            self.encoding.forward(&coords[..2 * m], &mut enc[..d * m])?;
            self.mlp
                .forward_inference_into(&enc[..d * m], m, &mut colors[..3 * m])?;
            f(v0, &colors[..3 * m]);
            v0 += rows;
        }
        Ok(())
    }
}
