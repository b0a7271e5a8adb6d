//! Helpers shared by the integration tests of `volume` (`mod common;` in each test file).
// Not every test file uses every helper.
#![allow(dead_code)]

use std::cmp::Ordering;
use std::ops::Range;

use gradcheck::{check, Config, Differentiable, Failure};
use proptest::prelude::*;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use volume::{CompositeGrads, InputGrads, PackedInput, Rendered};

/// The outputs of a composite with depth as one vector, `[rgb (rays*3), depth (rays), opacity
/// (rays)]` (the layout that [`output_grads`] reads).
pub fn flat_outputs(out: Rendered) -> Vec<f32> {
    [out.rgb, out.depth.expect("depth"), out.opacity].concat()
}

/// The gradients of a composite's inputs as one vector, `[sigmas (total), rgbs (total*3)]`.
pub fn flat_input_grads(g: InputGrads) -> Vec<f32> {
    [g.sigmas, g.rgbs].concat()
}

/// The incoming gradients of `rays` rays from one vector `[dL/dC (rays*3), dL/dD (rays),
/// dL/dA (rays)]`.
pub fn output_grads(g: &[f32], rays: usize) -> CompositeGrads<'_> {
    CompositeGrads {
        rgb: &g[..3 * rays],
        depth: Some(&g[3 * rays..4 * rays]),
        opacity: Some(&g[4 * rays..]),
    }
}

/// The incoming gradients of ray `r` alone (a batch of one ray).
pub fn ray_grads<'a>(g: &CompositeGrads<'a>, r: usize) -> CompositeGrads<'a> {
    CompositeGrads {
        rgb: &g.rgb[3 * r..3 * r + 3],
        depth: g.depth.map(|d| &d[r..r + 1]),
        opacity: g.opacity.map(|a| &a[r..r + 1]),
    }
}

/// Random per-sample arrays of `n` samples: `(sigmas, rgbs in [0, 1], deltas, t in [0, 6])`.
pub fn sample_arrays(
    sigma: impl Strategy<Value = f32>,
    delta: impl Strategy<Value = f32>,
    n: usize,
) -> impl Strategy<Value = (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>)> {
    (
        proptest::collection::vec(sigma, n),
        proptest::collection::vec(0.0f32..1.0, 3 * n),
        proptest::collection::vec(delta, n),
        proptest::collection::vec(0.0f32..6.0, n),
    )
}

/// Random incoming gradients of `rays` rays in [-1, 1], in the layout of [`output_grads`].
pub fn flat_grads(rays: usize) -> impl Strategy<Value = Vec<f32>> {
    proptest::collection::vec(-1.0f32..1.0, 5 * rays)
}

/// Packed rays with depth and a background per ray: ray `r` owns samples
/// `offsets[r]..offsets[r + 1]`.
#[derive(Clone, Debug)]
pub struct PackedRays {
    pub offsets: Vec<u32>,
    pub sigmas: Vec<f32>,
    pub rgbs: Vec<f32>,
    pub deltas: Vec<f32>,
    pub t: Vec<f32>,
    /// `[rays, 3]`.
    pub background: Vec<f32>,
}

impl PackedRays {
    pub fn rays(&self) -> usize {
        self.offsets.len() - 1
    }
    pub fn span(&self, r: usize) -> Range<usize> {
        self.offsets[r] as usize..self.offsets[r + 1] as usize
    }
    /// The input with depth and the per-ray backgrounds.
    pub fn input(&self) -> PackedInput<'_> {
        self.input_with(&self.sigmas, &self.rgbs)
    }
    /// [`PackedRays::input`] with other densities and colours (of the same shapes).
    pub fn input_with<'a>(&'a self, sigmas: &'a [f32], rgbs: &'a [f32]) -> PackedInput<'a> {
        PackedInput::new(&self.offsets, sigmas, rgbs, &self.deltas)
            .with_t(&self.t)
            .with_ray_backgrounds(&self.background)
    }
}

/// Asserts that `check` passes on `truth` and fails on `planted` (the same function with a
/// deliberately wrong vjp), flagging only coordinates in `caught` (so that the failure is the
/// plant's doing).
pub fn assert_caught(
    truth: &dyn Differentiable,
    planted: &dyn Differentiable,
    cfg: &Config,
    caught: Range<usize>,
) {
    assert!(check(truth, cfg).is_ok(), "the true gradient must pass");
    match check(planted, cfg) {
        Err(Failure::Mismatch { worst, .. }) => {
            assert!(!worst.is_empty());
            for m in &worst {
                assert!(
                    caught.contains(&m.index),
                    "{} flagged {m:?} outside {caught:?}",
                    planted.name()
                );
            }
        }
        other => panic!("{} not caught: {other:?}", planted.name()),
    }
}

// Sample profiles of the gradient checks, `(rng, index of the sample within its ray) -> value`.

/// Ordinary densities, uniform in [0.05, 1].
pub fn ordinary_sigma(rng: &mut ChaCha8Rng, _: usize) -> f32 {
    rng.gen_range(0.05..1.0)
}

/// Ordinary spacings, uniform in [0.1, 0.4].
pub fn ordinary_delta(rng: &mut ChaCha8Rng, _: usize) -> f32 {
    rng.gen_range(0.1..0.4)
}

/// Densities in [0.5, 5].
pub fn thick_sigma(rng: &mut ChaCha8Rng, _: usize) -> f32 {
    rng.gen_range(0.5..5.0)
}

/// A first sample of density 1e8 (it absorbs everything), [0.5, 5] behind it.
pub fn opaque_first_sigma(rng: &mut ChaCha8Rng, i: usize) -> f32 {
    if i == 0 {
        1e8
    } else {
        thick_sigma(rng, i)
    }
}

/// A first sample of density 1e30, up to 1e30 behind it.
pub fn huge_sigma(rng: &mut ChaCha8Rng, i: usize) -> f32 {
    if i == 0 {
        1e30
    } else {
        rng.gen_range(0.0..1e30)
    }
}

/// Spacing 0 at every other sample (the even ones), ordinary at the others.
pub fn every_other_delta_zero(rng: &mut ChaCha8Rng, i: usize) -> f32 {
    if i.is_multiple_of(2) {
        0.0
    } else {
        ordinary_delta(rng, i)
    }
}

/// A surface: density 0.05 (nearly empty space) before sample `at`, `sigma` at it, [0.5, 5]
/// behind it.
pub fn surface_sigma(at: usize, sigma: f32) -> impl FnMut(&mut ChaCha8Rng, usize) -> f32 {
    move |rng, i| match i.cmp(&at) {
        Ordering::Less => 0.05,
        Ordering::Equal => sigma,
        Ordering::Greater => thick_sigma(rng, i),
    }
}
