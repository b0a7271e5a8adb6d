//! The training loop (`session::engine::drive`) on a counting trainer: where it evaluates and
//! checkpoints, which rows it logs, and how its guard skips, restores and gives up.

use std::cell::RefCell;

use anyhow::Result;
use mlp::{GuardPolicy, StepGuard};
use session::engine::{
    drive, Budget, Evaluations, NonFinite, Point, Progress, Run, Schedule, StepError, Train,
};

/// A trainer whose one parameter counts its successful steps since the last restore; the
/// listed steps fail as non-finite, and `poison` steps leave a NaN parameter behind.
#[derive(Default)]
struct Counter {
    step: u64,
    value: f32,
    lr_scale: f64,
    fail: Vec<u64>,
    poison: Vec<u64>,
}

impl Train for Counter {
    type Snapshot = (u64, f32);

    fn step(&mut self) -> Result<f64, StepError> {
        let next = self.step + 1;
        if self.fail.contains(&next) {
            return Err(StepError::NonFinite(NonFinite {
                step: next,
                message: format!("step {next}: the loss is not finite"),
                persisting: format!("step {next}: the loss is still not finite"),
            }));
        }
        self.step = next;
        self.value = if self.poison.contains(&next) {
            f32::NAN
        } else {
            self.value + 1.0
        };
        Ok(next as f64)
    }

    fn skip_step(&mut self) {
        self.step += 1;
    }

    fn step_count(&self) -> u64 {
        self.step
    }

    fn set_lr_scale(&mut self, scale: f64) -> Result<()> {
        self.lr_scale = scale;
        Ok(())
    }

    fn lr_words(&self, scale: f64) -> String {
        format!("x{scale}")
    }

    fn params_finite(&self) -> bool {
        self.value.is_finite()
    }

    fn snapshot(&self) -> (u64, f32) {
        (self.step, self.value)
    }

    fn snapshot_step(s: &(u64, f32)) -> u64 {
        s.0
    }

    fn restore(&mut self, s: &(u64, f32)) -> Result<()> {
        self.value = s.1;
        Ok(())
    }

    fn num_params(&self) -> usize {
        1
    }

    fn inject_nan_loss_at(&mut self, steps: Vec<u64>) {
        self.fail = steps;
    }
}

/// Records what the loop asked for.
#[derive(Default)]
struct Recorder {
    points: Vec<Point>,
    values_at_points: Vec<f32>,
    rows: Vec<[Option<f64>; 4]>,
}

impl Run<Counter> for Recorder {
    fn at_point(&mut self, t: &Counter, point: &Point, _: &dyn Progress) -> Result<()> {
        self.points.push(point.clone());
        self.values_at_points.push(t.value);
        if point.log_row {
            self.rows.push(point.row(point.evaluate.then_some(100.0)));
        }
        Ok(())
    }

    fn log_row(&mut self, row: [Option<f64>; 4]) -> Result<()> {
        self.rows.push(row);
        Ok(())
    }

    fn last_good_hint(&self, good: u64) -> String {
        format!("; good state at step {good}")
    }
}

#[derive(Default)]
struct Lines(RefCell<Vec<String>>);

impl Progress for Lines {
    fn log(&self, line: &str) {
        self.0.borrow_mut().push(line.to_string());
    }
}

fn schedule(budget: Budget, evaluations: Evaluations, checkpoints: bool, every: u64) -> Schedule {
    Schedule {
        budget,
        evaluations,
        log_every: 10,
        checkpoints,
        checkpoint_every: every,
    }
}

fn guard() -> StepGuard {
    StepGuard::new(GuardPolicy::default()).unwrap()
}

#[test]
fn a_nerf_schedule_evaluates_every_n_and_at_the_end_and_checkpoints_there() {
    let mut t = Counter::default();
    let mut r = Recorder::default();
    let ev = Evaluations {
        every: Some(10),
        ..Default::default()
    };
    let s = schedule(Budget::Steps(25), ev, true, 4);
    let o = drive(&mut t, &mut r, &s, guard(), 0.0, &Lines::default()).unwrap();
    assert_eq!((o.start_step, o.step, o.interrupted), (0, 25, false));
    let at: Vec<(u64, bool, bool)> = r
        .points
        .iter()
        .map(|p| (p.step, p.evaluate, p.checkpoint))
        .collect();
    // Checkpoints every 4 steps, evaluations (with checkpoints) at 10, 20 and the last step.
    let mut expected = vec![];
    for step in 1..=25u64 {
        let eval = step % 10 == 0 || step == 25;
        if eval || step % 4 == 0 {
            expected.push((step, eval, true));
        }
    }
    assert_eq!(at, expected);
    // Rows: every 10 steps and at the last; evaluated points carry the evaluation.
    let rows: Vec<(f64, Option<f64>)> = r.rows.iter().map(|r| (r[0].unwrap(), r[3])).collect();
    assert_eq!(
        rows,
        [
            (10.0, Some(100.0)),
            (20.0, Some(100.0)),
            (25.0, Some(100.0))
        ]
    );
}

#[test]
fn a_fit_schedule_evaluates_at_its_steps_without_checkpoints() {
    let mut t = Counter::default();
    let mut r = Recorder::default();
    let ev = Evaluations {
        at_steps: vec![1, 2, 5, 10, 12],
        on_stop: true,
        ..Default::default()
    };
    let s = schedule(Budget::Steps(12), ev, false, 0);
    drive(&mut t, &mut r, &s, guard(), 0.0, &Lines::default()).unwrap();
    let at: Vec<(u64, bool, bool)> = r
        .points
        .iter()
        .map(|p| (p.step, p.evaluate, p.checkpoint))
        .collect();
    assert_eq!(
        at,
        [1, 2, 5, 10, 12].map(|s| (s, true, false)).to_vec(),
        "evaluations only, at the listed steps"
    );
    let logged: Vec<f64> = r.rows.iter().map(|r| r[0].unwrap()).collect();
    assert_eq!(logged, [1.0, 2.0, 5.0, 10.0, 12.0]);
}

#[test]
fn failures_are_skipped_then_the_last_good_state_is_restored() {
    // Points at 5 and 10; steps 7, 8 and 9 fail: skip, skip, restore to step 5's state.
    let mut t = Counter {
        fail: vec![7, 8, 9],
        ..Default::default()
    };
    let mut r = Recorder::default();
    let ev = Evaluations {
        every: Some(5),
        ..Default::default()
    };
    let s = schedule(Budget::Steps(12), ev, true, 0);
    let lines = Lines::default();
    let o = drive(&mut t, &mut r, &s, guard(), 0.0, &lines).unwrap();
    assert_eq!((o.skipped_steps, o.restores), (3, 1));
    let lines = lines.0.into_inner();
    assert!(
        lines[0].starts_with(
            "warning: step 7: the loss is not finite: step skipped, learning rate now x0.5"
        ),
        "{lines:?}"
    );
    assert!(
        lines[2].contains("step 9: the loss is not finite, 3 steps in a row: restored the parameters of step 5 (the last good state), learning rate now x0.125"),
        "{lines:?}"
    );
    // Step 6 succeeded (value 6) but was no point: the restore goes back to step 5's value.
    // After it, steps 10 (a point), 11 and 12 succeed: 5 + 3 = 8.
    assert_eq!(r.values_at_points, [5.0, 6.0, 8.0]);
    assert_eq!(t.value, 8.0);
    assert_eq!(t.lr_scale, 0.125, "the lowered rate stays");
    // The failed step's own row is logged without a batch PSNR (step 10 is a point).
    assert!(r.rows.iter().all(|row| row[2].is_some()));
}

#[test]
fn endless_failures_give_up_naming_the_last_good_state() {
    let mut t = Counter {
        fail: (4..100).collect(),
        ..Default::default()
    };
    let mut r = Recorder::default();
    let ev = Evaluations {
        every: Some(3),
        ..Default::default()
    };
    let s = schedule(Budget::Steps(100), ev, true, 0);
    let e = drive(&mut t, &mut r, &s, guard(), 0.0, &Lines::default()).unwrap_err();
    // 5 restores of 3 failures each, then 3 more: step 3 + 18 = 21. The evaluation points
    // of failed steps (6, 9, ..., 18) still write the (unchanged) good state, so the last one
    // is step 18's, holding step 3's parameters.
    assert_eq!(
        e.to_string(),
        "step 21: the loss is still not finite after 5 restores of the last good state; good \
         state at step 18; try a smaller --lr"
    );
    assert!(r.values_at_points.iter().all(|&v| v == 3.0));
}

#[test]
fn a_non_finite_parameter_never_reaches_a_checkpoint() {
    let mut t = Counter {
        poison: vec![4],
        ..Default::default()
    };
    let mut r = Recorder::default();
    let ev = Evaluations {
        every: Some(2),
        ..Default::default()
    };
    let s = schedule(Budget::Steps(6), ev, true, 0);
    let lines = Lines::default();
    drive(&mut t, &mut r, &s, guard(), 0.0, &lines).unwrap();
    // Step 4 left a NaN: restored to step 2's state, no point at 4.
    let steps: Vec<u64> = r.points.iter().map(|p| p.step).collect();
    assert_eq!(steps, [2, 6]);
    assert!(r.values_at_points.iter().all(|v| v.is_finite()));
    assert!(lines.0.borrow()[0]
        .contains("step 4: a parameter is not finite: restored the parameters of step 2"));
}

#[test]
fn a_seconds_budget_and_marks_evaluate_once_each_past_the_mark() {
    let mut t = Counter::default();
    let mut r = Recorder::default();
    // Resumed at 1 s of training with marks at 0.5 s (passed already) and at a time the
    // run reaches at once (1 s + a step): evaluated exactly once.
    let ev = Evaluations {
        every: Some(0),
        at_seconds: vec![0.5, 1.0 + 1e-12],
        ..Default::default()
    };
    let s = schedule(Budget::Seconds(1.0 + 1e-3), ev, true, 0);
    let o = drive(&mut t, &mut r, &s, guard(), 1.0, &Lines::default()).unwrap();
    assert!(o.seconds >= 1.0 + 1e-3);
    let evaluated: Vec<u64> = r
        .points
        .iter()
        .filter(|p| p.evaluate)
        .map(|p| p.step)
        .collect();
    assert_eq!(
        evaluated.first(),
        Some(&1),
        "the mark past the start evaluates at step 1"
    );
    assert_eq!(
        evaluated.last(),
        Some(&o.step),
        "and the last step evaluates"
    );
    assert!(evaluated.len() <= 2);
}
