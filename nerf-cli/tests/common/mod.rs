//! Helpers shared by the CLI's integration tests: run the binary, read its output, spell its
//! command lines, check the files a run writes.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output};

/// Runs `nerf ARGS` with `dir` as the working directory.
pub fn nerf(dir: &Path, args: &[impl AsRef<OsStr>]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nerf"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the nerf binary runs")
}

/// The command's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The command's stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The arguments of a command line written as one string: its words, split at white space
/// (so no argument may hold a space).
pub fn argv(line: &str) -> Vec<String> {
    line.split_whitespace().map(String::from).collect()
}

/// `train builtin:procedural FLAGS --iters ITERS --eval-every 0 --eval-views VIEWS --out OUT`:
/// a run on the built-in scene evaluated (on `views` views) only once it has finished.
pub fn builtin_train(flags: &str, iters: &str, views: u32, out: &str) -> Vec<String> {
    argv(&format!(
        "train builtin:procedural {flags} --iters {iters} --eval-every 0 --eval-views {views} --out {out}"
    ))
}

/// Asserts that every file of `files` exists under `dir` and is not empty.
pub fn assert_non_empty(dir: &Path, files: &[&str]) {
    for f in files {
        let len = std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{f} missing or empty");
    }
}

/// Writes `dir/transforms_{name}.json` and `dir/{name}/r_{i}.png` in the Blender layout
/// (OpenGL poses, `camera_angle_x`, file paths without extension); `image(i)` is the RGB of
/// view `i`, `side` x `side` pixels in [0, 1].
pub fn write_blender_split(
    dir: &Path,
    name: &str,
    fov_x: f32,
    side: u32,
    poses: &[camera::Pose],
    image: impl Fn(usize) -> Vec<f32>,
) {
    std::fs::create_dir_all(dir.join(name)).unwrap();
    let mut frames = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let rgb = image(i);
        let bytes: Vec<u8> = rgb
            .iter()
            .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect();
        image::RgbImage::from_raw(side, side, bytes)
            .unwrap()
            .save(dir.join(name).join(format!("r_{i}.png")))
            .unwrap();
        let m = pose.opencv_to_opengl().to_matrix();
        frames.push(serde_json::json!({
            "file_path": format!("./{name}/r_{i}"),
            "transform_matrix": m,
        }));
    }
    let json = serde_json::json!({ "camera_angle_x": fov_x, "frames": frames });
    std::fs::write(
        dir.join(format!("transforms_{name}.json")),
        serde_json::to_string_pretty(&json).unwrap(),
    )
    .unwrap();
}

/// Asserts that every file of `files` exists under `dir`.
pub fn assert_files(dir: &Path, files: &[&str]) {
    for f in files {
        assert!(dir.join(f).is_file(), "{f} missing in {}", dir.display());
    }
}

/// The count of element `name` (`vertex`, `edge`, `face`) in the header of the PLY at `path`
/// (0 when the header declares none).
pub fn ply_count(path: &Path, name: &str) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap();
    let header = String::from_utf8_lossy(&bytes[..end]).into_owned();
    header
        .lines()
        .find_map(|l| l.strip_prefix(&format!("element {name} ")))
        .map_or(0, |n| n.parse().unwrap())
}
