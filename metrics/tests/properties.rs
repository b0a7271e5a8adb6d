//! Laws of the metrics on random images: bounds, symmetry, monotonicity.

use metrics::*;
use proptest::prelude::*;

/// A random image: (width, height, channels, pixels) with sizes of at least one SSIM window.
fn image() -> impl Strategy<Value = (usize, usize, usize, Vec<f32>)> {
    (11usize..20, 11usize..18, 1usize..4).prop_flat_map(|(w, h, c)| {
        (
            Just(w),
            Just(h),
            Just(c),
            prop::collection::vec(0.0f32..=1.0, w * h * c),
        )
    })
}

/// Two random images of the same size.
fn image_pair() -> impl Strategy<Value = (usize, usize, usize, Vec<f32>, Vec<f32>)> {
    image().prop_flat_map(|(w, h, c, x)| {
        let n = x.len();
        (
            Just(w),
            Just(h),
            Just(c),
            Just(x),
            prop::collection::vec(0.0f32..=1.0, n),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn ssim_lies_between_minus_one_and_one((w, h, c, x, y) in image_pair()) {
        let s = ssim(&x, &y, w, h, c).unwrap();
        prop_assert!((-1.0..=1.0).contains(&s), "ssim {s}");
        for v in ssim_map(&x, &y, w, h, c).unwrap() {
            prop_assert!((-1.0 - 1e-12..=1.0 + 1e-12).contains(&v), "map entry {v}");
        }
    }

    #[test]
    fn ssim_of_inverted_image_lies_in_bounds((w, h, c, x) in image()) {
        // anti-correlated images probe the lower bound
        let y: Vec<f32> = x.iter().map(|v| 1.0 - v).collect();
        let s = ssim(&x, &y, w, h, c).unwrap();
        prop_assert!((-1.0..=1.0).contains(&s), "ssim {s}");
    }

    #[test]
    fn ssim_is_symmetric((w, h, c, x, y) in image_pair()) {
        let a = ssim(&x, &y, w, h, c).unwrap();
        let b = ssim(&y, &x, w, h, c).unwrap();
        prop_assert!((a - b).abs() <= 1e-12, "{a} vs {b}");
    }

    #[test]
    fn ssim_of_an_image_with_itself_is_one((w, h, c, x) in image()) {
        prop_assert_eq!(ssim(&x, &x, w, h, c).unwrap(), 1.0);
    }

    #[test]
    fn psnr_decreases_as_noise_grows(
        (_w, _h, _c, x) in image(),
        seed_noise in prop::collection::vec(-1.0f32..1.0, 11 * 11),
        level in 0.001f32..0.1,
    ) {
        // target in [0.25, 0.75]; y_k = target + a_k n with a_2 = 2 a_1: MSE_2 = 4 MSE_1, so
        // PSNR_2 = PSNR_1 - 10 log10(4) = PSNR_1 - 6.02 dB
        let target: Vec<f32> = x.iter().map(|v| 0.25 + 0.5 * v).collect();
        let noise: Vec<f32> = (0..target.len()).map(|i| seed_noise[i % seed_noise.len()]).collect();
        prop_assume!(noise.iter().any(|n| n.abs() > 1e-3));
        let noisy = |a: f32| target.iter().zip(&noise).map(|(t, n)| t + a * n).collect::<Vec<_>>();
        let p1 = psnr(&noisy(level), &target).unwrap();
        let p2 = psnr(&noisy(2.0 * level), &target).unwrap();
        prop_assert!(p2 < p1, "{p2} !< {p1}");
        prop_assert!((p1 - p2 - 10.0 * 4f64.log10()).abs() < 0.01, "{p1} - {p2}");
    }

    #[test]
    fn psnr_is_minus_ten_log10_of_mse((_w, _h, _c, x, y) in image_pair()) {
        let m = mse(&x, &y).unwrap();
        prop_assert!(m >= 0.0);
        prop_assert_eq!(psnr(&x, &y).unwrap(), -10.0 * m.log10());
        prop_assert_eq!(m, mse(&y, &x).unwrap());
    }

    #[test]
    fn depth_mae_of_a_constant_offset_is_the_offset(
        exact in prop::collection::vec(2.0f32..6.0, 1..200),
        offset in -1.0f32..1.0,
    ) {
        let pred: Vec<f32> = exact.iter().map(|d| d + offset).collect();
        let mask: Vec<bool> = (0..exact.len()).map(|i| i % 3 != 1 || exact.len() == 1).collect();
        let mae = depth_mae(&pred, &exact, &mask).unwrap();
        prop_assert!((mae - offset.abs() as f64).abs() < 1e-5, "{mae} vs {offset}");
    }
}
