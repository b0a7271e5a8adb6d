//! Laws of packed compositing (`composite_packed` and its backward): it is the dense kernel
//! applied to each ray's slice, so the comparisons here are bit for bit.

mod common;

use common::{flat_grads, output_grads, sample_arrays, PackedRays};
use proptest::prelude::*;
use volume::{
    composite, composite_backward, composite_packed, composite_packed_backward,
    composite_packed_backward_into, composite_packed_into, packed_samples_used, packed_weights,
    render_weight_from_density, transmittance, CompositeGrads, CompositeInput, Error, InputGrads,
    PackedInput, Rendered,
};

/// A random batch of packed rays with per-ray backgrounds and output gradients.
#[derive(Clone, Debug)]
struct Packed {
    batch: PackedRays,
    /// The output gradients, in the layout of [`output_grads`].
    g: Vec<f32>,
}

impl Packed {
    fn grads(&self) -> CompositeGrads<'_> {
        output_grads(&self.g, self.batch.rays())
    }
    /// Ray `r` alone, as a dense batch of one ray (`None` for an empty ray, which the dense
    /// API does not accept), truncated to its first `keep` samples.
    fn ray_alone(&self, r: usize, keep: usize) -> Option<CompositeInput<'_>> {
        let b = &self.batch;
        let s = b.span(r);
        let s = s.start..s.start + keep.min(s.len());
        if s.is_empty() {
            return None;
        }
        let bg = [
            b.background[3 * r],
            b.background[3 * r + 1],
            b.background[3 * r + 2],
        ];
        Some(
            CompositeInput::new(
                s.len(),
                &b.sigmas[s.clone()],
                &b.rgbs[3 * s.start..3 * s.end],
                &b.deltas[s.clone()],
            )
            .with_t(&b.t[s])
            .with_background(bg),
        )
    }
    fn ray_grads(&self, r: usize) -> CompositeGrads<'_> {
        common::ray_grads(&self.grads(), r)
    }
}

fn bits(xs: &[f32]) -> Vec<u32> {
    xs.iter().map(|x| x.to_bits()).collect()
}

fn same_rendered(a: &Rendered, b: &Rendered) -> bool {
    bits(&a.rgb) == bits(&b.rgb)
        && bits(&a.opacity) == bits(&b.opacity)
        && a.depth.as_deref().map(bits) == b.depth.as_deref().map(bits)
}

fn same_grads(a: &InputGrads, b: &InputGrads) -> bool {
    bits(&a.sigmas) == bits(&b.sigmas) && bits(&a.rgbs) == bits(&b.rgbs)
}

/// Densities: 0, ordinary in [0, 30], or log-uniform up to 1e30; deltas: 0, [0, 0.5], or up
/// to 1e3.
fn sigma() -> impl Strategy<Value = f32> + Clone {
    prop_oneof![
        1 => Just(0.0f32),
        6 => 0.0f32..30.0,
        1 => Just(1e30f32),
        2 => (-12.0f32..30.0).prop_map(|e| 10f32.powf(e)),
    ]
}
fn delta() -> impl Strategy<Value = f32> + Clone {
    prop_oneof![
        1 => Just(0.0f32),
        8 => 0.0f32..0.5,
        1 => (-8.0f32..3.0).prop_map(|e| 10f32.powf(e)),
    ]
}

/// A packed batch with the given per-ray sample counts.
fn packed_with(lens: Vec<usize>) -> impl Strategy<Value = Packed> {
    let rays = lens.len();
    let mut offsets = vec![0u32];
    for &l in &lens {
        offsets.push(offsets.last().unwrap() + l as u32);
    }
    let n = *offsets.last().unwrap() as usize;
    (
        sample_arrays(sigma(), delta(), n),
        proptest::collection::vec(0.0f32..1.0, 3 * rays),
        flat_grads(rays),
    )
        .prop_map(move |((sigmas, rgbs, deltas, t), background, g)| Packed {
            batch: PackedRays {
                offsets: offsets.clone(),
                sigmas,
                rgbs,
                deltas,
                t,
                background,
            },
            g,
        })
}

/// Variable lengths, about one ray in six empty, some longer than one 64-sample chunk, and
/// usually several 64-ray blocks (the parallel split of the per-sample gradients).
fn variable() -> impl Strategy<Value = Packed> {
    proptest::collection::vec(
        prop_oneof![1 => Just(0usize), 4 => 1usize..20, 1 => 20usize..150],
        0..220,
    )
    .prop_flat_map(packed_with)
}

/// Equal lengths: `rays` rays of `samples` samples each.
fn equal() -> impl Strategy<Value = (usize, Packed)> {
    (1usize..80, 1usize..70)
        .prop_flat_map(|(rays, s)| packed_with(vec![s; rays]).prop_map(move |p| (s, p)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn equal_lengths_give_the_dense_bits((s, p) in equal(), eps in prop_oneof![Just(0.0f32), Just(1e-4f32), 1e-4f32..0.5]) {
        let packed = p.batch.input().with_early_stop(eps);
        let dense = CompositeInput::new(s, &p.batch.sigmas, &p.batch.rgbs, &p.batch.deltas)
            .with_t(&p.batch.t)
            .with_ray_backgrounds(&p.batch.background)
            .with_early_stop(eps);
        let (a, b) = (composite_packed(&packed).unwrap(), composite(&dense).unwrap());
        prop_assert!(same_rendered(&a, &b), "{a:?}\n{b:?}");
        let ga = composite_packed_backward(&packed, &p.grads()).unwrap();
        let gb = composite_backward(&dense, &p.grads()).unwrap();
        prop_assert!(same_grads(&ga, &gb));
        // without depth and with a constant background, too
        let packed = PackedInput { t: None, background: [0.3, 0.6, 0.9], ray_backgrounds: None, ..packed };
        let dense = CompositeInput { t: None, background: [0.3, 0.6, 0.9], ray_backgrounds: None, ..dense };
        let (a, b) = (composite_packed(&packed).unwrap(), composite(&dense).unwrap());
        prop_assert!(a.depth.is_none());
        prop_assert!(same_rendered(&a, &b));
        let g = CompositeGrads::rgb(p.grads().rgb);
        let (ga, gb) = (composite_packed_backward(&packed, &g).unwrap(), composite_backward(&dense, &g).unwrap());
        prop_assert!(same_grads(&ga, &gb));
    }

    #[test]
    fn each_ray_composites_as_if_alone(p in variable(), eps in prop_oneof![Just(0.0f32), 1e-4f32..0.5]) {
        let input = p.batch.input().with_early_stop(eps);
        let out = composite_packed(&input).unwrap();
        let g = composite_packed_backward(&input, &p.grads()).unwrap();
        let depth = out.depth.as_ref().unwrap();
        for r in 0..p.batch.rays() {
            let span = p.batch.span(r);
            match p.ray_alone(r, usize::MAX) {
                None => {
                    // An empty ray shows its background, with opacity and depth 0.
                    prop_assert_eq!(bits(&out.rgb[3 * r..3 * r + 3]), bits(&p.batch.background[3 * r..3 * r + 3]));
                    prop_assert_eq!(out.opacity[r].to_bits(), 0f32.to_bits());
                    prop_assert_eq!(depth[r].to_bits(), 0f32.to_bits());
                }
                Some(alone) => {
                    let alone = alone.with_early_stop(eps);
                    let want = composite(&alone).unwrap();
                    prop_assert_eq!(bits(&out.rgb[3 * r..3 * r + 3]), bits(&want.rgb));
                    prop_assert_eq!(out.opacity[r].to_bits(), want.opacity[0].to_bits());
                    prop_assert_eq!(depth[r].to_bits(), want.depth.unwrap()[0].to_bits());
                    let gw = composite_backward(&alone, &p.ray_grads(r)).unwrap();
                    prop_assert_eq!(bits(&g.sigmas[span.clone()]), bits(&gw.sigmas));
                    prop_assert_eq!(bits(&g.rgbs[3 * span.start..3 * span.end]), bits(&gw.rgbs));
                }
            }
        }
    }

    #[test]
    fn early_termination_equals_truncating_the_ray(p in variable(), eps in prop_oneof![Just(1e-4f32), 1e-4f32..0.5]) {
        let input = p.batch.input().with_early_stop(eps);
        let rays = p.batch.rays();
        let (mut rgb, mut depth, mut opacity, mut used) =
            (vec![9.0; 3 * rays], vec![9.0; rays], vec![9.0; rays], vec![999u32; rays]);
        composite_packed_into(&input, &mut rgb, Some(&mut depth), &mut opacity, Some(&mut used)).unwrap();
        prop_assert_eq!(&packed_samples_used(&input).unwrap(), &used);
        let g = composite_packed_backward(&input, &p.grads()).unwrap();
        for r in 0..rays {
            let span = p.batch.span(r);
            let m = used[r] as usize;
            prop_assert!(m <= span.len());
            // `m` is the first sample with T_i < eps (or the ray's length).
            if !span.is_empty() {
                let trans = transmittance(&p.batch.sigmas[span.clone()], &p.batch.deltas[span.clone()], span.len()).unwrap();
                prop_assert!(trans[..m].iter().all(|&t| t >= eps));
                if m < span.len() {
                    prop_assert!(trans[m] < eps);
                }
            }
            // Skipped samples have gradient exactly 0.
            prop_assert!(g.sigmas[span.start + m..span.end].iter().all(|&x| x.to_bits() == 0));
            prop_assert!(g.rgbs[3 * (span.start + m)..3 * span.end].iter().all(|&x| x.to_bits() == 0));
            // The ray truncated to `m` samples, without early termination, gives the same bits.
            match p.ray_alone(r, m) {
                None => {
                    prop_assert_eq!(bits(&rgb[3 * r..3 * r + 3]), bits(&p.batch.background[3 * r..3 * r + 3]));
                    prop_assert_eq!(opacity[r].to_bits(), 0);
                    prop_assert_eq!(depth[r].to_bits(), 0);
                }
                Some(cut) => {
                    let want = composite(&cut).unwrap();
                    prop_assert_eq!(bits(&rgb[3 * r..3 * r + 3]), bits(&want.rgb));
                    prop_assert_eq!(opacity[r].to_bits(), want.opacity[0].to_bits());
                    prop_assert_eq!(depth[r].to_bits(), want.depth.unwrap()[0].to_bits());
                    let gw = composite_backward(&cut, &p.ray_grads(r)).unwrap();
                    prop_assert_eq!(bits(&g.sigmas[span.start..span.start + m]), bits(&gw.sigmas));
                    prop_assert_eq!(bits(&g.rgbs[3 * span.start..3 * (span.start + m)]), bits(&gw.rgbs));
                }
            }
        }
    }

    #[test]
    fn packed_weights_are_the_weights_compositing_uses(p in variable(), eps in prop_oneof![Just(0.0f32), Just(1e-4f32), 1e-4f32..0.5], skip in prop_oneof![Just(1e-4f32), 1e-4f32..0.1]) {
        let input = p.batch.input().with_early_stop(eps);
        let rays = p.batch.rays();
        let w = packed_weights(&input).unwrap();
        prop_assert_eq!(w.len(), input.total());
        let used = packed_samples_used(&input).unwrap();
        let out = composite_packed(&input).unwrap();
        // Colours of the samples below `skip` left out (0): each ray's colour moves by at most
        // the sum of the left-out weights.
        let mut rgbs = p.batch.rgbs.clone();
        let mut left_out = vec![0.0f32; rays];
        for r in 0..rays {
            let span = p.batch.span(r);
            let m = used[r] as usize;
            // Zero from the first skipped sample on; the dense weights of the kept samples.
            prop_assert!(w[span.start + m..span.end].iter().all(|&x| x.to_bits() == 0));
            if m > 0 {
                let k = span.start..span.start + m;
                let dense = render_weight_from_density(&p.batch.sigmas[k.clone()], &p.batch.deltas[k.clone()], m).unwrap();
                for (a, b) in w[k.clone()].iter().zip(&dense.weights) {
                    prop_assert!((a - b).abs() <= 1e-6 + 1e-5 * b.abs(), "{} vs {}", a, b);
                }
                let sum: f32 = w[k].iter().sum();
                prop_assert!((sum - out.opacity[r]).abs() <= 1e-5, "sum {} opacity {}", sum, out.opacity[r]);
            }
            for i in span {
                if w[i] < skip {
                    left_out[r] += w[i];
                    rgbs[3 * i..3 * i + 3].fill(0.0);
                }
            }
        }
        // The same bits as compositing: one sample coloured (1, 0, 0), the rest black, on a
        // black background, composites to exactly its weight.
        let black = vec![0.0f32; 3 * rays];
        for r in 0..rays {
            let span = p.batch.span(r);
            if let Some(i) = span.clone().nth(span.len() / 2) {
                let mut one = vec![0.0f32; p.batch.rgbs.len()];
                one[3 * i] = 1.0;
                let mut single = input;
                (single.rgbs, single.ray_backgrounds) = (&one, Some(&black[..]));
                let c = composite_packed(&single).unwrap();
                prop_assert_eq!(c.rgb[3 * r].to_bits(), w[i].to_bits(), "ray {} sample {}", r, i);
            }
        }
        let mut cut = input;
        cut.rgbs = &rgbs;
        let approx = composite_packed(&cut).unwrap();
        for r in 0..rays {
            for c in 0..3 {
                let d = (approx.rgb[3 * r + c] - out.rgb[3 * r + c]).abs();
                let bound = left_out[r] * p.batch.rgbs.iter().fold(0.0f32, |m, &x| m.max(x.abs()));
                prop_assert!(d <= bound + 1e-5, "ray {}: moved {} bound {}", r, d, bound);
            }
            prop_assert_eq!(approx.opacity[r].to_bits(), out.opacity[r].to_bits());
        }
    }

    #[test]
    fn without_early_termination_every_sample_is_used(p in variable()) {
        let used = packed_samples_used(&p.batch.input()).unwrap();
        let lens: Vec<u32> = p.batch.offsets.windows(2).map(|w| w[1] - w[0]).collect();
        prop_assert_eq!(used, lens);
    }

    #[test]
    fn into_variants_and_thread_counts_give_the_same_bits(p in variable(), eps in prop_oneof![Just(0.0f32), 1e-4f32..0.5]) {
        let input = p.batch.input().with_early_stop(eps);
        let out = composite_packed(&input).unwrap();
        let g = composite_packed_backward(&input, &p.grads()).unwrap();
        let (rays, n) = (p.batch.rays(), p.batch.sigmas.len());
        let (mut rgb, mut depth, mut op) = (vec![9.0; 3 * rays], vec![9.0; rays], vec![9.0; rays]);
        composite_packed_into(&input, &mut rgb, Some(&mut depth), &mut op, None).unwrap();
        let into = Rendered { rgb, depth: Some(depth), opacity: op };
        prop_assert!(same_rendered(&out, &into));
        let (mut gs, mut gr) = (vec![9.0; n], vec![9.0; 3 * n]);
        composite_packed_backward_into(&input, &p.grads(), &mut gs, &mut gr).unwrap();
        let into = InputGrads { sigmas: gs, rgbs: gr };
        prop_assert!(same_grads(&g, &into));
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let (o, gt, u) = pool.install(|| (
                composite_packed(&input).unwrap(),
                composite_packed_backward(&input, &p.grads()).unwrap(),
                packed_samples_used(&input).unwrap(),
            ));
            prop_assert!(same_rendered(&o, &out));
            prop_assert!(same_grads(&gt, &g));
            prop_assert_eq!(u, packed_samples_used(&input).unwrap());
        }
    }

    #[test]
    fn extreme_inputs_give_finite_forward_and_backward(p in variable()) {
        for eps in [0.0, 1e-4] {
            let input = p.batch.input().with_early_stop(eps);
            let out = composite_packed(&input).unwrap();
            prop_assert!(out.rgb.iter().chain(&out.opacity).chain(out.depth.as_ref().unwrap()).all(|x| x.is_finite()));
            prop_assert!(out.opacity.iter().all(|&a| (0.0..=1.0).contains(&a)));
            let g = composite_packed_backward(&input, &p.grads()).unwrap();
            prop_assert!(g.sigmas.iter().chain(&g.rgbs).all(|x| x.is_finite()));
        }
    }
}

#[test]
fn a_hand_worked_packed_batch() {
    // Ray 0: sigmas [1, 2], deltas 0.5: tau = [0.5, 1], T = [1, e^-0.5, e^-1.5],
    //   w = [1 - e^-0.5, e^-0.5 - e^-1.5] = [0.393469, 0.383401], A = 1 - e^-1.5 = 0.776870.
    //   Red then green, white background: C = (0.393469, 0.383401, 0) + e^-1.5 (1, 1, 1).
    //   t = [1, 2]: D = 0.393469 + 2 * 0.383401 = 1.160271.
    // Ray 1: empty: C = background (1, 1, 1), D = 0, A = 0.
    // Ray 2: sigma 1e30 (opaque, blue): C = (0, 0, 1), A = 1, D = t = 5.
    let offsets = [0, 2, 2, 3];
    let sigmas = [1.0, 2.0, 1e30];
    let rgbs = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let deltas = [0.5, 0.5, 0.5];
    let t = [1.0, 2.0, 5.0];
    let input = PackedInput::new(&offsets, &sigmas, &rgbs, &deltas)
        .with_t(&t)
        .with_background([1.0; 3]);
    let out = composite_packed(&input).unwrap();
    let e = (-1.5f32).exp();
    let want_rgb = [0.393469 + e, 0.383401 + e, e, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0];
    for (g, w) in out.rgb.iter().zip(want_rgb) {
        approx::assert_abs_diff_eq!(*g, w, epsilon = 1e-5);
    }
    let depth = out.depth.unwrap();
    approx::assert_abs_diff_eq!(depth[0], 1.160271, epsilon = 1e-5);
    assert_eq!((depth[1], depth[2]), (0.0, 5.0));
    approx::assert_abs_diff_eq!(out.opacity[0], 0.776870, epsilon = 1e-5);
    assert_eq!((out.opacity[1], out.opacity[2]), (0.0, 1.0));

    // Early stop at 0.5: ray 0 keeps sample 0 (T_0 = 1) and stops at sample 1 (T_1 = e^-0.5
    // = 0.61 >= 0.5, so it is kept too; ray has 2 samples -> used 2). At 0.7: stops at
    // sample 1 (0.61 < 0.7), used 1. Ray 2 always uses its one sample (T_0 = 1).
    for (eps, want) in [(0.5, [2, 0, 1]), (0.7, [1, 0, 1])] {
        let used = packed_samples_used(&input.with_early_stop(eps)).unwrap();
        assert_eq!(used, want, "eps {eps}");
    }
    // With eps 0.7, ray 0 is sample 0 alone: C = (0.393469, 0, 0) + e^-0.5 (1, 1, 1).
    let cut = composite_packed(&input.with_early_stop(0.7)).unwrap();
    let e = (-0.5f32).exp();
    for (g, w) in cut.rgb[..3].iter().zip([0.393469 + e, e, e]) {
        approx::assert_abs_diff_eq!(*g, w, epsilon = 1e-5);
    }
}

#[test]
fn no_rays_and_only_empty_rays() {
    let none = PackedInput::new(&[0], &[], &[], &[]);
    let out = composite_packed(&none).unwrap();
    assert!(out.rgb.is_empty() && out.opacity.is_empty());
    let g = composite_packed_backward(&none, &CompositeGrads::rgb(&[])).unwrap();
    assert!(g.sigmas.is_empty() && g.rgbs.is_empty());
    assert!(packed_samples_used(&none).unwrap().is_empty());

    // 100 empty rays (two blocks) with per-ray backgrounds.
    let offsets = [0u32; 101];
    let bg: Vec<f32> = (0..300).map(|i| i as f32 / 300.0).collect();
    let input = PackedInput::new(&offsets, &[], &[], &[])
        .with_t(&[])
        .with_ray_backgrounds(&bg)
        .with_early_stop(1e-4);
    let out = composite_packed(&input).unwrap();
    assert_eq!(out.rgb, bg);
    assert_eq!(out.opacity, vec![0.0; 100]);
    assert_eq!(out.depth.unwrap(), vec![0.0; 100]);
    let gr = vec![1.0; 300];
    let g = composite_packed_backward(&input, &CompositeGrads::rgb(&gr)).unwrap();
    assert!(g.sigmas.is_empty() && g.rgbs.is_empty());
    assert_eq!(packed_samples_used(&input).unwrap(), vec![0; 100]);
}

#[test]
fn bad_offsets_and_shapes_are_errors_naming_the_array() {
    let (s, c, d) = ([1.0f32; 4], [0.5f32; 12], [0.1f32; 4]);
    let err = |offsets: &[u32], s: &[f32], c: &[f32], d: &[f32]| {
        composite_packed(&PackedInput::new(offsets, s, c, d)).unwrap_err()
    };
    assert_eq!(err(&[], &s, &c, &d), Error::NoOffsets);
    assert_eq!(err(&[1, 4], &s, &c, &d), Error::OffsetsStart(1));
    let e = err(&[0, 3, 2, 4], &s, &c, &d);
    assert_eq!(
        e,
        Error::OffsetsDecrease {
            index: 2,
            value: 2,
            previous: 3
        }
    );
    assert_eq!(
        e.to_string(),
        "ray_offsets must be non-decreasing, got ray_offsets[2] = 2 after 3"
    );
    let e = err(&[0, 2, 5], &s, &c, &d);
    assert!(matches!(
        e,
        Error::Length {
            name: "sigmas",
            got: 4,
            expected: 5,
            ..
        }
    ));
    assert!(e.to_string().starts_with("sigmas has length 4, expected 5"));
    assert!(matches!(
        err(&[0, 2, 4], &s, &c[..9], &d),
        Error::Length {
            name: "rgbs",
            got: 9,
            expected: 12,
            ..
        }
    ));
    assert!(matches!(
        err(&[0, 2, 4], &s, &c, &d[..3]),
        Error::Length { name: "deltas", .. }
    ));
    let good = PackedInput::new(&[0, 2, 4], &s, &c, &d);
    assert!(matches!(
        composite_packed(&good.with_t(&[1.0; 3])).unwrap_err(),
        Error::Length { name: "t", .. }
    ));
    assert!(matches!(
        composite_packed(&good.with_ray_backgrounds(&[0.0; 3])).unwrap_err(),
        Error::Length {
            name: "background",
            ..
        }
    ));
    assert!(matches!(
        composite_packed(&good.with_early_stop(1.5)).unwrap_err(),
        Error::Value {
            name: "early_stop",
            ..
        }
    ));
    // Output buffers and gradients.
    let (mut rgb, mut op, mut used) = (vec![0.0; 6], vec![0.0; 2], vec![0u32; 3]);
    assert!(matches!(
        composite_packed_into(&good, &mut rgb, None, &mut op, Some(&mut used)).unwrap_err(),
        Error::Length {
            name: "samples_used",
            ..
        }
    ));
    assert_eq!(
        composite_packed_into(&good, &mut rgb, Some(&mut [0.0; 2]), &mut op, None).unwrap_err(),
        Error::DepthWithoutT
    );
    assert!(matches!(
        composite_packed_backward(&good, &CompositeGrads::rgb(&[0.0; 3])).unwrap_err(),
        Error::Length {
            name: "grad_rgb",
            ..
        }
    ));
    let (mut gs, mut gr) = (vec![0.0; 3], vec![0.0; 12]);
    assert!(matches!(
        composite_packed_backward_into(&good, &CompositeGrads::rgb(&[0.0; 6]), &mut gs, &mut gr)
            .unwrap_err(),
        Error::Length {
            name: "grad_sigmas",
            ..
        }
    ));
}

#[test]
fn bad_values_are_errors_with_the_flat_sample_index() {
    let offsets = [0, 1, 1, 4];
    let mut s = [1.0f32; 4];
    s[2] = -1.0;
    let (c, d) = ([0.5f32; 12], [0.1f32; 4]);
    let input = PackedInput::new(&offsets, &s, &c, &d);
    let want = Error::Value {
        name: "sigmas",
        index: 2,
        value: -1.0,
        requirement: "finite and >= 0",
    };
    assert_eq!(composite_packed(&input).unwrap_err(), want);
    assert_eq!(
        composite_packed_backward(&input, &CompositeGrads::rgb(&[0.0; 9])).unwrap_err(),
        want
    );
    assert_eq!(packed_samples_used(&input).unwrap_err(), want);
    let mut c = c;
    c[7] = f32::NAN;
    let input = PackedInput::new(&offsets, &[1.0; 4], &c, &d);
    assert!(matches!(
        composite_packed(&input).unwrap_err(),
        Error::Value {
            name: "rgbs",
            index: 7,
            ..
        }
    ));
    // A non-finite gradient is an error too.
    assert!(matches!(
        composite_packed_backward(&input, &CompositeGrads::rgb(&[f32::INFINITY; 9])).unwrap_err(),
        Error::Value {
            name: "grad_rgb",
            ..
        }
    ));
}
