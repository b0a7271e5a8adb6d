//! The stable region of the positional encoding documented in `docs/stability.md` (part 1):
//! the project's exact argument reduction keeps every term within 2e-7 of the `f64` value for
//! every `L` up to 24 and `|x|` up to 4, where the naive `f32` formula's error grows as
//! `2^k pi |x| 2^-24` (measured by `cargo run --release -p benches --bin stability -- --part pe`).

use encoding::{ArgumentReduction, Encoding, PositionalEncoding};

/// The worst absolute error of each frequency's sin/cos terms, `k = 0..l`, over `x`, against
/// `f64` terms of the same `f32` inputs.
fn worst_per_term(pe: &PositionalEncoding, x: &[f32]) -> Vec<f64> {
    let l = pe.num_freqs();
    let y = pe.encode(x).unwrap();
    let mut worst = vec![0.0f64; l];
    for (i, &xi) in x.iter().enumerate() {
        for (k, w) in worst.iter_mut().enumerate() {
            let (s, c) = ((1u64 << k) as f64 * std::f64::consts::PI * xi as f64).sin_cos();
            let (gs, gc) = (y[i * 2 * l + 2 * k] as f64, y[i * 2 * l + 2 * k + 1] as f64);
            *w = w.max((gs - s).abs()).max((gc - c).abs());
        }
    }
    worst
}

/// 40,001 inputs evenly spread over `[-r, r]` (with an offset, so that most are
/// not dyadic rationals whose terms are trivially exact; 0.318 is not meant as 1/pi).
#[allow(clippy::approx_constant)]
fn grid(r: f32) -> Vec<f32> {
    (0..=40_000)
        .map(|i| -r + 2.0 * r * (i as f32 + 0.318) / 40_001.0)
        .collect()
}

#[test]
fn exact_reduction_is_within_2e7_of_f64_for_every_l_up_to_24() {
    // Measured worst: 8.9e-8 at every k (docs/stability.md, pe_error.csv).
    let pe = PositionalEncoding::with_options(1, 24, false).unwrap();
    assert_eq!(pe.reduction(), ArgumentReduction::Exact);
    for r in [1.0f32, 4.0] {
        let worst = worst_per_term(&pe, &grid(r));
        for (k, w) in worst.iter().enumerate() {
            assert!(*w < 2e-7, "|x| <= {r}, k = {k}: error {w:e}");
        }
    }
}

#[test]
fn naive_f32_error_grows_with_the_argument() {
    // The naive argument fl(fl(2^k pi) x) is off by about |2^k pi x| 2^-24 (half an ulp) plus
    // the rounding of pi (relative 2.8e-8): for |x| <= 1 and k = 9 (L = 10), 2^9 pi 6e-8 ~ 1e-4
    // (measured 1.05e-4); for k = 19 (L = 20) about 0.1 (measured 0.106). The exact reduction
    // stays at 1e-7 in both (test above), so the option changes what it says it does.
    let pe = PositionalEncoding::with_options(1, 24, false)
        .unwrap()
        .with_reduction(ArgumentReduction::NaiveF32);
    let worst = worst_per_term(&pe, &grid(1.0));
    assert!(worst[3] < 5e-6, "k = 3: {:e}", worst[3]);
    assert!((3e-5..5e-4).contains(&worst[9]), "k = 9: {:e}", worst[9]);
    assert!((0.03..0.5).contains(&worst[19]), "k = 19: {:e}", worst[19]);
    assert!(worst[23] > 0.5, "k = 23 is noise: {:e}", worst[23]);
    // Monotone growth by about 2x a frequency (within rounding luck) from k = 6 on.
    for k in 6..23 {
        assert!(
            worst[k + 1] > 1.3 * worst[k],
            "k = {k}: {:e} -> {:e}",
            worst[k],
            worst[k + 1]
        );
    }
}

#[test]
fn both_reductions_agree_at_low_frequencies_forward_and_backward() {
    // L = 4 at |x| <= 1: the naive error is below 2e-6, so the two encodings and their input
    // gradients agree to that (times the frequency 2^3 pi for the gradient).
    let exact = PositionalEncoding::new(3, 4).unwrap();
    let naive = exact.with_reduction(ArgumentReduction::NaiveF32);
    let x: Vec<f32> = grid(1.0).into_iter().take(3 * 10_000).collect();
    let (ye, yn) = (exact.encode(&x).unwrap(), naive.encode(&x).unwrap());
    let d = ye
        .iter()
        .zip(&yn)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(d < 2e-6, "forward differs by {d:e}");
    let g: Vec<f32> = (0..ye.len())
        .map(|i| ((i % 7) as f32 - 3.0) * 0.1)
        .collect();
    let (mut ge, mut gn) = (vec![0.0; x.len()], vec![0.0; x.len()]);
    exact.backward(&x, &g, Some(&mut ge), &mut []).unwrap();
    naive.backward(&x, &g, Some(&mut gn), &mut []).unwrap();
    let d = ge
        .iter()
        .zip(&gn)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(d < 5e-4, "backward differs by {d:e}");
}
