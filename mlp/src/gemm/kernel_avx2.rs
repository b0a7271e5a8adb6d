//! The AVX2 + FMA micro-kernel: an `MR x (8 NV)` tile of C held in `MR * NV` ymm accumulators
//! (6 x 16 = 12 accumulators for wide products, 12 x 8 for products at most 8 wide; with the
//! two or one vectors of B and one broadcast that is 15 or 14 of the 16 ymm registers).
//!
//! Per step `p` of the inner dimension: `NV` vector loads of B, `MR` broadcasts of A, `MR NV`
//! FMAs, every accumulator summed from zero in the order of p (the order every path uses). The
//! write-back is the one of [`super::Tile`]: `alpha`, `beta` (fused), bias, ReLU, with masked
//! loads and stores at the right edge.

use super::{Tile, KC};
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

/// One tile: `C = epi(alpha A B + beta C)` as [`Tile`] describes it (`kc <= KC`).
///
/// The inner loop is written in assembly ([`loop_6x16`], [`loop_12x8`]): the compiled
/// intrinsics kept the accumulators on the stack. It needs every row of A at one stride and B
/// readable NR wide, so an edge tile with fewer rows of unpacked A, or fewer columns of
/// unpacked B, is first copied into a zero-padded panel on the stack (at most `KC x 16`).
///
/// # Safety
/// AVX2 and FMA must be available; the tile's pointers must be valid as [`Tile`] documents,
/// `1 <= rows <= MR`, `1 <= cols <= 8 NV`, `kc <= KC`; `(MR, NV)` is `(6, 2)` or `(12, 1)`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn kernel<const MR: usize, const NV: usize>(t: &Tile<'_>) {
    let (kc, rows, cols) = (t.kc, t.rows, t.cols);
    debug_assert!((1..=MR).contains(&rows) && (1..=8 * NV).contains(&cols) && kc <= KC);
    debug_assert!(MR * NV == 12);
    let direct = (t.packed_a || rows == MR) && t.b_full;
    if NV == 2 && direct && rows == MR && cols == 16 && t.c_cs == 1 && t.alpha == 1.0 {
        // A whole 6 x 16 tile of a row-major C with alpha 1 (nearly every tile of a wide
        // product): the loop and the write-back in one block, the accumulators never leaving
        // their registers (the separate write-back cost about a tenth of a 256-step tile).
        let flags = usize::from(t.beta != 0.0)
            | usize::from(t.epi.bias.is_some()) << 1
            | usize::from(t.epi.relu) << 2;
        let bias = t.epi.bias.map_or(std::ptr::null(), <[f32]>::as_ptr);
        // SAFETY: the whole tile lies within C (rows == MR, cols == 16, unit column stride);
        // A and B as for `run`; `bias` holds 16 values when set (it holds `cols`).
        unsafe {
            fused_6x16(
                kc,
                t.a,
                4 * t.a_rs,
                4 * t.a_ps,
                t.b,
                4 * t.b_ps,
                t.c,
                4 * t.c_rs,
                &t.beta,
                bias,
                flags,
            )
        };
        return;
    }
    let masks: [__m256i; NV] = std::array::from_fn(|v| lane_mask(cols, v));
    let mut acc = [[_mm256_setzero_ps(); NV]; MR];
    // SAFETY: the caller guarantees kc steps of A and B behind the pointers.
    unsafe {
        if direct {
            run::<MR, NV>(kc, t.a, t.a_rs, t.a_ps, t.b, t.b_ps, &mut acc);
        } else {
            run_staged::<MR, NV>(t, &mut acc);
        }
    }
    // SAFETY: the tile lies within C (the caller's guarantee).
    unsafe { write_back::<MR, NV>(t, &acc, &masks) };
}

/// [`run`] on an edge tile: fewer rows of unpacked A than MR, or fewer columns of unpacked B
/// than NR, copied first into zero-padded panels on the stack (kept out of [`kernel`], whose
/// frame stays small).
///
/// # Safety
/// AVX2 and FMA must be available; the tile valid as [`Tile`] documents, `kc <= KC`.
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
unsafe fn run_staged<const MR: usize, const NV: usize>(t: &Tile<'_>, acc: &mut [[__m256; NV]; MR]) {
    let (kc, rows) = (t.kc, t.rows);
    // Every value `run` reads is written first (the pads too), so the buffers need no zeroing.
    let mut abuf = std::mem::MaybeUninit::<[f32; KC * 12]>::uninit();
    let mut bbuf = std::mem::MaybeUninit::<[f32; KC * 16]>::uninit();
    let (ab, bb) = (
        abuf.as_mut_ptr().cast::<f32>(),
        bbuf.as_mut_ptr().cast::<f32>(),
    );
    // SAFETY (whole block): the copies read only rows < rows of A and columns < cols of B,
    // which the caller vouches for, and write within the buffers (kc <= KC); `run` reads the
    // kc x MR and kc x 8 NV values written.
    unsafe {
        let (a, a_rs, a_ps) = if t.packed_a || rows == MR {
            (t.a, t.a_rs, t.a_ps)
        } else {
            for p in 0..kc {
                for r in 0..MR {
                    // Rows past the tile repeat its last row (computed, never stored).
                    *ab.add(p * MR + r) = *t.a.add(r.min(rows - 1) * t.a_rs + p * t.a_ps);
                }
            }
            (ab.cast_const(), 1, MR)
        };
        let (b, b_ps) = if t.b_full {
            (t.b, t.b_ps)
        } else {
            copy_b::<NV>(t, bb);
            (bb.cast_const(), 8 * NV)
        };
        run::<MR, NV>(kc, a, a_rs, a_ps, b, b_ps, acc);
    }
}

/// Copies the tile's `kc x cols` of B to `dst` as `kc` rows of `8 NV` (zero-padded).
///
/// # Safety
/// B must be valid for the tile's `kc` rows of `cols` values, `dst` for `kc * 8 NV` writes.
unsafe fn copy_b<const NV: usize>(t: &Tile<'_>, dst: *mut f32) {
    let nr = 8 * NV;
    for p in 0..t.kc {
        for j in 0..nr {
            // SAFETY: column j < cols of row p exists; the write lies within `dst`.
            unsafe {
                *dst.add(p * nr + j) = if j < t.cols {
                    *t.b.add(p * t.b_ps + j)
                } else {
                    0.0
                }
            };
        }
    }
}

/// `acc[r][v] += sum_p A[r, p] B[p, 8 v ..]` over `kc` steps: row r of A at `a + r * a_rs`,
/// step p at `+ p * a_ps`; B's row p at `b + p * b_ps`, 8 NV values.
///
/// # Safety
/// AVX2 and FMA must be available; all MR rows of A and 8 NV columns of B valid for kc steps.
#[target_feature(enable = "avx2,fma")]
unsafe fn run<const MR: usize, const NV: usize>(
    kc: usize,
    a: *const f32,
    a_rs: usize,
    a_ps: usize,
    b: *const f32,
    b_ps: usize,
    acc: &mut [[__m256; NV]; MR],
) {
    // SAFETY: [[__m256; NV]; MR] with MR * NV = 12 has the layout of [__m256; 12]; the loops
    // read what the caller vouches for.
    unsafe {
        let flat = &mut *(acc as *mut [[__m256; NV]; MR]).cast::<[__m256; 12]>();
        if NV == 2 {
            loop_6x16(kc, a, 4 * a_rs, 4 * a_ps, b, 4 * b_ps, flat);
        } else {
            loop_12x8(kc, a, 4 * a_rs, 4 * a_ps, b, 4 * b_ps, flat);
        }
    }
}

/// Defines an inner loop `unsafe fn name(kc, a, rs, astep, b, bstep, acc)`: `kc` steps (none
/// when `kc == 0`) of the instructions `step`, with the 12 accumulators of `acc` pinned to
/// ymm0-11 and ymm12-15 left to B and the broadcasts. The rows of A are reached from the
/// pointers `row = r` (`{row}` is `a + r * rs`, and `{row} + {rs}`, `{row} + {rs} * 2` the two
/// rows after it), which advance by `astep` bytes a step, B (`{b}`) by `bstep`. Strides in
/// bytes.
macro_rules! inner_loop {
    (
        $(#[$doc:meta])*
        fn $name:ident, rows [$($row:ident = $r:literal),+], step [$($step:expr),+ $(,)?]
    ) => {
        $(#[$doc])*
        #[target_feature(enable = "avx2,fma")]
        unsafe fn $name(
            kc: usize,
            a: *const f32,
            rs: usize,
            astep: usize,
            b: *const f32,
            bstep: usize,
            acc: &mut [__m256; 12],
        ) {
            let [mut c0, mut c1, mut c2, mut c3, mut c4, mut c5, mut c6, mut c7, mut c8, mut c9, mut c10, mut c11] =
                *acc;
            $(let $row = a.wrapping_byte_add($r * rs);)+
            // SAFETY: reads only what the caller vouches for; writes only the named registers.
            unsafe {
                std::arch::asm!(
                    "test {k}, {k}",
                    "jz 3f",
                    ".p2align 5",
                    "2:",
                    $($step,)+
                    $(concat!("add {", stringify!($row), "}, {astep}"),)+
                    "add {b}, {bstep}",
                    "dec {k}",
                    "jnz 2b",
                    "3:",
                    k = inout(reg) kc => _,
                    $($row = inout(reg) $row => _,)+
                    b = inout(reg) b => _,
                    rs = in(reg) rs,
                    astep = in(reg) astep,
                    bstep = in(reg) bstep,
                    inout("ymm0") c0,
                    inout("ymm1") c1,
                    inout("ymm2") c2,
                    inout("ymm3") c3,
                    inout("ymm4") c4,
                    inout("ymm5") c5,
                    inout("ymm6") c6,
                    inout("ymm7") c7,
                    inout("ymm8") c8,
                    inout("ymm9") c9,
                    inout("ymm10") c10,
                    inout("ymm11") c11,
                    out("ymm12") _,
                    out("ymm13") _,
                    out("ymm14") _,
                    out("ymm15") _,
                    options(nostack, readonly),
                );
            }
            *acc = [c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11];
        }
    };
}

/// One step of k of the 6 x 16 tile (shared by [`loop_6x16`] and [`fused_6x16`]): two vectors
/// of B into ymm12-13, the six rows' broadcasts alternating in ymm14-15, twelve FMAs into
/// ymm0-11 (row r in ymm 2r, 2r + 1).
macro_rules! step_6x16 {
    () => {
        concat!(
            "vmovups ymm12, [{b}]\n",
            "vmovups ymm13, [{b} + 32]\n",
            "vbroadcastss ymm14, dword ptr [{a0}]\n",
            "vfmadd231ps ymm0, ymm14, ymm12\n",
            "vfmadd231ps ymm1, ymm14, ymm13\n",
            "vbroadcastss ymm15, dword ptr [{a0} + {rs}]\n",
            "vfmadd231ps ymm2, ymm15, ymm12\n",
            "vfmadd231ps ymm3, ymm15, ymm13\n",
            "vbroadcastss ymm14, dword ptr [{a0} + {rs} * 2]\n",
            "vfmadd231ps ymm4, ymm14, ymm12\n",
            "vfmadd231ps ymm5, ymm14, ymm13\n",
            "vbroadcastss ymm15, dword ptr [{a3}]\n",
            "vfmadd231ps ymm6, ymm15, ymm12\n",
            "vfmadd231ps ymm7, ymm15, ymm13\n",
            "vbroadcastss ymm14, dword ptr [{a3} + {rs}]\n",
            "vfmadd231ps ymm8, ymm14, ymm12\n",
            "vfmadd231ps ymm9, ymm14, ymm13\n",
            "vbroadcastss ymm15, dword ptr [{a3} + {rs} * 2]\n",
            "vfmadd231ps ymm10, ymm15, ymm12\n",
            "vfmadd231ps ymm11, ymm15, ymm13\n",
        )
    };
}

inner_loop! {
    /// The 6 x 16 inner loop: accumulators in ymm0-11 (row r in ymm 2r, 2r + 1), B in ymm12-13,
    /// the broadcasts in ymm14-15. Strides in bytes.
    ///
    /// # Safety
    /// AVX2 and FMA must be available; rows `a + r * rs` (r < 6) valid for `kc` steps of `astep`
    /// bytes, B for `kc` rows of 16 values `bstep` bytes apart.
    fn loop_6x16,
    rows [a0 = 0, a3 = 3],
    step [
        step_6x16!(),
    ]
}

/// The 6 x 16 tile in one block: accumulators zeroed, [`step_6x16`] `kc` times, then the
/// write-back of [`write_back`] for a whole tile of a row-major C with alpha 1, in registers:
/// `y = acc`, `y = fma(beta, C, y)` (`flags & 1`: beta is not 0), `y + bias` (`flags & 2`),
/// `max(y, 0)` (`flags & 4`), stored to the six rows `c + r * ldc`. The same instructions, in
/// the same operand order, as [`write_back`]'s intrinsics: the same bits.
///
/// # Safety
/// AVX2 and FMA must be available; A and B as for [`loop_6x16`]; C valid for 6 rows of 16
/// values `ldc` bytes apart; `beta` readable; `bias` valid for 16 values when `flags & 2`.
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn fused_6x16(
    kc: usize,
    a: *const f32,
    rs: usize,
    astep: usize,
    b: *const f32,
    bstep: usize,
    c: *mut f32,
    ldc: usize,
    beta: *const f32,
    bias: *const f32,
    flags: usize,
) {
    let a3 = a.wrapping_byte_add(3 * rs);
    // SAFETY: reads A, B, beta and bias and writes the tile of C as the caller vouches for.
    unsafe {
        std::arch::asm!(
            "vxorps ymm0, ymm0, ymm0",
            "vxorps ymm1, ymm1, ymm1",
            "vxorps ymm2, ymm2, ymm2",
            "vxorps ymm3, ymm3, ymm3",
            "vxorps ymm4, ymm4, ymm4",
            "vxorps ymm5, ymm5, ymm5",
            "vxorps ymm6, ymm6, ymm6",
            "vxorps ymm7, ymm7, ymm7",
            "vxorps ymm8, ymm8, ymm8",
            "vxorps ymm9, ymm9, ymm9",
            "vxorps ymm10, ymm10, ymm10",
            "vxorps ymm11, ymm11, ymm11",
            "test {k}, {k}",
            "jz 3f",
            ".p2align 5",
            "2:",
            step_6x16!(),
            "add {a0}, {astep}",
            "add {a3}, {astep}",
            "add {b}, {bstep}",
            "dec {k}",
            "jnz 2b",
            "3:",
            // The rows of C: {a0} = row 0, {a3} = row 3 (A's pointers are done with).
            "mov {a0}, {c}",
            "lea {a3}, [{c} + {ldc} * 2]",
            "add {a3}, {ldc}",
            "test {flags}, 1",
            "jz 4f",
            "vbroadcastss ymm12, dword ptr [{beta}]",
            "vfmadd231ps ymm0, ymm12, [{a0}]",
            "vfmadd231ps ymm1, ymm12, [{a0} + 32]",
            "vfmadd231ps ymm2, ymm12, [{a0} + {ldc}]",
            "vfmadd231ps ymm3, ymm12, [{a0} + {ldc} + 32]",
            "vfmadd231ps ymm4, ymm12, [{a0} + {ldc} * 2]",
            "vfmadd231ps ymm5, ymm12, [{a0} + {ldc} * 2 + 32]",
            "vfmadd231ps ymm6, ymm12, [{a3}]",
            "vfmadd231ps ymm7, ymm12, [{a3} + 32]",
            "vfmadd231ps ymm8, ymm12, [{a3} + {ldc}]",
            "vfmadd231ps ymm9, ymm12, [{a3} + {ldc} + 32]",
            "vfmadd231ps ymm10, ymm12, [{a3} + {ldc} * 2]",
            "vfmadd231ps ymm11, ymm12, [{a3} + {ldc} * 2 + 32]",
            "4:",
            "test {flags}, 2",
            "jz 5f",
            "vmovups ymm12, [{bias}]",
            "vmovups ymm13, [{bias} + 32]",
            "vaddps ymm0, ymm0, ymm12",
            "vaddps ymm1, ymm1, ymm13",
            "vaddps ymm2, ymm2, ymm12",
            "vaddps ymm3, ymm3, ymm13",
            "vaddps ymm4, ymm4, ymm12",
            "vaddps ymm5, ymm5, ymm13",
            "vaddps ymm6, ymm6, ymm12",
            "vaddps ymm7, ymm7, ymm13",
            "vaddps ymm8, ymm8, ymm12",
            "vaddps ymm9, ymm9, ymm13",
            "vaddps ymm10, ymm10, ymm12",
            "vaddps ymm11, ymm11, ymm13",
            "5:",
            "test {flags}, 4",
            "jz 6f",
            "vxorps ymm12, ymm12, ymm12",
            "vmaxps ymm0, ymm0, ymm12",
            "vmaxps ymm1, ymm1, ymm12",
            "vmaxps ymm2, ymm2, ymm12",
            "vmaxps ymm3, ymm3, ymm12",
            "vmaxps ymm4, ymm4, ymm12",
            "vmaxps ymm5, ymm5, ymm12",
            "vmaxps ymm6, ymm6, ymm12",
            "vmaxps ymm7, ymm7, ymm12",
            "vmaxps ymm8, ymm8, ymm12",
            "vmaxps ymm9, ymm9, ymm12",
            "vmaxps ymm10, ymm10, ymm12",
            "vmaxps ymm11, ymm11, ymm12",
            "6:",
            "vmovups [{a0}], ymm0",
            "vmovups [{a0} + 32], ymm1",
            "vmovups [{a0} + {ldc}], ymm2",
            "vmovups [{a0} + {ldc} + 32], ymm3",
            "vmovups [{a0} + {ldc} * 2], ymm4",
            "vmovups [{a0} + {ldc} * 2 + 32], ymm5",
            "vmovups [{a3}], ymm6",
            "vmovups [{a3} + 32], ymm7",
            "vmovups [{a3} + {ldc}], ymm8",
            "vmovups [{a3} + {ldc} + 32], ymm9",
            "vmovups [{a3} + {ldc} * 2], ymm10",
            "vmovups [{a3} + {ldc} * 2 + 32], ymm11",
            k = inout(reg) kc => _,
            a0 = inout(reg) a => _,
            a3 = inout(reg) a3 => _,
            b = inout(reg) b => _,
            rs = in(reg) rs,
            astep = in(reg) astep,
            bstep = in(reg) bstep,
            c = in(reg) c,
            ldc = in(reg) ldc,
            beta = in(reg) beta,
            bias = in(reg) bias,
            flags = in(reg) flags,
            out("ymm0") _,
            out("ymm1") _,
            out("ymm2") _,
            out("ymm3") _,
            out("ymm4") _,
            out("ymm5") _,
            out("ymm6") _,
            out("ymm7") _,
            out("ymm8") _,
            out("ymm9") _,
            out("ymm10") _,
            out("ymm11") _,
            out("ymm12") _,
            out("ymm13") _,
            out("ymm14") _,
            out("ymm15") _,
            options(nostack),
        );
    }
}

inner_loop! {
    /// The 12 x 8 inner loop: accumulators in ymm0-11 (row r in ymm r), B in ymm12, the
    /// broadcasts in ymm13-15. Strides in bytes.
    ///
    /// # Safety
    /// AVX2 and FMA must be available; rows `a + r * rs` (r < 12) valid for `kc` steps of `astep`
    /// bytes, B for `kc` rows of 8 values `bstep` bytes apart.
    fn loop_12x8,
    rows [a0 = 0, a3 = 3, a6 = 6, a9 = 9],
    step [
        "vmovups ymm12, [{b}]",
        "vbroadcastss ymm13, dword ptr [{a0}]",
        "vfmadd231ps ymm0, ymm13, ymm12",
        "vbroadcastss ymm14, dword ptr [{a0} + {rs}]",
        "vfmadd231ps ymm1, ymm14, ymm12",
        "vbroadcastss ymm15, dword ptr [{a0} + {rs} * 2]",
        "vfmadd231ps ymm2, ymm15, ymm12",
        "vbroadcastss ymm13, dword ptr [{a3}]",
        "vfmadd231ps ymm3, ymm13, ymm12",
        "vbroadcastss ymm14, dword ptr [{a3} + {rs}]",
        "vfmadd231ps ymm4, ymm14, ymm12",
        "vbroadcastss ymm15, dword ptr [{a3} + {rs} * 2]",
        "vfmadd231ps ymm5, ymm15, ymm12",
        "vbroadcastss ymm13, dword ptr [{a6}]",
        "vfmadd231ps ymm6, ymm13, ymm12",
        "vbroadcastss ymm14, dword ptr [{a6} + {rs}]",
        "vfmadd231ps ymm7, ymm14, ymm12",
        "vbroadcastss ymm15, dword ptr [{a6} + {rs} * 2]",
        "vfmadd231ps ymm8, ymm15, ymm12",
        "vbroadcastss ymm13, dword ptr [{a9}]",
        "vfmadd231ps ymm9, ymm13, ymm12",
        "vbroadcastss ymm14, dword ptr [{a9} + {rs}]",
        "vfmadd231ps ymm10, ymm14, ymm12",
        "vbroadcastss ymm15, dword ptr [{a9} + {rs} * 2]",
        "vfmadd231ps ymm11, ymm15, ymm12",
    ]
}

/// The write-back of [`kernel`]: row-major tiles with vector loads and stores, transposed ones
/// (`c_cs != 1`) element by element with the same arithmetic ([`super::write_back_elements`]).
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
                // SAFETY: `lanes` holds 8 values; row r < rows of the tile lies within C.
                unsafe {
                    _mm256_storeu_ps(lanes.as_mut_ptr(), *x);
                    super::write_back_elements(t, r, 8 * v, &lanes);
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
