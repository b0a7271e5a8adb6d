//! End-to-end tests of `nerf train --preset fast` and of `render` / `eval` on its checkpoint:
//! the binary on the built-in scene (64x64) with a small budget, its files, its exact resume,
//! and the flags that belong to the other preset refused in one line.

use std::process::Output;

mod common;
use common::{argv, assert_files, builtin_train, nerf, stderr, stdout};

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "failed: {}", stderr(&o));
    o
}

#[test]
fn fast_train_render_eval_and_resume_on_the_builtin_scene() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let train = |out: &str, iters: &str, resume: bool| {
        let mut args = builtin_train("--preset fast", iters, 2, out);
        if resume {
            args.push("--resume".into());
        }
        ok(nerf(d, &args))
    };
    train("a", "60", false);
    assert_files(
        &d.join("a"),
        &[
            "config.json",
            "metrics.csv",
            "checkpoint.safetensors",
            "summary.json",
            "psnr_steps.png",
        ],
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("a/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["preset"], "fast");
    assert_eq!(summary["steps"], 60);
    let psnr = summary["val_psnr"].as_f64().unwrap();
    // 60 steps of the fast preset: well above the ~14.5 dB of the best constant colour (40
    // steps: 16.1 dB; 100 steps: 22 dB).
    assert!(psnr > 17.0, "validation PSNR {psnr}");
    assert!(summary["peak_rss_bytes"].as_u64().unwrap() > 0);

    // 30 steps, then resumed to 60: the same parameters, the same training PSNR per step.
    train("b", "30", false);
    train("b", "60", true);
    let rows = |run: &str| -> Vec<String> {
        std::fs::read_to_string(d.join(run).join("metrics.csv"))
            .unwrap()
            .lines()
            .map(|l| l.split(',').nth(2).unwrap_or("").to_string())
            .collect()
    };
    assert_eq!(rows("a"), rows("b"));
    let ck = |run: &str| {
        formats::load_checkpoint_any(d.join(run).join("checkpoint.safetensors")).unwrap()
    };
    let (ca, cb) = (ck("a"), ck("b"));
    for t in &ca.tensors {
        let u = cb.tensor(&t.name).unwrap();
        assert_eq!(t.data, u.data, "tensor {} differs after resume", t.name);
    }

    let o = ok(nerf(d, &["render", "a", "--depth"]));
    assert!(stderr(&o).contains("occupancy grid"), "{}", stderr(&o));
    assert_files(
        &d.join("a/render"),
        &[
            "rgb.gif",
            "depth.gif",
            "frames/rgb_000.png",
            "frames/depth_002.png",
        ],
    );
    let o = ok(nerf(
        d,
        &["eval", "a", "builtin:procedural", "--views", "2"],
    ));
    assert!(stdout(&o).contains("mean"), "{}", stdout(&o));
}

#[test]
fn flags_of_the_other_preset_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    for (flags, want) in [
        (
            "--preset fast --samples 32",
            "error: --samples applies to --preset spec only",
        ),
        (
            "--preset fast --batch-rays 512",
            "error: --batch-rays applies to --preset spec only",
        ),
        (
            "--log2-table-size 15",
            "error: --log2-table-size applies to --preset fast only",
        ),
        (
            "--preset fast --eval-seconds 3,2",
            "error: --eval-seconds must be finite, > 0 and increasing, got 3,2",
        ),
        ("--preset fast --log2-table-size 40", "error: "),
        (
            "--background random",
            "error: --background random trains with --preset fast only",
        ),
    ] {
        let all = argv(&format!(
            "train builtin:procedural --iters 1 --out x {flags}"
        ));
        let o = nerf(dir.path(), &all);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{all:?}: {err}");
        assert!(err.starts_with(want), "{all:?}: {err}");
        assert!(
            !dir.path().join("x").exists(),
            "{all:?} left a run directory"
        );
    }
}

#[test]
fn random_background_trains_records_itself_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let train = |iters: &str, resume: bool| {
        let mut args = builtin_train("--preset fast --background random", iters, 1, "r");
        if resume {
            args.push("--resume".into());
        }
        ok(nerf(d, &args))
    };
    train("20", false);
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r/config.json")).unwrap()).unwrap();
    assert_eq!(config["fast"]["random_background"], true);
    assert_eq!(config["data"]["options"]["background"], "random");
    let o = train("25", true);
    assert!(
        stdout(&o).contains("trained 5 steps (20 to 25)"),
        "{}",
        stdout(&o)
    );
}
