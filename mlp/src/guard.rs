//! What a training loop does when a step's loss or gradients are not finite.
//!
//! A single bad batch (an overflow in one ray, a learning rate a little too high for one step)
//! should not end a run of hours, and it must never reach the parameters or a checkpoint. The
//! policy here, shared by the 2D field's and the NeRF's loops:
//!
//! 1. the failed step is skipped (the parameters and optimiser state are left as they were;
//!    the trainers check before they update) and logged;
//! 2. the learning rate is multiplied by [`GuardPolicy::backoff`] (it stays lowered for the rest
//!    of the run: a rate that overflowed once is likely to overflow again);
//! 3. after [`GuardPolicy::restore_after`] failures in a row the loop restores its last good
//!    state (the parameters and optimiser moments of its last checkpoint), since failing
//!    batches in a row mean the parameters themselves have gone bad;
//! 4. after [`GuardPolicy::max_restores`] restores the run gives up with a clear error; the
//!    checkpoint on disk is the last good state.
//!
//! [`StepGuard`] only keeps the counts and says what to do; the loop owns the trainer and its
//! snapshot.

use crate::error::Error;

/// The numbers of the policy (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardPolicy {
    /// Factor on the learning rate after each failed step, in (0, 1].
    pub backoff: f64,
    /// Failed steps in a row after which the last good state is restored (>= 1).
    pub restore_after: u32,
    /// Restores after which the run gives up.
    pub max_restores: u32,
}

impl Default for GuardPolicy {
    /// Halve the rate at each failure, restore after 3 in a row, give up after 5 restores
    /// (at most 15 failures in bursts, and a learning rate lowered 2^15-fold: by then the run is
    /// not recovering).
    fn default() -> Self {
        GuardPolicy {
            backoff: 0.5,
            restore_after: 3,
            max_restores: 5,
        }
    }
}

/// What the loop does after a failed step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuardAction {
    /// Skip the step: draw the next batch with the lowered learning rate.
    Skip,
    /// Restore the last good state (parameters and optimiser), then go on with the lowered
    /// learning rate.
    Restore,
    /// Stop the run: it keeps failing after [`GuardPolicy::max_restores`] restores.
    GiveUp,
}

/// The counts of a run's failed steps and the learning-rate scale they led to.
///
/// ```
/// use mlp::{GuardAction, GuardPolicy, StepGuard};
/// let mut g = StepGuard::new(GuardPolicy::default()).unwrap();
/// assert_eq!(g.failed(), GuardAction::Skip);
/// assert_eq!(g.lr_scale(), 0.5);
/// g.succeeded();
/// assert_eq!(g.failed(), GuardAction::Skip);
/// assert_eq!(g.failed(), GuardAction::Skip);
/// assert_eq!(g.failed(), GuardAction::Restore); // third in a row
/// assert_eq!(g.lr_scale(), 1.0 / 16.0);
/// assert_eq!((g.skipped(), g.restores()), (4, 1));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct StepGuard {
    policy: GuardPolicy,
    lr_scale: f64,
    in_a_row: u32,
    skipped: u64,
    restores: u32,
}

impl StepGuard {
    /// A guard with no failures yet (learning-rate scale 1).
    ///
    /// Errors: [`Error::InvalidParameter`] if `backoff` is not in (0, 1] or `restore_after` is 0.
    pub fn new(policy: GuardPolicy) -> Result<Self, Error> {
        if !(policy.backoff > 0.0 && policy.backoff <= 1.0) {
            return Err(Error::InvalidParameter {
                what: "the guard's backoff",
                requirement: "in (0, 1]",
                value: policy.backoff,
            });
        }
        if policy.restore_after == 0 {
            return Err(Error::InvalidParameter {
                what: "the guard's restore_after",
                requirement: ">= 1",
                value: 0.0,
            });
        }
        Ok(StepGuard {
            policy,
            lr_scale: 1.0,
            in_a_row: 0,
            skipped: 0,
            restores: 0,
        })
    }

    /// A guard resumed with the scale and counts of an earlier run (from its run directory).
    pub fn resumed(
        policy: GuardPolicy,
        lr_scale: f64,
        skipped: u64,
        restores: u32,
    ) -> Result<Self, Error> {
        if !(lr_scale.is_finite() && lr_scale > 0.0 && lr_scale <= 1.0) {
            return Err(Error::InvalidParameter {
                what: "the learning-rate scale",
                requirement: "in (0, 1]",
                value: lr_scale,
            });
        }
        let mut g = StepGuard::new(policy)?;
        g.lr_scale = lr_scale;
        g.skipped = skipped;
        g.restores = restores;
        Ok(g)
    }

    /// A step succeeded: the run of failures is over.
    pub fn succeeded(&mut self) {
        self.in_a_row = 0;
    }

    /// A step failed (non-finite loss or gradient): lowers the learning-rate scale and says
    /// what to do.
    pub fn failed(&mut self) -> GuardAction {
        self.skipped += 1;
        self.in_a_row += 1;
        self.lr_scale *= self.policy.backoff;
        if self.in_a_row < self.policy.restore_after {
            return GuardAction::Skip;
        }
        self.in_a_row = 0;
        if self.restores >= self.policy.max_restores {
            return GuardAction::GiveUp;
        }
        self.restores += 1;
        GuardAction::Restore
    }

    /// The factor on the configured learning rate, `backoff^(failed steps)`.
    pub fn lr_scale(&self) -> f64 {
        self.lr_scale
    }

    /// Failed (skipped) steps so far.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Restores of the last good state so far.
    pub fn restores(&self) -> u32 {
        self.restores
    }

    /// The policy.
    pub fn policy(&self) -> &GuardPolicy {
        &self.policy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolated_failures_only_skip_and_halve_the_rate() {
        let mut g = StepGuard::new(GuardPolicy::default()).unwrap();
        for i in 1..=10 {
            assert_eq!(g.failed(), GuardAction::Skip);
            g.succeeded();
            assert_eq!(g.lr_scale(), 0.5f64.powi(i));
        }
        assert_eq!((g.skipped(), g.restores()), (10, 0));
    }

    #[test]
    fn failures_in_a_row_restore_then_give_up() {
        let p = GuardPolicy {
            backoff: 0.5,
            restore_after: 2,
            max_restores: 2,
        };
        let mut g = StepGuard::new(p).unwrap();
        let actions: Vec<_> = (0..6).map(|_| g.failed()).collect();
        use GuardAction::*;
        assert_eq!(actions, [Skip, Restore, Skip, Restore, Skip, GiveUp]);
        assert_eq!(g.restores(), 2);
    }

    #[test]
    fn bad_policies_and_scales_are_refused() {
        for backoff in [0.0, -0.5, 1.5, f64::NAN] {
            let p = GuardPolicy {
                backoff,
                ..GuardPolicy::default()
            };
            assert!(StepGuard::new(p).is_err(), "{backoff}");
        }
        let p = GuardPolicy {
            restore_after: 0,
            ..GuardPolicy::default()
        };
        assert!(StepGuard::new(p).is_err());
        for s in [0.0, 2.0, f64::NAN, f64::INFINITY] {
            assert!(StepGuard::resumed(GuardPolicy::default(), s, 0, 0).is_err());
        }
        let g = StepGuard::resumed(GuardPolicy::default(), 0.25, 2, 0).unwrap();
        assert_eq!((g.lr_scale(), g.skipped()), (0.25, 2));
    }
}
