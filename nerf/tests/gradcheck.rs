//! The shared finite-difference harness over the whole radiance field and compositing: the
//! gradient of the rendered colours with respect to every network parameter, at ordinary
//! inputs and at extreme ones (far points, saturated densities, softplus density).

use gradcheck::{assert_gradients, Config, Differentiable};
use nerf::{DensityActivation, ModelConfig, RadianceField, Workspace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{composite, composite_backward, CompositeGrads, CompositeInput};

/// Rendered colours `[rays, 3]` of a small field as a function of all its parameters
/// `x = [trunk, head, colour]`.
struct FieldRender {
    name: String,
    field: RadianceField,
    points: Vec<f32>,
    dirs: Vec<f32>,
    deltas: Vec<f32>,
    samples: usize,
    background: [f32; 3],
}

impl FieldRender {
    fn with_params(&self, x: &[f32]) -> RadianceField {
        let mut f = self.field.clone();
        let mut off = 0;
        for p in f.params_mut() {
            let n = p.len();
            p.copy_from_slice(&x[off..off + n]);
            off += n;
        }
        f
    }

    fn input<'a>(&'a self, ws: &'a Workspace) -> CompositeInput<'a> {
        CompositeInput::new(self.samples, ws.sigma(), ws.rgb(), &self.deltas)
            .with_background(self.background)
    }
}

impl Differentiable for FieldRender {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn point(&self) -> Vec<f32> {
        self.field
            .networks()
            .iter()
            .flat_map(|(_, n)| n.params().to_vec())
            .collect()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        let f = self.with_params(x);
        let mut ws = Workspace::default();
        f.forward_train(&self.points, &self.dirs, self.samples, &mut ws)
            .unwrap();
        composite(&self.input(&ws)).unwrap().rgb
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let f = self.with_params(x);
        let mut ws = Workspace::default();
        f.forward_train(&self.points, &self.dirs, self.samples, &mut ws)
            .unwrap();
        let gi = composite_backward(&self.input(&ws), &CompositeGrads::rgb(g)).unwrap();
        let mut grads = f.zero_grads();
        f.backward(&gi.sigmas, &gi.rgbs, &mut ws, &mut grads)
            .unwrap();
        [grads.trunk, grads.head, grads.colour].concat()
    }
}

fn tiny(density: DensityActivation, dir_freqs: Option<usize>) -> ModelConfig {
    ModelConfig {
        pos_freqs: 2,
        dir_freqs,
        width: 8,
        depth: 3,
        skip: Some(2),
        feature: 5,
        colour_width: 6,
        density,
        seed: 3,
    }
}

fn case(name: &str, config: ModelConfig, spread: f32, density_bias: f32) -> FieldRender {
    let mut field = RadianceField::new(&config).unwrap();
    // Shift the density head's bias so that densities are positive (ReLU active) or huge.
    {
        let head_bias = field
            .tensors()
            .into_iter()
            .find(|(i, t)| *i == 1 && t.name.ends_with("bias"))
            .unwrap()
            .1
            .range;
        let [_, head, _] = field.params_mut();
        head[head_bias.start] += density_bias;
    }
    let (rays, samples) = (3, 4);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let points: Vec<f32> = (0..rays * samples * 3)
        .map(|_| rng.gen_range(-spread..spread))
        .collect();
    let mut dirs = Vec::new();
    for _ in 0..rays {
        let d: [f32; 3] = [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 1.0];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        dirs.extend(d.iter().map(|v| v / n));
    }
    FieldRender {
        name: name.to_string(),
        field,
        points,
        dirs,
        deltas: vec![0.25; rays * samples],
        samples,
        background: [0.2, 0.5, 0.9],
    }
}

#[test]
fn gradients_of_rendered_colour_match_finite_differences_at_ordinary_inputs() {
    for (name, cfg) in [
        (
            "relu density, view-dependent",
            tiny(DensityActivation::Relu, Some(1)),
        ),
        (
            "softplus density, view-dependent",
            tiny(DensityActivation::Softplus, Some(1)),
        ),
        (
            "relu density, no view dependence",
            tiny(DensityActivation::Relu, None),
        ),
        (
            "shifted softplus density, view-dependent",
            tiny(DensityActivation::ShiftedSoftplus, Some(1)),
        ),
    ] {
        let c = case(name, cfg, 1.0, 1.0);
        assert_gradients(&c, &Config::default().with_step(2e-3), 0.1);
    }
}

#[test]
fn gradients_match_at_extreme_inputs() {
    // Far points (|x| up to 100: PE at high phase), saturated density (transmittance ~ 0
    // after the first sample), and a strongly negative bias (most ReLU densities dead).
    // Far points feed raw coordinates of ~100 into the first layer, so a parameter step moves
    // pre-activations 100 times as far: the step is smaller there.
    for (name, spread, bias, step) in [
        ("far points", 100.0, 1.0, 1e-4),
        ("saturated density", 1.0, 60.0, 1e-3),
        ("mostly dead density", 1.0, -3.0, 1e-3),
    ] {
        let c = case(
            name,
            tiny(DensityActivation::Softplus, Some(1)),
            spread,
            bias,
        );
        assert_gradients(&c, &Config::default().with_step(step), 0.2);
    }
}

#[test]
fn shifted_softplus_gradients_match_at_extreme_pre_activations() {
    // Shifted softplus, sigma = ln(1 + e^(x - 1)), far from its bend: a head bias of +60
    // (sigma ~ 59, linear regime, transmittance ~ 0 after the first sample), of -30
    // (sigma ~ e^-31 ~ 3e-14: the density path is almost closed, the gradient flows through
    // the colour and a tiny but exact dL/dsigma), and far points (|x| up to 100).
    for (name, spread, bias, step) in [
        (
            "shifted softplus, large positive pre-activation",
            1.0,
            60.0,
            1e-3,
        ),
        (
            "shifted softplus, large negative pre-activation",
            1.0,
            -30.0,
            1e-3,
        ),
        ("shifted softplus, far points", 100.0, 1.0, 1e-4),
    ] {
        let c = case(
            name,
            tiny(DensityActivation::ShiftedSoftplus, Some(1)),
            spread,
            bias,
        );
        assert_gradients(&c, &Config::default().with_step(step), 0.2);
    }
}

#[test]
fn shifted_softplus_derivative_matches_finite_differences_of_apply() {
    // The activation alone, in f64 central differences of its f32 values, over ordinary and
    // extreme pre-activations (softplus(x - 1) is exactly x - 1 above 16, e^(x - 1) far below).
    let act = DensityActivation::ShiftedSoftplus;
    for x in [
        -80.0f32, -30.0, -5.0, -1.0, 0.0, 0.5, 1.0, 2.0, 5.0, 15.9, 16.1, 40.0, 1e4,
    ] {
        let h = 1e-2f32 * x.abs().max(1.0);
        let fd = (act.apply(x + h) as f64 - act.apply(x - h) as f64) / (2.0 * h as f64);
        let d = act.derivative(x) as f64;
        let x1 = x as f64 - 1.0;
        let exact = 1.0 / (1.0 + (-x1).exp());
        assert!(
            (d - exact).abs() <= 1e-6 * exact.max(1e-30) + 1e-37,
            "x = {x}: {d} vs {exact}"
        );
        assert!(
            (fd - d).abs() <= 2e-3 * d.max(1e-3),
            "x = {x}: FD {fd} vs {d}"
        );
        assert!(act.apply(x).is_finite() && act.apply(x) >= 0.0);
    }
}
