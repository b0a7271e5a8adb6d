//! The AVX-512 products with tiny widths (every output width and the `nn` inner dimension at
//! most `tiles::SMALL_N` / `tiles::SMALL_K`): the layers of the fast preset's MLPs (16-64 wide).
//!
//! The blocked path packs A into row panels before every product, which at `k <= 64` costs
//! about as much as the arithmetic (a gather or a short copy per column of a panel), and pads
//! the tile of C to 14 x 32 or 28 x 16, which wastes most of it when C itself is 3 or 16 wide.
//! These kernels read A where it lies and size the tile to the whole width of C:
//!
//! - [`nn`]: `C = epi(alpha A B + beta C)` with A row-major (any row stride) and B copied once
//!   into a dense `[k, 16 NV]` zero-padded block (64-byte aligned, L1-resident: at most 64 KiB).
//!   The tile is `MR x 16 NV` with `NV = ceil(n / 16)` (the whole width) and `MR = 6, 8, 12,
//!   12` for `NV = 4, 3, 2, 1`; per step of k, NV aligned loads of B, MR broadcasts straight from
//!   A's rows, `MR NV` FMAs. Each element's sum runs over k in order from zero, then the same
//!   write-back as the blocked kernel (`alpha`, `beta` fused, bias, ReLU): bit-identical to it
//!   for `k <= 256` (one K block).
//! - [`tn`]: `C = alpha A B + beta C` with A = `H^T` (H: [k, m] row-major) and B = G: [k, n]
//!   row-major, the weight gradient `dW = H^T G` summed over the rows k. Whichever of m and n is
//!   wider is held in vectors (at most 4 of 16), the other broadcast in tiles of 4, both read
//!   unpacked row by row. The rows are summed in blocks of 256 from zero, each added into C as
//!   the blocked kernel does (`C = fma(beta, C, acc)`, `beta = 1` after the first): bit-identical
//!   to it without split-K.

use super::{NnArgs, TnArgs};
use std::arch::x86_64::*;

/// Rows per block of [`tn`]'s sum (the blocked path's K block).
const TN_BLOCK: usize = 256;

/// Vectors of 16 per row of the dense B copy for `n` columns.
pub(super) fn nv_for(n: usize) -> usize {
    n.div_ceil(16)
}

/// Masks of the `nv` vectors covering `cols` columns.
fn masks<const NV: usize>(cols: usize) -> [__mmask16; NV] {
    std::array::from_fn(|v| {
        let lo = 16 * v;
        if cols >= lo + 16 {
            0xffff
        } else if cols > lo {
            ((1u32 << (cols - lo)) - 1) as __mmask16
        } else {
            0
        }
    })
}

/// `C[..m, ..n] = epi(alpha A B + beta C)` as [`NnArgs`] describes it, B the dense `[k, 16 NV]`
/// copy (`ldb == 16 NV`, 64-byte aligned).
///
/// # Safety
/// AVX-512F and FMA must be available; the regions must be valid as described, `b` 64-byte
/// aligned, `n <= 16 NV`, the bias (if any) `n` long.
#[target_feature(enable = "avx512f,fma")]
pub(super) unsafe fn nn<const NV: usize>(args: &NnArgs<'_>) {
    // SAFETY (all calls): the caller's guarantees, passed on tile by tile.
    unsafe {
        match NV {
            4 => nn_rows::<6, NV>(args),
            3 => nn_rows::<8, NV>(args),
            _ => nn_rows::<12, NV>(args),
        }
    }
}

/// [`nn`] with tiles of `MR` rows.
#[target_feature(enable = "avx512f,fma")]
unsafe fn nn_rows<const MR: usize, const NV: usize>(args: &NnArgs<'_>) {
    let NnArgs {
        m,
        k,
        n,
        alpha,
        a,
        lda,
        b,
        ldb,
        beta,
        c,
        ldc,
        epi,
    } = *args;
    debug_assert_eq!(ldb, 16 * NV);
    let mk = masks::<NV>(n);
    let mut vbias = [_mm512_setzero_ps(); NV];
    if let Some(bias) = epi.bias {
        for (v, x) in vbias.iter_mut().enumerate() {
            // SAFETY: masked-off lanes are not read; `bias` holds n values.
            *x = unsafe { _mm512_maskz_loadu_ps(mk[v], bias.as_ptr().wrapping_add(16 * v)) };
        }
    }
    let valpha = _mm512_set1_ps(alpha);
    let vbeta = _mm512_set1_ps(beta);
    let mut i0 = 0;
    while i0 < m {
        let rows = MR.min(m - i0);
        // Rows past the end repeat the last one (computed, never stored).
        let ap: [*const f32; MR] =
            std::array::from_fn(|r| a.wrapping_add((i0 + r.min(rows - 1)) * lda));
        let mut acc = [[_mm512_setzero_ps(); NV]; MR];
        for p in 0..k {
            // SAFETY: row p of the dense B (16 NV values, aligned) and A[i0 + r, p].
            unsafe {
                let bp = b.add(p * 16 * NV);
                let bv: [__m512; NV] = std::array::from_fn(|v| _mm512_load_ps(bp.add(16 * v)));
                for r in 0..MR {
                    let av = _mm512_set1_ps(*ap[r].add(p));
                    for v in 0..NV {
                        acc[r][v] = _mm512_fmadd_ps(av, bv[v], acc[r][v]);
                    }
                }
            }
        }
        for (r, row) in acc.iter().enumerate().take(rows) {
            let crow = c.wrapping_add((i0 + r) * ldc);
            for (v, x) in row.iter().enumerate() {
                let p = crow.wrapping_add(16 * v);
                let mut y = if alpha == 1.0 {
                    *x
                } else {
                    _mm512_mul_ps(valpha, *x)
                };
                if beta != 0.0 {
                    // SAFETY: lanes outside C's row are masked off.
                    let old = unsafe { _mm512_maskz_loadu_ps(mk[v], p) };
                    y = _mm512_fmadd_ps(vbeta, old, y);
                }
                if epi.bias.is_some() {
                    y = _mm512_add_ps(y, vbias[v]);
                }
                if epi.relu {
                    y = _mm512_max_ps(y, _mm512_setzero_ps());
                }
                // SAFETY: as for the load.
                unsafe { _mm512_mask_storeu_ps(p, mk[v], y) };
            }
        }
        i0 += MR;
    }
}

/// `C = alpha H^T G + beta C` as [`TnArgs`] describes it.
///
/// # Safety
/// AVX-512F and FMA must be available; the regions must be valid as described, `m, n <= 64`.
#[target_feature(enable = "avx512f,fma")]
pub(super) unsafe fn tn(args: &TnArgs) {
    let (m, n) = (args.m, args.n);
    // The wider side in vectors (C^T = G^T H when that is H).
    let (wide_h, wv) = if m > n { (true, m) } else { (false, n) };
    // SAFETY: the caller's guarantees.
    unsafe {
        match nv_for(wv) {
            1 => tn_nv::<4, 1>(args, wide_h),
            2 => tn_nv::<4, 2>(args, wide_h),
            3 => tn_nv::<4, 3>(args, wide_h),
            _ if m.min(n) >= 24 => tn_nv::<6, 4>(args, wide_h),
            _ => tn_nv::<4, 4>(args, wide_h),
        }
    }
}

/// [`tn`] with the side in vectors `NV` vectors wide, the other broadcast `TN_MR` at a time.
#[target_feature(enable = "avx512f,fma")]
unsafe fn tn_nv<const TN_MR: usize, const NV: usize>(args: &TnArgs, wide_h: bool) {
    let TnArgs {
        m,
        k,
        n,
        alpha,
        h,
        ldh,
        g,
        ldg,
        beta,
        c,
    } = *args;
    // V: the side in vectors (width wv, row stride ldv); S: the side broadcast (width ws).
    let (v_ptr, ldv, wv, s_ptr, lds, ws) = if wide_h {
        (h, ldh, m, g, ldg, n)
    } else {
        (g, ldg, n, h, ldh, m)
    };
    let mk = masks::<NV>(wv);
    // Offsets of a column of C (for C^T tiles): lane j at j * n.
    let lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let off = _mm512_mullo_epi32(lane, _mm512_set1_epi32(n as i32));
    let valpha = _mm512_set1_ps(alpha);
    let mut k0 = 0;
    while k0 < k {
        let kc = TN_BLOCK.min(k - k0);
        let beta_blk = if k0 == 0 { beta } else { 1.0 };
        let vb = _mm512_set1_ps(beta_blk);
        let mut s0 = 0;
        while s0 < ws {
            let cols = TN_MR.min(ws - s0);
            let sc: [usize; TN_MR] = std::array::from_fn(|r| s0 + r.min(cols - 1));
            let mut acc = [[_mm512_setzero_ps(); NV]; TN_MR];
            for p in k0..k0 + kc {
                // SAFETY: row p of V (wv values, masked) and of S (columns < ws).
                unsafe {
                    let vp = v_ptr.add(p * ldv);
                    let vv: [__m512; NV] =
                        std::array::from_fn(|v| _mm512_maskz_loadu_ps(mk[v], vp.add(16 * v)));
                    let sp = s_ptr.add(p * lds);
                    for r in 0..TN_MR {
                        let sv = _mm512_set1_ps(*sp.add(sc[r]));
                        for v in 0..NV {
                            acc[r][v] = _mm512_fmadd_ps(sv, vv[v], acc[r][v]);
                        }
                    }
                }
            }
            for (r, row) in acc.iter().enumerate().take(cols) {
                for (v, x) in row.iter().enumerate() {
                    let mut y = if alpha == 1.0 {
                        *x
                    } else {
                        _mm512_mul_ps(valpha, *x)
                    };
                    if wide_h {
                        // acc[r][v] lane j = C[16 v + j, s0 + r]: a column of C.
                        // SAFETY: lanes j < wv - 16 v address C[16 v + j, s0 + r] (< m x n).
                        unsafe {
                            let base = c.add(16 * v * n + s0 + r);
                            if beta_blk != 0.0 {
                                let old = _mm512_mask_i32gather_ps::<4>(
                                    _mm512_setzero_ps(),
                                    mk[v],
                                    off,
                                    base,
                                );
                                y = _mm512_fmadd_ps(vb, old, y);
                            }
                            _mm512_mask_i32scatter_ps::<4>(base.cast(), mk[v], off, y);
                        }
                    } else {
                        // acc[r][v] lane j = C[s0 + r, 16 v + j]: a row of C.
                        // SAFETY: masked to the row's n columns.
                        unsafe {
                            let p = c.add((s0 + r) * n + 16 * v);
                            if beta_blk != 0.0 {
                                let old = _mm512_maskz_loadu_ps(mk[v], p);
                                y = _mm512_fmadd_ps(vb, old, y);
                            }
                            _mm512_mask_storeu_ps(p, mk[v], y);
                        }
                    }
                }
            }
            s0 += TN_MR;
        }
        k0 += kc;
    }
}
