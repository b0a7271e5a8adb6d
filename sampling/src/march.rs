//! Ray marching through an [`OccupancyGrid`]: fixed-step samples kept only in occupied cells,
//! in the packed layout, parallel over blocks of rays and independent of the thread count.

use rand::Rng;
use rayon::prelude::*;

use crate::aabb::check_box_rays;
use crate::error::{check_finite, Error};
use crate::occupancy::{OccupancyGrid, COARSE};
use crate::packed::PackedSamples;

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
/// grid's box ([`Aabb::intersect`](camera::Aabb::intersect)), `t_lo = max(t_near, near)` and `t_hi = min(t_far, far)`,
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
/// candidate past where the ray leaves that cell, or the whole block of 8^3 cells around it
/// when no cell of the block is occupied (less a hundredth of a step, against rounding), so
/// the cost is about one test per empty block or empty cell crossed plus one per candidate
/// in an occupied cell, and the result equals testing every `t_k`.
///
/// Rays are marched in parallel (rayon) in blocks of consecutive rays, and the blocks'
/// samples concatenated in ray order: the output does not depend on the number of threads.
/// With jitter, `rng` gives exactly one `f32` per ray, in ray order, hit or miss, all drawn
/// before marching: the same seed gives the same samples.
///
/// Errors: `rays_o.len()` not a multiple of 3, `rays_d` of another length, non-finite
/// origins or directions, a zero direction, a bad [`MarchConfig`] (non-finite values,
/// `near < 0`, `near >= far`, `step <= 0`, `max_samples_per_ray == 0`), more than
/// `u32::MAX` samples or rays.
///
/// ```
/// use rand::SeedableRng;
/// use camera::Aabb;
/// use sampling::{march, MarchConfig, OccupancyGrid};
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
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn march(
    rays_o: &[f32],
    rays_d: &[f32],
    grid: &OccupancyGrid,
    config: &MarchConfig,
    rng: &mut impl Rng,
) -> Result<PackedSamples, Error> {
    let mut m = Marcher::new(rays_o, rays_d, grid, config, rng)?;
    let all: Vec<u32> = (0..m.n_rays() as u32).collect();
    m.next(&all, usize::MAX)
}

/// Rays per parallel task of [`march`] (a 200x200 frame is 157 tasks, a training batch of
/// 4096 rays 16).
const BLOCK_RAYS: usize = 256;

/// The samples of consecutive rays: `t` of all of them, and where each ray's samples end in
/// `t`.
struct Block {
    t: Vec<f32>,
    ends: Vec<usize>,
}

/// The blocks' samples in ray order, as one [`PackedSamples`] (`total` samples over `n` rays,
/// `total <= u32::MAX`), copied in parallel.
fn concatenate(blocks: &[Block], n: usize, total: usize, step: f32) -> PackedSamples {
    let mut out = PackedSamples {
        ray_offsets: vec![0; n + 1],
        t: vec![0.0; total],
        deltas: vec![0.0; total],
        ray_indices: vec![0; total],
    };
    // carve the outputs into one disjoint piece per block
    let mut jobs = Vec::with_capacity(blocks.len());
    let (mut t, mut deltas, mut ray_indices) = (
        &mut out.t[..],
        &mut out.deltas[..],
        &mut out.ray_indices[..],
    );
    let mut offsets = &mut out.ray_offsets[1..];
    let (mut first_sample, mut first_ray) = (0usize, 0usize);
    for block in blocks {
        let m = block.t.len();
        let (bt, rest) = std::mem::take(&mut t).split_at_mut(m);
        t = rest;
        let (bd, rest) = std::mem::take(&mut deltas).split_at_mut(m);
        deltas = rest;
        let (bi, rest) = std::mem::take(&mut ray_indices).split_at_mut(m);
        ray_indices = rest;
        let (bo, rest) = std::mem::take(&mut offsets).split_at_mut(block.ends.len());
        offsets = rest;
        jobs.push((block, bt, bd, bi, bo, first_sample, first_ray));
        first_sample += m;
        first_ray += block.ends.len();
    }
    jobs.into_par_iter()
        .for_each(|(block, bt, bd, bi, bo, first_sample, first_ray)| {
            bt.copy_from_slice(&block.t);
            bd.fill(step);
            let mut start = 0;
            for (j, (&end, offset)) in block.ends.iter().zip(bo.iter_mut()).enumerate() {
                bi[start..end].fill((first_ray + j) as u32);
                *offset = (first_sample + end) as u32;
                start = end;
            }
        });
    out
}

/// How far (in steps) before a cell's computed exit marching resumes after an empty cell.
const SKIP_MARGIN: f32 = 0.01;

/// Where one ray's march stands: its candidates `t_k = t_lo + (k + u) step` below `t_hi`, the
/// next one to test, and how many samples it has kept.
#[derive(Clone, Copy, Debug)]
struct RayState {
    t_lo: f32,
    t_hi: f32,
    u: f32,
    k: u64,
    kept: usize,
    done: bool,
}

/// Ray `r` of a validated `[n, 3]` array.
#[inline]
fn ray3(v: &[f32], r: usize) -> [f32; 3] {
    [v[3 * r], v[3 * r + 1], v[3 * r + 2]]
}

impl RayState {
    /// The march of one ray on validated input, before its first candidate (done at once
    /// when the ray misses the box or `t_lo >= t_hi`).
    #[inline]
    fn start(grid: &OccupancyGrid, config: &MarchConfig, o: [f32; 3], d: [f32; 3], u: f32) -> Self {
        let mut s = RayState {
            t_lo: 0.0,
            t_hi: 0.0,
            u,
            k: 0,
            kept: 0,
            done: true,
        };
        // validated input: intersect cannot fail
        if let Ok(Some(hit)) = grid.aabb().intersect(o, d) {
            s.t_lo = hit.t_near.max(config.near);
            s.t_hi = hit.t_far.min(config.far);
            // NaN bounds (never after validation) count as done
            s.done = s.t_lo >= s.t_hi || s.t_lo.is_nan() || s.t_hi.is_nan();
        }
        s
    }

    /// Marches on: appends the next kept `t`, at most `limit` of them, to `out`, and marks
    /// the ray done when its candidates or its `max_samples_per_ray` run out.
    #[inline]
    fn march(
        &mut self,
        grid: &OccupancyGrid,
        config: &MarchConfig,
        o: [f32; 3],
        d: [f32; 3],
        limit: usize,
        out: &mut Vec<f32>,
    ) {
        if self.done {
            return;
        }
        let (t_lo, t_hi, u) = (self.t_lo, self.t_hi, self.u);
        let step = config.step;
        let min = grid.aabb().min();
        let size = grid.cell_size();
        let r = grid.resolution();
        let inv_d: [f32; 3] = std::array::from_fn(|a| 1.0 / d[a]);
        let (mut kept, mut k) = (self.kept, self.k);
        let mut added = 0usize;
        loop {
            let t = t_lo + (k as f32 + u) * step;
            if t >= t_hi || kept == config.max_samples_per_ray {
                self.done = true;
                break;
            }
            if added == limit {
                break;
            }
            let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
            let ijk = grid.coords_clamped(p);
            let cell = (ijk[0] * r + ijk[1]) * r + ijk[2];
            if grid.bit(cell) {
                out.push(t);
                kept += 1;
                added += 1;
                k += 1;
            } else {
                // where the ray leaves this cell, or the whole coarse block around it when that
                // block is empty: the nearest exit face over the axes
                let block = ijk.map(|i| i / COARSE);
                let (lo, hi) = if grid.coarse_bit(block) {
                    (ijk, ijk.map(|i| i + 1))
                } else {
                    (
                        block.map(|b| b * COARSE),
                        block.map(|b| ((b + 1) * COARSE).min(r)),
                    )
                };
                let mut t_exit = f32::INFINITY;
                for a in 0..3 {
                    if d[a] != 0.0 {
                        let face = if d[a] > 0.0 { hi[a] } else { lo[a] };
                        let tf = (min[a] + face as f32 * size[a] - o[a]) * inv_d[a];
                        t_exit = t_exit.min(tf);
                    }
                }
                // the first candidate past the exit, less a hundredth of a step: a candidate
                // that rounding puts just before the face is tested again (and found in this
                // empty cell), so no sample of the next cell is ever skipped
                let k_exit = ((t_exit - t_lo) / step - u - SKIP_MARGIN).ceil();
                k = if k_exit.is_finite() && k_exit > (k + 1) as f32 {
                    k_exit as u64
                } else {
                    k + 1
                };
            }
        }
        (self.kept, self.k) = (kept, k);
    }
}

/// [`march`] in pieces: each call of [`Marcher::next`] marches the rays it names on from where
/// they stopped, a given number of samples at most. A renderer that stops each ray early
/// (at its early termination) then never marches the samples behind it.
///
/// The pieces of a ray, in order, are exactly the samples [`march`] gives it (the same `t`
/// bits, and the same jitter from the same `rng`), whatever the limits.
///
/// ```
/// use rand::SeedableRng;
/// use camera::Aabb;
/// use sampling::{march, MarchConfig, Marcher, OccupancyGrid};
/// let grid = OccupancyGrid::from_densities(Aabb::new([0.0; 3], [4.0; 3])?, 1, vec![1.0], 0.01)?;
/// let (o, d) = ([-1.0, 2.0, 2.0], [1.0, 0.0, 0.0]);
/// let config = MarchConfig::new(0.0, 10.0, 0.5);
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// let mut m = Marcher::new(&o, &d, &grid, &config, &mut rng)?;
/// let first = m.next(&[0], 3)?;
/// assert_eq!(first.t, vec![1.25, 1.75, 2.25]);
/// let rest = m.next(&[0], 100)?;
/// assert_eq!(rest.t.len(), 5);
/// assert!(m.is_done(0));
/// let all = march(&o, &d, &grid, &config, &mut rng)?;
/// assert_eq!([first.t, rest.t].concat(), all.t);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Marcher<'a> {
    rays_o: &'a [f32],
    rays_d: &'a [f32],
    grid: &'a OccupancyGrid,
    config: MarchConfig,
    states: Vec<RayState>,
    /// `named[r]`: where ray `r` stands in the list of the current [`Marcher::next`] call,
    /// `u32::MAX` between calls (kept, so that a call costs its rays, not all of them).
    named: Vec<u32>,
}

impl<'a> Marcher<'a> {
    /// The march of the rays `rays_o`, `rays_d` (`[n, 3]`) through `grid`, before any sample:
    /// the input is checked, and the jitter drawn from `rng`, as [`march`] does.
    pub fn new(
        rays_o: &'a [f32],
        rays_d: &'a [f32],
        grid: &'a OccupancyGrid,
        config: &MarchConfig,
        rng: &mut impl Rng,
    ) -> Result<Self, Error> {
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
        // one offset per ray in ray order, drawn up front so that the rays are independent
        let jitter: Option<Vec<f32>> = config
            .jitter
            .then(|| (0..n).map(|_| rng.gen::<f32>()).collect());
        let states = (0..n)
            .into_par_iter()
            .with_min_len(BLOCK_RAYS)
            .map(|r| {
                let u = jitter.as_ref().map_or(0.5, |u| u[r]);
                RayState::start(grid, config, ray3(rays_o, r), ray3(rays_d, r), u)
            })
            .collect();
        Ok(Marcher {
            rays_o,
            rays_d,
            grid,
            config: *config,
            named: vec![u32::MAX; n],
            states,
        })
    }

    /// The number of rays.
    pub fn n_rays(&self) -> usize {
        self.states.len()
    }

    /// Whether ray `r` has no samples left.
    pub fn is_done(&self, r: usize) -> bool {
        self.states[r].done
    }

    /// The next samples of each ray of `rays` (indices below [`Marcher::n_rays`], each at most
    /// once), at most `limit` a ray: [`PackedSamples`] over `rays` in the order given (its ray
    /// `j` is `rays[j]`). A ray that is done gets none.
    ///
    /// Errors: a ray index out of range or repeated, more than `u32::MAX` samples.
    pub fn next(&mut self, rays: &[u32], limit: usize) -> Result<PackedSamples, Error> {
        let n = self.states.len();
        let mut checked: Result<(), Error> = Ok(());
        let mut marked = 0;
        for (j, &r) in rays.iter().enumerate() {
            let r = r as usize;
            if r >= n {
                checked = Err(Error::RayOutOfRange { ray: r, n_rays: n });
                break;
            }
            if self.named[r] != u32::MAX {
                let first = self.named[r] as usize;
                checked = Err(Error::RepeatedRay {
                    ray: r,
                    first,
                    index: j,
                });
                break;
            }
            self.named[r] = j as u32;
            marked = j + 1;
        }
        for &r in &rays[..marked] {
            self.named[r as usize] = u32::MAX;
        }
        checked?;
        let (o, d, grid, config) = (self.rays_o, self.rays_d, self.grid, &self.config);
        // each ray's state moves with it into its block and back
        let mut states: Vec<RayState> = rays.iter().map(|&r| self.states[r as usize]).collect();
        let blocks: Vec<Block> = states
            .par_chunks_mut(BLOCK_RAYS)
            .zip(rays.par_chunks(BLOCK_RAYS))
            .map(|(st, rs)| {
                let mut block = Block {
                    t: Vec::with_capacity(limit.min(64) * rs.len()),
                    ends: Vec::with_capacity(rs.len()),
                };
                for (s, &r) in st.iter_mut().zip(rs) {
                    let r = r as usize;
                    s.march(grid, config, ray3(o, r), ray3(d, r), limit, &mut block.t);
                    block.ends.push(block.t.len());
                }
                block
            })
            .collect();
        let total: usize = blocks.iter().map(|b| b.t.len()).sum();
        if total > u32::MAX as usize {
            // the rays' states are not written back: the march stands where it stood
            return Err(Error::TooLarge {
                what: "total samples",
                max: u32::MAX as usize,
                got: total,
            });
        }
        for (&r, s) in rays.iter().zip(states) {
            self.states[r as usize] = s;
        }
        Ok(concatenate(&blocks, rays.len(), total, config.step))
    }
}
