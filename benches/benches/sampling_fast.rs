//! Benchmarks of occupancy-grid marching (`sampling::march`): 2^16 rays through a 128^3 grid
//! over [-1, 1]^3 at about 10% occupancy, with the step instant-ngp uses (`sqrt(3) * 2 / 1024`,
//! 1024 steps across the box's diagonal), and the grid's update and refresh.
//!
//! Two occupancy patterns: `ball` (a solid ball holding 10% of the cells, like an object in
//! its box: most rays skip long empty runs) and `random` (10% of the cells at random: every
//! ray keeps meeting isolated occupied cells, the worst case for skipping).
//!
//! `cargo bench -p benches --bench sampling_fast`. Throughput is in rays per second; the
//! number of samples emitted is printed once per case.

// `criterion_main!` generates an undocumented `main`.
#![allow(missing_docs)]

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{march, Aabb, MarchConfig, OccupancyGrid};
use std::time::Duration;

const RAYS: usize = 1 << 16;
const RES: usize = 128;

/// Seeded rays: origins on a sphere of radius 4, unit directions towards a random point of
/// [-1, 1]^3.
fn rays(seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut o = Vec::with_capacity(3 * RAYS);
    let mut d = Vec::with_capacity(3 * RAYS);
    for _ in 0..RAYS {
        let v: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
        let origin: [f32; 3] = std::array::from_fn(|a| 4.0 * v[a] / len);
        let target: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let dir: [f32; 3] = std::array::from_fn(|a| target[a] - origin[a]);
        let dl = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        o.extend_from_slice(&origin);
        d.extend(dir.iter().map(|x| x / dl));
    }
    (o, d)
}

fn cube() -> Aabb {
    Aabb::new([-1.0; 3], [1.0; 3]).unwrap()
}

/// 10% of the cells dense: a centred ball of volume 0.1 * 8 (radius 0.576), or random cells.
fn grid(ball: bool, seed: u64) -> OccupancyGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let radius = (0.1f32 * 8.0 * 3.0 / (4.0 * std::f32::consts::PI)).cbrt();
    let probe = OccupancyGrid::new(cube(), RES, 0.01).unwrap();
    let centres = probe.cell_centres(&probe.all_cells()).unwrap();
    let density = centres
        .chunks_exact(3)
        .map(|c| {
            let dense = if ball {
                (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() < radius
            } else {
                rng.gen_bool(0.1)
            };
            if dense {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    OccupancyGrid::from_densities(cube(), RES, density, 0.01).unwrap()
}

fn bench_march(c: &mut Criterion) {
    let (rays_o, rays_d) = rays(11);
    let step = 3f32.sqrt() * 2.0 / 1024.0;
    let mut group = c.benchmark_group("sampling_fast");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    group.throughput(Throughput::Elements(RAYS as u64));
    for (name, ball) in [("ball", true), ("random", false)] {
        let g = grid(ball, 3);
        for jitter in [false, true] {
            let cfg = MarchConfig {
                jitter,
                ..MarchConfig::new(0.0, 10.0, step)
            };
            let s = march(
                &rays_o,
                &rays_d,
                &g,
                &cfg,
                &mut ChaCha8Rng::seed_from_u64(0),
            )
            .unwrap();
            let hit = (0..RAYS).filter(|&r| s.count(r).unwrap() > 0).count();
            println!(
                "{name}: occupancy {:.3}, jitter {jitter}: {} samples, {:.1} per ray, {hit} rays with samples",
                g.occupied_fraction(),
                s.total(),
                s.total() as f64 / RAYS as f64,
            );
            let id = format!(
                "march_{name}{}_{RAYS}x{RES}^3",
                if jitter { "_jitter" } else { "" }
            );
            group.bench_function(id, |b| {
                let mut rng = ChaCha8Rng::seed_from_u64(0);
                b.iter(|| {
                    march(black_box(&rays_o), black_box(&rays_d), &g, &cfg, &mut rng).unwrap()
                })
            });
        }
    }
    // the grid's own upkeep: update with 2^16 queried cells, refresh of all 2^21 cells
    let mut g = grid(true, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let cells = g.random_cells(1 << 16, &mut rng);
    let dens: Vec<f32> = cells.iter().map(|_| rng.gen_range(0.0..2.0)).collect();
    group.throughput(Throughput::Elements(g.n_cells() as u64));
    group.bench_function(format!("update_65536_of_{RES}^3"), |b| {
        b.iter(|| g.update(black_box(&dens), black_box(&cells), 0.95).unwrap())
    });
    group.bench_function(format!("refresh_{RES}^3"), |b| {
        b.iter(|| g.refresh_occupancy(black_box(0.01)).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_march);
criterion_main!(benches);
