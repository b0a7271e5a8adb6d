//! The tiny-model flag lists of the command-line tests (`nerf-cli/tests`): the smallest models
//! and schedules that still exercise a command, so an end-to-end test takes a second.

/// The network of the tiny spec models: a trunk of 2 layers 16 wide, 8-wide feature and
/// colour layers, 2 position and 1 direction frequencies.
const TINY_SPEC_NETWORK: &[&str] = &[
    "--width",
    "16",
    "--depth",
    "2",
    "--feature",
    "8",
    "--colour-width",
    "8",
    "--pos-freqs",
    "2",
    "--dir-freqs",
    "1",
];

/// The flags of `parts`, one part after the other, as an array of `N` (a compile error unless
/// the parts hold `N` flags in all).
const fn concat<const N: usize>(parts: &[&[&'static str]]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut at = 0;
    let mut p = 0;
    while p < parts.len() {
        let mut i = 0;
        while i < parts[p].len() {
            out[at] = parts[p][i];
            at += 1;
            i += 1;
        }
        p += 1;
    }
    assert!(at == N, "the parts do not hold N flags");
    out
}

/// `nerf train` flags of the smallest spec model that trains: 2 steps (the first two items,
/// `--iters 2`, so a caller can take them apart), softplus density (a tiny ReLU head may start
/// dead, and its warning would be a second stderr line) and no evaluation.
pub const TINY_SPEC: &[&str] = &concat::<21>(&[
    &["--iters", "2"],
    TINY_SPEC_NETWORK,
    &["--batch-rays", "16", "--samples", "4"],
    &["--density", "softplus", "--no-eval"],
]);

/// `nerf train` flags of a small fast-preset model: 2 steps, a 2^8-entry table of 2 levels,
/// no evaluation.
pub const TINY_FAST: &[&str] = &[
    "--preset",
    "fast",
    "--iters",
    "2",
    "--log2-table-size",
    "8",
    "--levels",
    "2",
    "--no-eval",
];

/// `nerf train` flags of a tiny spec model that is evaluated (every 10 steps, on one view):
/// 64 rays of 8 samples a step; no `--iters` (the caller gives it).
pub const TINY_SPEC_EVAL: &[&str] = &concat::<20>(&[
    TINY_SPEC_NETWORK,
    &["--batch-rays", "64", "--samples", "8"],
    &["--eval-every", "10", "--eval-views", "1"],
]);

/// `nerf fit-image` flags of a small 2D field: 50 steps of 512 pixels, width 32, L = 4.
pub const SMALL_FIT: &[&str] = &[
    "--iters", "50", "--batch", "512", "--width", "32", "--freqs", "4",
];
