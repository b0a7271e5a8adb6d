//! The one training loop: steps against a budget, the non-finite-step guard (skip, back off,
//! restore the last good state, give up), interruption, and the points where a run evaluates
//! and checkpoints. What a run does at those points is its [`Run`]; what a step is, its
//! [`Train`] (implemented for the 2D field's, the spec NeRF's and the fast preset's trainers in
//! [`crate::trainers`]).

use std::time::Instant;

use anyhow::{bail, Result};
use mlp::{GuardAction, StepGuard};

use crate::guard::GuardState;
use crate::interrupt;

/// A step that failed because its loss or a gradient was not finite (the trainer left its
/// parameters and optimiser as they were).
#[derive(Debug, Clone, PartialEq)]
pub struct NonFinite {
    /// The step (1-based) that failed.
    pub step: u64,
    /// What happened, in words, e.g. `step 5: the loss is not finite`.
    pub message: String,
    /// The same when it keeps happening, to go before `after N restores` (e.g. `step 5: the
    /// loss is still not finite`).
    pub persisting: String,
}

/// Why a step failed.
#[derive(Debug)]
pub enum StepError {
    /// Not finite: the loop's guard handles it.
    NonFinite(NonFinite),
    /// Anything else ends the run.
    Other(anyhow::Error),
}

/// A trainer as the loop drives it.
pub trait Train {
    /// The parameters and optimiser state at one step.
    type Snapshot;
    /// One step: the batch PSNR in dB.
    fn step(&mut self) -> std::result::Result<f64, StepError>;
    /// Passes over a failed step (the count goes on).
    fn skip_step(&mut self);
    /// Steps taken, skipped ones included.
    fn step_count(&self) -> u64;
    /// Sets the factor on the configured learning rate, in (0, 1].
    fn set_lr_scale(&mut self, scale: f64) -> Result<()>;
    /// The learning rate now, in words for a log line (`x0.5`, `5e-3`).
    fn lr_words(&self, scale: f64) -> String;
    /// Whether every parameter is finite.
    fn params_finite(&self) -> bool;
    /// The state now.
    fn snapshot(&self) -> Self::Snapshot;
    /// The step a snapshot was taken at.
    fn snapshot_step(snapshot: &Self::Snapshot) -> u64;
    /// Goes back to a snapshot (keeping the step count and the learning-rate scale).
    fn restore(&mut self, snapshot: &Self::Snapshot) -> Result<()>;
    /// Parameters of the model.
    fn num_params(&self) -> usize;
    /// Testing: the loss of these 1-based steps is taken as NaN.
    fn inject_nan_loss_at(&mut self, steps: Vec<u64>);
}

/// How long a run trains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    /// Up to this many steps in total (a resumed run continues to it).
    Steps(u64),
    /// Until this many training seconds (evaluation excluded).
    Seconds(f64),
}

/// When a run evaluates (renders its validation views, or reconstructs its image).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Evaluations {
    /// Every this many steps (0: only at the last step); `None`: never.
    pub every: Option<u64>,
    /// At these steps (the 2D fit's 1, 2, 5, 10, ... and its last).
    pub at_steps: Vec<u64>,
    /// When the training seconds first reach each of these (increasing).
    pub at_seconds: Vec<f64>,
    /// Also at the step where an interruption stops the run.
    pub on_stop: bool,
}

/// The loop's schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// How long.
    pub budget: Budget,
    /// When to evaluate.
    pub evaluations: Evaluations,
    /// A metrics row every this many steps (and at every point).
    pub log_every: u64,
    /// Checkpoints at evaluations, at the last step and at a stop (a NeRF run); false: the
    /// run writes its model when the loop ends (the 2D fit).
    pub checkpoints: bool,
    /// Also a checkpoint every this many steps (0: none besides the above).
    pub checkpoint_every: u64,
}

/// One point of the loop where the run evaluates and/or checkpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Steps taken.
    pub step: u64,
    /// Training seconds so far.
    pub seconds: f64,
    /// Evaluate here.
    pub evaluate: bool,
    /// Write the checkpoint here.
    pub checkpoint: bool,
    /// The batch PSNR of this step (`None`: the step was skipped).
    pub batch_psnr: Option<f64>,
    /// The guard's state at this step (saved beside a checkpoint, for a resume).
    pub guard: GuardState,
    /// This step's metrics row is due: the run writes it ([`Point::row`] with the evaluated
    /// PSNR) at this point.
    pub log_row: bool,
}

impl Point {
    /// The metrics row of this point: `(step, seconds, batch PSNR, evaluated PSNR)`.
    pub fn row(&self, evaluated: Option<f64>) -> [Option<f64>; 4] {
        [
            Some(self.step as f64),
            Some(self.seconds),
            self.batch_psnr,
            evaluated,
        ]
    }
}

/// What a kind of run does at the loop's points.
pub trait Run<T: Train> {
    /// At a point: evaluates and/or writes the checkpoint, and the metrics row when
    /// `point.log_row`. The loop takes the state after this call as the last good one.
    fn at_point(&mut self, trainer: &T, point: &Point, progress: &dyn Progress) -> Result<()>;
    /// A logged step that is no point: the row `(step, seconds, batch PSNR, None)`.
    fn log_row(&mut self, row: [Option<f64>; 4]) -> Result<()>;
    /// Where a give-up can find the last good state, appended to its error
    /// (e.g. `; runs/x holds the checkpoint of step 6`).
    fn last_good_hint(&self, _good_step: u64) -> String {
        String::new()
    }
}

/// Where the loop reports progress: the CLI draws a bar, a library user may print or ignore.
pub trait Progress {
    /// A line to show (warnings, evaluations).
    fn log(&self, line: &str);
    /// Steps taken so far and the last batch PSNR.
    fn stepped(&self, _step: u64, _batch_psnr: Option<f64>) {}
    /// What the run is doing now (e.g. `evaluating view 2/10`).
    fn doing(&self, _what: &str) {}
}

/// Log lines to stderr, nothing else.
pub struct Stderr;

impl Progress for Stderr {
    fn log(&self, line: &str) {
        eprintln!("{line}");
    }
}

/// What the loop ended with.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The step the loop started from.
    pub start_step: u64,
    /// Steps taken in total.
    pub step: u64,
    /// Training seconds in total (evaluation excluded).
    pub seconds: f64,
    /// An interruption stopped the run at `step` (after its point).
    pub interrupted: bool,
    /// Steps skipped, in total.
    pub skipped_steps: u64,
    /// Restores of the last good state, in total.
    pub restores: u32,
}

/// Trains `trainer` on `schedule`: steps until the budget, the guard's skips and restores,
/// `run`'s points (evaluations, checkpoints) and rows; returns at the budget or after the
/// point of an interruption (Ctrl-C or SIGTERM: [`interrupt`]), `seconds` being the training
/// seconds before this call (of a resumed run).
pub fn drive<T: Train>(
    trainer: &mut T,
    run: &mut dyn Run<T>,
    schedule: &Schedule,
    mut guard: StepGuard,
    mut seconds: f64,
    progress: &dyn Progress,
) -> Result<Outcome> {
    interrupt::install();
    trainer.set_lr_scale(guard.lr_scale())?;
    let start_step = trainer.step_count();
    // The last good state: the parameters of the last point (or of the start).
    let mut good = trainer.snapshot();
    let ev = &schedule.evaluations;
    // The seconds marks not yet reached (a resumed run has passed some), last first.
    let mut marks: Vec<f64> = ev
        .at_seconds
        .iter()
        .copied()
        .filter(|&s| s > seconds)
        .collect();
    marks.reverse();
    let mut step = start_step;
    let reached = |step: u64, seconds: f64| match schedule.budget {
        Budget::Steps(n) => step >= n,
        Budget::Seconds(s) => seconds >= s,
    };
    let mut interrupted = false;
    while !reached(step, seconds) {
        let t0 = Instant::now();
        let stepped = trainer.step();
        seconds += t0.elapsed().as_secs_f64();
        let psnr = match stepped {
            Ok(psnr) => {
                guard.succeeded();
                Some(psnr)
            }
            Err(StepError::NonFinite(f)) => {
                let action = guard.failed();
                trainer.skip_step();
                trainer.set_lr_scale(guard.lr_scale())?;
                let lr = trainer.lr_words(guard.lr_scale());
                match action {
                    GuardAction::Skip => progress.log(&format!(
                        "warning: {}: step skipped, learning rate now {lr}",
                        f.message
                    )),
                    GuardAction::Restore => {
                        trainer.restore(&good)?;
                        progress.log(&format!(
                            "warning: {}, {} steps in a row: restored the parameters of step \
                             {} (the last good state), learning rate now {lr}",
                            f.message,
                            guard.policy().restore_after,
                            T::snapshot_step(&good)
                        ));
                    }
                    GuardAction::GiveUp => bail!(
                        "{} after {} restores of the last good state{}; try a smaller --lr",
                        f.persisting,
                        guard.restores(),
                        run.last_good_hint(T::snapshot_step(&good))
                    ),
                }
                None
            }
            Err(StepError::Other(e)) => return Err(e),
        };
        step = trainer.step_count();
        progress.stepped(step, psnr);
        let stop = interrupt::requested();
        let last = reached(step, seconds);
        let mut at_mark = false;
        while marks.last().is_some_and(|&m| seconds >= m) {
            marks.pop();
            at_mark = true;
        }
        let evaluate = ev
            .every
            .is_some_and(|e| (e > 0 && step.is_multiple_of(e)) || last)
            || (at_mark && ev.every.is_some())
            || ev.at_steps.binary_search(&step).is_ok()
            || (stop && ev.on_stop);
        let mut checkpoint = schedule.checkpoints
            && (evaluate
                || last
                || stop
                || (psnr.is_some()
                    && schedule.checkpoint_every > 0
                    && step.is_multiple_of(schedule.checkpoint_every)));
        if (checkpoint || evaluate) && !trainer.params_finite() {
            // Finite gradients can still overflow a parameter: never let it reach the disk.
            trainer.restore(&good)?;
            progress.log(&format!(
                "warning: step {step}: a parameter is not finite: restored the parameters of \
                 step {} (the last good state)",
                T::snapshot_step(&good)
            ));
            checkpoint = false;
        }
        let point = Point {
            step,
            seconds,
            evaluate: evaluate && (checkpoint || !schedule.checkpoints),
            checkpoint,
            batch_psnr: psnr,
            guard: GuardState::of(&guard, step),
            log_row: step.is_multiple_of(schedule.log_every.max(1)) || evaluate || last || stop,
        };
        if point.evaluate || point.checkpoint {
            run.at_point(trainer, &point, progress)?;
            good = trainer.snapshot();
        } else if point.log_row {
            run.log_row(point.row(None))?;
        }
        if stop {
            interrupted = true;
            break;
        }
    }
    Ok(Outcome {
        start_step,
        step,
        seconds,
        interrupted,
        skipped_steps: guard.skipped(),
        restores: guard.restores(),
    })
}
