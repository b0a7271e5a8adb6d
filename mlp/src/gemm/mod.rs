//! The matrix-multiply backend: `C = epi(alpha op(A) op(B) + beta C)` in f32.
//!
//! - [`sgemm`]: `C = alpha A B + beta C`, A: [m, k], B: [k, n] as [`MatRef`] views (any
//!   strides, so `A^T` or `B^T` of a row-major matrix costs nothing: [`MatRef::t`]), C: [m, n]
//!   row-major. `beta == 0` ignores C's old contents (NaN in C does not propagate).
//! - [`sgemm_with`]: the same with an [`Epilogue`] applied while each tile of C is still in
//!   registers: `+ bias` per column, then optionally ReLU (`y = relu(x W + b)` in one pass).
//! - [`sgemm_packed`] with [`PackedB`]: B packed once and reused over many products (a layer's
//!   weights over the row chunks of a step).
//! - [`sgemm_tn_accumulate`]: `dW += X^T dY`, the weight gradient.
//! - [`sgemm_with_serial`], [`sgemm_packed_serial`], [`sgemm_tn_accumulate_serial`]: the same
//!   products on the calling thread only (they never touch rayon), bit-identical to the parallel
//!   forms: for tasks that each multiply their own rows (the MLP's row chunks) in parallel.
//! - [`sgemm_on`], [`sgemm_with_on`], [`sgemm_with_serial_on`], [`sgemm_tn_accumulate_on`],
//!   [`PackedB::new_for`]: the same on a named kernel [`Path`] (tests compare the paths in one
//!   process); the forms without `_on` run on [`simd::active`] (the best the CPU has, or what
//!   `NERF_SIMD` forces). A path the CPU cannot run panics (it is never attempted).
//!
//! ```
//! use mlp::gemm::{sgemm, MatRef};
//! // A = [[1, 2], [3, 4]], B = [[5, 6], [7, 8]]: A B = [[1*5 + 2*7, 1*6 + 2*8], [3*5 + 4*7, 3*6 + 4*8]]
//! let (a, b) = ([1.0f32, 2.0, 3.0, 4.0], [5.0f32, 6.0, 7.0, 8.0]);
//! let mut c = [1.0f32; 4];
//! sgemm(1.0, MatRef::row_major(&a, 2, 2), MatRef::row_major(&b, 2, 2), 0.5, &mut c);
//! assert_eq!(c, [19.5, 22.5, 43.5, 50.5]);
//! // A^T B without a copy: [[1*5 + 3*7, 1*6 + 3*8], [2*5 + 4*7, 2*6 + 4*8]]
//! sgemm(1.0, MatRef::row_major(&a, 2, 2).t(), MatRef::row_major(&b, 2, 2), 0.0, &mut c);
//! assert_eq!(c, [26.0, 30.0, 38.0, 44.0]);
//! ```
//!
//! # Kernel paths
//! One blocked driver (packing, tasks, split-K, prefetching) runs every family's micro-kernel
//! through one tile interface; each family has its own tile and inner loop:
//!
//! | [`Path`] | micro-kernel (rows x columns of C) | inner loop | tiny widths (C <= 64 wide) |
//! | --- | --- | --- | --- |
//! | `Avx512` | 14 x 32 (28 zmm), 28 x 16 when `n <= 16` | assembly (14 x 32) | `small.rs`: whole width per tile |
//! | `Avx2` | 6 x 16 (12 ymm), 12 x 8 when `n <= 8` | assembly (both) | `tiles.rs` on the same kernels |
//! | `Neon` | 8 x 8 (16 q registers), `fmla` | intrinsics | `tiles.rs` |
//! | `Scalar` | 4 x 16, `f32::mul_add` | plain Rust | `tiles.rs` |
//!
//! The AVX-512 family packs A into row panels; the others read a row-major A where it lies
//! (its rows are sequential streams; an edge tile with fewer rows is staged into a padded
//! panel on the stack) and pack only transposed views of A (the weight gradient `h^T g`).
//! Three more routes of theirs (same sums, same bits): on the calling thread with `k > 256`
//! (a row chunk's weight gradient) the K blocks are outermost, each block of B packed once
//! while it stays in L2; a tall C at most 8 wide (`h^T g` of a 3-wide output layer) is
//! computed as `C^T = B^T A^T` (its columns fill the rows of a tile, not 3 of 8 lanes); and a
//! C of a single row panel reads B in place.
//!
//! # Determinism, on every path
//! Every element of C is summed over k in one order fixed by k alone: K blocks of 256, each
//! summed from zero in the order of k with fused multiply-adds (one rounding per step: `vfmadd`,
//! `fmla`, `f32::mul_add`), then written back as `y = alpha * acc` (or `acc` when alpha is 1),
//! `y = fma(beta, C, y)` (the first block only; later blocks add with beta 1; `beta == 0` does
//! not read C), `+ bias`, ReLU as `y > 0 ? y : 0` (NaN and -0 give +0, as `max_ps(y, 0)` and
//! NEON's compare-and-select do). Long inner dimensions split into chunks fixed by k, and the
//! rule for splitting is the same on every path, as is the chunks' summation order. Tile sizes,
//! packing, reading A in place, the thread count and which kernel (blocked or tiny-width) ran
//! change no bit: **all four paths give bit-identical results** (`tests/paths.rs` checks every
//! path the CPU supports against the scalar path over edge tiles, odd sizes, K-block and
//! split-K boundaries, NaN in C with `beta = 0`, bias and ReLU, transposed views, packed B, on
//! one and two threads; on aarch64 the NEON path is checked under QEMU). No tolerance is
//! needed anywhere. (The rare `k == 0` or `alpha == 0` products and the split-K sum of the
//! chunks run one shared scalar loop on every path.)
//!
//! # How it works
//! A BLIS-style blocked product (the description below is the AVX-512 family's; the others
//! differ only in the tile sizes and in reading a row-major A in place):
//!
//! - B is packed into column panels of 32 (16 when `n <= 16`), K blocks of 256; A into row
//!   panels of 14 (28 when `n <= 16`), zero-padded at the edges, by blocks of at most
//!   112 KiB that stay in L2. The 14 x 32 micro-kernel keeps its tile of C in 28 zmm
//!   registers: per step of k, two vector loads of B, 14 broadcasts of A, 28 FMAs (the packed
//!   B micro-panel, 256 x 32 floats = 32 KiB, stays in L1 over all row panels of a block). The
//!   write-back applies alpha, beta and the epilogue with masked loads and stores, so edge
//!   tiles take the same path. While a block computes, the next block's rows of A and C are
//!   prefetched into L2.
//! - Parallelism: C is cut into tasks of (row block) x (group of column panels), about 8 per
//!   thread, taken from a shared counter by the calling thread and `threads - 1` helpers
//!   (detached rayon jobs). The caller works instead of sleeping and never waits for a helper
//!   that has not started, so a sleeping worker's wake-up (tens of microseconds on a busy
//!   machine, a large part of a 1,024-row product) costs little. Packing B is a first phase of
//!   the same tasks.
//! - A long inner dimension with a small C (`k >= 16,384`, `m` below 8 row blocks: the weight
//!   gradient over a whole batch) is split into fixed chunks (k / 16 rounded up to a multiple
//!   of 256, at most 8,192: 4,096 for k = 65,536) along k computed in
//!   parallel into partial products, then added in chunk order.
//! - Determinism: every element of C is summed over k in an order fixed by k alone (K blocks
//!   of 256, split-K chunks fixed by k, added in order); how C is cut into tasks, and how many
//!   threads run them, changes no bit of the result (tested).
//! - Tiny widths (the fast preset's 16-64-wide layers): a product whose C is at most 64 wide
//!   takes the kernels of `small.rs` instead (AVX-512; the other families run `tiles.rs`, the
//!   same loops over their own micro-kernels with unpacked operands, and the weight gradient
//!   only when C is at most 16 wide or much taller than wide), which read A unpacked and cover
//!   all of C's width in one tile: `nn` (A row-major, `k <= 256`: the forward `x W` and the input gradients
//!   `g W^T`; B copied once into a dense zero-padded block, kept in [`PackedB`] for packed
//!   weights) and `tn` (A the transpose of a row-major matrix, C at most 64 x 64, on one thread
//!   and below split-K: the weight gradient `h^T g` of a row chunk, the wider of h and g held in
//!   vectors). They sum every element in the same order and write back as the blocked kernel
//!   does, so the results are bit-identical to it (tested).
//! - Buffers for packing are thread-local, 64-byte aligned and reused: no allocation per call
//!   after the first (split-K allocates its partial products).
//!
//! # What was measured (AVX2 path; AMD EPYC Zen 3, 2 cores, no AVX-512)
//! 2026-12-17, the AVX2 + FMA family on a KVM guest with 2 Zen 3 cores (FMA probe
//! `benches::fma_peak_gflops_for(Path::Avx2, t)`: 205 GFLOP/s on 2 threads when the machine
//! is quiet, 102.8 on 1), shared with other engineers' builds and benchmarks: the load came and
//! went from second to second (the 2-thread probe read anywhere from 72 to 206 within one run).
//! So most figures below are by **CPU time** (GFLOP per CPU-second of the whole process,
//! against the one-thread probe: load on the other core does not inflate it; idle spinning
//! counts against us), and wall-clock figures on 2 threads are given where a quiet stretch
//! allowed, with the probe of the same moment.
//!
//! Training steps (`MLP_QUICK=1 cargo bench -p benches --bench mlp`, forward + backward, Adam
//! for the `step` cases, 2 rayon threads; CPU-time ratio = GFLOP per CPU-second / 102.8):
//!
//! | case | by CPU time | wall clock, 2 threads |
//! | --- | --- | --- |
//! | spec trunk, 65,536 rows (chunks of 2,048) | 82.5 GFLOP/CPU-s = 0.80 | 1,152 ms = 164 GFLOP/s = 0.82 of the 2-thread probe (200) |
//! | spec trunk, 65,536 rows in chunks of 1,024 | 82.2 = 0.80 | - |
//! | 2D field (42-256-256-256-3), 10,000 rows | 79.1 = 0.77 (105 ms CPU) | best 53.7 ms, median 55.6 ms = 155 / 150 GFLOP/s = 0.76 / 0.73 of 204 |
//! | fast density net 32-64-16, 131,072 rows, with dL/dx | 51.8 = 0.50 | 25.4 ms = 95 GFLOP/s = 0.46 of 205 (earlier build) |
//! | fast colour net 32-64-64-3, 131,072 rows, with dL/dx | 55.5 = 0.54 | 49.1 ms = 101 GFLOP/s = 0.49 of 205 (earlier build) |
//!
//! (The wall-clock rows marked "earlier build" ran at 04:51 on the build with the assembly
//! loops but before A was read in place and before the bias-gradient strips; no quiet stretch
//! came for them later.) The 2D field step stays short of 1.5x PyTorch's 0.074 s (0.049 s):
//! 0.054 s best, 0.056 s median on two quiet cores (1.33-1.38x PyTorch). What it is made of
//! (one thread, CPU time, per chunk of 1,250 rows; 102.8 GFLOP/s probe): forward `nn`
//! 256 x 256 0.85-0.90 of the
//! probe, input gradients `nt` 0.84-0.89, weight gradients `tn` 256 x 1,250 x 256 0.77-0.82,
//! the 42-wide first layer 0.64-0.69 (42 steps per tile: the write-back weighs), the 3-wide
//! output layer 0.12-0.24 (3 of 8 or 16 lanes), the elementwise backward pass about 5 %.
//!
//! Products alone (`GEMM_TABLE_ONLY=1 cargo bench -p benches --bench gemm`, 2 threads, each
//! cell's best ratio to the probe of its own round, rows where the probe stayed at 205-206):
//! nn 1250 x 256 x 256 168 GFLOP/s (0.82; matrixmultiply 0.79, gemm 0.77), nn 65536 x 64 x 64
//! 147 (0.71; 0.52, 0.79), nn 65536 x 64 x 16 123 (0.60; 0.32, 0.60), nn 1024 x 256 x 256 131
//! (0.64; 0.74, 0.68: one product of 1,024 rows split over two threads is dominated by the
//! wake-up; the MLP multiplies its chunks on one thread each instead). One thread (a scratch
//! program timing the serial products, best of 10-15 rounds): nn 2048 x 256 x 256 with packed
//! B 0.87-0.90 of the
//! probe, nt 0.88, tn 256 x 2048 x 256 0.76-0.79; fast-preset chunks nn 1024 x 64 x 64 0.81,
//! nn 1024 x 64 x 16 0.83, nt 1024 x 64 x 32 0.82, tn 64 x 1024 x 64 0.61.
//!
//! What decided the AVX2 family's shape: the compiled intrinsics kept the 12 accumulators on
//! the stack (LLVM hoisted the broadcasts), hence the inner loops in assembly; broadcasts cost
//! about 3 % (10 % on short blocks: with half of them removed, a wrong result, the loop ran that
//! much faster), but a 4 x 24 tile (4 broadcasts per 12 FMAs) measured slower overall (nn 2048:
//! 0.86 against 0.87; tn 0.71 against 0.76; the 24 KiB B panel crowds L1); reading a row-major
//! A in place instead of packing it gained 5-6 % (nn 0.82 to 0.88); packing copies of whole
//! panels as constant-size moves instead of `copy_from_slice` calls of runtime length (a
//! `memmove` call per 6 floats) took the weight gradient from 0.66 to 0.74; reading B in place
//! for the weight gradient lost (0.68 against 0.78: rows 1 KiB apart fall into 4 of L1's 64
//! sets), as did packing row by row instead of panel by panel (0.77-0.79 against 0.81);
//! prefetching the next block made no difference on this CPU, nor did prefetching B while
//! packing it, nor the row-block size of the weight gradient (9 to 43 panels). Fusing the
//! ReLU derivative into the write-back of `dh = g W^T` (a mask epilogue, the pass then only
//! summing the bias gradient) gave the same bits but no measurable gain (within the ±2 % of
//! CPU-time noise here) and was left out.
//!
//! # What was measured (choice of backend; Intel Sapphire Rapids, AVX-512 path)
//! These figures are from the Intel machine with AVX-512 (before the AVX2, NEON and scalar
//! families existed, when other CPUs ran `matrixmultiply`). Three candidates computed `C = A B` on the shapes of the NeRF trunk (65,536 rows of 256
//! and the 63-wide first layer; forward `nn`, input gradient `nt` = `dY W^T`, weight gradient
//! `tn` = `X^T dY`), the 1,024-row chunks that [`crate::Mlp`] actually multiplies, and the
//! 64-wide layers of the fast preset: this module (`hand`), `matrixmultiply` 0.3.11 (threading;
//! it has AVX-512 kernels since 0.3.8) and `gemm` 0.18.2 (rayon). Bench
//! `cargo bench -p benches --bench gemm`, 2026-12-13, Sapphire Rapids (KVM, 2 cores), 2 rayon
//! threads, best of interleaved rounds, on a machine shared with other builds and benchmarks
//! (load average 3-4: absolute figures are low and noisy, compare within a row). GFLOP/s
//! (ratio to the FMA peak probe of the same run, `benches::fma_peak_gflops(2)` = 428 GFLOP/s,
//! 427 after the table):
//!
//! | shape (m x k x n) | hand | matrixmultiply | gemm |
//! | --- | --- | --- | --- |
//! | nn 65536 x 256 x 256 | 240 (0.56) | 239 (0.56) | 153 (0.36) |
//! | nt 65536 x 256 x 256 | 233 (0.54) | 238 (0.56) | 153 (0.36) |
//! | tn 256 x 65536 x 256 | **233 (0.54)** | 151 (0.35) | 120 (0.28) |
//! | nn 65536 x 63 x 256 | 201 (0.47) | 200 (0.47) | 161 (0.37) |
//! | nn 65536 x 64 x 64 | 176 (0.41) | 196 (0.46) | 174 (0.40) |
//! | nn 65536 x 32 x 64 | 145 (0.34) | 177 (0.41) | 157 (0.37) |
//! | nn 65536 x 64 x 16 | 87 (0.20) | 116 (0.27) | 154 (0.36) |
//! | nn 1024 x 256 x 256 | **282 (0.66)** | 270 (0.63) | 185 (0.43) |
//! | nt 1024 x 256 x 256 | 265 (0.62) | 268 (0.62) | 179 (0.42) |
//! | tn 256 x 1024 x 256 | **221 (0.52)** | 183 (0.43) | 145 (0.34) |
//!
//! On a quiet machine (2026-12-13, nothing else running; probe 357 GFLOP/s before the table,
//! 330 after) the same bench gave: nn 65536 x 256 x 256 225 / 176 / 137, nt 216 / 175 / 134,
//! tn 256 x 65536 x 256 182 / 115 / 87, nn 65536 x 63 x 256 191 / 168 / 137, nn 65536 x 64 x 64
//! 168 / 181 / 162, nn 65536 x 64 x 16 88 / 92 / 109, nn 1024 x 256 x 256 224 / 173 / 127,
//! tn 256 x 1024 x 256 180 / 141 / 110 (hand / matrixmultiply / gemm): the same choice.
//!
//! An earlier run of the same bench (probe 389 GFLOP/s) gave the same order: nn 1024 280 /
//! 267 / 180, tn 65536 227 / 142 / 121, nn 65536 242 / 241 / 161. A later run while another
//! process held one core (probe 212 GFLOP/s "on 2 threads", so in effect one core) gave
//! ratios 0.64 / 0.59 / 0.35 (nn 65536), 0.70 / 0.66 / 0.45 (nn 1024), 0.57 / 0.60 / 0.41
//! (tn 1024), and 0.50 / 0.76 / 0.64 (nn 65536 x 64 x 64).
//!
//! On one thread, timed by CPU time (which load does not inflate), the hand kernel reaches
//! 0.73 of the one-thread probe on the 1,024-row chunks (matrixmultiply 0.69) and 0.66 on
//! 65,536 rows (0.59); 103 against 83 GFLOP/s on 65536 x 64 x 64 and 96 against 84 on
//! 65536 x 32 x 64 (prefetching the next block's A and C doubles the hand figures on these
//! short inner dimensions). The micro-kernel alone, on panels in L1, reaches 0.83-0.89 of the
//! probe: the broadcast loads of A cost about 14% (without them the same loop runs at the
//! probe's rate; embedded `{1to16}` broadcasts and 6 x 64, 8 x 48, 4 x 96 tiles were no
//! faster; the 14 x 32 loop is written in assembly, as fast as the compiled intrinsics but safe
//! from register-allocation changes; 64-byte aligned panels gained 4%). The rest is
//! memory traffic: packing reads A at memory speed (about 12 GB/s per core from DRAM), and C
//! is written once.
//!
//! Why `hand`: on the trunk's shapes it is as fast as the best crate or faster, clearly so
//! for the weight gradient (split-K in fixed chunks: 1.5x matrixmultiply at 65,536 rows; 1.2x
//! at 1,024 rows on two threads); it fuses bias and ReLU into the write-back ([`sgemm_with`]), reuses packed
//! weights ([`PackedB`]), allocates nothing per call (split-K aside), and its results are
//! bit-identical for any thread count. (matrixmultiply was the portable fallback then; the
//! AVX2, NEON and scalar families replaced it.) On the
//! fast preset's narrow layers (k <= 64, n <= 64) the comparison is mixed (ahead on one thread,
//! behind matrixmultiply and `gemm` on two in the bench table; n = 16 is the weakest, where
//! packing A costs as much as the arithmetic), hence the tiny-width kernels.
//!
//! # What was measured (tiny widths; Intel Sapphire Rapids, AVX-512 path)
//! The AVX-512 tiny-width kernels alone, one thread, timed by CPU time (2026-12-13, load average 5-6
//! from other builds; one-thread probe 215 GFLOP/s), on row chunks of 2,048 (in L2), GFLOP/s
//! (ratio to the probe): `nn` (forward, bias + ReLU) k x n = 32 x 64: 149 (0.69), 64 x 16: 138
//! (0.64), 64 x 64: 166 (0.77), 16 x 64: 125 (0.58), 64 x 3: 26 (0.12: 3 of 16 lanes), 3 x 64: 45
//! (0.21); `tn` (weight gradient `h^T g` over the 2,048 rows) 32 x 64: 121 (0.57), 64 x 16: 100
//! (0.46), 64 x 64: 132 (0.61), 64 x 3: 81 (0.38). Over 131,072 rows (from DRAM) the same `nn`
//! runs at 0.25-0.70 and `tn` at 0.05-0.44 of the probe, which is why the MLP cuts its rows
//! into L2-sized chunks. The blocked path reached 0.20 of the two-thread probe on
//! 65536 x 64 x 16 (the table above). In the MLP (forward + backward with the input gradient,
//! 131,072 rows, one thread by CPU time) the kernels take about half of the time; the rest is
//! memory traffic (the cached x and activations are written once and read once, 1.2-1.6 KB
//! per row), the activation-derivative / bias-sum pass and the copies of x and dL/dy.

#[cfg(target_arch = "x86_64")]
mod kernel_avx2;
#[cfg(target_arch = "x86_64")]
mod kernel_avx512;
#[cfg(target_arch = "aarch64")]
mod kernel_neon;
mod kernel_scalar;
mod pack;
#[cfg(target_arch = "x86_64")]
mod small;
mod tiles;

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::LocalKey;

pub use simd::Path;

/// A read-only matrix view: `rows x cols`, element `(i, j)` at `data[i * row_stride + j * col_stride]`.
///
/// A transposed view swaps the strides, so `op(A)` needs no copy.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    /// The backing storage.
    pub data: &'a [f32],
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Distance between rows.
    pub row_stride: usize,
    /// Distance between columns.
    pub col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows x cols` matrix.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        assert!(
            data.len() >= rows * cols,
            "MatRef::row_major: slice too short"
        );
        MatRef {
            data,
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// The transpose, without copying.
    pub fn t(self) -> Self {
        MatRef {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
        }
    }

    /// Whether every element `(i, j)` lies inside `data`.
    fn in_bounds(&self) -> bool {
        if self.rows == 0 || self.cols == 0 {
            return true;
        }
        let last = (self.rows - 1).checked_mul(self.row_stride).and_then(|x| {
            (self.cols - 1)
                .checked_mul(self.col_stride)
                .and_then(|y| x.checked_add(y))
        });
        matches!(last, Some(l) if l < self.data.len())
    }

    fn at(&self, i: usize, j: usize) -> f32 {
        self.data[i * self.row_stride + j * self.col_stride]
    }
}

/// What the write-back of C does after `alpha A B + beta C`: add a bias row, clamp at zero.
///
/// `C[i, j] = relu?(alpha * (A B)[i, j] + beta * C[i, j] + bias[j])`, applied while the tile is
/// still in registers (no extra pass over C).
#[derive(Clone, Copy, Debug, Default)]
pub struct Epilogue<'a> {
    /// A bias of `n` values added to every row of C.
    pub bias: Option<&'a [f32]>,
    /// Whether to apply `max(x, 0)` last.
    pub relu: bool,
}

impl Epilogue<'_> {
    fn is_none(&self) -> bool {
        self.bias.is_none() && !self.relu
    }

    /// The same epilogue for the columns from `j0` on.
    fn offset(self, j0: usize) -> Self {
        Epilogue {
            bias: self.bias.map(|b| &b[j0..]),
            relu: self.relu,
        }
    }

    fn apply_scalar(&self, j: usize, x: f32) -> f32 {
        let y = match self.bias {
            Some(b) => x + b[j],
            None => x,
        };
        if self.relu {
            y.max(0.0)
        } else {
            y
        }
    }
}

/// One tile of C for a micro-kernel ([`Kern`]): `C[r, j] = epi(alpha * sum_p A[r, p] B[p, j]
/// + beta * C[r, j])` for `r < rows`, `j < cols`, every sum taken over `p = 0 .. kc` in order
/// from zero with fused multiply-adds, then written back by [`finish`]'s arithmetic.
///
/// - A: element `(r, p)` at `a + r * a_rs + p * a_ps`. `packed_a`: a packed micro-panel
///   (`a_rs = 1`, `a_ps = MR`, zero-padded to MR rows); otherwise rows `>= rows` are never read.
/// - B: element `(p, j)` at `b + p * b_ps + j`; read NR wide when `b_full` (packed panels,
///   padded dense copies), else only the `cols` columns that exist.
/// - C: element `(r, j)` at `c + r * c_rs + j * c_cs` (`c_cs = 1`: row-major, vector stores);
///   `beta == 0` does not read it.
/// - `epi.bias` (when used) holds the tile's `cols` bias values.
#[derive(Clone, Copy)]
struct Tile<'e> {
    kc: usize,
    a: *const f32,
    a_rs: usize,
    a_ps: usize,
    packed_a: bool,
    b: *const f32,
    b_ps: usize,
    b_full: bool,
    c: *mut f32,
    c_rs: usize,
    c_cs: usize,
    rows: usize,
    cols: usize,
    alpha: f32,
    beta: f32,
    epi: Epilogue<'e>,
}

/// The operands of a tiny-width `nn` product (`tiles::nn`, AVX-512 `small::nn`): `C[..m, ..n] =
/// epi(alpha A B + beta C)`, A: [m, k] at `a` (row stride `lda`, unit column stride), B the
/// dense zero-padded `[k, ldb]` copy at `b` (from a 64-byte boundary), C: [m, n] at `c` (row
/// stride `ldc`); `epi.bias` (when used) holds `n` values.
#[derive(Clone, Copy)]
struct NnArgs<'e> {
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    lda: usize,
    b: *const f32,
    ldb: usize,
    beta: f32,
    c: *mut f32,
    ldc: usize,
    epi: Epilogue<'e>,
}

/// The operands of a tiny-width `tn` product (`tiles::tn`, AVX-512 `small::tn`): `C = alpha
/// H^T G + beta C`, H: [k, m] at `h` (row stride `ldh`), G: [k, n] at `g` (row stride `ldg`),
/// C: [m, n] row-major at `c`.
#[derive(Clone, Copy)]
struct TnArgs {
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    h: *const f32,
    ldh: usize,
    g: *const f32,
    ldg: usize,
    beta: f32,
    c: *mut f32,
}

/// A micro-kernel of one family: computes one [`Tile`].
///
/// # Safety (of calling one)
/// The family's instructions must be available and the tile's pointers valid as [`Tile`]
/// documents, `rows` and `cols` within the kernel's `MR x NR`.
type Kern = unsafe fn(&Tile<'_>);

/// The write-back of one element, shared by every path's scalar code (and what the vector
/// write-backs compute lane by lane): `y = alpha * x` (`x` itself when `alpha == 1`), then
/// `fma(beta, old, y)` unless `beta == 0` (then C is not read: NaN there does not propagate),
/// `+ bias`, and ReLU as `y > 0 ? y : 0` (NaN and -0 give +0, as `max_ps(y, 0)` does).
#[inline(always)]
fn finish(
    x: f32,
    old: impl FnOnce() -> f32,
    alpha: f32,
    beta: f32,
    bias: Option<f32>,
    relu: bool,
) -> f32 {
    let mut y = if alpha == 1.0 { x } else { alpha * x };
    if beta != 0.0 {
        y = beta.mul_add(old(), y);
    }
    if let Some(b) = bias {
        y += b;
    }
    if relu {
        y = if y > 0.0 { y } else { 0.0 };
    }
    y
}

/// The write-back of one row of a tile element by element, by [`finish`] (the scalar kernel's,
/// and the vector kernels' for a transposed C, `c_cs != 1`): `lanes` are the tile's row `r`
/// from column `j0` on, of which those inside the tile (`j < cols`) are written.
///
/// # Safety
/// Row `r` (`< rows`) of the tile must lie within C, as [`Tile`] documents.
#[inline(always)]
unsafe fn write_back_elements(t: &Tile<'_>, r: usize, j0: usize, lanes: &[f32]) {
    for (l, &s) in lanes.iter().enumerate().take(t.cols.saturating_sub(j0)) {
        let j = j0 + l;
        let p = t.c.wrapping_add(r * t.c_rs + j * t.c_cs);
        // SAFETY: (r, j) lies inside the tile, within C (the caller's guarantee).
        unsafe {
            *p = finish(
                s,
                || *p,
                t.alpha,
                t.beta,
                t.epi.bias.map(|b| b[j]),
                t.epi.relu,
            )
        };
    }
}

/// The blocked tiling of one family for a C of a given width: which micro-kernel, with which
/// `MR x NR` tile (see [`with_tiling`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Tiling {
    /// AVX-512, `n > 16`: 14 x 32 (28 zmm accumulators).
    #[cfg(target_arch = "x86_64")]
    Avx512Wide,
    /// AVX-512, `n <= 16`: 28 x 16.
    #[cfg(target_arch = "x86_64")]
    Avx512Narrow,
    /// AVX2, `n > 8`: 6 x 16 (12 ymm accumulators).
    #[cfg(target_arch = "x86_64")]
    Avx2Wide,
    /// AVX2, `n <= 8`: 12 x 8.
    #[cfg(target_arch = "x86_64")]
    Avx2Narrow,
    /// NEON: 8 x 8 (16 q accumulators).
    #[cfg(target_arch = "aarch64")]
    Neon,
    /// Portable: 4 x 16.
    Scalar,
}

impl Tiling {
    /// The tiling of `path` for a C (or the side held in vectors) `n` wide.
    fn of(path: Path, n: usize) -> Tiling {
        #[cfg(not(target_arch = "x86_64"))]
        let _ = n;
        match path {
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 if n <= 16 => Tiling::Avx512Narrow,
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => Tiling::Avx512Wide,
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 if n <= 8 => Tiling::Avx2Narrow,
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => Tiling::Avx2Wide,
            #[cfg(target_arch = "aarch64")]
            Path::Neon => Tiling::Neon,
            // Paths not compiled for this architecture are refused before (`check_path`).
            _ => Tiling::Scalar,
        }
    }

    /// The width NR of its B panels.
    fn nr(self) -> usize {
        match self {
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx512Wide => 32,
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx512Narrow => 16,
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx2Wide => 16,
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx2Narrow => 8,
            #[cfg(target_arch = "aarch64")]
            Tiling::Neon => 8,
            Tiling::Scalar => 16,
        }
    }
}

/// `with_tiling!(tiling, f(args))` calls `f::<MR, NR>(kernel, args)` with the tile sizes and
/// the micro-kernel of `tiling`.
macro_rules! with_tiling {
    ($t:expr, $($f:ident)::+ ( $($arg:expr),* $(,)? )) => {
        match $t {
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx512Wide => $($f)::+::<14, 32>(kernel_avx512::kern::<14, 2>, $($arg),*),
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx512Narrow => $($f)::+::<28, 16>(kernel_avx512::kern::<28, 1>, $($arg),*),
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx2Wide => $($f)::+::<6, 16>(kernel_avx2::kernel::<6, 2>, $($arg),*),
            #[cfg(target_arch = "x86_64")]
            Tiling::Avx2Narrow => $($f)::+::<12, 8>(kernel_avx2::kernel::<12, 1>, $($arg),*),
            #[cfg(target_arch = "aarch64")]
            Tiling::Neon => $($f)::+::<8, 8>(kernel_neon::kernel::<8, 2>, $($arg),*),
            Tiling::Scalar => $($f)::+::<4, 16>(kernel_scalar::kernel::<4, 16>, $($arg),*),
        }
    };
}

/// Panics unless this CPU can run `path` (a kernel of another instruction set must never run).
fn check_path(path: Path) {
    assert!(
        path.is_supported(),
        "sgemm: the {path} kernels cannot run on this CPU (supported: {:?})",
        simd::supported()
    );
}

/// `C = alpha * A B + beta * C`, with A: [m, k], B: [k, n], C: [m, n] row-major in `c`, on the
/// kernel path [`simd::active`].
///
/// With `beta == 0` the previous contents of `c` are ignored (NaN in `c` does not propagate).
pub fn sgemm(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: &mut [f32]) {
    sgemm_with(alpha, a, b, beta, c, Epilogue::default());
}

/// [`sgemm`] on a given kernel path (bit-identical on every path).
///
/// # Panics
/// When this CPU cannot run `path` ([`Path::is_supported`]), besides [`sgemm`]'s panics.
pub fn sgemm_on(path: Path, alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: &mut [f32]) {
    sgemm_with_on(path, alpha, a, b, beta, c, Epilogue::default());
}

/// Defines the public products that only choose the kernel path (the active one, or the
/// caller's `path`) and whether the product may run in parallel: `name(path)?, B's type =>
/// imp(path)?, parallel FLAG;` makes `pub fn name([path: Path,] alpha, a, b, beta, c, epi)`
/// calling `imp([path,] alpha, a, b, beta, c, epi, FLAG)`, with the documentation above it.
macro_rules! products {
    ($(
        $(#[$doc:meta])*
        $name:ident $(($path:ident))?, $b:ty => $imp:ident($($on:expr),*), parallel $par:literal;
    )*) => {$(
        $(#[$doc])*
        pub fn $name(
            $($path: Path,)?
            alpha: f32,
            a: MatRef<'_>,
            b: $b,
            beta: f32,
            c: &mut [f32],
            epi: Epilogue<'_>,
        ) {
            $imp($($on,)* alpha, a, b, beta, c, epi, $par);
        }
    )*};
}

products! {
    /// `C = epilogue(alpha * A B + beta * C)`, with A: [m, k], B: [k, n], C: [m, n] row-major, on
    /// the kernel path [`simd::active`].
    ///
    /// The fused form of a linear layer: `sgemm_with(1.0, x, w, 0.0, y, Epilogue { bias:
    /// Some(b), relu: true })` computes `y = relu(x W + b)` in one pass over `y`.
    sgemm_with, MatRef<'_> => gemm(simd::active()), parallel true;

    /// [`sgemm_with`] on a given kernel path (bit-identical on every path).
    ///
    /// # Panics
    /// When this CPU cannot run `path`, besides [`sgemm_with`]'s panics.
    sgemm_with_on(path), MatRef<'_> => gemm(path), parallel true;

    /// [`sgemm_with`] on the calling thread only: it never touches rayon, so it can run inside
    /// parallel tasks (one product per task, e.g. per row chunk) without nested synchronisation.
    /// Bit-identical to [`sgemm_with`] (the blocking, hence every sum's order, is the same).
    sgemm_with_serial, MatRef<'_> => gemm(simd::active()), parallel false;

    /// [`sgemm_with_serial`] on a given kernel path.
    ///
    /// # Panics
    /// When this CPU cannot run `path`, besides [`sgemm_with`]'s panics.
    sgemm_with_serial_on(path), MatRef<'_> => gemm(path), parallel false;
}

/// Whether a product of `m x n` with a long inner dimension (`k >= 2 KCHUNK`) is split along
/// k: fewer than 8 row blocks of the AVX-512 tiling (`m <= 8 * 8 * 14`, or `8 * 8 * 28` when
/// `n <= 16`). One rule for every path, so that every path sums in the same order.
fn splits_k(m: usize, n: usize) -> bool {
    let mr = if n <= 16 { 28 } else { 14 };
    m.div_ceil(8 * mr) < 8
}

/// The checks and the trivial cases every product starts with (`what` names the entry point in
/// the panics; B is `k_b x n`, and `b_ok` says whether its view lies within its slice): C cut
/// to its `m x n` values, or `None` when nothing is left to multiply (C empty; or `k == 0` or
/// `alpha == 0`: C only scaled by beta, then given the epilogue).
fn start<'c>(
    what: &str,
    a: &MatRef<'_>,
    (k_b, n, b_ok): (usize, usize, bool),
    c: &'c mut [f32],
    (alpha, beta, epi): (f32, f32, Epilogue<'_>),
) -> Option<&'c mut [f32]> {
    assert_eq!(a.cols, k_b, "{what}: inner dimensions differ");
    let (m, k) = (a.rows, a.cols);
    assert!(c.len() >= m * n, "{what}: output too short");
    assert!(a.in_bounds() && b_ok, "{what}: view outside its slice");
    if let Some(bias) = epi.bias {
        assert!(bias.len() >= n, "{what}: bias shorter than n");
    }
    if m == 0 || n == 0 {
        return None;
    }
    let c = &mut c[..m * n];
    if k == 0 || alpha == 0.0 {
        scale_rows(c, n, beta, 0.0, None, epi);
        return None;
    }
    Some(c)
}

/// The product on `path`, in parallel over rayon's threads only if `allow_parallel`.
#[allow(clippy::too_many_arguments)]
fn gemm(
    path: Path,
    alpha: f32,
    a: MatRef<'_>,
    b: MatRef<'_>,
    beta: f32,
    c: &mut [f32],
    epi: Epilogue<'_>,
    allow_parallel: bool,
) {
    check_path(path);
    let b_shape = (b.rows, b.cols, b.in_bounds());
    let Some(c) = start("sgemm", &a, b_shape, c, (alpha, beta, epi)) else {
        return;
    };
    let (m, k, n) = (a.rows, a.cols, b.cols);
    let parallel = allow_parallel && rayon::current_num_threads() > 1 && m * n * k >= PAR_MIN;
    if !parallel
        && k < 2 * KCHUNK
        && epi.is_none()
        && small_allowed()
        && tiles::tn_applies(&a, &b)
        && (is_avx512(path) || n <= 16 || tiles::tn_transposed(m, n))
    {
        // SAFETY: `path` runs on this CPU (checked); the views lie within their slices
        // (checked) and C holds m x n values.
        unsafe {
            small_tn(
                path,
                &TnArgs {
                    m,
                    k,
                    n,
                    alpha,
                    h: a.data.as_ptr(),
                    ldh: a.col_stride,
                    g: b.data.as_ptr(),
                    ldg: b.row_stride,
                    beta,
                    c: c.as_mut_ptr(),
                },
            )
        };
        return;
    }
    if small_allowed() && tiles::nn_applies(&a, n) {
        let ldb = dense_width(path, n);
        with_buffer(&PACK_B, k * ldb, |pb| {
            tiles::pack_dense(&b, ldb, pb);
            small_nn(path, alpha, &a, pb, ldb, n, beta, c, epi, parallel);
        });
        return;
    }
    if !is_avx512(path)
        && epi.is_none()
        && n <= 8
        && m > tiles::SMALL_N
        && k < 2 * KCHUNK
        && a.row_stride == 1
        && b.col_stride == 1
    {
        // A tall, narrow weight gradient (`h^T g` of a 3-wide output layer): C^T = B^T A^T
        // fills the kernel's tiles better (C's 3 columns as rows of a 6 x 16 tile rather than
        // as 3 of 8 lanes). The same sums in the same order (a product's two factors commute
        // exactly in an FMA), the same write-back: the same bits.
        let mut t = vec![0.0f32; m * n];
        if beta != 0.0 {
            for (i, row) in c.chunks_exact(n).enumerate() {
                for (j, &x) in row.iter().enumerate() {
                    t[j * m + i] = x;
                }
            }
        }
        gemm(path, alpha, b.t(), a.t(), beta, &mut t, epi, allow_parallel);
        for (i, row) in c.chunks_exact_mut(n).enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = t[j * m + i];
            }
        }
        return;
    }
    let tiling = Tiling::of(path, n);
    if k >= 2 * KCHUNK && splits_k(m, n) {
        with_tiling!(
            tiling,
            split_k(path, alpha, &a, &b, None, beta, c, epi, allow_parallel)
        );
    } else {
        with_tiling!(tiling, driver(path, alpha, &a, &b, beta, c, epi, parallel));
    }
}

/// Whether the tiny-width kernels may run (tests turn them off to compare with the blocked
/// path).
fn small_allowed() -> bool {
    #[cfg(test)]
    if tests::FORCE_BLOCKED.with(|f| f.get()) {
        return false;
    }
    true
}

/// The row length of the dense B copy of the tiny-width `nn` on `path` for `n` columns: a
/// multiple of the family's vector tile (16 lanes per AVX-512 vector; NR otherwise).
fn dense_width(path: Path, n: usize) -> usize {
    #[cfg(target_arch = "x86_64")]
    if path == Path::Avx512 {
        return 16 * small::nv_for(n);
    }
    n.next_multiple_of(Tiling::of(path, n).nr())
}

/// A right-hand side B: [k, n] packed once for many products (a layer's weights, multiplied
/// by every row chunk of a step), so [`sgemm_packed`] skips the packing that [`sgemm`] does on
/// every call. Packed for one kernel path ([`PackedB::path`]: [`simd::active`] unless
/// [`PackedB::new_for`] names another), which the products with it run on.
///
/// ```
/// use mlp::gemm::{sgemm, sgemm_packed, Epilogue, MatRef, PackedB};
/// let w = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]; // [3, 2]
/// let x = [1.0f32, 0.0, -1.0, 2.0, 1.0, 0.0]; // [2, 3]
/// let packed = PackedB::new(MatRef::row_major(&w, 3, 2));
/// let (mut y1, mut y2) = (vec![0.0; 4], vec![0.0; 4]);
/// sgemm_packed(1.0, MatRef::row_major(&x, 2, 3), &packed, 0.0, &mut y1, Epilogue::default());
/// sgemm(1.0, MatRef::row_major(&x, 2, 3), MatRef::row_major(&w, 3, 2), 0.0, &mut y2);
/// // row 0: [1 - 5, 2 - 6]; row 1: [2 * 1 + 3, 2 * 2 + 4]
/// assert_eq!(y1, vec![-4.0, -4.0, 5.0, 8.0]);
/// assert_eq!(y1, y2);
/// ```
#[derive(Clone, Debug)]
pub struct PackedB {
    path: Path,
    data: Vec<f32>,
    k: usize,
    n: usize,
    /// Width of the column panels (the tiling's NR).
    nr: usize,
    /// For small B (`k <= 256`, `n <= 64`): a dense `[k, ldd]` zero-padded copy from a
    /// 64-byte boundary, for the tiny-width kernel; else empty.
    dense: Vec<f32>,
    /// Row length of `dense`.
    ldd: usize,
}

impl Default for PackedB {
    /// An empty B (0 x 0) for the active path, to [`PackedB::repack`] later.
    fn default() -> Self {
        PackedB::empty(simd::active())
    }
}

impl PackedB {
    fn empty(path: Path) -> Self {
        PackedB {
            path,
            data: Vec::new(),
            k: 0,
            n: 0,
            nr: 0,
            dense: Vec::new(),
            ldd: 0,
        }
    }

    /// Packs `b` (any strides) for [`simd::active`].
    pub fn new(b: MatRef<'_>) -> Self {
        PackedB::new_for(simd::active(), b)
    }

    /// Packs `b` (any strides) for the kernels of `path`.
    ///
    /// # Panics
    /// When this CPU cannot run `path`.
    pub fn new_for(path: Path, b: MatRef<'_>) -> Self {
        check_path(path);
        let mut p = PackedB::empty(path);
        p.repack(b);
        p
    }

    /// Packs `b` again into the same allocation, for the same path (for weights that changed
    /// after a step).
    pub fn repack(&mut self, b: MatRef<'_>) {
        assert!(b.in_bounds(), "PackedB: view outside its slice");
        let (k, n) = (b.rows, b.cols);
        self.k = k;
        self.n = n;
        self.nr = Tiling::of(self.path, n).nr();
        let len = n.div_ceil(self.nr) * self.nr * k;
        pack_b_all(&b, self.nr, aligned(&mut self.data, len));
        if k <= tiles::SMALL_K && n <= tiles::SMALL_N && n > 0 {
            self.ldd = dense_width(self.path, n);
            tiles::pack_dense(&b, self.ldd, aligned(&mut self.dense, k * self.ldd));
        } else {
            self.dense.clear();
            self.ldd = 0;
        }
    }

    /// Rows of B (the inner dimension k).
    pub fn rows(&self) -> usize {
        self.k
    }

    /// Columns of B (n).
    pub fn cols(&self) -> usize {
        self.n
    }

    /// The kernel path it was packed for (the products with it run there).
    pub fn path(&self) -> Path {
        self.path
    }
}

products! {
    /// `C = epi(alpha * A B + beta * C)` with B packed by [`PackedB::new`]; A: [m, k], C: [m, n]
    /// row-major. Runs on the path B was packed for; same results as [`sgemm_with`] on the
    /// unpacked B (on any path).
    sgemm_packed, &PackedB => sgemm_packed_impl(), parallel true;

    /// [`sgemm_packed`] on the calling thread only (never touches rayon): for parallel tasks that
    /// each multiply their own rows by the same [`PackedB`], shared read-only. Bit-identical to
    /// [`sgemm_packed`].
    sgemm_packed_serial, &PackedB => sgemm_packed_impl(), parallel false;
}

/// [`sgemm_packed`], in parallel over rayon's threads only if `allow_parallel`.
fn sgemm_packed_impl(
    alpha: f32,
    a: MatRef<'_>,
    b: &PackedB,
    beta: f32,
    c: &mut [f32],
    epi: Epilogue<'_>,
    allow_parallel: bool,
) {
    let path = b.path;
    check_path(path);
    let b_shape = (b.k, b.n, true);
    let Some(c) = start("sgemm_packed", &a, b_shape, c, (alpha, beta, epi)) else {
        return;
    };
    let (m, k, n) = (a.rows, a.cols, b.n);
    let parallel = allow_parallel && rayon::current_num_threads() > 1 && m * n * k >= PAR_MIN;
    if !b.dense.is_empty() && small_allowed() && tiles::nn_applies(&a, n) {
        let off = b.dense.as_ptr().align_offset(64).min(16);
        let pb = &b.dense[off..off + k * b.ldd];
        small_nn(path, alpha, &a, pb, b.ldd, n, beta, c, epi, parallel);
        return;
    }
    let len = n.div_ceil(b.nr) * b.nr * k;
    let off = b.data.as_ptr().align_offset(64).min(16);
    // The kernels only read through this pointer.
    let pb = (OutPtr(b.data[off..off + len].as_ptr().cast_mut()), len);
    let none = (0, |_: usize| {});
    let tiling = Tiling::of(path, n);
    debug_assert_eq!(tiling.nr(), b.nr);
    if k >= 2 * KCHUNK && splits_k(m, n) {
        // The same split along k as the unpacked product, on the packed K blocks.
        let bref = MatRef::row_major(&[], 0, n);
        let bp = Some(&b.data[off..off + len]);
        with_tiling!(
            tiling,
            split_k(path, alpha, &a, &bref, bp, beta, c, epi, allow_parallel)
        );
        return;
    }
    with_tiling!(
        tiling,
        driver_packed(path, alpha, &a, pb, n, beta, c, epi, parallel, none)
    );
}

/// `dW += X^T dY` (the weight gradient of a linear layer), X: [rows, d_in], dY: [rows, d_out],
/// dW: [d_in, d_out] row-major, on [`simd::active`].
///
/// Long inner dimensions (`rows >= 16,384`) are split into fixed chunks of rows (about
/// rows / 16, at most 8,192) that run in parallel and are added in chunk order, so the result
/// does not depend on the thread count.
pub fn sgemm_tn_accumulate(x: MatRef<'_>, dy: MatRef<'_>, dw: &mut [f32]) {
    sgemm(1.0, x.t(), dy, 1.0, dw);
}

/// [`sgemm_tn_accumulate`] on a given kernel path.
///
/// # Panics
/// When this CPU cannot run `path`, besides [`sgemm`]'s panics.
pub fn sgemm_tn_accumulate_on(path: Path, x: MatRef<'_>, dy: MatRef<'_>, dw: &mut [f32]) {
    sgemm_on(path, 1.0, x.t(), dy, 1.0, dw);
}

/// [`sgemm_tn_accumulate`] on the calling thread only (never touches rayon; split-K, if the
/// rows are that many, runs its chunks in order): bit-identical to it.
pub fn sgemm_tn_accumulate_serial(x: MatRef<'_>, dy: MatRef<'_>, dw: &mut [f32]) {
    sgemm_with_serial(1.0, x.t(), dy, 1.0, dw, Epilogue::default());
}

/// `C = epi(beta * C + alpha * S)` where S is `sum` (or 0): the elementwise passes.
fn scale_rows(
    c: &mut [f32],
    n: usize,
    beta: f32,
    alpha: f32,
    sum: Option<&[f32]>,
    epi: Epilogue<'_>,
) {
    for (i, row) in c.chunks_exact_mut(n).enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            let s = sum.map_or(0.0, |s| alpha * s[i * n + j]);
            let old = if beta == 0.0 { 0.0 } else { beta * *x };
            *x = epi.apply_scalar(j, old + s);
        }
    }
}

/// Depth of one K block: the packed B micro-panel (`KC x 32` floats = 32 KiB) stays in L1.
const KC: usize = 256;
/// Elements of one packed A block (`mc x kc`, about 112 KiB: stays in L2 with B and C).
const A_BLOCK: usize = 112 * 256;
/// The split-K chunk of long inner dimensions (fixed, so results do not depend on threads).
const KCHUNK: usize = 8192;
/// The shortest split-K chunk. (Splitting already from k = 1,024, in chunks of 512, measured no
/// faster than the tiles in parallel: two long tasks balance worse when a worker wakes late.)
const KCHUNK_MIN: usize = 1024;

/// The split-K chunk for inner dimension `k` (split from `2 * KCHUNK` on): about k / 16, a
/// multiple of `KC`, within `KCHUNK_MIN ..= KCHUNK` (at most 16 partial products up to
/// k = 16 KCHUNK). A function of k alone, so the summation order does not depend on the
/// thread count.
fn k_chunk(k: usize) -> usize {
    (k.div_ceil(16).div_ceil(KC) * KC).clamp(KCHUNK_MIN, KCHUNK)
}
/// Below this many multiply-adds (`m n k`) the product runs on the calling thread.
const PAR_MIN: usize = 1 << 20;
/// Parallel tasks per thread (rayon balances them).
const TASKS_PER_THREAD: usize = 8;

thread_local! {
    /// Packed B of the current product on the calling thread.
    static PACK_B: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
    /// Packed A block of the current task on a worker thread.
    static PACK_A: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` on a thread-local buffer of `len` values starting on a 64-byte boundary (contents
/// unspecified), or on a fresh one if the thread's buffer is in use (a nested product on the
/// same thread). Aligned panels keep every vector load of the kernel within one cache line.
fn with_buffer<R>(
    key: &'static LocalKey<RefCell<Vec<f32>>>,
    len: usize,
    f: impl FnOnce(&mut [f32]) -> R,
) -> R {
    key.with(|cell| match cell.try_borrow_mut() {
        Ok(mut v) => f(aligned(&mut v, len)),
        Err(_) => f(aligned(&mut Vec::new(), len)),
    })
}

/// The first `len` values of `v` from a 64-byte boundary, growing `v` as needed.
fn aligned(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    if v.len() < len + 16 {
        v.resize(len + 16, 0.0);
    }
    let off = v.as_ptr().align_offset(64).min(16);
    &mut v[off..off + len]
}

/// The output pointer, shared by tasks that write disjoint tiles of C.
#[derive(Clone, Copy)]
struct OutPtr(*mut f32);
impl OutPtr {
    /// The pointer (a method, so closures capture the whole `Sync` wrapper).
    fn get(self) -> *mut f32 {
        self.0
    }
}

// SAFETY: tasks write disjoint tiles of C (distinct rows or distinct column panels), and the
// product waits for all of them before returning.
unsafe impl Send for OutPtr {}
// SAFETY: as above.
unsafe impl Sync for OutPtr {}

/// Runs `task(0 .. tasks)`, on the calling thread and, when `parallel`, on
/// `current_num_threads() - 1` rayon workers, which take task indices from a shared counter.
///
/// The calling thread works too (rather than sleeping while all the pool's workers are woken),
/// so a product on a busy machine starts at once and needs one wake-up, not two. Which thread
/// runs a task never changes its result.
fn run_tasks(tasks: usize, parallel: bool, task: impl Fn(usize) + Sync) {
    run_phased(0, |_| {}, tasks, task, parallel);
}

/// Runs `first(0 .. n1)`, then `second(0 .. n2)` as [`run_tasks`] does, in one parallel
/// section: a thread that takes a task of the second phase first waits (spinning) until every
/// task of the first has finished. (Packing B, then the products that read it, with one
/// wake-up of the workers.)
///
/// The helpers are detached rayon jobs: the caller never waits for a helper that has not
/// started yet (a sleeping worker can take tens of microseconds to wake, a large part of a
/// product of 1,024 rows); it only waits for helpers still running a task. A helper that starts
/// after the caller has closed the section returns without touching anything borrowed.
fn run_phased(
    n1: usize,
    first: impl Fn(usize) + Sync,
    n2: usize,
    second: impl Fn(usize) + Sync,
    parallel: bool,
) {
    let helpers = if parallel {
        rayon::current_num_threads()
            .min(n1.max(n2))
            .saturating_sub(1)
    } else {
        0
    };
    if helpers == 0 {
        (0..n1).for_each(first);
        (0..n2).for_each(second);
        return;
    }
    let shared = Arc::new(Section::default());
    let work = |sec: &Section| loop {
        let t = sec.next.fetch_add(1, Ordering::Relaxed);
        if t < n1 {
            first(t);
            sec.finished.fetch_add(1, Ordering::Release);
            continue;
        }
        if t - n1 >= n2 {
            break;
        }
        // The first phase's tasks have all been taken; wait for the last ones to finish.
        while sec.finished.load(Ordering::Acquire) < n1 {
            std::hint::spin_loop();
        }
        second(t - n1);
    };
    let work_ref: &(dyn Fn(&Section) + Sync) = &work;
    // SAFETY: the lifetime is erased so that detached jobs can hold the reference; a job calls
    // it only between registering in `active` and seeing `closed == false`, and the caller
    // (the `Close` guard below, also on unwinding) sets `closed` and then waits until `active`
    // is zero before `work` and what it borrows go out of scope. Both sides use SeqCst, so a
    // job that registered after the caller's last look at `active` sees `closed`.
    let work_static: &'static (dyn Fn(&Section) + Sync) = unsafe { std::mem::transmute(work_ref) };
    let _close = Close(&shared);
    for _ in 0..helpers {
        let sec = Arc::clone(&shared);
        rayon::spawn(move || {
            sec.active.fetch_add(1, Ordering::SeqCst);
            if !sec.closed.load(Ordering::SeqCst) {
                work_static(&sec);
            }
            sec.active.fetch_sub(1, Ordering::SeqCst);
        });
    }
    work(&shared);
}

/// The shared state of one parallel section of [`run_phased`].
#[derive(Default)]
struct Section {
    /// The next task index to take (first phase, then second).
    next: AtomicUsize,
    /// Tasks of the first phase finished.
    finished: AtomicUsize,
    /// Helpers inside the section.
    active: AtomicUsize,
    /// Set by the caller when it leaves: late helpers must not enter.
    closed: AtomicBool,
}

/// Closes a [`Section`] when the caller leaves (normally or by unwinding): no helper may enter
/// afterwards, and the helpers inside are waited for.
struct Close<'a>(&'a Section);

impl Drop for Close<'_> {
    fn drop(&mut self) {
        self.0.closed.store(true, Ordering::SeqCst);
        let mut spins = 0u32;
        while self.0.active.load(Ordering::SeqCst) != 0 {
            spins += 1;
            if spins.is_multiple_of(64) {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
    }
}

/// The (K block, column panel) packing tasks of B (`k x n`, K blocks of `KC`, column panels
/// of `nr`) into `pb` (`k * n_pad` values): their number and the task function. Each task
/// writes its own `nr * kc` values.
fn pack_b_tasks<'a>(
    b: &'a MatRef<'a>,
    nr: usize,
    pb: OutPtr,
    len: usize,
) -> (usize, impl Fn(usize) + Sync + 'a) {
    let (k, n) = (b.rows, b.cols);
    let n_panels = n.div_ceil(nr);
    let n_pad = n_panels * nr;
    let task = move |t: usize| {
        let (kb, jp) = (t / n_panels, t % n_panels);
        let (k0, kc) = (kb * KC, KC.min(k - kb * KC));
        let off = k0 * n_pad + jp * nr * kc;
        assert!(off + nr * kc <= len);
        // SAFETY: the (K block, panel) regions are disjoint and lie within `pb` (len values).
        let dst = unsafe { std::slice::from_raw_parts_mut(pb.get().add(off), nr * kc) };
        pack::pack_b(b, k0, kc, nr, jp..jp + 1, dst);
    };
    (k.div_ceil(KC) * n_panels, task)
}

/// Packs all of B into `pb` on the calling thread.
fn pack_b_all(b: &MatRef<'_>, nr: usize, pb: &mut [f32]) {
    let (tasks, task) = pack_b_tasks(b, nr, OutPtr(pb.as_mut_ptr()), pb.len());
    (0..tasks).for_each(task);
}

/// The blocked product on `kern` (`MR x NR` tiles): pack B (in a thread-local buffer), then the
/// tiles of C.
#[allow(clippy::too_many_arguments)]
fn driver<const MR: usize, const NR: usize>(
    kern: Kern,
    path: Path,
    alpha: f32,
    a: &MatRef<'_>,
    b: &MatRef<'_>,
    beta: f32,
    c: &mut [f32],
    epi: Epilogue<'_>,
    parallel: bool,
) {
    let (k, n) = (a.cols, b.cols);
    if !parallel && !is_avx512(path) && k > KC {
        driver_k_outer::<MR, NR>(kern, alpha, a, b, beta, c, epi);
        return;
    }
    with_buffer(&PACK_B, n.div_ceil(NR) * NR * k, |pb| {
        let (len, pbp) = (pb.len(), OutPtr(pb.as_mut_ptr()));
        let pack = pack_b_tasks(b, NR, pbp, len);
        driver_packed::<MR, NR>(
            kern,
            path,
            alpha,
            a,
            (pbp, len),
            n,
            beta,
            c,
            epi,
            parallel,
            pack,
        );
    });
}

/// The blocked product on the calling thread with the K blocks outermost (AVX2, NEON and
/// scalar, `k > KC`: the weight gradient `h^T g` of a row chunk): each K block of B is packed
/// once (`KC x n`, which stays in L2) and used by every row block before the next is packed,
/// rather than all of B first (a row chunk's `g` is larger than L2) and read again per row
/// block. Every element is summed in the same order as by [`driver_packed`]: the same bits.
fn driver_k_outer<const MR: usize, const NR: usize>(
    kern: Kern,
    alpha: f32,
    a: &MatRef<'_>,
    b: &MatRef<'_>,
    beta: f32,
    c: &mut [f32],
    epi: Epilogue<'_>,
) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    let n_panels = n.div_ceil(NR);
    let cap = (A_BLOCK / (MR * KC)).clamp(8, 64);
    let mc = m.div_ceil(MR).clamp(1, cap) * MR;
    let direct = a.col_stride == 1;
    // One row panel (C at most MR tall): each B panel is used once, so B is read in place.
    let b_direct = m <= MR && b.col_stride == 1;
    let out = c.as_mut_ptr();
    with_buffer(
        &PACK_B,
        if b_direct { 0 } else { n_panels * NR * KC },
        |bbuf| {
            with_buffer(&PACK_A, if direct { 0 } else { mc * KC }, |abuf| {
                for k0 in (0..k).step_by(KC) {
                    let kc = KC.min(k - k0);
                    let last = k0 + kc == k;
                    let bp = if b_direct {
                        BPanels::Rows {
                            ptr: b.data[k0 * b.row_stride..].as_ptr(),
                            ldb: b.row_stride,
                        }
                    } else {
                        pack::pack_b(b, k0, kc, NR, 0..n_panels, bbuf);
                        BPanels::Packed(bbuf)
                    };
                    for i0 in (0..m).step_by(mc) {
                        let rows = mc.min(m - i0);
                        let pa = APanels::block::<MR>(a, i0, rows, k0, kc, direct, false, abuf);
                        // SAFETY: rows i0 .. i0 + rows of C (m x n) and of A (columns k0 .. k0 +
                        // kc; the view was checked) are valid; `kern` runs on this CPU (checked by
                        // the caller).
                        unsafe {
                            macro_kernel::<MR, NR>(
                                kern,
                                rows,
                                n,
                                kc,
                                pa,
                                bp,
                                0..n_panels,
                                out.add(i0 * n),
                                alpha,
                                if k0 == 0 { beta } else { 1.0 },
                                if last { epi } else { Epilogue::default() },
                                Prefetch::default(),
                            )
                        };
                    }
                }
            });
        },
    );
}

/// `C = epi(alpha A B + beta C)` with B packed into `pb` (pointer and length, `k x n` as
/// [`pack_b_tasks`] with panels of NR) by the `pack` tasks first (none when B is packed
/// already).
///
/// C is cut into tasks of (row block) x (group of column panels): row blocks of at most
/// `A_BLOCK / kc` rows, and enough tasks for `TASKS_PER_THREAD` per thread. How C is cut does not
/// change any value (each element is summed over k in the same order), so results do not depend
/// on the thread count.
#[allow(clippy::too_many_arguments)]
fn driver_packed<const MR: usize, const NR: usize>(
    kern: Kern,
    path: Path,
    alpha: f32,
    a: &MatRef<'_>,
    pb: (OutPtr, usize),
    n: usize,
    beta: f32,
    c: &mut [f32],
    epi: Epilogue<'_>,
    parallel: bool,
    pack: (usize, impl Fn(usize) + Sync),
) {
    let (m, k) = (a.rows, a.cols);
    let n_panels = n.div_ceil(NR);
    let n_pad = n_panels * NR;
    let kc_max = KC.min(k);
    let want = if parallel {
        TASKS_PER_THREAD * rayon::current_num_threads()
    } else {
        1
    };
    let m_panels = m.div_ceil(MR);
    let cap = (A_BLOCK / (MR * kc_max)).clamp(8, 64);
    let block_panels = m_panels.div_ceil(want).clamp(1, cap);
    let mc = block_panels * MR;
    let m_blocks = m.div_ceil(mc);
    let group = n_panels.div_ceil(want.div_ceil(m_blocks).clamp(1, n_panels));
    let n_groups = n_panels.div_ceil(group);
    let tasks = m_blocks * n_groups;
    let out = OutPtr(c.as_mut_ptr());
    let (a_base, c_base) = (a.data.as_ptr() as usize, c.as_ptr() as usize);
    let gather = is_avx512(path);
    // The AVX2, NEON and scalar kernels read a row-major A where it lies (its rows are
    // sequential streams; packing them cost about 5 % of the product); the AVX-512 family packs.
    let direct = !gather && a.col_stride == 1;
    let task = |t: usize| {
        let (ib, jg) = (t / n_groups, t % n_groups);
        let i0 = ib * mc;
        let rows = mc.min(m - i0);
        let panels = jg * group..n_panels.min((jg + 1) * group);
        // With whole rows per task, pull the next block's rows of A and C into L2 meanwhile.
        let mut next = Prefetch::default();
        let (i1, rows1) = (i0 + mc, mc.min(m.saturating_sub(i0 + mc)));
        if n_groups == 1 && rows1 > 0 {
            if a.col_stride == 1 {
                next.ranges[0] = (a_base + 4 * i1 * a.row_stride, 4 * rows1 * a.row_stride);
            }
            next.ranges[1] = (c_base + 4 * i1 * n, 4 * rows1 * n);
        }
        // SAFETY: the packing tasks (if any) have finished (run_phased) and nothing writes
        // `pb` while the products read it.
        let pb = unsafe { std::slice::from_raw_parts(pb.0.get(), pb.1) };
        with_buffer(&PACK_A, if direct { 0 } else { mc * kc_max }, |abuf| {
            for k0 in (0..k).step_by(KC) {
                let kc = KC.min(k - k0);
                let last = k0 + kc == k;
                let pa = APanels::block::<MR>(a, i0, rows, k0, kc, direct, gather, abuf);
                // SAFETY: rows i0.. i0 + rows and the task's column panels lie within C
                // (m x n); no other task writes them; rows i0 .. i0 + rows, columns k0 .. k0 +
                // kc of A lie within its slice (the view was checked); `kern` runs on this CPU
                // (checked by the caller).
                unsafe {
                    macro_kernel::<MR, NR>(
                        kern,
                        rows,
                        n,
                        kc,
                        pa,
                        BPanels::Packed(&pb[k0 * n_pad..]),
                        panels.clone(),
                        out.get().add(i0 * n),
                        alpha,
                        if k0 == 0 { beta } else { 1.0 },
                        if last { epi } else { Epilogue::default() },
                        if last { next } else { Prefetch::default() },
                    )
                };
            }
        });
    };
    run_phased(pack.0, pack.1, tasks, task, parallel);
}

/// Whether `path` is the AVX-512 family (whose packing may use gathers).
fn is_avx512(path: Path) -> bool {
    path == Path::Avx512
}

/// `C = epi(alpha A B + beta C)` by the tiny-width kernels of `path` (AVX-512: `small::nn`;
/// others: [`tiles::nn`]): A row-major ([`tiles::nn_applies`]), `pb` the dense copy of B
/// (`[k, ldb]`, from a 64-byte boundary). In parallel over blocks of rows when `parallel` (each
/// row's result does not depend on the blocks).
#[allow(clippy::too_many_arguments)]
fn small_nn(
    path: Path,
    alpha: f32,
    a: &MatRef<'_>,
    pb: &[f32],
    ldb: usize,
    n: usize,
    beta: f32,
    c: &mut [f32],
    epi: Epilogue<'_>,
    parallel: bool,
) {
    let (m, k) = (a.rows, a.cols);
    debug_assert!(pb.len() >= k * ldb && pb.as_ptr().align_offset(64) == 0);
    let tasks = if parallel {
        TASKS_PER_THREAD * rayon::current_num_threads()
    } else {
        1
    };
    // Rows per task: a multiple of 24 (every tile height divides it).
    let per = m.div_ceil(tasks).next_multiple_of(24);
    let tasks = m.div_ceil(per);
    let out = OutPtr(c.as_mut_ptr());
    let tiling = Tiling::of(path, n);
    run_tasks(tasks, parallel, |t| {
        let (i0, rows) = (t * per, per.min(m - t * per));
        let args = NnArgs {
            m: rows,
            k,
            n,
            alpha,
            a: a.data[i0 * a.row_stride..].as_ptr(),
            lda: a.row_stride,
            b: pb.as_ptr(),
            ldb,
            beta,
            // The task's rows of C (m x n): the corner lies within C.
            c: out.get().wrapping_add(i0 * n),
            ldc: n,
            epi,
        };
        // SAFETY: `path` runs on this CPU (checked by the caller); rows i0 .. i0 + rows of A
        // lie within its slice (the view was checked) and of C (m x n), which no other task
        // writes; the dense B holds k rows of ldb values.
        unsafe {
            #[cfg(target_arch = "x86_64")]
            if is_avx512(path) {
                match small::nv_for(n) {
                    1 => small::nn::<1>(&args),
                    2 => small::nn::<2>(&args),
                    3 => small::nn::<3>(&args),
                    _ => small::nn::<4>(&args),
                }
                return;
            }
            with_tiling!(tiling, tiles::nn(&args));
        }
    });
}

/// `C = alpha H^T G + beta C` by the tiny-width kernels of `path` (AVX-512: `small::tn`;
/// others: [`tiles::tn`]).
///
/// # Safety
/// `path` must run on this CPU; the operands must be valid as [`TnArgs`] describes them, `m, n
/// <= 64`.
unsafe fn small_tn(path: Path, args: &TnArgs) {
    // SAFETY: the caller's guarantees.
    unsafe {
        #[cfg(target_arch = "x86_64")]
        if is_avx512(path) {
            small::tn(args);
            return;
        }
        let wide = if tiles::tn_transposed(args.m, args.n) {
            args.m
        } else {
            args.n
        };
        with_tiling!(Tiling::of(path, wide), tiles::tn(args));
    }
}

/// Long inner dimension, small C (the weight gradient `X^T dY`): fixed chunks of `k_chunk(k)`
/// along k run in parallel into partial products, which are then added in chunk order.
/// `packed`: all of B already packed (panels of NR, K blocks of `KC`, as [`pack_b_tasks`]);
/// then `b` only gives n.
#[allow(clippy::too_many_arguments)]
fn split_k<const MR: usize, const NR: usize>(
    kern: Kern,
    path: Path,
    alpha: f32,
    a: &MatRef<'_>,
    b: &MatRef<'_>,
    packed: Option<&[f32]>,
    beta: f32,
    c: &mut [f32],
    epi: Epilogue<'_>,
    parallel: bool,
) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    let n_panels = n.div_ceil(NR);
    let n_pad = n_panels * NR;
    let mc = 8 * MR;
    let kchunk = k_chunk(k);
    let chunks = k.div_ceil(kchunk);
    let (a_base, b_base) = (a.data.as_ptr() as usize, b.data.as_ptr() as usize);
    let mut partials = vec![0.0f32; chunks * m * n];
    let out = OutPtr(partials.as_mut_ptr());
    let gather = is_avx512(path);
    run_tasks(chunks, parallel, |ch| {
        // SAFETY: chunk `ch` owns partials[ch * m * n ..][.. m * n].
        let part = unsafe { std::slice::from_raw_parts_mut(out.get().add(ch * m * n), m * n) };
        let kend = k.min((ch + 1) * kchunk);
        with_buffer(&PACK_A, mc * KC + n_panels * NR * KC, |buf| {
            let (abuf, bbuf) = buf.split_at_mut(mc * KC);
            for k0 in (ch * kchunk..kend).step_by(KC) {
                let kc = KC.min(kend - k0);
                let bblk: &[f32] = match packed {
                    Some(pb) => &pb[k0 * n_pad..],
                    None => {
                        pack::pack_b(b, k0, kc, NR, 0..n_panels, bbuf);
                        bbuf
                    }
                };
                // While this K block computes, pull the next one's rows of A^T and B.
                let k1 = k0 + kc;
                let kc1 = KC.min(kend.saturating_sub(k1));
                let nb = m.div_ceil(mc);
                for (ib, i0) in (0..m).step_by(mc).enumerate() {
                    let rows = mc.min(m - i0);
                    let mut pf = Prefetch::default();
                    if kc1 > 0 && a.row_stride == 1 && b.col_stride == 1 && packed.is_none() {
                        // Row p of A^T's storage (a.col_stride apart) and of B, for p in the
                        // next block; this M block prefetches its share `ib / nb`.
                        let (sa, sb) = (a.col_stride, b.row_stride);
                        let (p0, p1) = (k1 + kc1 * ib / nb, k1 + kc1 * (ib + 1) / nb);
                        pf.ranges[0] = (a_base + 4 * p0 * sa, 4 * (p1 - p0) * sa);
                        pf.ranges[1] = (b_base + 4 * p0 * sb, 4 * (p1 - p0) * sb);
                    }
                    pack::pack_a::<MR>(a, i0, rows, k0, kc, abuf, gather);
                    // SAFETY: `part[i0 * n..]` holds `rows x n` values; `kern` runs here.
                    unsafe {
                        macro_kernel::<MR, NR>(
                            kern,
                            rows,
                            n,
                            kc,
                            APanels::Packed(abuf),
                            BPanels::Packed(bblk),
                            0..n_panels,
                            part[i0 * n..].as_mut_ptr(),
                            1.0,
                            if k0 == ch * kchunk { 0.0 } else { 1.0 },
                            Epilogue::default(),
                            pf,
                        )
                    };
                }
            }
        });
    });
    // C = epi(beta C + alpha sum_ch partial_ch), summed in chunk order.
    let partials = &partials;
    let rows_per_task = (4096 / n).max(1);
    let tasks = m.div_ceil(rows_per_task);
    let cout = OutPtr(c.as_mut_ptr());
    run_tasks(tasks, parallel, |t| {
        let (r0, r1) = (t * rows_per_task, m.min((t + 1) * rows_per_task));
        // SAFETY: task t owns rows r0 .. r1 of C.
        let cblk = unsafe { std::slice::from_raw_parts_mut(cout.get().add(r0 * n), (r1 - r0) * n) };
        let base = r0 * n;
        for (idx, x) in cblk.iter_mut().enumerate() {
            let mut sum = 0.0f32;
            for ch in 0..chunks {
                sum += partials[ch * m * n + base + idx];
            }
            let old = if beta == 0.0 { 0.0 } else { beta * *x };
            *x = epi.apply_scalar(idx % n, old + alpha * sum);
        }
    });
}

/// Address ranges to pull into L2 while a block computes (the next block's A rows and C rows),
/// spread evenly over the block's kernel calls. Only a hint: prefetching never faults.
#[derive(Clone, Copy, Default)]
struct Prefetch {
    /// (start address, length in bytes) of up to two ranges; zero length = none.
    ranges: [(usize, usize); 2],
}

impl Prefetch {
    /// Prefetches part `t` of `parts` of every range (x86-64; elsewhere a no-op).
    #[inline(always)]
    fn part(&self, t: usize, parts: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T1};
            for &(start, len) in &self.ranges {
                if len == 0 {
                    // Nothing to fetch: skip the divisions below (they cost about as much as
                    // the write-back of a tile, and most products prefetch nothing).
                    continue;
                }
                let lines = len.div_ceil(64);
                let (l0, l1) = (lines * t / parts, lines * (t + 1) / parts);
                for l in l0..l1 {
                    // SAFETY: a prefetch is a hint that does not access memory
                    // architecturally; any address is allowed.
                    unsafe { _mm_prefetch::<_MM_HINT_T1>((start + 64 * l) as *const i8) };
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (t, parts, self.ranges);
    }
}

/// The A operand of [`macro_kernel`]: a packed block (row panels of MR, `kc` groups each), or
/// the rows of a row-major A where they lie (`lda` apart, the block's first column at `ptr`).
#[derive(Clone, Copy)]
enum APanels<'a> {
    Packed(&'a [f32]),
    Rows { ptr: *const f32, lda: usize },
}

impl<'a> APanels<'a> {
    /// Rows `i0 .. i0 + rows`, columns `k0 .. k0 + kc` of A as [`macro_kernel`] reads them:
    /// where they lie when `direct` (A row-major), else packed into `buf` (`gather`: the
    /// AVX-512 family, whose packing may use gathers).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block<const MR: usize>(
        a: &MatRef<'_>,
        i0: usize,
        rows: usize,
        k0: usize,
        kc: usize,
        direct: bool,
        gather: bool,
        buf: &'a mut [f32],
    ) -> APanels<'a> {
        if direct {
            APanels::Rows {
                ptr: a.data[i0 * a.row_stride + k0..].as_ptr(),
                lda: a.row_stride,
            }
        } else {
            pack::pack_a::<MR>(a, i0, rows, k0, kc, buf, gather);
            APanels::Packed(buf)
        }
    }
}

/// The B operand of [`macro_kernel`]: a packed K block (column panels of NR), or the rows of a
/// row-major B where they lie (`ldb` apart, the block's first row at `ptr`).
#[derive(Clone, Copy)]
enum BPanels<'a> {
    Packed(&'a [f32]),
    Rows { ptr: *const f32, ldb: usize },
}

/// One M block x one K block: the column panels `panels`, each over all row panels.
///
/// # Safety
/// `kern` must run on this CPU; `c` must be valid for `rows x n` values, rows `n` apart;
/// `pa` holds the packed A block (or points at `rows x kc` values of A) and `pb` the packed K
/// block of B (all panels).
#[allow(clippy::too_many_arguments)]
unsafe fn macro_kernel<const MR: usize, const NR: usize>(
    kern: Kern,
    rows: usize,
    n: usize,
    kc: usize,
    pa: APanels<'_>,
    pb: BPanels<'_>,
    panels: std::ops::Range<usize>,
    c: *mut f32,
    alpha: f32,
    beta: f32,
    epi: Epilogue<'_>,
    pf: Prefetch,
) {
    let panels_m = rows.div_ceil(MR);
    let parts = panels.len() * panels_m;
    if let BPanels::Packed(p) = pb {
        debug_assert!(p.len() >= panels.end * NR * kc);
    }
    if let APanels::Packed(p) = pa {
        debug_assert!(p.len() >= panels_m * MR * kc);
    }
    let jp0 = panels.start;
    for jp in panels {
        let j0 = jp * NR;
        let cols = NR.min(n - j0);
        let (bpan, b_ps, b_full) = match pb {
            BPanels::Packed(p) => (p[jp * NR * kc..].as_ptr(), NR, true),
            BPanels::Rows { ptr, ldb } => (ptr.wrapping_add(j0), ldb, j0 + NR <= n),
        };
        let e = if epi.bias.is_some() {
            epi.offset(j0)
        } else {
            epi
        };
        for ip in 0..panels_m {
            let i0 = ip * MR;
            pf.part((jp - jp0) * panels_m + ip, parts);
            let (a, a_rs, a_ps, packed_a) = match pa {
                APanels::Packed(p) => (p[ip * MR * kc..].as_ptr(), 1, MR, true),
                APanels::Rows { ptr, lda } => (ptr.wrapping_add(i0 * lda), lda, 1, false),
            };
            let t = Tile {
                kc,
                a,
                a_rs,
                a_ps,
                packed_a,
                b: bpan,
                b_ps,
                b_full,
                // The tile's corner lies within C (i0 < rows, j0 < n).
                c: c.wrapping_add(i0 * n + j0),
                c_rs: n,
                c_cs: 1,
                rows: MR.min(rows - i0),
                cols,
                alpha,
                beta,
                epi: e,
            };
            // SAFETY: the panels lie within `pa` / `pb` (checked above); the tile lies within C.
            unsafe { kern(&t) };
        }
    }
}

/// `values` and `in_pool`, shared with `tests/paths.rs`.
#[cfg(test)]
#[path = "../../tests/common/gemm.rs"]
mod test_support;

#[cfg(test)]
mod tests {
    use super::test_support::{in_pool, values};
    use super::*;

    thread_local! {
        /// Makes [`small_allowed`] answer false on this thread (the blocked path only).
        pub(super) static FORCE_BLOCKED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    #[test]
    fn tiny_width_kernels_give_the_same_bits_as_the_blocked_path() {
        // The fast preset's shapes (nn: forward and dh = g W^T; tn: dW = h^T g over more than
        // one K block of 256 rows), odd sizes, alpha/beta and the epilogues.
        let shapes = [
            (1000, 32, 64),
            (1000, 64, 16),
            (1000, 64, 3),
            (1000, 16, 64),
            (1000, 3, 64),
            (37, 5, 49),
            (13, 256, 33),
        ];
        for &(m, k, n) in &shapes {
            for &(alpha, beta, epi_kind) in &[(1.0, 0.0, 2u8), (0.5, 1.0, 1), (1.0, -0.5, 0)] {
                let ad = values(m * k, 51 + m as u64);
                let bd = values(k * n, 52 + n as u64);
                let bias = values(n, 53);
                let epi = epilogue(epi_kind, &bias);
                let a = MatRef::row_major(&ad, m, k);
                let b = MatRef::row_major(&bd, k, n);
                let bt = MatRef::row_major(&bd, n, k).t();
                // tn: C [k, n] = A^T B' with A^T: [k, m] of a row-major [m, k], B': [m, n].
                let b2d = values(m * n, 54);
                let b2 = MatRef::row_major(&b2d, m, n);
                let run = |path: Path, blocked: bool| {
                    FORCE_BLOCKED.with(|f| f.set(blocked));
                    let c0 = values(m * n, 55);
                    let (mut c1, mut c2) = (c0.clone(), c0);
                    sgemm_with_serial_on(path, alpha, a, b, beta, &mut c1, epi);
                    let packed = PackedB::new_for(path, bt);
                    sgemm_packed_serial(alpha, a, &packed, beta, &mut c2, epi);
                    let mut c4 = values(k * n, 56);
                    sgemm_with_serial_on(
                        path,
                        alpha,
                        a.t(),
                        b2,
                        beta,
                        &mut c4,
                        Epilogue::default(),
                    );
                    FORCE_BLOCKED.with(|f| f.set(false));
                    [c1, c2, c4]
                };
                let blocked = run(Path::Scalar, true);
                let mut fast = blocked.clone();
                for path in simd::supported() {
                    fast = run(path, false);
                    for (f, b) in fast.iter().zip(&blocked) {
                        assert!(
                            f.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                            "{path}: m={m} k={k} n={n} alpha={alpha} beta={beta} epi={epi_kind}"
                        );
                    }
                    let other = run(path, true);
                    assert!(other
                        .iter()
                        .zip(&blocked)
                        .all(|(f, b)| f.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())));
                }
                // And the product itself (not a shared mistake).
                let want = naive(alpha, &a, &b, beta, &values(m * n, 55), epi);
                for (g, w) in fast[0].iter().zip(&want) {
                    assert!(
                        (*g as f64 - w).abs() <= 1e-4 * (1.0 + w.abs()),
                        "{g} vs {w}"
                    );
                }
            }
        }
    }

    /// The epilogue of kind `kind`: 0 none, 1 `bias`, otherwise `bias` then ReLU.
    fn epilogue(kind: u8, bias: &[f32]) -> Epilogue<'_> {
        match kind {
            0 => Epilogue::default(),
            1 => Epilogue {
                bias: Some(bias),
                relu: false,
            },
            _ => Epilogue {
                bias: Some(bias),
                relu: true,
            },
        }
    }

    /// `C = alpha A B + beta C` by the definition, accumulated in f64.
    fn naive(
        alpha: f32,
        a: &MatRef<'_>,
        b: &MatRef<'_>,
        beta: f32,
        c: &[f32],
        epi: Epilogue<'_>,
    ) -> Vec<f64> {
        let (m, k, n) = (a.rows, a.cols, b.cols);
        let mut out = vec![0.0f64; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f64;
                for p in 0..k {
                    s += a.at(i, p) as f64 * b.at(p, j) as f64;
                }
                let old = if beta == 0.0 {
                    0.0
                } else {
                    beta as f64 * c[i * n + j] as f64
                };
                let mut y = alpha as f64 * s + old;
                if let Some(bias) = epi.bias {
                    y += bias[j] as f64;
                }
                if epi.relu {
                    y = y.max(0.0);
                }
                out[i * n + j] = y;
            }
        }
        out
    }

    fn check(
        m: usize,
        k: usize,
        n: usize,
        ta: bool,
        tb: bool,
        alpha: f32,
        beta: f32,
        epi_kind: u8,
    ) {
        let ad = values(m * k, 1 + m as u64);
        let bd = values(k * n, 2 + n as u64);
        let bias = values(n, 3);
        let a = if ta {
            MatRef::row_major(&ad, k, m).t()
        } else {
            MatRef::row_major(&ad, m, k)
        };
        let b = if tb {
            MatRef::row_major(&bd, n, k).t()
        } else {
            MatRef::row_major(&bd, k, n)
        };
        let epi = epilogue(epi_kind, &bias);
        let mut c = values(m * n, 4);
        if beta == 0.0 {
            c.iter_mut().step_by(3).for_each(|x| *x = f32::NAN);
        }
        let want = naive(alpha, &a, &b, beta, &c, epi);
        sgemm_with(alpha, a, b, beta, &mut c, epi);
        let tol = 1e-5 * (k as f64).sqrt() * 4.0;
        for (idx, (&g, &w)) in c.iter().zip(&want).enumerate() {
            assert!(
                (g as f64 - w).abs() <= tol * (1.0 + w.abs()),
                "m={m} k={k} n={n} ta={ta} tb={tb} alpha={alpha} beta={beta} epi={epi_kind}: \
                 C[{}, {}] = {g}, want {w}",
                idx / n,
                idx % n
            );
        }
    }

    #[test]
    fn matches_naive_product_for_all_transpositions_and_odd_sizes() {
        // (Under user-mode emulation, the aarch64 cross-build's tests, a shorter list.)
        let sizes: &[usize] = if cfg!(target_arch = "aarch64") {
            &[1, 3, 17, 65]
        } else {
            &[1, 3, 17, 63, 65, 257]
        };
        for &m in sizes {
            for &k in sizes {
                for &n in sizes {
                    if m * k * n > 4_000_000 {
                        continue;
                    }
                    for (ta, tb) in [(false, false), (false, true), (true, false), (true, true)] {
                        check(m, k, n, ta, tb, 1.0, 0.0, 0);
                    }
                }
            }
        }
    }

    #[test]
    fn alpha_beta_and_epilogues_match_naive() {
        for &(alpha, beta) in &[(1.0, 1.0), (0.5, -2.0), (-1.5, 0.0), (0.0, 0.5), (0.0, 0.0)] {
            for epi in 0..3 {
                check(65, 63, 33, false, false, alpha, beta, epi);
                check(30, 300, 16, true, false, alpha, beta, epi);
                check(17, 17, 257, false, true, alpha, beta, epi);
            }
        }
    }

    #[test]
    fn split_k_matches_naive() {
        check(40, 20000, 24, true, false, 1.0, 0.0, 0);
        check(33, 17000, 70, true, false, -0.5, 2.0, 2);
    }

    #[test]
    fn large_parallel_product_matches_naive() {
        check(1000, 70, 80, false, false, 1.0, 0.0, 2);
        check(700, 256, 64, false, true, 1.0, 1.0, 0);
    }

    #[test]
    fn results_are_bitwise_identical_across_runs_and_thread_counts() {
        // Row blocks, column groups and split-K chunks are all exercised: 700 rows (blocked),
        // and a long inner dimension (split into fixed chunks of KCHUNK).
        for &(m, k, n, ta) in &[(700, 256, 64, false), (64, 3 * KCHUNK + 5, 40, true)] {
            let ad = values(m * k, 11);
            let bd = values(k * n, 12);
            let a = if ta {
                MatRef::row_major(&ad, k, m).t()
            } else {
                MatRef::row_major(&ad, m, k)
            };
            let b = MatRef::row_major(&bd, k, n);
            let run = |threads: usize| {
                in_pool(threads, || {
                    let mut c = values(m * n, 13);
                    sgemm(0.7, a, b, 0.3, &mut c);
                    c
                })
            };
            let one = run(1);
            for threads in [1, 2, 3] {
                let other = run(threads);
                assert!(
                    one.iter()
                        .zip(&other)
                        .all(|(x, y)| x.to_bits() == y.to_bits()),
                    "m={m} k={k} n={n}: {threads} threads differ from 1"
                );
            }
        }
    }

    #[test]
    fn serial_forms_give_the_same_bits_as_the_parallel_ones() {
        // Large enough to run in parallel on 3 threads (700 x 256 x 64 > PAR_MIN), and a long
        // inner dimension for the split-K path of the weight gradient.
        for &(m, k, n) in &[(700, 256, 64), (64, 3 * KCHUNK + 5, 40)] {
            let ad = values(m * k, 21);
            let bd = values(k * n, 22);
            let xd = values(k * m, 23);
            let a = MatRef::row_major(&ad, m, k);
            let b = MatRef::row_major(&bd, k, n);
            let x = MatRef::row_major(&xd, k, m);
            let bias = values(n, 24);
            let epi = Epilogue {
                bias: Some(&bias),
                relu: true,
            };
            let packed = PackedB::new(b);
            let run = |serial: bool| {
                in_pool(3, || {
                    let (mut c1, mut c2, mut c3) =
                        (values(m * n, 25), values(m * n, 25), values(m * n, 25));
                    if serial {
                        sgemm_with_serial(0.7, a, b, 0.3, &mut c1, epi);
                        sgemm_packed_serial(0.7, a, &packed, 0.3, &mut c2, epi);
                        sgemm_tn_accumulate_serial(x, b, &mut c3);
                    } else {
                        sgemm_with(0.7, a, b, 0.3, &mut c1, epi);
                        sgemm_packed(0.7, a, &packed, 0.3, &mut c2, epi);
                        sgemm_tn_accumulate(x, b, &mut c3);
                    }
                    [c1, c2, c3]
                })
            };
            let (par, ser) = (run(false), run(true));
            for (p, s) in par.iter().zip(&ser) {
                assert!(
                    p.iter().zip(s).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "m={m} k={k} n={n}: serial differs from parallel"
                );
            }
            // And they compute the product (not a no-op).
            let want = naive(0.7, &a, &b, 0.3, &values(m * n, 25), epi);
            for (g, w) in ser[0].iter().zip(&want) {
                assert!(
                    (*g as f64 - w).abs() <= 1e-3 * (1.0 + w.abs()),
                    "{g} vs {w}"
                );
            }
        }
    }

    #[test]
    fn packed_b_gives_the_same_bits_as_sgemm() {
        for &(m, k, n, tb) in &[
            (300, 256, 256, false),
            (50, 63, 16, true),
            (9, 5, 33, true),
            (40, 300, 20, false),
        ] {
            let ad = values(m * k, 31);
            let bd = values(k * n, 32);
            let a = MatRef::row_major(&ad, m, k);
            let b = if tb {
                MatRef::row_major(&bd, n, k).t()
            } else {
                MatRef::row_major(&bd, k, n)
            };
            let bias = values(n, 33);
            let epi = Epilogue {
                bias: Some(&bias),
                relu: true,
            };
            let mut c1 = values(m * n, 34);
            let mut c2 = c1.clone();
            sgemm_with(1.0, a, b, 1.0, &mut c1, epi);
            let packed = PackedB::new(b);
            assert_eq!((packed.rows(), packed.cols()), (k, n));
            sgemm_packed(1.0, a, &packed, 1.0, &mut c2, epi);
            assert!(c1.iter().zip(&c2).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
    }

    #[test]
    fn tn_accumulate_adds_x_transpose_dy() {
        // X = [[1, 2], [3, 4], [5, 6]] (3 x 2), dY = [[1], [0], [-1]] (3 x 1):
        // X^T dY = [1 - 5, 2 - 6] = [-4, -4]; added to dW = [10, 20] gives [6, 16].
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let dy = [1.0, 0.0, -1.0];
        let mut dw = [10.0, 20.0];
        sgemm_tn_accumulate(
            MatRef::row_major(&x, 3, 2),
            MatRef::row_major(&dy, 3, 1),
            &mut dw,
        );
        assert_eq!(dw, [6.0, 16.0]);
    }

    #[test]
    fn empty_inner_dimension_scales_c_and_empty_output_is_a_no_op() {
        let (a, b) = ([0.0f32; 0], [0.0f32; 0]);
        let mut c = [1.0, f32::NAN, -2.0, 4.0];
        sgemm(
            1.0,
            MatRef::row_major(&a, 2, 0),
            MatRef::row_major(&b, 0, 2),
            0.5,
            &mut c[..],
        );
        assert!(c[1].is_nan());
        assert_eq!([c[0], c[2], c[3]], [0.5, -1.0, 2.0]);
        sgemm(
            1.0,
            MatRef::row_major(&a, 2, 0),
            MatRef::row_major(&b, 0, 2),
            0.0,
            &mut c[..],
        );
        assert_eq!(c, [0.0; 4]);
        let mut none: [f32; 0] = [];
        sgemm(
            1.0,
            MatRef::row_major(&a, 0, 3),
            MatRef::row_major(&[1.0; 6], 3, 2),
            0.0,
            &mut none,
        );
    }

    #[test]
    #[should_panic(expected = "inner dimensions differ")]
    fn mismatched_inner_dimensions_panic() {
        let a = [0.0f32; 6];
        let mut c = [0.0f32; 4];
        sgemm(
            1.0,
            MatRef::row_major(&a, 2, 3),
            MatRef::row_major(&a, 2, 3),
            0.0,
            &mut c,
        );
    }

    #[test]
    #[should_panic(expected = "view outside its slice")]
    fn views_past_their_slice_panic() {
        let a = [0.0f32; 6];
        let bad = MatRef {
            data: &a,
            rows: 2,
            cols: 3,
            row_stride: 4,
            col_stride: 1,
        };
        let mut c = [0.0f32; 6];
        sgemm(1.0, bad, MatRef::row_major(&a, 3, 2), 0.0, &mut c);
    }
}
