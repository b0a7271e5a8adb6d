//! The compositing inputs of the volume benchmarks (`volume.rs`, `volume_packed.rs`, each with
//! `mod composite_data;`).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Per-sample inputs of the compositing kernels, and per-ray output gradients.
pub struct Data {
    pub sigmas: Vec<f32>,
    pub rgbs: Vec<f32>,
    pub deltas: Vec<f32>,
    pub t: Vec<f32>,
    pub grad_rgb: Vec<f32>,
    pub grad_depth: Vec<f32>,
}

/// Rays of `lens[r]` samples each in [2, 6] with steps `step`: sample `i` of a ray at
/// `t = 2 + step (i + 1/2)`. Drawn from `rng` in this order: densities uniform in [0, 10) (as a
/// ReLU head puts out), colours in [0, 1), the steps jittered by a factor in [0.5, 1.5), then
/// dL/dC in [-1, 1) (3 a ray) and dL/dD in [-1, 1).
pub fn data(rng: &mut ChaCha8Rng, lens: &[u32], step: f32) -> Data {
    let rays = lens.len();
    let n = lens.iter().map(|&l| l as usize).sum::<usize>();
    let mut t = Vec::with_capacity(n);
    for &len in lens {
        t.extend((0..len).map(|i| 2.0 + step * (i as f32 + 0.5)));
    }
    Data {
        sigmas: (0..n).map(|_| rng.gen_range(0.0..10.0f32)).collect(),
        rgbs: (0..3 * n).map(|_| rng.gen_range(0.0..1.0)).collect(),
        deltas: (0..n).map(|_| step * rng.gen_range(0.5..1.5)).collect(),
        t,
        grad_rgb: (0..3 * rays).map(|_| rng.gen_range(-1.0..1.0)).collect(),
        grad_depth: (0..rays).map(|_| rng.gen_range(-1.0..1.0)).collect(),
    }
}
