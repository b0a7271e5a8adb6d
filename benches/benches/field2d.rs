//! Benchmarks of `field2d`: one spec training step (10,000 pixels, PE L = 10, 4 x 256) and a
//! full-image reconstruction at 540 x 960, on a seeded synthetic image (no data file needed).
//! Also printed, measured in the same run: seconds per step, the step's GFLOP/s and the ratio
//! to the FMA peak, and the part of a step outside the MLP (sampling + encoding).

#![allow(missing_docs)] // criterion's macros generate undocumented functions

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use encoding::Encoding;
use field2d::image::{Rgb, RgbImage};
use field2d::{FieldConfig, PixelSampler, Target, Trainer};
use mlp::{Adam, AdamConfig, Cache};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 960 x 540 (w x h): smooth colour ramps, a few sinusoidal stripes and seeded noise.
fn synthetic_image(w: u32, h: u32, seed: u64) -> RgbImage {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    RgbImage::from_fn(w, h, |u, v| {
        let (x, y) = (u as f32 / w as f32, v as f32 / h as f32);
        let stripes = (0.5 + 0.5 * (40.0 * x + 13.0 * y).sin()) * 60.0;
        let mut c = |base: f32| (base + rng.gen_range(-20.0f32..20.0)).clamp(0.0, 255.0) as u8;
        Rgb([
            c(40.0 + 150.0 * x + stripes),
            c(30.0 + 180.0 * y),
            c(200.0 - 120.0 * x * y),
        ])
    })
}

/// FLOPs of one spec step's MLP: forward `2 n sum fan_in out`, backward as much again for the
/// weight gradients plus the gradients of the hidden activations (not of the input).
fn step_flops(t: &Trainer, n: usize) -> f64 {
    let m = t.model().mlp();
    n as f64 * (m.forward_flops_per_row() + m.backward_flops_per_row(false)) as f64
}

fn benches(c: &mut Criterion) {
    // As the `nerf` binary does (fit-image runs with it).
    nerf::keep_freed_memory();
    let threads = rayon::current_num_threads();
    let (header, peak) = benches::path_header(threads);
    println!("{header} (measured in this run)");

    let image = synthetic_image(960, 540, 1);
    let config = FieldConfig::spec();
    let n = config.batch;
    let mut trainer = Trainer::new(&image, config).unwrap();
    for _ in 0..3 {
        trainer.step().unwrap(); // warm up: caches sized, pages touched
    }

    let mut g = c.benchmark_group("field2d");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("field2d_spec_step_10000", |b| {
        b.iter(|| black_box(trainer.step().unwrap()))
    });
    g.finish();

    // Seconds per step, interleaved with the same MLP's bare step (forward, MSE gradient,
    // backward, Adam on a fixed encoded batch) so that load affects both alike; and the
    // sampling + encoding alone.
    let reps = 15;
    let target = Target::from_rgb(&image).unwrap();
    let mut sampler = PixelSampler::new(960, 540, n, 2).unwrap();
    let pe = *trainer.model().encoding();
    let mut enc = vec![0.0; n * pe.output_dim()];
    let b = sampler.sample(&target).unwrap();
    pe.forward(b.coords, &mut enc).unwrap();
    let colors = b.colors.to_vec();
    let mut enc2 = enc.clone();
    let mut net = trainer.model().mlp().clone();
    let mut cache = Cache::new();
    let mut grads = net.zero_grads();
    let mut dy = vec![0.0; 3 * n];
    let mut adam = Adam::new(AdamConfig::with_lr(config.lr), net.num_params()).unwrap();
    let mut bare = || {
        let y = net.forward_train(&enc, n, &mut cache).unwrap();
        mlp::mse_chunk(y, &colors, 3 * n, &mut dy).unwrap();
        grads.fill(0.0);
        net.backward(&mut cache, &dy, &mut grads, None).unwrap();
        adam.step(net.params_mut(), &grads).unwrap();
    };
    bare();
    let (mut full, mut mlp_only, mut outside) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..reps {
        let t0 = Instant::now();
        black_box(trainer.step().unwrap());
        full.push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        bare();
        mlp_only.push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        let b = sampler.sample(&target).unwrap();
        pe.forward(b.coords, &mut enc2).unwrap();
        black_box(&enc2);
        outside.push(t0.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (step, bare_s, out_s) = (
        median(&mut full),
        median(&mut mlp_only),
        median(&mut outside),
    );
    let flops = step_flops(&trainer, n);
    println!(
        "field2d_spec_step_10000: median {step:.4} s per step (best {:.4}, {reps} interleaved \
         runs) = {:.1} GFLOP/s ({:.2} GFLOP) = {:.0} % of the FMA peak; the bare MLP step \
         median {bare_s:.4} s (ratio {:.3}); sampling + encoding alone {:.2} ms",
        full[0],
        flops / step / 1e9,
        flops / 1e9,
        100.0 * flops / step / 1e9 / peak,
        step / bare_s,
        out_s * 1e3
    );

    let mut g = c.benchmark_group("field2d");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.throughput(Throughput::Elements(960 * 540));
    g.bench_function("field2d_reconstruct_540x960", |b| {
        b.iter(|| black_box(trainer.reconstruct()))
    });
    g.finish();
}

criterion_group!(field2d_benches, benches);
criterion_main!(field2d_benches);
