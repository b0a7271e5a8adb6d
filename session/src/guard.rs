//! The non-finite-step guard's state kept beside a checkpoint (`guard.json`), so that a resumed
//! run keeps its lowered learning rate and its counts.

use std::path::Path;

use anyhow::{Context, Result};
use mlp::{GuardPolicy, StepGuard};
use serde::{Deserialize, Serialize};

use crate::run_dir::GUARD_FILE;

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
        formats::write_json_atomic(dir.join(GUARD_FILE), self)?;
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
