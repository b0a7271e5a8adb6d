//! The stable regions of the NeRF documented in `docs/stability.md` (part 3 and the colour
//! sigmoid of part 4): the density activations' values and domains, the dead start of a ReLU
//! density head (every density 0, every gradient exactly 0, so no step can leave it), and the
//! smooth activations that cannot start dead.
//!
//! The study (`cargo run --release -p benches --bin stability -- --part density`): the spec
//! model's ReLU density is 0 at every probe sample for 6 of 20 seeds at PyTorch's default
//! initialisation on the built-in scene.

use mlp::Activation;
use nerf::{DensityActivation, NerfConfig, RadianceField, Trainer};
use volume::{composite, composite_backward, CompositeGrads, CompositeInput};

#[test]
fn shifted_softplus_is_softplus_of_x_minus_1_and_serialises_by_name() {
    let a = DensityActivation::ShiftedSoftplus;
    // softplus(0) = ln 2 = 0.693147; softplus(-1) = ln(1 + 1/e) = 0.313262.
    assert!((a.apply(1.0) - std::f32::consts::LN_2).abs() < 1e-7);
    assert!((a.apply(0.0) - 0.313_262).abs() < 1e-6);
    assert!((a.derivative(1.0) - 0.5).abs() < 1e-7);
    // Extremes: exactly x - 1 far above, e^(x - 1) far below, never NaN or negative.
    assert_eq!(a.apply(100.0), 99.0);
    assert_eq!(a.apply(1e30), 1e30);
    assert!(a.apply(-100.0) >= 0.0 && a.apply(-100.0) < 1e-43);
    assert_eq!(a.apply(f32::NEG_INFINITY), 0.0);
    for x in [-1e30f32, -100.0, -1.0, 0.0, 1.0, 100.0, 1e30] {
        let d = a.derivative(x);
        assert!((0.0..=1.0).contains(&d), "x = {x}: {d}");
    }
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        "\"shifted_softplus\"",
        "the config.json name"
    );
    let back: DensityActivation = serde_json::from_str("\"shifted_softplus\"").unwrap();
    assert_eq!(back, a);
    assert_eq!(
        serde_json::to_string(&DensityActivation::Softplus).unwrap(),
        "\"softplus\""
    );
}

/// The built-in scene, small: 8 training views of 32x32.
fn scene() -> scene::Split {
    let options = scene::ProceduralOptions {
        width: 32,
        height: 32,
        train_views: 8,
        val_views: 0,
        test_views: 0,
        supersample: 1,
        ..Default::default()
    };
    scene::procedural_scene(&options).unwrap().dataset.train
}

/// The study's small spec model: 8 x 64 with the skip after the 4th layer, PE 10 / 4.
fn config(density: DensityActivation, seed: u64) -> NerfConfig {
    NerfConfig::small_spec_on_builtin(density, seed, 16, 64)
}

/// Densities at 16 midpoints of every 4th pixel ray of view 0, and the gradient of the
/// rendered colours' squared error against the image with respect to every parameter.
fn probe(field: &RadianceField, cfg: &NerfConfig, split: &scene::Split) -> (Vec<f32>, Vec<f32>) {
    let rays = split.image_rays(0).unwrap();
    let pick = |v: &[f32]| -> Vec<f32> { v.chunks(3).step_by(5).flatten().copied().collect() };
    let (o, d, target) = (
        pick(&rays.origins),
        pick(&rays.directions),
        pick(split.image(0)),
    );
    let n = d.len() / 3;
    let s = cfg.render.samples;
    let bins = sampling::midpoints(
        n,
        sampling::Bounds::global(cfg.render.near, cfg.render.far),
        s,
    )
    .unwrap();
    let pts = sampling::points(&o, &d, &bins.t, s).unwrap();
    let mut ws = nerf::Workspace::default();
    field.forward_train(&pts, &d, s, &mut ws).unwrap();
    let input = CompositeInput::new(s, ws.sigma(), ws.rgb(), &bins.deltas)
        .with_background(cfg.render.background.rgb());
    let out = composite(&input).unwrap();
    let g: Vec<f32> = out.rgb.iter().zip(&target).map(|(p, y)| p - y).collect();
    let gi = composite_backward(&input, &CompositeGrads::rgb(&g)).unwrap();
    let mut grads = field.zero_grads();
    field
        .backward(&gi.sigmas, &gi.rgbs, &mut ws, &mut grads)
        .unwrap();
    let sigma = ws.sigma().to_vec();
    (sigma, grads.parts().concat())
}

#[test]
fn a_dead_relu_density_head_has_exactly_zero_gradient_and_training_cannot_revive_it() {
    let split = scene();
    // Some seed of the first 20 starts dead (the study: 6 of 20 for the spec width).
    let dead = (0..20)
        .find(|&seed| {
            let c = config(DensityActivation::Relu, seed);
            let f = RadianceField::new(&c.model).unwrap();
            probe(&f, &c, &split).0.iter().all(|&s| s == 0.0)
        })
        .expect("a dead ReLU start among 20 seeds");
    let c = config(DensityActivation::Relu, dead);
    let field = RadianceField::new(&c.model).unwrap();
    let (_, grads) = probe(&field, &c, &split);
    // Every weight is 0, so neither the densities (ReLU' = 0) nor the colours (dL/dc = w g)
    // pass a gradient: the whole gradient is exactly 0.
    assert!(grads.iter().all(|&g| g == 0.0), "seed {dead}");
    // Adam on zero gradients moves nothing: the parameters stay bit for bit.
    let before: Vec<Vec<f32>> = field
        .networks()
        .iter()
        .map(|(_, n)| n.params().to_vec())
        .collect();
    let mut t = Trainer::new(c.clone(), &split).unwrap();
    for _ in 0..5 {
        t.step().unwrap();
    }
    let after: Vec<Vec<f32>> = t
        .field()
        .networks()
        .iter()
        .map(|(_, n)| n.params().to_vec())
        .collect();
    assert_eq!(before, after, "a dead start stays dead");
    // The smooth activations at the same initial weights: densities > 0 everywhere and a
    // gradient that reaches the density head.
    for act in [
        DensityActivation::Softplus,
        DensityActivation::ShiftedSoftplus,
    ] {
        let c = config(act, dead);
        let f = RadianceField::new(&c.model).unwrap();
        let (sigma, grads) = probe(&f, &c, &split);
        assert!(sigma.iter().all(|&s| s > 0.0), "{act:?}");
        assert!(grads.iter().any(|&g| g != 0.0), "{act:?}");
    }
}

#[test]
fn colour_sigmoid_is_finite_everywhere_and_its_gradient_vanishes_only_when_saturated() {
    // The colour branch's sigmoid (mlp's Activation::Sigmoid) and the derivative the backward
    // computes from its output, y (1 - y): finite for every finite pre-activation, in [0, 1]
    // and [0, 1/4]; accurate to 1e-3 relative for z in [-80, 8]; for z > 16.6 y rounds to 1
    // and y (1 - y) is exactly 0 (true value < 6e-8): a saturated colour learns nothing, which
    // is harmless only because its error is already below 1/255 there.
    let s = Activation::Sigmoid;
    for i in -400..=400 {
        let z = i as f32 * 0.25;
        let y = s.apply(z);
        let d = s.derivative_from_output(y);
        assert!(
            (0.0..=1.0).contains(&y) && (0.0..=0.25).contains(&d),
            "z = {z}"
        );
        let y64 = 1.0 / (1.0 + (-(z as f64)).exp());
        let d64 = y64 * (1.0 - y64);
        if (-80.0..=8.0).contains(&z) {
            assert!(
                ((d as f64) - d64).abs() <= 1e-3 * d64,
                "z = {z}: {d} vs {d64}"
            );
        }
        if z >= 17.0 {
            assert_eq!(d, 0.0, "z = {z}");
        }
    }
    for z in [f32::MAX, -f32::MAX, 1e30, -1e30] {
        let y = s.apply(z);
        assert!(y.is_finite() && s.derivative_from_output(y).is_finite());
    }
}
