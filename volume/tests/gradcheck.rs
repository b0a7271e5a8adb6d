//! The shared finite-difference harness over `composite` (colour, depth, opacity; with and
//! without background) with respect to sigmas and rgbs, at ordinary and extreme inputs.

mod common;

use common::{
    every_other_delta_zero, flat_input_grads, flat_outputs, huge_sigma, opaque_first_sigma,
    ordinary_delta, ordinary_sigma, output_grads, surface_sigma, thick_sigma,
};
use gradcheck::{assert_gradients, Config, Differentiable};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{composite, composite_backward, render_weight_from_density, CompositeInput};

/// `composite` as a function of `x = [sigmas (rays*samples), rgbs (rays*samples*3)]`, with
/// outputs `[rgb (rays*3), depth (rays), opacity (rays)]`.
struct Composite {
    name: &'static str,
    samples: usize,
    sigmas: Vec<f32>,
    rgbs: Vec<f32>,
    deltas: Vec<f32>,
    t: Vec<f32>,
    background: Option<[f32; 3]>,
}

impl Composite {
    fn n(&self) -> usize {
        self.sigmas.len()
    }
    fn input<'a>(&'a self, x: &'a [f32]) -> CompositeInput<'a> {
        let n = self.n();
        let input =
            CompositeInput::new(self.samples, &x[..n], &x[n..], &self.deltas).with_t(&self.t);
        match self.background {
            Some(b) => input.with_background(b),
            None => input,
        }
    }
}

impl Differentiable for Composite {
    fn name(&self) -> String {
        format!("composite {} (background {:?})", self.name, self.background)
    }
    fn point(&self) -> Vec<f32> {
        [self.sigmas.clone(), self.rgbs.clone()].concat()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        flat_outputs(composite(&self.input(x)).expect("valid input"))
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let grads = output_grads(g, self.n() / self.samples);
        flat_input_grads(composite_backward(&self.input(x), &grads).expect("valid input"))
    }
}

/// A seeded batch: sigmas `sigma(rng)`, deltas `delta(rng)`, rgbs in [0, 1], t midpoints in
/// [2, 6].
fn batch(
    name: &'static str,
    rays: usize,
    samples: usize,
    seed: u64,
    mut sigma: impl FnMut(&mut ChaCha8Rng, usize) -> f32,
    mut delta: impl FnMut(&mut ChaCha8Rng, usize) -> f32,
) -> Composite {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = rays * samples;
    let sigmas = (0..n).map(|i| sigma(&mut rng, i % samples)).collect();
    let deltas = (0..n).map(|i| delta(&mut rng, i % samples)).collect();
    let rgbs = (0..3 * n).map(|_| rng.gen_range(0.0..1.0)).collect();
    let t = (0..n)
        .map(|i| 2.0 + 4.0 * ((i % samples) as f32 + 0.5) / samples as f32)
        .collect();
    Composite {
        name,
        samples,
        sigmas,
        rgbs,
        deltas,
        t,
        background: None,
    }
}

/// The background of the runs with one.
const BACKGROUND: [f32; 3] = [0.9, 0.4, 0.1];

/// sigma in [0.05, 1], delta in [0.1, 0.4]: total optical depth about 2 per ray, so every
/// weight and the background (T_N ~ 0.1) matter.
fn ordinary() -> Composite {
    batch("ordinary", 3, 16, 1, ordinary_sigma, ordinary_delta)
}

/// Empty space, then a sharp surface (sigma 40 over delta 0.25: alpha = 1 - e^-10), then
/// stuff behind it. Sigma = 0 sits on the domain boundary (a step would go negative), so the
/// empty samples have a small positive density 0.05 instead (h = 1e-2 stays >= 0).
fn surface() -> Composite {
    batch("surface", 2, 12, 2, surface_sigma(5, 40.0), |_, _| 0.25)
}

/// sigma_0 = 1e8 with delta 0.1: T_1 = 0 exactly.
fn opaque_first_sample() -> Composite {
    batch(
        "opaque first sample",
        2,
        8,
        3,
        opaque_first_sigma,
        |_, _| 0.1,
    )
}

/// sigma ~ 1e-6, delta 0.25: tau ~ 2.5e-7, everything is nearly transparent.
fn tiny_sigma() -> Composite {
    batch(
        "tiny sigma",
        2,
        16,
        5,
        |r, _| r.gen_range(1e-6..2e-6),
        |_, _| 0.25,
    )
}

/// The step and tolerance for [`tiny_sigma`]: sigma must stay >= 0, so the step must be below
/// sigma: h = 1e-7 (step 1e-7 with |x| < 1).
fn tiny_config() -> Config {
    Config::default().with_step(1e-7).with_tolerance(1e-5, 1e-2)
}

/// sigma ~ 1e-4 with delta 10 (tau ~ 1e-3), with a background.
fn small_sigma_background() -> Composite {
    let mut c = batch(
        "small sigma, background",
        2,
        16,
        6,
        |r, _| r.gen_range(1e-4..2e-4),
        |_, _| 10.0,
    );
    c.background = Some(BACKGROUND);
    c
}

/// The step and tolerance for [`small_sigma_background`]: h = 1e-5.
fn small_config() -> Config {
    Config::default().with_step(1e-5).with_tolerance(5e-3, 1e-2)
}

fn both_backgrounds(mut c: Composite, cfg: &Config) {
    assert_gradients(&c, cfg, 0.0);
    c.background = Some(BACKGROUND);
    assert_gradients(&c, cfg, 0.0);
}

#[test]
fn composite_gradients_at_ordinary_inputs() {
    // The default step h = 1e-2 max(1, |x|) is fine: outputs are O(1) and smooth in x.
    both_backgrounds(ordinary(), &Config::default());
}

#[test]
fn composite_gradients_with_zero_and_large_densities_mixed() {
    both_backgrounds(surface(), &Config::default());
}

#[test]
fn composite_gradients_when_the_first_sample_absorbs_everything() {
    // sigma_0 = 1e8 (and 1e30 with delta 1e3): T_1 = 0 exactly, so every sigma gradient is 0
    // and dC/dc_0 = g. The relative step (h = 1e-2 sigma) keeps tau saturated on both sides, so
    // the finite differences are exact zeros too; the rgb coordinates are the live ones.
    both_backgrounds(opaque_first_sample(), &Config::default());
    let c = batch("sigma 1e30, delta 1e3", 2, 8, 4, huge_sigma, |_, _| 1e3);
    both_backgrounds(c, &Config::default());
}

#[test]
fn composite_gradients_at_tiny_densities() {
    // Without a background the outputs themselves are O(tau) ~ 1e-6, so their f32 rounding
    // (~1e-13) over 2h gives ~1e-6 error on gradients of O(delta) = 0.25: accurate. The rgbs get
    // the same tiny step, which is fine since the outputs are linear in them with O(1e-6)
    // weights.
    assert_gradients(&tiny_sigma(), &tiny_config(), 0.0);
    // With a background the colour is O(1) (T_N b), and its f32 rounding (6e-8) over 2h would
    // swamp the estimate at h = 1e-7; use sigma ~ 1e-4 with h = 1e-5 and delta 10 (tau ~ 1e-3):
    // the sigma gradients are O(delta) = 10 and the rounding error 3 * 6e-8 / 2e-5 ~ 1e-2 is
    // within rtol. The rgb gradients are O(1e-3) and linear, so their estimates are exact
    // enough at the same step (errors ~ 6e-8 / 2e-5 * |g| ~ 3e-3 <= atol).
    assert_gradients(&small_sigma_background(), &small_config(), 0.0);
}

#[test]
fn composite_gradients_with_zero_deltas() {
    // Every other delta is 0: those samples have alpha = 0, weight 0, and gradients exactly 0
    // (sigma moves nothing when delta = 0); the others behave as an ordinary ray.
    let c = batch("delta 0", 2, 10, 7, thick_sigma, every_other_delta_zero);
    both_backgrounds(c, &Config::default());
}

// ---- planted-error controls: the checks above must be able to fail ----

/// How a planted error changes the true vjp of [`Composite`].
#[derive(Clone, Copy, Debug)]
enum Plant {
    /// Every sigma gradient multiplied by this factor.
    ScaleSigmas(f32),
    /// The three rgb gradients of this flat sample index set to 0.
    ZeroRgbOf(usize),
}

/// [`Composite`] with a deliberately wrong vjp.
struct Planted<'a> {
    inner: &'a Composite,
    plant: Plant,
}

impl Differentiable for Planted<'_> {
    fn name(&self) -> String {
        format!("{} with planted {:?}", self.inner.name(), self.plant)
    }
    fn point(&self) -> Vec<f32> {
        self.inner.point()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.inner.forward(x)
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let n = self.inner.n();
        let mut v = self.inner.vjp(x, g);
        match self.plant {
            Plant::ScaleSigmas(f) => v[..n].iter_mut().for_each(|d| *d *= f),
            Plant::ZeroRgbOf(i) => v[n + 3 * i..n + 3 * i + 3].fill(0.0),
        }
        v
    }
}

/// Asserts that `check` fails on the planted piece, only at coordinates in `caught`, while it
/// passes on the true one (so the failure is the plant's doing).
fn assert_caught(c: &Composite, cfg: &Config, plant: Plant, caught: std::ops::Range<usize>) {
    common::assert_caught(c, &Planted { inner: c, plant }, cfg, caught);
}

/// The flat index of the sample with the largest weight in ray 0 (whose rgb gradient,
/// `w_i g`, is then at least `w_i / 4` since `|g| >= 1/4`).
fn heaviest_sample_of_ray_0(c: &Composite) -> usize {
    let w = render_weight_from_density(&c.sigmas, &c.deltas, c.samples)
        .unwrap()
        .weights;
    (0..c.samples)
        .max_by(|&a, &b| w[a].total_cmp(&w[b]))
        .unwrap()
}

#[test]
fn a_two_percent_sigma_gradient_error_is_caught_at_every_tolerance_used() {
    // The tolerance is atol + rtol |g| with rtol = 1e-2, so a 2% error shows wherever
    // 0.02 |g| > atol + 0.0102 |g|, i.e. |g| > ~0.1 for the default atol = 1e-3: the sigma
    // gradients here are O(delta) = O(0.1-10).
    let plant = Plant::ScaleSigmas(1.02);
    let mut ordinary = ordinary();
    let n = ordinary.n();
    assert_caught(&ordinary, &Config::default(), plant, 0..n);
    ordinary.background = Some(BACKGROUND);
    assert_caught(&ordinary, &Config::default(), plant, 0..n);
    let surface = surface();
    assert_caught(&surface, &Config::default(), plant, 0..surface.n());
    // the tight configs of `composite_gradients_at_tiny_densities`, on their own batches
    let tiny = tiny_sigma();
    assert_caught(&tiny, &tiny_config(), plant, 0..tiny.n());
    let small = small_sigma_background();
    assert_caught(&small, &small_config(), plant, 0..small.n());
}

#[test]
fn a_zeroed_rgb_gradient_of_one_sample_is_caught() {
    for mut c in [ordinary(), surface(), opaque_first_sample()] {
        let i = heaviest_sample_of_ray_0(&c);
        let n = c.n();
        let rgb_of_i = n + 3 * i..n + 3 * i + 3;
        assert_caught(
            &c,
            &Config::default(),
            Plant::ZeroRgbOf(i),
            rgb_of_i.clone(),
        );
        c.background = Some(BACKGROUND);
        assert_caught(&c, &Config::default(), Plant::ZeroRgbOf(i), rgb_of_i);
    }
}
