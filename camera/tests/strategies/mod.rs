//! Input generators shared by the camera property tests.
#![allow(dead_code)]

use camera::{Intrinsics, Pose};
use proptest::prelude::*;

/// A rotation matrix (row-major, f64) from a random unit quaternion `(w, x, y, z)`:
/// four coordinates in [-1, 1], rejected when the norm is below 0.1, then normalised.
pub fn rotation() -> impl Strategy<Value = [[f64; 3]; 3]> {
    [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0]
        .prop_filter("quaternion too short to normalise", |q| {
            q.iter().map(|x| x * x).sum::<f64>() > 0.01
        })
        .prop_map(|q| {
            let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            let [w, x, y, z] = q.map(|c| c / n);
            [
                [
                    1.0 - 2.0 * (y * y + z * z),
                    2.0 * (x * y - w * z),
                    2.0 * (x * z + w * y),
                ],
                [
                    2.0 * (x * y + w * z),
                    1.0 - 2.0 * (x * x + z * z),
                    2.0 * (y * z - w * x),
                ],
                [
                    2.0 * (x * z - w * y),
                    2.0 * (y * z + w * x),
                    1.0 - 2.0 * (x * x + y * y),
                ],
            ]
        })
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
