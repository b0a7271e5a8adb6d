//! The occupancy grid over the scene's box (a decayed maximum of the model's density per
//! cell, thresholded into a bitfield) and ray marching that emits samples only in occupied
//! cells, in the [`PackedSamples`] layout.

use rand::Rng;

use crate::aabb::{check_box_rays, Aabb};
use crate::error::{check_finite, check_len, Error};
use crate::packed::PackedSamples;

/// A cubic grid of `resolution^3` cells over a box, each holding a decayed maximum of the
/// density the model gave at points of the cell, and an occupied bit.
///
/// Cell `(ix, iy, iz)` (each in `0..resolution`) covers
/// `[min + i * size, min + (i + 1) * size]` per axis, `size = (max - min) / resolution`; its
/// flat index is `cell = (ix * resolution + iy) * resolution + iz` (x slowest, z fastest). A
/// point belongs to the cell `floor((p - min) / size)` per axis, the last cell also taking the
/// box's max faces.
///
/// The training loop, every few steps (instant-ngp and nerfacc: every 16):
/// 1. picks cells to query ([`all_cells`](Self::all_cells) while warming up, later
///    some random cells and the [`occupied_cells`](Self::occupied_cells)), and evaluates the
///    model's density at [`jittered_positions`](Self::jittered_positions) of them;
/// 2. [`update`](Self::update)s: every cell's density decays, `d *= decay`, then each
///    queried cell keeps `d = max(d, new)`;
/// 3. [`refresh_occupancy`](Self::refresh_occupancy): cell occupied iff
///    `d > min(threshold, mean(d))`.
///
/// A new grid ([`new`](Self::new)) has density 0 and **every cell occupied**: nothing is known
/// yet, so nothing is culled until the first refresh.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    aabb: Aabb,
    resolution: usize,
    /// `resolution / (max - min)` per axis: cells per unit length.
    inv_size: [f32; 3],
    density: Vec<f32>,
    occupied: Vec<u64>,
    n_occupied: usize,
    threshold: f32,
}

impl OccupancyGrid {
    /// The largest resolution accepted (`1024^3` cells, 4 GiB of densities).
    pub const MAX_RESOLUTION: usize = 1024;

    /// A grid of `resolution^3` cells over `aabb`, density 0 everywhere and every cell
    /// occupied; `threshold` is stored for later refreshes (see
    /// [`refresh_occupancy`](Self::refresh_occupancy)).
    ///
    /// Errors: a box with `min == max` on some axis ([`Error::FlatBox`]), `resolution == 0`
    /// or above [`MAX_RESOLUTION`](Self::MAX_RESOLUTION), a non-finite or negative threshold.
    pub fn new(aabb: Aabb, resolution: usize, threshold: f32) -> Result<Self, Error> {
        check_threshold(threshold)?;
        if resolution == 0 {
            return Err(Error::Zero { what: "resolution" });
        }
        if resolution > Self::MAX_RESOLUTION {
            return Err(Error::TooLarge {
                what: "resolution",
                max: Self::MAX_RESOLUTION,
                got: resolution,
            });
        }
        let (min, max) = (aabb.min(), aabb.max());
        for axis in 0..3 {
            if max[axis] <= min[axis] {
                return Err(Error::FlatBox {
                    axis,
                    min: min[axis],
                    max: max[axis],
                });
            }
        }
        let inv_size = std::array::from_fn(|a| resolution as f32 / (max[a] - min[a]));
        let n_cells = resolution * resolution * resolution;
        let mut occupied = vec![u64::MAX; n_cells.div_ceil(64)];
        if !n_cells.is_multiple_of(64) {
            *occupied.last_mut().expect("n_cells > 0") = (1u64 << (n_cells % 64)) - 1;
        }
        Ok(OccupancyGrid {
            aabb,
            resolution,
            inv_size,
            density: vec![0.0; n_cells],
            occupied,
            n_occupied: n_cells,
            threshold,
        })
    }

    /// A grid with the given per-cell densities (e.g. from a checkpoint), its occupancy
    /// refreshed with `threshold`.
    ///
    /// density: `[resolution^3]`, finite and `>= 0`, in cell order.
    ///
    /// Errors: as [`new`](Self::new), plus a density of the wrong length, non-finite or
    /// negative.
    ///
    /// ```
    /// use sampling::{Aabb, OccupancyGrid};
    /// // 2^3 cells over [0, 2]^3, only cell (1, 1, 1) = index 7 dense
    /// let mut density = vec![0.0; 8];
    /// density[7] = 5.0;
    /// let grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [2.0; 3])?, 2, density, 0.01)?;
    /// assert!(grid.is_occupied([1.5, 1.5, 1.5]));
    /// assert!(!grid.is_occupied([0.5, 1.5, 1.5]));
    /// assert_eq!(grid.occupied_fraction(), 1.0 / 8.0);
    /// # Ok::<(), sampling::Error>(())
    /// ```
    pub fn from_densities(
        aabb: Aabb,
        resolution: usize,
        density: Vec<f32>,
        threshold: f32,
    ) -> Result<Self, Error> {
        let mut grid = OccupancyGrid::new(aabb, resolution, threshold)?;
        check_densities("density [resolution^3]", &density, grid.n_cells())?;
        grid.density = density;
        grid.refresh_occupancy(threshold)?;
        Ok(grid)
    }

    /// The grid's box.
    pub fn aabb(&self) -> Aabb {
        self.aabb
    }

    /// Cells per axis.
    pub fn resolution(&self) -> usize {
        self.resolution
    }

    /// Number of cells, `resolution^3`.
    pub fn n_cells(&self) -> usize {
        self.density.len()
    }

    /// The threshold of the last refresh (or the one given to [`new`](Self::new)).
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The decayed maximum density per cell, `[resolution^3]`, in cell order.
    pub fn density(&self) -> &[f32] {
        &self.density
    }

    /// The edge lengths of a cell, `(max - min) / resolution` per axis.
    pub fn cell_size(&self) -> [f32; 3] {
        let (min, max) = (self.aabb.min(), self.aabb.max());
        std::array::from_fn(|a| (max[a] - min[a]) / self.resolution as f32)
    }

    /// The `(ix, iy, iz)` of flat cell index `cell` (see the type's docs).
    ///
    /// Errors: `cell >= n_cells`.
    pub fn cell_coords(&self, cell: u32) -> Result<[usize; 3], Error> {
        self.check_cell(cell, 0)?;
        Ok(self.coords(cell as usize))
    }

    /// The cell that contains `p`, `None` outside the closed box (or for a non-finite `p`).
    pub fn cell_at(&self, p: [f32; 3]) -> Option<u32> {
        if !self.aabb.contains(p) {
            return None;
        }
        Some(self.cell_clamped(p) as u32)
    }

    /// Whether the cell containing `p` is occupied (`false` outside the box).
    pub fn is_occupied(&self, p: [f32; 3]) -> bool {
        self.cell_at(p).is_some_and(|c| self.bit(c as usize))
    }

    /// Whether cell `cell` is occupied.
    ///
    /// Errors: `cell >= n_cells`.
    pub fn is_cell_occupied(&self, cell: u32) -> Result<bool, Error> {
        self.check_cell(cell, 0)?;
        Ok(self.bit(cell as usize))
    }

    /// Number of occupied cells.
    pub fn n_occupied(&self) -> usize {
        self.n_occupied
    }

    /// The fraction of occupied cells, `n_occupied / n_cells`, in `[0, 1]`.
    pub fn occupied_fraction(&self) -> f32 {
        (self.n_occupied as f64 / self.n_cells() as f64) as f32
    }

    /// The indices of the occupied cells, increasing.
    pub fn occupied_cells(&self) -> Vec<u32> {
        (0..self.n_cells() as u32)
            .filter(|&c| self.bit(c as usize))
            .collect()
    }

    /// Every cell index, `0..n_cells` (the cells to query while warming up).
    pub fn all_cells(&self) -> Vec<u32> {
        (0..self.n_cells() as u32).collect()
    }

    /// `n` cell indices drawn uniformly (with repetition) from `rng`.
    pub fn random_cells(&self, n: usize, rng: &mut impl Rng) -> Vec<u32> {
        let n_cells = self.n_cells() as u32;
        (0..n).map(|_| rng.gen_range(0..n_cells)).collect()
    }

    /// The centres of `cells`: `[cells.len(), 3]`, `min + (i + 0.5) * size` per axis.
    ///
    /// Errors: a cell index `>= n_cells`.
    pub fn cell_centres(&self, cells: &[u32]) -> Result<Vec<f32>, Error> {
        self.positions(cells, |_| [0.5; 3])
    }

    /// One uniform point in each of `cells` (where to query the model's density):
    /// `[cells.len(), 3]`, `min + (i + u) * size` per axis with `u ~ U[0, 1)`, three draws per
    /// cell (x, y, z) from `rng` in the order of `cells`.
    ///
    /// Errors: a cell index `>= n_cells`.
    pub fn jittered_positions(&self, cells: &[u32], rng: &mut impl Rng) -> Result<Vec<f32>, Error> {
        for (index, &cell) in cells.iter().enumerate() {
            self.check_cell(cell, index)?;
        }
        self.positions(cells, |_| [rng.gen(), rng.gen(), rng.gen()])
    }

    fn positions(
        &self,
        cells: &[u32],
        mut frac: impl FnMut(usize) -> [f32; 3],
    ) -> Result<Vec<f32>, Error> {
        let min = self.aabb.min();
        let size = self.cell_size();
        let mut out = Vec::with_capacity(3 * cells.len());
        for (index, &cell) in cells.iter().enumerate() {
            self.check_cell(cell, index)?;
            let ijk = self.coords(cell as usize);
            let u = frac(index);
            for a in 0..3 {
                // keep the point in its cell when `i + u` rounds up to the next edge
                let lo = min[a] + ijk[a] as f32 * size[a];
                let hi = min[a] + (ijk[a] + 1) as f32 * size[a];
                out.push((min[a] + (ijk[a] as f32 + u[a]) * size[a]).clamp(lo, hi));
            }
        }
        Ok(out)
    }

    /// Decays every cell and folds in new densities:
    /// `d[c] = decay * d[c]` for every cell, then `d[cells[j]] = max(d[cells[j]], densities[j])`.
    ///
    /// densities: `[k]`, finite and `>= 0` (the model's density at the queried points, e.g.
    /// [`jittered_positions`](Self::jittered_positions) of `cells`); cells: `[k]`, each
    /// `< n_cells` (repeats allowed: the largest wins); decay in `[0, 1]` (instant-ngp and
    /// nerfacc use 0.95). The occupied bits change only at
    /// [`refresh_occupancy`](Self::refresh_occupancy).
    ///
    /// Errors: lengths that differ, non-finite or negative densities, a cell `>= n_cells`,
    /// `decay` outside `[0, 1]`; the grid is left unchanged on error.
    ///
    /// ```
    /// use sampling::{Aabb, OccupancyGrid};
    /// let mut grid = OccupancyGrid::new(Aabb::new([0.0; 3], [1.0; 3])?, 1, 0.01)?;
    /// grid.update(&[2.0], &[0], 0.5)?; // max(0 * 0.5, 2) = 2
    /// grid.update(&[0.5], &[0], 0.5)?; // max(2 * 0.5, 0.5) = 1
    /// assert_eq!(grid.density(), &[1.0]);
    /// # Ok::<(), sampling::Error>(())
    /// ```
    pub fn update(&mut self, densities: &[f32], cells: &[u32], decay: f32) -> Result<(), Error> {
        check_densities("densities [k] (as cells)", densities, cells.len())?;
        if !(0.0..=1.0).contains(&decay) {
            return Err(Error::OutOfRange {
                what: "decay",
                value: decay,
                lo: 0.0,
                hi: 1.0,
            });
        }
        for (index, &cell) in cells.iter().enumerate() {
            self.check_cell(cell, index)?;
        }
        if decay != 1.0 {
            self.density.iter_mut().for_each(|d| *d *= decay);
        }
        for (&cell, &new) in cells.iter().zip(densities) {
            let d = &mut self.density[cell as usize];
            *d = d.max(new);
        }
        Ok(())
    }

    /// Recomputes the occupied bits: cell `c` is occupied iff `d[c] > min(threshold, mean(d))`
    /// (the mean over all cells, accumulated in `f64`), and stores `threshold`.
    ///
    /// The rule is nerfacc's (`OccGridEstimator`) and instant-ngp's: a cell whose density is
    /// above the threshold is always kept, and taking the minimum with the mean keeps the
    /// denser cells of a grid whose densities are all still small early in training, rather
    /// than culling everything. The comparison is strict, so a cell of density 0 is never
    /// occupied (an all-zero grid is empty). `threshold` is a density (per unit length of
    /// `t`): instant-ngp keeps cells whose optical thickness over one marching step,
    /// `d * step`, exceeds 0.01, i.e. `threshold = 0.01 / step`.
    ///
    /// Errors: a non-finite or negative threshold.
    ///
    /// ```
    /// use sampling::{Aabb, OccupancyGrid};
    /// // 2^3 cells; densities 2 (cell 0), 0.05 (cell 1), 0 elsewhere: mean = 2.05 / 8 = 0.25625
    /// let mut d = vec![0.0; 8];
    /// d[0] = 2.0;
    /// d[1] = 0.05;
    /// let mut grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [1.0; 3])?, 2, d, 1.0)?;
    /// // cut = min(1, 0.25625) = 0.25625: only cell 0 is above it
    /// assert_eq!(grid.occupied_cells(), vec![0]);
    /// grid.refresh_occupancy(0.01)?; // cut = min(0.01, 0.25625) = 0.01: cells 0 and 1
    /// assert_eq!(grid.occupied_cells(), vec![0, 1]);
    /// grid.refresh_occupancy(0.05)?; // cut = 0.05, and 0.05 > 0.05 is false
    /// assert_eq!(grid.occupied_cells(), vec![0]);
    /// # Ok::<(), sampling::Error>(())
    /// ```
    pub fn refresh_occupancy(&mut self, threshold: f32) -> Result<(), Error> {
        check_threshold(threshold)?;
        let mean = self.density.iter().map(|&d| d as f64).sum::<f64>() / self.n_cells() as f64;
        let cut = threshold.min(mean as f32);
        self.occupied.iter_mut().for_each(|w| *w = 0);
        let mut n = 0;
        for (c, &d) in self.density.iter().enumerate() {
            if d > cut {
                self.occupied[c >> 6] |= 1u64 << (c & 63);
                n += 1;
            }
        }
        self.n_occupied = n;
        self.threshold = threshold;
        Ok(())
    }

    #[inline]
    fn bit(&self, c: usize) -> bool {
        (self.occupied[c >> 6] >> (c & 63)) & 1 == 1
    }

    #[inline]
    fn coords(&self, c: usize) -> [usize; 3] {
        let r = self.resolution;
        [c / (r * r), (c / r) % r, c % r]
    }

    /// Per-axis cell coordinates of `p`, clamped into the grid (for points a rounding error
    /// outside the box).
    #[inline]
    fn coords_clamped(&self, p: [f32; 3]) -> [usize; 3] {
        let min = self.aabb.min();
        std::array::from_fn(|a| {
            let f = (p[a] - min[a]) * self.inv_size[a];
            if f > 0.0 {
                (f as usize).min(self.resolution - 1)
            } else {
                0
            }
        })
    }

    #[inline]
    fn cell_clamped(&self, p: [f32; 3]) -> usize {
        let [i, j, k] = self.coords_clamped(p);
        (i * self.resolution + j) * self.resolution + k
    }

    fn check_cell(&self, cell: u32, index: usize) -> Result<(), Error> {
        if cell as usize >= self.n_cells() {
            return Err(Error::CellOutOfRange {
                cell,
                n_cells: self.n_cells(),
                index,
            });
        }
        Ok(())
    }
}

fn check_threshold(threshold: f32) -> Result<(), Error> {
    check_finite("threshold", &[threshold])?;
    if threshold < 0.0 {
        return Err(Error::Negative {
            what: "threshold",
            index: 0,
            value: threshold,
        });
    }
    Ok(())
}

fn check_densities(what: &'static str, values: &[f32], expected: usize) -> Result<(), Error> {
    check_len(what, values, expected)?;
    check_finite(what, values)?;
    if let Some(index) = values.iter().position(|&d| d < 0.0) {
        return Err(Error::Negative {
            what,
            index,
            value: values[index],
        });
    }
    Ok(())
}

/// How [`march`] steps along the rays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarchConfig {
    /// Near bound on `t`, finite and `>= 0`.
    pub near: f32,
    /// Far bound on `t`, finite and `> near`.
    pub far: f32,
    /// Distance between consecutive samples (in units of `|d|`), finite and `> 0`; every
    /// sample's delta.
    pub step: f32,
    /// At most this many samples per ray (the nearest ones are kept), `> 0`.
    pub max_samples_per_ray: usize,
    /// `true` (training): one uniform offset `u ~ U[0, 1)` per ray shifts all its samples;
    /// `false` (evaluation): `u = 0.5`, the midpoints of the steps.
    pub jitter: bool,
}

impl MarchConfig {
    /// `near`, `far`, `step`, at most 1024 samples per ray, no jitter.
    pub fn new(near: f32, far: f32, step: f32) -> Self {
        MarchConfig {
            near,
            far,
            step,
            max_samples_per_ray: 1024,
            jitter: false,
        }
    }

    fn validate(&self) -> Result<(), Error> {
        check_finite("near", &[self.near])?;
        check_finite("far", &[self.far])?;
        check_finite("step", &[self.step])?;
        if self.near < 0.0 {
            return Err(Error::NegativeNear {
                near: self.near,
                ray: None,
            });
        }
        if self.near >= self.far {
            return Err(Error::NearNotBelowFar {
                near: self.near,
                far: self.far,
                ray: None,
            });
        }
        if self.step <= 0.0 {
            return Err(Error::NotPositive {
                what: "step",
                value: self.step,
            });
        }
        if self.max_samples_per_ray == 0 {
            return Err(Error::Zero {
                what: "max_samples_per_ray",
            });
        }
        Ok(())
    }
}

/// Ray marching through an occupancy grid: samples at a fixed step along each ray, kept only
/// where the grid is occupied, in the packed layout (variable samples per ray).
///
/// rays_o: [n, 3], rays_d: [n, 3] (any non-zero length; `t` in units of `|d|`); returns
/// [`PackedSamples`] over the `n` rays. For ray `r`, with `[t_near, t_far]` its interval in the
/// grid's box ([`Aabb::intersect`]), `t_lo = max(t_near, near)` and `t_hi = min(t_far, far)`,
/// the candidates are
///
/// `t_k = t_lo + (k + u) * step`, `k = 0, 1, ...` while `t_k < t_hi`,
///
/// with `u = 0.5` (no jitter: `t_k` is the midpoint of the step `[t_lo + k step,
/// t_lo + (k + 1) step]`) or one `u ~ U[0, 1)` per ray (jitter). `t_k` is kept when the cell
/// containing the point `o + t_k d` is occupied (a point a rounding error outside the box
/// counts as in the nearest cell), so `t` is where the grid was tested and where the model is
/// to be evaluated; every kept sample has `delta = step` (nerfacc's `t_ends = t + step`; the
/// last interval may reach past `t_hi` by less than a step). At most
/// `max_samples_per_ray` samples are kept per ray, the nearest ones. A ray that misses the
/// box, has `t_lo >= t_hi`, or meets no occupied cell gets no samples.
///
/// Empty cells are skipped: from a candidate in an empty cell, marching jumps to the first
/// candidate past where the ray leaves that cell, so the cost is about one test per empty
/// cell crossed plus one per kept sample, and the result equals testing every `t_k`.
///
/// With jitter, `rng` gives exactly one `f32` per ray, in ray order, hit or miss: the same
/// seed gives the same samples.
///
/// Errors: `rays_o.len()` not a multiple of 3, `rays_d` of another length, non-finite
/// origins or directions, a zero direction, a bad [`MarchConfig`] (non-finite values,
/// `near < 0`, `near >= far`, `step <= 0`, `max_samples_per_ray == 0`), more than
/// `u32::MAX` samples or rays.
///
/// ```
/// use rand::SeedableRng;
/// use sampling::{march, Aabb, MarchConfig, OccupancyGrid};
/// // 4^3 cells over [0, 4]^3, cell (2, 1, 1) = [2, 3] x [1, 2] x [1, 2] occupied
/// let mut d = vec![0.0; 64];
/// d[(2 * 4 + 1) * 4 + 1] = 1.0;
/// let grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [4.0; 3])?, 4, d, 0.01)?;
/// // along +x through y = z = 1.5 from x = -1: in the box for t in [1, 5], the cell for t in [3, 4]
/// let o = [-1.0, 1.5, 1.5];
/// let dir = [1.0, 0.0, 0.0];
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// let s = march(&o, &dir, &grid, &MarchConfig::new(0.0, 10.0, 0.25), &mut rng)?;
/// // midpoints t_k = 1 + (k + 0.5) 0.25 in [3, 4]: 3.125, 3.375, 3.625, 3.875
/// assert_eq!(s.t, vec![3.125, 3.375, 3.625, 3.875]);
/// assert_eq!(s.ray_offsets, vec![0, 4]);
/// # Ok::<(), sampling::Error>(())
/// ```
pub fn march(
    rays_o: &[f32],
    rays_d: &[f32],
    grid: &OccupancyGrid,
    config: &MarchConfig,
    rng: &mut impl Rng,
) -> Result<PackedSamples, Error> {
    config.validate()?;
    check_box_rays(rays_o, rays_d)?;
    let n = rays_o.len() / 3;
    if n > u32::MAX as usize {
        return Err(Error::TooLarge {
            what: "number of rays",
            max: u32::MAX as usize,
            got: n,
        });
    }

    let mut out = PackedSamples {
        ray_offsets: Vec::with_capacity(n + 1),
        ..Default::default()
    };
    out.ray_offsets.push(0);
    for (r, (o, d)) in rays_o
        .chunks_exact(3)
        .zip(rays_d.chunks_exact(3))
        .enumerate()
    {
        let u = if config.jitter { rng.gen::<f32>() } else { 0.5 };
        let (o, d) = ([o[0], o[1], o[2]], [d[0], d[1], d[2]]);
        march_ray(grid, config, o, d, u, r as u32, &mut out);
        if out.t.len() > u32::MAX as usize {
            return Err(Error::TooLarge {
                what: "total samples",
                max: u32::MAX as usize,
                got: out.t.len(),
            });
        }
        out.ray_offsets.push(out.t.len() as u32);
    }
    Ok(out)
}

/// How far (in steps) before a cell's computed exit marching resumes after an empty cell.
const SKIP_MARGIN: f32 = 0.01;

/// One ray of [`march`] on validated input, appending to `out` (all but the offsets).
#[inline]
fn march_ray(
    grid: &OccupancyGrid,
    config: &MarchConfig,
    o: [f32; 3],
    d: [f32; 3],
    u: f32,
    ray: u32,
    out: &mut PackedSamples,
) {
    // validated input: intersect cannot fail
    let Ok(Some(hit)) = grid.aabb.intersect(o, d) else {
        return;
    };
    let t_lo = hit.t_near.max(config.near);
    let t_hi = hit.t_far.min(config.far);
    if t_lo >= t_hi || t_lo.is_nan() {
        return;
    }
    let step = config.step;
    let min = grid.aabb.min();
    let size = grid.cell_size();
    let r = grid.resolution;
    let inv_d: [f32; 3] = std::array::from_fn(|a| 1.0 / d[a]);
    let mut kept = 0usize;
    let mut k = 0u64;
    loop {
        let t = t_lo + (k as f32 + u) * step;
        if t >= t_hi || kept == config.max_samples_per_ray {
            break;
        }
        let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
        let ijk = grid.coords_clamped(p);
        let cell = (ijk[0] * r + ijk[1]) * r + ijk[2];
        if grid.bit(cell) {
            out.t.push(t);
            out.deltas.push(step);
            out.ray_indices.push(ray);
            kept += 1;
            k += 1;
        } else {
            // where the ray leaves this cell: the nearest exit face over the axes
            let mut t_exit = f32::INFINITY;
            for a in 0..3 {
                if d[a] != 0.0 {
                    let face = if d[a] > 0.0 { ijk[a] + 1 } else { ijk[a] };
                    let tf = (min[a] + face as f32 * size[a] - o[a]) * inv_d[a];
                    t_exit = t_exit.min(tf);
                }
            }
            // the first candidate past the exit, less a hundredth of a step: a candidate that
            // rounding puts just before the face is tested again (and found in this empty
            // cell), so no sample of the next cell is ever skipped
            let k_exit = ((t_exit - t_lo) / step - u - SKIP_MARGIN).ceil();
            let next = if k_exit.is_finite() && k_exit > (k + 1) as f32 {
                k_exit as u64
            } else {
                k + 1
            };
            k = next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Aabb {
        Aabb::new([0.0; 3], [1.0; 3]).unwrap()
    }

    #[test]
    fn construction_errors() {
        assert_eq!(
            OccupancyGrid::new(unit_box(), 0, 0.01),
            Err(Error::Zero { what: "resolution" })
        );
        assert!(matches!(
            OccupancyGrid::new(unit_box(), 2000, 0.01),
            Err(Error::TooLarge { .. })
        ));
        let flat = Aabb::new([0.0; 3], [1.0, 0.0, 1.0]).unwrap();
        assert!(matches!(
            OccupancyGrid::new(flat, 4, 0.01),
            Err(Error::FlatBox { axis: 1, .. })
        ));
        assert!(matches!(
            OccupancyGrid::new(unit_box(), 4, -1.0),
            Err(Error::Negative { .. })
        ));
        assert!(matches!(
            OccupancyGrid::from_densities(unit_box(), 2, vec![0.0; 7], 0.01),
            Err(Error::LengthMismatch { .. })
        ));
    }

    #[test]
    fn new_grid_is_all_occupied_and_bits_past_the_end_are_clear() {
        // 3^3 = 27 cells: one word, 27 low bits set
        let g = OccupancyGrid::new(unit_box(), 3, 0.01).unwrap();
        assert_eq!(g.occupied, vec![(1u64 << 27) - 1]);
        assert_eq!(g.n_occupied(), 27);
        assert_eq!(g.occupied_fraction(), 1.0);
    }

    #[test]
    fn cell_order_is_x_slowest() {
        let g = OccupancyGrid::new(Aabb::new([0.0; 3], [4.0; 3]).unwrap(), 4, 0.01).unwrap();
        // (1, 2, 3) -> (1 * 4 + 2) * 4 + 3 = 27
        assert_eq!(g.cell_at([1.5, 2.5, 3.5]), Some(27));
        assert_eq!(g.cell_coords(27), Ok([1, 2, 3]));
        assert_eq!(g.cell_centres(&[27]).unwrap(), vec![1.5, 2.5, 3.5]);
        // the max faces belong to the last cell
        assert_eq!(g.cell_at([4.0, 4.0, 4.0]), Some(63));
        assert_eq!(g.cell_at([4.01, 0.0, 0.0]), None);
    }
}
