//! Input generators shared by the camera property tests.
#![allow(dead_code)]

use camera::{Intrinsics, Pose};
use proptest::prelude::*;

/// A rotation matrix (row-major, f64) from a random unit quaternion `(w, x, y, z)`:
/// four coordinates in [-1, 1], rejected when the norm is below 0.1, then normalised
/// ([`camera::rotation_from_quaternion`]).
pub fn rotation() -> impl Strategy<Value = [[f64; 3]; 3]> {
    [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0]
        .prop_filter("quaternion too short to normalise", |q| {
            q.iter().map(|x| x * x).sum::<f64>() > 0.01
        })
        .prop_map(|q| camera::rotation_from_quaternion(q).expect("norm > 0.1"))
}

/// A point with coordinates in [-10, 10].
pub fn point() -> impl Strategy<Value = [f32; 3]> {
    [-10.0f32..10.0, -10.0f32..10.0, -10.0f32..10.0]
}

/// A rigid 4x4 camera-to-world matrix in f64: random rotation, translation in [-10, 10]^3.
pub fn rigid_matrix() -> impl Strategy<Value = [[f64; 4]; 4]> {
    (rotation(), point()).prop_map(|(r, t)| {
        let mut m = [[0.0; 4]; 4];
        for i in 0..3 {
            m[i][..3].copy_from_slice(&r[i]);
            m[i][3] = t[i] as f64;
        }
        m[3][3] = 1.0;
        m
    })
}

/// A rigid pose, built through the checked `f32` constructor.
pub fn pose() -> impl Strategy<Value = Pose> {
    rigid_matrix().prop_map(|m| {
        Pose::from_matrix(m.map(|r| r.map(|x| x as f32))).expect("a rotation is rigid")
    })
}

/// Intrinsics: fx in [50, 2000], fy = fx * [0.8, 1.25], size 1..=1024 in each direction,
/// principal point anywhere inside the image.
pub fn intrinsics() -> impl Strategy<Value = Intrinsics> {
    (
        50.0f32..2000.0,
        0.8f32..1.25,
        1u32..=1024,
        1u32..=1024,
        0.0f32..1.0,
        0.0f32..1.0,
    )
        .prop_map(|(f, aspect, w, h, a, b)| {
            Intrinsics::new(f, f * aspect, a * w as f32, b * h as f32, w, h).unwrap()
        })
}

/// Intrinsics with 1..=16 continuous image points `uv: [n, 2]` inside the image.
pub fn intrinsics_and_uv() -> impl Strategy<Value = (Intrinsics, Vec<f32>)> {
    (
        intrinsics(),
        prop::collection::vec((0.0f32..=1.0, 0.0f32..=1.0), 1..=16),
    )
        .prop_map(|(k, fr)| {
            let uv = fr
                .iter()
                .flat_map(|&(a, b)| [a * k.width() as f32, b * k.height() as f32])
                .collect();
            (k, uv)
        })
}

/// Intrinsics, points `uv: [n, 2]` and positive depths `s: [n]` in [0.1, 100].
pub fn intrinsics_uv_depth() -> impl Strategy<Value = (Intrinsics, Vec<f32>, Vec<f32>)> {
    intrinsics_and_uv().prop_flat_map(|(k, uv)| {
        let n = uv.len() / 2;
        (
            Just(k),
            Just(uv),
            prop::collection::vec(0.1f32..100.0, n..=n),
        )
    })
}

/// A unit-ish vector (norm in [0.5, 2]) for `up` arguments.
pub fn up_vector() -> impl Strategy<Value = [f32; 3]> {
    [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0]
        .prop_filter("up too short", |v| norm(*v) > 0.2)
        .prop_map(|v| {
            let n = norm(v);
            v.map(|x| x / n)
        })
}

pub fn norm(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

pub fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Largest absolute difference of two equally long arrays.
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// A coordinate of any magnitude up to `f32::MAX / 2`, either sign: log-uniform magnitude in
/// `[1, f32::MAX / 2]` (so the overflow threshold of `x * x` near `1e19` is crossed often), or
/// one of the extremes `0`, `+-1e20`, `+-f32::MAX / 2`.
pub fn huge_coordinate() -> impl Strategy<Value = f32> {
    let half_max = f32::MAX / 2.0;
    prop_oneof![
        4 => (0.0f64..=(half_max as f64).log10(), any::<bool>()).prop_map(move |(e, neg)| {
            let m = (10f64.powf(e) as f32).min(half_max);
            if neg { -m } else { m }
        }),
        1 => prop::sample::select(vec![0.0, 1e20, -1e20, half_max, -half_max]),
    ]
}

/// Intrinsics with focal lengths from `1e-3` to `1e4` (log-uniform) and a principal point
/// anywhere in `[-1e4, 1e4]`, with 1..=8 points `uv: [n, 2]` of any magnitude
/// ([`huge_coordinate`]).
pub fn intrinsics_and_huge_uv() -> impl Strategy<Value = (Intrinsics, Vec<f32>)> {
    (
        -3.0f32..4.0,
        -3.0f32..4.0,
        -1e4f32..1e4,
        -1e4f32..1e4,
        prop::collection::vec(huge_coordinate(), 1..=8).prop_map(|mut v| {
            if v.len() % 2 == 1 {
                v.pop();
                v.extend([1e30, -1e30]);
            }
            v
        }),
    )
        .prop_map(|(ex, ey, cx, cy, uv)| {
            let k = Intrinsics::new(10f32.powf(ex), 10f32.powf(ey), cx, cy, 64, 64).unwrap();
            (k, uv)
        })
}

/// `normalize(R K^-1 [u, v, 1])` in f64: the reference direction of `(u, v)`.
pub fn direction_f64(k: &Intrinsics, c2w: &Pose, u: f32, v: f32) -> [f64; 3] {
    let a = (u as f64 - k.cx() as f64) / k.fx() as f64;
    let b = (v as f64 - k.cy() as f64) / k.fy() as f64;
    let r = c2w.rotation();
    let w: [f64; 3] =
        std::array::from_fn(|i| r[i][0] as f64 * a + r[i][1] as f64 * b + r[i][2] as f64);
    let n = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    w.map(|x| x / n)
}
