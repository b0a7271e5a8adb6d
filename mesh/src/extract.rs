//! Marching tetrahedra over the Freudenthal split of every cube (see the crate docs).

use std::collections::HashMap;

use crate::{cross, dot, sub, Error, Grid, Mesh};

/// The 6 tetrahedra of a cube, as corner codes (bit 0: +x, bit 1: +y, bit 2: +z): the paths
/// from corner 0 to corner 7 that add the axes in each of the 6 orders.
const TETS: [[u8; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// Builds the mesh: vertices keyed by the grid edge they lie on (its two node indices,
/// smaller first), so that every triangle meeting an edge shares its vertex.
struct Builder<'a> {
    values: &'a [f32],
    grid: &'a Grid,
    iso: f32,
    vertex_of: HashMap<(u32, u32), u32>,
    mesh: Mesh,
}

impl Builder<'_> {
    fn node_position(&self, g: u32) -> [f32; 3] {
        let [nx, ny, _] = self.grid.dims;
        let g = g as usize;
        self.grid.position(g % nx, (g / nx) % ny, g / (nx * ny))
    }

    /// The vertex on the edge between nodes `a` and `b` (one inside, one outside).
    fn vertex(&mut self, a: u32, b: u32) -> u32 {
        let key = (a.min(b), a.max(b));
        if let Some(&v) = self.vertex_of.get(&key) {
            return v;
        }
        // Always interpolated from the smaller index, so the position does not depend on which
        // tetrahedron asked first.
        let (fa, fb) = (self.values[key.0 as usize], self.values[key.1 as usize]);
        let t = ((self.iso - fa) / (fb - fa)).clamp(0.0, 1.0);
        let (pa, pb) = (self.node_position(key.0), self.node_position(key.1));
        let p = std::array::from_fn(|i| pa[i] + t * (pb[i] - pa[i]));
        let v = self.mesh.positions.len() as u32;
        self.mesh.positions.push(p);
        self.vertex_of.insert(key, v);
        v
    }

    /// Adds triangle `tri`, wound so that its normal points along `out`.
    fn triangle(&mut self, mut tri: [u32; 3], out: [f32; 3]) {
        let [a, b, c] = tri.map(|v| self.mesh.positions[v as usize]);
        if dot(cross(sub(b, a), sub(c, a)), out) < 0.0 {
            tri.swap(1, 2);
        }
        self.mesh.triangles.push(tri);
    }

    /// One tetrahedron of nodes `g` (global indices).
    fn tetrahedron(&mut self, g: [u32; 4]) {
        let inside = g.map(|n| self.values[n as usize] > self.iso);
        let n_in = inside.iter().filter(|&&i| i).count();
        if n_in == 0 || n_in == 4 {
            return;
        }
        let pos = g.map(|n| self.node_position(n));
        // From the inside corners' centroid towards the outside corners'.
        let (mut cin, mut cout) = ([0.0f32; 3], [0.0f32; 3]);
        for (p, &i) in pos.iter().zip(&inside) {
            let c = if i { &mut cin } else { &mut cout };
            (0..3).for_each(|a| c[a] += p[a]);
        }
        let (ni, no) = (n_in as f32, (4 - n_in) as f32);
        let out = std::array::from_fn(|a| cout[a] / no - cin[a] / ni);
        let ins: Vec<u32> = (0..4).filter(|&k| inside[k]).map(|k| g[k]).collect();
        let outs: Vec<u32> = (0..4).filter(|&k| !inside[k]).map(|k| g[k]).collect();
        match n_in {
            1 | 3 => {
                // The lone corner and the three edges from it.
                let (lone, others) = if n_in == 1 {
                    (ins[0], &outs)
                } else {
                    (outs[0], &ins)
                };
                let tri = [0, 1, 2].map(|k| self.vertex(lone, others[k]));
                self.triangle(tri, out);
            }
            _ => {
                // Two in (a, b), two out (c, d): the quad ac, ad, bd, bc, in that cyclic order.
                let (a, b, c, d) = (ins[0], ins[1], outs[0], outs[1]);
                let q = [
                    self.vertex(a, c),
                    self.vertex(a, d),
                    self.vertex(b, d),
                    self.vertex(b, c),
                ];
                self.triangle([q[0], q[1], q[2]], out);
                self.triangle([q[0], q[2], q[3]], out);
            }
        }
    }
}

pub(crate) fn extract(values: &[f32], grid: &Grid, iso: f32) -> Result<Mesh, Error> {
    let grid = Grid::new(grid.dims, grid.origin, grid.spacing)?;
    if values.len() != grid.len() {
        return Err(Error::Values(format!(
            "{} values for a grid of {:?} = {} nodes",
            values.len(),
            grid.dims,
            grid.len()
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::Values(format!("value {i} is {}", values[i])));
    }
    if !iso.is_finite() {
        return Err(Error::Values(format!("the iso value is {iso}")));
    }
    let [nx, ny, nz] = grid.dims;
    let mut b = Builder {
        values,
        grid: &grid,
        iso,
        vertex_of: HashMap::new(),
        mesh: Mesh::default(),
    };
    for iz in 0..nz - 1 {
        for iy in 0..ny - 1 {
            for ix in 0..nx - 1 {
                let corner: [u32; 8] = std::array::from_fn(|c| {
                    grid.index(ix + (c & 1), iy + ((c >> 1) & 1), iz + ((c >> 2) & 1)) as u32
                });
                let first = values[corner[0] as usize] > iso;
                if corner.iter().all(|&n| (values[n as usize] > iso) == first) {
                    continue;
                }
                for tet in TETS {
                    b.tetrahedron(tet.map(|c| corner[c as usize]));
                }
            }
        }
    }
    Ok(b.mesh)
}
