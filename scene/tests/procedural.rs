//! The built-in procedural scene: exact depth, consistent masks, camera layout, anti-aliasing,
//! determinism and refused options.

use camera::{image_rays, Intrinsics, Pose};
use scene::{
    procedural_scene, AnalyticScene, Background, Error, ProceduralOptions, ProceduralScene, Shape,
};

/// A small scene for the fast tests: 32x32, 12 train and 4 val views, 6 test poses, 3x3 rays.
fn small() -> ProceduralScene {
    procedural_scene(&ProceduralOptions {
        width: 32,
        height: 32,
        train_views: 12,
        val_views: 4,
        test_views: 6,
        ..Default::default()
    })
    .unwrap()
}

fn norm(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Signed distance from `p` to the solid, written independently of the crate's ray tracer
/// (Inigo Quilez's box and capped-cylinder formulas), in f64.
fn sdf(shape: &Shape, p: [f32; 3]) -> f64 {
    let p = p.map(f64::from);
    let outside_inside = |q: &[f64]| {
        let out: f64 = q.iter().map(|x| x.max(0.0).powi(2)).sum::<f64>().sqrt();
        let inside = q.iter().cloned().fold(f64::NEG_INFINITY, f64::max).min(0.0);
        out + inside
    };
    match *shape {
        Shape::Sphere { center, radius } => {
            let d: [f64; 3] = std::array::from_fn(|i| p[i] - f64::from(center[i]));
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - f64::from(radius)
        }
        Shape::Cuboid {
            center,
            half_extents,
            yaw,
        } => {
            let d: [f64; 3] = std::array::from_fn(|i| p[i] - f64::from(center[i]));
            let (s, c) = f64::from(yaw).sin_cos();
            let local = [c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]];
            let q: Vec<f64> = (0..3)
                .map(|i| local[i].abs() - f64::from(half_extents[i]))
                .collect();
            outside_inside(&q)
        }
        Shape::Cylinder {
            center,
            radius,
            half_height,
        } => {
            let d: [f64; 3] = std::array::from_fn(|i| p[i] - f64::from(center[i]));
            let q = [
                (d[0] * d[0] + d[1] * d[1]).sqrt() - f64::from(radius),
                d[2].abs() - f64::from(half_height),
            ];
            outside_inside(&q)
        }
    }
}

fn scene_sdf(scene: &AnalyticScene, p: [f32; 3]) -> f64 {
    scene
        .objects()
        .iter()
        .map(|o| sdf(&o.shape, p))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn centre_pixel_depth_is_camera_distance_minus_radius() {
    // The red sphere: centre c = (0.35, -0.25, -0.1), radius 0.4. A camera 3 above its centre,
    // eye = (0.35, -0.25, 2.9), looks straight down at it. With an odd 33x33 image the centre
    // pixel (16, 16) has its centre (16.5, 16.5) = (cx, cy), so its ray is the optical axis
    // (0, 0, -1), and it meets the sphere's top (0.35, -0.25, 0.3) at t = |eye - c| - r
    // = 3 - 0.4 = 2.6. Nothing else is in the way (the yellow sphere's axis is 0.84 away).
    let scene = AnalyticScene::builtin();
    let k = Intrinsics::from_fov_x(40f32.to_radians(), 33, 33).unwrap();
    let eye = [0.35, -0.25, 2.9];
    let pose = Pose::look_at(eye, [0.35, -0.25, -0.1], [0.0, 1.0, 0.0]).unwrap();
    let r = scene.render(&k, &pose, 3).unwrap();
    let centre = 16 * 33 + 16;
    assert!((r.depth[centre] - 2.6).abs() < 1e-5, "{}", r.depth[centre]);
    assert_eq!(r.coverage[centre], 1.0);

    // Its colour: the normal at the top is +z, l = (-0.3, -0.5, 0.8) / |.| with
    // |.| = sqrt(0.09 + 0.25 + 0.64) = sqrt(0.98) = 0.98995, so n . l = 0.8 / 0.98995 = 0.80812
    // and the shade factor is 0.3 + 0.7 * 0.80812 = 0.86569. The 3x3 sub-rays all hit the
    // sphere's cap, within 1/3 px of the axis (about 0.01 rad off it), so the pixel is within
    // about 1e-3 of albedo * 0.86569 = (0.73583, 0.17314, 0.12985).
    let want = [0.85 * 0.86569, 0.20 * 0.86569, 0.15 * 0.86569];
    for ch in 0..3 {
        let got = r.rgb[3 * centre + ch];
        assert!(
            (got - want[ch]).abs() < 2e-3,
            "channel {ch}: {got} vs {}",
            want[ch]
        );
    }
}

#[test]
fn ground_ray_depth_and_shade_by_hand() {
    // From (0, -0.8, 3) straight down: (0, -0.8) is 0.65 from the red sphere's axis
    // (sqrt(0.35^2 + 0.55^2) = 0.652 > 0.4) and far from the box, so the ray meets the ground
    // disk's top z = -0.5 at t = 3.5 with normal +z: shade = (0.7, 0.7, 0.65) * 0.86569
    // = (0.60598, 0.60598, 0.56270).
    let scene = AnalyticScene::builtin();
    let hit = scene.intersect([0.0, -0.8, 3.0], [0.0, 0.0, -1.0]).unwrap();
    assert_eq!(scene.objects()[hit.object].name, "ground");
    assert!((hit.t - 3.5).abs() < 1e-6);
    assert_eq!(hit.normal, [0.0, 0.0, 1.0]);
    let c = scene.shade(&hit);
    for (got, want) in c.iter().zip([0.60598, 0.60598, 0.56270]) {
        assert!((got - want).abs() < 1e-4, "{got} vs {want}");
    }
    // A ray that passes beside everything is black.
    assert!(scene.intersect([0.0, 0.0, 3.0], [1.0, 0.0, 0.0]).is_none());
    assert_eq!(scene.radiance([0.0, 0.0, 3.0], [1.0, 0.0, 0.0]), [0.0; 3]);
}

#[test]
fn depth_is_the_distance_to_the_first_surface_along_the_centre_ray() {
    // Independently of the tracer: p = o + t d must lie on a surface (|sdf| ~ 0), at
    // |p - o| = t, and every point before it on the ray must be outside all solids; rays that
    // miss stay outside all solids up to t = 10.
    let s = small();
    let (split, scene) = (&s.dataset.train, &s.scene);
    let np = split.pixels_per_image();
    let (mut hits, mut misses) = (0, 0);
    for view in [0, 5, 11] {
        let rays = image_rays(split.intrinsics(), &split.poses()[view]);
        for i in (0..np).step_by(3) {
            let (o, d) = (rays.origin(i), rays.direction(i));
            let t = s.train_depth[view * np + i];
            let at = |t: f32| [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
            let end = if t.is_finite() { t - 2e-3 } else { 10.0 };
            let mut u = 0.0;
            while u < end {
                assert!(
                    scene_sdf(scene, at(u)) > 0.0,
                    "view {view} pixel {i}: inside at {u}"
                );
                u += 5e-3;
            }
            if t.is_finite() {
                let p = at(t);
                let dist = norm([p[0] - o[0], p[1] - o[1], p[2] - o[2]]);
                assert!((dist - t).abs() < 1e-5 * t, "{dist} vs {t}");
                let on = scene_sdf(scene, p);
                assert!(
                    on.abs() < 1e-4,
                    "view {view} pixel {i}: sdf {on} at the hit"
                );
                assert!((s.dataset.near..s.dataset.far).contains(&t));
                hits += 1;
            } else {
                misses += 1;
            }
        }
    }
    // About a quarter of the pixels see an object (the disk spans 2 of the 2.9 units across).
    assert!(hits > 200 && misses > 300, "hits {hits}, misses {misses}");
}

#[test]
fn depth_mask_agrees_with_colour_and_coverage() {
    let s = small();
    let check = |rgb: &[f32], depth: &[f32], cov: &[f32]| {
        assert_eq!(rgb.len(), 3 * depth.len());
        assert_eq!(cov.len(), depth.len());
        for (i, (&d, &a)) in depth.iter().zip(cov).enumerate() {
            let c = &rgb[3 * i..3 * i + 3];
            if a == 0.0 {
                // No sub-ray hit: black, and the centre ray missed too.
                assert_eq!(c, [0.0; 3], "pixel {i}");
                assert_eq!(d, f32::INFINITY, "pixel {i}");
            }
            if d.is_finite() {
                // With 3x3 rays the centre one is a sub-ray, so at least 1/9 hit; every
                // albedo channel is > 0 and ambient is 0.3, so the colour is > 0.
                assert!(a >= 1.0 / 9.0 - 1e-6, "pixel {i}: coverage {a}");
                assert!(c.iter().all(|&x| x > 0.0), "pixel {i}: {c:?}");
            } else {
                assert_eq!(d, f32::INFINITY);
            }
            if a == 1.0 {
                assert!(d.is_finite(), "pixel {i} fully covered but centre missed");
            }
        }
    };
    check(s.dataset.train.images(), &s.train_depth, &s.train_coverage);
    let val = s.dataset.val.as_ref().unwrap();
    check(val.images(), &s.val_depth, &s.val_coverage);
    // Every view shows both objects and background.
    let np = s.dataset.train.pixels_per_image();
    for d in s.train_depth.chunks(np) {
        let hit = d.iter().filter(|t| t.is_finite()).count();
        assert!(
            hit > np / 5 && hit < np * 9 / 10,
            "{hit} of {np} pixels hit"
        );
    }
}

#[test]
fn every_pose_is_rigid_on_the_sphere_and_looks_at_the_origin() {
    let s = small();
    let val = s.dataset.val.as_ref().unwrap();
    let all = s
        .dataset
        .train
        .poses()
        .iter()
        .chain(val.poses())
        .chain(&s.dataset.test_poses);
    let (min_el, max_el) = (
        10f32.to_radians().sin() * 4.0,
        70f32.to_radians().sin() * 4.0,
    );
    for (i, p) in all.enumerate() {
        let r = p.rotation();
        for a in 0..3 {
            for b in 0..3 {
                let dot: f32 = (0..3).map(|k| r[k][a] * r[k][b]).sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!(
                    (dot - want).abs() < 1e-5,
                    "pose {i}: R^T R [{a}][{b}] = {dot}"
                );
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        assert!((det - 1.0).abs() < 1e-5, "pose {i}: det {det}");
        let o = p.origin();
        assert!((norm(o) - 4.0).abs() < 1e-5, "pose {i}: radius {}", norm(o));
        assert!(
            o[2] >= min_el - 1e-4 && o[2] <= max_el + 1e-4,
            "pose {i}: z {}",
            o[2]
        );
        let f = p.forward();
        for k in 0..3 {
            assert!(
                (f[k] + o[k] / 4.0).abs() < 1e-5,
                "pose {i} does not look at the origin"
            );
        }
        // Image "down" points down the world: camera +y has a negative world z.
        assert!(p.down()[2] < 0.0, "pose {i} is upside down");
    }
    // The test orbit: 30 degrees up, z = 4 sin 30 = 2, evenly spaced, first on +x.
    let t = &s.dataset.test_poses;
    assert_eq!(t.len(), 6);
    assert!(t.iter().all(|p| (p.origin()[2] - 2.0).abs() < 1e-5));
    assert!((t[0].origin()[0] - 4.0 * 30f32.to_radians().cos()).abs() < 1e-5);
}

#[test]
fn val_poses_differ_from_train_poses() {
    // Default counts: 100 train and 10 val cameras on one 110-point spiral.
    let (train, val) = scene::procedural_poses(100, 10).unwrap();
    assert_eq!((train.len(), val.len()), (100, 10));
    let dist = |a: &Pose, b: &Pose| {
        let (p, q) = (a.origin(), b.origin());
        norm([p[0] - q[0], p[1] - q[1], p[2] - q[2]])
    };
    let mut closest = f32::INFINITY;
    for v in &val {
        for t in &train {
            closest = closest.min(dist(v, t));
        }
    }
    // The spiral spreads 110 points over a band of area 2 pi 4^2 (sin 70 - sin 10) = 70.99,
    // 0.645 each (spacing ~ 0.8); the nearest train camera to any val one is well apart.
    assert!(
        closest > 0.3,
        "a val camera is {closest} from a train camera"
    );
    let mut closest_train = f32::INFINITY;
    for (i, a) in train.iter().enumerate() {
        for b in &train[i + 1..] {
            closest_train = closest_train.min(dist(a, b));
        }
    }
    assert!(
        closest_train > 0.3,
        "two train cameras are {closest_train} apart"
    );
    // Val views are spread over the elevations: both low (< 30 deg) and high (> 50 deg) ones.
    let el = |p: &Pose| (p.origin()[2] / 4.0).asin().to_degrees();
    assert!(val.iter().any(|p| el(p) < 30.0) && val.iter().any(|p| el(p) > 50.0));
}

#[test]
fn colours_are_finite_and_in_unit_interval() {
    let s = small();
    let val = s.dataset.val.as_ref().unwrap();
    for &c in s.dataset.train.images().iter().chain(val.images()) {
        assert!(c.is_finite() && (0.0..=1.0).contains(&c), "{c}");
    }
    for &a in s.train_coverage.iter().chain(&s.val_coverage) {
        assert!((0.0..=1.0).contains(&a));
    }
    // Not a flat image: the colours span a real range.
    let max = s.dataset.train.images().iter().cloned().fold(0.0, f32::max);
    assert!(max > 0.6, "{max}");
}

#[test]
fn antialiasing_averages_sub_pixel_rays_at_edges() {
    let scene = AnalyticScene::builtin();
    let k = Intrinsics::from_fov_x(40f32.to_radians(), 24, 24).unwrap();
    let pose = Pose::orbit(4.0, 30f32.to_radians(), 1, [0.0; 3], [0.0, 0.0, 1.0]).unwrap()[0];
    let aa = scene.render(&k, &pose, 3).unwrap();
    let hard = scene.render(&k, &pose, 1).unwrap();
    // Without supersampling coverage is 0 or 1; with it, edge pixels are partly covered.
    assert!(hard.coverage.iter().all(|&a| a == 0.0 || a == 1.0));
    let edges: Vec<usize> = (0..aa.coverage.len())
        .filter(|&i| aa.coverage[i] > 0.0 && aa.coverage[i] < 1.0)
        .collect();
    assert!(edges.len() > 10, "{} edge pixels", edges.len());
    // The same centre rays give the same depth at any supersampling.
    assert_eq!(aa.depth, hard.depth);
    // An edge pixel is the mean radiance of its 9 sub-pixel rays, recomputed here.
    for &i in &edges {
        let (u, v) = ((i % 24) as f32, (i / 24) as f32);
        let mut uv = Vec::new();
        for j in 0..3 {
            for a in 0..3 {
                uv.push(u + (a as f32 + 0.5) / 3.0);
                uv.push(v + (j as f32 + 0.5) / 3.0);
            }
        }
        let rays = camera::pixel_to_ray(&k, &pose, &uv).unwrap();
        let (mut want, mut brightest) = ([0.0f32; 3], [0.0f32; 3]);
        for r in 0..9 {
            let c = scene.radiance(rays.origin(r), rays.direction(r));
            for ch in 0..3 {
                want[ch] += c[ch] / 9.0;
                brightest[ch] = brightest[ch].max(c[ch]);
            }
        }
        for ch in 0..3 {
            assert!((aa.rgb[3 * i + ch] - want[ch]).abs() < 1e-6);
        }
        // Intermediate: strictly between the black background and the brightest sub-ray
        // (a hard edge would give one or the other).
        let c = &aa.rgb[3 * i..3 * i + 3];
        assert!(
            (0..3).all(|ch| c[ch] > 0.0 && c[ch] < brightest[ch]),
            "{c:?}"
        );
    }
}

#[test]
fn rendering_is_deterministic() {
    let (a, b) = (small(), small());
    assert_eq!(a, b);
    let pose = a.dataset.test_poses[2];
    assert_eq!(a.render(&pose).unwrap(), b.render(&pose).unwrap());
}

#[test]
fn dataset_has_the_documented_shape() {
    let s = small();
    let d = &s.dataset;
    assert_eq!((d.near, d.far, d.background), (2.0, 6.0, Background::Black));
    assert_eq!(
        (d.train.len(), d.train.width(), d.train.height()),
        (12, 32, 32)
    );
    let val = d.val.as_ref().unwrap();
    assert_eq!(val.len(), 4);
    assert_eq!(s.train_depth.len(), 12 * 32 * 32);
    assert_eq!(s.val_depth.len(), 4 * 32 * 32);
    // 40 degrees across 32 px: f = 16 / tan 20 = 16 / 0.36397 = 43.96.
    assert!((d.train.intrinsics().fx() - 43.959).abs() < 1e-2);
    // Every object lies inside [-1, 1]^3, and depths inside [near, far].
    let (lo, hi) = s.scene.bounds();
    assert!(
        lo.iter().chain(&hi).all(|x| x.abs() <= 1.0),
        "{lo:?} {hi:?}"
    );
    assert!(s.scene.objects().len() >= 4);
    // A test-orbit render has the dataset's size.
    let r = s.render(&d.test_poses[0]).unwrap();
    assert_eq!((r.rgb.len(), r.depth.len()), (32 * 32 * 3, 32 * 32));
    // No val views: val is None.
    let none = procedural_scene(&ProceduralOptions {
        width: 8,
        height: 8,
        train_views: 2,
        val_views: 0,
        test_views: 0,
        ..Default::default()
    })
    .unwrap();
    assert!(none.dataset.val.is_none() && none.val_depth.is_empty());
    assert!(none.dataset.test_poses.is_empty());
}

#[test]
fn bad_options_are_refused() {
    let bad = |o: ProceduralOptions| procedural_scene(&o).unwrap_err();
    let base = ProceduralOptions {
        width: 8,
        height: 8,
        ..Default::default()
    };
    let e = bad(ProceduralOptions { width: 0, ..base });
    assert!(matches!(e, Error::Intrinsics { .. }), "{e}");
    assert!(e.to_string().contains("0x8"), "{e}");
    let e = bad(ProceduralOptions { fov_x: 0.0, ..base });
    assert!(matches!(e, Error::Intrinsics { .. }), "{e}");
    let e = bad(ProceduralOptions {
        supersample: 0,
        ..base
    });
    assert!(e.to_string().contains("got 0"), "{e}");
    let e = bad(ProceduralOptions {
        supersample: 17,
        ..base
    });
    assert!(e.to_string().contains("got 17"), "{e}");
    let e = bad(ProceduralOptions {
        train_views: 0,
        ..base
    });
    assert!(matches!(e, Error::EmptySplit { .. }), "{e}");
    let k = Intrinsics::from_focal(10.0, 4, 4).unwrap();
    assert!(AnalyticScene::builtin()
        .render(&k, &Pose::identity(), 0)
        .is_err());
}

#[test]
fn default_scene_has_the_documented_split_sizes() {
    // The defaults: 100 + 10 views of 64x64 (speed is measured by the bench, not here).
    let s = procedural_scene(&ProceduralOptions::default()).unwrap();
    assert_eq!(s.dataset.train.len(), 100);
    assert_eq!(s.dataset.val.as_ref().map(|v| v.len()), Some(10));
    assert_eq!(s.dataset.test_poses.len(), 40);
}
