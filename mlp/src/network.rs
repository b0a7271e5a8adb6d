//! The multilayer perceptron: layers of `y = act(x W + b)` with optional skip connections, its
//! training forward (filling a reusable [`Cache`]), its backward, a bounded-memory inference
//! forward and gradient accumulation over row chunks.
//!
//! # Layout
//! All parameters live in one flat `Vec<f32>` ([`Mlp::params`]): layer by layer, the weight
//! `W_l: [in_l, out_l]` (row-major) then the bias `b_l: [out_l]`; [`Mlp::tensors`] names each
//! range (`layers.3.weight`, `layers.3.bias`). A skip layer `l` (one listed in
//! [`MlpConfig::skips`]) takes `[x, h_{l-1}]` — the network input concatenated with the
//! previous activation, input first, as PyTorch NeRF's `torch.cat([input_pts, h], -1)` — so its
//! weight has `in_l = in_0 + out_{l-1}` rows: the first `in_0` rows act on x, the last
//! `out_{l-1}` rows on h. No concatenation is ever copied: the layer runs two GEMMs into the same
//! output (`x W_x`, then `+= h W_h`), and its backward two GEMMs likewise (the gradient with
//! respect to x adds into `grad_input`).
//!
//! Weights are stored as `[in, out]`, i.e. transposed relative to PyTorch's `nn.Linear.weight`
//! (`[out, in]`): a checkpoint converts with one transpose per weight (the skip layer's rows
//! then line up with PyTorch's columns, x first).
//!
//! # Execution
//! Each layer's weights are packed once per call ([`crate::gemm::PackedB`], kept in the
//! [`Cache`] for reuse: `W` for the forward, `W^T` for the backward's `dh = g W^T`) and shared
//! read-only by all threads. The rows are cut into chunks of balanced sizes whose number
//! depends only on n and [`Mlp::row_chunk`] (the most rows per chunk), never on the thread
//! count: `ceil(n / row_chunk)` rounded up to a multiple of 8 (so two or four threads get
//! equal shares), of 32 beyond 32 chunks, but no chunk cut below 128 rows by that rounding
//! (10,000 rows: 8 chunks of 1,250; 65,536: 32 of 2,048). The chunks run in parallel with
//! rayon, one task per chunk, each through all layers with single-threaded products
//! ([`crate::gemm::sgemm_packed_serial`]; no synchronisation per GEMM): per layer, one (or
//! two, at a skip) GEMM with the bias and ReLU applied in its write-back
//! ([`crate::gemm::Epilogue`]; sigmoid and softplus take one more pass).
//!
//! The backward runs consecutive chunks in gradient groups (one group per chunk up to 32
//! chunks, 32 groups beyond), the groups in parallel: per chunk, from the last layer down, one
//! fused pass for the activation derivative and the bias-gradient column sums (f64, in blocks
//! of 128 rows), the weight gradient `dW = beta dW + h^T g` and `dh = g W^T`, all on the task's
//! thread. Group 0 adds into the caller's `grads`, every other group writes its own buffer
//! (kept in the [`Cache`]); the buffers are then added into `grads` in group order (in
//! parallel over parameter ranges) and the bias sums, in f64, likewise. Every sum's order is
//! fixed by n and the architecture, so results are bit-identical for any number of threads.
//!
//! # Memory
//! The training cache keeps a copy of the input x and each layer's post-activation output,
//! nothing else (no pre-activations: every activation's derivative is computed from its
//! output; no concatenated copies). That is `4 * (in_0 + sum_l out_l)` bytes per row
//! ([`Mlp::cache_bytes_per_row`]); for the spec NeRF trunk (63 inputs, 8 layers of 256),
//! `4 * (63 + 8 * 256) = 8,444` bytes per row, 553 MB at 65,536 rows. Backward scratch, held
//! in the cache and reused: two chunk-sized buffers per running task
//! (`2 * 4 * row_chunk * max width`, 4 MiB for the trunk) and `groups - 1` gradient buffers of
//! [`Mlp::num_params`] floats (at most 31: 61 MB for the trunk's 493,056 parameters).

use std::ops::Range;
use std::sync::Mutex;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::activation::Activation;
use crate::elementwise::{activation_grad_colsum_serial, activation_in_place_serial, SUB_ROWS};
use crate::error::{check_len, Error};
use crate::gemm::{sgemm_packed_serial, sgemm_with_serial, Epilogue, MatRef, PackedB};
use crate::linear::init_uniform;

/// The number of row chunks is a multiple of this (when there are enough rows), so that a few
/// threads get equal shares.
const CHUNK_MULTIPLE: usize = 8;
/// Chunks are not cut below this many rows (a small batch gets fewer chunks).
const MIN_CHUNK_ROWS: usize = SUB_ROWS;
/// At most this many gradient groups (each a run of consecutive chunks with its own gradient
/// buffer in the backward), bounding the backward's scratch to `MAX_GROUPS * num_params` floats.
const MAX_GROUPS: usize = 32;
/// Parameters per parallel block of the reduction of the group gradients.
const REDUCE_BLOCK: usize = 1 << 14;

/// How `n` rows are cut: `chunks` chunks of balanced sizes (rows `c * n / chunks ..
/// (c + 1) * n / chunks`), in `groups` groups of `chunks / groups` consecutive chunks. A
/// function of `n` and the maximum rows per chunk only (never of the thread count).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Plan {
    n: usize,
    chunks: usize,
    groups: usize,
}

impl Plan {
    /// At most `max_rows` rows per chunk; `ceil(n / max_rows)` chunks rounded up to a multiple
    /// of [`CHUNK_MULTIPLE`] (of [`MAX_GROUPS`] beyond that many), but no chunk below
    /// [`MIN_CHUNK_ROWS`] rows where that rounding is what would make them so small (and never
    /// more chunks than rows).
    fn new(n: usize, max_rows: usize) -> Plan {
        if n == 0 {
            return Plan {
                n,
                chunks: 0,
                groups: 0,
            };
        }
        let need = n.div_ceil(max_rows.max(1));
        let (chunks, groups) = if need > MAX_GROUPS {
            let c = need.next_multiple_of(MAX_GROUPS);
            if c <= n {
                (c, MAX_GROUPS)
            } else {
                // Chunks of about one row: no rounding up, the most groups that divide them.
                let g = (1..=MAX_GROUPS)
                    .rev()
                    .find(|&g| need.is_multiple_of(g))
                    .unwrap_or(1);
                (need, g)
            }
        } else {
            let c = need
                .next_multiple_of(CHUNK_MULTIPLE)
                .min(n.div_ceil(MIN_CHUNK_ROWS))
                .max(need);
            (c, c)
        };
        Plan { n, chunks, groups }
    }

    /// Rows of chunk `c`.
    fn chunk(&self, c: usize) -> Range<usize> {
        c * self.n / self.chunks..(c + 1) * self.n / self.chunks
    }

    /// Chunks of group `g`.
    fn group_chunks(&self, g: usize) -> Range<usize> {
        let per = self.chunks / self.groups;
        g * per..(g + 1) * per
    }

    /// Rows of group `g`.
    fn group(&self, g: usize) -> Range<usize> {
        let c = self.group_chunks(g);
        self.chunk(c.start).start..self.chunk(c.end - 1).end
    }

    /// The most rows of any chunk.
    fn max_rows(&self) -> usize {
        self.n.div_ceil(self.chunks.max(1))
    }
}

/// Splits `v` into consecutive pieces of `width * rows` values for the row ranges `ranges`
/// (which tile `0..v.len() / width` in order).
fn split_rows<T>(
    mut v: &mut [T],
    width: usize,
    ranges: impl Iterator<Item = Range<usize>>,
) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    for r in ranges {
        let (head, tail) = std::mem::take(&mut v).split_at_mut(r.len() * width);
        out.push(head);
        v = tail;
    }
    out
}

/// One forward task: its rows, their slice of the cached x, and of each layer's activation.
type ChunkRows<'a> = (Range<usize>, &'a mut [f32], Vec<&'a mut [f32]>);

/// One backward task's chunk-sized scratch.
#[derive(Clone, Debug, Default)]
struct Scratch {
    ga: Vec<f32>,
    gb: Vec<f32>,
    partials: Vec<f64>,
}

/// Scratch buffers handed to parallel tasks (one per task running at a time), kept for reuse.
#[derive(Debug, Default)]
struct ScratchPool(Mutex<Vec<Scratch>>);

impl ScratchPool {
    fn take(&self) -> Scratch {
        self.0
            .lock()
            .map(|mut v| v.pop())
            .ok()
            .flatten()
            .unwrap_or_default()
    }
    fn put(&self, s: Scratch) {
        if let Ok(mut v) = self.0.lock() {
            v.push(s);
        }
    }
}

impl Clone for ScratchPool {
    /// A clone starts with no scratch (it is only reused memory).
    fn clone(&self) -> Self {
        ScratchPool::default()
    }
}

/// Elements (rows x widest layer) of one chunk of rows: 2^19 f32 = 2 MiB, one core's L2.
/// (The default maximum rows per chunk; see the module docs for how rows are cut.) Measured
/// before the chunks ran in parallel (each GEMM was split over the threads then) on the 2-core reference machine with the packed, fused layers (chunk sizes
/// interleaved in one run, `MLP_TUNE_CHUNKS=1 cargo bench -p benches --bench mlp`, three runs
/// under load from other processes), time relative to 2,048 rows for 2,048 / 4,096 / 8,192 /
/// the whole batch: spec trunk at 65,536 rows 1.00 / 1.00-1.01 / 1.05-1.08 / 0.92-0.99; 2D
/// field at 10,000 rows 1.00 / 1.03-1.11 / 1.13-1.20 / 1.15-1.21. The whole batch (weight
/// gradients by split-K over all rows) is up to 8 % faster for the trunk but needs scratch of
/// `2 * 4 * n * 256` bytes (128 MiB at 65,536 rows; `Mlp::with_row_chunk(n)` selects it);
/// 2,048 rows is best or within noise elsewhere with bounded memory. (An earlier run, unpacked
/// and unfused, found 512 and 1,024 rows 10-25 % slower than 2,048.)
const CHUNK_ELEMS: usize = 1 << 19;

/// The number of rows per chunk for a widest layer of `max_width`: [`NARROW_ROWS`] up to
/// [`NARROW_WIDTH`], else `2^19 / max_width` rounded down to a multiple of 128, within
/// [256, 16384] (2,048 rows for 256-wide layers). It depends on the architecture only, never on the thread count, so results are
/// reproducible.
fn row_chunk_for(max_width: usize) -> usize {
    if max_width <= NARROW_WIDTH {
        return NARROW_ROWS;
    }
    let rows = CHUNK_ELEMS / max_width.max(1);
    (rows / SUB_ROWS * SUB_ROWS).clamp(256, 16384)
}

/// Networks at most this wide (the fast preset's 16-64) use [`NARROW_ROWS`] rows per chunk.
const NARROW_WIDTH: usize = 64;
/// Rows per chunk of narrow networks: 1,024 (a chunk's activations and the backward's two
/// scratch buffers, 256 KiB each at width 64, stay in L2 together). Measured 2026-12-13 under
/// heavy load (load average 6 on the 2 cores; interleaved in one run, best of 12, forward +
/// backward with `grad_input`, 131,072 rows), time relative to 1,024 rows for 8,192 / 4,096 /
/// 2,048 rows: density net 32 -> 64 -> 16 1.48 / 1.26 / 1.15 on two threads, 1.05 / 1.20 /
/// 1.01 on one; colour net 32 -> 64 -> 64 -> 3 1.51 / 1.13 / 1.07 and 1.50 / 1.46 / 1.25.
const NARROW_ROWS: usize = 1024;

/// The description of an MLP.
#[derive(Clone, Debug, PartialEq)]
pub struct MlpConfig {
    /// `[input, hidden..., output]`: layer `l` maps `widths[l]` (plus `widths[0]` at a skip) to
    /// `widths[l + 1]`; `widths.len() - 1` layers. At least 2 entries, all >= 1.
    pub widths: Vec<usize>,
    /// The activation after every layer but the last.
    pub hidden: Activation,
    /// The activation after the last layer.
    pub output: Activation,
    /// Indices (0-based) of the layers whose input is `[x, h]`: the network input x
    /// concatenated again, first, with the previous layer's activation h. Each in `1..layers`
    /// (layer 0's input is x already), no repeats. "Concatenated again after the k-th layer"
    /// (counting layers from 1) is `skips = vec![k]`: layer k (0-based), the (k+1)-th, takes
    /// `[x, h_{k-1}]`. The spec NeRF trunk ("after the 4th") uses `vec![4]`. (PyTorch NeRF's
    /// `skips=[4]` concatenates after its 0-based layer 4, the 5th: that is `vec![5]` here.)
    pub skips: Vec<usize>,
    /// Seed of the initialisation (`ChaCha8Rng::seed_from_u64`).
    pub seed: u64,
}

impl MlpConfig {
    /// An MLP with the given widths, ReLU hidden activations, identity output, no skips, seed 0.
    pub fn new(widths: Vec<usize>) -> Self {
        MlpConfig {
            widths,
            hidden: Activation::Relu,
            output: Activation::Identity,
            skips: Vec::new(),
            seed: 0,
        }
    }

    /// The same config with another hidden activation.
    pub fn with_hidden(mut self, a: Activation) -> Self {
        self.hidden = a;
        self
    }

    /// The same config with another output activation.
    pub fn with_output(mut self, a: Activation) -> Self {
        self.output = a;
        self
    }

    /// The same config with these skip layers.
    pub fn with_skips(mut self, skips: Vec<usize>) -> Self {
        self.skips = skips;
        self
    }

    /// The same config with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The course's 2D field: `42 -> 256 -> 256 -> 256 -> 3`, ReLU, sigmoid output
    /// (positional encoding with L = 10 of 2D coordinates gives `2 + 2 * 2 * 10 = 42` inputs).
    pub fn spec_field2d() -> Self {
        MlpConfig::new(vec![42, 256, 256, 256, 3]).with_output(Activation::Sigmoid)
    }

    /// The spec NeRF trunk: `63 -> 8 x 256`, ReLU throughout (output included: the trunk's
    /// output is the feature the heads read), with the encoded position "concatenated again
    /// after the 4th" layer (DESIGN.md): the 5th layer (0-based index 4, `skips = vec![4]`)
    /// takes `[x, h_3]` (`63 + 256 = 319` inputs).
    pub fn spec_nerf_trunk() -> Self {
        MlpConfig::new(vec![63, 256, 256, 256, 256, 256, 256, 256, 256])
            .with_output(Activation::Relu)
            .with_skips(vec![4])
    }
}

/// The name, shape and range in the flat parameter buffer of one tensor.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorInfo {
    /// `layers.{l}.weight` or `layers.{l}.bias`.
    pub name: String,
    /// `[in, out]` for a weight, `[out]` for a bias.
    pub shape: Vec<usize>,
    /// Where it lies in [`Mlp::params`].
    pub range: Range<usize>,
}

/// One layer's shape and place in the parameter buffer.
#[derive(Clone, Debug)]
struct Layer {
    /// Width of the previous activation (or of x for layer 0).
    inputs: usize,
    /// Extra inputs from x at a skip layer (0 otherwise).
    skip_inputs: usize,
    outputs: usize,
    /// Offset of W in the parameter buffer.
    offset: usize,
    act: Activation,
}

impl Layer {
    fn fan_in(&self) -> usize {
        self.inputs + self.skip_inputs
    }
    fn weight_len(&self) -> usize {
        self.fan_in() * self.outputs
    }
    fn num_params(&self) -> usize {
        self.weight_len() + self.outputs
    }
    /// Range of W_x (the first `skip_inputs` rows, acting on x at a skip layer; empty
    /// otherwise).
    fn w_x(&self) -> Range<usize> {
        self.offset..self.offset + self.skip_inputs * self.outputs
    }
    /// Range of W_h (the rows acting on h: the last `inputs` rows).
    fn w_h(&self) -> Range<usize> {
        self.offset + self.skip_inputs * self.outputs..self.offset + self.weight_len()
    }
    /// The write-back of the layer's GEMM: bias, and ReLU when that is the activation.
    fn epilogue<'p>(&self, params: &'p [f32]) -> Epilogue<'p> {
        Epilogue {
            bias: Some(&params[self.b()]),
            relu: self.act == Activation::Relu,
        }
    }
    /// Whether an activation pass must follow the GEMM (not for identity and ReLU).
    fn needs_activation_pass(&self) -> bool {
        !matches!(self.act, Activation::Identity | Activation::Relu)
    }
    fn b(&self) -> Range<usize> {
        self.offset + self.weight_len()..self.offset + self.num_params()
    }
}

/// A multilayer perceptron with its parameters in one flat buffer.
#[derive(Clone, Debug)]
pub struct Mlp {
    config: MlpConfig,
    layers: Vec<Layer>,
    params: Vec<f32>,
    row_chunk: usize,
}

/// What the backward needs from a training forward, plus reusable backward scratch.
///
/// Holds a copy of the input x: [n, in] and each layer's post-activation output [n, out_l]
/// (see the module docs for the bytes per row). Create one with [`Cache::new`] and pass it to
/// every [`Mlp::forward_train`]: its buffers are resized only when the number of rows grows.
#[derive(Clone, Debug, Default)]
pub struct Cache {
    n: usize,
    /// Widths, skips and activations of the MLP that filled it (to catch mix-ups).
    widths: Vec<usize>,
    skips: Vec<usize>,
    activations: Vec<Activation>,
    x: Vec<f32>,
    acts: Vec<Vec<f32>>,
    /// Packed weights of the forward, per layer: W_h and W_x (empty unless a skip).
    packed: Vec<[PackedB; 2]>,
    /// Packed transposed weights of the backward, per layer: W_h^T and W_x^T.
    packed_t: Vec<[PackedB; 2]>,
    /// Backward scratch: chunk-sized buffers, one per task running at a time.
    pool: ScratchPool,
    /// Weight gradients of gradient groups 1.. (group 0 adds into the caller's buffer):
    /// `(groups - 1) * num_params` values, laid out as the parameters (bias slots unused).
    group_grads: Vec<f32>,
    /// Bias-gradient sums of each group, `groups * sum_l out_l` values in f64.
    group_db: Vec<f64>,
}

impl Cache {
    /// An empty cache.
    pub fn new() -> Self {
        Cache::default()
    }

    /// Rows of the last forward pass.
    pub fn rows(&self) -> usize {
        self.n
    }

    /// The cached input x: [n, in].
    pub fn input(&self) -> &[f32] {
        &self.x
    }

    /// The post-activation output of layer `l`: [n, out_l] (the last one is the MLP's output).
    pub fn activation(&self, l: usize) -> Option<&[f32]> {
        self.acts.get(l).map(|a| a.as_slice())
    }

    /// The MLP's output of the last forward pass: [n, out].
    pub fn output(&self) -> &[f32] {
        self.acts.last().map(|a| a.as_slice()).unwrap_or(&[])
    }

    /// Bytes held for the backward (input copy and activations, not the scratch).
    pub fn bytes(&self) -> usize {
        4 * (self.x.len() + self.acts.iter().map(|a| a.len()).sum::<usize>())
    }
}

fn resize(v: &mut Vec<f32>, len: usize) {
    if v.len() != len {
        v.resize(len, 0.0);
    }
}

impl Mlp {
    /// Builds the MLP and initialises it as PyTorch's `nn.Linear` does (every weight and bias of
    /// layer l ~ `U(-1/sqrt(fan_in), 1/sqrt(fan_in))`, `fan_in` including the skip inputs),
    /// drawing layer by layer, W (row-major) then b, from `ChaCha8Rng::seed_from_u64(seed)`.
    pub fn new(config: &MlpConfig) -> Result<Mlp, Error> {
        let w = &config.widths;
        if w.len() < 2 {
            return Err(Error::TooFewWidths { got: w.len() });
        }
        if let Some(index) = w.iter().position(|&v| v == 0) {
            return Err(Error::ZeroWidth { index });
        }
        config.hidden.validate()?;
        config.output.validate()?;
        let nl = w.len() - 1;
        for (i, &s) in config.skips.iter().enumerate() {
            if s == 0 || s >= nl {
                return Err(Error::SkipOutOfRange {
                    skip: s,
                    layers: nl,
                });
            }
            if config.skips[..i].contains(&s) {
                return Err(Error::DuplicateSkip { skip: s });
            }
        }
        let mut layers = Vec::with_capacity(nl);
        let mut offset = 0;
        for l in 0..nl {
            let layer = Layer {
                inputs: w[l],
                skip_inputs: if config.skips.contains(&l) { w[0] } else { 0 },
                outputs: w[l + 1],
                offset,
                act: if l + 1 == nl {
                    config.output
                } else {
                    config.hidden
                },
            };
            offset += layer.num_params();
            layers.push(layer);
        }
        let mut params = vec![0.0; offset];
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        for layer in &layers {
            let bound = 1.0 / (layer.fan_in() as f32).sqrt();
            init_uniform(
                &mut rng,
                &mut params[layer.offset..layer.offset + layer.num_params()],
                bound,
            );
        }
        let row_chunk = row_chunk_for(*w.iter().max().expect("validated"));
        Ok(Mlp {
            config: config.clone(),
            layers,
            params,
            row_chunk,
        })
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &MlpConfig {
        &self.config
    }

    /// Number of layers (`widths.len() - 1`).
    pub fn num_layers(&self) -> usize {
        self.layers.len()
    }

    /// Features of each input row.
    pub fn input_width(&self) -> usize {
        self.config.widths[0]
    }

    /// Features of each output row.
    pub fn output_width(&self) -> usize {
        *self.config.widths.last().expect("validated: >= 2 widths")
    }

    /// `(fan_in, out)` of layer `l` (fan_in includes the skip inputs).
    pub fn layer_shape(&self, l: usize) -> Option<(usize, usize)> {
        self.layers.get(l).map(|y| (y.fan_in(), y.outputs))
    }

    /// The activation after layer `l`.
    pub fn layer_activation(&self, l: usize) -> Option<Activation> {
        self.layers.get(l).map(|y| y.act)
    }

    /// Total number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// All parameters, flat (see [`Mlp::tensors`] for the layout).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, flat and mutable (for the optimiser or a checkpoint loader).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// A zeroed gradient buffer of [`Mlp::num_params`] values.
    pub fn zero_grads(&self) -> Vec<f32> {
        vec![0.0; self.params.len()]
    }

    /// The weight of layer `l`, [fan_in, out] row-major (at a skip layer the rows for x first,
    /// then those for h, as the input `[x, h]`).
    pub fn weight(&self, l: usize) -> Option<&[f32]> {
        self.layers
            .get(l)
            .map(|y| &self.params[y.offset..y.offset + y.weight_len()])
    }

    /// The bias of layer `l`: \[out\].
    pub fn bias(&self, l: usize) -> Option<&[f32]> {
        self.layers.get(l).map(|y| &self.params[y.b()])
    }

    /// The named tensors of the parameter buffer, in order: `layers.{l}.weight` ([fan_in, out])
    /// and `layers.{l}.bias` (\[out\]) for each layer; the ranges tile `0..num_params()`.
    pub fn tensors(&self) -> Vec<TensorInfo> {
        let mut t = Vec::with_capacity(2 * self.layers.len());
        for (l, y) in self.layers.iter().enumerate() {
            t.push(TensorInfo {
                name: format!("layers.{l}.weight"),
                shape: vec![y.fan_in(), y.outputs],
                range: y.offset..y.offset + y.weight_len(),
            });
            t.push(TensorInfo {
                name: format!("layers.{l}.bias"),
                shape: vec![y.outputs],
                range: y.b(),
            });
        }
        t
    }

    /// Bytes per row of the training cache: `4 * (in_0 + sum_l out_l)` (8,444 for the spec NeRF
    /// trunk).
    pub fn cache_bytes_per_row(&self) -> usize {
        4 * (self.input_width() + self.layers.iter().map(|y| y.outputs).sum::<usize>())
    }

    /// Multiply-adds times two of one row of the forward: `2 * sum_l fan_in_l * out_l`.
    pub fn forward_flops_per_row(&self) -> u64 {
        self.layers
            .iter()
            .map(|y| 2 * (y.fan_in() * y.outputs) as u64)
            .sum()
    }

    /// FLOPs of one row of the backward: `2 * fan_in * out` for each weight gradient, and
    /// `2 * in * out` for each gradient with respect to a hidden activation; the parts with
    /// respect to the network input (layer 0's, and the skips' x rows) only
    /// `with_grad_input`.
    pub fn backward_flops_per_row(&self, with_grad_input: bool) -> u64 {
        let dw = self.forward_flops_per_row();
        let dx: u64 = self
            .layers
            .iter()
            .enumerate()
            .map(|(l, y)| {
                let wrt_x = if l == 0 { y.inputs } else { y.skip_inputs };
                let wrt_h = if l == 0 { 0 } else { y.inputs };
                let k = wrt_h + if with_grad_input { wrt_x } else { 0 };
                2 * (k * y.outputs) as u64
            })
            .sum();
        dw + dx
    }

    /// Whether `cache` was shaped by an MLP of this architecture (widths, skips, activations).
    fn matches(&self, cache: &Cache) -> bool {
        cache.widths == self.config.widths
            && cache.skips == self.config.skips
            && cache.activations.len() == self.layers.len()
            && cache
                .activations
                .iter()
                .zip(&self.layers)
                .all(|(a, y)| *a == y.act)
    }

    fn max_width(&self) -> usize {
        *self.config.widths.iter().max().expect("validated")
    }

    /// The most rows per chunk of the forward and backward passes: by default 1,024 when no
    /// layer is wider than 64, else `2^19 / (widest layer)` rounded down to a multiple of 128,
    /// within [256, 16384] (2,048 for 256-wide layers). The rows are cut into balanced chunks of at most this many (see the
    /// module docs).
    pub fn row_chunk(&self) -> usize {
        self.row_chunk
    }

    /// The same MLP with another maximum number of rows per chunk (>= 1), a performance knob:
    /// the results change only by rounding (the weight-gradient sums are split at other rows).
    pub fn with_row_chunk(mut self, rows: usize) -> Result<Mlp, Error> {
        if rows == 0 {
            return Err(Error::InvalidParameter {
                what: "rows per chunk",
                requirement: ">= 1",
                value: 0.0,
            });
        }
        self.row_chunk = rows;
        Ok(self)
    }

    /// Packs every layer's W_h and W_x (forward) into `packed`, reusing its allocations.
    fn pack_forward(&self, packed: &mut Vec<[PackedB; 2]>) {
        packed.resize_with(self.layers.len(), Default::default);
        let p = &self.params;
        for (pk, y) in packed.iter_mut().zip(&self.layers) {
            pk[0].repack(MatRef::row_major(&p[y.w_h()], y.inputs, y.outputs));
            if y.skip_inputs > 0 {
                pk[1].repack(MatRef::row_major(&p[y.w_x()], y.skip_inputs, y.outputs));
            }
        }
    }

    /// Packs `W_h^T` (and `W_x^T` at skips) of every layer for the backward's `g W^T`; the
    /// parts that act on the network input only if `with_input` (layer 0's W, skips' W_x).
    fn pack_backward(&self, packed: &mut Vec<[PackedB; 2]>, with_input: bool) {
        packed.resize_with(self.layers.len(), Default::default);
        let p = &self.params;
        for (l, (pk, y)) in packed.iter_mut().zip(&self.layers).enumerate() {
            if l > 0 || with_input {
                pk[0].repack(MatRef::row_major(&p[y.w_h()], y.inputs, y.outputs).t());
            }
            if y.skip_inputs > 0 && with_input {
                pk[1].repack(MatRef::row_major(&p[y.w_x()], y.skip_inputs, y.outputs).t());
            }
        }
    }

    /// How `n` rows are cut into chunks and gradient groups (see [`Plan`]).
    fn plan(&self, n: usize) -> Plan {
        Plan::new(n, self.row_chunk)
    }

    /// Layer l over one chunk of rows on the calling thread:
    /// `y = act([x, h] W + b) = act(x W_x + h W_h + b)`, h: [rows, in_l] (x for l = 0),
    /// x: [rows, in_0], y: [rows, out_l]; `packed` holds W_h and W_x packed by
    /// [`Mlp::pack_forward`].
    fn layer_forward(
        &self,
        l: usize,
        packed: &[PackedB; 2],
        h: &[f32],
        x: &[f32],
        rows: usize,
        y: &mut [f32],
    ) {
        let layer = &self.layers[l];
        let epi = layer.epilogue(&self.params);
        let hm = MatRef::row_major(h, rows, layer.inputs);
        if layer.skip_inputs > 0 {
            let xm = MatRef::row_major(x, rows, layer.skip_inputs);
            sgemm_packed_serial(1.0, xm, &packed[1], 0.0, y, Epilogue::default());
            sgemm_packed_serial(1.0, hm, &packed[0], 1.0, y, epi);
        } else {
            sgemm_packed_serial(1.0, hm, &packed[0], 0.0, y, epi);
        }
        if layer.needs_activation_pass() {
            activation_in_place_serial(layer.act, y);
        }
    }

    /// Training forward over x: [n, in], filling `cache` (reused across calls) with what the
    /// backward needs, and returning the output [n, out] (a view into the cache).
    pub fn forward_train<'c>(
        &self,
        x: &[f32],
        n: usize,
        cache: &'c mut Cache,
    ) -> Result<&'c [f32], Error> {
        let d = self.input_width();
        check_len("MLP input x", x.len(), n * d)?;
        cache.n = n;
        if !self.matches(cache) {
            cache.widths = self.config.widths.clone();
            cache.skips = self.config.skips.clone();
            cache.activations = self.layers.iter().map(|y| y.act).collect();
            cache.acts = vec![Vec::new(); self.layers.len()];
        }
        self.pack_forward(&mut cache.packed);
        resize(&mut cache.x, n * d);
        for (a, layer) in cache.acts.iter_mut().zip(&self.layers) {
            resize(a, n * layer.outputs);
        }
        let plan = self.plan(n);
        let ranges = || (0..plan.chunks).map(|c| plan.chunk(c));
        // Per chunk: its rows of the cached x and of every layer's activation.
        let mut pieces: Vec<ChunkRows<'_>> = split_rows(&mut cache.x, d, ranges())
            .into_iter()
            .zip(ranges())
            .map(|(xc, r)| (r, xc, Vec::with_capacity(self.layers.len())))
            .collect();
        for (a, layer) in cache.acts.iter_mut().zip(&self.layers) {
            for (p, y) in pieces
                .iter_mut()
                .zip(split_rows(a, layer.outputs, ranges()))
            {
                p.2.push(y);
            }
        }
        let packed = &cache.packed;
        pieces.into_par_iter().for_each(|(r, xcopy, mut ys)| {
            let rows = r.len();
            let xc = &x[r.start * d..r.end * d];
            xcopy.copy_from_slice(xc);
            for l in 0..self.layers.len() {
                let (before, rest) = ys.split_at_mut(l);
                let h: &[f32] = if l == 0 { xc } else { before[l - 1] };
                self.layer_forward(l, &packed[l], h, xc, rows, rest[0]);
            }
        });
        Ok(cache.output())
    }

    /// Training forward with a fresh cache: returns the output [n, out] and the cache.
    /// (Prefer [`Mlp::forward_train`] with a reused cache in a training loop.)
    pub fn forward(&self, x: &[f32], n: usize) -> Result<(Vec<f32>, Cache), Error> {
        let mut cache = Cache::new();
        let y = self.forward_train(x, n, &mut cache)?.to_vec();
        Ok((y, cache))
    }

    /// Inference forward over x: [n, in] in chunks of at most [`Mlp::row_chunk`] rows, run in
    /// parallel, each with two chunk-sized scratch buffers: memory
    /// `2 * 4 * row_chunk * max width` bytes per thread (4 MiB for the trunk) and the packed
    /// weights besides the output [n, out]. No cache.
    pub fn forward_inference(&self, x: &[f32], n: usize) -> Result<Vec<f32>, Error> {
        let mut out = vec![0.0; n * self.output_width()];
        self.forward_inference_into(x, n, &mut out)?;
        Ok(out)
    }

    /// [`Mlp::forward_inference`] into a given output [n, out].
    pub fn forward_inference_into(
        &self,
        x: &[f32],
        n: usize,
        out: &mut [f32],
    ) -> Result<(), Error> {
        let d = self.input_width();
        let o = self.output_width();
        check_len("MLP input x", x.len(), n * d)?;
        check_len("MLP output", out.len(), n * o)?;
        let mw = self.max_width();
        let nl = self.layers.len();
        let mut packed = Vec::new();
        self.pack_forward(&mut packed);
        let plan = self.plan(n);
        let ranges = (0..plan.chunks).map(|c| plan.chunk(c));
        let pieces: Vec<(Range<usize>, &mut [f32])> =
            ranges.clone().zip(split_rows(out, o, ranges)).collect();
        let pool = ScratchPool::default();
        let len = plan.max_rows() * mw;
        pieces.into_par_iter().for_each(|(r, outc)| {
            let rows = r.len();
            let xc = &x[r.start * d..r.end * d];
            let mut s = pool.take();
            resize(&mut s.ga, len);
            resize(&mut s.gb, len);
            let (a, b) = (&mut s.ga, &mut s.gb);
            for l in 0..nl {
                let layer = &self.layers[l];
                let h: &[f32] = if l == 0 {
                    xc
                } else {
                    &a[..rows * layer.inputs]
                };
                let pk = &packed[l];
                if l + 1 == nl {
                    self.layer_forward(l, pk, h, xc, rows, outc);
                } else {
                    self.layer_forward(l, pk, h, xc, rows, &mut b[..rows * layer.outputs]);
                    std::mem::swap(a, b);
                }
            }
            pool.put(s);
        });
        Ok(())
    }

    /// The backward of one chunk of rows `r` on the calling thread: the weight gradients
    /// `beta * dst + h^T g` into `dst` (laid out as the parameters; bias slots untouched),
    /// the bias-gradient sums added into `db` (`sum_l out_l` values), and `dL/dx` of these
    /// rows into `gi` ([rows, in]) if given.
    #[allow(clippy::too_many_arguments)]
    fn backward_chunk(
        &self,
        cache_x: &[f32],
        acts: &[Vec<f32>],
        packed_t: &[[PackedB; 2]],
        r: Range<usize>,
        grad_out: &[f32],
        dst: &mut [f32],
        beta: f32,
        db: &mut [f64],
        mut gi: Option<&mut [f32]>,
        s: &mut Scratch,
    ) {
        let d = self.input_width();
        let o = self.output_width();
        let (r0, rows) = (r.start, r.len());
        let xc = &cache_x[r0 * d..(r0 + rows) * d];
        let Scratch { ga, gb, partials } = s;
        let mut gi_written = false;
        ga[..rows * o].copy_from_slice(&grad_out[r0 * o..(r0 + rows) * o]);
        let mut db_off = db.len();
        for l in (0..self.layers.len()).rev() {
            let layer = &self.layers[l];
            let w = layer.outputs;
            db_off -= w;
            let g = &mut ga[..rows * w];
            let y = &acts[l][r0 * w..(r0 + rows) * w];
            activation_grad_colsum_serial(
                layer.act,
                g,
                y,
                w,
                partials,
                &mut db[db_off..db_off + w],
            );
            let g: &[f32] = g;
            let h = if l == 0 {
                xc
            } else {
                let wi = layer.inputs;
                &acts[l - 1][r0 * wi..(r0 + rows) * wi]
            };
            let gm = MatRef::row_major(g, rows, w);
            let none = Epilogue::default();
            // dW_h (= beta dW_h) + h^T g
            let hm = MatRef::row_major(h, rows, layer.inputs);
            sgemm_with_serial(1.0, hm.t(), gm, beta, &mut dst[layer.w_h()], none);
            let pt = &packed_t[l];
            if layer.skip_inputs > 0 {
                // dW_x (= beta dW_x) + x^T g
                let xm = MatRef::row_major(xc, rows, d);
                sgemm_with_serial(1.0, xm.t(), gm, beta, &mut dst[layer.w_x()], none);
                if let Some(gi) = gi.as_deref_mut() {
                    // dx (+)= g W_x^T
                    let beta = if gi_written { 1.0 } else { 0.0 };
                    sgemm_packed_serial(1.0, gm, &pt[1], beta, gi, none);
                    gi_written = true;
                }
            }
            if l > 0 {
                // dh = g W_h^T
                let gh = &mut gb[..rows * layer.inputs];
                sgemm_packed_serial(1.0, gm, &pt[0], 0.0, gh, none);
                std::mem::swap(ga, gb);
            } else if let Some(gi) = gi.as_deref_mut() {
                let beta = if gi_written { 1.0 } else { 0.0 };
                sgemm_packed_serial(1.0, gm, &pt[0], beta, gi, none);
            }
        }
    }

    /// Backward from `grad_out = dL/dy`: [n, out] through the cache of the last
    /// [`Mlp::forward_train`]: ADDS the parameter gradients into `grads` ([`Mlp::num_params`]
    /// values, same layout as [`Mlp::params`]) and, if given, OVERWRITES
    /// `grad_input` ([n, in]) with `dL/dx` (skip layers' contributions included).
    ///
    /// The cache's activations are left unchanged (its scratch buffers are reused, hence
    /// `&mut`), so the backward may be run again with another `grad_out`.
    pub fn backward(
        &self,
        cache: &mut Cache,
        grad_out: &[f32],
        grads: &mut [f32],
        grad_input: Option<&mut [f32]>,
    ) -> Result<(), Error> {
        if !self.matches(cache) {
            return Err(Error::CacheMismatch {
                detail: format!(
                    "filled by an MLP with widths {:?}, skips {:?} and activations {:?}, \
                     this one has {:?}, {:?} and {:?}",
                    cache.widths,
                    cache.skips,
                    cache.activations,
                    self.config.widths,
                    self.config.skips,
                    self.layers.iter().map(|y| y.act).collect::<Vec<_>>()
                ),
            });
        }
        let n = cache.n;
        let d = self.input_width();
        let o = self.output_width();
        check_len("MLP grad_out", grad_out.len(), n * o)?;
        check_len("MLP grads", grads.len(), self.num_params())?;
        if let Some(gi) = &grad_input {
            check_len("MLP grad_input", gi.len(), n * d)?;
        }
        let plan = self.plan(n);
        if plan.groups == 0 {
            return Ok(());
        }
        let mw = self.max_width();
        let np = self.num_params();
        self.pack_backward(&mut cache.packed_t, grad_input.is_some());
        let Cache {
            x,
            acts,
            packed_t,
            pool,
            group_grads,
            group_db,
            ..
        } = cache;
        let total_out: usize = self.layers.iter().map(|y| y.outputs).sum();
        resize(group_grads, (plan.groups - 1) * np);
        group_db.clear();
        group_db.resize(plan.groups * total_out, 0.0);
        // Group 0 adds into `grads`; groups 1.. write their own buffers, added below in order.
        let targets = std::iter::once(&mut *grads).chain(group_grads.chunks_exact_mut(np));
        let gis: Vec<Option<&mut [f32]>> = match grad_input {
            Some(gi) => split_rows(gi, d, (0..plan.groups).map(|g| plan.group(g)))
                .into_iter()
                .map(Some)
                .collect(),
            None => (0..plan.groups).map(|_| None).collect(),
        };
        let items: Vec<_> = targets
            .zip(group_db.chunks_exact_mut(total_out))
            .zip(gis)
            .enumerate()
            .collect();
        let (x, acts, packed_t): (&[f32], &[Vec<f32>], &[[PackedB; 2]]) = (x, acts, packed_t);
        let pool: &ScratchPool = pool;
        let len = plan.max_rows() * mw;
        items.into_par_iter().for_each(|(g, ((dst, db), mut gi))| {
            let mut s = pool.take();
            resize(&mut s.ga, len);
            resize(&mut s.gb, len);
            if s.partials.len() < mw {
                s.partials.resize(mw, 0.0);
            }
            let g0 = plan.group(g).start;
            for c in plan.group_chunks(g) {
                let r = plan.chunk(c);
                let beta = if g == 0 || c > plan.group_chunks(g).start {
                    1.0
                } else {
                    0.0
                };
                let gic = gi
                    .as_deref_mut()
                    .map(|gi| &mut gi[(r.start - g0) * d..(r.end - g0) * d]);
                self.backward_chunk(x, acts, packed_t, r, grad_out, dst, beta, db, gic, &mut s);
            }
            pool.put(s);
        });
        // grads = ((grads + group 0) + group 1) + ...: a fixed order for every element.
        let group_grads: &[f32] = group_grads;
        if plan.groups > 1 {
            for layer in &self.layers {
                let wr = layer.offset..layer.offset + layer.weight_len();
                grads[wr.clone()]
                    .par_chunks_mut(REDUCE_BLOCK)
                    .enumerate()
                    .for_each(|(bi, out)| {
                        let base = wr.start + bi * REDUCE_BLOCK;
                        for buf in group_grads.chunks_exact(np) {
                            let src = &buf[base..base + out.len()];
                            for (v, &s) in out.iter_mut().zip(src) {
                                *v += s;
                            }
                        }
                    });
            }
        }
        let mut db_off = 0;
        for layer in &self.layers {
            let w = layer.outputs;
            for (j, g) in grads[layer.b()].iter_mut().enumerate() {
                let s: f64 = group_db
                    .chunks_exact(total_out)
                    .map(|db| db[db_off + j])
                    .sum();
                *g = (*g as f64 + s) as f32;
            }
            db_off += w;
        }
        Ok(())
    }

    /// Gradient accumulation: forward and backward over x: [n, in] in chunks of `chunk_rows`
    /// rows, adding every chunk's parameter gradients into `grads`, so one large batch needs
    /// only a chunk's cache. For each chunk, `loss_grad(rows, output, grad_out)` gets the row
    /// range, the chunk's output [rows, out], and writes `dL/dy` for those rows into
    /// `grad_out` [rows, out]; it returns the chunk's contribution to the loss, and the sum of
    /// those is returned. (For a mean over the whole batch, normalise by the batch's size, not
    /// the chunk's: see [`crate::mse_chunk`].) If given, `grad_input` [n, in] is overwritten with
    /// `dL/dx`.
    ///
    /// The result equals one [`Mlp::forward_train`] + [`Mlp::backward`] over all rows up to
    /// rounding: the bias gradients are rounded to f32 once per chunk instead of once per batch,
    /// and the weight-gradient sums are split at other rows (a different order of the same f32
    /// additions).
    pub fn accumulate_gradients<F>(
        &self,
        x: &[f32],
        n: usize,
        chunk_rows: usize,
        cache: &mut Cache,
        grads: &mut [f32],
        mut grad_input: Option<&mut [f32]>,
        mut loss_grad: F,
    ) -> Result<f64, Error>
    where
        F: FnMut(Range<usize>, &[f32], &mut [f32]) -> f64,
    {
        if chunk_rows == 0 {
            return Err(Error::InvalidParameter {
                what: "chunk_rows",
                requirement: ">= 1",
                value: 0.0,
            });
        }
        let d = self.input_width();
        let o = self.output_width();
        check_len("MLP input x", x.len(), n * d)?;
        check_len("MLP grads", grads.len(), self.num_params())?;
        if let Some(gi) = &grad_input {
            check_len("MLP grad_input", gi.len(), n * d)?;
        }
        let mut grad_out = vec![0.0; chunk_rows.min(n) * o];
        let mut loss = 0.0;
        let mut r0 = 0;
        while r0 < n {
            let rows = chunk_rows.min(n - r0);
            let out = self.forward_train(&x[r0 * d..(r0 + rows) * d], rows, cache)?;
            let go = &mut grad_out[..rows * o];
            loss += loss_grad(r0..r0 + rows, out, go);
            let gi = grad_input
                .as_deref_mut()
                .map(|g| &mut g[r0 * d..(r0 + rows) * d]);
            self.backward(cache, go, grads, gi)?;
            r0 += rows;
        }
        Ok(loss)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_cuts_rows_into_balanced_chunks_fixed_by_n() {
        // 10,000 rows, at most 2,048 per chunk: ceil(10000 / 2048) = 5, rounded up to 8 chunks
        // of 10000 / 8 = 1,250 rows, one group each.
        let p = Plan::new(10_000, 2048);
        assert_eq!((p.chunks, p.groups), (8, 8));
        assert!((0..8).all(|c| p.chunk(c).len() == 1250));
        // 65,536 rows: exactly 32 chunks of 2,048.
        let p = Plan::new(65_536, 2048);
        assert_eq!((p.chunks, p.groups), (32, 32));
        assert_eq!(p.chunk(31), 63_488..65_536);
        // 300 rows: 8 chunks would be 37-38 rows, below 128: ceil(300 / 128) = 3 chunks.
        assert_eq!(Plan::new(300, 2048).chunks, 3);
        assert_eq!(Plan::new(5, 2048).chunks, 1);
        // 100,000 rows at 2,048: 49 chunks needed, more than 32: 64 chunks in 32 groups of 2.
        let p = Plan::new(100_000, 2048);
        assert_eq!((p.chunks, p.groups), (64, 32));
        assert_eq!(p.group(1), p.chunk(2).start..p.chunk(3).end);
        assert_eq!(Plan::new(0, 2048).chunks, 0);
    }

    #[test]
    fn plan_chunks_tile_the_rows_within_the_limit() {
        for n in [1, 7, 128, 129, 1000, 4095, 4097, 10_000, 70_001] {
            for max_rows in [1, 3, 100, 2048, 100_000] {
                let p = Plan::new(n, max_rows);
                assert_eq!(p.chunks % p.groups, 0, "n={n} max={max_rows}");
                let mut next = 0;
                for c in 0..p.chunks {
                    let r = p.chunk(c);
                    assert_eq!(r.start, next, "n={n} max={max_rows} chunk {c}");
                    assert!(!r.is_empty() && r.len() <= max_rows.max(1).min(p.max_rows()));
                    next = r.end;
                }
                assert_eq!(next, n);
                let groups: Vec<_> = (0..p.groups).map(|g| p.group(g)).collect();
                assert_eq!(groups[0].start, 0);
                assert_eq!(groups[p.groups - 1].end, n);
                assert!(groups.windows(2).all(|w| w[0].end == w[1].start));
            }
        }
    }
}
