//! The opacity sparsity loss: its gradient through the shared finite-difference harness
//! (ordinary, faint, opaque and extreme densities, a planted error caught), its closed forms,
//! what it rewards, and what it refuses.

mod common;

use common::assert_caught;
use gradcheck::{assert_gradients, Config, Differentiable};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{opacity_sparsity, opacity_sparsity_backward_into, Error};

/// `weight * L(sigmas)` with the analytic vjp; `plant` scales the gradient of one point.
struct Sparsity {
    name: &'static str,
    sigmas: Vec<f32>,
    delta: f32,
    weight: f32,
    plant: Option<(usize, f32)>,
}

impl Differentiable for Sparsity {
    fn name(&self) -> String {
        format!("opacity sparsity {} (plant {:?})", self.name, self.plant)
    }
    fn point(&self) -> Vec<f32> {
        self.sigmas.clone()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        vec![(self.weight as f64 * opacity_sparsity(x, self.delta).expect("valid input")) as f32]
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; x.len()];
        opacity_sparsity_backward_into(x, self.delta, self.weight * g[0], &mut out)
            .expect("valid input");
        if let Some((i, f)) = self.plant {
            out[i] *= f;
        }
        out
    }
}

/// `n` densities drawn by `sigma` from a seeded generator.
fn sigmas(n: usize, seed: u64, mut sigma: impl FnMut(&mut ChaCha8Rng) -> f32) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| sigma(&mut rng)).collect()
}

/// Checks the gradient of `n * L` (so that each point's gradient is of order `delta`, well
/// above the harness's absolute tolerance).
fn check(name: &'static str, sigmas: Vec<f32>, delta: f32) {
    check_with(name, sigmas, delta, &Config::default());
}

fn check_with(name: &'static str, sigmas: Vec<f32>, delta: f32, cfg: &Config) {
    let weight = sigmas.len() as f32;
    let d = Sparsity {
        name,
        sigmas,
        delta,
        weight,
        plant: None,
    };
    assert_gradients(&d, cfg, 0.0);
}

#[test]
fn sparsity_gradients_at_ordinary_inputs() {
    check("ordinary", sigmas(40, 1, |g| g.gen_range(0.5..20.0)), 0.1);
    check("wide", sigmas(40, 2, |g| g.gen_range(0.1..200.0)), 0.02);
}

#[test]
fn sparsity_gradients_at_faint_opaque_and_extreme_inputs() {
    // A faint haze: sigma delta about 1e-3 (the step of 1e-2 keeps sigma >= 0).
    check("faint", sigmas(40, 3, |g| g.gen_range(0.02..0.05)), 0.03);
    // Opaque points (sigma delta up to 50): the gradient all but vanishes there.
    check("opaque", sigmas(40, 4, |g| g.gen_range(50.0..500.0)), 0.1);
    // sigma up to 1e30: exp(-tau) underflows to exactly 0, no NaN.
    check(
        "sigma 1e30",
        sigmas(40, 5, |g| 10f32.powf(g.gen_range(1.0..30.0))),
        0.1,
    );
    // A long step (delta 1e3) over thin densities (tau about 1; a step of 1e-5 keeps sigma
    // >= 0), and a zero-length step (loss 0, gradient 0).
    check_with(
        "delta 1e3",
        sigmas(40, 6, |g| g.gen_range(2e-4..2e-3)),
        1e3,
        &Config::default().with_step(1e-5),
    );
    check("delta 0", sigmas(40, 7, |g| g.gen_range(0.5..20.0)), 0.0);
}

#[test]
fn a_five_percent_error_on_one_point_is_caught() {
    // Densities where the gradient is large (tau 0.05 to 0.5), weighted so that 5 % of one
    // point's gradient is well above the tolerance.
    let s = sigmas(40, 8, |g| g.gen_range(0.5..5.0));
    let truth = Sparsity {
        name: "ordinary",
        sigmas: s.clone(),
        delta: 0.1,
        weight: 400.0,
        plant: None,
    };
    let planted = Sparsity {
        plant: Some((17, 1.05)),
        sigmas: s,
        name: "ordinary",
        delta: 0.1,
        weight: 400.0,
    };
    assert_caught(&truth, &planted, &Config::default(), 17..18);
}

#[test]
fn closed_forms_and_what_it_adds() {
    // Empty space costs nothing and pulls with delta / n; an opaque point costs 1 and is
    // not pulled at all.
    let (s, delta) = ([0.0f32, 1e30, 3.0_f32.ln() / 0.5], 0.5);
    let l = opacity_sparsity(&s, delta).unwrap();
    // alphas 0, 1 and 1 - 1/3
    let want = (1.0 + 2.0 / 3.0) / 3.0;
    assert!((l - want).abs() < 1e-7, "{l} vs {want}");
    // The gradient is added to what is there (the photometric gradient, in training).
    let mut g = vec![1.0f32; 3];
    let back = opacity_sparsity_backward_into(&s, delta, 6.0, &mut g).unwrap();
    assert_eq!(back, l);
    assert!((g[0] - (1.0 + 6.0 * 0.5 / 3.0)).abs() < 1e-6, "{:?}", g);
    assert_eq!(g[1], 1.0);
    assert!((g[2] - (1.0 + 6.0 * 0.5 / 3.0 / 3.0)).abs() < 1e-6);
    // No points: no loss.
    assert_eq!(opacity_sparsity(&[], 0.1).unwrap(), 0.0);
}

#[test]
fn a_faint_haze_costs_in_proportion_to_its_density() {
    // Unlike a loss quadratic in the weights, halving a faint haze halves its cost.
    let haze = vec![0.01f32; 100];
    let half = vec![0.005f32; 100];
    let (a, b) = (
        opacity_sparsity(&haze, 0.1).unwrap(),
        opacity_sparsity(&half, 0.1).unwrap(),
    );
    assert!((a / b - 2.0).abs() < 1e-3, "{a} / {b}");
}

#[test]
fn bad_input_is_refused() {
    let bad = |r: Result<f64, Error>, name: &str| match r {
        Err(Error::Value { name: n, .. }) => assert_eq!(n, name),
        other => panic!("expected a value error on {name}, got {other:?}"),
    };
    bad(opacity_sparsity(&[1.0, -1.0], 0.1), "sigmas");
    bad(opacity_sparsity(&[1.0, f32::NAN], 0.1), "sigmas");
    bad(opacity_sparsity(&[1.0], f32::INFINITY), "delta");
    bad(opacity_sparsity(&[1.0], -0.1), "delta");
    let mut g = vec![0.0; 2];
    bad(
        opacity_sparsity_backward_into(&[1.0, 2.0], 0.1, f32::NAN, &mut g),
        "weight",
    );
    assert!(matches!(
        opacity_sparsity_backward_into(&[1.0, 2.0], 0.1, 1.0, &mut [0.0]),
        Err(Error::Length { .. })
    ));
    assert_eq!(g, [0.0, 0.0], "nothing added on an error");
}
