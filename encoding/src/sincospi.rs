//! `sin(pi * 2^k * x)` and `cos(pi * 2^k * x)` in `f32` with exact argument reduction.
//!
//! The naive `((2^k * PI) * x).sin()` rounds its argument: an absolute error of about
//! `|arg| * 2^-24` radians before `sin` even starts. Here the argument is never formed.
//! Instead, with `t = 2^(k+1) * x` (a power-of-two scaling, exact in `f32` for every input;
//! overflow to infinity is handled below):
//!
//! 1. `n = round(t)` (an integer-valued `f32`) and `u = t - n` in `[-1/2, 1/2]`; the
//!    subtraction is exact (Sterbenz: `u` is a multiple of `ulp(t)` no larger than `|t|`);
//! 2. `sin(pi/2 u)` and `cos(pi/2 u)` by odd/even polynomials on `|pi/2 u| <= pi/4`
//!    (Taylor to degree 9 and 10: truncation below 2e-9, far under an `f32` ulp);
//! 3. the quadrant `q = n mod 4` rotates them:
//!    `sin(pi/2 t) = [s, c, -s, -c][q]`, `cos(pi/2 t) = [c, -s, -c, s][q]`.
//!
//! `|t| >= 2^26` means `t` is a multiple of 4 (its ulp is at least 8), so `sin = 0`,
//! `cos = 1` exactly; clamping `t` to `+-2^26` keeps that answer (and maps an overflowed
//! `+-inf` there too), so `n` always fits an `i32`. The only errors left are the few `f32`
//! roundings of the polynomial (under 2 ulp of the result; 9.8e-8 measured).
//!
//! The loops are branch-free over contiguous slices so that they vectorise.

/// `sin(pi/2 u)`, odd Taylor coefficients in `u`: `(-1)^k (pi/2)^(2k+1) / (2k+1)!`.
const S1: f32 = std::f32::consts::FRAC_PI_2;
const S3: f32 = -0.645_964_1;
const S5: f32 = 0.079_692_626;
const S7: f32 = -0.004_681_754;
const S9: f32 = 0.000_160_441_18;
/// `cos(pi/2 u)`, even Taylor coefficients in `u`: `(-1)^k (pi/2)^(2k) / (2k)!`.
const C2: f32 = -1.233_700_6;
const C4: f32 = 0.253_669_5;
const C6: f32 = -0.020_863_48;
const C8: f32 = 0.000_919_260_3;
const C10: f32 = -2.520_204_2e-5;

/// `|t|` at and above which `t` is a multiple of 4 in `f32`.
const T_CLAMP: f32 = 67_108_864.0; // 2^26

/// `(sin(pi/2 t), cos(pi/2 t))` for finite or infinite `t` (not NaN).
#[inline(always)]
pub(crate) fn sincos_half_pi(t: f32) -> (f32, f32) {
    let t = t.clamp(-T_CLAMP, T_CLAMP);
    let n = t.round_ties_even();
    let u = t - n;
    let q = (n as i32) as u32;
    let u2 = u * u;
    let s = u * (S1 + u2 * (S3 + u2 * (S5 + u2 * (S7 + u2 * S9))));
    let c = 1.0 + u2 * (C2 + u2 * (C4 + u2 * (C6 + u2 * (C8 + u2 * C10))));
    // Odd quadrants swap sin and cos; bit 1 of q (resp. q + 1) negates sin (resp. cos).
    let swap = q & 1 == 1;
    let (sv, cv) = if swap { (c, s) } else { (s, c) };
    let sin_sign = (q & 2) << 30;
    let cos_sign = (q.wrapping_add(1) & 2) << 30;
    (
        f32::from_bits(sv.to_bits() ^ sin_sign),
        f32::from_bits(cv.to_bits() ^ cos_sign),
    )
}

/// For every `i`: `sin[i] = sin(pi * 2^k * x[i])`, `cos[i] = cos(pi * 2^k * x[i])`.
///
/// `k` must be below 127 so that `2^(k+1)` is a finite `f32`; all slices the same length.
#[inline]
pub(crate) fn sincos_pi_pow2(x: &[f32], k: u32, sin: &mut [f32], cos: &mut [f32]) {
    debug_assert!(k < 127);
    let scale = f32::from_bits((127 + k + 1) << 23); // 2^(k+1), exact
    let m = x.len().min(sin.len()).min(cos.len());
    let (x, sin, cos) = (&x[..m], &mut sin[..m], &mut cos[..m]);
    for i in 0..m {
        let (s, c) = sincos_half_pi(x[i] * scale);
        sin[i] = s;
        cos[i] = c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadrants_and_exact_values() {
        // t = 2x: x = 0, 1/2, 1, 3/2, 2 are the four quadrants and back.
        let cases = [
            (0.0f32, 0.0f32, 1.0f32),
            (0.5, 1.0, 0.0),
            (1.0, 0.0, -1.0),
            (1.5, -1.0, 0.0),
            (2.0, 0.0, 1.0),
            (-0.5, -1.0, 0.0),
        ];
        for (x, s, c) in cases {
            let (gs, gc) = sincos_half_pi(2.0 * x);
            assert_eq!((gs, gc), (s, c), "x = {x}: got ({gs}, {gc})");
        }
    }

    #[test]
    fn huge_and_infinite_arguments_are_even_multiples() {
        for t in [
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e30,
            -1e30,
            T_CLAMP,
            2.0 * T_CLAMP,
        ] {
            assert_eq!(sincos_half_pi(t), (0.0, 1.0), "t = {t}");
        }
        // Below the clamp, t is an integer and its quadrant counts:
        // 2^23 + 1 = 1 mod 4 -> (1, 0); 2^24 + 2 = 2 mod 4 -> (0, -1).
        assert_eq!(sincos_half_pi(8_388_609.0), (1.0, 0.0));
        assert_eq!(sincos_half_pi(16_777_218.0), (0.0, -1.0));
    }

    #[test]
    fn matches_f64_on_a_dense_grid() {
        let mut worst = 0.0f64;
        for i in -100_000..=100_000 {
            let x = i as f32 * 1e-5;
            let (s, c) = sincos_half_pi(2.0 * x);
            let a = std::f64::consts::PI * x as f64;
            worst = worst
                .max((s as f64 - a.sin()).abs())
                .max((c as f64 - a.cos()).abs());
        }
        assert!(worst < 2.5e-7, "worst {worst:e}");
    }
}
