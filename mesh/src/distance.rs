//! Distances from points to a mesh: exact point-triangle distances, the candidate triangles
//! from a uniform grid of bins searched in growing shells.

use rayon::prelude::*;

use crate::{dot, sub, Mesh};

/// The distance from `p` to the triangle `abc` (its closest point may lie inside, on an edge or
/// at a corner; a degenerate triangle is treated as its segments).
pub fn point_triangle_distance(p: [f32; 3], a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> f32 {
    let q = closest_on_triangle(p, a, b, c);
    let d = sub(p, q);
    dot(d, d).sqrt()
}

fn lerp(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    std::array::from_fn(|i| a[i] + t * (b[i] - a[i]))
}

/// The closest point to `p` on the triangle, by the regions of its corners, edges and face
/// (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_on_triangle(p: [f32; 3], a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> [f32; 3] {
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return lerp(a, b, if t.is_finite() { t } else { 0.0 });
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return lerp(a, c, if t.is_finite() { t } else { 0.0 });
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return lerp(b, c, if t.is_finite() { t } else { 0.0 });
    }
    let denom = va + vb + vc;
    if !(denom.is_finite() && denom > 0.0) {
        // Degenerate (no area): the nearest of its three segments.
        let seg = |u: [f32; 3], v: [f32; 3]| {
            let uv = sub(v, u);
            let l = dot(uv, uv);
            let t = if l > 0.0 {
                (dot(sub(p, u), uv) / l).clamp(0.0, 1.0)
            } else {
                0.0
            };
            lerp(u, v, t)
        };
        let dist = |q: [f32; 3]| {
            let d = sub(p, q);
            dot(d, d)
        };
        return [seg(a, b), seg(b, c), seg(c, a)]
            .into_iter()
            .min_by(|x, y| dist(*x).total_cmp(&dist(*y)))
            .unwrap_or(a);
    }
    let (v, w) = (vb / denom, vc / denom);
    std::array::from_fn(|i| a[i] + ab[i] * v + ac[i] * w)
}

/// Triangles binned by the cells of a uniform grid over the mesh's bounds that their boxes
/// overlap.
pub(crate) struct Bins<'m> {
    mesh: &'m Mesh,
    lo: [f32; 3],
    cell: f32,
    dims: [usize; 3],
    start: Vec<usize>,
    items: Vec<u32>,
}

impl<'m> Bins<'m> {
    pub(crate) fn new(mesh: &'m Mesh) -> Bins<'m> {
        let (lo, hi) = mesh.bounds().unwrap_or(([0.0; 3], [0.0; 3]));
        let ext: [f32; 3] = std::array::from_fn(|a| (hi[a] - lo[a]).max(1e-6));
        // About 2 triangles a cell.
        let volume = ext[0] as f64 * ext[1] as f64 * ext[2] as f64;
        let cells = (mesh.len() as f64 / 2.0).max(1.0);
        let cell =
            ((volume / cells).cbrt() as f32).max(ext.iter().fold(0.0f32, |m, &e| m.max(e)) / 256.0);
        let dims = ext.map(|e| ((e / cell).ceil() as usize).clamp(1, 256));
        let n = dims[0] * dims[1] * dims[2];
        let cell_of = |p: [f32; 3]| -> [usize; 3] {
            std::array::from_fn(|a| {
                (((p[a] - lo[a]) / cell).floor().max(0.0) as usize).min(dims[a] - 1)
            })
        };
        let mut counts = vec![0usize; n + 1];
        let ranges: Vec<([usize; 3], [usize; 3])> = (0..mesh.len())
            .map(|t| {
                let c = mesh.corners(t);
                let tlo = std::array::from_fn(|a| c[0][a].min(c[1][a]).min(c[2][a]));
                let thi = std::array::from_fn(|a| c[0][a].max(c[1][a]).max(c[2][a]));
                (cell_of(tlo), cell_of(thi))
            })
            .collect();
        let flat = |i: [usize; 3]| (i[2] * dims[1] + i[1]) * dims[0] + i[0];
        let each = |(l, h): &([usize; 3], [usize; 3]), f: &mut dyn FnMut(usize)| {
            for z in l[2]..=h[2] {
                for y in l[1]..=h[1] {
                    for x in l[0]..=h[0] {
                        f(flat([x, y, z]));
                    }
                }
            }
        };
        for r in &ranges {
            each(r, &mut |i| counts[i + 1] += 1);
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[n]];
        for (t, r) in ranges.iter().enumerate() {
            each(r, &mut |i| {
                items[fill[i]] = t as u32;
                fill[i] += 1;
            });
        }
        Bins {
            mesh,
            lo,
            cell,
            dims,
            start: counts,
            items,
        }
    }

    pub(crate) fn distances(&self, points: &[[f32; 3]]) -> Vec<f32> {
        points.par_iter().map(|&p| self.distance(p)).collect()
    }

    /// Shells of cells around `p`'s cell (clamped into the grid), outward, until no unvisited
    /// cell can hold anything nearer than the best found.
    fn distance(&self, p: [f32; 3]) -> f32 {
        if self.mesh.is_empty() {
            return f32::INFINITY;
        }
        let home: [isize; 3] = std::array::from_fn(|a| {
            (((p[a] - self.lo[a]) / self.cell).floor() as isize).clamp(0, self.dims[a] as isize - 1)
        });
        // How far p lies outside the binned box (cells beyond it are not there to visit).
        let outside: f32 = (0..3)
            .map(|a| {
                let hi = self.lo[a] + self.dims[a] as f32 * self.cell;
                let d = (self.lo[a] - p[a]).max(p[a] - hi).max(0.0);
                d * d
            })
            .sum::<f32>()
            .sqrt();
        let max_ring = *self.dims.iter().max().unwrap_or(&1) as isize;
        let mut best = f32::INFINITY;
        for ring in 0..=max_ring {
            for z in home[2] - ring..=home[2] + ring {
                for y in home[1] - ring..=home[1] + ring {
                    for x in home[0] - ring..=home[0] + ring {
                        let on_shell = (x - home[0]).abs() == ring
                            || (y - home[1]).abs() == ring
                            || (z - home[2]).abs() == ring;
                        let inside = [x, y, z]
                            .iter()
                            .zip(&self.dims)
                            .all(|(&i, &d)| i >= 0 && i < d as isize);
                        if !on_shell || !inside {
                            continue;
                        }
                        let i =
                            ((z as usize * self.dims[1]) + y as usize) * self.dims[0] + x as usize;
                        for &t in &self.items[self.start[i]..self.start[i + 1]] {
                            let [a, b, c] = self.mesh.corners(t as usize);
                            best = best.min(point_triangle_distance(p, a, b, c));
                        }
                    }
                }
            }
            // Every cell not yet visited lies at least `ring` cells beyond the home cell's
            // border along some axis, and the point may lie outside the box by `outside`.
            let reach = ring as f32 * self.cell;
            if best <= (outside * outside + reach * reach).sqrt() {
                break;
            }
        }
        best
    }
}
