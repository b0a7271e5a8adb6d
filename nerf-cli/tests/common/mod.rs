//! Helpers shared by the CLI's integration tests: run the binary, read its output.

use std::path::Path;
use std::process::{Command, Output};

/// Runs `nerf ARGS` with `dir` as the working directory.
pub fn nerf(dir: &Path, args: &[&str]) -> Output {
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
