//! One finite-difference harness for every differentiable piece of the workspace.
//!
//! A piece (a layer, an activation, a whole MLP, an encoding, volume compositing) is checked by
//! implementing [`Differentiable`] for a small struct that holds the piece and the point at which
//! to check it, then calling [`check`]. The harness
//!
//! 1. draws a fixed pseudo-random cotangent `g` (one weight per output),
//! 2. computes the analytic vector-Jacobian product `J^T g` with the piece's own backward,
//! 3. estimates each component of `J^T g` by central differences of the scalar
//!    `s(x) = sum_j g_j f_j(x)` (evaluated in `f64` from the `f32` outputs),
//! 4. compares them with a mixed absolute/relative tolerance.
//!
//! Pieces are written in `f32`, so the step size balances truncation error (`O(h^2)`) against
//! rounding error (`O(eps_f32 / h)`); the default `h = 1e-2 * max(1, |x|)` with `f32` outputs
//! gives about three significant digits, and the default tolerances are set for that.
//! Coordinates where the function has a kink inside `[x - h, x + h]` (ReLU at zero, say) are
//! detected by comparing the one-sided differences with each other (and, where they differ,
//! checking whether the gap shrinks with the step as curvature does, or stays as a jump in the
//! derivative does) and are skipped; the report counts them so that a test can bound how many
//! were skipped.
//!
//! ```
//! use gradcheck::{check, Config, Differentiable};
//!
//! /// f(x) = x^2, elementwise.
//! struct Square(Vec<f32>);
//! impl Differentiable for Square {
//!     fn name(&self) -> String { "square".into() }
//!     fn point(&self) -> Vec<f32> { self.0.clone() }
//!     fn forward(&self, x: &[f32]) -> Vec<f32> { x.iter().map(|v| v * v).collect() }
//!     fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
//!         x.iter().zip(g).map(|(v, g)| 2.0 * v * g).collect()
//!     }
//! }
//! let report = check(&Square(vec![0.5, -1.5, 3.0]), &Config::default()).unwrap();
//! assert_eq!(report.checked, 3);
//! ```
#![deny(missing_docs)]

use std::fmt;

/// A differentiable function `f: R^n -> R^m`, written in `f32`, with its vector-Jacobian product.
///
/// Parameters that are to be checked as well as inputs are concatenated into the one vector `x`
/// (for example inputs first, then weights, then biases); the implementation splits it again.
pub trait Differentiable {
    /// A short name for reports, such as `"linear 3->4"`.
    fn name(&self) -> String;
    /// The point `x` at which to check the gradient.
    fn point(&self) -> Vec<f32>;
    /// Evaluates `f(x)`. It must not depend on any hidden state that changes between calls.
    fn forward(&self, x: &[f32]) -> Vec<f32>;
    /// Returns `J(x)^T g`, of the same length as `x`, computed by the piece's analytic backward.
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32>;
}

/// Settings of a check.
#[derive(Clone, Debug)]
pub struct Config {
    /// Relative step: `h = step * max(1, |x_i|)`.
    pub step: f64,
    /// Absolute tolerance on each component of `J^T g`.
    pub atol: f64,
    /// Relative tolerance, relative to `max(|analytic|, |numeric|)`.
    pub rtol: f64,
    /// A coordinate is treated as a kink and skipped when its forward and backward one-sided
    /// differences disagree by more than `kink_factor * (atol + rtol * scale)`.
    pub kink_factor: f64,
    /// Check at most this many coordinates of `x`, spread evenly over it (0 = all).
    pub max_coords: usize,
    /// Seed of the cotangent `g`.
    pub seed: u64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            step: 1e-2,
            atol: 1e-3,
            rtol: 1e-2,
            kink_factor: 4.0,
            max_coords: 0,
            seed: 0x5eed,
        }
    }
}

impl Config {
    /// The same config with other tolerances.
    pub fn with_tolerance(mut self, atol: f64, rtol: f64) -> Self {
        self.atol = atol;
        self.rtol = rtol;
        self
    }
    /// The same config with another relative step.
    pub fn with_step(mut self, step: f64) -> Self {
        self.step = step;
        self
    }
    /// The same config checking at most `n` coordinates.
    pub fn with_max_coords(mut self, n: usize) -> Self {
        self.max_coords = n;
        self
    }
}

/// What a passing check measured.
#[derive(Clone, Debug)]
pub struct Report {
    /// The piece's name.
    pub name: String,
    /// Coordinates compared.
    pub checked: usize,
    /// Coordinates skipped because the function has a kink within the step.
    pub skipped_kinks: usize,
    /// The largest `|analytic - numeric| / (atol + rtol * scale)` seen (below 1 to pass).
    pub worst_ratio: f64,
}

/// One coordinate where the analytic and numeric gradients disagree.
#[derive(Clone, Debug)]
pub struct Mismatch {
    /// Index into `x`.
    pub index: usize,
    /// The analytic component of `J^T g`.
    pub analytic: f64,
    /// The central-difference estimate.
    pub numeric: f64,
}

/// Why a check failed.
#[derive(Clone, Debug)]
pub enum Failure {
    /// `vjp` returned a vector of the wrong length, or `forward` changed its output length.
    Shape {
        /// The piece's name.
        name: String,
        /// What was wrong.
        detail: String,
    },
    /// The function or its gradient is not finite at the point.
    NonFinite {
        /// The piece's name.
        name: String,
        /// Where.
        detail: String,
    },
    /// Components of the gradient disagree.
    Mismatch {
        /// The piece's name.
        name: String,
        /// The worst few disagreements.
        worst: Vec<Mismatch>,
        /// Coordinates compared.
        checked: usize,
    },
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Shape { name, detail } => write!(f, "{name}: shape error: {detail}"),
            Failure::NonFinite { name, detail } => write!(f, "{name}: not finite: {detail}"),
            Failure::Mismatch {
                name,
                worst,
                checked,
            } => {
                write!(
                    f,
                    "{name}: {} of {checked} gradient components disagree with finite differences;",
                    worst.len()
                )?;
                for m in worst.iter().take(5) {
                    write!(
                        f,
                        " [x{}] analytic {:.6e} vs numeric {:.6e};",
                        m.index, m.analytic, m.numeric
                    )?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for Failure {}

/// A small deterministic generator (SplitMix64) for the cotangent, so the harness has no
/// dependencies and the same seed gives the same check everywhere.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// The cotangent used by [`check`]: values in `[-1, -0.25] U [0.25, 1]`, so no output is
/// weighted (nearly) zero.
pub fn cotangent(m: usize, seed: u64) -> Vec<f32> {
    let mut s = seed;
    (0..m)
        .map(|_| {
            let u = splitmix(&mut s);
            let mag = 0.25 + 0.75 * splitmix(&mut s);
            if u < 0.5 {
                -mag as f32
            } else {
                mag as f32
            }
        })
        .collect()
}

fn dot(f: &[f32], g: &[f32]) -> f64 {
    f.iter().zip(g).map(|(&a, &b)| a as f64 * b as f64).sum()
}

/// Checks `d.vjp` against central finite differences of `d.forward` at `d.point()`.
pub fn check(d: &dyn Differentiable, cfg: &Config) -> Result<Report, Failure> {
    let name = d.name();
    let x0 = d.point();
    let f0 = d.forward(&x0);
    if let Some(i) = f0.iter().position(|v| !v.is_finite()) {
        return Err(Failure::NonFinite {
            name,
            detail: format!("output {i} is {}", f0[i]),
        });
    }
    let g = cotangent(f0.len(), cfg.seed);
    let analytic = d.vjp(&x0, &g);
    if analytic.len() != x0.len() {
        return Err(Failure::Shape {
            name,
            detail: format!(
                "vjp returned {} components for {} inputs",
                analytic.len(),
                x0.len()
            ),
        });
    }
    if let Some(i) = analytic.iter().position(|v| !v.is_finite()) {
        return Err(Failure::NonFinite {
            name,
            detail: format!("gradient component {i} is {}", analytic[i]),
        });
    }
    let n = x0.len();
    let coords: Vec<usize> = if cfg.max_coords == 0 || cfg.max_coords >= n {
        (0..n).collect()
    } else {
        (0..cfg.max_coords)
            .map(|k| k * n / cfg.max_coords)
            .collect()
    };
    let s0 = dot(&f0, &g);
    let mut x = x0.clone();
    let mut checked = 0;
    let mut skipped = 0;
    let mut worst_ratio = 0.0f64;
    let mut bad = Vec::new();
    for &i in &coords {
        let xi = x0[i];
        let h = (cfg.step * (xi.abs() as f64).max(1.0)) as f32;
        // The step actually taken in f32 (x + h may round).
        x[i] = xi + h;
        let hp = (x[i] - xi) as f64;
        let fp = d.forward(&x);
        x[i] = xi - h;
        let hm = (xi - x[i]) as f64;
        let fm = d.forward(&x);
        x[i] = xi;
        if fp.len() != f0.len() || fm.len() != f0.len() {
            return Err(Failure::Shape {
                name,
                detail: "forward changed its output length".into(),
            });
        }
        let sp = dot(&fp, &g);
        let sm = dot(&fm, &g);
        if !sp.is_finite() || !sm.is_finite() {
            return Err(Failure::NonFinite {
                name,
                detail: format!("output not finite after perturbing x{i}"),
            });
        }
        let numeric = (sp - sm) / (hp + hm);
        let forward_diff = (sp - s0) / hp;
        let backward_diff = (s0 - sm) / hm;
        let a = analytic[i] as f64;
        let scale = a.abs().max(numeric.abs());
        let tol = cfg.atol + cfg.rtol * scale;
        let one_sided_gap = (forward_diff - backward_diff).abs();
        if one_sided_gap > cfg.kink_factor * tol {
            // Either a kink (the derivative jumps inside the step) or just curvature: for a
            // smooth function the gap is about h |f''| and halves with the step; at a kink it
            // stays about |jump of f'|. Probe again at h / 2 to tell them apart.
            let h2 = h * 0.5;
            x[i] = xi + h2;
            let hp2 = (x[i] - xi) as f64;
            let sp2 = dot(&d.forward(&x), &g);
            x[i] = xi - h2;
            let hm2 = (xi - x[i]) as f64;
            let sm2 = dot(&d.forward(&x), &g);
            x[i] = xi;
            let gap2 = ((sp2 - s0) / hp2 - (s0 - sm2) / hm2).abs();
            if gap2.is_nan() || gap2 >= 0.75 * one_sided_gap {
                skipped += 1;
                continue;
            }
        }
        checked += 1;
        let ratio = (a - numeric).abs() / tol;
        worst_ratio = worst_ratio.max(ratio);
        if ratio > 1.0 {
            bad.push(Mismatch {
                index: i,
                analytic: a,
                numeric,
            });
        }
    }
    if !bad.is_empty() {
        bad.sort_by(|p, q| {
            let e = |m: &Mismatch| (m.analytic - m.numeric).abs();
            e(q).total_cmp(&e(p))
        });
        return Err(Failure::Mismatch {
            name,
            worst: bad,
            checked,
        });
    }
    Ok(Report {
        name,
        checked,
        skipped_kinks: skipped,
        worst_ratio,
    })
}

/// Runs [`check`] and panics with a readable message on failure, or when more than
/// `max_skip_fraction` of the coordinates were skipped as kinks. For use in tests.
pub fn assert_gradients(d: &dyn Differentiable, cfg: &Config, max_skip_fraction: f64) -> Report {
    match check(d, cfg) {
        Ok(r) => {
            let total = r.checked + r.skipped_kinks;
            assert!(
                r.checked > 0,
                "{}: no coordinate could be checked ({} skipped as kinks)",
                r.name,
                r.skipped_kinks
            );
            assert!(
                (r.skipped_kinks as f64) <= max_skip_fraction * total as f64,
                "{}: {} of {} coordinates skipped as kinks (allowed fraction {})",
                r.name,
                r.skipped_kinks,
                total,
                max_skip_fraction
            );
            r
        }
        Err(e) => panic!("{e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Fn1<F: Fn(&[f32]) -> Vec<f32>, G: Fn(&[f32], &[f32]) -> Vec<f32>> {
        x: Vec<f32>,
        f: F,
        g: G,
    }
    impl<F: Fn(&[f32]) -> Vec<f32>, G: Fn(&[f32], &[f32]) -> Vec<f32>> Differentiable for Fn1<F, G> {
        fn name(&self) -> String {
            "test fn".into()
        }
        fn point(&self) -> Vec<f32> {
            self.x.clone()
        }
        fn forward(&self, x: &[f32]) -> Vec<f32> {
            (self.f)(x)
        }
        fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
            (self.g)(x, g)
        }
    }

    #[test]
    fn correct_gradient_of_a_product_passes() {
        // f(x, y) = [x y, sin x]
        let d = Fn1 {
            x: vec![0.7, -1.3],
            f: |x: &[f32]| vec![x[0] * x[1], x[0].sin()],
            g: |x: &[f32], g: &[f32]| vec![g[0] * x[1] + g[1] * x[0].cos(), g[0] * x[0]],
        };
        let r = check(&d, &Config::default()).unwrap();
        assert_eq!(r.checked, 2);
        assert!(r.worst_ratio < 0.5, "{r:?}");
    }

    #[test]
    fn wrong_gradient_is_caught() {
        // The gradient is off by 5 %: the harness must notice.
        let d = Fn1 {
            x: vec![0.7, -1.3],
            f: |x: &[f32]| vec![x[0] * x[1]],
            g: |x: &[f32], g: &[f32]| vec![1.05 * g[0] * x[1], g[0] * x[0]],
        };
        let e = check(&d, &Config::default()).unwrap_err();
        assert!(
            matches!(e, Failure::Mismatch { ref worst, .. } if worst.len() == 1 && worst[0].index == 0)
        );
    }

    #[test]
    fn kink_is_skipped_not_failed() {
        // relu at exactly 0 has no derivative; the harness skips it.
        let d = Fn1 {
            x: vec![0.0, 2.0],
            f: |x: &[f32]| x.iter().map(|v| v.max(0.0)).collect(),
            g: |x: &[f32], g: &[f32]| {
                x.iter()
                    .zip(g)
                    .map(|(v, g)| if *v > 0.0 { *g } else { 0.0 })
                    .collect()
            },
        };
        let r = check(&d, &Config::default()).unwrap();
        assert_eq!((r.checked, r.skipped_kinks), (1, 1));
    }

    #[test]
    fn strong_curvature_is_not_mistaken_for_a_kink() {
        // sin(40 x): the one-sided differences differ by about h * 1600, far above the
        // tolerance, yet the function is smooth and must be checked, not skipped.
        let d = Fn1 {
            x: vec![0.3, -0.2],
            f: |x: &[f32]| x.iter().map(|v| (40.0 * v).sin()).collect(),
            g: |x: &[f32], g: &[f32]| {
                x.iter()
                    .zip(g)
                    .map(|(v, g)| 40.0 * (40.0 * v).cos() * g)
                    .collect()
            },
        };
        let r = check(&d, &Config::default().with_step(1e-3)).unwrap();
        assert_eq!((r.checked, r.skipped_kinks), (2, 0));
    }

    #[test]
    fn wrong_lengths_and_non_finite_are_reported() {
        let d = Fn1 {
            x: vec![1.0],
            f: |x: &[f32]| vec![x[0]],
            g: |_: &[f32], _: &[f32]| vec![1.0, 2.0],
        };
        assert!(matches!(
            check(&d, &Config::default()),
            Err(Failure::Shape { .. })
        ));
        let d = Fn1 {
            x: vec![-1.0],
            f: |x: &[f32]| vec![x[0].sqrt()],
            g: |_: &[f32], g: &[f32]| g.to_vec(),
        };
        assert!(matches!(
            check(&d, &Config::default()),
            Err(Failure::NonFinite { .. })
        ));
    }

    #[test]
    fn cotangent_is_deterministic_and_bounded() {
        let a = cotangent(100, 7);
        assert_eq!(a, cotangent(100, 7));
        assert_ne!(a, cotangent(100, 8));
        assert!(a.iter().all(|v| (0.25..=1.0).contains(&v.abs())));
    }
}
