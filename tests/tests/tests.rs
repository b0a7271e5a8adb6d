//! End-to-end tests of the workspace on the real data (`NERF_DATA_DIR`, default `../shared/data`).

// The course's volume-rendering check, through the public crates.
mod volrend_reference;

// The Blender lego poses and intrinsics through `camera`.
mod lego_poses;

// NeRF training with small budgets: the built-in scene's depth, lego's PSNR.
mod nerf_training;
