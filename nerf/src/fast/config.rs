//! The fast preset's settings and how they are chosen for a scene.

use camera::Aabb;
use encoding::HashGridConfig;
use scene::Background;
use serde::{Deserialize, Serialize};

use crate::config::background_json;
use crate::error::{Error, Result};

/// Everything that defines a fast (hash-grid) model and its training.
///
/// The model is Instant-NGP's: a multiresolution hash grid of `levels` levels with
/// `features_per_level` features each, a density network `[levels * F, hidden, 16]` whose first
/// output is the log-density (`sigma = exp(min(x, 15))`) and whose 16 outputs, with the 16
/// spherical-harmonics coefficients of the view direction (degree 4), feed a colour network
/// `[32, hidden, ..., 3]` (`colour_layers` hidden layers, sigmoid output).
///
/// Training marches rays through an occupancy grid over `aabb` at a fixed `step_size`, keeps
/// the samples before each ray's transmittance falls below `early_stop` (a density-only pass
/// decides that, as nerfacc does, evaluated in waves only as far as each ray's termination:
/// [`batch_samples`](crate::fast::batch_samples)), and sizes each batch to about
/// `target_samples` samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FastConfig {
    /// Hash-grid levels `L`.
    pub levels: usize,
    /// `log2` of the entries per hashed level `T`.
    pub log2_table_size: u32,
    /// Features per entry `F` (1, 2, 4 or 8).
    pub features_per_level: usize,
    /// Cells per axis of the coarsest level.
    pub base_resolution: u32,
    /// Cells per axis of the finest level.
    pub finest_resolution: u32,
    /// Width of the hidden layers of both networks.
    pub hidden: usize,
    /// Hidden layers of the colour network (the density network has one).
    pub colour_layers: usize,
    /// The scene box (world units): the hash grid and the occupancy grid cover it. Written
    /// as `[min, max]`.
    #[serde(with = "aabb_json")]
    pub aabb: Aabb,
    /// Near bound of every ray.
    pub near: f32,
    /// Far bound of every ray.
    pub far: f32,
    /// What shows behind the last sample ([`Background::rgb`]; evaluation and rendering draw
    /// on it). [`Background::Random`] trains on a random background: each training ray draws
    /// a colour uniformly in `[0, 1]^3`, the target pixel is composited on it with the pixel's
    /// transparency
    /// ([`FastTrainer::set_transparency`](crate::fast::FastTrainer::set_transparency), the
    /// split's [`scene::Split::transparency`]) and the render on it too, so that a transparent
    /// pixel cannot be explained by any colour but "nothing there" (no background colour
    /// learnt into the object, no fog of it; instant-ngp and nerfstudio train so); its
    /// evaluations and renders are on black. Written as `background: [r, g, b]` and
    /// `random_background: bool`, as `config.json` and checkpoints have always held it.
    #[serde(flatten, with = "background_json::with_random_flag")]
    pub background: Background,
    /// Distance between samples along a ray (world units).
    pub step_size: f32,
    /// At most this many samples a ray.
    pub max_samples_per_ray: usize,
    /// Early ray termination: samples after the transmittance falls below this are skipped.
    pub early_stop: f32,
    /// Cells per axis of the occupancy grid.
    pub grid_resolution: usize,
    /// A cell is occupied when its optical thickness over one step, `sigma * step_size`,
    /// exceeds this (instant-ngp: 0.01).
    pub grid_alpha_threshold: f32,
    /// Decay of the occupancy grid's densities at each update (0.95).
    pub grid_decay: f32,
    /// Steps between occupancy-grid updates (16).
    pub grid_every: u64,
    /// Until this step every cell is queried at each update; afterwards a quarter of the cells
    /// at random plus a quarter of the occupied ones (nerfacc's schedule).
    pub grid_warmup: u64,
    /// Jittered density queries per cell at each update (the maximum is kept).
    pub grid_queries: usize,
    /// After the warm-up, an update queries every occupied cell once when they are fewer than
    /// a quarter of the cells, as nerfacc does, instead of a quarter of the cells' worth of
    /// draws among them with repetition. On lego 200x200 (4 % of 128^3 cells occupied) the
    /// draws queried each occupied cell about six times an update, and the update was 14 % of
    /// a step. `true` by default; checkpoints written before it existed load with `false`,
    /// as they were trained.
    #[serde(default)]
    pub grid_each_occupied_once: bool,
    /// The render grid ([`render_occupancy`](crate::fast::render_occupancy)) keeps cells above
    /// this fraction of the training grid's threshold (1: the same threshold).
    pub render_grid_margin: f32,
    /// ... and every cell within this many cells of one (1).
    pub render_grid_dilation: usize,
    /// Samples a batch aims at; the number of rays adapts to it.
    pub target_samples: usize,
    /// Rays of the first batch.
    pub initial_rays: usize,
    /// At most this many rays a batch.
    pub max_rays: usize,
    /// Adam's learning rate (both the tables and the networks).
    pub lr: f32,
    /// The learning rate falls by 10x every this many steps (exponentially).
    pub lr_decay_steps: u64,
    /// Weight decay of the networks (not the tables).
    pub weight_decay: f32,
    /// Seed of the initialisation and of every random draw.
    pub seed: u64,
    /// Weight of the distortion loss of mip-NeRF 360 ([`volume::distortion_packed`]) added
    /// to the photometric loss: `distortion * mean_r(L_r) / diagonal`, `L_r` a training ray's
    /// loss over the samples it used and `diagonal` the box's, so the weight does not depend
    /// on the scene's units. It pulls each ray's weight into one short stretch, which clears
    /// the fog that otherwise fills the box of a real capture (see `FastConfig::new`). 0 turns
    /// it off; checkpoints written before it existed load with 0, as they were trained
    /// ([`DISTORTION`], 0.01, by default, see [`FastConfig::new`]; with a learned background
    /// [`LEARNED_BACKGROUND_DISTORTION`], 0.04, see [`FastConfig::with_learned_background`]).
    #[serde(default)]
    pub distortion: f32,
    /// Rendering leaves out the colour of every sample whose compositing weight is below
    /// this: the colour network runs only where a sample can be seen, and a ray's colour moves
    /// by at most the sum of the weights left out ([`volume::packed_weights`]). 0 colours
    /// every sample of non-zero weight (the others add exactly nothing). Training always colours every sample. 1e-4 by
    /// default (the same as `early_stop`), also for checkpoints written before it existed,
    /// since it changes no trained value.
    #[serde(default = "default_colour_min_weight")]
    pub colour_min_weight: f32,
    /// Learn what lies outside the box: every ray ends on a colour that depends on its
    /// direction alone ([`BackgroundField`](crate::fast::BackgroundField), a small hash grid
    /// over the sphere of directions and a network, trained with the field), instead of
    /// `background`. For real captures, whose room goes on past the box: without it the
    /// field paints the room as fog inside the box. [`FastConfig::for_dataset_within`] turns it
    /// on for datasets that state their own box (instant-ngp's `aabb_scale`, a COLMAP model's
    /// points) and have no alpha. Checkpoints written before it existed load with `false`,
    /// as they were trained.
    #[serde(default)]
    pub learned_background: bool,
    /// Weight of a sparsity loss on densities at points drawn every step
    /// ([`volume::opacity_sparsity`]: the mean opacity `1 - exp(-sigma step_size)` one
    /// marching step would give each), added to the photometric loss, ramped up with the
    /// distortion weight ([`FastConfig::sparsity_at`]). It reaches the faint haze that a loss
    /// on the compositing weights hardly sees, and the cells the occupancy grid has culled,
    /// which no ray trains: fog there is what a looser render grid shows. [`SPARSITY`]
    /// (0.003) by default, on points in the culled cells alone
    /// ([`FastConfig::sparsity_in_culled_cells`]); checkpoints written before it existed load
    /// with 0, as they were trained. Measured (`docs/right-sizing.md`, Intel Xeon): with it
    /// the PSNR a loose render grid loses fell from 0.26 to -0.01 dB on lego 200x200 after 10
    /// minutes (34.53 and 34.69 dB with the default grid) and from 0.23 to 0.05 dB on the fox
    /// after 300 s (28.30 and 29.07 dB); drawn over the whole box it cost the fox 0.6 dB.
    #[serde(default)]
    pub sparsity: f32,
    /// Points a step draws for the sparsity loss (4,096; none while `sparsity` is 0).
    #[serde(default = "default_sparsity_points")]
    pub sparsity_points: usize,
    /// Draw the sparsity loss's points only in the cells the training grid culls (uniform
    /// over them, [`sampling::OccupancyGrid::random_empty_cells`]), not over the whole box:
    /// there no ray's samples train the densities, and the loss does not compete with the
    /// photometric one over faint but real content. `true` by default; checkpoints written
    /// before it existed load with `false` (the whole box), as they were trained.
    #[serde(default)]
    pub sparsity_in_culled_cells: bool,
    /// 0: the training grid keeps the cells above the lower of the threshold
    /// (`grid_alpha_threshold / step_size`) and the grid's mean density, at every update
    /// (instant-ngp's and nerfacc's rule). Otherwise the mean may lower the cut only down to
    /// a floor that rises from 0 to the threshold over this many steps
    /// ([`training_cut`](crate::fast::training_cut)): once surfaces have formed, a box that
    /// is mostly empty no longer keeps a faint haze because its mean density is low.
    /// Checkpoints written before it existed load with 0, as they were trained.
    #[serde(default)]
    pub grid_cut_ramp: u64,
}

fn default_sparsity_points() -> usize {
    4096
}

fn default_colour_min_weight() -> f32 {
    1e-4
}

/// Whether `data` is a real capture whose box comes with it (instant-ngp's `aabb_scale`, a
/// COLMAP model's points): its box holds the object, not the room it was photographed in,
/// so the fast preset learns what lies outside ([`FastConfig::learned_background`]).
pub fn is_capture(data: &scene::Dataset) -> bool {
    data.aabb.is_some()
}

/// Steps over which [`FastConfig::distortion_at`] ramps the distortion weight up.
pub const DISTORTION_RAMP: u64 = 1000;

/// The fraction of the regularisers' weights at step `t` (0-based): from 0 up to 1 over
/// [`DISTORTION_RAMP`] steps, then 1.
fn ramp_at(t: u64) -> f64 {
    (t as f64 / DISTORTION_RAMP as f64).min(1.0)
}

/// The distortion weight without a learned background ([`FastConfig::new`]).
pub const DISTORTION: f32 = 0.01;

/// The sparsity weight of the preset ([`FastConfig::sparsity`], on points in the culled cells).
pub const SPARSITY: f32 = 0.003;

/// The distortion weight with a learned background
/// ([`FastConfig::with_learned_background`]).
pub const LEARNED_BACKGROUND_DISTORTION: f32 = 0.04;

/// The training grid's cut ramp with a learned background
/// ([`FastConfig::with_learned_background`], [`FastConfig::grid_cut_ramp`]).
pub const LEARNED_BACKGROUND_GRID_CUT_RAMP: u64 = 1000;

/// Training pixels per hash-table entry a level in [`FastConfig::for_scene`]'s table size.
pub const PIXELS_PER_ENTRY: f64 = 64.0;

/// A budget under this many seconds of training is short ([`TrainingBudget::is_short`]).
pub const SHORT_SECONDS: f64 = 120.0;

/// A budget under this many steps is short: about two minutes of the small models' steps on
/// two cores.
pub const SHORT_STEPS: u64 = 1500;

/// How long a run will train, as far as [`FastConfig::for_scene`]'s sizes go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrainingBudget {
    /// A number of steps.
    Steps(u64),
    /// Seconds of training.
    Seconds(f64),
    /// Not known (or unbounded): sized as for a long run.
    Open,
}

impl TrainingBudget {
    /// The budget of a run of `steps` steps, else of `minutes` minutes, else open (as a run's
    /// `config.json` states them: a step budget wins over a minutes one).
    pub fn of_run(steps: Option<u64>, minutes: Option<f64>) -> Self {
        match (steps, minutes) {
            (Some(n), _) => TrainingBudget::Steps(n),
            (None, Some(m)) => TrainingBudget::Seconds(m * 60.0),
            (None, None) => TrainingBudget::Open,
        }
    }

    /// Under [`SHORT_SECONDS`] or [`SHORT_STEPS`]: a run too short for a large table's entries
    /// to catch up with a smaller one's cheaper steps (on lego 200x200, `2^15` entries came
    /// within 0.12 dB of `2^16` after 60 s, and 0.30 dB behind after 10 minutes).
    pub fn is_short(&self) -> bool {
        match *self {
            TrainingBudget::Steps(n) => n < SHORT_STEPS,
            TrainingBudget::Seconds(s) => s < SHORT_SECONDS,
            TrainingBudget::Open => false,
        }
    }
}

/// Hash-grid levels from `base` to `finest` cells per axis growing by about `2^(1/3)` a
/// level: `1 + ceil(3 log2(finest / base))`, in `1..=16` (16 for `16..=512`, Instant-NGP's
/// growth of 1.26 for lego; 10 for `16..=128`; 1 when `finest <= base`).
pub fn levels_for(base: u32, finest: u32) -> usize {
    if finest <= base {
        return 1;
    }
    let octaves = (finest as f64 / base as f64).log2();
    (1 + (3.0 * octaves - 1e-9).ceil() as usize).min(16)
}

/// Hidden width of both networks for a table of `2^log2_table_size` entries a level: 32 up to
/// `2^16`, 64 above. The networks decode what the table holds: on the tumbler (11.6 M training
/// pixels, `2^17`) 32-wide networks were 1 dB behind the 64-wide at equal steps (21.35 against
/// 22.38 dB after 3,000 steps), on lego (`2^16`) within 0.5 dB at every budget.
pub fn hidden_for(log2_table_size: u32) -> usize {
    if log2_table_size <= 16 {
        32
    } else {
        64
    }
}

/// `log2` of the hash-table entries a level for `pixels` training pixels and `budget`: the
/// nearest power of two to `pixels / PIXELS_PER_ENTRY`, in `14..=19`, at most 15 for a short
/// budget.
pub fn log2_table_size_for(pixels: f64, budget: TrainingBudget) -> u32 {
    let ideal = (pixels.max(1.0) / PIXELS_PER_ENTRY).log2().round();
    let cap = if budget.is_short() { 15.0 } else { 19.0 };
    ideal.clamp(14.0, cap) as u32
}

impl FastConfig {
    /// The defaults for a scene box and ray bounds, before [`FastConfig::for_scene`] sizes the
    /// model for the images and the budget (table size, levels, finest level, widths, step and
    /// occupancy grid). Why these values:
    ///
    /// - 16 levels, 2 features, base resolution 16, 64-wide networks, 2 hidden colour layers,
    ///   Adam with lr 1e-2, betas (0.9, 0.99), eps 1e-15: Instant-NGP's, which the field's
    ///   speed and accuracy are measured against (`nerf sweep`'s `fast` entry, with `T = 2^17`).
    /// - `T = 2^17` entries a level, not Instant-NGP's `2^19`: at 200x200 the finest level
    ///   needs only 512 cells (see `for_scene`), the tables (16 MB) stay nearer the cache, and
    ///   `nerf sweep` on lego measures `2^19` with 128-wide networks slower per step for
    ///   little or no PSNR at equal seconds (the README's table). `for_scene` sizes it from
    ///   the training pixels instead (`docs/right-sizing.md`).
    /// - About 2^16 samples a step (nerfacc: 2^18 on a GPU): a step takes about 0.1 s on two
    ///   cores, so the adaptive ray count (about 1,000 to 4,000 rays) changes every 0.1 s and
    ///   a minute is about 600 steps.
    /// - The occupancy grid: 128^3 cells, threshold 0.01 on `sigma * step`, decay 0.95, an
    ///   update every 16 steps, every cell queried for the first 64 steps: nerfacc's lego
    ///   settings, with a shorter all-cell warm-up (an all-cell query of 2^21 cells costs
    ///   about 0.5 s here).
    /// - Early termination below transmittance 1e-4 (nerfacc's).
    /// - The learning rate falls 10x every 20,000 steps: a ten-minute run (about 5,000 steps)
    ///   ends at about 0.56 of the start.
    /// - Distortion loss weight 0.01 (mip-NeRF 360's, whose `s` spans the ray as our
    ///   `t / diagonal` about does). Measured with the `fast_profile` example after 120 s on
    ///   an AMD EPYC (AVX2), against 0 in the same session: the instant-ngp fox at 270x480
    ///   went from 24.42 to 26.72 dB validation PSNR and from 9.4 to 3.8 s a frame (training
    ///   grid 29.6 % to 13.6 % occupied: the fog was most of the box); lego 200x200 after 60 s
    ///   stayed within noise (27.30 and 27.18 dB), rendering 12 % faster, but after 120 s it
    ///   was 0.45 dB lower (31.17 against 31.62 dB, 946 against 1,026 steps; single runs),
    ///   the price of a lego without fog (a loose render grid costs it 0.19 dB, against 1.62
    ///   dB without the loss, measured with the `fast_render` example); the COLMAP tumbler
    ///   stayed at 21.6 dB, rendering 15 % faster. Without a ramp, 0.02 and 0.03 made the fox
    ///   collapse to an empty box (12.0 and 11.7 dB): the loss is smallest when nothing is
    ///   there, and at the start, when every ray crosses even fog, that pull is strongest. So
    ///   the weight ramps up over the first [`DISTORTION_RAMP`] steps
    ///   ([`FastConfig::distortion_at`]); with it 0.02 trains the fox well (26.84 dB, 3.4 s a
    ///   frame), so the default has twice its weight of margin.
    /// - A sparsity loss of weight [`SPARSITY`] (0.003) on 4,096 points a step in the cells
    ///   the training grid culls ([`FastConfig::sparsity`]), and each occupied cell queried
    ///   once an update ([`FastConfig::grid_each_occupied_once`]): see their fields.
    pub fn new(aabb: Aabb, near: f32, far: f32, background: Background) -> Self {
        let diag = diagonal(&aabb);
        FastConfig {
            levels: 16,
            log2_table_size: 17,
            features_per_level: 2,
            base_resolution: 16,
            finest_resolution: 512,
            hidden: 64,
            colour_layers: 2,
            aabb,
            near,
            far,
            background,
            step_size: diag / 512.0,
            max_samples_per_ray: 1024,
            early_stop: 1e-4,
            colour_min_weight: default_colour_min_weight(),
            grid_resolution: 128,
            grid_alpha_threshold: 0.01,
            grid_decay: 0.95,
            grid_every: 16,
            grid_warmup: 64,
            grid_queries: 1,
            grid_each_occupied_once: true,
            render_grid_margin: 1.0,
            render_grid_dilation: 0,
            target_samples: 1 << 16,
            initial_rays: 2048,
            max_rays: 16384,
            lr: 1e-2,
            lr_decay_steps: 20_000,
            weight_decay: 1e-6,
            seed: 0,
            distortion: DISTORTION,
            learned_background: false,
            sparsity: SPARSITY,
            sparsity_points: default_sparsity_points(),
            sparsity_in_culled_cells: true,
            grid_cut_ramp: 0,
        }
    }

    /// Sizes chosen for a scene whose training images are those of `split` (focal length
    /// `f` pixels, `width x height`, `n` views), seen from cameras about `distance` from the box
    /// centre, for a run of `budget`. The rule and the measurements behind it are in
    /// `docs/right-sizing.md`:
    ///
    /// - the finest hash level resolves half a pixel's footprint at that distance,
    ///   `distance / focal / 2`, across the box (rounded up to a power of two, 64..2048): more
    ///   levels than the images can show only add collisions and time;
    /// - the levels grow by `2^(1/3)` from the coarsest (16) to the finest: 16 levels for a
    ///   finest of 512 (Instant-NGP's growth for lego), fewer for a coarser finest level,
    ///   never more than 16 ([`levels_for`]);
    /// - the hash table has about one entry a level for every [`PIXELS_PER_ENTRY`] training
    ///   pixels (`n * width * height / 64`, to the nearest power of two, `2^14..=2^19`): the
    ///   pixels are what the entries are fitted to, and a table much larger than them is
    ///   trained by few rays an entry; a short budget ([`TrainingBudget::is_short`]) caps it at
    ///   `2^15`, whose steps are cheaper (lego 200x200 has 4 M training pixels: `2^16`, or
    ///   `2^15` under two minutes);
    /// - both networks are 32 wide up to `2^16` entries, 64 wide (Instant-NGP's) above
    ///   ([`hidden_for`]): on lego and the built-in scene the 32-wide networks came within
    ///   0.5 dB of the 64-wide at every budget measured, at 30-40 % less time a step, but on
    ///   the COLMAP tumbler (`2^17`) they lost 1 dB at equal steps;
    /// - the step along rays is the pixel footprint, kept between the box diagonal over 1024
    ///   and over 512 (so a ray crossing the box has 512 to 1024 candidate samples);
    /// - the occupancy grid has 128 cells per axis (64 for images under 128 pixels).
    pub fn for_scene(
        aabb: Aabb,
        near: f32,
        far: f32,
        background: Background,
        split: &scene::Split,
        distance: f32,
        budget: TrainingBudget,
    ) -> Self {
        let k = split.intrinsics();
        let (focal, width, height) = (k.fx().min(k.fy()), k.width(), k.height());
        let mut c = FastConfig::new(aabb, near, far, background);
        let extent = (0..3)
            .map(|a| aabb.max()[a] - aabb.min()[a])
            .fold(0.0f32, f32::max);
        let footprint = (distance / focal.max(1e-6)).max(1e-6);
        let cells = (2.0 * extent / footprint).clamp(64.0, 2048.0);
        c.finest_resolution = (cells as u32).next_power_of_two().min(2048);
        c.levels = levels_for(c.base_resolution, c.finest_resolution);
        let pixels = split.len() as f64 * width as f64 * height as f64;
        c.log2_table_size = log2_table_size_for(pixels, budget);
        c.hidden = hidden_for(c.log2_table_size);
        let diag = diagonal(&aabb);
        c.step_size = (diag / 1024.0).max(footprint.min(diag / 512.0));
        if width.min(height) < 128 {
            c.grid_resolution = 64;
        }
        c
    }

    /// [`FastConfig::for_dataset_within`] for a run of unknown length (sized as for a long
    /// one, [`TrainingBudget::Open`]).
    pub fn for_dataset(data: &scene::Dataset) -> Result<Self> {
        FastConfig::for_dataset_within(data, TrainingBudget::Open)
    }

    /// [`FastConfig::for_scene`] for a dataset and a training budget: its own box when it
    /// states one (instant-ngp's `aabb_scale`, a COLMAP model's points), else [`scene_box`];
    /// its bounds and background; the distance from the box centre to the nearest training
    /// camera. A dataset that states its own box is a capture: it gets a
    /// [`learned_background`](FastConfig::learned_background).
    pub fn for_dataset_within(data: &scene::Dataset, budget: TrainingBudget) -> Result<Self> {
        let (aabb, distance) = match data.aabb {
            Some(b) => {
                let c = b.centre();
                let d = data
                    .train
                    .poses()
                    .iter()
                    .map(|p| {
                        let o = p.origin();
                        ((0..3).map(|a| (o[a] - c[a]).powi(2)).sum::<f32>()).sqrt()
                    })
                    .fold(f32::INFINITY, f32::min);
                (b, d)
            }
            None => scene_box(&data.train)?,
        };
        let c = FastConfig::for_scene(
            aabb,
            data.near,
            data.far,
            data.background,
            &data.train,
            distance,
            budget,
        );
        let learned = is_capture(data) && !c.background.is_random();
        Ok(c.with_learned_background(learned))
    }

    /// The config with a [`learned_background`](FastConfig::learned_background) on or off,
    /// and the distortion weight that goes with it: [`LEARNED_BACKGROUND_DISTORTION`] (0.04)
    /// with one, [`DISTORTION`] (0.01) without. Why: without a background to show what lies
    /// beyond the box, 0.04 left the instant-ngp fox 2.7 dB behind 0.01 (27.24 against 29.97
    /// dB after 300 s, AMD EPYC, `fast_profile`), since the room it photographs has to be drawn
    /// inside the box; with one, 0.04 was the better weight on both real captures, and both
    /// beat the fixed background (Intel Xeon, AVX-512, 300 s each, one after another):
    ///
    /// | capture | fixed, 0.01 | learned, 0.01 | learned, 0.04 |
    /// | --- | --- | --- | --- |
    /// | fox 270x480 | 29.44 dB, 1.73 s/frame | 28.36 dB, 1.68 s | 29.64 dB, 1.14 s |
    /// | COLMAP tumbler 480x360 | 22.58 dB, 7.57 s | 24.08 dB, 6.34 s | 23.47 dB, 4.77 s |
    ///
    /// With one, the training grid's cut also stops following the mean density below the
    /// threshold after [`LEARNED_BACKGROUND_GRID_CUT_RAMP`] steps (1,000; without one, 0: the
    /// instant-ngp rule). A box whose surroundings are learnt elsewhere empties, its mean
    /// density falls, and with it the cut: on the tumbler after 300 s the cut stood at the
    /// mean, 0.68, a quarter of the threshold 2.69, and the grid kept 18 % of the box. With the
    /// ramp (Intel Xeon, AVX-512, `fast_profile`, 300 s each, one after another):
    ///
    /// | capture | ramp 0 | ramp 1,000 |
    /// | --- | --- | --- |
    /// | COLMAP tumbler 480x360 | 23.46 dB, 89.2 samples a pixel, 7.69 s/frame | 23.70 dB, 42.6, 4.03 s |
    /// | fox 270x480 | 29.14 dB, 33.0, 1.68 s | 29.03 dB, 30.6, 1.22 s |
    ///
    /// (the fox's mean stays above its threshold, so the rule changes little there).
    pub fn with_learned_background(mut self, on: bool) -> Self {
        self.learned_background = on;
        (self.distortion, self.grid_cut_ramp) = if on {
            (
                LEARNED_BACKGROUND_DISTORTION,
                LEARNED_BACKGROUND_GRID_CUT_RAMP,
            )
        } else {
            (DISTORTION, 0)
        };
        self
    }

    /// The hash grid's settings.
    pub fn hash_grid(&self) -> HashGridConfig {
        HashGridConfig {
            levels: self.levels,
            log2_table_size: self.log2_table_size,
            features_per_level: self.features_per_level,
            base_resolution: self.base_resolution,
            finest_resolution: self.finest_resolution,
            seed: self.seed,
        }
    }

    /// The distortion weight at step `t` (0-based): it ramps up linearly from 0 over the
    /// first [`DISTORTION_RAMP`] steps. Early on every ray crosses a box of faint, even fog,
    /// and there the loss pulls hardest towards "nothing anywhere" (see
    /// [`FastConfig::new`]); once surfaces have formed, its pull is towards sharpening them.
    pub fn distortion_at(&self, t: u64) -> f64 {
        self.distortion as f64 * ramp_at(t)
    }

    /// The sparsity weight at step `t` (0-based), ramped up as [`FastConfig::distortion_at`]
    /// is: before surfaces form, the whole box is a faint haze and the loss would empty it.
    pub fn sparsity_at(&self, t: u64) -> f64 {
        self.sparsity as f64 * ramp_at(t)
    }

    /// The learning rate at step `t` (0-based): `lr * 0.1^(t / lr_decay_steps)`.
    pub fn lr_at(&self, t: u64) -> f32 {
        (self.lr as f64 * 0.1f64.powf(t as f64 / self.lr_decay_steps as f64)) as f32
    }

    /// Checks every field's domain (the hash grid's through [`HashGridConfig::validate`]).
    pub fn validate(&self) -> Result<()> {
        self.hash_grid().validate()?;
        let bad = |field: &'static str, want: &'static str, got: f64| {
            Err(Error::config(field, want, got as f32))
        };
        if self.hidden == 0 {
            return bad("hidden", ">= 1", 0.0);
        }
        for a in 0..3 {
            let (lo, hi) = (self.aabb.min()[a], self.aabb.max()[a]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return bad(
                    "aabb",
                    "finite with min < max on every axis",
                    (hi - lo) as f64,
                );
            }
        }
        if !(self.near.is_finite() && self.near >= 0.0) {
            return bad("near", "finite and >= 0", self.near as f64);
        }
        if !(self.far.is_finite() && self.far > self.near) {
            return bad("far", "finite and > near", self.far as f64);
        }
        let rgb = self.background.rgb();
        if !rgb.iter().all(|c| (0.0..=1.0).contains(c)) {
            return bad("background", "in [0, 1]", rgb[0] as f64);
        }
        if !(self.step_size.is_finite() && self.step_size > 0.0) {
            return bad("step_size", "finite and > 0", self.step_size as f64);
        }
        if self.max_samples_per_ray == 0 {
            return bad("max_samples_per_ray", ">= 1", 0.0);
        }
        if !(self.distortion.is_finite() && self.distortion >= 0.0) {
            return bad("distortion", "finite and >= 0", self.distortion as f64);
        }
        if !(self.sparsity.is_finite() && self.sparsity >= 0.0) {
            return bad("sparsity", "finite and >= 0", self.sparsity as f64);
        }
        if !(0.0..1.0).contains(&self.early_stop) {
            return bad("early_stop", "in [0, 1)", self.early_stop as f64);
        }
        if self.learned_background && self.background.is_random() {
            return Err(Error::config(
                "learned_background",
                "off with a random background (one or the other is what lies behind)",
                true,
            ));
        }
        if !(0.0..1.0).contains(&self.colour_min_weight) {
            return bad(
                "colour_min_weight",
                "in [0, 1)",
                self.colour_min_weight as f64,
            );
        }
        if !(1..=512).contains(&self.grid_resolution) {
            return bad("grid_resolution", "in 1..=512", self.grid_resolution as f64);
        }
        if !(self.grid_alpha_threshold.is_finite() && self.grid_alpha_threshold >= 0.0) {
            return bad(
                "grid_alpha_threshold",
                "finite and >= 0",
                self.grid_alpha_threshold as f64,
            );
        }
        if !(0.0..=1.0).contains(&self.grid_decay) {
            return bad("grid_decay", "in [0, 1]", self.grid_decay as f64);
        }
        if self.grid_every == 0 {
            return bad("grid_every", ">= 1", 0.0);
        }
        if self.grid_queries == 0 {
            return bad("grid_queries", ">= 1", 0.0);
        }
        if !(self.render_grid_margin > 0.0 && self.render_grid_margin <= 1.0) {
            return bad(
                "render_grid_margin",
                "in (0, 1]",
                self.render_grid_margin as f64,
            );
        }
        if self.render_grid_dilation > 4 {
            return bad(
                "render_grid_dilation",
                "in 0..=4",
                self.render_grid_dilation as f64,
            );
        }
        if self.target_samples == 0 {
            return bad("target_samples", ">= 1", 0.0);
        }
        if self.initial_rays == 0 || self.initial_rays > self.max_rays {
            return bad(
                "initial_rays",
                ">= 1 and <= max_rays",
                self.initial_rays as f64,
            );
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", "finite and > 0", self.lr as f64);
        }
        if self.lr_decay_steps == 0 {
            return bad("lr_decay_steps", ">= 1", 0.0);
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad("weight_decay", "finite and >= 0", self.weight_decay as f64);
        }
        Ok(())
    }
}

pub(crate) fn diagonal(aabb: &Aabb) -> f32 {
    (0..3)
        .map(|a| (aabb.max()[a] - aabb.min()[a]).powi(2))
        .sum::<f32>()
        .sqrt()
}

/// The box a scene's cameras all look into, for datasets that state none: centred on the point
/// nearest to every camera's optical axis (least squares), with half side `1.1 d sin(theta)`,
/// `d` the smallest camera distance to that point and `theta` the half field of view of the
/// images' narrower axis. A point outside it is out of some camera's view when the cameras
/// surround the scene; for lego (cameras at radius 4, 40 degrees of view) it is
/// `[-1.5, 1.5]^3`, instant-ngp's box for the scene.
///
/// Also returns `d`. Errors when the optical axes are (nearly) parallel, so that no point is
/// nearest to all of them.
pub fn scene_box(split: &scene::Split) -> Result<(Aabb, f32)> {
    // sum (I - a a^T) c = sum (I - a a^T) o
    let mut m = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    for pose in split.poses() {
        let o = pose.origin();
        let a = pose.forward();
        for i in 0..3 {
            for j in 0..3 {
                let p = if i == j { 1.0 } else { 0.0 } - a[i] as f64 * a[j] as f64;
                m[i][j] += p;
                b[i] += p * o[j] as f64;
            }
        }
    }
    let c = solve3(m, b).ok_or_else(|| {
        Error::config(
            "aabb",
            "given explicitly when the cameras' optical axes are (nearly) parallel",
            "no point nearest to every axis",
        )
    })?;
    let d = split
        .poses()
        .iter()
        .map(|p| {
            let o = p.origin();
            ((0..3).map(|i| (o[i] as f64 - c[i]).powi(2)).sum::<f64>()).sqrt()
        })
        .fold(f64::INFINITY, f64::min);
    let k = split.intrinsics();
    let half_px = (k.width().min(k.height()) as f64) / 2.0;
    let f = if k.width() <= k.height() {
        k.fx()
    } else {
        k.fy()
    } as f64;
    let theta = (half_px / f).atan();
    let h = 1.1 * d * theta.sin();
    let lo = [(c[0] - h) as f32, (c[1] - h) as f32, (c[2] - h) as f32];
    let hi = [(c[0] + h) as f32, (c[1] + h) as f32, (c[2] + h) as f32];
    Ok((Aabb::new(lo, hi)?, d as f32))
}

/// Solves the 3x3 system by Cramer's rule; `None` when it is (nearly) singular.
fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    let scale = m.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
    if d.is_nan() || d.abs() <= 1e-9 * scale.powi(3) {
        return None;
    }
    let mut x = [0.0; 3];
    for (col, xc) in x.iter_mut().enumerate() {
        let mut mc = m;
        for r in 0..3 {
            mc[r][col] = b[r];
        }
        *xc = det(&mc) / d;
    }
    Some(x)
}

/// A box written as `[min, max]` (as `config.json` and checkpoints have always held it),
/// checked on reading ([`Aabb::new`]).
mod aabb_json {
    use camera::Aabb;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(aabb: &Aabb, s: S) -> Result<S::Ok, S::Error> {
        [aabb.min(), aabb.max()].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Aabb, D::Error> {
        let [min, max] = <[[f32; 3]; 2]>::deserialize(d)?;
        Aabb::new(min, max).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> Aabb {
        Aabb::new([-1.0; 3], [1.0; 3]).unwrap()
    }

    #[test]
    fn solve3_solves_a_known_system() {
        // [[2,0,0],[0,3,0],[1,0,1]] x = [2, 6, 4] -> x = [1, 2, 3]
        let x = solve3(
            [[2.0, 0.0, 0.0], [0.0, 3.0, 0.0], [1.0, 0.0, 1.0]],
            [2.0, 6.0, 4.0],
        )
        .unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12 && (x[2] - 3.0).abs() < 1e-12
        );
        assert!(solve3(
            [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [1.0; 3]
        )
        .is_none());
    }

    #[test]
    fn lr_falls_tenfold_per_decay_period() {
        let c = FastConfig::new(cube(), 0.1, 5.0, Background::Black);
        assert_eq!(c.lr_at(0), c.lr);
        assert!((c.lr_at(c.lr_decay_steps) - 0.1 * c.lr).abs() < 1e-9);
        c.validate().unwrap();
    }

    #[test]
    fn bad_settings_are_refused() {
        let base = FastConfig::new(cube(), 0.1, 5.0, Background::Black);
        let mut c = base.clone();
        // A flat box (the grids need a volume).
        c.aabb = Aabb::new([1.0; 3], [1.0; 3]).unwrap();
        assert!(c.validate().is_err());
        let mut c = base.clone();
        c.far = 0.0;
        assert!(c.validate().is_err());
        let mut c = base.clone();
        c.levels = 0;
        assert!(c.validate().is_err());
        let mut c = base.clone();
        c.step_size = f32::NAN;
        assert!(c.validate().is_err());
        for bad in [-0.01, f32::NAN, f32::INFINITY] {
            let mut c = base.clone();
            c.distortion = bad;
            assert!(c.validate().is_err(), "distortion {bad}");
            let mut c = base.clone();
            c.sparsity = bad;
            assert!(c.validate().is_err(), "sparsity {bad}");
        }
    }

    #[test]
    fn the_distortion_weight_ramps_up_then_holds() {
        let c = FastConfig::new(cube(), 0.1, 5.0, Background::Black);
        let w = c.distortion as f64;
        assert!(w > 0.0);
        assert_eq!(c.distortion_at(0), 0.0);
        assert!((c.distortion_at(DISTORTION_RAMP / 2) - w / 2.0).abs() < 1e-12);
        assert_eq!(c.distortion_at(DISTORTION_RAMP), w);
        assert_eq!(c.distortion_at(10 * DISTORTION_RAMP), w);
        // A config without the field (a checkpoint from before it) reads as 0: off.
        let mut json = serde_json::to_value(&c).unwrap();
        json.as_object_mut().unwrap().remove("distortion");
        let old: FastConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.distortion, 0.0);
    }

    #[test]
    fn colour_min_weight_defaults_for_old_checkpoints_and_is_checked() {
        let c = FastConfig::new(cube(), 0.1, 5.0, Background::Black);
        let mut json = serde_json::to_value(&c).unwrap();
        json.as_object_mut().unwrap().remove("colour_min_weight");
        let old: FastConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.colour_min_weight, c.colour_min_weight);
        for bad in [-1e-4, 1.0, f32::NAN] {
            let mut b = c.clone();
            b.colour_min_weight = bad;
            let e = b.validate().unwrap_err().to_string();
            assert!(e.contains("colour_min_weight"), "{e}");
        }
    }

    #[test]
    fn the_table_follows_the_training_pixels_and_a_short_budget_caps_it() {
        let long = TrainingBudget::Open;
        // lego 200x200: 100 views, 4 M pixels -> 62,500 entries -> 2^16 (2^15 under 2 min)
        assert_eq!(log2_table_size_for(4.0e6, long), 16);
        assert_eq!(
            log2_table_size_for(4.0e6, TrainingBudget::Seconds(600.0)),
            16
        );
        assert_eq!(
            log2_table_size_for(4.0e6, TrainingBudget::Seconds(60.0)),
            15
        );
        assert_eq!(log2_table_size_for(4.0e6, TrainingBudget::Steps(1000)), 15);
        assert_eq!(
            log2_table_size_for(4.0e6, TrainingBudget::Steps(SHORT_STEPS)),
            16
        );
        // the nearest power of two, clamped to 2^14..=2^19
        assert_eq!(log2_table_size_for(64.0 * 46_000.0, long), 15);
        assert_eq!(log2_table_size_for(64.0 * 47_000.0, long), 16);
        assert_eq!(log2_table_size_for(1.0, long), 14);
        assert_eq!(log2_table_size_for(0.0, long), 14);
        assert_eq!(log2_table_size_for(1e12, long), 19);
        assert_eq!(log2_table_size_for(1e12, TrainingBudget::Seconds(1.0)), 15);
        assert!(!TrainingBudget::Seconds(SHORT_SECONDS).is_short());
        assert!(TrainingBudget::Seconds(SHORT_SECONDS - 1.0).is_short());
    }

    #[test]
    fn levels_grow_by_the_cube_root_of_two() {
        assert_eq!(levels_for(16, 512), 16);
        assert_eq!(levels_for(16, 256), 13);
        assert_eq!(levels_for(16, 128), 10);
        assert_eq!(levels_for(16, 64), 7);
        assert_eq!(levels_for(16, 2048), 16);
        assert_eq!(levels_for(16, 16), 1);
        assert_eq!(levels_for(64, 16), 1);
        // growth = (finest / base)^(1 / (levels - 1)) stays within [1.26, 1.38] up to 2048
        for finest in [32u32, 64, 128, 256, 512, 1024, 2048] {
            let l = levels_for(16, finest);
            let growth = (finest as f64 / 16.0).powf(1.0 / (l - 1) as f64);
            assert!(
                (1.0..=1.39).contains(&growth),
                "{finest}: {l} levels, growth {growth}"
            );
        }
    }

    #[test]
    fn for_scene_sizes_from_the_split_and_the_budget() {
        let options = scene::ProceduralOptions {
            width: 32,
            height: 24,
            train_views: 4,
            val_views: 1,
            test_views: 1,
            ..Default::default()
        };
        let built = scene::procedural_scene(&options).unwrap();
        let split = &built.dataset.train;
        let at =
            |budget| FastConfig::for_scene(cube(), 0.1, 5.0, Background::Black, split, 4.0, budget);
        let c = at(TrainingBudget::Open);
        let pixels = 4.0 * 32.0 * 24.0;
        assert_eq!(
            c.log2_table_size,
            log2_table_size_for(pixels, TrainingBudget::Open)
        );
        assert_eq!(c.levels, levels_for(c.base_resolution, c.finest_resolution));
        assert_eq!(c.hidden, 32);
        assert_eq!(c.grid_resolution, 64);
        assert_eq!(
            (
                hidden_for(14),
                hidden_for(16),
                hidden_for(17),
                hidden_for(19)
            ),
            (32, 32, 64, 64)
        );
        c.validate().unwrap();
        assert_eq!(at(TrainingBudget::Steps(10)).log2_table_size, 14);
    }
}
