//! Hand-worked examples and the typed errors of bad input.

use approx::assert_abs_diff_eq;
use volume::{
    alphas, composite, composite_backward, composite_into, render_weight_from_density,
    transmittance, weights, CompositeGrads, CompositeInput, Error,
};

// One ray, sigma [1, 2, 3], delta 0.5 everywhere, t [1, 2, 3], colours red, green, blue.
//   tau        = sigma * delta                = [0.5, 1.0, 1.5]
//   optical S  = exclusive cumulative sum    = [0, 0.5, 1.5], S_N = 3
//   trans      = exp(-S)                      = [1, 0.60653066, 0.22313016], T_N = 0.04978707
//   alphas     = 1 - exp(-tau)                = [0.39346934, 0.63212056, 0.77686984]
//   weights    = T * alpha (= T_i - T_{i+1})  = [0.39346934, 0.38340050, 0.17334309]
//   sum w      = 0.95021293 = 1 - T_N
//   C          = w (one colour channel each)  = [0.39346934, 0.38340050, 0.17334309]
//   C + T_N * white background                = [0.44325641, 0.43318757, 0.22313016]
//   D          = 1 w_0 + 2 w_1 + 3 w_2        = 1.68029961
const SIGMAS: [f32; 3] = [1.0, 2.0, 3.0];
const DELTAS: [f32; 3] = [0.5; 3];
const T: [f32; 3] = [1.0, 2.0, 3.0];
const RGBS: [f32; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

fn close(got: &[f32], want: &[f64]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_abs_diff_eq!(*g as f64, *w, epsilon = 1e-6);
    }
}

#[test]
fn three_samples_worked_by_hand() {
    let rw = render_weight_from_density(&SIGMAS, &DELTAS, 3).unwrap();
    close(&rw.trans, &[1.0, 0.60653066, 0.22313016]);
    close(&rw.alphas, &[0.39346934, 0.63212056, 0.77686984]);
    close(&rw.weights, &[0.39346934, 0.38340050, 0.17334309]);
    close(&rw.final_trans, &[0.04978707]);
    close(
        &transmittance(&SIGMAS, &DELTAS, 3).unwrap(),
        &[1.0, 0.60653066, 0.22313016],
    );
    close(
        &alphas(&SIGMAS, &DELTAS).unwrap(),
        &[0.39346934, 0.63212056, 0.77686984],
    );
    close(
        &weights(&rw.trans, &rw.alphas).unwrap(),
        &[0.39346934, 0.38340050, 0.17334309],
    );

    let input = CompositeInput::new(3, &SIGMAS, &RGBS, &DELTAS).with_t(&T);
    let out = composite(&input).unwrap();
    close(&out.rgb, &[0.39346934, 0.38340050, 0.17334309]);
    close(out.depth.as_ref().unwrap(), &[1.68029961]);
    close(&out.opacity, &[0.95021293]);
    // normalised depth D / A = 1.68029961 / 0.95021293
    close(&out.normalized_depth().unwrap(), &[1.76833998]);

    let white = input.with_background([1.0; 3]);
    let out = composite(&white).unwrap();
    close(&out.rgb, &[0.44325641, 0.43318757, 0.22313016]);
}

// Gradients of the same ray, dC/dsigma_k = delta_k (T_{k+1} c_k - sum_{i>k} w_i c_i):
//   red   (g = [1, 0, 0]): [0.5 T_1, 0, 0]                 = [0.30326533, 0, 0]
//   blue  (g = [0, 0, 1]): [-0.5 w_2, -0.5 w_2, 0.5 T_3]   = [-0.08667155, -0.08667155, 0.02489353]
//   depth (g_D = 1): 0.5 (T_{k+1} t_k - sum_{i>k} w_i t_i)
//       k=0: 0.5 (0.60653066 - 2 * 0.38340050 - 3 * 0.17334309) = -0.34014981
//       k=1: 0.5 (2 * 0.22313016 - 3 * 0.17334309)            = -0.03688448
//       k=2: 0.5 (3 * 0.04978707)                              =  0.07468060
//   opacity (g_A = 1): delta_k T_N = 0.5 * 0.04978707 = 0.02489353 for every k
//   dC/dc_k = w_k g.
#[test]
fn three_sample_gradients_worked_by_hand() {
    let input = CompositeInput::new(3, &SIGMAS, &RGBS, &DELTAS).with_t(&T);
    let red = composite_backward(&input, &CompositeGrads::rgb(&[1.0, 0.0, 0.0])).unwrap();
    close(&red.sigmas, &[0.30326533, 0.0, 0.0]);
    close(
        &red.rgbs,
        &[
            0.39346934, 0.0, 0.0, 0.38340050, 0.0, 0.0, 0.17334309, 0.0, 0.0,
        ],
    );
    let blue = composite_backward(&input, &CompositeGrads::rgb(&[0.0, 0.0, 1.0])).unwrap();
    close(&blue.sigmas, &[-0.08667155, -0.08667155, 0.02489353]);
    let depth = CompositeGrads {
        rgb: &[0.0; 3],
        depth: Some(&[1.0]),
        opacity: None,
    };
    let g = composite_backward(&input, &depth).unwrap();
    close(&g.sigmas, &[-0.34014981, -0.03688448, 0.07468060]);
    close(&g.rgbs, &[0.0; 9]);
    let opacity = CompositeGrads {
        rgb: &[0.0; 3],
        depth: None,
        opacity: Some(&[1.0]),
    };
    let g = composite_backward(&input, &opacity).unwrap();
    close(&g.sigmas, &[0.02489353; 3]);
}

#[test]
fn an_opaque_first_sample_takes_everything() {
    // sigma 1e30, delta 1e3: tau = 1e33, T_1 = 0 exactly; the rest is invisible.
    let sigmas = [1e30, 5.0, 1e30];
    let deltas = [1e3, 1.0, 1e3];
    let rgbs = [0.2, 0.4, 0.6, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
    let input = CompositeInput::new(3, &sigmas, &rgbs, &deltas).with_background([1.0; 3]);
    let out = composite(&input).unwrap();
    assert_eq!(out.rgb, vec![0.2, 0.4, 0.6]);
    assert_eq!(out.opacity, vec![1.0]);
    let g = composite_backward(&input, &CompositeGrads::rgb(&[1.0, -1.0, 0.5])).unwrap();
    assert_eq!(g.sigmas, vec![0.0; 3]);
    assert_eq!(g.rgbs, vec![1.0, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn early_stop_renders_the_truncated_ray() {
    // T = [1, e^-0.5, e^-1.5]: with eps = 0.3 the third sample (T_2 = 0.223 < 0.3) is skipped
    // and T_2 goes to the background.
    let input = CompositeInput::new(3, &SIGMAS, &RGBS, &DELTAS)
        .with_t(&T)
        .with_background([1.0; 3])
        .with_early_stop(0.3);
    let out = composite(&input).unwrap();
    let t2 = 0.22313016;
    close(&out.rgb, &[0.39346934 + t2, 0.38340050 + t2, t2]);
    close(&out.opacity, &[1.0 - t2]);
    close(
        out.depth.as_ref().unwrap(),
        &[0.39346934 + 2.0 * 0.38340050],
    );
    // The same as a two-sample ray.
    let two = CompositeInput::new(2, &SIGMAS[..2], &RGBS[..6], &DELTAS[..2])
        .with_t(&T[..2])
        .with_background([1.0; 3]);
    let grads = CompositeGrads {
        rgb: &[0.3, -0.7, 1.0],
        depth: Some(&[0.25]),
        opacity: Some(&[-0.5]),
    };
    let g3 = composite_backward(&input, &grads).unwrap();
    let g2 = composite_backward(&two, &grads).unwrap();
    assert_eq!(&g3.sigmas[..2], &g2.sigmas[..]);
    assert_eq!(g3.sigmas[2], 0.0);
    assert_eq!(&g3.rgbs[..6], &g2.rgbs[..]);
    assert_eq!(&g3.rgbs[6..], &[0.0; 3]);
}

#[test]
fn zero_rays_give_empty_outputs() {
    let input = CompositeInput::new(4, &[], &[], &[]);
    let out = composite(&input).unwrap();
    assert!(out.rgb.is_empty() && out.opacity.is_empty());
    let g = composite_backward(&input, &CompositeGrads::rgb(&[])).unwrap();
    assert!(g.sigmas.is_empty() && g.rgbs.is_empty());
}

#[test]
fn bad_shapes_are_typed_errors() {
    let s = [1.0f32; 6];
    let c = [0.5f32; 18];
    let d = [0.1f32; 6];
    assert_eq!(
        composite(&CompositeInput::new(0, &s, &c, &d)).unwrap_err(),
        Error::ZeroSamples
    );
    assert_eq!(
        composite(&CompositeInput::new(4, &s, &c, &d)).unwrap_err(),
        Error::NotWholeRays {
            name: "sigmas",
            len: 6,
            samples: 4
        }
    );
    let e = composite(&CompositeInput::new(3, &s, &c[..17], &d)).unwrap_err();
    assert_eq!(
        e,
        Error::Length {
            name: "rgbs",
            got: 17,
            expected: 18,
            shape: "[rays, samples, 3]"
        }
    );
    assert_eq!(
        e.to_string(),
        "rgbs has length 17, expected 18 (shape [rays, samples, 3])"
    );
    assert!(matches!(
        composite(&CompositeInput::new(3, &s, &c, &d[..5])),
        Err(Error::Length { name: "deltas", .. })
    ));
    assert!(matches!(
        composite(&CompositeInput::new(3, &s, &c, &d).with_t(&d[..3])),
        Err(Error::Length { name: "t", .. })
    ));
    let bg: &[f32] = &[0.0; 5];
    assert!(matches!(
        composite(&CompositeInput::new(3, &s, &c, &d).with_ray_backgrounds(bg)),
        Err(Error::Length {
            name: "background",
            ..
        })
    ));
    let input = CompositeInput::new(3, &s, &c, &d);
    assert!(matches!(
        composite_backward(&input, &CompositeGrads::rgb(&[0.0; 5])),
        Err(Error::Length {
            name: "grad_rgb",
            ..
        })
    ));
    let with_depth = CompositeGrads {
        rgb: &[0.0; 6],
        depth: Some(&[0.0; 2]),
        opacity: None,
    };
    assert_eq!(
        composite_backward(&input, &with_depth).unwrap_err(),
        Error::DepthWithoutT
    );
    let (mut rgb, mut op) = (vec![0.0; 6], vec![0.0; 3]);
    assert!(matches!(
        composite_into(&input, &mut rgb, None, &mut op),
        Err(Error::Length {
            name: "opacity",
            ..
        })
    ));
    assert!(matches!(
        weights(&[1.0, 0.5], &[0.5]),
        Err(Error::Length { name: "alphas", .. })
    ));
}

#[test]
fn bad_values_are_typed_errors_naming_the_first_offender() {
    let mut s = [1.0f32; 6];
    s[4] = -2.0;
    s[5] = f32::NAN;
    let c = [0.5f32; 18];
    let mut d = [0.1f32; 6];
    let e = composite(&CompositeInput::new(3, &s, &c, &d)).unwrap_err();
    assert_eq!(e.to_string(), "sigmas[4] must be finite and >= 0, got -2");
    let e = composite_backward(
        &CompositeInput::new(3, &s, &c, &d),
        &CompositeGrads::rgb(&[0.0; 6]),
    );
    assert_eq!(
        e.unwrap_err(),
        Error::Value {
            name: "sigmas",
            index: 4,
            value: -2.0,
            requirement: "finite and >= 0"
        }
    );
    let s = [1.0f32; 6];
    d[2] = f32::INFINITY;
    assert!(matches!(
        composite(&CompositeInput::new(3, &s, &c, &d)),
        Err(Error::Value {
            name: "deltas",
            index: 2,
            ..
        })
    ));
    assert!(matches!(
        alphas(&s, &d),
        Err(Error::Value {
            name: "deltas",
            index: 2,
            ..
        })
    ));
    assert!(matches!(
        render_weight_from_density(&s, &d, 3),
        Err(Error::Value {
            name: "deltas",
            index: 2,
            ..
        })
    ));
    let d = [0.1f32; 6];
    let mut c2 = c;
    c2[7] = f32::NAN;
    assert!(matches!(
        composite(&CompositeInput::new(3, &s, &c2, &d)),
        Err(Error::Value {
            name: "rgbs",
            index: 7,
            ..
        })
    ));
    // Values behind an early stop are still checked.
    let mut s2 = [1e30f32; 6];
    s2[2] = f32::NAN;
    assert!(matches!(
        composite(&CompositeInput::new(3, &s2, &c, &d).with_early_stop(1e-4)),
        Err(Error::Value {
            name: "sigmas",
            index: 2,
            ..
        })
    ));
    assert!(matches!(
        composite(&CompositeInput::new(3, &s, &c, &d).with_early_stop(1.5)),
        Err(Error::Value {
            name: "early_stop",
            ..
        })
    ));
    let bg = [0.0, f32::NAN, 0.0];
    assert!(matches!(
        composite(&CompositeInput::new(3, &s, &c, &d).with_background(bg)),
        Err(Error::Value {
            name: "background",
            index: 1,
            ..
        })
    ));
    let input = CompositeInput::new(3, &s, &c, &d);
    let mut g = [0.0f32; 6];
    g[3] = f32::INFINITY;
    assert!(matches!(
        composite_backward(&input, &CompositeGrads::rgb(&g)),
        Err(Error::Value {
            name: "grad_rgb",
            index: 3,
            ..
        })
    ));
    assert!(matches!(
        weights(&[1.0, 1.5], &[0.5, 0.5]),
        Err(Error::Value {
            name: "trans",
            index: 1,
            ..
        })
    ));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    // 300 rays span several parallel blocks of 64 rays; one thread and the default pool must
    // give the same bits.
    let (rays, samples) = (300, 24);
    let n = rays * samples;
    let sigmas: Vec<f32> = (0..n).map(|i| ((i * 37) % 101) as f32 * 0.1).collect();
    let deltas: Vec<f32> = (0..n)
        .map(|i| 0.05 + ((i * 13) % 7) as f32 * 0.01)
        .collect();
    let rgbs: Vec<f32> = (0..3 * n).map(|i| ((i * 29) % 97) as f32 / 97.0).collect();
    let t: Vec<f32> = (0..n).map(|i| 2.0 + (i % samples) as f32 * 0.1).collect();
    let grad: Vec<f32> = (0..3 * rays).map(|i| ((i * 7) % 11) as f32 - 5.0).collect();
    let input = CompositeInput::new(samples, &sigmas, &rgbs, &deltas).with_t(&t);
    let run = || {
        (
            composite(&input).unwrap(),
            composite_backward(&input, &CompositeGrads::rgb(&grad)).unwrap(),
        )
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (one_out, one_grad) = pool.install(run);
    let (out, grad) = run();
    assert_eq!(one_out, out);
    assert_eq!(one_grad, grad);
    // And each ray equals the same ray composited alone.
    let r = 200;
    let alone = CompositeInput::new(
        samples,
        &sigmas[r * samples..(r + 1) * samples],
        &rgbs[3 * r * samples..3 * (r + 1) * samples],
        &deltas[r * samples..(r + 1) * samples],
    );
    assert_eq!(composite(&alone).unwrap().rgb, out.rgb[3 * r..3 * r + 3]);
}

#[test]
fn rays_longer_than_a_kernel_chunk_match_the_reference_and_stop_early_anywhere() {
    // The kernels work through a ray 64 samples at a time; 2 rays of 150 samples cross two
    // chunk boundaries each. Optical depth 150 * 0.05 * (0..2) ~ 7.5 per ray, so T stays well
    // above f32's floor and every sample matters.
    let (rays, samples) = (2, 150);
    let n = rays * samples;
    let sigmas: Vec<f32> = (0..n).map(|i| ((i * 37) % 41) as f32 * 0.05).collect();
    let deltas: Vec<f32> = (0..n).map(|i| 0.04 + (i % 5) as f32 * 0.005).collect();
    let rgbs: Vec<f32> = (0..3 * n).map(|i| ((i * 29) % 97) as f32 / 97.0).collect();
    let t: Vec<f32> = (0..n).map(|i| 2.0 + (i % samples) as f32 * 0.03).collect();
    let input = CompositeInput::new(samples, &sigmas, &rgbs, &deltas).with_t(&t);
    let grads = CompositeGrads {
        rgb: &[0.3, -0.7, 1.0, 0.5, 0.5, -0.2],
        depth: Some(&[0.25, -1.0]),
        opacity: Some(&[-0.5, 0.1]),
    };
    let (out, want) = (
        composite(&input).unwrap(),
        volume::reference::composite(&input).unwrap(),
    );
    for (g, w) in out.rgb.iter().zip(&want.rgb) {
        assert_abs_diff_eq!(*g as f64, *w, epsilon = 1e-5);
    }
    for (g, w) in out.depth.unwrap().iter().zip(want.depth.as_ref().unwrap()) {
        assert_abs_diff_eq!(*g as f64, *w, epsilon = 1e-4);
    }
    close(&out.opacity, &want.opacity);
    let g = composite_backward(&input, &grads).unwrap();
    let gw = volume::reference::composite_backward(&input, &grads).unwrap();
    for (a, b) in g.sigmas.iter().zip(&gw.sigmas) {
        assert_abs_diff_eq!(*a as f64, *b, epsilon = 2e-5);
    }
    close(&g.rgbs, &gw.rgbs);
    let rw = render_weight_from_density(&sigmas, &deltas, samples).unwrap();
    let (_, trans, weights, _) =
        volume::reference::render_weight_from_density(&sigmas, &deltas, samples).unwrap();
    close(&rw.trans, &trans);
    close(&rw.weights, &weights);

    // Early termination inside the second and the third chunk: the kept samples get the same
    // bits as the same ray cut to those samples, the rest exactly 0.
    let ray0 = |m: usize| {
        CompositeInput::new(m, &sigmas[..m], &rgbs[..3 * m], &deltas[..m]).with_t(&t[..m])
    };
    let one = CompositeGrads {
        rgb: &grads.rgb[..3],
        depth: Some(&[0.25]),
        opacity: Some(&[-0.5]),
    };
    let full = composite_backward(&ray0(samples), &one).unwrap();
    for m in [70, 64, 130] {
        // Stop where T_m < eps <= T_{m-1}.
        let eps = (rw.trans[m] + rw.trans[m - 1]) / 2.0;
        assert!(rw.trans[m] < eps && eps <= rw.trans[m - 1]);
        let stopped = composite_backward(&ray0(samples).with_early_stop(eps), &one).unwrap();
        let cut = composite_backward(&ray0(m), &one).unwrap();
        assert_eq!(&stopped.sigmas[..m], &cut.sigmas[..], "stop at {m}");
        assert_eq!(&stopped.rgbs[..3 * m], &cut.rgbs[..]);
        assert!(stopped.sigmas[m..].iter().all(|&x| x == 0.0));
        assert!(stopped.rgbs[3 * m..].iter().all(|&x| x == 0.0));
        assert_ne!(stopped.sigmas, full.sigmas);
        let (a, b) = (
            composite(&ray0(samples).with_early_stop(eps)).unwrap(),
            composite(&ray0(m)).unwrap(),
        );
        assert_eq!(a.opacity, b.opacity);
        assert_eq!(a.depth, b.depth);
    }
}
