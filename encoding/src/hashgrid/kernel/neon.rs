//! The NEON family of the hash-grid block kernels (aarch64): 4 points a vector.
//!
//! The same `f32` operations in the same order as the portable loops of [`super`] (products
//! `(w_x w_y) w_z`, `acc = acc + w e` per corner, `vmulq` then `vaddq`, never `vfmaq`), so
//! the results are bit-identical to the scalar path. As on AVX2, the table rows are read
//! with 64-bit loads and the rows of the points [`PREFETCH_AHEAD`] ahead are prefetched
//! (`prfm`), in the forward gather and in the (ordered) backward scatter.
//!
//! [`PREFETCH_AHEAD`]: super::PREFETCH_AHEAD

use std::arch::aarch64::*;
use std::arch::asm;

use super::{Ahead, Coords, Corners, PrefetchPoint, Prefetches, BLOCK};
use crate::hashgrid::{Level, PRIME_Y, PRIME_Z};

/// [`Corners::compute`] on 4 lanes at a time: the same cell, fraction, weights and indices.
///
/// # Safety
/// NEON must be available (it is on every aarch64 CPU this crate builds for).
#[target_feature(enable = "neon")]
pub(super) unsafe fn compute<const DENSE: bool>(k: &mut Corners, lv: &Level, c: &Coords) {
    let scale = vdupq_n_f32(lv.scale);
    let rmax = vdupq_n_u32(lv.res - 1);
    let one = vdupq_n_f32(1.0);
    let sy = vdupq_n_u32(lv.stride_y);
    let sz = vdupq_n_u32(lv.stride_z);
    let mask = vdupq_n_u32(lv.mask);
    let py = vdupq_n_u32(PRIME_Y);
    let pz = vdupq_n_u32(PRIME_Z);
    let ione = vdupq_n_u32(1);
    let mut i = 0;
    while i < BLOCK {
        let mut cell = [vdupq_n_u32(0); 3];
        let mut f = [vdupq_n_f32(0.0); 3];
        for a in 0..3 {
            // SAFETY: i + 4 <= BLOCK, so the 4 lanes are inside `c.u[a]`.
            let u = unsafe { vld1q_f32(c.u[a].as_ptr().add(i)) };
            let p = vmulq_f32(u, scale);
            // p is in [0, 2^20] (u in [0, 1]): the truncation toward zero is the floor.
            let t = vreinterpretq_u32_s32(vcvtq_s32_f32(p));
            let ci = vminq_u32(t, rmax);
            cell[a] = ci;
            f[a] = vsubq_f32(p, vcvtq_f32_u32(ci));
        }
        let (wx0, wx1) = (vsubq_f32(one, f[0]), f[0]);
        let (wy0, wy1) = (vsubq_f32(one, f[1]), f[1]);
        let (wz0, wz1) = (vsubq_f32(one, f[2]), f[2]);
        let wxy = [
            vmulq_f32(wx0, wy0),
            vmulq_f32(wx1, wy0),
            vmulq_f32(wx0, wy1),
            vmulq_f32(wx1, wy1),
        ];
        for j in 0..4 {
            // SAFETY: i + 4 <= BLOCK, inside `k.w[j]` and `k.w[j + 4]`.
            unsafe {
                vst1q_f32(k.w[j].as_mut_ptr().add(i), vmulq_f32(wxy[j], wz0));
                vst1q_f32(k.w[j + 4].as_mut_ptr().add(i), vmulq_f32(wxy[j], wz1));
            }
        }
        let idx: [uint32x4_t; 8] = if DENSE {
            let base = vaddq_u32(
                vaddq_u32(cell[0], vmulq_u32(cell[1], sy)),
                vmulq_u32(cell[2], sz),
            );
            let by = vaddq_u32(base, sy);
            let bz = vaddq_u32(base, sz);
            let bzy = vaddq_u32(bz, sy);
            [
                base,
                vaddq_u32(base, ione),
                by,
                vaddq_u32(by, ione),
                bz,
                vaddq_u32(bz, ione),
                bzy,
                vaddq_u32(bzy, ione),
            ]
        } else {
            let hx = [cell[0], vaddq_u32(cell[0], ione)];
            let hy0 = vmulq_u32(cell[1], py);
            let hy = [hy0, vaddq_u32(hy0, py)];
            let hz0 = vmulq_u32(cell[2], pz);
            let hz = [hz0, vaddq_u32(hz0, pz)];
            std::array::from_fn(|j| {
                vandq_u32(
                    veorq_u32(veorq_u32(hx[j & 1], hy[(j >> 1) & 1]), hz[j >> 2]),
                    mask,
                )
            })
        };
        for (j, v) in idx.iter().enumerate() {
            // SAFETY: i + 4 <= BLOCK, inside `k.idx[j]`.
            unsafe { vst1q_u32(k.idx[j].as_mut_ptr().add(i), *v) };
        }
        i += 4;
    }
    k.bound = lv.entries;
}

/// Prefetches the table rows of point `i`'s corners 0, 2, 4, 6 (their `x + 1` neighbours are
/// mostly in the same line, as on AVX2), for reading (`WRITE = false`) or writing.
#[inline(always)]
fn prefetch_point<const WRITE: bool>(table: *const [f32; 2], k: &Corners, i: usize) {
    for c in [0, 2, 4, 6] {
        let p = table.wrapping_add(k.idx[c][i] as usize);
        // SAFETY: `prfm` is a hint: it never faults, writes no memory and no register, and
        // the address is a table row anyway (indices < k.bound).
        unsafe {
            if WRITE {
                asm!("prfm pstl1keep, [{0}]", in(reg) p, options(nostack, preserves_flags, readonly));
            } else {
                asm!("prfm pldl1keep, [{0}]", in(reg) p, options(nostack, preserves_flags, readonly));
            }
        }
    }
}

/// [`prefetch_point`] for reading (`WRITE = false`) or writing.
pub(super) struct Prefetch<const WRITE: bool>;

impl<const WRITE: bool> PrefetchPoint for Prefetch<WRITE> {
    #[inline(always)]
    fn point(table: *const [f32; 2], k: &Corners, i: usize) {
        prefetch_point::<WRITE>(table, k, i)
    }
}

/// The forward gather for `F = 2` (see [`super::gather`]): 8 points at a time as 4 vectors
/// of 2 points x 2 features, each point's entry one 64-bit load, the weights duplicated to
/// `[w0, w0, w1, w1]`, `acc = acc + w e` per corner (multiply then add).
///
/// # Safety
/// NEON must be available; `table` must hold `k.bound` rows, every index in `k` be
/// `< k.bound`; `out` must hold `m` rows of `od >= col + 2` values.
#[target_feature(enable = "neon")]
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
    let t = table.as_ptr();
    let pf = Prefetches::<Prefetch<false>>::start(t, k, m, &ahead);
    let mut i = 0;
    while i < m {
        pf.ahead_of_8(i);
        let mut acc = [vdupq_n_f32(0.0); 4];
        for c in 0..8 {
            let ix = &k.idx[c];
            // SAFETY: i + 8 <= BLOCK (lanes past m hold the valid indices of cell 0); every
            // index is < k.bound <= table.len(), so each 64-bit load is one table row.
            let (e, w4) = unsafe {
                let r = |j: usize| vld1_f32(t.add(ix[i + j] as usize).cast::<f32>());
                (
                    [
                        vcombine_f32(r(0), r(1)),
                        vcombine_f32(r(2), r(3)),
                        vcombine_f32(r(4), r(5)),
                        vcombine_f32(r(6), r(7)),
                    ],
                    [
                        vld1q_f32(k.w[c].as_ptr().add(i)),
                        vld1q_f32(k.w[c].as_ptr().add(i + 4)),
                    ],
                )
            };
            let w = [
                vzip1q_f32(w4[0], w4[0]),
                vzip2q_f32(w4[0], w4[0]),
                vzip1q_f32(w4[1], w4[1]),
                vzip2q_f32(w4[1], w4[1]),
            ];
            for q in 0..4 {
                acc[q] = vaddq_f32(acc[q], vmulq_f32(w[q], e[q]));
            }
        }
        let mut tmp = [0.0f32; 16];
        for (q, a) in acc.iter().enumerate() {
            // SAFETY: tmp holds 16 f32; 4 q + 4 <= 16.
            unsafe { vst1q_f32(tmp.as_mut_ptr().add(4 * q), *a) };
        }
        let rows = (m - i).min(8);
        for j in 0..rows {
            let o = (i + j) * od + col;
            out[o..o + 2].copy_from_slice(&tmp[2 * j..2 * j + 2]);
        }
        i += 8;
    }
}
