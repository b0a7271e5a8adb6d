//! Dense layers, activations, multilayer perceptrons with skip connections, their hand-written
//! backward, PyTorch-style initialisation, Adam, and the losses of training.
//!
//! - [`Linear`]: `y = x W + b` with x: [n, in], W: [in, out], b: \[out\]; backward
//!   `dW += x^T dy`, `db += colsum(dy)`, `dx = dy W^T`.
//! - [`Activation`]: identity, ReLU, sigmoid, softplus; each backward is computed from the
//!   activation's output, so caches keep no pre-activations.
//! - [`Mlp`] built from an [`MlpConfig`] (widths, activations, skip layers that take the network
//!   input again, seed); parameters in one flat buffer named by [`Mlp::tensors`]; a training
//!   forward into a reusable [`Cache`], [`Mlp::backward`], a bounded-memory
//!   [`Mlp::forward_inference`], and [`Mlp::accumulate_gradients`] over row chunks.
//! - [`Adam`] with bias correction; [`mse`] (value and gradient).
//!
//! Every forward/backward takes contiguous row-major `f32` arrays of shape [n, features];
//! backward passes ADD parameter gradients into a caller-owned buffer (zero it between steps)
//! and OVERWRITE the gradient with respect to the input.
//!
//! # Example: one training step of the course's 2D field
//! ```
//! use mlp::{Adam, AdamConfig, Cache, Mlp, MlpConfig};
//!
//! // 42 -> 256 -> 256 -> 256 -> 3, ReLU, sigmoid output.
//! let mut net = Mlp::new(&MlpConfig::spec_field2d().with_seed(7))?;
//! let n = 100;
//! let x: Vec<f32> = (0..n * 42).map(|i| ((i % 17) as f32 / 17.0) - 0.5).collect();
//! let target = vec![0.5f32; n * 3];
//!
//! let mut cache = Cache::new();
//! let mut grads = net.zero_grads();
//! let mut adam = Adam::new(AdamConfig::with_lr(1e-3), net.num_params())?;
//!
//! let y = net.forward_train(&x, n, &mut cache)?;
//! let (loss, dy) = mlp::mse(y, &target)?;
//! net.backward(&mut cache, &dy, &mut grads, None)?;
//! adam.step(net.params_mut(), &grads)?;
//!
//! let (loss_after, _) = mlp::mse(&net.forward_inference(&x, n)?, &target)?;
//! assert!(loss_after < loss);
//! # Ok::<(), mlp::Error>(())
//! ```
//!
//! # Speed and memory
//! All matrix products go through the crate's [`gemm`] module (which backend implements it,
//! and what was measured to choose it, is described there). Each layer's weights are packed
//! once per forward or backward call and shared by all threads; the rows are cut into chunks of
//! at most [`Mlp::row_chunk`] rows (2,048 for 256-wide layers; their number depends on n only,
//! a multiple of 8 when n allows), which run in parallel with rayon, each through all layers
//! with single-threaded products ([`gemm::sgemm_packed_serial`]): bias and ReLU applied in the
//! GEMM's write-back ([`gemm::Epilogue`]), the activation derivative and the bias-gradient
//! sums in one pass while the chunk is in cache, and the weight gradients into a buffer per
//! group of chunks, added in a fixed order at the end. No allocation happens per step once a
//! [`Cache`] has been sized. Results are deterministic (chunking fixed by n; bit-identical for
//! any number of threads).
//!
//! The training cache holds a copy of the input and each layer's post-activation output:
//! `4 * (in + sum of layer widths)` bytes per row, 8,444 bytes for the spec NeRF trunk
//! (`4 * (63 + 8 * 256)`), i.e. 553 MB for 65,536 rows.
//!
//! The products run on the kernel family of [`simd::active`] (AVX-512, AVX2 + FMA, NEON or
//! portable scalar; `NERF_SIMD` forces one), and every family gives bit-identical results, so
//! training is reproducible across CPUs too.
//!
//! On the AMD EPYC Zen 3 (AVX2 path, 2 cores; 2026-12-17, `MLP_QUICK=1 cargo bench -p benches
//! --bench mlp`, by CPU time against the one-core probe since other processes loaded the
//! machine): the trunk step 0.80 of the probe (1,152 ms = 164 GFLOP/s = 0.82 of the 2-thread
//! probe in a quiet stretch), the 2D-field step 0.77 (53.7 ms best, 55.6 median on 2 quiet
//! cores: 0.76 of the 2-thread probe; 1.33-1.38x faster than PyTorch's 0.074 s), the
//! fast preset's density and colour nets 0.50 and 0.54 (details in [`gemm`]).
//!
//! Measured on the Intel Sapphire Rapids (AVX-512 path) with `cargo bench -p benches --bench
//! mlp` (2026-12-13, 2 cores, nothing else running; the FMA peak probe of the same run read
//! 422.9 GFLOP/s): the spec trunk step at
//! 65,536 rows (63 -> 8 x 256 with the skip, forward + backward + Adam, 188.8 GFLOP) took
//! 778 ms best / 794 ms median, 243 / 238 GFLOP/s, 0.57 / 0.56 of the probe; the 2D-field step
//! at 10,000 rows (8.3 GFLOP) 36.4 / 38.9 ms (0.54 / 0.51); the 32 -> 64 -> 64 -> 16 step at
//! 65,536 rows 20.2 / 21.7 ms (0.30 / 0.28). Before the chunks ran in parallel (each product
//! split over the threads instead) the trunk step reached 0.39-0.41 of the probe.
//!
//! Narrow networks (no layer wider than 64: the fast preset's) take the tiny-width kernels of
//! [`gemm`] (A read unpacked, the tile as wide as C) and chunks of 1,024 rows. Forward +
//! backward with the input gradient over 131,072 rows, measured 2026-12-13 under heavy load
//! (load average 5-6 on the 2 cores, so wall-clock ratios to the probe mean little; the old and
//! new code interleaved in one run): one thread timed by CPU time (probe 215 GFLOP/s), density
//! net 32 -> 64 -> 16 58.0 -> 38.0 ms (0.19 -> 0.30 of the probe, 1.53x), colour net
//! 32 -> 64 -> 64 -> 3 (sigmoid) 106.5 -> 71.0 ms (0.22 -> 0.33, 1.50x); two threads, wall clock,
//! 1.29x and 1.45x (1.59x and 1.36x in an earlier run before the chunk-size change). Inference
//! over the same rows: 1.4-1.9x faster.
#![deny(missing_docs)]

mod activation;
mod adam;
mod elementwise;
mod error;
pub mod gemm;
mod guard;
mod linear;
mod loss;
mod network;

pub use activation::Activation;
pub use adam::{Adam, AdamConfig};
pub use error::Error;
pub use guard::{GuardAction, GuardPolicy, StepGuard};
pub use linear::{Linear, LinearCache};
pub use loss::{mse, mse_chunk};
pub use network::{Cache, Mlp, MlpConfig, TensorInfo};
