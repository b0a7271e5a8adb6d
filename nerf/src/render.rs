//! Rendering rays and whole images: colour, expected depth and opacity, in chunks of rays.

use camera::{Intrinsics, Pose, Rays};
use sampling::{midpoints, points, Bounds};
use volume::{composite, CompositeInput};

use crate::config::RenderConfig;
use crate::error::{Error, Result};
use crate::field::RadianceField;

/// Rendered rays: `rgb: [n, 3]`, expected depth `depth: [n]` (`D = sum_i w_i t_i`, not divided
/// by the opacity) and `opacity: [n]` (`A = 1 - T_N`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RenderedRays {
    /// Colours, `[n, 3]`.
    pub rgb: Vec<f32>,
    /// Expected depth `sum_i w_i t_i`, `[n]`.
    pub depth: Vec<f32>,
    /// Opacity, `[n]`.
    pub opacity: Vec<f32>,
}

impl RenderedRays {
    /// The depth divided by the opacity (the expected termination distance given that the ray
    /// terminates), 0 where the opacity is 0.
    pub fn normalized_depth(&self) -> Vec<f32> {
        self.depth
            .iter()
            .zip(&self.opacity)
            .map(|(&d, &a)| if a > 0.0 { d / a } else { 0.0 })
            .collect()
    }
}

/// A rendered image of `width x height` pixels, row-major like the datasets' images.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Colour, depth and opacity of every pixel, in image order.
    pub rays: RenderedRays,
}

/// Renders `rays` with the evaluation sampling (bin midpoints of `config.samples` bins in
/// `[near, far]`), in chunks of `config.chunk_rays` rays; `progress(done, total)` is called
/// after each chunk.
pub fn render_rays_with_progress(
    field: &RadianceField,
    rays: &Rays,
    config: &RenderConfig,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RenderedRays> {
    config.validate()?;
    let n = rays.len();
    let s = config.samples;
    let mut out = RenderedRays {
        rgb: vec![0.0; n * 3],
        depth: vec![0.0; n],
        opacity: vec![0.0; n],
    };
    let chunk = config.chunk_rays;
    let mut r0 = 0;
    while r0 < n {
        let r1 = (r0 + chunk).min(n);
        let c = r1 - r0;
        let o = &rays.origins[3 * r0..3 * r1];
        let d = &rays.directions[3 * r0..3 * r1];
        let samples = midpoints(c, Bounds::global(config.near, config.far), s)?;
        let x = points(o, d, &samples.t, s)?;
        let (sigma, rgb) = field.query(&x, d, s)?;
        let input = CompositeInput::new(s, &sigma, &rgb, &samples.deltas)
            .with_t(&samples.t)
            .with_background(config.background.rgb());
        let r = composite(&input)?;
        out.rgb[3 * r0..3 * r1].copy_from_slice(&r.rgb);
        out.depth[r0..r1].copy_from_slice(r.depth.as_deref().unwrap_or(&[]));
        out.opacity[r0..r1].copy_from_slice(&r.opacity);
        r0 = r1;
        progress(r0, n);
    }
    Ok(out)
}

/// [`render_rays_with_progress`] without a progress callback.
pub fn render_rays(
    field: &RadianceField,
    rays: &Rays,
    config: &RenderConfig,
) -> Result<RenderedRays> {
    render_rays_with_progress(field, rays, config, &mut |_, _| {})
}

/// Renders the full image seen by a camera with intrinsics `k` and camera-to-world `pose`
/// (rays through the pixel centres, [`camera::image_rays`]).
pub fn render_image(
    field: &RadianceField,
    k: &Intrinsics,
    pose: &Pose,
    config: &RenderConfig,
) -> Result<RenderedImage> {
    render_image_rays(
        field,
        k.width(),
        k.height(),
        &camera::image_rays(k, pose),
        config,
    )
}

/// Renders an image from its rays (`rays` in image order, `width * height` of them).
pub fn render_image_rays(
    field: &RadianceField,
    width: u32,
    height: u32,
    rays: &Rays,
    config: &RenderConfig,
) -> Result<RenderedImage> {
    image_from_rays(width, height, rays, |r| render_rays(field, r, config))
}

/// An image of `width x height` from its rays (`width * height` of them, else an error) and
/// a renderer of rays.
pub(crate) fn image_from_rays(
    width: u32,
    height: u32,
    rays: &Rays,
    render: impl FnOnce(&Rays) -> Result<RenderedRays>,
) -> Result<RenderedImage> {
    if rays.len() != width as usize * height as usize {
        return Err(Error::config(
            "image rays",
            "width * height rays",
            format!("{} for {width}x{height}", rays.len()),
        ));
    }
    Ok(RenderedImage {
        width,
        height,
        rays: render(rays)?,
    })
}
