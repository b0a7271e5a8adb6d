//! Benchmarks of the fast encodings: the hash grid (Instant-NGP's default: 16 levels, F = 2,
//! T = 2^19, base 16, finest 2048) forward and backward, and spherical harmonics (4 bands),
//! on 2^18 points (about a fast-preset training step's samples).
//!
//! `cargo bench -p benches --bench encoding_fast`. Throughput is in points per second.

use criterion::{black_box, criterion_main, Criterion, Throughput};
use encoding::{Encoding, HashGrid, HashGridConfig, SphericalHarmonics};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

const ROWS: usize = 1 << 18;

/// Seeded values in [lo, hi).
fn uniform(n: usize, lo: f32, hi: f32, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

fn bench_fast(c: &mut Criterion) {
    let mut group = c.benchmark_group("encoding_fast");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1))
        .throughput(Throughput::Elements(ROWS as u64));

    let grid = HashGrid::new(HashGridConfig::default(), [[-1.5; 3], [1.5; 3]]).unwrap();
    let x = uniform(ROWS * 3, -1.5, 1.5, 7);
    let od = grid.output_dim();
    let mut out = vec![0.0f32; ROWS * od];
    let g = uniform(ROWS * od, -1.0, 1.0, 8);
    let mut gp = vec![0.0f32; grid.num_params()];
    let mut gx = vec![0.0f32; ROWS * 3];
    let name = format!("hashgrid_L16_F2_T2^19_{ROWS}");
    group.bench_function(format!("{name}_forward"), |b| {
        b.iter(|| grid.forward(black_box(&x), black_box(&mut out)).unwrap())
    });
    group.bench_function(format!("{name}_backward_params"), |b| {
        b.iter(|| {
            grid.backward(black_box(&x), black_box(&g), None, &mut gp)
                .unwrap()
        })
    });
    group.bench_function(format!("{name}_backward_params_and_x"), |b| {
        b.iter(|| {
            grid.backward(black_box(&x), black_box(&g), Some(&mut gx), &mut gp)
                .unwrap()
        })
    });

    let sh = SphericalHarmonics::new(4).unwrap();
    let d: Vec<f32> = x
        .chunks(3)
        .flat_map(|v| {
            let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-6);
            [v[0] / r, v[1] / r, v[2] / r]
        })
        .collect();
    let mut sh_out = vec![0.0f32; ROWS * 16];
    let sh_g = uniform(ROWS * 16, -1.0, 1.0, 9);
    group.bench_function(format!("sh_deg4_{ROWS}_forward"), |b| {
        b.iter(|| sh.forward(black_box(&d), black_box(&mut sh_out)).unwrap())
    });
    group.bench_function(format!("sh_deg4_{ROWS}_backward"), |b| {
        b.iter(|| {
            sh.backward(black_box(&d), black_box(&sh_g), Some(&mut gx), &mut [])
                .unwrap()
        })
    });
    group.finish();
}

mod group {
    // A private module: criterion_group! makes an undocumented `pub fn`.
    use super::bench_fast;
    criterion::criterion_group!(benches, bench_fast);
}
criterion_main!(group::benches);
