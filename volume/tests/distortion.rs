//! The distortion loss: against the O(n^2) definition in `f64`, its closed forms, its
//! gradient through the shared finite-difference harness (ordinary, surface, extreme inputs,
//! a planted error caught), what it rewards, and what it refuses.

mod common;

use common::{
    assert_caught, every_other_delta_zero, huge_sigma, opaque_first_sigma, ordinary_delta,
    ordinary_sigma, surface_sigma, thick_sigma,
};
use gradcheck::{assert_gradients, Config, Differentiable};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{distortion_packed, distortion_packed_backward_into, Error, PackedInput};

/// Packed rays for the distortion loss (colours play no part).
#[derive(Clone, Debug)]
struct Rays {
    offsets: Vec<u32>,
    sigmas: Vec<f32>,
    deltas: Vec<f32>,
    t: Vec<f32>,
    zeros: Vec<f32>,
}

impl Rays {
    fn input<'a>(&'a self, sigmas: &'a [f32]) -> PackedInput<'a> {
        PackedInput::new(&self.offsets, sigmas, &self.zeros, &self.deltas).with_t(&self.t)
    }
    fn span(&self, r: usize) -> std::ops::Range<usize> {
        self.offsets[r] as usize..self.offsets[r + 1] as usize
    }
}

/// Seeded rays of the given lengths: intervals laid end to end from t = 2, with a gap of up
/// to 0.5 before each (as occupancy-grid marching leaves), midpoints as `t`.
fn rays(
    lens: &[u32],
    seed: u64,
    mut sigma: impl FnMut(&mut ChaCha8Rng, usize) -> f32,
    mut delta: impl FnMut(&mut ChaCha8Rng, usize) -> f32,
) -> Rays {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut offsets = vec![0u32];
    let (mut sigmas, mut deltas, mut t) = (vec![], vec![], vec![]);
    for &l in lens {
        offsets.push(offsets.last().unwrap() + l);
        let mut at = 2.0f32;
        for i in 0..l as usize {
            let d = delta(&mut rng, i);
            at += rng.gen_range(0.0..0.5);
            sigmas.push(sigma(&mut rng, i));
            deltas.push(d);
            t.push(at + 0.5 * d);
            at += d;
        }
    }
    let zeros = vec![0.0; 3 * sigmas.len()];
    Rays {
        offsets,
        sigmas,
        deltas,
        t,
        zeros,
    }
}

/// The definition, in `f64`: weights from the running optical depth, then the double sum.
fn reference(sigmas: &[f32], deltas: &[f32], t: &[f32]) -> f64 {
    let mut depth = 0.0f64;
    let w: Vec<f64> = sigmas
        .iter()
        .zip(deltas)
        .map(|(&s, &d)| {
            let tau = s as f64 * d as f64;
            let wi = (-depth).exp() * (1.0 - (-tau).exp());
            depth += tau;
            wi
        })
        .collect();
    let mut l = 0.0;
    for i in 0..w.len() {
        for j in 0..w.len() {
            l += w[i] * w[j] * (t[i] as f64 - t[j] as f64).abs();
        }
        l += w[i] * w[i] * deltas[i] as f64 / 3.0;
    }
    l
}

/// The per-ray loss as a function of the densities, with the analytic vjp; `plant` scales
/// the gradient of one ray (a deliberate error).
struct Distortion {
    name: &'static str,
    rays: Rays,
    plant: Option<(usize, f32)>,
}

impl Differentiable for Distortion {
    fn name(&self) -> String {
        format!("distortion {} (plant {:?})", self.name, self.plant)
    }
    fn point(&self) -> Vec<f32> {
        self.rays.sigmas.clone()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        distortion_packed(&self.rays.input(x)).expect("valid input")
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; x.len()];
        distortion_packed_backward_into(&self.rays.input(x), g, &mut out).expect("valid input");
        if let Some((r, f)) = self.plant {
            out[self.rays.span(r)].iter_mut().for_each(|d| *d *= f);
        }
        out
    }
}

/// Lengths with empty rays mixed in, including leading and trailing ones.
const LENS: [u32; 7] = [0, 5, 12, 0, 0, 1, 8];

fn check(name: &'static str, rays: Rays) {
    let d = Distortion {
        name,
        rays,
        plant: None,
    };
    assert_gradients(&d, &Config::default(), 0.0);
}

#[test]
fn distortion_gradients_at_ordinary_inputs_with_empty_rays() {
    check("ordinary", rays(&LENS, 1, ordinary_sigma, ordinary_delta));
    check("thick", rays(&LENS, 2, thick_sigma, ordinary_delta));
}

#[test]
fn distortion_gradients_at_a_surface_and_at_extreme_inputs() {
    // A sharp surface at sample 3 with stuff behind it.
    check(
        "surface",
        rays(&[0, 9, 3, 0, 7], 3, surface_sigma(3, 80.0), |_, _| 0.25),
    );
    // An opaque first sample (sigma 1e8): everything behind has weight 0.
    check(
        "opaque first",
        rays(&LENS, 4, opaque_first_sigma, |_, _| 0.1),
    );
    // sigma up to 1e30 with delta 1e3: tau overflows f32 but not the f64 sums.
    check("sigma 1e30", rays(&LENS, 5, huge_sigma, |_, _| 1e3));
    // Zero-length intervals: weight 0, gradient exactly 0 there.
    check(
        "delta 0",
        rays(&LENS, 6, thick_sigma, every_other_delta_zero),
    );
    // Near-empty space: sigma in [0.02, 0.05] (the step of 0.01 keeps it >= 0), weights
    // about 0.01.
    check(
        "thin",
        rays(&LENS, 7, |g, _| g.gen_range(0.02..0.05), ordinary_delta),
    );
}

#[test]
fn a_five_percent_error_on_one_ray_is_caught() {
    let truth = Distortion {
        name: "ordinary",
        rays: rays(&LENS, 8, thick_sigma, ordinary_delta),
        plant: None,
    };
    let planted = Distortion {
        plant: Some((2, 1.05)),
        rays: truth.rays.clone(),
        name: "ordinary",
    };
    assert_caught(&truth, &planted, &Config::default(), truth.rays.span(2));
}

#[test]
fn closed_forms_one_interval_and_two_opaque_halves() {
    // One opaque interval of length 0.5: L = delta / 3 (w = 1 up to e^-40).
    let input = PackedInput::new(&[0, 1], &[80.0], &[0.0; 3], &[0.5]).with_t(&[3.0]);
    let l = distortion_packed(&input).unwrap()[0];
    assert!((l - 0.5 / 3.0).abs() < 1e-6, "{l}");
    // Two samples of weight 1/2 each, 2 apart, zero length: L = 2 * 1/4 * 2 = 1.
    // (optical depth ln 2, then all of the rest, over intervals of length 1e-20).
    let sigmas = [std::f32::consts::LN_2 * 1e20, 1e30];
    let input = PackedInput::new(&[0, 2], &sigmas, &[0.0; 6], &[1e-20, 1e-20]).with_t(&[1.0, 3.0]);
    let l = distortion_packed(&input).unwrap()[0];
    assert!((l - 1.0).abs() < 1e-5, "{l}");
}

#[test]
fn a_surface_costs_less_than_fog_of_the_same_opacity() {
    // 40 samples of 0.05 each: fog spread evenly over 2 units versus the same optical depth
    // in two samples. Same opacity (1 - e^-4), far smaller loss.
    let offsets = [0u32, 40];
    let deltas = [0.05f32; 40];
    let t: Vec<f32> = (0..40).map(|i| 2.0 + 0.05 * (i as f32 + 0.5)).collect();
    let fog = [2.0f32; 40];
    let mut surface = [0.0f32; 40];
    surface[20] = 40.0;
    surface[21] = 40.0;
    let zeros = [0.0f32; 120];
    let l = |s: &[f32]| {
        distortion_packed(&PackedInput::new(&offsets, s, &zeros, &deltas).with_t(&t)).unwrap()[0]
    };
    assert!(
        l(&surface) * 10.0 < l(&fog),
        "{} vs {}",
        l(&surface),
        l(&fog)
    );
}

proptest! {
    #[test]
    fn matches_the_double_sum_and_is_never_negative(
        lens in proptest::collection::vec(0u32..20, 1..6),
        seed in 0u64..1000,
        scale in prop_oneof![Just(0.01f32), Just(1.0), Just(100.0)],
    ) {
        let r = rays(&lens, seed, |g, _| scale * g.gen_range(0.0..2.0), ordinary_delta);
        let l = distortion_packed(&r.input(&r.sigmas)).unwrap();
        for (k, &lk) in l.iter().enumerate() {
            let s = r.span(k);
            let want = reference(&r.sigmas[s.clone()], &r.deltas[s.clone()], &r.t[s]);
            prop_assert!(lk >= 0.0);
            prop_assert!((lk as f64 - want).abs() <= 1e-5 * (1.0 + want), "{lk} vs {want}");
        }
    }

    #[test]
    fn the_gradient_is_added_to_what_is_there_and_does_not_depend_on_threads(
        seed in 0u64..1000,
    ) {
        let r = rays(&[3, 0, 300, 7, 600], seed, thick_sigma, ordinary_delta);
        let g = [1.0f32, 2.0, -0.5, 0.25, 3.0];
        let mut zero = vec![0.0f32; r.sigmas.len()];
        let losses = distortion_packed_backward_into(&r.input(&r.sigmas), &g, &mut zero).unwrap();
        // The losses the backward forms on the way are the forward's, bit for bit.
        prop_assert_eq!(losses, distortion_packed(&r.input(&r.sigmas)).unwrap());
        let mut ones = vec![1.0f32; r.sigmas.len()];
        distortion_packed_backward_into(&r.input(&r.sigmas), &g, &mut ones).unwrap();
        for (a, b) in zero.iter().zip(&ones) {
            prop_assert_eq!(*b, 1.0 + a);
        }
        let single = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let mut one = vec![0.0f32; r.sigmas.len()];
        single.install(|| {
            distortion_packed_backward_into(&r.input(&r.sigmas), &g, &mut one).unwrap()
        });
        prop_assert_eq!(one, zero);
    }
}

#[test]
fn bad_input_is_refused_naming_the_element() {
    let offsets = [0u32, 2, 3];
    let (s, d, z) = ([1.0f32, 1.0, 1.0], [0.1f32; 3], [0.0f32; 9]);
    let no_t = PackedInput::new(&offsets, &s, &z, &d);
    assert_eq!(distortion_packed(&no_t), Err(Error::DistortionWithoutT));
    let back = PackedInput::new(&offsets, &s, &z, &d).with_t(&[2.0, 1.0, 0.5]);
    match distortion_packed(&back) {
        Err(Error::Value {
            name: "t",
            index: 1,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    // A decrease across rays is fine: each ray starts afresh.
    let ok = PackedInput::new(&offsets, &s, &z, &d).with_t(&[2.0, 3.0, 0.5]);
    assert!(distortion_packed(&ok).is_ok());
    let nan = PackedInput::new(&offsets, &[1.0, f32::NAN, 1.0], &z, &d).with_t(&[1.0, 2.0, 3.0]);
    match distortion_packed(&nan) {
        Err(Error::Value {
            name: "sigmas",
            index: 1,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let t = [1.0f32, 2.0, 3.0];
    let input = PackedInput::new(&offsets, &s, &z, &d).with_t(&t);
    let mut short = vec![0.0; 2];
    assert!(matches!(
        distortion_packed_backward_into(&input, &[1.0, 1.0], &mut short),
        Err(Error::Length {
            name: "grad_sigmas",
            ..
        })
    ));
    let mut out = vec![0.0; 3];
    assert!(matches!(
        distortion_packed_backward_into(&input, &[1.0, f32::INFINITY], &mut out),
        Err(Error::Value {
            name: "grad_loss",
            index: 1,
            ..
        })
    ));
}
