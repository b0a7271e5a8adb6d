//! Benchmarks of `camera`: rays for a training batch (10,000 random continuous pixels) and for
//! a whole 200x200 rendered view (40,000 pixel centres), plus the allocation-free variant.
//!
//! `cargo bench -p benches --bench camera`. Throughput is in rays per second.

use camera::{image_rays, pixel_to_ray, pixel_to_ray_into, Intrinsics, Pose, Rays};
use criterion::{black_box, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

const BATCH: usize = 10_000;
const SIDE: u32 = 200;

/// The course camera (focal 138.9 for 100x100, doubled for 200x200) on the lego test orbit.
fn setup() -> (Intrinsics, Pose) {
    let k = Intrinsics::from_focal(277.8, SIDE, SIDE).unwrap();
    let c2w = Pose::orbit(4.0, 30f32.to_radians(), 7, [0.0; 3], [0.0, 0.0, 1.0]).unwrap()[3];
    (k, c2w)
}

/// Seeded continuous image coordinates `uv: [BATCH, 2]` inside the image.
fn random_uv(seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..2 * BATCH)
        .map(|_| rng.gen_range(0.0..SIDE as f32))
        .collect()
}

fn bench_rays(c: &mut Criterion) {
    let (k, c2w) = setup();
    let uv = random_uv(11);
    let mut group = c.benchmark_group("camera");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500));

    group.throughput(Throughput::Elements(BATCH as u64));
    group.bench_function(format!("pixel_to_ray_{BATCH}"), |b| {
        b.iter(|| pixel_to_ray(black_box(&k), black_box(&c2w), black_box(&uv)).unwrap())
    });
    let mut rays = Rays::new();
    group.bench_function(format!("pixel_to_ray_into_{BATCH}"), |b| {
        b.iter(|| pixel_to_ray_into(black_box(&k), black_box(&c2w), black_box(&uv), &mut rays))
    });

    group.throughput(Throughput::Elements(u64::from(SIDE * SIDE)));
    group.bench_function(format!("image_rays_{SIDE}x{SIDE}"), |b| {
        b.iter(|| image_rays(black_box(&k), black_box(&c2w)))
    });
    group.finish();
}

// What `criterion_group!` + `criterion_main!` expand to, written out because the generated
// `pub fn` would trip the workspace's `missing_docs` lint.
fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench_rays(&mut c);
    c.final_summary();
}
