//! The portable micro-kernel: plain Rust, no intrinsics, an `MR x NR` tile of C in an array of
//! accumulators. Each element is summed over k in order from zero with `f32::mul_add` (one
//! rounding per step, as the FMA instructions of the vector paths), then written back by
//! [`super::finish`] (through [`super::write_back_elements`]): the results are bit-identical
//! to every other path's.
//!
//! (The compiler may vectorise the inner loop over the `NR` columns; that changes no bit, each
//! lane doing the same fused multiply-adds.)

use super::Tile;

/// One tile: `C = epi(alpha A B + beta C)` as [`Tile`] describes it.
///
/// # Safety
/// The tile's pointers must be valid as [`Tile`] documents, `1 <= rows <= MR`,
/// `1 <= cols <= NR`.
pub(super) unsafe fn kernel<const MR: usize, const NR: usize>(t: &Tile<'_>) {
    let (kc, rows, cols) = (t.kc, t.rows, t.cols);
    debug_assert!((1..=MR).contains(&rows) && (1..=NR).contains(&cols));
    let a_rs = if t.packed_a { 1 } else { t.a_rs };
    let a_ps = if t.packed_a { MR } else { t.a_ps };
    let ap: [*const f32; MR] = std::array::from_fn(|r| t.a.wrapping_add(r.min(rows - 1) * a_rs));
    let mut acc = [[0.0f32; NR]; MR];
    let (mut off, mut pb) = (0, t.b);
    for _ in 0..kc {
        // SAFETY: the caller guarantees kc steps of A (rows < rows; later rows repeat the last)
        // and of B (NR values per step when `b_full`, else `cols`).
        let bv: [f32; NR] = unsafe {
            if t.b_full {
                std::ptr::read_unaligned(pb.cast::<[f32; NR]>())
            } else {
                std::array::from_fn(|j| if j < cols { *pb.add(j) } else { 0.0 })
            }
        };
        for (r, row) in acc.iter_mut().enumerate() {
            // SAFETY: as above.
            let av = unsafe { *ap[r].add(off) };
            for (x, &b) in row.iter_mut().zip(&bv) {
                *x = av.mul_add(b, *x);
            }
        }
        off += a_ps;
        pb = pb.wrapping_add(t.b_ps);
    }
    for (r, row) in acc.iter().enumerate().take(rows) {
        // SAFETY: row r < rows of the tile lies within C.
        unsafe { super::write_back_elements(t, r, 0, row) };
    }
}
