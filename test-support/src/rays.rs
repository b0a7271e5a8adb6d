//! Samples along one ray for the compositing tests and the stability study.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The samples of one ray of `n` samples with per-sample optical thickness `tau * f_i`
/// (`f_i` uniform in [0, 2], every 7th (index 3 mod 7) exactly 0), spacings `delta_i` around
/// `4 / n`, random colours in [0, 1), and sample distances at the midpoints of `[2, 6]`: the
/// rays of the volume stability study (`docs/stability.md`, part 4). Densities are capped at
/// `f32::MAX`.
#[derive(Clone, Debug, PartialEq)]
pub struct ThickRay {
    /// Samples on the ray.
    pub n: usize,
    /// Densities `sigma_i = tau f_i / delta_i`, `[n]`.
    pub sigmas: Vec<f32>,
    /// Spacings, `[n]`.
    pub deltas: Vec<f32>,
    /// Colours, `[n, 3]`.
    pub rgbs: Vec<f32>,
    /// Sample distances, `[n]`.
    pub t: Vec<f32>,
}

impl ThickRay {
    /// The ray for `tau`, `n` and the random stream of `seed`.
    ///
    /// ```
    /// let ray = test_support::rays::ThickRay::new(0.5, 14, 5);
    /// assert_eq!(ray.sigmas.len(), 14);
    /// assert_eq!((ray.sigmas[3], ray.sigmas[10]), (0.0, 0.0));
    /// assert!(ray.deltas.iter().all(|&d| (4.0 / 14.0 * 0.5..=4.0 / 14.0 * 1.5).contains(&d)));
    /// ```
    pub fn new(tau: f64, n: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let deltas: Vec<f32> = (0..n)
            .map(|_| (4.0 / n as f64 * rng.gen_range(0.5..1.5)) as f32)
            .collect();
        let sigmas = (0..n)
            .map(|i| {
                let f = if i % 7 == 3 {
                    0.0
                } else {
                    rng.gen_range(0.0..2.0)
                };
                (tau * f / deltas[i] as f64).min(f32::MAX as f64) as f32
            })
            .collect();
        let rgbs = (0..3 * n).map(|_| rng.gen_range(0.0..1.0)).collect();
        let t = (0..n)
            .map(|i| 2.0 + 4.0 * (i as f32 + 0.5) / n as f32)
            .collect();
        ThickRay {
            n,
            sigmas,
            deltas,
            rgbs,
            t,
        }
    }
}
