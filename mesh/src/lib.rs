//! Triangle meshes from 3D scalar grids, and distances from points to them.
//!
//! - [`Grid`]: the nodes of a regular grid (`dims` nodes per axis from `origin`, `spacing` apart);
//!   node `(ix, iy, iz)` holds `values[(iz * ny + iy) * nx + ix]` (x fastest).
//! - [`Mesh::extract`]: the isosurface `value = iso` as triangles, by marching tetrahedra: every
//!   cube of 8 nodes is cut into the 6 tetrahedra of its Freudenthal (Kuhn) split, the 6 paths
//!   from its corner `(0, 0, 0)` to `(1, 1, 1)` along the axes in every order, and each
//!   tetrahedron contributes one triangle (one or three corners inside) or two (two inside).
//!   Neighbouring cubes cut their shared face along the same diagonal, so the mesh has no
//!   cracks; a vertex lies on a grid edge (linear interpolation of the two values) and is shared
//!   by every triangle that meets that edge, so a surface that closes inside the grid gives a
//!   closed mesh ([`Mesh::open_edges`] is 0). "Inside" is `value > iso` (for a density, the
//!   matter); every triangle is wound counter-clockwise seen from outside, so its normal
//!   `(b - a) x (c - a)` points from inside to outside. Why tetrahedra and not the 256-case cube
//!   table: no table to get wrong, no ambiguous cases, and the same surface in the limit; the
//!   price is about twice the triangles.
//! - [`Mesh::distances`]: the distance from each query point to the nearest triangle (exact
//!   point-triangle distance, candidates from a uniform grid of bins).
//!
//! ```
//! use mesh::{Grid, Mesh};
//! // The ball |x| < 0.7 on a 21^3 grid over [-1, 1]^3: value = 0.7 - |x|, iso 0.
//! let grid = Grid::cube(21, [-1.0; 3], [1.0; 3]).unwrap();
//! let values: Vec<f32> = grid.nodes().map(|p| 0.7 - (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()).collect();
//! let ball = Mesh::extract(&values, &grid, 0.0).unwrap();
//! assert_eq!(ball.open_edges(), 0);
//! let r = ball.positions.iter().map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt());
//! assert!(r.clone().all(|r| (r - 0.7).abs() < 0.02));
//! ```
#![deny(missing_docs)]

mod distance;
mod extract;

pub use distance::point_triangle_distance;

/// What was wrong with an input.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    /// A grid of fewer than 2 nodes along an axis, or a spacing that is not finite and positive.
    #[error("invalid grid: {0}")]
    Grid(String),
    /// Values that do not fit the grid, or are not finite.
    #[error("invalid values: {0}")]
    Values(String),
}

/// The nodes of a regular 3D grid: `dims[a]` nodes along axis `a`, node `i` at
/// `origin + i * spacing`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Nodes per axis (x, y, z), each >= 2.
    pub dims: [usize; 3],
    /// The position of node (0, 0, 0).
    pub origin: [f32; 3],
    /// The distance between neighbouring nodes along each axis.
    pub spacing: [f32; 3],
}

impl Grid {
    /// A grid of `dims` nodes from `origin` with `spacing`, checked.
    pub fn new(dims: [usize; 3], origin: [f32; 3], spacing: [f32; 3]) -> Result<Grid, Error> {
        if dims.iter().any(|&d| d < 2) {
            return Err(Error::Grid(format!(
                "{dims:?} nodes: at least 2 along every axis"
            )));
        }
        if dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .is_none_or(|n| n > u32::MAX as usize)
        {
            return Err(Error::Grid(format!("{dims:?} nodes: more than 2^32")));
        }
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || origin.iter().any(|o| !o.is_finite())
        {
            return Err(Error::Grid(format!(
                "origin {origin:?} and spacing {spacing:?}: finite, spacing > 0"
            )));
        }
        Ok(Grid {
            dims,
            origin,
            spacing,
        })
    }

    /// `n` nodes along each axis spanning the box `[lo, hi]` (corners included).
    pub fn cube(n: usize, lo: [f32; 3], hi: [f32; 3]) -> Result<Grid, Error> {
        let steps = n.saturating_sub(1).max(1) as f32;
        Grid::new([n; 3], lo, std::array::from_fn(|a| (hi[a] - lo[a]) / steps))
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// Whether the grid has no nodes (never, for a checked grid).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The index of node `(ix, iy, iz)` in `values`.
    pub fn index(&self, ix: usize, iy: usize, iz: usize) -> usize {
        (iz * self.dims[1] + iy) * self.dims[0] + ix
    }

    /// The position of node `(ix, iy, iz)`.
    pub fn position(&self, ix: usize, iy: usize, iz: usize) -> [f32; 3] {
        let i = [ix, iy, iz];
        std::array::from_fn(|a| self.origin[a] + i[a] as f32 * self.spacing[a])
    }

    /// Every node's position, in the order of `values`.
    pub fn nodes(&self) -> impl Iterator<Item = [f32; 3]> + '_ {
        let [nx, ny, nz] = self.dims;
        (0..nz).flat_map(move |iz| {
            (0..ny).flat_map(move |iy| (0..nx).map(move |ix| self.position(ix, iy, iz)))
        })
    }
}

/// A triangle mesh: vertex positions and triangles of vertex indices (counter-clockwise seen
/// from outside, see the crate docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Triangles: indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Mesh {
    /// The isosurface `value = iso` of `values` on `grid` (see the crate docs).
    ///
    /// Errors: `values` not `grid.len()` long, a value or `iso` that is not finite.
    pub fn extract(values: &[f32], grid: &Grid, iso: f32) -> Result<Mesh, Error> {
        extract::extract(values, grid, iso)
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether the mesh has no triangles.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The corners of triangle `t`.
    pub fn corners(&self, t: usize) -> [[f32; 3]; 3] {
        self.triangles[t].map(|v| self.positions[v as usize])
    }

    /// Triangle `t`'s normal `(b - a) x (c - a)` (length: twice its area).
    pub fn face_normal(&self, t: usize) -> [f32; 3] {
        let [a, b, c] = self.corners(t);
        cross(sub(b, a), sub(c, a))
    }

    /// Total area.
    pub fn area(&self) -> f64 {
        (0..self.len())
            .map(|t| {
                let n = self.face_normal(t);
                0.5 * (dot(n, n) as f64).sqrt()
            })
            .sum()
    }

    /// Unit vertex normals: the area-weighted sum of the adjacent faces' normals, normalised
    /// (`[0, 0, 0]` for a vertex whose faces have no area).
    pub fn vertex_normals(&self) -> Vec<[f32; 3]> {
        let mut acc = vec![[0.0f32; 3]; self.positions.len()];
        for (t, tri) in self.triangles.iter().enumerate() {
            let n = self.face_normal(t);
            for &v in tri {
                let a = &mut acc[v as usize];
                (0..3).for_each(|i| a[i] += n[i]);
            }
        }
        for a in &mut acc {
            let l = dot(*a, *a).sqrt();
            if l > 0.0 {
                *a = a.map(|x| x / l);
            }
        }
        acc
    }

    /// Edges that belong to exactly one triangle (0 for a closed surface).
    pub fn open_edges(&self) -> usize {
        let mut edges: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        edges.sort_unstable();
        let mut open = 0;
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j] == edges[i] {
                j += 1;
            }
            open += usize::from(j - i == 1);
            i = j;
        }
        open
    }

    /// The smallest box holding every vertex (`None` for a mesh without vertices).
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), p| {
            (
                std::array::from_fn(|a| lo[a].min(p[a])),
                std::array::from_fn(|a| hi[a].max(p[a])),
            )
        }))
    }

    /// The distance from each of `points` to the nearest point of the mesh (in parallel;
    /// `f32::INFINITY` for every point when the mesh has no triangles).
    pub fn distances(&self, points: &[[f32; 3]]) -> Vec<f32> {
        distance::Bins::new(self).distances(points)
    }
}
