//! Finite-difference checks (shared harness, crate `gradcheck`) of every differentiable piece
//! of `mlp`, at ordinary and at extreme inputs.

use gradcheck::{assert_gradients, Config, Differentiable};
use mlp::{mse, Activation, Cache, Linear, Mlp, MlpConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn uniform(n: usize, lo: f32, hi: f32, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

/// A linear layer, checked with respect to `[x, W, b]`.
struct LinearPiece {
    layer: Linear,
    n: usize,
    point: Vec<f32>,
}

impl LinearPiece {
    fn new(inputs: usize, outputs: usize, n: usize, scale: f32, seed: u64) -> Self {
        let layer = Linear::new(inputs, outputs).unwrap();
        let len = n * inputs + layer.num_params();
        LinearPiece {
            layer,
            n,
            point: uniform(len, -scale, scale, seed),
        }
    }
}

impl Differentiable for LinearPiece {
    fn name(&self) -> String {
        format!(
            "linear {}->{} x{}",
            self.layer.inputs, self.layer.outputs, self.n
        )
    }
    fn point(&self) -> Vec<f32> {
        self.point.clone()
    }
    fn forward(&self, p: &[f32]) -> Vec<f32> {
        let (x, params) = p.split_at(self.n * self.layer.inputs);
        self.layer.forward(params, x, self.n).unwrap().0
    }
    fn vjp(&self, p: &[f32], g: &[f32]) -> Vec<f32> {
        let (x, params) = p.split_at(self.n * self.layer.inputs);
        let (_, cache) = self.layer.forward(params, x, self.n).unwrap();
        let mut gx = vec![0.0; x.len()];
        // Non-zero starting gradients: backward must ADD to them.
        let mut grads = vec![1.0; params.len()];
        self.layer
            .backward(params, &cache, g, &mut grads, Some(&mut gx))
            .unwrap();
        gx.extend(grads.iter().map(|v| v - 1.0));
        gx
    }
}

#[test]
fn linear_gradients_wrt_input_weight_and_bias() {
    assert_gradients(&LinearPiece::new(3, 4, 5, 1.0, 1), &Config::default(), 0.0);
    assert_gradients(&LinearPiece::new(7, 2, 3, 1.0, 2), &Config::default(), 0.0);
}

#[test]
fn linear_gradients_at_large_inputs_and_weights() {
    // Values up to 50: outputs up to ~10^4, still exact enough in f32 for the harness.
    assert_gradients(&LinearPiece::new(3, 4, 5, 50.0, 3), &Config::default(), 0.0);
}

/// An activation, checked elementwise.
struct ActPiece {
    act: Activation,
    x: Vec<f32>,
}

impl Differentiable for ActPiece {
    fn name(&self) -> String {
        format!("{:?} at {:?}", self.act, self.x)
    }
    fn point(&self) -> Vec<f32> {
        self.x.clone()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.act.forward(x)
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let y = self.act.forward(x);
        self.act.backward(&y, g).unwrap()
    }
}

const ORDINARY: [f32; 8] = [-2.5, -1.0, -0.3, -0.05, 0.07, 0.4, 1.3, 3.0];
const EXTREME: [f32; 8] = [-80.0, -30.0, -15.0, -8.0, 8.0, 15.0, 30.0, 80.0];

#[test]
fn relu_gradient_away_from_zero() {
    let r = assert_gradients(
        &ActPiece {
            act: Activation::Relu,
            x: ORDINARY.to_vec(),
        },
        &Config::default().with_step(1e-3),
        0.0,
    );
    assert_eq!(r.checked, 8);
    assert_gradients(
        &ActPiece {
            act: Activation::Relu,
            x: EXTREME.to_vec(),
        },
        &Config::default(),
        0.0,
    );
}

#[test]
fn relu_kink_is_the_only_skip() {
    let r = assert_gradients(
        &ActPiece {
            act: Activation::Relu,
            x: vec![0.0, 1.0, -1.0],
        },
        &Config::default(),
        0.34,
    );
    assert_eq!((r.checked, r.skipped_kinks), (2, 1));
}

#[test]
fn identity_sigmoid_softplus_gradients_at_ordinary_and_extreme_inputs() {
    for act in [
        Activation::Identity,
        Activation::Sigmoid,
        Activation::softplus(),
        Activation::Softplus { beta: 3.0 },
        Activation::Softplus { beta: 0.25 },
    ] {
        for x in [ORDINARY, EXTREME] {
            let r = assert_gradients(&ActPiece { act, x: x.to_vec() }, &Config::default(), 0.0);
            assert_eq!(r.checked, 8, "{act:?}");
        }
    }
}

/// A whole MLP, checked with respect to `[x, all parameters]`.
struct MlpPiece {
    net: Mlp,
    n: usize,
    point: Vec<f32>,
}

impl MlpPiece {
    fn new(config: MlpConfig, n: usize, x_scale: f32, p_scale: f32) -> Self {
        let mut net = Mlp::new(&config).unwrap();
        for v in net.params_mut() {
            *v *= p_scale;
        }
        let mut point = uniform(n * net.input_width(), -x_scale, x_scale, config.seed + 99);
        point.extend_from_slice(net.params());
        MlpPiece { net, n, point }
    }
    fn with_params(&self, p: &[f32]) -> (Mlp, Vec<f32>) {
        let (x, params) = p.split_at(self.n * self.net.input_width());
        let mut net = self.net.clone();
        net.params_mut().copy_from_slice(params);
        (net, x.to_vec())
    }
}

impl Differentiable for MlpPiece {
    fn name(&self) -> String {
        let c = self.net.config();
        format!(
            "mlp {:?} skips {:?} {:?}/{:?}",
            c.widths, c.skips, c.hidden, c.output
        )
    }
    fn point(&self) -> Vec<f32> {
        self.point.clone()
    }
    fn forward(&self, p: &[f32]) -> Vec<f32> {
        let (net, x) = self.with_params(p);
        net.forward(&x, self.n).unwrap().0
    }
    fn vjp(&self, p: &[f32], g: &[f32]) -> Vec<f32> {
        let (net, x) = self.with_params(p);
        let mut cache = Cache::new();
        net.forward_train(&x, self.n, &mut cache).unwrap();
        let mut gx = vec![f32::NAN; x.len()]; // overwritten, never read
        let mut grads = net.zero_grads();
        net.backward(&mut cache, g, &mut grads, Some(&mut gx))
            .unwrap();
        gx.extend_from_slice(&grads);
        gx
    }
}

fn small_configs() -> Vec<MlpConfig> {
    vec![
        MlpConfig::new(vec![3, 5, 4, 2])
            .with_skips(vec![2])
            .with_output(Activation::Sigmoid)
            .with_seed(1),
        MlpConfig::new(vec![2, 6, 6, 6, 3])
            .with_skips(vec![1, 3])
            .with_output(Activation::softplus())
            .with_seed(2),
        MlpConfig::new(vec![4, 5, 3])
            .with_hidden(Activation::softplus())
            .with_skips(vec![1])
            .with_output(Activation::Identity)
            .with_seed(3),
        MlpConfig::new(vec![3, 4, 4, 1])
            .with_hidden(Activation::Sigmoid)
            .with_output(Activation::Relu)
            .with_seed(4),
    ]
}

#[test]
fn mlp_with_skips_gradients_wrt_input_and_all_parameters() {
    for config in small_configs() {
        let piece = MlpPiece::new(config, 4, 1.0, 1.0);
        // ReLU kinks may fall within a step for a few coordinates.
        assert_gradients(&piece, &Config::default().with_step(1e-3), 0.05);
    }
}

#[test]
fn mlp_gradients_with_large_weights_and_inputs() {
    // Weights 4x PyTorch's bound and inputs up to 5: pre-activations of tens, sigmoid outputs
    // saturated.
    for config in small_configs() {
        let piece = MlpPiece::new(config, 3, 5.0, 4.0);
        assert_gradients(
            &piece,
            &Config::default().with_step(1e-3).with_tolerance(5e-3, 2e-2),
            0.1,
        );
    }
}

#[test]
fn mlp_gradients_with_a_saturated_sigmoid_output() {
    let config = MlpConfig::new(vec![2, 4, 2])
        .with_hidden(Activation::softplus())
        .with_output(Activation::Sigmoid)
        .with_seed(5);
    let mut piece = MlpPiece::new(config, 2, 1.0, 1.0);
    // Output bias +-30: the sigmoid sits at 1 - 1e-13 and 1e-13; its gradient vanishes.
    let n_x = 2 * 2;
    let p = piece.net.num_params();
    let b_start = n_x + p - 2;
    piece.point[b_start] = 30.0;
    piece.point[b_start + 1] = -30.0;
    let r = assert_gradients(&piece, &Config::default(), 0.0);
    assert!(r.checked > 0);
}

/// MSE with respect to the prediction.
struct MsePiece {
    target: Vec<f32>,
    pred: Vec<f32>,
}

impl Differentiable for MsePiece {
    fn name(&self) -> String {
        "mse".into()
    }
    fn point(&self) -> Vec<f32> {
        self.pred.clone()
    }
    fn forward(&self, p: &[f32]) -> Vec<f32> {
        vec![mse(p, &self.target).unwrap().0 as f32]
    }
    fn vjp(&self, p: &[f32], g: &[f32]) -> Vec<f32> {
        mse(p, &self.target)
            .unwrap()
            .1
            .iter()
            .map(|v| v * g[0])
            .collect()
    }
}

#[test]
fn mse_gradient_at_ordinary_and_large_errors() {
    let target = uniform(12, 0.0, 1.0, 8);
    assert_gradients(
        &MsePiece {
            target: target.clone(),
            pred: uniform(12, 0.0, 1.0, 9),
        },
        &Config::default(),
        0.0,
    );
    assert_gradients(
        &MsePiece {
            target,
            pred: uniform(12, -100.0, 100.0, 10),
        },
        &Config::default(),
        0.0,
    );
}
