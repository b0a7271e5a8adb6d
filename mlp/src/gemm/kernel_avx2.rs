//! The AVX2 + FMA micro-kernel: an `MR x (8 NV)` tile of C held in `MR * NV` ymm accumulators
//! (6 x 16 = 12 accumulators for wide products, 12 x 8 for products at most 8 wide; with the
//! two or one vectors of B and one broadcast that is 15 or 14 of the 16 ymm registers).
//!
//! Per step `p` of the inner dimension: `NV` vector loads of B, `MR` broadcasts of A, `MR NV`
//! FMAs, every accumulator summed from zero in the order of p (the order every path uses). The
//! write-back is the one of [`super::Tile`]: `alpha`, `beta` (fused), bias, ReLU, with masked
//! loads and stores at the right edge.

use super::Tile;
use std::arch::x86_64::*;

/// Lanes `j < cols - 8 v` set (the columns of vector `v` that lie inside the tile).
#[target_feature(enable = "avx2")]
fn lane_mask(cols: usize, v: usize) -> __m256i {
    let left = cols.saturating_sub(8 * v).min(8) as i32;
    _mm256_cmpgt_epi32(
        _mm256_set1_epi32(left),
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
    )
}

/// One tile: `C = epi(alpha A B + beta C)` as [`Tile`] describes it.
///
/// # Safety
/// AVX2 and FMA must be available; the tile's pointers must be valid as [`Tile`] documents,
/// `1 <= rows <= MR`, `1 <= cols <= 8 NV`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn kernel<const MR: usize, const NV: usize>(t: &Tile<'_>) {
    let (kc, rows, cols) = (t.kc, t.rows, t.cols);
    debug_assert!((1..=MR).contains(&rows) && (1..=8 * NV).contains(&cols));
    let masks: [__m256i; NV] = std::array::from_fn(|v| lane_mask(cols, v));
    let mut acc = [[_mm256_setzero_ps(); NV]; MR];
    // SAFETY (whole block): the caller guarantees kc steps of A and B behind the pointers:
    // packed A holds MR values per step (padding included); unpacked A is read only on rows
    // < rows (later rows repeat the last one, computed but never stored); B is read 8 NV wide
    // only when `b_full`, else through the column masks (masked lanes do not fault).
    unsafe {
        if t.packed_a && t.b_full {
            let (mut pa, mut pb) = (t.a, t.b);
            for _ in 0..kc {
                let bv: [__m256; NV] = std::array::from_fn(|v| _mm256_loadu_ps(pb.add(8 * v)));
                for (r, row) in acc.iter_mut().enumerate() {
                    let av = _mm256_broadcast_ss(&*pa.add(r));
                    for (x, b) in row.iter_mut().zip(&bv) {
                        *x = _mm256_fmadd_ps(av, *b, *x);
                    }
                }
                pa = pa.add(MR);
                pb = pb.add(t.b_ps);
            }
        } else {
            let ap: [*const f32; MR] =
                std::array::from_fn(|r| t.a.wrapping_add(r.min(rows - 1) * t.a_rs));
            let (mut off, mut pb) = (0, t.b);
            for _ in 0..kc {
                let bv: [__m256; NV] = if t.b_full {
                    std::array::from_fn(|v| _mm256_loadu_ps(pb.add(8 * v)))
                } else {
                    std::array::from_fn(|v| _mm256_maskload_ps(pb.wrapping_add(8 * v), masks[v]))
                };
                for (r, row) in acc.iter_mut().enumerate() {
                    let av = _mm256_broadcast_ss(&*ap[r].add(off));
                    for (x, b) in row.iter_mut().zip(&bv) {
                        *x = _mm256_fmadd_ps(av, *b, *x);
                    }
                }
                off += t.a_ps;
                pb = pb.add(t.b_ps);
            }
        }
    }
    // SAFETY: the tile lies within C (the caller's guarantee).
    unsafe { write_back::<MR, NV>(t, &acc, &masks) };
}

/// The write-back of [`kernel`]: row-major tiles with vector loads and stores, transposed ones
/// (`c_cs != 1`) element by element with the same arithmetic ([`super::finish`]).
///
/// # Safety
/// AVX2 and FMA must be available; the `rows x cols` tile must lie within C.
#[target_feature(enable = "avx2,fma")]
unsafe fn write_back<const MR: usize, const NV: usize>(
    t: &Tile<'_>,
    acc: &[[__m256; NV]; MR],
    masks: &[__m256i; NV],
) {
    let (rows, cols, epi) = (t.rows, t.cols, t.epi);
    if t.c_cs != 1 {
        for (r, row) in acc.iter().enumerate().take(rows) {
            for (v, x) in row.iter().enumerate() {
                let mut lanes = [0.0f32; 8];
                // SAFETY: `lanes` holds 8 values.
                unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), *x) };
                for (l, &s) in lanes.iter().enumerate() {
                    let j = 8 * v + l;
                    if j >= cols {
                        break;
                    }
                    let p = t.c.wrapping_add(r * t.c_rs + j * t.c_cs);
                    // SAFETY: (r, j) lies inside the tile.
                    unsafe {
                        *p = super::finish(
                            s,
                            || *p,
                            t.alpha,
                            t.beta,
                            epi.bias.map(|b| b[j]),
                            epi.relu,
                        )
                    };
                }
            }
        }
        return;
    }
    let valpha = _mm256_set1_ps(t.alpha);
    let vbeta = _mm256_set1_ps(t.beta);
    let mut vbias = [_mm256_setzero_ps(); NV];
    if let Some(bias) = epi.bias {
        for (v, x) in vbias.iter_mut().enumerate() {
            // SAFETY: masked-off lanes are not read; `bias` holds `cols` values.
            *x = unsafe { _mm256_maskload_ps(bias.as_ptr().wrapping_add(8 * v), masks[v]) };
        }
    }
    for (r, row) in acc.iter().enumerate().take(rows) {
        let crow = t.c.wrapping_add(r * t.c_rs);
        for (v, x) in row.iter().enumerate() {
            if 8 * v >= cols {
                break;
            }
            let full = cols >= 8 * (v + 1);
            let p = crow.wrapping_add(8 * v);
            let mut y = if t.alpha == 1.0 {
                *x
            } else {
                _mm256_mul_ps(valpha, *x)
            };
            if t.beta != 0.0 {
                // SAFETY: the lanes read lie inside the tile (all of them when `full`).
                let old = unsafe {
                    if full {
                        _mm256_loadu_ps(p)
                    } else {
                        _mm256_maskload_ps(p, masks[v])
                    }
                };
                y = _mm256_fmadd_ps(vbeta, old, y);
            }
            if epi.bias.is_some() {
                y = _mm256_add_ps(y, vbias[v]);
            }
            if epi.relu {
                // max(y, 0) returns its second operand when y is NaN or -0: as `finish`.
                y = _mm256_max_ps(y, _mm256_setzero_ps());
            }
            // SAFETY: as for the load.
            unsafe {
                if full {
                    _mm256_storeu_ps(p, y)
                } else {
                    _mm256_maskstore_ps(p, masks[v], y)
                }
            };
        }
    }
}
