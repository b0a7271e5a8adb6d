//! End-to-end NeRF training with small budgets: the built-in scene (no data needed) must learn
//! its exact depth, and the real lego data must reach a PSNR that only a working pipeline
//! reaches.

use nerf::{ModelConfig, NerfConfig, RenderedImage, Trainer};

fn render_view(t: &Trainer, split: &scene::Split, i: usize) -> RenderedImage {
    let rays = split.image_rays(i).unwrap();
    nerf::render_image_rays(
        t.field(),
        split.width(),
        split.height(),
        &rays,
        &t.config().render,
    )
    .unwrap()
}

/// The best constant prediction (each channel's mean over the views) and its PSNR: what a
/// model that learnt nothing about the geometry reaches.
fn constant_baseline_psnr(split: &scene::Split, views: usize) -> f64 {
    let n = views * split.pixels_per_image();
    let imgs = &split.images()[..3 * n];
    let mut mean = [0.0f64; 3];
    for px in imgs.chunks_exact(3) {
        for c in 0..3 {
            mean[c] += px[c] as f64 / n as f64;
        }
    }
    let pred: Vec<f32> = (0..3 * n).map(|i| mean[i % 3] as f32).collect();
    metrics::psnr(&pred, imgs).unwrap()
}

/// The mean PSNR of the first `views` views of `val` rendered by a fast trainer's model
/// through its render grid (as `nerf render` does).
fn fast_val_psnr(t: &nerf::fast::FastTrainer, val: &scene::Split, views: usize) -> f64 {
    let grid = t.render_grid().unwrap();
    let mut psnr = 0.0;
    for i in 0..views {
        let rays = val.image_rays(i).unwrap();
        let r = nerf::fast::render_rays_fast(t.field(), &grid, t.config(), &rays, &mut |_, _| {})
            .unwrap();
        psnr += metrics::psnr(&r.rgb, val.image(i)).unwrap() / views as f64;
    }
    psnr
}

#[test]
fn the_built_in_scene_is_learnt_with_its_exact_depth() {
    let built = scene::procedural_scene(&scene::ProceduralOptions::default()).unwrap();
    let val = built.dataset.val.as_ref().unwrap();
    let mut t = Trainer::new(NerfConfig::builtin_scene(0), &built.dataset.train).unwrap();
    // 800 steps of the spec preset's model for the scene (the demo's model before it trained
    // the fast preset).
    for _ in 0..800 {
        t.step().unwrap();
    }
    let pixels = val.pixels_per_image();
    let (mut abs, mut count, mut lo, mut hi) = (0.0f64, 0usize, f32::INFINITY, 0.0f32);
    let mut psnr = 0.0;
    let views = val.len();
    for i in 0..views {
        let r = render_view(&t, val, i);
        psnr += metrics::psnr(&r.rays.rgb, val.image(i)).unwrap() / views as f64;
        let exact = &built.val_depth[i * pixels..(i + 1) * pixels];
        for ((&d, &e), &a) in r
            .rays
            .normalized_depth()
            .iter()
            .zip(exact)
            .zip(&r.rays.opacity)
        {
            if a > 0.9 && e.is_finite() {
                abs += (d as f64 - e as f64).abs();
                count += 1;
                lo = lo.min(e);
                hi = hi.max(e);
            }
        }
    }
    let baseline = constant_baseline_psnr(val, views);
    let mae = abs / count as f64;
    let range = (hi - lo) as f64;
    println!(
        "built-in scene after 800 steps: val PSNR {psnr:.2} dB (constant colour {baseline:.2}); depth MAE {mae:.4} = {:.2}% of the range {range:.2} over {count} pixels",
        100.0 * mae / range
    );
    // Roughly a quarter of each view is object: enough opaque pixels to mean something.
    assert!(count > views * pixels / 6, "only {count} opaque pixels");
    assert!(mae < 0.05 * range, "depth MAE {mae} >= 5% of {range}");
    assert!(
        psnr > 26.0 && psnr > baseline + 10.0,
        "PSNR {psnr} vs constant {baseline}"
    );
}

#[test]
fn the_demo_learns_the_builtin_scene_and_its_depth_in_its_budget() {
    // `nerf demo`'s model and budget: the fast preset at 128 x 128 for 550 steps (about 40 s on
    // 2 cores), sized by the preset for the scene (2^15 entries, 32 wide). Measured (AMD EPYC,
    // AVX2): 35.45 dB, depth MAE 3.5 % of the exact range (400 steps: 32.4 dB). The bounds are
    // those of the spec demo's test below, the PSNR's raised from 26 to 33 dB.
    let options = scene::ProceduralOptions {
        width: session::demo::SIZE,
        height: session::demo::SIZE,
        ..Default::default()
    };
    let built = scene::procedural_scene(&options).unwrap();
    let name = std::path::PathBuf::from(format!("builtin:procedural:{}", session::demo::SIZE));
    let (mut t, _) = session::demo::trainer(&built, &name, None, None, None).unwrap();
    for _ in 0..session::demo::ITERS {
        t.step().unwrap();
    }
    let model = session::nerf_run::NerfTrainer::model(&t).unwrap();
    let s = session::demo::evaluate(&model, &built, 0.0, session::demo::ITERS).unwrap();
    let val = built.dataset.val.as_ref().unwrap();
    let baseline = constant_baseline_psnr(val, val.len());
    println!(
        "demo model after {} steps: val PSNR {:.2} dB (constant colour {baseline:.2}); depth MAE \
         {:.4} = {:.2}% of the range over {} pixels",
        session::demo::ITERS,
        s.val_psnr,
        s.depth_mae,
        100.0 * s.depth_mae_fraction,
        s.depth_pixels
    );
    assert!(s.depth_pixels > val.len() * val.pixels_per_image() / 6);
    assert!(
        s.depth_mae_fraction < 0.05,
        "depth MAE {} of the range",
        s.depth_mae_fraction
    );
    assert!(
        s.val_psnr > 33.0 && s.val_psnr > baseline + 15.0,
        "PSNR {} vs constant {baseline}",
        s.val_psnr
    );
}

#[test]
fn lego_learns_within_a_small_budget() {
    let Some(path) = tests::data_file("lego_learns_within_a_small_budget", "lego_200x200.npz")
    else {
        return;
    };
    let data = scene::load_npz(&path).unwrap();
    let val = data.val.as_ref().unwrap();
    let mut config = NerfConfig::spec();
    config.model = ModelConfig {
        width: 128,
        depth: 4,
        skip: None,
        feature: 128,
        colour_width: 64,
        ..ModelConfig::spec()
    };
    config.train.batch_rays = 1024;
    config.train.lr = 1e-3;
    let mut t = Trainer::new(config, &data.train).unwrap();
    let mut last = 0.0;
    for _ in 0..120 {
        last = t.step().unwrap().psnr;
    }
    let views = 2;
    let psnr: f64 = (0..views)
        .map(|i| metrics::psnr(&render_view(&t, val, i).rays.rgb, val.image(i)).unwrap())
        .sum::<f64>()
        / views as f64;
    let baseline = constant_baseline_psnr(val, views);
    println!("lego after 120 steps: val PSNR {psnr:.2} dB over {views} views (constant colour {baseline:.2}), batch PSNR {last:.2}");
    assert!(
        psnr > 15.0 && psnr > baseline + 3.0,
        "PSNR {psnr} vs constant {baseline}"
    );
}

#[test]
fn lego_learns_within_a_small_budget_with_the_fast_preset() {
    let Some(path) = tests::data_file(
        "lego_learns_within_a_small_budget_with_the_fast_preset",
        "lego_200x200.npz",
    ) else {
        return;
    };
    let data = scene::load_npz(&path).unwrap();
    let val = data.val.as_ref().unwrap();
    let config = nerf::fast::FastConfig::for_dataset(&data).unwrap();
    let aabb = config.aabb;
    // The box every camera sees: lego's, about [-1.5, 1.5]^3.
    assert!((aabb.max()[0] - 1.5).abs() < 0.05 && (aabb.min()[2] + 1.5).abs() < 0.05);
    let mut t = nerf::fast::FastTrainer::new(config, &data.train).unwrap();
    let mut last = 0.0;
    let steps = 150;
    for _ in 0..steps {
        last = t.step().unwrap().psnr;
    }
    let views = 2;
    let psnr = fast_val_psnr(&t, val, views);
    let baseline = constant_baseline_psnr(val, views);
    println!("lego, fast preset after {steps} steps: val PSNR {psnr:.2} dB over {views} views (constant colour {baseline:.2}), batch PSNR {last:.2}");
    // Measured: about 21.7 dB over the 10 views after 153 steps (15 s) in a release build.
    assert!(
        psnr > 19.0 && psnr > baseline + 7.0,
        "PSNR {psnr} vs constant {baseline}"
    );
}

#[test]
fn the_real_colmap_capture_learns_with_the_fast_preset() {
    let Some(dir) = tests::data_file(
        "the_real_colmap_capture_learns_with_the_fast_preset",
        "colmap/tumbler/sparse/0/cameras.bin",
    ) else {
        return;
    };
    let dir = dir.ancestors().nth(3).unwrap();
    // 240 x 180: half the photos' size, to keep the test's budget small.
    let options = scene::LoadOptions {
        downscale: 2,
        ..scene::LoadOptions::default()
    };
    let data = scene::load(dir, &options).unwrap();
    let val = data.val.as_ref().unwrap();
    assert_eq!((val.len(), val.width(), val.height()), (10, 240, 180));
    let config = nerf::fast::FastConfig::for_dataset(&data).unwrap();
    let mut t = nerf::fast::FastTrainer::new(config, &data.train).unwrap();
    let steps = 300;
    for _ in 0..steps {
        t.step().unwrap();
    }
    let views = 3;
    let psnr = fast_val_psnr(&t, val, views);
    let baseline = constant_baseline_psnr(val, views);
    let mut err = std::io::stderr();
    let _ = std::io::Write::write_fmt(
        &mut err,
        format_args!(
            "tumbler (COLMAP), fast preset after {steps} steps: val PSNR {psnr:.2} dB over \
             {views} views (constant colour {baseline:.2})\n"
        ),
    );
    // Measured: 22.03 dB against 15.98 for the best constant colour with a fixed black
    // background (AMD EPYC, AVX2), 25.30 with the learned background a capture now gets
    // (Intel Xeon, AVX-512).
    assert!(psnr > baseline + 4.5, "PSNR {psnr} vs constant {baseline}");
}
