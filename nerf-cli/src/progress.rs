//! Progress bars on stderr (indicatif; drawn only when stderr is a terminal) and log lines
//! that are printed whether or not the bar is drawn.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// A bar over training steps: position, it/s, the live batch PSNR (the message), ETA.
pub fn steps(len: u64) -> ProgressBar {
    bar(
        len,
        "{elapsed_precise} [{bar:30}] {pos}/{len} steps, {its} it/s, batch PSNR {msg}, ETA {eta}",
    )
}

/// A bar over the configs of a sweep; the message names the last config trained.
pub fn configs(len: u64) -> ProgressBar {
    bar(
        len,
        "{elapsed_precise} [{bar:30}] {pos}/{len} configs, ETA {eta}: {msg}",
    )
}

fn bar(len: u64, template: &str) -> ProgressBar {
    let style = ProgressStyle::with_template(template)
        .expect("the templates are valid")
        .with_key("its", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.1}", s.per_sec());
        })
        .progress_chars("=> ");
    ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr()).with_style(style)
}

/// Print a line to stderr above the bar (also when the bar is hidden, e.g. in a log file).
pub fn log(bar: &ProgressBar, line: &str) {
    bar.suspend(|| eprintln!("{line}"));
}

/// A training loop's progress on a step bar (`session::engine::Progress`).
pub struct StepBar(pub ProgressBar);

impl session::engine::Progress for StepBar {
    fn log(&self, line: &str) {
        log(&self.0, line);
    }

    fn stepped(&self, step: u64, batch_psnr: Option<f64>) {
        self.0.set_position(step);
        if let Some(p) = batch_psnr {
            self.0.set_message(format!("{p:.2} dB"));
        }
    }

    fn doing(&self, what: &str) {
        self.0.set_message(what.to_string());
    }
}
