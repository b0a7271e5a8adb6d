//! End-to-end tests of the workspace on the real data (`NERF_DATA_DIR`, default `../shared/data`).

// The course's volume-rendering check, through the public crates.
mod volrend_reference;

// The Blender lego poses and intrinsics through `camera`.
mod lego_poses;
