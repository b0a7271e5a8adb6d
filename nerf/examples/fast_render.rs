//! Times rendering with a fast checkpoint: every validation view of DATA at the checkpoint's
//! resolution, seconds per frame and PSNR, with the checkpoint's render grid and with one
//! rebuilt from the field now (`render_occupancy`).
//!
//! `cargo run --release -p nerf --example fast_render -- RUN_DIR DATA` (the environment
//! variables `MARGIN` and `DILATION` override the config's `render_grid_margin` and
//! `render_grid_dilation` for the rebuilt grid, to compare choices, `GRIDS` which grids render
//! (their first words, `training,saved,rebuilt`: all three unless set), and `EARLY_STOP` the
//! transmittance at which rendering stops, `COLOUR_MIN_WEIGHT` the weight below which a
//! sample's colour is left out; `DOWNSCALE` loads DATA at
//! that factor, as `--downscale` does, for real captures trained below full size). The
//! per-stage times of the last grid's frames follow the table; each line ends with the work
//! a frame took (samples evaluated and composited), which unlike the times does not depend
//! on the machine's load.

use std::time::Instant;

use nerf::fast::{checkpoint, render_occupancy, render_rays_fast_timed, StageTimes};

/// The environment variable `name` parsed, if it is set and parses.
fn env<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    nerf::keep_freed_memory();
    let args: Vec<String> = std::env::args().collect();
    let (run, data) = match (args.get(1), args.get(2)) {
        (Some(r), Some(d)) => (r, d),
        _ => return Err("usage: fast_render RUN_DIR DATA".into()),
    };
    let l = checkpoint::load(run)?;
    let downscale = match std::env::var("DOWNSCALE") {
        Ok(v) => v.parse()?,
        Err(_) => 1,
    };
    let options = scene::LoadOptions {
        downscale,
        ..scene::LoadOptions::default()
    };
    let data = scene::load(data, &options)?;
    let val = data.val.as_ref().ok_or("no validation views")?;
    let t0 = Instant::now();
    let mut config = l.config.clone();
    let mut render_config = l.config.clone();
    config.render_grid_margin = env("MARGIN").unwrap_or(config.render_grid_margin);
    config.render_grid_dilation = env("DILATION").unwrap_or(config.render_grid_dilation);
    render_config.early_stop = env("EARLY_STOP").unwrap_or(render_config.early_stop);
    render_config.colour_min_weight =
        env("COLOUR_MIN_WEIGHT").unwrap_or(render_config.colour_min_weight);
    // GRIDS names the grids to render with, by their first words ("saved,rebuilt"); all three
    // when unset
    let chosen: Option<String> = env("GRIDS");
    let wanted = |name: &str| {
        chosen
            .as_ref()
            .is_none_or(|c| c.split(',').any(|w| name.starts_with(w)))
    };
    let rebuilt = if wanted("rebuilt") {
        render_occupancy(&l.field, &config, Some(&l.grid), 1)?
    } else {
        l.render_grid.clone()
    };
    let build = t0.elapsed().as_secs_f64();
    println!(
        "training grid {:.1}% occupied; saved render grid {:.1}%; rebuilt {:.1}% in {build:.2} s",
        100.0 * l.grid.occupied_fraction(),
        100.0 * l.render_grid.occupied_fraction(),
        100.0 * rebuilt.occupied_fraction()
    );
    let mut stages = StageTimes::new();
    let grids = [
        ("training grid", &l.grid),
        ("saved render grid", &l.render_grid),
        ("rebuilt render grid", &rebuilt),
    ];
    for (name, grid) in grids.into_iter().filter(|(name, _)| wanted(name)) {
        stages = StageTimes::new();
        let (mut secs, mut psnr, mut best) = (0.0, 0.0, f64::INFINITY);
        for v in 0..val.len() {
            let rays = val.image_rays(v)?;
            let t = Instant::now();
            let r = render_rays_fast_timed(
                &l.field,
                grid,
                &render_config,
                &rays,
                &mut |_, _| {},
                &mut stages,
            )?;
            let s = t.elapsed().as_secs_f64();
            secs += s;
            best = best.min(s);
            psnr += metrics::psnr(&r.rgb, val.image(v))?;
        }
        let n = val.len() as f64;
        let counts: Vec<String> = stages
            .counts()
            .iter()
            .map(|(w, c)| format!("{w} {:.0}", *c as f64 / n))
            .collect();
        println!(
            "{name:<20} {:.3} s/frame (best {best:.3}) over {} views of {}x{}, PSNR {:.2} dB; \
             per frame: {}",
            secs / n,
            val.len(),
            val.width(),
            val.height(),
            psnr / n,
            counts.join(", ")
        );
    }
    print!("{}", stages.table());
    Ok(())
}
