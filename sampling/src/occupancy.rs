//! The occupancy grid over the scene's box: a decayed maximum of the model's density per
//! cell, thresholded into a bitfield (optionally dilated), and the points where to query the
//! model for it. Marching through it is in `march.rs`.

use rand::Rng;
use rayon::prelude::*;

use crate::error::{check_finite, check_len, Error};
use camera::Aabb;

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
    /// One bit per block of `COARSE^3` cells (blocks per axis `ceil(resolution / COARSE)`,
    /// same flat order as the cells): set iff some cell of the block is occupied. Marching
    /// skips an empty block in one test (derived from `occupied`, rebuilt whenever it
    /// changes).
    coarse: Vec<u64>,
}

/// Edge of a coarse block of [`OccupancyGrid`], in cells.
pub(crate) const COARSE: usize = 8;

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
        let mut grid = OccupancyGrid {
            aabb,
            resolution,
            inv_size,
            density: vec![0.0; n_cells],
            occupied,
            n_occupied: n_cells,
            threshold,
            coarse: Vec::new(),
        };
        grid.rebuild_coarse();
        Ok(grid)
    }

    /// Blocks of [`COARSE`] cells per axis.
    #[inline]
    pub(crate) fn coarse_resolution(&self) -> usize {
        self.resolution.div_ceil(COARSE)
    }

    /// Whether coarse block `(bx, by, bz)` (cell coordinates / [`COARSE`]) holds an occupied
    /// cell.
    #[inline]
    pub(crate) fn coarse_bit(&self, b: [usize; 3]) -> bool {
        let rb = self.coarse_resolution();
        let i = (b[0] * rb + b[1]) * rb + b[2];
        (self.coarse[i >> 6] >> (i & 63)) & 1 == 1
    }

    /// Recomputes the coarse bits from the occupied bits.
    fn rebuild_coarse(&mut self) {
        let (r, rb) = (self.resolution, self.coarse_resolution());
        self.coarse.clear();
        self.coarse.resize((rb * rb * rb).div_ceil(64), 0);
        for (w, &word) in self.occupied.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let c = 64 * w + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let [i, j, k] = [c / (r * r), (c / r) % r, c % r];
                let b = ((i / COARSE) * rb + j / COARSE) * rb + k / COARSE;
                self.coarse[b >> 6] |= 1u64 << (b & 63);
            }
        }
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
    /// use camera::Aabb;
    /// use sampling::OccupancyGrid;
    /// // 2^3 cells over [0, 2]^3, only cell (1, 1, 1) = index 7 dense
    /// let mut density = vec![0.0; 8];
    /// density[7] = 5.0;
    /// let grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [2.0; 3])?, 2, density, 0.01)?;
    /// assert!(grid.is_occupied([1.5, 1.5, 1.5]));
    /// assert!(!grid.is_occupied([0.5, 1.5, 1.5]));
    /// assert_eq!(grid.occupied_fraction(), 1.0 / 8.0);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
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

    /// Up to `n` indices of empty (not occupied) cells, each drawn uniformly among the empty
    /// cells (with repetition), by rejection: cells are drawn as [`random_cells`] draws them
    /// and the occupied ones dropped, at most `16 * n` draws in all. So exactly `n` come back
    /// unless the grid is nearly full (more than about nine cells in ten occupied), and none
    /// when every cell is occupied. Where a regulariser should push densities down: the cells
    /// the grid culls, which no ray's samples reach.
    ///
    /// [`random_cells`]: Self::random_cells
    pub fn random_empty_cells(&self, n: usize, rng: &mut impl Rng) -> Vec<u32> {
        let n_cells = self.n_cells() as u32;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n.saturating_mul(16) {
            if out.len() == n {
                break;
            }
            let c = rng.gen_range(0..n_cells);
            if !self.bit(c as usize) {
                out.push(c);
            }
        }
        out
    }

    /// The centres of `cells`: `[cells.len(), 3]`, `min + (i + 0.5) * size` per axis.
    ///
    /// Errors: a cell index `>= n_cells`.
    pub fn cell_centres(&self, cells: &[u32]) -> Result<Vec<f32>, Error> {
        self.check_cells(cells)?;
        Ok(self.positions(cells, 1, |_| [0.5; 3]))
    }

    /// One uniform point in each of `cells` (where to query the model's density):
    /// `[cells.len(), 3]`, `min + (i + u) * size` per axis with `u ~ U[0, 1)`, three draws per
    /// cell (x, y, z) from `rng` in the order of `cells`.
    ///
    /// One point per cell finds a dense structure only where the point lands in it: a slab
    /// of a tenth of a cell's thickness is missed 9 times in 10. See
    /// [`stratified_positions`](Self::stratified_positions) for a guarantee, and
    /// [`dilate`](Self::dilate).
    ///
    /// Errors: a cell index `>= n_cells`.
    pub fn jittered_positions(&self, cells: &[u32], rng: &mut impl Rng) -> Result<Vec<f32>, Error> {
        self.jittered_positions_k(cells, 1, rng)
    }

    /// `k` independent uniform points in each of `cells`: `[cells.len() * k, 3]`, row
    /// `j * k + s` the `s`-th point of `cells[j]`, `min + (i + u) * size` per axis with
    /// `u ~ U[0, 1)`; three draws per point (x, y, z) from `rng` in row order (`k = 1` is
    /// [`jittered_positions`](Self::jittered_positions), draw for draw). Query the model at
    /// them and fold the maximum of each cell's `k` densities in with
    /// [`update_k`](Self::update_k).
    ///
    /// A structure that fills a fraction `f` of a cell's volume is found with probability
    /// `1 - (1 - f)^k` per query (an axis-aligned slab of thickness `w` through the whole
    /// cell: `f = w / size`); nothing is certain. For a certain catch, see
    /// [`stratified_positions`](Self::stratified_positions).
    ///
    /// Errors: `k == 0`, a cell index `>= n_cells`, more than `usize::MAX` coordinates.
    pub fn jittered_positions_k(
        &self,
        cells: &[u32],
        k: usize,
        rng: &mut impl Rng,
    ) -> Result<Vec<f32>, Error> {
        self.check_points(cells, k)?;
        Ok(self.positions(cells, k, |_| [rng.gen(), rng.gen(), rng.gen()]))
    }

    /// `n^3` points in each of `cells`, one uniform point in each of the `n^3` sub-cells of
    /// side `size / n`: `[cells.len() * n^3, 3]`, row `j * n^3 + (a * n + b) * n + c` the
    /// point of sub-cell `(a, b, c)` of `cells[j]`, at `min + (i + (a + u) / n) * size` on x
    /// (likewise `b` on y, `c` on z) with `u ~ U[0, 1)`; three draws per point from `rng` in
    /// row order. Fold the maximum of each cell's `n^3` densities in with
    /// [`update_k`](Self::update_k) (`k = n^3`).
    ///
    /// **Guarantee** (cubic cells of side `size`, `h = size / n` the sub-cell side): if the model's density exceeds the cut at every point of some sub-cell of a
    /// queried cell, that cell's queried maximum exceeds it, so the next
    /// [`refresh_occupancy`](Self::refresh_occupancy) keeps the cell. Consequently, if the
    /// dense region (density above `threshold`, which is at least the cut) is a union of balls
    /// of radius `sqrt(3) h` (it has no part thinner than `2 sqrt(3) h`: e.g. a slab of any
    /// orientation at least `2 sqrt(3) h` thick, `0.43` of a cell for `n = 8`), then after
    /// querying **every** cell, [`update_k`](Self::update_k), a refresh and
    /// [`dilate(1)`](Self::dilate), every cell that meets the region is occupied: a point `q`
    /// of the region lies in a ball whose centre is within `sqrt(3) h < size` of `q` (`n >= 2`),
    /// the ball holds the centre's whole sub-cell, so the centre's cell is detected and `q`'s
    /// cell is its neighbour.
    ///
    /// **Not guaranteed**: parts thinner than that, found only where a point happens to land
    /// in them (as with [`jittered_positions_k`](Self::jittered_positions_k)); cells not
    /// queried at this update (their density has only decayed since their last query); the
    /// region of a model that changes between queries and rendering. The cost is `n^3` model
    /// evaluations per cell (`n = 2`: 8).
    ///
    /// Errors: `n == 0`, a cell index `>= n_cells`, more than `usize::MAX` coordinates.
    ///
    /// ```
    /// use rand::SeedableRng;
    /// use camera::Aabb;
    /// use sampling::OccupancyGrid;
    /// let grid = OccupancyGrid::new(Aabb::new([0.0; 3], [1.0; 3])?, 1, 0.01)?;
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    /// let x = grid.stratified_positions(&[0], 2, &mut rng)?; // 8 points, one per octant
    /// assert_eq!(x.len(), 8 * 3);
    /// // the point of sub-cell (a, b, c) = (1, 0, 1) is row (1 * 2 + 0) * 2 + 1 = 5
    /// assert!(x[15] >= 0.5 && x[16] < 0.5 && x[17] >= 0.5);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn stratified_positions(
        &self,
        cells: &[u32],
        n: usize,
        rng: &mut impl Rng,
    ) -> Result<Vec<f32>, Error> {
        let k = n
            .checked_mul(n)
            .and_then(|n2| n2.checked_mul(n))
            .ok_or(Error::TooLarge {
                what: "points per cell (n^3)",
                max: usize::MAX,
                got: n,
            })?;
        if n == 0 {
            return Err(Error::Zero {
                what: "sub-cells per axis",
            });
        }
        self.check_points(cells, k)?;
        let inv_n = 1.0 / n as f32;
        Ok(self.positions(cells, k, |s| {
            let sub = [s / (n * n), (s / n) % n, s % n];
            let u: [f32; 3] = [rng.gen(), rng.gen(), rng.gen()];
            // clamped to the sub-cell when `(a + u) / n` rounds up to its upper edge
            std::array::from_fn(|a| {
                let lo = sub[a] as f32 * inv_n;
                let hi = (sub[a] + 1) as f32 * inv_n;
                ((sub[a] as f32 + u[a]) * inv_n).clamp(lo, hi)
            })
        }))
    }

    /// Checks the cells and the size of `k` points per cell.
    fn check_points(&self, cells: &[u32], k: usize) -> Result<(), Error> {
        if k == 0 {
            return Err(Error::Zero {
                what: "points per cell",
            });
        }
        if cells
            .len()
            .checked_mul(k)
            .and_then(|m| m.checked_mul(3))
            .is_none()
        {
            return Err(Error::TooLarge {
                what: "query points (cells * points per cell)",
                max: usize::MAX / 3,
                got: cells.len(),
            });
        }
        self.check_cells(cells)
    }

    fn check_cells(&self, cells: &[u32]) -> Result<(), Error> {
        for (index, &cell) in cells.iter().enumerate() {
            self.check_cell(cell, index)?;
        }
        Ok(())
    }

    /// `per_cell` points in each of the (checked) `cells`, the `s`-th at fractions `frac(s)`
    /// of its cell (called in row order): `[cells.len() * per_cell, 3]`.
    fn positions(
        &self,
        cells: &[u32],
        per_cell: usize,
        mut frac: impl FnMut(usize) -> [f32; 3],
    ) -> Vec<f32> {
        let min = self.aabb.min();
        let size = self.cell_size();
        let mut out = Vec::with_capacity(3 * cells.len() * per_cell);
        for &cell in cells {
            let ijk = self.coords(cell as usize);
            // keep the point in its cell when `i + u` rounds up to the next edge
            let lo: [f32; 3] = std::array::from_fn(|a| min[a] + ijk[a] as f32 * size[a]);
            let hi: [f32; 3] = std::array::from_fn(|a| min[a] + (ijk[a] + 1) as f32 * size[a]);
            for s in 0..per_cell {
                let u = frac(s);
                for a in 0..3 {
                    out.push((min[a] + (ijk[a] as f32 + u[a]) * size[a]).clamp(lo[a], hi[a]));
                }
            }
        }
        out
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
    /// use camera::Aabb;
    /// use sampling::OccupancyGrid;
    /// let mut grid = OccupancyGrid::new(Aabb::new([0.0; 3], [1.0; 3])?, 1, 0.01)?;
    /// grid.update(&[2.0], &[0], 0.5)?; // max(0 * 0.5, 2) = 2
    /// grid.update(&[0.5], &[0], 0.5)?; // max(2 * 0.5, 0.5) = 1
    /// assert_eq!(grid.density(), &[1.0]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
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

    /// [`update`](Self::update) with `k` densities per cell, of which the largest is kept:
    /// `d[c] = decay * d[c]` for every cell, then
    /// `d[cells[j]] = max(d[cells[j]], densities[j * k + s] for s in 0..k)`.
    ///
    /// densities: `[cells.len(), k]` (the model at
    /// [`jittered_positions_k`](Self::jittered_positions_k) or
    /// [`stratified_positions`](Self::stratified_positions) of `cells`, `k = n^3`), finite
    /// and `>= 0`; cells and decay as in [`update`](Self::update).
    ///
    /// Errors: `k == 0`, `densities.len() != cells.len() * k`, non-finite or negative
    /// densities, a cell `>= n_cells`, `decay` outside `[0, 1]`; the grid is left unchanged
    /// on error.
    ///
    /// ```
    /// use camera::Aabb;
    /// use sampling::OccupancyGrid;
    /// let mut grid = OccupancyGrid::new(Aabb::new([0.0; 3], [2.0; 3])?, 2, 0.01)?;
    /// // cells 3 and 5, two densities each: max(0, 4) = 4 and max(1, 0.5) = 1
    /// grid.update_k(&[0.0, 4.0, 1.0, 0.5], &[3, 5], 2, 1.0)?;
    /// assert_eq!((grid.density()[3], grid.density()[5]), (4.0, 1.0));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn update_k(
        &mut self,
        densities: &[f32],
        cells: &[u32],
        k: usize,
        decay: f32,
    ) -> Result<(), Error> {
        if k == 0 {
            return Err(Error::Zero {
                what: "densities per cell",
            });
        }
        let expected = cells.len().checked_mul(k).ok_or(Error::TooLarge {
            what: "densities (cells * k)",
            max: usize::MAX,
            got: cells.len(),
        })?;
        check_densities("densities [cells, k]", densities, expected)?;
        let maxes: Vec<f32> = densities
            .chunks_exact(k)
            .map(|row| row.iter().fold(0.0f32, |m, &d| m.max(d)))
            .collect();
        self.update(&maxes, cells, decay)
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
    /// use camera::Aabb;
    /// use sampling::OccupancyGrid;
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
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn refresh_occupancy(&mut self, threshold: f32) -> Result<(), Error> {
        check_threshold(threshold)?;
        let cut = self.cut_with_floor(threshold, 0.0);
        self.mark_above(cut, threshold);
        Ok(())
    }

    /// The cut [`refresh_occupancy`](Self::refresh_occupancy) applies, with the mean held up
    /// to `floor`: `min(threshold, max(mean, floor))` ([`mean_density`](Self::mean_density)
    /// as `f32`). A floor of 0 is `refresh_occupancy`'s `min(threshold, mean)`; a floor at or
    /// above the threshold gives the threshold without a pass over the cells for the mean.
    /// For [`refresh_occupancy_above`](Self::refresh_occupancy_above), for a caller whose
    /// floor rises as training forms its surfaces.
    pub fn cut_with_floor(&self, threshold: f32, floor: f32) -> f32 {
        if floor >= threshold {
            return threshold;
        }
        threshold.min((self.mean_density() as f32).max(floor))
    }

    /// The mean density over all cells, accumulated in `f64` (what
    /// [`refresh_occupancy`](Self::refresh_occupancy) takes the minimum with).
    pub fn mean_density(&self) -> f64 {
        self.density.iter().map(|&d| d as f64).sum::<f64>() / self.n_cells() as f64
    }

    /// Recomputes the occupied bits with `cut` itself as the threshold: a cell is occupied
    /// when its density is strictly above `cut`, whatever the mean (for a caller that has
    /// chosen its own cut, such as a threshold that stops following the mean once training
    /// has formed its surfaces). Stores `cut` as the threshold.
    ///
    /// Errors: a non-finite or negative cut.
    ///
    /// ```
    /// use camera::Aabb;
    /// use sampling::OccupancyGrid;
    /// let mut d = vec![0.0; 8];
    /// d[0] = 2.0;
    /// d[1] = 0.05;
    /// let mut grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [1.0; 3])?, 2, d, 1.0)?;
    /// // refresh_occupancy(1.0) cuts at the mean, 0.25625; this cuts at 0.01 and 1.0 as given
    /// grid.refresh_occupancy_above(0.01)?;
    /// assert_eq!(grid.occupied_cells(), vec![0, 1]);
    /// grid.refresh_occupancy_above(1.0)?;
    /// assert_eq!(grid.occupied_cells(), vec![0]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn refresh_occupancy_above(&mut self, cut: f32) -> Result<(), Error> {
        check_threshold(cut)?;
        self.mark_above(cut, cut);
        Ok(())
    }

    /// Marks the cells of density above `cut`; stores `threshold`.
    fn mark_above(&mut self, cut: f32, threshold: f32) {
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
        self.rebuild_coarse();
    }

    /// Marks occupied every cell within `radius` cells (Chebyshev distance: the
    /// `(2 radius + 1)^3` block around it, clipped to the grid) of an occupied cell: a
    /// binary max-filter, separable, one pass per axis.
    ///
    /// **Guarantee**: after `dilate(r)`, a cell is occupied if some cell at most `r` cells
    /// away on every axis was occupied before, so [`march`](crate::march) samples every cell
    /// adjacent (`r = 1`) to a cell whose queried density passed the cut: density that spills
    /// from a detected cell into its neighbours, too thin there to be detected itself, is not
    /// culled. **Not guaranteed**: anything about cells farther than `r` from a detected
    /// cell; a structure that no query point found in any cell stays culled (see
    /// [`stratified_positions`](Self::stratified_positions) for what the queries guarantee).
    ///
    /// Only the occupied bits change (the densities do not), and the next
    /// [`refresh_occupancy`](Self::refresh_occupancy) recomputes them undilated: call this
    /// after every refresh. `radius = 0` changes nothing; a radius of `resolution` or more
    /// occupies every cell of a grid with one occupied cell.
    ///
    /// ```
    /// use camera::Aabb;
    /// use sampling::OccupancyGrid;
    /// // 4^3 cells, only (0, 0, 0) dense
    /// let mut d = vec![0.0; 64];
    /// d[0] = 1.0;
    /// let mut grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [4.0; 3])?, 4, d, 0.01)?;
    /// grid.dilate(1);
    /// // the 2 x 2 x 2 corner block: (0 or 1, 0 or 1, 0 or 1)
    /// assert_eq!(grid.n_occupied(), 8);
    /// assert!(grid.is_occupied([1.5, 1.5, 1.5]) && !grid.is_occupied([2.5, 0.5, 0.5]));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn dilate(&mut self, radius: usize) {
        let r = self.resolution;
        if radius == 0 || self.n_occupied == 0 || self.n_occupied == self.n_cells() {
            return;
        }
        let radius = radius.min(r - 1);
        let plane = r * r;
        let mut a: Vec<u8> = (0..self.n_cells()).map(|c| self.bit(c) as u8).collect();
        let mut b = vec![0u8; self.n_cells()];
        // z (fastest): within each row
        b.par_chunks_mut(r)
            .zip(a.par_chunks(r))
            .for_each(|(out, row)| max_filter_row(row, out, radius, 1));
        // y: rows of a slab
        a.par_chunks_mut(plane)
            .zip(b.par_chunks(plane))
            .for_each(|(out, slab)| max_filter_row(slab, out, radius, r));
        // x: whole slabs
        b.par_chunks_mut(plane).enumerate().for_each(|(i, out)| {
            out.fill(0);
            for j in i.saturating_sub(radius)..(i + radius + 1).min(r) {
                or_into(out, &a[j * plane..(j + 1) * plane]);
            }
        });
        // repack into bits
        self.occupied
            .par_iter_mut()
            .zip(b.par_chunks(64))
            .for_each(|(word, bytes)| {
                *word = bytes
                    .iter()
                    .enumerate()
                    .fold(0u64, |w, (i, &v)| w | ((v as u64) << i));
            });
        self.n_occupied = self.occupied.iter().map(|w| w.count_ones() as usize).sum();
        self.rebuild_coarse();
    }

    #[inline]
    pub(crate) fn bit(&self, c: usize) -> bool {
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
    pub(crate) fn coords_clamped(&self, p: [f32; 3]) -> [usize; 3] {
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

/// `out = max over |m| <= radius of input[. + m * stride]`, on 0/1 bytes, over a line of
/// `input.len() / stride` groups of `stride` contiguous bytes (group `g` is
/// `input[g * stride..(g + 1) * stride]`), clipped at the ends.
fn max_filter_row(input: &[u8], out: &mut [u8], radius: usize, stride: usize) {
    let len = input.len() / stride;
    for g in 0..len {
        let o = &mut out[g * stride..(g + 1) * stride];
        o.fill(0);
        for h in g.saturating_sub(radius)..(g + radius + 1).min(len) {
            or_into(o, &input[h * stride..(h + 1) * stride]);
        }
    }
}

#[inline]
fn or_into(out: &mut [u8], input: &[u8]) {
    out.iter_mut().zip(input).for_each(|(o, &i)| *o |= i);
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
