//! Property tests of the positional encoding: layout, identities, periodicity, determinism.

mod common;

use common::reference;
use encoding::{Encoding, PositionalEncoding, MAX_FREQS};
use proptest::prelude::*;
use std::f64::consts::PI;

// ---- generators ----

/// (d, L, rows of x in [-4, 4]).
fn batch(max_rows: usize) -> impl Strategy<Value = (usize, usize, Vec<f32>)> {
    (1usize..=4, 0usize..=16, 1usize..=max_rows)
        .prop_flat_map(|(d, l, n)| (Just(d), Just(l), prop::collection::vec(-4.0f32..4.0, n * d)))
}

/// Inputs on a dyadic grid (multiples of 2^-20 in [-4, 4]), so that `x + 2` is exact in f32.
fn dyadic_x() -> impl Strategy<Value = f32> {
    (-(4i32 << 20)..(4i32 << 20)).prop_map(|i| i as f32 / (1 << 20) as f32)
}

/// Index of `sin(2^k pi x_j)` in an output row with the raw input; cos is `d` further.
fn sin_index(d: usize, k: usize, j: usize) -> usize {
    d + 2 * k * d + j
}

proptest! {
    #[test]
    fn output_dim_is_d_times_one_plus_two_l(d in 1usize..=16, l in 0usize..=MAX_FREQS) {
        let pe = PositionalEncoding::new(d, l).unwrap();
        prop_assert_eq!(pe.input_dim(), d);
        prop_assert_eq!(pe.output_dim(), d * (1 + 2 * l));
        prop_assert_eq!(pe.num_params(), 0);
        if l > 0 {
            let bare = PositionalEncoding::with_options(d, l, false).unwrap();
            prop_assert_eq!(bare.output_dim(), 2 * d * l);
        }
    }

    #[test]
    fn first_d_outputs_are_the_input((d, l, x) in batch(20)) {
        let pe = PositionalEncoding::new(d, l).unwrap();
        let y = pe.encode(&x).unwrap();
        let od = pe.output_dim();
        for (xr, yr) in x.chunks(d).zip(y.chunks(od)) {
            prop_assert_eq!(&yr[..d], xr);
        }
    }

    #[test]
    fn sin_squared_plus_cos_squared_is_one((d, l, x) in batch(20)) {
        let pe = PositionalEncoding::new(d, l).unwrap();
        let y = pe.encode(&x).unwrap();
        for yr in y.chunks(pe.output_dim()) {
            for k in 0..l {
                for j in 0..d {
                    let s = yr[sin_index(d, k, j)] as f64;
                    let c = yr[sin_index(d, k, j) + d] as f64;
                    prop_assert!((s * s + c * c - 1.0).abs() < 5e-7, "k {} j {}: {} {}", k, j, s, c);
                }
            }
        }
    }

    #[test]
    fn term_k_of_dim_j_is_sin_and_cos_of_two_to_the_k_pi_x((d, l, x) in batch(20)) {
        let pe = PositionalEncoding::new(d, l).unwrap();
        let y = pe.encode(&x).unwrap();
        for (xr, yr) in x.chunks(d).zip(y.chunks(pe.output_dim())) {
            for k in 0..l {
                for j in 0..d {
                    let (s, c) = reference(xr[j], k);
                    let i = sin_index(d, k, j);
                    prop_assert!((yr[i] as f64 - s).abs() < 2e-7, "sin k {} x {}", k, xr[j]);
                    prop_assert!((yr[i + d] as f64 - c).abs() < 2e-7, "cos k {} x {}", k, xr[j]);
                }
            }
        }
    }

    #[test]
    fn shifting_a_dyadic_x_by_two_leaves_every_term_unchanged(
        x in prop::collection::vec(dyadic_x(), 3), l in 0usize..=MAX_FREQS,
    ) {
        // x + 2 is exact here, and 2^(k+1) (x + 2) differs from 2^(k+1) x by a multiple of 4,
        // so the reduced argument and the quadrant are the same: bit-identical terms.
        let pe = PositionalEncoding::new(3, l).unwrap();
        let shifted: Vec<f32> = x.iter().map(|v| v + 2.0).collect();
        let (a, b) = (pe.encode(&x).unwrap(), pe.encode(&shifted).unwrap());
        prop_assert_eq!(&a[3..], &b[3..]);
    }

    #[test]
    fn shifting_any_x_by_two_changes_terms_only_by_the_input_rounding(
        x in -4.0f32..4.0, l in 1usize..=16,
    ) {
        // x + 2 rounds by delta = (x + 2) - 2 - x (exact in f64); term k moves by at most
        // 2^k pi |delta| (the derivative bound) plus the terms' own rounding.
        let pe = PositionalEncoding::new(1, l).unwrap();
        let xs = x + 2.0;
        let delta = (xs as f64 - 2.0 - x as f64).abs();
        let (a, b) = (pe.encode(&[x]).unwrap(), pe.encode(&[xs]).unwrap());
        for k in 0..l {
            let tol = (1u64 << k) as f64 * PI * delta + 4e-7;
            for i in [1 + 2 * k, 2 + 2 * k] {
                prop_assert!((a[i] as f64 - b[i] as f64).abs() <= tol, "k {} x {}", k, x);
            }
        }
    }

    #[test]
    fn encoding_a_slice_of_a_batch_gives_that_slice_of_the_output(
        (d, l, x) in batch(3000), cut in any::<prop::sample::Index>(),
    ) {
        // Batches above 1,024 rows run in parallel chunks; a sub-batch starts its chunks
        // elsewhere. Every row must still come out bit-identical, forward and backward.
        let pe = PositionalEncoding::new(d, l).unwrap();
        let (n, od) = (x.len() / d, pe.output_dim());
        let (a, b) = (cut.index(n), n);
        let whole = pe.encode(&x).unwrap();
        let part = pe.encode(&x[a * d..b * d]).unwrap();
        prop_assert_eq!(&whole[a * od..b * od], &part[..]);

        let g: Vec<f32> = (0..n * od).map(|i| ((i * 7919) % 13) as f32 / 13.0 - 0.5).collect();
        let mut gx_whole = vec![0.0; n * d];
        pe.backward(&x, &g, Some(&mut gx_whole), &mut []).unwrap();
        let mut gx_part = vec![0.0; (b - a) * d];
        pe.backward(&x[a * d..], &g[a * od..], Some(&mut gx_part), &mut []).unwrap();
        prop_assert_eq!(&gx_whole[a * d..], &gx_part[..]);
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let pe = PositionalEncoding::new(3, 10).unwrap();
    let n = 10_000;
    let x: Vec<f32> = (0..3 * n)
        .map(|i| ((i * 2_654_435_761usize) % 8_000) as f32 / 1_000.0 - 4.0)
        .collect();
    let g: Vec<f32> = (0..63 * n)
        .map(|i| ((i * 40_503) % 17) as f32 / 17.0 - 0.5)
        .collect();
    let run = |threads: usize| {
        let (y, gx, _) = common::encode_and_backward(&pe, &x, &g, threads);
        (y, gx)
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(5));
    // And row by row, serially, the same numbers.
    for r in [0, 1_023, 1_024, 5_000, n - 1] {
        assert_eq!(
            pe.encode(&x[3 * r..3 * r + 3]).unwrap(),
            one.0[63 * r..63 * r + 63]
        );
    }
}
