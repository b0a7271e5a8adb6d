//! A frozen copy of `sampling::march` as it was before it was made parallel (single-threaded,
//! one cell lookup per candidate, a jump past each empty cell), written against the public
//! API: the reference the parallel marcher must equal bit for bit. Shared by
//! `tests/march_parallel.rs` and `benches/benches/sampling_fast.rs` (by `#[path]`).

use rand::Rng;
use sampling::{MarchConfig, OccupancyGrid, PackedSamples};

/// The old serial `march` on valid input (finite rays, non-zero directions, a valid config).
pub fn march_serial(
    rays_o: &[f32],
    rays_d: &[f32],
    grid: &OccupancyGrid,
    config: &MarchConfig,
    rng: &mut impl Rng,
) -> PackedSamples {
    let r = grid.resolution();
    let mut occupied = vec![false; grid.n_cells()];
    for c in grid.occupied_cells() {
        occupied[c as usize] = true;
    }
    let (min, max) = (grid.aabb().min(), grid.aabb().max());
    let inv_size: [f32; 3] = std::array::from_fn(|a| r as f32 / (max[a] - min[a]));
    let coords_clamped = |p: [f32; 3]| -> [usize; 3] {
        std::array::from_fn(|a| {
            let f = (p[a] - min[a]) * inv_size[a];
            if f > 0.0 {
                (f as usize).min(r - 1)
            } else {
                0
            }
        })
    };
    let size = grid.cell_size();
    let mut out = PackedSamples::empty(0);
    for (ray, (o, d)) in rays_o
        .chunks_exact(3)
        .zip(rays_d.chunks_exact(3))
        .enumerate()
    {
        let u = if config.jitter { rng.gen::<f32>() } else { 0.5 };
        let (o, d) = ([o[0], o[1], o[2]], [d[0], d[1], d[2]]);
        'ray: {
            let Ok(Some(hit)) = grid.aabb().intersect(o, d) else {
                break 'ray;
            };
            let t_lo = hit.t_near.max(config.near);
            let t_hi = hit.t_far.min(config.far);
            if t_lo >= t_hi || t_lo.is_nan() {
                break 'ray;
            }
            let step = config.step;
            let inv_d: [f32; 3] = std::array::from_fn(|a| 1.0 / d[a]);
            let mut kept = 0usize;
            let mut k = 0u64;
            loop {
                let t = t_lo + (k as f32 + u) * step;
                if t >= t_hi || kept == config.max_samples_per_ray {
                    break;
                }
                let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
                let ijk = coords_clamped(p);
                let cell = (ijk[0] * r + ijk[1]) * r + ijk[2];
                if occupied[cell] {
                    out.t.push(t);
                    out.deltas.push(step);
                    out.ray_indices.push(ray as u32);
                    kept += 1;
                    k += 1;
                } else {
                    let mut t_exit = f32::INFINITY;
                    for a in 0..3 {
                        if d[a] != 0.0 {
                            let face = if d[a] > 0.0 { ijk[a] + 1 } else { ijk[a] };
                            let tf = (min[a] + face as f32 * size[a] - o[a]) * inv_d[a];
                            t_exit = t_exit.min(tf);
                        }
                    }
                    let k_exit = ((t_exit - t_lo) / step - u - 0.01).ceil();
                    k = if k_exit.is_finite() && k_exit > (k + 1) as f32 {
                        k_exit as u64
                    } else {
                        k + 1
                    };
                }
            }
        }
        out.ray_offsets.push(out.t.len() as u32);
    }
    out
}
