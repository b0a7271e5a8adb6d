//! Training: rays drawn uniformly over all training pixels, stratified samples, MSE, Adam, with
//! the batch run in chunks of rays whose gradients accumulate (memory of one chunk).

use mlp::{Adam, AdamConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{points_into, stratified, Bounds, Mode};
use volume::{composite_backward_into, composite_into, CompositeGrads, CompositeInput};

use crate::config::NerfConfig;
use crate::error::{Error, Result};
use crate::field::{FieldGrads, RadianceField, Workspace};

/// The training rays: every pixel of every training view, with its colour.
#[derive(Debug, Clone)]
pub struct TrainRays {
    /// Ray origins per view `[views, 3]` (the camera centres).
    origins: Vec<f32>,
    /// Unit directions of every pixel, `[views * pixels, 3]`, view-major, image order.
    directions: Vec<f32>,
    /// Colours of every pixel, `[views * pixels, 3]`.
    colours: Vec<f32>,
    /// Pixels per view.
    pixels: usize,
    /// The transparency `1 - alpha` of every pixel, `[views * pixels]`, when known (for
    /// training on random backgrounds; the colours are then composited on black).
    transparency: Option<Vec<f32>>,
}

impl TrainRays {
    /// The rays of a split (pixel-centre rays; the split's distortion applied when it has one).
    pub fn from_split(split: &scene::Split) -> Result<Self> {
        let pixels = split.pixels_per_image();
        let mut origins = Vec::with_capacity(3 * split.len());
        let mut directions = Vec::with_capacity(3 * pixels * split.len());
        for view in 0..split.len() {
            let rays = split.image_rays(view)?;
            origins.extend_from_slice(&rays.origins[..3]);
            directions.extend_from_slice(&rays.directions);
        }
        Ok(TrainRays {
            origins,
            directions,
            colours: split.images().to_vec(),
            pixels,
            transparency: None,
        })
    }

    /// Sets the transparency `1 - alpha` of every pixel, `[views * pixels]` in `[0, 1]` (see
    /// [`scene::Split::transparency`]); the colours must be the ones composited on black.
    pub fn set_transparency(&mut self, transparency: Vec<f32>) -> Result<()> {
        if transparency.len() != self.len() {
            return Err(Error::config(
                "transparency",
                "one value per training pixel",
                transparency.len(),
            ));
        }
        if let Some(v) = transparency.iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return Err(Error::config("transparency", "in [0, 1]", v));
        }
        self.transparency = Some(transparency);
        Ok(())
    }

    /// The transparency of every pixel, if set.
    pub fn transparency(&self) -> Option<&[f32]> {
        self.transparency.as_deref()
    }

    /// Number of rays (pixels of all views).
    pub fn len(&self) -> usize {
        self.colours.len() / 3
    }

    /// Whether there are no rays.
    pub fn is_empty(&self) -> bool {
        self.colours.is_empty()
    }

    /// Origin, unit direction and colour of ray `i` (`< len()`), each `[3]`.
    pub(crate) fn ray(&self, i: usize) -> (&[f32], &[f32], &[f32]) {
        let view = i / self.pixels;
        (
            &self.origins[3 * view..3 * view + 3],
            &self.directions[3 * i..3 * i + 3],
            &self.colours[3 * i..3 * i + 3],
        )
    }
}

/// The checks before a step's optimiser update: [`Error::NonFinite`] if the `loss` is not
/// finite or not every gradient is (`grads_finite`), naming `step` (1-based).
pub(crate) fn check_step(loss: f64, grads_finite: bool, step: u64) -> Result<()> {
    if !loss.is_finite() {
        return Err(Error::NonFinite { what: "loss", step });
    }
    if !grads_finite {
        return Err(Error::NonFinite {
            what: "gradient",
            step,
        });
    }
    Ok(())
}

/// The parameters and optimiser state of a run at one step, copied out, to go back to when
/// its steps keep failing ([`Trainer::restore`], [`crate::fast::FastTrainer::restore`]; the
/// policy is [`mlp::StepGuard`]'s).
#[derive(Debug, Clone)]
pub struct Snapshot {
    step: u64,
    params: Vec<Vec<f32>>,
    adams: Vec<Adam>,
    grid: Option<sampling::OccupancyGrid>,
}

impl Snapshot {
    /// A copy of `params` and `adams` at `step` (and the occupancy grid of a fast run).
    pub(crate) fn take(
        step: u64,
        params: &[&[f32]],
        adams: &[Adam],
        grid: Option<&sampling::OccupancyGrid>,
    ) -> Self {
        Snapshot {
            step,
            params: params.iter().map(|p| p.to_vec()).collect(),
            adams: adams.to_vec(),
            grid: grid.cloned(),
        }
    }

    /// Copies the parameters and the optimisers' moments and step counts back (into the
    /// existing buffers: the tables keep their huge pages); the learning rates are left as
    /// the run has them now.
    pub(crate) fn put_back(&self, params: &mut [&mut [f32]], adams: &mut [Adam]) -> Result<()> {
        if params.len() != self.params.len() || adams.len() != self.adams.len() {
            return Err(Error::config(
                "snapshot",
                "taken from this run",
                params.len(),
            ));
        }
        for (dst, src) in params.iter_mut().zip(&self.params) {
            if dst.len() != src.len() {
                return Err(Error::config("snapshot", "taken from this run", src.len()));
            }
        }
        for (dst, src) in params.iter_mut().zip(&self.params) {
            dst.copy_from_slice(src);
        }
        for (dst, src) in adams.iter_mut().zip(&self.adams) {
            dst.m.copy_from_slice(&src.m);
            dst.v.copy_from_slice(&src.v);
            dst.t = src.t;
        }
        Ok(())
    }

    /// The step the snapshot was taken at.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The occupancy grid of a fast run's snapshot.
    pub(crate) fn grid(&self) -> Option<&sampling::OccupancyGrid> {
        self.grid.as_ref()
    }
}

/// Whether every value of every buffer is finite.
pub(crate) fn all_finite(params: &[&[f32]]) -> bool {
    use rayon::prelude::*;
    params.iter().all(|p| p.par_iter().all(|v| v.is_finite()))
}

/// The methods both trainers have over their `adams` (one optimiser a parameter part), `step: u64` and
/// `control: StepControl` fields: the optimisers, the step count, the learning-rate factor a
/// guard sets, and the NaN-injection test hook. `$adams` documents `adams()`.
macro_rules! step_control_methods {
    ($adams:literal) => {
        #[doc = $adams]
        pub fn adams(&self) -> &[Adam] {
            &self.adams
        }

        /// Steps taken so far.
        pub fn step_count(&self) -> u64 {
            self.step
        }

        /// Passes over the next step without training (after it failed: the parameters are as
        /// they were; the step after draws a new batch).
        pub fn skip_step(&mut self) {
            self.step += 1;
        }

        /// The factor on the configured learning rate (1 unless a guard lowered it).
        pub fn lr_scale(&self) -> f64 {
            self.control.lr_scale()
        }

        /// Sets the factor on the configured learning rate, in (0, 1].
        pub fn set_lr_scale(&mut self, scale: f64) -> Result<()> {
            self.control.set_lr_scale(scale)
        }

        /// Test hook: the loss of these 1-based steps is taken as NaN (to exercise the guards
        /// of the training loops; the CLI's hidden `--inject-nan-steps`).
        #[doc(hidden)]
        pub fn inject_nan_loss_at(&mut self, steps: Vec<u64>) {
            self.control.inject_nan_loss_at(steps);
        }
    };
}
pub(crate) use step_control_methods;

/// What a training loop's guard sets on a trainer, shared by both trainers: the factor on
/// the configured learning rate, and the fault-injection hook for tests of the loops' guards
/// (the loss of the listed 1-based steps is replaced by NaN before the pre-update check).
#[derive(Debug, Clone)]
pub(crate) struct StepControl {
    lr_scale: f64,
    nan_steps: Vec<u64>,
}

impl Default for StepControl {
    fn default() -> Self {
        StepControl {
            lr_scale: 1.0,
            nan_steps: Vec::new(),
        }
    }
}

impl StepControl {
    /// The loss a step reports: NaN at an injected step.
    pub(crate) fn loss(&self, step: u64, loss: f64) -> f64 {
        if self.nan_steps.contains(&step) {
            f64::NAN
        } else {
            loss
        }
    }

    /// The learning rate to use for the configured `lr`.
    pub(crate) fn lr(&self, lr: f32) -> f32 {
        (lr as f64 * self.lr_scale) as f32
    }

    pub(crate) fn lr_scale(&self) -> f64 {
        self.lr_scale
    }

    /// Sets the factor, in (0, 1].
    pub(crate) fn set_lr_scale(&mut self, scale: f64) -> Result<()> {
        if !(scale > 0.0 && scale <= 1.0) {
            return Err(Error::config("learning-rate scale", "in (0, 1]", scale));
        }
        self.lr_scale = scale;
        Ok(())
    }

    pub(crate) fn inject_nan_loss_at(&mut self, steps: Vec<u64>) {
        self.nan_steps = steps;
    }
}

/// What one step measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStats {
    /// The step just taken (1-based: the number of steps taken so far).
    pub step: u64,
    /// Mean squared error of the batch (over rays and channels).
    pub loss: f64,
    /// `-10 log10(loss)`.
    pub psnr: f64,
}

/// A training run's state: the field, its optimisers and the step count.
#[derive(Debug, Clone)]
pub struct Trainer {
    config: NerfConfig,
    field: RadianceField,
    adams: [Adam; 3],
    grads: FieldGrads,
    ws: Workspace,
    rays: TrainRays,
    step: u64,
    control: StepControl,
    scratch: Scratch,
}

#[derive(Debug, Clone, Default)]
struct Scratch {
    origins: Vec<f32>,
    dirs: Vec<f32>,
    target: Vec<f32>,
    points: Vec<f32>,
    rgb: Vec<f32>,
    opacity: Vec<f32>,
    d_rgb: Vec<f32>,
    d_sigma: Vec<f32>,
    d_rgbs: Vec<f32>,
}

fn resize(v: &mut Vec<f32>, n: usize) {
    if v.len() != n {
        v.resize(n, 0.0);
    }
}

impl Trainer {
    /// A fresh run on the training split.
    pub fn new(config: NerfConfig, train: &scene::Split) -> Result<Self> {
        config.validate()?;
        let field = RadianceField::new(&config.model)?;
        let adam = |n: usize| Adam::new(AdamConfig::with_lr(config.train.lr), n);
        let adams = [
            adam(field.networks()[0].1.num_params())?,
            adam(field.networks()[1].1.num_params())?,
            adam(field.networks()[2].1.num_params())?,
        ];
        Self::from_parts(config, field, adams, 0, train)
    }

    /// A run from saved parts (see [`crate::checkpoint`]).
    pub fn from_parts(
        config: NerfConfig,
        field: RadianceField,
        adams: [Adam; 3],
        step: u64,
        train: &scene::Split,
    ) -> Result<Self> {
        config.validate()?;
        if train.is_empty() {
            return Err(Error::config("training split", "at least one view", 0));
        }
        let grads = field.zero_grads();
        Ok(Trainer {
            config,
            field,
            adams,
            grads,
            ws: Workspace::default(),
            rays: TrainRays::from_split(train)?,
            step,
            control: StepControl::default(),
            scratch: Scratch::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NerfConfig {
        &self.config
    }

    /// The field being trained.
    pub fn field(&self) -> &RadianceField {
        &self.field
    }

    step_control_methods!("The optimisers of the trunk, head and colour networks.");

    /// Whether every parameter is finite (checked before a checkpoint is written).
    pub fn params_finite(&self) -> bool {
        let nets = self.field.networks();
        all_finite(&nets.map(|(_, n)| n.params()))
    }

    /// The parameters and optimiser state now.
    pub fn snapshot(&self) -> Snapshot {
        let nets = self.field.networks();
        Snapshot::take(self.step, &nets.map(|(_, n)| n.params()), &self.adams, None)
    }

    /// Goes back to the parameters and optimiser state of `snapshot`, keeping the step count
    /// and the learning-rate scale.
    pub fn restore(&mut self, snapshot: &Snapshot) -> Result<()> {
        snapshot.put_back(&mut self.field.params_mut(), &mut self.adams)
    }

    /// Bytes of the chunk workspace (the forward caches and gradient buffers of one chunk).
    pub fn workspace_bytes(&self) -> usize {
        self.ws.bytes()
    }

    /// The random generator of step `step` (0-based): stream `step` of the run's seed, so any
    /// step's draws are known without replaying the earlier ones.
    fn rng_for(&self, step: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.train.seed);
        rng.set_stream(step);
        rng
    }

    /// One training step: draw `batch_rays` rays uniformly over all training pixels, jittered
    /// stratified samples, render in chunks of `chunk_rays` accumulating the gradient of the
    /// batch MSE, then one Adam step on every network.
    ///
    /// Errors: [`Error::NonFinite`] if the loss or a gradient is not finite (the parameters are
    /// left as they were).
    pub fn step(&mut self) -> Result<StepStats> {
        let tc = self.config.train.clone();
        let rc = self.config.render.clone();
        let b = tc.batch_rays;
        let s = rc.samples;
        let mut rng = self.rng_for(self.step);
        let total = self.rays.len();
        let sc = &mut self.scratch;
        resize(&mut sc.origins, 3 * b);
        resize(&mut sc.dirs, 3 * b);
        resize(&mut sc.target, 3 * b);
        for r in 0..b {
            let i = rng.gen_range(0..total);
            let view = i / self.rays.pixels;
            sc.origins[3 * r..3 * r + 3]
                .copy_from_slice(&self.rays.origins[3 * view..3 * view + 3]);
            sc.dirs[3 * r..3 * r + 3].copy_from_slice(&self.rays.directions[3 * i..3 * i + 3]);
            sc.target[3 * r..3 * r + 3].copy_from_slice(&self.rays.colours[3 * i..3 * i + 3]);
        }
        let samples = stratified(
            b,
            Bounds::global(rc.near, rc.far),
            s,
            Mode::Jitter,
            &mut rng,
        )?;
        self.grads.zero();
        let norm = 1.0 / (3 * b) as f64;
        let mut sse = 0.0f64;
        let mut r0 = 0;
        while r0 < b {
            let r1 = (r0 + tc.chunk_rays).min(b);
            let c = r1 - r0;
            let m = c * s;
            resize(&mut sc.points, 3 * m);
            let o = &sc.origins[3 * r0..3 * r1];
            let d = &sc.dirs[3 * r0..3 * r1];
            let t = &samples.t[r0 * s..r1 * s];
            let deltas = &samples.deltas[r0 * s..r1 * s];
            points_into(o, d, t, s, &mut sc.points)?;
            self.field.forward_train(&sc.points, d, s, &mut self.ws)?;
            let input = CompositeInput::new(s, self.ws.sigma(), self.ws.rgb(), deltas)
                .with_background(rc.background.rgb());
            resize(&mut sc.rgb, 3 * c);
            resize(&mut sc.opacity, c);
            composite_into(&input, &mut sc.rgb, None, &mut sc.opacity)?;
            resize(&mut sc.d_rgb, 3 * c);
            for ((g, &p), &y) in sc
                .d_rgb
                .iter_mut()
                .zip(&sc.rgb)
                .zip(&sc.target[3 * r0..3 * r1])
            {
                let e = p as f64 - y as f64;
                sse += e * e;
                *g = (2.0 * e * norm) as f32;
            }
            resize(&mut sc.d_sigma, m);
            resize(&mut sc.d_rgbs, 3 * m);
            composite_backward_into(
                &input,
                &CompositeGrads::rgb(&sc.d_rgb),
                &mut sc.d_sigma,
                &mut sc.d_rgbs,
            )?;
            self.field
                .backward(&sc.d_sigma, &sc.d_rgbs, &mut self.ws, &mut self.grads)?;
            r0 = r1;
        }
        let loss = self.control.loss(self.step + 1, sse * norm);
        check_step(loss, self.grads.all_finite(), self.step + 1)?;
        let lr = self.control.lr(tc.lr_at(self.step));
        let params = self.field.params_mut();
        for ((adam, p), g) in self.adams.iter_mut().zip(params).zip(self.grads.parts()) {
            adam.config.lr = lr;
            adam.step(p, g)?;
        }
        self.step += 1;
        Ok(StepStats {
            step: self.step,
            loss,
            psnr: metrics::psnr_from_mse(loss).unwrap_or(f64::NAN),
        })
    }

    /// Gives the parts back: config, field, optimisers, step.
    pub fn into_parts(self) -> (NerfConfig, RadianceField, [Adam; 3], u64) {
        (self.config, self.field, self.adams, self.step)
    }
}
