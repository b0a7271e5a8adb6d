//! The training loops' runtime guards: the state of the non-finite-step guard kept beside the
//! checkpoint (`guard.json`), the collapse probe, and the clean-up of temporary files left by a
//! killed run.

use std::path::Path;

use anyhow::{Context, Result};
use mlp::{GuardPolicy, StepGuard};
use serde::{Deserialize, Serialize};

/// The file of a run directory with the guard's state at the checkpoint's step.
pub const GUARD_FILE: &str = "guard.json";

/// `guard.json`: what the non-finite-step guard had done when the checkpoint was written, so
/// that a resumed run keeps the lowered learning rate.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct GuardState {
    /// The step of the checkpoint.
    pub step: u64,
    /// The factor on the configured learning rate.
    pub lr_scale: f64,
    /// Steps skipped because their loss or gradients were not finite.
    pub skipped_steps: u64,
    /// Restores of the last good state.
    pub restores: u32,
}

impl GuardState {
    /// The state of `guard` at `step`.
    pub fn of(guard: &StepGuard, step: u64) -> Self {
        GuardState {
            step,
            lr_scale: guard.lr_scale(),
            skipped_steps: guard.skipped(),
            restores: guard.restores(),
        }
    }

    /// Writes `guard.json` into `dir` (atomically).
    pub fn save(&self, dir: &Path) -> Result<()> {
        artifacts::write_json_atomic(dir.join(GUARD_FILE), self)?;
        Ok(())
    }
}

/// The guard of a run: fresh, or from the `guard.json` of the run directory being resumed
/// (a run without one never failed a step).
pub fn guard_for(dir: &Path, resume: bool) -> Result<StepGuard> {
    let path = dir.join(GUARD_FILE);
    if !resume || !path.is_file() {
        return Ok(StepGuard::new(GuardPolicy::default())?);
    }
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let s: GuardState = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a guard state of `nerf train`", path.display()))?;
    StepGuard::resumed(
        GuardPolicy::default(),
        s.lr_scale,
        s.skipped_steps,
        s.restores,
    )
    .with_context(|| format!("{}", path.display()))
}

/// Removes the temporary files (`.NAME.XXXXXX.tmp`) that a run killed in the middle of an
/// atomic write leaves in `dir` and `dir/val`; returns how many it removed.
pub fn remove_stale_temp_files(dir: &Path) -> usize {
    let mut removed = 0;
    for d in [dir.to_path_buf(), dir.join("val")] {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name();
            let name = name.to_string_lossy();
            let ours = name.starts_with('.') && name.ends_with(".tmp");
            if ours && e.path().is_file() && std::fs::remove_file(e.path()).is_ok() {
                removed += 1;
            }
        }
    }
    removed
}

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
        let views = train.len().min(8);
        let mut rays = camera::Rays::new();
        let mut fg = 0usize;
        let mut n = 0usize;
        for k in 0..views {
            let view = k * train.len() / views;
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

    #[test]
    fn stale_temp_files_are_removed_and_others_kept() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path();
        std::fs::create_dir(p.join("val")).unwrap();
        for f in [
            ".checkpoint.safetensors.a1b2c3.tmp",
            "val/.step_000010.png.x.tmp",
            "metrics.csv",
            ".hidden",
            "notes.tmp",
        ] {
            std::fs::write(p.join(f), b"x").unwrap();
        }
        assert_eq!(remove_stale_temp_files(p), 2);
        assert!(p.join("metrics.csv").is_file() && p.join(".hidden").is_file());
        assert!(p.join("notes.tmp").is_file());
        assert!(!p.join(".checkpoint.safetensors.a1b2c3.tmp").exists());
    }
}
