//! A trained model of either kind, as read from a checkpoint: the spec field with its
//! stratified sampling, or the fast field with its occupancy grid.

use std::path::Path;

use camera::Rays;
use sampling::OccupancyGrid;

use crate::checkpoint::{self, checkpoint_path, FORMAT};
use crate::config::RenderConfig;
use crate::error::{Error, Result};
use crate::fast::{self, render_rays_fast, FastConfig, FastField};
use crate::field::RadianceField;
use crate::render::{image_from_rays, render_rays_with_progress, RenderedImage, RenderedRays};

/// A model that renders.
#[derive(Debug, Clone)]
pub enum Model {
    /// The course's field, rendered with `render.samples` bin midpoints a ray.
    Spec {
        /// The field.
        field: RadianceField,
        /// How it renders.
        render: RenderConfig,
    },
    /// The hash-grid field, rendered through its occupancy grid.
    Fast {
        /// The field.
        field: FastField,
        /// The occupancy grid it renders through.
        grid: OccupancyGrid,
        /// Its settings (box, step, bounds, background).
        config: FastConfig,
    },
}

/// A checkpoint of either kind read back for rendering.
#[derive(Debug, Clone)]
pub struct LoadedModel {
    /// The model.
    pub model: Model,
    /// Steps it was trained for.
    pub step: u64,
}

/// Reads the checkpoint of a run directory (or the file), whichever kind it is (its `format`
/// metadata says).
pub fn load_model(dir_or_file: impl AsRef<Path>) -> Result<LoadedModel> {
    let path = checkpoint_path(dir_or_file.as_ref());
    let metadata = formats::load_checkpoint_metadata(&path)?;
    match metadata.get("format").map(String::as_str) {
        Some(fast::checkpoint::FORMAT) => {
            let l = fast::checkpoint::load(&path)?;
            Ok(LoadedModel {
                model: Model::Fast {
                    field: l.field,
                    grid: l.render_grid,
                    config: l.config,
                },
                step: l.step,
            })
        }
        Some(f) if f != FORMAT => Err(Error::Checkpoint {
            path,
            reason: format!(
                "format `{f}`, expected `{FORMAT}` or `{}`",
                fast::checkpoint::FORMAT
            ),
        }),
        _ => {
            let l = checkpoint::load(&path)?;
            Ok(LoadedModel {
                model: Model::Spec {
                    field: l.field,
                    render: l.config.render,
                },
                step: l.step,
            })
        }
    }
}

impl Model {
    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        match self {
            Model::Spec { field, .. } => field.num_params(),
            Model::Fast { field, .. } => field.num_params(),
        }
    }

    /// How it samples rays, in words (`64 samples a ray`, `marching at 0.0102 through a
    /// 128^3 occupancy grid, 4.1% occupied`).
    pub fn sampling_description(&self) -> String {
        match self {
            Model::Spec { render, .. } => format!("{} samples a ray", render.samples),
            Model::Fast { grid, config, .. } => format!(
                "marching at {:.4} through a {}^3 occupancy grid, {:.1}% occupied",
                config.step_size,
                grid.resolution(),
                100.0 * grid.occupied_fraction()
            ),
        }
    }

    /// What shows behind the scene.
    pub fn background(&self) -> scene::Background {
        match self {
            Model::Spec { render, .. } => render.background,
            Model::Fast { config, .. } => config.background,
        }
    }

    /// Renders `rays`; `progress(done, total)` after each chunk.
    pub fn render_rays(
        &self,
        rays: &Rays,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<RenderedRays> {
        match self {
            Model::Spec { field, render } => {
                render_rays_with_progress(field, rays, render, progress)
            }
            Model::Fast {
                field,
                grid,
                config,
            } => render_rays_fast(field, grid, config, rays, progress),
        }
    }

    /// Renders an image from its rays (`width * height` of them, in image order).
    pub fn render_image_rays(&self, width: u32, height: u32, rays: &Rays) -> Result<RenderedImage> {
        image_from_rays(width, height, rays, |r| self.render_rays(r, &mut |_, _| {}))
    }
}
