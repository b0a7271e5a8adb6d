//! Empty space in the fast preset: the sparsity loss ([`FastConfig::sparsity`]), over the box
//! or in the culled cells alone, empties the cells the occupancy grid culls (which no ray
//! trains) and costs the images nothing that matters, its term is reported apart from the
//! MSE; the training grid's cut ([`training_cut`], with [`FastConfig::grid_cut_ramp`]); the
//! cells an occupancy update queries ([`occupancy_query_cells`]); and a run with both is
//! deterministic and resumes exactly.

mod common;

use camera::Aabb;
use common::render_view;
use nerf::fast::{checkpoint, occupancy_query_cells, training_cut, FastConfig, FastTrainer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sampling::OccupancyGrid;

/// The built-in scene's dataset.
fn scene() -> scene::Dataset {
    scene::procedural_scene(&scene::ProceduralOptions::default())
        .unwrap()
        .dataset
}

/// The preset's config for the built-in scene with a smaller batch, and the given sparsity
/// weight (reached at once: no ramp is long enough to matter in so few steps otherwise).
fn config(d: &scene::Dataset, sparsity: f32) -> FastConfig {
    let mut c = FastConfig::for_dataset(d).unwrap();
    c.target_samples = 1 << 14;
    c.sparsity = sparsity;
    c
}

/// Mean opacity over one marching step, `1 - exp(-sigma step)`, at 8 jittered points in
/// each of `cells` of the trainer's grid.
fn mean_alpha(trainer: &FastTrainer, cells: &[u32]) -> f64 {
    let grid = trainer.occupancy();
    let pos = grid
        .jittered_positions_k(cells, 8, &mut ChaCha8Rng::seed_from_u64(3))
        .unwrap();
    let sigma = trainer.field().density(&pos).unwrap();
    let step = trainer.config().step_size as f64;
    sigma
        .iter()
        .map(|&s| -(-(s as f64) * step).exp_m1())
        .sum::<f64>()
        / sigma.len() as f64
}

/// Validation PSNR over the first 4 views through the trainer's render grid.
fn val_psnr(trainer: &FastTrainer, d: &scene::Dataset) -> f64 {
    let val = d.val.as_ref().unwrap();
    let grid = trainer.render_grid().unwrap();
    let mut sum = 0.0;
    for v in 0..4 {
        let r = render_view(trainer, &grid, val, v);
        sum += metrics::psnr(&r.rgb, val.image(v)).unwrap();
    }
    sum / 4.0
}

#[test]
fn the_sparsity_loss_empties_the_culled_cells_and_keeps_the_images() {
    let d = scene();
    let steps = 300;
    let run = |sparsity: f32, in_culled_cells: bool| {
        let mut c = config(&d, sparsity);
        c.sparsity_in_culled_cells = in_culled_cells;
        let mut t = FastTrainer::new(c, &d.train).unwrap();
        let mut last = None;
        for _ in 0..steps {
            last = Some(t.step().unwrap());
        }
        (t, last.unwrap())
    };
    let (plain, plain_last) = run(0.0, false);
    // The weight ramps up over the first 1,000 steps, so after 300 it stands at 0.3 of this.
    let (sparse, last) = run(0.3, false);
    // The same weight on points drawn only where the training grid culls.
    let (in_culled, culled_last) = run(0.3, true);
    assert_eq!(plain_last.sparsity, 0.0);
    for l in [&last, &culled_last] {
        assert!(
            l.sparsity > 0.0 && l.sparsity.is_finite() && l.sparsity < l.loss,
            "sparsity term {} against MSE {}",
            l.sparsity,
            l.loss
        );
    }
    // Where no ray trains (the cells the plain run's grid culled), the field with the loss
    // is far emptier; over the whole box, too. (Measured: mean alpha in those cells 6.7e-4
    // without the loss, 3.4e-4 with it, over the box or in the culled cells alone; 9 in 10
    // cells are culled here, so the box's points are mostly in them anyway. A loss not
    // applied leaves the ratio near 1.)
    let culled: Vec<u32> = (0..plain.occupancy().n_cells() as u32)
        .filter(|&c| !plain.occupancy().is_cell_occupied(c).unwrap())
        .collect();
    let all = plain.occupancy().all_cells();
    let (a_plain, a_sparse) = (mean_alpha(&plain, &culled), mean_alpha(&sparse, &culled));
    let (b_plain, b_sparse) = (mean_alpha(&plain, &all), mean_alpha(&sparse, &all));
    let (p_plain, p_sparse) = (val_psnr(&plain, &d), val_psnr(&sparse, &d));
    println!(
        "{} culled cells of {}: mean alpha {a_plain:.3e} without the loss, {a_sparse:.3e} with \
         it; over the box {b_plain:.3e} and {b_sparse:.3e}; validation PSNR {p_plain:.2} and \
         {p_sparse:.2} dB; grids {:.1} % and {:.1} % occupied",
        culled.len(),
        all.len(),
        100.0 * plain.occupancy().occupied_fraction(),
        100.0 * sparse.occupancy().occupied_fraction()
    );
    assert!(
        a_sparse < 0.6 * a_plain,
        "culled cells: {a_sparse} vs {a_plain}"
    );
    assert!(b_sparse < b_plain, "the box: {b_sparse} vs {b_plain}");
    assert!(p_sparse > p_plain - 1.0, "PSNR {p_sparse} vs {p_plain}");
    // Points in the culled cells alone empty them too, and leave the occupied cells' density
    // to the rays: the images lose no more.
    let (a_culled, p_culled) = (mean_alpha(&in_culled, &culled), val_psnr(&in_culled, &d));
    println!(
        "points in the culled cells only: mean alpha there {a_culled:.3e}, validation PSNR \
         {p_culled:.2} dB, grid {:.1} % occupied",
        100.0 * in_culled.occupancy().occupied_fraction()
    );
    assert!(
        a_culled < 0.6 * a_plain,
        "culled cells, points there only: {a_culled} vs {a_plain}"
    );
    assert!(p_culled > p_plain - 1.0, "PSNR {p_culled} vs {p_plain}");
}

#[test]
fn a_run_with_the_sparsity_loss_is_deterministic_and_old_configs_have_none() {
    let d = scene();
    let run = || {
        let mut t = FastTrainer::new(config(&d, 0.3), &d.train).unwrap();
        let s: Vec<_> = (0..6).map(|_| t.step().unwrap()).collect();
        (s, t.field().params().concat())
    };
    let (a, pa) = run();
    let (b, pb) = run();
    assert_eq!(a, b);
    assert!(pa == pb, "parameters differ between two runs of one seed");
    // A config written before the loss existed trains without it.
    let mut json = serde_json::to_value(config(&d, 0.3)).unwrap();
    let obj = json.as_object_mut().unwrap();
    obj.remove("sparsity");
    obj.remove("sparsity_points");
    obj.remove("sparsity_in_culled_cells");
    let old: FastConfig = serde_json::from_value(json).unwrap();
    assert_eq!(old.sparsity, 0.0);
    assert_eq!(old.sparsity_points, 4096);
    assert!(!old.sparsity_in_culled_cells);
}

#[test]
fn occupancy_updates_query_each_occupied_cell_once_as_nerfacc_does() {
    let d = scene();
    let mut c = config(&d, 0.0);
    assert!(c.grid_each_occupied_once, "the preset's default");
    let aabb = Aabb::new([0.0; 3], [1.0; 3]).unwrap();
    // 4^3 = 64 cells, 5 occupied: fewer than a quarter (16)
    let mut dens = vec![0.0; 64];
    for i in [3, 17, 18, 40, 63] {
        dens[i] = 1.0;
    }
    let grid = OccupancyGrid::from_densities(aabb, 4, dens, 0.5).unwrap();
    let after = c.grid_warmup.max(1);
    let cells = |c: &FastConfig, g: &OccupancyGrid, step| {
        occupancy_query_cells(c, g, step, &mut ChaCha8Rng::seed_from_u64(9))
    };
    // warming up (and at step 0): every cell once
    assert_eq!(cells(&c, &grid, 0), grid.all_cells());
    assert_eq!(cells(&c, &grid, after - 1), grid.all_cells());
    // after: 16 drawn uniformly, then each occupied cell once, in order
    let q = cells(&c, &grid, after);
    assert_eq!(q.len(), 16 + 5);
    assert_eq!(q[16..], [3, 17, 18, 40, 63]);
    assert_eq!(
        q[..16],
        grid.random_cells(16, &mut ChaCha8Rng::seed_from_u64(9))[..]
    );
    // more occupied cells than a quarter: a quarter's worth of draws among them
    let crowded = OccupancyGrid::from_densities(aabb, 4, vec![1.0; 64], 0.5).unwrap();
    assert_eq!(cells(&c, &crowded, after).len(), 32);
    // off (checkpoints written before the setting): 16 draws among the 5, with repetition
    c.grid_each_occupied_once = false;
    let q = cells(&c, &grid, after);
    assert_eq!(q.len(), 32);
    assert!(q[16..].iter().all(|x| [3, 17, 18, 40, 63].contains(x)));
    let mut json = serde_json::to_value(&c).unwrap();
    json.as_object_mut()
        .unwrap()
        .remove("grid_each_occupied_once");
    let old: FastConfig = serde_json::from_value(json).unwrap();
    assert!(!old.grid_each_occupied_once);
}

#[test]
fn the_training_cut_follows_the_mean_down_only_to_its_floor() {
    let d = scene();
    let mut c = config(&d, 0.0);
    c.grid_resolution = 2;
    let threshold = nerf::fast::density_threshold(&c);
    // One dense cell of 8: the mean is an eighth of it, 1/80 of the threshold.
    let mut dens = vec![0.0; 8];
    dens[0] = 0.1 * threshold;
    let grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [1.0; 3]).unwrap(), 2, dens, 1.0)
        .unwrap();
    let mean = grid.mean_density() as f32;
    assert!((mean - threshold / 80.0).abs() <= 1e-6 * threshold);
    // No ramp: the lower of threshold and mean, at any step.
    for step in [0, 500, 1 << 40] {
        assert_eq!(training_cut(&c, &grid, step), mean);
    }
    // A ramp of 1,000 steps: the floor rises from 0 to the threshold, then holds.
    c.grid_cut_ramp = 1000;
    assert_eq!(training_cut(&c, &grid, 0), mean);
    assert_eq!(training_cut(&c, &grid, 500), 0.5 * threshold);
    assert_eq!(training_cut(&c, &grid, 1000), threshold);
    assert_eq!(training_cut(&c, &grid, 1 << 40), threshold);
    // A mean above the threshold: the threshold, as without the ramp.
    let dense = OccupancyGrid::from_densities(
        Aabb::new([0.0; 3], [1.0; 3]).unwrap(),
        2,
        vec![2.0 * threshold; 8],
        1.0,
    )
    .unwrap();
    assert_eq!(training_cut(&c, &dense, 10), threshold);
}

#[test]
fn a_run_with_both_resumes_exactly_between_grid_updates() {
    let d = scene();
    let mut c = config(&d, 0.3);
    // A ramp short enough that the cut moves between the updates around the checkpoint.
    c.grid_cut_ramp = 40;
    let mut original = FastTrainer::new(c, &d.train).unwrap();
    for _ in 0..37 {
        original.step().unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let grid = original.render_grid().unwrap();
    checkpoint::save(dir.path(), &original, &grid, &serde_json::json!({})).unwrap();
    let mut resumed = checkpoint::resume(dir.path(), &d.train).unwrap();
    assert_eq!(
        resumed.occupancy().occupied_cells(),
        original.occupancy().occupied_cells()
    );
    for _ in 0..12 {
        assert_eq!(resumed.step().unwrap(), original.step().unwrap());
    }
    assert!(resumed.field().params() == original.field().params());
}
