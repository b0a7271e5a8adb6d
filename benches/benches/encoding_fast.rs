//! Benchmarks of the fast encodings: the hash grid forward and backward, and spherical
//! harmonics (4 bands).
//!
//! Hash-grid inputs:
//! - `rays`: 4,096 random rays through the box x 32 evenly spaced samples each, in ray order
//!   (131,072 points, the coherent order of a training step);
//! - `random`: 2^18 points uniform in the box (the worst case for the caches).
//!
//! Configs: Instant-NGP's default (L16 F2 T2^19, base 16, finest 2048) and the fast CPU one
//! (L16 F2 T2^17, base 16, finest 1024). Each hash-grid case runs the crate on every kernel
//! path this CPU supports (`forward_on` / `backward_on` with `scalar`, `avx2`, `avx512`,
//! `neon`; the plain trait methods run `simd::active()`, as `NERF_SIMD` may force it) and,
//! for the fast rays case, `old`: a copy of the implementation before the block kernels
//! (level-outer over chunks of 2,048 rows for the forward; blocks of 8,192 rows with the
//! levels in parallel for the backward), written here over the public accessors.
//!
//! The run starts with the header line of `benches::path_header(2)` (the active path, what
//! the CPU supports, that path's FMA peak) and a summary: per grid, input and path, the best
//! of 10 runs (paths interleaved, so that load from other processes hits them alike) in
//! million points per second, the ratio to the scalar path of the same run, and the table
//! bytes the gathers read per second (16 levels x 8 corners x F x 4 bytes a point). The hash
//! grid is bound by the latency of its random lookups, not by arithmetic: a share of the FMA
//! peak would say nothing, so none is printed.
//!
//! `cargo bench -p benches --bench encoding_fast`. Throughput is in points per second.

use camera::Aabb;
use criterion::{black_box, criterion_main, BenchmarkGroup, Criterion, Throughput};
use encoding::{huge_page_buffer, Encoding, HashGrid, HashGridConfig, SphericalHarmonics};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};

// `ray_points` and `BOX`, shared with the encoding crate's `hashgrid_paths` example.
#[path = "../../encoding/examples/common/rays.rs"]
mod rays;
use rays::{ray_points, BOX};

const ROWS: usize = 1 << 18;
const RAYS: usize = 4096;
const SAMPLES: usize = 32;

/// Seeded values in [lo, hi).
fn uniform(n: usize, lo: f32, hi: f32, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

/// The previous implementation, for the old/new ratio in the same run.
mod old {
    use encoding::{Encoding, HashGrid};
    use rayon::prelude::*;

    const PRIME_Y: u32 = 2_654_435_761;
    const PRIME_Z: u32 = 805_459_861;

    #[derive(Clone, Copy)]
    struct Level {
        res: u32,
        scale: f32,
        dense: bool,
        stride_y: u32,
        stride_z: u32,
        mask: u32,
        entries: usize,
        offset: usize,
    }

    fn levels(g: &HashGrid) -> Vec<Level> {
        let t = 1u32 << g.config().log2_table_size;
        (0..g.num_levels())
            .map(|l| {
                let res = g.level_resolution(l);
                let side = res as u64 + 1;
                Level {
                    res,
                    scale: res as f32,
                    dense: g.level_is_dense(l),
                    stride_y: side as u32,
                    stride_z: (side * side).min(u32::MAX as u64) as u32,
                    mask: t - 1,
                    entries: g.level_entries(l),
                    offset: g.level_offset(l),
                }
            })
            .collect()
    }

    fn normalise(g: &HashGrid, xr: &[f32]) -> [f32; 3] {
        let b = g.aabb();
        std::array::from_fn(|a| {
            ((xr[a] - b.min()[a]) * (1.0 / (b.max()[a] - b.min()[a]))).clamp(0.0, 1.0)
        })
    }

    fn corners(lv: &Level, u: [f32; 3]) -> ([usize; 8], [f32; 8]) {
        let mut cell = [0u32; 3];
        let mut frac = [0.0f32; 3];
        for a in 0..3 {
            let p = u[a] * lv.scale;
            let i = (p as u32).min(lv.res - 1);
            cell[a] = i;
            frac[a] = p - i as f32;
        }
        let mut idx = [0usize; 8];
        if lv.dense {
            let base = cell[0] + cell[1] * lv.stride_y + cell[2] * lv.stride_z;
            for (c, v) in idx.iter_mut().enumerate() {
                let c = c as u32;
                *v = (base + (c & 1) + ((c >> 1) & 1) * lv.stride_y + (c >> 2) * lv.stride_z)
                    as usize;
            }
        } else {
            let hx = [cell[0], cell[0] + 1];
            let hy = [
                cell[1].wrapping_mul(PRIME_Y),
                (cell[1] + 1).wrapping_mul(PRIME_Y),
            ];
            let hz = [
                cell[2].wrapping_mul(PRIME_Z),
                (cell[2] + 1).wrapping_mul(PRIME_Z),
            ];
            for (c, v) in idx.iter_mut().enumerate() {
                *v = ((hx[c & 1] ^ hy[(c >> 1) & 1] ^ hz[c >> 2]) & lv.mask) as usize;
            }
        }
        let wx = [1.0 - frac[0], frac[0]];
        let wy = [1.0 - frac[1], frac[1]];
        let wz = [1.0 - frac[2], frac[2]];
        let w = std::array::from_fn(|c| wx[c & 1] * wy[(c >> 1) & 1] * wz[c >> 2]);
        (idx, w)
    }

    /// Old forward for F = 2: chunks of 2,048 rows in parallel, level-outer inside.
    pub fn forward(g: &HashGrid, x: &[f32], out: &mut [f32]) {
        let lvs = levels(g);
        let od = g.output_dim();
        let p = g.params();
        x.par_chunks(2048 * 3)
            .zip(out.par_chunks_mut(2048 * od))
            .for_each(|(xc, oc)| {
                for (l, lv) in lvs.iter().enumerate() {
                    let table = &p[lv.offset..lv.offset + lv.entries * 2];
                    for (xr, or) in xc.chunks_exact(3).zip(oc.chunks_exact_mut(od)) {
                        let (idx, w) = corners(lv, normalise(g, xr));
                        let mut acc = [0.0f32; 2];
                        for c in 0..8 {
                            for k in 0..2 {
                                acc[k] += w[c] * table[idx[c] * 2 + k];
                            }
                        }
                        or[l * 2..l * 2 + 2].copy_from_slice(&acc);
                    }
                }
            });
    }

    /// Old parameter backward for F = 2: blocks of 8,192 rows, levels in parallel per block.
    pub fn backward_params(g: &HashGrid, x: &[f32], go: &[f32], gp: &mut [f32]) {
        let lvs = levels(g);
        let od = g.output_dim();
        let mut slices: Vec<(usize, Level, &mut [f32])> = Vec::new();
        let mut rest = gp;
        for (l, lv) in lvs.iter().enumerate() {
            let (s, r) = rest.split_at_mut(lv.entries * 2);
            slices.push((l, *lv, s));
            rest = r;
        }
        for (xb, gb) in x.chunks(8192 * 3).zip(go.chunks(8192 * od)) {
            slices.par_iter_mut().for_each(|(l, lv, s)| {
                for (xr, gr) in xb.chunks_exact(3).zip(gb.chunks_exact(od)) {
                    let gl = [gr[*l * 2], gr[*l * 2 + 1]];
                    if gl == [0.0, 0.0] {
                        continue;
                    }
                    let (idx, w) = corners(lv, normalise(g, xr));
                    for c in 0..8 {
                        for k in 0..2 {
                            s[idx[c] * 2 + k] += w[c] * gl[k];
                        }
                    }
                }
            });
        }
    }
}

/// Forward and parameter backward of `grid` on `x` on every supported path, and old.
fn bench_grid(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    grid: &HashGrid,
    x: &[f32],
    with_old: bool,
) {
    let n = x.len() / 3;
    let od = grid.output_dim();
    let mut out = vec![0.0f32; n * od];
    let g = uniform(n * od, -1.0, 1.0, 8);
    // As a trainer should allocate it (the tables themselves are in huge pages).
    let mut gp = huge_page_buffer(grid.num_params());
    group.throughput(Throughput::Elements(n as u64));
    for path in simd::supported() {
        group.bench_function(format!("{name}_forward_{path}"), |b| {
            b.iter(|| {
                grid.forward_on(path, black_box(x), black_box(&mut out))
                    .unwrap()
            })
        });
    }
    if with_old {
        group.bench_function(format!("{name}_forward_old"), |b| {
            b.iter(|| old::forward(grid, black_box(x), black_box(&mut out)))
        });
    }
    for path in simd::supported() {
        group.bench_function(format!("{name}_backward_params_{path}"), |b| {
            b.iter(|| {
                grid.backward_on(path, black_box(x), black_box(&g), None, &mut gp)
                    .unwrap()
            })
        });
    }
    if with_old {
        group.bench_function(format!("{name}_backward_params_old"), |b| {
            b.iter(|| old::backward_params(grid, black_box(x), black_box(&g), &mut gp))
        });
    }
}

/// Prints, for each case, each supported path's best-of-`reps` forward and parameter
/// backward (paths interleaved) and its ratio to the scalar path of the same run.
fn summary(cases: &[(&str, &HashGrid, &[f32])], reps: usize) {
    let paths = simd::supported();
    println!(
        "best of {reps} runs, paths interleaved; M points/s (x scalar of the same run), \
         gathered table GB/s"
    );
    for (name, grid, x) in cases {
        let n = x.len() / 3;
        let od = grid.output_dim();
        let mut out = vec![0.0f32; n * od];
        let g = uniform(n * od, -1.0, 1.0, 8);
        let mut gp = huge_page_buffer(grid.num_params());
        let (mut fwd, mut bwd) = (
            vec![f64::INFINITY; paths.len()],
            vec![f64::INFINITY; paths.len()],
        );
        let time = |f: &mut dyn FnMut()| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        };
        for _ in 0..reps {
            for (j, &p) in paths.iter().enumerate() {
                fwd[j] = fwd[j].min(time(&mut || grid.forward_on(p, x, &mut out).unwrap()));
                bwd[j] = bwd[j].min(time(&mut || {
                    grid.backward_on(p, x, &g, None, &mut gp).unwrap()
                }));
            }
        }
        // Bytes the forward gathers: every level, 8 corners, F floats of 4 bytes a point.
        let bytes = (grid.num_levels() * 8 * grid.config().features_per_level * 4) as f64;
        for (j, p) in paths.iter().enumerate() {
            println!(
                "{name} {p:>6}: forward {:6.2} M/s ({:.2}x) {:5.2} GB/s; \
                 backward params {:6.2} M/s ({:.2}x)",
                n as f64 / fwd[j] / 1e6,
                fwd[0] / fwd[j],
                n as f64 * bytes / fwd[j] / 1e9,
                n as f64 / bwd[j] / 1e6,
                bwd[0] / bwd[j],
            );
        }
    }
}

fn bench_fast(c: &mut Criterion) {
    println!("{}", benches::path_header(2).0);
    let mut group = c.benchmark_group("encoding_fast");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));

    let fast_cfg = HashGridConfig {
        log2_table_size: 17,
        finest_resolution: 1024,
        ..HashGridConfig::default()
    };
    let fast = HashGrid::new(fast_cfg, Aabb::new(BOX[0], BOX[1]).unwrap()).unwrap();
    let default = HashGrid::new(
        HashGridConfig::default(),
        Aabb::new(BOX[0], BOX[1]).unwrap(),
    )
    .unwrap();
    let rays = ray_points(RAYS, SAMPLES, 5);
    let random = uniform(ROWS * 3, -1.5, 1.5, 7);
    let nr = RAYS * SAMPLES;
    summary(
        &[
            ("L16 F2 T2^17 N1024 rays  ", &fast, &rays),
            ("L16 F2 T2^19 N2048 rays  ", &default, &rays),
            ("L16 F2 T2^17 N1024 random", &fast, &random),
            ("L16 F2 T2^19 N2048 random", &default, &random),
        ],
        10,
    );
    bench_grid(
        &mut group,
        &format!("hashgrid_L16_F2_T2^17_N1024_rays{nr}"),
        &fast,
        &rays,
        true,
    );
    bench_grid(
        &mut group,
        &format!("hashgrid_L16_F2_T2^19_N2048_rays{nr}"),
        &default,
        &rays,
        false,
    );
    bench_grid(
        &mut group,
        &format!("hashgrid_L16_F2_T2^17_N1024_random{ROWS}"),
        &fast,
        &random,
        false,
    );
    bench_grid(
        &mut group,
        &format!("hashgrid_L16_F2_T2^19_N2048_random{ROWS}"),
        &default,
        &random,
        false,
    );

    let od = default.output_dim();
    let g = uniform(ROWS * od, -1.0, 1.0, 8);
    let mut gp = huge_page_buffer(default.num_params());
    let mut gx = vec![0.0f32; ROWS * 3];
    group.throughput(Throughput::Elements(ROWS as u64));
    group.bench_function(
        format!("hashgrid_L16_F2_T2^19_N2048_random{ROWS}_backward_params_and_x"),
        |b| {
            b.iter(|| {
                default
                    .backward(black_box(&random), black_box(&g), Some(&mut gx), &mut gp)
                    .unwrap()
            })
        },
    );

    let sh = SphericalHarmonics::new(4).unwrap();
    let d: Vec<f32> = random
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
