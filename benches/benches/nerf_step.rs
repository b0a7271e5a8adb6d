//! The spec NeRF training step end to end (rays -> samples -> encoding -> MLPs -> compositing
//! -> backward -> Adam), as a table: seconds per step (median of 5 after one warm-up step),
//! samples per second, GFLOP/s against the FMA peak probe of the same run, and the process's
//! peak resident memory (VmHWM), which is what the PyTorch reference's 9.0 GB is compared with.
//!
//! `cargo bench -p benches --bench nerf_step` runs the course's 10,000 rays x 64 samples
//! (chunks of 1,024 rays); `NERF_STEP_RAYS=1024` (or a comma-separated list) picks other
//! batch sizes, `NERF_STEP_CHUNK` another chunk. Each size runs in a fresh child process so
//! that its peak memory is its own.

use std::process::Command;

use camera::{Intrinsics, Pose};
use nerf::{NerfConfig, Trainer};

const STEPS: usize = 5;

fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let l = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    Some(l.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

/// A stand-in for the lego training set: 100 views of 200x200 around the origin (the step's
/// cost does not depend on the pixel values).
fn split() -> scene::Split {
    let k = Intrinsics::from_focal(277.78, 200, 200).unwrap();
    let poses: Vec<Pose> = (0..100)
        .map(|i| {
            let a = i as f32 * 0.7;
            let z = 1.0 + (i % 5) as f32 * 0.5;
            Pose::look_at([4.0 * a.cos(), 4.0 * a.sin(), z], [0.0; 3], [0.0, 0.0, 1.0]).unwrap()
        })
        .collect();
    let images: Vec<f32> = (0..100 * 200 * 200 * 3)
        .map(|i| (i % 251) as f32 / 251.0)
        .collect();
    scene::Split::new(k, poses, images).unwrap()
}

fn child(rays: usize, chunk: usize) {
    let mut config = NerfConfig::spec();
    config.train.batch_rays = rays;
    config.train.chunk_rays = chunk;
    let mut t = Trainer::new(config, &split()).unwrap();
    let samples = rays * 64;
    let flops = (t.field().forward_flops_per_sample() + t.field().backward_flops_per_sample())
        as f64
        * samples as f64;
    t.step().unwrap(); // warm-up: buffers sized, pages touched
    let mut times: Vec<f64> = (0..STEPS)
        .map(|_| {
            let t0 = std::time::Instant::now();
            t.step().unwrap();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let median = times[STEPS / 2];
    let peak = peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / 1e9);
    let probe = benches::fma_peak_gflops_for(simd::active(), rayon::current_num_threads());
    let gflops = flops / median / 1e9;
    println!(
        "| {rays} x 64 | {chunk} | {median:.2} | {:.2} | {:.0} | {gflops:.0} ({:.2} of {probe:.0}) | {peak:.2} | {:.2} |",
        times[0],
        samples as f64 / median,
        gflops / probe,
        t.workspace_bytes() as f64 / 1e9,
    );
}

fn main() {
    nerf::keep_freed_memory();
    if let Ok(spec) = std::env::var("NERF_STEP_CHILD") {
        let mut it = spec.split(',').map(|v| v.parse::<usize>().unwrap());
        child(it.next().unwrap(), it.next().unwrap());
        return;
    }
    // `cargo bench` passes `--bench`; a plain `cargo test --benches` run passes nothing and
    // should stay quick: then only the 1,024-ray step runs.
    let bench = std::env::args().any(|a| a == "--bench");
    let sizes = std::env::var("NERF_STEP_RAYS").unwrap_or_else(|_| {
        if bench {
            "10000".into()
        } else {
            "1024".into()
        }
    });
    let chunk: usize = std::env::var("NERF_STEP_CHUNK").map_or(1024, |c| c.parse().unwrap());
    println!("spec NeRF training step (PE 10/4, 8 x 256 + skip, colour 128), {STEPS} timed steps after one warm-up, {} threads", rayon::current_num_threads());
    println!("{}", simd::describe());
    println!("| batch | chunk rays | median s/step | best s/step | samples/s | GFLOP/s (of the path's FMA probe) | peak RSS GB | chunk workspace GB |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let exe = std::env::current_exe().unwrap();
    for rays in sizes.split(',').map(|s| s.trim().parse::<usize>().unwrap()) {
        let status = Command::new(&exe)
            .env("NERF_STEP_CHILD", format!("{rays},{chunk}"))
            .status()
            .unwrap();
        assert!(status.success(), "the {rays}-ray step failed");
    }
}
