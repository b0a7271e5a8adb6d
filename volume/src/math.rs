//! Branch-free `f32` `exp(-x)` and `1 - exp(-x)` for `x >= 0`, written so that the compiler
//! vectorises loops over them (no libm call, no branch, no table).
//!
//! Both use the same Cody-Waite reduction `-x = k ln2 + r`, `|r| <= ln2 / 2`, and the Cephes
//! `expf` minimax polynomial `expm1(r) = r + r^2 P(r)` (degree 5 in `P`), then
//!
//! - `exp(-x) = 2^k (1 + expm1(r))`, one fused multiply-add,
//! - `1 - exp(-x) = (1 - 2^k) - 2^k expm1(r)`, one fused multiply-add; for `k = 0` (`x <= 0.35`)
//!   this is `-expm1(r)` itself, so tiny `x` keep full relative accuracy (no `1 - (1 - x)`).
//!
//! The argument is clamped before the reduction so that `2^k` is always a normal number:
//! [`exp_neg`] returns exactly 0 for `x > 87` (where `exp(-x) < 1.65e-38`, so the absolute
//! error is below that; the exact values there are at or near `f32`'s subnormal range), and
//! [`one_minus_exp_neg`] clamps `x` at 30 (where `1 - exp(-x)` is exactly 1 in `f32`).
//! NaN never comes out: `min` maps a NaN argument to the clamp bound (callers flag NaN input
//! separately). Accuracy against `f64`, unit-tested over the whole range (every 97th `f32`)
//! with a bound of 2 ulp: the worst errors seen are 0.99 ulp (`exp_neg`) and 0.84 ulp
//! (`one_minus_exp_neg`) with FMA. An exhaustive (ignored) test shows `exp_neg` is
//! non-increasing over every `f32` in `[0, 87]`, so transmittance never rises along a ray.
//!
//! With FMA available at compile time (the workspace builds with `target-cpu=native`) the
//! multiply-adds are fused; otherwise they are a multiply and an add. Either way each result
//! depends only on its argument, so loops over these functions give the same bits whatever
//! the vector width, chunking or thread count.

/// `log2(e)`.
const LOG2E: f32 = std::f32::consts::LOG2_E;
/// `ln 2 = LN2_HI + LN2_LO`; `LN2_HI` has 9 significant bits, so `k * LN2_HI` is exact for
/// `|k| < 2^15` and the first reduction step loses nothing.
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// `1.5 * 2^23`: adding it rounds a float of magnitude `< 2^22` to an integer (ties to even),
/// which then sits in the low mantissa bits.
const ROUND: f32 = 12_582_912.0;
/// Cephes `expf` coefficients: `exp(r) = 1 + r + r^2 P(r)` on `[-ln2/2, ln2/2]`.
const P: [f32; 6] = [
    1.987_569_2e-4,
    1.398_199_9e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    1.666_666_5e-1,
    0.5, // Cephes: 5.0000001201e-1, which rounds to 0.5 in f32
];

/// Largest `x` for which [`exp_neg`] computes `exp(-x)`; above it the result is 0.
pub(crate) const EXP_NEG_CUTOFF: f32 = 87.0;
/// `1 - exp(-x)` is exactly 1 in `f32` from `x = 17.33` on; clamping at 30 keeps `2^k` normal.
const ONE_MINUS_CLAMP: f32 = 30.0;

/// `a * b + c`, fused when the target has FMA.
#[inline(always)]
fn mul_add(a: f32, b: f32, c: f32) -> f32 {
    if cfg!(target_feature = "fma") {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// For `y` in `[-87.0, 0]` (already clamped): `(2^k, expm1(r))` with `y = k ln2 + r`.
#[inline(always)]
fn reduce(y: f32) -> (f32, f32) {
    let t = mul_add(y, LOG2E, ROUND);
    let kf = t - ROUND;
    // t's bits are ROUND's bits plus k (two's complement; |k| <= 126 < 2^22).
    let k = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let scale = f32::from_bits(((k + 127) as u32) << 23);
    let r = mul_add(kf, -LN2_HI, y);
    let r = mul_add(kf, -LN2_LO, r);
    let mut p = P[0];
    for &c in &P[1..] {
        p = mul_add(p, r, c);
    }
    (scale, mul_add(r * r, p, r))
}

/// `exp(-x)` for `x >= 0`: in `(0, 1]` for `x <= 87`, exactly 0 above (also for `x = inf`).
#[inline(always)]
pub(crate) fn exp_neg(x: f32) -> f32 {
    let (scale, em1) = reduce(-x.min(EXP_NEG_CUTOFF));
    let y = mul_add(scale, em1, scale);
    if x > EXP_NEG_CUTOFF {
        0.0
    } else {
        y
    }
}

/// `1 - exp(-x) = -expm1(-x)` for `x >= 0`: in `[0, 1]`, exactly 0 at `x = 0` and exactly 1
/// for `x >= 17.33` (also for `x = inf`).
#[inline(always)]
pub(crate) fn one_minus_exp_neg(x: f32) -> f32 {
    let (scale, em1) = reduce(-x.min(ONE_MINUS_CLAMP));
    mul_add(-scale, em1, 1.0 - scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error of `got` in units of the last place of the correctly rounded `want`.
    fn ulps(got: f32, want: f64) -> f64 {
        let w = want as f32;
        let ulp = (f32::from_bits(w.to_bits() + 1) - w) as f64;
        (got as f64 - want).abs() / ulp
    }

    /// Every `step`-th `f32` in `[lo, hi]` (by bit pattern, so dense in relative terms), and
    /// `hi` itself.
    fn floats(lo: f32, hi: f32, step: u32) -> impl Iterator<Item = f32> {
        (lo.to_bits()..hi.to_bits())
            .step_by(step as usize)
            .map(f32::from_bits)
            .chain([hi])
    }

    #[test]
    fn exp_neg_is_within_2_ulp_of_f64_and_exactly_0_past_the_cutoff() {
        let mut worst = 0.0f64;
        for x in floats(1e-30, EXP_NEG_CUTOFF, 97).chain([0.0, 1e-45, 0.5, 1.0, 2.0]) {
            let (got, want) = (exp_neg(x), (-(x as f64)).exp());
            worst = worst.max(ulps(got, want));
            assert!(
                ulps(got, want) <= 2.0,
                "exp(-{x:e}) = {got:e}, want {want:e}"
            );
            assert!(got > 0.0 && got <= 1.0);
        }
        eprintln!("exp_neg: worst {worst} ulp");
        assert!(worst > 0.0, "the comparison must see rounding at all");
        // Past the cutoff: exactly 0, an absolute error below exp(-87) < 1.7e-38.
        for x in floats(87.000_01, 1e30, 1001).chain([200.0, f32::MAX, f32::INFINITY]) {
            assert_eq!(exp_neg(x), 0.0, "x = {x:e}");
            assert!((-(x as f64)).exp() < 1.7e-38);
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-0.0), 1.0);
        assert!(!exp_neg(f32::NAN).is_nan());
    }

    #[test]
    fn one_minus_exp_neg_is_within_2_ulp_of_f64_over_the_whole_range() {
        let mut worst = 0.0f64;
        // Subnormal and tiny x (relative accuracy matters most there) up to past the clamp.
        for x in floats(1e-45, 1e30, 97).chain([0.5, 1.0, 17.0, 30.0, 1e33, f32::MAX]) {
            let (got, want) = (one_minus_exp_neg(x), -(-(x as f64)).exp_m1());
            worst = worst.max(ulps(got, want));
            assert!(
                ulps(got, want) <= 2.0,
                "1 - exp(-{x:e}) = {got:e}, want {want:e}"
            );
            assert!((0.0..=1.0).contains(&got));
        }
        eprintln!("one_minus_exp_neg: worst {worst} ulp");
        assert!(worst > 0.0);
        assert_eq!(one_minus_exp_neg(0.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(one_minus_exp_neg(17.4), 1.0);
        assert_eq!(one_minus_exp_neg(f32::INFINITY), 1.0);
        assert!(!one_minus_exp_neg(f32::NAN).is_nan());
    }

    #[test]
    fn exp_neg_is_non_increasing_across_every_reduction_boundary() {
        // Transmittance must not rise along a ray. The ignored test below checks every f32
        // (it passes); this fast one checks 4096 floats on either side of each x = (j + 1/2)
        // ln2, where k changes and the polynomial's two ends meet.
        let mut j = 0.5f64;
        while j * std::f64::consts::LN_2 < EXP_NEG_CUTOFF as f64 {
            let mid = (j * std::f64::consts::LN_2) as f32;
            let bits = mid.to_bits();
            let mut prev = exp_neg(f32::from_bits(bits - 4096));
            for b in bits - 4095..bits + 4096 {
                let x = f32::from_bits(b);
                let y = exp_neg(x);
                assert!(y <= prev, "exp(-x) rises at x = {x:e}: {y:e} > {prev:e}");
                prev = y;
            }
            j += 1.0;
        }
    }

    /// Exhaustive: every `f32` in `[0, 87]` (about 1.1e9 of them; a few seconds optimised).
    /// `cargo test -p volume --release -- --ignored`.
    #[test]
    #[ignore]
    fn exp_neg_is_non_increasing_everywhere() {
        let mut prev = exp_neg(0.0);
        for b in 1..=EXP_NEG_CUTOFF.to_bits() {
            let x = f32::from_bits(b);
            let y = exp_neg(x);
            assert!(y <= prev, "exp(-x) rises at x = {x:e}: {y:e} > {prev:e}");
            prev = y;
        }
    }
}
