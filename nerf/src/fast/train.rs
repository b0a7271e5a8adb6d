//! Training the fast field: occupancy-grid marching and a density-only pass, in waves, that
//! find where each ray's transmittance runs out, then forward and backward on the samples
//! that remain.

use mlp::{Adam, AdamConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{points_packed, MarchConfig, Marcher, OccupancyGrid, PackedSamples};
use volume::{
    composite_packed_backward_into, composite_packed_into, distortion_packed_backward_into,
    opacity_sparsity_backward_into, packed_samples_used, CompositeGrads, PackedInput,
};

use crate::error::{Error, Result};
use crate::fast::background::{background_grad, BackgroundCache};
use crate::fast::config::{diagonal, FastConfig};
use crate::fast::field::{FastCache, FastField, FastGrads};
use crate::fast::render::densities_in_waves;
use crate::fast::stages::StageTimes;
use crate::train::{
    all_finite, check_step, step_control_methods, Snapshot, StepControl, TrainRays,
};

/// What one step of the fast trainer measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FastStepStats {
    /// The step just taken (1-based).
    pub step: u64,
    /// Mean squared error of the batch (over rays and channels).
    pub loss: f64,
    /// `-10 log10(loss)`.
    pub psnr: f64,
    /// Rays in the batch.
    pub rays: usize,
    /// Samples marched (in occupied cells) and evaluated: each ray's as far as its
    /// transmittance falls below half the early-stop threshold ([`batch_samples`]).
    pub marched: usize,
    /// Samples trained on (before each ray's early termination).
    pub samples: usize,
    /// Fraction of the occupancy grid's cells that are occupied.
    pub occupied: f32,
    /// The distortion term the step added to the loss it minimised
    /// ([`FastConfig::distortion`]; 0 when off). `loss` and `psnr` are the photometric part.
    pub distortion: f64,
    /// The sparsity term the step added ([`FastConfig::sparsity`]; 0 when off).
    pub sparsity: f64,
}

/// A fast training run: the field, its optimisers, the occupancy grid and the step count.
#[derive(Debug, Clone)]
pub struct FastTrainer {
    config: FastConfig,
    field: FastField,
    adams: Vec<Adam>,
    grads: FastGrads,
    grid: OccupancyGrid,
    rays: TrainRays,
    step: u64,
    batch_rays: usize,
    control: StepControl,
    cache: FastCache,
    background_cache: BackgroundCache,
    stages: StageTimes,
}

/// The occupancy grid a config describes, empty (a fresh run fills it from the model's
/// densities before its first step).
pub fn new_occupancy_grid(config: &FastConfig) -> Result<OccupancyGrid> {
    Ok(OccupancyGrid::new(
        config.aabb,
        config.grid_resolution,
        density_threshold(config),
    )?)
}

/// The cells an occupancy update at step `step` (0-based) queries, nerfacc's schedule: every
/// cell while warming up (before [`FastConfig::grid_warmup`], and at step 0); afterwards a
/// quarter of the cells drawn uniformly, then the occupied cells: with
/// [`FastConfig::grid_each_occupied_once`], each of them once when they are at most a quarter
/// of the cells (nerfacc's `_sample_uniform_and_occupied_cells`), else a quarter of the cells'
/// worth of draws among them with repetition.
pub fn occupancy_query_cells(
    config: &FastConfig,
    grid: &OccupancyGrid,
    step: u64,
    rng: &mut impl Rng,
) -> Vec<u32> {
    let n = grid.n_cells();
    if step < config.grid_warmup || step == 0 {
        return grid.all_cells();
    }
    let mut c = grid.random_cells(n / 4, rng);
    let occ = grid.occupied_cells();
    if config.grid_each_occupied_once && occ.len() <= n / 4 {
        c.extend(occ);
    } else if !occ.is_empty() {
        c.extend((0..n / 4).map(|_| occ[rng.gen_range(0..occ.len())]));
    }
    c
}

/// The occupancy threshold as a density: `alpha_threshold / step_size`.
pub fn density_threshold(config: &FastConfig) -> f32 {
    config.grid_alpha_threshold / config.step_size
}

/// The density cut of the training grid at step `step` (0-based) of a run: the lower of the
/// threshold ([`density_threshold`]) and the grid's mean density, the mean held up to a floor
/// that rises linearly from 0 to the threshold over [`FastConfig::grid_cut_ramp`] steps (no
/// floor when that is 0: instant-ngp's and nerfacc's rule). Why the mean at all: early in
/// training every density is small, and the threshold alone would cull the whole box. Why a
/// floor: on the COLMAP tumbler with a learned background, whose box is mostly empty, the
/// mean (0.68) stood at a quarter of the threshold (2.69) after 300 s, so the grid kept the
/// faint haze that rays crossing the box to the background march through (89 samples a pixel
/// in a frame; with a ramp of 1,000 steps, 43; `docs/right-sizing.md`).
pub fn training_cut(config: &FastConfig, grid: &OccupancyGrid, step: u64) -> f32 {
    let threshold = density_threshold(config);
    let floor = match config.grid_cut_ramp {
        0 => 0.0,
        r => threshold * (step as f32 / r as f32).min(1.0),
    };
    grid.cut_with_floor(threshold, floor)
}

/// The march settings of a config, with or without jitter.
pub fn march_config(config: &FastConfig, jitter: bool) -> MarchConfig {
    MarchConfig {
        near: config.near,
        far: config.far,
        step: config.step_size,
        max_samples_per_ray: config.max_samples_per_ray,
        jitter,
    }
}

/// Adam's settings for the parts of [`FastField::params`]: the tables, the density network
/// and the colour network, then a learned background's tables and network (Instant-NGP's:
/// betas 0.9 and 0.99, eps 1e-15; weight decay on the networks only).
pub fn adam_configs(config: &FastConfig) -> Vec<AdamConfig> {
    let table = AdamConfig {
        lr: config.lr,
        beta1: 0.9,
        beta2: 0.99,
        eps: 1e-15,
        weight_decay: 0.0,
    };
    let net = AdamConfig {
        weight_decay: config.weight_decay,
        ..table
    };
    let mut c = vec![table, net, net];
    if config.learned_background {
        c.extend([table, net]);
    }
    c
}

/// The samples a training batch of rays `origins`, `dirs` (`[n, 3]`) trains on, before the
/// batch is cut to its sample cap: each ray marched through `grid` with jitter (one draw from
/// `rng` a ray, in ray order) and its densities evaluated in waves only as far as its
/// transmittance falls below half `early_stop` (the renderer's waves), then how many samples
/// each ray uses up to its early termination ([`packed_samples_used`]). Returns the samples
/// evaluated, their points `[m, 3]` and `used` `[n]`. Each ray's first `used` samples are
/// exactly those of marching every sample and evaluating every density (a test compares
/// them), while behind a ray's termination nothing is marched or evaluated: on the COLMAP
/// tumbler, whose box is half occupied, most of the density pass.
///
/// Errors: those of [`Marcher::new`] and of the field.
pub fn batch_samples(
    field: &FastField,
    grid: &OccupancyGrid,
    config: &FastConfig,
    origins: &[f32],
    dirs: &[f32],
    rng: &mut impl Rng,
    stages: &mut StageTimes,
) -> Result<(PackedSamples, Vec<f32>, Vec<u32>)> {
    let mut t = std::time::Instant::now();
    let mut marcher = Marcher::new(origins, dirs, grid, &march_config(config, true), rng)?;
    stages.lap("march", &mut t);
    let prefix = densities_in_waves(
        field,
        &mut marcher,
        origins,
        dirs,
        config.early_stop,
        false,
        stages,
    )?;
    let mut t = std::time::Instant::now();
    let s = prefix.samples;
    let points = points_packed(origins, dirs, &s.ray_indices, &s.t)?;
    let zeros = vec![0.0f32; 3 * s.total()];
    let used = packed_samples_used(
        &PackedInput::new(&s.ray_offsets, &prefix.sigma, &zeros, &s.deltas)
            .with_early_stop(config.early_stop),
    )?;
    stages.lap("waves: points and bookkeeping", &mut t);
    Ok((s, points, used))
}

/// Samples kept after the density pass: the first `used[r]` of each ray, with their points.
#[derive(Debug, Clone, Default)]
pub struct Kept {
    /// CSR offsets of the kept samples, `[rays + 1]`.
    pub offsets: Vec<u32>,
    /// Their `t`, `[m]`.
    pub t: Vec<f32>,
    /// Their deltas, `[m]`.
    pub deltas: Vec<f32>,
    /// Their rays, `[m]`.
    pub ray_of: Vec<u32>,
    /// Their points, `[m, 3]`.
    pub points: Vec<f32>,
    /// Their index in the marched samples, `[m]`.
    pub source: Vec<u32>,
}

/// Keeps the first `used[r]` samples of the first `used.len()` rays of `s`, whose points are
/// `points` `[s.total(), 3]`.
pub fn keep_used(s: &PackedSamples, points: &[f32], used: &[u32]) -> Kept {
    let rays = used.len().min(s.n_rays());
    let total: usize = used.iter().map(|&u| u as usize).sum();
    let mut k = Kept {
        offsets: Vec::with_capacity(rays + 1),
        t: Vec::with_capacity(total),
        deltas: Vec::with_capacity(total),
        ray_of: Vec::with_capacity(total),
        points: Vec::with_capacity(3 * total),
        source: Vec::with_capacity(total),
    };
    k.offsets.push(0);
    for r in 0..rays {
        let a = s.ray_offsets[r] as usize;
        let e = a + used[r] as usize;
        k.t.extend_from_slice(&s.t[a..e]);
        k.deltas.extend_from_slice(&s.deltas[a..e]);
        k.ray_of.extend(std::iter::repeat_n(r as u32, e - a));
        k.points.extend_from_slice(&points[3 * a..3 * e]);
        k.source.extend(a as u32..e as u32);
        k.offsets.push(k.t.len() as u32);
    }
    k
}

/// The density [`render_occupancy`] gives the cells the training grid keeps (above any
/// threshold, finite, and small enough that the mean over `512^3` cells stays finite).
const KEPT: f32 = 1e30;

/// A batch trains at most this many times `target_samples` samples.
const MAX_BATCH_FACTOR: usize = 4;

/// Cells per block of [`render_occupancy`]'s queries (bounds its memory: 8 points a cell).
const RENDER_GRID_BLOCK: usize = 1 << 15;

/// The occupancy grid to render a trained field with: the cells of the `training` grid (if
/// given), plus every cell whose density, queried afresh at one jittered point in each of its
/// 2 x 2 x 2 sub-cells (the largest of the 8 kept), exceeds `render_grid_margin` times the
/// training threshold (or the mean density, whichever is lower, as in training); the occupied
/// set is then dilated by `render_grid_dilation` cells ([`OccupancyGrid::dilate`]).
///
/// Why not the training grid alone: it is updated from a quarter of the cells every
/// `grid_every` steps with one point each, so it lags the field. On the built-in scene after
/// 240 steps, marching densely through every cell, 18,670 samples above the threshold lay in
/// cells it had culled (the largest sample weight among them 0.13). Why not a lower margin:
/// a cell the training grid culls is never trained, and the field drifts there to a faint fog
/// below the threshold; a render grid that kept it (margin 0.25 was tried) shows that fog as
/// a brown haze over lego's black background and costs PSNR and time.
pub fn render_occupancy(
    field: &FastField,
    config: &FastConfig,
    training: Option<&OccupancyGrid>,
    seed: u64,
) -> Result<OccupancyGrid> {
    let mut grid = new_occupancy_grid(config)?;
    let n = grid.n_cells();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut maxima = vec![0.0f32; n];
    for start in (0..n).step_by(RENDER_GRID_BLOCK) {
        let cells: Vec<u32> = (start as u32..(start + RENDER_GRID_BLOCK).min(n) as u32).collect();
        let pos = grid.stratified_positions(&cells, 2, &mut rng)?;
        let sigma = field.density(&pos)?;
        for (c, s) in cells.iter().zip(sigma.chunks(8)) {
            maxima[*c as usize] = s.iter().copied().fold(0.0, f32::max);
        }
    }
    if let Some(t) = training {
        if t.n_cells() != n {
            return Err(Error::config(
                "training grid",
                "of the config's resolution",
                t.resolution(),
            ));
        }
        for c in t.occupied_cells() {
            maxima[c as usize] = KEPT;
        }
    }
    let all = grid.all_cells();
    grid.update(&maxima, &all, 0.0)?;
    grid.refresh_occupancy(config.render_grid_margin * density_threshold(config))?;
    grid.dilate(config.render_grid_dilation);
    Ok(grid)
}

impl FastTrainer {
    /// A fresh run on the training split.
    pub fn new(config: FastConfig, train: &scene::Split) -> Result<Self> {
        let field = FastField::new(&config)?;
        let grid = new_occupancy_grid(&config)?;
        Self::from_parts(config, field, None, grid, 0, train)
    }

    /// A run from its parts (a checkpoint's): `adams` `None` starts fresh optimisers.
    pub fn from_parts(
        config: FastConfig,
        field: FastField,
        adams: Option<Vec<Adam>>,
        grid: OccupancyGrid,
        step: u64,
        train: &scene::Split,
    ) -> Result<Self> {
        config.validate()?;
        let rays = TrainRays::from_split(train)?;
        if rays.is_empty() {
            return Err(Error::config("training views", "at least one pixel", 0));
        }
        let grads = field.zero_grads();
        let p = field.params();
        let adams = match adams {
            Some(a) => {
                if a.len() != p.len() || a.iter().zip(&p).any(|(a, p)| a.m.len() != p.len()) {
                    return Err(Error::config(
                        "optimisers",
                        "one per parameter part, of its size",
                        a.len(),
                    ));
                }
                a
            }
            None => {
                let c = adam_configs(&config);
                // The tables' moments on huge pages, like the tables (fewer TLB misses).
                let (m, v) = (
                    encoding::huge_page_buffer(p[0].len()),
                    encoding::huge_page_buffer(p[0].len()),
                );
                let mut a = vec![Adam::from_state(c[0], m, v, 0)?];
                for (c, p) in c.iter().zip(&p).skip(1) {
                    a.push(Adam::new(*c, p.len())?);
                }
                a
            }
        };
        Ok(FastTrainer {
            batch_rays: config.initial_rays,
            config,
            field,
            adams,
            grads,
            grid,
            rays,
            step,
            control: StepControl::default(),
            cache: FastCache::default(),
            background_cache: BackgroundCache::default(),
            stages: StageTimes::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &FastConfig {
        &self.config
    }

    /// The field.
    pub fn field(&self) -> &FastField {
        &self.field
    }

    /// The occupancy grid.
    pub fn occupancy(&self) -> &OccupancyGrid {
        &self.grid
    }

    step_control_methods!(
        "The optimisers of the tables, the density network and the colour network (and of a \
         learned background's tables and network)."
    );

    /// Whether every parameter is finite (checked before a checkpoint is written).
    pub fn params_finite(&self) -> bool {
        all_finite(&self.field.params())
    }

    /// The parameters, optimiser state and occupancy grid now.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot::take(
            self.step,
            &self.field.params(),
            &self.adams,
            Some(&self.grid),
        )
    }

    /// Goes back to the parameters, optimiser state and occupancy grid of `snapshot`, keeping
    /// the step count and the learning-rate scale.
    pub fn restore(&mut self, snapshot: &Snapshot) -> Result<()> {
        snapshot.put_back(&mut self.field.params_mut(), &mut self.adams)?;
        if let Some(g) = snapshot.grid() {
            self.grid = g.clone();
        }
        Ok(())
    }

    /// Sets the transparency `1 - alpha` of every training pixel (needed by a random
    /// [`FastConfig::background`]; the split's own is [`scene::Split::transparency`]).
    pub fn set_transparency(&mut self, transparency: Vec<f32>) -> Result<()> {
        self.rays.set_transparency(transparency)
    }

    /// Rays the next batch will have.
    pub fn batch_rays(&self) -> usize {
        self.batch_rays
    }

    /// Sets the rays of the next batch (a checkpoint's), in `1..=max_rays`.
    pub fn set_batch_rays(&mut self, rays: usize) -> Result<()> {
        if !(1..=self.config.max_rays).contains(&rays) {
            return Err(Error::config("batch_rays", "in 1..=max_rays", rays));
        }
        self.batch_rays = rays;
        Ok(())
    }

    /// The grid to render the field with now ([`render_occupancy`] with the config's margin
    /// and dilation; its jitter drawn from the seed and step).
    pub fn render_grid(&self) -> Result<OccupancyGrid> {
        render_occupancy(
            &self.field,
            &self.config,
            Some(&self.grid),
            self.config.seed ^ self.step.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        )
    }

    fn rng_for(&self, step: u64, stream: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        rng.set_stream(2 * step + stream);
        rng
    }

    /// Updates the occupancy grid from the field's densities at the cells
    /// [`occupancy_query_cells`] chooses (`grid_queries` jittered points per cell, the largest
    /// density kept), then marks the cells above [`training_cut`] occupied.
    pub fn update_occupancy(&mut self) -> Result<()> {
        let mut rng = self.rng_for(self.step, 1);
        let cells = occupancy_query_cells(&self.config, &self.grid, self.step, &mut rng);
        let k = self.config.grid_queries;
        let pos = self.grid.jittered_positions_k(&cells, k, &mut rng)?;
        let sigma = self.field.density(&pos)?;
        self.grid
            .update_k(&sigma, &cells, k, self.config.grid_decay)?;
        let cut = training_cut(&self.config, &self.grid, self.step);
        self.grid.refresh_occupancy_above(cut)?;
        Ok(())
    }

    /// One training step: (every `grid_every` steps, an occupancy update first) draw
    /// `batch_rays` rays uniformly over all training pixels, march them through the
    /// occupancy grid with jitter, find each ray's early-termination point from the densities
    /// alone, then forward, composite, backpropagate the batch MSE and take one Adam step on
    /// the tables and both networks. The next batch's ray count is scaled so that its samples
    /// approach `target_samples`.
    ///
    /// Errors: [`Error::NonFinite`] if the loss or a gradient is not finite (the parameters are
    /// left as they were).
    /// Wall time per stage of the steps taken so far by this trainer (not saved in
    /// checkpoints): the per-stage profile of the fast preset on this CPU and kernel path.
    pub fn stage_times(&self) -> &StageTimes {
        &self.stages
    }

    /// One training step; see the module docs. Each stage's wall time is added to
    /// [`FastTrainer::stage_times`].
    pub fn step(&mut self) -> Result<FastStepStats> {
        let mut t = std::time::Instant::now();
        if self.step.is_multiple_of(self.config.grid_every) {
            self.update_occupancy()?;
        }
        self.stages.lap("occupancy update", &mut t);
        let mut rng = self.rng_for(self.step, 0);
        let b = self.batch_rays;
        let total = self.rays.len();
        let mut origins = vec![0.0f32; 3 * b];
        let mut dirs = vec![0.0f32; 3 * b];
        let mut target = vec![0.0f32; 3 * b];
        let transparency = match (self.config.background.is_random(), self.rays.transparency()) {
            (false, _) => None,
            (true, Some(t)) => Some(t),
            (true, None) => {
                return Err(Error::config(
                    "random_background",
                    "the training pixels' transparency (FastTrainer::set_transparency)",
                    "none",
                ))
            }
        };
        let mut ray_bg = vec![0.0f32; if transparency.is_some() { 3 * b } else { 0 }];
        for r in 0..b {
            let i = rng.gen_range(0..total);
            let (o, d, c) = self.rays.ray(i);
            origins[3 * r..3 * r + 3].copy_from_slice(o);
            dirs[3 * r..3 * r + 3].copy_from_slice(d);
            target[3 * r..3 * r + 3].copy_from_slice(c);
            if let Some(t) = transparency {
                // c = premultiplied + (1 - a) bg, with bg uniform in [0, 1]^3 for this ray.
                for k in 0..3 {
                    let bg: f32 = rng.gen();
                    ray_bg[3 * r + k] = bg;
                    target[3 * r + k] += t[i] * bg;
                }
            }
        }
        self.stages.lap("batch of rays", &mut t);
        let (marched, points, used) = batch_samples(
            &self.field,
            &self.grid,
            &self.config,
            &origins,
            &dirs,
            &mut rng,
            &mut self.stages,
        )?;
        t = std::time::Instant::now();
        // A batch never trains more than MAX_BATCH_FACTOR x target_samples samples: the rays
        // past that are dropped (early in training, before the grid has culled anything and
        // before densities stop rays, 2,048 rays can hold a million samples).
        let cap = MAX_BATCH_FACTOR * self.config.target_samples;
        let mut b = b;
        let mut acc = 0usize;
        for (r, &u) in used.iter().enumerate() {
            if r > 0 && acc + u as usize > cap {
                b = r;
                break;
            }
            acc += u as usize;
        }
        let mut kept = keep_used(&marched, &points, &used[..b]);
        drop(points);
        let m = kept.t.len();
        // The sparsity loss's points (uniform over the culled cells, or over the box without
        // `sparsity_in_culled_cells`) go through the same forward and backward after the ray
        // samples, as samples of ray 0 whose colours nothing uses.
        let n_extra = if self.config.sparsity > 0.0 {
            self.config.sparsity_points
        } else {
            0
        };
        let extra = if self.config.sparsity_in_culled_cells {
            let cells = self.grid.random_empty_cells(n_extra, &mut rng);
            kept.points
                .extend(self.grid.jittered_positions(&cells, &mut rng)?);
            cells.len()
        } else {
            let (lo, hi) = (self.config.aabb.min(), self.config.aabb.max());
            for _ in 0..n_extra {
                kept.points
                    .extend((0..3).map(|k| lo[k] + (hi[k] - lo[k]) * rng.gen::<f32>()));
            }
            n_extra
        };
        kept.ray_of.resize(m + extra, 0);
        let (dirs, target) = (&dirs[..3 * b], &target[..3 * b]);

        self.stages.lap("early stop + keep used", &mut t);
        let ray_sh = self.field.direction_encoding(dirs)?;
        self.grads.zero();
        self.stages.lap("directions + zero grads", &mut t);
        self.field
            .forward_train(&kept.points, &ray_sh, &kept.ray_of, &mut self.cache)?;
        self.stages.lap("field forward", &mut t);
        if let Some(bg) = self.field.background() {
            ray_bg = bg.forward_train(dirs, &mut self.background_cache)?;
        }
        let mut input = PackedInput::new(
            &kept.offsets,
            &self.cache.sigma()[..m],
            &self.cache.rgb()[..3 * m],
            &kept.deltas,
        )
        .with_background(self.config.background.rgb());
        if transparency.is_some() || self.field.background().is_some() {
            input = input.with_ray_backgrounds(&ray_bg[..3 * b]);
        }
        let mut rgb = vec![0.0f32; 3 * b];
        let mut opacity = vec![0.0f32; b];
        composite_packed_into(&input, &mut rgb, None, &mut opacity, None)?;
        let norm = 1.0 / (3 * b) as f64;
        let mut sse = 0.0f64;
        let d_rgb: Vec<f32> = rgb
            .iter()
            .zip(target)
            .map(|(&p, &y)| {
                let e = p as f64 - y as f64;
                sse += e * e;
                (2.0 * e * norm) as f32
            })
            .collect();
        let mut d_sigma = vec![0.0f32; m + extra];
        let mut d_rgbs = vec![0.0f32; 3 * (m + extra)];
        let mut distortion_sum = 0.0f64;
        composite_packed_backward_into(
            &input,
            &CompositeGrads::rgb(&d_rgb),
            &mut d_sigma[..m],
            &mut d_rgbs[..3 * m],
        )?;
        if self.config.distortion > 0.0 {
            let w = self.config.distortion_at(self.step)
                / (b as f64 * diagonal(&self.config.aabb) as f64);
            let input = input.with_t(&kept.t);
            let per_ray =
                distortion_packed_backward_into(&input, &vec![w as f32; b], &mut d_sigma[..m])?;
            distortion_sum += per_ray.iter().map(|&l| l as f64).sum::<f64>() * w;
        }
        let mut sparsity = 0.0f64;
        if extra > 0 {
            let w = self.config.sparsity_at(self.step);
            sparsity = w * opacity_sparsity_backward_into(
                &self.cache.sigma()[m..],
                self.config.step_size,
                w as f32,
                &mut d_sigma[m..],
            )?;
        }
        self.stages.lap("compositing + backward", &mut t);
        self.field
            .backward(&d_sigma, &d_rgbs, &mut self.cache, &mut self.grads)?;
        if let (Some(bg), [d_tables, d_net]) =
            (self.field.background(), &mut self.grads.background[..])
        {
            bg.backward(
                &background_grad(&d_rgb, &opacity),
                &mut self.background_cache,
                d_tables,
                d_net,
            )?;
        }
        self.stages.lap("field backward", &mut t);
        let loss = self.control.loss(self.step + 1, sse * norm);
        check_step(loss, self.grads.all_finite(), self.step + 1)?;
        self.stages.lap("finite check", &mut t);
        let lr = self.control.lr(self.config.lr_at(self.step));
        for ((adam, p), g) in self
            .adams
            .iter_mut()
            .zip(self.field.params_mut())
            .zip(self.grads.parts())
        {
            adam.config.lr = lr;
            adam.step(p, g)?;
        }
        self.stages.lap("Adam", &mut t);
        self.stages.count_call();
        self.step += 1;
        // nerfacc: rays *= target / samples, here bounded to [64, max_rays]
        let scaled = (b as f64 * self.config.target_samples as f64 / m.max(1) as f64) as usize;
        self.batch_rays = scaled.clamp(64.min(self.config.max_rays), self.config.max_rays);
        Ok(FastStepStats {
            step: self.step,
            loss,
            psnr: metrics::psnr_from_mse(loss).unwrap_or(f64::NAN),
            rays: b,
            marched: marched.total(),
            samples: m,
            occupied: self.grid.occupied_fraction(),
            distortion: distortion_sum,
            sparsity,
        })
    }

    /// Gives the parts back: config, field, optimisers, occupancy grid, step.
    pub fn into_parts(self) -> (FastConfig, FastField, Vec<Adam>, OccupancyGrid, u64) {
        (self.config, self.field, self.adams, self.grid, self.step)
    }
}
