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
        /// Its settings (box, step, bounds, background), boxed: the largest part of the
        /// variant, and a `Model` is moved around whole.
        config: Box<FastConfig>,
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
                    config: Box::new(l.config),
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

    /// The colour behind each of `rays` (`[n, 3]`): the background's, or with a learned
    /// background ([`FastConfig::learned_background`]) its colour along each ray's direction.
    pub fn ray_backgrounds(&self, rays: &camera::Rays) -> Result<Vec<f32>> {
        if let Model::Fast { field, .. } = self {
            if let Some(b) = field.background() {
                return b.colour(&rays.directions);
            }
        }
        Ok(self.background().rgb().repeat(rays.len()))
    }

    /// The box the model was trained in: the fast field's (its hash grid and occupancy grid
    /// cover it); `None` for the spec field, which samples along rays between near and far
    /// and has no box of its own ([`crate::fast::scene_box`] finds one from the cameras).
    pub fn aabb(&self) -> Option<camera::Aabb> {
        match self {
            Model::Spec { .. } => None,
            Model::Fast { config, .. } => Some(config.aabb),
        }
    }

    /// Densities at `points: [n, 3]` as the renderer sees them: the fast field's are 0 outside
    /// its box and in the cells its occupancy grid culls (rendering never samples there).
    pub fn density(&self, points: &[f32]) -> Result<Vec<f32>> {
        match self {
            Model::Spec { field, .. } => field.density(points),
            Model::Fast { field, grid, .. } => {
                let mut sigma = field.density(points)?;
                for (s, p) in sigma.iter_mut().zip(points.chunks_exact(3)) {
                    if !grid.is_occupied([p[0], p[1], p[2]]) {
                        *s = 0.0;
                    }
                }
                Ok(sigma)
            }
        }
    }

    /// Colours `[n, 3]` at `points: [n, 3]`, each seen along its own unit direction of
    /// `dirs: [n, 3]`.
    pub fn colours(&self, points: &[f32], dirs: &[f32]) -> Result<Vec<f32>> {
        if points.len() != dirs.len() || !points.len().is_multiple_of(3) {
            return Err(Error::config(
                "colours",
                "[n, 3] points and [n, 3] directions",
                format!("{} and {} values", points.len(), dirs.len()),
            ));
        }
        match self {
            Model::Spec { field, .. } => Ok(field.query(points, dirs, 1)?.1),
            Model::Fast { field, .. } => {
                let (_, h) = field.density_and_features(points)?;
                let sh = field.direction_encoding(dirs)?;
                let ray_of: Vec<u32> = (0..(points.len() / 3) as u32).collect();
                field.colour(&h, &sh, &ray_of)
            }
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
