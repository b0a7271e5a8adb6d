//! Benchmarks of `volume`'s packed compositing: 10,000 rays with a seeded, uniformly random
//! 1..=64 samples each (as an occupancy-grid ray marcher emits them), forward and forward +
//! backward (and backward alone), with early termination at `T < 1e-4` and, for comparison, without it.
//! Throughput is in samples (elements) per second.

use std::time::Duration;

use criterion::{black_box, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{composite_packed_backward_into, composite_packed_into, CompositeGrads, PackedInput};

mod composite_data;
use composite_data::Data;

const RAYS: usize = 10_000;
const MAX_SAMPLES: usize = 64;
const EARLY_STOP: f32 = 1e-4;

/// The rays' sample offsets (CSR) and their samples in [2, 6] with the spec's step 4/64
/// (jittered), densities uniform in [0, 10] as a ReLU head puts out: about 0.3 optical depth
/// per sample, so a full 64-sample ray falls below `T = 1e-4` after about 30 samples.
fn data() -> (Vec<u32>, Data) {
    let mut rng = ChaCha8Rng::seed_from_u64(0x7011);
    let lens: Vec<u32> = (0..RAYS)
        .map(|_| rng.gen_range(1..=MAX_SAMPLES as u32))
        .collect();
    let mut offsets = vec![0u32];
    for len in &lens {
        offsets.push(offsets.last().unwrap() + len);
    }
    let d = composite_data::data(&mut rng, &lens, 4.0 / MAX_SAMPLES as f32);
    (offsets, d)
}

/// The forward's outputs, allocated once.
struct Outputs {
    rgb: Vec<f32>,
    depth: Vec<f32>,
    opacity: Vec<f32>,
    used: Vec<u32>,
}

impl Outputs {
    /// The packed forward of `input` into these buffers.
    fn forward(&mut self, input: &PackedInput<'_>) {
        composite_packed_into(
            input,
            &mut self.rgb,
            Some(&mut self.depth),
            &mut self.opacity,
            Some(&mut self.used),
        )
        .unwrap();
    }
}

fn bench(c: &mut Criterion) {
    let (offsets, d) = data();
    let n = d.sigmas.len();
    let base = PackedInput::new(&offsets, &d.sigmas, &d.rgbs, &d.deltas).with_t(&d.t);
    let mut out = Outputs {
        rgb: vec![0.0; 3 * RAYS],
        depth: vec![0.0; RAYS],
        opacity: vec![0.0; RAYS],
        used: vec![0u32; RAYS],
    };
    let (mut gs, mut gr) = (vec![0.0; n], vec![0.0; 3 * n]);
    let grads = CompositeGrads {
        rgb: &d.grad_rgb,
        depth: Some(&d.grad_depth),
        opacity: None,
    };
    let stopped = base.with_early_stop(EARLY_STOP);
    out.forward(&stopped);
    let kept: u64 = out.used.iter().map(|&u| u as u64).sum();
    eprintln!(
        "volume_packed: {RAYS} rays, {n} samples ({:.1} per ray); early stop at {EARLY_STOP} keeps {kept} ({:.1}%)",
        n as f64 / RAYS as f64,
        100.0 * kept as f64 / n as f64
    );

    let mut g = c.benchmark_group("volume_packed");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(n as u64));
    for (name, input) in [("early_stop_1e-4", stopped), ("no_early_stop", base)] {
        g.bench_function(format!("packed_forward_1to64x10000_{name}"), |b| {
            b.iter(|| out.forward(black_box(&input)))
        });
        g.bench_function(format!("packed_forward_backward_1to64x10000_{name}"), |b| {
            b.iter(|| {
                out.forward(black_box(&input));
                composite_packed_backward_into(black_box(&input), &grads, &mut gs, &mut gr)
                    .unwrap();
            })
        });
        g.bench_function(format!("packed_backward_1to64x10000_{name}"), |b| {
            b.iter(|| {
                composite_packed_backward_into(black_box(&input), &grads, &mut gs, &mut gr)
                    .unwrap();
            })
        });
    }
    g.finish();
}

mod group {
    // A private module: criterion_group! makes an undocumented `pub fn`.
    criterion::criterion_group!(benches, super::bench);
}
criterion_main!(group::benches);
