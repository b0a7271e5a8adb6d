//! Benchmarks of `mlp`: full training steps (forward + backward + Adam) of the spec NeRF trunk,
//! the spec 2D field and a 64-wide MLP, and forward + backward (with the input gradient) of
//! the fast preset's two tiny nets (density 32 -> 64 -> 16, colour 32 -> 64 -> 64 -> 3 with a
//! sigmoid) over 131,072 rows, with their GFLOP/s and the ratio to the FMA peak measured in the
//! same run on the instruction width of the kernel path that runs ([`benches::path_header`]:
//! `simd::active()`, which `NERF_SIMD` forces). `MLP_TUNE_CHUNKS=1` compares rows-per-chunk
//! settings instead; `MLP_QUICK=1` skips criterion and times each case best-of-N only
//! (and by CPU time); `MLP_ONLY=field,fast` runs only the cases whose names contain a word.

#![allow(missing_docs)] // criterion's macros generate undocumented functions

use std::cell::RefCell;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mlp::gemm::{sgemm, MatRef};
use mlp::{Adam, AdamConfig, Cache, Mlp, MlpConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn uniform(n: usize, lo: f32, hi: f32, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

/// Everything one training step touches, allocated once.
struct Step {
    net: Mlp,
    n: usize,
    x: Vec<f32>,
    grad_out: Vec<f32>,
    cache: Cache,
    grads: Vec<f32>,
    adam: Adam,
}

impl Step {
    fn new(config: MlpConfig, n: usize) -> Step {
        let net = Mlp::new(&config).unwrap();
        let x = uniform(n * net.input_width(), -1.0, 1.0, 1);
        let grad_out = uniform(n * net.output_width(), -1e-3, 1e-3, 2);
        let grads = net.zero_grads();
        let adam = Adam::new(AdamConfig::with_lr(5e-4), net.num_params()).unwrap();
        Step {
            net,
            n,
            x,
            grad_out,
            cache: Cache::new(),
            grads,
            adam,
        }
    }

    /// Zero the gradients, forward, backward from the given `grad_out`, Adam.
    fn run(&mut self) {
        self.grads.fill(0.0);
        self.net
            .forward_train(&self.x, self.n, &mut self.cache)
            .unwrap();
        self.net
            .backward(&mut self.cache, &self.grad_out, &mut self.grads, None)
            .unwrap();
        self.adam.step(self.net.params_mut(), &self.grads).unwrap();
    }

    /// FLOPs of the step from the layer shapes: forward `2 n fan_in out` per layer, backward
    /// as much again for each weight gradient and each gradient with respect to a hidden
    /// activation (those with respect to the network input are not requested); Adam's ~10 per
    /// parameter and the elementwise work are not counted.
    fn flops(&self) -> u64 {
        self.n as u64 * (self.net.forward_flops_per_row() + self.net.backward_flops_per_row(false))
    }
}

/// Seconds of the step's matrix products alone: the same GEMM shapes, chunk by chunk, on
/// chunk-sized buffers (so without the elementwise passes and the cache's memory traffic), with
/// plain (unpacked, unfused) `sgemm` calls.
fn gemm_only_seconds(net: &Mlp, n: usize) -> f64 {
    let cfg = net.config();
    let mw = *cfg.widths.iter().max().unwrap();
    let fan = net.layer_shape(0).unwrap().0.max(mw + cfg.widths[0]);
    let chunk = net.row_chunk().min(n);
    let a = uniform(chunk * fan, -1.0, 1.0, 3);
    let g = uniform(chunk * mw, -1.0, 1.0, 4);
    let mut y = vec![0.0; chunk * fan];
    let mut dw = vec![0.0; fan * mw];
    let d = cfg.widths[0];
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        let mut r0 = 0;
        while r0 < n {
            let rows = chunk.min(n - r0);
            for l in 0..net.num_layers() {
                let (fan_in, o) = net.layer_shape(l).unwrap();
                // A skip layer's weight rows are [x rows, h rows]; (k, acts on h) per part.
                let parts: &[(usize, bool)] = if cfg.skips.contains(&l) {
                    &[(d, false), (fan_in - d, true)]
                } else {
                    &[(fan_in, l > 0)]
                };
                let w = net.weight(l).unwrap();
                let mut row0 = 0;
                for (pi, &(k, on_h)) in parts.iter().enumerate() {
                    let am = MatRef::row_major(&a[..rows * k], rows, k);
                    let gm = MatRef::row_major(&g[..rows * o], rows, o);
                    let wm = MatRef::row_major(&w[row0 * o..(row0 + k) * o], k, o);
                    sgemm(1.0, am, wm, pi as f32, &mut y[..rows * o]);
                    sgemm(1.0, am.t(), gm, 1.0, &mut dw[..k * o]);
                    if on_h {
                        sgemm(1.0, gm, wm.t(), 0.0, &mut y[..rows * k]);
                    }
                    row0 += k;
                }
            }
            r0 += rows;
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box((&y, &dw));
    best
}

/// CPU time of the whole process so far (all its threads, from `/proc/self/task/*/schedstat`,
/// nanoseconds), or None where that is not available.
fn cpu_seconds() -> Option<f64> {
    let mut ns = 0u64;
    for t in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok()?;
        ns += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(ns as f64 * 1e-9)
}

/// Seconds of each timed run of `run`, sorted, and the probe to compare the best with:
/// criterion's samples (`secs` of measurement) and `peak`, or with `MLP_QUICK` set, best-of-N
/// runs of about 3 s in all without criterion, with a probe of the same width before each run,
/// and the highest of those probes (the load of a shared machine changes from second to
/// second: the best run against the best probe is a conservative ratio).
fn measure(
    c: &mut Criterion,
    name: &str,
    flops: u64,
    secs: u64,
    peak: f64,
    run: &mut dyn FnMut(),
) -> (Vec<f64>, f64) {
    let times = RefCell::new(Vec::new());
    let mut probe = 0.0f64;
    if std::env::var_os("MLP_QUICK").is_some() {
        let t0 = Instant::now();
        let mut cpu_best = f64::INFINITY;
        while t0.elapsed() < Duration::from_secs(3) || times.borrow().len() < 5 {
            let pk = benches::fma_peak_gflops_for(simd::active(), rayon::current_num_threads());
            let c0 = cpu_seconds();
            let t = Instant::now();
            run();
            times.borrow_mut().push(t.elapsed().as_secs_f64());
            if let (Some(c0), Some(c1)) = (c0, cpu_seconds()) {
                cpu_best = cpu_best.min(c1 - c0);
            }
            probe = probe.max(pk);
        }
        // By CPU time (which other processes on the machine do not inflate; idle spinning of
        // the pool counts against us): GFLOP per CPU-second against one core's probe.
        let core = benches::fma_peak_gflops_for(simd::active(), 1);
        println!(
            "{name}: by CPU time, best {:.1} ms CPU = {:.1} GFLOP per CPU-second = {:.2} of the \
             one-thread probe ({core:.1} GFLOP/s)",
            cpu_best * 1e3,
            flops as f64 / cpu_best / 1e9,
            flops as f64 / cpu_best / 1e9 / core
        );
    } else {
        let mut group = c.benchmark_group("mlp");
        group
            .sample_size(10)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(secs))
            .throughput(Throughput::Elements(flops));
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let t = Instant::now();
                    run();
                    let dt = t.elapsed();
                    times.borrow_mut().push(dt.as_secs_f64());
                    total += dt;
                }
                total
            })
        });
        group.finish();
    }
    let mut t = times.into_inner();
    t.sort_by(f64::total_cmp);
    if probe == 0.0 {
        probe = peak;
    }
    (t, probe)
}

fn bench_step(c: &mut Criterion, name: &str, config: MlpConfig, n: usize, peak: f64) {
    bench_step_chunked(c, name, config, n, peak, None);
}

/// [`bench_step`] with the rows cut into chunks of at most `row_chunk` (the default otherwise).
/// Whether the case `name` runs: all of them, or with `MLP_ONLY` set those whose names contain
/// one of its comma-separated words.
fn wanted(name: &str) -> bool {
    std::env::var("MLP_ONLY").map_or(true, |only| only.split(',').any(|w| name.contains(w)))
}

fn bench_step_chunked(
    c: &mut Criterion,
    name: &str,
    config: MlpConfig,
    n: usize,
    peak: f64,
    row_chunk: Option<usize>,
) {
    if !wanted(name) {
        return;
    }
    let mut step = Step::new(config, n);
    if let Some(rc) = row_chunk {
        step.net = step.net.clone().with_row_chunk(rc).unwrap();
    }
    let flops = step.flops();
    step.run(); // size the cache and fault its pages in
    let (t, probe) = measure(c, name, flops, 5, peak, &mut || step.run());
    let gemm_s = gemm_only_seconds(&step.net, n);
    println!(
        "{name}: {:.2} GFLOP per step ({} params, cache {} bytes/row = {:.0} MB); {}; \
         the GEMMs alone (same shapes, no elementwise work or cache traffic): {:.1} ms = {:.1} GFLOP/s",
        flops as f64 / 1e9,
        step.net.num_params(),
        step.net.cache_bytes_per_row(),
        (step.net.cache_bytes_per_row() * n) as f64 / 1e6,
        best_and_median(&t, flops, peak, probe, 1),
        gemm_s * 1e3,
        flops as f64 / gemm_s / 1e9,
    );
}

/// The best and the median of the sorted run times `t` (milliseconds with `ms_digits`
/// decimals) of a case of `flops`: their GFLOP/s and ratios to `peak`, and the best against
/// `probe`, the highest probe of its runs.
fn best_and_median(t: &[f64], flops: u64, peak: f64, probe: f64, ms_digits: usize) -> String {
    let (best, median) = (t[0], t[t.len() / 2]);
    let gflops = |s: f64| flops as f64 / s / 1e9;
    format!(
        "best {:.*} ms = {:.1} GFLOP/s = {:.2} of peak; median {:.*} ms = {:.1} GFLOP/s = {:.2} \
         of peak; best against the highest probe of its runs ({probe:.0}): {:.2}",
        ms_digits,
        best * 1e3,
        gflops(best),
        gflops(best) / peak,
        ms_digits,
        median * 1e3,
        gflops(median),
        gflops(median) / peak,
        gflops(best) / probe,
    )
}

/// With `MLP_TUNE_CHUNKS` set: the trunk step (65,536 rows) and the 2D-field step (10,000
/// rows) at several rows-per-chunk (2,048, 4,096, 8,192 and the whole batch), interleaved in
/// one run (so load from other processes affects them alike), instead of the criterion benches.
fn tune_row_chunk() {
    let cases = [
        ("trunk", MlpConfig::spec_nerf_trunk(), 65_536usize),
        ("field2d", MlpConfig::spec_field2d(), 10_000),
    ];
    for (name, config, n) in cases {
        let mut steps: Vec<(usize, Step)> = [2048usize, 4096, 8192, n]
            .iter()
            .map(|&rc| {
                let mut st = Step::new(config.clone(), n);
                st.net = st.net.clone().with_row_chunk(rc).unwrap();
                st.run();
                (rc, st)
            })
            .collect();
        let mut best = vec![f64::INFINITY; steps.len()];
        let rounds = if n > 20_000 { 4 } else { 20 };
        for _round in 0..rounds {
            for (i, (_, st)) in steps.iter_mut().enumerate() {
                let t = Instant::now();
                st.run();
                best[i] = best[i].min(t.elapsed().as_secs_f64());
            }
        }
        for ((rc, st), b) in steps.iter().zip(&best) {
            println!(
                "{name} {n} rows, row_chunk {rc}: best {:.1} ms = {:.1} GFLOP/s",
                b * 1e3,
                st.flops() as f64 / b / 1e9,
            );
        }
    }
    let peak = benches::fma_peak_gflops_for(simd::active(), rayon::current_num_threads());
    println!(
        "FMA peak probe ({}) after the runs: {peak:.1} GFLOP/s",
        simd::active()
    );
}

/// Forward + backward of one of the fast preset's nets over `n` rows, the input gradient
/// included (it flows into the hash grid / the features), as the preset calls them: one call
/// over all rows.
fn bench_fast_net(c: &mut Criterion, name: &str, config: MlpConfig, n: usize, peak: f64) {
    if !wanted(name) {
        return;
    }
    let net = Mlp::new(&config).unwrap();
    let x = uniform(n * net.input_width(), -1.0, 1.0, 1);
    let grad_out = uniform(n * net.output_width(), -1e-3, 1e-3, 2);
    let mut grads = net.zero_grads();
    let mut gi = vec![0.0; n * net.input_width()];
    let mut cache = Cache::new();
    let flops = n as u64 * (net.forward_flops_per_row() + net.backward_flops_per_row(true));
    let mut run = || {
        net.forward_train(&x, n, &mut cache).unwrap();
        net.backward(&mut cache, &grad_out, &mut grads, Some(&mut gi))
            .unwrap();
    };
    run();
    let (t, probe) = measure(c, name, flops, 3, peak, &mut run);
    println!(
        "{name}: {:.2} GFLOP per forward + backward; {}",
        flops as f64 / 1e9,
        best_and_median(&t, flops, peak, probe, 2),
    );
}

fn benches(c: &mut Criterion) {
    if std::env::var_os("MLP_TUNE_CHUNKS").is_some() {
        tune_row_chunk();
        return;
    }
    let threads = rayon::current_num_threads();
    let (header, peak) = benches::path_header(threads);
    println!("{header} (measured in this run; ratios below are to this probe)");
    // The spec NeRF trunk: 63 -> 8 x 256, the encoded position concatenated again (first,
    // `[x, h]`) as the input of the 5th layer ("after the 4th", skips = [4]).
    bench_step(
        c,
        "trunk_train_step_65536",
        MlpConfig::spec_nerf_trunk(),
        65_536,
        peak,
    );
    bench_step_chunked(
        c,
        "trunk_train_step_65536_chunks_1024",
        MlpConfig::spec_nerf_trunk(),
        65_536,
        peak,
        Some(1024),
    );
    bench_step(
        c,
        "mlp_2d_field_step_10000",
        MlpConfig::spec_field2d(),
        10_000,
        peak,
    );
    // The fast preset's nets (crate `nerf`): density (hash-grid features -> 64 -> 16, the first
    // output the density, identity output) and colour (16 SH coefficients + 16 features -> 64 ->
    // 64 -> 3, sigmoid).
    bench_fast_net(
        c,
        "fast_density_32_64_16_train_131072",
        MlpConfig::new(vec![32, 64, 16]),
        131_072,
        peak,
    );
    bench_fast_net(
        c,
        "fast_colour_32_64_64_3_train_131072",
        MlpConfig::new(vec![32, 64, 64, 3]).with_output(mlp::Activation::Sigmoid),
        131_072,
        peak,
    );
    bench_step(
        c,
        "tiny_mlp_64_step_65536",
        MlpConfig::new(vec![32, 64, 64, 16]),
        65_536,
        peak,
    );
    let after = benches::fma_peak_gflops_for(simd::active(), threads);
    println!("FMA peak probe after the benches: {after:.1} GFLOP/s");
}

criterion_group!(mlp_benches, benches);
criterion_main!(mlp_benches);
