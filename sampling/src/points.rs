//! Points along rays, `x = o + t d`, and directions repeated per sample.

use crate::error::{check_len, Error};

/// `rays_o`, `rays_d` both `[n, 3]`; returns `n`.
pub(crate) fn check_rays(rays_o: &[f32], rays_d: &[f32]) -> Result<usize, Error> {
    if !rays_o.len().is_multiple_of(3) {
        return Err(Error::NotMultiple {
            what: "rays_o [n, 3]",
            width: 3,
            got: rays_o.len(),
        });
    }
    check_len("rays_d [n, 3]", rays_d, rays_o.len())?;
    Ok(rays_o.len() / 3)
}

/// Sample points `x[r, i] = o[r] + t[r, i] d[r]`.
///
/// rays_o: [n, 3], rays_d: [n, 3], t: [n, n_samples]; returns x: [n * n_samples, 3] (row
/// `r * n_samples + i` is sample `i` of ray `r`). Linear in `t` and `d`: `dx/dt = d`,
/// `dx/do = I`. Non-finite inputs propagate to the output (only the shapes are checked).
///
/// Errors: `n_samples == 0`, `rays_o.len()` not a multiple of 3, `rays_d` or `t` of the
/// wrong length.
///
/// ```
/// // o = (1, 0, 0), d = (0, 0, 2), t = [1, 3] -> (1, 0, 2), (1, 0, 6)
/// let x = sampling::points(&[1.0, 0.0, 0.0], &[0.0, 0.0, 2.0], &[1.0, 3.0], 2).unwrap();
/// assert_eq!(x, vec![1.0, 0.0, 2.0, 1.0, 0.0, 6.0]);
/// ```
pub fn points(
    rays_o: &[f32],
    rays_d: &[f32],
    t: &[f32],
    n_samples: usize,
) -> Result<Vec<f32>, Error> {
    let mut x = vec![0.0f32; t.len() * 3];
    points_into(rays_o, rays_d, t, n_samples, &mut x)?;
    Ok(x)
}

/// [`points`] into a caller's buffer `x`: [n * n_samples, 3] (reused between steps).
///
/// Errors: as [`points`], plus `x` of the wrong length.
pub fn points_into(
    rays_o: &[f32],
    rays_d: &[f32],
    t: &[f32],
    n_samples: usize,
    x: &mut [f32],
) -> Result<(), Error> {
    if n_samples == 0 {
        return Err(Error::Zero { what: "n_samples" });
    }
    let n = check_rays(rays_o, rays_d)?;
    check_len("t [n, n_samples]", t, n * n_samples)?;
    check_len("x [n * n_samples, 3]", x, n * n_samples * 3)?;
    for (((o, d), row_t), row_x) in rays_o
        .chunks_exact(3)
        .zip(rays_d.chunks_exact(3))
        .zip(t.chunks_exact(n_samples))
        .zip(x.chunks_exact_mut(3 * n_samples))
    {
        let (ox, oy, oz) = (o[0], o[1], o[2]);
        let (dx, dy, dz) = (d[0], d[1], d[2]);
        for (ti, xi) in row_t.iter().zip(row_x.chunks_exact_mut(3)) {
            xi[0] = ox + ti * dx;
            xi[1] = oy + ti * dy;
            xi[2] = oz + ti * dz;
        }
    }
    Ok(())
}

/// Points of packed samples (variable samples per ray): `x[j] = o[ray_indices[j]] + t[j] d[ray_indices[j]]`.
///
/// rays_o: [n, 3], rays_d: [n, 3], ray_indices: `[m]` (each < n), t: `[m]`; returns x: [m, 3].
/// The layout of occupancy-grid marching, where each ray keeps only its samples in occupied
/// cells.
///
/// Errors: `rays_o.len()` not a multiple of 3, `rays_d` of the wrong length,
/// `ray_indices.len() != t.len()`, a ray index `>= n` (reported as a length mismatch).
pub fn points_packed(
    rays_o: &[f32],
    rays_d: &[f32],
    ray_indices: &[u32],
    t: &[f32],
) -> Result<Vec<f32>, Error> {
    let n = check_rays(rays_o, rays_d)?;
    check_len("t [m]", t, ray_indices.len())?;
    if let Some(&bad) = ray_indices.iter().find(|&&r| r as usize >= n) {
        return Err(Error::LengthMismatch {
            what: "rays_o [n, 3] (rows, for a ray index)",
            expected: bad as usize + 1,
            got: n,
        });
    }
    let mut x = vec![0.0f32; t.len() * 3];
    for ((&r, ti), xi) in ray_indices.iter().zip(t).zip(x.chunks_exact_mut(3)) {
        let r = r as usize * 3;
        for a in 0..3 {
            xi[a] = rays_o[r + a] + ti * rays_d[r + a];
        }
    }
    Ok(x)
}

/// Each ray's direction repeated for its samples (the view direction of every point, for the
/// direction encoder).
///
/// rays_d: [n, 3]; returns [n * n_samples, 3] (row `r * n_samples + i` is `d[r]`).
///
/// Errors: `n_samples == 0`, `rays_d.len()` not a multiple of 3.
///
/// ```
/// let d = sampling::repeat_directions(&[0.0, 0.0, 1.0], 2).unwrap();
/// assert_eq!(d, vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
/// ```
pub fn repeat_directions(rays_d: &[f32], n_samples: usize) -> Result<Vec<f32>, Error> {
    if n_samples == 0 {
        return Err(Error::Zero { what: "n_samples" });
    }
    if !rays_d.len().is_multiple_of(3) {
        return Err(Error::NotMultiple {
            what: "rays_d [n, 3]",
            width: 3,
            got: rays_d.len(),
        });
    }
    let mut out = Vec::with_capacity(rays_d.len() * n_samples);
    for d in rays_d.chunks_exact(3) {
        for _ in 0..n_samples {
            out.extend_from_slice(d);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_points_match_dense_points() {
        let o = [0.0, 1.0, 2.0, -1.0, 0.0, 0.5];
        let d = [1.0, 0.0, 0.0, 0.0, 0.5, 0.5];
        let t = [1.0, 2.0, 3.0, 4.0];
        let dense = points(&o, &d, &t, 2).unwrap();
        let packed = points_packed(&o, &d, &[0, 0, 1, 1], &t).unwrap();
        assert_eq!(dense, packed);
        assert!(matches!(
            points_packed(&o, &d, &[0, 2], &t[..2]),
            Err(Error::LengthMismatch { .. })
        ));
    }

    #[test]
    fn points_reject_bad_shapes() {
        assert!(matches!(
            points(&[0.0; 3], &[0.0; 6], &[1.0], 1),
            Err(Error::LengthMismatch { .. })
        ));
        assert!(matches!(
            points(&[0.0; 3], &[0.0; 3], &[1.0, 2.0, 3.0], 2),
            Err(Error::LengthMismatch { .. })
        ));
        assert!(matches!(
            points(&[0.0; 4], &[0.0; 4], &[], 1),
            Err(Error::NotMultiple { .. })
        ));
        assert!(matches!(
            repeat_directions(&[0.0; 3], 0),
            Err(Error::Zero { .. })
        ));
    }
}
