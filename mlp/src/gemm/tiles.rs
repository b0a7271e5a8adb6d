//! Tiny-width products (C at most [`SMALL_N`] wide) for the AVX2, NEON and scalar families, on
//! their micro-kernels ([`super::Kern`]) fed with unpacked operands: the same loops for every
//! family, the tile sizes and the kernel given by the caller. (The AVX-512 family has its own,
//! `small.rs`, whose tiles cover all of C's width at once.)
//!
//! - [`nn`]: `C = epi(alpha A B + beta C)`, A row-major where it lies (any row stride, `k <=
//!   SMALL_K`), B a dense zero-padded `[k, ldb]` copy (`ldb` a multiple of NR): per block of
//!   rows (in L1), per column panel of NR, tiles of MR rows broadcast straight from A's rows.
//! - [`tn`]: `C = alpha H^T G + beta C` (the weight gradient `dW = h^T g`), both read where they
//!   lie, in blocks of 256 rows of H and G (the blocked path's K blocks), each added into C as
//!   the blocked path does (`beta` for the first block, 1 after). G's columns are in vectors;
//!   when C is much taller than wide (`m > n`, `n <= 8`) the kernel computes `C^T = G^T H`
//!   instead and writes it back transposed, element by element. (Used for C at most 16 wide
//!   or that tall: wider weight gradients measured faster on the blocked path, whose packed
//!   panels stream from L1 where these strided rows of H and G, 256 B apart, do not.)
//!
//! Every element is summed as on the blocked path (over k in order from zero within a K block
//! of 256, then `fma(beta, C, sum)`): bit-identical to it, and to the other families.

use super::{Epilogue, Kern, MatRef, NnArgs, Tile, TnArgs, KC};

/// The widest C (columns) handled by the tiny-width kernels.
pub(super) const SMALL_N: usize = 64;
/// The longest inner dimension of `nn` (one K block of the blocked path, so the sums match).
pub(super) const SMALL_K: usize = 256;
/// Rows of A per block of [`nn`] (their k values stay in L1 over the column panels).
const NN_BLOCK: usize = 48;

/// Whether `C = A B` with these views takes the tiny-width `nn`: A row-major (unit column
/// stride), k and n small.
pub(super) fn nn_applies(a: &MatRef<'_>, n: usize) -> bool {
    a.col_stride == 1 && a.cols <= SMALL_K && n <= SMALL_N && n > 0
}

/// Whether `C = A B` takes the tiny-width `tn`: A is the transpose of a row-major matrix, B
/// row-major, C at most `SMALL_N` wide and `SMALL_N` tall.
pub(super) fn tn_applies(a: &MatRef<'_>, b: &MatRef<'_>) -> bool {
    a.row_stride == 1
        && b.col_stride == 1
        && a.rows <= SMALL_N
        && b.cols <= SMALL_N
        && a.rows > 0
        && b.cols > 0
}

/// Whether [`tn`] computes `C^T` (H's columns in vectors) for a C of `m x n`.
pub(super) fn tn_transposed(m: usize, n: usize) -> bool {
    m > n && n <= 8
}

/// Copies B: [k, n] (any strides) into `dst` as `[k, ldb]` row-major, zero-padded.
pub(super) fn pack_dense(b: &MatRef<'_>, ldb: usize, dst: &mut [f32]) {
    for (p, row) in dst.chunks_exact_mut(ldb).take(b.rows).enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = if j < b.cols { b.at(p, j) } else { 0.0 };
        }
    }
}

/// `C[..m, ..n] = epi(alpha A B + beta C)` as [`NnArgs`] describes it.
///
/// # Safety
/// `kern` must be runnable on this CPU and take tiles of `MR x NR`; the regions must be valid
/// as described, `ldb` a multiple of NR at least n, the bias (if any) n long.
pub(super) unsafe fn nn<const MR: usize, const NR: usize>(kern: Kern, args: &NnArgs<'_>) {
    let (m, n) = (args.m, args.n);
    let block = NN_BLOCK.next_multiple_of(MR);
    for ib in (0..m).step_by(block) {
        let rows_b = block.min(m - ib);
        for j0 in (0..n).step_by(NR) {
            let e = args.epi.offset(j0);
            for i0 in (ib..ib + rows_b).step_by(MR) {
                let t = Tile {
                    kc: args.k,
                    a: args.a.wrapping_add(i0 * args.lda),
                    a_rs: args.lda,
                    a_ps: 1,
                    packed_a: false,
                    b: args.b.wrapping_add(j0),
                    b_ps: args.ldb,
                    b_full: true,
                    c: args.c.wrapping_add(i0 * args.ldc + j0),
                    c_rs: args.ldc,
                    c_cs: 1,
                    rows: MR.min(ib + rows_b - i0),
                    cols: NR.min(n - j0),
                    alpha: args.alpha,
                    beta: args.beta,
                    epi: e,
                };
                // SAFETY: the tile's rows of A, its columns of the padded B (ldb >= j0 + NR) and
                // its part of C lie within the regions the caller vouches for.
                unsafe { kern(&t) };
            }
        }
    }
}

/// `C = alpha H^T G + beta C` as [`TnArgs`] describes it. `MR x NR` must be the tiles of
/// `kern`, chosen for the side in vectors (n, or m when [`tn_transposed`]).
///
/// # Safety
/// `kern` must be runnable on this CPU; the regions must be valid as described.
pub(super) unsafe fn tn<const MR: usize, const NR: usize>(kern: Kern, args: &TnArgs) {
    let (m, k, n) = (args.m, args.k, args.n);
    let transposed = tn_transposed(m, n);
    // S: the side broadcast (rows of the kernel's tile), V: the side in vectors.
    let (h, ldh, g, ldg) = (args.h, args.ldh, args.g, args.ldg);
    let (s_ptr, lds, ws, v_ptr, ldv, wv) = if transposed {
        (g, ldg, n, h, ldh, m)
    } else {
        (h, ldh, m, g, ldg, n)
    };
    // Element (s, v) of the kernel's product lies at c + s * cs_s + v * cs_v.
    let (cs_s, cs_v) = if transposed { (1, n) } else { (n, 1) };
    for k0 in (0..k).step_by(KC) {
        let kc = KC.min(k - k0);
        let beta_blk = if k0 == 0 { args.beta } else { 1.0 };
        for s0 in (0..ws).step_by(MR) {
            for v0 in (0..wv).step_by(NR) {
                let t = Tile {
                    kc,
                    a: s_ptr.wrapping_add(k0 * lds + s0),
                    a_rs: 1,
                    a_ps: lds,
                    packed_a: false,
                    b: v_ptr.wrapping_add(k0 * ldv + v0),
                    b_ps: ldv,
                    b_full: v0 + NR <= wv,
                    c: args.c.wrapping_add(s0 * cs_s + v0 * cs_v),
                    c_rs: cs_s,
                    c_cs: cs_v,
                    rows: MR.min(ws - s0),
                    cols: NR.min(wv - v0),
                    alpha: args.alpha,
                    beta: beta_blk,
                    epi: Epilogue::default(),
                };
                // SAFETY: rows k0 .. k0 + kc of H and G, the tile's columns of each (B read
                // NR wide only when those columns exist), and its part of C lie within the
                // regions the caller vouches for.
                unsafe { kern(&t) };
            }
        }
    }
}
