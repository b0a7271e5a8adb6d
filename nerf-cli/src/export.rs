//! `nerf export mesh|points RUN`: a trained run as a coloured mesh or point cloud for other
//! tools ([`session::export`]). The mesh is written as binary PLY (or OBJ for `--out X.obj`),
//! the points as binary PLY; world units and axes of the dataset.

use std::path::PathBuf;

use anyhow::{Context, Result};
use session::export::{self, MeshOptions, PointsOptions};

use crate::data;

/// The flags every export takes.
#[derive(clap::Args, Debug)]
pub struct Run {
    /// The run directory of `nerf train`.
    run: PathBuf,
    /// Output file [default: RUN/mesh.ply or RUN/points.ply; a mesh may be .obj].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// The training data, if it has moved (the points' views, the spec preset's box).
    #[arg(long, value_name = "DATA")]
    data: Option<PathBuf>,
}

/// What to export.
#[derive(clap::Subcommand, Debug)]
pub enum What {
    /// The surface where the density equals --threshold, by marching tetrahedra on a grid over
    /// the scene box, vertex colours from the field.
    Mesh {
        #[command(flatten)]
        run: Run,
        /// Grid nodes per axis over the box [default: 256 for the fast preset, 128 for spec].
        #[arg(long, value_name = "N")]
        resolution: Option<usize>,
        /// Density of the surface (per unit length).
        #[arg(long, value_name = "SIGMA", default_value_t = MeshOptions::DEFAULT_THRESHOLD,
              allow_negative_numbers = true)]
        threshold: f32,
    },
    /// Points at the rendered depth of the training views' pixels.
    Points {
        #[command(flatten)]
        run: Run,
        /// Every N-th pixel along both axes of each view.
        #[arg(long, value_name = "N", default_value_t = PointsOptions::default().stride)]
        stride: u32,
        /// The smallest opacity of a pixel that gives a point.
        #[arg(long, value_name = "A", default_value_t = PointsOptions::default().opacity)]
        opacity: f32,
    },
}

/// Runs `nerf export`.
pub fn run(what: &What) -> Result<()> {
    let (Run { run, out, data }, file) = match what {
        What::Mesh { run, .. } => (run, "mesh.ply"),
        What::Points { run, .. } => (run, "points.ply"),
    };
    let r = session::data::load_run(run)?;
    let model = &r.checkpoint.model;
    let out = out.clone().unwrap_or_else(|| r.dir.join(file));
    // Only the points and the spec preset's box need the dataset.
    let dataset = match (what, model.aabb()) {
        (What::Mesh { .. }, Some(_)) => None,
        _ => Some(data::load_for_run(&r, data.as_deref())?),
    };
    let line = match what {
        What::Mesh {
            resolution,
            threshold,
            ..
        } => {
            let resolution = resolution.unwrap_or(MeshOptions::default_resolution(model));
            let options = MeshOptions {
                resolution,
                threshold: *threshold,
            };
            options.validate()?;
            let aabb = export::mesh_box(model, dataset.as_ref())?;
            let bar = data::views_bar(resolution.pow(3) as u64, "density queries");
            let m =
                export::export_mesh(model, aabb, options, &out, &mut |d, _| bar.set_position(d));
            bar.finish_and_clear();
            m.with_context(|| r.dir.display().to_string())?
                .summary(&out)
        }
        What::Points {
            stride, opacity, ..
        } => {
            let options = PointsOptions {
                stride: *stride,
                opacity: *opacity,
            };
            let dataset = dataset.context("the points need the dataset")?;
            let bar = data::views_bar(dataset.train.len() as u64, "views");
            let p = export::export_points(model, &dataset, options, &out, &mut |d, _| {
                bar.set_position(d)
            });
            bar.finish_and_clear();
            p.with_context(|| r.dir.display().to_string())?
                .summary(&out, &options)
        }
    };
    println!("{line}");
    Ok(())
}
