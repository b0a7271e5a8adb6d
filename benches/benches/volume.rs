//! Benchmarks of `volume`: compositing 10,000 rays x 64 samples, forward and forward + backward,
//! with the achieved memory bandwidth (criterion's `Throughput::Bytes`: bytes read + written per
//! iteration over the time). The kernels are compute-light since they use vectorised
//! polynomial exponentials; before/after figures are in the `volume` crate docs.

use std::time::Duration;

use criterion::{black_box, criterion_main, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use volume::{composite_backward_into, composite_into, CompositeGrads, CompositeInput};

mod composite_data;
use composite_data::Data;

const RAYS: usize = 10_000;
const SAMPLES: usize = 64;

/// The spec NeRF's shape: 64 stratified samples in [2, 6], densities as a ReLU head puts out.
fn data() -> Data {
    let mut rng = ChaCha8Rng::seed_from_u64(0x7010);
    composite_data::data(&mut rng, &[SAMPLES as u32; RAYS], 4.0 / SAMPLES as f32)
}

fn bench(c: &mut Criterion) {
    let d = data();
    let n = RAYS * SAMPLES;
    let input = CompositeInput::new(SAMPLES, &d.sigmas, &d.rgbs, &d.deltas).with_t(&d.t);
    let (mut rgb, mut depth, mut opacity) = (vec![0.0; 3 * RAYS], vec![0.0; RAYS], vec![0.0; RAYS]);
    let (mut gs, mut gr) = (vec![0.0; n], vec![0.0; 3 * n]);
    let grads = CompositeGrads {
        rgb: &d.grad_rgb,
        depth: Some(&d.grad_depth),
        opacity: None,
    };
    // Forward: reads sigmas, deltas, t (4 B each) and rgbs (12 B) per sample; writes rgb, depth,
    // opacity (20 B) per ray.
    let forward_bytes = (24 * n + 20 * RAYS) as u64;
    // Backward: reads the same inputs plus dL/dC, dL/dD per ray; writes dL/dsigma and dL/dc
    // (16 B per sample). Its first sweep re-reads the sample stash it wrote (cache-resident).
    let backward_bytes = (24 * n + 16 * RAYS + 16 * n) as u64;

    let mut g = c.benchmark_group("volume");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Bytes(forward_bytes));
    g.bench_function("composite_forward_64x10000", |b| {
        b.iter(|| {
            composite_into(black_box(&input), &mut rgb, Some(&mut depth), &mut opacity).unwrap();
        })
    });
    g.throughput(Throughput::Bytes(forward_bytes + backward_bytes));
    g.bench_function("composite_forward_backward_64x10000", |b| {
        b.iter(|| {
            composite_into(black_box(&input), &mut rgb, Some(&mut depth), &mut opacity).unwrap();
            composite_backward_into(black_box(&input), &grads, &mut gs, &mut gr).unwrap();
        })
    });
    g.throughput(Throughput::Bytes(backward_bytes));
    g.bench_function("composite_backward_64x10000", |b| {
        b.iter(|| composite_backward_into(black_box(&input), &grads, &mut gs, &mut gr).unwrap())
    });
    g.finish();
}

mod group {
    // A private module: criterion_group! makes an undocumented `pub fn`.
    criterion::criterion_group!(benches, super::bench);
}
criterion_main!(group::benches);
