//! Helpers shared by the integration tests (`mod common;` in each test file).
// Not every test file uses every helper.
#![allow(dead_code)]

use encoding::Encoding;
use std::f64::consts::PI;

/// `(sin(2^k pi x), cos(2^k pi x))` in f64 from the f32 input `x`, with exact reduction:
/// `y = 2^k x` is exact in f64, `r = y - 2 round(y / 2)` is exact and in `[-1, 1]`, so the
/// only error is f64's own sin/cos (about 1e-16).
pub fn reference(x: f32, k: usize) -> (f64, f64) {
    let y = x as f64 * (1u64 << k) as f64;
    let r = y - 2.0 * (y / 2.0).round();
    ((PI * r).sin(), (PI * r).cos())
}

/// On a rayon pool of `threads` threads: `e.encode(x)`, and from `e.backward(x, go, ..)` the
/// input gradient and the parameter gradients (added into zeros).
pub fn encode_and_backward(
    e: &impl Encoding,
    x: &[f32],
    go: &[f32],
    threads: usize,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let y = e.encode(x).unwrap();
        let mut gx = vec![0.0; x.len()];
        let mut gp = vec![0.0; e.num_params()];
        e.backward(x, go, Some(&mut gx), &mut gp).unwrap();
        (y, gx, gp)
    })
}
