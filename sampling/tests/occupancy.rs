//! Tests of the occupancy grid (decay, threshold, cells) and of marching through it: hand-worked
//! rays through one occupied cell, uniform marching on an all-occupied grid, the empty-cell
//! skipping against a brute-force reference, and seeded determinism.

mod common;

use approx::assert_abs_diff_eq;
use camera::Aabb;
use common::{cube, jittered, occupied_candidates, rng};
use proptest::prelude::*;
use rand::Rng;
use sampling::{
    march, ray_aabb, stratified, Bounds, Error, MarchConfig, Mode, OccupancyGrid, PackedSamples,
};

// ---------------------------------------------------------------- helpers and generators

/// Flat index of cell (ix, iy, iz), x slowest (the grid's documented order).
fn flat(r: usize, [i, j, k]: [usize; 3]) -> usize {
    (i * r + j) * r + k
}

/// A grid over `aabb` whose only dense cells are `cells` (density 1, the rest 0).
fn grid_with(aabb: Aabb, r: usize, cells: &[usize]) -> OccupancyGrid {
    let mut d = vec![0.0; r * r * r];
    for &c in cells {
        d[c] = 1.0;
    }
    OccupancyGrid::from_densities(aabb, r, d, 0.01).unwrap()
}

/// The slow, obviously correct march: every candidate `t_k = t_lo + (k + u) step` is tested
/// with `is_occupied` at the point clamped into the box; `u` drawn as `march` documents.
fn march_reference(
    rays_o: &[f32],
    rays_d: &[f32],
    grid: &OccupancyGrid,
    cfg: &MarchConfig,
    rng: &mut impl Rng,
) -> PackedSamples {
    let hits = ray_aabb(rays_o, rays_d, &grid.aabb()).unwrap();
    let (min, max) = (grid.aabb().min(), grid.aabb().max());
    let mut offsets = vec![0u32];
    let mut t_all = Vec::new();
    for (r, hit) in hits.iter().enumerate() {
        let u = if cfg.jitter { rng.gen::<f32>() } else { 0.5 };
        if let Some(h) = hit {
            let (o, d) = (&rays_o[3 * r..3 * r + 3], &rays_d[3 * r..3 * r + 3]);
            t_all.extend(occupied_candidates(h.t_near, h.t_far, u, cfg, |t| {
                let p: [f32; 3] = std::array::from_fn(|a| (o[a] + t * d[a]).clamp(min[a], max[a]));
                grid.is_occupied(p)
            }));
        }
        offsets.push(t_all.len() as u32);
    }
    let deltas = vec![cfg.step; t_all.len()];
    PackedSamples::new(offsets, t_all, deltas).unwrap()
}

/// `n` rays from a sphere of radius 3 towards random points of [-1.2, 1.2]^3 (some miss the
/// cube), directions of random length in [0.5, 2).
fn rays(n: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut g = rng(seed);
    let mut o = Vec::new();
    let mut d = Vec::new();
    for _ in 0..n {
        let v: [f32; 3] = std::array::from_fn(|_| g.gen_range(-1.0..1.0));
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
        let origin: [f32; 3] = std::array::from_fn(|a| 3.0 * v[a] / len);
        let target: [f32; 3] = std::array::from_fn(|_| g.gen_range(-1.2..1.2));
        let dir: [f32; 3] = std::array::from_fn(|a| target[a] - origin[a]);
        let dl = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let scale = g.gen_range(0.5..2.0) / dl;
        o.extend_from_slice(&origin);
        d.extend(dir.iter().map(|x| x * scale));
    }
    (o, d)
}

/// A random grid over the cube: resolution 1..10, each cell dense with probability `p`, of
/// density in [0.5, 2).
fn random_grid(r: usize, p: f64, seed: u64) -> OccupancyGrid {
    common::random_grid(r, p, seed, |g| g.gen_range(0.5..2.0))
}

/// `march` and [`march_reference`] of the same rays, each with [`rng`]`(seed)`.
fn march_and_reference(
    o: &[f32],
    d: &[f32],
    grid: &OccupancyGrid,
    cfg: &MarchConfig,
    seed: u64,
) -> (PackedSamples, PackedSamples) {
    let fast = march(o, d, grid, cfg, &mut rng(seed)).unwrap();
    let slow = march_reference(o, d, grid, cfg, &mut rng(seed));
    (fast, slow)
}

// ---------------------------------------------------------------- marching by hand

#[test]
fn ray_through_one_occupied_cell_samples_only_inside_it() {
    // 4^3 cells of 0.5 over [-1, 1]^3; occupied: (2, 1, 3) = [0, 0.5] x [-0.5, 0] x [0.5, 1]
    let grid = grid_with(cube(), 4, &[flat(4, [2, 1, 3])]);
    assert_eq!(grid.n_occupied(), 1);
    // along +z at x = 0.25, y = -0.25 from z = -3: in the box for t in [2, 4], in the cell for
    // z in [0.5, 1], t in [3.5, 4]
    let o = [0.25, -0.25, -3.0];
    let d = [0.0, 0.0, 1.0];
    let cfg = MarchConfig::new(0.0, 10.0, 0.1);
    let s = march(&o, &d, &grid, &cfg, &mut rng(0)).unwrap();
    // midpoints t_k = 2 + (k + 0.5) 0.1 in [3.5, 4): k = 15..19 -> 3.55, 3.65, 3.75, 3.85, 3.95
    let expected = [3.55, 3.65, 3.75, 3.85, 3.95];
    assert_eq!(s.ray_offsets, vec![0, 5]);
    for (t, e) in s.t.iter().zip(expected) {
        assert_abs_diff_eq!(*t, e, epsilon = 1e-5);
    }
    assert_eq!(s.deltas, vec![0.1; 5]);
    assert_eq!(s.ray_indices, vec![0; 5]);

    // jittered: still five samples, all in [3.5, 4) and their points in the cell
    for seed in 0..20 {
        let cfg = MarchConfig {
            jitter: true,
            ..cfg
        };
        let s = march(&o, &d, &grid, &cfg, &mut rng(seed)).unwrap();
        assert!((4..=6).contains(&s.total()), "{} samples", s.total());
        for &t in &s.t {
            assert!((3.5 - 1e-5..4.0 + 1e-5).contains(&t), "t = {t}");
        }
    }

    // the same line one cell over in x (x = 0.75, cell (3, 1, .)) meets no occupied cell
    let s = march(&[0.75, -0.25, -3.0], &d, &grid, &cfg, &mut rng(0)).unwrap();
    assert_eq!((s.total(), &s.ray_offsets[..]), (0, &[0, 0][..]));
    // a ray missing the box entirely
    let s = march(&[5.0, 5.0, -3.0], &d, &grid, &cfg, &mut rng(0)).unwrap();
    assert_eq!(s.ray_offsets, vec![0, 0]);
}

#[test]
fn near_and_far_clip_the_marched_interval() {
    // same cell as above; t in [3.5, 4] in the cell, far = 3.7 keeps 3.55 and 3.65 only
    let grid = grid_with(cube(), 4, &[flat(4, [2, 1, 3])]);
    let o = [0.25, -0.25, -3.0];
    let d = [0.0, 0.0, 1.0];
    let s = march(&o, &d, &grid, &MarchConfig::new(0.0, 3.7, 0.1), &mut rng(0)).unwrap();
    assert_eq!(s.total(), 2);
    assert_abs_diff_eq!(s.t[1], 3.65, epsilon = 1e-5);
    // near = 3.6: t_lo = 3.6, candidates 3.65, 3.75, 3.85, 3.95
    let s = march(
        &o,
        &d,
        &grid,
        &MarchConfig::new(3.6, 10.0, 0.1),
        &mut rng(0),
    )
    .unwrap();
    assert_eq!(s.total(), 4);
    assert_abs_diff_eq!(s.t[0], 3.65, epsilon = 1e-5);
    // a box wholly beyond far: nothing
    let s = march(&o, &d, &grid, &MarchConfig::new(0.0, 1.5, 0.1), &mut rng(0)).unwrap();
    assert_eq!(s.total(), 0);
}

#[test]
fn all_occupied_grid_reproduces_uniform_marching_over_the_box() {
    // a fresh grid is all occupied; a ray along +x from x = -3 crosses the cube for t in [2, 4]
    let grid = OccupancyGrid::new(cube(), 16, 0.01).unwrap();
    let o = [-3.0, 0.1, -0.3];
    let d = [1.0, 0.0, 0.0];
    // step (4 - 2) / 64: the midpoints of 64 bins, as stratified sampling in [2, 4] gives
    let s = march(
        &o,
        &d,
        &grid,
        &MarchConfig::new(0.0, 10.0, 2.0 / 64.0),
        &mut rng(0),
    )
    .unwrap();
    let dense = stratified(1, Bounds::global(2.0, 4.0), 64, Mode::Midpoint, &mut rng(0)).unwrap();
    assert_eq!(s.total(), 64);
    for (a, b) in s.t.iter().zip(&dense.t) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-5);
    }
    for (a, b) in s.deltas.iter().zip(&dense.deltas) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-6);
    }
}

#[test]
fn cap_keeps_the_nearest_samples() {
    let grid = OccupancyGrid::new(cube(), 8, 0.01).unwrap();
    let (o, d) = rays(50, 3);
    let full = march(
        &o,
        &d,
        &grid,
        &MarchConfig::new(0.0, 10.0, 0.05),
        &mut rng(0),
    )
    .unwrap();
    let cfg = MarchConfig {
        max_samples_per_ray: 7,
        ..MarchConfig::new(0.0, 10.0, 0.05)
    };
    let capped = march(&o, &d, &grid, &cfg, &mut rng(0)).unwrap();
    assert!(full.total() > capped.total());
    for r in 0..50 {
        let (tf, _) = full.ray(r).unwrap();
        let (tc, _) = capped.ray(r).unwrap();
        assert_eq!(tc.len(), tf.len().min(7));
        assert_eq!(tc, &tf[..tc.len()]);
    }
}

#[test]
fn march_rejects_bad_arguments() {
    let grid = OccupancyGrid::new(cube(), 4, 0.01).unwrap();
    let o = [0.0, 0.0, -3.0];
    let d = [0.0, 0.0, 1.0];
    let go = |cfg: MarchConfig| march(&o, &d, &grid, &cfg, &mut rng(0));
    assert!(matches!(
        go(MarchConfig::new(0.0, 10.0, 0.0)),
        Err(Error::NotPositive { what: "step", .. })
    ));
    assert!(matches!(
        go(MarchConfig::new(5.0, 2.0, 0.1)),
        Err(Error::NearNotBelowFar { .. })
    ));
    assert!(matches!(
        go(MarchConfig::new(-1.0, 2.0, 0.1)),
        Err(Error::NegativeNear { .. })
    ));
    assert!(matches!(
        go(MarchConfig::new(0.0, f32::INFINITY, 0.1)),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        go(MarchConfig {
            max_samples_per_ray: 0,
            ..MarchConfig::new(0.0, 2.0, 0.1)
        }),
        Err(Error::Zero { .. })
    ));
    let cfg = MarchConfig::new(0.0, 10.0, 0.1);
    assert!(matches!(
        march(&o, &[0.0; 3], &grid, &cfg, &mut rng(0)),
        Err(Error::ZeroDirection { ray: 0 })
    ));
    assert!(matches!(
        march(&o, &d[..2], &grid, &cfg, &mut rng(0)),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        march(&[0.0, f32::NAN, 0.0], &d, &grid, &cfg, &mut rng(0)),
        Err(Error::NonFinite { .. })
    ));
}

#[test]
fn march_is_deterministic_for_a_seed() {
    let grid = random_grid(8, 0.3, 1);
    let (o, d) = rays(200, 2);
    let cfg = jittered(0.0, 10.0, 0.02);
    let a = march(&o, &d, &grid, &cfg, &mut rng(7)).unwrap();
    let b = march(&o, &d, &grid, &cfg, &mut rng(7)).unwrap();
    let c = march(&o, &d, &grid, &cfg, &mut rng(8)).unwrap();
    assert_eq!(a, b);
    assert!(a.total() > 0);
    assert_ne!(a.t, c.t);
}

// ---------------------------------------------------------------- the grid by hand

#[test]
fn decay_and_max_by_hand() {
    // 2^3 cells over the cube, decay 0.5
    let mut g = OccupancyGrid::new(cube(), 2, 0.01).unwrap();
    g.update(&[4.0, 1.0], &[0, 3], 0.5).unwrap();
    // d = max(0 * 0.5, new): cell 0 -> 4, cell 3 -> 1
    assert_eq!(g.density()[..4], [4.0, 0.0, 0.0, 1.0]);
    g.update(&[1.5, 3.0], &[0, 3], 0.5).unwrap();
    // cell 0: max(4 * 0.5, 1.5) = 2; cell 3: max(1 * 0.5, 3) = 3
    assert_eq!(g.density()[..4], [2.0, 0.0, 0.0, 3.0]);
    g.update(&[], &[], 0.5).unwrap();
    // not queried: both decay, 1 and 1.5
    assert_eq!(g.density()[..4], [1.0, 0.0, 0.0, 1.5]);
    // repeated cells: the largest wins, max(1 * 0.5, 0.2, 0.7) = 0.7
    g.update(&[0.2, 0.7], &[0, 0], 0.5).unwrap();
    assert_eq!(g.density()[0], 0.7);
    // refresh: mean = (0.7 + 0.75) / 8 = 0.18125; threshold 1 -> cut 0.18125: cells 0 and 3
    g.refresh_occupancy(1.0).unwrap();
    assert_eq!(g.occupied_cells(), vec![0, 3]);
    assert_eq!(g.occupied_fraction(), 0.25);
    // threshold 0.72 -> cut min(0.72, 0.18125) = 0.18125: the mean still decides
    g.refresh_occupancy(0.72).unwrap();
    assert_eq!(g.n_occupied(), 2);
    // threshold 0.0 -> cut 0: both cells (0.7 and 0.75) are > 0
    g.refresh_occupancy(0.0).unwrap();
    assert_eq!(g.occupied_cells(), vec![0, 3]);
    // a grid of zeros is empty after a refresh
    let mut z = OccupancyGrid::new(cube(), 2, 0.01).unwrap();
    assert_eq!(z.n_occupied(), 8);
    z.refresh_occupancy(0.01).unwrap();
    assert_eq!(z.n_occupied(), 0);
}

#[test]
fn threshold_below_the_mean_decides_by_hand() {
    // cells 0..8 with densities 0, 1, ..., 7: mean 3.5
    let d: Vec<f32> = (0..8).map(|i| i as f32).collect();
    let mut g = OccupancyGrid::from_densities(cube(), 2, d, 5.0).unwrap();
    // cut = min(5, 3.5) = 3.5: cells 4..8
    assert_eq!(g.occupied_cells(), vec![4, 5, 6, 7]);
    // cut = min(2, 3.5) = 2: cells 3..8 (2 > 2 is false)
    g.refresh_occupancy(2.0).unwrap();
    assert_eq!(g.occupied_cells(), vec![3, 4, 5, 6, 7]);
    assert_eq!(g.threshold(), 2.0);
}

#[test]
fn update_rejects_bad_arguments_and_leaves_the_grid_unchanged() {
    let mut g = OccupancyGrid::new(cube(), 2, 0.01).unwrap();
    g.update(&[1.0], &[1], 1.0).unwrap();
    let before = g.clone();
    assert!(matches!(
        g.update(&[1.0], &[8], 0.9),
        Err(Error::CellOutOfRange {
            cell: 8,
            n_cells: 8,
            index: 0
        })
    ));
    assert!(matches!(
        g.update(&[1.0, 2.0], &[0], 0.9),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        g.update(&[-1.0], &[0], 0.9),
        Err(Error::Negative { .. })
    ));
    assert!(matches!(
        g.update(&[f32::NAN], &[0], 0.9),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        g.update(&[1.0], &[0], 1.5),
        Err(Error::OutOfRange { what: "decay", .. })
    ));
    assert!(matches!(
        g.refresh_occupancy(f32::NAN),
        Err(Error::NonFinite { .. })
    ));
    assert_eq!(g, before);
}

#[test]
fn query_positions_lie_in_their_cells() {
    let g = OccupancyGrid::new(cube(), 5, 0.01).unwrap();
    let cells = g.all_cells();
    assert_eq!(cells.len(), 125);
    let centres = g.cell_centres(&cells).unwrap();
    let jittered = g.jittered_positions(&cells, &mut rng(4)).unwrap();
    // cell 0 = (0, 0, 0): centre -1 + 0.5 * 0.4 = -0.8 on each axis
    assert_abs_diff_eq!(centres[..3], [-0.8f32; 3][..], epsilon = 1e-6);
    for (j, &c) in cells.iter().enumerate() {
        assert_eq!(
            g.cell_at(std::array::from_fn(|a| centres[3 * j + a])),
            Some(c)
        );
        let p: [f32; 3] = std::array::from_fn(|a| jittered[3 * j + a]);
        let ijk = g.cell_coords(c).unwrap();
        for a in 0..3 {
            let lo = -1.0 + ijk[a] as f32 * 0.4;
            assert!(
                lo - 1e-6 <= p[a] && p[a] <= lo + 0.4 + 1e-6,
                "{p:?} in {ijk:?}"
            );
        }
    }
    // same seed, same positions; another seed, others
    assert_eq!(jittered, g.jittered_positions(&cells, &mut rng(4)).unwrap());
    assert_ne!(jittered, g.jittered_positions(&cells, &mut rng(5)).unwrap());
    assert!(matches!(
        g.cell_centres(&[0, 125]),
        Err(Error::CellOutOfRange { index: 1, .. })
    ));
    let random = g.random_cells(100, &mut rng(1));
    assert!(random.iter().all(|&c| c < 125));
}

#[test]
fn random_empty_cells_are_empty_cover_the_empty_cells_and_run_out_on_a_full_grid() {
    let r = 4;
    // 8 of the 64 cells occupied: every draw must miss them
    let occupied: Vec<usize> = (0..8).map(|i| 8 * i + (i % 3)).collect();
    let grid = grid_with(cube(), r, &occupied);
    let cells = grid.random_empty_cells(4000, &mut rng(7));
    assert_eq!(cells.len(), 4000);
    let mut hits = vec![0usize; r * r * r];
    for &c in &cells {
        assert!(!grid.is_cell_occupied(c).unwrap(), "cell {c} is occupied");
        hits[c as usize] += 1;
    }
    // uniform over the 56 empty cells: about 71 each; every one drawn, none far off
    for (c, &h) in hits.iter().enumerate() {
        if occupied.contains(&c) {
            assert_eq!(h, 0);
        } else {
            assert!((35..=110).contains(&h), "cell {c} drawn {h} times");
        }
    }
    // seeded
    assert_eq!(cells, grid.random_empty_cells(4000, &mut rng(7)));
    // every cell occupied: none, after a bounded number of draws
    let full = OccupancyGrid::new(cube(), r, 0.01).unwrap();
    assert!(full.random_empty_cells(100, &mut rng(7)).is_empty());
    // one empty cell of 64: far fewer than asked, all of it that one cell
    let all_but_one: Vec<usize> = (1..64).collect();
    let nearly = grid_with(cube(), r, &all_but_one);
    let few = nearly.random_empty_cells(100, &mut rng(7));
    assert!(!few.is_empty() && few.len() < 100, "{}", few.len());
    assert!(few.iter().all(|&c| c == 0));
}

// ---------------------------------------------------------------- properties

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Empty-cell skipping never changes the result: `march` equals testing every candidate.
    #[test]
    fn skipping_empty_cells_equals_testing_every_candidate(
        r in 1usize..10,
        p in 0.0f64..0.6,
        seed in any::<u64>(),
        step in 0.005f32..0.3,
        jitter in any::<bool>(),
        cap in 1usize..200,
    ) {
        let grid = random_grid(r, p, seed);
        let (o, d) = rays(20, seed ^ 1);
        let cfg = MarchConfig { near: 0.0, far: 10.0, step, max_samples_per_ray: cap, jitter };
        let (fast, slow) = march_and_reference(&o, &d, &grid, &cfg, seed);
        prop_assert_eq!(fast, slow);
    }

    /// Skipping whole empty blocks of 8^3 cells never changes the result either: grids of
    /// 8 to 40 cells a side (partial blocks at the far faces too) with a few occupied blobs,
    /// dilated or not, so most blocks are empty and some are partly occupied.
    #[test]
    fn skipping_empty_blocks_equals_testing_every_candidate(
        r in 8usize..41,
        blobs in 1usize..4,
        radius in 0usize..3,
        seed in any::<u64>(),
        step in 0.002f32..0.1,
        jitter in any::<bool>(),
    ) {
        let mut g = rng(seed);
        let mut d = vec![0.0f32; r * r * r];
        let (mut o, mut dirs) = rays(40, seed ^ 7);
        for _ in 0..blobs {
            let c = [g.gen_range(0..r), g.gen_range(0..r), g.gen_range(0..r)];
            d[flat(r, c)] = 1.0;
            // rays from outside aimed at the blob's centre, so that samples are kept too
            let centre: [f32; 3] = std::array::from_fn(|a| -1.0 + 2.0 * (c[a] as f32 + 0.5) / r as f32);
            for _ in 0..5 {
                let from: [f32; 3] = std::array::from_fn(|_| g.gen_range(-3.0f32..3.0));
                o.extend_from_slice(&from);
                dirs.extend((0..3).map(|a| centre[a] - from[a]));
            }
        }
        let mut grid = OccupancyGrid::from_densities(cube(), r, d, 0.1).unwrap();
        grid.dilate(radius);
        let d = dirs;
        let cfg = MarchConfig { near: 0.0, far: 10.0, step, max_samples_per_ray: 4096, jitter };
        let (fast, slow) = march_and_reference(&o, &d, &grid, &cfg, seed);
        prop_assert_eq!(fast, slow);
    }

    /// Every marched sample's point lies in an occupied cell and inside [near, far] and the box.
    #[test]
    fn marched_samples_lie_in_occupied_cells(
        r in 1usize..10,
        p in 0.0f64..0.6,
        seed in any::<u64>(),
        near in 0.0f32..3.0,
        len in 0.1f32..5.0,
        jitter in any::<bool>(),
    ) {
        let grid = random_grid(r, p, seed);
        let (o, d) = rays(20, seed ^ 2);
        let cfg = MarchConfig { jitter, ..MarchConfig::new(near, near + len, 0.02) };
        let s = march(&o, &d, &grid, &cfg, &mut rng(seed)).unwrap();
        prop_assert!(s.validate().is_ok());
        prop_assert_eq!(s.n_rays(), 20);
        for (j, (&t, &ray)) in s.t.iter().zip(&s.ray_indices).enumerate() {
            let ray = ray as usize;
            prop_assert!(t >= near && t < near + len, "t = {} outside [{}, {}]", t, near, near + len);
            let x: [f32; 3] = std::array::from_fn(|a| {
                (o[3 * ray + a] + t * d[3 * ray + a]).clamp(-1.0, 1.0)
            });
            prop_assert!(grid.is_occupied(x), "sample {} at {:?} not occupied", j, x);
        }
    }

    /// The grid never reports unoccupied a cell whose density at the last update exceeds the
    /// threshold (`d >= new > threshold >= min(threshold, mean)`); with decay 1, every cell
    /// ever queried above the threshold stays occupied.
    #[test]
    fn cells_queried_above_threshold_are_occupied(
        seed in any::<u64>(),
        n_updates in 1usize..6,
        decay in 0.0f32..=1.0,
        threshold in 0.0f32..2.0,
    ) {
        let mut g = rng(seed);
        let mut grid = OccupancyGrid::new(cube(), 6, threshold).unwrap();
        let mut keep = OccupancyGrid::new(cube(), 6, threshold).unwrap(); // decay 1
        let mut ever_above = vec![false; grid.n_cells()];
        let mut last = Vec::new();
        for _ in 0..n_updates {
            let cells = grid.random_cells(40, &mut g);
            let dens: Vec<f32> = cells
                .iter()
                .map(|_| if g.gen_bool(0.5) { g.gen_range(0.0..4.0) } else { 0.0 })
                .collect();
            grid.update(&dens, &cells, decay).unwrap();
            keep.update(&dens, &cells, 1.0).unwrap();
            for (&c, &s) in cells.iter().zip(&dens) {
                ever_above[c as usize] |= s > threshold;
            }
            last = cells.into_iter().zip(dens).collect();
        }
        grid.refresh_occupancy(threshold).unwrap();
        keep.refresh_occupancy(threshold).unwrap();
        for &(c, s) in &last {
            if s > threshold {
                prop_assert!(grid.is_cell_occupied(c).unwrap(), "cell {} got {} > {}", c, s, threshold);
            }
        }
        for (c, &above) in ever_above.iter().enumerate() {
            if above {
                prop_assert!(keep.is_cell_occupied(c as u32).unwrap());
            }
        }
    }
}
