//! The parallel marcher against the old serial one (bit for bit) and against testing every
//! candidate, its independence of the thread count; packed points and directions; the grid's
//! dilation, multi-point queries and the guarantee that a thin dense structure is not culled.

mod common;
#[path = "old_march/mod.rs"]
mod old_march;

use camera::Aabb;
use common::{cube, jittered, occupied_candidates, rng};
use old_march::march_serial;
use rand::Rng;
use sampling::{march, points_packed, Error, MarchConfig, Marcher, OccupancyGrid, PackedSamples};

/// Bitwise equality of two packed sample sets (f32 `==` would take -0 for 0).
fn assert_same(a: &PackedSamples, b: &PackedSamples, what: &str) {
    assert_eq!(a.ray_offsets, b.ray_offsets, "{what}: offsets");
    assert_eq!(a.ray_indices, b.ray_indices, "{what}: ray indices");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.t), bits(&b.t), "{what}: t");
    assert_eq!(bits(&a.deltas), bits(&b.deltas), "{what}: deltas");
}

/// `n` rays: origins on a sphere of radius `dist` (a quarter of them inside the box), towards
/// random points of [-1.2, 1.2]^3, random lengths; every fifth direction has one zero
/// component and every seventh origin lies on a cell face of a `faces`-grid.
fn rays(n: usize, dist: f32, faces: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut g = rng(seed);
    let (mut o, mut d) = (Vec::new(), Vec::new());
    for i in 0..n {
        let v: [f32; 3] = std::array::from_fn(|_| g.gen_range(-1.0..1.0));
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
        let radius = if i % 4 == 0 { 0.5 } else { dist };
        let mut origin: [f32; 3] = std::array::from_fn(|a| radius * v[a] / len);
        if i % 7 == 0 {
            let a = i % 3;
            origin[a] = -1.0 + 2.0 * g.gen_range(0..=faces) as f32 / faces as f32;
        }
        let target: [f32; 3] = std::array::from_fn(|_| g.gen_range(-1.2..1.2));
        let mut dir: [f32; 3] = std::array::from_fn(|a| target[a] - origin[a]);
        if i % 5 == 0 {
            dir[i % 3] = 0.0;
        }
        if dir == [0.0; 3] {
            dir = [0.0, 0.0, 1.0];
        }
        let scale = g.gen_range(0.5..2.0);
        o.extend_from_slice(&origin);
        d.extend(dir.iter().map(|x| x * scale));
    }
    (o, d)
}

/// Each cell dense (density 1) with probability `p`.
fn random_grid(r: usize, p: f64, seed: u64) -> OccupancyGrid {
    common::random_grid(r, p, seed, |_| 1.0)
}

/// Testing every candidate `t_k` with the grid's own cell rule (no skipping at all).
fn march_every_candidate(
    rays_o: &[f32],
    rays_d: &[f32],
    grid: &OccupancyGrid,
    cfg: &MarchConfig,
    us: &[f32],
) -> PackedSamples {
    let (min, max) = (grid.aabb().min(), grid.aabb().max());
    let r = grid.resolution();
    let inv: [f32; 3] = std::array::from_fn(|a| r as f32 / (max[a] - min[a]));
    let mut out = PackedSamples::empty(0);
    for (ray, (o, d)) in rays_o
        .chunks_exact(3)
        .zip(rays_d.chunks_exact(3))
        .enumerate()
    {
        let (o, d) = ([o[0], o[1], o[2]], [d[0], d[1], d[2]]);
        if let Ok(Some(hit)) = grid.aabb().intersect(o, d) {
            let kept = occupied_candidates(hit.t_near, hit.t_far, us[ray], cfg, |t| {
                let ijk: [usize; 3] = std::array::from_fn(|a| {
                    let f = (o[a] + t * d[a] - min[a]) * inv[a];
                    if f > 0.0 {
                        (f as usize).min(r - 1)
                    } else {
                        0
                    }
                });
                let cell = ((ijk[0] * r + ijk[1]) * r + ijk[2]) as u32;
                grid.is_cell_occupied(cell).unwrap()
            });
            out.deltas.extend(std::iter::repeat_n(cfg.step, kept.len()));
            out.ray_indices
                .extend(std::iter::repeat_n(ray as u32, kept.len()));
            out.t.extend(kept);
        }
        out.ray_offsets.push(out.t.len() as u32);
    }
    out
}

fn jitter_draws(n: usize, seed: u64, jitter: bool) -> Vec<f32> {
    let mut g = rng(seed);
    (0..n)
        .map(|_| if jitter { g.gen::<f32>() } else { 0.5 })
        .collect()
}

// ---------------------------------------------------------------- march

/// Random case `case` of the march tests: a grid of 1 to 33 cells a side and 5 to 95 %
/// occupied (from `seed + case`), `n` rays (from `seed + 100 + case`), jitter on odd or even
/// cases (`jitter_on`), a cap from `caps`, a near bound on every fifth case, random far and step.
struct Case {
    /// The case in words, for assertion messages.
    what: String,
    grid: OccupancyGrid,
    o: Vec<f32>,
    d: Vec<f32>,
    cfg: MarchConfig,
}

fn random_case(
    case: u64,
    g: &mut impl Rng,
    seed: u64,
    n: usize,
    jitter_on: u64,
    caps: [usize; 3],
) -> Case {
    let r = [1, 2, 3, 7, 16, 33][case as usize % 6];
    let p = [0.05, 0.3, 0.7, 0.95][case as usize % 4];
    let grid = random_grid(r, p, seed + case);
    let (o, d) = rays(n, 3.0, r, seed + 100 + case);
    let cfg = MarchConfig {
        jitter: case % 2 == jitter_on,
        max_samples_per_ray: caps[case as usize % 3],
        near: if case.is_multiple_of(5) { 2.5 } else { 0.0 },
        ..MarchConfig::new(0.0, g.gen_range(3.0..8.0), g.gen_range(0.003..0.3))
    };
    let what = format!("case {case}: {r}^3, p {p}, {cfg:?}");
    Case {
        what,
        grid,
        o,
        d,
        cfg,
    }
}

#[test]
fn parallel_march_equals_the_old_serial_march_bit_for_bit() {
    let mut g = rng(1);
    for case in 0..24u64 {
        let c = random_case(case, &mut g, 0, 700, 1, [1, 5, 1024]);
        let new = march(&c.o, &c.d, &c.grid, &c.cfg, &mut rng(case)).unwrap();
        let old = march_serial(&c.o, &c.d, &c.grid, &c.cfg, &mut rng(case));
        assert_same(&new, &old, &c.what);
        new.validate().unwrap();
    }
}

#[test]
fn marching_in_pieces_gives_each_ray_the_samples_of_one_march() {
    let mut g = rng(7);
    for case in 0..24u64 {
        let c = random_case(case, &mut g, 50, 600, 0, [1, 7, 1024]);
        let (o, d, grid, cfg, what) = (&c.o, &c.d, &c.grid, &c.cfg, &c.what);
        let whole = march(o, d, grid, cfg, &mut rng(case)).unwrap();
        let mut m = Marcher::new(o, d, grid, cfg, &mut rng(case)).unwrap();
        let n = m.n_rays();
        let mut pieces: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut calls = 0;
        loop {
            // a random subset of the rays not done, in a shuffled order, a random limit
            let mut alive: Vec<u32> = (0..n as u32).filter(|&r| !m.is_done(r as usize)).collect();
            if alive.is_empty() {
                break;
            }
            alive.retain(|_| g.gen_bool(0.7));
            for i in (1..alive.len()).rev() {
                alive.swap(i, g.gen_range(0..=i));
            }
            let limit = [0, 1, 3, 16, 1000][g.gen_range(0..5)];
            let s = m.next(&alive, limit).unwrap();
            s.validate().unwrap();
            assert_eq!(s.n_rays(), alive.len(), "{what}");
            for (j, &r) in alive.iter().enumerate() {
                let span = s.ray_offsets[j] as usize..s.ray_offsets[j + 1] as usize;
                assert!(span.len() <= limit, "{what}");
                assert!(s.deltas[span.clone()].iter().all(|&x| x == cfg.step));
                pieces[r as usize].extend(s.t[span].iter().map(|x| x.to_bits()));
            }
            calls += 1;
            assert!(calls < 100_000, "{what}: the march does not end");
        }
        for (r, got) in pieces.iter().enumerate() {
            let span = whole.ray_offsets[r] as usize..whole.ray_offsets[r + 1] as usize;
            let want: Vec<u32> = whole.t[span].iter().map(|x| x.to_bits()).collect();
            assert_eq!(got, &want, "{what}: ray {r}");
        }
    }
}

#[test]
fn marcher_refuses_unknown_and_repeated_rays() {
    let grid = random_grid(4, 0.5, 1);
    let (o, d) = rays(5, 3.0, 4, 1);
    let cfg = MarchConfig::new(0.0, 6.0, 0.1);
    let mut m = Marcher::new(&o, &d, &grid, &cfg, &mut rng(0)).unwrap();
    let e = m.next(&[0, 5], 4).unwrap_err();
    assert!(
        matches!(e, Error::RayOutOfRange { ray: 5, n_rays: 5 }),
        "{e}"
    );
    let e = m.next(&[3, 1, 3], 4).unwrap_err();
    assert_eq!(
        e.to_string(),
        "ray 3 is named twice, at indices 0 and 2 of the rays"
    );
    // nothing was marched by the refused calls
    let all = m.next(&[0, 1, 2, 3, 4], 10_000).unwrap();
    let whole = march(&o, &d, &grid, &cfg, &mut rng(0)).unwrap();
    assert_same(&all, &whole, "after refusals");
    // bad rays are refused as march refuses them
    let zero = [0.0f32; 3];
    assert!(Marcher::new(&o[..3], &zero, &grid, &cfg, &mut rng(0)).is_err());
}

#[test]
fn parallel_march_equals_the_old_serial_march_at_the_benchmark_scale() {
    // a ball holding 10% of a 128^3 grid, instant-ngp's step
    let r = 128;
    let probe = OccupancyGrid::new(cube(), r, 0.01).unwrap();
    let radius2 = (0.1f32 * 6.0 / std::f32::consts::PI).powf(2.0 / 3.0);
    let density = probe
        .cell_centres(&probe.all_cells())
        .unwrap()
        .chunks_exact(3)
        .map(|c| f32::from(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] < radius2))
        .collect();
    let grid = OccupancyGrid::from_densities(cube(), r, density, 0.01).unwrap();
    let (o, d) = rays(3000, 4.0, r, 5);
    for jitter in [false, true] {
        let cfg = MarchConfig {
            jitter,
            ..MarchConfig::new(0.0, 10.0, 3f32.sqrt() * 2.0 / 1024.0)
        };
        let new = march(&o, &d, &grid, &cfg, &mut rng(9)).unwrap();
        let old = march_serial(&o, &d, &grid, &cfg, &mut rng(9));
        assert!(new.total() > 50 * 3000 / 4, "{} samples", new.total());
        assert_same(&new, &old, "ball 128^3");
    }
}

#[test]
fn march_equals_testing_every_candidate_even_from_far_origins() {
    // far origins make the rounding of o + t d large against the step: the margins must hold
    for (case, dist) in [3.0f32, 40.0, 900.0].into_iter().enumerate() {
        let grid = random_grid(13, 0.4, case as u64);
        let (o, d) = rays(400, dist, 13, 7 + case as u64);
        let cfg = jittered(0.0, 2.0 * dist + 4.0, 0.01);
        let n = o.len() / 3;
        let new = march(&o, &d, &grid, &cfg, &mut rng(3)).unwrap();
        let every = march_every_candidate(&o, &d, &grid, &cfg, &jitter_draws(n, 3, true));
        assert_same(&new, &every, &format!("origins at distance {dist}"));
    }
}

#[test]
fn march_equals_testing_every_candidate_when_candidates_fall_on_cell_faces() {
    // 8^3 cells of 1 over [0, 8]^3; rays along x (and along (1, 1, 0), (1, 1, 1)) from
    // integer origins, step 2 / (2 j + 1) with u = 0.5: candidate k = j lies at
    // t_lo + (j + 0.5) * 2 / (2 j + 1) = t_lo + 1, on a face, and so does every (2 j + 1)-th
    // one after it. Which side rounding puts them on decides the cell; skipping must agree.
    let aabb = Aabb::new([0.0; 3], [8.0; 3]).unwrap();
    let mut g = rng(21);
    let mut o = Vec::new();
    let mut d = Vec::new();
    for _ in 0..300 {
        let dir = [
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 1.0, 1.0],
            [-1.0, 0.0, 0.0],
        ][g.gen_range(0..4)];
        let mut origin: [f32; 3] = std::array::from_fn(|_| g.gen_range(0..8) as f32 + 0.5);
        origin[0] = if dir[0] > 0.0 { -1.0 } else { 9.0 };
        if dir[1] != 0.0 {
            origin[1] = g.gen_range(-2..3) as f32;
        }
        if dir[2] != 0.0 {
            origin[2] = g.gen_range(-2..3) as f32;
        }
        o.extend_from_slice(&origin);
        d.extend_from_slice(&dir);
    }
    let n = o.len() / 3;
    for (case, p) in [0.5, 0.2, 0.8].into_iter().enumerate() {
        let mut gg = rng(case as u64);
        let dens = (0..512).map(|_| f32::from(gg.gen_bool(p))).collect();
        let grid = OccupancyGrid::from_densities(aabb, 8, dens, 0.1).unwrap();
        for j in 0..6 {
            let cfg = MarchConfig::new(0.0, 30.0, 2.0 / (2 * j + 1) as f32);
            let new = march(&o, &d, &grid, &cfg, &mut rng(0)).unwrap();
            let every = march_every_candidate(&o, &d, &grid, &cfg, &vec![0.5; n]);
            assert_same(&new, &every, &format!("p {p}, step 2 / {}", 2 * j + 1));
            let old = march_serial(&o, &d, &grid, &cfg, &mut rng(0));
            assert_same(&new, &old, "old");
        }
    }
}

#[test]
fn march_equals_testing_every_candidate_when_candidates_fall_within_rounding_of_faces() {
    // the same with values that f32 does not hold exactly: 10^3 cells of 0.2 over [-1, 1]^3,
    // rays along +-0.7 x (some also along y) from random origins outside, step
    // 2 * (0.2 / 0.7) / (2 j + 1): in exact arithmetic every (2 j + 1)-th candidate is on a
    // face, in f32 a few ulps to either side
    let mut g = rng(22);
    let mut o = Vec::new();
    let mut d = Vec::new();
    for i in 0..400 {
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let dy = if i % 3 == 0 { 0.7 } else { 0.0 };
        let origin = [
            -sign * g.gen_range(1.05f32..1.6),
            if dy != 0.0 {
                -0.9
            } else {
                g.gen_range(-0.99f32..0.99)
            },
            g.gen_range(-0.99f32..0.99),
        ];
        o.extend_from_slice(&origin);
        d.extend_from_slice(&[sign * 0.7, dy, 0.0]);
    }
    let n = o.len() / 3;
    for (case, p) in [0.5, 0.2, 0.8].into_iter().enumerate() {
        let grid = random_grid(10, p, 60 + case as u64);
        for j in 0..6 {
            let step = 2.0 * (0.2 / 0.7) / (2 * j + 1) as f32;
            let cfg = MarchConfig::new(0.0, 30.0, step);
            let new = march(&o, &d, &grid, &cfg, &mut rng(0)).unwrap();
            let every = march_every_candidate(&o, &d, &grid, &cfg, &vec![0.5; n]);
            assert_same(&new, &every, &format!("p {p}, j {j}"));
            let old = march_serial(&o, &d, &grid, &cfg, &mut rng(0));
            assert_same(&new, &old, "old");
        }
    }
}

#[test]
fn march_does_not_depend_on_the_thread_count() {
    let grid = random_grid(20, 0.2, 4);
    let (o, d) = rays(2000, 3.0, 20, 8);
    let cfg = jittered(0.0, 6.0, 0.01);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| march(&o, &d, &grid, &cfg, &mut rng(77)).unwrap())
    };
    let one = run(1);
    assert!(one.total() > 1000);
    for threads in [2, 3, 8] {
        assert_same(&run(threads), &one, &format!("{threads} threads"));
    }
}

#[test]
fn march_draws_one_offset_per_ray_from_the_rng() {
    let grid = random_grid(4, 0.5, 0);
    let (o, d) = rays(37, 3.0, 4, 1);
    let cfg = jittered(0.0, 6.0, 0.1);
    let mut a = rng(5);
    march(&o, &d, &grid, &cfg, &mut a).unwrap();
    let mut b = rng(5);
    for _ in 0..37 {
        b.gen::<f32>();
    }
    assert_eq!(a.gen::<u64>(), b.gen::<u64>());
}

// ---------------------------------------------------------------- packed points

#[test]
fn packed_points_and_directions_equal_the_serial_gathers() {
    let grid = random_grid(9, 0.3, 2);
    let (o, d) = rays(5000, 3.0, 9, 3);
    let s = march(
        &o,
        &d,
        &grid,
        &MarchConfig::new(0.0, 6.0, 0.02),
        &mut rng(0),
    )
    .unwrap();
    assert!(s.total() > 10_000, "{}", s.total());
    let x = s.points(&o, &d).unwrap();
    let expected = points_packed(&o, &d, &s.ray_indices, &s.t).unwrap();
    assert_eq!(
        x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        expected.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    let dirs = s.directions(&d).unwrap();
    for (j, &r) in s.ray_indices.iter().enumerate() {
        let r = r as usize;
        assert_eq!(&dirs[3 * j..3 * j + 3], &d[3 * r..3 * r + 3]);
    }
}

#[test]
fn packed_points_reject_rays_that_do_not_match() {
    // ray 0: t = 1, ray 1: t = 2; o = 0, d = x: points (1, 0, 0), (2, 0, 0)
    let s = PackedSamples::new(vec![0, 1, 2], vec![1.0, 2.0], vec![0.1; 2]).unwrap();
    let (o, d) = ([0.0; 6], [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    assert_eq!(
        s.points(&o, &d).unwrap(),
        vec![1.0, 0.0, 0.0, 2.0, 0.0, 0.0]
    );
    assert!(matches!(
        s.points(&o[..3], &d[..3]),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        s.points(&o, &d[..3]),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        s.directions(&d[..5]),
        Err(Error::NotMultiple { .. })
    ));
    let mut bad = s.clone();
    bad.ray_indices[1] = 2;
    assert!(matches!(
        bad.points(&o, &d),
        Err(Error::LengthMismatch {
            expected: 3,
            got: 2,
            ..
        })
    ));
    assert!(matches!(
        bad.directions(&d),
        Err(Error::LengthMismatch { .. })
    ));
}

// ---------------------------------------------------------------- dilation

/// Chebyshev dilation by brute force over cell coordinates.
fn dilate_brute_force(grid: &OccupancyGrid, radius: usize) -> Vec<u32> {
    let r = grid.resolution() as i64;
    let occ: Vec<bool> = (0..grid.n_cells() as u32)
        .map(|c| grid.is_cell_occupied(c).unwrap())
        .collect();
    let rad = radius as i64;
    (0..grid.n_cells() as u32)
        .filter(|&c| {
            let [i, j, k] = grid.cell_coords(c).unwrap().map(|v| v as i64);
            (i - rad..=i + rad).any(|x| {
                (j - rad..=j + rad).any(|y| {
                    (k - rad..=k + rad).any(|z| {
                        (0..r).contains(&x)
                            && (0..r).contains(&y)
                            && (0..r).contains(&z)
                            && occ[((x * r + y) * r + z) as usize]
                    })
                })
            })
        })
        .collect()
}

#[test]
fn dilation_equals_the_chebyshev_neighbourhood_by_brute_force() {
    for (case, (r, p, radius)) in [
        (5, 0.05, 1),
        (7, 0.02, 2),
        (13, 0.01, 1),
        (9, 0.003, 9),
        (4, 0.1, 0),
    ]
    .into_iter()
    .enumerate()
    {
        let mut grid = random_grid(r, p, 40 + case as u64);
        let expected = dilate_brute_force(&grid, radius);
        grid.dilate(radius);
        assert_eq!(grid.occupied_cells(), expected, "{r}^3, radius {radius}");
        assert_eq!(grid.n_occupied(), expected.len());
    }
}

#[test]
fn dilation_of_one_cell_by_hand_and_refresh_undoes_it() {
    // 8^3, cell (3, 4, 5) dense: radius 1 -> 3^3 = 27 cells, radius 2 -> 5^3 = 125
    let mut d = vec![0.0; 512];
    d[(3 * 8 + 4) * 8 + 5] = 1.0;
    let mut grid = OccupancyGrid::from_densities(cube(), 8, d, 0.01).unwrap();
    grid.dilate(1);
    assert_eq!(grid.n_occupied(), 27);
    let mut g2 = grid.clone();
    g2.refresh_occupancy(0.01).unwrap();
    g2.dilate(2);
    assert_eq!(g2.n_occupied(), 125);
    grid.refresh_occupancy(0.01).unwrap();
    assert_eq!(grid.n_occupied(), 1);
}

// ---------------------------------------------------------------- multi-point queries

#[test]
fn k_points_per_cell_lie_in_their_cells_and_k_1_is_jittered_positions() {
    let grid = OccupancyGrid::new(cube(), 6, 0.01).unwrap();
    let cells = [0, 17, 215, 100];
    let one = grid.jittered_positions(&cells, &mut rng(3)).unwrap();
    assert_eq!(
        grid.jittered_positions_k(&cells, 1, &mut rng(3)).unwrap(),
        one
    );
    let x = grid.jittered_positions_k(&cells, 5, &mut rng(3)).unwrap();
    assert_eq!(x.len(), 4 * 5 * 3);
    for (row, p) in x.chunks_exact(3).enumerate() {
        assert_eq!(grid.cell_at([p[0], p[1], p[2]]), Some(cells[row / 5]));
    }
    let n = 3;
    let s = grid.stratified_positions(&cells, n, &mut rng(4)).unwrap();
    assert_eq!(s.len(), 4 * 27 * 3);
    let size = grid.cell_size();
    for (row, p) in s.chunks_exact(3).enumerate() {
        let (j, sub) = (row / 27, row % 27);
        let ijk = grid.cell_coords(cells[j]).unwrap();
        let abc = [sub / 9, (sub / 3) % 3, sub % 3];
        for a in 0..3 {
            // fraction of the cell in [abc / 3, (abc + 1) / 3]
            let f = (p[a] + 1.0) / size[a] - ijk[a] as f32;
            assert!(f >= abc[a] as f32 / 3.0 - 1e-4 && f <= (abc[a] + 1) as f32 / 3.0 + 1e-4);
        }
    }
    assert!(matches!(
        grid.jittered_positions_k(&cells, 0, &mut rng(0)),
        Err(Error::Zero { .. })
    ));
    assert!(matches!(
        grid.stratified_positions(&[216], 2, &mut rng(0)),
        Err(Error::CellOutOfRange { cell: 216, .. })
    ));
}

#[test]
fn update_k_keeps_the_largest_of_each_cells_densities() {
    let mut grid = OccupancyGrid::new(cube(), 2, 0.01).unwrap();
    grid.update(&[8.0], &[1], 1.0).unwrap();
    // decay 0.5: cell 1 -> 4, then max with (1, 3, 2) = 4; cell 6 -> max(0, 5, 0.5, 0) = 5
    grid.update_k(&[1.0, 3.0, 2.0, 5.0, 0.5, 0.0], &[1, 6], 3, 0.5)
        .unwrap();
    assert_eq!(grid.density()[1], 4.0);
    assert_eq!(grid.density()[6], 5.0);
    let before = grid.clone();
    assert!(matches!(
        grid.update_k(&[1.0, 2.0], &[1, 6], 3, 0.5),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        grid.update_k(&[1.0, f32::NAN], &[1], 2, 0.5),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        grid.update_k(&[], &[], 0, 0.5),
        Err(Error::Zero { .. })
    ));
    assert_eq!(grid, before);
}

// ---------------------------------------------------------------- thin structures are kept

/// Grid from a density that is `10` where `dense(p)` and `0` elsewhere, queried at `n^3`
/// stratified points per cell (`n = 0`: one jittered point), refreshed at 0.01 and dilated.
fn grid_of(r: usize, n: usize, radius: usize, dense: impl Fn([f32; 3]) -> bool) -> OccupancyGrid {
    let mut grid = OccupancyGrid::new(cube(), r, 0.01).unwrap();
    let cells = grid.all_cells();
    let (x, k) = if n == 0 {
        (grid.jittered_positions(&cells, &mut rng(1)).unwrap(), 1)
    } else {
        (
            grid.stratified_positions(&cells, n, &mut rng(1)).unwrap(),
            n * n * n,
        )
    };
    let dens: Vec<f32> = x
        .chunks_exact(3)
        .map(|p| if dense([p[0], p[1], p[2]]) { 10.0 } else { 0.0 })
        .collect();
    grid.update_k(&dens, &cells, k, 0.95).unwrap();
    grid.refresh_occupancy(0.01).unwrap();
    grid.dilate(radius);
    grid
}

/// The cells whose box meets `{p : |normal . p - offset| < half}` by more than `1e-4`.
fn cells_meeting_slab(grid: &OccupancyGrid, normal: [f32; 3], offset: f32, half: f32) -> Vec<u32> {
    let size = grid.cell_size();
    (0..grid.n_cells() as u32)
        .filter(|&c| {
            let ijk = grid.cell_coords(c).unwrap();
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for corner in 0..8 {
                let v: f32 = (0..3)
                    .map(|a| {
                        let i = ijk[a] + ((corner >> a) & 1);
                        normal[a] * (-1.0 + i as f32 * size[a])
                    })
                    .sum();
                lo = lo.min(v);
                hi = hi.max(v);
            }
            hi > offset - half + 1e-4 && lo < offset + half - 1e-4
        })
        .collect()
}

#[test]
fn a_slab_thinner_than_a_cell_keeps_every_cell_it_meets_after_stratified_queries_and_dilation() {
    // 8^3 cells of 0.25; an x-slab half a cell thick (0.125) at several offsets, including one
    // straddling a face (x = 0) and one a sixteenth of a cell off it. n = 8: sub-cells of
    // 0.03125, and balls of radius sqrt(3) * 0.03125 = 0.054 <= 0.0625 = half the slab fill it
    let (r, n) = (8, 8);
    for x0 in [0.0f32, 0.015625, 0.3, -0.61] {
        let half = 0.0625;
        let dense = |p: [f32; 3]| (p[0] - x0).abs() < half;
        let grid = grid_of(r, n, 1, dense);
        let meeting = cells_meeting_slab(&grid, [1.0, 0.0, 0.0], x0, half);
        assert!(meeting.len() >= 64, "{}", meeting.len());
        for c in &meeting {
            assert!(
                grid.is_cell_occupied(*c).unwrap(),
                "slab at {x0}: cell {c} culled"
            );
        }
        // and not everything is occupied: at most the slab's cells and their neighbours
        assert!(grid.n_occupied() <= 4 * 64, "{}", grid.n_occupied());
    }
    // one jittered point per cell, undilated, misses most of that slab (probability 1/2 per
    // cell): the test above can fail
    let grid = grid_of(r, 0, 0, |p| (p[0] - 0.3).abs() < 0.0625);
    let meeting = cells_meeting_slab(&grid, [1.0, 0.0, 0.0], 0.3, 0.0625);
    let culled = meeting
        .iter()
        .filter(|&&c| !grid.is_cell_occupied(c).unwrap())
        .count();
    assert!(culled > 10, "{culled} of {} culled", meeting.len());
}

#[test]
fn a_tilted_slab_keeps_every_cell_it_meets() {
    // 12^3 cells of 1/6; a slab of thickness 0.9 cell (0.15) along normal (1, 2, 3) / |.|.
    // n = 4: balls of radius sqrt(3) / 24 = 0.0722 <= 0.075 = half the thickness fill it, and
    // a ball centre is within 0.075 < 1/6 of any point of the slab: a neighbouring cell
    let len = 14f32.sqrt();
    let normal = [1.0 / len, 2.0 / len, 3.0 / len];
    let half = 0.075;
    for offset in [0.0f32, 0.21, -0.43] {
        let dense = |p: [f32; 3]| {
            (normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2] - offset).abs() < half
        };
        let grid = grid_of(12, 4, 1, dense);
        let meeting = cells_meeting_slab(&grid, normal, offset, half);
        assert!(meeting.len() > 100, "{}", meeting.len());
        for c in &meeting {
            assert!(
                grid.is_cell_occupied(*c).unwrap(),
                "offset {offset}: cell {c} culled"
            );
        }
        assert!(
            grid.occupied_fraction() < 0.6,
            "{}",
            grid.occupied_fraction()
        );
    }
}
