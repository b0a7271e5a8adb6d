//! A resumed run reads its data as it was trained: the run's data options hold, and a command
//! line that asks for others is refused, naming the run and the options it was trained with.

use std::path::Path;

use session::data::{DataInfo, DataOptions};
use session::nerf_run::{Preset, RunConfig};

fn run_config(options: DataOptions) -> RunConfig {
    RunConfig {
        command: "train".into(),
        version: "0".into(),
        data: DataInfo {
            path: "lego.json".into(),
            options,
        },
        preset: Preset::Fast,
        iters: Some(10),
        minutes: None,
        eval_every: None,
        eval_seconds: Vec::new(),
        eval_views: 1,
        params: 1,
        nerf: None,
        fast: None,
    }
}

fn white_half() -> DataOptions {
    DataOptions {
        background: scene::Background::White,
        downscale: 2,
        holdout_every: 8,
        learned_background: false,
    }
}

#[test]
fn a_resumed_run_keeps_its_data_options_when_none_are_given() {
    let rc = run_config(white_half());
    let out = Path::new("runs/white");
    let got = rc
        .resume_data_options(&DataOptions::default(), out)
        .unwrap();
    assert_eq!(got, white_half());
    // The same options given again are the run's too.
    assert_eq!(
        rc.resume_data_options(&white_half(), out).unwrap(),
        white_half()
    );
}

#[test]
fn a_resumed_run_refuses_other_data_options() {
    let rc = run_config(white_half());
    let random = DataOptions {
        background: scene::Background::Random,
        ..white_half()
    };
    let e = rc
        .resume_data_options(&random, Path::new("runs/white"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("--resume: runs/white was trained with"),
        "{e}"
    );
    assert!(
        e.contains("--background white --downscale 2 --holdout-every 8"),
        "{e}"
    );
    // A run trained on the defaults refuses a command line that changes them.
    let rc = run_config(DataOptions::default());
    let e = rc
        .resume_data_options(&white_half(), Path::new("runs/black"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("--background black --downscale 1"), "{e}");
}
