//! Laws of compositing, checked on random batches against the `f64` reference.

mod common;

use common::{flat_grads, output_grads, sample_arrays};
use proptest::prelude::*;
use volume::{
    composite, composite_backward, composite_into, reference, render_weight_from_density,
    CompositeGrads, CompositeInput,
};

/// A random batch of rays: samples per ray and the per-sample arrays.
#[derive(Clone, Debug)]
struct Batch {
    samples: usize,
    sigmas: Vec<f32>,
    rgbs: Vec<f32>,
    deltas: Vec<f32>,
    t: Vec<f32>,
    background: [f32; 3],
    /// The output gradients, in the layout of [`output_grads`].
    g: Vec<f32>,
}

impl Batch {
    fn input(&self) -> CompositeInput<'_> {
        CompositeInput::new(self.samples, &self.sigmas, &self.rgbs, &self.deltas).with_t(&self.t)
    }
    fn input_bg(&self) -> CompositeInput<'_> {
        self.input().with_background(self.background)
    }
    fn grads(&self) -> CompositeGrads<'_> {
        output_grads(&self.g, self.sigmas.len() / self.samples)
    }
}

/// Ordinary densities: a quarter exactly 0, the rest uniform in [0, 30]; deltas in [0, 0.5].
fn ordinary_sigma() -> impl Strategy<Value = f32> + Clone {
    prop_oneof![1 => Just(0.0f32), 3 => 0.0f32..30.0]
}
fn ordinary_delta() -> impl Strategy<Value = f32> + Clone {
    prop_oneof![1 => Just(0.0f32), 7 => 0.0f32..0.5]
}
/// Log-uniform magnitudes over the whole supported range: sigma 0 or 10^[-12, 30], delta 0 or
/// 10^[-8, 3].
fn extreme_sigma() -> impl Strategy<Value = f32> + Clone {
    prop_oneof![1 => Just(0.0f32), 1 => Just(1e30f32), 6 => (-12.0f32..30.0).prop_map(|e| 10f32.powf(e))]
}
fn extreme_delta() -> impl Strategy<Value = f32> + Clone {
    prop_oneof![1 => Just(0.0f32), 1 => Just(1e3f32), 6 => (-8.0f32..3.0).prop_map(|e| 10f32.powf(e))]
}

fn batch_with(
    sigma: impl Strategy<Value = f32> + Clone,
    delta: impl Strategy<Value = f32> + Clone,
) -> impl Strategy<Value = Batch> {
    (1usize..6, 1usize..40).prop_flat_map(move |(rays, samples)| {
        let n = rays * samples;
        (
            sample_arrays(sigma.clone(), delta.clone(), n),
            prop::array::uniform3(0.0f32..1.0),
            flat_grads(rays),
        )
            .prop_map(move |((sigmas, rgbs, deltas, t), background, g)| Batch {
                samples,
                sigmas,
                rgbs,
                deltas,
                t,
                background,
                g,
            })
    })
}

fn ordinary() -> impl Strategy<Value = Batch> {
    batch_with(ordinary_sigma(), ordinary_delta())
}
fn extreme() -> impl Strategy<Value = Batch> {
    batch_with(extreme_sigma(), extreme_delta())
}

/// `|got - want| <= atol + rtol |want|` for every element.
fn assert_close(name: &str, got: &[f32], want: &[f64], atol: f64, rtol: f64) {
    assert_eq!(got.len(), want.len(), "{name}: lengths");
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        let err = (g as f64 - w).abs();
        assert!(
            err <= atol + rtol * w.abs(),
            "{name}[{i}]: got {g}, reference {w} (error {err:e})"
        );
    }
}

fn all_finite(xs: &[f32]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

proptest! {
    #[test]
    fn weights_sum_to_one_minus_transmittance(b in extreme()) {
        let rw = render_weight_from_density(&b.sigmas, &b.deltas, b.samples).unwrap();
        let out = composite(&b.input()).unwrap();
        for (r, w) in rw.weights.chunks(b.samples).enumerate() {
            let sum: f64 = w.iter().map(|&x| x as f64).sum();
            prop_assert!((sum - (1.0 - rw.final_trans[r] as f64)).abs() < 1e-5, "ray {r}: {sum} vs T_N {}", rw.final_trans[r]);
            prop_assert!((sum - out.opacity[r] as f64).abs() < 1e-5);
        }
    }

    #[test]
    fn weights_agree_with_f64_reference(b in ordinary()) {
        let rw = render_weight_from_density(&b.sigmas, &b.deltas, b.samples).unwrap();
        let (a, t, w, end) = reference::render_weight_from_density(&b.sigmas, &b.deltas, b.samples).unwrap();
        assert_close("alphas", &rw.alphas, &a, 1e-7, 1e-6);
        assert_close("trans", &rw.trans, &t, 1e-7, 1e-5);
        assert_close("weights", &rw.weights, &w, 1e-7, 1e-5);
        assert_close("final_trans", &rw.final_trans, &end, 1e-7, 1e-5);
    }

    #[test]
    fn composite_agrees_with_f64_reference(b in ordinary()) {
        for input in [b.input(), b.input_bg()] {
            let out = composite(&input).unwrap();
            let want = reference::composite(&input).unwrap();
            assert_close("rgb", &out.rgb, &want.rgb, 1e-6, 1e-5);
            assert_close("depth", out.depth.as_ref().unwrap(), want.depth.as_ref().unwrap(), 1e-5, 1e-5);
            assert_close("opacity", &out.opacity, &want.opacity, 1e-6, 1e-5);
        }
    }

    #[test]
    fn composite_backward_agrees_with_f64_reference(b in ordinary()) {
        for input in [b.input(), b.input_bg()] {
            let got = composite_backward(&input, &b.grads()).unwrap();
            let want = reference::composite_backward(&input, &b.grads()).unwrap();
            // dL/dsigma_k = delta_k (T_{k+1} v_k - R_k + g_A T_N) with |v| <= 3 + 6: f32 rounding
            // leaves about delta * 1e-6 absolute.
            assert_close("grad_sigmas", &got.sigmas, &want.sigmas, 2e-5, 1e-4);
            assert_close("grad_rgbs", &got.rgbs, &want.rgbs, 1e-7, 1e-5);
        }
    }

    #[test]
    fn early_stop_agrees_with_f64_reference_away_from_the_threshold(b in ordinary(), eps in 1e-4f32..0.5) {
        let input = b.input_bg().with_early_stop(eps);
        // The f32 and f64 transmittances may fall on different sides of eps; compare only when
        // no T_i lies within 1e-4 relative of it.
        let (_, t, _, _) = reference::render_weight_from_density(&b.sigmas, &b.deltas, b.samples).unwrap();
        prop_assume!(t.iter().all(|&x| (x - eps as f64).abs() > 1e-4 * eps as f64));
        let out = composite(&input).unwrap();
        let want = reference::composite(&input).unwrap();
        assert_close("rgb", &out.rgb, &want.rgb, 1e-6, 1e-5);
        assert_close("opacity", &out.opacity, &want.opacity, 1e-6, 1e-5);
        let got = composite_backward(&input, &b.grads()).unwrap();
        let want = reference::composite_backward(&input, &b.grads()).unwrap();
        assert_close("grad_sigmas", &got.sigmas, &want.sigmas, 2e-5, 1e-4);
        assert_close("grad_rgbs", &got.rgbs, &want.rgbs, 1e-7, 1e-5);
    }

    #[test]
    fn opacity_lies_in_unit_interval(b in extreme()) {
        let out = composite(&b.input()).unwrap();
        prop_assert!(out.opacity.iter().all(|a| (0.0..=1.0).contains(a)), "{:?}", out.opacity);
    }

    #[test]
    fn background_adds_one_minus_opacity_times_b(b in ordinary()) {
        let plain = composite(&b.input()).unwrap();
        let with_bg = composite(&b.input_bg()).unwrap();
        for r in 0..plain.opacity.len() {
            for ch in 0..3 {
                let want = plain.rgb[3 * r + ch] + (1.0 - plain.opacity[r]) * b.background[ch];
                prop_assert!((with_bg.rgb[3 * r + ch] - want).abs() < 1e-6);
            }
        }
        // A per-ray background equal to the constant one gives the same bits.
        let per_ray: Vec<f32> = (0..plain.opacity.len()).flat_map(|_| b.background).collect();
        let same = composite(&b.input().with_ray_backgrounds(&per_ray)).unwrap();
        prop_assert_eq!(same, with_bg);
    }

    #[test]
    fn zero_density_gives_zero_weights_and_the_background(b in ordinary()) {
        let zeros = vec![0.0f32; b.sigmas.len()];
        let rw = render_weight_from_density(&zeros, &b.deltas, b.samples).unwrap();
        prop_assert!(rw.weights.iter().all(|&w| w == 0.0));
        prop_assert!(rw.trans.iter().all(|&t| t == 1.0));
        let input = CompositeInput { sigmas: &zeros, ..b.input_bg() };
        let out = composite(&input).unwrap();
        prop_assert!(out.opacity.iter().all(|&a| a == 0.0));
        prop_assert!(out.depth.unwrap().iter().all(|&d| d == 0.0));
        for c in out.rgb.chunks(3) {
            prop_assert_eq!(c, &b.background[..]);
        }
    }

    #[test]
    fn transmittance_is_monotone_non_increasing(b in extreme()) {
        let rw = render_weight_from_density(&b.sigmas, &b.deltas, b.samples).unwrap();
        for (r, t) in rw.trans.chunks(b.samples).enumerate() {
            prop_assert_eq!(t[0], 1.0);
            prop_assert!(t.windows(2).all(|p| p[1] <= p[0]), "{:?}", t);
            prop_assert!(rw.final_trans[r] <= t[b.samples - 1] && rw.final_trans[r] >= 0.0);
        }
        prop_assert!(rw.alphas.iter().all(|a| (0.0..=1.0).contains(a)));
    }

    #[test]
    fn extreme_inputs_give_finite_forward_and_backward(b in extreme()) {
        for input in [b.input(), b.input_bg(), b.input_bg().with_early_stop(1e-4)] {
            let out = composite(&input).unwrap();
            prop_assert!(all_finite(&out.rgb) && all_finite(&out.opacity));
            prop_assert!(all_finite(out.depth.as_ref().unwrap()));
            let g = composite_backward(&input, &b.grads()).unwrap();
            prop_assert!(all_finite(&g.sigmas), "{:?}", g.sigmas);
            prop_assert!(all_finite(&g.rgbs));
            let rw = render_weight_from_density(input.sigmas, input.deltas, b.samples).unwrap();
            prop_assert!(all_finite(&rw.weights) && all_finite(&rw.trans) && all_finite(&rw.alphas));
        }
    }

    #[test]
    fn extreme_backward_agrees_with_f64_reference(b in extreme()) {
        // Magnitudes up to delta * |v| ~ 1e3 * 10: compare with an absolute tolerance scaled by
        // the ray's largest delta.
        let input = b.input_bg();
        let got = composite_backward(&input, &b.grads()).unwrap();
        let want = reference::composite_backward(&input, &b.grads()).unwrap();
        let dmax = b.deltas.iter().fold(0.0f32, |m, &d| m.max(d)) as f64;
        assert_close("grad_sigmas", &got.sigmas, &want.sigmas, 2e-5 * dmax.max(1.0), 1e-3);
        assert_close("grad_rgbs", &got.rgbs, &want.rgbs, 1e-6, 1e-4);
    }

    #[test]
    fn into_variants_and_thread_counts_give_the_same_bits(b in ordinary()) {
        let input = b.input_bg();
        let out = composite(&input).unwrap();
        let g = composite_backward(&input, &b.grads()).unwrap();
        let rays = out.opacity.len();
        let (mut rgb, mut depth, mut op) = (vec![9.0; 3 * rays], vec![9.0; rays], vec![9.0; rays]);
        composite_into(&input, &mut rgb, Some(&mut depth), &mut op).unwrap();
        prop_assert_eq!(&rgb, &out.rgb);
        prop_assert_eq!(&depth, out.depth.as_ref().unwrap());
        prop_assert_eq!(&op, &out.opacity);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let (out1, g1) = pool.install(|| (composite(&input).unwrap(), composite_backward(&input, &b.grads()).unwrap()));
        prop_assert_eq!(out1, out);
        prop_assert_eq!(g1, g);
    }
}
