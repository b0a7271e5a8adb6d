//! The NEON micro-kernel (aarch64): an `MR x (4 NV)` tile of C in `MR * NV` q registers
//! (8 x 8 = 16 accumulators of the 32, with the two vectors of B and the broadcasts of A).
//!
//! Per step `p`: `NV` vector loads of B, `MR` broadcast loads of A (`ld1r`), `MR NV` fused
//! multiply-adds (`fmla`, one rounding), every accumulator summed from zero in the order of p;
//! the write-back is the one of [`super::Tile`] (ReLU by compare and select, so NaN and -0 give
//! +0 as on the other paths): bit-identical to every other path.

use super::Tile;
use std::arch::aarch64::*;

/// Loads the columns `4 v ..` of a row of B or C that lie inside the tile (`cols` of them),
/// zero-filling the rest.
///
/// # Safety
/// `p` must be valid for `min(4, cols - 4 v)` reads.
#[inline(always)]
unsafe fn load_part(p: *const f32, left: usize) -> float32x4_t {
    let mut tmp = [0.0f32; 4];
    for (l, x) in tmp.iter_mut().enumerate().take(left.min(4)) {
        // SAFETY: lane l < left lies inside the row.
        *x = unsafe { *p.add(l) };
    }
    // SAFETY: `tmp` holds 4 values.
    unsafe { vld1q_f32(tmp.as_ptr()) }
}

/// One tile: `C = epi(alpha A B + beta C)` as [`Tile`] describes it.
///
/// # Safety
/// NEON must be available; the tile's pointers must be valid as [`Tile`] documents,
/// `1 <= rows <= MR`, `1 <= cols <= 4 NV`.
#[target_feature(enable = "neon")]
pub(super) unsafe fn kernel<const MR: usize, const NV: usize>(t: &Tile<'_>) {
    let (kc, rows, cols) = (t.kc, t.rows, t.cols);
    debug_assert!((1..=MR).contains(&rows) && (1..=4 * NV).contains(&cols));
    let a_rs = if t.packed_a { 1 } else { t.a_rs };
    let a_ps = if t.packed_a { MR } else { t.a_ps };
    let ap: [*const f32; MR] = std::array::from_fn(|r| t.a.wrapping_add(r.min(rows - 1) * a_rs));
    let mut acc = [[vdupq_n_f32(0.0); NV]; MR];
    let (mut off, mut pb) = (0, t.b);
    // SAFETY (whole block): the caller guarantees kc steps of A (rows < rows; later rows
    // repeat the last one) and of B (4 NV values per step when `b_full`, else `cols`).
    unsafe {
        for _ in 0..kc {
            let bv: [float32x4_t; NV] = if t.b_full {
                std::array::from_fn(|v| vld1q_f32(pb.add(4 * v)))
            } else {
                std::array::from_fn(|v| {
                    let left = cols.saturating_sub(4 * v);
                    if left == 0 {
                        vdupq_n_f32(0.0)
                    } else {
                        load_part(pb.add(4 * v), left)
                    }
                })
            };
            for (r, row) in acc.iter_mut().enumerate() {
                let av = vld1q_dup_f32(ap[r].add(off));
                for (x, b) in row.iter_mut().zip(&bv) {
                    *x = vfmaq_f32(*x, av, *b);
                }
            }
            off += a_ps;
            pb = pb.wrapping_add(t.b_ps);
        }
    }
    let epi = t.epi;
    if t.c_cs != 1 {
        for (r, row) in acc.iter().enumerate().take(rows) {
            for (v, x) in row.iter().enumerate() {
                let mut lanes = [0.0f32; 4];
                // SAFETY: `lanes` holds 4 values; row r < rows of the tile lies within C.
                unsafe {
                    vst1q_f32(lanes.as_mut_ptr(), *x);
                    super::write_back_elements(t, r, 4 * v, &lanes);
                }
            }
        }
        return;
    }
    let valpha = vdupq_n_f32(t.alpha);
    let vbeta = vdupq_n_f32(t.beta);
    let zero = vdupq_n_f32(0.0);
    let vbias: [float32x4_t; NV] = std::array::from_fn(|v| match epi.bias {
        // SAFETY: only the bias's `cols` values are read.
        Some(b) if 4 * v < cols => unsafe { load_part(b.as_ptr().add(4 * v), cols - 4 * v) },
        _ => zero,
    });
    for (r, row) in acc.iter().enumerate().take(rows) {
        let crow = t.c.wrapping_add(r * t.c_rs);
        for (v, x) in row.iter().enumerate() {
            if 4 * v >= cols {
                break;
            }
            let left = cols - 4 * v;
            let p = crow.wrapping_add(4 * v);
            let mut y = if t.alpha == 1.0 {
                *x
            } else {
                vmulq_f32(valpha, *x)
            };
            if t.beta != 0.0 {
                // SAFETY: the lanes read lie inside the tile.
                let old = unsafe {
                    if left >= 4 {
                        vld1q_f32(p)
                    } else {
                        load_part(p, left)
                    }
                };
                y = vfmaq_f32(y, vbeta, old);
            }
            if epi.bias.is_some() {
                y = vaddq_f32(y, vbias[v]);
            }
            if epi.relu {
                y = vbslq_f32(vcgtq_f32(y, zero), y, zero);
            }
            if left >= 4 {
                // SAFETY: the 4 lanes lie inside the tile.
                unsafe { vst1q_f32(p, y) };
            } else {
                let mut lanes = [0.0f32; 4];
                // SAFETY: `lanes` holds 4 values; lanes l < left lie inside the tile.
                unsafe {
                    vst1q_f32(lanes.as_mut_ptr(), y);
                    for (l, &s) in lanes.iter().enumerate().take(left) {
                        *p.add(l) = s;
                    }
                }
            }
        }
    }
}
