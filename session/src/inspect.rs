//! The geometry of a dataset for a person to check (`nerf rays`): the training and validation
//! cameras as frustums, a seeded random sample of training rays from near to far with their
//! stratified sample points, and the world axes, as a PLY file and a picture from above.

use std::path::Path;

use anyhow::Result;
use formats::{Geometry, PlyFormat};
use pictures::TopView;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Frustum colour of the training cameras (blue).
const TRAIN_COLOUR: [u8; 3] = [40, 90, 220];
/// Frustum colour of the validation cameras (red).
const VAL_COLOUR: [u8; 3] = [220, 50, 40];
/// Colour of the ray segments (grey).
const RAY_COLOUR: [u8; 3] = [150, 150, 150];
/// Colour of the sample points nearest the camera (orange); the farthest are purple.
const NEAR_POINT: [u8; 3] = [250, 160, 20];
/// Colour of the sample points farthest from the camera.
const FAR_POINT: [u8; 3] = [130, 30, 180];

/// What [`inspect`] drew.
pub struct Inspection {
    /// Frustums, rays, samples and axes.
    pub geometry: Geometry,
    /// The smallest, largest and mean distance of a camera centre from the origin.
    pub camera_distances: (f32, f32, f32),
}

/// Draws the cameras of `dataset`, `rays` random training rays (from `seed`) and `samples`
/// stratified samples on each.
pub fn inspect(
    dataset: &scene::Dataset,
    rays: usize,
    samples: usize,
    seed: u64,
) -> Result<Inspection> {
    let (near, far) = (dataset.near, dataset.far);
    let train = &dataset.train;
    let val = dataset.val.as_ref();
    let distances: Vec<f32> = train
        .poses()
        .iter()
        .chain(val.map_or(&[][..], |v| v.poses()))
        .map(|p| {
            let [x, y, z] = p.origin();
            (x * x + y * y + z * z).sqrt()
        })
        .collect();
    let d_min = distances.iter().copied().fold(f32::INFINITY, f32::min);
    let d_max = distances.iter().copied().fold(0.0f32, f32::max);
    let d_mean = distances.iter().sum::<f32>() / distances.len() as f32;
    // Frustums a tenth of the cameras' distance deep: visible, without hiding each other.
    let scale = if d_mean > 0.0 {
        0.1 * d_mean
    } else {
        0.1 * (far - near)
    };

    let mut g = Geometry::new();
    for (split, colour) in [(Some(train), TRAIN_COLOUR), (val, VAL_COLOUR)] {
        let Some(split) = split else { continue };
        for p in split.poses() {
            let m = p.to_matrix();
            let sk = split.intrinsics();
            g.add_frustum(
                &m,
                sk.fx(),
                sk.fy(),
                sk.cx(),
                sk.cy(),
                split.width() as usize,
                split.height() as usize,
                scale,
                colour,
            )?;
        }
    }
    g.add_axes([0.0; 3], 0.25 * d_mean.max(far - near))?;

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pixels = train.pixels_per_image() as u32;
    for _ in 0..rays {
        let view = rng.gen_range(0..train.len());
        let pixel = rng.gen_range(0..pixels);
        let ray = train.rays(view, &[pixel])?;
        let (o, d) = (ray.origin(0), ray.direction(0));
        g.add_ray(o, d, near, far, RAY_COLOUR)?;
        let samples = sampling::stratified(
            1,
            sampling::Bounds::global(near, far),
            samples,
            sampling::Mode::Jitter,
            &mut rng,
        )?;
        for &t in &samples.t {
            let x = (t - near) / (far - near);
            g.add_point(ray.point_at(0, t), lerp(NEAR_POINT, FAR_POINT, x));
        }
    }

    Ok(Inspection {
        geometry: g,
        camera_distances: (d_min, d_max, d_mean),
    })
}

impl Inspection {
    /// Writes `rays.ply` (binary) and `top.png` (the view from above, titled `title`) into
    /// `out`.
    pub fn write(&self, out: &Path, title: String) -> Result<()> {
        formats::write_ply(
            out.join("rays.ply"),
            &self.geometry,
            PlyFormat::BinaryLittleEndian,
        )?;
        let view = TopView {
            title: Some(title),
            ..TopView::default()
        };
        formats::save_png(out.join("top.png"), &view.render(&self.geometry)?)?;
        Ok(())
    }
}

fn lerp(a: [u8; 3], b: [u8; 3], x: f32) -> [u8; 3] {
    [0, 1, 2].map(|i| (a[i] as f32 + (b[i] as f32 - a[i] as f32) * x).round() as u8)
}
