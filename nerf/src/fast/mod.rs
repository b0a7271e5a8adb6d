//! The fast preset: Instant-NGP's model (a multiresolution hash grid, a 64-wide density
//! network and a colour network on spherical harmonics of the view direction) trained with an
//! occupancy grid, ray marching that skips empty cells, and early ray termination.
//!
//! - [`FastConfig`]: every size and rate, [`FastConfig::for_scene`] to choose them from the
//!   images, [`scene_box`] for the box of a scene that states none.
//! - [`FastField`]: forward, hand-written backward, inference.
//! - [`FastTrainer`]: one step = occupancy update (every 16 steps), march and density-only
//!   pass in waves as far as each ray's early termination ([`batch_samples`]),
//!   forward/backward on the samples before it, Adam.
//! - [`BackgroundField`]: a learned background (colour by direction) for real captures.
//! - [`render_rays_fast`]: rendering through the occupancy grid.

mod background;
pub mod checkpoint;
mod config;
mod field;
mod render;
mod stages;
mod train;

pub use background::{
    background_grad, BackgroundCache, BackgroundField, BACKGROUND_BASE, BACKGROUND_FINEST,
    BACKGROUND_HIDDEN, BACKGROUND_LEVELS, BACKGROUND_LOG2_TABLE,
};
pub use config::{
    hidden_for, is_capture, levels_for, log2_table_size_for, scene_box, FastConfig, TrainingBudget,
    DISTORTION, DISTORTION_RAMP, LEARNED_BACKGROUND_DISTORTION, LEARNED_BACKGROUND_GRID_CUT_RAMP,
    PIXELS_PER_ENTRY, SHORT_SECONDS, SHORT_STEPS, SPARSITY,
};
pub use field::{
    density_activation, FastCache, FastField, FastGrads, GEO, INFERENCE_BLOCK, MAX_LOG_DENSITY, SH,
};
pub use render::{render_rays_fast, render_rays_fast_timed};
pub use stages::StageTimes;
pub use train::{
    adam_configs, batch_samples, density_threshold, keep_used, march_config, new_occupancy_grid,
    occupancy_query_cells, render_occupancy, training_cut, FastStepStats, FastTrainer, Kept,
};
