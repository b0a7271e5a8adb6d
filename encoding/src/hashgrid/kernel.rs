//! Block kernels of the hash grid: blocks of [`BLOCK`] points x all levels.
//!
//! A block's points are normalised once into structure-of-arrays coordinates ([`Coords`]);
//! then, level by level, a branch-free loop over the whole block computes the 8 corner
//! indices and trilinear weights of every point ([`Corners`], a loop the compiler vectorises),
//! and a second loop gathers (forward) or scatters (backward) the table entries. The products
//! and sums are the same `f32` operations in the same order as the per-point definition
//! (`w = (wx wy) wz`, `acc = ((0 + w_0 e_0) + w_1 e_1) + ...`, multiply then add, never
//! fused), so both paths below give bit-identical results.
//!
//! Each [`simd::Path`] has its family, chosen at run time through an [`Isa`] (a path this CPU
//! was checked to run):
//!
//! | path | corners | forward gather (`F = 2`) | backward scatter (`F = 2`) |
//! | --- | --- | --- | --- |
//! | scalar | [`Corners::compute`] (the compiler vectorises it for the build's CPU) | [`gather_scalar`] | [`scatter`] |
//! | AVX-512 | as scalar | `vpgatherdq` of 8 entries as `u64`s | as scalar |
//! | AVX2 + FMA | 8 lanes of intrinsics | 64-bit loads into vectors, prefetched ahead | as scalar, prefetched ahead |
//! | NEON | 4 lanes of intrinsics | 64-bit loads into vectors, prefetched ahead | as scalar, prefetched ahead |
//!
//! Other `F` use the scalar gather and scatter on every path (after that path's corners). All
//! families give bit-identical results: same operations, same order, no fused multiply-add.

use simd::Path;

use super::{Level, PRIME_Y, PRIME_Z};

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "aarch64")]
mod neon;

/// Tables of fewer rows than this (256 KiB at `F = 2`, half of Zen 3's L2) are not
/// prefetched: they stay in the caches, and for them the prefetches only cost instructions
/// (measured on Zen 3 with 2^10-row tables: the prefetching scatter ran at 0.91x scalar).
pub(super) const PREFETCH_MIN_ROWS: usize = 1 << 15;

/// How many points ahead of the one being processed the vector families (AVX2, NEON) prefetch
/// its corners' table rows. Measured on Zen 3 (AVX2, fast-preset grids, one thread): with the
/// first version (all 8 corners, no prefetch into the next level) 16 and 24 were best and 4
/// left misses exposed; with the present one (corners 0, 2, 4, 6, the next level's head
/// included) 8, 16, 24 and 32 are within 1% of each other, in the same run. NEON takes the
/// same (not measured on an ARM machine).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
const PREFETCH_AHEAD: usize = 16;

/// The level a block kernel goes on to next, for prefetching only: its table (or gradient
/// table) `[entries, F]` as a pointer that is never read through, and its corners. `head`
/// says whether the current level's first rows were prefetched by the previous call.
#[derive(Clone, Copy)]
pub(super) struct Ahead<'a> {
    pub(super) next: Option<(*const f32, &'a Corners)>,
    pub(super) head: bool,
}

impl Ahead<'_> {
    /// Nothing to prefetch beyond the current level, whose head is not prefetched yet.
    #[cfg(test)]
    pub(super) const NONE: Ahead<'static> = Ahead {
        next: None,
        head: false,
    };
}

/// How a vector family prefetches the table rows of point `i`'s corners (`table` the level's
/// table for `k`): for reading (the gather) or for writing (the scatter), with the family's
/// instruction. Only a prefetch, which never faults.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
trait PrefetchPoint {
    fn point(table: *const [f32; 2], k: &Corners, i: usize);
}

/// The table rows one call of a vector gather or scatter (`F = 2`) prefetches with `P`, as one
/// stream of points: the `m` points of this level (when its table has at least
/// [`PREFETCH_MIN_ROWS`] rows), then those of the next level (likewise).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[derive(Clone, Copy)]
struct Prefetches<'a, P> {
    table: *const [f32; 2],
    k: &'a Corners,
    m: usize,
    here: bool,
    next: Option<(*const f32, &'a Corners)>,
    /// Whether the stream prefetches anything at all.
    any: bool,
    prefetch: std::marker::PhantomData<P>,
}

#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
impl<'a, P: PrefetchPoint> Prefetches<'a, P> {
    /// The stream of a call on the level of `k` (its table at `table`, `m` points), whose head
    /// (the first [`PREFETCH_AHEAD`] points) is prefetched here unless the previous call did
    /// (`ahead.head`).
    #[inline(always)]
    fn start(table: *const [f32; 2], k: &'a Corners, m: usize, ahead: &Ahead<'a>) -> Self {
        let here = k.bound >= PREFETCH_MIN_ROWS;
        let next = ahead.next.filter(|(_, nk)| nk.bound >= PREFETCH_MIN_ROWS);
        if here && !ahead.head {
            for p in 0..PREFETCH_AHEAD.min(m) {
                P::point(table, k, p);
            }
        }
        Prefetches {
            table,
            k,
            m,
            here,
            next,
            any: here || next.is_some(),
            prefetch: std::marker::PhantomData,
        }
    }

    /// Prefetches the point [`PREFETCH_AHEAD`] ahead of point `i` of the stream, if the stream
    /// prefetches anything.
    #[inline(always)]
    fn ahead_of(&self, i: usize) {
        if self.any {
            self.at(i + PREFETCH_AHEAD);
        }
    }

    /// Prefetches the points [`PREFETCH_AHEAD`] ahead of the 8 points from `i` (a gather's
    /// step), if the stream prefetches anything.
    #[inline(always)]
    fn ahead_of_8(&self, i: usize) {
        if self.any {
            for p in i + PREFETCH_AHEAD..i + 8 + PREFETCH_AHEAD {
                self.at(p);
            }
        }
    }

    /// Prefetches point `p` of the stream: point `p` of this level when `p < m`, else point
    /// `p - m` of the next level.
    #[inline(always)]
    fn at(&self, p: usize) {
        let m = self.m;
        if p < m {
            if self.here {
                P::point(self.table, self.k, p);
            }
        } else if let Some((nt, nk)) = self.next {
            if p - m < m {
                P::point(nt.cast(), nk, p - m);
            }
        }
    }
}

/// The parameter scatter of the vector families for `F = 2`: [`scatter`]'s adds in its order
/// (points in order, corners in order, `row += w g` multiply then add, points whose two output
/// gradients are zero skipped), with the rows of the point [`PREFETCH_AHEAD`] ahead prefetched
/// by `P` (the family's prefetch for writing; see [`Prefetches`]). The loop itself needs no
/// vector instructions: the families differ only in their prefetch.
///
/// # Safety
/// Every index in `k` must be `< k.bound <= grad.len()`; `g` must hold `m` rows of
/// `od >= col + 2` values.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
unsafe fn scatter2<P: PrefetchPoint>(
    grad: &mut [[f32; 2]],
    k: &Corners,
    m: usize,
    g: &[f32],
    od: usize,
    col: usize,
    ahead: Ahead<'_>,
) {
    debug_assert!(grad.len() >= k.bound && g.len() >= m * od && col + 2 <= od);
    let t = grad.as_mut_ptr();
    let pf = Prefetches::<P>::start(t.cast_const(), k, m, &ahead);
    for i in 0..m {
        pf.ahead_of(i);
        let (g0, g1) = (g[i * od + col], g[i * od + col + 1]);
        if g0 == 0.0 && g1 == 0.0 {
            continue;
        }
        for c in 0..8 {
            let w = k.w[c][i];
            // SAFETY: the index is < k.bound <= grad.len() (caller's contract); no other
            // reference to the row is live.
            let e = unsafe { &mut *t.add(k.idx[c][i] as usize) };
            e[0] += w * g0;
            e[1] += w * g1;
        }
    }
}

/// `$e` on the vector family of the Isa `$isa` when `F == 2`, with `$fam` naming that family's
/// module (`avx2`: AVX2 + FMA, `neon`: NEON), else `$other`. The Isa says this CPU has the
/// family's instructions; the caller has checked the bounds that `$e` relies on.
macro_rules! on_vector_family {
    ($isa:expr, $fam:ident => $e:expr, else $other:expr) => {
        match $isa.0 {
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 if F == 2 => {
                use avx2 as $fam;
                // SAFETY: the Isa says AVX2 and FMA are there; bounds checked by the caller.
                unsafe { $e }
            }
            #[cfg(target_arch = "aarch64")]
            Path::Neon if F == 2 => {
                use neon as $fam;
                // SAFETY: the Isa says NEON is there; bounds checked by the caller.
                unsafe { $e }
            }
            _ => $other,
        }
    };
}

/// A kernel path this CPU was checked to run: the only way to reach the intrinsics below.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Isa(Path);

impl Isa {
    /// `Some` when this CPU supports `path`.
    pub(super) fn new(path: Path) -> Option<Isa> {
        path.is_supported().then_some(Isa(path))
    }
}

/// Points per block: the block's corner indices and weights (`2 * 8 * BLOCK * 4` bytes) and
/// its output rows stay in L1.
pub(super) const BLOCK: usize = 64;

/// Normalised coordinates `u: [3][BLOCK]` of up to [`BLOCK`] points; unused lanes are 0.
pub(super) struct Coords {
    pub(super) u: [[f32; BLOCK]; 3],
}

impl Coords {
    pub(super) fn new() -> Self {
        Coords {
            u: [[0.0; BLOCK]; 3],
        }
    }

    /// `u = clamp((x - min) * inv_extent, 0, 1)` for the rows of `x: [m, 3]`, `m <= BLOCK`
    /// (the same formula as [`HashGrid::normalise`](super::HashGrid)); lanes `m..` become 0.
    #[inline(always)]
    pub(super) fn load(&mut self, x: &[f32], lo: &[f32; 3], inv: &[f32; 3]) {
        let m = x.len() / 3;
        debug_assert!(m <= BLOCK);
        for (i, xr) in x.chunks_exact(3).enumerate() {
            for a in 0..3 {
                self.u[a][i] = ((xr[a] - lo[a]) * inv[a]).clamp(0.0, 1.0);
            }
        }
        for a in 0..3 {
            self.u[a][m..].fill(0.0);
        }
    }
}

/// One level's corner table indices `idx: [8][BLOCK]` and trilinear weights `w: [8][BLOCK]`
/// for a block, corner `c` being `cell + (c & 1, (c >> 1) & 1, c >> 2)`.
pub(super) struct Corners {
    pub(super) idx: [[u32; BLOCK]; 8],
    pub(super) w: [[f32; BLOCK]; 8],
    /// Every index is below this: the entries of the level last computed (0 before).
    pub(super) bound: usize,
}

impl Corners {
    pub(super) fn new() -> Self {
        Corners {
            idx: [[0; BLOCK]; 8],
            w: [[0.0; BLOCK]; 8],
            bound: 0,
        }
    }

    /// The corners of level `lv` for a block on path `isa` (the same values on every path).
    #[inline]
    pub(super) fn compute_on(&mut self, isa: Isa, lv: &Level, c: &Coords) {
        match (isa.0, lv.dense) {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the Isa says this CPU has AVX2 and FMA.
            (Path::Avx2, true) => unsafe { avx2::compute::<true>(self, lv, c) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            (Path::Avx2, false) => unsafe { avx2::compute::<false>(self, lv, c) },
            #[cfg(target_arch = "aarch64")]
            // SAFETY: the Isa says this CPU has NEON.
            (Path::Neon, true) => unsafe { neon::compute::<true>(self, lv, c) },
            #[cfg(target_arch = "aarch64")]
            // SAFETY: as above.
            (Path::Neon, false) => unsafe { neon::compute::<false>(self, lv, c) },
            (_, true) => self.compute::<true>(lv, c),
            (_, false) => self.compute::<false>(lv, c),
        }
    }

    /// Fills all [`BLOCK`] lanes for level `lv` from `c` (unused lanes get valid indices, the
    /// corners of cell 0). Cell `i = min(floor(u N), N - 1)`, fraction `f = u N - i`, weights
    /// `(w_x w_y) w_z` with `w_d = c_d ? f_d : 1 - f_d`; indices dense
    /// `x + (N+1) y + (N+1)^2 z` or hashed `(x ^ y PRIME_Y ^ z PRIME_Z) & (T - 1)` (u32).
    #[inline(always)]
    pub(super) fn compute<const DENSE: bool>(&mut self, lv: &Level, c: &Coords) {
        let scale = lv.scale;
        let rmax = lv.res - 1;
        let (sy, sz, mask) = (lv.stride_y, lv.stride_z, lv.mask);
        for i in 0..BLOCK {
            let mut cell = [0u32; 3];
            let mut f = [0.0f32; 3];
            for a in 0..3 {
                let p = c.u[a][i] * scale;
                // SAFETY: u is in [0, 1] and scale <= MAX_RESOLUTION = 2^20, so p is finite
                // and in [0, 2^20]: it fits an i32, and the truncation is the floor.
                let t = unsafe { p.to_int_unchecked::<i32>() } as u32;
                let ci = t.min(rmax);
                cell[a] = ci;
                f[a] = p - ci as f32;
            }
            let (wx0, wx1) = (1.0 - f[0], f[0]);
            let (wy0, wy1) = (1.0 - f[1], f[1]);
            let (wz0, wz1) = (1.0 - f[2], f[2]);
            let wxy = [wx0 * wy0, wx1 * wy0, wx0 * wy1, wx1 * wy1];
            for j in 0..4 {
                self.w[j][i] = wxy[j] * wz0;
                self.w[j + 4][i] = wxy[j] * wz1;
            }
            if DENSE {
                let base = cell[0] + cell[1] * sy + cell[2] * sz;
                let off = [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1];
                for j in 0..8 {
                    self.idx[j][i] = base + off[j];
                }
            } else {
                let hx = [cell[0], cell[0] + 1];
                let hy0 = cell[1].wrapping_mul(PRIME_Y);
                let hy = [hy0, hy0.wrapping_add(PRIME_Y)];
                let hz0 = cell[2].wrapping_mul(PRIME_Z);
                let hz = [hz0, hz0.wrapping_add(PRIME_Z)];
                for j in 0..8 {
                    self.idx[j][i] = (hx[j & 1] ^ hy[(j >> 1) & 1] ^ hz[j >> 2]) & mask;
                }
            }
        }
        self.bound = lv.entries;
    }
}

/// Forward of one level for the first `m` points of a block on path `isa`:
/// `out[i od + col + k] = sum_c w[c][i] table[idx[c][i]][k]`, `out: [m, od]`,
/// `table: [entries, F]`, `k` the corners of this level.
///
/// # Panics
/// If `k` was computed for a level with more entries than `table` has, or `out` is short.
#[inline]
pub(super) fn gather<const F: usize>(
    isa: Isa,
    table: &[[f32; F]],
    k: &Corners,
    m: usize,
    out: &mut [f32],
    od: usize,
    col: usize,
    ahead: Ahead<'_>,
) {
    // The vector paths read without bounds checks: these make every read a table row.
    assert!(k.bound <= table.len() && m <= BLOCK && out.len() >= m * od && col + F <= od);
    match isa.0 {
        #[cfg(target_arch = "x86_64")]
        Path::Avx512 if F == 2 => {
            // SAFETY: the Isa says AVX-512F is there; every index is < k.bound <=
            // table.len() (Corners::compute), which is what gather2_avx512 reads.
            unsafe { gather2_avx512(table.as_ptr().cast(), k, m, out, od, col) };
            let _ = ahead;
        }
        _ => on_vector_family!(
            isa,
            fam => fam::gather2(as_pairs(table), k, m, out, od, col, ahead),
            else {
                let _ = ahead;
                gather_scalar::<F>(table, k, m, out, od, col)
            }
        ),
    }
}

/// A table of `F = 2` rows as `[[f32; 2]]` (the caller has checked `F == 2`).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn as_pairs<const F: usize>(t: &[[f32; F]]) -> &[[f32; 2]] {
    t.as_flattened().as_chunks::<2>().0
}

/// [`as_pairs`] for a gradient table.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn as_pairs_mut<const F: usize>(t: &mut [[f32; F]]) -> &mut [[f32; 2]] {
    t.as_flattened_mut().as_chunks_mut::<2>().0
}

/// The portable forward gather (see [`gather`]).
#[inline(always)]
pub(super) fn gather_scalar<const F: usize>(
    table: &[[f32; F]],
    k: &Corners,
    m: usize,
    out: &mut [f32],
    od: usize,
    col: usize,
) {
    for (i, or) in out.chunks_exact_mut(od).take(m).enumerate() {
        let mut acc = [0.0f32; F];
        for c in 0..8 {
            let e = &table[k.idx[c][i] as usize];
            let w = k.w[c][i];
            for j in 0..F {
                acc[j] += w * e[j];
            }
        }
        or[col..col + F].copy_from_slice(&acc);
    }
}

/// The AVX-512 forward gather for `F = 2`: 8 points at a time, each corner one
/// `vpgatherdq` of 8 entries (`[f0, f1]` as one `u64`), weights duplicated to
/// `[w0, w0, w1, w1, ...]`, multiply then add (as the scalar loop); the 8 results are stored
/// as `u64`s into the output rows.
///
/// # Safety
/// AVX-512F must be available; `table` must point to the level's `[entries, 2]` table and
/// every index in `k` must be `< entries` (true for [`Corners::compute`] of that level).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn gather2_avx512(
    table: *const i64,
    k: &Corners,
    m: usize,
    out: &mut [f32],
    od: usize,
    col: usize,
) {
    use std::arch::x86_64::*;
    debug_assert!(out.len() >= m * od);
    let dup = _mm512_set_epi32(7, 7, 6, 6, 5, 5, 4, 4, 3, 3, 2, 2, 1, 1, 0, 0);
    let mut i = 0;
    while i < m {
        let mut acc = _mm512_setzero_ps();
        for c in 0..8 {
            // SAFETY: i + 8 <= BLOCK (m <= BLOCK, BLOCK a multiple of 8); the gathered
            // indices are in the table (caller's contract).
            let e = unsafe {
                let vi = _mm256_loadu_si256(k.idx[c].as_ptr().add(i).cast());
                _mm512_castsi512_ps(_mm512_i32gather_epi64::<8>(vi, table))
            };
            // SAFETY: i + 8 <= BLOCK: the 8 weights are inside `k.w[c]`.
            let w8 = unsafe { _mm256_loadu_ps(k.w[c].as_ptr().add(i)) };
            let wd = _mm512_permutexvar_ps(dup, _mm512_castps256_ps512(w8));
            acc = _mm512_add_ps(acc, _mm512_mul_ps(wd, e));
        }
        let mut tmp = [0u64; 8];
        // SAFETY: tmp holds 8 u64 = 64 bytes.
        unsafe { _mm512_storeu_si512(tmp.as_mut_ptr().cast(), _mm512_castps_si512(acc)) };
        let rows = (m - i).min(8);
        for (j, &v) in tmp.iter().enumerate().take(rows) {
            let o = (i + j) * od + col;
            let pair = [f32::from_bits(v as u32), f32::from_bits((v >> 32) as u32)];
            out[o..o + 2].copy_from_slice(&pair);
        }
        i += 8;
    }
}

/// Backward of one level for the first `m` points of a block on path `isa` (every path the
/// same adds in the same order, see [`scatter`]).
///
/// # Panics
/// If `k` was computed for a level with more entries than `grad` has, or `g` is short.
#[inline]
pub(super) fn scatter_on<const F: usize>(
    isa: Isa,
    grad: &mut [[f32; F]],
    k: &Corners,
    m: usize,
    g: &[f32],
    od: usize,
    col: usize,
    ahead: Ahead<'_>,
) {
    assert!(k.bound <= grad.len() && m <= BLOCK && g.len() >= m * od && col + F <= od);
    on_vector_family!(
        isa,
        fam => scatter2::<fam::Prefetch<true>>(as_pairs_mut(grad), k, m, g, od, col, ahead),
        else {
            let _ = ahead;
            scatter::<F>(grad, k, m, g, od, col)
        }
    )
}

/// Backward of one level for the first `m` points of a block: `grad[idx[c][i]][k] +=
/// w[c][i] g[i od + col + k]`, points in order, corners in order; a point whose `F` output
/// gradients are all zero is skipped. `g: [m, od]`, `grad: [entries, F]`.
#[inline(always)]
pub(super) fn scatter<const F: usize>(
    grad: &mut [[f32; F]],
    k: &Corners,
    m: usize,
    g: &[f32],
    od: usize,
    col: usize,
) {
    for (i, gr) in g.chunks_exact(od).take(m).enumerate() {
        let go: [f32; F] = gr[col..col + F].try_into().expect("F values");
        if go.iter().all(|&v| v == 0.0) {
            continue;
        }
        for c in 0..8 {
            let w = k.w[c][i];
            let e = &mut grad[k.idx[c][i] as usize];
            for j in 0..F {
                e[j] += w * go[j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Encoding, HashGrid, HashGridConfig};
    use camera::Aabb;

    /// A grid of two levels, the first dense, the second hashed, over the unit box.
    fn two_level_grid() -> HashGrid {
        let cfg = HashGridConfig {
            levels: 2,
            log2_table_size: 10,
            features_per_level: 2,
            base_resolution: 5,
            finest_resolution: 60,
            seed: 4,
        };
        HashGrid::new(cfg, Aabb::new([0.0; 3], [1.0; 3]).unwrap()).unwrap()
    }

    /// Every supported path's corners, gather and scatter give the same bits as the scalar
    /// ones, on a dense and a hashed level, for a full and a partial block (points on cell
    /// boundaries and on the box faces included).
    #[test]
    fn every_path_agrees_with_scalar_bit_for_bit() {
        for p in simd::unsupported() {
            println!("kernel paths: {p} not testable on this CPU");
        }
        let mut g = two_level_grid();
        for (i, p) in g.params_mut().iter_mut().enumerate() {
            *p = ((i * 7919 + 13) % 2001) as f32 / 1000.0 - 1.0;
        }
        assert!(g.levels[0].dense && !g.levels[1].dense);
        // Multiples of 1/5 and 1/60 lie on cell boundaries of both levels; 0 and 1 are faces.
        let x: Vec<f32> = (0..3 * BLOCK)
            .map(|i| match i % 5 {
                0 => ((i * 37 + 11) % 61) as f32 / 60.0,
                1 => ((i * 13) % 6) as f32 / 5.0,
                _ => ((i * 37 + 11) % 101) as f32 / 100.0,
            })
            .collect();
        let od = g.output_dim();
        let scalar = Isa::new(Path::Scalar).unwrap();
        for path in simd::supported() {
            let isa = Isa::new(path).unwrap();
            for m in [BLOCK, 13] {
                let mut coords = Coords::new();
                coords.load(&x[..3 * m], &g.aabb.min(), &g.inv_extent);
                let (mut k, mut ks) = (Corners::new(), Corners::new());
                for (l, lv) in g.levels.iter().enumerate() {
                    k.compute_on(isa, lv, &coords);
                    ks.compute_on(scalar, lv, &coords);
                    assert_eq!(k.idx, ks.idx, "{path} level {l} indices");
                    assert_eq!(k.bound, lv.entries);
                    for c in 0..8 {
                        for i in 0..BLOCK {
                            assert_eq!(k.w[c][i].to_bits(), ks.w[c][i].to_bits(), "{path}");
                        }
                    }
                    let table = super::super::level_table::<2>(&g.params, lv);
                    let (mut a, mut b) = (vec![0.0f32; m * od], vec![1.0f32; m * od]);
                    gather::<2>(isa, table, &k, m, &mut a, od, 2 * l, Ahead::NONE);
                    gather_scalar::<2>(table, &ks, m, &mut b, od, 2 * l);
                    for i in 0..m {
                        for j in 0..2 {
                            let o = i * od + 2 * l + j;
                            assert_eq!(
                                a[o].to_bits(),
                                b[o].to_bits(),
                                "{path} m {m} level {l} row {i}"
                            );
                        }
                    }
                    // Scatter into tables that already hold values (adds, not stores), with
                    // some zero output gradients (skipped rows).
                    let go: Vec<f32> = (0..m * od)
                        .map(|i| {
                            if i % 7 == 3 {
                                0.0
                            } else {
                                (i % 13) as f32 * 0.37 - 2.0
                            }
                        })
                        .collect();
                    let mut ga = table.to_vec();
                    let mut gb = table.to_vec();
                    scatter_on::<2>(isa, &mut ga, &k, m, &go, od, 2 * l, Ahead::NONE);
                    scatter::<2>(&mut gb, &ks, m, &go, od, 2 * l);
                    let bits = |v: &[[f32; 2]]| {
                        v.iter().flatten().map(|f| f.to_bits()).collect::<Vec<_>>()
                    };
                    assert_eq!(bits(&ga), bits(&gb), "{path} m {m} level {l} scatter");
                    assert_ne!(bits(&ga), bits(table), "the scatter added nothing");
                }
            }
        }
    }

    /// A gather with corners of a bigger level than the table is refused, not read out of
    /// bounds.
    #[test]
    #[should_panic(expected = "k.bound <= table.len()")]
    fn corners_of_a_bigger_level_are_refused() {
        let g = two_level_grid();
        let mut coords = Coords::new();
        coords.load(&[1.0; 3], &g.aabb.min(), &g.inv_extent);
        let mut k = Corners::new();
        k.compute_on(Isa::new(simd::best()).unwrap(), &g.levels[1], &coords);
        let small = super::super::level_table::<2>(&g.params, &g.levels[0]);
        let mut out = vec![0.0; g.output_dim()];
        gather::<2>(
            Isa::new(simd::best()).unwrap(),
            small,
            &k,
            1,
            &mut out,
            4,
            0,
            Ahead::NONE,
        );
    }
}
