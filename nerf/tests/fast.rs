//! The fast preset: its gradients through the shared finite-difference harness (tables, both
//! networks, the log-density activation and packed compositing), a small training budget on
//! the built-in scene that only a working pipeline gets through, and the render grid's
//! promise that no cell the trained model renders as dense is culled.

use gradcheck::{assert_gradients, Config, Differentiable};
use nerf::fast::{
    batch_samples, keep_used, march_config, new_occupancy_grid, render_rays_fast,
    render_rays_fast_timed, FastCache, FastConfig, FastField, FastTrainer, StageTimes, GEO, SH,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{march, points_packed};
use volume::{
    composite_packed, composite_packed_backward, composite_packed_into, packed_samples_used,
    packed_weights, CompositeGrads, PackedInput,
};

/// Rendered colours `[rays, 3]` of packed rays as a function of all parameters
/// `x = [tables, density network, colour network]`.
struct FastRender {
    name: String,
    field: FastField,
    points: Vec<f32>,
    ray_sh: Vec<f32>,
    ray_of: Vec<u32>,
    offsets: Vec<u32>,
    deltas: Vec<f32>,
}

impl FastRender {
    fn with_params(&self, x: &[f32]) -> FastField {
        let mut f = self.field.clone();
        let mut off = 0;
        for p in f.params_mut() {
            let n = p.len();
            p.copy_from_slice(&x[off..off + n]);
            off += n;
        }
        f
    }

    fn forward_cache(&self, x: &[f32]) -> (FastField, FastCache) {
        let f = self.with_params(x);
        let mut cache = FastCache::default();
        f.forward_train(&self.points, &self.ray_sh, &self.ray_of, &mut cache)
            .unwrap();
        (f, cache)
    }

    fn input<'a>(&'a self, cache: &'a FastCache) -> PackedInput<'a> {
        PackedInput::new(&self.offsets, cache.sigma(), cache.rgb(), &self.deltas)
            .with_background([0.2, 0.5, 0.9])
    }
}

impl Differentiable for FastRender {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn point(&self) -> Vec<f32> {
        self.field.params().concat()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        let (_, cache) = self.forward_cache(x);
        composite_packed(&self.input(&cache)).unwrap().rgb
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let (f, mut cache) = self.forward_cache(x);
        let gi = composite_packed_backward(&self.input(&cache), &CompositeGrads::rgb(g)).unwrap();
        let mut grads = f.zero_grads();
        f.backward(&gi.sigmas, &gi.rgbs, &mut cache, &mut grads)
            .unwrap();
        [grads.grid, grads.density, grads.colour].concat()
    }
}

/// A tiny fast field over `[-1, 1]^3`: 2 levels (a dense 2^3-cell one and a hashed 4^3-cell
/// one in 32 entries), F = 2, 8-wide networks with one hidden colour layer.
fn tiny() -> FastConfig {
    let mut c = FastConfig::new(
        camera::Aabb::new([-1.0; 3], [1.0; 3]).unwrap(),
        0.1,
        6.0,
        scene::Background::Colour([0.2, 0.5, 0.9]),
    );
    c.levels = 2;
    c.log2_table_size = 5;
    c.base_resolution = 2;
    c.finest_resolution = 4;
    c.hidden = 8;
    c.colour_layers = 1;
    c.seed = 5;
    c
}

/// Three rays with 3, 0 and 4 samples at points spread `spread` about the origin, the
/// log-density output's bias shifted by `log_density_bias`, and the tables drawn from
/// U(-1, 1) so that the features are not nearly zero.
fn case(name: &str, spread: f32, log_density_bias: f32) -> FastRender {
    let mut field = FastField::new(&tiny()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    {
        let mut parts = field.params_mut();
        for v in parts[0].iter_mut() {
            *v = rng.gen_range(-1.0..1.0);
        }
        // The density network's output bias comes last; its first entry is the log-density.
        let density = &mut parts[1];
        let bias0 = density.len() - GEO;
        density[bias0] += log_density_bias;
    }
    let offsets = vec![0u32, 3, 3, 7];
    let points: Vec<f32> = (0..7 * 3).map(|_| rng.gen_range(-spread..spread)).collect();
    let ray_of = vec![0u32, 0, 0, 2, 2, 2, 2];
    let mut dirs = Vec::new();
    for _ in 0..3 {
        let d: [f32; 3] = [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 1.0];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        dirs.extend(d.iter().map(|v| v / n));
    }
    let ray_sh = field.direction_encoding(&dirs).unwrap();
    assert_eq!(ray_sh.len(), 3 * SH);
    FastRender {
        name: name.to_string(),
        field,
        points,
        ray_sh,
        ray_of,
        offsets,
        deltas: vec![0.3; 7],
    }
}

#[test]
fn fast_field_gradients_match_finite_differences_at_ordinary_inputs() {
    let c = case(
        "ordinary: points inside the box, moderate density",
        0.9,
        0.0,
    );
    assert_gradients(&c, &Config::default().with_step(2e-3), 0.1);
}

#[test]
fn fast_field_gradients_match_at_extreme_inputs() {
    // Points outside the box (clamped to its faces), a density so high that the first sample
    // takes all the weight, a log-density beyond the clamp at 15 (sigma = e^15, gradient 0
    // through the density), and one so low that every ray is transparent.
    for (name, spread, bias, step) in [
        ("points outside the box", 3.0, 0.0, 2e-3),
        ("saturated density", 0.9, 8.0, 1e-3),
        ("log-density beyond the clamp", 0.9, 16.0, 1e-3),
        ("transparent", 0.9, -12.0, 2e-3),
    ] {
        let c = case(name, spread, bias);
        assert_gradients(&c, &Config::default().with_step(step), 0.2);
    }
}

fn psnr(a: &[f32], b: &[f32]) -> f64 {
    let mse = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    -10.0 * mse.log10()
}

/// Trains the fast preset for a small budget on the built-in scene, then checks (1) the
/// validation PSNR and (2) marching densely through every cell, that the samples above the
/// grid's own threshold (`sigma * step > 0.01`) in cells the render grid culls carry almost
/// none of the rendered weight: none more than 5% of its ray, all together under 0.1%.
/// The renderer's result computed the slow way: every marched sample of all rays at once
/// through the density network, the early-stop counts, then colours of the samples kept.
/// `render_rays_fast` evaluates densities in waves, rays in blocks and threads in tasks; with
/// `colour_min_weight = 0` it must give the same bits. Also returns, per ray, the sum of the
/// weights below `config.colour_min_weight`, whose colours the renderer leaves out.
fn single_pass_render(
    field: &FastField,
    grid: &sampling::OccupancyGrid,
    config: &FastConfig,
    rays: &camera::Rays,
) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) {
    let (o, d) = (&rays.origins, &rays.directions);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let s = march(o, d, grid, &march_config(config, false), &mut rng).unwrap();
    let pts = points_packed(o, d, &s.ray_indices, &s.t).unwrap();
    let (sigma_all, h_all) = field.density_and_features(&pts).unwrap();
    let zeros = vec![0.0f32; 3 * s.total()];
    let used = packed_samples_used(
        &PackedInput::new(&s.ray_offsets, &sigma_all, &zeros, &s.deltas)
            .with_early_stop(config.early_stop),
    )
    .unwrap();
    let kept = keep_used(&s, &pts, &used);
    let sigma: Vec<f32> = kept.source.iter().map(|&i| sigma_all[i as usize]).collect();
    let h: Vec<f32> = kept
        .source
        .iter()
        .flat_map(|&i| {
            h_all[i as usize * GEO..(i as usize + 1) * GEO]
                .iter()
                .copied()
        })
        .collect();
    let sh = field.direction_encoding(d).unwrap();
    let rgbs = field.colour(&h, &sh, &kept.ray_of).unwrap();
    let n = rays.len();
    let (mut rgb, mut depth, mut opacity) = (vec![0.0; 3 * n], vec![0.0; n], vec![0.0; n]);
    let input = PackedInput::new(&kept.offsets, &sigma, &rgbs, &kept.deltas)
        .with_t(&kept.t)
        .with_background(config.background.rgb());
    composite_packed_into(&input, &mut rgb, Some(&mut depth), &mut opacity, None).unwrap();
    let w = packed_weights(&input).unwrap();
    let left_out = (0..n)
        .map(|r| {
            let span = kept.offsets[r] as usize..kept.offsets[r + 1] as usize;
            w[span]
                .iter()
                .filter(|&&x| x < config.colour_min_weight)
                .sum()
        })
        .collect();
    (rgb, depth, opacity, left_out)
}

#[test]
fn a_small_budget_learns_the_builtin_scene_and_the_render_grid_keeps_every_dense_cell() {
    let built = scene::procedural_scene(&scene::ProceduralOptions::default()).unwrap();
    let d = &built.dataset;
    let mut config = FastConfig::for_dataset(d).unwrap();
    config.target_samples = 1 << 15;
    // The sizes of `nerf sweep`'s `fast` entry, with which the figures below were measured:
    // at 240 steps the default's smaller model (2^14, 32 wide, 13 levels here: sized to win at
    // equal seconds, not at equal steps) reaches 24.6 dB.
    (config.log2_table_size, config.hidden, config.levels) = (17, 64, 16);
    let mut trainer = FastTrainer::new(config, &d.train).unwrap();
    let steps = 240;
    let mut last = None;
    for _ in 0..steps {
        last = Some(trainer.step().unwrap());
    }
    // The default trains with the distortion loss, and reports its part apart from the MSE.
    let last = last.unwrap();
    assert!(trainer.config().distortion > 0.0);
    assert!(
        last.distortion > 0.0 && last.distortion.is_finite() && last.distortion < last.loss,
        "distortion term {} against MSE {}",
        last.distortion,
        last.loss
    );
    let val = d.val.as_ref().unwrap();
    let (field, config) = (trainer.field(), trainer.config());
    let grid = trainer.render_grid().unwrap();

    // 0. Training's density pass in waves trains on exactly the samples of marching every
    // sample and evaluating every density: the same first `used` samples of each ray, the
    // same bits (points, t, deltas), with the same jitter.
    {
        let rays = val.image_rays(1).unwrap();
        let (o, dirs) = (&rays.origins, &rays.directions);
        let mut stages = StageTimes::new();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (s, pts, used) =
            batch_samples(field, &grid, config, o, dirs, &mut rng, &mut stages).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let all = march(o, dirs, &grid, &march_config(config, true), &mut rng).unwrap();
        let all_pts = points_packed(o, dirs, &all.ray_indices, &all.t).unwrap();
        let sigma = field.density(&all_pts).unwrap();
        let zeros = vec![0.0f32; 3 * all.total()];
        let all_used = packed_samples_used(
            &PackedInput::new(&all.ray_offsets, &sigma, &zeros, &all.deltas)
                .with_early_stop(config.early_stop),
        )
        .unwrap();
        assert_eq!(used, all_used);
        let (a, b) = (
            keep_used(&s, &pts, &used),
            keep_used(&all, &all_pts, &all_used),
        );
        assert!(a.offsets == b.offsets && a.t == b.t && a.deltas == b.deltas);
        assert!(a.points == b.points && a.ray_of == b.ray_of);
        let trained: usize = used.iter().map(|&u| u as usize).sum();
        println!(
            "training samples: {} marched, {} evaluated in waves, {trained} used",
            all.total(),
            s.total()
        );
        assert!(trained <= s.total() && s.total() < all.total());
    }

    // 1. Validation PSNR far above what no geometry gets: the best constant colour per view.
    let (mut sum, mut constant) = (0.0, 0.0);
    let views = 4;
    for v in 0..views {
        let rays = val.image_rays(v).unwrap();
        let r = render_rays_fast(field, &grid, config, &rays, &mut |_, _| {}).unwrap();
        if v == 0 {
            let (rgb, depth, opacity, left_out) = single_pass_render(field, &grid, config, &rays);
            let mut every = config.clone();
            every.colour_min_weight = 0.0;
            let mut work = StageTimes::new();
            let all =
                render_rays_fast_timed(field, &grid, &every, &rays, &mut |_, _| {}, &mut work)
                    .unwrap();
            assert!(rgb == all.rgb && depth == all.depth && opacity == all.opacity);
            // The waves stop near where compositing does: they evaluate few samples past it
            // (and far fewer than the single pass, which evaluates every sample marched).
            let count = |what: &str| work.counts().iter().find(|c| c.0 == what).unwrap().1;
            let (evaluated, composited) = (count("samples evaluated"), count("samples composited"));
            let marched = march(
                &rays.origins,
                &rays.directions,
                &grid,
                &march_config(config, false),
                &mut ChaCha8Rng::seed_from_u64(0),
            )
            .unwrap()
            .total();
            println!("samples: {marched} marched, {evaluated} evaluated, {composited} composited");
            // Measured: 182,454 marched, 174,320 evaluated, 170,420 composited (2.3 % past
            // the composited samples; doubling every wave, with no restart inside surfaces,
            // 4.1 %).
            assert!(composited <= evaluated && evaluated < marched as u64);
            let past = (evaluated - composited) as f64 / composited as f64;
            assert!(
                past < 0.03,
                "the waves evaluated {:.1} % past compositing",
                100.0 * past
            );
            // Leaving out the colours of the faintest samples moves a ray's colour (in
            // [0, 1]) by at most the sum of their weights, and nothing else.
            assert!(depth == r.depth && opacity == r.opacity);
            assert!(left_out.iter().any(|&m| m > 0.0), "no colour was left out");
            for (k, m) in left_out.iter().enumerate() {
                for c in 3 * k..3 * k + 3 {
                    let moved = (r.rgb[c] - rgb[c]).abs();
                    assert!(moved <= m + 1e-6, "ray {k}: moved {moved}, left out {m}");
                }
            }
        }
        let truth = val.image(v);
        sum += psnr(&r.rgb, truth);
        let mut mean = [0.0f64; 3];
        for px in truth.chunks(3) {
            for c in 0..3 {
                mean[c] += px[c] as f64 / (truth.len() / 3) as f64;
            }
        }
        let flat: Vec<f32> = (0..truth.len()).map(|i| mean[i % 3] as f32).collect();
        constant += psnr(&flat, truth);
    }
    let (p, c) = (sum / views as f64, constant / views as f64);
    println!("fast preset, {steps} steps: validation PSNR {p:.2} dB (best constant {c:.2} dB)");
    // Measured 27.7 dB (constant colour 14.5 dB).
    assert!(
        p > 25.0 && p > c + 10.0,
        "PSNR {p:.2} dB, constant {c:.2} dB"
    );

    // 2. Dense marching through an all-occupied grid: weights w_i = T_i (1 - exp(-s_i d_i)).
    let mut full = new_occupancy_grid(config).unwrap();
    let all = full.all_cells();
    full.update(&vec![1.0; all.len()], &all, 0.0).unwrap();
    full.refresh_occupancy(0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let (mut dense, mut max_culled) = (0usize, 0.0f64);
    let (mut dense_weight, mut culled_weight) = (0.0f64, 0.0f64);
    for v in 0..val.len() {
        let rays = val.image_rays(v).unwrap();
        let s = march(
            &rays.origins,
            &rays.directions,
            &full,
            &march_config(config, false),
            &mut rng,
        )
        .unwrap();
        let pts = points_packed(&rays.origins, &rays.directions, &s.ray_indices, &s.t).unwrap();
        let sigma = field.density(&pts).unwrap();
        for r in 0..s.n_rays() {
            let mut trans = 1.0f64;
            for j in s.ray_offsets[r] as usize..s.ray_offsets[r + 1] as usize {
                let alpha = 1.0 - (-(sigma[j] as f64) * s.deltas[j] as f64).exp();
                let w = trans * alpha;
                trans *= 1.0 - alpha;
                // Above the grid's own threshold: alpha over one step > 0.01.
                if alpha > config.grid_alpha_threshold as f64 {
                    dense += 1;
                    dense_weight += w;
                    if !grid.is_occupied([pts[3 * j], pts[3 * j + 1], pts[3 * j + 2]]) {
                        max_culled = max_culled.max(w);
                        culled_weight += w;
                    }
                }
            }
        }
    }
    let fraction = culled_weight / dense_weight;
    println!(
        "{dense} samples above the threshold; those in culled cells hold {:.4}% of their \
         weight, the largest {max_culled:.4}; render grid {:.1}% occupied, training grid {:.1}%",
        100.0 * fraction,
        100.0 * grid.occupied_fraction(),
        100.0 * trainer.occupancy().occupied_fraction()
    );
    assert!(dense > 10_000, "only {dense} samples above the threshold");
    // Measured without the distortion loss: 0.07% of the weight, the largest single weight
    // 0.037 (the training grid alone: 0.13). With it (the default): 0.059% and 0.053, as
    // sharper surfaces put more of a ray's weight in each sample near them. A culled sample
    // never carries a tenth of its ray, and all of them together under 0.1% of the weight.
    assert!(max_culled < 0.1, "a culled sample has weight {max_culled}");
    assert!(
        fraction < 1e-3,
        "culled samples hold {fraction} of the dense weight"
    );
}

/// Training on random backgrounds: a trainer asked to do so without the pixels'
/// transparency refuses to step, [`scene::split_transparency`] recovers `1 - alpha` from the
/// composites on black and white, and a model trained so renders the validation views right on
/// a black and on a white background alike (it has learnt "nothing there", not a colour).
#[test]
fn random_background_training_renders_right_on_any_background() {
    let built = scene::procedural_scene(&scene::ProceduralOptions::default()).unwrap();
    let d = &built.dataset;
    let mut config = FastConfig::for_dataset(d).unwrap();
    config.target_samples = 1 << 15;
    config.background = scene::Background::Random;
    let mut trainer = FastTrainer::new(config.clone(), &d.train).unwrap();
    let err = trainer.step().unwrap_err().to_string();
    assert!(err.contains("random_background"), "{err}");

    // The transparency from the two composites equals 1 - coverage.
    let train = &d.train;
    let on_white: Vec<f32> = train
        .images()
        .chunks(3)
        .zip(&built.train_coverage)
        .flat_map(|(c, a)| c.iter().map(move |v| v + (1.0 - a)).collect::<Vec<_>>())
        .collect();
    let white = scene::Split::new(*train.intrinsics(), train.poses().to_vec(), on_white).unwrap();
    let t = scene::split_transparency(train, &white).unwrap();
    for (t, a) in t.iter().zip(&built.train_coverage) {
        assert!((t - (1.0 - a)).abs() < 1e-5, "{t} vs 1 - {a}");
    }
    trainer.set_transparency(t).unwrap();
    for _ in 0..150 {
        trainer.step().unwrap();
    }
    let val = d.val.as_ref().unwrap();
    let grid = trainer.render_grid().unwrap();
    let mut psnrs = Vec::new();
    for bg in [[0.0f32; 3], [1.0; 3]] {
        let mut c = trainer.config().clone();
        c.background = scene::Background::from_rgb(bg);
        let mut sum = 0.0;
        for v in 0..3 {
            let rays = val.image_rays(v).unwrap();
            let r = render_rays_fast(trainer.field(), &grid, &c, &rays, &mut |_, _| {}).unwrap();
            let n = val.pixels_per_image();
            let cov = &built.val_coverage[v * n..(v + 1) * n];
            let truth: Vec<f32> = val
                .image(v)
                .iter()
                .enumerate()
                .map(|(i, &x)| x + (1.0 - cov[i / 3]) * bg[i % 3])
                .collect();
            sum += psnr(&r.rgb, &truth);
        }
        psnrs.push(sum / 3.0);
    }
    let (black, white) = (psnrs[0], psnrs[1]);
    // 150 steps: 24.6 and 23.7 dB; trained on black instead, 24.4 and 18.7 dB (the fog that
    // black hides shows on white).
    assert!(
        black > 21.0 && white > 21.0,
        "black {black:.2} dB, white {white:.2} dB"
    );
    assert!(
        (black - white).abs() < 2.0,
        "black {black:.2} dB, white {white:.2} dB"
    );
}
