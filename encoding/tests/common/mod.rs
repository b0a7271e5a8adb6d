//! Helpers shared by the integration tests (`mod common;` in each test file).

use std::f64::consts::PI;

/// `(sin(2^k pi x), cos(2^k pi x))` in f64 from the f32 input `x`, with exact reduction:
/// `y = 2^k x` is exact in f64, `r = y - 2 round(y / 2)` is exact and in `[-1, 1]`, so the
/// only error is f64's own sin/cos (about 1e-16).
pub fn reference(x: f32, k: usize) -> (f64, f64) {
    let y = x as f64 * (1u64 << k) as f64;
    let r = y - 2.0 * (y / 2.0).round();
    ((PI * r).sin(), (PI * r).cos())
}
