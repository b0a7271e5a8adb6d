//! Wall time per stage of the fast trainer's step and of the fast renderer: the per-stage
//! profile that tells which kernels matter on a CPU (`cargo run --release -p nerf --example
//! fast_profile`). Timing costs two clock reads a stage, nothing else.

use std::time::Instant;

/// Seconds spent in each named stage, summed over calls, in the order the stages first ran.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageTimes {
    entries: Vec<(&'static str, f64)>,
    counts: Vec<(&'static str, u64)>,
    calls: u64,
}

impl StageTimes {
    /// No time in any stage.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `seconds` to `stage`.
    pub fn add(&mut self, stage: &'static str, seconds: f64) {
        match self.entries.iter_mut().find(|(n, _)| *n == stage) {
            Some((_, s)) => *s += seconds,
            None => self.entries.push((stage, seconds)),
        }
    }

    /// Adds the time since `*t` to `stage` and restarts `*t`.
    pub fn lap(&mut self, stage: &'static str, t: &mut Instant) {
        let now = Instant::now();
        self.add(stage, (now - *t).as_secs_f64());
        *t = now;
    }

    /// Adds `n` to the counter `what` (work done, such as samples evaluated: figures that,
    /// unlike times, do not depend on the machine's load).
    pub fn count(&mut self, what: &'static str, n: u64) {
        match self.counts.iter_mut().find(|(w, _)| *w == what) {
            Some((_, c)) => *c += n,
            None => self.counts.push((what, n)),
        }
    }

    /// `(counter, total)` in first-count order.
    pub fn counts(&self) -> &[(&'static str, u64)] {
        &self.counts
    }

    /// Counts one more call of the timed function (a step or a render).
    pub fn count_call(&mut self) {
        self.calls += 1;
    }

    /// Calls counted.
    pub fn calls(&self) -> u64 {
        self.calls
    }

    /// `(stage, seconds)` in first-run order.
    pub fn entries(&self) -> &[(&'static str, f64)] {
        &self.entries
    }

    /// Seconds in all stages.
    pub fn total(&self) -> f64 {
        self.entries.iter().map(|e| e.1).sum()
    }

    /// Adds another set of times (stage by stage) and its calls.
    pub fn merge(&mut self, other: &StageTimes) {
        for &(n, s) in &other.entries {
            self.add(n, s);
        }
        for &(w, c) in &other.counts {
            self.count(w, c);
        }
        self.calls += other.calls;
    }

    /// A markdown table: stage, milliseconds per call, share of the total.
    pub fn table(&self) -> String {
        let total = self.total().max(f64::MIN_POSITIVE);
        let calls = self.calls.max(1) as f64;
        let mut s = String::from("| stage | ms per call | share |\n| --- | ---: | ---: |\n");
        for &(n, secs) in &self.entries {
            s += &format!(
                "| {n} | {:.2} | {:.1} % |\n",
                1e3 * secs / calls,
                100.0 * secs / total
            );
        }
        s += &format!("| all | {:.2} | 100 % |\n", 1e3 * self.total() / calls);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adds_by_name_in_first_run_order_and_merges() {
        let mut a = StageTimes::new();
        a.add("march", 1.0);
        a.add("field", 2.0);
        a.add("march", 0.5);
        a.count_call();
        a.count("samples", 7);
        assert_eq!(a.entries(), &[("march", 1.5), ("field", 2.0)]);
        assert_eq!(a.total(), 3.5);
        let mut b = StageTimes::new();
        b.add("adam", 1.0);
        b.add("field", 1.0);
        b.count_call();
        b.count("rays", 2);
        b.count("samples", 3);
        a.merge(&b);
        assert_eq!(a.counts(), &[("samples", 10), ("rays", 2)]);
        assert_eq!(
            a.entries(),
            &[("march", 1.5), ("field", 3.0), ("adam", 1.0)]
        );
        assert_eq!(a.calls(), 2);
        let t = a.table();
        assert!(t.contains("| march | 750.00 | 27.3 % |"), "{t}");
        assert!(t.contains("| all | 2750.00 | 100 % |"), "{t}");
    }

    #[test]
    fn lap_restarts_the_clock() {
        let mut s = StageTimes::new();
        let mut t = Instant::now();
        std::thread::sleep(std::time::Duration::from_millis(2));
        s.lap("a", &mut t);
        s.lap("b", &mut t);
        assert!(s.entries()[0].1 >= 0.002);
        assert!(s.entries()[1].1 < s.entries()[0].1);
    }
}
