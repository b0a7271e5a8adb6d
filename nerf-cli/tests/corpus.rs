//! The corpus of broken inputs, run through the real `nerf` binary: every case is crafted here
//! (small files in a temporary directory; nothing is copied from a data folder) and must be
//! refused with exit code 2 and exactly one stderr line `error: ...` that names the file and
//! the problem, without a panic, leaving the directory exactly as it was (nothing
//! half-written: every `--out` lies inside it).
//!
//! `CORPUS_SHOW=1 cargo test -p nerf-cli --test corpus -- --nocapture` prints every message.
//!
//! Valid pictures in other pixel formats (grayscale, 16-bit, RGBA, palette) are not refused:
//! see `other_pixel_formats_are_converted_with_a_note`.

use std::path::Path;
use std::process::Output;
use std::sync::OnceLock;

mod common;
#[path = "common/fixtures.rs"]
mod fixtures;

use common::{argv, nerf, stderr};
use fixtures::*;
use test_support::flags::{TINY_FAST, TINY_SPEC};
use test_support::npy::{npy, npy_f64, npy_header_text, npy_raw};
use test_support::npz::{npz, pose_at, small_npz_members, with_member, without_member};
use test_support::png::{absurd_png, palette_png, png_of, rgb_png};

/// One case: the arguments, the file the error must name, and a needle of the problem.
struct Case<'a> {
    args: Vec<String>,
    file: &'a str,
    problem: &'a str,
}

fn case<'a>(args: &[impl AsRef<str>], file: &'a str, problem: &'a str) -> Case<'a> {
    Case {
        args: args.iter().map(|s| s.as_ref().to_string()).collect(),
        file,
        problem,
    }
}

/// `nerf train DATA --out out TINY_SPEC`.
fn train_case<'a>(data: &str, file: &'a str, problem: &'a str) -> Case<'a> {
    let mut args = vec!["train", data, "--out", "out"];
    args.extend_from_slice(TINY_SPEC);
    case(&args, file, problem)
}

/// Runs each case in `dir` and checks the refusal; all failures are collected and reported
/// together.
fn check_refusals(dir: &Path, cases: &[Case]) {
    let mut failures = Vec::new();
    for c in cases {
        let before = listing(dir);
        let args: Vec<&str> = c.args.iter().map(String::as_str).collect();
        let o = nerf(dir, &args);
        let err = stderr(&o);
        if std::env::var_os("CORPUS_SHOW").is_some() {
            println!("{args:?}\n    {}", err.trim_end());
        }
        let mut wrong = Vec::new();
        if o.status.code() != Some(2) {
            wrong.push(format!("exit code {:?}", o.status.code()));
        }
        if err.trim_end().lines().count() != 1 {
            wrong.push("not exactly one line".into());
        }
        if !err.starts_with("error: ") {
            wrong.push("does not start with `error: `".into());
        }
        if !err.contains(c.file) {
            wrong.push(format!("does not name {}", c.file));
        }
        if !err.to_lowercase().contains(&c.problem.to_lowercase()) {
            wrong.push(format!("does not say `{}`", c.problem));
        }
        if err.contains("panicked") {
            wrong.push("panicked".into());
        }
        if listing(dir) != before {
            wrong.push("changed the directory".into());
        }
        if !wrong.is_empty() {
            failures.push(format!("{args:?}: {}\n    stderr: {err}", wrong.join(", ")));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

fn ok(o: Output, what: &str) -> Output {
    assert!(o.status.success(), "{what} failed: {}", stderr(&o));
    o
}

/// `nerf fit-image IMG --out OUT` with the smallest field: 1 step, width 8, depth 2.
fn tiny_fit(img: &str, out: &str) -> Vec<String> {
    argv(&format!(
        "fit-image {img} --iters 1 --width 8 --depth 2 --out {out}"
    ))
}

// ---------------------------------------------------------------------------------------
// The course npz.

#[test]
fn broken_npz_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = small_npz_members(2);
    let pose = |z| pose_at(z).to_vec();
    let poses = |v: Vec<Vec<f64>>| npy_f64(&[v.len(), 4, 4], &v.concat());
    let mut scaled = pose(4.0);
    for i in [0, 5, 10] {
        scaled[i] = 2.0; // rotation block 2 I: not orthonormal
    }
    let mut sheared = pose(4.0);
    sheared[1] = 0.5; // R = [[1, .5, 0], [0, 1, 0], [0, 0, 1]]
    let mut nan = pose(5.0);
    nan[3] = f64::NAN;
    let valid = npz(&good);
    let mut flipped = valid.clone();
    // The middle of the file is inside images_train's data: the zip's CRC no longer agrees.
    let mid = flipped.len() / 2;
    for b in &mut flipped[mid - 8..mid + 8] {
        *b ^= 0x5a;
    }
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("truncated.npz", valid[..valid.len() / 2].to_vec()),
        ("header_cut.npz", valid[..30].to_vec()),
        ("flipped.npz", flipped),
        ("not_zip.npz", b"PK\x03\x04 but not really a zip".to_vec()),
        (
            "garbage_header.npz",
            npz(&with_member(
                good.clone(),
                "images_train",
                npy_header_text("{'descr': 12, what is <<this>>", &[1; 48]),
            )),
        ),
        (
            "no_magic.npz",
            npz(&with_member(
                good.clone(),
                "c2ws_train",
                b"this is not an npy array at all".to_vec(),
            )),
        ),
        (
            "no_images.npz",
            npz(&without_member(good.clone(), "images_train")),
        ),
        (
            "no_poses.npz",
            npz(&without_member(good.clone(), "c2ws_train")),
        ),
        ("no_focal.npz", npz(&without_member(good.clone(), "focal"))),
        (
            "images_i8.npz",
            npz(&with_member(
                good.clone(),
                "images_train",
                npy("<i8", &[2, 4, 4, 3], &[0; 2 * 48 * 8]),
            )),
        ),
        (
            "poses_u1.npz",
            npz(&with_member(
                good.clone(),
                "c2ws_train",
                npy("|u1", &[2, 4, 4], &[0; 32]),
            )),
        ),
        (
            "focal_str.npz",
            npz(&with_member(
                good.clone(),
                "focal",
                npy("<U3", &[], b"abc\0\0\0\0\0\0\0\0\0"),
            )),
        ),
        (
            "images_rgba.npz",
            npz(&with_member(
                good.clone(),
                "images_train",
                npy("|u1", &[2, 4, 4, 4], &[9; 128]),
            )),
        ),
        (
            "images_3d.npz",
            npz(&with_member(
                good.clone(),
                "images_train",
                npy("|u1", &[2, 4, 12], &[9; 96]),
            )),
        ),
        (
            "poses_3x3.npz",
            npz(&with_member(
                good.clone(),
                "c2ws_train",
                npy_f64(&[2, 3, 3], &[0.0; 18]),
            )),
        ),
        (
            "focal_vector.npz",
            npz(&with_member(
                good.clone(),
                "focal",
                npy_f64(&[2], &[4.0, 4.0]),
            )),
        ),
        (
            "count.npz",
            npz(&with_member(
                good.clone(),
                "c2ws_train",
                poses(vec![pose(4.0), pose(5.0), pose(6.0)]),
            )),
        ),
        (
            "nan_pose.npz",
            npz(&with_member(
                good.clone(),
                "c2ws_train",
                poses(vec![pose(4.0), nan]),
            )),
        ),
        (
            "scaled_pose.npz",
            npz(&with_member(
                good.clone(),
                "c2ws_train",
                poses(vec![scaled, pose(5.0)]),
            )),
        ),
        (
            "sheared_pose.npz",
            npz(&with_member(
                good.clone(),
                "c2ws_train",
                poses(vec![pose(4.0), sheared]),
            )),
        ),
        (
            "focal_zero.npz",
            npz(&with_member(good.clone(), "focal", npy_f64(&[], &[0.0]))),
        ),
        (
            "focal_negative.npz",
            npz(&with_member(good.clone(), "focal", npy_f64(&[], &[-4.0]))),
        ),
        (
            "focal_nan.npz",
            npz(&with_member(
                good.clone(),
                "focal",
                npy_f64(&[], &[f64::NAN]),
            )),
        ),
        (
            // 10^6 x 10^6 x 3 bytes (3 TB) claimed by a header over 48 bytes of data: refused
            // from the header, before anything is allocated.
            "absurd_shape.npz",
            npz(&with_member(
                good.clone(),
                "images_train",
                npy_raw("|u1", "(1, 1000000, 1000000, 3)", &[0; 48]),
            )),
        ),
        (
            // A shape whose element count overflows 64 bits.
            "overflow_shape.npz",
            npz(&with_member(
                good.clone(),
                "images_train",
                npy_raw("|u1", "(4294967296, 4294967296, 4294967296, 3)", &[0; 48]),
            )),
        ),
        (
            "val_size.npz",
            npz(&with_member(
                good.clone(),
                "images_val",
                npy("|u1", &[1, 2, 2, 3], &[0; 12]),
            )),
        ),
    ];
    for (name, bytes) in &files {
        put(d, name, bytes);
    }
    let problems = [
        ("truncated.npz", "truncated or corrupt"),
        ("header_cut.npz", "truncated or corrupt"),
        ("flipped.npz", "truncated or corrupt"),
        ("not_zip.npz", "truncated or corrupt"),
        (
            "garbage_header.npz",
            "array `images_train` is not a valid .npy: header has no `fortran_order`",
        ),
        ("no_magic.npz", "array `c2ws_train` is not a valid .npy"),
        ("no_images.npz", "missing array `images_train`"),
        ("no_poses.npz", "missing array `c2ws_train`"),
        ("no_focal.npz", "missing array `focal`"),
        ("images_i8.npz", "`images_train` has dtype <i8"),
        ("poses_u1.npz", "`c2ws_train` has dtype |u1"),
        ("focal_str.npz", "`focal` has dtype <U3"),
        ("images_rgba.npz", "`images_train` has shape [2, 4, 4, 4]"),
        ("images_3d.npz", "`images_train` has shape [2, 4, 12]"),
        ("poses_3x3.npz", "`c2ws_train` has shape [2, 3, 3]"),
        (
            "focal_vector.npz",
            "`focal` has shape [2], expected a scalar",
        ),
        ("count.npz", "2 images but 3 poses"),
        ("nan_pose.npz", "pose 1 of `c2ws_train` is invalid"),
        ("scaled_pose.npz", "pose 0 of `c2ws_train` is invalid"),
        ("sheared_pose.npz", "pose 1 of `c2ws_train` is invalid"),
        ("focal_zero.npz", "invalid intrinsics"),
        ("focal_negative.npz", "invalid intrinsics"),
        ("focal_nan.npz", "invalid intrinsics"),
        ("absurd_shape.npz", "truncated data"),
        ("overflow_shape.npz", "more elements than memory can hold"),
        ("val_size.npz", "`images_val` has shape"),
    ];
    assert_eq!(problems.len(), files.len());
    let mut cases: Vec<Case> = problems.iter().map(|(f, p)| train_case(f, f, p)).collect();
    // `eval` reads DATA through the same loader: one case for it.
    cases.push(case(
        &["eval", "nowhere", "count.npz"],
        "nowhere",
        "no such run directory",
    ));
    check_refusals(d, &cases);
}

// ---------------------------------------------------------------------------------------
// Blender folders and instant-ngp transforms files.

/// The layouts whose frames are listed in a JSON file: the folder's JSON name and the JSON
/// text before `"frames"` that makes the set valid.
#[derive(Clone, Copy)]
enum Layout {
    /// `transforms_train.json` and `transforms_val.json` (read by the Blender reader).
    Blender,
    /// `transforms_train.json` alone (val held out, read by the instant-ngp rules).
    BlenderHoldout,
    /// `transforms.json` with pinhole intrinsics.
    Ngp,
}

impl Layout {
    fn json(self) -> &'static str {
        match self {
            Layout::Blender | Layout::BlenderHoldout => "transforms_train.json",
            Layout::Ngp => "transforms.json",
        }
    }

    fn top(self) -> &'static str {
        match self {
            Layout::Blender | Layout::BlenderHoldout => r#""camera_angle_x": 0.69, "#,
            Layout::Ngp => r#""fl_x": 4.0, "fl_y": 4.0, "w": 4, "h": 4, "#,
        }
    }

    /// Writes the folder `name` with valid 4x4 frames `a.png`, `b.png`, `c.png` and the
    /// transforms file `json` (`None`: a valid one), returning the folder name.
    fn folder(self, root: &Path, name: &str, json: Option<String>) -> String {
        let dir = root.join(name);
        for f in ["a", "b", "c"] {
            put(&dir, &format!("img/{f}.png"), rgb_png(4, 4));
        }
        let valid = transforms(self.top(), &["img/a.png", "img/b.png", "img/c.png"]);
        put(&dir, self.json(), json.unwrap_or(valid));
        if let Layout::Blender = self {
            put(
                &dir,
                "transforms_val.json",
                transforms(self.top(), &["img/a.png"]),
            );
        }
        name.to_string()
    }
}

#[test]
fn broken_transforms_and_frames_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut cases = Vec::new();
    let layouts = [
        ("bl", Layout::Blender),
        ("bh", Layout::BlenderHoldout),
        ("ngp", Layout::Ngp),
    ];
    // Folder names must outlive the cases.
    let names: Vec<(String, Layout)> = layouts
        .iter()
        .flat_map(|(p, l)| {
            [
                "notjson",
                "missing",
                "mistyped",
                "matrix",
                "nan",
                "noimage",
                "cut",
                "text",
                "sizes",
                "absurd",
                "empty",
                "strmatrix",
            ]
            .into_iter()
            .map(move |c| (format!("{p}_{c}"), *l))
        })
        .collect();
    let names: &'static [(String, Layout)] = Box::leak(names.into_boxed_slice());
    // Two frames (with val held out from the first), the second one's matrix `m`.
    let frame = |m: &str| {
        format!(
            r#"{{"file_path": "img/a.png", "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 4], [0, 0, 0, 1]]}}, {{"file_path": "img/b.png", "transform_matrix": {m}}}"#
        )
    };
    for (name, l) in names {
        let (l, kind) = (*l, name.split('_').nth(1).unwrap());
        let top = l.top();
        let json = |s: String| Some(s);
        let (text, file, problem): (Option<String>, &str, &str) = match kind {
            "notjson" => (
                json("{\"frames\": [ this is not JSON".into()),
                l.json(),
                "line 1",
            ),
            "missing" => (
                json(transforms("", &["img/a.png", "img/b.png"])),
                l.json(),
                match l {
                    Layout::Blender => "missing field `camera_angle_x`",
                    _ => "fl_x",
                },
            ),
            "mistyped" => (
                json(match l {
                    Layout::Ngp => {
                        transforms(r#""fl_x": "four", "w": 4, "h": 4, "#, &["img/a.png"])
                    }
                    _ => transforms(r#""camera_angle_x": "wide", "#, &["img/a.png"]),
                }),
                l.json(),
                match l {
                    Layout::Blender => "invalid type",
                    Layout::BlenderHoldout => "camera_angle_x",
                    Layout::Ngp => "fl_x",
                },
            ),
            "matrix" => (
                json(format!(
                    "{{{top}\"frames\": [{}]}}",
                    frame("[[1, 0, 0], [0, 1, 0], [0, 0, 1]]")
                )),
                l.json(),
                match l {
                    Layout::Blender => "invalid length 3",
                    _ => "frames[1].transform_matrix",
                },
            ),
            "strmatrix" => (
                json(format!("{{{top}\"frames\": [{}]}}", frame("\"identity\""))),
                l.json(),
                match l {
                    Layout::Blender => "invalid type",
                    _ => "frames[1].transform_matrix",
                },
            ),
            "nan" => (
                json(format!(
                    "{{{top}\"frames\": [{}]}}",
                    frame("[[1, 0, 0, 0], [0, NaN, 0, 0], [0, 0, 1, 4], [0, 0, 0, 1]]")
                )),
                l.json(),
                "NaN",
            ),
            "noimage" => (
                json(transforms(top, &["img/a.png", "img/nothere.png"])),
                "nothere.png",
                "does not exist",
            ),
            "cut" => {
                let png = rgb_png(4, 4);
                put(d, &format!("{name}/img/cut.png"), &png[..png.len() / 2]);
                (
                    json(transforms(top, &["img/a.png", "img/cut.png"])),
                    "cut.png",
                    "cannot decode image",
                )
            }
            "text" => {
                put(
                    d,
                    &format!("{name}/img/text.png"),
                    "just some words, not a picture\n",
                );
                (
                    json(transforms(top, &["img/a.png", "img/text.png"])),
                    "text.png",
                    "not a PNG or JPEG",
                )
            }
            "sizes" => {
                put(d, &format!("{name}/img/big.png"), rgb_png(8, 4));
                (
                    json(transforms(top, &["img/a.png", "img/big.png", "img/b.png"])),
                    "big.png",
                    "8x4",
                )
            }
            "absurd" => {
                put(
                    d,
                    &format!("{name}/img/huge.png"),
                    absurd_png(1_000_000, 1_000_000),
                );
                (
                    json(transforms(top, &["img/huge.png", "img/a.png"])),
                    "huge.png",
                    "claims 1000000x1000000 pixels",
                )
            }
            "empty" => (
                json(format!("{{{top}\"frames\": []}}")),
                l.json(),
                "no frames",
            ),
            _ => unreachable!(),
        };
        l.folder(d, name, text);
        cases.push(train_case(name, file, problem));
    }
    check_refusals(d, &cases);
}

/// A COLMAP capture `root/name`: three 8x6 photos `1.png` ... `3.png`, a pinhole camera and a
/// few points, binary or text; `edit` changes the model before it is written.
fn colmap_capture(
    root: &Path,
    name: &str,
    binary: bool,
    edit: impl FnOnce(&mut scene::ColmapModel),
) {
    use scene::{CameraModel, ColmapCamera, ColmapImage, ColmapPoint};
    let dir = root.join(name);
    std::fs::create_dir_all(dir.join("sparse/0")).unwrap();
    std::fs::create_dir_all(dir.join("images")).unwrap();
    let mut m = scene::ColmapModel::default();
    let params = vec![8.0, 4.0, 3.0];
    let camera = ColmapCamera {
        model: CameraModel::SimplePinhole,
        width: 8,
        height: 6,
        params,
    };
    m.cameras.insert(1, camera);
    for i in 0..3u32 {
        let name = format!("{}.png", i + 1);
        std::fs::write(dir.join("images").join(&name), rgb_png(8, 6)).unwrap();
        let (qvec, tvec) = ([1.0, 0.0, 0.0, 0.0], [0.2 * i as f64, 0.0, 3.0]);
        m.images.push(ColmapImage {
            id: i + 1,
            qvec,
            tvec,
            camera_id: 1,
            name,
        });
    }
    for i in 0..5 {
        let xyz = [0.1 * i as f64, 0.05, -0.1];
        m.points.push(ColmapPoint {
            xyz,
            rgb: [9; 3],
            error: 0.3,
            track_length: 2,
        });
    }
    edit(&mut m);
    m.write(&dir.join("sparse/0"), binary).unwrap();
}

#[test]
fn broken_colmap_captures_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let keep = |_: &mut scene::ColmapModel| {};
    // A valid capture trains (so the refusals below are the edits').
    colmap_capture(d, "good", true, keep);
    let mut args = vec!["train", "good", "--out", "good/out"];
    args.extend_from_slice(TINY_FAST);
    ok(nerf(d, &args), "a valid COLMAP capture");
    std::fs::remove_dir_all(d.join("good/out")).unwrap();

    colmap_capture(d, "cut", true, keep);
    let cams = d.join("cut/sparse/0/cameras.bin");
    let bytes = std::fs::read(&cams).unwrap();
    std::fs::write(&cams, &bytes[..bytes.len() - 5]).unwrap();
    colmap_capture(d, "nophoto", true, keep);
    std::fs::remove_file(d.join("nophoto/images/2.png")).unwrap();
    colmap_capture(d, "fov", false, keep);
    let cams = d.join("fov/sparse/0/cameras.txt");
    let t = std::fs::read_to_string(&cams)
        .unwrap()
        .replace("SIMPLE_PINHOLE 8 6 8.0 4.0 3.0", "FOV 8 6 8 8 4 3 0.1");
    std::fs::write(&cams, t).unwrap();
    colmap_capture(d, "scale", true, keep);
    std::fs::write(d.join("scale/images/1.png"), rgb_png(8, 3)).unwrap();
    std::fs::write(d.join("scale/images/2.png"), rgb_png(8, 3)).unwrap();
    std::fs::write(d.join("scale/images/3.png"), rgb_png(8, 3)).unwrap();
    colmap_capture(d, "sizes", true, keep);
    std::fs::write(d.join("sizes/images/3.png"), rgb_png(4, 3)).unwrap();
    colmap_capture(d, "nopoints", true, |m| m.points.clear());
    colmap_capture(d, "nocam", true, |m| m.images[1].camera_id = 7);
    colmap_capture(d, "quat", false, |m| m.images[0].qvec = [0.0; 4]);
    colmap_capture(d, "nan", false, keep);
    let images = d.join("nan/sparse/0/images.txt");
    let t = std::fs::read_to_string(&images)
        .unwrap()
        .replacen(" 3.0 1 1.png", " NaN 1 1.png", 1);
    std::fs::write(&images, t).unwrap();
    let cases = [
        train_case("cut", "cameras.bin", "truncated"),
        train_case("nophoto", "2.png", "does not exist"),
        train_case("fov", "cameras.txt", "FOV is not supported"),
        train_case("scale", "1.png", "not one scale"),
        train_case("sizes", "3.png", "one size"),
        train_case("nopoints", "points3D.bin", "no points"),
        train_case("nocam", "images.bin", "uses camera 7"),
        train_case("quat", "images.txt", "not a rotation"),
        train_case("nan", "images.txt", "TZ is NaN"),
    ];
    check_refusals(d, &cases);
}

// ---------------------------------------------------------------------------------------
// The project's decision on valid pictures in other pixel formats: they are CONVERTED, not
// refused, with one `note:` line on stderr that names the file and says what was done
// (16-bit samples / 65535, palette expanded, gray copied to R, G and B, alpha composited on
// the chosen background). The library tests (scene/tests/formats.rs) check the converted
// values.

/// The pixel formats: file name, bytes, and the words of its note.
fn formats() -> Vec<(&'static str, Vec<u8>, &'static str)> {
    use image::{DynamicImage as D, ImageBuffer as B, Luma, LumaA, Rgb, Rgba};
    vec![
        (
            "gray.png",
            png_of(&D::ImageLuma8(B::from_fn(4, 4, |x, _| Luma([60 * x as u8])))),
            "converted 8-bit grayscale to RGB (gray copied to R, G and B)",
        ),
        (
            "gray_alpha.png",
            png_of(&D::ImageLumaA8(B::from_fn(4, 4, |x, _| LumaA([60 * x as u8, 128])))),
            "converted 8-bit grayscale+alpha to RGB (gray copied to R, G and B, alpha composited on white)",
        ),
        (
            "deep.png",
            png_of(&D::ImageRgb16(B::from_fn(4, 4, |x, _| Rgb([9000 * x as u16, 65535, 0])))),
            "converted 16-bit RGB to RGB (samples / 65535)",
        ),
        (
            "rgba.png",
            png_of(&D::ImageRgba8(B::from_fn(4, 4, |x, _| Rgba([200, 60 * x as u8, 0, 100])))),
            "converted 8-bit RGBA to RGB (alpha composited on white)",
        ),
        (
            "palette.png",
            palette_png(4, 4, &[[255, 0, 0], [0, 0, 255]], |x, y| ((x + y) % 2) as u8),
            "converted 8-bit palette RGB to RGB (palette expanded)",
        ),
    ]
}

/// The background is chosen from the data when `--background` is not given: the fast preset
/// trains images with transparent pixels on random backgrounds, with a note, and records it;
/// opaque images, the spec preset and an explicit `--background` keep one colour.
#[test]
fn transparent_images_train_on_random_backgrounds_by_default_with_the_fast_preset() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rgba = formats().into_iter().find(|f| f.0 == "rgba.png").unwrap().1;
    // instant-ngp folders with a box (the fixture's cameras are parallel).
    let top = format!("{}\"aabb_scale\": 1, ", Layout::Ngp.top());
    for (name, first) in [("rgba", "img/rgba.png"), ("opaque", "img/c.png")] {
        // Frame 0 is held out for validation: the transparent frame trains.
        let json = transforms(&top, &["img/a.png", first, "img/b.png"]);
        Layout::Ngp.folder(d, name, Some(json));
    }
    put(&d.join("rgba"), "img/rgba.png", &rgba);
    let background = |run: &str| -> (String, bool) {
        let text = std::fs::read_to_string(d.join(run).join("config.json")).unwrap();
        let c: serde_json::Value = serde_json::from_str(&text).unwrap();
        let random = c["fast"]["random_background"].as_bool().unwrap_or(false);
        (
            c["data"]["options"]["background"]
                .as_str()
                .unwrap()
                .to_string(),
            random,
        )
    };
    let white: &[&str] = &["--background", "white"];
    // DATA, flags, more flags, the background config.json records, whether a note says so.
    type BackgroundCase<'a> = (&'a str, &'a [&'a str], &'a [&'a str], &'a str, bool);
    let cases: [BackgroundCase; 4] = [
        ("rgba", TINY_FAST, &[], "random", true),
        ("rgba", TINY_SPEC, &[], "black", false),
        ("opaque", TINY_FAST, &[], "black", false),
        ("rgba", TINY_FAST, white, "white", false),
    ];
    for (k, (data, flags, extra, want, note)) in cases.into_iter().enumerate() {
        let run = format!("run{k}");
        let mut args = vec!["train", data, "--out", &run];
        args.extend_from_slice(flags);
        args.extend_from_slice(extra);
        let o = ok(nerf(d, &args), &format!("{data} {flags:?}"));
        let said = stderr(&o).contains("trains on random backgrounds");
        assert_eq!(said, note, "{data} {flags:?}: {}", stderr(&o));
        let (bg, random) = background(&run);
        assert_eq!(
            (bg.as_str(), random),
            (want, want == "random"),
            "{data} {flags:?}"
        );
    }
}

#[test]
fn other_pixel_formats_are_converted_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (file, bytes, note) in formats() {
        for layout in [Layout::BlenderHoldout, Layout::Ngp] {
            let name = format!("{}_{}", layout.json(), file);
            let folder = layout.folder(
                d,
                &name,
                Some(transforms(
                    layout.top(),
                    &[&format!("img/{file}"), "img/a.png", "img/b.png"],
                )),
            );
            put(&d.join(&folder), &format!("img/{file}"), &bytes);
            let mut args = vec!["train", &folder, "--out", "run", "--background", "white"];
            args.extend_from_slice(TINY_SPEC);
            let o = ok(nerf(d, &args), &format!("training on {folder}"));
            let err = stderr(&o);
            let notes: Vec<&str> = err.lines().filter(|l| l.starts_with("note: ")).collect();
            assert!(
                notes.iter().any(|l| l.contains(file) && l.contains(note)),
                "{folder}: no note naming {file} with `{note}`:\n{err}"
            );
            std::fs::remove_dir_all(d.join("run")).unwrap();
        }
        // fit-image converts too (its own words: alpha is dropped there, not composited). A
        // palette PNG is decoded as RGB by the `image` crate, so fit-image cannot tell yet
        // (see `refusals_and_notes_that_need_fixes_outside_the_loaders`).
        if file == "palette.png" {
            continue;
        }
        put(d, file, &bytes);
        let o = ok(
            nerf(d, &tiny_fit(file, "fit")),
            &format!("fit-image {file}"),
        );
        let err = stderr(&o);
        assert!(
            err.lines()
                .any(|l| l.starts_with("note: ") && l.contains(file) && l.contains("converted")),
            "fit-image {file}: no conversion note:\n{err}"
        );
        std::fs::remove_dir_all(d.join("fit")).unwrap();
    }
}

// ---------------------------------------------------------------------------------------
// fit-image.

#[test]
fn broken_fit_image_inputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let png = rgb_png(8, 8);
    put(d, "huge.png", absurd_png(1_000_000, 1_000_000));
    put(d, "cut.png", &png[..png.len() / 2]);
    put(d, "words.png", "plain text pretending to be a picture\n");
    put(d, "good.png", &png);
    put(d, "blocker", "a regular file");
    let cases = vec![
        case(&tiny_fit("huge.png", "o"), "huge.png", "limit"),
        case(&tiny_fit("cut.png", "o"), "cut.png", "cannot decode"),
        case(&tiny_fit("words.png", "o"), "words.png", "cannot decode"),
        case(
            &tiny_fit("good.png", "blocker/run"),
            "blocker",
            "not a directory",
        ),
    ];
    check_refusals(d, &cases);
}

// ---------------------------------------------------------------------------------------
// Checkpoints: a tiny real run of each preset, then corrupted copies.

/// A directory with a tiny spec run `spec` and a tiny fast run `fast` of the built-in scene
/// at 16x16, trained once for all the tests that need them.
fn runs() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut spec = vec!["train", "builtin:procedural:16", "--out", "spec"];
        spec.extend_from_slice(TINY_SPEC);
        ok(nerf(d, &spec), "the tiny spec run");
        let mut fast = vec!["train", "builtin:procedural:16", "--out", "fast"];
        fast.extend_from_slice(TINY_FAST);
        ok(nerf(d, &fast), "the tiny fast run");
        dir
    })
    .path()
}

/// Copies run `from` of [`runs`] to `to`.
fn copy_run(from: &str, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(runs().join(from)).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
}

/// The run `from` copied to `root/name` with its checkpoint replaced by `edit(bytes)`.
fn corrupt(root: &Path, from: &str, name: &str, edit: impl FnOnce(Vec<u8>) -> Vec<u8>) {
    let to = root.join(name);
    copy_run(from, &to);
    let ck = to.join("checkpoint.safetensors");
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, edit(bytes)).unwrap();
}

/// The run `from` copied to `root/name` with the checkpoint's header edited as JSON (its
/// data kept).
fn edit_header(root: &Path, from: &str, name: &str, edit: impl FnOnce(&mut serde_json::Value)) {
    corrupt(root, from, name, |bytes| {
        let (mut header, data) = split_safetensors(&bytes);
        edit(&mut header);
        join_safetensors(&header, &data)
    });
}

/// Edits the model configuration stored in a checkpoint header's metadata.
fn edit_config(header: &mut serde_json::Value, edit: impl FnOnce(&mut serde_json::Value)) {
    let meta = &mut header["__metadata__"];
    let mut config: serde_json::Value =
        serde_json::from_str(meta["config"].as_str().unwrap()).unwrap();
    edit(&mut config);
    meta["config"] = serde_json::Value::String(config.to_string());
}

/// The first tensor name of a header with `prefix`.
fn tensor_named(header: &serde_json::Value, prefix: &str) -> String {
    header
        .as_object()
        .unwrap()
        .keys()
        .find(|k| k.starts_with(prefix))
        .unwrap_or_else(|| panic!("no tensor {prefix}*"))
        .clone()
}

#[test]
fn broken_checkpoints_are_refused_by_render_eval_and_resume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ck = "checkpoint.safetensors";
    for from in ["spec", "fast"] {
        corrupt(d, from, &format!("{from}_truncated"), |b| {
            b[..b.len() / 2].to_vec()
        });
        corrupt(d, from, &format!("{from}_short"), |b| b[..5].to_vec());
        corrupt(d, from, &format!("{from}_flipped"), |mut b| {
            // Bytes of the JSON header (after the 8-byte length) flipped.
            for x in &mut b[20..28] {
                *x ^= 0xa5;
            }
            b
        });
        edit_header(d, from, &format!("{from}_shape"), |h| {
            // The first weight's shape transposed: the header is valid, the tensor is not.
            let name = tensor_named(h, if from == "spec" { "trunk" } else { "density" });
            let shape = h[&name]["shape"].as_array_mut().unwrap();
            shape.reverse();
            if shape.len() == 1 || shape[0] == shape[1] {
                shape.push(serde_json::json!(1));
            }
        });
        corrupt(d, from, &format!("{from}_nan"), |mut b| {
            let (header, _) = split_safetensors(&b);
            let n = u64::from_le_bytes(b[..8].try_into().unwrap()) as usize;
            let name = tensor_named(&header, if from == "spec" { "trunk" } else { "density" });
            let at = 8 + n + header[&name]["data_offsets"][0].as_u64().unwrap() as usize;
            b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
            b
        });
        let to = d.join(format!("{from}_noconfig"));
        copy_run(from, &to);
        std::fs::remove_file(to.join("config.json")).unwrap();
    }
    // Another model configuration: the metadata says other widths / another table size.
    edit_header(d, "spec", "spec_wider", |h| {
        edit_config(h, |c| c["model"]["width"] = serde_json::json!(32))
    });
    edit_header(d, "fast", "fast_table", |h| {
        edit_config(h, |c| c["log2_table_size"] = serde_json::json!(10))
    });
    // Absurd configurations (4096 layers of 4096: 275 GB of tensors; 2^20-wide networks):
    // refused from the file's size before the model is allocated.
    edit_header(d, "spec", "spec_huge", |h| {
        edit_config(h, |c| {
            c["model"]["width"] = serde_json::json!(4096);
            c["model"]["depth"] = serde_json::json!(4096);
        })
    });
    edit_header(d, "fast", "fast_huge", |h| {
        edit_config(h, |c| c["hidden"] = serde_json::json!(1 << 20))
    });
    // A run whose config.json names the other preset than its checkpoint.
    for (from, other) in [("spec", "fast"), ("fast", "spec")] {
        let to = d.join(format!("{from}_as_{other}"));
        copy_run(from, &to);
        let cfg = to.join("config.json");
        let mut c: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&cfg).unwrap()).unwrap();
        c["preset"] = serde_json::json!(other);
        std::fs::write(&cfg, c.to_string()).unwrap();
    }

    let problems: Vec<(String, &str, &str)> = ["spec", "fast"]
        .iter()
        .flat_map(|from| {
            [
                (format!("{from}_truncated"), ck, "truncated or corrupt"),
                (format!("{from}_short"), ck, "shorter than 8 bytes"),
                (format!("{from}_flipped"), ck, "header"),
                (format!("{from}_shape"), ck, "shape is"),
                (format!("{from}_nan"), ck, "NaN"),
                (format!("{from}_noconfig"), "config.json", "cannot read"),
            ]
        })
        .chain([
            ("spec_wider".to_string(), ck, "shape is"),
            ("fast_table".to_string(), ck, "shape is"),
            (
                "spec_huge".to_string(),
                ck,
                "its configuration needs at least",
            ),
            (
                "fast_huge".to_string(),
                ck,
                "its configuration needs at least",
            ),
            ("spec_as_fast".to_string(), ck, "format"),
            ("fast_as_spec".to_string(), ck, "format"),
        ])
        .collect();
    let mut cases = Vec::new();
    for (run, file, problem) in &problems {
        // `render` and `eval` read the checkpoint for rendering; `train --resume` for
        // training. The *_as_* runs differ only in config.json, which render does not read
        // for the model: they are resume cases.
        if !run.contains("_as_") {
            cases.push(case(&["render", run, "--out", "renders"], file, problem));
            cases.push(case(&["eval", run, "builtin:procedural:16"], file, problem));
            cases.push(case(
                &["export", "mesh", run, "--out", "m.ply"],
                file,
                problem,
            ));
            cases.push(case(
                &["export", "points", run, "--out", "p.ply"],
                file,
                problem,
            ));
        }
        let mut resume = vec!["train", "builtin:procedural:16", "--out", run, "--resume"];
        resume.extend_from_slice(&TINY_SPEC[..2]);
        cases.push(case(&resume, file, problem));
    }
    // `render --cameras FILE.npz`: the poses of novel views, through the npz reader.
    copy_run("spec", &d.join("good"));
    let mut nan = pose_at(4.0);
    nan[7] = f64::NAN;
    let cams = npz(&[("c2ws_test".to_string(), npy_f64(&[1, 4, 4], &pose_at(4.0)))]);
    put(d, "cams_cut.npz", &cams[..cams.len() - 10]);
    put(
        d,
        "cams_nan.npz",
        npz(&[("c2ws_test".to_string(), npy_f64(&[1, 4, 4], &nan))]),
    );
    put(
        d,
        "cams_empty.npz",
        npz(&[("c2ws_test".to_string(), npy_f64(&[0, 4, 4], &[]))]),
    );
    put(
        d,
        "cams_other.npz",
        npz(&[("poses".to_string(), npy_f64(&[1, 4, 4], &pose_at(4.0)))]),
    );
    for (file, problem) in [
        ("cams_cut.npz", "truncated or corrupt"),
        ("cams_nan.npz", "pose 0 of `c2ws_test` is invalid"),
        ("cams_empty.npz", "with n >= 1"),
        (
            "cams_other.npz",
            "missing array `c2ws_test` (the archive holds: poses)",
        ),
    ] {
        cases.push(case(
            &["render", "good", "--cameras", file, "--out", "renders"],
            file,
            problem,
        ));
    }
    check_refusals(d, &cases);
}

// ---------------------------------------------------------------------------------------
// Outputs that cannot be written (the tests run as root, so permission bits would not stop a
// write: the parent of each output is a regular file).

#[test]
fn unwritable_outputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    put(d, "blocker", "a regular file");
    put(d, "good.png", rgb_png(8, 8));
    copy_run("spec", &d.join("spec"));
    let mut train = vec!["train", "builtin:procedural:16", "--out", "blocker/run"];
    train.extend_from_slice(TINY_SPEC);
    let cases = vec![
        case(&train, "blocker", "not a directory"),
        case(
            &["render", "spec", "--out", "blocker/renders"],
            "blocker",
            "not a directory",
        ),
        case(
            &argv("fit-image good.png --iters 1 --out blocker/fit"),
            "blocker",
            "not a directory",
        ),
        case(
            &argv("export mesh spec --resolution 8 --out blocker/mesh.ply"),
            "blocker",
            "not a directory",
        ),
        case(
            &argv("export points spec --stride 8 --out blocker/points.ply"),
            "blocker",
            "not a directory",
        ),
    ];
    check_refusals(d, &cases);
}

// ---------------------------------------------------------------------------------------
// `nerf export`: its flags, and a run whose density never reaches the threshold.

#[test]
fn export_flags_out_of_range_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    copy_run("fast", &d.join("fast"));
    let cases = vec![
        case(
            &argv("export mesh fast --resolution 4"),
            "--resolution",
            "8..=1024",
        ),
        case(
            &argv("export mesh fast --resolution 5000"),
            "--resolution",
            "8..=1024",
        ),
        case(
            &argv("export mesh fast --threshold -1"),
            "--threshold",
            "> 0",
        ),
        case(
            &argv("export mesh fast --threshold nan"),
            "--threshold",
            "> 0",
        ),
        case(
            &argv("export mesh fast --threshold x"),
            "--threshold",
            "invalid",
        ),
        case(&argv("export mesh fast --out mesh.stl"), "mesh.stl", ".ply"),
        case(
            &argv("export mesh fast --resolution 8 --threshold 1e30"),
            "fast",
            "no surface",
        ),
        case(&argv("export mesh nothere"), "nothere", "no such run"),
        case(&argv("export points fast --stride 0"), "--stride", "1..=64"),
        case(
            &argv("export points fast --opacity 0"),
            "--opacity",
            "(0, 1]",
        ),
        case(
            &argv("export points fast --opacity 1.5"),
            "--opacity",
            "(0, 1]",
        ),
        case(
            &argv("export points fast --data nothere.npz"),
            "nothere.npz",
            "reading --data",
        ),
    ];
    check_refusals(d, &cases);
}

#[test]
fn broken_camera_paths_and_ranges_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    copy_run("fast", &d.join("fast"));
    let frame = r#"{"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,4, 0,0,0,1], "fov": 50}"#;
    let files = [
        ("cut.json", r#"{"render_width": 8, "render_height": 8, "camera_pa"#.to_string(), "EOF"),
        ("nosize.json", format!(r#"{{"render_height": 8, "camera_path": [{frame}]}}"#), "`render_width` is missing"),
        ("empty.json", r#"{"render_width": 8, "render_height": 8, "camera_path": []}"#.to_string(), "holds no frames"),
        ("fov.json", r#"{"render_width": 8, "render_height": 8, "camera_path": [{"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,4], "fov": 0}]}"#.to_string(), "camera_path[0].fov"),
        ("skew.json", r#"{"render_width": 8, "render_height": 8, "camera_path": [{"camera_to_world": [1,1,0,0, 0,1,0,0, 0,0,1,4], "fov": 50}]}"#.to_string(), "rigid"),
        ("nan.json", r#"{"render_width": 8, "render_height": 8, "camera_path": [{"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,NaN], "fov": 50}]}"#.to_string(), "NaN"),
        ("fisheye.json", format!(r#"{{"render_width": 8, "render_height": 8, "camera_type": "fisheye", "camera_path": [{frame}]}}"#), "perspective"),
    ];
    let mut cases = Vec::new();
    for (name, text, problem) in &files {
        put(d, name, text);
        cases.push(case(
            &["render", "fast", "--camera-path", name, "--out", "r"],
            name,
            problem,
        ));
    }
    put(
        d,
        "good.json",
        format!(r#"{{"render_width": 8, "render_height": 8, "camera_path": [{frame}, {frame}]}}"#),
    );
    cases.extend([
        case(
            &argv("render fast --camera-path none.json --out r"),
            "none.json",
            "cannot read",
        ),
        case(
            &argv("render fast --camera-path good.json --range 1..1 --out r"),
            "--range",
            "empty",
        ),
        case(
            &argv("render fast --camera-path good.json --range 0..3 --out r"),
            "--range",
            "2 frames",
        ),
        case(
            &argv("render fast --camera-path good.json --range a..b --out r"),
            "--range",
            "expected A..B",
        ),
        case(
            &argv("render fast --camera-path good.json --range 5 --out r"),
            "--range",
            "expected A..B",
        ),
        case(
            &argv("render fast --range 2..99 --out r"),
            "--range",
            "40 frames",
        ),
        case(
            &argv("render fast --camera-path good.json --fps 0 --out r"),
            "--fps",
            "(0, 100]",
        ),
    ]);
    check_refusals(d, &cases);
}

// ---------------------------------------------------------------------------------------
// Cases whose fix lay outside the loaders, in the commands' own code.

#[test]
fn refusals_and_notes_in_the_commands_own_code() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    put(d, "blocker", "a regular file");
    let jpeg = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/regressions/image/jpeg-claims-360-megapixels");
    std::fs::copy(jpeg, d.join("huge.jpg")).unwrap();
    copy_run("fast", &d.join("fast_flags"));
    copy_run("spec", &d.join("spec_flags"));
    copy_run("spec", &d.join("blocked"));
    // eval writes eval_val.json (then .csv) into the run: a folder of that name is in the way.
    std::fs::create_dir_all(d.join("blocked/eval_val.json")).unwrap();
    // train.rs: a resumed run takes its preset from config.json; a fast run resumed with
    // `--preset spec` (and the reverse) is refused.
    let mut fast_as_spec = vec!["train", "builtin:procedural:16", "--out", "fast_flags"];
    fast_as_spec.extend_from_slice(&["--resume", "--preset", "spec"]);
    fast_as_spec.extend_from_slice(&TINY_SPEC[2..]);
    let mut spec_as_fast = argv("train builtin:procedural:16 --out spec_flags --resume");
    spec_as_fast.extend(TINY_FAST.iter().map(|s| s.to_string()));
    // train.rs: an unwritable --out is refused before the model's checks can print (the
    // default density is ReLU here, whose dead-start check may warn): TINY_SPEC without its
    // `--density softplus`.
    let softplus = TINY_SPEC
        .windows(2)
        .position(|w| w == ["--density", "softplus"])
        .unwrap();
    let mut relu = vec!["train", "builtin:procedural:16", "--out", "blocker/run"];
    relu.extend_from_slice(&TINY_SPEC[..softplus]);
    relu.extend_from_slice(&TINY_SPEC[softplus + 2..]);
    let cases = vec![
        case(&fast_as_spec, "fast_flags", "preset"),
        case(&spec_as_fast, "spec_flags", "preset"),
        case(&relu, "blocker", "not a directory"),
        // fit_image.rs: a 483-byte JPEG claiming 31237 x 11523 pixels (found by the `image`
        // fuzz target) is refused from its header (`field2d::Target::decode`), not decoded
        // (360 MB) and converted (4.3 GB).
        case(&tiny_fit("huge.jpg", "fit"), "huge.jpg", "limit"),
        // eval.rs: the outputs are checked before "evaluating step ..." and the renders.
        case(
            &["eval", "blocked", "builtin:procedural:16"],
            "eval_val.json",
            "directory",
        ),
    ];
    check_refusals(d, &cases);
    // fit_image.rs: a palette PNG is expanded with a note (`field2d::Target::decode`).
    let (file, bytes, _) = formats().pop().unwrap();
    put(d, file, &bytes);
    let o = ok(nerf(d, &tiny_fit(file, "fit")), "fit-image palette.png");
    assert!(stderr(&o).contains("palette"), "{}", stderr(&o));
}

/// The inputs that once crashed the `checkpoint` fuzz target (fuzz/regressions/checkpoint),
/// as the checkpoint of a run: `render` renders it or refuses it in one line, never panics.
#[test]
fn checkpoint_fuzz_regressions_do_not_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/regressions/checkpoint");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return;
    };
    let root = tempfile::tempdir().unwrap();
    for input in entries.map(|e| e.unwrap().path()) {
        let run = root.path().join("run");
        copy_run("spec", &run);
        std::fs::copy(&input, run.join("checkpoint.safetensors")).unwrap();
        let o = nerf(root.path(), &["render", "run", "--out", "renders"]);
        let err = stderr(&o);
        assert!(
            matches!(o.status.code(), Some(0) | Some(2)) && !err.contains("panicked"),
            "{input:?}: {:?} {err}",
            o.status.code()
        );
        std::fs::remove_dir_all(&run).unwrap();
        let _ = std::fs::remove_dir_all(root.path().join("renders"));
    }
}
