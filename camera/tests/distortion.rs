//! Lens distortion: round trips, the identity case, a worked example and refused inputs.

mod strategies;

use approx::assert_abs_diff_eq;
use camera::{
    image_rays, image_rays_distorted, pixel_to_ray, pixel_to_ray_distorted, Distortion, Error,
    Intrinsics, Pose,
};
use proptest::prelude::*;
use strategies::*;

/// Moderate coefficients, as calibrated consumer lenses have: k1 in [-0.2, 0.2], k2 in
/// [-0.05, 0.05], p1, p2 in [-0.01, 0.01]. On |x|, |y| <= 0.5 (r^2 <= 0.5) the radial profile
/// stays increasing: 1 + 3 k1 r^2 + 5 k2 r^4 >= 1 - 0.3 - 0.0625 > 0.
fn moderate_distortion() -> impl Strategy<Value = Distortion> {
    (-0.2f32..0.2, -0.05f32..0.05, -0.01f32..0.01, -0.01f32..0.01)
        .prop_map(|(k1, k2, p1, p2)| Distortion::new(k1, k2, p1, p2).unwrap())
}

/// A normalised point of a camera whose image spans |x|, |y| <= 0.5 (a 53 degree field of view).
fn normalised_point() -> impl Strategy<Value = [f32; 2]> {
    [-0.5f32..0.5, -0.5f32..0.5]
}

proptest! {
    #[test]
    fn undistort_inverts_distort(d in moderate_distortion(), p in normalised_point()) {
        let q = d.undistort(d.distort(p)).unwrap();
        assert_abs_diff_eq!(q[0], p[0], epsilon = 2e-6);
        assert_abs_diff_eq!(q[1], p[1], epsilon = 2e-6);
    }

    #[test]
    fn distort_inverts_undistort(d in moderate_distortion(), pd in normalised_point()) {
        // Distorted points of the image region: |xd|, |yd| <= 0.5 * (1 - 0.2 * 0.5 - ...)
        // stay inside the region whose preimage exists for these coefficients.
        let pd = [pd[0] * 0.8, pd[1] * 0.8];
        let q = d.distort(d.undistort(pd).unwrap());
        assert_abs_diff_eq!(q[0], pd[0], epsilon = 2e-6);
        assert_abs_diff_eq!(q[1], pd[1], epsilon = 2e-6);
    }

    #[test]
    fn distorted_ray_passes_through_the_point_it_images(
        d in moderate_distortion(),
        c2w in pose(),
        p in normalised_point(),
        depth in 0.5f32..20.0,
    ) {
        // Camera 64x48, fx = fy = 64, principal point (32, 24): |x| <= 0.5, |y| <= 0.375.
        let k = Intrinsics::new(64.0, 64.0, 32.0, 24.0, 64, 48).unwrap();
        let p = [p[0], p[1] * 0.75];
        let x_c = [p[0] * depth, p[1] * depth, depth];
        let x_w = c2w.transform_point(x_c);
        let pd = d.distort(p);
        let uv = [k.fx() * pd[0] + k.cx(), k.fy() * pd[1] + k.cy()];
        let rays = pixel_to_ray_distorted(&k, &d, &c2w, &uv).unwrap();
        let dist = norm(x_c);
        let hit = rays.point_at(0, dist);
        for i in 0..3 {
            assert_abs_diff_eq!(hit[i], x_w[i], epsilon = 1e-4 * (1.0 + dist));
        }
        assert_abs_diff_eq!(norm(rays.direction(0)), 1.0, epsilon = 1e-6);
    }

    #[test]
    fn identity_distortion_gives_the_pinhole_rays_exactly(
        (k, uv) in intrinsics_and_uv(),
        c2w in pose(),
    ) {
        let plain = pixel_to_ray(&k, &c2w, &uv).unwrap();
        let distorted = pixel_to_ray_distorted(&k, &Distortion::NONE, &c2w, &uv).unwrap();
        prop_assert_eq!(plain, distorted);
        let zeros = Distortion::new(0.0, -0.0, 0.0, 0.0).unwrap();
        prop_assert!(zeros.is_identity());
        prop_assert_eq!(
            pixel_to_ray_distorted(&k, &zeros, &c2w, &uv).unwrap(),
            pixel_to_ray(&k, &c2w, &uv).unwrap()
        );
    }
}

#[test]
fn identity_image_rays_equal_the_pinhole_image_rays() {
    let k = Intrinsics::new(30.0, 28.0, 9.5, 7.0, 20, 15).unwrap();
    let c2w = Pose::look_at([2.0, 1.0, -3.0], [0.0; 3], [0.0, -1.0, 0.0]).unwrap();
    assert_eq!(
        image_rays_distorted(&k, &Distortion::NONE, &c2w).unwrap(),
        image_rays(&k, &c2w)
    );
}

#[test]
fn image_rays_distorted_matches_pixel_centres() {
    let k = Intrinsics::new(30.0, 28.0, 9.5, 7.0, 20, 15).unwrap();
    let d = Distortion::new(-0.1, 0.02, 0.003, -0.001).unwrap();
    let c2w = Pose::look_at([2.0, 1.0, -3.0], [0.0; 3], [0.0, -1.0, 0.0]).unwrap();
    let all = image_rays_distorted(&k, &d, &c2w).unwrap();
    let centres = camera::pixel_centers(20, 15);
    assert_eq!(all, pixel_to_ray_distorted(&k, &d, &c2w, &centres).unwrap());
    // Barrel distortion (k1 < 0) pulls pixels inwards, so the undistorted point of an off-centre
    // pixel lies further out: its ray is more oblique than the pinhole ray of the same pixel.
    let plain = image_rays(&k, &c2w);
    let corner = 0; // pixel (0, 0)
    let forward = c2w.forward();
    assert!(dot(all.direction(corner), forward) < dot(plain.direction(corner), forward));
}

#[test]
fn hand_worked_distortion_and_ray() {
    // k1 = 0.1, k2 = 0.01, p1 = 0.001, p2 = 0.002 at (x, y) = (0.5, -0.2):
    //   r2     = 0.25 + 0.04 = 0.29
    //   radial = 1 + 0.1 * 0.29 + 0.01 * 0.29^2 = 1 + 0.029 + 0.000841 = 1.029841
    //   xd = 0.5 * 1.029841 + 2 * 0.001 * 0.5 * (-0.2) + 0.002 * (0.29 + 2 * 0.25)
    //      = 0.5149205 - 0.0002 + 0.00158 = 0.5163005
    //   yd = -0.2 * 1.029841 + 0.001 * (0.29 + 2 * 0.04) + 2 * 0.002 * 0.5 * (-0.2)
    //      = -0.2059682 + 0.00037 - 0.0004 = -0.2059982
    let d = Distortion::new(0.1, 0.01, 0.001, 0.002).unwrap();
    let pd = d.distort([0.5, -0.2]);
    assert_abs_diff_eq!(pd[0], 0.516_300_5, epsilon = 1e-7);
    assert_abs_diff_eq!(pd[1], -0.205_998_2, epsilon = 1e-7);
    // fx = fy = 100, (cx, cy) = (50, 40): the pixel is (100 xd + 50, 100 yd + 40)
    // = (101.63005, 19.40018); its ray (identity pose) is normalize(0.5, -0.2, 1)
    // = (0.5, -0.2, 1) / sqrt(1.29) = (0.440225, -0.176090, 0.880451).
    let k = Intrinsics::new(100.0, 100.0, 50.0, 40.0, 100, 80).unwrap();
    let rays = pixel_to_ray_distorted(&k, &d, &Pose::identity(), &[101.630_05, 19.400_18]).unwrap();
    let want = [0.440_225, -0.176_090, 0.880_451];
    for i in 0..3 {
        assert_abs_diff_eq!(rays.direction(0)[i], want[i], epsilon = 2e-6);
    }
    assert_eq!(rays.origin(0), [0.0; 3]);
    // The pinhole ray of the same pixel is different: normalize(0.5163005, -0.2059982, 1).
    let plain = pixel_to_ray(&k, &Pose::identity(), &[101.630_05, 19.400_18]).unwrap();
    assert!((plain.direction(0)[0] - want[0]).abs() > 5e-3);
}

#[test]
fn bad_coefficients_and_points_are_refused() {
    assert_eq!(
        Distortion::new(0.0, f32::NAN, 0.0, 0.0)
            .unwrap_err()
            .to_string(),
        "distortion coefficient k2 must be finite, got NaN"
    );
    assert!(matches!(
        Distortion::new(0.0, 0.0, 0.0, f32::INFINITY),
        Err(Error::InvalidDistortion { name: "p2", .. })
    ));
    let d = Distortion::new(0.1, 0.0, 0.0, 0.0).unwrap();
    assert!(matches!(
        d.undistort([f32::NAN, 0.0]),
        Err(Error::NonFinite { .. })
    ));
    let k = Intrinsics::from_focal(10.0, 4, 4).unwrap();
    assert!(matches!(
        pixel_to_ray_distorted(&k, &d, &Pose::identity(), &[1.0, f32::INFINITY]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        pixel_to_ray_distorted(&k, &d, &Pose::identity(), &[1.0]),
        Err(Error::BadShape { .. })
    ));
}

#[test]
fn extreme_coefficients_do_not_converge_to_a_valid_point() {
    // k1 = -5: r (1 - 5 r^2) peaks at r = 1/sqrt(15) with value 0.172, so xd = 1 has no
    // preimage on the invertible branch (the only real root, r = -0.77, lies beyond the fold).
    let d = Distortion::new(-5.0, 0.0, 0.0, 0.0).unwrap();
    let err = d.undistort([1.0, 0.0]).unwrap_err();
    assert!(matches!(err, Error::UndistortFailed { .. }), "{err:?}");
    assert!(err.to_string().contains("k1 = -5"), "{err}");
    // A distorted point within the fold's peak still inverts: xd = 0.1.
    let p = d.undistort([0.1, 0.0]).unwrap();
    assert_abs_diff_eq!(d.distort(p)[0], 0.1, epsilon = 1e-7);
    assert!(p[0] > 0.1 && p[0] < 1.0 / 15f32.sqrt());
    // Huge coefficients: the image corner ray fails, as an error rather than a NaN ray.
    let d = Distortion::new(1e6, -1e9, 30.0, -40.0).unwrap();
    let k = Intrinsics::from_focal(10.0, 40, 40).unwrap();
    assert!(matches!(
        pixel_to_ray_distorted(&k, &d, &Pose::identity(), &[0.0, 0.0]),
        Err(Error::UndistortFailed { .. })
    ));
    assert!(image_rays_distorted(&k, &d, &Pose::identity()).is_err());
}
