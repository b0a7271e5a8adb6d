//! Writes the seed corpora of the fuzz targets: `seedgen OUT` fills `OUT/npz`,
//! `OUT/blender_json`, `OUT/ngp_json` and `OUT/image` with small valid inputs (and a few
//! near-valid variants). The `checkpoint` seeds are real checkpoints, written by
//! `fuzz/gen_seeds.sh` with the `nerf` binary. Nothing here is copied from a data folder.

use std::path::Path;

use image::{DynamicImage, ImageBuffer, ImageFormat, Luma, LumaA, Rgb, Rgba};
use test_support::npy::npy;
use test_support::npz::{npz, npz_deflated, pose_at, tiny_npz_members};
use test_support::png::{encode, palette_png};

fn main() {
    let out = std::env::args().nth(1).unwrap_or_else(|| "corpus".into());
    let out = Path::new(&out);
    npz_seeds(&out.join("npz"));
    blender_seeds(&out.join("blender_json"));
    ngp_seeds(&out.join("ngp_json"));
    image_seeds(&out.join("image"));
    colmap_seeds(&out.join("colmap_bin"), true);
    colmap_seeds(&out.join("colmap_text"), false);
    println!("seeds written under {}", out.display());
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(name), bytes).unwrap();
}

fn f32s_be(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|&x| (x as f32).to_be_bytes()).collect()
}

fn npz_seeds(dir: &Path) {
    let n = 2;
    // 2x2 views, cameras at z = 4 + i, one val view, two test poses, focal 2.
    let full = tiny_npz_members(n);
    write(dir, "course_stored.npz", &npz(&full));
    write(dir, "course_deflated.npz", &npz_deflated(&full));
    // f32 big-endian poses and focal, f32 images in [0, 1], 3x4 poses, no val split.
    let p34: Vec<f64> = (0..n)
        .flat_map(|i| pose_at(4.0 + i as f64)[..12].to_vec())
        .collect();
    let fimages: Vec<u8> = (0..n * 12)
        .flat_map(|i| (i as f32 / 24.0).to_le_bytes())
        .collect();
    let other = vec![
        ("images_train", npy("<f4", &[n, 2, 2, 3], &fimages)),
        ("c2ws_train", npy(">f4", &[n, 3, 4], &f32s_be(&p34))),
        ("focal", npy(">f4", &[1], &f32s_be(&[2.5]))),
    ];
    write(dir, "course_f32.npz", &npz(&other));
}

fn frames_json(paths: &[&str], extra: &str) -> String {
    let frames: Vec<String> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| {
            format!(
                r#"{{"file_path": "{p}", "rotation": 0.0, "transform_matrix": [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, {}], [0.0, 0.0, 0.0, 1.0]]}}"#,
                3.0 + i as f64
            )
        })
        .collect();
    format!("{{{extra}\"frames\": [{}]}}", frames.join(", "))
}

fn blender_seeds(dir: &Path) {
    let a = r#""camera_angle_x": 0.6911112, "#;
    write(
        dir,
        "two.json",
        frames_json(&["./train/r_0", "./train/r_1"], a).as_bytes(),
    );
    write(
        dir,
        "ext.json",
        frames_json(&["train/r_0.png", "./train/r_1.png", "./train/r_0"], a).as_bytes(),
    );
    write(
        dir,
        "sizes.json",
        frames_json(&["./train/r_0", "./train/r_2"], a).as_bytes(),
    );
}

fn ngp_seeds(dir: &Path) {
    let pinhole = r#""fl_x": 4.0, "fl_y": 4.5, "cx": 2.0, "cy": 2.0, "w": 4, "h": 4, "k1": 0.01, "k2": 0.0, "p1": 0.001, "p2": 0.0, "aabb_scale": 2, "#;
    write(
        dir,
        "pinhole.json",
        frames_json(&["images/0.png", "images/1.png", "images/2.png"], pinhole).as_bytes(),
    );
    let angle = r#""camera_angle_x": 0.8, "camera_angle_y": 0.8, "#;
    write(
        dir,
        "angle.json",
        frames_json(&["images/0", "images/1"], angle).as_bytes(),
    );
    let ns = r#""camera_model": "OPENCV", "fl_x": 4.0, "fl_y": 4.0, "#;
    write(
        dir,
        "nerfstudio.json",
        frames_json(&["./images/0.png", "images/2", "images/odd.png"], ns).as_bytes(),
    );
}

fn image_seeds(dir: &Path) {
    let (w, h) = (5u32, 3u32);
    let g = |x: u32, y: u32| (40 * x + 60 * y) as u8;
    let imgs: Vec<(&str, DynamicImage)> = vec![
        (
            "rgb8",
            DynamicImage::ImageRgb8(ImageBuffer::from_fn(w, h, |x, y| Rgb([g(x, y), 10, 200]))),
        ),
        (
            "rgba8",
            DynamicImage::ImageRgba8(ImageBuffer::from_fn(w, h, |x, y| {
                Rgba([g(x, y), 10, 200, g(y, x)])
            })),
        ),
        (
            "l8",
            DynamicImage::ImageLuma8(ImageBuffer::from_fn(w, h, |x, y| Luma([g(x, y)]))),
        ),
        (
            "la8",
            DynamicImage::ImageLumaA8(ImageBuffer::from_fn(w, h, |x, y| LumaA([g(x, y), 128]))),
        ),
        (
            "rgb16",
            DynamicImage::ImageRgb16(ImageBuffer::from_fn(w, h, |x, y| {
                Rgb([g(x, y) as u16 * 257, 1000, 65535])
            })),
        ),
        (
            "rgba16",
            DynamicImage::ImageRgba16(ImageBuffer::from_fn(w, h, |x, y| {
                Rgba([g(x, y) as u16 * 257, 1000, 65535, 30000])
            })),
        ),
        (
            "l16",
            DynamicImage::ImageLuma16(ImageBuffer::from_fn(w, h, |x, y| {
                Luma([g(x, y) as u16 * 250])
            })),
        ),
    ];
    for (name, img) in &imgs {
        write(dir, &format!("{name}.png"), &encode(img, ImageFormat::Png));
    }
    write(dir, "rgb8.jpg", &encode(&imgs[0].1, ImageFormat::Jpeg));
    write(dir, "l8.jpg", &encode(&imgs[2].1, ImageFormat::Jpeg));
    // A 4-colour palette PNG (colour type 3, 8-bit indices), written by hand.
    let colours = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]];
    write(
        dir,
        "palette.png",
        &palette_png(w, h, &colours, |x, y| ((x + y) % 4) as u8),
    );
}

/// Valid COLMAP models of the fuzz targets' capture (three 4x4 photos `1.png` ... `3.png`),
/// framed as the targets read them: `u16` lengths of cameras and images, then the three files.
fn colmap_seeds(dir: &Path, binary: bool) {
    use scene::{CameraModel, ColmapCamera, ColmapImage, ColmapModel, ColmapPoint};
    let models = [
        (CameraModel::SimplePinhole, vec![4.0, 2.0, 2.0]),
        (CameraModel::Opencv, vec![4.0, 4.2, 2.0, 2.0, 0.01, 0.0, 0.001, 0.0]),
    ];
    for (name, (model, params)) in ["pinhole", "opencv"].iter().zip(models) {
        let mut m = ColmapModel::default();
        m.cameras.insert(
            1,
            ColmapCamera {
                model,
                width: 4,
                height: 4,
                params,
            },
        );
        for i in 0..3u32 {
            m.images.push(ColmapImage {
                id: i + 1,
                qvec: [1.0, 0.0, 0.0, 0.0],
                tvec: [0.1 * i as f64, 0.0, 3.0],
                camera_id: 1,
                name: format!("{}.png", i + 1),
            });
        }
        for i in 0..4 {
            m.points.push(ColmapPoint {
                xyz: [0.1 * i as f64, -0.1, 0.2],
                rgb: [10, 20, 30],
                error: 0.5,
                track_length: 2,
            });
        }
        let tmp = std::env::temp_dir().join(format!("seedgen-colmap-{}", std::process::id()));
        std::fs::create_dir_all(&tmp).unwrap();
        m.write(&tmp, binary).unwrap();
        let ext = if binary { "bin" } else { "txt" };
        let read = |f: &str| std::fs::read(tmp.join(format!("{f}.{ext}"))).unwrap();
        let (c, i, p) = (read("cameras"), read("images"), read("points3D"));
        let mut framed = (c.len() as u16).to_le_bytes().to_vec();
        framed.extend((i.len() as u16).to_le_bytes());
        framed.extend(c);
        framed.extend(i);
        framed.extend(p);
        write(dir, &format!("{name}.{ext}"), &framed);
        std::fs::remove_dir_all(&tmp).unwrap();
    }
}
