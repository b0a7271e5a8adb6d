//! What a trained run holds, exported for other tools (`nerf export`):
//!
//! - [`export_mesh`]: the isosurface `density = threshold` over a grid of nodes spanning the
//!   scene box (the `mesh` crate's marching tetrahedra), each vertex coloured by the field seen
//!   head-on from outside (along the inward normal), as binary PLY or OBJ. The fast field's
//!   density counts as 0 in the cells its occupancy grid culls (what rendering sees).
//! - [`export_points`]: a coloured point cloud from the training views' rendered depth: each
//!   sampled pixel whose opacity reaches a threshold gives the point at its expected
//!   termination distance, coloured by its rendered colour with the background taken out.
//!
//! Positions are in the scene's world frame (the dataset's units and axes: for the Blender
//! scenes and the built-in scene +z is up, right-handed; MeshLab and Open3D show them as they
//! are, Blender's PLY/OBJ import with its default "Z up" keeps them upright).

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use camera::Aabb;
use mesh::{Grid, Mesh};
use nerf::Model;

/// Points evaluated at once (densities and colours), bounding the memory of a query.
const QUERY_BLOCK: usize = 1 << 18;

/// The grid and threshold of [`export_mesh`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshOptions {
    /// Nodes per axis over the box.
    pub resolution: usize,
    /// The density of the surface (world units: 1 / length).
    pub threshold: f32,
}

impl MeshOptions {
    /// Default nodes per axis: 256 for the fast field (about 17 M density queries, seconds);
    /// 128 for the spec field, whose 8 x 256 trunk costs about 0.6 MFLOP a point (a minute).
    pub fn default_resolution(model: &Model) -> usize {
        match model {
            Model::Spec { .. } => 128,
            Model::Fast { .. } => 256,
        }
    }

    /// The default surface density: 10 per unit length, an opacity of about 0.1 over 1 % of the
    /// box of a scene 2 units across (a thin shell of matter; lower values pull in fog).
    pub const DEFAULT_THRESHOLD: f32 = 10.0;

    /// Checks the values (the resolution in 8..=1024, the threshold finite and > 0), in the
    /// words of the command line's flags.
    pub fn validate(&self) -> Result<()> {
        if !(8..=1024).contains(&self.resolution) {
            bail!("--resolution must be in 8..=1024, got {}", self.resolution);
        }
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            bail!(
                "--threshold must be a finite density > 0, got {}",
                self.threshold
            );
        }
        Ok(())
    }
}

/// What [`export_mesh`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshReport {
    /// The mesh (positions in world units).
    pub mesh: Mesh,
    /// The box the grid spanned.
    pub aabb: Aabb,
    /// The options used.
    pub options: MeshOptions,
    /// The largest density on the grid.
    pub max_density: f32,
    /// Seconds it took (densities, extraction, colours, writing).
    pub seconds: f64,
}

impl MeshReport {
    /// What was written to `out`, in one line.
    pub fn summary(&self, out: &Path) -> String {
        format!(
            "wrote {}: {} vertices, {} triangles (isosurface density {} on {}^3 nodes over the \
             box {:?}..{:?}; largest density {:.1}; {} open edges; {:.1} s)",
            out.display(),
            self.mesh.positions.len(),
            self.mesh.len(),
            self.options.threshold,
            self.options.resolution,
            self.aabb.min(),
            self.aabb.max(),
            self.max_density,
            self.mesh.open_edges(),
            self.seconds
        )
    }
}

/// The error of [`export_mesh`] when no density on the grid reaches the threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoSurface {
    /// The largest density on the grid.
    pub max_density: f32,
    /// The threshold asked for.
    pub threshold: f32,
}

impl std::fmt::Display for NoSurface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "no surface: the largest density in the box is {:.3}, below --threshold {} (give a \
             lower one)",
            self.max_density, self.threshold
        )
    }
}

impl std::error::Error for NoSurface {}

/// The box to mesh: the fast field's own, else the dataset's (or the one its cameras look
/// into, [`nerf::fast::scene_box`]).
pub fn mesh_box(model: &Model, data: Option<&scene::Dataset>) -> Result<Aabb> {
    if let Some(b) = model.aabb() {
        return Ok(b);
    }
    let data = data.context("the spec model has no box of its own: the dataset is needed")?;
    match data.aabb {
        Some(b) => Ok(b),
        None => Ok(nerf::fast::scene_box(&data.train)?.0),
    }
}

/// Densities on every node of `grid` (in the order of `mesh::Grid`), block by block;
/// `progress(done, total)` after each block.
fn densities(model: &Model, grid: &Grid, progress: &mut dyn FnMut(u64, u64)) -> Result<Vec<f32>> {
    let n = grid.len();
    let mut values = Vec::with_capacity(n);
    let mut block = Vec::with_capacity(3 * QUERY_BLOCK);
    let mut nodes = grid.nodes();
    while values.len() < n {
        block.clear();
        block.extend(nodes.by_ref().take(QUERY_BLOCK).flatten());
        values.extend(model.density(&block)?);
        progress(values.len() as u64, n as u64);
    }
    Ok(values)
}

/// Colours of the vertices, each seen along its inward normal (straight down where a vertex
/// has no normal), as 8-bit RGB.
fn vertex_colours(model: &Model, m: &Mesh) -> Result<Vec<[u8; 3]>> {
    let normals = m.vertex_normals();
    let mut out = Vec::with_capacity(m.positions.len());
    for (ps, ns) in m
        .positions
        .chunks(QUERY_BLOCK)
        .zip(normals.chunks(QUERY_BLOCK))
    {
        let points: Vec<f32> = ps.iter().flatten().copied().collect();
        let dirs: Vec<f32> = ns
            .iter()
            .flat_map(|n| {
                if n == &[0.0; 3] {
                    [0.0, 0.0, -1.0]
                } else {
                    n.map(|v| -v)
                }
            })
            .collect();
        let rgb = model.colours(&points, &dirs)?;
        out.extend(rgb.chunks_exact(3).map(|c| c_to_u8([c[0], c[1], c[2]])));
    }
    Ok(out)
}

fn c_to_u8(c: [f32; 3]) -> [u8; 3] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// Meshes `model`'s density over `aabb` (`progress(nodes done, nodes)` while the densities
/// are computed) and writes the mesh to `out` (binary PLY for a `.ply` name, OBJ for `.obj`),
/// atomically. Errors (nothing written): invalid options, a grid with no
/// density above the threshold (the message gives the largest density found).
pub fn export_mesh(
    model: &Model,
    aabb: Aabb,
    options: MeshOptions,
    out: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<MeshReport> {
    options.validate()?;
    check_output(out, true)?;
    let t0 = Instant::now();
    let grid = Grid::cube(options.resolution, aabb.min(), aabb.max())?;
    let values = densities(model, &grid, progress)?;
    let max_density = values.iter().copied().fold(0.0f32, f32::max);
    let m = Mesh::extract(&values, &grid, options.threshold)?;
    drop(values);
    if m.is_empty() {
        return Err(NoSurface {
            max_density,
            threshold: options.threshold,
        }
        .into());
    }
    let colours = vertex_colours(model, &m)?;
    formats::write_mesh(
        out,
        &formats::ColouredMesh {
            positions: &m.positions,
            colours: &colours,
            triangles: &m.triangles,
        },
    )?;
    Ok(MeshReport {
        mesh: m,
        aabb,
        options,
        max_density,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Refuses, before any work is done, an output whose folder is not an existing directory,
/// and (`mesh`) a name that is neither `.ply` nor `.obj`.
fn check_output(out: &Path, mesh: bool) -> Result<()> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if mesh && !matches!(ext.as_deref(), Some("ply" | "obj")) {
        bail!(
            "{}: not a mesh file name: it must end in .ply (binary PLY) or .obj (OBJ)",
            out.display()
        );
    }
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        let why = if parent.exists() {
            "not a directory"
        } else {
            "no such directory"
        };
        bail!(
            "cannot write {}: {} is {why}",
            out.display(),
            parent.display()
        );
    }
    Ok(())
}

/// Which pixels of which views [`export_points`] renders, and which it keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointsOptions {
    /// Every `stride`-th pixel along both axes of each training view (1: all).
    pub stride: u32,
    /// The smallest opacity a pixel needs to give a point, in (0, 1].
    pub opacity: f32,
}

impl Default for PointsOptions {
    fn default() -> Self {
        PointsOptions {
            stride: 2,
            opacity: 0.9,
        }
    }
}

impl PointsOptions {
    /// Checks the values, in the words of the command line's flags.
    pub fn validate(&self) -> Result<()> {
        if !(1..=64).contains(&self.stride) {
            bail!("--stride must be in 1..=64, got {}", self.stride);
        }
        if !(self.opacity > 0.0 && self.opacity <= 1.0) {
            bail!("--opacity must be in (0, 1], got {}", self.opacity);
        }
        Ok(())
    }
}

/// What [`export_points`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct PointsReport {
    /// The points and their colours.
    pub points: Vec<formats::Point>,
    /// Pixels rendered.
    pub pixels: usize,
    /// Views rendered.
    pub views: usize,
    /// Seconds it took.
    pub seconds: f64,
}

impl PointsReport {
    /// What was written to `out` with `options`, in one line.
    pub fn summary(&self, out: &Path, options: &PointsOptions) -> String {
        format!(
            "wrote {}: {} points from {} pixels of {} training views (opacity >= {}, every {} \
             pixels; {:.1} s)",
            out.display(),
            self.points.len(),
            self.pixels,
            self.views,
            options.opacity,
            options.stride,
            self.seconds
        )
    }
}

/// Renders every `stride`-th pixel of each training view of `data` and writes the points of
/// those at least `opacity` opaque to `out` as binary PLY, atomically (`progress(views done,
/// views)`). Errors (nothing
/// written): invalid options, no pixel opaque enough.
pub fn export_points(
    model: &Model,
    data: &scene::Dataset,
    options: PointsOptions,
    out: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<PointsReport> {
    options.validate()?;
    check_output(out, false)?;
    let t0 = Instant::now();
    let split = &data.train;
    let (w, h) = (split.width(), split.height());
    let pixels: Vec<u32> = (0..h)
        .step_by(options.stride as usize)
        .flat_map(|v| {
            (0..w)
                .step_by(options.stride as usize)
                .map(move |u| v * w + u)
        })
        .collect();
    let mut points = Vec::new();
    for view in 0..split.len() {
        let rays = split.rays(view, &pixels)?;
        let r = model.render_rays(&rays, &mut |_, _| {})?;
        let backgrounds = model.ray_backgrounds(&rays)?;
        for i in 0..rays.len() {
            let a = r.opacity[i];
            if a.is_nan() || a < options.opacity {
                continue;
            }
            let t = r.depth[i] / a;
            let bg = &backgrounds[3 * i..3 * i + 3];
            let c: [f32; 3] = std::array::from_fn(|k| (r.rgb[3 * i + k] - (1.0 - a) * bg[k]) / a);
            let p = rays.point_at(i, t);
            if p.iter().all(|v| v.is_finite()) {
                points.push((p, c_to_u8(c)));
            }
        }
        progress(view as u64 + 1, split.len() as u64);
    }
    if points.is_empty() {
        bail!(
            "no point: no rendered pixel of the {} training views reaches --opacity {}",
            split.len(),
            options.opacity
        );
    }
    let geometry = formats::Geometry {
        points,
        segments: Vec::new(),
    };
    formats::write_ply(out, &geometry, formats::PlyFormat::BinaryLittleEndian)?;
    Ok(PointsReport {
        points: geometry.points,
        pixels: pixels.len() * split.len(),
        views: split.len(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}
