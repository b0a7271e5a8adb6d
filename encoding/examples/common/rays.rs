//! Points along random rays through a box, in ray order (as a training step orders its
//! samples): the inputs of `examples/hashgrid_paths.rs` and of the `encoding_fast` bench in
//! `benches` (each includes this file with `#[path]`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The box the points lie in.
pub const BOX: [[f32; 3]; 2] = [[-1.5; 3], [1.5; 3]];

/// `rays` random lines through [`BOX`] (a uniform point inside, a uniform direction), each
/// clipped to the box and sampled at `samples` evenly spaced midpoints: `[rays * samples, 3]`
/// in ray order.
pub fn ray_points(rays: usize, samples: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pts = Vec::with_capacity(rays * samples * 3);
    for _ in 0..rays {
        let o: [f32; 3] = std::array::from_fn(|a| rng.gen_range(BOX[0][a]..BOX[1][a]));
        let d = loop {
            let v: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0f32..1.0));
            let r2 = v.iter().map(|c| c * c).sum::<f32>();
            if r2 > 1e-4 && r2 <= 1.0 {
                break v.map(|c| c / r2.sqrt());
            }
        };
        // Slab intersection of o + t d with the box (o is inside, so t0 < 0 < t1).
        let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
        for a in 0..3 {
            if d[a].abs() > 1e-9 {
                let (ta, tb) = ((BOX[0][a] - o[a]) / d[a], (BOX[1][a] - o[a]) / d[a]);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        for s in 0..samples {
            let t = t0 + (t1 - t0) * (s as f32 + 0.5) / samples as f32;
            for a in 0..3 {
                pts.push((o[a] + t * d[a]).clamp(BOX[0][a], BOX[1][a]));
            }
        }
    }
    pts
}
