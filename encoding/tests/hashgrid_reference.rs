//! The blocked hash-grid kernels against straightforward per-point references written here:
//! an `f64` one (agreement to ~1e-6) and an `f32` one with the documented operation order
//! (agreement to the last bit), over several configs, ray-ordered and random points, points
//! outside the box and row counts that are not a multiple of the block size.

use camera::Aabb;
use encoding::{huge_page_buffer, Encoding, HashGrid, HashGridConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod hashgrid_common;
use hashgrid_common::corners;

/// Reference forward: f32 in the documented order (`exact`) or f64 (`!exact`).
fn reference_forward(g: &HashGrid, x: &[f32], exact: bool) -> Vec<f64> {
    let f = g.config().features_per_level;
    let p = g.params();
    let mut out = Vec::new();
    for xr in x.chunks(3) {
        for l in 0..g.num_levels() {
            let cs = corners(g, l, xr);
            for k in 0..f {
                let (mut a32, mut a64) = (0.0f32, 0.0f64);
                for &(i, w) in &cs {
                    let e = p[g.level_offset(l) + i * f + k];
                    a32 += w * e;
                    a64 += w as f64 * e as f64;
                }
                out.push(if exact { a32 as f64 } else { a64 });
            }
        }
    }
    out
}

/// Reference parameter gradient in f64: `sum over points, corners of w * g`.
fn reference_backward(g: &HashGrid, x: &[f32], go: &[f32]) -> Vec<f64> {
    let f = g.config().features_per_level;
    let od = g.output_dim();
    let mut gp = vec![0.0f64; g.num_params()];
    for (xr, gr) in x.chunks(3).zip(go.chunks(od)) {
        for l in 0..g.num_levels() {
            for (i, w) in corners(g, l, xr) {
                for k in 0..f {
                    gp[g.level_offset(l) + i * f + k] += w as f64 * gr[l * f + k] as f64;
                }
            }
        }
    }
    gp
}

/// A grid with tables uniform in [-1, 1] (so outputs are of order 1).
fn grid(cfg: HashGridConfig, seed: u64) -> HashGrid {
    let mut g =
        HashGrid::new(cfg, Aabb::new([-1.0, -2.0, -0.5], [1.0, 1.0, 1.5]).unwrap()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for p in g.params_mut() {
        *p = rng.gen_range(-1.0..1.0);
    }
    g
}

/// `rays` random segments of `samples` consecutive points (some leaving the box), then
/// `extra` uniform points, some outside the box.
fn points(rays: usize, samples: usize, extra: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = Vec::new();
    for _ in 0..rays {
        let o: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.2..1.2));
        let d: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-0.05..0.05));
        for s in 0..samples {
            x.extend((0..3).map(|a| o[a] + s as f32 * d[a]));
        }
    }
    x.extend((0..3 * extra).map(|_| rng.gen_range(-2.5f32..2.5)));
    x
}

fn configs() -> Vec<HashGridConfig> {
    let base = HashGridConfig {
        levels: 6,
        log2_table_size: 12,
        features_per_level: 2,
        base_resolution: 3,
        finest_resolution: 200,
        seed: 0,
    };
    vec![
        base,
        HashGridConfig {
            features_per_level: 1,
            ..base
        },
        HashGridConfig {
            features_per_level: 4,
            levels: 3,
            ..base
        },
        HashGridConfig {
            features_per_level: 8,
            levels: 2,
            finest_resolution: 7,
            ..base
        },
    ]
}

#[test]
fn forward_equals_the_per_point_reference() {
    for (ci, cfg) in configs().into_iter().enumerate() {
        let g = grid(cfg, ci as u64);
        // 61 rays x 40 samples + 133 random: 2,573 rows (not a multiple of any block size).
        let x = points(61, 40, 133, 10 + ci as u64);
        let y = g.encode(&x).unwrap();
        let exact = reference_forward(&g, &x, true);
        let wide = reference_forward(&g, &x, false);
        assert_eq!(y.len(), exact.len());
        for (i, (&a, (&e, &w))) in y.iter().zip(exact.iter().zip(&wide)).enumerate() {
            assert_eq!(a.to_bits(), (e as f32).to_bits(), "cfg {ci} output {i}");
            assert!(
                (a as f64 - w).abs() <= 1e-6,
                "cfg {ci} output {i}: {a} vs {w}"
            );
        }
    }
}

#[test]
fn backward_params_equals_the_per_point_reference() {
    for (ci, cfg) in configs().into_iter().enumerate() {
        let g = grid(cfg, ci as u64);
        let x = points(61, 40, 133, 20 + ci as u64);
        let n = x.len() / 3;
        let mut rng = ChaCha8Rng::seed_from_u64(30 + ci as u64);
        // Some rows entirely zero (skipped by the kernel), the rest uniform in [-1, 1].
        let go: Vec<f32> = (0..n * g.output_dim())
            .map(|i| {
                if (i / g.output_dim()) % 7 == 3 {
                    0.0
                } else {
                    rng.gen_range(-1.0..1.0)
                }
            })
            .collect();
        let mut gp = vec![0.5f32; g.num_params()];
        g.backward(&x, &go, None, &mut gp).unwrap();
        let want = reference_backward(&g, &x, &go);
        let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for (i, (&a, &w)) in gp.iter().zip(&want).enumerate() {
            // Added into 0.5; f32 sums of up to ~100 terms of order 1.
            assert!(
                (a as f64 - 0.5 - w).abs() <= 1e-6 * scale * 8.0,
                "cfg {ci} param {i}: {a} vs {}",
                w + 0.5
            );
        }
    }
}

#[test]
fn huge_page_buffer_is_zeroed_with_the_asked_length() {
    for len in [0, 5, 3 << 20] {
        let v = huge_page_buffer(len);
        assert_eq!(v.len(), len);
        assert!(v.iter().all(|&x| x == 0.0));
    }
}
