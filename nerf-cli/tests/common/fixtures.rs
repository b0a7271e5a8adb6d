//! Small input files crafted in code for the corpus test: `.npy` / `.npz` (a stored zip),
//! PNGs of every pixel format (a palette PNG by hand), Blender and instant-ngp transforms
//! files, and safetensors header surgery.
#![allow(dead_code)]

use std::io::Cursor;
use std::path::{Path, PathBuf};

/// The bytes of a version-1 `.npy` of `descr` (e.g. `<f8`) whose header states `shape` (the
/// text of a Python tuple, e.g. `(2, 4, 4)`), followed by `body`.
pub fn npy_raw(descr: &str, shape: &str, body: &[u8]) -> Vec<u8> {
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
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

/// A version-1 `.npy` whose header is the text `header` (any text: e.g. garbage).
pub fn npy_header_text(header: &str, body: &[u8]) -> Vec<u8> {
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(body);
    out
}

/// `.npy` of `descr` and `shape` holding `body`.
pub fn npy(descr: &str, shape: &[usize], body: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    npy_raw(descr, &tuple, body)
}

/// `.npy` of f64 values.
pub fn npy_f64(shape: &[usize], v: &[f64]) -> Vec<u8> {
    npy(
        "<f8",
        shape,
        &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>(),
    )
}

/// `.npy` of f32 values.
pub fn npy_f32(shape: &[usize], v: &[f32]) -> Vec<u8> {
    npy(
        "<f4",
        shape,
        &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>(),
    )
}

/// A zip archive of stored (uncompressed) members, as `np.savez` writes: `(name, bytes)`
/// (written by the `zip` crate that `scene` reads npz files with).
pub fn zip_stored(members: &[(String, Vec<u8>)]) -> Vec<u8> {
    use std::io::Write;
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, data) in members {
        zip.start_file(name.as_str(), opts).unwrap();
        zip.write_all(data).unwrap();
    }
    zip.finish().unwrap().into_inner()
}

/// Camera-to-world 4x4 (row-major) of a camera at `(0, 0, z)` with identity rotation.
pub fn pose_at(z: f64) -> [f64; 16] {
    [
        1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., z, 0., 0., 0., 1.,
    ]
}

/// The members of a valid course npz: `n` train views of 4x4 pixels, one val view, focal 4.
pub fn npz_members(n: usize) -> Vec<(String, Vec<u8>)> {
    let poses = |k: usize| -> Vec<f64> { (0..k).flat_map(|i| pose_at(4.0 + i as f64)).collect() };
    let images =
        |k: usize| -> Vec<u8> { (0..k * 4 * 4 * 3).map(|i| (i * 7 % 256) as u8).collect() };
    vec![
        ("images_train".into(), npy("|u1", &[n, 4, 4, 3], &images(n))),
        ("c2ws_train".into(), npy_f64(&[n, 4, 4], &poses(n))),
        ("images_val".into(), npy("|u1", &[1, 4, 4, 3], &images(1))),
        ("c2ws_val".into(), npy_f64(&[1, 4, 4], &poses(1))),
        ("focal".into(), npy_f64(&[], &[4.0])),
    ]
}

/// `members` with member `name` replaced (or added) by `bytes`.
pub fn with(
    mut members: Vec<(String, Vec<u8>)>,
    name: &str,
    bytes: Vec<u8>,
) -> Vec<(String, Vec<u8>)> {
    members.retain(|(n, _)| n != name);
    members.push((name.into(), bytes));
    members
}

/// `members` without member `name`.
pub fn without(mut members: Vec<(String, Vec<u8>)>, name: &str) -> Vec<(String, Vec<u8>)> {
    members.retain(|(n, _)| n != name);
    members
}

/// Names every member `NAME.npy` and zips them.
pub fn npz(members: &[(String, Vec<u8>)]) -> Vec<u8> {
    let named: Vec<(String, Vec<u8>)> = members
        .iter()
        .map(|(n, b)| (format!("{n}.npy"), b.clone()))
        .collect();
    zip_stored(&named)
}

/// PNG bytes of a decoded image.
pub fn png_of(img: &image::DynamicImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .unwrap();
    bytes
}

/// A `w x h` 8-bit RGB PNG (a gradient).
pub fn rgb_png(w: u32, h: u32) -> Vec<u8> {
    png_of(&image::DynamicImage::ImageRgb8(image::RgbImage::from_fn(
        w,
        h,
        |x, y| image::Rgb([(30 * x) as u8, (30 * y) as u8, 100]),
    )))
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

/// A PNG of colour type 3 (palette) with the colours `palette` and 8-bit indices
/// `index(x, y)`.
pub fn palette_png(w: u32, h: u32, palette: &[[u8; 3]], index: impl Fn(u32, u32) -> u8) -> Vec<u8> {
    let mut raw = Vec::new();
    for y in 0..h {
        raw.push(0u8);
        for x in 0..w {
            raw.push(index(x, y));
        }
    }
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 3, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"PLTE", &palette.concat());
    chunk(&mut out, b"IDAT", &zlib(&raw));
    chunk(&mut out, b"IEND", &[]);
    out
}

/// A PNG whose IHDR claims `w x h` 8-bit RGB pixels, with a tiny (wrong) IDAT: a header
/// that would make a careless decoder allocate `3 w h` bytes.
pub fn absurd_png(w: u32, h: u32) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &zlib(&[0, 1, 2, 3]));
    chunk(&mut out, b"IEND", &[]);
    out
}

/// A transforms file: `top` (JSON object members, each followed by a comma, or empty) and one
/// frame per `file_path`, each an identity rotation at `z = 3 + i`.
pub fn transforms(top: &str, paths: &[&str]) -> String {
    let frames: Vec<String> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| {
            format!(
                r#"{{"file_path": "{p}", "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, {}], [0, 0, 0, 1]]}}"#,
                3 + i
            )
        })
        .collect();
    format!("{{{top}\"frames\": [{}]}}", frames.join(", "))
}

/// Writes `bytes` at `dir/rel`, creating folders.
pub fn put(dir: &Path, rel: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A safetensors file split into its JSON header and its data.
pub fn split_safetensors(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    (header, bytes[8 + n..].to_vec())
}

/// A safetensors file from a JSON header and data (the header padded with spaces to 8 bytes).
pub fn join_safetensors(header: &serde_json::Value, data: &[u8]) -> Vec<u8> {
    let mut h = serde_json::to_vec(header).unwrap();
    while !h.len().is_multiple_of(8) {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&h);
    out.extend_from_slice(data);
    out
}

/// Every file under `dir` with its length, sorted: what a refused command must leave as it
/// found it.
pub fn listing(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            let len = e.metadata().unwrap().len();
            if p.is_dir() {
                stack.push(p.clone());
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), 0));
            } else {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), len));
            }
        }
    }
    out.sort();
    out
}
