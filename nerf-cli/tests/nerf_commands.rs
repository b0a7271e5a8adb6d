//! End-to-end tests of `nerf train`, `render`, `eval` and `rays`: the binary run in temporary
//! directories on a tiny Blender-layout dataset written here from the built-in procedural
//! scene (16x16 pixels, 6 train, 2 val and 3 test views), with a tiny model.

use std::path::{Path, PathBuf};
use std::process::Output;

use camera::Pose;

mod common;
use common::{
    argv, assert_files, assert_non_empty, nerf, ply_count, stderr, stdout, write_blender_split,
};
use test_support::flags::TINY_SPEC_EVAL;
use test_support::npy::{npy, npy_f64};
use test_support::npz::zip_stored;

/// Asserts success, showing stderr otherwise.
fn ok(o: Output) -> Output {
    assert!(o.status.success(), "failed: {}", stderr(&o));
    o
}

/// Image side of the fixture.
const SIDE: u32 = 16;

/// The procedural scene at 16x16 written as a Blender folder `root/data`, with test images.
fn dataset(root: &Path) -> PathBuf {
    let opts = scene::ProceduralOptions {
        width: SIDE,
        height: SIDE,
        train_views: 6,
        val_views: 2,
        test_views: 3,
        supersample: 1,
        ..Default::default()
    };
    let s = scene::procedural_scene(&opts).unwrap();
    let dir = root.join("data");
    let d = &s.dataset;
    write_blender_split(&dir, "train", opts.fov_x, SIDE, d.train.poses(), |i| {
        d.train.image(i).to_vec()
    });
    let val = d.val.as_ref().unwrap();
    write_blender_split(&dir, "val", opts.fov_x, SIDE, val.poses(), |i| {
        val.image(i).to_vec()
    });
    write_blender_split(&dir, "test", opts.fov_x, SIDE, &d.test_poses, |i| {
        s.render(&d.test_poses[i]).unwrap().rgb
    });
    dir
}

/// `nerf train data --out OUT TINY_SPEC_EVAL --iters ITERS [extra]`.
fn train(root: &Path, out: &str, iters: u64, extra: &[&str]) -> Output {
    let iters = iters.to_string();
    let mut args = vec!["train", "data", "--out", out, "--iters", &iters];
    args.extend_from_slice(TINY_SPEC_EVAL);
    args.extend_from_slice(extra);
    nerf(root, &args)
}

/// A dataset and a 20-step run `root/run` of it.
fn trained(root: &Path) -> PathBuf {
    dataset(root);
    ok(train(root, "run", 20, &[]));
    root.join("run")
}

/// The lines of a CSV file, split at commas.
fn csv_cells(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

/// The `train_psnr` column of a run's `metrics.csv`, as written.
fn train_psnr_column(run: &Path) -> Vec<String> {
    let rows = csv_cells(&run.join("metrics.csv"));
    let col = rows[0].iter().position(|c| c == "train_psnr").unwrap();
    rows[1..].iter().map(|r| r[col].clone()).collect()
}

/// Number of image frames of a GIF file: walks its blocks (header, screen descriptor and
/// global colour table, then extensions and images, each made of length-prefixed
/// sub-blocks, up to the trailer 0x3B).
fn gif_frames(path: &Path) -> usize {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..3], b"GIF", "{} is not a GIF", path.display());
    let table = |flags: u8| {
        if flags & 0x80 != 0 {
            3 << ((flags & 7) + 1)
        } else {
            0
        }
    };
    let mut i = 13 + table(b[10]);
    let skip_sub_blocks = |mut i: usize| {
        while b[i] != 0 {
            i += b[i] as usize + 1;
        }
        i + 1
    };
    let mut frames = 0;
    loop {
        match b[i] {
            0x21 => i = skip_sub_blocks(i + 2),
            0x2C => {
                frames += 1;
                i = skip_sub_blocks(i + 10 + table(b[i + 9]) + 1);
            }
            0x3B => return frames,
            x => panic!("unexpected GIF block 0x{x:02x} at {i}"),
        }
    }
}

#[test]
fn train_writes_the_run_directory() {
    let root = tempfile::tempdir().unwrap();
    let run = trained(root.path());
    assert_non_empty(
        &run,
        &[
            "config.json",
            "metrics.csv",
            "psnr_steps.svg",
            "psnr_steps.png",
            "psnr_seconds.svg",
            "psnr_seconds.png",
            "val/step_000010.png",
            "val/step_000020.png",
            "checkpoint.safetensors",
        ],
    );
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["model"]["width"], 16);
    assert_eq!(config["render"]["samples"], 8);
    // A row at steps 10 and 20, both with a validation PSNR (evaluations at 10 and at the end).
    let rows = csv_cells(&run.join("metrics.csv"));
    let header = ["step", "seconds", "train_psnr", "val_psnr", "val_pixels"];
    assert_eq!(rows[0], header);
    let steps: Vec<&str> = rows[1..].iter().map(|r| r[0].as_str()).collect();
    assert_eq!(steps, ["10", "20"]);
    // One 16 x 16 validation view, scored whole (within the budget).
    assert!(rows[1..].iter().all(|r| r[4] == "256"), "{rows:?}");
    for r in &rows[1..] {
        for cell in &r[1..] {
            let v: f64 = cell.parse().unwrap();
            assert!(v.is_finite() && v >= 0.0, "{r:?}");
        }
    }
    // Ground truth | render | depth of the one evaluated view: three 16-px panels.
    let strip = image::open(run.join("val/step_000010.png")).unwrap();
    assert!(
        strip.width() >= 3 * SIDE,
        "{}x{}",
        strip.width(),
        strip.height()
    );
}

#[test]
fn resumed_run_matches_an_uninterrupted_one() {
    let root = tempfile::tempdir().unwrap();
    dataset(root.path());
    ok(train(root.path(), "whole", 30, &[]));
    ok(train(root.path(), "parts", 20, &[]));
    ok(train(root.path(), "parts", 30, &["--resume"]));
    let whole = train_psnr_column(&root.path().join("whole"));
    let parts = train_psnr_column(&root.path().join("parts"));
    assert_eq!(whole.len(), 3);
    assert_eq!(whole, parts);
}

/// A run `root/learned` that has learned some geometry (opaque pixels at the scene's depth):
/// a small model with a higher learning rate for 300 steps (about a second).
fn learned(root: &Path) -> PathBuf {
    dataset(root);
    let model = "--width 32 --depth 2 --feature 16 --colour-width 16 --pos-freqs 4 \
        --dir-freqs 1 --batch-rays 256 --samples 16";
    ok(nerf(
        root,
        &argv(&format!(
            "train data --out learned --iters 300 --lr 2e-3 {model} --eval-every 0 --eval-views 1"
        )),
    ));
    root.join("learned")
}

/// A float32 `.npy` file's shape and values (the layout `formats::write_npy_f32` writes).
fn read_npy_f32(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "{}", path.display());
    let n = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + n]).unwrap();
    assert!(
        header.contains("'descr': '<f4', 'fortran_order': False"),
        "{header}"
    );
    let dims = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let shape = dims
        .split(',')
        .filter_map(|d| d.trim().parse().ok())
        .collect();
    let values = bytes[10 + n..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    (shape, values)
}

#[test]
fn render_depth_writes_raw_depth_and_opacity_that_agree_with_the_pictures() {
    let root = tempfile::tempdir().unwrap();
    let run = learned(root.path());
    ok(nerf(root.path(), &["render", "learned", "--depth"]));
    let out = run.join("render");
    let text = std::fs::read_to_string(out.join("depth_scale.json")).unwrap();
    let scale: serde_json::Value = serde_json::from_str(&text).unwrap();
    let num = |k: &str| scale[k].as_f64().unwrap_or_else(|| panic!("{k} in {text}")) as f32;
    let (near, far, threshold) = (num("near"), num("far"), num("opacity_threshold"));
    assert!(2.0 < near && near < far && far < 6.0, "{text}");
    let (mut lo, mut hi, mut opaque) = (f32::INFINITY, f32::NEG_INFINITY, 0);
    for i in 0..3 {
        let (shape, depth) = read_npy_f32(&out.join(format!("frames/depth_{i:03}.npy")));
        assert_eq!(shape, [SIDE as usize, SIDE as usize]);
        let (o_shape, opacity) = read_npy_f32(&out.join(format!("frames/opacity_{i:03}.npy")));
        assert_eq!(o_shape, shape);
        assert!(opacity.iter().all(|a| (0.0..=1.0).contains(a)));
        let v16 = match image::open(out.join(format!("frames/depth16_{i:03}.png"))).unwrap() {
            image::DynamicImage::ImageLuma16(b) => b.into_raw(),
            other => panic!("depth16_{i:03}.png is {:?}, not 16-bit grey", other.color()),
        };
        let grey = image::open(out.join(format!("frames/depth_{i:03}.png")))
            .unwrap()
            .to_luma8()
            .into_raw();
        for p in 0..depth.len() {
            if opacity[p] >= threshold {
                // The 16-bit value decodes to the raw depth within one step of the scale.
                let back = near + (far - near) * (v16[p] as f32 - 1.0) / 65534.0;
                assert!((back - depth[p]).abs() <= (far - near) / 65534.0 + 1e-6);
                assert!(v16[p] >= 1 && grey[p] >= 40, "pixel {p} of frame {i}");
                (lo, hi, opaque) = (lo.min(depth[p]), hi.max(depth[p]), opaque + 1);
            } else {
                assert_eq!((v16[p], grey[p]), (0, 0), "pixel {p} of frame {i}");
            }
        }
    }
    // One scale for the video: near and far are its nearest and farthest opaque pixels.
    assert!(opaque > 0);
    assert_eq!((lo, hi), (near, far));
}

#[test]
fn render_writes_frames_and_gifs_with_one_depth_range_per_video() {
    let root = tempfile::tempdir().unwrap();
    let run = learned(root.path());
    let o = ok(nerf(root.path(), &["render", "learned", "--depth"]));
    let out = run.join("render");
    // The default cameras: the data's three test poses.
    for i in 0..3 {
        for kind in ["rgb", "depth"] {
            let img = image::open(out.join(format!("frames/{kind}_{i:03}.png"))).unwrap();
            assert_eq!((img.width(), img.height()), (SIDE, SIDE));
        }
    }
    assert!(!out.join("frames/rgb_003.png").exists());
    assert_eq!(gif_frames(&out.join("rgb.gif")), 3);
    assert_eq!(gif_frames(&out.join("depth.gif")), 3);
    // The printed range lies around the cameras' distance to the objects (radius 4 orbit,
    // shapes within about 1 of the origin), inside near..far = 2..6.
    let line = stdout(&o)
        .lines()
        .find(|l| l.starts_with("depth range over the video: "))
        .map(String::from)
        .unwrap_or_else(|| panic!("no depth range in {}", stdout(&o)));
    let nums: Vec<f32> = line
        .trim_start_matches("depth range over the video: ")
        .split(" to ")
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        2.0 < nums[0] && nums[0] < nums[1] && nums[1] < 6.0,
        "{line}"
    );
    // One range over the video: the opaque pixels of all frames together span grey 40
    // (nearest) to 255 (farthest); empty pixels are black.
    let greys: Vec<u8> = (0..3)
        .flat_map(|i| {
            image::open(out.join(format!("frames/depth_{i:03}.png")))
                .unwrap()
                .to_luma8()
                .into_raw()
        })
        .filter(|&g| g > 0)
        .collect();
    assert_eq!(greys.iter().min(), Some(&40));
    assert_eq!(greys.iter().max(), Some(&255));

    // --out elsewhere, without --depth: no depth.
    ok(nerf(
        root.path(),
        &["render", "learned", "--out", "elsewhere", "--gif"],
    ));
    assert_eq!(gif_frames(&root.path().join("elsewhere/rgb.gif")), 3);
    assert!(!root.path().join("elsewhere/depth.gif").exists());
    assert!(!root.path().join("elsewhere/frames/depth_000.png").exists());
}

#[test]
fn render_takes_cameras_from_an_npz() {
    let root = tempfile::tempdir().unwrap();
    trained(root.path());
    let poses = Pose::orbit(4.0, 0.5, 2, [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    let flat: Vec<f64> = poses
        .iter()
        .flat_map(|p| p.to_matrix().into_iter().flatten().map(f64::from))
        .collect();
    let npz = zip_stored(&[("my_cams.npy".into(), npy_f64(&[2, 4, 4], &flat))]);
    std::fs::write(root.path().join("cams.npz"), npz).unwrap();
    ok(nerf(
        root.path(),
        &argv("render run --cameras cams.npz --key my_cams --out cams"),
    ));
    assert_eq!(gif_frames(&root.path().join("cams/rgb.gif")), 2);
    // The default key is c2ws_test, which this archive lacks: the error lists what it holds.
    refused(
        &nerf(
            root.path(),
            &["render", "run", "--cameras", "cams.npz", "--out", "c2"],
        ),
        "my_cams",
    );
    assert!(!root.path().join("c2").exists());
}

#[test]
fn render_without_test_poses_orbits_the_training_cameras() {
    let root = tempfile::tempdir().unwrap();
    let run = trained(root.path());
    std::fs::remove_file(root.path().join("data/transforms_test.json")).unwrap();
    ok(nerf(root.path(), &["render", "run", "--frames", "4"]));
    assert_eq!(gif_frames(&run.join("render/rgb.gif")), 4);
}

#[test]
fn eval_writes_psnr_and_ssim_per_view_and_their_means() {
    let root = tempfile::tempdir().unwrap();
    let run = trained(root.path());
    let o = ok(nerf(root.path(), &["eval", "run", "data"]));
    assert!(stdout(&o).contains("mean"), "{}", stdout(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval_val.json")).unwrap()).unwrap();
    assert_eq!(report["split"], "val");
    assert_eq!(report["views"].as_array().unwrap().len(), 2);
    let psnr = report["means"]["psnr"].as_f64().unwrap();
    let ssim = report["means"]["ssim"].as_f64().unwrap();
    assert!(psnr.is_finite() && psnr > 0.0, "{psnr}");
    assert!(ssim > -1.0 && ssim <= 1.0, "{ssim}");
    // The mean of the per-view PSNRs.
    let views: Vec<f64> = report["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["psnr"].as_f64().unwrap())
        .collect();
    assert!((psnr - views.iter().sum::<f64>() / 2.0).abs() < 1e-9);
    let rows = csv_cells(&run.join("eval_val.csv"));
    assert_eq!(rows[0], ["view", "mse", "psnr", "ssim"]);
    assert_eq!(rows.len(), 4, "{rows:?}");
    assert_eq!(rows[3][0], "mean");
    assert_eq!(rows[1][2].parse::<f64>().unwrap(), views[0]);

    ok(nerf(
        root.path(),
        &["eval", "run", "data", "--split", "test", "--views", "2"],
    ));
    let test: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval_test.json")).unwrap())
            .unwrap();
    assert_eq!(test["views"].as_array().unwrap().len(), 2);
    ok(nerf(
        root.path(),
        &["eval", "run", "data", "--split", "train"],
    ));
    assert!(run.join("eval_train.csv").is_file());
}

#[test]
fn rays_writes_cameras_rays_and_samples() {
    let root = tempfile::tempdir().unwrap();
    dataset(root.path());
    let rays = argv("rays data --out geo --rays 5 --samples 4");
    let o = ok(nerf(root.path(), &rays));
    let text = stdout(&o);
    assert!(text.contains("6 train, 2 val"), "{text}");
    assert!(text.contains("near 2, far 6"), "{text}");
    // Cameras at radius 4 (the procedural scene's).
    assert!(text.contains("4.000 to 4.000"), "{text}");
    // 5 x 4 sample points; 8 frustums of 10 segments, 3 axes and 5 rays; 2 vertices a segment.
    let segments = 8 * 10 + 3 + 5;
    assert_eq!(
        (
            ply_count(&root.path().join("geo/rays.ply"), "vertex"),
            ply_count(&root.path().join("geo/rays.ply"), "edge")
        ),
        (20 + 2 * segments, segments)
    );
    let top = image::open(root.path().join("geo/top.png")).unwrap();
    assert_eq!((top.width(), top.height()), (800, 800));
    // Seeded: the same command writes the same file.
    let first = std::fs::read(root.path().join("geo/rays.ply")).unwrap();
    ok(nerf(root.path(), &rays));
    assert_eq!(
        first,
        std::fs::read(root.path().join("geo/rays.ply")).unwrap()
    );
}

/// Asserts exit code 2 and a single `error: ...` line on stderr that contains `needle`.
fn refused(o: &Output, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(lines[0].contains(needle), "{needle:?} not in {err}");
}

#[test]
fn bad_input_is_one_line_exit_2_naming_the_file_and_writes_nothing() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let run = trained(r);

    // train: missing DATA, a folder without transforms, malformed JSON, a missing PNG.
    refused(&train_on(r, "nope", "t1"), "nope");
    std::fs::create_dir(r.join("empty")).unwrap();
    refused(&train_on(r, "empty", "t2"), "empty");
    let bad_json = r.join("badjson");
    std::fs::create_dir(&bad_json).unwrap();
    std::fs::write(
        bad_json.join("transforms_train.json"),
        "{ \"camera_angle_x\": 0.7, ",
    )
    .unwrap();
    refused(&train_on(r, "badjson", "t3"), "transforms_train.json");
    copy_dir(&r.join("data"), &r.join("nopng"));
    std::fs::remove_file(r.join("nopng/train/r_3.png")).unwrap();
    refused(&train_on(r, "nopng", "t4"), "r_3.png");
    for t in ["t1", "t2", "t3", "t4"] {
        assert!(!r.join(t).exists(), "{t} was created");
    }

    // eval and render: a missing DATA, a dir without checkpoint, a truncated checkpoint.
    refused(&nerf(r, &["eval", "run", "nope"]), "nope");
    refused(&nerf(r, &["eval", "run", "nopng"]), "r_3.png");
    refused(
        &nerf(r, &["eval", "empty", "data"]),
        "checkpoint.safetensors",
    );
    refused(&nerf(r, &["render", "empty"]), "checkpoint.safetensors");
    refused(&nerf(r, &["render", "missing-run"]), "missing-run");
    copy_dir(&run, &r.join("cut"));
    let ck = r.join("cut/checkpoint.safetensors");
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, &bytes[..bytes.len() / 2]).unwrap();
    refused(&nerf(r, &["eval", "cut", "data"]), "checkpoint.safetensors");
    refused(&nerf(r, &["render", "cut"]), "checkpoint.safetensors");
    assert!(!r.join("cut/render").exists());
    assert!(!r.join("cut/eval_val.json").exists());
    // A split the data does not have; cameras that are not an npz.
    std::fs::remove_file(r.join("nopng/transforms_test.json")).unwrap();
    copy_dir(&r.join("data"), &r.join("notest"));
    std::fs::remove_file(r.join("notest/transforms_test.json")).unwrap();
    refused(
        &nerf(r, &["eval", "run", "notest", "--split", "test"]),
        "test split",
    );
    std::fs::write(r.join("cams.npz"), b"not a zip").unwrap();
    refused(
        &nerf(
            r,
            &["render", "run", "--cameras", "cams.npz", "--out", "r1"],
        ),
        "cams.npz",
    );
    refused(
        &nerf(
            r,
            &["render", "run", "--cameras", "none.npz", "--out", "r2"],
        ),
        "none.npz",
    );
    assert!(!r.join("r1").exists() && !r.join("r2").exists());
    assert!(!run.join("eval_test.json").exists());
}

/// `nerf train DATA --out OUT TINY_SPEC_EVAL --iters 20`.
fn train_on(root: &Path, data: &str, out: &str) -> Output {
    let mut args = vec!["train", data, "--out", out, "--iters", "20"];
    args.extend_from_slice(TINY_SPEC_EVAL);
    nerf(root, &args)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let dest = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &dest);
        } else {
            std::fs::copy(&p, &dest).unwrap();
        }
    }
}

#[test]
fn demo_writes_both_gifs_and_its_summary() {
    // A small budget at 16x16: the files and their shapes, not the demo's PSNR (that is
    // measured by running `nerf demo` itself, see the README and the closing note of issue 4).
    let root = tempfile::tempdir().unwrap();
    let o = ok(nerf(
        root.path(),
        &argv("demo --out d --iters 20 --eval-every 0 --size 16"),
    ));
    let out = root.path().join("d");
    assert_files(
        &out,
        &[
            "rgb.gif",
            "depth.gif",
            "demo.json",
            "config.json",
            "metrics.csv",
            "checkpoint.safetensors",
            "psnr_steps.svg",
            "psnr_seconds.png",
            "val/step_000020.png",
        ],
    );
    // The built-in scene's test orbit has 40 poses: one frame each.
    assert_eq!(gif_frames(&out.join("rgb.gif")), 40);
    assert_eq!(gif_frames(&out.join("depth.gif")), 40);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("demo.json")).unwrap()).unwrap();
    assert_eq!(summary["steps"], 20);
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["preset"], "fast", "the demo trains the fast preset");
    // 20 steps leave no surface at the default threshold: a note, not a failure.
    assert!(
        out.join("mesh.ply").is_file() || stdout(&o).contains("note: no mesh.ply: no surface"),
        "{}",
        stdout(&o)
    );
    assert_eq!(summary["val_views"], 10);
    assert!(summary["val_psnr"].as_f64().unwrap().is_finite());
    assert!(stdout(&o).contains("validation PSNR"), "{}", stdout(&o));
    // The run names its data `builtin:procedural:16`, so render and eval find it again.
    ok(nerf(root.path(), &["render", "d", "--depth"]));
    assert_eq!(gif_frames(&out.join("render/depth.gif")), 40);
    ok(nerf(root.path(), &["eval", "d", "builtin:procedural:16"]));
    assert!(out.join("eval_val.json").is_file());
    let bad = nerf(root.path(), &["eval", "d", "builtin:procedural:7"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        stderr(&bad).contains("builtin:procedural:7"),
        "{}",
        stderr(&bad)
    );
    // Bad flags are refused before anything is written.
    let bad = nerf(root.path(), &["demo", "--out", "e", "--size", "3"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        stderr(&bad).starts_with("error: --size"),
        "{}",
        stderr(&bad)
    );
    assert!(!root.path().join("e").exists());
}

#[test]
fn train_refuses_a_broken_course_npz_naming_it_and_writes_nothing() {
    let root = tempfile::tempdir().unwrap();
    let pose = |nan: bool| -> Vec<f64> {
        let mut m = vec![
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -4.0, 0.0, 0.0, 0.0, 1.0,
        ];
        if nan {
            m[3] = f64::NAN;
        }
        m
    };
    let images = npy("|u1", &[2, 4, 4, 3], &[128; 2 * 4 * 4 * 3]);
    let focal = npy_f64(&[], &[4.0]);
    let cases: [(&str, Vec<f64>, usize, &str); 2] = [
        ("nan.npz", [pose(false), pose(true)].concat(), 2, "pose 1"),
        (
            "count.npz",
            [pose(false), pose(false), pose(false)].concat(),
            3,
            "2 images but 3 poses",
        ),
    ];
    for (name, poses, n, expect) in cases {
        let npz = zip_stored(&[
            ("images_train.npy".into(), images.clone()),
            ("c2ws_train.npy".into(), npy_f64(&[n, 4, 4], &poses)),
            ("focal.npy".into(), focal.clone()),
        ]);
        std::fs::write(root.path().join(name), npz).unwrap();
        let o = nerf(
            root.path(),
            &["train", name, "--out", "run", "--iters", "1"],
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(
            e.starts_with("error: ") && e.trim_end().lines().count() == 1,
            "{e}"
        );
        assert!(e.contains(name) && e.contains(expect), "{name}: {e}");
        assert!(
            !root.path().join("run").exists(),
            "{name}: a run directory was created"
        );
    }
}
