//! The AVX2 + FMA family of the hash-grid block kernels (x86-64): 8 points a vector.
//!
//! Every function here computes the same `f32` operations in the same order as the portable
//! loops of [`super`] (products `(w_x w_y) w_z`, then `acc = acc + w e` per corner, multiply
//! then add, never fused), so the results are bit-identical to the scalar path.
//!
//! On Zen 3 `vpgatherdq` measured slower than plain loads (in-cache tables: 0.93x scalar
//! against 1.25x in the same run) and the lookups of a hashed level miss L1 and L2 anyway,
//! so the table entries are read with 64-bit loads combined into vectors, and the rows of
//! the points [`PREFETCH_AHEAD`] ahead are prefetched (corners 0, 2, 4, 6; tables of at
//! least [`PREFETCH_MIN_ROWS`] rows): the lookups are latency bound, and the prefetches let
//! many more misses overlap than the out-of-order window finds on its own. The backward
//! scatter keeps its order (points in order, corners in order; it is a read-modify-write of
//! table rows that may repeat) and gains from the same prefetches, issued as writes.
//!
//! [`PREFETCH_AHEAD`]: super::PREFETCH_AHEAD
//! [`PREFETCH_MIN_ROWS`]: super::PREFETCH_MIN_ROWS

use std::arch::x86_64::*;

use super::{Ahead, Coords, Corners, PrefetchPoint, Prefetches, BLOCK};
use crate::hashgrid::{Level, PRIME_Y, PRIME_Z};

/// [`Corners::compute`] on 8 lanes at a time: the same cell, fraction, weights and indices.
///
/// # Safety
/// AVX2 and FMA must be available.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn compute<const DENSE: bool>(k: &mut Corners, lv: &Level, c: &Coords) {
    let scale = _mm256_set1_ps(lv.scale);
    let rmax = _mm256_set1_epi32((lv.res - 1) as i32);
    let one = _mm256_set1_ps(1.0);
    let sy = _mm256_set1_epi32(lv.stride_y as i32);
    let sz = _mm256_set1_epi32(lv.stride_z as i32);
    let mask = _mm256_set1_epi32(lv.mask as i32);
    let py = _mm256_set1_epi32(PRIME_Y as i32);
    let pz = _mm256_set1_epi32(PRIME_Z as i32);
    let ione = _mm256_set1_epi32(1);
    let mut i = 0;
    while i < BLOCK {
        let mut cell = [_mm256_setzero_si256(); 3];
        let mut f = [_mm256_setzero_ps(); 3];
        for a in 0..3 {
            // SAFETY: i + 8 <= BLOCK, so the 8 lanes are inside `c.u[a]`.
            let u = unsafe { _mm256_loadu_ps(c.u[a].as_ptr().add(i)) };
            let p = _mm256_mul_ps(u, scale);
            // p is in [0, 2^20] (u in [0, 1]): the truncation is the floor, as the scalar
            // `to_int_unchecked` (and a NaN-free input cannot give the 0x80000000 pattern).
            let t = _mm256_cvttps_epi32(p);
            let ci = _mm256_min_epu32(t, rmax);
            cell[a] = ci;
            f[a] = _mm256_sub_ps(p, _mm256_cvtepi32_ps(ci));
        }
        let (wx0, wx1) = (_mm256_sub_ps(one, f[0]), f[0]);
        let (wy0, wy1) = (_mm256_sub_ps(one, f[1]), f[1]);
        let (wz0, wz1) = (_mm256_sub_ps(one, f[2]), f[2]);
        let wxy = [
            _mm256_mul_ps(wx0, wy0),
            _mm256_mul_ps(wx1, wy0),
            _mm256_mul_ps(wx0, wy1),
            _mm256_mul_ps(wx1, wy1),
        ];
        for j in 0..4 {
            // SAFETY: i + 8 <= BLOCK, inside `k.w[j]` and `k.w[j + 4]`.
            unsafe {
                _mm256_storeu_ps(k.w[j].as_mut_ptr().add(i), _mm256_mul_ps(wxy[j], wz0));
                _mm256_storeu_ps(k.w[j + 4].as_mut_ptr().add(i), _mm256_mul_ps(wxy[j], wz1));
            }
        }
        let idx: [__m256i; 8] = if DENSE {
            let base = _mm256_add_epi32(
                _mm256_add_epi32(cell[0], _mm256_mullo_epi32(cell[1], sy)),
                _mm256_mullo_epi32(cell[2], sz),
            );
            let b1 = _mm256_add_epi32(base, ione);
            let by = _mm256_add_epi32(base, sy);
            let by1 = _mm256_add_epi32(by, ione);
            let bz = _mm256_add_epi32(base, sz);
            let bz1 = _mm256_add_epi32(bz, ione);
            let bzy = _mm256_add_epi32(bz, sy);
            let bzy1 = _mm256_add_epi32(bzy, ione);
            [base, b1, by, by1, bz, bz1, bzy, bzy1]
        } else {
            let hx = [cell[0], _mm256_add_epi32(cell[0], ione)];
            let hy0 = _mm256_mullo_epi32(cell[1], py);
            let hy = [hy0, _mm256_add_epi32(hy0, py)];
            let hz0 = _mm256_mullo_epi32(cell[2], pz);
            let hz = [hz0, _mm256_add_epi32(hz0, pz)];
            std::array::from_fn(|j| {
                _mm256_and_si256(
                    _mm256_xor_si256(_mm256_xor_si256(hx[j & 1], hy[(j >> 1) & 1]), hz[j >> 2]),
                    mask,
                )
            })
        };
        for (j, v) in idx.iter().enumerate() {
            // SAFETY: i + 8 <= BLOCK, inside `k.idx[j]`.
            unsafe { _mm256_storeu_si256(k.idx[j].as_mut_ptr().add(i).cast(), *v) };
        }
        i += 8;
    }
    k.bound = lv.entries;
}

/// Prefetches the table rows of point `i`'s corners 0, 2, 4, 6 (`i < BLOCK`) with the hint
/// `HINT`; `table` is the level's table for `k` (a prefetch never faults, and these addresses
/// are table rows anyway). Corner `c + 1` is the `x + 1` neighbour of corner `c`: its row is
/// the next one (dense) or differs in the low bits of the hash (`x ^ h` and `(x + 1) ^ h`), so
/// it is mostly in the same 64-byte line. Measured on Zen 3, prefetching these 4 rows instead
/// of all 8 is 5-8% faster (fewer instructions, the same misses covered).
#[inline(always)]
fn prefetch_hint<const HINT: i32>(table: *const [f32; 2], k: &Corners, i: usize) {
    for c in [0, 2, 4, 6] {
        // SAFETY: SSE is part of x86-64; a prefetch is a hint that never faults.
        unsafe { _mm_prefetch::<HINT>(table.wrapping_add(k.idx[c][i] as usize).cast()) };
    }
}

/// [`prefetch_hint`] for reading (`WRITE = false`: `prefetcht0`) or writing (`prefetchw`).
pub(super) struct Prefetch<const WRITE: bool>;

impl<const WRITE: bool> PrefetchPoint for Prefetch<WRITE> {
    #[inline(always)]
    fn point(table: *const [f32; 2], k: &Corners, i: usize) {
        if WRITE {
            prefetch_hint::<_MM_HINT_ET0>(table, k, i)
        } else {
            prefetch_hint::<_MM_HINT_T0>(table, k, i)
        }
    }
}

/// The forward gather for `F = 2` (see [`super::gather`]): 8 points at a time, each corner's
/// 8 entries read as `u64`s into two vectors of 4 points x 2 features, the weights
/// duplicated to `[w0, w0, w1, w1, ...]`, `acc = acc + w e` per corner (multiply then add).
///
/// # Safety
/// AVX2 and FMA must be available; `table` must hold `k.bound` rows of 2 features and every
/// index in `k` be `< k.bound` (true after [`Corners::compute`] or [`compute`] of the
/// level); `out` must hold `m` rows of `od >= col + 2` values.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn gather2(
    table: &[[f32; 2]],
    k: &Corners,
    m: usize,
    out: &mut [f32],
    od: usize,
    col: usize,
    ahead: Ahead<'_>,
) {
    debug_assert!(table.len() >= k.bound && out.len() >= m * od && col + 2 <= od);
    let t = table.as_ptr().cast::<u64>();
    let lo = _mm256_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3);
    let hi = _mm256_setr_epi32(4, 4, 5, 5, 6, 6, 7, 7);
    let pf = Prefetches::<Prefetch<false>>::start(table.as_ptr(), k, m, &ahead);
    let mut i = 0;
    while i < m {
        pf.ahead_of_8(i);
        let mut acc0 = _mm256_setzero_ps();
        let mut acc1 = _mm256_setzero_ps();
        for c in 0..8 {
            let ix = &k.idx[c];
            // SAFETY: i + 8 <= BLOCK (lanes past m hold the valid indices of cell 0), and
            // every index is < k.bound <= table.len(), so each u64 read is one table row
            // (8 bytes, read unaligned: the rows are only f32-aligned).
            let (e0, e1, w8) = unsafe {
                let r = |j: usize| t.add(ix[i + j] as usize).read_unaligned() as i64;
                (
                    _mm256_setr_epi64x(r(0), r(1), r(2), r(3)),
                    _mm256_setr_epi64x(r(4), r(5), r(6), r(7)),
                    _mm256_loadu_ps(k.w[c].as_ptr().add(i)),
                )
            };
            let w0 = _mm256_permutevar8x32_ps(w8, lo);
            let w1 = _mm256_permutevar8x32_ps(w8, hi);
            acc0 = _mm256_add_ps(acc0, _mm256_mul_ps(w0, _mm256_castsi256_ps(e0)));
            acc1 = _mm256_add_ps(acc1, _mm256_mul_ps(w1, _mm256_castsi256_ps(e1)));
        }
        if i + 8 <= m {
            // Each point's 2 outputs straight from the vectors: one 64-bit store per row.
            let o = out.as_mut_ptr().wrapping_add(i * od + col);
            let halves = [
                _mm256_castps256_ps128(acc0),
                _mm256_extractf128_ps::<1>(acc0),
                _mm256_castps256_ps128(acc1),
                _mm256_extractf128_ps::<1>(acc1),
            ];
            for (q, h) in halves.iter().enumerate() {
                let h = _mm_castps_pd(*h);
                // SAFETY: rows i + 2q and i + 2q + 1 are < m, and out holds m rows of od >=
                // col + 2 values (caller's contract), so both 8-byte stores are inside out.
                unsafe {
                    _mm_storel_pd(o.add(2 * q * od).cast(), h);
                    _mm_storeh_pd(o.add((2 * q + 1) * od).cast(), h);
                }
            }
        } else {
            let mut tmp = [0.0f32; 16];
            // SAFETY: tmp holds 16 f32.
            unsafe {
                _mm256_storeu_ps(tmp.as_mut_ptr(), acc0);
                _mm256_storeu_ps(tmp.as_mut_ptr().add(8), acc1);
            }
            for j in 0..m - i {
                let o = (i + j) * od + col;
                out[o..o + 2].copy_from_slice(&tmp[2 * j..2 * j + 2]);
            }
        }
        i += 8;
    }
}
