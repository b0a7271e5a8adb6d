//! The packed sample layout: a variable number of samples per ray (nerfacc's `ray_indices`
//! plus CSR offsets), as emitted by occupancy-grid marching ([`march`](crate::march)).

use crate::error::{check_finite, check_len, Error};
use crate::samples::Samples;

/// Samples along a batch of rays, each ray with its own number of samples (possibly 0).
///
/// With `m` samples in all over `n_rays` rays:
/// - `ray_offsets`: `[n_rays + 1]`, CSR offsets: the samples of ray `r` are
///   `ray_offsets[r]..ray_offsets[r + 1]`; `ray_offsets[0] = 0`, non-decreasing,
///   `ray_offsets[n_rays] = m`.
/// - `t`: `[m]`, the sample distances along `rays_d` (points `o + t d`, see
///   [`points_packed`](crate::points_packed)), non-decreasing within each ray.
/// - `deltas`: `[m]`, the length of the interval each sample stands for (`>= 0`); as in
///   [`Samples`], nerfacc's `t_starts = t` and `t_ends = t + deltas`.
/// - `ray_indices`: `[m]`, the ray of each sample (`ray_indices[j] = r` for `j` in ray `r`'s
///   range): redundant with the offsets, kept because per-sample gathers (points, directions)
///   and scatters (gradients into rays) want it. The name is nerfacc's and
///   [`points_packed`](crate::points_packed)'s.
///
/// Indices are `u32`, so `m` is at most `u32::MAX`. Build with [`PackedSamples::new`]
/// (which fills `ray_indices`) or [`PackedSamples::from_dense`]; fields built by hand can be
/// checked with [`validate`](Self::validate).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PackedSamples {
    /// CSR offsets, `[n_rays + 1]`.
    pub ray_offsets: Vec<u32>,
    /// Sample distances, `[m]`.
    pub t: Vec<f32>,
    /// Interval lengths, `[m]`.
    pub deltas: Vec<f32>,
    /// The ray of each sample, `[m]`.
    pub ray_indices: Vec<u32>,
}

impl PackedSamples {
    /// Packed samples from CSR offsets and per-sample `t` and `deltas`; `ray_indices` is
    /// derived from the offsets.
    ///
    /// ray_offsets: `[n_rays + 1]`, t: `[m]`, deltas: `[m]` with `m = ray_offsets[n_rays]`.
    ///
    /// Errors: as [`validate`](Self::validate).
    ///
    /// ```
    /// // ray 0: two samples, ray 1: none, ray 2: one
    /// let p = sampling::PackedSamples::new(vec![0, 2, 2, 3], vec![1.0, 1.5, 4.0], vec![0.5; 3]).unwrap();
    /// assert_eq!(p.ray_indices, vec![0, 0, 2]);
    /// assert_eq!(p.ray(1).unwrap(), (&[][..], &[][..]));
    /// assert_eq!(p.ray(2).unwrap(), (&[4.0][..], &[0.5][..]));
    /// ```
    pub fn new(ray_offsets: Vec<u32>, t: Vec<f32>, deltas: Vec<f32>) -> Result<Self, Error> {
        check_offsets(&ray_offsets, t.len())?;
        let mut ray_indices = Vec::with_capacity(t.len());
        for (r, w) in ray_offsets.windows(2).enumerate() {
            ray_indices.extend(std::iter::repeat_n(r as u32, (w[1] - w[0]) as usize));
        }
        let p = PackedSamples {
            ray_offsets,
            t,
            deltas,
            ray_indices,
        };
        p.validate()?;
        Ok(p)
    }

    /// `n_rays` rays with no samples: `ray_offsets = [0; n_rays + 1]`.
    pub fn empty(n_rays: usize) -> Self {
        PackedSamples {
            ray_offsets: vec![0; n_rays + 1],
            ..Default::default()
        }
    }

    /// The dense layout repacked: every ray keeps its `n_samples` samples.
    ///
    /// Errors: as [`Samples::validate`], and more than `u32::MAX` samples in all.
    pub fn from_dense(samples: &Samples) -> Result<Self, Error> {
        samples.validate()?;
        let total = samples.t.len();
        if total > u32::MAX as usize {
            return Err(Error::TooLarge {
                what: "total samples",
                max: u32::MAX as usize,
                got: total,
            });
        }
        let s = samples.n_samples as u32;
        let ray_offsets = (0..=samples.n_rays as u32).map(|r| r * s).collect();
        PackedSamples::new(ray_offsets, samples.t.clone(), samples.deltas.clone())
    }

    /// Number of rays, `ray_offsets.len() - 1` (0 for empty offsets, which
    /// [`validate`](Self::validate) refuses).
    pub fn n_rays(&self) -> usize {
        self.ray_offsets.len().saturating_sub(1)
    }

    /// Number of samples in all, `m = t.len()`.
    pub fn total(&self) -> usize {
        self.t.len()
    }

    /// Number of samples of ray `ray`, `ray_offsets[ray + 1] - ray_offsets[ray]`.
    ///
    /// Errors: `ray >= n_rays`, decreasing offsets at `ray`.
    pub fn count(&self, ray: usize) -> Result<usize, Error> {
        let (a, b) = self.range(ray)?;
        Ok(b - a)
    }

    /// The `(t, deltas)` of ray `ray`, each `[count(ray)]` (empty for a ray with no samples).
    ///
    /// Errors: `ray >= n_rays`; offsets that decrease at `ray` or point past `t` or `deltas`
    /// (hand-built fields). The values themselves are not checked (see
    /// [`validate`](Self::validate)).
    pub fn ray(&self, ray: usize) -> Result<(&[f32], &[f32]), Error> {
        let (a, b) = self.range(ray)?;
        check_len("packed t [m]", &self.t, self.deltas.len())?;
        if b > self.t.len() {
            return Err(Error::LengthMismatch {
                what: "packed t [m] (for ray_offsets)",
                expected: b,
                got: self.t.len(),
            });
        }
        Ok((&self.t[a..b], &self.deltas[a..b]))
    }

    fn range(&self, ray: usize) -> Result<(usize, usize), Error> {
        if ray >= self.n_rays() {
            return Err(Error::RayOutOfRange {
                ray,
                n_rays: self.n_rays(),
            });
        }
        let (a, b) = (self.ray_offsets[ray], self.ray_offsets[ray + 1]);
        if b < a {
            return Err(Error::OffsetsDecreasing {
                index: ray + 1,
                value: b,
                previous: a,
            });
        }
        Ok((a as usize, b as usize))
    }

    /// The interval ends `t_ends = t + deltas`, `[m]`.
    pub fn t_ends(&self) -> Vec<f32> {
        self.t
            .iter()
            .zip(&self.deltas)
            .map(|(t, d)| t + d)
            .collect()
    }

    /// Checks the layout: `ray_offsets` non-empty, starting at 0, non-decreasing and ending at
    /// `m = t.len()`; `deltas` and `ray_indices` of length `m`; `ray_indices` agreeing with
    /// the offsets; `t` and `deltas` finite, `deltas >= 0`, `t` non-decreasing within each ray.
    ///
    /// Errors: [`Error::EmptyOffsets`], [`Error::OffsetsStart`], [`Error::OffsetsDecreasing`],
    /// [`Error::LengthMismatch`], [`Error::RayIndexMismatch`], [`Error::NonFinite`],
    /// [`Error::Negative`], [`Error::NotSorted`], [`Error::TooLarge`] (`m > u32::MAX`).
    pub fn validate(&self) -> Result<(), Error> {
        check_offsets(&self.ray_offsets, self.t.len())?;
        check_len("packed deltas [m]", &self.deltas, self.t.len())?;
        if self.ray_indices.len() != self.t.len() {
            return Err(Error::LengthMismatch {
                what: "packed ray_indices [m]",
                expected: self.t.len(),
                got: self.ray_indices.len(),
            });
        }
        check_finite("packed t", &self.t)?;
        check_finite("packed deltas", &self.deltas)?;
        if let Some(index) = self.deltas.iter().position(|&d| d < 0.0) {
            return Err(Error::Negative {
                what: "packed deltas",
                index,
                value: self.deltas[index],
            });
        }
        for (ray, w) in self.ray_offsets.windows(2).enumerate() {
            let (a, b) = (w[0] as usize, w[1] as usize);
            for j in a..b {
                if self.ray_indices[j] != ray as u32 {
                    return Err(Error::RayIndexMismatch {
                        sample: j,
                        expected: ray as u32,
                        got: self.ray_indices[j],
                    });
                }
            }
            for pair in self.t[a..b].windows(2) {
                if pair[1] < pair[0] {
                    return Err(Error::NotSorted {
                        what: "packed t",
                        ray,
                        prev: pair[0],
                        next: pair[1],
                    });
                }
            }
        }
        Ok(())
    }
}

/// Checks CSR offsets over `m` samples: non-empty, `[0] = 0`, non-decreasing, `[last] = m`,
/// `m <= u32::MAX`.
fn check_offsets(offsets: &[u32], m: usize) -> Result<(), Error> {
    if m > u32::MAX as usize {
        return Err(Error::TooLarge {
            what: "total samples",
            max: u32::MAX as usize,
            got: m,
        });
    }
    let (&first, &last) = match (offsets.first(), offsets.last()) {
        (Some(f), Some(l)) => (f, l),
        _ => return Err(Error::EmptyOffsets),
    };
    if first != 0 {
        return Err(Error::OffsetsStart(first));
    }
    if let Some(i) = offsets.windows(2).position(|w| w[1] < w[0]) {
        return Err(Error::OffsetsDecreasing {
            index: i + 1,
            value: offsets[i + 1],
            previous: offsets[i],
        });
    }
    if last as usize != m {
        return Err(Error::LengthMismatch {
            what: "packed t [m] (m = ray_offsets[n_rays])",
            expected: last as usize,
            got: m,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_offsets_are_refused() {
        let t = vec![1.0, 2.0];
        let d = vec![0.5, 0.5];
        assert_eq!(
            PackedSamples::new(vec![], t.clone(), d.clone()),
            Err(Error::EmptyOffsets)
        );
        assert_eq!(
            PackedSamples::new(vec![1, 2], t.clone(), d.clone()),
            Err(Error::OffsetsStart(1))
        );
        assert_eq!(
            PackedSamples::new(vec![0, 2, 1, 2], t.clone(), d.clone()),
            Err(Error::OffsetsDecreasing {
                index: 2,
                value: 1,
                previous: 2
            })
        );
        assert!(matches!(
            PackedSamples::new(vec![0, 1], t.clone(), d.clone()),
            Err(Error::LengthMismatch {
                expected: 1,
                got: 2,
                ..
            })
        ));
        assert!(matches!(
            PackedSamples::new(vec![0, 2], t.clone(), vec![0.5]),
            Err(Error::LengthMismatch { .. })
        ));
        assert!(matches!(
            PackedSamples::new(vec![0, 2], vec![2.0, 1.0], d.clone()),
            Err(Error::NotSorted { ray: 0, .. })
        ));
        // decreasing t across rays is fine
        assert!(PackedSamples::new(vec![0, 1, 2], vec![2.0, 1.0], d).is_ok());
    }

    #[test]
    fn hand_built_fields_do_not_panic_the_accessors() {
        let p = PackedSamples {
            ray_offsets: vec![0, 3, 1],
            t: vec![1.0],
            deltas: vec![1.0],
            ray_indices: vec![0],
        };
        assert!(matches!(p.ray(0), Err(Error::LengthMismatch { .. })));
        assert!(matches!(p.ray(1), Err(Error::OffsetsDecreasing { .. })));
        assert!(matches!(p.ray(2), Err(Error::RayOutOfRange { .. })));
        let mut q = PackedSamples::new(vec![0, 1, 2], vec![1.0, 2.0], vec![1.0; 2]).unwrap();
        q.ray_indices[1] = 0;
        assert_eq!(
            q.validate(),
            Err(Error::RayIndexMismatch {
                sample: 1,
                expected: 1,
                got: 0
            })
        );
        assert_eq!(PackedSamples::default().n_rays(), 0);
        assert_eq!(
            PackedSamples::default().validate(),
            Err(Error::EmptyOffsets)
        );
    }
}
