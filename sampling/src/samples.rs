//! The `Samples` struct and the interval lengths (`deltas`) between samples.

use crate::error::{check_finite, check_len, check_sorted_rows, Error};

/// Sample distances along a batch of rays, every ray with the same number of samples.
///
/// - `t`: [n_rays, n_samples], row-major, non-decreasing along each ray (distances along
///   `rays_d`, so points are `o + t d`; see [`points`](crate::points)).
/// - `deltas`: [n_rays, n_samples], the length of the interval that sample `i` stands for:
///   `deltas[i] = t[i + 1] - t[i]`, and for the last sample the length of the last bin (see
///   [`deltas_from_t`]). In nerfacc's vocabulary `t_starts = t` and `t_ends = t + deltas`
///   ([`Samples::t_ends`]); the intervals tile `[t[0], t[n_samples - 1] + deltas[n_samples - 1]]`.
///
/// A later packed layout (variable samples per ray, for occupancy-grid marching) will live
/// beside this one as its own type; this one stays the dense [n_rays, n_samples] case.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    /// Number of rays.
    pub n_rays: usize,
    /// Samples per ray.
    pub n_samples: usize,
    /// Sample distances, [n_rays, n_samples].
    pub t: Vec<f32>,
    /// Interval lengths, [n_rays, n_samples].
    pub deltas: Vec<f32>,
}

impl Samples {
    /// Checks the shape only: `n_samples > 0`, `n_rays * n_samples` fits in `usize`, and
    /// `t.len() == deltas.len() == n_rays * n_samples`. Cheap (no pass over the values); every
    /// accessor below calls it, so none of them can panic or underflow on hand-built fields.
    fn check_shape(&self) -> Result<usize, Error> {
        if self.n_samples == 0 {
            return Err(Error::Zero { what: "n_samples" });
        }
        let len = self
            .n_rays
            .checked_mul(self.n_samples)
            .ok_or(Error::ShapeTooLarge {
                n_rays: self.n_rays,
                n_samples: self.n_samples,
            })?;
        check_len("samples t [n_rays, n_samples]", &self.t, len)?;
        check_len("samples deltas [n_rays, n_samples]", &self.deltas, len)?;
        Ok(len)
    }

    /// The distances of ray `ray`: `t[ray, ..]` (`[n_samples]`).
    ///
    /// Errors: a bad shape (`n_samples == 0`, `t` or `deltas` not of length
    /// `n_rays * n_samples`), `ray >= n_rays`. The values themselves are not checked (see
    /// [`validate`](Self::validate)).
    pub fn ray_t(&self, ray: usize) -> Result<&[f32], Error> {
        self.check_ray(ray)?;
        Ok(&self.t[ray * self.n_samples..(ray + 1) * self.n_samples])
    }

    /// The interval lengths of ray `ray`: `deltas[ray, ..]` (`[n_samples]`).
    ///
    /// Errors: as [`ray_t`](Self::ray_t).
    pub fn ray_deltas(&self, ray: usize) -> Result<&[f32], Error> {
        self.check_ray(ray)?;
        Ok(&self.deltas[ray * self.n_samples..(ray + 1) * self.n_samples])
    }

    fn check_ray(&self, ray: usize) -> Result<(), Error> {
        self.check_shape()?;
        if ray >= self.n_rays {
            return Err(Error::RayOutOfRange {
                ray,
                n_rays: self.n_rays,
            });
        }
        Ok(())
    }

    /// The interval ends `t_ends = t + deltas`, [n_rays, n_samples] (nerfacc's `t_ends`; the
    /// starts are `t`).
    ///
    /// Errors: a bad shape, as [`ray_t`](Self::ray_t). With `n_rays == 0` the result is empty.
    pub fn t_ends(&self) -> Result<Vec<f32>, Error> {
        self.check_shape()?;
        Ok(self
            .t
            .iter()
            .zip(&self.deltas)
            .map(|(t, d)| t + d)
            .collect())
    }

    /// The end of each ray's sampled range, `t[last] + deltas[last]`, `[n_rays]`.
    ///
    /// Errors: a bad shape (in particular `n_samples == 0`, where there is no last sample), as
    /// [`ray_t`](Self::ray_t). With `n_rays == 0` the result is empty.
    pub fn range_ends(&self) -> Result<Vec<f32>, Error> {
        self.check_shape()?;
        Ok(self
            .t
            .chunks_exact(self.n_samples)
            .zip(self.deltas.chunks_exact(self.n_samples))
            .map(|(t, d)| t[self.n_samples - 1] + d[self.n_samples - 1])
            .collect())
    }

    /// Checks that the shapes agree with `n_rays` and `n_samples`, that `t` and `deltas` are
    /// finite, `deltas >= 0` and `t` non-decreasing along each ray.
    ///
    /// Errors: `n_samples == 0`, `n_rays * n_samples` overflowing `usize`, wrong lengths,
    /// non-finite values, a negative delta, `t` decreasing along a ray.
    pub fn validate(&self) -> Result<(), Error> {
        self.check_shape()?;
        check_finite("samples t", &self.t)?;
        check_finite("samples deltas", &self.deltas)?;
        if let Some(index) = self.deltas.iter().position(|&d| d < 0.0) {
            return Err(Error::Negative {
                what: "samples deltas",
                index,
                value: self.deltas[index],
            });
        }
        check_sorted_rows("samples t", &self.t, self.n_samples)
    }
}

/// Interval lengths from sample distances: `delta_i = t_{i+1} - t_i`, and `delta_{last} = last`.
///
/// t: [n, n_samples], non-decreasing along each ray; returns deltas: [n, n_samples].
///
/// Why the last interval is a finite `last` and not the original NeRF's `1e10`: with stratified
/// samples in `[near, far]` the last sample stands for the last bin, whose length is the bin
/// width `(far - near) / N` (pass that as `last`), so at evaluation every delta equals the
/// course's `step_size = (far - near) / N`. An "infinite" last slab would make the last sample
/// absorb all light left along the ray; here the light that passes `far` is left to the
/// opacity (`1 - T_final`) and the background colour, which `volume` composites.
///
/// Errors: `n_samples == 0`, `t.len()` not a multiple of `n_samples`, non-finite `t` or
/// `last`, `last < 0`, `t` decreasing along a ray.
///
/// ```
/// let d = sampling::deltas_from_t(&[2.0, 3.0, 5.0], 3, 1.0).unwrap();
/// assert_eq!(d, vec![1.0, 2.0, 1.0]);
/// ```
pub fn deltas_from_t(t: &[f32], n_samples: usize, last: f32) -> Result<Vec<f32>, Error> {
    check_t(t, n_samples)?;
    check_finite("last", &[last])?;
    if last < 0.0 {
        return Err(Error::Negative {
            what: "last",
            index: 0,
            value: last,
        });
    }
    let mut deltas = vec![0.0; t.len()];
    for (row_t, row_d) in t
        .chunks_exact(n_samples)
        .zip(deltas.chunks_exact_mut(n_samples))
    {
        fill_deltas(row_t, row_d, last);
    }
    Ok(deltas)
}

/// Interval lengths up to a per-ray end: `delta_i = t_{i+1} - t_i` and
/// `delta_{last} = ends[ray] - t_{last}`, so that the intervals tile `[t_0, ends[ray]]`.
///
/// t: [n, n_samples] non-decreasing along each ray; ends: `[n]` with `ends[ray] >= t_last`;
/// returns deltas: [n, n_samples]. Used for importance samples and merged samples, whose last
/// interval ends where the coarse range ends.
///
/// Errors: as [`deltas_from_t`], plus `ends.len() != n`, non-finite ends, `ends[ray] < t_last`.
pub fn deltas_from_t_to_end(t: &[f32], n_samples: usize, ends: &[f32]) -> Result<Vec<f32>, Error> {
    check_t(t, n_samples)?;
    let n = t.len() / n_samples;
    check_len("ends [n]", ends, n)?;
    check_finite("ends", ends)?;
    let mut deltas = vec![0.0; t.len()];
    for (ray, (row_t, row_d)) in t
        .chunks_exact(n_samples)
        .zip(deltas.chunks_exact_mut(n_samples))
        .enumerate()
    {
        let t_last = row_t[n_samples - 1];
        if ends[ray] < t_last {
            return Err(Error::NotSorted {
                what: "t then ends",
                ray,
                prev: t_last,
                next: ends[ray],
            });
        }
        fill_deltas(row_t, row_d, ends[ray] - t_last);
    }
    Ok(deltas)
}

fn check_t(t: &[f32], n_samples: usize) -> Result<(), Error> {
    if n_samples == 0 {
        return Err(Error::Zero { what: "n_samples" });
    }
    if !t.len().is_multiple_of(n_samples) {
        return Err(Error::NotMultiple {
            what: "t [n, n_samples]",
            width: n_samples,
            got: t.len(),
        });
    }
    check_finite("t", t)?;
    check_sorted_rows("t", t, n_samples)
}

/// One ray: `d_i = t_{i+1} - t_i`, `d_last = last`. Assumes equal, non-zero lengths.
#[inline]
pub(crate) fn fill_deltas(t: &[f32], deltas: &mut [f32], last: f32) {
    let s = t.len();
    for i in 0..s - 1 {
        deltas[i] = t[i + 1] - t[i];
    }
    deltas[s - 1] = last;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand_built(n_rays: usize, n_samples: usize, len: usize) -> Samples {
        Samples {
            n_rays,
            n_samples,
            t: vec![1.0; len],
            deltas: vec![0.5; len],
        }
    }

    #[test]
    fn accessors_refuse_zero_samples_instead_of_underflowing() {
        // n_samples == 0 used to compute `(r + 1) * 0 - 1` in range_ends and underflow
        let s = hand_built(2, 0, 0);
        let zero = Error::Zero { what: "n_samples" };
        assert_eq!(s.range_ends(), Err(zero.clone()));
        assert_eq!(s.t_ends(), Err(zero.clone()));
        assert_eq!(s.ray_t(0), Err(zero.clone()));
        assert_eq!(s.ray_deltas(0), Err(zero.clone()));
        assert_eq!(s.validate(), Err(zero));
    }

    #[test]
    fn accessors_refuse_bad_shapes_and_rays() {
        // t shorter than n_rays * n_samples = 6
        let short = hand_built(2, 3, 5);
        assert!(matches!(
            short.range_ends(),
            Err(Error::LengthMismatch {
                expected: 6,
                got: 5,
                ..
            })
        ));
        assert!(matches!(short.ray_t(1), Err(Error::LengthMismatch { .. })));
        assert!(matches!(short.t_ends(), Err(Error::LengthMismatch { .. })));
        // n_rays * n_samples overflows usize
        let huge = hand_built(usize::MAX, 2, 0);
        assert!(matches!(
            huge.range_ends(),
            Err(Error::ShapeTooLarge { .. })
        ));
        assert!(matches!(huge.validate(), Err(Error::ShapeTooLarge { .. })));
        assert!(matches!(
            huge.ray_deltas(3),
            Err(Error::ShapeTooLarge { .. })
        ));
        // ray out of range
        let ok = hand_built(2, 3, 6);
        assert_eq!(ok.ray_t(2), Err(Error::RayOutOfRange { ray: 2, n_rays: 2 }));
        assert_eq!(ok.ray_t(1), Ok(&[1.0, 1.0, 1.0][..]));
        // every end is t + delta = 1 + 0.5
        assert_eq!(ok.range_ends(), Ok(vec![1.5, 1.5]));
        // no rays: empty results, not errors
        let none = hand_built(0, 3, 0);
        assert_eq!(none.range_ends(), Ok(vec![]));
        assert_eq!(none.t_ends(), Ok(vec![]));
    }

    #[test]
    fn deltas_to_end_uses_each_rays_end() {
        // ray 0: t = [1, 2], end 4 -> [1, 2]; ray 1: t = [0, 0.5], end 0.5 -> [0.5, 0]
        let d = deltas_from_t_to_end(&[1.0, 2.0, 0.0, 0.5], 2, &[4.0, 0.5]).unwrap();
        assert_eq!(d, vec![1.0, 2.0, 0.5, 0.0]);
    }

    #[test]
    fn deltas_reject_bad_input() {
        assert_eq!(
            deltas_from_t(&[1.0], 0, 1.0),
            Err(Error::Zero { what: "n_samples" })
        );
        assert!(matches!(
            deltas_from_t(&[1.0, 2.0, 3.0], 2, 1.0),
            Err(Error::NotMultiple { .. })
        ));
        assert!(matches!(
            deltas_from_t(&[2.0, 1.0], 2, 1.0),
            Err(Error::NotSorted { ray: 0, .. })
        ));
        assert!(matches!(
            deltas_from_t(&[1.0, f32::NAN], 2, 1.0),
            Err(Error::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            deltas_from_t(&[1.0, 2.0], 2, -1.0),
            Err(Error::Negative { .. })
        ));
        assert!(matches!(
            deltas_from_t_to_end(&[1.0, 2.0], 2, &[1.5]),
            Err(Error::NotSorted { .. })
        ));
    }
}
