//! Tests of `nerf sweep DATA`: its argument errors, the files it writes from finished run
//! directories (hand-made ones, kept with `--reuse-runs`), a failing configuration, and an
//! end-to-end sweep on the built-in scene.

use std::path::Path;
use std::process::Output;

use formats::MetricsWriter;

mod common;
use common::{argv, nerf, stderr, stdout, write_blender_split};

/// The built-in scene at 32x32 (quick to build; it has validation views).
const DATA: &str = "builtin:procedural:32";

/// Asserts a user error: exit code 2 and one line on stderr starting with `error: ` that
/// contains `says`.
fn refused(o: &Output, says: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: ") && err.contains(says), "{err}");
}

#[test]
fn bad_budgets_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for (budgets, says) in [
        ("60,30", "--budgets must be increasing, got 30 after 60"),
        ("30,30", "increasing"),
        (
            "0,30",
            "--budgets must be finite and > 0 seconds each, got 0",
        ),
        ("-5", "got -5"),
        ("10,inf", "got inf"),
        ("", "--budgets"),
        ("10,x", "--budgets"),
    ] {
        let o = nerf(dir.path(), &["sweep", DATA, "--budgets", budgets]);
        refused(&o, says);
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn unknown_and_repeated_configs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = nerf(dir.path(), &["sweep", DATA, "--configs", "fast,huge"]);
    refused(
        &o,
        "unknown configuration \"huge\"; known: spec, default, fast, fast-small, fast-large",
    );
    let o = nerf(dir.path(), &["sweep", DATA, "--configs", "fast,fast"]);
    refused(&o, "names \"fast\" twice");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn data_without_validation_views_is_refused() {
    // A Blender folder with a train split only, read without holding frames out.
    let dir = tempfile::tempdir().unwrap();
    let opts = scene::ProceduralOptions {
        width: 16,
        height: 16,
        train_views: 3,
        val_views: 1,
        test_views: 1,
        supersample: 1,
        ..Default::default()
    };
    let s = scene::procedural_scene(&opts).unwrap();
    let train = &s.dataset.train;
    write_blender_split(
        &dir.path().join("data"),
        "train",
        opts.fov_x,
        16,
        train.poses(),
        |i| train.image(i).to_vec(),
    );

    let o = nerf(dir.path(), &["sweep", "data", "--holdout-every", "0"]);
    refused(&o, "data has no validation views");
    assert!(!dir.path().join("runs").exists());
}

/// Writes `root/name` as a finished `nerf train` run: `metrics.csv` with a logged row before
/// each evaluation `(step, seconds, val_psnr)`, and `summary.json`.
fn fake_run(root: &Path, name: &str, preset: &str, params: u64, evals: &[(u64, f64, f64)]) {
    let dir = root.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let columns = ["step", "seconds", "train_psnr", "val_psnr"];
    let mut m = MetricsWriter::create(dir.join("metrics.csv"), &columns).unwrap();
    for &(step, seconds, psnr) in evals {
        let before = [
            Some(step as f64 - 1.0),
            Some(seconds - 0.1),
            Some(9.0),
            None,
        ];
        m.write_row_opt(&before).unwrap();
        m.write_row_opt(&[Some(step as f64), Some(seconds), Some(10.0), Some(psnr)])
            .unwrap();
    }
    let &(steps, seconds, psnr) = evals.last().unwrap();
    let summary = serde_json::json!({
        "preset": preset, "params": params, "steps": steps, "seconds": seconds,
        "seconds_per_step": seconds / steps as f64, "peak_rss_bytes": 100u64 << 20,
        "val_psnr": psnr, "render_seconds_per_frame": 0.25, "label": name,
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
}

/// `nerf sweep` of the configurations fast-small and fast for budgets 2 and 4 s into `sw`,
/// reusing its finished runs.
fn reused_sweep() -> Vec<String> {
    argv(&format!(
        "sweep {DATA} --out sw --budgets 2,4 --configs fast-small,fast --reuse-runs"
    ))
}

/// Two finished runs for budgets 2 and 4 s (seconds, PSNR at each evaluation):
/// fast-small (500 parameters): (2.5, 18.0) (5.0, 20.7)
/// fast (4,000 parameters):     (2.75, 17.0) (4.5, 21.0)
/// Pareto front over the four points: fast-small@2 (2.5 s, 18.0), fast@4 (4.5 s, 21.0);
/// fast@2 is dominated by fast-small@2, fast-small@4 (5.0 s, 20.7) by fast@4.
/// (Seconds per step come out exact in binary: 2.5 / 20 = 0.125, 2.75 / 11 = 0.25.)
/// At 4 s the best is 21.0 (fast); fast-small's 20.7 is within 0.5 dB, so it is the smallest.
fn two_runs(sweep: &Path) {
    let runs = sweep.join("runs");
    fake_run(
        &runs,
        "fast-small",
        "fast",
        500,
        &[(20, 2.5, 18.0), (40, 5.0, 20.7)],
    );
    fake_run(
        &runs,
        "fast",
        "fast",
        4000,
        &[(11, 2.75, 17.0), (18, 4.5, 21.0)],
    );
}

#[test]
fn finished_runs_give_the_table_the_csv_and_the_chart() {
    let dir = tempfile::tempdir().unwrap();
    two_runs(&dir.path().join("sw"));
    let o = nerf(dir.path(), &reused_sweep());
    assert!(o.status.success(), "{}", stderr(&o));
    let sw = dir.path().join("sw");

    let csv = std::fs::read_to_string(sw.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(
        rows,
        [
            "config,params,budget_seconds,seconds,steps,seconds_per_step,val_psnr,render_seconds_per_frame,peak_rss_bytes,pareto",
            "fast-small,500,2,2.5,20,0.125,18,0.25,104857600,true",
            "fast-small,500,4,5,40,0.125,20.7,0.25,104857600,false",
            "fast,4000,2,2.75,11,0.25,17,0.25,104857600,false",
            "fast,4000,4,4.5,18,0.25,21,0.25,104857600,true",
        ]
    );

    let md = std::fs::read_to_string(sw.join("sweep.md")).unwrap();
    assert!(
        md.contains("| fast-small | 500 | 0.125 | 0.250 | 100 | 20.70 dB |"),
        "{md}"
    );
    assert!(
        md.contains("| fast-small | 18.00 dB * | 20.70 dB |"),
        "{md}"
    );
    assert!(md.contains("| fast | 17.00 dB | 21.00 dB * |"), "{md}");
    assert!(
        md.contains("| 4 s | fast (21.00 dB) | fast-small (500 parameters, 20.70 dB) | fast |"),
        "{md}"
    );
    assert!(
        md.contains(
            "| 2 s | fast-small (18.00 dB) | fast-small (500 parameters, 18.00 dB) | fast-small |"
        ),
        "{md}"
    );

    let out = stdout(&o);
    assert!(out.contains("| config | parameters | s/step |"), "{out}");
    assert_eq!(
        out.lines().last().unwrap(),
        "smallest model within 0.5 dB of the best at 4 s: fast-small (500 parameters, 20.70 dB; best: fast 21.00 dB)"
    );
    let err = stderr(&o);
    assert!(
        err.contains("[1/2] fast-small") && err.contains("(reused)"),
        "{err}"
    );

    let svg = std::fs::read_to_string(sw.join("psnr_seconds.svg")).unwrap();
    assert!(
        svg.contains("Pareto front") && svg.contains("smallest within 0.5 dB at 4 s: fast-small")
    );
    assert!(image::open(sw.join("psnr_seconds.png")).is_ok());

    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sw.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["budgets_seconds"], serde_json::json!([2.0, 4.0]));
    let args = config["configs"][0]["train_args"].as_array().unwrap();
    let args: Vec<&str> = args.iter().map(|a| a.as_str().unwrap()).collect();
    assert_eq!(&args[..2], ["train", DATA]);
    assert!(
        args.windows(2).any(|w| w == ["--eval-seconds", "2,4"]),
        "{args:?}"
    );
    assert!(
        args.windows(2).any(|w| w == ["--log2-table-size", "15"]),
        "{args:?}"
    );
    // Nothing half-written: no temporary files left beside the results.
    for e in std::fs::read_dir(&sw).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.ends_with(".tmp"), "{name}");
    }
}

#[test]
fn a_failing_config_is_reported_and_the_others_written() {
    let dir = tempfile::tempdir().unwrap();
    let sw = dir.path().join("sw");
    two_runs(&sw);
    // fast's run directory cannot be made: a file is in its place.
    std::fs::remove_dir_all(sw.join("runs/fast")).unwrap();
    std::fs::write(sw.join("runs/fast"), b"in the way").unwrap();
    let o = nerf(dir.path(), &reused_sweep());
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.lines().any(|l| l.starts_with("error: fast failed: ")),
        "{err}"
    );
    assert_eq!(
        err.lines().last().unwrap(),
        "error: 1 of 2 configurations failed (fast); the files hold the others"
    );
    let csv = std::fs::read_to_string(sw.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(
        csv.lines().skip(1).all(|l| l.starts_with("fast-small,")),
        "{csv}"
    );
    assert!(sw.join("sweep.md").is_file() && sw.join("psnr_seconds.svg").is_file());
}

#[test]
fn a_small_sweep_on_the_builtin_scene_trains_and_charts_two_configs() {
    let dir = tempfile::tempdir().unwrap();
    let args = argv("sweep builtin:procedural --out sw --budgets 2,4 --configs fast,fast-small");
    let o = nerf(dir.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let sw = dir.path().join("sw");
    for name in ["fast", "fast-small"] {
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(sw.join("runs").join(name).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["preset"], "fast");
        assert!(summary["seconds"].as_f64().unwrap() >= 4.0 * (1.0 - 1e-6));
        assert!(summary["peak_rss_bytes"].as_u64().unwrap() > 0);
    }
    let csv = std::fs::read_to_string(sw.join("sweep.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 4, "{csv}");
    let params = |name: &str| {
        rows.iter().find(|r| r[0] == name).unwrap()[1]
            .parse::<u64>()
            .unwrap()
    };
    assert!(params("fast-small") < params("fast"));
    for r in &rows {
        let (budget, seconds, psnr): (f64, f64, f64) = (
            r[2].parse().unwrap(),
            r[3].parse().unwrap(),
            r[6].parse().unwrap(),
        );
        assert!(seconds >= budget * (1.0 - 1e-6), "{csv}");
        assert!(psnr.is_finite() && psnr > 5.0, "{csv}");
    }
    assert!(rows.iter().any(|r| r[9] == "true"));
    assert!(stdout(&o)
        .lines()
        .last()
        .unwrap()
        .starts_with("smallest model within 0.5 dB of the best at 4 s: "));
    assert!(sw.join("psnr_seconds.png").is_file() && sw.join("sweep.md").is_file());
}
