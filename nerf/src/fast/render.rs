//! Rendering with the fast field: march through the occupancy grid (step midpoints), densities
//! of each ray's samples as far as its early termination, then colours only for the samples
//! whose compositing weight reaches `colour_min_weight`.

use camera::Rays;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use sampling::{march, OccupancyGrid, PackedSamples};
use volume::{composite_packed_into, packed_weights, PackedInput};

use crate::error::Result;
use crate::fast::config::FastConfig;
use crate::fast::field::{FastField, GEO};
use crate::fast::stages::StageTimes;
use crate::fast::train::march_config;
use crate::render::RenderedRays;

/// The first wave of [`densities_in_waves`] evaluates this many samples a ray; each next
/// wave twice as many.
const FIRST_WAVE: usize = 8;

/// The leading samples of each ray whose densities were evaluated (in ray order), and where
/// each one's density and density-network output lie in the arrays of the waves.
struct Prefix {
    samples: PackedSamples,
    /// `slot[i]`: the row of prefix sample `i` in `sigma` and `h`.
    slot: Vec<u32>,
    /// Densities, in the order the waves evaluated them.
    sigma: Vec<f32>,
    /// Density-network outputs (`GEO` a sample), in the same order.
    h: Vec<f32>,
}

/// Samples per parallel task of the renderer's point and gather loops.
const TASK: usize = 4096;

/// Densities along the marched rays `s` in waves, as far as each ray needs them: wave `k`
/// evaluates the next `8 * 2^k` samples of every ray still alive, and a ray stops being alive
/// when its samples run out or its transmittance `exp(-sum sigma delta)` falls below
/// `early_stop / 2` (so the prefix always reaches past the sample where compositing stops,
/// at `early_stop`). Behind a surface nothing is evaluated, where a single pass over all
/// marched samples evaluates everything up to the far side of the box. Each point's density
/// is the same bits as in a single pass (the field's inference is per point), and each ray's
/// transmittance is summed in sample order, so nothing depends on the thread count.
fn densities_in_waves(
    field: &FastField,
    s: &PackedSamples,
    o: &[f32],
    d: &[f32],
    early_stop: f32,
    stages: &mut StageTimes,
) -> Result<Prefix> {
    let mut t0 = std::time::Instant::now();
    let rays = s.n_rays();
    let ends: Vec<usize> = s.ray_offsets[1..].iter().map(|&v| v as usize).collect();
    let mut pos: Vec<usize> = s.ray_offsets[..rays].iter().map(|&v| v as usize).collect();
    let mut log_t = vec![0.0f64; rays];
    let stop = if early_stop > 0.0 {
        (0.5 * early_stop as f64).ln()
    } else {
        f64::NEG_INFINITY
    };
    // slot_of[j]: where marched sample j's density and outputs are, once evaluated.
    let mut slot_of = vec![u32::MAX; s.total()];
    let (mut e_pts, mut e_sigma, mut e_h) = (Vec::new(), Vec::new(), Vec::new());
    let mut alive: Vec<usize> = (0..rays).filter(|&r| pos[r] < ends[r]).collect();
    let mut wave = FIRST_WAVE;
    let mut idx: Vec<usize> = Vec::new();
    while !alive.is_empty() {
        idx.clear();
        for &r in &alive {
            idx.extend(pos[r]..(pos[r] + wave).min(ends[r]));
        }
        let first = e_sigma.len();
        e_pts.clear();
        e_pts.resize(3 * idx.len(), 0.0);
        e_pts
            .par_chunks_mut(3 * TASK)
            .zip(idx.par_chunks(TASK))
            .for_each(|(pts, js)| {
                for (p, &j) in pts.chunks_exact_mut(3).zip(js) {
                    let (r, t) = (3 * s.ray_indices[j] as usize, s.t[j]);
                    p.copy_from_slice(&[
                        o[r] + t * d[r],
                        o[r + 1] + t * d[r + 1],
                        o[r + 2] + t * d[r + 2],
                    ]);
                }
            });
        stages.lap("waves: points and bookkeeping", &mut t0);
        let last = first + idx.len();
        e_sigma.resize(last, 0.0);
        e_h.resize(last * GEO, 0.0);
        field.density_and_features_into(&e_pts, &mut e_sigma[first..], &mut e_h[first * GEO..])?;
        stages.lap("waves: density network + hash grid", &mut t0);
        for (k, &j) in idx.iter().enumerate() {
            slot_of[j] = (first + k) as u32;
            log_t[s.ray_indices[j] as usize] -= e_sigma[first + k] as f64 * s.deltas[j] as f64;
        }
        for &r in &alive {
            pos[r] = (pos[r] + wave).min(ends[r]);
        }
        alive.retain(|&r| pos[r] < ends[r] && log_t[r] > stop);
        wave *= 2;
    }
    let mut offsets = Vec::with_capacity(rays + 1);
    offsets.push(0u32);
    let m = e_sigma.len();
    let (mut t, mut deltas, mut slot) = (
        Vec::with_capacity(m),
        Vec::with_capacity(m),
        Vec::with_capacity(m),
    );
    for r in 0..rays {
        let a = s.ray_offsets[r] as usize;
        t.extend_from_slice(&s.t[a..pos[r]]);
        deltas.extend_from_slice(&s.deltas[a..pos[r]]);
        slot.extend_from_slice(&slot_of[a..pos[r]]);
        offsets.push(t.len() as u32);
    }
    stages.lap("waves: points and bookkeeping", &mut t0);
    Ok(Prefix {
        samples: PackedSamples::new(offsets, t, deltas)?,
        slot,
        sigma: e_sigma,
        h: e_h,
    })
}

/// Rays per rendering block (bounds the memory of one block's samples).
const BLOCK_RAYS: usize = 1 << 14;

/// Renders `rays` (unit directions) with the fast field and its occupancy grid: colour,
/// expected depth and opacity. `progress(done, total)` is called after each block of rays.
pub fn render_rays_fast(
    field: &FastField,
    grid: &OccupancyGrid,
    config: &FastConfig,
    rays: &Rays,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RenderedRays> {
    render_rays_fast_timed(field, grid, config, rays, progress, &mut StageTimes::new())
}

/// [`render_rays_fast`], adding each stage's wall time to `stages` (one call counted).
pub fn render_rays_fast_timed(
    field: &FastField,
    grid: &OccupancyGrid,
    config: &FastConfig,
    rays: &Rays,
    progress: &mut dyn FnMut(usize, usize),
    stages: &mut StageTimes,
) -> Result<RenderedRays> {
    let mut t = std::time::Instant::now();
    let (origins, dirs) = (&rays.origins, &rays.directions);
    let n = rays.len();
    let mut out = RenderedRays {
        rgb: vec![0.0; 3 * n],
        depth: vec![0.0; n],
        opacity: vec![0.0; n],
    };
    let mc = march_config(config, false);
    // No jitter: the generator is never drawn from.
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut r0 = 0;
    while r0 < n {
        let r1 = (r0 + BLOCK_RAYS).min(n);
        let (o, d) = (&origins[3 * r0..3 * r1], &dirs[3 * r0..3 * r1]);
        let marched = march(o, d, grid, &mc, &mut rng)?;
        stages.lap("march", &mut t);
        let prefix = densities_in_waves(field, &marched, o, d, config.early_stop, stages)?;
        t = std::time::Instant::now();
        let prefix_sigma: Vec<f32> = prefix
            .slot
            .iter()
            .map(|&k| prefix.sigma[k as usize])
            .collect();
        let zeros = vec![0.0f32; 3 * prefix.samples.total()];
        let ps = &prefix.samples;
        let weights = packed_weights(
            &PackedInput::new(&ps.ray_offsets, &prefix_sigma, &zeros, &ps.deltas)
                .with_early_stop(config.early_stop),
        )?;
        // The samples whose colour can be seen: weight above the threshold (and above 0,
        // which leaves out every sample after early termination).
        let seen: Vec<u32> = (0..weights.len() as u32)
            .filter(|&i| {
                let w = weights[i as usize];
                w > 0.0 && w >= config.colour_min_weight
            })
            .collect();
        let mut h = vec![0.0f32; seen.len() * GEO];
        h.par_chunks_mut(GEO * TASK)
            .zip(seen.par_chunks(TASK))
            .for_each(|(out, src)| {
                for (row, &i) in out.chunks_exact_mut(GEO).zip(src) {
                    let k = prefix.slot[i as usize] as usize;
                    row.copy_from_slice(&prefix.h[k * GEO..(k + 1) * GEO]);
                }
            });
        let ray_of: Vec<u32> = seen.iter().map(|&i| ps.ray_indices[i as usize]).collect();
        stages.lap("weights + seen samples", &mut t);
        let ray_sh = field.direction_encoding(d)?;
        let seen_rgb = field.colour(&h, &ray_sh, &ray_of)?;
        let mut rgbs = zeros;
        for (k, &i) in seen.iter().enumerate() {
            let i = i as usize;
            rgbs[3 * i..3 * i + 3].copy_from_slice(&seen_rgb[3 * k..3 * k + 3]);
        }
        stages.lap("directions + colour network", &mut t);
        let input = PackedInput::new(&ps.ray_offsets, &prefix_sigma, &rgbs, &ps.deltas)
            .with_t(&ps.t)
            .with_early_stop(config.early_stop)
            .with_background(config.background.rgb());
        composite_packed_into(
            &input,
            &mut out.rgb[3 * r0..3 * r1],
            Some(&mut out.depth[r0..r1]),
            &mut out.opacity[r0..r1],
            None,
        )?;
        stages.lap("compositing", &mut t);
        progress(r1, n);
        r0 = r1;
    }
    stages.count_call();
    Ok(out)
}
