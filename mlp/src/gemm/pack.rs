//! Packing of A and B blocks into the micro-panel layouts the kernel streams through.
//!
//! A block of A (`mc x kc`) becomes `ceil(mc / MR)` micro-panels, each `kc` groups of `MR`
//! values (column `p` of the panel's rows, zero-padded below the last row). A block of B
//! (`kc x n`) becomes `ceil(n / NR)` micro-panels, each `kc` groups of `NR` values (row `p` of
//! the panel's columns, zero-padded right of the last column).

use super::MatRef;

/// Packs `A[i0 .. i0 + mc, k0 .. k0 + kc]` into `dst` (at least `ceil(mc / MR) * MR * kc`).
/// `gather`: whether the AVX-512 family runs (its gathers may then read row-major panels).
pub(super) fn pack_a<const MR: usize>(
    a: &MatRef<'_>,
    i0: usize,
    mc: usize,
    k0: usize,
    kc: usize,
    dst: &mut [f32],
    gather: bool,
) {
    let panels = mc.div_ceil(MR);
    for (ip, panel) in dst.chunks_exact_mut(MR * kc).take(panels).enumerate() {
        let r0 = i0 + ip * MR;
        let rows = MR.min(i0 + mc - r0);
        if a.row_stride == 1 {
            // Column p of the panel is contiguous (A is a transposed row-major matrix).
            // (Copies of a constant MR values compile to a few moves, not a memmove call.)
            for (p, g) in panel.chunks_exact_mut(MR).enumerate() {
                let s = r0 + (k0 + p) * a.col_stride;
                if rows == MR {
                    let src: &[f32; MR] = a.data[s..s + MR].try_into().expect("MR values");
                    g.copy_from_slice(src);
                } else {
                    // Element by element over the constant MR (no memmove / memset calls).
                    let src = &a.data[s..s + rows];
                    for (r, x) in g.iter_mut().enumerate() {
                        *x = if r < rows { src[r] } else { 0.0 };
                    }
                }
            }
        } else if gather && a.col_stride == 1 && rows == MR && gather_ok::<MR>(a) {
            // SAFETY: AVX-512F was detected (gather_ok); the panel's MR rows x kc columns lie
            // within `a.data` (the view is in bounds) and `panel` holds kc groups of MR.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                gather_panel::<MR>(
                    a.data[r0 * a.row_stride + k0..].as_ptr(),
                    a.row_stride,
                    kc,
                    panel,
                )
            };
        } else if a.col_stride == 1 && rows == MR {
            // Rows are contiguous: transpose MR rows x kc columns into the panel.
            let src: [&[f32]; MR] =
                std::array::from_fn(|r| &a.data[(r0 + r) * a.row_stride + k0..][..kc]);
            for (p, g) in panel.chunks_exact_mut(MR).enumerate() {
                for r in 0..MR {
                    g[r] = src[r][p];
                }
            }
        } else {
            for (p, g) in panel.chunks_exact_mut(MR).enumerate() {
                for (r, x) in g.iter_mut().enumerate() {
                    *x = if r < rows {
                        a.data[(r0 + r) * a.row_stride + (k0 + p) * a.col_stride]
                    } else {
                        0.0
                    };
                }
            }
        }
    }
}

/// Packs column panels `panels` of `B[k0 .. k0 + kc, ..]` (`nr` columns each, the last
/// zero-padded) into `dst`, which starts at panel `panels.start` and holds at least
/// `panels.len() * nr * kc` values.
pub(super) fn pack_b(
    b: &MatRef<'_>,
    k0: usize,
    kc: usize,
    nr: usize,
    panels: std::ops::Range<usize>,
    dst: &mut [f32],
) {
    match nr {
        8 => pack_b_nr::<8>(b, k0, kc, panels, dst),
        16 => pack_b_nr::<16>(b, k0, kc, panels, dst),
        32 => pack_b_nr::<32>(b, k0, kc, panels, dst),
        _ => unreachable!("no tiling has panels of {nr}"),
    }
}

/// [`pack_b`] for panels of `NR` columns (whole rows copied as constant-size moves).
fn pack_b_nr<const NR: usize>(
    b: &MatRef<'_>,
    k0: usize,
    kc: usize,
    panels: std::ops::Range<usize>,
    dst: &mut [f32],
) {
    let nr = NR;
    let n = b.cols;
    for (jp, panel) in panels.zip(dst.chunks_exact_mut(nr * kc)) {
        let c0 = jp * nr;
        let cols = nr.min(n - c0);
        if b.col_stride == 1 {
            for (p, g) in panel.chunks_exact_mut(nr).enumerate() {
                let s = (k0 + p) * b.row_stride + c0;
                if cols == NR {
                    let src: &[f32; NR] = b.data[s..s + NR].try_into().expect("NR values");
                    g.copy_from_slice(src);
                } else {
                    let src = &b.data[s..s + cols];
                    for (j, x) in g.iter_mut().enumerate() {
                        *x = if j < cols { src[j] } else { 0.0 };
                    }
                }
            }
        } else {
            // Column j of the panel, read along its (strided) storage.
            for j in 0..nr {
                if j < cols {
                    let s = (c0 + j) * b.col_stride + k0 * b.row_stride;
                    for p in 0..kc {
                        panel[p * nr + j] = b.data[s + p * b.row_stride];
                    }
                } else {
                    for p in 0..kc {
                        panel[p * nr + j] = 0.0;
                    }
                }
            }
        }
    }
}

/// Whether the gather path applies: AVX-512F present and row offsets fit in i32.
fn gather_ok<const MR: usize>(a: &MatRef<'_>) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        a.row_stride
            .checked_mul(MR)
            .is_some_and(|x| x <= i32::MAX as usize)
            && is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = a;
        false
    }
}

/// One panel of MR contiguous rows, `lda` apart: group p = the MR values of column p, read
/// with masked gathers of up to 16 rows each.
///
/// # Safety
/// AVX-512F must be available; `src` must be valid for MR rows of `kc` values, `lda` apart,
/// and `dst` must hold `kc * MR` values; `MR * lda <= i32::MAX`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn gather_panel<const MR: usize>(src: *const f32, lda: usize, kc: usize, dst: &mut [f32]) {
    use std::arch::x86_64::*;
    let d = dst.as_mut_ptr();
    for r0 in (0..MR).step_by(16) {
        let rows = 16.min(MR - r0);
        let idx: [i32; 16] = std::array::from_fn(|r| if r < rows { (r * lda) as i32 } else { 0 });
        // SAFETY: `idx` holds 16 i32 values.
        let vidx = unsafe { _mm512_loadu_si512(idx.as_ptr().cast()) };
        let mask: __mmask16 = ((1u32 << rows) - 1) as __mmask16;
        // SAFETY: the rows r0 .. r0 + rows start at src + r0 * lda.
        let base = unsafe { src.add(r0 * lda) };
        for p in 0..kc {
            // SAFETY: lanes r < rows read base[r * lda + p], inside the panel's rows; other
            // lanes are masked off; the store writes dst[p * MR + r0 ..][.. rows].
            unsafe {
                let v = _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), mask, vidx, base.add(p));
                _mm512_mask_storeu_ps(d.add(p * MR + r0), mask, v);
            }
        }
    }
}
