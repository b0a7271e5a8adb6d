//! The radiance field: encodings and three MLPs, with a training forward that keeps what the
//! hand-written backward needs, and a bounded-memory inference forward.

use encoding::{Encoding, PositionalEncoding};
use mlp::{Activation, Cache, Mlp, MlpConfig, TensorInfo};

use crate::config::ModelConfig;
use crate::error::{Error, Result};

/// A radiance field `F(x, d) = (sigma, c)`, built from a [`ModelConfig`].
///
/// Networks (each an [`Mlp`] with its own flat parameter buffer):
/// - `trunk`: `PE(x)` `[m, 3 + 6 L_x]` -> `depth` ReLU layers of `width` (skip at `skip`);
/// - `head`: `width -> 1 + feature`, linear: column 0 is the density pre-activation `s`
///   (`sigma = act(s)`), columns `1..` the feature `f`;
/// - `colour`: `[f, PE(d)]` -> `colour_width` (ReLU) -> 3 (sigmoid).
#[derive(Debug, Clone)]
pub struct RadianceField {
    config: ModelConfig,
    pos: PositionalEncoding,
    dir: Option<PositionalEncoding>,
    trunk: Mlp,
    head: Mlp,
    colour: Mlp,
}

/// Parameter gradients of a [`RadianceField`], one buffer per network (same layouts as the
/// networks' parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldGrads {
    /// Gradients of the trunk's parameters.
    pub trunk: Vec<f32>,
    /// Gradients of the head's parameters.
    pub head: Vec<f32>,
    /// Gradients of the colour branch's parameters.
    pub colour: Vec<f32>,
}

impl FieldGrads {
    /// Sets every gradient to 0.
    pub fn zero(&mut self) {
        self.trunk.fill(0.0);
        self.head.fill(0.0);
        self.colour.fill(0.0);
    }

    /// Whether every gradient is finite.
    pub fn all_finite(&self) -> bool {
        [&self.trunk, &self.head, &self.colour]
            .iter()
            .all(|g| g.iter().all(|v| v.is_finite()))
    }

    /// The three buffers in the order trunk, head, colour.
    pub fn parts(&self) -> [&[f32]; 3] {
        [&self.trunk, &self.head, &self.colour]
    }
}

/// What one training forward keeps for the backward, reused between chunks (no allocation once
/// sized). Created empty with [`Workspace::default`].
#[derive(Debug, Default, Clone)]
pub struct Workspace {
    enc: Vec<f32>,
    dir_enc: Vec<f32>,
    trunk: Cache,
    head: Cache,
    colour_in: Vec<f32>,
    colour: Cache,
    sigma: Vec<f32>,
    d_colour_in: Vec<f32>,
    d_head: Vec<f32>,
    d_trunk: Vec<f32>,
    rays: usize,
    samples: usize,
}

impl Workspace {
    /// Densities `sigma >= 0` of the last training forward, `[m]`.
    pub fn sigma(&self) -> &[f32] {
        &self.sigma
    }

    /// Colours in `(0, 1)` of the last training forward, `[m, 3]`.
    pub fn rgb(&self) -> &[f32] {
        self.colour.output()
    }

    /// Bytes held by the buffers and caches (the memory of one chunk).
    pub fn bytes(&self) -> usize {
        let v = self.enc.capacity()
            + self.dir_enc.capacity()
            + self.colour_in.capacity()
            + self.sigma.capacity()
            + self.d_colour_in.capacity()
            + self.d_head.capacity()
            + self.d_trunk.capacity();
        4 * v + self.trunk.bytes() + self.head.bytes() + self.colour.bytes()
    }
}

fn resize(v: &mut Vec<f32>, n: usize) {
    if v.len() != n {
        v.resize(n, 0.0);
    }
}

impl RadianceField {
    /// A freshly initialised field (PyTorch-style uniform initialisation from `config.seed`:
    /// the trunk from `seed`, the head from `seed + 1`, the colour branch from `seed + 2`).
    pub fn new(config: &ModelConfig) -> Result<Self> {
        config.validate()?;
        let pos = PositionalEncoding::new(3, config.pos_freqs)?;
        let dir = config
            .dir_freqs
            .map(|l| PositionalEncoding::new(3, l))
            .transpose()?;
        let mut widths = vec![pos.output_dim()];
        widths.extend(std::iter::repeat_n(config.width, config.depth));
        let trunk = Mlp::new(
            &MlpConfig::new(widths)
                .with_output(Activation::Relu)
                .with_skips(config.skip.into_iter().collect())
                .with_seed(config.seed),
        )?;
        let head = Mlp::new(
            &MlpConfig::new(vec![config.width, 1 + config.feature])
                .with_seed(config.seed.wrapping_add(1)),
        )?;
        let colour = Mlp::new(
            &MlpConfig::new(vec![
                config.feature + config.dir_dim(),
                config.colour_width,
                3,
            ])
            .with_output(Activation::Sigmoid)
            .with_seed(config.seed.wrapping_add(2)),
        )?;
        Ok(RadianceField {
            config: config.clone(),
            pos,
            dir,
            trunk,
            head,
            colour,
        })
    }

    /// The architecture.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The three networks, in the order trunk, head, colour, with their names.
    pub fn networks(&self) -> [(&'static str, &Mlp); 3] {
        [
            ("trunk", &self.trunk),
            ("head", &self.head),
            ("colour", &self.colour),
        ]
    }

    /// Mutable parameters of the three networks, in the order of [`RadianceField::networks`].
    pub fn params_mut(&mut self) -> [&mut [f32]; 3] {
        [
            self.trunk.params_mut(),
            self.head.params_mut(),
            self.colour.params_mut(),
        ]
    }

    /// Every named tensor: `trunk.layers.0.weight`, ..., with shapes and ranges in the
    /// network's buffer, and the index of that network (0 trunk, 1 head, 2 colour).
    pub fn tensors(&self) -> Vec<(usize, TensorInfo)> {
        let mut out = Vec::new();
        for (i, (name, net)) in self.networks().into_iter().enumerate() {
            for mut t in net.tensors() {
                t.name = format!("{name}.{}", t.name);
                out.push((i, t));
            }
        }
        out
    }

    /// Total number of parameters.
    pub fn num_params(&self) -> usize {
        self.trunk.num_params() + self.head.num_params() + self.colour.num_params()
    }

    /// Zero gradients of the right sizes.
    pub fn zero_grads(&self) -> FieldGrads {
        FieldGrads {
            trunk: self.trunk.zero_grads(),
            head: self.head.zero_grads(),
            colour: self.colour.zero_grads(),
        }
    }

    /// Floating-point operations of one forward per sample (multiply-adds count 2).
    pub fn forward_flops_per_sample(&self) -> u64 {
        self.trunk.forward_flops_per_row()
            + self.head.forward_flops_per_row()
            + self.colour.forward_flops_per_row()
    }

    /// Floating-point operations of one backward per sample (weight and input gradients).
    pub fn backward_flops_per_sample(&self) -> u64 {
        self.trunk.backward_flops_per_row(false)
            + self.head.backward_flops_per_row(true)
            + self.colour.backward_flops_per_row(true)
    }

    /// Training forward for `rays` rays of `samples` samples each: `points: [rays * samples, 3]`
    /// (row `r * samples + i` is sample `i` of ray `r`), `dirs: [rays, 3]` unit view
    /// directions. Fills `ws` with the densities ([`Workspace::sigma`]), colours
    /// ([`Workspace::rgb`]) and everything [`RadianceField::backward`] needs.
    pub fn forward_train(
        &self,
        points: &[f32],
        dirs: &[f32],
        samples: usize,
        ws: &mut Workspace,
    ) -> Result<()> {
        let (rays, m) = self.check_shapes(points, dirs, samples)?;
        ws.rays = rays;
        ws.samples = samples;
        resize(&mut ws.enc, m * self.pos.output_dim());
        self.pos.forward(points, &mut ws.enc)?;
        let h = self.trunk.forward_train(&ws.enc, m, &mut ws.trunk)?;
        let head = self.head.forward_train(h, m, &mut ws.head)?;
        resize(&mut ws.sigma, m);
        let hw = 1 + self.config.feature;
        let act = self.config.density;
        for (s, row) in ws.sigma.iter_mut().zip(head.chunks_exact(hw)) {
            *s = act.apply(row[0]);
        }
        self.colour_input(head, dirs, samples, &mut ws.dir_enc, &mut ws.colour_in)?;
        self.colour
            .forward_train(&ws.colour_in, m, &mut ws.colour)?;
        Ok(())
    }

    /// Builds the colour branch's input `[f, PE(d)]`, `[m, feature + dir_dim]`, from the head's
    /// output `[m, 1 + feature]` and the per-ray directions.
    fn colour_input(
        &self,
        head: &[f32],
        dirs: &[f32],
        samples: usize,
        dir_enc: &mut Vec<f32>,
        out: &mut Vec<f32>,
    ) -> Result<()> {
        let f = self.config.feature;
        let dd = self.config.dir_dim();
        let m = head.len() / (1 + f);
        resize(out, m * (f + dd));
        if let Some(enc) = &self.dir {
            resize(dir_enc, (m / samples) * dd);
            enc.forward(dirs, dir_enc)?;
        }
        for (i, (o, hrow)) in out
            .chunks_exact_mut(f + dd)
            .zip(head.chunks_exact(1 + f))
            .enumerate()
        {
            o[..f].copy_from_slice(&hrow[1..]);
            if dd > 0 {
                let r = i / samples;
                o[f..].copy_from_slice(&dir_enc[r * dd..(r + 1) * dd]);
            }
        }
        Ok(())
    }

    /// Backward of the last [`RadianceField::forward_train`] into `ws`: from `d_sigma: [m]` and
    /// `d_rgb: [m, 3]` (the gradients of the loss with respect to the densities and colours),
    /// ADDS the parameter gradients into `grads`.
    pub fn backward(
        &self,
        d_sigma: &[f32],
        d_rgb: &[f32],
        ws: &mut Workspace,
        grads: &mut FieldGrads,
    ) -> Result<()> {
        let m = ws.rays * ws.samples;
        check_len("d_sigma [m]", d_sigma.len(), m)?;
        check_len("d_rgb [m, 3]", d_rgb.len(), m * 3)?;
        let f = self.config.feature;
        let dd = self.config.dir_dim();
        resize(&mut ws.d_colour_in, m * (f + dd));
        self.colour.backward(
            &mut ws.colour,
            d_rgb,
            &mut grads.colour,
            Some(&mut ws.d_colour_in),
        )?;
        resize(&mut ws.d_head, m * (1 + f));
        let act = self.config.density;
        let pre = ws.head.output();
        for (((dh, pre), dc), &ds) in ws
            .d_head
            .chunks_exact_mut(1 + f)
            .zip(pre.chunks_exact(1 + f))
            .zip(ws.d_colour_in.chunks_exact(f + dd))
            .zip(d_sigma)
        {
            dh[0] = ds * act.derivative(pre[0]);
            dh[1..].copy_from_slice(&dc[..f]);
        }
        resize(&mut ws.d_trunk, m * self.config.width);
        self.head.backward(
            &mut ws.head,
            &ws.d_head,
            &mut grads.head,
            Some(&mut ws.d_trunk),
        )?;
        self.trunk
            .backward(&mut ws.trunk, &ws.d_trunk, &mut grads.trunk, None)?;
        Ok(())
    }

    /// Inference: densities `[m]` and colours `[m, 3]` at `points: [rays * samples, 3]` seen
    /// along `dirs: [rays, 3]`, without a cache (memory of a few row chunks per thread
    /// besides the outputs).
    pub fn query(
        &self,
        points: &[f32],
        dirs: &[f32],
        samples: usize,
    ) -> Result<(Vec<f32>, Vec<f32>)> {
        let (_, m) = self.check_shapes(points, dirs, samples)?;
        let (sigma, head) = self.head_inference(points)?;
        let (mut dir_enc, mut colour_in) = (Vec::new(), Vec::new());
        self.colour_input(&head, dirs, samples, &mut dir_enc, &mut colour_in)?;
        drop(head);
        let rgb = self.colour.forward_inference(&colour_in, m)?;
        Ok((sigma, rgb))
    }

    /// Densities only at `points: [m, 3]` (the colour branch is skipped).
    pub fn density(&self, points: &[f32]) -> Result<Vec<f32>> {
        Ok(self.head_inference(points)?.0)
    }

    /// Inference through the encoding, trunk and head at `points: [m, 3]`: the densities `[m]`
    /// and the head's output `[m, 1 + feature]` (which the colour branch reads).
    fn head_inference(&self, points: &[f32]) -> Result<(Vec<f32>, Vec<f32>)> {
        let m = rows3("points", points.len())?;
        let enc = self.pos.encode(points)?;
        let h = self.trunk.forward_inference(&enc, m)?;
        drop(enc);
        let head = self.head.forward_inference(&h, m)?;
        let act = self.config.density;
        let sigma = head
            .chunks_exact(1 + self.config.feature)
            .map(|row| act.apply(row[0]))
            .collect();
        Ok((sigma, head))
    }

    fn check_shapes(&self, points: &[f32], dirs: &[f32], samples: usize) -> Result<(usize, usize)> {
        if samples == 0 {
            return Err(Error::config("samples", ">= 1", 0));
        }
        let rays = rows3("dirs [rays, 3]", dirs.len())?;
        check_len(
            "points [rays * samples, 3]",
            points.len(),
            rays * samples * 3,
        )?;
        Ok((rays, rays * samples))
    }
}

/// The number of rows of an `[n, 3]` array of `len` values.
fn rows3(what: &'static str, len: usize) -> Result<usize> {
    if !len.is_multiple_of(3) {
        return Err(Error::config(what, "a multiple of 3 values", len));
    }
    Ok(len / 3)
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<()> {
    if got != expected {
        return Err(Error::Config {
            what,
            requirement: "of the length the batch implies",
            value: format!("{got} values, expected {expected}"),
        });
    }
    Ok(())
}
