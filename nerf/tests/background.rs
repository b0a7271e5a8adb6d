//! The learned background of the fast preset: its gradients with compositing through the
//! shared finite-difference harness, a sky it learns behind an empty box, and its checkpoint.

mod common;

use common::render_view;
use encoding::HashGridConfig;
use gradcheck::{assert_gradients, Config, Differentiable};
use nerf::fast::{
    background_grad, checkpoint, new_occupancy_grid, BackgroundCache, BackgroundField, FastConfig,
    FastField, FastTrainer, GEO,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{composite_packed, composite_packed_backward, CompositeGrads, PackedInput};

/// Colours `[rays, 3]` of packed rays composited on a learned background, as a function of
/// `x = [densities, sample colours, background tables, background network]`.
struct BackgroundRender {
    name: String,
    background: BackgroundField,
    sigmas: Vec<f32>,
    rgbs: Vec<f32>,
    dirs: Vec<f32>,
    offsets: Vec<u32>,
    deltas: Vec<f32>,
}

impl BackgroundRender {
    /// The background with `x`'s parameters, the densities and the sample colours of `x`.
    fn split<'x>(&self, x: &'x [f32]) -> (BackgroundField, &'x [f32], &'x [f32]) {
        let (sigmas, rest) = x.split_at(self.sigmas.len());
        let (rgbs, mut rest) = rest.split_at(self.rgbs.len());
        let mut bg = self.background.clone();
        for p in bg.params_mut() {
            let (mine, after) = rest.split_at(p.len());
            p.copy_from_slice(mine);
            rest = after;
        }
        (bg, sigmas, rgbs)
    }
}

impl Differentiable for BackgroundRender {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn point(&self) -> Vec<f32> {
        let [tables, net] = self.background.params();
        [&self.sigmas[..], &self.rgbs, tables, net].concat()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        let (bg, sigmas, rgbs) = self.split(x);
        let b = bg
            .forward_train(&self.dirs, &mut BackgroundCache::default())
            .unwrap();
        let input =
            PackedInput::new(&self.offsets, sigmas, rgbs, &self.deltas).with_ray_backgrounds(&b);
        composite_packed(&input).unwrap().rgb
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let (bg, sigmas, rgbs) = self.split(x);
        let mut cache = BackgroundCache::default();
        let b = bg.forward_train(&self.dirs, &mut cache).unwrap();
        let input =
            PackedInput::new(&self.offsets, sigmas, rgbs, &self.deltas).with_ray_backgrounds(&b);
        let out = composite_packed(&input).unwrap();
        let gi = composite_packed_backward(&input, &CompositeGrads::rgb(g)).unwrap();
        let [tables, net] = bg.params();
        let (mut d_tables, mut d_net) = (vec![0.0; tables.len()], vec![0.0; net.len()]);
        bg.backward(
            &background_grad(g, &out.opacity),
            &mut cache,
            &mut d_tables,
            &mut d_net,
        )
        .unwrap();
        [gi.sigmas, gi.rgbs, d_tables, d_net].concat()
    }
}

/// Four rays (3, 0, 4 and 2 samples) of densities `density` on a tiny background (2 levels,
/// the second hashed into 32 entries, an 8-wide network) whose tables are drawn from
/// U(-1, 1); the directions are random unless `axes`, which puts them on the cube's faces.
fn case(name: &str, density: f32, axes: bool) -> BackgroundRender {
    let grid = HashGridConfig {
        levels: 2,
        log2_table_size: 5,
        features_per_level: 2,
        base_resolution: 2,
        finest_resolution: 4,
        seed: 9,
    };
    let mut background = BackgroundField::with_sizes(grid, 8).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for v in background.params_mut()[0].iter_mut() {
        *v = rng.gen_range(-1.0..1.0);
    }
    let offsets = vec![0u32, 3, 3, 7, 9];
    let mut dirs = Vec::new();
    for r in 0..4 {
        if axes {
            let mut d = [0.0f32; 3];
            d[r % 3] = if r < 3 { 1.0 } else { -1.0 };
            dirs.extend(d);
        } else {
            let d: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            let n = d.iter().map(|v| v * v).sum::<f32>().sqrt();
            dirs.extend(d.map(|v| v / n));
        }
    }
    BackgroundRender {
        name: name.to_string(),
        background,
        sigmas: (0..9).map(|_| density * rng.gen_range(0.5..1.5)).collect(),
        rgbs: (0..27).map(|_| rng.gen_range(0.0..1.0)).collect(),
        dirs,
        offsets,
        deltas: vec![0.3; 9],
    }
}

#[test]
fn background_gradients_match_finite_differences_at_ordinary_inputs() {
    let c = case(
        "ordinary: half-transparent rays, random directions",
        1.0,
        false,
    );
    assert_gradients(&c, &Config::default().with_step(2e-3), 0.1);
}

#[test]
fn background_gradients_match_at_extreme_inputs() {
    // Opaque rays (the background's weight is e^-27 of a ray: its gradient all but 0), empty
    // rays (all of a ray's colour is the background's), directions on the cube's faces.
    for (name, density, axes) in [
        ("opaque", 30.0, false),
        ("transparent", 0.01, false),
        ("directions along the axes", 1.0, true),
    ] {
        let c = case(name, density, axes);
        assert_gradients(&c, &Config::default().with_step(2e-3), 0.2);
    }
}

#[test]
fn the_background_is_refused_with_a_random_one_and_old_configs_have_none() {
    let mut c = FastConfig::new(
        camera::Aabb::new([-1.0; 3], [1.0; 3]).unwrap(),
        0.1,
        6.0,
        scene::Background::Random,
    );
    c.learned_background = true;
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("learned_background"), "{e}");
    c.background = scene::Background::Black;
    c.validate().unwrap();
    let mut json = serde_json::to_value(&c).unwrap();
    json.as_object_mut().unwrap().remove("learned_background");
    let old: FastConfig = serde_json::from_value(json).unwrap();
    assert!(!old.learned_background);
}

/// The built-in scene's cameras looking at a sky alone: every pixel is `0.5 + 0.4 d` of its
/// ray's direction `d`, nothing in the box.
fn sky(split: &scene::Split) -> scene::Split {
    let mut images = Vec::with_capacity(split.images().len());
    for v in 0..split.len() {
        let rays = split.image_rays(v).unwrap();
        images.extend(rays.directions.iter().map(|d| 0.5 + 0.4 * d));
    }
    scene::Split::new(*split.intrinsics(), split.poses().to_vec(), images).unwrap()
}

/// Trains 100 steps on the sky with a learned background, from a field whose log-density
/// bias is lowered by 20 (an empty box, so that the background alone must show the sky);
/// returns the validation PSNR, the mean opacity of the validation renders, and the trainer.
fn train_on_sky(train: &scene::Split, val: &scene::Split) -> (f64, f64, FastTrainer) {
    let built = scene::procedural_scene(&scene::ProceduralOptions::default()).unwrap();
    let mut config = FastConfig::for_dataset(&built.dataset).unwrap();
    config.learned_background = true;
    let mut field = FastField::new(&config).unwrap();
    {
        let mut parts = field.params_mut();
        let density = &mut parts[1];
        // The density network's output bias comes last; its first entry is the log-density.
        let bias0 = density.len() - GEO;
        density[bias0] -= 20.0;
    }
    let grid = new_occupancy_grid(&config).unwrap();
    let mut trainer = FastTrainer::from_parts(config, field, None, grid, 0, train).unwrap();
    for _ in 0..100 {
        trainer.step().unwrap();
    }
    let grid = trainer.render_grid().unwrap();
    let (mut se, mut opacity, mut n) = (0.0f64, 0.0f64, 0usize);
    for v in 0..val.len() {
        let r = render_view(&trainer, &grid, val, v);
        se += r
            .rgb
            .iter()
            .zip(val.image(v))
            .map(|(&a, &b)| ((a - b) as f64).powi(2))
            .sum::<f64>();
        opacity += r.opacity.iter().map(|&a| a as f64).sum::<f64>();
        n += r.opacity.len();
    }
    let psnr = -10.0 * (se / (3 * n) as f64).log10();
    (psnr, opacity / n as f64, trainer)
}

#[test]
fn a_learned_background_learns_a_sky_behind_an_empty_box_and_its_checkpoint_round_trips() {
    let built = scene::procedural_scene(&scene::ProceduralOptions {
        val_views: 3,
        ..Default::default()
    })
    .unwrap();
    let d = &built.dataset;
    let (train, val) = (sky(&d.train), sky(d.val.as_ref().unwrap()));
    // On black the empty box scores what the sky's mean square does.
    let black = -10.0
        * (val
            .images()
            .iter()
            .map(|&c| (c as f64).powi(2))
            .sum::<f64>()
            / val.images().len() as f64)
            .log10();
    let (psnr, opacity, trainer) = train_on_sky(&train, &val);
    println!(
        "sky after 100 steps: {psnr:.2} dB (black: {black:.2} dB), mean opacity {opacity:.2e}"
    );
    // Nothing is in the box: every colour is the background's, in the validation views'
    // directions too (they lie between the training views').
    assert!(opacity < 1e-3, "mean opacity {opacity}");
    assert!(psnr > 30.0, "{psnr} dB");
    // The checkpoint holds the background and its optimisers, and a resumed run steps as the
    // original does.
    let dir = tempfile::tempdir().unwrap();
    let grid = trainer.render_grid().unwrap();
    checkpoint::save(dir.path(), &trainer, &grid, &serde_json::json!({})).unwrap();
    let loaded = checkpoint::load(dir.path()).unwrap();
    assert!(loaded.config.learned_background);
    assert_eq!(loaded.field.params().len(), 5);
    assert_eq!(loaded.field.params(), trainer.field().params());
    for (a, b) in loaded.adams.iter().zip(trainer.adams()) {
        assert!(a.m == b.m && a.v == b.v && a.t == b.t);
    }
    let mut resumed = checkpoint::resume(dir.path(), &train).unwrap();
    let mut original = trainer;
    let (a, b) = (resumed.step().unwrap(), original.step().unwrap());
    assert_eq!(a, b);
    assert_eq!(resumed.field().params(), original.field().params());
}
