//! Triangle meshes with vertex colours, written as binary PLY or as OBJ.
//!
//! Both files hold the positions as given (the project's world frame: right-handed, which
//! MeshLab, Blender and Open3D read as they are; Blender's importer turns +z up by default, as
//! the project's scenes have it) and triangles wound counter-clockwise seen from outside.

use std::fmt::Write as _;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::{Error, Result};

/// A triangle mesh to write: positions, one 8-bit RGB colour a vertex, triangles of indices.
#[derive(Debug, Clone, Copy)]
pub struct ColouredMesh<'a> {
    /// Vertex positions.
    pub positions: &'a [[f32; 3]],
    /// One colour a vertex.
    pub colours: &'a [[u8; 3]],
    /// Triangles: indices into `positions`.
    pub triangles: &'a [[u32; 3]],
}

impl ColouredMesh<'_> {
    fn check(&self) -> Result<()> {
        if self.colours.len() != self.positions.len() {
            return Err(Error::input(format!(
                "{} colours for {} vertices",
                self.colours.len(),
                self.positions.len()
            )));
        }
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::input(format!(
                "vertex {i} is not finite: {:?}",
                self.positions[i]
            )));
        }
        let n = self.positions.len();
        if n > i32::MAX as usize {
            return Err(Error::input(format!(
                "{n} vertices do not fit int32 indices"
            )));
        }
        if let Some(t) = self
            .triangles
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= n))
        {
            return Err(Error::input(format!(
                "triangle {t} {:?} names a vertex past the {n} there are",
                self.triangles[t]
            )));
        }
        Ok(())
    }
}

/// Binary little-endian PLY: `element vertex` (float x, y, z; uchar red, green, blue) and
/// `element face` (`property list uchar int vertex_indices`, 3 each).
///
/// ```
/// let m = formats::ColouredMesh { positions: &[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
///     colours: &[[255, 0, 0]; 3], triangles: &[[0, 1, 2]] };
/// let bytes = formats::mesh_ply_bytes(&m).unwrap();
/// let header = "ply\nformat binary_little_endian 1.0\ncomment nerf-rs mesh: 3 vertices, 1 triangles\n";
/// assert!(bytes.starts_with(header.as_bytes()));
/// let body = bytes.len() - bytes.windows(11).position(|w| w == b"end_header\n").unwrap() - 11;
/// assert_eq!(body, 3 * 15 + 13);
/// ```
pub fn mesh_ply_bytes(mesh: &ColouredMesh<'_>) -> Result<Vec<u8>> {
    mesh.check()?;
    let (nv, nt) = (mesh.positions.len(), mesh.triangles.len());
    let mut bytes = format!(
        "ply\nformat binary_little_endian 1.0\ncomment nerf-rs mesh: {nv} vertices, {nt} triangles\n\
         element vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         element face {nt}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .into_bytes();
    bytes.reserve(15 * nv + 13 * nt);
    for (p, c) in mesh.positions.iter().zip(mesh.colours) {
        p.iter()
            .for_each(|v| bytes.extend_from_slice(&v.to_le_bytes()));
        bytes.extend_from_slice(c);
    }
    for t in mesh.triangles {
        bytes.push(3);
        t.iter()
            .for_each(|&v| bytes.extend_from_slice(&(v as i32).to_le_bytes()));
    }
    Ok(bytes)
}

/// Wavefront OBJ: `v x y z r g b` (colours in [0, 1], the vertex-colour extension MeshLab and
/// Blender read) and `f a b c` (1-based).
///
/// ```
/// let m = formats::ColouredMesh { positions: &[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
///     colours: &[[255, 0, 0]; 3], triangles: &[[0, 1, 2]] };
/// let text = formats::mesh_obj_text(&m).unwrap();
/// assert!(text.ends_with("v 0 1 0 1 0 0\nf 1 2 3\n"));
/// ```
pub fn mesh_obj_text(mesh: &ColouredMesh<'_>) -> Result<String> {
    mesh.check()?;
    let mut s = format!(
        "# nerf-rs mesh: {} vertices, {} triangles\n",
        mesh.positions.len(),
        mesh.triangles.len()
    );
    for (p, c) in mesh.positions.iter().zip(mesh.colours) {
        let c = c.map(|v| v as f32 / 255.0);
        let _ = writeln!(s, "v {} {} {} {} {} {}", p[0], p[1], p[2], c[0], c[1], c[2]);
    }
    for t in mesh.triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    Ok(s)
}

/// Writes `mesh` atomically at `path`: binary PLY for a name ending in `.ply`, OBJ for `.obj`
/// (any other name is refused). On an error nothing is written.
pub fn write_mesh(path: impl AsRef<Path>, mesh: &ColouredMesh<'_>) -> Result<()> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let bytes = match ext.as_deref() {
        Some("ply") => mesh_ply_bytes(mesh),
        Some("obj") => mesh_obj_text(mesh).map(String::into_bytes),
        _ => Err(Error::input(
            "not a mesh file name: it must end in .ply (binary PLY) or .obj (OBJ)".to_string(),
        )),
    }
    .map_err(|e| e.at(path))?;
    write_atomic(path, &bytes)
}
