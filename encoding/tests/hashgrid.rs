//! The hash-grid encoding: hand-worked values, its gradients against finite differences
//! (shared harness `gradcheck`), laws (exact trilinear reproduction), determinism.
//!
//! Choosing the step for dL/dx. The encoding is trilinear inside a cell, so along one axis
//! it is linear and the central difference has no truncation error; the only error is f32
//! rounding (~1e-7 per output, divided by 2h). Within `h` of a cell boundary the difference
//! straddles a kink: the harness detects and skips those coordinates, so the checks allow a
//! small skipped fraction. For dL/dparams the encoding is linear, so any step works.

mod common;

use camera::Aabb;
use encoding::{Encoding, Error, HashGrid, HashGridConfig};
use gradcheck::{assert_gradients, check, Config, Differentiable};
use proptest::prelude::*;

/// A small grid: levels of 2, 4, 8 cells a side over `[-1, 1]^3`, T = 2^6 (level 0 dense with
/// 27 entries, levels 1 and 2 hashed), F = 2; tables set to deterministic values in [-1, 1]
/// so that the gradients wrt x are of order 1 (the real init, 1e-4, would make them tiny).
fn small_grid() -> HashGrid {
    let cfg = HashGridConfig {
        levels: 3,
        log2_table_size: 6,
        features_per_level: 2,
        base_resolution: 2,
        finest_resolution: 8,
        seed: 3,
    };
    let mut g = HashGrid::new(cfg, Aabb::new([-1.0; 3], [1.0; 3]).unwrap()).unwrap();
    for (i, p) in g.params_mut().iter_mut().enumerate() {
        *p = ((i * 7919 + 13) % 2001) as f32 / 1000.0 - 1.0;
    }
    g
}

/// Deterministic points inside `[-1, 1]^3`, away from the box faces.
fn ordinary_points(rows: usize) -> Vec<f32> {
    (0..3 * rows)
        .map(|i| ((i * 37 + 11) % 97) as f32 / 55.0 - 0.88 + 0.0017 * i as f32 / rows as f32)
        .collect()
}

/// The encoding as a function of the points `x` (tables fixed).
struct WrtX {
    grid: HashGrid,
    x: Vec<f32>,
    scale: f32,
}

impl Differentiable for WrtX {
    fn name(&self) -> String {
        format!("hash grid dL/dx, {} points", self.x.len() / 3)
    }
    fn point(&self) -> Vec<f32> {
        self.x.clone()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.grid.encode(x).unwrap()
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let mut gx = vec![0.0; x.len()];
        let mut gp = vec![0.0; self.grid.num_params()];
        self.grid.backward(x, g, Some(&mut gx), &mut gp).unwrap();
        gx.iter().map(|v| v * self.scale).collect()
    }
}

/// The encoding as a function of its tables (points fixed).
struct WrtParams {
    grid: HashGrid,
    x: Vec<f32>,
}

impl Differentiable for WrtParams {
    fn name(&self) -> String {
        format!("hash grid dL/dparams, {} params", self.grid.num_params())
    }
    fn point(&self) -> Vec<f32> {
        self.grid.params().to_vec()
    }
    fn forward(&self, p: &[f32]) -> Vec<f32> {
        let mut g = self.grid.clone();
        g.params_mut().copy_from_slice(p);
        g.encode(&self.x).unwrap()
    }
    fn vjp(&self, p: &[f32], g: &[f32]) -> Vec<f32> {
        let mut grid = self.grid.clone();
        grid.params_mut().copy_from_slice(p);
        let mut gp = vec![0.0; p.len()];
        grid.backward(&self.x, g, None, &mut gp).unwrap();
        gp
    }
}

fn cfg_x() -> Config {
    Config::default().with_step(1e-3).with_tolerance(1e-3, 1e-3)
}

#[test]
fn one_level_dense_grid_by_hand() {
    // N = 1: one cell, 8 vertices, dense index x + 2y + 4z. Tables t = [1, 2, 0, 0, 0, 0, 0, 8].
    let cfg = HashGridConfig {
        levels: 1,
        log2_table_size: 4,
        features_per_level: 1,
        base_resolution: 1,
        finest_resolution: 1,
        seed: 0,
    };
    let mut g = HashGrid::new(cfg, Aabb::new([0.0; 3], [1.0; 3]).unwrap()).unwrap();
    assert!(g.level_is_dense(0));
    assert_eq!(g.num_params(), 8);
    g.params_mut()
        .copy_from_slice(&[1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 8.0]);
    // x = (0.25, 0.5, 0.75):
    //   t0 (1-x)(1-y)(1-z) = 0.75*0.5*0.25 = 0.09375
    //   t1 x(1-y)(1-z)  * 2 = 0.25*0.5*0.25*2 = 0.0625
    //   t7 x y z        * 8 = 0.25*0.5*0.75*8 = 0.75          sum 0.90625
    let x = [0.25, 0.5, 0.75];
    let y = g.encode(&x).unwrap();
    assert!((y[0] - 0.90625).abs() < 1e-6, "{y:?}");
    // d/dx = -(1-y)(1-z) t0 + (1-y)(1-z) t1 + y z t7 = -0.125 + 0.25 + 3 = 3.125
    // d/dy = -(1-x)(1-z) t0 - x(1-z) t1 + x z t7 = -0.1875 - 0.125 + 1.5 = 1.1875
    // d/dz = -(1-x)(1-y) t0 - x(1-y) t1 + x y t7 = -0.375 - 0.25 + 1 = 0.375
    let mut gx = [0.0; 3];
    let mut gp = [0.0; 8];
    g.backward(&x, &[2.0], Some(&mut gx), &mut gp).unwrap();
    let want = [6.25, 2.375, 0.75]; // times dL/dy = 2
    for a in 0..3 {
        assert!((gx[a] - want[a]).abs() < 1e-5, "{gx:?}");
    }
    // dL/dt_c = 2 * weight_c: vertex 7 (x y z) = 2 * 0.09375, vertex 0 = 2 * 0.09375 too.
    assert!((gp[7] - 0.1875).abs() < 1e-7 && (gp[0] - 0.1875).abs() < 1e-7);
    // vertex 6 = (0, 1, 1): (1-x) y z = 0.75 * 0.5 * 0.75 = 0.28125
    assert!((gp[6] - 0.5625).abs() < 1e-7, "{gp:?}");
    let total: f32 = gp.iter().sum();
    assert!((total - 2.0).abs() < 1e-6);
}

#[test]
fn box_centre_of_a_two_cell_grid_is_a_vertex() {
    // N = 2 over [-1, 1]^3: x = 0 -> u = 0.5 -> p = 1, cell 1 with fraction 0: the value is
    // the entry of vertex (1, 1, 1), dense index 1 + 3 * 1 + 9 * 1 = 13.
    let cfg = HashGridConfig {
        levels: 1,
        log2_table_size: 5,
        features_per_level: 1,
        base_resolution: 2,
        finest_resolution: 2,
        seed: 0,
    };
    let mut g = HashGrid::new(cfg, Aabb::new([-1.0; 3], [1.0; 3]).unwrap()).unwrap();
    assert_eq!(g.num_params(), 27);
    for (i, p) in g.params_mut().iter_mut().enumerate() {
        *p = i as f32;
    }
    assert_eq!(g.encode(&[0.0; 3]).unwrap(), [13.0]);
    // The corner (1, 1, 1) of the box is vertex (2, 2, 2): index 2 + 6 + 18 = 26.
    assert_eq!(g.encode(&[1.0; 3]).unwrap(), [26.0]);
    // t = x + 3y + 9z is linear in the vertex coordinates, so it is reproduced everywhere:
    // x = (0.3, -0.4, 0.9) -> p = (1.3, 0.6, 1.9) -> 1.3 + 1.8 + 17.1 = 20.2
    let y = g.encode(&[0.3, -0.4, 0.9]).unwrap();
    assert!((y[0] - 20.2).abs() < 1e-5, "{y:?}");
}

#[test]
fn hashed_level_uses_the_instant_ngp_hash() {
    // N = 8, T = 2^6: 9^3 = 729 > 64, so hashed. Vertex (1, 2, 3):
    //   2 * 2654435761 mod 2^32 = 1013904226 (low 6 bits 0b100010)
    //   3 *  805459861 mod 2^32 = 2416379583 (low 6 bits 0b111111)
    //   (1 ^ 1013904226 ^ 2416379583) mod 64 = 0b000001 ^ 0b100010 ^ 0b111111 = 28
    let cfg = HashGridConfig {
        levels: 1,
        log2_table_size: 6,
        features_per_level: 1,
        base_resolution: 8,
        finest_resolution: 8,
        seed: 0,
    };
    let mut g = HashGrid::new(cfg, Aabb::new([0.0; 3], [8.0; 3]).unwrap()).unwrap();
    assert!(!g.level_is_dense(0));
    assert_eq!(g.num_params(), 64);
    g.params_mut().fill(0.0);
    g.params_mut()[28] = 1.0;
    assert_eq!(g.encode(&[1.0, 2.0, 3.0]).unwrap(), [1.0]);
    g.params_mut()[28] = 0.0;
    g.params_mut()[29] = 1.0;
    assert_eq!(g.encode(&[1.0, 2.0, 3.0]).unwrap(), [0.0]);
}

#[test]
fn points_outside_the_box_take_the_clamped_features_and_no_gradient() {
    let g = small_grid();
    let outside = [1.7, -0.3, -5.0];
    let clamped = [1.0, -0.3, -1.0];
    assert_eq!(g.encode(&outside).unwrap(), g.encode(&clamped).unwrap());
    let go = vec![1.0; g.output_dim()];
    let mut gx = [0.0; 3];
    let mut gp = vec![0.0; g.num_params()];
    g.backward(&outside, &go, Some(&mut gx), &mut gp).unwrap();
    assert_eq!((gx[0], gx[2]), (0.0, 0.0));
    assert!(gx[1] != 0.0);
}

#[test]
fn backward_adds_into_grad_params() {
    let g = small_grid();
    let x = ordinary_points(5);
    let go: Vec<f32> = (0..5 * g.output_dim())
        .map(|i| (i % 7) as f32 - 3.0)
        .collect();
    let mut fresh = vec![0.0; g.num_params()];
    g.backward(&x, &go, None, &mut fresh).unwrap();
    assert!(fresh.iter().filter(|v| **v != 0.0).count() > 20);
    // Into a buffer that already holds other gradients: they are kept, the new ones added.
    let before: Vec<f32> = (0..g.num_params()).map(|i| (i % 5) as f32).collect();
    let mut acc = before.clone();
    g.backward(&x, &go, None, &mut acc).unwrap();
    for ((a, b), f) in acc.iter().zip(&before).zip(&fresh) {
        assert!(
            (a - (b + f)).abs() <= 1e-6 * (1.0 + a.abs()),
            "{a} vs {b} + {f}"
        );
    }
}

#[test]
fn gradient_wrt_params_at_ordinary_points() {
    // Linear in the tables: the central difference is exact up to rounding. The 6 points
    // share hashed entries (collisions), whose gradients must add.
    let piece = WrtParams {
        grid: small_grid(),
        x: ordinary_points(6),
    };
    let c = Config::default().with_tolerance(1e-4, 1e-3);
    let r = assert_gradients(&piece, &c, 0.0);
    println!("{r:?}");
    assert_eq!(r.checked, piece.grid.num_params()); // 2 * (27 + 64 + 64) = 310
    assert_eq!(r.checked, 310);
}

#[test]
fn gradient_wrt_params_on_box_faces_and_outside() {
    let piece = WrtParams {
        grid: small_grid(),
        x: vec![
            -1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 0.0, -1.0, 0.5, 0.25, -0.75, 3.0, -2.0, 0.1,
        ],
    };
    let c = Config::default().with_tolerance(1e-4, 1e-3);
    let r = assert_gradients(&piece, &c, 0.0);
    assert_eq!(r.skipped_kinks, 0);
}

#[test]
fn gradient_wrt_x_at_ordinary_points() {
    let piece = WrtX {
        grid: small_grid(),
        x: ordinary_points(16),
        scale: 1.0,
    };
    let r = assert_gradients(&piece, &cfg_x(), 0.2);
    println!("{r:?}");
    assert!(r.checked >= 40, "{r:?}");
}

#[test]
fn gradient_wrt_x_on_cell_boundaries_box_faces_and_outside() {
    // Coordinates 0, +-0.5 are cell boundaries of every level (u = 0.5, 0.25, 0.75 with N = 2, 4,
    // 8); +-1 are box faces; 1.5 and -3 are outside (clamped, slope 0). Kinks are skipped by
    // the harness; the smooth coordinates (outside, and axes off the boundaries) are checked.
    let x = vec![
        0.0, 0.0, 0.0, // every axis on a boundary
        0.5, 0.13, -0.41, // one axis on a boundary
        1.0, 0.21, -0.66, // on the +x face
        -1.0, -1.0, 0.37, // on two -faces
        1.5, -3.0, 0.29, // outside on two axes
        0.17, 2.0, 1.0, // outside, and on a face
    ];
    let piece = WrtX {
        grid: small_grid(),
        x,
        scale: 1.0,
    };
    let r = assert_gradients(&piece, &cfg_x(), 0.6);
    println!("{r:?}");
    assert!(r.skipped_kinks > 0 && r.checked >= 8, "{r:?}");
}

#[test]
fn gradient_on_a_boundary_is_the_upper_cell_slope_and_on_a_face_the_inner_slope() {
    // Inside a cell the encoding is linear along each axis, so d/dx_a at a boundary point must
    // equal d/dx_a just above it on that axis (same cells on every level), and at the +face
    // just inside. 1e-3 is far below the finest cell width 0.25.
    let g = small_grid();
    let go: Vec<f32> = (0..g.output_dim()).map(|i| 0.3 + 0.1 * i as f32).collect();
    let grad = |x: [f32; 3]| {
        let mut gx = [0.0; 3];
        let mut gp = vec![0.0; g.num_params()];
        g.backward(&x, &go, Some(&mut gx), &mut gp).unwrap();
        gx
    };
    for (p, a, nudge) in [
        ([0.0, 0.13, -0.41], 0, 1e-3),
        ([0.21, -0.5, 0.33], 1, 1e-3),
        ([0.21, 0.3, 0.5], 2, 1e-3),
        ([1.0, 0.3, 0.6], 0, -1e-3),
        ([0.2, -1.0, 0.6], 1, 1e-3),
    ] {
        let mut q = p;
        q[a] += nudge;
        let (at, near) = (grad(p)[a], grad(q)[a]);
        assert!(
            (at - near).abs() <= 1e-4 * near.abs().max(1.0),
            "{p:?} axis {a}: {at} vs {near}"
        );
    }
}

#[test]
fn a_one_percent_error_is_caught() {
    let piece = WrtX {
        grid: small_grid(),
        x: ordinary_points(8),
        scale: 1.01,
    };
    assert!(check(&piece, &cfg_x()).is_err());
}

#[test]
fn results_are_bit_identical_for_any_thread_count() {
    // 20,000 points: several forward tasks (2,048 rows) and backward blocks (8,192 rows).
    let cfg = HashGridConfig {
        levels: 8,
        log2_table_size: 12,
        features_per_level: 2,
        base_resolution: 4,
        finest_resolution: 128,
        seed: 11,
    };
    let g = HashGrid::new(cfg, Aabb::new([-2.0; 3], [2.0; 3]).unwrap()).unwrap();
    let n = 20_000;
    let x: Vec<f32> = (0..3 * n)
        .map(|i| ((i as u64 * 2_654_435_761) % 100_003) as f32 / 25_000.0 - 2.0)
        .collect();
    let go: Vec<f32> = (0..n * g.output_dim())
        .map(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0)
        .collect();
    let run = |threads: usize| {
        let (y, gx, gp) = common::encode_and_backward(&g, &x, &go, threads);
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        (bits(&y), bits(&gx), bits(&gp))
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

#[test]
fn works_as_a_trait_object() {
    let g: Box<dyn Encoding> = Box::new(small_grid());
    assert_eq!((g.input_dim(), g.output_dim()), (3, 6));
    assert_eq!(g.num_params(), 310);
    assert!(matches!(
        g.encode(&[0.0, f32::NAN, 0.0]),
        Err(Error::NonFinite { index: 1, .. })
    ));
}

/// A trilinear function `f(u) = sum_{c in {0,1}^3} a_c u_x^cx u_y^cy u_z^cz` of `u` in [0,1]^3.
fn trilinear(a: &[f32; 8], u: [f64; 3]) -> f64 {
    (0..8)
        .map(|c| {
            let mut t = a[c] as f64;
            for (d, &ud) in u.iter().enumerate() {
                if (c >> d) & 1 == 1 {
                    t *= ud;
                }
            }
            t
        })
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn interpolation_reproduces_a_trilinear_function_on_dense_levels(
        a in prop::array::uniform8(-2.0f32..2.0),
        lo in prop::array::uniform3(-3.0f32..1.0),
        ext in prop::array::uniform3(0.5f32..4.0),
        pts in prop::collection::vec(prop::array::uniform3(-0.2f64..1.2), 1..8),
        base in 1u32..4,
    ) {
        // Levels of base..=4 base cells, all dense (T = 2^14 >= 17^3 = 4913).
        let cfg = HashGridConfig {
            levels: 3,
            log2_table_size: 14,
            features_per_level: 1,
            base_resolution: base,
            finest_resolution: 4 * base,
            seed: 0,
        };
        let hi = [lo[0] + ext[0], lo[1] + ext[1], lo[2] + ext[2]];
        let mut g = HashGrid::new(cfg, Aabb::new(lo, hi).unwrap()).unwrap();
        // Each table holds f at its vertices v / N.
        for l in 0..3 {
            prop_assert!(g.level_is_dense(l));
            let n = g.level_resolution(l) as usize;
            let off = g.level_offset(l);
            let s = n + 1;
            for e in 0..s * s * s {
                let v = [e % s, (e / s) % s, e / (s * s)];
                let u = v.map(|vi| vi as f64 / n as f64);
                g.params_mut()[off + e] = trilinear(&a, u) as f32;
            }
        }
        // Points in (slightly beyond) the box: every level gives f(clamp(u)).
        let x: Vec<f32> = pts
            .iter()
            .flat_map(|u| (0..3).map(move |d| lo[d] + (u[d] as f32) * ext[d]))
            .collect();
        let y = g.encode(&x).unwrap();
        for (r, xr) in x.chunks(3).enumerate() {
            let u: [f64; 3] = std::array::from_fn(|d| {
                ((xr[d] - lo[d]) as f64 / ext[d] as f64).clamp(0.0, 1.0)
            });
            let want = trilinear(&a, u);
            for l in 0..3 {
                prop_assert!((y[3 * r + l] as f64 - want).abs() < 2e-5 * (1.0 + want.abs()) + 1e-5,
                    "level {} point {:?}: {} vs {}", l, xr, y[3 * r + l], want);
            }
        }
    }
}
