//! Per-sample points and directions of [`PackedSamples`], in parallel.

use rayon::prelude::*;

use crate::error::Error;
use crate::packed::PackedSamples;
use crate::points::check_rays;

/// Samples per parallel task.
const CHUNK: usize = 4096;

impl PackedSamples {
    /// The point of every sample, `x[j] = o[ray] + t[j] d[ray]` with `ray = ray_indices[j]`:
    /// `[m, 3]` in sample order; bit for bit [`points_packed`](crate::points_packed) of
    /// `ray_indices` and `t`, computed in parallel (the result does not depend on the number of
    /// threads).
    ///
    /// rays_o: [n, 3], rays_d: [n, 3] with `n = n_rays()` (the rays the samples were marched
    /// along).
    ///
    /// Errors: `rays_o.len()` not a multiple of 3, `rays_d` of another length, `n` other than
    /// [`n_rays`](Self::n_rays), `ray_indices` of a length other than `t`'s, a ray index
    /// `>= n`.
    ///
    /// ```
    /// use sampling::PackedSamples;
    /// // ray 0 has no samples, ray 1 two: o = (0, 1, 0), d = (2, 0, 0), t = 1 and 1.5
    /// let s = PackedSamples::new(vec![0, 0, 2], vec![1.0, 1.5], vec![0.5; 2])?;
    /// let x = s.points(&[0.0; 3].iter().chain(&[0.0, 1.0, 0.0]).copied().collect::<Vec<_>>(),
    ///                  &[1.0, 0.0, 0.0, 2.0, 0.0, 0.0])?;
    /// assert_eq!(x, vec![2.0, 1.0, 0.0, 3.0, 1.0, 0.0]);
    /// # Ok::<(), sampling::Error>(())
    /// ```
    pub fn points(&self, rays_o: &[f32], rays_d: &[f32]) -> Result<Vec<f32>, Error> {
        let n = check_rays(rays_o, rays_d)?;
        self.check_gather(n)?;
        let mut x = vec![0.0f32; 3 * self.t.len()];
        x.par_chunks_mut(3 * CHUNK)
            .zip(self.t.par_chunks(CHUNK))
            .zip(self.ray_indices.par_chunks(CHUNK))
            .for_each(|((x, t), rays)| {
                for ((xi, &ti), &r) in x.chunks_exact_mut(3).zip(t).zip(rays) {
                    let r = 3 * r as usize;
                    for a in 0..3 {
                        xi[a] = rays_o[r + a] + ti * rays_d[r + a];
                    }
                }
            });
        Ok(x)
    }

    /// The direction of every sample's ray, `dirs[j] = d[ray_indices[j]]`: `[m, 3]` in sample
    /// order (the view directions for the direction encoding), in parallel.
    ///
    /// rays_d: [n, 3] with `n = n_rays()`.
    ///
    /// Errors: `rays_d.len()` not a multiple of 3, `n` other than [`n_rays`](Self::n_rays),
    /// `ray_indices` of a length other than `t`'s, a ray index `>= n`.
    pub fn directions(&self, rays_d: &[f32]) -> Result<Vec<f32>, Error> {
        let n = check_rays(rays_d, rays_d)?;
        self.check_gather(n)?;
        let mut out = vec![0.0f32; 3 * self.t.len()];
        out.par_chunks_mut(3 * CHUNK)
            .zip(self.ray_indices.par_chunks(CHUNK))
            .for_each(|(out, rays)| {
                for (oi, &r) in out.chunks_exact_mut(3).zip(rays) {
                    let r = 3 * r as usize;
                    oi.copy_from_slice(&rays_d[r..r + 3]);
                }
            });
        Ok(out)
    }

    /// Checks that per-sample gathers from `n` rays are in bounds.
    fn check_gather(&self, n: usize) -> Result<(), Error> {
        if n != self.n_rays() {
            return Err(Error::LengthMismatch {
                what: "rays [n, 3] (rows, n = n_rays of the samples)",
                expected: self.n_rays(),
                got: n,
            });
        }
        if self.ray_indices.len() != self.t.len() {
            return Err(Error::LengthMismatch {
                what: "packed ray_indices [m]",
                expected: self.t.len(),
                got: self.ray_indices.len(),
            });
        }
        if let Some(&bad) = self
            .ray_indices
            .par_iter()
            .find_first(|&&r| r as usize >= n)
        {
            return Err(Error::LengthMismatch {
                what: "rays [n, 3] (rows, for a ray index)",
                expected: bad as usize + 1,
                got: n,
            });
        }
        Ok(())
    }
}
