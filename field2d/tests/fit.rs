//! Short seeded fits on a small synthetic image: PSNR that only learning reaches,
//! bit-identical reruns, reconstruction size, and the sweep's chart data.

use field2d::{sweep, Field2d, FieldConfig, SweepGrid, Target, Trainer};

/// 32 x 32: red a horizontal ramp, green a vertical ramp, blue vertical stripes 4 pixels wide
/// (0.85 / 0.15), and a bright diagonal band in all channels.
fn synthetic() -> Target {
    let (w, h) = (32u32, 32u32);
    let mut data = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let band = if u.abs_diff(v) <= 1 { 0.3 } else { 0.0 };
            let stripe = if (u / 4) % 2 == 0 { 0.85 } else { 0.15 };
            let r = 0.1 + 0.6 * u as f32 / 31.0 + band;
            let g = 0.2 + 0.5 * v as f32 / 31.0 + band;
            let b = stripe * 0.8 + band * 0.5;
            data.extend([r.min(1.0), g.min(1.0), b.min(1.0)]);
        }
    }
    Target::from_data(w, h, data).unwrap()
}

fn small_config(seed: u64) -> FieldConfig {
    FieldConfig {
        freqs: 5,
        width: 64,
        depth: 4,
        lr: 1e-2,
        batch: 1024,
        seed,
    }
}

/// Trains `steps` steps; returns the trainer and the per-step losses.
fn fit(config: FieldConfig, steps: usize) -> (Trainer, Vec<f64>) {
    let mut t = Trainer::from_target(synthetic(), config).unwrap();
    let losses = (0..steps).map(|_| t.step().unwrap().loss).collect();
    (t, losses)
}

fn mean_color_psnr(target: &Target) -> f64 {
    let m = target.mean_color();
    let flat: Vec<f32> = (0..target.pixels())
        .flat_map(|_| m.map(|c| c as f32))
        .collect();
    target.psnr(&flat).unwrap()
}

#[test]
fn short_fit_reaches_a_psnr_only_learning_reaches() {
    let target = synthetic();
    let mean = mean_color_psnr(&target);
    let initial = Trainer::from_target(target, small_config(1))
        .unwrap()
        .psnr_full();
    let (t, losses) = fit(small_config(1), 300);
    let last = t.psnr_full();
    // Measured (seed 1): mean colour 13.0 dB, initial model 12.6 dB, after 300 steps 45.3 dB.
    println!(
        "mean colour {mean:.2} dB, initial model {initial:.2} dB, after 300 steps {last:.2} dB"
    );
    assert!(mean < 15.0 && initial < 15.0, "{mean} {initial}");
    assert!(
        last > 35.0,
        "{last} vs mean colour {mean}, initial {initial}"
    );
    assert_eq!(t.steps_done(), 300);
    // The batch loss fell too (mean of the last 20 vs the first step).
    let tail = losses[280..].iter().sum::<f64>() / 20.0;
    assert!(tail < losses[0] / 10.0, "{tail} vs {}", losses[0]);
}

#[test]
fn same_seed_is_bit_identical_other_seed_differs() {
    let (a, la) = fit(small_config(3), 150);
    let (b, lb) = fit(small_config(3), 150);
    let (c, lc) = fit(small_config(4), 150);
    assert_eq!(la, lb);
    assert_eq!(a.params(), b.params());
    assert_eq!(a.reconstruct(), b.reconstruct());
    assert_eq!(a.psnr_full(), b.psnr_full());
    assert_ne!(la, lc);
    assert_ne!(a.params(), c.params());
}

#[test]
fn reconstruction_has_the_training_resolution_and_matches_psnr() {
    let (t, _) = fit(small_config(2).with_batch(256), 20);
    let out = t.reconstruct();
    assert_eq!(out.len(), 32 * 32 * 3);
    assert!(out.iter().all(|&c| c > 0.0 && c < 1.0));
    // psnr_full (chunked, no full copy) equals the PSNR of the full reconstruction.
    let direct = t.target().psnr(&out).unwrap();
    assert!((direct - t.psnr_full()).abs() < 1e-9);
    // The same pixels through predict at the pixel centres.
    let coords: Vec<f32> = (0..32u32)
        .flat_map(|v| (0..32u32).flat_map(move |u| field2d::pixel_center(u, v, 32, 32)))
        .collect();
    assert_eq!(t.model().predict(&coords).unwrap(), out);
}

#[test]
fn render_in_chunks_equals_one_pass_at_a_size_spanning_chunks() {
    // 300 x 250 = 75,000 pixels: three chunks of whole rows (109 rows of 300 = 32,700 pixels
    // at most), one of them partial.
    let model = Field2d::new(&small_config(9).with_width(16)).unwrap();
    let out = model.render(300, 250).unwrap();
    let coords: Vec<f32> = (0..250u32)
        .flat_map(|v| (0..300u32).flat_map(move |u| field2d::pixel_center(u, v, 300, 250)))
        .collect();
    assert_eq!(out, model.predict(&coords).unwrap());
    assert!(model.render(0, 3).is_err());
}

#[test]
fn no_frequencies_fits_raw_coordinates_only() {
    // L = 0: input is (x, y) alone (2 features); it can learn the ramps, not the stripes.
    let cfg = small_config(5).with_freqs(0);
    let (t, _) = fit(cfg, 200);
    assert_eq!(t.model().mlp().input_width(), 2);
    assert_eq!(t.model().num_params(), cfg.num_params());
    assert!(t.psnr_full() > mean_color_psnr(t.target()) + 2.0);
    let (t5, _) = fit(small_config(5), 200);
    assert!(t5.psnr_full() > t.psnr_full() + 5.0);
}

#[test]
fn tensors_tile_the_parameters_with_shapes() {
    let m = Field2d::new(&FieldConfig::spec()).unwrap();
    // 43 * 256 + 257 * 256 * 2 + 257 * 3 = 11,008 + 131,584 + 771 = 143,363.
    assert_eq!(m.num_params(), 143_363);
    assert_eq!(FieldConfig::spec().num_params(), 143_363);
    let t = m.tensors();
    let names: Vec<&str> = t.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names[0], "layers.0.weight");
    assert_eq!(t[0].shape, vec![42, 256]);
    assert_eq!(t[7].shape, vec![3]);
    let flat: Vec<f32> = t.iter().flat_map(|t| t.data.iter().copied()).collect();
    assert_eq!(flat, m.params());
    assert!(t
        .iter()
        .all(|t| t.shape.iter().product::<usize>() == t.data.len()));
}

#[test]
fn sweep_produces_points_front_and_smallest_model() {
    let grid = SweepGrid {
        freqs: vec![0, 5],
        widths: vec![16, 32],
        depths: vec![2, 3],
    };
    let base = small_config(0).with_batch(512);
    let mut seen = 0;
    let points = sweep(&synthetic(), &grid, &base, 40, |i, _| {
        assert_eq!(i, seen);
        seen += 1;
    })
    .unwrap();
    assert_eq!(points.len(), 8);
    assert_eq!(seen, 8);
    for (p, c) in points.iter().zip(grid.configs(&base)) {
        assert_eq!((p.freqs, p.width, p.depth), (c.freqs, c.width, c.depth));
        assert_eq!(p.params, c.num_params());
        assert!(p.seconds > 0.0 && p.psnr.is_finite());
    }
    let json = serde_json::to_string(&points[0]).unwrap();
    assert!(json.contains("\"psnr\""));
    assert!(sweep(&synthetic(), &grid, &base, 0, |_, _| {}).is_err());
    let empty = SweepGrid {
        widths: vec![],
        ..grid.clone()
    };
    assert!(sweep(&synthetic(), &empty, &base, 5, |_, _| {}).is_err());
}

#[test]
fn restore_goes_back_to_the_snapshot_and_replays_the_same_steps() {
    let config = small_config(3);
    let mut a = Trainer::from_target(synthetic(), config).unwrap();
    for _ in 0..3 {
        a.step().unwrap();
    }
    let snapshot = a.snapshot();
    assert_eq!(snapshot.step(), 3);
    let mut reference = a.clone();
    let (p3, m3, t3) = (a.params().to_vec(), a.adam().m.clone(), a.adam().t);
    for _ in 0..2 {
        a.step().unwrap();
    }
    assert_ne!(a.params(), &p3[..]);
    a.restore(&snapshot).unwrap();
    assert_eq!(a.params(), &p3[..]);
    assert_eq!((&a.adam().m, a.adam().t), (&m3, t3));
    assert_eq!(a.steps_done(), 5, "the step count goes on");
    // Restored onto a copy of the trainer at the snapshot, the next step is bit for bit the
    // one the trainer takes without a restore.
    let mut replay = reference.clone();
    replay.restore(&snapshot).unwrap();
    let (r1, r2) = (reference.step().unwrap(), replay.step().unwrap());
    assert_eq!(r1.loss.to_bits(), r2.loss.to_bits());
    assert_eq!(reference.params(), replay.params());

    // The learning-rate scale: (0, 1] only, applied to the configured rate.
    assert!(a.set_lr_scale(0.0).is_err());
    assert!(a.set_lr_scale(1.5).is_err());
    a.set_lr_scale(0.25).unwrap();
    assert_eq!(a.adam().config.lr, (config.lr as f64 * 0.25) as f32);
    assert!(a.params_finite());

    // A snapshot of another model size is refused.
    let other = Trainer::from_target(synthetic(), small_config(3).with_width(8)).unwrap();
    assert!(a.restore(&other.snapshot()).is_err());
}
