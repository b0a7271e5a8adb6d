//! Property tests of the camera maths, named after the law they check, plus one case worked
//! by hand. Generators live in `strategies/mod.rs`.

mod strategies;

use approx::assert_abs_diff_eq;
use camera::{
    image_rays, pixel_centers, pixel_centers_to_rays, pixel_to_camera, pixel_to_ray, transform,
    Error, Intrinsics, Pose,
};
use proptest::prelude::*;
use strategies::*;

proptest! {
    #[test]
    fn project_of_pixel_to_camera_is_identity((k, uv, s) in intrinsics_uv_depth()) {
        let x_c = pixel_to_camera(&k, &uv, &s).unwrap();
        let back = k.project_points(&x_c).unwrap();
        // f32 rounding of u ~ 1e3 is ~1e-4; allow a few ulps of the largest coordinate.
        prop_assert!(max_abs_diff(&back, &uv) < 1e-3, "{back:?} vs {uv:?}");
        for (i, &d) in s.iter().enumerate() {
            prop_assert_eq!(x_c[3 * i + 2], d); // z is the depth itself
        }
    }

    #[test]
    fn ray_passes_through_unprojected_point((k, uv, s) in intrinsics_uv_depth(), c2w in pose()) {
        let rays = pixel_to_ray(&k, &c2w, &uv).unwrap();
        let x_c = pixel_to_camera(&k, &uv, &s).unwrap();
        let x_w = transform(&c2w, &x_c).unwrap();
        for i in 0..rays.len() {
            let q = [x_c[3 * i], x_c[3 * i + 1], x_c[3 * i + 2]];
            let dist = norm(q); // the distance along the ray (rotation keeps lengths)
            let p = rays.point_at(i, dist);
            let scale = dist + norm(c2w.origin()) + 1.0;
            for j in 0..3 {
                prop_assert!(
                    (p[j] - x_w[3 * i + j]).abs() < 2e-5 * scale,
                    "ray {i}: {p:?} vs {:?}", &x_w[3 * i..3 * i + 3]
                );
            }
            prop_assert_eq!(rays.origin(i), c2w.origin());
        }
    }

    #[test]
    fn ray_directions_are_unit((k, uv) in intrinsics_and_uv(), c2w in pose()) {
        let rays = pixel_to_ray(&k, &c2w, &uv).unwrap();
        for i in 0..rays.len() {
            prop_assert!((norm(rays.direction(i)) - 1.0).abs() < 2e-6);
        }
    }

    #[test]
    fn ray_directions_stay_unit_and_right_for_huge_uv((k, uv) in intrinsics_and_huge_uv(), c2w in pose()) {
        // |u - cx| / fx up to f32::MAX / 1e-3: the f32 squares overflow above ~1e19
        let rays = pixel_to_ray(&k, &c2w, &uv).unwrap();
        for i in 0..rays.len() {
            let d = rays.direction(i);
            prop_assert!(d.iter().all(|x| x.is_finite()), "direction {:?}", d);
            prop_assert!((norm(d) - 1.0).abs() < 2e-6, "direction {:?}", d);
            let want = direction_f64(&k, &c2w, uv[2 * i], uv[2 * i + 1]);
            for j in 0..3 {
                prop_assert!((d[j] as f64 - want[j]).abs() < 2e-6, "{:?} vs {:?}", d, want);
            }
        }
    }

    #[test]
    fn camera_to_world_then_world_to_camera_is_identity(c2w in pose(), x in point()) {
        let w2c = c2w.inverse();
        let back = w2c.transform_point(c2w.transform_point(x));
        prop_assert!(max_abs_diff(&back, &x) < 1e-4, "{back:?} vs {x:?}");
        let back = c2w.transform_point(w2c.transform_point(x));
        prop_assert!(max_abs_diff(&back, &x) < 1e-4);
        // pose * inverse and inverse * pose are the identity matrix.
        let id = Pose::identity().to_matrix().concat();
        for prod in [c2w * w2c, w2c * c2w] {
            prop_assert!(max_abs_diff(&prod.to_matrix().concat(), &id) < 1e-5);
        }
        let twice = w2c.inverse();
        prop_assert!(max_abs_diff(&twice.to_matrix().concat(), &c2w.to_matrix().concat()) < 1e-5);
    }

    #[test]
    fn transform_points_matches_transform_point(c2w in pose(), xs in prop::collection::vec(point(), 0..8)) {
        let flat: Vec<f32> = xs.concat();
        let out = c2w.transform_points(&flat).unwrap();
        let want: Vec<f32> = xs.iter().flat_map(|&x| c2w.transform_point(x)).collect();
        prop_assert_eq!(out, want);
        let rot = c2w.rotate_vectors(&flat).unwrap();
        let want: Vec<f32> = xs.iter().flat_map(|&x| c2w.rotate_vector(x)).collect();
        prop_assert_eq!(rot, want);
    }

    #[test]
    fn integer_pixel_ray_is_the_ray_of_its_centre(
        k in intrinsics(), c2w in pose(), a in 0.0f32..1.0, b in 0.0f32..1.0,
    ) {
        let u = ((a * k.width() as f32) as u32).min(k.width() - 1);
        let v = ((b * k.height() as f32) as u32).min(k.height() - 1);
        let int = pixel_centers_to_rays(&k, &c2w, &[u, v]).unwrap();
        let cont = pixel_to_ray(&k, &c2w, &[u as f32 + 0.5, v as f32 + 0.5]).unwrap();
        prop_assert_eq!(int, cont);
    }

    #[test]
    fn image_rays_are_the_rays_of_the_pixel_centres(
        f in 1.0f32..100.0, w in 1u32..12, h in 1u32..12, c2w in pose(),
    ) {
        let k = Intrinsics::from_focal(f, w, h).unwrap();
        let centres = pixel_centers(w, h);
        prop_assert_eq!(centres.len(), 2 * (w * h) as usize);
        // Row-major: pixel (u, v) is entry v * w + u, centred at (u + 0.5, v + 0.5).
        let (u, v) = (w - 1, h - 1);
        let i = (v * w + u) as usize;
        prop_assert_eq!(&centres[2 * i..2 * i + 2], &[u as f32 + 0.5, v as f32 + 0.5]);
        prop_assert_eq!(image_rays(&k, &c2w), pixel_to_ray(&k, &c2w, &centres).unwrap());
    }

    #[test]
    fn centre_pixel_of_odd_image_looks_along_forward(
        f in 1.0f32..2000.0, a in 0u32..500, b in 0u32..500, c2w in pose(),
    ) {
        // Width 2a + 1: cx = a + 0.5 exactly, which is the centre of pixel column a.
        let k = Intrinsics::from_focal(f, 2 * a + 1, 2 * b + 1).unwrap();
        let at_identity = pixel_centers_to_rays(&k, &Pose::identity(), &[a, b]).unwrap();
        prop_assert_eq!(at_identity.direction(0), [0.0, 0.0, 1.0]);
        let posed = pixel_centers_to_rays(&k, &c2w, &[a, b]).unwrap();
        prop_assert!(max_abs_diff(&posed.direction(0), &c2w.forward()) < 1e-6);
    }

    #[test]
    fn opengl_opencv_conversion_is_an_involution(p in pose()) {
        prop_assert_eq!(p.opengl_to_opencv().opencv_to_opengl(), p);
        prop_assert_eq!(p.opengl_to_opencv().opengl_to_opencv(), p);
    }

    #[test]
    fn opengl_to_opencv_keeps_the_view_direction(gl in pose()) {
        let cv = gl.opengl_to_opencv();
        // An OpenGL camera looks along its -z and has +y up; OpenCV looks along +z, +y down.
        prop_assert_eq!(cv.forward(), gl.rotate_vector([0.0, 0.0, -1.0]));
        prop_assert_eq!(cv.down(), gl.rotate_vector([0.0, -1.0, 0.0]));
        prop_assert_eq!(cv.right(), gl.right());
        prop_assert_eq!(cv.origin(), gl.origin());
    }

    #[test]
    fn look_at_points_the_z_axis_at_the_target(eye in point(), target in point(), up in up_vector()) {
        let view = sub(target, eye);
        let dist = norm(view);
        prop_assume!(dist > 0.1);
        let fwd = view.map(|x| x / dist);
        prop_assume!(dot(fwd, up).abs() < 0.99); // not nearly parallel
        let p = Pose::look_at(eye, target, up).unwrap();
        prop_assert!(max_abs_diff(&p.forward(), &fwd) < 1e-5);
        prop_assert_eq!(p.origin(), eye);
        // Image up (camera -y) leans towards `up`; image right is horizontal.
        prop_assert!(-dot(p.down(), up) > 0.0);
        prop_assert!(dot(p.right(), up).abs() < 1e-5);
        // The ray through the principal point hits the target.
        let k = Intrinsics::from_focal(100.0, 64, 48).unwrap();
        let ray = pixel_to_ray(&k, &p, &[32.0, 24.0]).unwrap();
        prop_assert!(max_abs_diff(&ray.point_at(0, dist), &target) < 1e-4 * (1.0 + dist));
    }

    #[test]
    fn orbit_poses_are_at_the_radius_and_elevation_and_look_at_the_target(
        radius in 0.5f32..10.0, el in -1.4f32..1.4, n in 1usize..16,
        target in point(), up in up_vector(),
    ) {
        let poses = Pose::orbit(radius, el, n, target, up).unwrap();
        prop_assert_eq!(poses.len(), n);
        for (i, p) in poses.iter().enumerate() {
            let off = sub(p.origin(), target);
            prop_assert!((norm(off) - radius).abs() < 1e-4 * (1.0 + radius), "pose {i}");
            let elevation = (dot(off, up) / norm(off)).asin();
            prop_assert!((elevation - el).abs() < 1e-3, "pose {i}: {elevation} vs {el}");
            let fwd = off.map(|x| -x / norm(off));
            prop_assert!(max_abs_diff(&p.forward(), &fwd) < 1e-4);
        }
        // Consecutive cameras are 2 pi / n apart in azimuth around `up`.
        if n >= 2 {
            let h = |p: &Pose| {
                let o = sub(p.origin(), target);
                let a = dot(o, up);
                [o[0] - a * up[0], o[1] - a * up[1], o[2] - a * up[2]]
            };
            let (a, b) = (h(&poses[0]), h(&poses[1]));
            let cos = dot(a, b) / (norm(a) * norm(b));
            let want = (std::f32::consts::TAU / n as f32).cos();
            prop_assert!((cos - want).abs() < 1e-3, "{cos} vs {want}");
        }
    }

    #[test]
    fn rigid_matrices_with_f32_noise_are_accepted(m in rigid_matrix(), noise in prop::collection::vec(-1e-5f64..1e-5, 12)) {
        let mut m = m;
        for (k, e) in noise.iter().enumerate() {
            m[k / 4][k % 4] += e;
        }
        let p = Pose::from_matrix_f64(m).unwrap();
        // Snapped to a rotation: R^T R = I to f32 rounding.
        let r = p.rotation();
        for i in 0..3 {
            for j in 0..3 {
                let d: f32 = (0..3).map(|l| r[l][i] * r[l][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                prop_assert!((d - want).abs() < 1e-6, "R^T R [{i}][{j}] = {d}");
            }
        }
        let flat: Vec<f64> = m.concat();
        prop_assert_eq!(Pose::from_slice_f64(&flat).unwrap(), p);
        prop_assert_eq!(Pose::from_slice_f64(&flat[..12]).unwrap(), p);
    }

    #[test]
    fn scaled_matrices_are_refused(m in rigid_matrix(), s in prop_oneof![0.2f64..0.99, 1.01f64..3.0]) {
        let mut m = m;
        for row in m.iter_mut().take(3) {
            for x in row.iter_mut().take(3) {
                *x *= s;
            }
        }
        let got = Pose::from_matrix_f64(m);
        prop_assert!(matches!(got, Err(Error::NotOrthonormal { .. })), "{got:?}");
    }

    #[test]
    fn sheared_matrices_are_refused(m in rigid_matrix(), i in 0usize..3, step in 1usize..3, d in 0.01f64..1.0) {
        let j = (i + step) % 3;
        let mut m = m;
        // Shear: add d times column j to column i (R S with S = I + d e_j e_i^T).
        for r in 0..3 {
            m[r][i] += d * m[r][j];
        }
        let got = Pose::from_matrix_f64(m);
        prop_assert!(matches!(got, Err(Error::NotOrthonormal { .. })), "{got:?}");
    }

    #[test]
    fn reflections_are_refused(m in rigid_matrix(), j in 0usize..3) {
        let mut m = m;
        for r in 0..3 {
            m[r][j] = -m[r][j];
        }
        let e = Pose::from_matrix_f64(m).unwrap_err();
        prop_assert!(matches!(e, Error::NotProperRotation { det } if (det + 1.0).abs() < 1e-6), "{e}");
    }

    #[test]
    fn non_finite_matrices_are_refused(m in rigid_matrix(), k in 0usize..16, bad in prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)]) {
        let mut m = m.map(|r| r.map(|x| x as f32));
        m[k / 4][k % 4] = bad;
        let e = Pose::from_matrix(m).unwrap_err();
        prop_assert!(matches!(e, Error::NonFinitePose { row, col, .. } if row == k / 4 && col == k % 4), "{e}");
    }

    #[test]
    fn non_finite_uv_is_refused((k, uv) in intrinsics_and_uv(), c2w in pose(), at in any::<prop::sample::Index>()) {
        let mut uv = uv;
        let index = at.index(uv.len());
        uv[index] = f32::NAN;
        let e = pixel_to_ray(&k, &c2w, &uv).unwrap_err();
        prop_assert!(matches!(e, Error::NonFinite { name: "uv", index: i, .. } if i == index), "{e}");
        let s = vec![1.0; uv.len() / 2];
        let got = pixel_to_camera(&k, &uv, &s);
        prop_assert!(matches!(got, Err(Error::NonFinite { .. })), "{got:?}");
    }

    #[test]
    fn scaled_intrinsics_give_the_same_rays((k, uv) in intrinsics_and_uv(), c2w in pose(), f in 0.25f32..4.0) {
        // The scaled image spans [0, f w]: the point f uv there is the point uv here.
        // A 1-pixel side scaled by < 0.5 rounds to 0 pixels and is refused.
        let Ok(ks) = k.scaled(f) else {
            prop_assert!((k.width().min(k.height()) as f32 * f).round() == 0.0);
            return Ok(());
        };
        let uv_s: Vec<f32> = uv.iter().map(|x| x * f).collect();
        let a = pixel_to_ray(&k, &c2w, &uv).unwrap();
        let b = pixel_to_ray(&ks, &c2w, &uv_s).unwrap();
        prop_assert!(max_abs_diff(&a.directions, &b.directions) < 1e-5);
    }

    #[test]
    fn fov_x_round_trips(fov in 0.05f32..3.0, w in 1u32..4096, h in 1u32..4096) {
        let k = Intrinsics::from_fov_x(fov, w, h).unwrap();
        prop_assert!((k.fov_x() - fov).abs() < 1e-5);
        prop_assert_eq!((k.cx(), k.cy()), (w as f32 / 2.0, h as f32 / 2.0));
    }
}

/// f = 100, 200x100 image, camera at t = (1, 2, 3) looking along world +x with world +z up.
#[test]
fn hand_worked_pixel_to_ray_and_back() {
    // K = [[100, 0, 100], [0, 100, 50], [0, 0, 1]] (cx = 200 / 2, cy = 100 / 2).
    let k = Intrinsics::from_focal(100.0, 200, 100).unwrap();
    assert_eq!(
        k.matrix(),
        [[100.0, 0.0, 100.0], [0.0, 100.0, 50.0], [0.0, 0.0, 1.0]]
    );
    // Columns of R: camera +x (right) = world -y, camera +y (down) = world -z,
    // camera +z (forward) = world +x. det = +1 (x cross y = (0,-1,0) x (0,0,-1) = (1,0,0) = z).
    let m = [
        [0.0, 0.0, 1.0, 1.0],
        [-1.0, 0.0, 0.0, 2.0],
        [0.0, -1.0, 0.0, 3.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let c2w = Pose::from_matrix(m).unwrap();
    assert_eq!(c2w.to_matrix(), m);
    // look_at from the same eye towards (5, 2, 3) with up +z builds the same pose:
    // z = (1,0,0); x = z x up = (1,0,0) x (0,0,1) = (0,-1,0); y = z x x = (0,0,-1).
    assert_eq!(
        Pose::look_at([1.0, 2.0, 3.0], [5.0, 2.0, 3.0], [0.0, 0.0, 1.0]).unwrap(),
        c2w
    );

    // uv = (150, 25), s = 2:
    // x_c = ((150 - 100) / 100 * 2, (25 - 50) / 100 * 2, 2) = (1, -0.5, 2).
    let x_c = pixel_to_camera(&k, &[150.0, 25.0], &[2.0]).unwrap();
    assert_eq!(x_c, vec![1.0, -0.5, 2.0]);
    // x_w = R x_c + t = (2, -1, 0.5) + (1, 2, 3) = (3, 1, 3.5).
    let x_w = transform(&c2w, &x_c).unwrap();
    assert_eq!(x_w, vec![3.0, 1.0, 3.5]);
    // Back: w2c(x_w) = x_c, project = (100 * 1 / 2 + 100, 100 * -0.5 / 2 + 50) = (150, 25).
    let back = c2w.inverse().transform_point([3.0, 1.0, 3.5]);
    assert_eq!(back, [1.0, -0.5, 2.0]);
    assert_eq!(k.project(back).unwrap(), [150.0, 25.0]);

    // Ray: camera direction (0.5, -0.25, 1), world R (0.5, -0.25, 1) = (1, -0.5, 0.25),
    // |.| = sqrt(1 + 0.25 + 0.0625) = sqrt(1.3125) = 1.1456439;
    // d = (0.8728716, -0.4364358, 0.2182179), o = (1, 2, 3).
    let rays = pixel_to_ray(&k, &c2w, &[150.0, 25.0]).unwrap();
    assert_eq!(rays.origin(0), [1.0, 2.0, 3.0]);
    let d = rays.direction(0);
    assert_abs_diff_eq!(d[0], 0.872_871_6, epsilon = 1e-6);
    assert_abs_diff_eq!(d[1], -0.436_435_8, epsilon = 1e-6);
    assert_abs_diff_eq!(d[2], 0.218_217_9, epsilon = 1e-6);
    // |x_c| = sqrt(1 + 0.25 + 4) = sqrt(5.25) = 2.2912878; o + |x_c| d = (3, 1, 3.5).
    let p = rays.point_at(0, 5.25f32.sqrt());
    for (a, b) in p.iter().zip([3.0, 1.0, 3.5]) {
        assert_abs_diff_eq!(*a, b, epsilon = 1e-6);
    }
    // Integer pixel (150, 25) is the continuous point (150.5, 25.5):
    // camera direction (0.505, -0.245, 1).
    let int = pixel_centers_to_rays(&k, &c2w, &[150, 25]).unwrap();
    let want = pixel_to_ray(&k, &c2w, &[150.5, 25.5]).unwrap();
    assert_eq!(int, want);
    let n = (0.505f32 * 0.505 + 0.245 * 0.245 + 1.0).sqrt(); // 1.1492497
    let d = int.direction(0);
    assert_abs_diff_eq!(d[0], 1.0 / n, epsilon = 1e-6); // world x = camera z
    assert_abs_diff_eq!(d[1], -0.505 / n, epsilon = 1e-6); // world y = -camera x
    assert_abs_diff_eq!(d[2], 0.245 / n, epsilon = 1e-6); // world z = -camera y
}

/// A Blender (OpenGL) camera at (0, 0, 4) with identity rotation looks down -z at the origin;
/// after conversion the OpenCV pose's +z is world -z and the image centre ray hits the origin.
#[test]
fn hand_worked_opengl_camera_above_the_origin() {
    let gl = Pose::from_matrix([
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 4.0],
        [0.0, 0.0, 0.0, 1.0],
    ])
    .unwrap();
    let cv = gl.opengl_to_opencv();
    // diag(1, -1, -1): R_cv = [[1, 0, 0], [0, -1, 0], [0, 0, -1]].
    assert_eq!(
        cv.rotation(),
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
    );
    let k = Intrinsics::from_fov_x(0.691_111_2, 800, 800).unwrap();
    let ray = pixel_to_ray(&k, &cv, &[400.0, 400.0]).unwrap();
    assert_eq!(ray.direction(0), [0.0, 0.0, -1.0]);
    assert_eq!(ray.point_at(0, 4.0), [0.0, 0.0, 0.0]);
    // Image row 0 (top) looks towards world +y (OpenGL +y is up): v = 0 is above the centre.
    let top = pixel_to_ray(&k, &cv, &[400.0, 0.0]).unwrap();
    assert!(top.direction(0)[1] > 0.0);
}

/// The lego test orbit: radius 4, 30 degrees elevation, z up, around the origin.
#[test]
fn lego_orbit_is_two_units_up() {
    // height = 4 sin 30 = 2, horizontal distance = 4 cos 30 = 3.4641016.
    let poses = Pose::orbit(4.0, 30f32.to_radians(), 40, [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    for p in &poses {
        let o = p.origin();
        assert_abs_diff_eq!(o[2], 2.0, epsilon = 1e-5);
        assert_abs_diff_eq!(o[0].hypot(o[1]), 3.464_101_6, epsilon = 1e-5);
        // Looks down at 30 degrees: forward z = -sin 30 = -0.5.
        assert_abs_diff_eq!(p.forward()[2], -0.5, epsilon = 1e-6);
    }
}

#[test]
fn bad_pose_inputs_are_refused() {
    let mut m = Pose::identity().to_matrix();
    m[3] = [0.0, 0.0, 0.1, 1.0];
    assert!(matches!(
        Pose::from_matrix(m),
        Err(Error::BadBottomRow { .. })
    ));
    assert_eq!(Pose::from_slice(&[0.0; 9]), Err(Error::BadPoseLength(9)));
    // Singular (all zero rotation): det 0.
    assert!(matches!(
        Pose::from_slice(&[0.0; 12]),
        Err(Error::NotProperRotation { .. })
    ));
    assert!(matches!(
        Pose::identity().transform_points(&[1.0, 2.0]),
        Err(Error::BadShape { .. })
    ));
    assert!(matches!(
        transform(&Pose::identity(), &[1.0, f32::NAN, 0.0]),
        Err(Error::NonFinite { index: 1, .. })
    ));
}

/// Finite uv of size 1e20 and above: `x * x` overflows f32 (1e40 > 3.4e38), which used to give
/// `inv = 1 / inf = 0`, a zero direction.
#[test]
fn huge_finite_uv_gives_unit_directions() {
    let k = Intrinsics::from_focal(1.0, 2, 2).unwrap(); // cx = cy = 1
    let half = f32::MAX / 2.0;
    let uv = [1e20, 1.0, 1.0, -1e20, half, half, -half, half, 1e20, 1e20];
    let rays = pixel_to_ray(&k, &Pose::identity(), &uv).unwrap();
    // a = (u - 1) / 1, b = (v - 1) / 1; the ray is normalize(a, b, 1)
    let s = 0.5f32.sqrt();
    let want = [
        [1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [s, s, 0.0],
        [-s, s, 0.0],
        [s, s, 0.0],
    ];
    for (i, w) in want.iter().enumerate() {
        let d = rays.direction(i);
        for j in 0..3 {
            assert_abs_diff_eq!(d[j], w[j], epsilon = 1e-6);
        }
    }
    // a tiny focal length: 1 / fx overflows f32 (fx = 1e-40 is subnormal), a finite uv still
    // gives the right unit direction
    let tiny = Intrinsics::new(1e-40, 1.0, 0.0, 0.0, 2, 2).unwrap();
    // a = 1 / 1e-40 = 1e40: the direction is (1e40, 0, 1) / 1e40 = (1, 0, 1e-40)
    let d = pixel_to_ray(&tiny, &Pose::identity(), &[1.0, 0.0])
        .unwrap()
        .direction(0);
    assert_eq!(d, [1.0, 0.0, 1e-40]);
    let d = pixel_to_ray(&tiny, &Pose::identity(), &[0.0, 0.0])
        .unwrap()
        .direction(0);
    assert_eq!(d, [0.0, 0.0, 1.0]);
}
