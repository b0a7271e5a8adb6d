//! Benchmarks of `encoding`: the positional encoding forward and backward on 65,536 points
//! of 3 dimensions (a tenth of a spec training step's 10,000 rays x 64 samples).
//!
//! `cargo bench -p benches --bench encoding`. Throughput is in input rows (points) per second.
//! The run starts with `benches::path_header(2)`: the positional encoding has one portable
//! family (branch-free loops the compiler vectorises for the build's CPU), so the kernel path
//! named there does not change it; the line says which machine the figures are from.

use criterion::{black_box, criterion_main, Criterion, Throughput};
use encoding::{Encoding, PositionalEncoding};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

const ROWS: usize = 65_536;
const DIMS: usize = 3;

/// Seeded points in [-4, 4]^3 (the course scene's range is about [-2, 2]).
fn points(seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..ROWS * DIMS).map(|_| rng.gen_range(-4.0..4.0)).collect()
}

fn bench_positional(c: &mut Criterion) {
    println!("{}", benches::path_header(2).0);
    let x = points(7);
    let mut group = c.benchmark_group("encoding");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1))
        .throughput(Throughput::Elements(ROWS as u64));

    for l in [10usize, 4] {
        let pe = PositionalEncoding::new(DIMS, l).unwrap();
        let mut out = vec![0.0f32; ROWS * pe.output_dim()];
        group.bench_function(format!("pe_forward_L{l}_{ROWS}x{DIMS}"), |b| {
            b.iter(|| pe.forward(black_box(&x), black_box(&mut out)).unwrap())
        });
    }

    let pe = PositionalEncoding::new(DIMS, 10).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let g: Vec<f32> = (0..ROWS * pe.output_dim())
        .map(|_| rng.gen_range(-1.0..1.0))
        .collect();
    let mut gx = vec![0.0f32; ROWS * DIMS];
    group.bench_function(format!("pe_backward_L10_{ROWS}x{DIMS}"), |b| {
        b.iter(|| {
            pe.backward(black_box(&x), black_box(&g), Some(&mut gx), &mut [])
                .unwrap()
        })
    });
    group.finish();
}

mod group {
    // A private module: criterion_group! makes an undocumented `pub fn`.
    use super::bench_positional;
    criterion::criterion_group!(benches, bench_positional);
}
criterion_main!(group::benches);
