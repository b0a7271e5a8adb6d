//! The AVX-512 micro-kernel: an `MR x (16 NV)` tile of C held in `MR * NV` zmm accumulators.
//!
//! Per step `p` of the inner dimension it loads `NV` vectors of the packed B panel, broadcasts
//! each of the `MR` packed A values once and issues `MR * NV` FMAs. The write-back applies
//! `alpha`, `beta` and the epilogue with masked loads and stores, so partial tiles (fewer rows
//! or columns) need no special code.

use super::Epilogue;
use std::arch::x86_64::*;

/// `C[..rows, ..cols] = alpha * Ap Bp + beta * C` (then the epilogue), for one tile.
///
/// - `ap`: packed A micro-panel, `kc` groups of `MR` values (`ap[p * MR + r] = A[r, p]`).
/// - `bp`: packed B micro-panel, `kc` groups of `16 NV` values (`bp[p * 16 NV + j] = B[p, j]`).
/// - `c`: the tile's top-left element, rows `ldc` apart; only `rows x cols` are touched.
/// - `beta == 0` does not read C. `bias` (when the epilogue uses it) holds the tile's `cols`
///   bias values.
///
/// # Safety
/// AVX-512F and FMA must be available; `ap` and `bp` must hold `kc * MR` and `kc * 16 NV`
/// values; `rows <= MR`, `cols <= 16 NV`, and `c` must be valid for the `rows x cols` tile.
#[target_feature(enable = "avx512f,fma")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn kernel<const MR: usize, const NV: usize>(
    kc: usize,
    ap: *const f32,
    bp: *const f32,
    c: *mut f32,
    ldc: usize,
    alpha: f32,
    beta: f32,
    rows: usize,
    cols: usize,
    epi: Epilogue<'_>,
) {
    let nr = 16 * NV;
    let mut acc = [[_mm512_setzero_ps(); NV]; MR];
    let mut pa = ap;
    let mut pb = bp;
    // SAFETY (whole block): the caller guarantees kc groups of MR / 16 NV values behind ap / bp.
    // (Unrolling by two measured no faster and made the 14 x 32 tile spill registers.)
    unsafe {
        if MR == 14 && NV == 2 {
            // SAFETY: [[__m512; NV]; MR] is [[__m512; 2]; 14] here.
            let acc14 = &mut *(&mut acc as *mut [[__m512; NV]; MR]).cast::<[[__m512; 2]; 14]>();
            loop_14x32(kc, pa, pb, acc14);
        } else {
            for _ in 0..kc {
                step::<MR, NV>(&mut acc, pa, pb);
                pa = pa.add(MR);
                pb = pb.add(nr);
            }
        }
    }
    let mut masks = [0 as __mmask16; NV];
    for (v, m) in masks.iter_mut().enumerate() {
        let lo = 16 * v;
        *m = if cols >= lo + 16 {
            0xffff
        } else if cols > lo {
            ((1u32 << (cols - lo)) - 1) as __mmask16
        } else {
            0
        };
    }
    let valpha = _mm512_set1_ps(alpha);
    let vbeta = _mm512_set1_ps(beta);
    let mut vbias = [_mm512_setzero_ps(); NV];
    if let Some(bias) = epi.bias {
        for (v, x) in vbias.iter_mut().enumerate() {
            // SAFETY: masked-off lanes are not read (AVX-512 suppresses their faults) and
            // `bias` holds `cols` values; `wrapping_add` keeps the address computation defined.
            *x = unsafe { _mm512_maskz_loadu_ps(masks[v], bias.as_ptr().wrapping_add(16 * v)) };
        }
    }
    for (r, row) in acc.iter().enumerate() {
        if r >= rows {
            break;
        }
        let crow = c.wrapping_add(r * ldc);
        for (v, x) in row.iter().enumerate() {
            let m = masks[v];
            let p = crow.wrapping_add(16 * v);
            let mut y = if alpha == 1.0 {
                *x
            } else {
                _mm512_mul_ps(valpha, *x)
            };
            if beta != 0.0 {
                // SAFETY: lanes outside the tile are masked off; the tile lies within C.
                let old = unsafe { _mm512_maskz_loadu_ps(m, p) };
                y = _mm512_fmadd_ps(vbeta, old, y);
            }
            if epi.bias.is_some() {
                y = _mm512_add_ps(y, vbias[v]);
            }
            if epi.relu {
                y = _mm512_max_ps(y, _mm512_setzero_ps());
            }
            // SAFETY: as for the load.
            unsafe { _mm512_mask_storeu_ps(p, m, y) };
        }
    }
}

/// One step of the inner dimension: `acc[r][v] += a[r] * b[v]`.
///
/// # Safety
/// AVX-512F and FMA must be available; `pa` / `pb` must hold MR / 16 NV values.
#[target_feature(enable = "avx512f,fma")]
#[inline]
unsafe fn step<const MR: usize, const NV: usize>(
    acc: &mut [[__m512; NV]; MR],
    pa: *const f32,
    pb: *const f32,
) {
    let mut bv = [_mm512_setzero_ps(); NV];
    for (v, x) in bv.iter_mut().enumerate() {
        // SAFETY: the caller guarantees 16 NV values behind pb.
        *x = unsafe { _mm512_loadu_ps(pb.add(16 * v)) };
    }
    for (r, row) in acc.iter_mut().enumerate() {
        // SAFETY: the caller guarantees MR values behind pa.
        let a = _mm512_set1_ps(unsafe { *pa.add(r) });
        for (x, b) in row.iter_mut().zip(bv.iter()) {
            *x = _mm512_fmadd_ps(a, *b, *x);
        }
    }
}

/// The 14 x 32 inner loop in assembly: accumulators pinned to zmm0-27, B in zmm28-29, the
/// broadcasts in zmm30-31, so the loop is 28 FMAs, 16 loads and 4 scalar instructions per step
/// (the compiled intrinsics add register-to-register moves of accumulators that compete with
/// the FMAs for ports 0 and 5).
///
/// # Safety
/// AVX-512F and FMA must be available; `ap` / `bp` must hold `kc` groups of 14 / 32 values.
#[target_feature(enable = "avx512f,fma")]
unsafe fn loop_14x32(kc: usize, ap: *const f32, bp: *const f32, acc: &mut [[__m512; 2]; 14]) {
    let [[c0, c1], [c2, c3], [c4, c5], [c6, c7], [c8, c9], [c10, c11], [c12, c13], [c14, c15], [c16, c17], [c18, c19], [c20, c21], [c22, c23], [c24, c25], [c26, c27]] =
        *acc;
    #[allow(unused_mut)]
    let (
        mut c0,
        mut c1,
        mut c2,
        mut c3,
        mut c4,
        mut c5,
        mut c6,
        mut c7,
        mut c8,
        mut c9,
        mut c10,
        mut c11,
        mut c12,
        mut c13,
        mut c14,
        mut c15,
        mut c16,
        mut c17,
        mut c18,
        mut c19,
        mut c20,
        mut c21,
        mut c22,
        mut c23,
        mut c24,
        mut c25,
        mut c26,
        mut c27,
    ) = (
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15, c16, c17, c18, c19,
        c20, c21, c22, c23, c24, c25, c26, c27,
    );
    // SAFETY: reads kc * 14 floats behind ap and kc * 32 behind bp (the caller's guarantee);
    // writes only the named registers.
    unsafe {
        std::arch::asm!(
            "test {k}, {k}",
            "jz 3f",
            ".p2align 5",
            "2:",
            "vmovups zmm28, [{b}]",
            "vmovups zmm29, [{b} + 64]",
            "vbroadcastss zmm30, dword ptr [{a}]",
            "vfmadd231ps zmm0, zmm30, zmm28",
            "vfmadd231ps zmm1, zmm30, zmm29",
            "vbroadcastss zmm31, dword ptr [{a} + 4]",
            "vfmadd231ps zmm2, zmm31, zmm28",
            "vfmadd231ps zmm3, zmm31, zmm29",
            "vbroadcastss zmm30, dword ptr [{a} + 8]",
            "vfmadd231ps zmm4, zmm30, zmm28",
            "vfmadd231ps zmm5, zmm30, zmm29",
            "vbroadcastss zmm31, dword ptr [{a} + 12]",
            "vfmadd231ps zmm6, zmm31, zmm28",
            "vfmadd231ps zmm7, zmm31, zmm29",
            "vbroadcastss zmm30, dword ptr [{a} + 16]",
            "vfmadd231ps zmm8, zmm30, zmm28",
            "vfmadd231ps zmm9, zmm30, zmm29",
            "vbroadcastss zmm31, dword ptr [{a} + 20]",
            "vfmadd231ps zmm10, zmm31, zmm28",
            "vfmadd231ps zmm11, zmm31, zmm29",
            "vbroadcastss zmm30, dword ptr [{a} + 24]",
            "vfmadd231ps zmm12, zmm30, zmm28",
            "vfmadd231ps zmm13, zmm30, zmm29",
            "vbroadcastss zmm31, dword ptr [{a} + 28]",
            "vfmadd231ps zmm14, zmm31, zmm28",
            "vfmadd231ps zmm15, zmm31, zmm29",
            "vbroadcastss zmm30, dword ptr [{a} + 32]",
            "vfmadd231ps zmm16, zmm30, zmm28",
            "vfmadd231ps zmm17, zmm30, zmm29",
            "vbroadcastss zmm31, dword ptr [{a} + 36]",
            "vfmadd231ps zmm18, zmm31, zmm28",
            "vfmadd231ps zmm19, zmm31, zmm29",
            "vbroadcastss zmm30, dword ptr [{a} + 40]",
            "vfmadd231ps zmm20, zmm30, zmm28",
            "vfmadd231ps zmm21, zmm30, zmm29",
            "vbroadcastss zmm31, dword ptr [{a} + 44]",
            "vfmadd231ps zmm22, zmm31, zmm28",
            "vfmadd231ps zmm23, zmm31, zmm29",
            "vbroadcastss zmm30, dword ptr [{a} + 48]",
            "vfmadd231ps zmm24, zmm30, zmm28",
            "vfmadd231ps zmm25, zmm30, zmm29",
            "vbroadcastss zmm31, dword ptr [{a} + 52]",
            "vfmadd231ps zmm26, zmm31, zmm28",
            "vfmadd231ps zmm27, zmm31, zmm29",
            "add {a}, 56",
            "add {b}, 128",
            "dec {k}",
            "jnz 2b",
            "3:",
            k = inout(reg) kc => _,
            a = inout(reg) ap => _,
            b = inout(reg) bp => _,
            inout("zmm0") c0,
            inout("zmm1") c1,
            inout("zmm2") c2,
            inout("zmm3") c3,
            inout("zmm4") c4,
            inout("zmm5") c5,
            inout("zmm6") c6,
            inout("zmm7") c7,
            inout("zmm8") c8,
            inout("zmm9") c9,
            inout("zmm10") c10,
            inout("zmm11") c11,
            inout("zmm12") c12,
            inout("zmm13") c13,
            inout("zmm14") c14,
            inout("zmm15") c15,
            inout("zmm16") c16,
            inout("zmm17") c17,
            inout("zmm18") c18,
            inout("zmm19") c19,
            inout("zmm20") c20,
            inout("zmm21") c21,
            inout("zmm22") c22,
            inout("zmm23") c23,
            inout("zmm24") c24,
            inout("zmm25") c25,
            inout("zmm26") c26,
            inout("zmm27") c27,
            out("zmm28") _,
            out("zmm29") _,
            out("zmm30") _,
            out("zmm31") _,
            options(nostack, readonly),
        );
    }
    *acc = [
        [c0, c1],
        [c2, c3],
        [c4, c5],
        [c6, c7],
        [c8, c9],
        [c10, c11],
        [c12, c13],
        [c14, c15],
        [c16, c17],
        [c18, c19],
        [c20, c21],
        [c22, c23],
        [c24, c25],
        [c26, c27],
    ];
}

/// [`kernel`] behind the common tile interface of the blocked driver (packed A and B panels,
/// row-major C).
///
/// # Safety
/// As [`kernel`]: AVX-512F and FMA available; `t.a` / `t.b` packed panels of `kc` groups of
/// `MR` / `16 NV` values; the tile within C.
#[target_feature(enable = "avx512f,fma")]
pub(super) unsafe fn kern<const MR: usize, const NV: usize>(t: &super::Tile<'_>) {
    debug_assert!(t.packed_a && t.b_full && t.c_cs == 1 && t.b_ps == 16 * NV);
    // SAFETY: the caller's guarantees, as `kernel` needs them.
    unsafe {
        kernel::<MR, NV>(
            t.kc, t.a, t.b, t.c, t.c_rs, t.alpha, t.beta, t.rows, t.cols, t.epi,
        )
    }
}
