//! Finite-difference checks (shared harness, crate `gradcheck`) of every differentiable piece
//! of `mlp`, at ordinary and at extreme inputs.

mod common;

use common::uniform;
use gradcheck::{assert_gradients, check, Config, Differentiable};
use mlp::{mse, Activation, Cache, Linear, Mlp, MlpConfig};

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
        self.act.forward(x).unwrap()
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let y = self.act.forward(x).unwrap();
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
        // These seeds put no ReLU pre-activation within a step of its kink: nothing skipped.
        assert_gradients(&piece, &Config::default().with_step(1e-3), 0.0);
    }
}

#[test]
fn mlp_gradients_with_large_weights_and_inputs() {
    // Weights 4x PyTorch's bound and inputs up to 5: pre-activations of tens, sigmoid outputs
    // saturated.
    for config in small_configs() {
        let piece = MlpPiece::new(config, 3, 5.0, 4.0);
        // The default tolerances hold here too (worst ratio 0.3 of the tolerance), and no
        // coordinate lies at a ReLU kink.
        assert_gradients(&piece, &Config::default().with_step(1e-3), 0.0);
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

/// A fault planted in an MLP's analytic backward (a control: the harness must catch it).
#[derive(Clone, Copy, Debug)]
enum Fault {
    /// One weight-gradient component (index into the parameters) multiplied by `factor`.
    ScaleWeightGrad { index: usize, factor: f32 },
    /// The skip layer `layer`'s contribution to the gradient with respect to x left out.
    DropSkipGradInput { layer: usize },
}

/// An [`MlpPiece`] over ONE row whose vjp carries a [`Fault`].
struct Planted {
    inner: MlpPiece,
    fault: Fault,
}

impl Differentiable for Planted {
    fn name(&self) -> String {
        format!("{} with {:?}", self.inner.name(), self.fault)
    }
    fn point(&self) -> Vec<f32> {
        self.inner.point()
    }
    fn forward(&self, p: &[f32]) -> Vec<f32> {
        self.inner.forward(p)
    }
    fn vjp(&self, p: &[f32], g: &[f32]) -> Vec<f32> {
        let mut v = self.inner.vjp(p, g);
        let d = self.inner.net.input_width();
        let n_x = self.inner.n * d;
        match self.fault {
            Fault::ScaleWeightGrad { index, factor } => v[n_x + index] *= factor,
            Fault::DropSkipGradInput { layer } => {
                // With one row the skip layer's bias gradient IS dL/dz of that layer, so its
                // contribution to dL/dx is W_x db (W_x: the first d rows of its weight).
                assert_eq!(self.inner.n, 1);
                let (net, _) = self.inner.with_params(p);
                let t = net.tensors();
                let (w, b) = (&t[2 * layer], &t[2 * layer + 1]);
                let out = w.shape[1];
                let wx = &net.params()[w.range.start..w.range.start + d * out];
                let db: Vec<f32> = v[n_x + b.range.start..n_x + b.range.end].to_vec();
                for k in 0..d {
                    let c: f32 = (0..out).map(|j| wx[k * out + j] * db[j]).sum();
                    v[k] -= c;
                }
            }
        }
        v
    }
}

/// The analytic vjp of `piece` at its point with the harness's cotangent.
fn analytic_vjp(piece: &MlpPiece, cfg: &Config) -> Vec<f32> {
    let p = piece.point();
    let m = piece.forward(&p).len();
    piece.vjp(&p, &gradcheck::cotangent(m, cfg.seed))
}

#[test]
fn planted_errors_in_the_mlp_backward_are_caught() {
    let cfg = Config::default().with_step(1e-3);
    let config = small_configs().remove(0); // [3, 5, 4, 2], skip at layer 2, ReLU, sigmoid
    let piece = || MlpPiece::new(config.clone(), 1, 3.0, 2.0);
    let d = config.widths[0];
    // The largest weight-gradient component: a 2 % error on it exceeds atol + rtol |a| as soon
    // as |a| > 1e-3 / (0.02 - 0.0102) ~ 0.1.
    let v = analytic_vjp(&piece(), &cfg);
    let net = &piece().net;
    let weights: Vec<usize> = net
        .tensors()
        .iter()
        .filter(|t| t.name.ends_with("weight"))
        .flat_map(|t| t.range.clone())
        .collect();
    let index = *weights
        .iter()
        .max_by(|&&i, &&j| v[d + i].abs().total_cmp(&v[d + j].abs()))
        .unwrap();
    assert!(
        v[d + index].abs() > 0.2,
        "gradient {} too small",
        v[d + index]
    );
    // Control of the control: a fault that changes nothing passes.
    let unchanged = Planted {
        inner: piece(),
        fault: Fault::ScaleWeightGrad { index, factor: 1.0 },
    };
    check(&unchanged, &cfg).unwrap();
    // Dropping the skip's part changes only the x components, and by a clear amount.
    let dropped = Planted {
        inner: piece(),
        fault: Fault::DropSkipGradInput { layer: 2 },
    };
    let p = dropped.point();
    let g = gradcheck::cotangent(dropped.forward(&p).len(), cfg.seed);
    let vd = dropped.vjp(&p, &g);
    assert_eq!(&vd[d..], &v[d..], "parameter gradients untouched");
    let change: f32 = (0..d).map(|k| (vd[k] - v[k]).abs()).sum();
    assert!(
        change > 0.05,
        "the skip's contribution to dL/dx is {change}"
    );
    for fault in [
        Fault::ScaleWeightGrad {
            index,
            factor: 1.02,
        },
        Fault::DropSkipGradInput { layer: 2 },
    ] {
        let planted = Planted {
            inner: piece(),
            fault,
        };
        let r = check(&planted, &cfg);
        assert!(
            matches!(r, Err(gradcheck::Failure::Mismatch { .. })),
            "{fault:?} not caught: {r:?}"
        );
    }
}
