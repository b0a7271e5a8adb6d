//! The stable region of compositing documented in `docs/stability.md` (part 4), and the
//! guards that make it so. Each test names the guard it would catch the removal of:
//!
//! - transmittance from the running optical depth `T_i = exp(-S_i)`, never a product of
//!   `1 - alpha_j` (a product of `f32` factors `1 - 1e-8` is exactly 1: thin media vanish);
//! - alphas and opacity from `-expm1` (`1 - exp(-1e-8)` is exactly 0 in `f32`);
//! - `exp(-S)` clamped to exactly 0 above 87 and `S` saturated at 200 (unclamped, the
//!   polynomial's `2^k` overflows into NaN for huge optical depths, and `inf - inf` can occur);
//! - a backward with no division by `T` and no `exp(+x)` (which give `0 * inf = NaN` once the
//!   transmittance underflows).
//!
//! Figures from `cargo run --release -p stability -- --part volume`
//! (`docs/stability/volume_extremes.csv`): 64 samples, worst colour/opacity/weight error
//! 1.0e-7, worst relative `dL/dsigma` error 5.9e-7; 10,000 samples 3.2e-6 (the colour at
//! tau = 0.01, f32 sums of thousands of weighted colours) and 1.6e-5.

use test_support::rays::ThickRay;
use volume::{
    composite, composite_backward, reference, render_weight_from_density, CompositeGrads,
    CompositeInput,
};

/// The study's rays (`test_support::rays::ThickRay`), with stream 5.
struct Ray(ThickRay);

impl std::ops::Deref for Ray {
    type Target = ThickRay;

    fn deref(&self) -> &ThickRay {
        &self.0
    }
}

impl Ray {
    fn new(tau: f64, n: usize) -> Self {
        Ray(ThickRay::new(tau, n, 5))
    }

    fn input(&self) -> CompositeInput<'_> {
        CompositeInput::new(self.n, &self.sigmas, &self.rgbs, &self.deltas)
            .with_t(&self.t)
            .with_background([0.2, 0.5, 0.9])
    }
}

fn max_diff(a: &[f32], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y).abs())
        .fold(0.0, f64::max)
}

/// Checks one ray against the reference; returns (value error, relative dL/dsigma error).
fn check(ray: &Ray) -> (f64, f64) {
    let input = ray.input();
    let out = composite(&input).unwrap();
    let want = reference::composite(&input).unwrap();
    let w = render_weight_from_density(&ray.sigmas, &ray.deltas, ray.n).unwrap();
    let (_, _, w_ref, _) =
        reference::render_weight_from_density(&ray.sigmas, &ray.deltas, ray.n).unwrap();
    assert!(out.rgb.iter().chain(&out.opacity).all(|v| v.is_finite()));
    assert!(out.depth.unwrap().iter().all(|v| v.is_finite()));
    assert!(w.weights.iter().all(|x| (0.0..=1.0).contains(x)));
    let sum: f64 = w.weights.iter().map(|&x| x as f64).sum();
    assert!(sum <= 1.0 + 1e-6, "weights sum to {sum}");
    let g = [0.7f32, -0.4, 0.25];
    let gi = composite_backward(&input, &CompositeGrads::rgb(&g)).unwrap();
    let gi_ref = reference::composite_backward(&input, &CompositeGrads::rgb(&g)).unwrap();
    assert!(gi.sigmas.iter().chain(&gi.rgbs).all(|v| v.is_finite()));
    let scale = gi_ref.sigmas.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let g_err = max_diff(&gi.sigmas, &gi_ref.sigmas) / scale.max(1e-30);
    let v_err = max_diff(&out.rgb, &want.rgb)
        .max(max_diff(&out.opacity, &want.opacity))
        .max(max_diff(&w.weights, &w_ref))
        .max(max_diff(&gi.rgbs, &gi_ref.rgbs));
    (v_err, if scale > 0.0 { g_err } else { 0.0 })
}

#[test]
fn every_optical_thickness_from_1e_8_to_1e30_is_finite_and_accurate_at_64_samples() {
    // Guards: the clamp of exp(-S) and the saturation of S (huge tau), the division-free
    // backward (T underflows to 0 from tau ~ 2 on: 64 samples x 87 / 64).
    for e in -8..=30 {
        let tau = 10f64.powi(e);
        let (v, g) = check(&Ray::new(tau, 64));
        assert!(v < 2.5e-7, "tau = {tau:e}: value error {v:e}");
        assert!(g < 5e-6, "tau = {tau:e}: relative dL/dsigma error {g:e}");
    }
}

#[test]
fn ten_thousand_samples_of_thin_medium_keep_their_opacity() {
    // Guards: T from the optical depth, opacity from -expm1. At tau = 1e-8 per sample the
    // whole ray has optical depth ~ 1e-4: a product of (1 - alpha) in f32 stays exactly 1 and
    // 1 - T_N is 0, a relative error of 100 %. Here the opacity must be right to 1e-5
    // relative, and the colour to 5e-6 absolute (f32 sums over 10^4 samples; the worst, 3.2e-6,
    // is at tau = 0.01, optical depth ~ 100 over the ray).
    for tau in [1e-8, 1e-4, 1e-2] {
        let ray = Ray::new(tau, 10_000);
        let out = composite(&ray.input()).unwrap();
        let want = reference::composite(&ray.input()).unwrap();
        let rel = (out.opacity[0] as f64 - want.opacity[0]).abs() / want.opacity[0];
        assert!(rel < 1e-5, "tau = {tau:e}: opacity relative error {rel:e}");
        let (v, g) = check(&ray);
        assert!(v < 5e-6, "tau = {tau:e}: value error {v:e}");
        assert!(g < 1e-4, "tau = {tau:e}: relative dL/dsigma error {g:e}");
    }
}

#[test]
fn thin_samples_keep_relative_accuracy_of_their_weights() {
    // Guard: alpha = -expm1(-tau). For tau = 1e-8, 1 - exp(-tau) in f32 is exactly 0.
    let ray = Ray::new(1e-8, 64);
    let w = render_weight_from_density(&ray.sigmas, &ray.deltas, 64).unwrap();
    let (_, _, w_ref, _) =
        reference::render_weight_from_density(&ray.sigmas, &ray.deltas, 64).unwrap();
    for (i, (&a, &b)) in w.weights.iter().zip(&w_ref).enumerate() {
        if b > 0.0 {
            let rel = (a as f64 - b).abs() / b;
            assert!(rel < 1e-6, "sample {i}: weight {a:e} vs {b:e}");
        } else {
            assert_eq!(a, 0.0);
        }
    }
}

#[test]
fn overflowing_and_huge_densities_stay_finite() {
    // sigma * delta overflows to +inf in f32 (3e38 * 2), and the documented corner
    // sigma = 1e30, delta = 1e3: the first sample takes all the weight, nothing is NaN.
    for (sigma, delta) in [(3e38f32, 2.0f32), (1e30, 1e3), (1e30, 1e-30)] {
        let n = 16;
        let (sigmas, deltas) = (vec![sigma; n], vec![delta; n]);
        let rgbs: Vec<f32> = (0..3 * n).map(|i| (i % 5) as f32 / 4.0).collect();
        let input =
            CompositeInput::new(n, &sigmas, &rgbs, &deltas).with_background([0.2, 0.5, 0.9]);
        let out = composite(&input).unwrap();
        let gi = composite_backward(&input, &CompositeGrads::rgb(&[1.0, -1.0, 0.5])).unwrap();
        assert!(gi.sigmas.iter().chain(&gi.rgbs).all(|v| v.is_finite()));
        if sigma * delta >= 100.0 {
            assert_eq!(out.opacity[0], 1.0);
            assert_eq!(
                &out.rgb[..],
                &rgbs[..3],
                "the first sample's colour, exactly"
            );
        }
        let w = render_weight_from_density(&sigmas, &deltas, n).unwrap();
        assert!(w.weights.iter().all(|x| (0.0..=1.0).contains(x)));
        assert!(w.weights.iter().map(|&x| x as f64).sum::<f64>() <= 1.0 + 1e-6);
    }
}

#[test]
fn zero_spacing_shows_the_background_and_has_zero_gradient() {
    // delta = 0 means no interval: alpha = 0 whatever sigma (1e30 * 0 = 0), the background
    // shows exactly and nothing depends on sigma.
    let n = 8;
    let bg = [0.2f32, 0.5, 0.9];
    for sigma in [0.0f32, 1.0, 1e30] {
        let (sigmas, deltas, rgbs) = (vec![sigma; n], vec![0.0f32; n], vec![0.6f32; 3 * n]);
        let input = CompositeInput::new(n, &sigmas, &rgbs, &deltas).with_background(bg);
        let out = composite(&input).unwrap();
        assert_eq!(out.rgb, bg.to_vec());
        assert_eq!(out.opacity, vec![0.0]);
        let gi = composite_backward(&input, &CompositeGrads::rgb(&[1.0; 3])).unwrap();
        assert!(gi.sigmas.iter().chain(&gi.rgbs).all(|&v| v == 0.0));
    }
}

#[test]
fn non_finite_densities_are_errors_naming_the_sample() {
    // Outside the domain: an error, never a NaN render (the trainers then skip the step).
    let n = 4;
    let rgbs = vec![0.5f32; 3 * n];
    let deltas = vec![0.5f32; n];
    for (bad, shown) in [(f32::INFINITY, "inf"), (f32::NAN, "NaN"), (-1.0, "-1")] {
        let sigmas = vec![1.0, 1.0, bad, 1.0];
        let e = composite(&CompositeInput::new(n, &sigmas, &rgbs, &deltas)).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("sigmas[2] must be finite and >= 0, got {shown}")
        );
    }
}
