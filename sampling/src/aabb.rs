//! Ray / axis-aligned box intersection of many rays by the slab method ([`Aabb::hit`]).

use camera::{Aabb, RayBoxHit};

use crate::error::{check_finite, Error};
use crate::points::check_rays;

/// The checks of rays that meet a box: `rays_o`, `rays_d` both `[n, 3]`, finite, no zero
/// direction. Returns `n`.
pub(crate) fn check_box_rays(rays_o: &[f32], rays_d: &[f32]) -> Result<usize, Error> {
    let n = check_rays(rays_o, rays_d)?;
    check_finite("rays_o", rays_o)?;
    check_finite("rays_d", rays_d)?;
    if let Some(ray) = rays_d
        .chunks_exact(3)
        .position(|d| d[0] == 0.0 && d[1] == 0.0 && d[2] == 0.0)
    {
        return Err(Error::ZeroDirection { ray });
    }
    Ok(n)
}

/// Intersections of many rays `o + t d` with a box, by the slab method.
///
/// rays_o: [n, 3], rays_d: [n, 3] (any non-zero length; `t` is in units of `|d|`); returns
/// `[n]` entries, `Some(RayBoxHit { t_near, t_far })` where the ray's line is in the box for
/// `t` in `[t_near, t_far]` and `t_far > 0`, `None` for a miss (including a box wholly behind
/// the origin, and a ray that only leaves the box at its origin).
///
/// The method is [`Aabb::hit`]'s: per axis, the slab `[min_a, max_a]` is crossed at
/// `(min_a - o_a) / d_a` and `(max_a - o_a) / d_a`, and a zero component never forms `0 * inf`,
/// so the results are never NaN. A ray that starts inside the box gets `t_near < 0` (the
/// entry behind it), not clamped: clamp with `t_near.max(0.0)` or the scene's near before
/// stratified sampling with per-ray bounds.
///
/// Errors: `rays_o.len()` not a multiple of 3, `rays_d` of another length, non-finite
/// origins or directions, a zero direction.
///
/// ```
/// use camera::Aabb;
/// use sampling::ray_aabb;
/// let cube = Aabb::new([-1.0; 3], [1.0; 3]).unwrap();
/// // from (0, 0, -5) along +z: enters z = -1 at t = 4, leaves z = 1 at t = 6
/// let hits = ray_aabb(&[0.0, 0.0, -5.0], &[0.0, 0.0, 1.0], &cube).unwrap();
/// let hit = hits[0].unwrap();
/// assert_eq!((hit.t_near, hit.t_far), (4.0, 6.0));
/// ```
pub fn ray_aabb(
    rays_o: &[f32],
    rays_d: &[f32],
    aabb: &Aabb,
) -> Result<Vec<Option<RayBoxHit>>, Error> {
    check_box_rays(rays_o, rays_d)?;
    Ok(rays_o
        .chunks_exact(3)
        .zip(rays_d.chunks_exact(3))
        .map(|(o, d)| aabb.hit([o[0], o[1], o[2]], [d[0], d[1], d[2]]))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_errors() {
        let b = Aabb::new([-1.0; 3], [1.0; 3]).unwrap();
        assert!(matches!(
            ray_aabb(&[0.0; 6], &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &b),
            Err(Error::ZeroDirection { ray: 1 })
        ));
        assert!(matches!(
            ray_aabb(&[0.0; 3], &[f32::INFINITY, 0.0, 0.0], &b),
            Err(Error::NonFinite { .. })
        ));
    }
}
