//! The per-point hash-grid corners both hash-grid reference tests check the kernels against
//! (`mod hashgrid_common;` in each).

use encoding::HashGrid;

const PRIME_Y: u32 = 2_654_435_761;
const PRIME_Z: u32 = 805_459_861;

/// Per point and level: `(table index, weight)` of the 8 corners, by the definition in the
/// docs of [`HashGrid`]; the weight in f32 as `(w_x w_y) w_z`.
pub fn corners(g: &HashGrid, l: usize, xr: &[f32]) -> [(usize, f32); 8] {
    let b = g.aabb();
    let n = g.level_resolution(l);
    let t = 1u32 << g.config().log2_table_size;
    let mut cell = [0u32; 3];
    let mut frac = [0.0f32; 3];
    for a in 0..3 {
        let u = ((xr[a] - b.min()[a]) * (1.0 / (b.max()[a] - b.min()[a]))).clamp(0.0, 1.0);
        let p = u * n as f32;
        cell[a] = (p.floor() as u32).min(n - 1);
        frac[a] = p - cell[a] as f32;
    }
    std::array::from_fn(|c| {
        let v = [
            cell[0] + (c & 1) as u32,
            cell[1] + ((c >> 1) & 1) as u32,
            cell[2] + (c >> 2) as u32,
        ];
        let idx = if g.level_is_dense(l) {
            let s = n as usize + 1;
            v[0] as usize + s * v[1] as usize + s * s * v[2] as usize
        } else {
            ((v[0] ^ v[1].wrapping_mul(PRIME_Y) ^ v[2].wrapping_mul(PRIME_Z)) & (t - 1)) as usize
        };
        let w1 = |d: usize, bit: usize| if bit == 1 { frac[d] } else { 1.0 - frac[d] };
        (idx, w1(0, c & 1) * w1(1, (c >> 1) & 1) * w1(2, c >> 2))
    })
}
