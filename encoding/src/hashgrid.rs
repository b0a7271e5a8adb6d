//! Multiresolution hash-grid encoding (Instant-NGP), forward and backward.
//!
//! Layout of the parameters: level after level, each level a table `[entries_l, F]`
//! row-major, so the table of level `l` starts at `HashGrid::level_offset(l)` (in floats).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use camera::Aabb;
use simd::Path;

use crate::{validate, Encoding, Error};

mod kernel;

use kernel::{Ahead, Coords, Corners, Isa, BLOCK};

/// The [`Isa`] of `path`, or the error that this CPU cannot run it.
fn isa_of(path: Path) -> Result<Isa, Error> {
    Isa::new(path).ok_or_else(|| Error::UnsupportedPath {
        path,
        here: simd::supported()
            .iter()
            .map(|p| p.name())
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// The largest accepted number of levels.
pub const MAX_LEVELS: usize = 32;
/// The largest accepted `log2_table_size` (2^24 entries a level).
pub const MAX_LOG2_TABLE_SIZE: u32 = 24;
/// The largest accepted finest resolution (cells per axis).
pub const MAX_RESOLUTION: u32 = 1 << 20;

/// The spatial-hash primes of Instant-NGP for x, y, z (`pi_1 = 1`).
const PRIME_Y: u32 = 2_654_435_761;
const PRIME_Z: u32 = 805_459_861;
/// Half-width of the initial uniform distribution of the table entries.
const INIT_RANGE: f64 = 1e-4;
/// Rows per parallel task in the forward and the dL/dx pass (a fixed split, so results do
/// not depend on the thread count).
const ROWS_PER_TASK: usize = 2048;
/// Below this many rows the parameter backward runs on one thread.
const BACKWARD_MIN_PARALLEL: usize = 4096;

/// Settings of a [`HashGrid`].
///
/// Level `l` (`0 <= l < levels`) has `N_l = floor(base * b^l)` cells per axis, with the growth
/// factor `b = exp((ln finest - ln base) / (levels - 1))` (`b = 1` for one level), so
/// `N_0 = base_resolution` and `N_{levels-1} = finest_resolution`. A level whose `(N_l + 1)^3`
/// vertices fit in `T = 2^log2_table_size` entries is indexed densely and has exactly
/// `(N_l + 1)^3` entries; the others have `T` entries indexed by the spatial hash.
///
/// The [`Default`] is Instant-NGP's: 16 levels, `T = 2^19`, `F = 2`, base 16, finest 2048
/// (about 12.2 M parameters, 49 MB; 5 dense levels then 11 hashed ones). For a quick CPU
/// model, fewer levels and `T = 2^15..2^17` train faster at some cost in detail.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HashGridConfig {
    /// Number of levels `L`, in `1..=MAX_LEVELS`.
    pub levels: usize,
    /// `log2` of the entries per hashed level `T`, in `1..=MAX_LOG2_TABLE_SIZE`.
    pub log2_table_size: u32,
    /// Features per entry `F`: one of 1, 2, 4, 8.
    pub features_per_level: usize,
    /// Cells per axis of the coarsest level, `>= 1`.
    pub base_resolution: u32,
    /// Cells per axis of the finest level, in `base_resolution..=MAX_RESOLUTION` (must equal
    /// `base_resolution` with one level).
    pub finest_resolution: u32,
    /// Seed of the table initialisation.
    pub seed: u64,
}

impl Default for HashGridConfig {
    fn default() -> Self {
        HashGridConfig {
            levels: 16,
            log2_table_size: 19,
            features_per_level: 2,
            base_resolution: 16,
            finest_resolution: 2048,
            seed: 0,
        }
    }
}

impl HashGridConfig {
    /// Checks every setting against the ranges documented on the fields.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |name, expected, got: f64| {
            Err(Error::OutOfRange {
                name,
                expected,
                got,
            })
        };
        if !(1..=MAX_LEVELS).contains(&self.levels) {
            return bad("levels", "in 1..=32", self.levels as f64);
        }
        if !(1..=MAX_LOG2_TABLE_SIZE).contains(&self.log2_table_size) {
            return bad("log2_table_size", "in 1..=24", self.log2_table_size as f64);
        }
        if ![1, 2, 4, 8].contains(&self.features_per_level) {
            return bad(
                "features_per_level",
                "one of 1, 2, 4, 8",
                self.features_per_level as f64,
            );
        }
        if !(1..=MAX_RESOLUTION).contains(&self.base_resolution) {
            return bad(
                "base_resolution",
                "in 1..=1048576",
                self.base_resolution as f64,
            );
        }
        if self.finest_resolution < self.base_resolution || self.finest_resolution > MAX_RESOLUTION
        {
            return bad(
                "finest_resolution",
                "in base_resolution..=1048576",
                self.finest_resolution as f64,
            );
        }
        if self.levels == 1 && self.finest_resolution != self.base_resolution {
            return bad(
                "finest_resolution",
                "equal to base_resolution with one level",
                self.finest_resolution as f64,
            );
        }
        Ok(())
    }

    /// Per-level growth factor `b = exp((ln finest - ln base) / (levels - 1))` (1 for one
    /// level). Instant-NGP's default gives `b = 128^(1/15) ~ 1.3819`.
    pub fn growth_factor(&self) -> f64 {
        if self.levels <= 1 {
            return 1.0;
        }
        let (b, f) = (self.base_resolution as f64, self.finest_resolution as f64);
        ((f.ln() - b.ln()) / (self.levels - 1) as f64).exp()
    }

    /// Cells per axis of level `l`: `floor(base * b^l)` (the last level is `finest`).
    pub fn resolution(&self, l: usize) -> u32 {
        let r = self.base_resolution as f64 * self.growth_factor().powi(l as i32);
        // The guard absorbs f64 rounding of `b^l` (so the last level is exactly `finest`).
        ((r + 1e-6).floor() as u32).clamp(self.base_resolution, self.finest_resolution)
    }
}

/// One level's precomputed constants.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Level {
    /// Cells per axis `N`.
    res: u32,
    /// `N` as `f32`: the scale from `[0, 1]` to cell units.
    scale: f32,
    /// Dense indexing `x + (N+1) y + (N+1)^2 z` (else the spatial hash).
    dense: bool,
    /// `N + 1`.
    stride_y: u32,
    /// `(N + 1)^2`.
    stride_z: u32,
    /// `T - 1` (hash levels).
    mask: u32,
    /// Entries of the table.
    entries: usize,
    /// Offset of the table in the parameter vector, in floats.
    offset: usize,
}

/// Multiresolution hash-grid encoding of 3D points (Instant-NGP, Müller et al. 2022).
///
/// A point `x` (a row of `x: [n, 3]`) is normalised by the box given at construction,
/// `u = clamp((x - min) / (max - min), 0, 1)` per axis: points outside the box take the
/// features of the nearest point of the box (and a zero gradient on the clamped axes). On
/// level `l` with `N_l` cells per axis, `p = u N_l` lies in cell `i = min(floor(p), N_l - 1)`
/// with fraction `w = p - i` in `[0, 1]`, and the level's `F` features are the trilinear
/// interpolation of the entries of the cell's 8 corners `c in {0, 1}^3`:
///
/// ```text
/// out[l F + k] = sum_c prod_d (c_d ? w_d : 1 - w_d) * table_l[index_l(i + c)][k]
/// index_l(v) = v_x + (N+1) v_y + (N+1)^2 v_z                  dense: (N+1)^3 <= T
///            = (v_x ^ 2654435761 v_y ^ 805459861 v_z) mod T    otherwise (u32 arithmetic)
/// ```
///
/// so `out: [n, L F]`, level-major within a row. The parameters are all tables (see
/// [`level_offset`](HashGrid::level_offset)), initialised `U(-1e-4, 1e-4)` from the seed by `ChaCha8Rng`
/// streams (the same seed gives the same tables).
///
/// The backward adds `dL/dtable = sum over points and corners of weight * dL/dout` into
/// `grad_params` (a sparse scatter): the levels are split into groups run in parallel (one
/// per thread), and each level adds its rows in order, corners in order, so the result is
/// bit-for-bit the same for any thread count (and the same as adding point by point).
/// `dL/dx` (only when asked for) goes through the trilinear weights:
/// `d out / d u_d = N_l sum_c (c_d ? 1 : -1) prod_(e != d) (...) table[..]`, times
/// `1 / (max_d - min_d)` inside the box (faces included) and 0 outside. The encoding is
/// continuous but only piecewise smooth: on a cell boundary `dL/dx` is the derivative from
/// the upper cell (from inside the box on its faces).
///
/// ```
/// use camera::Aabb;
/// use encoding::{Encoding, HashGrid, HashGridConfig};
///
/// let cfg = HashGridConfig { levels: 4, log2_table_size: 12, base_resolution: 4,
///                            finest_resolution: 32, ..HashGridConfig::default() };
/// let grid = HashGrid::new(cfg, Aabb::new([-1.0; 3], [1.0; 3]).unwrap())?;
/// assert_eq!(grid.output_dim(), 8); // 4 levels x 2 features
/// let x = [0.1f32, -0.2, 0.3, 0.9, 0.0, -0.5]; // two points
/// let y = grid.encode(&x)?;
/// assert_eq!(y.len(), 2 * 8);
/// let mut grad = vec![0.0; grid.num_params()];
/// grid.backward(&x, &vec![1.0; y.len()], None, &mut grad)?;
/// // Each point adds its 8 corner weights (summing to 1) to each of 2 features, 4 levels.
/// let total: f32 = grad.iter().sum();
/// assert!((total - 2.0 * 2.0 * 4.0).abs() < 1e-4);
/// # Ok::<(), encoding::Error>(())
/// ```
///
/// # Speed
///
/// The forward splits the rows into fixed tasks of 2,048 run in parallel; within a task,
/// blocks of 64 rows are normalised once and then go level by level: one branch-free loop
/// over the block computes the 8 corner indices (dense or hashed, u32) and weights of every
/// point, then a gather sums them into the block's output rows. The parameter backward runs
/// one task per group of levels (level `l` in group `l mod threads`), each over all rows in
/// blocks of 64, skipping a level of a block whose output gradients are all zero. Nothing
/// is allocated per row or block. The tables are allocated by [`huge_page_buffer`] (2 MiB
/// pages on Linux, where the kernel agrees): a lookup is a random access over megabytes,
/// and with 4 KiB pages most lookups also miss the TLB. Allocate `grad_params` (and the
/// optimiser's moments) the same way for the same gain in the backward.
///
/// ## Kernel paths
///
/// The block kernels have one family per [`simd::Path`]; [`Encoding::forward`] and
/// [`Encoding::backward`] run [`simd::active()`] (the best the CPU has, or `NERF_SIMD`), and
/// [`HashGrid::forward_on`] / [`HashGrid::backward_on`] take the path explicitly. All give
/// the same bits (the same `f32` operations in the same order, no fused multiply-add):
///
/// - scalar: portable loops (the corner loop is written for the compiler to vectorise for
///   the build's CPU);
/// - AVX-512 (`F = 2`): the gather is one `vpgatherdq` of 8 entries as `u64`s a corner;
/// - AVX2 + FMA (`F = 2`): corners in 8-lane intrinsics; the gather reads each entry with a
///   64-bit load into vectors of 4 points x 2 features, and prefetches the rows of the
///   points 16 ahead (into the next level's first points at the end of a level, whose
///   corners are computed first; corners 0, 2, 4, 6 only, whose `x + 1` neighbours mostly
///   share their lines; tables under 2^15 rows, which stay in the caches, not at all); the
///   backward scatter keeps its order and gets the same prefetches (for writing). On Zen 3
///   `vpgatherdq` measured slower than the 64-bit loads (in-cache tables: 0.93x scalar
///   against 1.25x for the loads, in the same run), and without the prefetches the AVX2
///   gather is hardly faster than scalar: the lookups of the hashed levels miss L2, and the
///   time goes to waiting for them (a profile of the scalar forward puts over 90% of it on
///   the gather's loads);
/// - NEON (`F = 2`, aarch64): as AVX2 with 4 lanes (`prfm` prefetches); tested under QEMU,
///   not timed on an ARM machine.
///
/// Other `F` run the path's corners and the scalar gather and scatter; `dL/dx` is the
/// portable per-point loop on every path.
///
/// Measured on 2026-12-17 on the 2-core AMD EPYC Zen 3 machine (AVX2 + FMA, no AVX-512),
/// AVX2 path against scalar, `cargo bench -p benches --bench encoding_fast`, whose summary
/// times each path best of 10, paths interleaved, in the same run, on 2 threads. Other
/// engineers' builds and benchmarks ran at the same time (load about 7 on the 2 cores; the
/// bench's FMA probe at the start of the three runs read 102, 101 and 100 GFLOP/s of the
/// about 205 an idle machine gives), so absolute figures are low and move a lot; the table
/// gives the ratios of the same run, L16 F2 base 16, inputs as above:
///
/// | case | forward AVX2 / scalar, runs 1-3 | backward (params) AVX2 / scalar, runs 1-3 |
/// | --- | --- | --- |
/// | T 2^17, finest 1024, rays | 1.80, 1.55, 1.98 | 1.56, 1.75, 1.83 |
/// | T 2^19, finest 2048, rays | 1.41, 1.61, 1.53 | 1.27, 1.34, 1.26 |
/// | T 2^17, finest 1024, random | 1.40, 1.82, 1.33 | 0.96, 1.47, 1.30 |
/// | T 2^19, finest 2048, random | 1.42, 1.39, 1.37 | 1.24, 1.22, 1.18 |
///
/// In run 1, T 2^17 rays: forward 2.20 / 3.98 M points/s, backward 2.36 / 3.69. One thread
/// timed by CPU time, which time taken by other processes does not inflate (`cargo run
/// --release -p encoding --example hashgrid_paths -- 65536 20 cpu`, 2,048-point calls),
/// gives steadier figures: T 2^17 rays, finest 512 and 1024, forward 2.62-2.79 / 4.34-4.67
/// M/s (1.66-1.67x), backward 2.86-2.91 / 3.76-3.93 M/s (1.32-1.35x); the same with 2^10-row
/// tables that stay in L1 and L2 (what the arithmetic costs): forward 9.6-9.7 / 13.1-13.5 M/s
/// (1.36-1.39x), backward 8.3 / 8.8-8.9 M/s (1.06-1.07x). Most of the gain on the big tables
/// is the prefetching: without it the AVX2 gather measured 0.9-1.3x scalar. It is smallest
/// on a quiet machine, where the fast preset's 12 MB of T 2^17 tables stay in L3: in a
/// quieter moment (probe 205 GFLOP/s, load about 2) an earlier version of this code (all 8
/// corners prefetched, no next-level prefetch) gave T 2^17 rays 6.66 / 7.96 M/s forward
/// (1.20x) and 8.25 / 9.19 backward (1.11x), and T 2^19 rays 2.75 / 4.64 (1.69x) and 2.78 /
/// 4.78 (1.72x).
///
/// In a profile of the fast preset (`nerf` example `fast_profile`, lego 200x200, 15 s of
/// training then the validation renders, AVX2 path) the forward gather was 24% of all
/// samples, the corners 3% and the backward scatter 1.4%.
///
/// ## Earlier figures (Intel AVX-512 machine)
///
/// Measured on 2026-12-13 on the Intel Sapphire Rapids AVX-512 machine, before the kernel
/// paths (so "new" is the AVX-512 gather; `cargo bench -p benches --bench encoding_fast`, 2
/// threads, the 2-core machine shared with other builds: absolute figures are low and
/// noisy, the old/new ratios come from the same run), in million points per second, L16 F2
/// base 16; `rays` = 4,096 random rays x 32 samples in ray order, `random` = 2^18 uniform
/// points; "old" is the previous code (level-outer over all rows of a task, per-point
/// loops, backward in blocks of 8,192 rows with the levels in parallel), kept in the bench:
///
/// | case | forward new / old | backward (params) new / old |
/// | --- | --- | --- |
/// | T 2^17, finest 1024, rays, load ~2, 4 KiB pages | 7.3 / 4.0 (1.8x) | 6.9 / 2.5 (2.7x) |
/// | T 2^19, finest 2048, rays, load ~2, 4 KiB pages | 3.0 / 1.7 (1.8x) | 3.1 / 1.1 (2.8x) |
/// | T 2^17, finest 1024, random, load ~2, 4 KiB pages | 4.1 / 0.57 (7.3x) | 2.4 / 0.61 (3.9x) |
/// | T 2^19, finest 2048, random, load ~2, 4 KiB pages | 0.62 / 0.27 (2.3x) | 0.63 / 0.32 (2.0x) |
/// | T 2^17, finest 1024, rays, load ~4.5, huge pages | 4.5 / 2.1 (2.2x) | 3.0 / 1.1 (2.8x) |
/// | T 2^19, finest 2048, rays, load ~4.5, huge pages | 2.3 / 0.81 (2.9x) | 1.4 / 0.59 (2.3x) |
/// | T 2^17, finest 1024, random, load ~4.5, huge pages | 4.3 / 2.5 (1.7x) | 6.0 / 1.4 (4.4x) |
/// | T 2^19, finest 2048, random, load ~4.5, huge pages | 2.3 / 0.86 (2.6x) | 2.9 / 1.6 (1.9x) |
///
/// In the huge-page rows "old" reads the same huge-page tables and `grad_params`, so its
/// figures include that gain: huge pages alone took the old random T 2^17 forward from 0.57
/// to 2.5 M/s. Under this much load the figures move by +-30% from run to run. On ONE
/// thread (`RAYON_NUM_THREADS=1`, load ~3, tight intervals, huge pages) T 2^17 rays gave
/// forward 4.7 / 2.4 (2.0x) and backward 4.1 / 1.3 (3.2x) M/s per core; two threads in the
/// same minutes gave no more (the second core was busy), so the fast-preset targets
/// (forward >= 8 M/s, backward >= 5 M/s on two cores) hold if the two cores scale, which
/// the loaded machine could not show.
#[derive(Clone, Debug, PartialEq)]
pub struct HashGrid {
    config: HashGridConfig,
    aabb: Aabb,
    inv_extent: [f32; 3],
    levels: Vec<Level>,
    params: Vec<f32>,
}

impl HashGrid {
    /// A hash grid over the box `aabb`, tables initialised from `config.seed`.
    ///
    /// Errors: an invalid config (see [`HashGridConfig::validate`]), or a box that is flat
    /// (`min == max`) on some axis or whose extent overflows `f32`.
    pub fn new(config: HashGridConfig, aabb: Aabb) -> Result<Self, Error> {
        config.validate()?;
        let mut inv_extent = [0.0f32; 3];
        for a in 0..3 {
            let (lo, hi) = (aabb.min()[a], aabb.max()[a]);
            let ext = hi - lo;
            if !(lo.is_finite() && hi.is_finite() && ext > 0.0 && ext.is_finite()) {
                return Err(Error::BadAabb {
                    axis: a,
                    min: lo,
                    max: hi,
                });
            }
            inv_extent[a] = 1.0 / ext;
        }
        let t = 1usize << config.log2_table_size;
        let f = config.features_per_level;
        let mut offset = 0usize;
        let levels = (0..config.levels)
            .map(|l| {
                let res = config.resolution(l);
                let side = res as u64 + 1;
                let dense = side * side * side <= t as u64;
                let entries = if dense {
                    (side * side * side) as usize
                } else {
                    t
                };
                let lv = Level {
                    res,
                    scale: res as f32,
                    dense,
                    stride_y: side as u32,
                    stride_z: (side * side).min(u32::MAX as u64) as u32,
                    mask: (t - 1) as u32,
                    entries,
                    offset,
                };
                offset += entries * f;
                lv
            })
            .collect();
        let params = init_params(offset, config.seed);
        Ok(HashGrid {
            config,
            aabb,
            inv_extent,
            levels,
            params,
        })
    }

    /// The settings.
    pub fn config(&self) -> &HashGridConfig {
        &self.config
    }

    /// The box that maps to `[0, 1]^3`.
    pub fn aabb(&self) -> Aabb {
        self.aabb
    }

    /// Number of levels `L`.
    pub fn num_levels(&self) -> usize {
        self.levels.len()
    }

    /// Cells per axis `N_l` of level `l` (panics if `l >= L`).
    pub fn level_resolution(&self, l: usize) -> u32 {
        self.levels[l].res
    }

    /// Whether level `l` is indexed densely (`(N_l + 1)^3 <= T`) rather than hashed.
    pub fn level_is_dense(&self, l: usize) -> bool {
        self.levels[l].dense
    }

    /// Entries of the table of level `l` (`(N_l + 1)^3` if dense, else `T`).
    pub fn level_entries(&self, l: usize) -> usize {
        self.levels[l].entries
    }

    /// Offset of the table of level `l` in [`params`](Encoding::params), in floats; entry `e`,
    /// feature `k` is at `level_offset(l) + e F + k`.
    pub fn level_offset(&self, l: usize) -> usize {
        self.levels[l].offset
    }

    /// `u = clamp((x - min) / (max - min), 0, 1)` and whether each axis was inside
    /// (faces included), i.e. whether `du/dx = 1 / (max - min)` there rather than 0.
    #[inline(always)]
    fn normalise(&self, xr: &[f32]) -> ([f32; 3], [bool; 3]) {
        let mut u = [0.0f32; 3];
        let mut inside = [false; 3];
        for a in 0..3 {
            let v = (xr[a] - self.aabb.min()[a]) * self.inv_extent[a];
            inside[a] = (0.0..=1.0).contains(&v);
            u[a] = v.clamp(0.0, 1.0);
        }
        (u, inside)
    }

    /// [`Encoding::forward`] on the kernels of `path` (the trait's method runs
    /// [`simd::active()`]). Every path gives the same bits; tests compare them in one
    /// process.
    ///
    /// Errors: those of [`Encoding::forward`], and [`Error::UnsupportedPath`] when this CPU
    /// cannot run `path`.
    pub fn forward_on(&self, path: Path, x: &[f32], out: &mut [f32]) -> Result<(), Error> {
        let isa = isa_of(path)?;
        let od = self.output_dim();
        validate::run_forward(x, 3, out, od, ROWS_PER_TASK, |xc, oc| {
            self.forward_rows(isa, xc, oc)
        })
    }

    /// [`Encoding::backward`] on the kernels of `path` (the trait's method runs
    /// [`simd::active()`]): the same bits on every path and for any thread count. `dL/dx`
    /// is the portable loop on every path (the parameter scatter is the path's).
    ///
    /// Errors: those of [`Encoding::backward`], and [`Error::UnsupportedPath`] when this CPU
    /// cannot run `path`.
    pub fn backward_on(
        &self,
        path: Path,
        x: &[f32],
        grad_out: &[f32],
        grad_x: Option<&mut [f32]>,
        grad_params: &mut [f32],
    ) -> Result<(), Error> {
        let isa = isa_of(path)?;
        let od = self.output_dim();
        let np = self.params.len();
        validate::backward_args(x, 3, grad_out, od, grad_x.as_deref(), grad_params, np)?;
        self.backward_params(isa, x, grad_out, grad_params);
        if let Some(gx) = grad_x {
            validate::for_row_tasks_backward(
                x,
                3,
                grad_out,
                od,
                gx,
                ROWS_PER_TASK,
                |xc, gc, gxc| self.grad_x_rows(xc, gc, gxc),
            );
        }
        Ok(())
    }

    /// Forward over whole rows: `x: [m, 3]`, `out: [m, L F]`; inputs already validated.
    fn forward_rows(&self, isa: Isa, x: &[f32], out: &mut [f32]) {
        match self.config.features_per_level {
            1 => self.forward_rows_f::<1>(isa, x, out),
            2 => self.forward_rows_f::<2>(isa, x, out),
            4 => self.forward_rows_f::<4>(isa, x, out),
            _ => self.forward_rows_f::<8>(isa, x, out),
        }
    }

    /// Blocks of [`kernel::BLOCK`] rows, each normalised once, then level by level: the
    /// block's corners ([`Corners::compute_on`]) and the gather into its output rows. The
    /// corners of level `l + 1` are computed before level `l` is gathered, so that the
    /// vector paths prefetch its first rows while they finish level `l` ([`Ahead`]).
    fn forward_rows_f<const F: usize>(&self, isa: Isa, x: &[f32], out: &mut [f32]) {
        let od = self.output_dim();
        let nl = self.levels.len();
        let mut coords = Coords::new();
        let mut ks = [Corners::new(), Corners::new()];
        for (xb, ob) in x.chunks(BLOCK * 3).zip(out.chunks_mut(BLOCK * od)) {
            let m = xb.len() / 3;
            coords.load(xb, &self.aabb.min(), &self.inv_extent);
            ks[0].compute_on(isa, &self.levels[0], &coords);
            for (l, lv) in self.levels.iter().enumerate() {
                let [k0, k1] = &mut ks;
                let (cur, nxt) = if l % 2 == 0 { (k0, k1) } else { (k1, k0) };
                let next = if l + 1 < nl {
                    let lvn = &self.levels[l + 1];
                    nxt.compute_on(isa, lvn, &coords);
                    Some((self.params[lvn.offset..].as_ptr(), &*nxt))
                } else {
                    None
                };
                let ahead = Ahead { next, head: l > 0 };
                let table = level_table::<F>(&self.params, lv);
                kernel::gather::<F>(isa, table, cur, m, ob, od, l * F, ahead);
            }
        }
    }

    /// Adds the parameter gradients of the levels in `group` (level index, its table
    /// gradient `[entries, F]`) over all rows: blocks of rows in order, within a block the
    /// group's levels, each scattering the block's rows in order.
    fn backward_group<const F: usize>(
        &self,
        isa: Isa,
        x: &[f32],
        g: &[f32],
        group: &mut [(usize, &mut [f32])],
    ) {
        let od = self.output_dim();
        let mut coords = Coords::new();
        let mut ks = [Corners::new(), Corners::new()];
        // The group's levels a block scatters into (those with a nonzero output gradient).
        let mut active = [0usize; MAX_LEVELS];
        for (xb, gb) in x.chunks(BLOCK * 3).zip(g.chunks(BLOCK * od)) {
            let m = xb.len() / 3;
            let mut na = 0;
            for (j, (l, _)) in group.iter().enumerate() {
                let col = *l * F;
                let any = gb
                    .chunks_exact(od)
                    .any(|r| r[col..col + F].iter().any(|&v| v != 0.0));
                if any {
                    active[na] = j;
                    na += 1;
                }
            }
            if na == 0 {
                continue;
            }
            coords.load(xb, &self.aabb.min(), &self.inv_extent);
            ks[0].compute_on(isa, &self.levels[group[active[0]].0], &coords);
            // As in the forward: the next active level's corners first, for its prefetch.
            for a in 0..na {
                let [k0, k1] = &mut ks;
                let (cur, nxt) = if a % 2 == 0 { (k0, k1) } else { (k1, k0) };
                let next = if a + 1 < na {
                    let (ln, ref sn) = group[active[a + 1]];
                    nxt.compute_on(isa, &self.levels[ln], &coords);
                    Some((sn.as_ptr(), &*nxt))
                } else {
                    None
                };
                let ahead = Ahead { next, head: a > 0 };
                let (l, s) = &mut group[active[a]];
                let col = *l * F;
                let grad = s.as_chunks_mut::<F>().0;
                kernel::scatter_on::<F>(isa, grad, cur, m, gb, od, col, ahead);
            }
        }
    }

    /// `grad_params += dL/dtable`. Each level's gradient depends only on the rows in order,
    /// so the levels are split into groups (level `l` in group `l mod G`, `G` the thread
    /// count) run in parallel, and the result is the same for any `G`.
    fn backward_params(&self, isa: Isa, x: &[f32], g: &[f32], grad_params: &mut [f32]) {
        let f = self.config.features_per_level;
        let n = x.len() / 3;
        let groups = if n < BACKWARD_MIN_PARALLEL {
            1
        } else {
            rayon::current_num_threads().clamp(1, self.levels.len())
        };
        // Disjoint per-level slices of the gradient (a few small Vecs a call, not a point).
        let mut tasks: Vec<Vec<(usize, &mut [f32])>> = (0..groups).map(|_| Vec::new()).collect();
        let mut rest = grad_params;
        for (l, lv) in self.levels.iter().enumerate() {
            let (s, r) = rest.split_at_mut(lv.entries * f);
            tasks[l % groups].push((l, s));
            rest = r;
        }
        let run = |t: &mut Vec<(usize, &mut [f32])>| match f {
            1 => self.backward_group::<1>(isa, x, g, t),
            2 => self.backward_group::<2>(isa, x, g, t),
            4 => self.backward_group::<4>(isa, x, g, t),
            _ => self.backward_group::<8>(isa, x, g, t),
        };
        if groups == 1 {
            tasks.iter_mut().for_each(run);
        } else {
            tasks.par_iter_mut().for_each(run);
        }
    }

    /// dL/dx over whole rows (overwritten): `x, gx: [m, 3]`, `g: [m, L F]`.
    fn grad_x_rows(&self, x: &[f32], g: &[f32], gx: &mut [f32]) {
        match self.config.features_per_level {
            1 => self.grad_x_rows_impl::<1>(x, g, gx),
            2 => self.grad_x_rows_impl::<2>(x, g, gx),
            4 => self.grad_x_rows_impl::<4>(x, g, gx),
            _ => self.grad_x_rows_impl::<8>(x, g, gx),
        }
    }

    fn grad_x_rows_impl<const F: usize>(&self, x: &[f32], g: &[f32], gx: &mut [f32]) {
        let od = self.output_dim();
        for ((xr, gr), gxr) in x
            .chunks_exact(3)
            .zip(g.chunks_exact(od))
            .zip(gx.chunks_exact_mut(3))
        {
            let (u, inside) = self.normalise(xr);
            let mut du = [0.0f32; 3];
            for (l, lv) in self.levels.iter().enumerate() {
                let table = level_table::<F>(&self.params, lv);
                let go = &gr[l * F..(l + 1) * F];
                let (cell, frac) = locate(lv, u);
                let idx = if lv.dense {
                    corner_indices::<true>(lv, cell)
                } else {
                    corner_indices::<false>(lv, cell)
                };
                let wx = [1.0 - frac[0], frac[0]];
                let wy = [1.0 - frac[1], frac[1]];
                let wz = [1.0 - frac[2], frac[2]];
                let mut d = [0.0f32; 3];
                for c in 0..8 {
                    let (bx, by, bz) = (c & 1, (c >> 1) & 1, c >> 2);
                    let e = &table[idx[c]];
                    let mut s = 0.0f32;
                    for k in 0..F {
                        s += go[k] * e[k];
                    }
                    let sign = |b: usize| if b == 1 { s } else { -s };
                    d[0] += sign(bx) * wy[by] * wz[bz];
                    d[1] += wx[bx] * sign(by) * wz[bz];
                    d[2] += wx[bx] * wy[by] * sign(bz);
                }
                for a in 0..3 {
                    du[a] += d[a] * lv.scale;
                }
            }
            for a in 0..3 {
                gxr[a] = if inside[a] {
                    du[a] * self.inv_extent[a]
                } else {
                    0.0
                };
            }
        }
    }
}

/// The table of a level as `[entries][F]`.
#[inline(always)]
fn level_table<'a, const F: usize>(params: &'a [f32], lv: &Level) -> &'a [[f32; F]] {
    params[lv.offset..lv.offset + lv.entries * F]
        .as_chunks::<F>()
        .0
}

/// Cell `i = min(floor(u N), N - 1)` and fraction `u N - i` per axis (`u` in `[0, 1]`).
#[inline(always)]
fn locate(lv: &Level, u: [f32; 3]) -> ([u32; 3], [f32; 3]) {
    let mut cell = [0u32; 3];
    let mut frac = [0.0f32; 3];
    for a in 0..3 {
        let p = u[a] * lv.scale;
        // p >= 0, so the truncating cast is the floor.
        let i = (p as u32).min(lv.res - 1);
        cell[a] = i;
        frac[a] = p - i as f32;
    }
    (cell, frac)
}

/// Table indices of the 8 corners `cell + (c & 1, (c >> 1) & 1, c >> 2)`.
#[inline(always)]
fn corner_indices<const DENSE: bool>(lv: &Level, cell: [u32; 3]) -> [usize; 8] {
    let mut idx = [0usize; 8];
    if DENSE {
        let base = cell[0] + cell[1] * lv.stride_y + cell[2] * lv.stride_z;
        for (c, v) in idx.iter_mut().enumerate() {
            let c = c as u32;
            *v = (base + (c & 1) + ((c >> 1) & 1) * lv.stride_y + (c >> 2) * lv.stride_z) as usize;
        }
    } else {
        let hx = [cell[0], cell[0] + 1];
        let hy = [
            cell[1].wrapping_mul(PRIME_Y),
            (cell[1] + 1).wrapping_mul(PRIME_Y),
        ];
        let hz = [
            cell[2].wrapping_mul(PRIME_Z),
            (cell[2] + 1).wrapping_mul(PRIME_Z),
        ];
        for (c, v) in idx.iter_mut().enumerate() {
            *v = ((hx[c & 1] ^ hy[(c >> 1) & 1] ^ hz[c >> 2]) & lv.mask) as usize;
        }
    }
    idx
}

/// `len` zeros in memory that Linux is asked (`madvise(MADV_HUGEPAGE)`, before the first
/// touch) to back with 2 MiB pages where it can: a table lookup is a random access over
/// megabytes, and with 4 KiB pages most of them also miss the TLB. Elsewhere, or when the
/// kernel declines, it is an ordinary zeroed `Vec`.
pub fn huge_page_buffer(len: usize) -> Vec<f32> {
    // `vec![0.0; n]` is a calloc: large ones are fresh, untouched mmap pages.
    let mut v = vec![0.0f32; len];
    advise_huge_pages(&mut v);
    v
}

#[cfg(target_os = "linux")]
fn advise_huge_pages(v: &mut [f32]) {
    const HUGE: usize = 2 << 20;
    const MADV_HUGEPAGE: i32 = 14;
    extern "C" {
        fn madvise(addr: *mut std::ffi::c_void, len: usize, advice: i32) -> i32;
    }
    let start = v.as_mut_ptr() as usize;
    let end = start + std::mem::size_of_val(v);
    let (a, b) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
    if b > a {
        // SAFETY: [a, b) is page-aligned and inside `v`'s allocation; MADV_HUGEPAGE only
        // changes how the kernel backs the pages, never their contents. The result is a hint:
        // failure (e.g. THP disabled) is fine and ignored.
        let _ = unsafe { madvise(a as *mut std::ffi::c_void, b - a, MADV_HUGEPAGE) };
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge_pages(_v: &mut [f32]) {}

/// `count` values `U(-1e-4, 1e-4)`: chunk `c` of 65,536 values is drawn from stream `c` of a
/// `ChaCha8Rng` seeded with `seed`, so the result does not depend on how the work is split
/// over threads.
fn init_params(count: usize, seed: u64) -> Vec<f32> {
    let mut p = huge_page_buffer(count);
    p.par_chunks_mut(1 << 16).enumerate().for_each(|(ci, ch)| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(ci as u64);
        for v in ch.iter_mut() {
            let unit: f64 = rng.gen();
            *v = ((2.0 * unit - 1.0) * INIT_RANGE) as f32;
        }
    });
    p
}

impl Encoding for HashGrid {
    fn input_dim(&self) -> usize {
        3
    }

    fn output_dim(&self) -> usize {
        self.levels.len() * self.config.features_per_level
    }

    fn num_params(&self) -> usize {
        self.params.len()
    }

    fn params(&self) -> &[f32] {
        &self.params
    }

    fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    fn forward(&self, x: &[f32], out: &mut [f32]) -> Result<(), Error> {
        self.forward_on(simd::active(), x, out)
    }

    fn backward(
        &self,
        x: &[f32],
        grad_out: &[f32],
        grad_x: Option<&mut [f32]>,
        grad_params: &mut [f32],
    ) -> Result<(), Error> {
        self.backward_on(simd::active(), x, grad_out, grad_x, grad_params)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_levels_match_instant_ngp() {
        let c = HashGridConfig::default();
        c.validate().unwrap();
        // b = 128^(1/15) = 1.38191...
        assert!((c.growth_factor() - 1.381_912_879).abs() < 1e-8);
        let res: Vec<u32> = (0..16).map(|l| c.resolution(l)).collect();
        // floor(16 * 1.381913^l)
        assert_eq!(&res[..6], &[16, 22, 30, 42, 58, 80]);
        assert_eq!(res[15], 2048);
        let g = HashGrid::new(c, Aabb::new([0.0; 3], [1.0; 3]).unwrap()).unwrap();
        // 58: 59^3 = 205379 <= 2^19 (dense); 80: 81^3 = 531441 > 524288 (hashed)
        assert!(g.level_is_dense(4) && !g.level_is_dense(5));
        assert_eq!(g.level_entries(0), 17 * 17 * 17);
        assert_eq!(g.level_entries(5), 1 << 19);
        let dense: usize = [17u64, 23, 31, 43, 59]
            .iter()
            .map(|s| (s * s * s) as usize)
            .sum();
        assert_eq!(g.num_params(), 2 * (dense + 11 * (1 << 19)));
        assert!(g.params().iter().all(|v| v.abs() <= 1e-4));
        assert!(g.params().iter().any(|v| v.abs() > 0.9e-4));
    }

    #[test]
    fn same_seed_same_tables_other_seed_other_tables() {
        let c = HashGridConfig {
            levels: 2,
            log2_table_size: 10,
            base_resolution: 4,
            finest_resolution: 16,
            ..HashGridConfig::default()
        };
        let b = Aabb::new([0.0; 3], [1.0; 3]).unwrap();
        let a = HashGrid::new(c, b).unwrap();
        assert_eq!(a, HashGrid::new(c, b).unwrap());
        let other = HashGrid::new(HashGridConfig { seed: 1, ..c }, b).unwrap();
        assert_ne!(a.params(), other.params());
    }

    #[test]
    fn bad_configurations_are_errors() {
        let ok = HashGridConfig::default();
        let b = Aabb::new([0.0; 3], [1.0; 3]).unwrap();
        let e = HashGrid::new(HashGridConfig { levels: 0, ..ok }, b).unwrap_err();
        assert_eq!(e.to_string(), "levels must be in 1..=32, got 0");
        let e = HashGrid::new(
            HashGridConfig {
                features_per_level: 3,
                ..ok
            },
            b,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "features_per_level must be one of 1, 2, 4, 8, got 3"
        );
        for c in [
            HashGridConfig {
                log2_table_size: 0,
                ..ok
            },
            HashGridConfig {
                log2_table_size: 25,
                ..ok
            },
            HashGridConfig {
                base_resolution: 0,
                ..ok
            },
            HashGridConfig {
                finest_resolution: 8,
                ..ok
            },
            HashGridConfig {
                levels: 1,
                base_resolution: 4,
                finest_resolution: 8,
                ..ok
            },
        ] {
            assert!(matches!(HashGrid::new(c, b), Err(Error::OutOfRange { .. })));
        }
        let e =
            HashGrid::new(ok, Aabb::new([0.0, 1.0, 0.0], [1.0, 1.0, 1.0]).unwrap()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "aabb must have finite min < max on every axis; axis 1 has min 1, max 1"
        );
        // A non-finite box is refused before it reaches a grid.
        assert!(Aabb::new([0.0, 0.0, f32::NAN], [1.0; 3]).is_err());
    }

    #[test]
    fn bad_arguments_are_errors() {
        let c = HashGridConfig {
            levels: 2,
            log2_table_size: 8,
            base_resolution: 2,
            finest_resolution: 4,
            ..HashGridConfig::default()
        };
        let g = HashGrid::new(c, Aabb::new([0.0; 3], [1.0; 3]).unwrap()).unwrap();
        let np = g.num_params();
        let mut out = vec![0.0; 4];
        assert!(matches!(
            g.forward(&[0.0; 4], &mut out),
            Err(Error::NotWholeRows { .. })
        ));
        assert!(matches!(
            g.forward(&[0.0; 3], &mut out[..3]),
            Err(Error::WrongLength { name: "out", .. })
        ));
        assert!(matches!(
            g.forward(&[0.0, f32::NAN, 0.0], &mut out),
            Err(Error::NonFinite { index: 1, .. })
        ));
        let mut gp = vec![0.0; np];
        assert!(matches!(
            g.backward(&[0.0; 3], &[0.0; 4], None, &mut gp[..np - 1]),
            Err(Error::ParamsLength { .. })
        ));
        assert!(matches!(
            g.backward(&[0.0; 3], &[0.0; 3], None, &mut gp),
            Err(Error::WrongLength {
                name: "grad_out",
                ..
            })
        ));
        assert!(matches!(
            g.backward(&[0.0; 3], &[0.0; 4], Some(&mut [0.0; 2]), &mut gp),
            Err(Error::WrongLength { name: "grad_x", .. })
        ));
        assert!(matches!(
            g.backward(&[f32::INFINITY, 0.0, 0.0], &[0.0; 4], None, &mut gp),
            Err(Error::NonFinite { index: 0, .. })
        ));
        assert_eq!(g.encode(&[]).unwrap(), Vec::<f32>::new());
    }
}
