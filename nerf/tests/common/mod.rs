//! Helpers shared by the fast preset's training tests.

use nerf::fast::{render_rays_fast, FastTrainer};
use nerf::RenderedRays;
use sampling::OccupancyGrid;

/// View `v` of `split` rendered as `trainer`'s field stands, through `grid`.
pub fn render_view(
    trainer: &FastTrainer,
    grid: &OccupancyGrid,
    split: &scene::Split,
    v: usize,
) -> RenderedRays {
    let rays = split.image_rays(v).unwrap();
    render_rays_fast(
        trainer.field(),
        grid,
        trainer.config(),
        &rays,
        &mut |_, _| {},
    )
    .unwrap()
}
