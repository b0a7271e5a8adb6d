//! The Blender lego poses and intrinsics through `camera`: every pose is rigid, the OpenGL to
//! OpenCV conversion points each camera at the object, and the focal from `camera_angle_x`
//! matches the course npz's (277.78 at 200 px, so 555.56 at the Blender 400 px).

use camera::{pixel_to_ray, Intrinsics, Pose};
use serde_json::Value;

fn load(split: &str) -> Option<Value> {
    let path = tests::data_file(
        &format!("lego_poses_{split}"),
        &format!("nerf_synthetic/lego/transforms_{split}.json"),
    )?;
    let text = std::fs::read_to_string(&path).expect("readable transforms json");
    Some(serde_json::from_str(&text).expect("valid transforms json"))
}

fn matrix(frame: &Value) -> [[f64; 4]; 4] {
    let rows = frame["transform_matrix"]
        .as_array()
        .expect("transform_matrix");
    let mut m = [[0.0; 4]; 4];
    for (i, row) in rows.iter().enumerate() {
        for (j, v) in row.as_array().expect("row").iter().enumerate() {
            m[i][j] = v.as_f64().expect("number");
        }
    }
    m
}

#[test]
fn blender_poses_are_rigid_and_look_at_the_object() {
    for split in ["train", "val"] {
        let Some(json) = load(split) else { return };
        let frames = json["frames"].as_array().expect("frames");
        assert_eq!(frames.len(), 100, "{split}: frame count");
        for (i, frame) in frames.iter().enumerate() {
            let gl = Pose::from_matrix_f64(matrix(frame))
                .unwrap_or_else(|e| panic!("{split} frame {i}: {e}"));
            let cv = gl.opengl_to_opencv();
            let o = cv.origin();
            let dist = (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt();
            // The Blender cameras sit on a sphere of radius ~4.03 around the object.
            assert!(
                (3.9..4.2).contains(&dist),
                "{split} frame {i}: distance {dist}"
            );
            // OpenCV +z is the viewing direction: it must point at the origin.
            let f = cv.forward();
            let cos = -(f[0] * o[0] + f[1] * o[1] + f[2] * o[2]) / dist;
            assert!(
                cos > 0.99,
                "{split} frame {i}: camera looks away (cos {cos})"
            );
            // Without the conversion the same matrix looks away from the object.
            let g = gl.forward();
            let cos_gl = -(g[0] * o[0] + g[1] * o[1] + g[2] * o[2]) / dist;
            assert!(
                cos_gl < -0.99,
                "{split} frame {i}: OpenGL +z should point away"
            );
        }
    }
}

#[test]
fn blender_focal_matches_the_course_npz_and_centre_rays_hit_the_object() {
    let Some(json) = load("train") else { return };
    let fov = json["camera_angle_x"].as_f64().expect("camera_angle_x") as f32;
    let k = Intrinsics::from_fov_x(fov, 400, 400).expect("intrinsics");
    // focal = 0.5 * 400 / tan(0.5 * 0.6911112) = 555.555; the npz (200 px) stores 277.778.
    assert!((k.fx() - 555.555).abs() < 0.01, "fx {}", k.fx());
    let half = k.scaled(0.5).expect("scaled");
    assert!(
        (half.fx() - 277.778).abs() < 0.01,
        "fx at 200 px {}",
        half.fx()
    );
    let frames = json["frames"].as_array().expect("frames");
    for (i, frame) in frames.iter().enumerate() {
        let c2w = Pose::from_matrix_f64(matrix(frame))
            .expect("rigid")
            .opengl_to_opencv();
        // The ray through the image centre passes close to the world origin (the object).
        let rays = pixel_to_ray(&k, &c2w, &[200.0, 200.0]).expect("ray");
        let o = rays.origin(0);
        let d = rays.direction(0);
        let t = -(o[0] * d[0] + o[1] * d[1] + o[2] * d[2]);
        let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
        let miss = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!(
            miss < 0.5,
            "frame {i}: centre ray misses the origin by {miss}"
        );
        assert!(
            (2.0..6.0).contains(&t),
            "frame {i}: closest approach at t = {t}, outside [2, 6]"
        );
    }
}
