//! End-to-end tests of `nerf fit-image`: the binary run in temporary directories on small
//! images made here (the run directory's files, the sweep, conversions, bad input).

use std::collections::BTreeSet;
use std::path::Path;

use field2d::FieldConfig;
use image::{ImageBuffer, Luma, Rgb, RgbImage, Rgba};

mod common;
use common::{argv, assert_files, assert_non_empty, nerf, stderr, stdout};
use test_support::flags::SMALL_FIT;

/// A smooth test picture with some structure: gradients and a bright disc.
fn picture(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |u, v| {
        let (x, y) = (u as f32 / w as f32, v as f32 / h as f32);
        let disc = ((x - 0.6).powi(2) + (y - 0.4).powi(2)) < 0.05;
        let b = if disc { 230 } else { 40 };
        Rgb([(255.0 * x) as u8, (255.0 * y) as u8, b])
    })
}

/// Names of the entries of `dir`, recursively, relative to it.
fn listing(dir: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeSet<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            out.insert(p.strip_prefix(root).unwrap().display().to_string());
            if p.is_dir() {
                walk(root, &p, out);
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out);
    out
}

/// Parses `metrics.csv`-like text: header, then rows of optional numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<Option<f64>>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| (!c.is_empty()).then(|| c.parse::<f64>().unwrap()))
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn fit_writes_every_file_of_the_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    picture(48, 32).save(dir.path().join("pic.png")).unwrap();
    let mut args = vec!["fit-image", "pic.png", "--out", "run"];
    args.extend_from_slice(SMALL_FIT);
    let o = nerf(dir.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let run = dir.path().join("run");
    assert_non_empty(
        &run,
        &[
            "config.json",
            "metrics.csv",
            "final.png",
            "progress.png",
            "progress.gif",
            "psnr.svg",
            "psnr.png",
            "checkpoint.safetensors",
        ],
    );

    // metrics: a row every 10 steps and at the snapshots 1, 2, 5, 10, 20, 50; full PSNR only
    // at the snapshots; training seconds never decrease.
    let (header, rows) = read_csv(&run.join("metrics.csv"));
    assert_eq!(header, ["step", "seconds", "batch_psnr", "full_psnr"]);
    let steps: Vec<f64> = rows.iter().map(|r| r[0].unwrap()).collect();
    assert_eq!(steps, [1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0]);
    let snapshots = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0];
    let mut last_seconds = 0.0;
    for r in &rows {
        let (step, secs, batch) = (r[0].unwrap(), r[1].unwrap(), r[2].unwrap());
        assert!(secs.is_finite() && secs >= last_seconds, "{r:?}");
        assert!(batch.is_finite() && batch > 0.0, "{r:?}");
        last_seconds = secs;
        assert_eq!(r[3].is_some(), snapshots.contains(&step), "{r:?}");
        assert!(r[3].is_none_or(f64::is_finite), "{r:?}");
    }
    let full: Vec<f64> = rows.iter().filter_map(|r| r[3]).collect();
    // Only learning gets there: the first step's image is close to flat grey.
    assert!(full[5] > full[0] + 5.0, "full-image PSNR {full:?}");

    let fin = image::open(run.join("final.png")).unwrap();
    assert_eq!((fin.width(), fin.height()), (48, 32));
    // Six 48-px frames side by side, with gaps: wider than five frames.
    let strip = image::open(run.join("progress.png")).unwrap();
    assert!(
        strip.width() > 6 * 48 && strip.height() > 32,
        "{:?}",
        (strip.width(), strip.height())
    );

    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["iters"], 50);
    assert_eq!(config["width"], 32);
    assert_eq!(config["freqs"], 4);
    assert_eq!(config["image"]["width"], 48);
    assert_eq!(config["image"]["height"], 32);
    assert!(config["image"]["conversion"].is_null());

    let expected = FieldConfig::spec()
        .with_width(32)
        .with_freqs(4)
        .with_batch(512);
    let ck = formats::load_checkpoint_any(run.join("checkpoint.safetensors")).unwrap();
    let stored: FieldConfig = serde_json::from_str(ck.config().unwrap()).unwrap();
    assert_eq!(stored, expected);
    let w0 = ck.tensor("layers.0.weight").unwrap();
    assert_eq!(w0.shape, [expected.encoded_dims(), 32]);
    let n: usize = ck.tensors.iter().map(|t| t.data.len()).sum();
    assert_eq!(n, expected.num_params());

    let out = stdout(&o);
    assert!(out.contains("final full-image PSNR"), "{out}");
    assert!(out.contains(&format!("{:.2} dB", full[5])), "{out}");
}

#[test]
fn same_seed_gives_the_same_fit_and_another_seed_does_not() {
    let dir = tempfile::tempdir().unwrap();
    picture(24, 16).save(dir.path().join("pic.png")).unwrap();
    let fit = |out: &str, seed: &str| {
        let mut args = vec!["fit-image", "pic.png", "--out", out, "--seed", seed];
        args.extend_from_slice(SMALL_FIT);
        let o = nerf(dir.path(), &args);
        assert!(o.status.success(), "{}", stderr(&o));
        let ck = dir.path().join(out).join("checkpoint.safetensors");
        let params = formats::load_checkpoint_any(ck).unwrap().tensors;
        let (_, rows) = read_csv(&dir.path().join(out).join("metrics.csv"));
        let psnrs: Vec<_> = rows.iter().map(|r| (r[2], r[3])).collect();
        (params, psnrs)
    };
    let a = fit("a", "7");
    let b = fit("b", "7");
    let c = fit("c", "8");
    assert_eq!(a, b);
    assert_ne!(a.0, c.0);
}

#[test]
fn sweep_writes_one_row_per_config_and_both_charts() {
    let dir = tempfile::tempdir().unwrap();
    picture(16, 12).save(dir.path().join("tiny.png")).unwrap();
    let args = argv("fit-image tiny.png --sweep --iters 2 --batch 64 --out sw");
    let o = nerf(dir.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let sw = dir.path().join("sw");
    assert_files(
        &sw,
        &[
            "config.json",
            "sweep.csv",
            "sweep_seconds.svg",
            "sweep_seconds.png",
            "sweep_params.svg",
            "sweep_params.png",
        ],
    );
    let (header, rows) = read_csv(&sw.join("sweep.csv"));
    assert_eq!(
        header,
        ["freqs", "width", "depth", "params", "seconds", "psnr"]
    );
    let grid = field2d::SweepGrid::standard();
    assert_eq!(rows.len(), grid.len());
    let mut seen = BTreeSet::new();
    for r in &rows {
        let v: Vec<f64> = r.iter().map(|c| c.unwrap()).collect();
        let (freqs, width, depth) = (v[0] as usize, v[1] as usize, v[2] as usize);
        let c = FieldConfig::spec()
            .with_freqs(freqs)
            .with_width(width)
            .with_depth(depth);
        assert_eq!(v[3] as usize, c.num_params(), "{v:?}");
        assert!(v[4] > 0.0 && v[4].is_finite() && v[5].is_finite(), "{v:?}");
        seen.insert((freqs, width, depth));
    }
    assert_eq!(seen.len(), grid.len());
    assert!(seen.contains(&(0, 32, 2)) && seen.contains(&(10, 64, 4)));
    let svg = std::fs::read_to_string(sw.join("sweep_params.svg")).unwrap();
    assert!(
        svg.contains("smallest within 0.5 dB"),
        "the chart names the smallest model"
    );
    let out = stdout(&o);
    assert!(
        out.contains("smallest model within 0.5 dB of the best: L="),
        "{out}"
    );
}

#[test]
fn grayscale_rgba_and_16_bit_images_are_converted_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    ImageBuffer::from_fn(12, 8, |u, v| Luma([(20 * u + v) as u8]))
        .save(p.join("gray.png"))
        .unwrap();
    ImageBuffer::from_fn(12, 8, |u, v| Rgba([(20 * u) as u8, (30 * v) as u8, 9, 128]))
        .save(p.join("rgba.png"))
        .unwrap();
    ImageBuffer::from_fn(12, 8, |u, v| {
        Rgb([(5000 * u) as u16, (8000 * v) as u16, 300])
    })
    .save(p.join("deep.png"))
    .unwrap();
    for (file, note) in [
        (
            "gray.png",
            "note: gray.png: converted 8-bit grayscale to 8-bit RGB (gray copied to R, G and B)",
        ),
        (
            "rgba.png",
            "note: rgba.png: converted 8-bit RGBA to 8-bit RGB (alpha dropped)",
        ),
        (
            "deep.png",
            "note: deep.png: converted 16-bit RGB to 8-bit RGB",
        ),
    ] {
        // No --out: the default run directory runs/fit-image-<stem>.
        let args = argv(&format!("fit-image {file} --iters 3 --batch 32 --width 8"));
        let o = nerf(p, &args);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        assert!(stderr(&o).contains(note), "{file}: {}", stderr(&o));
        let stem = file.trim_end_matches(".png");
        let run = p.join("runs").join(format!("fit-image-{stem}"));
        let fin = image::open(run.join("final.png")).unwrap();
        assert_eq!((fin.width(), fin.height()), (12, 8));
        let config = std::fs::read_to_string(run.join("config.json")).unwrap();
        assert!(config.contains("converted"), "{config}");
    }
}

#[test]
fn bad_input_is_one_line_exit_2_and_leaves_nothing_behind() {
    let mut png = Vec::new();
    picture(8, 8)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["fit-image", "missing.png"], "missing.png"),
        (&["fit-image", "empty.png"], "empty.png"),
        (&["fit-image", "text.png"], "text.png"),
        (&["fit-image", "cut.png"], "cut.png"),
        (&["fit-image", "good.png", "--iters", "0"], "--iters"),
        (&["fit-image", "good.png", "--batch", "0"], "--batch"),
        (&["fit-image", "good.png", "--lr", "-1"], "--lr"),
        (&["fit-image", "good.png", "--lr", "nan"], "--lr"),
        (&["fit-image", "good.png", "--width", "0"], "--width"),
        (&["fit-image", "good.png", "--depth", "0"], "--depth"),
        (&["fit-image", "good.png", "--freqs", "31"], "--freqs"),
        (&["fit-image", "good.png", "--batch", "100000000000"], "GiB"),
        (&["fit-image", "good.png", "--iters", "ten"], "--iters"),
        (
            &["fit-image", "good.png", "--sweep", "--iters", "0"],
            "--iters",
        ),
        (
            &["fit-image", "good.png", "--sweep", "--width", "32"],
            "--width",
        ),
        (
            &["fit-image", "good.png", "--out", "blocker/run"],
            "blocker",
        ),
        (&["fit-image", "good.png", "--out", "blocker"], "blocker"),
        (&["fit-image"], "IMAGE"),
    ];
    for (args, needle) in cases {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path();
        std::fs::write(p.join("empty.png"), b"").unwrap();
        std::fs::write(p.join("text.png"), b"this is not a picture\n").unwrap();
        std::fs::write(p.join("cut.png"), &png[..png.len() / 2]).unwrap();
        std::fs::write(p.join("good.png"), &png).unwrap();
        std::fs::write(p.join("blocker"), b"a regular file").unwrap();
        let before = listing(p);
        let o = nerf(p, args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(listing(p), before, "{args:?} left files behind");
    }
}

/// `NERF_SIMD` naming no path, or a path this CPU cannot run, is one line and exit 2 before
/// any work (no run directory); a supported path runs.
#[test]
fn forced_kernel_path_is_checked_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    picture(16, 12).save(dir.path().join("p.png")).unwrap();
    let run = |simd: &str, out: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_nerf"))
            .current_dir(dir.path())
            .env("NERF_SIMD", simd)
            .args(["fit-image", "p.png", "--out", out])
            .args([
                "--iters", "3", "--batch", "64", "--width", "16", "--freqs", "2",
            ])
            .output()
            .unwrap()
    };
    let mut bad = vec!["sse9".to_string()];
    bad.extend(simd::unsupported().iter().map(|p| p.to_string()));
    for name in &bad {
        let o = run(name, "bad");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "NERF_SIMD={name}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.starts_with(&format!("error: NERF_SIMD={name}")),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            !dir.path().join("bad").exists(),
            "NERF_SIMD={name} wrote a run"
        );
    }
    for p in simd::supported() {
        let out = format!("ok-{p}");
        let o = run(p.name(), &out);
        assert!(o.status.success(), "NERF_SIMD={p}: {}", stderr(&o));
        assert!(dir.path().join(&out).join("metrics.csv").is_file());
    }
    println!(
        "kernel paths run: {:?}; not testable on this CPU: {:?}",
        simd::supported(),
        simd::unsupported()
    );
}
