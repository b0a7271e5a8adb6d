//! Multiresolution hash-grid encoding (Instant-NGP), forward and backward.
//!
//! Layout of the parameters: level after level, each level a table `[entries_l, F]`
//! row-major, so the table of level `l` starts at `HashGrid::level_offset(l)` (in floats).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::{validate, Encoding, Error};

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
/// Rows per block of the parameter backward: for each block the levels run in parallel, each
/// level scattering its block's rows in order.
const BACKWARD_BLOCK: usize = 8192;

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
/// `grad_params` (a sparse scatter): blocks of rows in order, the levels of a block in
/// parallel, each level's rows in order, so the result is bit-for-bit the same for any thread
/// count. `dL/dx` (only when asked for) goes through the trilinear weights:
/// `d out / d u_d = N_l sum_c (c_d ? 1 : -1) prod_(e != d) (...) table[..]`, times
/// `1 / (max_d - min_d)` inside the box (faces included) and 0 outside. The encoding is
/// continuous but only piecewise smooth: on a cell boundary `dL/dx` is the derivative from
/// the upper cell (from inside the box on its faces).
///
/// ```
/// use encoding::{Encoding, HashGrid, HashGridConfig};
///
/// let cfg = HashGridConfig { levels: 4, log2_table_size: 12, base_resolution: 4,
///                            finest_resolution: 32, ..HashGridConfig::default() };
/// let grid = HashGrid::new(cfg, [[-1.0; 3], [1.0; 3]])?;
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
#[derive(Clone, Debug, PartialEq)]
pub struct HashGrid {
    config: HashGridConfig,
    aabb: [[f32; 3]; 2],
    inv_extent: [f32; 3],
    levels: Vec<Level>,
    params: Vec<f32>,
}

impl HashGrid {
    /// A hash grid over the box `aabb = [min, max]`, tables initialised from `config.seed`.
    ///
    /// Errors: an invalid config (see [`HashGridConfig::validate`]), or a box with a
    /// non-finite bound or `min >= max` on some axis.
    pub fn new(config: HashGridConfig, aabb: [[f32; 3]; 2]) -> Result<Self, Error> {
        config.validate()?;
        let mut inv_extent = [0.0f32; 3];
        for a in 0..3 {
            let (lo, hi) = (aabb[0][a], aabb[1][a]);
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

    /// The box `[min, max]` that maps to `[0, 1]^3`.
    pub fn aabb(&self) -> [[f32; 3]; 2] {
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
            let v = (xr[a] - self.aabb[0][a]) * self.inv_extent[a];
            inside[a] = (0.0..=1.0).contains(&v);
            u[a] = v.clamp(0.0, 1.0);
        }
        (u, inside)
    }

    /// Forward over whole rows: `x: [m, 3]`, `out: [m, L F]`; inputs already validated.
    fn forward_rows(&self, x: &[f32], out: &mut [f32]) {
        for (l, lv) in self.levels.iter().enumerate() {
            match self.config.features_per_level {
                1 => self.forward_level::<1>(lv, l, x, out),
                2 => self.forward_level::<2>(lv, l, x, out),
                4 => self.forward_level::<4>(lv, l, x, out),
                _ => self.forward_level::<8>(lv, l, x, out),
            }
        }
    }

    fn forward_level<const F: usize>(&self, lv: &Level, l: usize, x: &[f32], out: &mut [f32]) {
        if lv.dense {
            self.forward_level_impl::<F, true>(lv, l, x, out)
        } else {
            self.forward_level_impl::<F, false>(lv, l, x, out)
        }
    }

    fn forward_level_impl<const F: usize, const DENSE: bool>(
        &self,
        lv: &Level,
        l: usize,
        x: &[f32],
        out: &mut [f32],
    ) {
        let od = self.output_dim();
        let table = level_table::<F>(&self.params, lv);
        for (xr, or) in x.chunks_exact(3).zip(out.chunks_exact_mut(od)) {
            let (u, _) = self.normalise(xr);
            let (cell, frac) = locate(lv, u);
            let idx = corner_indices::<DENSE>(lv, cell);
            let w = corner_weights(frac);
            let mut acc = [0.0f32; F];
            for c in 0..8 {
                let e = &table[idx[c]];
                for k in 0..F {
                    acc[k] += w[c] * e[k];
                }
            }
            or[l * F..(l + 1) * F].copy_from_slice(&acc);
        }
    }

    /// Adds one block's parameter gradients of level `l` into its table gradient `grad`.
    fn backward_level<const F: usize>(
        &self,
        lv: &Level,
        l: usize,
        x: &[f32],
        g: &[f32],
        grad: &mut [f32],
    ) {
        if lv.dense {
            self.backward_level_impl::<F, true>(lv, l, x, g, grad)
        } else {
            self.backward_level_impl::<F, false>(lv, l, x, g, grad)
        }
    }

    fn backward_level_impl<const F: usize, const DENSE: bool>(
        &self,
        lv: &Level,
        l: usize,
        x: &[f32],
        g: &[f32],
        grad: &mut [f32],
    ) {
        let od = self.output_dim();
        let (grad, _) = grad.as_chunks_mut::<F>();
        for (xr, gr) in x.chunks_exact(3).zip(g.chunks_exact(od)) {
            let go: [f32; F] = gr[l * F..(l + 1) * F].try_into().expect("F values");
            if go.iter().all(|&v| v == 0.0) {
                continue;
            }
            let (u, _) = self.normalise(xr);
            let (cell, frac) = locate(lv, u);
            let idx = corner_indices::<DENSE>(lv, cell);
            let w = corner_weights(frac);
            for c in 0..8 {
                let e = &mut grad[idx[c]];
                for k in 0..F {
                    e[k] += w[c] * go[k];
                }
            }
        }
    }

    fn backward_params(&self, x: &[f32], g: &[f32], grad_params: &mut [f32]) {
        let f = self.config.features_per_level;
        let od = self.output_dim();
        // Disjoint per-level slices of the gradient (one small Vec a call, not a point).
        let mut slices: Vec<(usize, &Level, &mut [f32])> = Vec::with_capacity(self.levels.len());
        let mut rest = grad_params;
        for (l, lv) in self.levels.iter().enumerate() {
            let (s, r) = rest.split_at_mut(lv.entries * f);
            slices.push((l, lv, s));
            rest = r;
        }
        let run = |(l, lv, s): &mut (usize, &Level, &mut [f32]), xb: &[f32], gb: &[f32]| match f {
            1 => self.backward_level::<1>(lv, *l, xb, gb, s),
            2 => self.backward_level::<2>(lv, *l, xb, gb, s),
            4 => self.backward_level::<4>(lv, *l, xb, gb, s),
            _ => self.backward_level::<8>(lv, *l, xb, gb, s),
        };
        for (xb, gb) in x
            .chunks(BACKWARD_BLOCK * 3)
            .zip(g.chunks(BACKWARD_BLOCK * od))
        {
            if xb.len() < 3 * 512 {
                slices.iter_mut().for_each(|s| run(s, xb, gb));
            } else {
                slices.par_iter_mut().for_each(|s| run(s, xb, gb));
            }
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

/// Trilinear weights of the 8 corners (same order as [`corner_indices`]).
#[inline(always)]
fn corner_weights(frac: [f32; 3]) -> [f32; 8] {
    let wx = [1.0 - frac[0], frac[0]];
    let wy = [1.0 - frac[1], frac[1]];
    let wz = [1.0 - frac[2], frac[2]];
    let mut w = [0.0f32; 8];
    for (c, v) in w.iter_mut().enumerate() {
        *v = wx[c & 1] * wy[(c >> 1) & 1] * wz[c >> 2];
    }
    w
}

/// `count` values `U(-1e-4, 1e-4)`: chunk `c` of 65,536 values is drawn from stream `c` of a
/// `ChaCha8Rng` seeded with `seed`, so the result does not depend on how the work is split
/// over threads.
fn init_params(count: usize, seed: u64) -> Vec<f32> {
    let mut p = vec![0.0f32; count];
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
        let od = self.output_dim();
        validate::forward_args(x, 3, out, od)?;
        validate::for_row_tasks(x, 3, out, od, ROWS_PER_TASK, |xc, oc| {
            self.forward_rows(xc, oc)
        });
        Ok(())
    }

    fn backward(
        &self,
        x: &[f32],
        grad_out: &[f32],
        grad_x: Option<&mut [f32]>,
        grad_params: &mut [f32],
    ) -> Result<(), Error> {
        let od = self.output_dim();
        let np = self.params.len();
        validate::backward_args(x, 3, grad_out, od, grad_x.as_deref(), grad_params, np)?;
        self.backward_params(x, grad_out, grad_params);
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
        let g = HashGrid::new(c, [[0.0; 3], [1.0; 3]]).unwrap();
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
        let b = [[0.0; 3], [1.0; 3]];
        let a = HashGrid::new(c, b).unwrap();
        assert_eq!(a, HashGrid::new(c, b).unwrap());
        let other = HashGrid::new(HashGridConfig { seed: 1, ..c }, b).unwrap();
        assert_ne!(a.params(), other.params());
    }

    #[test]
    fn bad_configurations_are_errors() {
        let ok = HashGridConfig::default();
        let b = [[0.0; 3], [1.0; 3]];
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
        let e = HashGrid::new(ok, [[0.0, 1.0, 0.0], [1.0, 1.0, 1.0]]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "aabb must have finite min < max on every axis; axis 1 has min 1, max 1"
        );
        assert!(HashGrid::new(ok, [[0.0, 0.0, f32::NAN], [1.0; 3]]).is_err());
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
        let g = HashGrid::new(c, [[0.0; 3], [1.0; 3]]).unwrap();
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
