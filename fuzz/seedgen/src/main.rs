//! Writes the seed corpora of the fuzz targets: `seedgen OUT` fills `OUT/npz`,
//! `OUT/blender_json`, `OUT/ngp_json` and `OUT/image` with small valid inputs (and a few
//! near-valid variants). The `checkpoint` seeds are real checkpoints, written by
//! `fuzz/gen_seeds.sh` with the `nerf` binary. Nothing here is copied from a data folder.

use std::io::{Cursor, Write};
use std::path::Path;

use image::{DynamicImage, ImageBuffer, ImageFormat, Luma, LumaA, Rgb, Rgba};

fn main() {
    let out = std::env::args().nth(1).unwrap_or_else(|| "corpus".into());
    let out = Path::new(&out);
    npz_seeds(&out.join("npz"));
    blender_seeds(&out.join("blender_json"));
    ngp_seeds(&out.join("ngp_json"));
    image_seeds(&out.join("image"));
    println!("seeds written under {}", out.display());
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(name), bytes).unwrap();
}

/// A version-1 `.npy` of `descr` and `shape` holding `body`.
fn npy(descr: &str, shape: &[usize], body: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {tuple}, }}");
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(body);
    out
}

fn f64s(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f32s_be(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|&x| (x as f32).to_be_bytes()).collect()
}

fn pose_at(z: f64) -> [f64; 16] {
    [
        1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., z, 0., 0., 0., 1.,
    ]
}

fn zip_of(members: &[(&str, Vec<u8>)], deflate: bool) -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut buf);
        let method = if deflate {
            zip::CompressionMethod::Deflated
        } else {
            zip::CompressionMethod::Stored
        };
        let opts = zip::write::SimpleFileOptions::default().compression_method(method);
        for (name, bytes) in members {
            zip.start_file(format!("{name}.npy"), opts).unwrap();
            zip.write_all(bytes).unwrap();
        }
        zip.finish().unwrap();
    }
    buf.into_inner()
}

fn npz_seeds(dir: &Path) {
    let n = 2;
    let poses = |k: usize| -> Vec<f64> { (0..k).flat_map(|i| pose_at(4.0 + i as f64)).collect() };
    let images =
        |k: usize| -> Vec<u8> { (0..k * 2 * 2 * 3).map(|i| (i * 10 % 256) as u8).collect() };
    let full = vec![
        ("images_train", npy("|u1", &[n, 2, 2, 3], &images(n))),
        ("c2ws_train", npy("<f8", &[n, 4, 4], &f64s(&poses(n)))),
        ("images_val", npy("|u1", &[1, 2, 2, 3], &images(1))),
        ("c2ws_val", npy("<f8", &[1, 4, 4], &f64s(&poses(1)))),
        ("c2ws_test", npy("<f8", &[2, 4, 4], &f64s(&poses(2)))),
        ("focal", npy("<f8", &[], &f64s(&[2.0]))),
    ];
    write(dir, "course_stored.npz", &zip_of(&full, false));
    write(dir, "course_deflated.npz", &zip_of(&full, true));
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
    write(dir, "course_f32.npz", &zip_of(&other, false));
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

fn encode(img: &DynamicImage, format: ImageFormat) -> Vec<u8> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), format).unwrap();
    bytes
}

/// A 4-colour palette PNG of `w x h` (colour type 3, 8-bit indices), written by hand.
pub fn palette_png(w: u32, h: u32) -> Vec<u8> {
    let mut raw = Vec::new();
    for y in 0..h {
        raw.push(0u8); // filter: none
        for x in 0..w {
            raw.push(((x + y) % 4) as u8);
        }
    }
    let mut enc = zlib(&raw);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 3, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(
        &mut out,
        b"PLTE",
        &[255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255],
    );
    chunk(&mut out, b"IDAT", &std::mem::take(&mut enc));
    chunk(&mut out, b"IEND", &[]);
    out
}

/// A zlib stream of `data` (flate2).
fn zlib(data: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(data).unwrap();
    z.finish().unwrap()
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32fast::hash(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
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
    write(dir, "palette.png", &palette_png(w, h));
}
