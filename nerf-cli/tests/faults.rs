//! Training faults through the real `nerf` binary: non-finite steps (skipped, the learning rate
//! backed off, the last good state restored), Ctrl-C and SIGTERM (checkpoint, exit 130,
//! `--resume`), `kill -9` in the middle of checkpoint writes (the previous checkpoint stays
//! intact), and the collapse warnings.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{argv, assert_files, builtin_train, nerf, stderr, stdout};

/// `nerf train` on the built-in scene with the fast preset, no evaluation during training.
fn fast_train(out: &str, iters: &str) -> Vec<String> {
    builtin_train("--preset fast", iters, 1, out)
}

/// A small spec model on the built-in scene (about 0.03 s a step).
fn small_spec(out: &str, iters: &str, extra: &[&str]) -> Vec<String> {
    let model = "--width 64 --depth 4 --skip none --feature 32 --colour-width 32 \
        --batch-rays 512 --samples 32";
    let mut a = builtin_train(model, iters, 1, out);
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// Writes the 32x24 picture `dir/g.png` that the `fit-image` tests fit.
fn gradient_png(dir: &Path) {
    let img = image::RgbImage::from_fn(32, 24, |x, y| {
        image::Rgb([(x * 8) as u8, (y * 10) as u8, ((x + y) * 4) as u8])
    });
    img.save(dir.join("g.png")).unwrap();
}

/// `nerf fit-image g.png` for `iters` steps of 256 pixels, width 32, into `out`.
fn fit_g(iters: &str, out: &str) -> Vec<String> {
    argv(&format!(
        "fit-image g.png --iters {iters} --batch 256 --width 32 --out {out}"
    ))
}

fn json(path: PathBuf) -> serde_json::Value {
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    serde_json::from_str(&text).unwrap()
}

/// Loads the run's checkpoint as `nerf render` would and checks that every parameter is
/// finite; returns its step.
fn checkpoint_step(run: &Path) -> u64 {
    let loaded = nerf::load_model(run).unwrap_or_else(|e| panic!("{run:?}: {e}"));
    let finite = match &loaded.model {
        nerf::Model::Spec { field, .. } => field
            .networks()
            .iter()
            .all(|(_, n)| n.params().iter().all(|v| v.is_finite())),
        nerf::Model::Fast { field, .. } => field
            .params()
            .iter()
            .all(|p| p.iter().all(|v| v.is_finite())),
    };
    assert!(finite, "{run:?}: a checkpointed parameter is not finite");
    loaded.step
}

#[test]
fn non_finite_steps_are_skipped_backed_off_restored_and_never_saved() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Step 5 fails alone; 12, 13, 14 fail in a row: the third restores the state of the
    // checkpoint of step 10.
    let mut args = fast_train("a", "30");
    args.extend(argv("--checkpoint-every 10 --inject-nan-steps 5,12,13,14"));
    let o = nerf(d, &args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("step 5: the loss is not finite: step skipped, learning rate now x0.5"),
        "{err}"
    );
    assert!(
        err.contains("step 13: the loss is not finite: step skipped"),
        "{err}"
    );
    assert!(
        err.contains(
            "step 14: the loss is not finite, 3 steps in a row: restored the parameters of step 10"
        ),
        "{err}"
    );
    let summary = json(d.join("a/summary.json"));
    assert_eq!(summary["steps"], 30);
    assert_eq!(summary["skipped_steps"], 4);
    assert_eq!(summary["restores"], 1);
    let guard = json(d.join("a/guard.json"));
    assert_eq!(guard["lr_scale"], 0.5f64.powi(4));
    assert_eq!(checkpoint_step(&d.join("a")), 30);

    // Failing on and on: five restores, then a clear stop with exit 2; the checkpoint on disk
    // is the last good one (step 6) and holds no NaN.
    let mut args = small_spec("b", "200", &["--checkpoint-every", "3"]);
    let failing: Vec<String> = (7..=40).map(|s| s.to_string()).collect();
    args.extend(["--inject-nan-steps".to_string(), failing.join(",")]);
    let o = nerf(d, &args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let last = err.trim_end().lines().last().unwrap();
    assert!(
        last.starts_with("error: step 24: the loss is still not finite after 5 restores"),
        "{err}"
    );
    assert!(last.contains("checkpoint of step 6"), "{last}");
    assert_eq!(checkpoint_step(&d.join("b")), 6);
}

#[test]
fn fit_image_skips_non_finite_steps_and_names_a_saturated_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    gradient_png(d);
    let fit = |out: &str, extra: &[&str]| {
        let mut a = fit_g("40", out);
        a.extend(extra.iter().map(|s| s.to_string()));
        nerf(d, &a)
    };
    let o = fit("a", &["--inject-nan-steps", "3,10,11,12"]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("training diverged at step 3: the batch loss is NaN: step skipped"),
        "{err}"
    );
    assert!(
        err.contains("3 steps in a row: restored the parameters"),
        "{err}"
    );
    assert!(
        stdout(&o).contains("skipped 4 steps whose loss or gradients were not finite (1 restores)"),
        "{}",
        stdout(&o)
    );
    assert!(!err.contains("saturated"), "{err}");

    // A learning rate of 1 pins the sigmoid output at 0 or 1 after the first step.
    let o = fit("b", &["--lr", "1"]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: the output has saturated at step 1"),
        "{err}"
    );
    assert!(err.contains("a smaller --lr"), "{err}");
}

#[test]
fn dead_starts_move_on_to_a_live_seed_and_collapses_are_named_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Seed 1 of this small ReLU model starts with every probe density 0: nothing could ever
    // change (the gradient is exactly 0). With --course-exact the seed is kept, so the run is
    // refused before it writes anything.
    let o = nerf(
        d,
        &small_spec("dead", "100", &["--seed", "1", "--course-exact"]),
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.starts_with(
            "error: the initial density of seed 1 is 0 at every one of 8192 probe samples"
        ),
        "{err}"
    );
    assert!(err.contains("--density softplus"), "{err}");
    assert!(err.contains("leave out --course-exact"), "{err}");
    assert!(!d.join("dead").exists());
    // It is a spec flag: the fast preset refuses it.
    let mut args = fast_train("fast-exact", "1");
    args.push("--course-exact".into());
    let o = nerf(d, &args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--course-exact applies to --preset spec only"),
        "{err}"
    );
    assert!(!d.join("fast-exact").exists());
    // By default the run moves on to the next live seed, with a note, and config.json records
    // the seed that trained: with --seed 1 as given, and without --seed from a dead seed 0
    // (as with 128-wide layers here).
    let cases: [(&str, &[&str], &str, u64); 2] = [
        ("given", &["--seed", "1"], "64", 1),
        ("reseed", &[], "128", 0),
    ];
    for (name, extra, width, seed) in cases {
        let mut args = small_spec(name, "1", extra);
        let w = args.iter().position(|a| a == "--width").unwrap();
        args[w + 1] = width.into();
        let o = nerf(d, &args);
        let err = stderr(&o);
        assert!(o.status.success(), "{err}");
        let note = format!("note: the initial density of seed {seed} is 0 at every one of 8192");
        assert!(err.starts_with(&note), "{err}");
        let next = seed + 1;
        let tried = format!("trying seed {next} (--course-exact keeps the seed and refuses)");
        assert!(err.contains(&tried), "{err}");
        let config = json(d.join(name).join("config.json"));
        let trained = config["model"]["seed"].as_u64().unwrap();
        assert!(trained >= next, "{config}");
        assert_eq!(config["train"]["seed"], trained);
    }
    // The same seed with softplus trains.
    let o = nerf(
        d,
        &small_spec("soft", "20", &["--seed", "1", "--density", "softplus"]),
    );
    assert!(o.status.success(), "{}", stderr(&o));

    // The fast preset at lr 0.5 kills every density during training: the all-black NeRF.
    let mut args = fast_train("black", "100");
    args.extend(argv("--lr 0.5 --checkpoint-every 100"));
    let o = nerf(d, &args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: the densities have collapsed at step 100: every probe ray renders only the background"),
        "{err}"
    );
    assert!(err.contains("likely fix: a smaller --lr"), "{err}");
    let summary = json(d.join("black/summary.json"));
    assert!(summary["collapse"].as_str().unwrap().contains("collapsed"));

    // A learning rate of 0.5 fills the spec model's volume with fog: every ray opaque.
    let o = nerf(
        d,
        &small_spec("fog", "100", &["--lr", "0.5", "--checkpoint-every", "100"]),
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: the densities have saturated at step 100"),
        "{err}"
    );

    // The same model with seed 0 and the default rate trains: no warning.
    let o = nerf(d, &small_spec("ok", "100", &["--checkpoint-every", "100"]));
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        !err.contains("collapsed") && !err.contains("saturated"),
        "{err}"
    );
    assert!(json(d.join("ok/summary.json")).get("collapse").is_none());
}

/// Spawns `nerf` with piped output.
fn spawn(dir: &Path, args: &[String]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_nerf"))
        .current_dir(dir)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the nerf binary starts")
}

/// Waits (at most a minute) until `ready()` holds.
fn wait_for(what: &str, ready: impl Fn() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "timed out: {what}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Data rows of a metrics.csv (0 if it is not there yet).
fn metric_rows(run: &Path) -> usize {
    std::fs::read_to_string(run.join("metrics.csv"))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) on the pid of a child we spawned and have not waited for.
    let rc = unsafe { libc::kill(child.id() as libc::pid_t, sig) };
    assert_eq!(rc, 0, "kill failed");
}

#[test]
fn sigint_and_sigterm_write_a_checkpoint_exit_130_and_resume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (name, sig) in [("int", libc::SIGINT), ("term", libc::SIGTERM)] {
        let run_dir = d.join(name);
        let child = spawn(d, &small_spec(name, "1000000", &[]));
        // Wait for a few logged steps (a row every 10 steps), then stop it.
        wait_for("training rows", || metric_rows(&run_dir) >= 2);
        signal(&child, sig);
        let o = child.wait_with_output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(130), "{name}: {err}");
        let last = err.trim_end().lines().last().unwrap();
        assert!(last.starts_with("interrupted at step "), "{last}");
        assert!(last.contains("--resume"), "{last}");
        let step = checkpoint_step(&run_dir);
        assert!(step >= 20, "{name}: checkpoint of step {step}");
        assert!(last.contains(&format!("at step {step}:")), "{last}");
        assert_eq!(json(run_dir.join("guard.json"))["step"], step);
        assert!(!run_dir.join("summary.json").exists());

        // --resume continues from that step, to 10 more.
        let target = (step + 10).to_string();
        let o = nerf(d, &small_spec(name, &target, &["--resume"]));
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(
            stdout(&o).contains(&format!("trained 10 steps ({step} to {target})")),
            "{}",
            stdout(&o)
        );
        assert_eq!(checkpoint_step(&run_dir), step + 10);
    }
}

/// The temporary files of atomic writes in `run`.
fn temp_files(run: &Path) -> Vec<String> {
    std::fs::read_dir(run)
        .map(|it| {
            it.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn kill_9_in_the_middle_of_a_checkpoint_write_leaves_the_previous_one_intact() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run_dir = d.join("k");
    // A checkpoint (37 MB with the fast preset's tables) after every step.
    let mut args = fast_train("k", "1000000");
    args.extend(argv("--checkpoint-every 1"));
    let mut resume = args.clone();
    resume.push("--resume".into());
    let mut last_step = 0;
    let mut mid_write = 0;
    for round in 0..6 {
        let child = spawn(d, if round == 0 { &args } else { &resume });
        if round == 0 {
            wait_for("the first checkpoint", || {
                run_dir.join("checkpoint.safetensors").is_file()
            });
        }
        // Kill -9 while a checkpoint is being written: its temporary file exists from the
        // first byte until the rename. (The last rounds kill between writes too.)
        let before = checkpoint_step(&run_dir);
        wait_for("a checkpoint write", || {
            !temp_files(&run_dir).is_empty()
                || (round >= 4
                    && metric_rows(&run_dir) > 0
                    && checkpoint_step_quiet(&run_dir) > before)
        });
        let caught = !temp_files(&run_dir).is_empty();
        signal(&child, libc::SIGKILL);
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), None, "killed by a signal");
        mid_write += usize::from(caught && !temp_files(&run_dir).is_empty());
        // Whatever the moment, the checkpoint loads, is finite and is not older than before.
        let step = checkpoint_step(&run_dir);
        assert!(
            step >= last_step,
            "round {round}: step {step} < {last_step}"
        );
        last_step = step;
    }
    assert!(
        mid_write >= 3,
        "only {mid_write} kills hit a write in progress"
    );
    // The run resumes from the intact checkpoint, cleans the temporary files up and finishes.
    let left = temp_files(&run_dir).len();
    let target = (last_step + 3).to_string();
    let mut fin = fast_train("k", &target);
    fin.push("--resume".into());
    let o = nerf(d, &fin);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    if left > 0 {
        assert!(
            err.contains(&format!("removed {left} temporary file(s)")),
            "{err}"
        );
    }
    assert!(temp_files(&run_dir).is_empty());
    assert_eq!(checkpoint_step(&run_dir), last_step + 3);
}

/// The checkpoint's step, or 0 while it cannot be read.
fn checkpoint_step_quiet(run: &Path) -> u64 {
    nerf::load_model(run).map(|l| l.step).unwrap_or(0)
}

#[test]
fn sigint_stops_fit_image_with_the_files_of_that_step() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    gradient_png(d);
    let child = spawn(d, &fit_g("10000000", "fit"));
    // Rows at steps 1, 2, 5, 10, 20, ...
    wait_for("fit rows", || metric_rows(&d.join("fit")) >= 5);
    signal(&child, libc::SIGINT);
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let last = err.trim_end().lines().last().unwrap();
    let step: u64 = last
        .strip_prefix("interrupted at step ")
        .and_then(|r| r.split(':').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{last}"));
    assert!(step >= 20, "{last}");
    assert!(
        stdout(&o).contains(&format!("{step} steps in")),
        "{}",
        stdout(&o)
    );
    assert_files(
        &d.join("fit"),
        &[
            "final.png",
            "checkpoint.safetensors",
            "progress.gif",
            "psnr.svg",
        ],
    );
}
