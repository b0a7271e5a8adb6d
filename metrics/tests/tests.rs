//! Worked examples of every metric, and SSIM against a slow, obviously correct reference.

use approx::assert_relative_eq;
use metrics::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_image(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(0.0..1.0)).collect()
}

/// SSIM map by the definition: for every valid window and channel, the 2-D weighted sums
/// `w(i, j) = g[i] g[j]` written out directly (no separable filter, no clamping).
fn reference_ssim_map(x: &[f32], y: &[f32], w: usize, h: usize, c: usize) -> Vec<f64> {
    let g = ssim_gaussian_window();
    let (c1, c2) = (1e-4, 9e-4);
    let mut map = Vec::new();
    for r in 0..=h - 11 {
        for col in 0..=w - 11 {
            for k in 0..c {
                let (mut mx, mut my, mut mxx, mut myy, mut mxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
                for i in 0..11 {
                    for j in 0..11 {
                        let wt = g[i] * g[j];
                        let idx = ((r + i) * w + col + j) * c + k;
                        let (a, b) = (x[idx] as f64, y[idx] as f64);
                        mx += wt * a;
                        my += wt * b;
                        mxx += wt * a * a;
                        myy += wt * b * b;
                        mxy += wt * a * b;
                    }
                }
                let (sxx, syy, sxy) = (mxx - mx * mx, myy - my * my, mxy - mx * my);
                map.push(
                    (2.0 * mx * my + c1) * (2.0 * sxy + c2)
                        / ((mx * mx + my * my + c1) * (sxx + syy + c2)),
                );
            }
        }
    }
    map
}

/// An 11 x 11 grey image of 0.25 with a centre pixel of 0.75 (a spike of d = 0.5).
///
/// Its single window has centre weight w_c = g[5]^2, g[5] = 1 / (1 + 2 (e^-1/4.5 + e^-4/4.5 +
/// e^-9/4.5 + e^-16/4.5 + e^-25/4.5)) = 1 / (1 + 2 * 1.379616) = 1 / 3.759233 = 0.266012, so
/// w_c = 0.0707622; mean mu = 0.25 + 0.5 w_c = 0.285381 and variance
/// d^2 w_c (1 - w_c) = 0.25 * 0.0707622 * 0.9292378 = 0.0164387.
fn spike() -> Vec<f32> {
    let mut x = vec![0.25f32; 121];
    x[60] = 0.75;
    x
}
const SPIKE_MU: f64 = 0.285381;
const SPIKE_VAR: f64 = 0.0164387;

#[test]
fn psnr_of_a_known_mse_is_hand_worked() {
    // differences 0.1, 0.1, -0.2, 0: MSE = (0.01 + 0.01 + 0.04 + 0) / 4 = 0.015,
    // PSNR = -10 log10(0.015) = 18.2391 dB
    let pred = [0.6f32, 0.6, 0.3, 0.5];
    let target = [0.5f32, 0.5, 0.5, 0.5];
    assert_relative_eq!(mse(&pred, &target).unwrap(), 0.015, max_relative = 1e-6);
    assert_relative_eq!(psnr(&pred, &target).unwrap(), 18.2391, epsilon = 1e-3);
    // MSE 1e-4 -> 40 dB; halving the MSE adds 10 log10(2) = 3.0103 dB
    assert_relative_eq!(psnr_from_mse(1e-4).unwrap(), 40.0, epsilon = 1e-12);
    assert_relative_eq!(psnr_from_mse(5e-5).unwrap(), 43.0103, epsilon = 1e-4);
}

#[test]
fn psnr_of_identical_images_is_infinite() {
    let x = vec![0.3f32; 30];
    assert_eq!(psnr(&x, &x).unwrap(), f64::INFINITY);
}

#[test]
fn ssim_of_identical_images_is_one() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let x = random_image(&mut rng, 20 * 15 * 3);
    assert_eq!(ssim(&x, &x, 20, 15, 3).unwrap(), 1.0);
    // constant images too (0 / 0 avoided by C1, C2)
    assert_eq!(ssim(&[0.0; 121], &[0.0; 121], 11, 11, 1).unwrap(), 1.0);
}

#[test]
fn ssim_is_symmetric() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let x = random_image(&mut rng, 17 * 13 * 3);
    let y = random_image(&mut rng, 17 * 13 * 3);
    assert_relative_eq!(
        ssim(&x, &y, 17, 13, 3).unwrap(),
        ssim(&y, &x, 17, 13, 3).unwrap(),
        max_relative = 1e-12
    );
}

#[test]
fn ssim_of_constant_images_is_the_luminance_term() {
    // 0.5 against 0.75 over 14 x 12 x 3: every window has sigma = 0, so the contrast-structure
    // term is (0 + C2) / (0 + C2) = 1 and SSIM = (2 * 0.5 * 0.75 + 1e-4) / (0.25 + 0.5625 + 1e-4)
    // = 0.7501 / 0.8126 = 0.923086
    let s = ssim(&[0.5; 14 * 12 * 3], &[0.75; 14 * 12 * 3], 14, 12, 3).unwrap();
    assert_relative_eq!(s, 0.7501 / 0.8126, max_relative = 1e-12);
    assert_relative_eq!(s, 0.923086, epsilon = 1e-6);
    // black against white: (0 + 1e-4) / (0 + 1 + 1e-4) = 9.999e-5
    let s = ssim(&[0.0; 121], &[1.0; 121], 11, 11, 1).unwrap();
    assert_relative_eq!(s, 1e-4 / 1.0001, max_relative = 1e-12);
}

#[test]
fn ssim_of_a_shifted_spike_is_hand_worked() {
    // y = x + 0.25: same variance, covariance = variance, so the contrast-structure term is 1 and
    // SSIM = (2 mu (mu + 0.25) + C1) / (mu^2 + (mu + 0.25)^2 + C1)
    //      = (2 * 0.285381 * 0.535381 + 1e-4) / (0.081442 + 0.286633 + 1e-4) = 0.830244
    let x = spike();
    let y: Vec<f32> = x.iter().map(|v| v + 0.25).collect();
    let s = ssim(&x, &y, 11, 11, 1).unwrap();
    let mu = SPIKE_MU;
    let expected = (2.0 * mu * (mu + 0.25) + 1e-4) / (mu * mu + (mu + 0.25).powi(2) + 1e-4);
    assert_relative_eq!(s, expected, max_relative = 1e-5);
    assert_relative_eq!(s, 0.830244, epsilon = 1e-5);
}

#[test]
fn ssim_of_a_scaled_spike_is_hand_worked() {
    // y = 0.5 x: mu_y = 0.5 mu, sigma_y^2 = 0.25 var, sigma_xy = 0.5 var, so
    // luminance (2 * 0.5 mu^2 + C1) / (1.25 mu^2 + C1) = (0.081442 + 1e-4) / (0.101803 + 1e-4)
    //   = 0.800196,
    // contrast-structure (2 * 0.5 var + C2) / (1.25 var + C2) = 0.017339 / 0.021448 = 0.808392,
    // SSIM = 0.800196 * 0.808392 = 0.646872
    let x = spike();
    let y: Vec<f32> = x.iter().map(|v| 0.5 * v).collect();
    let (mu, var) = (SPIKE_MU, SPIKE_VAR);
    let l = (mu * mu + 1e-4) / (1.25 * mu * mu + 1e-4);
    let cs = (var + 9e-4) / (1.25 * var + 9e-4);
    let s = ssim(&x, &y, 11, 11, 1).unwrap();
    assert_relative_eq!(s, l * cs, max_relative = 1e-5);
    assert_relative_eq!(s, 0.646872, epsilon = 1e-5);
}

#[test]
fn ssim_of_an_inverted_spike_is_negative() {
    // y = 1 - x: covariance = -var, so contrast-structure (-2 var + C2) / (2 var + C2)
    // = -0.031977 / 0.033777 = -0.946710; luminance (2 mu (1 - mu) + C1) / (mu^2 + (1 - mu)^2 + C1)
    // = 0.407979 / 0.592222 = 0.688892; SSIM = -0.652181
    let x = spike();
    let y: Vec<f32> = x.iter().map(|v| 1.0 - v).collect();
    let s = ssim(&x, &y, 11, 11, 1).unwrap();
    assert_relative_eq!(s, -0.652181, epsilon = 1e-5);
}

#[test]
fn ssim_map_matches_the_direct_definition() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (w, h, c) = (23, 17, 3);
    let x = random_image(&mut rng, w * h * c);
    let y: Vec<f32> = x
        .iter()
        .map(|v| (v + rng.gen_range(-0.2..0.2f32)).clamp(0.0, 1.0))
        .collect();
    let map = ssim_map(&x, &y, w, h, c).unwrap();
    let reference = reference_ssim_map(&x, &y, w, h, c);
    assert_eq!(map.len(), (h - 10) * (w - 10) * c);
    for (a, b) in map.iter().zip(&reference) {
        assert_relative_eq!(a, b, max_relative = 1e-10, epsilon = 1e-12);
    }
    let mean = reference.iter().sum::<f64>() / reference.len() as f64;
    assert_relative_eq!(ssim(&x, &y, w, h, c).unwrap(), mean, max_relative = 1e-10);
}

#[test]
fn ssim_uses_valid_windows_only() {
    // 12 x 11: two windows, at columns 0 and 1. Changing only column 0 touches the first
    // window alone, so the second map entry stays 1.
    let x = vec![0.5f32; 12 * 11];
    let mut y = x.clone();
    for r in 0..11 {
        y[r * 12] = 0.9;
    }
    let map = ssim_map(&x, &y, 12, 11, 1).unwrap();
    assert_eq!(map.len(), 2);
    assert!(map[0] < 0.999);
    assert_eq!(map[1], 1.0);
}

#[test]
fn ssim_is_the_mean_over_channels() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (w, h) = (15, 12);
    let x = random_image(&mut rng, w * h * 3);
    let y = random_image(&mut rng, w * h * 3);
    let plane = |v: &[f32], k: usize| v.iter().skip(k).step_by(3).copied().collect::<Vec<_>>();
    let per_channel: f64 = (0..3)
        .map(|k| ssim(&plane(&x, k), &plane(&y, k), w, h, 1).unwrap())
        .sum::<f64>()
        / 3.0;
    assert_relative_eq!(
        ssim(&x, &y, w, h, 3).unwrap(),
        per_channel,
        max_relative = 1e-12
    );
}

#[test]
fn ssim_decreases_as_noise_grows() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (w, h) = (32, 32);
    // a smooth image (gradient plus a disc) and one fixed noise pattern, scaled
    let x: Vec<f32> = (0..w * h * 3)
        .map(|i| {
            let (p, k) = (i / 3, i % 3);
            let (u, v) = ((p % w) as f32, (p / w) as f32);
            let disc = if (u - 16.0).powi(2) + (v - 16.0).powi(2) < 64.0 {
                0.3
            } else {
                0.0
            };
            0.2 + 0.4 * u / w as f32 + disc + 0.05 * k as f32
        })
        .collect();
    let noise: Vec<f32> = (0..x.len()).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mut last = 1.0;
    for level in [0.01f32, 0.03, 0.1, 0.3] {
        let y: Vec<f32> = x.iter().zip(&noise).map(|(a, n)| a + level * n).collect();
        let s = ssim(&x, &y, w, h, 3).unwrap();
        assert!(s < last, "noise {level}: ssim {s} is not below {last}");
        last = s;
    }
    assert!(last < 0.5);
}

#[test]
fn view_metrics_agree_with_the_functions() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let x = random_image(&mut rng, 12 * 12 * 3);
    let y = random_image(&mut rng, 12 * 12 * 3);
    let v = ViewMetrics::evaluate(3, &x, &y, 12, 12, 3)
        .unwrap()
        .with_depth_mae(0.25);
    assert_eq!(v.view, 3);
    assert_eq!(v.psnr, psnr(&x, &y).unwrap());
    assert_eq!(v.ssim, ssim(&x, &y, 12, 12, 3).unwrap());
    assert_eq!(v.depth_mae, Some(0.25));
    let json = serde_json::to_string(&v).unwrap();
    let back: ViewMetrics = serde_json::from_str(&json).unwrap();
    assert_eq!(back, v);
}

#[test]
fn errors_say_what_was_wrong() {
    let e = ssim(&[0.0; 100], &[0.0; 100], 10, 10, 1).unwrap_err();
    assert_eq!(
        e.to_string(),
        "image is 10 x 10 pixels, smaller than the 11 x 11 SSIM window"
    );
    let e = psnr(&[0.0; 3], &[0.0; 4]).unwrap_err();
    assert_eq!(e.to_string(), "pred has 3 values but target has 4");
    let e = psnr(&[0.0, f32::NAN], &[0.0; 2]).unwrap_err();
    assert_eq!(e.to_string(), "pred[1] is NaN (every value must be finite)");
    let e = ssim(&[0.0; 120], &[0.0; 121], 11, 11, 1).unwrap_err();
    assert_eq!(
        e.to_string(),
        "pred has 120 values, expected 11 x 11 x 1 = 121"
    );
}
