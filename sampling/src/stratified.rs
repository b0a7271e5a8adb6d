//! Stratified sampling of `t` in `[near, far]`: jittered (training) or bin midpoints (evaluation).

use rand::Rng;

use crate::error::{check_finite, check_len, Error};
use crate::samples::{fill_deltas, Samples};

/// How a sample is placed in its bin (stratified sampling) or how the uniform numbers of
/// inverse-CDF sampling are drawn ([`importance`](crate::importance)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Training: one uniform draw per bin, `t_i = e_i + u_i (e_{i+1} - e_i)`, `u_i ~ U[0, 1)`.
    Jitter,
    /// Evaluation: deterministic bin centres, `t_i = (e_i + e_{i+1}) / 2`.
    Midpoint,
}

/// The interval `[near, far]` that each ray is sampled in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bounds<'a> {
    /// The same `[near, far]` for every ray (the course: near 2, far 6).
    Global {
        /// Near bound, finite and >= 0.
        near: f32,
        /// Far bound, finite and > near.
        far: f32,
    },
    /// One `[near[r], far[r]]` per ray, e.g. from a ray-box intersection
    /// ([`ray_aabb`](crate::ray_aabb)); rays that miss must be left out or given an interval by
    /// the caller (there is no empty interval here).
    PerRay {
        /// Near bounds, `[n_rays]`, finite and >= 0.
        near: &'a [f32],
        /// Far bounds, `[n_rays]`, finite and > near.
        far: &'a [f32],
    },
}

impl Bounds<'static> {
    /// `Bounds::Global { near, far }`.
    pub fn global(near: f32, far: f32) -> Self {
        Bounds::Global { near, far }
    }
}

impl Bounds<'_> {
    /// The `(near, far)` of ray `ray` (assumes validated bounds).
    #[inline]
    fn of(&self, ray: usize) -> (f32, f32) {
        match *self {
            Bounds::Global { near, far } => (near, far),
            Bounds::PerRay { near, far } => (near[ray], far[ray]),
        }
    }
}

/// Checks one `[near, far]` split into `n` bins.
fn check_range(near: f32, far: f32, n: usize, ray: Option<usize>) -> Result<(), Error> {
    let index = ray.unwrap_or(0);
    if !near.is_finite() {
        return Err(Error::NonFinite {
            what: "near",
            index,
            value: near,
        });
    }
    if !far.is_finite() {
        return Err(Error::NonFinite {
            what: "far",
            index,
            value: far,
        });
    }
    if near < 0.0 {
        return Err(Error::NegativeNear { near, ray });
    }
    if near >= far {
        return Err(Error::NearNotBelowFar { near, far, ray });
    }
    // Consecutive edges near + i w must be distinct f32 numbers: ask for a bin width of at
    // least 4 ulps of the largest bound.
    let width = (far - near) / n as f32;
    if width <= 4.0 * f32::EPSILON * far {
        return Err(Error::BinsTooNarrow {
            near,
            far,
            n_samples: n,
            ray,
        });
    }
    Ok(())
}

fn check_bounds(n_rays: usize, bounds: &Bounds<'_>, n_samples: usize) -> Result<(), Error> {
    if n_samples == 0 {
        return Err(Error::Zero { what: "n_samples" });
    }
    match *bounds {
        Bounds::Global { near, far } => check_range(near, far, n_samples, None),
        Bounds::PerRay { near, far } => {
            check_len("near [n_rays]", near, n_rays)?;
            check_len("far [n_rays]", far, n_rays)?;
            check_finite("near", near)?;
            check_finite("far", far)?;
            for r in 0..n_rays {
                check_range(near[r], far[r], n_samples, Some(r))?;
            }
            Ok(())
        }
    }
}

/// Stratified samples: `n_samples` bins per ray with edges `e_i = near + i (far - near) / N`
/// (`e_N = far`), one sample per bin.
///
/// - [`Mode::Jitter`] (training): `t_i = e_i + u_i (e_{i+1} - e_i)` with one `u_i ~ U[0, 1)`
///   per bin drawn from `rng` (ray by ray, bin by bin: the same seed gives the same samples);
///   `t_i` is kept strictly below `e_{i+1}`, so every delta is > 0.
/// - [`Mode::Midpoint`] (evaluation): `t_i = near + (i + 1/2) (far - near) / N`; `rng` is not
///   touched (see [`midpoints`] for a call without one).
///
/// Returns [`Samples`] with t: [n_rays, n_samples], sorted, exactly one per bin, in
/// `[near, far)`; deltas: [n_rays, n_samples] with `delta_i = t_{i+1} - t_i` and the last
/// delta the bin width `(far - near) / N` (see [`deltas_from_t`](crate::deltas_from_t) for
/// why). With `Midpoint` every delta is stored as exactly the bin width (which `t_{i+1} - t_i`
/// equals up to rounding), the course's `step_size`.
///
/// Errors: `n_samples == 0`; non-finite near or far; `near < 0` (samples behind the origin
/// are refused: clamp a ray-box `t_near` with `max(0)` first); `near >= far`; bins narrower
/// than 4 ulps of `far`; per-ray arrays whose length is not `n_rays`. `n_rays == 0` gives
/// empty samples.
///
/// ```
/// use rand::SeedableRng;
/// use sampling::{stratified, Bounds, Mode};
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
/// let s = stratified(1, Bounds::global(2.0, 6.0), 4, Mode::Midpoint, &mut rng).unwrap();
/// // bin width (6 - 2) / 4 = 1: centres 2.5, 3.5, 4.5, 5.5
/// assert_eq!(s.t, vec![2.5, 3.5, 4.5, 5.5]);
/// assert_eq!(s.deltas, vec![1.0; 4]);
/// ```
pub fn stratified<R: Rng + ?Sized>(
    n_rays: usize,
    bounds: Bounds<'_>,
    n_samples: usize,
    mode: Mode,
    rng: &mut R,
) -> Result<Samples, Error> {
    check_bounds(n_rays, &bounds, n_samples)?;
    let len = n_rays * n_samples;
    let mut t = vec![0.0f32; len];
    let mut deltas = vec![0.0f32; len];
    for (ray, (row_t, row_d)) in t
        .chunks_exact_mut(n_samples)
        .zip(deltas.chunks_exact_mut(n_samples))
        .enumerate()
    {
        let (near, far) = bounds.of(ray);
        let width = (far - near) / n_samples as f32;
        match mode {
            Mode::Jitter => {
                jitter_ray(near, far, width, row_t, rng);
                fill_deltas(row_t, row_d, width);
            }
            Mode::Midpoint => {
                for (i, ti) in row_t.iter_mut().enumerate() {
                    *ti = near + (i as f32 + 0.5) * width;
                }
                row_d.fill(width);
            }
        }
    }
    Ok(Samples {
        n_rays,
        n_samples,
        t,
        deltas,
    })
}

/// Bin midpoints, `stratified(.., Mode::Midpoint, ..)` without a random generator.
///
/// Same shapes, formulas and errors as [`stratified`].
pub fn midpoints(n_rays: usize, bounds: Bounds<'_>, n_samples: usize) -> Result<Samples, Error> {
    stratified(
        n_rays,
        bounds,
        n_samples,
        Mode::Midpoint,
        &mut rand::rngs::mock::StepRng::new(0, 0),
    )
}

/// One ray of jittered samples; `near >= 0`, edges distinct (validated).
#[inline]
fn jitter_ray<R: Rng + ?Sized>(near: f32, far: f32, width: f32, t: &mut [f32], rng: &mut R) {
    let n = t.len();
    let mut lo = near;
    for i in 0..n {
        let hi = if i + 1 == n {
            far
        } else {
            near + (i + 1) as f32 * width
        };
        let u: f32 = rng.gen();
        let ti = lo + u * (hi - lo);
        // Rounding may land on hi; keep the sample in [lo, hi). hi > lo >= 0, so the float
        // just below hi is >= lo.
        t[i] = if ti < hi {
            ti
        } else {
            f32::from_bits(hi.to_bits() - 1)
        };
        lo = hi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn jitter_hand_worked_with_fixed_draws() {
        // StepRng yields u = 0 for every draw: t_i = e_i = 2, 3, 4, 5 (width (6 - 2) / 4 = 1)
        let mut rng = rand::rngs::mock::StepRng::new(0, 0);
        let s = stratified(1, Bounds::global(2.0, 6.0), 4, Mode::Jitter, &mut rng).unwrap();
        assert_eq!(s.t, vec![2.0, 3.0, 4.0, 5.0]);
        assert_eq!(s.deltas, vec![1.0; 4]);
    }

    #[test]
    fn jitter_never_reaches_the_upper_edge() {
        // u = 1 - 2^-24 (largest draw) still gives t < e_{i+1}
        let mut rng = rand::rngs::mock::StepRng::new(u64::MAX, 0);
        let s = stratified(1, Bounds::global(2.0, 6.0), 64, Mode::Jitter, &mut rng).unwrap();
        for (i, t) in s.t.iter().enumerate() {
            let hi = if i == 63 {
                6.0
            } else {
                2.0 + (i + 1) as f32 / 16.0
            };
            assert!(*t < hi, "t {t} reached edge {hi}");
        }
        assert!(s.deltas.iter().all(|d| *d > 0.0));
    }

    #[test]
    fn errors_for_bad_bounds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut run = |b: Bounds<'_>, n: usize| stratified(2, b, n, Mode::Jitter, &mut rng);
        assert!(matches!(
            run(Bounds::global(6.0, 2.0), 4),
            Err(Error::NearNotBelowFar { ray: None, .. })
        ));
        assert!(matches!(
            run(Bounds::global(2.0, 2.0), 4),
            Err(Error::NearNotBelowFar { .. })
        ));
        assert!(matches!(
            run(Bounds::global(f32::NAN, 2.0), 4),
            Err(Error::NonFinite { what: "near", .. })
        ));
        assert!(matches!(
            run(Bounds::global(0.0, f32::INFINITY), 4),
            Err(Error::NonFinite { what: "far", .. })
        ));
        assert!(matches!(
            run(Bounds::global(-1.0, 2.0), 4),
            Err(Error::NegativeNear { .. })
        ));
        assert!(matches!(
            run(Bounds::global(2.0, 6.0), 0),
            Err(Error::Zero { .. })
        ));
        assert!(matches!(
            run(Bounds::global(1.0e6, 1.0e6 + 1.0), 64),
            Err(Error::BinsTooNarrow { .. })
        ));
        let near = [2.0, 3.0];
        let far = [6.0, 3.0];
        assert!(matches!(
            run(
                Bounds::PerRay {
                    near: &near,
                    far: &far
                },
                4
            ),
            Err(Error::NearNotBelowFar { ray: Some(1), .. })
        ));
        assert!(matches!(
            run(
                Bounds::PerRay {
                    near: &near[..1],
                    far: &far
                },
                4
            ),
            Err(Error::LengthMismatch {
                expected: 2,
                got: 1,
                ..
            })
        ));
    }

    #[test]
    fn midpoints_match_stratified_midpoint() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let a = stratified(3, Bounds::global(0.5, 4.0), 7, Mode::Midpoint, &mut rng).unwrap();
        let b = midpoints(3, Bounds::global(0.5, 4.0), 7).unwrap();
        assert_eq!(a, b);
    }
}
