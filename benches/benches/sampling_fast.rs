//! Benchmarks of occupancy-grid marching (`sampling::march`, parallel over blocks of rays)
//! against the old single-threaded marcher (a frozen copy, `sampling/tests/old_march`), in the
//! same run, with the step instant-ngp uses (`sqrt(3) * 2 / 1024`, 1024 steps across the
//! diagonal of [-1, 1]^3); and the grid's upkeep (update, refresh, dilation).
//!
//! Occupancy patterns: `ball` (a centred solid ball holding 10% or 30% of the cells, like an
//! object in its box: most rays skip long empty runs) and `random` (10% of the cells at
//! random: every ray keeps meeting isolated occupied cells, the worst case for skipping).
//! Sizes: a 200x200 frame (40,000 rays) at 128^3 and 64^3, and 2^16 rays at 128^3.
//!
//! `cargo bench -p benches --bench sampling_fast`. Throughput is in rays per second; the
//! number of samples per ray is printed once per case.

// `criterion_main!` generates an undocumented `main`.
#![allow(missing_docs)]

#[path = "../../sampling/tests/old_march/mod.rs"]
mod old_march;

use camera::Aabb;
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{march, MarchConfig, OccupancyGrid};
use std::time::Duration;

/// Seeded rays: origins on a sphere of radius 4, unit directions towards a random point of
/// [-1, 1]^3.
fn rays(n: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut o = Vec::with_capacity(3 * n);
    let mut d = Vec::with_capacity(3 * n);
    for _ in 0..n {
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

/// A fraction `occ` of the `res^3` cells dense: a centred ball of volume `occ * 8`, or random
/// cells.
fn grid(res: usize, occ: f32, ball: bool, seed: u64) -> OccupancyGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let radius = (occ * 8.0 * 3.0 / (4.0 * std::f32::consts::PI)).cbrt();
    let probe = OccupancyGrid::new(cube(), res, 0.01).unwrap();
    let centres = probe.cell_centres(&probe.all_cells()).unwrap();
    let density = centres
        .chunks_exact(3)
        .map(|c| {
            let dense = if ball {
                (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() < radius
            } else {
                rng.gen_bool(occ as f64)
            };
            f32::from(dense)
        })
        .collect();
    OccupancyGrid::from_densities(cube(), res, density, 0.01).unwrap()
}

fn bench_march(c: &mut Criterion) {
    let step = 3f32.sqrt() * 2.0 / 1024.0;
    let mut group = c.benchmark_group("sampling_fast");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    // (rays, resolution, pattern, occupancy, jitter, also time the old serial marcher)
    let cases = [
        (40_000, 128, "ball", 0.1, false, true),
        (40_000, 128, "ball", 0.3, false, true),
        (40_000, 64, "ball", 0.1, false, true),
        (40_000, 64, "ball", 0.3, false, true),
        (40_000, 128, "random", 0.1, false, true),
        (1 << 16, 128, "ball", 0.1, false, false),
        (1 << 16, 128, "ball", 0.1, true, false),
        (1 << 16, 128, "random", 0.1, false, false),
        (1 << 16, 128, "random", 0.1, true, true),
    ];
    for (n, res, pattern, occ, jitter, with_old) in cases {
        let (rays_o, rays_d) = rays(n, 11);
        let g = grid(res, occ, pattern == "ball", 3);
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
        let hit = (0..n).filter(|&r| s.count(r).unwrap() > 0).count();
        println!(
            "{pattern} {res}^3: occupancy {:.3}, jitter {jitter}: {} samples, {:.1} per ray, {:.1} per ray with samples ({hit} of {n})",
            g.occupied_fraction(),
            s.total(),
            s.total() as f64 / n as f64,
            s.total() as f64 / hit.max(1) as f64,
        );
        let name = if pattern == "ball" && occ != 0.1 {
            format!("ball{}", (occ * 100.0).round())
        } else {
            pattern.to_string()
        };
        let id = format!("{name}{}_{n}x{res}^3", if jitter { "_jitter" } else { "" });
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(format!("march_{id}"), |b| {
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            b.iter(|| march(black_box(&rays_o), black_box(&rays_d), &g, &cfg, &mut rng).unwrap())
        });
        if with_old {
            group.bench_function(format!("old_serial_march_{id}"), |b| {
                let mut rng = ChaCha8Rng::seed_from_u64(0);
                b.iter(|| {
                    old_march::march_serial(
                        black_box(&rays_o),
                        black_box(&rays_d),
                        &g,
                        &cfg,
                        &mut rng,
                    )
                })
            });
        }
    }
    // the grid's own upkeep: update with 2^16 queried cells, refresh and dilation of all 2^21
    // cells
    let res = 128;
    let mut g = grid(res, 0.1, true, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let cells = g.random_cells(1 << 16, &mut rng);
    let dens: Vec<f32> = cells.iter().map(|_| rng.gen_range(0.0..2.0)).collect();
    group.throughput(Throughput::Elements(g.n_cells() as u64));
    group.bench_function(format!("update_65536_of_{res}^3"), |b| {
        b.iter(|| g.update(black_box(&dens), black_box(&cells), 0.95).unwrap())
    });
    group.bench_function(format!("refresh_{res}^3"), |b| {
        b.iter(|| g.refresh_occupancy(black_box(0.01)).unwrap())
    });
    let g = grid(res, 0.1, true, 3);
    group.bench_function(format!("dilate_1_{res}^3"), |b| {
        b.iter(|| {
            let mut h = g.clone();
            h.dilate(black_box(1));
            h
        })
    });
    group.finish();
}

criterion_group!(benches, bench_march);
criterion_main!(benches);
