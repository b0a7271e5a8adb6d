//! The axis-aligned box of a scene, and where a ray crosses it (the slab method).

use crate::error::{Error, Result};

/// An axis-aligned box `[min, max]` in world units: a scene's bounds, the domain of a hash grid
/// and of an occupancy grid. A flat box (`min == max` on an axis) is allowed; users that need
/// volume refuse it themselves.
///
/// ```
/// use camera::Aabb;
/// let cube = Aabb::new([-1.0; 3], [1.0; 3])?;
/// assert!(cube.contains([0.5, -1.0, 0.0]));
/// assert_eq!(cube.distance_to([0.0, 0.0, 3.0]), 2.0);
/// // from (0, 0, -5) along +z: enters z = -1 at t = 4, leaves z = 1 at t = 6
/// let hit = cube.intersect([0.0, 0.0, -5.0], [0.0, 0.0, 1.0])?.unwrap();
/// assert_eq!((hit.t_near, hit.t_far), (4.0, 6.0));
/// # Ok::<(), camera::Error>(())
/// ```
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
    /// Errors: non-finite corners ([`Error::NonFinite`]), `min > max` on an axis
    /// ([`Error::BoxMinAboveMax`]).
    pub fn new(min: [f32; 3], max: [f32; 3]) -> Result<Self> {
        for (name, corner) in [("box min", &min), ("box max", &max)] {
            if let Some(index) = corner.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite {
                    name,
                    index,
                    value: corner[index],
                });
            }
        }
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

    /// The centre `(min + max) / 2`.
    pub fn centre(&self) -> [f32; 3] {
        std::array::from_fn(|a| 0.5 * (self.min[a] + self.max[a]))
    }

    /// Whether `p` lies in the closed box.
    pub fn contains(&self, p: [f32; 3]) -> bool {
        (0..3).all(|a| self.min[a] <= p[a] && p[a] <= self.max[a])
    }

    /// The distance from `p` to the box (0 inside).
    pub fn distance_to(&self, p: [f32; 3]) -> f32 {
        let mut sq = 0.0f32;
        for i in 0..3 {
            let d = (self.min[i] - p[i]).max(p[i] - self.max[i]).max(0.0);
            sq += d * d;
        }
        sq.sqrt()
    }

    /// The distance from `p` to the farthest corner of the box.
    pub fn farthest_distance(&self, p: [f32; 3]) -> f32 {
        let mut sq = 0.0f32;
        for i in 0..3 {
            let d = (p[i] - self.min[i]).abs().max((self.max[i] - p[i]).abs());
            sq += d * d;
        }
        sq.sqrt()
    }

    /// Intersection of one ray `o + t d` with the box by the slab method ([`Aabb::hit`]).
    ///
    /// Errors: non-finite `o` or `d` ([`Error::NonFiniteVector`]), `d = 0`
    /// ([`Error::ZeroDirection`]).
    pub fn intersect(&self, o: [f32; 3], d: [f32; 3]) -> Result<Option<RayBoxHit>> {
        for (name, value) in [("ray origin", o), ("ray direction", d)] {
            if !value.iter().all(|v| v.is_finite()) {
                return Err(Error::NonFiniteVector { name, value });
            }
        }
        if d == [0.0; 3] {
            return Err(Error::ZeroDirection);
        }
        Ok(self.hit(o, d))
    }

    /// The slab method on input the caller has checked (finite `o`, finite non-zero `d`, as
    /// [`Aabb::intersect`] checks): `Some(RayBoxHit { t_near, t_far })` where the ray's line is
    /// in the box for `t` in `[t_near, t_far]` and `t_far > 0`, `None` for a miss (including a
    /// box wholly behind the origin, and a ray that only leaves the box at its origin).
    ///
    /// Per axis `a`, the slab `[min_a, max_a]` is crossed at `(min_a - o_a) / d_a` and
    /// `(max_a - o_a) / d_a`; `t_near` is the largest entry, `t_far` the smallest exit. A zero
    /// component `d_a = 0` (either sign) gives the slab `(-inf, inf)` when
    /// `min_a <= o_a <= max_a` and a miss otherwise, so no `0 * inf` is ever formed: the
    /// results are never NaN (and finite for checked input, since `d != 0`). A ray grazing an
    /// edge or a face may give `t_near == t_far`.
    #[inline]
    pub fn hit(&self, o: [f32; 3], d: [f32; 3]) -> Option<RayBoxHit> {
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
            b.intersect([0.0; 3], [0.0; 3]),
            Err(Error::ZeroDirection)
        ));
        assert!(matches!(
            b.intersect([0.0; 3], [f32::INFINITY, 0.0, 0.0]),
            Err(Error::NonFiniteVector { .. })
        ));
    }

    #[test]
    fn display_names_the_values() {
        let e = Error::BoxMinAboveMax {
            axis: 1,
            min: 1.0,
            max: -1.0,
        };
        assert_eq!(
            e.to_string(),
            "box min must be <= max on every axis, got min 1 > max -1 on axis 1"
        );
    }

    #[test]
    fn distances_to_a_box() {
        let b = Aabb::new([0.0; 3], [1.0, 2.0, 3.0]).unwrap();
        // Inside: 0; beyond the x face by 2: 2; the farthest corner of (0, 0, 0) is (1, 2, 3).
        assert_eq!(b.distance_to([0.5, 0.5, 0.5]), 0.0);
        assert_eq!(b.distance_to([3.0, 1.0, 1.0]), 2.0);
        assert_eq!(b.farthest_distance([0.0; 3]), 14.0f32.sqrt());
        assert_eq!(b.centre(), [0.5, 1.0, 1.5]);
    }
}
