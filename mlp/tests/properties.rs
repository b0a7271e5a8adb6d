//! Property tests of `mlp`: initialisation, agreement with a naive f64 reference (with a real
//! concatenation at the skips), chunked accumulation, inference, Adam.

use approx::assert_relative_eq;
use mlp::{mse, mse_chunk, Activation, Adam, AdamConfig, Cache, Mlp, MlpConfig};
use proptest::prelude::*;
mod common;

use common::uniform;

// ---------- generators ----------

fn activation() -> impl Strategy<Value = Activation> {
    prop_oneof![
        Just(Activation::Identity),
        Just(Activation::Relu),
        Just(Activation::Sigmoid),
        Just(Activation::softplus()),
        Just(Activation::Softplus { beta: 2.0 }),
    ]
}

/// Small MLP configs: 1 to 4 layers of width 1 to 9, any subset of the allowed skips.
fn config() -> impl Strategy<Value = MlpConfig> {
    (
        prop::collection::vec(1usize..10, 2..6),
        activation(),
        activation(),
        any::<u64>(),
        any::<u32>(),
    )
        .prop_map(|(widths, hidden, output, seed, skip_mask)| {
            let nl = widths.len() - 1;
            let skips = (1..nl).filter(|l| skip_mask & (1 << l) != 0).collect();
            MlpConfig {
                widths,
                hidden,
                output,
                skips,
                seed,
            }
        })
}

// ---------- the naive f64 reference ----------

fn act64(a: Activation, z: f64) -> f64 {
    match a {
        Activation::Identity => z,
        Activation::Relu => z.max(0.0),
        Activation::Sigmoid => 1.0 / (1.0 + (-z).exp()),
        Activation::Softplus { beta } => {
            let b = beta as f64;
            (1.0 + (b * z).exp()).ln() / b
        }
    }
}

/// f'(z) from the PRE-activation (independent of the crate's from-output formulas).
fn dact64(a: Activation, z: f64) -> f64 {
    match a {
        Activation::Identity => 1.0,
        Activation::Relu => (z > 0.0) as i32 as f64,
        Activation::Sigmoid => {
            let s = 1.0 / (1.0 + (-z).exp());
            s * (1.0 - s)
        }
        Activation::Softplus { beta } => 1.0 / (1.0 + (-(beta as f64) * z).exp()),
    }
}

struct Reference {
    out: Vec<f64>,
    grads: Vec<f64>,
    grad_x: Vec<f64>,
    /// Smallest |z| at a ReLU (a case too close to the kink is skipped).
    min_relu_z: f64,
}

/// Forward and backward with explicit loops and a real concatenation `[x, h]` at the skips
/// (input first, as PyTorch NeRF).
fn reference(net: &Mlp, x: &[f32], n: usize, grad_out: &[f32]) -> Reference {
    let p: Vec<f64> = net.params().iter().map(|&v| v as f64).collect();
    let tensors = net.tensors();
    let d = net.input_width();
    let skips = &net.config().skips;
    let mut out = Vec::new();
    let mut grads = vec![0.0; p.len()];
    let mut grad_x = vec![0.0; n * d];
    let mut min_relu_z = f64::INFINITY;
    for r in 0..n {
        let xr: Vec<f64> = x[r * d..(r + 1) * d].iter().map(|&v| v as f64).collect();
        // Forward, keeping each layer's (concatenated) input and pre-activation.
        let mut inputs = Vec::new();
        let mut zs = Vec::new();
        let mut h = xr.clone();
        for l in 0..net.num_layers() {
            let inp = if skips.contains(&l) {
                [xr.clone(), h.clone()].concat()
            } else {
                h.clone()
            };
            let (w, b) = (&tensors[2 * l], &tensors[2 * l + 1]);
            let (fan_in, o) = (w.shape[0], w.shape[1]);
            assert_eq!(fan_in, inp.len());
            let act = net.layer_activation(l).unwrap();
            let z: Vec<f64> = (0..o)
                .map(|j| {
                    p[b.range.start + j]
                        + (0..fan_in)
                            .map(|i| inp[i] * p[w.range.start + i * o + j])
                            .sum::<f64>()
                })
                .collect();
            if act == Activation::Relu {
                for &v in &z {
                    min_relu_z = min_relu_z.min(v.abs());
                }
            }
            h = z.iter().map(|&v| act64(act, v)).collect();
            inputs.push(inp);
            zs.push(z);
        }
        let o = net.output_width();
        out.extend_from_slice(&h);
        // Backward.
        let mut g: Vec<f64> = grad_out[r * o..(r + 1) * o]
            .iter()
            .map(|&v| v as f64)
            .collect();
        for l in (0..net.num_layers()).rev() {
            let (w, b) = (&tensors[2 * l], &tensors[2 * l + 1]);
            let (fan_in, o) = (w.shape[0], w.shape[1]);
            let act = net.layer_activation(l).unwrap();
            let dz: Vec<f64> = (0..o).map(|j| g[j] * dact64(act, zs[l][j])).collect();
            for j in 0..o {
                grads[b.range.start + j] += dz[j];
                for i in 0..fan_in {
                    grads[w.range.start + i * o + j] += inputs[l][i] * dz[j];
                }
            }
            let dinp: Vec<f64> = (0..fan_in)
                .map(|i| (0..o).map(|j| p[w.range.start + i * o + j] * dz[j]).sum())
                .collect();
            let h_width = if l == 0 {
                d
            } else {
                net.layer_shape(l - 1).unwrap().1
            };
            // The x part of a skip layer's input comes first.
            let x_width = if skips.contains(&l) { d } else { 0 };
            for k in 0..x_width {
                grad_x[r * d + k] += dinp[k];
            }
            if l == 0 {
                for k in 0..d {
                    grad_x[r * d + k] += dinp[k];
                }
            }
            g = dinp[x_width..x_width + h_width].to_vec();
        }
    }
    Reference {
        out,
        grads,
        grad_x,
        min_relu_z,
    }
}

fn assert_close(got: &[f32], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    for (i, (&a, &b)) in got.iter().zip(want).enumerate() {
        let err = (a as f64 - b).abs();
        assert!(
            err <= tol * (1.0 + b.abs()),
            "{what}[{i}]: got {a}, reference {b} (err {err:e})"
        );
    }
}

// ---------- laws ----------

proptest! {
    #[test]
    fn init_lies_within_pytorchs_bound(config in config()) {
        let net = Mlp::new(&config).unwrap();
        for t in net.tensors() {
            let l: usize = t.name.split('.').nth(1).unwrap().parse().unwrap();
            let fan_in = net.layer_shape(l).unwrap().0;
            let bound = 1.0 / (fan_in as f32).sqrt();
            for &v in &net.params()[t.range.clone()] {
                prop_assert!(v.abs() <= bound, "{} has {} beyond {}", t.name, v, bound);
            }
        }
    }

    #[test]
    fn skip_mlp_matches_naive_reference_forward_and_backward(
        config in config(),
        n in 1usize..12,
        xseed in any::<u64>(),
    ) {
        let net = Mlp::new(&config).unwrap();
        let x = uniform(n * net.input_width(), -2.0, 2.0, xseed);
        let grad_out = uniform(n * net.output_width(), -1.0, 1.0, xseed ^ 1);
        let want = reference(&net, &x, n, &grad_out);
        prop_assume!(want.min_relu_z > 1e-4);
        let mut cache = Cache::new();
        let y = net.forward_train(&x, n, &mut cache).unwrap().to_vec();
        assert_close(&y, &want.out, 1e-5, "output");
        let mut grads = net.zero_grads();
        let mut gx = vec![f32::NAN; x.len()];
        net.backward(&mut cache, &grad_out, &mut grads, Some(&mut gx)).unwrap();
        assert_close(&grads, &want.grads, 1e-4, "parameter gradients");
        assert_close(&gx, &want.grad_x, 1e-4, "input gradient");
    }

    #[test]
    fn forward_inference_equals_forward_train(
        config in config(),
        chunks in 0.0f64..2.5,
        xseed in any::<u64>(),
    ) {
        let net = Mlp::new(&config).unwrap();
        let n = ((chunks * net.row_chunk() as f64) as usize).max(1);
        let x = uniform(n * net.input_width(), -3.0, 3.0, xseed);
        let (train, _) = net.forward(&x, n).unwrap();
        let inference = net.forward_inference(&x, n).unwrap();
        // Same chunking and the same operations: equal up to the GEMM's own rounding.
        for (a, b) in train.iter().zip(&inference) {
            assert_relative_eq!(a, b, epsilon = 1e-6, max_relative = 1e-6);
        }
    }

    #[test]
    fn adam_first_step_moves_each_parameter_by_lr_against_the_gradient_sign(
        grads in prop::collection::vec(prop_oneof![-10.0f32..-1e-3, 1e-3f32..10.0], 1..200),
        lr in 1e-4f32..1e-1,
    ) {
        // Bias correction makes m_hat = g and v_hat = g^2 at t = 1: the step is
        // lr * g / (|g| + eps) = lr * sign(g) (1 - eps/|g|).
        let start = uniform(grads.len(), -1.0, 1.0, 3);
        let mut params = start.clone();
        let mut adam = Adam::new(AdamConfig::with_lr(lr), grads.len()).unwrap();
        adam.step(&mut params, &grads).unwrap();
        for ((p, p0), g) in params.iter().zip(&start).zip(&grads) {
            let moved = p0 - p;
            prop_assert!((moved - lr * g.signum()).abs() <= 1e-3 * lr + 1e-6,
                "moved {} for g = {}, lr = {}", moved, g, lr);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn chunked_accumulation_equals_one_pass(
        config in config(),
        chunks in 0.0f64..3.0,
        chunk_choice in prop_oneof![1usize..300, Just(0), Just(1)],
        xseed in any::<u64>(),
    ) {
        let net = Mlp::new(&config).unwrap();
        // n spans up to 3 of the MLP's own chunks; the accumulation chunks are either odd
        // sizes or 1 or 2 of the MLP's chunks.
        let n = ((chunks * net.row_chunk() as f64) as usize).max(1);
        let chunk_rows = match chunk_choice {
            0 => net.row_chunk(),
            1 => 2 * net.row_chunk(),
            c => c,
        };
        let (d, o) = (net.input_width(), net.output_width());
        let x = uniform(n * d, -2.0, 2.0, xseed);
        let target = uniform(n * o, 0.0, 1.0, xseed ^ 7);

        // One pass.
        let mut cache = Cache::new();
        let y = net.forward_train(&x, n, &mut cache).unwrap().to_vec();
        let (loss, dy) = mse(&y, &target).unwrap();
        let mut grads = net.zero_grads();
        let mut gx = vec![0.0; n * d];
        net.backward(&mut cache, &dy, &mut grads, Some(&mut gx)).unwrap();

        // Chunks, normalised by the whole batch.
        let mut cache2 = Cache::new();
        let mut grads2 = net.zero_grads();
        let mut gx2 = vec![0.0; n * d];
        let loss2 = net
            .accumulate_gradients(&x, n, chunk_rows, &mut cache2, &mut grads2, Some(&mut gx2),
                |rows, out, go| {
                    mse_chunk(out, &target[rows.start * o..rows.end * o], n * o, go).unwrap()
                })
            .unwrap();
        assert_relative_eq!(loss, loss2, max_relative = 1e-10);
        // The input gradient is row-local: the same products, equal up to how the GEMM
        // treats a row at another position in its blocks (bitwise equal with the kernels seen).
        let gscale = gx.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-30);
        for (a, b) in gx.iter().zip(&gx2) {
            prop_assert!((a - b).abs() <= 1e-6 * gscale, "{} vs {}", a, b);
        }
        // Parameter gradients: the same f32 sums split at other rows, and the bias sums
        // rounded to f32 once per chunk: a few ulps of the largest partial sum.
        let scale = grads.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-30);
        for (a, b) in grads.iter().zip(&grads2) {
            prop_assert!((a - b).abs() <= 1e-5 * scale, "{} vs {} (scale {})", a, b, scale);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn rows_per_chunk_change_only_rounding(
        config in config(),
        n in 1usize..600,
        rows in 1usize..200,
        xseed in any::<u64>(),
    ) {
        let net = Mlp::new(&config).unwrap();
        let small = net.clone().with_row_chunk(rows).unwrap();
        let x = uniform(n * net.input_width(), -2.0, 2.0, xseed);
        let dy = uniform(n * net.output_width(), -1.0, 1.0, xseed ^ 3);
        let run = |m: &Mlp| {
            let mut cache = Cache::new();
            let y = m.forward_train(&x, n, &mut cache).unwrap().to_vec();
            let mut grads = m.zero_grads();
            let mut gx = vec![0.0; x.len()];
            m.backward(&mut cache, &dy, &mut grads, Some(&mut gx)).unwrap();
            (y, grads, gx, m.forward_inference(&x, n).unwrap())
        };
        let (a, b) = (run(&net), run(&small));
        // The parameter gradients are f32 sums over the n rows split at other chunk
        // boundaries: their rounding grows with n (n eps of the terms' magnitude, which under
        // cancellation exceeds the largest gradient). 1e-5 alone failed once on the NEON path
        // (n = 507, 0.013726234 against 0.013723373).
        let tol = 1e-5 + n as f32 * f32::EPSILON;
        for (u, v) in [(&a.0, &b.0), (&a.1, &b.1), (&a.2, &b.2), (&a.3, &b.3)] {
            let scale = u.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-30);
            for (p, q) in u.iter().zip(v) {
                prop_assert!((p - q).abs() <= tol * scale, "{} vs {}", p, q);
            }
        }
    }
}

#[test]
fn init_variance_is_one_over_three_fan_in() {
    // U(-a, a) has variance a^2 / 3 = 1 / (3 fan_in). 256 x 256 weights: the sample variance's
    // relative standard deviation is 3 sqrt(4/45 / 65536) = 0.35 %, so 3 % is a loose bound.
    let net = Mlp::new(&MlpConfig::spec_nerf_trunk().with_seed(11)).unwrap();
    for (l, fan_in) in [(1usize, 256usize), (4, 319)] {
        let w = net.weight(l).unwrap();
        let mean = w.iter().map(|&v| v as f64).sum::<f64>() / w.len() as f64;
        let var = w.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / w.len() as f64;
        let want = 1.0 / (3.0 * fan_in as f64);
        assert!(
            (var / want - 1.0).abs() < 0.03,
            "layer {l}: {var} vs {want}"
        );
        assert!(mean.abs() < 0.01 / (fan_in as f64).sqrt());
    }
}

#[test]
fn same_seed_gives_same_init_and_other_seed_another() {
    let a = Mlp::new(&MlpConfig::spec_field2d().with_seed(5)).unwrap();
    let b = Mlp::new(&MlpConfig::spec_field2d().with_seed(5)).unwrap();
    let c = Mlp::new(&MlpConfig::spec_field2d().with_seed(6)).unwrap();
    assert_eq!(a.params(), b.params());
    assert_ne!(a.params(), c.params());
}

#[test]
fn adam_two_steps_match_hand_worked_example() {
    // lr 0.1, defaults, p0 = 1, g = 0.5 then -0.25 (computed in f64 with the same formula):
    // t=1: m = 0.05, v = 0.00025, m_hat = 0.5, sqrt(v_hat) = 0.5 -> p = 1 - 0.1 = 0.9
    // t=2: m = 0.045 - 0.025 = 0.02, v = 0.00024975 + 0.0000625 = 0.00031225,
    //      step size = 0.1 / (1 - 0.81) = 0.526316, sqrt(v) / sqrt(1 - 0.998001) = 0.395225
    //      -> p = 0.9 - 0.526316 * 0.02 / 0.395225 = 0.873366
    let mut p = vec![1.0f32];
    let mut adam = Adam::new(AdamConfig::with_lr(0.1), 1).unwrap();
    adam.step(&mut p, &[0.5]).unwrap();
    assert_relative_eq!(p[0], 0.9, max_relative = 1e-6);
    assert_relative_eq!(adam.m[0], 0.05, max_relative = 1e-6);
    assert_relative_eq!(adam.v[0], 0.00025, max_relative = 1e-6);
    adam.step(&mut p, &[-0.25]).unwrap();
    assert_relative_eq!(p[0], 0.873_366_3, max_relative = 1e-6);
    assert_eq!(adam.t, 2);
}

#[test]
fn adam_state_restores_to_the_same_trajectory() {
    let grads = uniform(1000, -1.0, 1.0, 1);
    let mut p1 = uniform(1000, -1.0, 1.0, 2);
    let mut a1 = Adam::new(AdamConfig::default(), 1000).unwrap();
    a1.step(&mut p1, &grads).unwrap();
    let mut a2 = Adam::from_state(a1.config, a1.m.clone(), a1.v.clone(), a1.t).unwrap();
    let mut p2 = p1.clone();
    a1.step(&mut p1, &grads).unwrap();
    a2.step(&mut p2, &grads).unwrap();
    assert_eq!(p1, p2);
}

#[test]
fn adam_weight_decay_pulls_toward_zero() {
    // Zero gradient, decay 0.1: g = 0.1 p, the first step is lr * sign(p).
    let mut p = vec![2.0f32, -3.0];
    let cfg = AdamConfig {
        weight_decay: 0.1,
        ..AdamConfig::with_lr(0.01)
    };
    Adam::new(cfg, 2)
        .unwrap()
        .step(&mut p, &[0.0, 0.0])
        .unwrap();
    assert_relative_eq!(p[0], 1.99, max_relative = 1e-6);
    assert_relative_eq!(p[1], -2.99, max_relative = 1e-6);
}

#[test]
fn one_training_step_reduces_the_loss_of_the_spec_field() {
    let mut net = Mlp::new(&MlpConfig::spec_field2d().with_seed(3)).unwrap();
    let n = 300;
    let x = uniform(n * 42, -1.0, 1.0, 4);
    let target = uniform(n * 3, 0.0, 1.0, 5);
    let mut cache = Cache::new();
    let mut adam = Adam::new(AdamConfig::with_lr(1e-3), net.num_params()).unwrap();
    let mut losses = Vec::new();
    for _ in 0..5 {
        let y = net.forward_train(&x, n, &mut cache).unwrap();
        let (loss, dy) = mse(y, &target).unwrap();
        losses.push(loss);
        let mut grads = net.zero_grads();
        net.backward(&mut cache, &dy, &mut grads, None).unwrap();
        adam.step(net.params_mut(), &grads).unwrap();
    }
    // Random targets are fitted slowly, but every step must descend (seen: 0.0806 -> 0.0766).
    assert!(losses.windows(2).all(|w| w[1] < w[0]), "{losses:?}");
    assert!(losses[4] < 0.97 * losses[0], "{losses:?}");
}

#[test]
fn tensors_tile_the_parameter_buffer_with_pytorch_names() {
    let net = Mlp::new(&MlpConfig::spec_nerf_trunk()).unwrap();
    let t = net.tensors();
    assert_eq!(t.len(), 16);
    assert_eq!(t[0].name, "layers.0.weight");
    assert_eq!(t[0].shape, vec![63, 256]);
    assert_eq!(t[11].name, "layers.5.bias");
    // The skip "after the 4th layer": the 5th (layers.4) takes [x, h_3], 63 + 256 rows.
    assert_eq!(MlpConfig::spec_nerf_trunk().skips, vec![4]);
    assert_eq!(t[8].name, "layers.4.weight");
    assert_eq!(t[8].shape, vec![319, 256]);
    assert_eq!(t[10].shape, vec![256, 256]);
    let mut end = 0;
    for ti in &t {
        assert_eq!(ti.range.start, end);
        assert_eq!(ti.range.len(), ti.shape.iter().product::<usize>());
        end = ti.range.end;
    }
    assert_eq!(end, net.num_params());
    // 63*256 + 6*256*256 + 319*256 + 8*256 = 16128 + 393216 + 81664 + 2048
    assert_eq!(net.num_params(), 493_056);
    assert_eq!(net.cache_bytes_per_row(), 4 * (63 + 8 * 256));
    // FLOPs: sum of fan_in * out = 491,008 (the parameter count less the 2,048 biases);
    // forward 2 x that per row; backward as much for dW, and for dh 2 x (7 x 256 x 256)
    // without the gradient with respect to x, 2 x 491,008 with it.
    assert_eq!(net.forward_flops_per_row(), 982_016);
    assert_eq!(net.backward_flops_per_row(false), 982_016 + 917_504);
    assert_eq!(net.backward_flops_per_row(true), 2 * 982_016);
    // 65,536 rows, with the input gradient: 3 x 982,016 x 65,536 = 193.07 GFLOP (193,072,201,728).
    assert_eq!(
        65_536 * (net.forward_flops_per_row() + net.backward_flops_per_row(true)),
        193_072_201_728
    );
}

/// Forward + backward of a 20 -> 64 -> 64 -> 8 MLP with a skip over 3,000 rows, at most
/// `row_chunk` rows per chunk (the default for nets at most 64 wide, 1,024: 8 chunks of 375 rows, one gradient group
/// each; 40: 96 chunks of 31-32 rows in 32 groups of 3), inside a rayon pool of `threads`
/// threads.
fn step_with_threads(threads: usize, row_chunk: Option<usize>) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let net = Mlp::new(
            &MlpConfig::new(vec![20, 64, 64, 8])
                .with_skips(vec![2])
                .with_output(Activation::Sigmoid)
                .with_seed(9),
        )
        .unwrap();
        let net = match row_chunk {
            Some(rows) => net.with_row_chunk(rows).unwrap(),
            None => net,
        };
        let n = 3000;
        let x = uniform(n * 20, -1.0, 1.0, 1);
        let dy = uniform(n * 8, -1.0, 1.0, 2);
        let mut cache = Cache::new();
        let y = net.forward_train(&x, n, &mut cache).unwrap().to_vec();
        let mut grads = net.zero_grads();
        let mut gx = vec![0.0; n * 20];
        net.backward(&mut cache, &dy, &mut grads, Some(&mut gx))
            .unwrap();
        (y, grads, gx)
    })
}

#[test]
fn results_are_reproducible_and_independent_of_the_thread_count() {
    // Rows are cut into chunks by n alone, each chunk's products run on one thread, and the
    // per-group gradients and bias sums are added in group order: the results are
    // bit-identical for any thread count, with one chunk per group or several.
    for row_chunk in [None, Some(40)] {
        check_thread_independence(row_chunk);
    }
    // Cutting the rows otherwise changes only the rounding.
    let (a, b) = (step_with_threads(2, None), step_with_threads(2, Some(40)));
    assert_eq!(
        a.0, b.0,
        "the forward is row by row: chunking changes no output bit"
    );
    for (x, y) in a.1.iter().chain(&a.2).zip(b.1.iter().chain(&b.2)) {
        assert!((x - y).abs() <= 1e-4 * (1.0 + y.abs()), "{x} vs {y}");
    }
}

fn check_thread_independence(row_chunk: Option<usize>) {
    let a = step_with_threads(2, row_chunk);
    assert_eq!(
        a,
        step_with_threads(2, row_chunk),
        "same thread count: bitwise equal"
    );
    for threads in [1, 3] {
        let b = step_with_threads(threads, row_chunk);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.0), bits(&b.0), "output, 2 vs {threads} threads");
        assert_eq!(
            bits(&a.1),
            bits(&b.1),
            "parameter gradients, 2 vs {threads} threads"
        );
        assert_eq!(
            bits(&a.2),
            bits(&b.2),
            "input gradient, 2 vs {threads} threads"
        );
    }
}

/// A skip layer's weight rows are ordered `[x rows, h rows]`, as its input `[x, h]`.
#[test]
fn skip_layer_weight_rows_act_on_x_first_then_h() {
    // 2 -> 1 -> 1, identity, skip at layer 1: layer 1's weight is [2 + 1, 1] = [w_x0, w_x1, w_h].
    let mut net = Mlp::new(
        &MlpConfig::new(vec![2, 1, 1])
            .with_hidden(Activation::Identity)
            .with_skips(vec![1]),
    )
    .unwrap();
    // Layer 0: W = [[1], [2]], b = [0]; layer 1: W = [[10], [20], [100]], b = [0.5].
    net.params_mut()
        .copy_from_slice(&[1.0, 2.0, 0.0, 10.0, 20.0, 100.0, 0.5]);
    assert_eq!(net.weight(1).unwrap(), &[10.0, 20.0, 100.0]);
    // x = [3, 4]: h = 1 * 3 + 2 * 4 = 11; y = 10 * 3 + 20 * 4 + 100 * 11 + 0.5 = 1210.5.
    let y = net.forward_inference(&[3.0, 4.0], 1).unwrap();
    assert_eq!(y, vec![1210.5]);
    // Backward from dy = 1: dW_1 = [x, h] = [3, 4, 11]; dx = W_x + W_h * W_0 = [10 + 100, 20 + 200].
    let (_, mut cache) = net.forward(&[3.0, 4.0], 1).unwrap();
    let mut grads = net.zero_grads();
    let mut gx = [0.0f32; 2];
    net.backward(&mut cache, &[1.0], &mut grads, Some(&mut gx))
        .unwrap();
    assert_eq!(&grads[3..6], &[3.0, 4.0, 11.0]);
    assert_eq!(gx, [110.0, 220.0]);
}
