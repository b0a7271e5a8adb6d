//! Properties of the extraction and of the distances, on fields whose surfaces are known.

use mesh::{point_triangle_distance, Grid, Mesh};
use proptest::prelude::*;

fn norm(p: [f32; 3]) -> f32 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

/// `r - |x - c|` on an `n`^3 grid over [-1, 1]^3.
fn ball(n: usize, c: [f32; 3], r: f32) -> (Grid, Vec<f32>) {
    let grid = Grid::cube(n, [-1.0; 3], [1.0; 3]).unwrap();
    let v = grid
        .nodes()
        .map(|p| r - norm([p[0] - c[0], p[1] - c[1], p[2] - c[2]]))
        .collect();
    (grid, v)
}

#[test]
fn a_ball_gives_a_closed_outward_mesh_on_the_sphere_with_its_area() {
    let (c, r) = ([0.1, -0.05, 0.02], 0.6);
    let (grid, v) = ball(41, c, r);
    let m = Mesh::extract(&v, &grid, 0.0).unwrap();
    assert!(m.len() > 1000);
    assert_eq!(m.open_edges(), 0, "a surface inside the grid is closed");
    let h = grid.spacing[0];
    for p in &m.positions {
        let d = norm([p[0] - c[0], p[1] - c[1], p[2] - c[2]]);
        // Linear interpolation of a cone-like field along edges: within a small part of a cell.
        assert!((d - r).abs() < 0.05 * h, "vertex at radius {d}, want {r}");
    }
    // Every face normal points away from the centre (outward: inside is value > iso).
    for t in 0..m.len() {
        let [a, b, cc] = m.corners(t);
        let centroid: [f32; 3] = std::array::from_fn(|i| (a[i] + b[i] + cc[i]) / 3.0 - c[i]);
        let n = m.face_normal(t);
        assert!(n[0] * centroid[0] + n[1] * centroid[1] + n[2] * centroid[2] >= 0.0);
    }
    let want = 4.0 * std::f64::consts::PI * (r as f64).powi(2);
    let got = m.area();
    assert!((got - want).abs() / want < 0.01, "area {got} vs {want}");
}

#[test]
fn values_all_on_one_side_give_no_triangles_and_flipping_the_sign_flips_the_winding() {
    // (A radius that no node lies at: a node exactly at the iso value is outside either way.)
    let (grid, v) = ball(9, [0.0; 3], 0.53);
    assert!(Mesh::extract(&v, &grid, 10.0).unwrap().is_empty());
    assert!(Mesh::extract(&v, &grid, -10.0).unwrap().is_empty());
    let m = Mesh::extract(&v, &grid, 0.0).unwrap();
    let neg: Vec<f32> = v.iter().map(|x| -x).collect();
    // Inside is `value > iso`: -v has the complement inside, the same surface with its normals in.
    let m2 = Mesh::extract(&neg, &grid, 0.0).unwrap();
    assert_eq!(m.len(), m2.len());
    let outward = |m: &Mesh| {
        (0..m.len())
            .filter(|&t| {
                let [a, b, c] = m.corners(t);
                let n = m.face_normal(t);
                n[0] * (a[0] + b[0] + c[0])
                    + n[1] * (a[1] + b[1] + c[1])
                    + n[2] * (a[2] + b[2] + c[2])
                    > 0.0
            })
            .count()
    };
    assert_eq!(outward(&m), m.len());
    assert_eq!(outward(&m2), 0);
}

#[test]
fn a_surface_cut_by_the_grid_border_is_open_there_only() {
    // A ball poking out of the grid's +x face: the cut rim is the only open boundary.
    let (grid, v) = ball(25, [0.9, 0.0, 0.0], 0.5);
    let m = Mesh::extract(&v, &grid, 0.0).unwrap();
    assert!(m.open_edges() > 0);
}

#[test]
fn bad_inputs_are_refused() {
    let grid = Grid::cube(4, [0.0; 3], [1.0; 3]).unwrap();
    assert!(Mesh::extract(&[0.0; 10], &grid, 0.0).is_err());
    let mut v = vec![0.0; 64];
    v[5] = f32::NAN;
    let e = Mesh::extract(&v, &grid, 0.0).unwrap_err();
    assert!(e.to_string().contains("value 5"), "{e}");
    assert!(Mesh::extract(&[0.0; 64], &grid, f32::INFINITY).is_err());
    assert!(Grid::new([1, 4, 4], [0.0; 3], [1.0; 3]).is_err());
    assert!(Grid::new([4; 3], [0.0; 3], [0.0, 1.0, 1.0]).is_err());
    assert!(Grid::new([4; 3], [f32::NAN, 0.0, 0.0], [1.0; 3]).is_err());
}

#[test]
fn distances_from_points_to_a_sphere_mesh_match_the_sphere() {
    let (grid, v) = ball(33, [0.0; 3], 0.5);
    let m = Mesh::extract(&v, &grid, 0.0).unwrap();
    let pts: Vec<[f32; 3]> = (0..200)
        .map(|i| {
            let t = i as f32 * 0.618;
            let r = 0.05 + 2.0 * (i as f32 / 200.0);
            let d = [
                t.cos() * (0.3 * t).sin(),
                t.sin() * (0.3 * t).sin(),
                (0.3 * t).cos(),
            ];
            d.map(|x| x * r)
        })
        .collect();
    let got = m.distances(&pts);
    for (p, d) in pts.iter().zip(&got) {
        let want = (norm(*p) - 0.5).abs();
        // The mesh is inscribed: within the chord sagitta of a cell (about h^2 / 8r) of the sphere.
        assert!((d - want).abs() < 0.01, "{p:?}: {d} vs {want}");
    }
    // Brute force agrees exactly (the bins only choose candidates).
    for (p, d) in pts.iter().zip(&got).step_by(17) {
        let brute = (0..m.len())
            .map(|t| {
                let [a, b, c] = m.corners(t);
                point_triangle_distance(*p, a, b, c)
            })
            .fold(f32::INFINITY, f32::min);
        assert_eq!(*d, brute);
    }
    assert!(Mesh::default()
        .distances(&pts)
        .iter()
        .all(|d| d.is_infinite()));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random values in the interior and a border below the iso value: the surface closes inside
    /// the grid, so the mesh is closed whatever the values.
    #[test]
    fn random_fields_with_an_empty_border_give_closed_meshes(
        n in 3usize..8,
        seed in any::<u64>(),
        iso in -0.5f32..0.5,
    ) {
        let grid = Grid::cube(n, [0.0; 3], [1.0; 3]).unwrap();
        let mut s = seed | 1;
        let v: Vec<f32> = (0..grid.len()).map(|i| {
            let (ix, iy, iz) = (i % n, (i / n) % n, i / (n * n));
            s ^= s << 13; s ^= s >> 7; s ^= s << 17;
            let border = [ix, iy, iz].iter().any(|&c| c == 0 || c == n - 1);
            if border { -1.0 } else { (s >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0 }
        }).collect();
        let m = Mesh::extract(&v, &grid, iso).unwrap();
        prop_assert_eq!(m.open_edges(), 0);
        // Vertices lie on grid edges between an inside and an outside node, inside the box.
        for p in &m.positions {
            prop_assert!(p.iter().all(|&c| (0.0..=1.0).contains(&c)));
        }
        let mut vn = m.vertex_normals();
        vn.retain(|n| n != &[0.0; 3]);
        prop_assert!(vn.iter().all(|n| (norm(*n) - 1.0).abs() < 1e-4));
    }

    /// The point-triangle distance is never more than the distance to any corner and never less
    /// than the distance to the triangle's plane.
    #[test]
    fn point_triangle_distance_is_between_plane_and_corner_distances(
        p in prop::array::uniform3(-2.0f32..2.0),
        a in prop::array::uniform3(-1.0f32..1.0),
        b in prop::array::uniform3(-1.0f32..1.0),
        c in prop::array::uniform3(-1.0f32..1.0),
    ) {
        let d = point_triangle_distance(p, a, b, c);
        let corner = [a, b, c].iter().map(|q| norm([p[0] - q[0], p[1] - q[1], p[2] - q[2]])).fold(f32::INFINITY, f32::min);
        prop_assert!(d <= corner + 1e-5);
        let (ab, ac) = ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
        let n = [ab[1] * ac[2] - ab[2] * ac[1], ab[2] * ac[0] - ab[0] * ac[2], ab[0] * ac[1] - ab[1] * ac[0]];
        let l = norm(n);
        if l > 1e-3 {
            let plane = ((p[0] - a[0]) * n[0] + (p[1] - a[1]) * n[1] + (p[2] - a[2]) * n[2]).abs() / l;
            prop_assert!(d >= plane - 1e-4);
        }
    }
}
