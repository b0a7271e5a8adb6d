//! The COLMAP loader: written models of known cameras and points give rays that meet at the
//! points (binary and text alike), photos at another scale, refusals, and the real capture.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use scene::{
    load, load_colmap, CameraModel, ColmapCamera, ColmapImage, ColmapModel, ColmapPoint, Error,
    LoadOptions,
};

/// COLMAP's projection (OpenCV distortion, written out here rather than taken from `camera`,
/// so a convention slip there would show): world point -> pixel of image `im`.
fn project(cam: &ColmapCamera, im: &ColmapImage, x: [f64; 3]) -> [f64; 2] {
    let r = camera::rotation_from_quaternion(im.qvec).unwrap();
    let c: Vec<f64> = (0..3)
        .map(|i| (0..3).map(|j| r[i][j] * x[j]).sum::<f64>() + im.tvec[i])
        .collect();
    let (x, y) = (c[0] / c[2], c[1] / c[2]);
    let p = &cam.params;
    let (fx, fy, cx, cy, k1, k2, p1, p2) = match cam.model {
        CameraModel::SimplePinhole => (p[0], p[0], p[1], p[2], 0.0, 0.0, 0.0, 0.0),
        CameraModel::Pinhole => (p[0], p[1], p[2], p[3], 0.0, 0.0, 0.0, 0.0),
        CameraModel::SimpleRadial => (p[0], p[0], p[1], p[2], p[3], 0.0, 0.0, 0.0),
        CameraModel::Radial => (p[0], p[0], p[1], p[2], p[3], p[4], 0.0, 0.0),
        CameraModel::Opencv => (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]),
    };
    let r2 = x * x + y * y;
    let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
    let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    [fx * (x * radial + dx) + cx, fy * (y * radial + dy) + cy]
}

/// A world-to-camera pose looking from `eye` at the origin, COLMAP style (`y` down, world +z up).
fn look_from(eye: [f64; 3]) -> ([f64; 4], [f64; 3]) {
    let c2w = camera::Pose::look_at(eye.map(|v| v as f32), [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    let rc = c2w.rotation().map(|r| r.map(f64::from));
    // w2c rotation = rc^T.
    let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| rc[j][i]));
    let q = camera::quaternion_from_rotation(r);
    let t: [f64; 3] = std::array::from_fn(|i| -(0..3).map(|j| r[i][j] * eye[j]).sum::<f64>());
    (q, t)
}

/// A model of 8 images around the origin, taken by 5 cameras (one of each model), `w x h`, and
/// 60 points in a unit ball; COLMAP's world is moved and scaled arbitrarily (shift, scale 3).
fn synthetic(w: u64, h: u64) -> ColmapModel {
    let (fw, fh) = (w as f64, h as f64);
    let cams = [
        (
            CameraModel::SimplePinhole,
            vec![0.9 * fw, 0.5 * fw, 0.5 * fh],
        ),
        (
            CameraModel::Pinhole,
            vec![0.9 * fw, 0.95 * fw, 0.52 * fw, 0.48 * fh],
        ),
        (
            CameraModel::SimpleRadial,
            vec![fw, 0.5 * fw, 0.5 * fh, -0.05],
        ),
        (
            CameraModel::Radial,
            vec![fw, 0.5 * fw, 0.5 * fh, 0.04, -0.02],
        ),
        (
            CameraModel::Opencv,
            vec![
                fw,
                1.02 * fw,
                0.5 * fw,
                0.5 * fh,
                0.03,
                -0.01,
                0.002,
                -0.001,
            ],
        ),
    ];
    let mut cameras = BTreeMap::new();
    for (i, (model, params)) in cams.into_iter().enumerate() {
        cameras.insert(
            i as u32 + 1,
            ColmapCamera {
                model,
                width: w,
                height: h,
                params,
            },
        );
    }
    let (shift, scale) = ([2.0, -1.0, 0.5], 3.0);
    let to_colmap = |x: [f64; 3]| -> [f64; 3] { std::array::from_fn(|a| scale * x[a] + shift[a]) };
    let images = (0..8)
        .map(|i| {
            let a = i as f64 * 0.8;
            let eye = [4.0 * a.cos(), 4.0 * a.sin(), 1.5 + 0.2 * (i % 3) as f64];
            let (q, t) = look_from(to_colmap(eye));
            // look_from looks at the COLMAP origin; aim at the shifted scene centre instead.
            let (q, t) = aim(q, t, to_colmap(eye), shift);
            ColmapImage {
                id: 10 + i,
                qvec: q,
                tvec: t,
                camera_id: i % 5 + 1,
                name: format!("{}.png", i + 1),
            }
        })
        .collect();
    let points = (0..60)
        .map(|i| {
            let f = i as f64;
            let p = [
                0.6 * (1.3 * f).sin(),
                0.6 * (0.7 * f).cos(),
                0.5 * (0.37 * f).sin(),
            ];
            ColmapPoint {
                xyz: to_colmap(p),
                rgb: [i as u8, 2, 3],
                error: 0.5,
                track_length: 2,
            }
        })
        .collect();
    ColmapModel {
        cameras,
        images,
        points,
    }
}

/// A world-to-camera pose at `eye` (COLMAP world) looking at `target`, +z up.
fn aim(_q: [f64; 4], _t: [f64; 3], eye: [f64; 3], target: [f64; 3]) -> ([f64; 4], [f64; 3]) {
    let f = |v: [f64; 3]| v.map(|x| x as f32);
    let c2w = camera::Pose::look_at(f(eye), f(target), [0.0, 0.0, 1.0]).unwrap();
    let rc = c2w.rotation().map(|r| r.map(f64::from));
    let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| rc[j][i]));
    let t: [f64; 3] = std::array::from_fn(|i| -(0..3).map(|j| r[i][j] * eye[j]).sum::<f64>());
    (camera::quaternion_from_rotation(r), t)
}

/// Writes the model (binary or text) under `dir/sparse/0` and a `pw x ph` PNG per image.
fn write_capture(dir: &Path, model: &ColmapModel, binary: bool, pw: u32, ph: u32) {
    let sparse = dir.join("sparse/0");
    std::fs::create_dir_all(&sparse).unwrap();
    std::fs::create_dir_all(dir.join("images")).unwrap();
    model.write(&sparse, binary).unwrap();
    for (i, im) in model.images.iter().enumerate() {
        image::RgbImage::from_fn(pw, ph, |x, y| {
            image::Rgb([(x * 7) as u8, (y * 5) as u8, i as u8])
        })
        .save(dir.join("images").join(&im.name))
        .unwrap();
    }
}

/// Every view of both splits, as (split, index in split) in natural name order.
fn views(d: &scene::Dataset) -> Vec<(&scene::Split, usize)> {
    let mut v: Vec<(&scene::Split, usize)> = (0..d.train.len()).map(|i| (&d.train, i)).collect();
    if let Some(val) = &d.val {
        v.extend((0..val.len()).map(|i| (val, i)));
    }
    v
}

/// The ray of view `i` of `split` through pixel coordinates `uv` (not a pixel centre).
fn ray_at(split: &scene::Split, i: usize, uv: [f64; 2]) -> ([f32; 3], [f32; 3]) {
    let c = split.view_camera(i);
    let uv = [uv[0] as f32, uv[1] as f32];
    let rays = match c.distortion {
        Some(d) => camera::pixel_to_ray_distorted(&c.intrinsics, &d, &split.poses()[i], &uv),
        None => camera::pixel_to_ray(&c.intrinsics, &split.poses()[i], &uv),
    }
    .unwrap();
    (
        [rays.origins[0], rays.origins[1], rays.origins[2]],
        [rays.directions[0], rays.directions[1], rays.directions[2]],
    )
}

/// Closest distance between two lines.
fn line_gap(a: ([f32; 3], [f32; 3]), b: ([f32; 3], [f32; 3])) -> f64 {
    let (o1, d1) = (a.0.map(f64::from), a.1.map(f64::from));
    let (o2, d2) = (b.0.map(f64::from), b.1.map(f64::from));
    let n = [
        d1[1] * d2[2] - d1[2] * d2[1],
        d1[2] * d2[0] - d1[0] * d2[2],
        d1[0] * d2[1] - d1[1] * d2[0],
    ];
    let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let w = [o2[0] - o1[0], o2[1] - o1[1], o2[2] - o1[2]];
    (w[0] * n[0] + w[1] * n[1] + w[2] * n[2]).abs() / nn
}

#[test]
fn rays_of_a_written_model_meet_at_its_points_in_binary_and_text_alike() {
    let model = synthetic(64, 48);
    let opts = LoadOptions {
        holdout_every: 4,
        ..LoadOptions::default()
    };
    let mut loaded = Vec::new();
    for binary in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        write_capture(dir.path(), &model, binary, 64, 48);
        let d = load(dir.path(), &opts).unwrap();
        assert_eq!((d.train.len(), d.val.as_ref().unwrap().len()), (6, 2));
        assert!(d.train.has_view_cameras());
        // Natural order: images 1, 5 held out (indices 0 and 4).
        let mut order: Vec<usize> = (0..8).filter(|i| i % 4 != 0).collect();
        order.extend([0, 4]);
        let vs = views(&d);
        let aabb = d.aabb.unwrap();
        for p in &model.points {
            let rays: Vec<_> = order
                .iter()
                .zip(&vs)
                .map(|(&mi, &(split, vi))| {
                    let im = &model.images[mi];
                    let uv = project(&model.cameras[&im.camera_id], im, p.xyz);
                    ray_at(split, vi, uv)
                })
                .collect();
            // Every pair of rays of one point meets (the scene is about 2 units across).
            for a in &rays {
                for b in &rays {
                    if a != b {
                        assert!(line_gap(*a, *b) < 1e-4, "gap {}", line_gap(*a, *b));
                    }
                }
            }
        }
        // The points' box: centred, largest half-side 1 (+ margin).
        let (lo, hi) = (aabb.min(), aabb.max());
        let half = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max) / 2.0;
        assert!((half - 1.2).abs() < 1e-4, "half side {half}");
        // Up: the cameras' mean up is +z.
        let up: f32 = d.train.poses().iter().map(|p| -p.down()[2]).sum::<f32>() / 6.0;
        assert!(up > 0.9, "mean up . z = {up}");
        assert!(d.near > 0.0 && d.far > d.near);
        loaded.push(d);
    }
    assert_eq!(loaded[0].train, loaded[1].train, "binary and text differ");
    assert_eq!(loaded[0].val, loaded[1].val);
}

#[test]
fn photos_at_one_scale_of_the_cameras_are_scaled_with_a_note_and_others_refused() {
    let model = synthetic(80, 60);
    let dir = tempfile::tempdir().unwrap();
    write_capture(dir.path(), &model, true, 48, 36);
    let d = load(dir.path(), &LoadOptions::default()).unwrap();
    assert_eq!((d.train.width(), d.train.height()), (48, 36));
    let k = d.train.view_camera(0).intrinsics;
    let cam = &model.cameras[&model.images[1].camera_id];
    assert!((k.fx() as f64 - 0.6 * cam.params[0]).abs() < 1e-4);
    assert!(
        d.notes.iter().any(|n| n.contains("0.6000 of the 80x60")),
        "{:?}",
        d.notes
    );

    // Downscale 2 without images_2/: averaged from images/.
    let opts = LoadOptions {
        downscale: 2,
        ..LoadOptions::default()
    };
    let d2 = load(dir.path(), &opts).unwrap();
    assert_eq!((d2.train.width(), d2.train.height()), (24, 18));
    assert!((d2.train.view_camera(0).intrinsics.fx() - k.fx() / 2.0).abs() < 1e-4);

    // images_2/ is taken as it is when present.
    std::fs::create_dir_all(dir.path().join("images_2")).unwrap();
    for im in &model.images {
        image::RgbImage::new(40, 30)
            .save(dir.path().join("images_2").join(&im.name))
            .unwrap();
    }
    let d3 = load(dir.path(), &opts).unwrap();
    assert_eq!((d3.train.width(), d3.train.height()), (40, 30));

    // Not one scale: refused naming the photo.
    let bad = tempfile::tempdir().unwrap();
    write_capture(bad.path(), &model, true, 48, 30);
    let e = load(bad.path(), &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::ImageSize { .. }), "{e}");
    assert!(
        e.to_string().contains("1.png") && e.to_string().contains("not one scale"),
        "{e}"
    );

    // Photos of two sizes: refused naming both.
    image::RgbImage::new(40, 30)
        .save(dir.path().join("images").join("3.png"))
        .unwrap();
    let e = load(dir.path(), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("3.png") && e.contains("1.png") && e.contains("one size"),
        "{e}"
    );
}

#[test]
fn broken_models_are_refused_naming_the_file() {
    let model = synthetic(32, 24);
    let dir = tempfile::tempdir().unwrap();
    write_capture(dir.path(), &model, true, 32, 24);
    let sparse = dir.path().join("sparse/0");
    // A missing photo.
    std::fs::remove_file(dir.path().join("images/4.png")).unwrap();
    let e = load(dir.path(), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("images.bin") && e.contains("4.png") && e.contains("does not exist"),
        "{e}"
    );
    write_capture(dir.path(), &model, true, 32, 24);
    // Every truncation of every binary file is a clean error naming it.
    for name in ["cameras.bin", "images.bin", "points3D.bin"] {
        let path = sparse.join(name);
        let full = std::fs::read(&path).unwrap();
        for cut in (0..full.len()).step_by(7) {
            std::fs::write(&path, &full[..cut]).unwrap();
            let e = load_colmap(dir.path(), &LoadOptions::default()).unwrap_err();
            assert!(e.to_string().contains(name), "{name} cut at {cut}: {e}");
        }
        std::fs::write(&path, &full).unwrap();
    }
    // An unsupported model, and an image whose camera is missing.
    let mut m = model.clone();
    m.cameras.get_mut(&1).unwrap().model = CameraModel::Opencv;
    let text = tempfile::tempdir().unwrap();
    write_capture(text.path(), &model, false, 32, 24);
    let cams = text.path().join("sparse/0/cameras.txt");
    let t = std::fs::read_to_string(&cams)
        .unwrap()
        .replace("SIMPLE_PINHOLE", "FOV");
    std::fs::write(&cams, t).unwrap();
    let e = load(text.path(), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cameras.txt") && e.contains("line 3") && e.contains("FOV"),
        "{e}"
    );
    let _ = m;
    let mut m = model.clone();
    m.images[2].camera_id = 99;
    m.write(&sparse, true).unwrap();
    let e = load(dir.path(), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("uses camera 99"), "{e}");
}

#[test]
fn the_real_capture_loads_at_its_photo_scale() {
    let Some(dir) = common::data_dir("the_real_capture_loads", "colmap/tumbler/sparse/0") else {
        return;
    };
    let dir = dir.join("colmap/tumbler");
    let d = load(&dir, &LoadOptions::default()).unwrap();
    assert_eq!(d.train.len() + d.val.as_ref().unwrap().len(), 77);
    assert_eq!(d.val.as_ref().unwrap().len(), 10);
    assert_eq!((d.train.width(), d.train.height()), (480, 360));
    assert!(
        d.notes.iter().any(|n| n.contains("0.6000 of the 800x600")),
        "{:?}",
        d.notes
    );
    // f was 529.4..631.6 at 800x600: scaled by 0.6.
    for i in 0..d.train.len() {
        let f = d.train.view_camera(i).intrinsics.fx();
        assert!((317.0..380.0).contains(&f), "view {i}: f = {f}");
    }
    // Every camera outside the points' box looks into it.
    let aabb = d.aabb.unwrap();
    let c = aabb.centre();
    for p in d.train.poses() {
        let o = p.origin();
        let to: Vec<f32> = (0..3).map(|a| c[a] - o[a]).collect();
        let n = to.iter().map(|v| v * v).sum::<f32>().sqrt();
        let cos: f32 = (0..3).map(|a| to[a] / n * p.forward()[a]).sum();
        assert!(
            cos > 0.5,
            "camera at {o:?} looks away from the box (cos {cos})"
        );
    }
}

/// A `w x h` JPEG whose EXIF block says orientation `o` (an APP1 segment after SOI: a
/// little-endian TIFF header and one IFD entry, tag 0x0112, SHORT, `o`).
fn jpeg_with_orientation(w: u32, h: u32, o: u16) -> Vec<u8> {
    let mut plain = Vec::new();
    image::RgbImage::from_fn(w, h, |x, _| image::Rgb([(x * 20) as u8, 90, 160]))
        .write_to(
            &mut std::io::Cursor::new(&mut plain),
            image::ImageFormat::Jpeg,
        )
        .unwrap();
    let mut tiff = b"II*\0".to_vec();
    tiff.extend(8u32.to_le_bytes());
    tiff.extend(1u16.to_le_bytes());
    tiff.extend(0x0112u16.to_le_bytes());
    tiff.extend(3u16.to_le_bytes());
    tiff.extend(1u32.to_le_bytes());
    tiff.extend((o as u32).to_le_bytes());
    tiff.extend(0u32.to_le_bytes());
    let mut app1 = b"Exif\0\0".to_vec();
    app1.extend(tiff);
    let mut out = plain[..2].to_vec();
    out.extend([0xFF, 0xE1]);
    out.extend(((app1.len() + 2) as u16).to_be_bytes());
    out.extend(app1);
    out.extend(&plain[2..]);
    out
}

#[test]
fn exif_orientation_is_left_unapplied_with_a_note() {
    let bytes = jpeg_with_orientation(8, 6, 6);
    let d = scene::decode_image_bytes(&bytes, Path::new("r.jpg")).unwrap();
    assert_eq!(d.exif_orientation, Some(6));
    // Stored 8 wide, 6 high: not turned to 6 x 8.
    assert_eq!(d.rgba.dimensions(), (8, 6));
    let note = d.conversion(scene::Background::Black).unwrap();
    assert!(note.contains("EXIF orientation 6 not applied"), "{note}");
    let plain = scene::decode_image_bytes(&jpeg_with_orientation(8, 6, 1), Path::new("p.jpg"));
    assert_eq!(plain.unwrap().exif_orientation, None);

    // In a capture, the note names the photo.
    let model = synthetic(8, 6);
    let dir = tempfile::tempdir().unwrap();
    write_capture(dir.path(), &model, true, 8, 6);
    std::fs::write(dir.path().join("images/2.png"), &bytes).unwrap();
    let d = load(dir.path(), &LoadOptions::default()).unwrap();
    assert!(
        d.notes
            .iter()
            .any(|n| n.contains("2.png") && n.contains("EXIF orientation 6")),
        "{:?}",
        d.notes
    );
}
