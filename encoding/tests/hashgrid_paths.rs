//! The hash grid on every kernel path this CPU supports (`simd::supported()`), against the
//! portable scalar path: forward outputs and parameter gradients bit for bit (the design
//! promises identical bits on every path), for dense and hashed levels, every `F`, block
//! tails, points on cell boundaries, on the box faces and outside the box, and 1 or 2
//! threads. Paths this CPU cannot run are printed (and must be refused with an error).

use camera::Aabb;
use encoding::{Encoding, Error, HashGrid, HashGridConfig};
use simd::Path;

mod hashgrid_common;
use hashgrid_common::corners;

/// A grid over `[-1, 2]^3` with levels of 3 to 40 cells (dense ones first, then hashed at
/// `T = 2^9`), tables set to deterministic values in `[-1, 1]` (the real init is tiny).
fn grid(features_per_level: usize) -> HashGrid {
    let cfg = HashGridConfig {
        levels: 5,
        log2_table_size: 9,
        features_per_level,
        base_resolution: 3,
        finest_resolution: 40,
        seed: 11,
    };
    let mut g = HashGrid::new(cfg, Aabb::new([-1.0; 3], [2.0; 3]).unwrap()).unwrap();
    for (i, p) in g.params_mut().iter_mut().enumerate() {
        *p = ((i * 7919 + 13) % 2001) as f32 / 1000.0 - 1.0;
    }
    assert!(
        g.level_is_dense(0) && !g.level_is_dense(4),
        "dense and hashed levels"
    );
    g
}

/// `n` points of `g`'s box: every fifth coordinate on a cell boundary of some level
/// (`min + 3 k / N_l`), some exactly on the faces, some outside the box (clamped), the rest
/// spread inside.
fn points(g: &HashGrid, n: usize) -> Vec<f32> {
    let (lo, hi) = (g.aabb().min(), g.aabb().max());
    (0..3 * n)
        .map(|i| {
            let a = i % 3;
            let ext = hi[a] - lo[a];
            match (i / 3) % 7 {
                0 => {
                    let l = (i / 7) % g.num_levels();
                    let res = g.level_resolution(l) as usize;
                    lo[a] + ext * ((i * 13) % (res + 1)) as f32 / res as f32
                }
                1 => [lo[a], hi[a]][i % 2],
                2 => lo[a] - 0.5 + 4.0 * ((i * 29) % 17) as f32 / 16.0,
                _ => lo[a] + ext * ((i * 37 + 11) % 1009) as f32 / 1008.0,
            }
        })
        .collect()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|f| f.to_bits()).collect()
}

/// Forward outputs, parameter gradients and dL/dx of `path` on `threads` threads.
fn run(g: &HashGrid, path: Path, x: &[f32], threads: usize) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let n = x.len() / 3;
        let od = g.output_dim();
        let mut y = vec![f32::NAN; n * od];
        g.forward_on(path, x, &mut y).unwrap();
        // Output gradients with some zero rows and zero levels (the skipped cases).
        let go: Vec<f32> = (0..n * od)
            .map(|i| match i % 11 {
                0 | 1 => 0.0,
                _ if (i / od) % 5 == 3 => 0.0,
                r => r as f32 * 0.21 - 1.1,
            })
            .collect();
        // Parameter gradients are added: start from values already there.
        let mut gp: Vec<f32> = (0..g.num_params()).map(|i| (i % 3) as f32 * 0.5).collect();
        let mut gx = vec![f32::NAN; x.len()];
        g.backward_on(path, x, &go, Some(&mut gx), &mut gp).unwrap();
        (bits(&y), bits(&gp), bits(&gx))
    })
}

fn note_untestable() {
    for p in simd::unsupported() {
        println!("hash grid paths: {p} not testable on this CPU");
    }
}

#[test]
fn every_supported_path_matches_scalar_bit_for_bit() {
    note_untestable();
    // Block tails (BLOCK = 64), several row tasks (2,048 rows each), and enough rows for
    // the parallel backward (4,096).
    let sizes = [1usize, 7, 63, 64, 65, 130, 2049, 4500];
    for f in [2usize, 1, 4, 8] {
        let g = grid(f);
        for &n in &sizes {
            if f != 2 && n > 200 {
                continue; // the other F use the scalar gather: the small sizes cover them
            }
            let x = points(&g, n);
            let want = run(&g, Path::Scalar, &x, 1);
            assert!(want
                .1
                .iter()
                .zip(0..)
                .any(|(&b, i)| b != ((i % 3) as f32 * 0.5).to_bits()));
            for path in simd::supported() {
                for threads in [1, 2] {
                    let got = run(&g, path, &x, threads);
                    assert!(
                        got.0 == want.0,
                        "{path} F {f} n {n} threads {threads}: forward"
                    );
                    assert!(
                        got.1 == want.1,
                        "{path} F {f} n {n} threads {threads}: params"
                    );
                    assert!(
                        got.2 == want.2,
                        "{path} F {f} n {n} threads {threads}: dL/dx"
                    );
                }
            }
        }
    }
}

/// The fast preset's grid (16 levels, T = 2^15, F = 2, base 16, finest 512): many hashed
/// levels with collisions, points along lines as a training step orders them.
#[test]
fn fast_preset_grid_matches_scalar_bit_for_bit() {
    note_untestable();
    let cfg = HashGridConfig {
        levels: 16,
        log2_table_size: 15,
        features_per_level: 2,
        base_resolution: 16,
        finest_resolution: 512,
        seed: 2,
    };
    let g = HashGrid::new(cfg, Aabb::new([-1.5; 3], [1.5; 3]).unwrap()).unwrap();
    let n = 3000;
    let x: Vec<f32> = (0..n)
        .flat_map(|i| {
            let (ray, s) = (i / 30, (i % 30) as f32 / 29.0);
            let o = [-1.4 + 0.027 * ray as f32, -1.3 + 0.011 * ray as f32, -1.45];
            [o[0] + 2.6 * s, o[1] + 1.9 * s, o[2] + 2.9 * s]
        })
        .collect();
    let want = run(&g, Path::Scalar, &x, 2);
    for path in simd::supported() {
        assert!(run(&g, path, &x, 2) == want, "{path}");
    }
}

#[test]
fn the_trait_runs_the_active_path() {
    let g = grid(2);
    let x = points(&g, 100);
    let mut a = vec![0.0; 100 * g.output_dim()];
    let mut b = a.clone();
    g.forward(&x, &mut a).unwrap();
    g.forward_on(simd::active(), &x, &mut b).unwrap();
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn unsupported_paths_are_errors() {
    note_untestable();
    let g = grid(2);
    let x = points(&g, 3);
    let mut y = vec![0.0; 3 * g.output_dim()];
    let mut gp = vec![0.0; g.num_params()];
    for path in simd::unsupported() {
        let e = g.forward_on(path, &x, &mut y).unwrap_err();
        assert!(matches!(e, Error::UnsupportedPath { path: p, .. } if p == path));
        assert!(e.to_string().contains("supported here: scalar"), "{e}");
        let e = g.backward_on(path, &x, &y, None, &mut gp).unwrap_err();
        assert!(matches!(e, Error::UnsupportedPath { .. }));
    }
    for path in simd::supported() {
        g.forward_on(path, &x, &mut y).unwrap();
    }
}

/// The parameter backward skips a level of a 64-row block whose output gradients are all
/// zero, and prefetches the next level it does not skip: with levels zero everywhere, levels
/// zero in some blocks only and blocks zero on every level, every path must still add
/// exactly what a per-point f32 loop adds (points in order, corners in order, `row += w g`).
#[test]
fn backward_skipping_zero_levels_and_blocks_matches_a_per_point_loop() {
    note_untestable();
    let cfg = HashGridConfig {
        levels: 7,
        log2_table_size: 15,
        features_per_level: 2,
        base_resolution: 4,
        finest_resolution: 300,
        seed: 5,
    };
    let g = HashGrid::new(cfg, Aabb::new([-1.0; 3], [2.0; 3]).unwrap()).unwrap();
    // Over 4,096 rows: the parallel backward (levels in groups, one per thread) runs.
    let n = 64 * 70 + 21;
    let x = points(&g, n);
    let od = g.output_dim();
    let go: Vec<f32> = (0..n * od)
        .map(|i| {
            let (row, l) = (i / od, (i % od) / 2);
            let block = row / 64;
            let zero = l == 1 // a level zero everywhere
                || l == 4 && block % 2 == 0 // a level zero in some blocks
                || block == 3 // a block zero on every level
                || (l == 6 && row % 3 == 0); // single rows of a level
            if zero {
                0.0
            } else {
                ((i * 7 + 3) % 17) as f32 * 0.125 - 1.0
            }
        })
        .collect();
    let start: Vec<f32> = (0..g.num_params()).map(|i| 0.25 + (i % 5) as f32).collect();
    let mut want = start.clone();
    for (xr, gr) in x.chunks(3).zip(go.chunks(od)) {
        for l in 0..g.num_levels() {
            for (idx, w) in corners(&g, l, xr) {
                for k in 0..2 {
                    want[g.level_offset(l) + idx * 2 + k] += w * gr[l * 2 + k];
                }
            }
        }
    }
    let want = bits(&want);
    for path in simd::supported() {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut gp = start.clone();
            pool.install(|| g.backward_on(path, &x, &go, None, &mut gp))
                .unwrap();
            assert!(bits(&gp) == want, "{path}, {threads} threads");
        }
    }
}
