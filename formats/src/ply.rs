//! Coloured points and line segments for inspecting camera geometry, written as PLY.
//!
//! [`Geometry`] collects points and segments (camera frustums, rays, sample points, axes);
//! [`write_ply`] writes them as one PLY file that MeshLab, Open3D (`read_line_set` /
//! `read_point_cloud`), CloudCompare and Blender open, and the `pictures` crate's `TopView`
//! draws the same geometry seen from above.
//!
//! The file layout is documented at [`ply_bytes`].

use std::fmt::Write as _;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::{Error, Result};

/// A point: position and 8-bit RGB colour.
pub type Point = ([f32; 3], [u8; 3]);
/// A line segment: two end points and an 8-bit RGB colour.
pub type Segment = ([f32; 3], [f32; 3], [u8; 3]);

/// Coloured points and line segments in world space (the scene a PLY file and a top view show).
///
/// ```
/// use formats::Geometry;
/// let mut g = Geometry::new();
/// let c2w = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, -4.0], [0.0, 0.0, 0.0, 1.0]];
/// let f = g.add_frustum(&c2w, 100.0, 100.0, 50.0, 50.0, 100, 100, 0.5, [255, 0, 0]).unwrap();
/// assert_eq!(f.apex, [0.0, 0.0, -4.0]);
/// g.add_ray([0.0, 0.0, -4.0], [0.0, 0.0, 1.0], 2.0, 6.0, [0, 0, 255]).unwrap();
/// g.add_point([0.0, 0.0, 0.0], [0, 160, 0]);
/// assert_eq!((g.points.len(), g.segments.len()), (1, Geometry::FRUSTUM_SEGMENTS + 1));
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Geometry {
    /// Isolated points (e.g. sample positions along rays).
    pub points: Vec<Point>,
    /// Line segments (frustum edges, rays, axes).
    pub segments: Vec<Segment>,
}

/// Where [`Geometry::add_frustum`] put a camera: its centre and the four image-plane corners.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frustum {
    /// The camera centre in world space (the translation column of c2w).
    pub apex: [f32; 3],
    /// The image-plane corners at camera depth `scale`, in world space, in the order of pixel
    /// corners (0, 0), (width, 0), (width, height), (0, height): top-left, top-right,
    /// bottom-right, bottom-left as the camera sees them.
    pub corners: [[f32; 3]; 4],
}

impl Geometry {
    /// Segments added by one [`add_frustum`](Self::add_frustum): 4 apex-to-corner edges, the 4
    /// edges of the image rectangle and 2 edges of the "up" triangle above its top edge.
    pub const FRUSTUM_SEGMENTS: usize = 10;

    /// An empty scene.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add one point.
    pub fn add_point(&mut self, position: [f32; 3], colour: [u8; 3]) {
        self.points.push((position, colour));
    }

    /// Add one segment from `a` to `b`.
    pub fn add_segment(&mut self, a: [f32; 3], b: [f32; 3], colour: [u8; 3]) {
        self.segments.push((a, b, colour));
    }

    /// Add the segment of the ray `o + t d` for `t` in `[t0, t1]` (in units of `|d|`; `d` is
    /// not normalised). Errors: a non-finite origin, direction or bound.
    pub fn add_ray(
        &mut self,
        origin: [f32; 3],
        dir: [f32; 3],
        t0: f32,
        t1: f32,
        colour: [u8; 3],
    ) -> Result<()> {
        check_finite("ray origin", &origin)?;
        check_finite("ray direction", &dir)?;
        check_finite("ray bounds", &[t0, t1])?;
        let at = |t: f32| [0, 1, 2].map(|i| origin[i] + t * dir[i]);
        self.add_segment(at(t0), at(t1), colour);
        Ok(())
    }

    /// Add a camera as a frustum: the apex at the camera centre, the four corners of the image
    /// plane at camera depth `scale`, and a small triangle above the image's top edge that
    /// shows which way is up (10 segments, [`FRUSTUM_SEGMENTS`](Self::FRUSTUM_SEGMENTS)).
    ///
    /// `c2w`: camera-to-world, 3 or 4 rows of `[R | t]` (a 4th row is ignored), in the OpenCV
    /// convention: camera +x right, +y down, +z forward. The pixel corner `(u, v)` at depth `s`
    /// is the camera point `((u - cx) s / fx, (v - cy) s / fy, s)`, mapped to `R p + t`.
    ///
    /// Errors: not 3 or 4 rows, a non-finite pose entry or principal point, `fx`, `fy` or
    /// `scale` not finite and > 0, a zero image size.
    pub fn add_frustum(
        &mut self,
        c2w: &[[f32; 4]],
        fx: f32,
        fy: f32,
        cx: f32,
        cy: f32,
        width: usize,
        height: usize,
        scale: f32,
        colour: [u8; 3],
    ) -> Result<Frustum> {
        if c2w.len() != 3 && c2w.len() != 4 {
            return Err(Error::input(format!(
                "a camera-to-world pose has 3 or 4 rows, got {}",
                c2w.len()
            )));
        }
        for (i, row) in c2w.iter().take(3).enumerate() {
            if row.iter().any(|v| !v.is_finite()) {
                return Err(Error::input(format!(
                    "camera-to-world row {i} is not finite: {row:?}"
                )));
            }
        }
        for (name, v) in [("fx", fx), ("fy", fy), ("frustum scale", scale)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::input(format!(
                    "{name} must be finite and > 0, got {v}"
                )));
            }
        }
        check_finite("principal point", &[cx, cy])?;
        if width == 0 || height == 0 {
            return Err(Error::input(format!(
                "image size must be at least 1x1, got {width}x{height}"
            )));
        }
        let to_world = |u: f32, v: f32| -> [f32; 3] {
            let p = [(u - cx) * scale / fx, (v - cy) * scale / fy, scale];
            [0, 1, 2].map(|i| {
                let r = &c2w[i];
                r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + r[3]
            })
        };
        let (w, h) = (width as f32, height as f32);
        let apex = [c2w[0][3], c2w[1][3], c2w[2][3]];
        let corners = [
            to_world(0.0, 0.0),
            to_world(w, 0.0),
            to_world(w, h),
            to_world(0.0, h),
        ];
        for k in 0..4 {
            self.add_segment(apex, corners[k], colour);
            self.add_segment(corners[k], corners[(k + 1) % 4], colour);
        }
        // The "up" triangle: base the middle half of the top edge, tip a quarter-height above.
        let tip = to_world(0.5 * w, -0.25 * h);
        self.add_segment(to_world(0.25 * w, 0.0), tip, colour);
        self.add_segment(tip, to_world(0.75 * w, 0.0), colour);
        Ok(Frustum { apex, corners })
    }

    /// Add the world axes at `origin`: +x red, +y green, +z blue, each `length` long.
    /// Errors: a non-finite origin, `length` not finite and > 0.
    pub fn add_axes(&mut self, origin: [f32; 3], length: f32) -> Result<()> {
        check_finite("axes origin", &origin)?;
        if !(length.is_finite() && length > 0.0) {
            return Err(Error::input(format!(
                "axis length must be finite and > 0, got {length}"
            )));
        }
        let colours = [[220, 40, 40], [40, 170, 40], [40, 80, 230]];
        for (axis, colour) in colours.into_iter().enumerate() {
            let mut end = origin;
            end[axis] += length;
            self.add_segment(origin, end, colour);
        }
        Ok(())
    }

    /// Every position: the points, then both ends of each segment.
    pub fn positions(&self) -> impl Iterator<Item = [f32; 3]> + '_ {
        self.points
            .iter()
            .map(|p| p.0)
            .chain(self.segments.iter().flat_map(|s| [s.0, s.1]))
    }

    /// The axis-aligned bounding box `(min, max)` of every position, `None` when empty.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        self.positions().fold(None, |acc, p| match acc {
            None => Some((p, p)),
            Some((lo, hi)) => Some((
                [0, 1, 2].map(|i| lo[i].min(p[i])),
                [0, 1, 2].map(|i| hi[i].max(p[i])),
            )),
        })
    }

    /// Number of PLY vertices: `points + 2 * segments`.
    pub fn vertex_count(&self) -> usize {
        self.points.len() + 2 * self.segments.len()
    }

    /// Checks that every position is finite; the first that is not, as an error naming it
    /// (e.g. `point 3 is not finite: [NaN, 0.0, 1.0]`).
    pub fn check_all_finite(&self) -> Result<()> {
        for (i, (p, _)) in self.points.iter().enumerate() {
            check_finite(&format!("point {i}"), p)?;
        }
        for (i, (a, b, _)) in self.segments.iter().enumerate() {
            check_finite(&format!("segment {i} start"), a)?;
            check_finite(&format!("segment {i} end"), b)?;
        }
        Ok(())
    }
}

fn check_finite(what: &str, values: &[f32]) -> Result<()> {
    if values.iter().any(|v| !v.is_finite()) {
        return Err(Error::input(format!("{what} is not finite: {values:?}")));
    }
    Ok(())
}

/// The PLY encoding: binary (compact, exact) or ASCII (readable). Both hold the same elements.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum PlyFormat {
    /// `format binary_little_endian 1.0`: 15 bytes a vertex, 11 bytes an edge.
    #[default]
    BinaryLittleEndian,
    /// `format ascii 1.0`: one line per vertex (`x y z r g b`) and per edge (`v1 v2 r g b`);
    /// coordinates in Rust's shortest round-trip form.
    Ascii,
}

/// Encode `geometry` as a PLY file.
///
/// The file layout ([`PlyFormat::BinaryLittleEndian`] by default for compactness, or
/// [`PlyFormat::Ascii`] to read by eye):
///
/// ```text
/// ply
/// format binary_little_endian 1.0        (or: format ascii 1.0)
/// comment nerf-rs geometry: P points, S segments
/// element vertex N                       N = P + 2 S
/// property float x
/// property float y
/// property float z
/// property uchar red
/// property uchar green
/// property uchar blue
/// element edge S
/// property int vertex1
/// property int vertex2
/// property uchar red
/// property uchar green
/// property uchar blue
/// end_header
/// ```
///
/// Vertices `0..P` are the points in order; segment `k` has its own two vertices `P + 2k` and
/// `P + 2k + 1` (with the segment's colour) and edge `k` joins them. Readers that do not know
/// edge colours ignore them.
///
/// Errors: a NaN or infinite coordinate, or more than `i32::MAX` vertices.
///
/// ```
/// let mut g = formats::Geometry::new();
/// g.add_point([1.0, 2.0, 3.0], [255, 0, 0]);
/// g.add_segment([0.0; 3], [0.0, 0.0, 1.0], [0, 0, 255]);
/// let text = String::from_utf8(formats::ply_bytes(&g, formats::PlyFormat::Ascii).unwrap()).unwrap();
/// assert!(text.contains("element vertex 3\n"));
/// assert!(text.ends_with("1 2 3 255 0 0\n0 0 0 0 0 255\n0 0 1 0 0 255\n1 2 0 0 255\n"));
/// ```
pub fn ply_bytes(geometry: &Geometry, format: PlyFormat) -> Result<Vec<u8>> {
    geometry.check_all_finite()?;
    let vertices = geometry.vertex_count();
    let edges = geometry.segments.len();
    if vertices > i32::MAX as usize {
        return Err(Error::input(format!(
            "{vertices} vertices do not fit the PLY edge indices (int32)"
        )));
    }
    let format_line = match format {
        PlyFormat::BinaryLittleEndian => "binary_little_endian 1.0",
        PlyFormat::Ascii => "ascii 1.0",
    };
    let mut header = String::new();
    let _ = write!(
        header,
        "ply\nformat {format_line}\ncomment nerf-rs geometry: {} points, {edges} segments\n\
         element vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         element edge {edges}\nproperty int vertex1\nproperty int vertex2\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        geometry.points.len()
    );
    let vertex_list = geometry.points.iter().copied().chain(
        geometry
            .segments
            .iter()
            .flat_map(|&(a, b, colour)| [(a, colour), (b, colour)]),
    );
    let first_edge_vertex = geometry.points.len();
    let edge_list = geometry.segments.iter().enumerate().map(|(k, s)| {
        let v1 = (first_edge_vertex + 2 * k) as i32;
        (v1, v1 + 1, s.2)
    });
    let mut bytes = header.into_bytes();
    match format {
        PlyFormat::BinaryLittleEndian => {
            bytes.reserve(15 * vertices + 11 * edges);
            for (p, c) in vertex_list {
                for v in p {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
                bytes.extend_from_slice(&c);
            }
            for (v1, v2, c) in edge_list {
                bytes.extend_from_slice(&v1.to_le_bytes());
                bytes.extend_from_slice(&v2.to_le_bytes());
                bytes.extend_from_slice(&c);
            }
        }
        PlyFormat::Ascii => {
            let mut body = String::with_capacity(32 * vertices + 20 * edges);
            for (p, c) in vertex_list {
                let _ = writeln!(
                    body,
                    "{} {} {} {} {} {}",
                    p[0], p[1], p[2], c[0], c[1], c[2]
                );
            }
            for (v1, v2, c) in edge_list {
                let _ = writeln!(body, "{v1} {v2} {} {} {}", c[0], c[1], c[2]);
            }
            bytes.extend_from_slice(body.as_bytes());
        }
    }
    Ok(bytes)
}

/// Write `geometry` as a PLY file at `path`, atomically (see [`ply_bytes`] and
/// [`write_atomic`](crate::write_atomic)). On an error nothing is written.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let mut g = formats::Geometry::new();
/// g.add_axes([0.0; 3], 1.0).unwrap();
/// formats::write_ply(dir.path().join("cameras.ply"), &g, formats::PlyFormat::default()).unwrap();
/// let bytes = std::fs::read(dir.path().join("cameras.ply")).unwrap();
/// assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
/// ```
pub fn write_ply(path: impl AsRef<Path>, geometry: &Geometry, format: PlyFormat) -> Result<()> {
    let path = path.as_ref();
    let bytes = ply_bytes(geometry, format).map_err(|e| e.at(path))?;
    write_atomic(path, &bytes)
}
