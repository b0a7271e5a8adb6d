//! Benchmarks of `metrics`: SSIM and PSNR of a 200 x 200 RGB render against its ground truth
//! (the size of a course lego view), with pixels per second as the throughput.

use std::time::Duration;

use criterion::{black_box, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: usize = 200;
const H: usize = 200;

fn bench(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0x55_1a);
    let target: Vec<f32> = (0..W * H * 3).map(|_| rng.gen_range(0.0..1.0)).collect();
    let pred: Vec<f32> = target
        .iter()
        .map(|v| (v + rng.gen_range(-0.1..0.1f32)).clamp(0.0, 1.0))
        .collect();
    let mut group = c.benchmark_group("metrics");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .throughput(Throughput::Elements((W * H) as u64));
    group.bench_function("ssim_200x200x3", |b| {
        b.iter(|| metrics::ssim(black_box(&pred), black_box(&target), W, H, 3).unwrap())
    });
    group.bench_function("psnr_200x200x3", |b| {
        b.iter(|| metrics::psnr(black_box(&pred), black_box(&target)).unwrap())
    });
    group.finish();
}

mod group {
    // A private module: criterion_group! makes an undocumented `pub fn`.
    criterion::criterion_group!(benches, super::bench);
}
criterion_main!(group::benches);
