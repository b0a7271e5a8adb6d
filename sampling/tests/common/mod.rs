//! Shared by the sampling tests: the seeded generator, the cube, random occupancy grids and
//! the candidate loop of the brute-force marchers.
#![allow(dead_code)]

use camera::Aabb;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{MarchConfig, OccupancyGrid};

/// A ChaCha8 generator seeded with `seed`.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The box [-1, 1]^3.
pub fn cube() -> Aabb {
    Aabb::new([-1.0; 3], [1.0; 3]).unwrap()
}

/// A grid of `r`^3 cells over [`cube`] at threshold 0.1, drawn from [`rng`]`(seed)`: each
/// cell dense with probability `p`, with density `density(rng)`, and 0 otherwise.
pub fn random_grid(
    r: usize,
    p: f64,
    seed: u64,
    mut density: impl FnMut(&mut ChaCha8Rng) -> f32,
) -> OccupancyGrid {
    let mut g = rng(seed);
    let d = (0..r * r * r)
        .map(|_| if g.gen_bool(p) { density(&mut g) } else { 0.0 })
        .collect();
    OccupancyGrid::from_densities(cube(), r, d, 0.1).unwrap()
}

/// `MarchConfig::new(near, far, step)` with jittered offsets.
pub fn jittered(near: f32, far: f32, step: f32) -> MarchConfig {
    MarchConfig {
        jitter: true,
        ..MarchConfig::new(near, far, step)
    }
}

/// One ray's samples by testing every candidate: of `t_k = t_lo + (k + u) step` in
/// `[t_lo, t_hi)`, where `[t_lo, t_hi]` is the box hit `[t_near, t_far]` clipped to
/// `[cfg.near, cfg.far]`, the first `cfg.max_samples_per_ray` for which `occupied(t_k)`.
pub fn occupied_candidates(
    t_near: f32,
    t_far: f32,
    u: f32,
    cfg: &MarchConfig,
    mut occupied: impl FnMut(f32) -> bool,
) -> Vec<f32> {
    let (t_lo, t_hi) = (t_near.max(cfg.near), t_far.min(cfg.far));
    let mut kept = Vec::new();
    let mut k = 0u64;
    while t_lo < t_hi && kept.len() < cfg.max_samples_per_ray {
        let t = t_lo + (k as f32 + u) * cfg.step;
        if t >= t_hi {
            break;
        }
        if occupied(t) {
            kept.push(t);
        }
        k += 1;
    }
    kept
}
