//! Importance (hierarchical) sampling by inverse CDF, and merging of sorted samples.

use rand::Rng;

use crate::error::{check_finite, check_len, check_sorted_rows, Error};
use crate::samples::{fill_deltas, Samples};
use crate::stratified::Mode;

/// Added to every bin's weight before normalising in [`importance`] and [`sample_pdf`]:
/// `p_k = (w_k + eps) / sum_j (w_j + eps)`.
///
/// It keeps the normaliser away from zero (a ray whose coarse weights are all zero, e.g. one
/// through empty space, falls back to equal mass per bin: uniform in `t` when the bins have
/// equal widths) and leaves every bin a little mass. The value is the original NeRF's `1e-5`;
/// against weights that sum to about 1 it moves about `N * 1e-5` of the mass.
pub const WEIGHT_EPSILON: f32 = 1e-5;

fn check_weights(weights: &[f32], expected: usize) -> Result<(), Error> {
    check_len("weights [n, n_bins]", weights, expected)?;
    check_finite("weights", weights)?;
    if let Some(index) = weights.iter().position(|&w| w < 0.0) {
        return Err(Error::Negative {
            what: "weights",
            index,
            value: weights[index],
        });
    }
    Ok(())
}

/// Importance samples from a coarse pass: `n_fine` new `t` per ray drawn from the
/// piecewise-constant pdf that puts mass `weights[r, i] + eps` on the interval
/// `[t_i, t_i + delta_i]` of sample `i` ([`WEIGHT_EPSILON`]).
///
/// coarse: [`Samples`] [n, s]; weights: [n, s] (e.g. the coarse compositing weights
/// `T_i (1 - exp(-sigma_i delta_i))`, >= 0); returns [`Samples`] [n, n_fine], sorted along each
/// ray, within `[t_0, t_{s-1} + delta_{s-1}]`, with deltas to the next sample and the last
/// delta up to the end of that range ([`deltas_from_t_to_end`](crate::deltas_from_t_to_end)).
/// Why `[t_i, t_i + delta_i]`: that is the slab that volume compositing gives weight `w_i`
/// (`alpha_i = 1 - exp(-sigma_i delta_i)`, density `sigma_i` on it), so the fine samples follow
/// exactly the ray-termination distribution that the coarse render assumed. For midpoint
/// samples these intervals are the stratification bins shifted by half a bin (together
/// `[near + w/2, far + w/2]`, `w` the bin width); to draw from the stratification bins
/// `[e_i, e_{i+1}]` instead, pass their edges to [`sample_pdf`].
///
/// Not differentiable (the samples are treated as constants, as in NeRF). See [`sample_pdf`]
/// for the method and the modes, and [`merge`] to combine the result with the coarse samples.
///
/// Errors: `n_fine == 0`; invalid `coarse` ([`Samples::validate`]); weights of the wrong
/// length, non-finite or negative.
pub fn importance<R: Rng + ?Sized>(
    coarse: &Samples,
    weights: &[f32],
    n_fine: usize,
    mode: Mode,
    rng: &mut R,
) -> Result<Samples, Error> {
    if n_fine == 0 {
        return Err(Error::Zero { what: "n_fine" });
    }
    coarse.validate()?;
    let s = coarse.n_samples;
    check_weights(weights, coarse.n_rays * s)?;
    if coarse.n_rays.checked_mul(n_fine).is_none() {
        return Err(Error::ShapeTooLarge {
            n_rays: coarse.n_rays,
            n_samples: n_fine,
        });
    }
    sample_rays(
        coarse.n_rays,
        s,
        n_fine,
        weights,
        mode,
        rng,
        |ray, edges| {
            let ct = coarse.ray_t(ray)?;
            edges[..s].copy_from_slice(ct);
            edges[s] = ct[s - 1] + coarse.ray_deltas(ray)?[s - 1];
            Ok(())
        },
    )
}

/// Inverse-CDF sampling of a piecewise-constant pdf given by bin edges and weights.
///
/// edges: [n, n_bins + 1], non-decreasing along each ray; weights: [n, n_bins], >= 0.
/// Per ray, bin `k = [e_k, e_{k+1}]` gets probability `p_k = (w_k + eps) / sum_j (w_j + eps)`
/// ([`WEIGHT_EPSILON`]), uniform inside the bin; with `c_k = sum_{j<k} p_j` (in `f64`), a
/// number `u` in `[0, 1)` maps to `t = e_k + (u - c_k) / p_k (e_{k+1} - e_k)` for the `k` with
/// `c_k <= u < c_{k+1}` (bins of zero mass are never chosen).
///
/// The `n_new` numbers are stratified in `[0, 1)`: `u_j = (j + 1/2) / M` for
/// [`Mode::Midpoint`] (deterministic, evaluation) and `u_j = (j + v_j) / M`, `v_j ~ U[0, 1)`
/// from `rng`, for [`Mode::Jitter`] (training; each `u_j` pooled over `j` is uniform in
/// `[0, 1)`, so the samples follow the pdf, with less variance than independent draws). Since
/// the `u_j` increase, the samples come out sorted without a sort, in one pass over the bins:
/// O(n_bins + n_new) per ray, no allocation per ray.
///
/// Returns [`Samples`] [n, n_new] in `[e_0, e_{n_bins}]`, deltas to the next sample and the
/// last delta `e_{n_bins} - t_last`.
///
/// Errors: `n_bins == 0`, `n_new == 0`, edges or weights of the wrong length, non-finite
/// edges or weights, negative weights, decreasing edges.
///
/// ```
/// // two bins [0, 1] and [1, 3]; all mass on the second: the midpoint numbers
/// // u = 0.25, 0.75 map (almost: eps) to 1 + 0.25 * 2 = 1.5 and 1 + 0.75 * 2 = 2.5
/// let mut rng = rand::rngs::mock::StepRng::new(0, 0);
/// let s = sampling::sample_pdf(&[0.0, 1.0, 3.0], &[0.0, 1.0], 2, 2, sampling::Mode::Midpoint, &mut rng).unwrap();
/// assert!((s.t[0] - 1.5).abs() < 1e-4 && (s.t[1] - 2.5).abs() < 1e-4);
/// ```
pub fn sample_pdf<R: Rng + ?Sized>(
    edges: &[f32],
    weights: &[f32],
    n_bins: usize,
    n_new: usize,
    mode: Mode,
    rng: &mut R,
) -> Result<Samples, Error> {
    if n_bins == 0 {
        return Err(Error::Zero { what: "n_bins" });
    }
    if n_new == 0 {
        return Err(Error::Zero { what: "n_new" });
    }
    if !edges.len().is_multiple_of(n_bins + 1) {
        return Err(Error::NotMultiple {
            what: "edges [n, n_bins + 1]",
            width: n_bins + 1,
            got: edges.len(),
        });
    }
    let n = edges.len() / (n_bins + 1);
    check_finite("edges", edges)?;
    check_sorted_rows("edges", edges, n_bins + 1)?;
    check_weights(weights, n * n_bins)?;
    sample_rays(n, n_bins, n_new, weights, mode, rng, |ray, ray_edges| {
        ray_edges.copy_from_slice(&edges[ray * (n_bins + 1)..(ray + 1) * (n_bins + 1)]);
        Ok(())
    })
}

/// [`sample_ray`] over `n_rays` rays of `n_bins` bins (validated input): `n_new` samples per
/// ray, ray `r`'s bin edges ([n_bins + 1]) written by `ray_edges(r, edges)`, its weights
/// `weights[r * n_bins..(r + 1) * n_bins]`. Returns [`Samples`] [n_rays, n_new].
///
/// Errors: those of `ray_edges`.
fn sample_rays<R: Rng + ?Sized>(
    n_rays: usize,
    n_bins: usize,
    n_new: usize,
    weights: &[f32],
    mode: Mode,
    rng: &mut R,
    mut ray_edges: impl FnMut(usize, &mut [f32]) -> Result<(), Error>,
) -> Result<Samples, Error> {
    let mut edges = vec![0.0f32; n_bins + 1];
    let mut scratch = Scratch::new(n_bins);
    let mut t = vec![0.0f32; n_rays * n_new];
    let mut deltas = vec![0.0f32; n_rays * n_new];
    for ray in 0..n_rays {
        ray_edges(ray, &mut edges)?;
        let out = ray * n_new..(ray + 1) * n_new;
        sample_ray(
            &edges,
            &weights[ray * n_bins..(ray + 1) * n_bins],
            &mut scratch,
            mode,
            rng,
            &mut t[out.clone()],
            &mut deltas[out],
        );
    }
    Ok(Samples {
        n_rays,
        n_samples: n_new,
        t,
        deltas,
    })
}

/// Per-call scratch of [`sample_ray`]: the cdf `c_k` ([s + 1]) and the slopes
/// `(e_{k+1} - e_k) / p_k` ([s]), in `f64`.
struct Scratch {
    cdf: Vec<f64>,
    slope: Vec<f64>,
}

impl Scratch {
    fn new(s: usize) -> Self {
        Scratch {
            cdf: vec![0.0; s + 1],
            slope: vec![0.0; s],
        }
    }
}

/// One ray of inverse-CDF sampling (validated input).
#[inline]
fn sample_ray<R: Rng + ?Sized>(
    edges: &[f32],
    weights: &[f32],
    scratch: &mut Scratch,
    mode: Mode,
    rng: &mut R,
    t: &mut [f32],
    deltas: &mut [f32],
) {
    let s = weights.len();
    let (cdf, slope) = (&mut scratch.cdf[..s + 1], &mut scratch.slope[..s]);
    let eps = WEIGHT_EPSILON as f64;
    let mut acc = 0.0f64;
    cdf[0] = 0.0;
    for k in 0..s {
        acc += weights[k] as f64 + eps;
        cdf[k + 1] = acc;
    }
    let inv = 1.0 / acc;
    for c in cdf[1..s].iter_mut() {
        *c *= inv;
    }
    cdf[s] = 1.0;
    for k in 0..s {
        let mass = cdf[k + 1] - cdf[k];
        slope[k] = if mass > 0.0 {
            (edges[k + 1] as f64 - edges[k] as f64) / mass
        } else {
            0.0
        };
    }
    let m = t.len();
    let inv_m = 1.0 / m as f64;
    let mut k = 0usize;
    for j in 0..m {
        let v = match mode {
            Mode::Midpoint => 0.5,
            Mode::Jitter => rng.gen::<f32>() as f64,
        };
        let u = (j as f64 + v) * inv_m;
        while k + 1 < s && cdf[k + 1] <= u {
            k += 1;
        }
        // t = e_k + (u - c_k) / p_k (e_{k+1} - e_k), kept inside [e_k, e_{k+1}]
        let (lo, hi) = (edges[k] as f64, edges[k + 1] as f64);
        t[j] = (lo + (u - cdf[k]) * slope[k]).clamp(lo, hi) as f32;
    }
    fill_deltas(t, deltas, (edges[s] - t[m - 1]).max(0.0));
}

/// Merges two sets of samples of the same rays into one, sorted along each ray (the coarse
/// and fine samples that the fine network of hierarchical sampling evaluates).
///
/// a: [n, s_a], b: [n, s_b], each sorted along each ray; returns [n, s_a + s_b] sorted, with
/// `delta_i = t_{i+1} - t_i` and the last delta up to the later of the two ranges' ends
/// (`max(a.t_last + a.delta_last, b.t_last + b.delta_last)`): for fine samples drawn by
/// [`importance`] from `a`, that is the end of the coarse range. Ties keep `a`'s sample first.
///
/// Errors: invalid `a` or `b` ([`Samples::validate`]), different `n_rays`.
pub fn merge(a: &Samples, b: &Samples) -> Result<Samples, Error> {
    a.validate()?;
    b.validate()?;
    if a.n_rays != b.n_rays {
        return Err(Error::LengthMismatch {
            what: "second samples' n_rays",
            expected: a.n_rays,
            got: b.n_rays,
        });
    }
    let (sa, sb) = (a.n_samples, b.n_samples);
    let s = sa + sb;
    let mut t = vec![0.0f32; a.n_rays * s];
    let mut deltas = vec![0.0f32; a.n_rays * s];
    for ray in 0..a.n_rays {
        let (ta, tb) = (a.ray_t(ray)?, b.ray_t(ray)?);
        let end_a = ta[sa - 1] + a.ray_deltas(ray)?[sa - 1];
        let end_b = tb[sb - 1] + b.ray_deltas(ray)?[sb - 1];
        let out = &mut t[ray * s..(ray + 1) * s];
        let (mut i, mut j) = (0, 0);
        for o in out.iter_mut() {
            if j == sb || (i < sa && ta[i] <= tb[j]) {
                *o = ta[i];
                i += 1;
            } else {
                *o = tb[j];
                j += 1;
            }
        }
        let last = end_a.max(end_b) - out[s - 1];
        fill_deltas(out, &mut deltas[ray * s..(ray + 1) * s], last.max(0.0));
    }
    Ok(Samples {
        n_rays: a.n_rays,
        n_samples: s,
        t,
        deltas,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn merge_hand_worked() {
        // a: t = [1, 3], deltas [2, 2] (ends at 5); b: t = [2, 4.5], deltas [2.5, 0.5] (ends at 5)
        // merged t = [1, 2, 3, 4.5], deltas = [1, 1, 1.5, 5 - 4.5]
        let a = Samples {
            n_rays: 1,
            n_samples: 2,
            t: vec![1.0, 3.0],
            deltas: vec![2.0, 2.0],
        };
        let b = Samples {
            n_rays: 1,
            n_samples: 2,
            t: vec![2.0, 4.5],
            deltas: vec![2.5, 0.5],
        };
        let m = merge(&a, &b).unwrap();
        assert_eq!(m.t, vec![1.0, 2.0, 3.0, 4.5]);
        assert_eq!(m.deltas, vec![1.0, 1.0, 1.5, 0.5]);
    }

    #[test]
    fn importance_rejects_bad_weights() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let c = crate::midpoints(2, crate::Bounds::global(2.0, 6.0), 4).unwrap();
        assert!(matches!(
            importance(&c, &[0.1; 7], 8, Mode::Jitter, &mut rng),
            Err(Error::LengthMismatch {
                expected: 8,
                got: 7,
                ..
            })
        ));
        let mut w = [0.1; 8];
        w[5] = -0.5;
        assert!(matches!(
            importance(&c, &w, 8, Mode::Jitter, &mut rng),
            Err(Error::Negative { index: 5, .. })
        ));
        w[5] = f32::NAN;
        assert!(matches!(
            importance(&c, &w, 8, Mode::Jitter, &mut rng),
            Err(Error::NonFinite { index: 5, .. })
        ));
        assert!(matches!(
            importance(&c, &[0.1; 8], 0, Mode::Jitter, &mut rng),
            Err(Error::Zero { .. })
        ));
        assert!(matches!(
            sample_pdf(&[0.0, 2.0, 1.0], &[1.0, 1.0], 2, 4, Mode::Jitter, &mut rng),
            Err(Error::NotSorted { .. })
        ));
    }

    #[test]
    fn huge_weight_leaves_zero_mass_bins_unvisited() {
        // weight 1e30 on bin 1 of [0,1],[1,2],[2,3]: eps / 1e30 vanishes in f64 next to 1, so
        // bins 0 and 2 have (almost) no mass and every sample lies in [1, 2].
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let s = sample_pdf(
            &[0.0, 1.0, 2.0, 3.0],
            &[0.0, 1.0e30, 0.0],
            3,
            64,
            Mode::Jitter,
            &mut rng,
        )
        .unwrap();
        assert!(s.t.iter().all(|t| (1.0..=2.0).contains(t)), "{:?}", s.t);
    }
}
