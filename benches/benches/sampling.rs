//! Benchmarks of `sampling` at the size of one spec training step (10,000 rays x 64 samples):
//! jittered stratified samples, the points `o + t d`, hierarchical sampling 64 -> 128 samples
//! per ray, and ray-box intersection.
//!
//! `cargo bench -p benches --bench sampling`. Throughput is in samples (or rays) per second.

// `criterion_main!` generates an undocumented `main`.
#![allow(missing_docs)]

use camera::Aabb;
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{importance, points, points_into, ray_aabb, stratified, Bounds, Mode};
use std::time::Duration;

const RAYS: usize = 10_000;
const SAMPLES: usize = 64;
const FINE: usize = 128;

/// Seeded rays: origins on a sphere of radius 4 around the origin, unit directions towards a
/// random point of [-1, 1]^3 (like the course's orbit cameras looking at the object).
fn rays(seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut o = Vec::with_capacity(3 * RAYS);
    let mut d = Vec::with_capacity(3 * RAYS);
    for _ in 0..RAYS {
        let v: [f32; 3] = [
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ];
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
        let origin = [4.0 * v[0] / len, 4.0 * v[1] / len, 4.0 * v[2] / len];
        let target: [f32; 3] = [
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ];
        let dir = [
            target[0] - origin[0],
            target[1] - origin[1],
            target[2] - origin[2],
        ];
        let dl = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        o.extend_from_slice(&origin);
        d.extend(dir.iter().map(|x| x / dl));
    }
    (o, d)
}

fn bench_sampling(c: &mut Criterion) {
    let (rays_o, rays_d) = rays(5);
    let bounds = Bounds::global(2.0, 6.0);
    let mut group = c.benchmark_group("sampling");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500));

    group.throughput(Throughput::Elements((RAYS * SAMPLES) as u64));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    group.bench_function(format!("stratified_jitter_{SAMPLES}x{RAYS}"), |b| {
        b.iter(|| stratified(RAYS, black_box(bounds), SAMPLES, Mode::Jitter, &mut rng).unwrap())
    });
    group.bench_function(format!("stratified_midpoint_{SAMPLES}x{RAYS}"), |b| {
        b.iter(|| stratified(RAYS, black_box(bounds), SAMPLES, Mode::Midpoint, &mut rng).unwrap())
    });

    let coarse = stratified(RAYS, bounds, SAMPLES, Mode::Jitter, &mut rng).unwrap();
    group.bench_function(format!("points_{SAMPLES}x{RAYS}"), |b| {
        b.iter(|| {
            points(
                black_box(&rays_o),
                black_box(&rays_d),
                black_box(&coarse.t),
                SAMPLES,
            )
            .unwrap()
        })
    });
    let mut x = vec![0.0f32; RAYS * SAMPLES * 3];
    group.bench_function(format!("points_into_{SAMPLES}x{RAYS}"), |b| {
        b.iter(|| {
            points_into(
                black_box(&rays_o),
                black_box(&rays_d),
                black_box(&coarse.t),
                SAMPLES,
                &mut x,
            )
            .unwrap()
        })
    });

    // coarse weights peaked around the middle of each ray, as after some training
    let weights: Vec<f32> = coarse
        .t
        .iter()
        .map(|t| (-(t - 4.0) * (t - 4.0) * 4.0).exp() * 0.05)
        .collect();
    group.throughput(Throughput::Elements((RAYS * FINE) as u64));
    group.bench_function(format!("importance_{SAMPLES}to{FINE}x{RAYS}"), |b| {
        b.iter(|| {
            importance(
                black_box(&coarse),
                black_box(&weights),
                FINE,
                Mode::Jitter,
                &mut rng,
            )
            .unwrap()
        })
    });

    let cube = Aabb::new([-1.5; 3], [1.5; 3]).unwrap();
    group.throughput(Throughput::Elements(RAYS as u64));
    group.bench_function(format!("ray_aabb_{RAYS}"), |b| {
        b.iter(|| ray_aabb(black_box(&rays_o), black_box(&rays_d), black_box(&cube)).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_sampling);
criterion_main!(benches);
