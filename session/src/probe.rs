//! Probes of a run's health: the collapse probe of a NeRF (a fixed set of training rays whose
//! opacities tell dead or saturated densities), the saturation verdict of a 2D field, and the
//! density liveness of a fresh spec model with its reseeding.

use anyhow::{bail, Result};
use nerf::{NerfConfig, Trainer};

/// Opacity below which a ray is taken to show only the background.
const DEAD_OPACITY: f32 = 0.01;
/// Opacity above which a ray is taken to be fully opaque.
const SATURATED_OPACITY: f32 = 0.99;
/// How far (largest channel difference) a pixel must be from the background colour to count
/// as foreground.
const FOREGROUND_DIFFERENCE: f32 = 0.05;

/// A fixed set of training rays and their colours, rendered now and then to see whether the
/// densities have collapsed: all dead (every ray shows only the background, the all-black or
/// all-white NeRF) or all saturated (every ray opaque, although many training pixels show the
/// background: fog filling the volume).
pub struct CollapseProbe {
    rays: camera::Rays,
    foreground: f64,
}

impl CollapseProbe {
    /// `per_view` evenly spaced pixels of each of up to 8 evenly spaced training views.
    pub fn new(train: &scene::Split, background: [f32; 3], per_view: usize) -> Result<Self> {
        let mut rays = camera::Rays::new();
        let mut fg = 0usize;
        let mut n = 0usize;
        for view in probe_views(train.len()) {
            let all = train.image_rays(view)?;
            let image = train.image(view);
            let pixels = image.len() / 3;
            let step = (pixels / per_view.max(1)).max(1);
            for p in (step / 2..pixels).step_by(step).take(per_view) {
                rays.origins
                    .extend_from_slice(&all.origins[3 * p..3 * p + 3]);
                rays.directions
                    .extend_from_slice(&all.directions[3 * p..3 * p + 3]);
                let c = &image[3 * p..3 * p + 3];
                let far = (0..3).any(|i| (c[i] - background[i]).abs() > FOREGROUND_DIFFERENCE);
                fg += usize::from(far);
                n += 1;
            }
        }
        Ok(CollapseProbe {
            rays,
            foreground: fg as f64 / n.max(1) as f64,
        })
    }

    /// Renders the probe with `model` and says, in words with the likely fix, whether its
    /// densities have collapsed at `step`.
    pub fn check(&self, model: &nerf::Model, step: u64) -> Result<Option<String>> {
        let r = model.render_rays(&self.rays, &mut |_, _| {})?;
        let n = r.opacity.len().max(1) as f64;
        let mean = r.opacity.iter().map(|&a| a as f64).sum::<f64>() / n;
        let dead = r.opacity.iter().filter(|&&a| a < DEAD_OPACITY).count() as f64 / n;
        let opaque = r.opacity.iter().filter(|&&a| a > SATURATED_OPACITY).count() as f64 / n;
        let fix = match model {
            nerf::Model::Spec { field, .. }
                if field.config().density == nerf::DensityActivation::Relu =>
            {
                "--density softplus, another --seed, or a smaller --lr"
            }
            nerf::Model::Spec { .. } => "a smaller --lr or another --seed",
            nerf::Model::Fast { .. } => {
                "a smaller --lr (1e-2 to 3e-2 is the fast preset's safe range: \
                 docs/stability.md) or another --seed"
            }
        };
        Ok(collapse_verdict(
            mean,
            dead,
            opaque,
            self.foreground,
            step,
            fix,
        ))
    }
}

/// The words for a probe's opacities (`mean`, the fractions of `dead` and `opaque` rays) given
/// the `foreground` fraction of its pixels, with the likely `fix` of a dead collapse, or `None`
/// if it has not collapsed.
pub fn collapse_verdict(
    mean: f64,
    dead: f64,
    opaque: f64,
    foreground: f64,
    step: u64,
    fix: &str,
) -> Option<String> {
    if dead >= 0.999 && foreground > 0.02 {
        return Some(format!(
            "the densities have collapsed at step {step}: every probe ray renders only the \
             background (mean opacity {mean:.4}) although {:.0}% of the training pixels show \
             the object (the all-black or all-white NeRF): the densities are dead and get \
             no gradient; likely fix: {fix}",
            100.0 * foreground
        ));
    }
    if opaque >= 0.999 && foreground < 0.9 {
        return Some(format!(
            "the densities have saturated at step {step}: every probe ray is opaque (mean \
             opacity {mean:.4}) although {:.0}% of the training pixels show the background: \
             the model fills the volume with fog; likely fix: a smaller --lr, or check --near \
             and --far and the data's background",
            100.0 * (1.0 - foreground)
        ));
    }
    None
}

/// Fraction of a 2D field's output values within this of 0 or 1 for them to count as
/// saturated (the sigmoid's slope there is below 0.005).
const SATURATED_OUTPUT: f32 = 0.005;

/// Whether a 2D field's reconstruction has saturated: most of its values sit at 0 or 1 (where
/// the output sigmoid passes no gradient) while the target's do not. Returns the words with the
/// likely fix, or `None`.
pub fn saturation_verdict(recon: &[f32], target: &[f32], step: u64) -> Option<String> {
    let sat = |v: &[f32]| {
        v.iter()
            .filter(|&&x| !(SATURATED_OUTPUT..=1.0 - SATURATED_OUTPUT).contains(&x))
            .count() as f64
            / v.len().max(1) as f64
    };
    let (r, t) = (sat(recon), sat(target));
    (r > 0.9 && r > t + 0.5).then(|| {
        format!(
            "the output has saturated at step {step}: {:.0}% of the reconstruction's values \
             are pinned at 0 or 1 (the target has {:.0}%), where the sigmoid passes no \
             gradient, so training has stalled; likely fix: a smaller --lr",
            100.0 * r,
            100.0 * t
        )
    })
}

/// The views a probe takes its rays from: up to 8, spread evenly over the split's `len` views.
pub fn probe_views(len: usize) -> impl Iterator<Item = usize> {
    let views = len.min(8);
    (0..views).map(move |k| k * len / views)
}

/// Below this fraction of live (non-zero) densities at initialisation, `train` warns.
pub const DEAD_DENSITY_FRACTION: f64 = 0.05;

/// Live (non-zero) initial densities on a probe of training rays (64 rays of each of up to 8
/// views, 16 bin midpoints each): `(live, samples)`.
pub fn initial_density_liveness(trainer: &Trainer, train: &scene::Split) -> Result<(usize, usize)> {
    let render = &trainer.config().render;
    let (mut origins, mut directions) = (Vec::new(), Vec::new());
    for view in probe_views(train.len()) {
        let all = train.image_rays(view)?;
        let step = (all.len() / 64).max(1);
        for r in (0..all.len()).step_by(step).take(64) {
            origins.extend_from_slice(&all.origins[3 * r..3 * r + 3]);
            directions.extend_from_slice(&all.directions[3 * r..3 * r + 3]);
        }
    }
    let s = 16;
    let bins = sampling::midpoints(
        origins.len() / 3,
        sampling::Bounds::global(render.near, render.far),
        s,
    )?;
    let pts = sampling::points(&origins, &directions, &bins.t, s)?;
    let sigma = trainer.field().density(&pts)?;
    Ok((sigma.iter().filter(|&&v| v > 0.0).count(), sigma.len()))
}

/// How many seeds a run tries past a dead start before it gives up.
const RESEED_TRIES: u64 = 8;

/// A fresh spec trainer whose density head is alive.
///
/// A start with zero density at every probe sample (a dead ReLU head) can never learn: every
/// compositing weight is 0, so neither the density nor the colour gets any gradient and the
/// parameters never change (`docs/stability.md`, finding 3a: 6 of 20 seeds of the spec model;
/// seed 0 on lego is one). By default the run moves on to the next seeds, with a note, and
/// trains the first live one (the config records it): the model and PyTorch's initialisation
/// stay the course's, only the seed moves. With `course_exact` (`--course-exact`) the seed is
/// never changed and a dead start is an error. A start with under [`DEAD_DENSITY_FRACTION`]
/// live densities trains (the few live samples pass a gradient) with a warning.
pub fn live_spec_trainer(
    mut config: NerfConfig,
    train: &scene::Split,
    course_exact: bool,
) -> Result<Trainer> {
    let first = config.train.seed;
    loop {
        let trainer = Trainer::new(config.clone(), train)?;
        let (live, n) = initial_density_liveness(&trainer, train)?;
        let seed = config.train.seed;
        if live == 0 {
            let dead = format!(
                "the initial density of seed {seed} is 0 at every one of {n} probe samples (a \
                 dead ReLU density head): the gradient is exactly 0, so the run could never \
                 leave the background colour"
            );
            if course_exact {
                bail!(
                    "{dead}; choose another --seed, leave out --course-exact (to train the \
                     next live seed), or --density softplus"
                );
            }
            let next = seed
                .checked_add(1)
                .filter(|_| seed - first + 1 < RESEED_TRIES);
            let Some(next) = next else {
                bail!("{dead}; so did every seed from {first}: choose another --seed, or --density softplus");
            };
            eprintln!(
                "note: {dead}; trying seed {next} (--course-exact keeps the seed and refuses)"
            );
            config.train.seed = next;
            config.model.seed = next;
            continue;
        }
        let alive = live as f64 / n as f64;
        if alive < DEAD_DENSITY_FRACTION {
            eprintln!(
                "warning: the initial density is 0 at {:.1}% of {n} probe samples (a nearly \
                 dead ReLU density head): training may stay at the background colour for \
                 hundreds of steps; try another --seed or --density softplus",
                100.0 * (1.0 - alive)
            );
        }
        return Ok(trainer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_and_saturated_probes_are_named_and_healthy_ones_are_not() {
        let dead = collapse_verdict(0.001, 1.0, 0.0, 0.3, 200, "FIX").unwrap();
        assert!(dead.contains("collapsed at step 200"), "{dead}");
        assert!(dead.ends_with("likely fix: FIX"), "{dead}");
        let fog = collapse_verdict(0.999, 0.0, 1.0, 0.3, 200, "FIX").unwrap();
        assert!(fog.contains("saturated"), "{fog}");
        // A healthy lego-like probe: a third opaque, the rest empty.
        assert_eq!(collapse_verdict(0.33, 0.66, 0.3, 0.3, 200, ""), None);
        // An empty probe is right when the data is all background.
        assert_eq!(collapse_verdict(0.0, 1.0, 0.0, 0.0, 200, ""), None);
        // An opaque probe is right when every pixel is foreground (a real capture).
        assert_eq!(collapse_verdict(1.0, 0.0, 1.0, 1.0, 200, ""), None);
    }

    #[test]
    fn saturation_needs_most_values_pinned_beyond_the_target() {
        let target: Vec<f32> = (0..300).map(|i| (i % 100) as f32 / 100.0).collect();
        let pinned: Vec<f32> = (0..300).map(|i| (i % 2) as f32).collect();
        let msg = saturation_verdict(&pinned, &target, 50).unwrap();
        assert!(msg.contains("100%"), "{msg}");
        assert_eq!(saturation_verdict(&target, &target, 50), None);
        // A black-and-white target pinned at 0/1 is a correct fit, not saturation.
        assert_eq!(saturation_verdict(&pinned, &pinned, 50), None);
    }
}
