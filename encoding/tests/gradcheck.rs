//! The positional encoding's backward against finite differences (shared harness `gradcheck`).
//!
//! Choosing the step. The top term `sin(w x)`, `w = 2^(L-1) pi`, has a central-difference
//! truncation error of relative size `(w h)^2 / 6`, so `h` must be well below `1 / w`: we take
//! `w h ~ 0.03-0.05` (relative truncation ~3e-4). The cost is rounding noise: each f32 output
//! carries ~1e-7 of error, so the difference quotient carries about
//! `1e-7 * sqrt(outputs per input) / (2h)` absolutely. The gradients themselves are of size
//! `w` (up to ~1600 at L = 10), so `atol` is set just above that noise and `rtol` above the
//! truncation; both are far below a real mistake, which `a_one_percent_error_is_caught` checks.
//!
//! Kinks. The encoding is smooth everywhere, but the harness flags a coordinate as a kink when
//! its one-sided differences disagree, and for a smooth function they differ by about
//! `h f''` ~ `h w^2 |g|`, which at these frequencies exceeds the flagging threshold long before
//! the central difference is inaccurate. So the checks here switch kink detection off
//! (`kink_factor = inf`) and allow no skipped coordinate.

use encoding::{Encoding, PositionalEncoding};
use gradcheck::{assert_gradients, check, Config, Differentiable};

/// The encoding at a point `x: [n, d]`; the checked vector is `x`.
struct Pe {
    pe: PositionalEncoding,
    x: Vec<f32>,
    /// Multiplies the analytic gradient (1 for the real thing; else a planted error).
    scale: f32,
}

impl Pe {
    fn new(d: usize, l: usize, x: Vec<f32>) -> Self {
        Pe {
            pe: PositionalEncoding::new(d, l).unwrap(),
            x,
            scale: 1.0,
        }
    }
}

impl Differentiable for Pe {
    fn name(&self) -> String {
        format!(
            "positional encoding d={} L={} include_input={}",
            self.pe.dims(),
            self.pe.num_freqs(),
            self.pe.include_input()
        )
    }
    fn point(&self) -> Vec<f32> {
        self.x.clone()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.pe.encode(x).unwrap()
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let mut gx = vec![0.0; x.len()];
        self.pe.backward(x, g, Some(&mut gx), &mut []).unwrap();
        gx.iter().map(|v| v * self.scale).collect()
    }
}

/// The harness settings with this step and tolerances, and no kink skipping (see above).
fn cfg(step: f64, atol: f64, rtol: f64) -> Config {
    Config {
        kink_factor: f64::INFINITY,
        ..Config::default().with_step(step).with_tolerance(atol, rtol)
    }
}

/// Deterministic points in [-1, 1].
fn ordinary_points(n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| ((i * 37 + 11) % 101) as f32 / 50.0 - 1.0 + 0.003 * i as f32 / n as f32)
        .collect()
}

#[test]
fn gradient_at_ordinary_inputs_l4() {
    // w = 8 pi ~ 25, h = 1e-3: w h = 0.025.
    let c = cfg(1e-3, 2e-3, 1e-3);
    let r = assert_gradients(&Pe::new(3, 4, ordinary_points(12)), &c, 0.0);
    println!("{r:?}");
    assert_eq!(r.checked, 12);
}

#[test]
fn gradient_at_ordinary_inputs_l10() {
    // w = 512 pi ~ 1608, h = 2e-5: w h = 0.032; noise ~ 1e-7 * sqrt(21) / 4e-5 ~ 1e-2.
    let c = cfg(2e-5, 5e-2, 1e-3);
    let r = assert_gradients(&Pe::new(3, 10, ordinary_points(12)), &c, 0.0);
    println!("{r:?}");
    assert_eq!(r.checked, 12);
}

#[test]
fn gradient_without_the_raw_input_and_in_two_dims() {
    let pe = PositionalEncoding::with_options(2, 5, false).unwrap();
    let c = cfg(5e-4, 2e-3, 1e-3);
    let piece = Pe {
        pe,
        x: ordinary_points(8),
        scale: 1.0,
    };
    let r = assert_gradients(&piece, &c, 0.0);
    println!("{r:?}");
    // x: [4 rows, 2 dims] = 8 coordinates, every one compared, none skipped
    assert_eq!(r.checked, 8);
    assert_eq!(r.skipped_kinks, 0);
}

#[test]
fn gradient_at_large_inputs_l6() {
    // w = 32 pi ~ 100. |x| ~ 4: h = 1e-4 * 4 = 4e-4, w h = 0.04.
    let x4 = vec![4.0, -4.0, 3.9, -3.7, 4.1, 3.3];
    let c = cfg(1e-4, 5e-3, 2e-3);
    let r = assert_gradients(&Pe::new(3, 6, x4), &c, 0.0);
    println!("{r:?}");
    // |x| ~ 100: h = 4e-6 * 100 = 4e-4 (about 50 ulps of x, the step actually taken is used).
    let x100 = vec![100.0, -100.0, 99.3, -101.7, 100.25, 98.6];
    let c = cfg(4e-6, 5e-3, 2e-3);
    let r = assert_gradients(&Pe::new(3, 6, x100), &c, 0.0);
    println!("{r:?}");
}

#[test]
fn gradient_at_zero_exactly() {
    // At x = 0 every sin term has slope w_k and every cos term slope 0.
    let c = cfg(1e-4, 5e-3, 2e-3);
    let r = assert_gradients(&Pe::new(3, 6, vec![0.0; 6]), &c, 0.0);
    println!("{r:?}");
    assert_eq!(r.checked, 6);
}

#[test]
fn a_one_percent_error_is_caught() {
    // The settings above are tight enough to see a 1 % error in the gradient.
    let mut piece = Pe::new(3, 10, ordinary_points(6));
    piece.scale = 1.01;
    let c = cfg(2e-5, 5e-2, 1e-3);
    assert!(check(&piece, &c).is_err());
    let mut piece = Pe::new(3, 6, vec![100.0, -100.0, 99.3, -101.7, 100.25, 98.6]);
    piece.scale = 1.01;
    let c = cfg(4e-6, 5e-3, 2e-3);
    assert!(check(&piece, &c).is_err());
}
