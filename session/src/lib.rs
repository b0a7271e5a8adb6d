//! A training run: its directory and files, and the one training loop that the 2D field, the
//! spec NeRF and the fast preset share.
//!
//! - [`engine`]: the loop ([`engine::drive`]): steps against a budget of steps or seconds,
//!   evaluations and checkpoints on a [`engine::Schedule`], the non-finite-step guard (skip,
//!   back off the learning rate, restore the last good state, give up), interruption by
//!   Ctrl-C / SIGTERM ([`interrupt`]). A trainer is driven through [`engine::Train`]
//!   ([`trainers`] implements it for `field2d::Trainer`, `nerf::Trainer` and
//!   `nerf::fast::FastTrainer`); what a kind of run does at its points is its [`engine::Run`].
//! - [`nerf_run`]: a NeRF run directory ([`nerf_run::train`], fresh or resumed, either preset),
//!   its `config.json` ([`nerf_run::RunConfig`]) and `summary.json` ([`nerf_run::Summary`]).
//! - [`fit`]: a 2D field fitted to one image ([`fit::fit`]) and the sweep of its model sizes
//!   ([`size_sweep`]).
//! - [`budget_sweep`]: the NeRF configurations trained for the same seconds, analysed and
//!   reported (`sweep.csv`, `sweep.md`, the PSNR-against-seconds chart).
//! - [`probe`]: the collapse probe, the saturation verdict, a fresh spec model's density
//!   liveness and reseeding; [`guard`]: the guard state beside a checkpoint;
//!   [`run_dir`]: the run directory's files and creation; [`data`]: the dataset of a run
//!   (`config.json`'s record, loading, a run read back); [`views`]: validation renders beside
//!   their ground truth, depth pictures.
//! - What a user does with a trained run: [`evaluation`] (PSNR and SSIM on a split, `nerf
//!   eval`), [`video`] (novel views and depth as frames and GIFs, `nerf render`), [`inspect`]
//!   (a dataset's cameras, rays and samples as PLY and a picture, `nerf rays`), [`export`] (a
//!   mesh of the density's isosurface, a point cloud of the training views' depth, `nerf
//!   export`), [`view`] (a page on localhost that renders the scene as it is dragged, `nerf
//!   view`), [`demo`] (the built-in scene's scores, orbit and mesh, `nerf demo`); [`settings`]:
//!   the flags over a preset's defaults; [`errors`]: an error on one line, as `nerf` prints it.
#![deny(missing_docs)]

pub mod budget_sweep;
pub mod data;
pub mod demo;
pub mod engine;
pub mod errors;
pub mod evaluation;
pub mod export;
pub mod fit;
pub mod guard;
pub mod inspect;
pub mod interrupt;
pub mod nerf_run;
pub mod probe;
pub mod run_dir;
pub mod settings;
pub mod size_sweep;
pub mod trainers;
pub mod video;
pub mod view;
pub mod views;
