//! The shared finite-difference harness over `composite_packed` (colour, depth, opacity; per-ray
//! backgrounds) with respect to sigmas and rgbs: variable samples per ray with empty rays mixed
//! in, at ordinary and extreme inputs, and with early termination.

mod common;

use common::{
    assert_caught, every_other_delta_zero, flat_input_grads, flat_outputs, huge_sigma,
    opaque_first_sigma, ordinary_delta, ordinary_sigma, output_grads, surface_sigma, thick_sigma,
    PackedRays,
};
use gradcheck::{assert_gradients, Config, Differentiable};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{composite_packed, composite_packed_backward, PackedInput};

/// `composite_packed` as a function of `x = [sigmas (total), rgbs (total*3)]`, with outputs
/// `[rgb (rays*3), depth (rays), opacity (rays)]`.
struct Packed {
    name: &'static str,
    batch: PackedRays,
    early_stop: f32,
    /// Multiplies the sigma gradients of this ray (1 for the true vjp): a planted error.
    plant: Option<(usize, f32)>,
}

impl Packed {
    fn n(&self) -> usize {
        self.batch.sigmas.len()
    }
    fn input<'a>(&'a self, x: &'a [f32]) -> PackedInput<'a> {
        let n = self.n();
        self.batch
            .input_with(&x[..n], &x[n..])
            .with_early_stop(self.early_stop)
    }
}

impl Differentiable for Packed {
    fn name(&self) -> String {
        format!(
            "composite_packed {} (lengths {:?}, early stop {}, plant {:?})",
            self.name,
            self.batch
                .offsets
                .windows(2)
                .map(|w| w[1] - w[0])
                .collect::<Vec<_>>(),
            self.early_stop,
            self.plant
        )
    }
    fn point(&self) -> Vec<f32> {
        [self.batch.sigmas.clone(), self.batch.rgbs.clone()].concat()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        flat_outputs(composite_packed(&self.input(x)).expect("valid input"))
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let grads = output_grads(g, self.batch.rays());
        let mut gi = composite_packed_backward(&self.input(x), &grads).expect("valid input");
        if let Some((r, f)) = self.plant {
            gi.sigmas[self.batch.span(r)]
                .iter_mut()
                .for_each(|d| *d *= f);
        }
        flat_input_grads(gi)
    }
}

/// A seeded packed batch with the given lengths: sigmas `sigma(rng, i)` and deltas
/// `delta(rng, i)` (`i` the index within the ray), rgbs in [0, 1], t in [2, 6], per-ray
/// backgrounds in [0, 1].
fn packed(
    name: &'static str,
    lens: &[u32],
    seed: u64,
    mut sigma: impl FnMut(&mut ChaCha8Rng, usize) -> f32,
    mut delta: impl FnMut(&mut ChaCha8Rng, usize) -> f32,
) -> Packed {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut offsets = vec![0u32];
    let (mut sigmas, mut deltas, mut t) = (vec![], vec![], vec![]);
    for &l in lens {
        offsets.push(offsets.last().unwrap() + l);
        for i in 0..l as usize {
            sigmas.push(sigma(&mut rng, i));
            deltas.push(delta(&mut rng, i));
            t.push(2.0 + 4.0 * (i as f32 + 0.5) / l as f32);
        }
    }
    let n = sigmas.len();
    let rgbs = (0..3 * n).map(|_| rng.gen_range(0.0..1.0)).collect();
    let background = (0..3 * lens.len())
        .map(|_| rng.gen_range(0.0..1.0))
        .collect();
    Packed {
        name,
        batch: PackedRays {
            offsets,
            sigmas,
            rgbs,
            deltas,
            t,
            background,
        },
        early_stop: 0.0,
        plant: None,
    }
}

/// Lengths with empty rays mixed in, including leading and trailing ones.
const LENS: [u32; 7] = [0, 5, 12, 0, 0, 1, 8];

fn ordinary() -> Packed {
    // sigma in [0.05, 1], delta in [0.1, 0.4]: optical depth about 0.1-2.5 per ray, so every
    // weight and the background matter.
    packed("ordinary", &LENS, 11, ordinary_sigma, ordinary_delta)
}

#[test]
fn packed_gradients_at_ordinary_inputs_with_empty_rays() {
    assert_gradients(&ordinary(), &Config::default(), 0.0);
}

#[test]
fn packed_gradients_with_a_surface_and_early_termination() {
    // Empty space (0.05), a sharp surface at sample 3 (sigma 80, delta 0.25: tau = 20, so T
    // behind it is 2e-9 < 1e-4 and the ray stops right after it), then stuff behind it. The
    // step h = 0.8 on the surface's sigma moves tau by 0.2: T stays far below the threshold
    // and the truncation point does not move, so no kink is crossed.
    let mut c = packed(
        "surface",
        &[0, 9, 3, 0, 7],
        12,
        surface_sigma(3, 80.0),
        |_, _| 0.25,
    );
    assert_gradients(&c, &Config::default(), 0.0);
    c.early_stop = 1e-4;
    assert_gradients(&c, &Config::default(), 0.0);
}

#[test]
fn packed_gradients_at_extreme_densities_and_zero_deltas() {
    // sigma 1e30 with delta 1e3 (tau overflows to +inf: alpha 1, T behind 0 exactly): sigma
    // gradients are exact zeros on both sides of the relative step; rgbs are the live
    // coordinates. Empty rays in between.
    let c = packed("sigma 1e30, delta 1e3", &LENS, 13, huge_sigma, |_, _| 1e3);
    assert_gradients(&c, &Config::default(), 0.0);
    // Every other delta is 0: those samples have weight 0 and gradient exactly 0.
    let c = packed("delta 0", &LENS, 14, thick_sigma, every_other_delta_zero);
    assert_gradients(&c, &Config::default(), 0.0);
    // The first sample absorbs everything (sigma 1e8, delta 0.1), with early termination on.
    let mut c = packed(
        "opaque first sample",
        &LENS,
        15,
        opaque_first_sigma,
        |_, _| 0.1,
    );
    c.early_stop = 1e-4;
    assert_gradients(&c, &Config::default(), 0.0);
}

#[test]
fn a_two_percent_sigma_gradient_error_on_one_packed_ray_is_caught() {
    // Ray 2 (12 samples, after an empty ray and a 5-sample one): its sigma gradients are
    // O(delta) = O(0.1-1), so a 2% error exceeds atol + rtol |g| = 1e-3 + 1e-2 |g|. Only that
    // ray's coordinates may be flagged, which also checks that the gradients land on the
    // right samples of the packed layout.
    let c = ordinary();
    let planted = Packed {
        plant: Some((2, 1.02)),
        ..ordinary()
    };
    assert_caught(&c, &planted, &Config::default(), c.batch.span(2));
}
