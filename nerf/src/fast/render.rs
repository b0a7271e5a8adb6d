//! Rendering with the fast field: march through the occupancy grid (step midpoints), densities
//! of each ray's samples as far as its early termination, then colours only for the samples
//! whose compositing weight reaches `colour_min_weight`, composited on the background (a
//! learned one's colour along each ray's direction, when the field has one).

use camera::Rays;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use sampling::{Marcher, OccupancyGrid, PackedSamples};
use volume::{composite_packed_into, packed_weights, PackedInput};

use crate::error::Result;
use crate::fast::config::FastConfig;
use crate::fast::field::{FastField, GEO};
use crate::fast::stages::StageTimes;
use crate::fast::train::march_config;
use crate::render::RenderedRays;

/// The first wave of [`densities_in_waves`] evaluates this many samples a ray; each next
/// wave twice as many, except inside a surface ([`SURFACE_FALL`]).
const FIRST_WAVE: usize = 8;

/// A ray whose transmittance fell by at least this factor in its last wave is inside a
/// surface: its next wave is [`FIRST_WAVE`] samples again, since such a ray mostly terminates
/// within a few more. Rays through empty space or faint fog keep doubling, so they need few
/// waves. Measured on the 5-minute fox at 270x480: doubling on regardless, the waves evaluated
/// 27 % more samples than compositing used; restarting once, where a ray's transmittance first
/// fell below 0.9, 20 %; with this rule 10 % (8 % with a fall of 0.8, for more waves).
const SURFACE_FALL: f64 = 0.5;

/// The longest wave (samples a ray).
const MAX_WAVE: usize = 1 << 12;

/// The leading samples of each ray whose densities were evaluated (in ray order), their
/// densities, and where each one's density-network output lies in the arrays of the waves.
pub(crate) struct Prefix {
    pub(crate) samples: PackedSamples,
    /// Densities of the prefix samples, in their (ray) order.
    pub(crate) sigma: Vec<f32>,
    /// `slot[i]`: the row of prefix sample `i` in `h`.
    slot: Vec<u32>,
    /// Density-network outputs (`GEO` a sample), in the order the waves evaluated them
    /// (empty when they were not asked for).
    h: Vec<f32>,
}

/// Samples per parallel task of the renderer's point and gather loops.
const TASK: usize = 4096;

/// Marches the rays `o`, `d` and evaluates their densities in waves, as far as each ray needs
/// them: each wave marches and evaluates the next samples of every ray still alive, 8 for a
/// ray's first wave and twice its last for each next one, except that a ray whose
/// transmittance `exp(-sum sigma delta)` fell by [`SURFACE_FALL`] or more in its last wave
/// starts again from 8. A ray stops being alive when its samples run out or its
/// transmittance falls below `early_stop / 2` (so the prefix always reaches past the sample
/// where compositing stops, at `early_stop`). Behind a surface nothing is marched or
/// evaluated, where a single pass marches and evaluates everything up to the far side of the
/// box. Each ray's samples are those of one [`march`](sampling::march) (the [`Marcher`]'s
/// promise), each point's density the same bits as in a single pass (the field's inference is
/// per point), and each ray's transmittance is summed in sample order, so nothing depends on
/// the thread count. With `features` false only the densities are kept (training's density
/// pass), and `h` is empty.
pub(crate) fn densities_in_waves(
    field: &FastField,
    marcher: &mut Marcher,
    o: &[f32],
    d: &[f32],
    early_stop: f32,
    features: bool,
    stages: &mut StageTimes,
) -> Result<Prefix> {
    let mut t0 = std::time::Instant::now();
    let rays = marcher.n_rays();
    let mut log_t = vec![0.0f64; rays];
    let stop = if early_stop > 0.0 {
        (0.5 * early_stop as f64).ln()
    } else {
        f64::NEG_INFINITY
    };
    // every evaluated sample, in the order of evaluation: its ray, t and delta
    let (mut e_ray, mut e_t, mut e_delta) = (Vec::new(), Vec::new(), Vec::new());
    let (mut e_pts, mut e_sigma, mut e_h) = (Vec::new(), Vec::new(), Vec::new());
    let fall = SURFACE_FALL.ln();
    let mut alive: Vec<u32> = (0..rays as u32)
        .filter(|&r| !marcher.is_done(r as usize))
        .collect();
    // each ray's next wave (samples), and its log transmittance before its last wave
    let mut wave = vec![FIRST_WAVE; rays];
    let mut log_t_before = vec![0.0f64; rays];
    let mut by_wave: Vec<Vec<u32>> = Vec::new();
    while !alive.is_empty() {
        let first = e_sigma.len();
        // one march a wave size, the sizes in increasing order (within a wave each ray is in
        // one group, so its samples stay in march order)
        by_wave.iter_mut().for_each(Vec::clear);
        for &r in &alive {
            let k = wave[r as usize].trailing_zeros() as usize;
            if by_wave.len() <= k {
                by_wave.resize(k + 1, Vec::new());
            }
            by_wave[k].push(r);
        }
        for group in by_wave.iter().filter(|g| !g.is_empty()) {
            let s = marcher.next(group, wave[group[0] as usize])?;
            if e_t.len() + s.total() > u32::MAX as usize {
                return Err(sampling::Error::TooLarge {
                    what: "samples of a rendering block",
                    max: u32::MAX as usize,
                    got: e_t.len() + s.total(),
                }
                .into());
            }
            e_ray.extend(s.ray_indices.iter().map(|&j| group[j as usize]));
            e_t.extend_from_slice(&s.t);
            e_delta.extend_from_slice(&s.deltas);
        }
        stages.lap("march", &mut t0);
        let (ray, t) = (&e_ray[first..], &e_t[first..]);
        e_pts.clear();
        e_pts.resize(3 * t.len(), 0.0);
        e_pts
            .par_chunks_mut(3 * TASK)
            .zip(ray.par_chunks(TASK).zip(t.par_chunks(TASK)))
            .for_each(|(pts, (rs, ts))| {
                for (p, (&r, &t)) in pts.chunks_exact_mut(3).zip(rs.iter().zip(ts)) {
                    let r = 3 * r as usize;
                    p.copy_from_slice(&[
                        o[r] + t * d[r],
                        o[r + 1] + t * d[r + 1],
                        o[r + 2] + t * d[r + 2],
                    ]);
                }
            });
        stages.lap("waves: points and bookkeeping", &mut t0);
        let last = first + t.len();
        e_sigma.resize(last, 0.0);
        if features {
            e_h.resize(last * GEO, 0.0);
            field.density_and_features_into(
                &e_pts,
                &mut e_sigma[first..],
                &mut e_h[first * GEO..],
            )?;
        } else {
            field.density_into(&e_pts, &mut e_sigma[first..])?;
        }
        stages.lap("waves: density network + hash grid", &mut t0);
        for k in first..last {
            log_t[e_ray[k] as usize] -= e_sigma[k] as f64 * e_delta[k] as f64;
        }
        alive.retain(|&r| !marcher.is_done(r as usize) && log_t[r as usize] > stop);
        for &r in &alive {
            let r = r as usize;
            wave[r] = if log_t[r] - log_t_before[r] <= fall {
                FIRST_WAVE
            } else {
                (2 * wave[r]).min(MAX_WAVE)
            };
            log_t_before[r] = log_t[r];
        }
    }
    stages.count("samples evaluated", e_t.len() as u64);
    // The evaluated samples in ray order (a stable counting sort by ray: within a ray, the
    // waves' order, which is the march's).
    let mut offsets = vec![0u32; rays + 1];
    for &r in &e_ray {
        offsets[r as usize + 1] += 1;
    }
    for r in 0..rays {
        offsets[r + 1] += offsets[r];
    }
    let m = e_sigma.len();
    let mut cursor: Vec<u32> = offsets[..rays].to_vec();
    let (mut t, mut deltas) = (vec![0.0; m], vec![0.0; m]);
    let (mut sigma, mut slot) = (vec![0.0; m], vec![0u32; m]);
    for (k, &r) in e_ray.iter().enumerate() {
        let i = cursor[r as usize] as usize;
        cursor[r as usize] += 1;
        (t[i], deltas[i]) = (e_t[k], e_delta[k]);
        (sigma[i], slot[i]) = (e_sigma[k], k as u32);
    }
    stages.lap("waves: points and bookkeeping", &mut t0);
    Ok(Prefix {
        samples: PackedSamples::new(offsets, t, deltas)?,
        sigma,
        slot,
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
        let mut marcher = Marcher::new(o, d, grid, &mc, &mut rng)?;
        stages.lap("march", &mut t);
        let prefix =
            densities_in_waves(field, &mut marcher, o, d, config.early_stop, true, stages)?;
        t = std::time::Instant::now();
        let prefix_sigma = &prefix.sigma;
        let zeros = vec![0.0f32; 3 * prefix.samples.total()];
        let ps = &prefix.samples;
        let weights = packed_weights(
            &PackedInput::new(&ps.ray_offsets, prefix_sigma, &zeros, &ps.deltas)
                .with_early_stop(config.early_stop),
        )?;
        // (a sample of zero weight before early termination adds nothing, so is not counted)
        stages.count(
            "samples composited",
            weights.iter().filter(|&&w| w > 0.0).count() as u64,
        );
        // The samples whose colour can be seen: weight above the threshold (and above 0,
        // which leaves out every sample after early termination).
        let seen: Vec<u32> = (0..weights.len() as u32)
            .filter(|&i| {
                let w = weights[i as usize];
                w > 0.0 && w >= config.colour_min_weight
            })
            .collect();
        stages.count("samples coloured", seen.len() as u64);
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
        let ray_bg = match field.background() {
            Some(bg) => {
                let b = bg.colour(d)?;
                stages.lap("learned background", &mut t);
                Some(b)
            }
            None => None,
        };
        let mut input = PackedInput::new(&ps.ray_offsets, prefix_sigma, &rgbs, &ps.deltas)
            .with_t(&ps.t)
            .with_early_stop(config.early_stop)
            .with_background(config.background.rgb());
        if let Some(bg) = &ray_bg {
            input = input.with_ray_backgrounds(bg);
        }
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
