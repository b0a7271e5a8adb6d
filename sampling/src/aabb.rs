//! Ray / axis-aligned box intersection by the slab method.

use crate::error::{check_finite, Error};
use crate::points::check_rays;

/// An axis-aligned box `[min, max]` (the scene's bounds; later the occupancy grid's domain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    min: [f32; 3],
    max: [f32; 3],
}

/// Where a ray `o + t d` is inside a box: `t` in `[t_near, t_far]`.
///
/// `t_near` is negative when the origin is inside the box (the ray entered behind its
/// origin) and `t_far > 0` always; for sampling clamp it, `t_near.max(near)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayBoxHit {
    /// Entry distance (negative when the origin is inside).
    pub t_near: f32,
    /// Exit distance, `> 0` and `>= t_near`.
    pub t_far: f32,
}

impl Aabb {
    /// The box `[min, max]`; a flat box (`min == max` on an axis) is allowed.
    ///
    /// Errors: non-finite corners, `min > max` on an axis.
    pub fn new(min: [f32; 3], max: [f32; 3]) -> Result<Self, Error> {
        check_finite("box min", &min)?;
        check_finite("box max", &max)?;
        for axis in 0..3 {
            if min[axis] > max[axis] {
                return Err(Error::BoxMinAboveMax {
                    axis,
                    min: min[axis],
                    max: max[axis],
                });
            }
        }
        Ok(Aabb { min, max })
    }

    /// The minimum corner.
    pub fn min(&self) -> [f32; 3] {
        self.min
    }

    /// The maximum corner.
    pub fn max(&self) -> [f32; 3] {
        self.max
    }

    /// Whether `p` lies in the closed box.
    pub fn contains(&self, p: [f32; 3]) -> bool {
        (0..3).all(|a| self.min[a] <= p[a] && p[a] <= self.max[a])
    }

    /// Intersection of one ray `o + t d` with the box (see [`ray_aabb`] for the method).
    ///
    /// Errors: non-finite `o` or `d`, `d = 0`.
    pub fn intersect(&self, o: [f32; 3], d: [f32; 3]) -> Result<Option<RayBoxHit>, Error> {
        check_finite("ray origin", &o)?;
        check_finite("ray direction", &d)?;
        if d == [0.0; 3] {
            return Err(Error::ZeroDirection { ray: 0 });
        }
        Ok(self.intersect_unchecked(o, d))
    }

    /// The slab method on validated input (finite `o`, finite non-zero `d`).
    #[inline]
    fn intersect_unchecked(&self, o: [f32; 3], d: [f32; 3]) -> Option<RayBoxHit> {
        let mut t_near = f32::NEG_INFINITY;
        let mut t_far = f32::INFINITY;
        for a in 0..3 {
            if d[a] == 0.0 {
                // Parallel to the slab: no constraint if inside it, a miss if outside.
                if o[a] < self.min[a] || o[a] > self.max[a] {
                    return None;
                }
            } else {
                // Division (not multiplication by 1/d) so that a tiny d and o on a face give
                // 0 / d = 0, never 0 * inf = NaN; numerators are finite or +-inf, so no NaN.
                let t0 = (self.min[a] - o[a]) / d[a];
                let t1 = (self.max[a] - o[a]) / d[a];
                let (lo, hi) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
                t_near = t_near.max(lo);
                t_far = t_far.min(hi);
            }
        }
        if t_near <= t_far && t_far > 0.0 {
            Some(RayBoxHit { t_near, t_far })
        } else {
            None
        }
    }
}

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
/// Per axis `a`, the slab `[min_a, max_a]` is crossed at `(min_a - o_a) / d_a` and
/// `(max_a - o_a) / d_a`; `t_near` is the largest entry, `t_far` the smallest exit. A zero
/// component `d_a = 0` (either sign) gives the slab `(-inf, inf)` when `min_a <= o_a <= max_a`
/// and a miss otherwise, so no `0 * inf` is ever formed: the results are never NaN (and finite
/// for finite input, since `d != 0`). A ray that starts inside the box gets `t_near < 0` (the
/// entry behind it), not clamped: clamp with `t_near.max(0.0)` or the scene's near before
/// stratified sampling with per-ray bounds. A ray grazing an edge or a face may give
/// `t_near == t_far`.
///
/// Errors: `rays_o.len()` not a multiple of 3, `rays_d` of another length, non-finite
/// origins or directions, a zero direction.
///
/// ```
/// use sampling::{ray_aabb, Aabb};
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
        .map(|(o, d)| aabb.intersect_unchecked([o[0], o[1], o[2]], [d[0], d[1], d[2]]))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_errors() {
        assert!(matches!(
            Aabb::new([0.0, 1.0, 0.0], [1.0, 0.0, 1.0]),
            Err(Error::BoxMinAboveMax { axis: 1, .. })
        ));
        assert!(matches!(
            Aabb::new([0.0, f32::NAN, 0.0], [1.0; 3]),
            Err(Error::NonFinite { .. })
        ));
        let b = Aabb::new([-1.0; 3], [1.0; 3]).unwrap();
        assert!(matches!(
            ray_aabb(&[0.0; 6], &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], &b),
            Err(Error::ZeroDirection { ray: 1 })
        ));
        assert!(matches!(
            b.intersect([0.0; 3], [f32::INFINITY, 0.0, 0.0]),
            Err(Error::NonFinite { .. })
        ));
    }
}
