//! Accuracy of the sin/cos terms at high frequencies, against an f64 reference, compared
//! with the naive f32 formula the crate avoids; and a hand-worked example.

mod common;

use common::reference;
use encoding::{Encoding, PositionalEncoding};
use std::f64::consts::PI;

/// The formula this crate avoids: form the argument in f32, then call sin/cos.
fn naive(x: f32, k: u32) -> (f32, f32) {
    let arg = ((1u32 << k) as f32 * std::f32::consts::PI) * x;
    (arg.sin(), arg.cos())
}

/// 400,001 inputs evenly spaced in [-4, 4].
fn grid() -> Vec<f32> {
    (0..=400_000)
        .map(|i| -4.0 + 8.0 * i as f32 / 400_000.0)
        .collect()
}

/// Max |error| over all sin/cos terms: (naive, this crate).
fn max_errors(num_freqs: usize) -> (f64, f64) {
    let x = grid();
    let pe = PositionalEncoding::new(1, num_freqs).unwrap();
    let y = pe.encode(&x).unwrap();
    let od = pe.output_dim();
    let (mut worst_naive, mut worst_ours) = (0.0f64, 0.0f64);
    for (i, &xi) in x.iter().enumerate() {
        let row = &y[i * od..(i + 1) * od];
        assert_eq!(row[0], xi);
        for k in 0..num_freqs {
            let (s, c) = reference(xi, k);
            let (ns, nc) = naive(xi, k as u32);
            worst_naive = worst_naive
                .max((ns as f64 - s).abs())
                .max((nc as f64 - c).abs());
            worst_ours = worst_ours
                .max((row[1 + 2 * k] as f64 - s).abs())
                .max((row[2 + 2 * k] as f64 - c).abs());
        }
    }
    (worst_naive, worst_ours)
}

#[test]
fn accuracy_at_l10_and_l16() {
    let (naive10, ours10) = max_errors(10);
    let (naive16, ours16) = max_errors(16);
    println!("L = 10: naive {naive10:.3e}, ours {ours10:.3e}");
    println!("L = 16: naive {naive16:.3e}, ours {ours16:.3e}");
    // Ours: a few f32 roundings of a value in [-1, 1], whatever the frequency.
    assert!(ours10 < 1e-6, "L = 10: {ours10:e}");
    assert!(ours16 < 1e-6, "L = 16: {ours16:e}");
    // The naive formula loses about |arg| * 2^-24: ~3e-4 at L = 10, ~2e-2 at L = 16.
    assert!(
        naive10 > 1e-5,
        "L = 10 naive unexpectedly good: {naive10:e}"
    );
    assert!(
        naive16 > 1e-3,
        "L = 16 naive unexpectedly good: {naive16:e}"
    );
    assert!(naive16 > 1000.0 * ours16);
}

#[test]
fn backward_is_accurate_at_the_top_frequency() {
    // d/dx sin(2^k pi x) = 2^k pi cos(2^k pi x): pick out one term with a one-hot grad_out.
    let pe = PositionalEncoding::with_options(1, 16, false).unwrap();
    let x: Vec<f32> = (0..=4_000)
        .map(|i| -4.0 + 8.0 * i as f32 / 4_000.0)
        .collect();
    let k = 15;
    let w = (1u64 << k) as f64 * PI;
    let mut g = vec![0.0f32; x.len() * pe.output_dim()];
    for i in 0..x.len() {
        g[i * pe.output_dim() + 2 * k] = 1.0; // the sin term of frequency k
    }
    let mut gx = vec![0.0; x.len()];
    pe.backward(&x, &g, Some(&mut gx), &mut []).unwrap();
    let worst = x
        .iter()
        .zip(&gx)
        .map(|(&xi, &gi)| (gi as f64 - w * reference(xi, k).1).abs() / w)
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "relative error {worst:e}");
}

#[test]
fn hand_worked_example_quarter_with_two_frequencies() {
    // x = 0.25, L = 2:
    //   k = 0: sin(pi/4) = cos(pi/4) = 0.70710678
    //   k = 1: sin(pi/2) = 1, cos(pi/2) = 0
    let pe = PositionalEncoding::new(1, 2).unwrap();
    let y = pe.encode(&[0.25]).unwrap();
    let want = [0.25, 0.707_106_77, 0.707_106_77, 1.0, 0.0];
    assert_eq!(y.len(), 5);
    for (a, b) in y.iter().zip(want) {
        approx::assert_abs_diff_eq!(*a, b, epsilon = 1e-7);
    }
}

#[test]
fn hand_worked_example_two_dims_layout() {
    // x = (0.25, 0.5), L = 1: [x1, x2, sin(pi x1), sin(pi x2), cos(pi x1), cos(pi x2)]
    //                        = [0.25, 0.5, 0.7071, 1, 0.7071, 0]
    let pe = PositionalEncoding::new(2, 1).unwrap();
    let y = pe.encode(&[0.25, 0.5]).unwrap();
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let want = [0.25, 0.5, h, 1.0, h, 0.0];
    for (a, b) in y.iter().zip(want) {
        approx::assert_abs_diff_eq!(*a, b, epsilon = 1e-7);
    }
}
