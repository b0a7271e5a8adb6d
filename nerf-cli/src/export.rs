//! `nerf export mesh|points RUN`: a trained run as a coloured mesh or point cloud for other
//! tools ([`session::export`]). The mesh is written as binary PLY (or OBJ for `--out X.obj`),
//! the points as binary PLY; world units and axes of the dataset.

use std::path::PathBuf;

use anyhow::{Context, Result};
use session::export::{self, MeshOptions, PointsOptions};

use crate::data;

/// What to export.
#[derive(clap::Subcommand, Debug)]
pub enum What {
    /// The surface where the density equals --threshold, by marching tetrahedra on a grid over
    /// the scene box, vertex colours from the field: RUN/mesh.ply by default.
    Mesh {
        /// The run directory of `nerf train`.
        run: PathBuf,
        /// Output file (.ply: binary PLY; .obj: OBJ with vertex colours) [default: RUN/mesh.ply].
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Grid nodes per axis over the box [default: 256 for the fast preset, 128 for spec].
        #[arg(long, value_name = "N")]
        resolution: Option<usize>,
        /// Density of the surface (per unit length).
        #[arg(long, value_name = "SIGMA", default_value_t = MeshOptions::DEFAULT_THRESHOLD,
              allow_negative_numbers = true)]
        threshold: f32,
        /// The training data, if it has moved (the spec preset's box comes from its cameras).
        #[arg(long, value_name = "DATA")]
        data: Option<PathBuf>,
    },
    /// Points at the rendered depth of the training views' pixels: RUN/points.ply by default.
    Points {
        /// The run directory of `nerf train`.
        run: PathBuf,
        /// Output PLY file [default: RUN/points.ply].
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Every N-th pixel along both axes of each view.
        #[arg(long, value_name = "N", default_value_t = PointsOptions::default().stride)]
        stride: u32,
        /// The smallest opacity of a pixel that gives a point.
        #[arg(long, value_name = "A", default_value_t = PointsOptions::default().opacity)]
        opacity: f32,
        /// The training data, if it has moved.
        #[arg(long, value_name = "DATA")]
        data: Option<PathBuf>,
    },
}

/// Runs `nerf export`.
pub fn run(what: &What) -> Result<()> {
    match what {
        What::Mesh {
            run,
            out,
            resolution,
            threshold,
            data,
        } => {
            let r = session::data::load_run(run)?;
            let model = &r.checkpoint.model;
            let options = MeshOptions {
                resolution: resolution.unwrap_or(MeshOptions::default_resolution(model)),
                threshold: *threshold,
            };
            options.validate()?;
            // Only the spec preset needs the dataset (for its box).
            let dataset = match model.aabb() {
                Some(_) => None,
                None => Some(data::load_for_run(&r, data.as_deref())?),
            };
            let aabb = export::mesh_box(model, dataset.as_ref())?;
            let out = out.clone().unwrap_or_else(|| r.dir.join("mesh.ply"));
            let bar = data::views_bar(options.resolution.pow(3) as u64, "density queries");
            let m =
                export::export_mesh(model, aabb, options, &out, &mut |d, _| bar.set_position(d))
                    .with_context(|| r.dir.display().to_string())?;
            bar.finish_and_clear();
            println!("{}", m.summary(&out));
        }
        What::Points {
            run,
            out,
            stride,
            opacity,
            data,
        } => {
            let options = PointsOptions {
                stride: *stride,
                opacity: *opacity,
            };
            options.validate()?;
            let r = session::data::load_run(run)?;
            let dataset = data::load_for_run(&r, data.as_deref())?;
            let out = out.clone().unwrap_or_else(|| r.dir.join("points.ply"));
            let bar = data::views_bar(dataset.train.len() as u64, "views");
            let p =
                export::export_points(&r.checkpoint.model, &dataset, options, &out, &mut |d, _| {
                    bar.set_position(d)
                })
                .with_context(|| r.dir.display().to_string())?;
            bar.finish_and_clear();
            println!("{}", p.summary(&out, &options));
        }
    }
    Ok(())
}
