//! The stable learning-rate region of the 2D field documented in `docs/stability.md`
//! (part 2): with the spec's layout (PE L = 10, ReLU MLP of 4 layers, sigmoid, Adam) training
//! gains steadily for lr up to the default 1e-2, and a few times above it the fit stalls or
//! the output sigmoid saturates within the first steps and never recovers (the study: the
//! spec model on a 128x128 crop of kodim05 at 300 steps,
//! `cargo run --release -p benches --bin stability -- --part lr`). Here a small synthetic
//! image and a narrower model (width 64), so the test runs in about a second.

use field2d::{FieldConfig, Trainer};

/// A 32x32 image with smooth gradients, a disc and stripes (detail at several scales).
fn image() -> field2d::image::RgbImage {
    field2d::image::RgbImage::from_fn(32, 32, |u, v| {
        let (x, y) = (u as f32 / 31.0, v as f32 / 31.0);
        let disc = ((x - 0.6).powi(2) + (y - 0.4).powi(2) < 0.06) as u8 as f32;
        let stripes = ((u / 3) % 2) as f32;
        let r = 40.0 + 150.0 * x + 60.0 * disc;
        let g = 30.0 + 120.0 * y + 80.0 * stripes * (1.0 - disc);
        let b = 200.0 - 120.0 * x * y;
        field2d::image::Rgb([r as u8, g as u8, b as u8])
    })
}

/// PSNR before and after `steps` steps at learning rate `lr`, and the fraction of output
/// values within 1e-3 of 0 or 1 (a saturated sigmoid) at the end.
fn fit(lr: f32, steps: usize) -> (f64, f64, f64) {
    let config = FieldConfig::spec()
        .with_width(64)
        .with_batch(512)
        .with_lr(lr)
        .with_seed(1);
    let mut t = Trainer::new(&image(), config).unwrap();
    let before = t.psnr_full();
    for _ in 0..steps {
        t.step().unwrap();
    }
    let out = t.reconstruct();
    let saturated = out
        .iter()
        .filter(|&&c| !(1e-3..=1.0 - 1e-3).contains(&c))
        .count() as f64
        / out.len() as f64;
    (before, t.psnr_full(), saturated)
}

#[test]
fn learning_rates_up_to_the_default_train_steadily() {
    // Each gains at least 3 dB in 100 steps; none saturates.
    for lr in [1e-3, 3e-3, 1e-2] {
        let (before, after, saturated) = fit(lr, 100);
        assert!(
            after > before + 3.0,
            "lr {lr}: {before:.2} -> {after:.2} dB"
        );
        assert!(
            saturated < 0.05,
            "lr {lr}: {saturated:.3} of the outputs saturated"
        );
    }
}

#[test]
fn learning_rates_past_the_cliff_stall_or_saturate_the_output() {
    // The cliff moves with the model: at width 64 (here) lr 0.1 already stalls near the
    // constant-colour level (measured +1.1 dB in 100 steps, against +21.7 dB at 1e-2), and from
    // 0.3 on the first Adam steps (each parameter moves by about lr) push the output
    // pre-activations far past the sigmoid's range: every output is within 1e-3 of 0 or 1,
    // y (1 - y) ~ 0, and the fit ends below where it started (measured 13.6 -> 6.1 dB). The
    // loss stays finite, so the trainer's non-finite guard (Error::Diverged) does not fire:
    // saturation is what the training loop's collapse detection has to report. (The spec
    // width 256 falls off already at 3e-2: docs/stability.md.)
    let (before, after, _) = fit(0.1, 100);
    assert!(after < before + 3.0, "lr 0.1: {before:.2} -> {after:.2} dB");
    for lr in [0.3, 1.0] {
        let (before, after, saturated) = fit(lr, 100);
        assert!(after < before, "lr {lr}: {before:.2} -> {after:.2} dB");
        assert!(saturated > 0.9, "lr {lr}: only {saturated:.3} saturated");
    }
}
