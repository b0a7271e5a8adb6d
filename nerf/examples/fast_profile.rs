//! The per-stage profile of the fast preset on this CPU and kernel path: trains a fresh model
//! for a wall-clock budget, then renders every validation view through the render grid (as
//! `nerf render` does), and prints the wall time of each stage of a training step and of a
//! frame, with the validation PSNR.
//!
//! `cargo run --release -p nerf --example fast_profile -- DATA [SECONDS]` (default 60 s;
//! `NERF_SIMD=avx2|scalar|...` forces a kernel path, as everywhere; `DOWNSCALE=N` loads DATA
//! as `--downscale N` does, for real captures; `DISTORTION=X` sets
//! [`FastConfig::distortion`], to compare weights; `FAST_CONFIG='{"lr": 0.02, ...}'` sets
//! any fields of the [`FastConfig`] by their JSON names, to compare settings; `LOOSE=0.1,1`
//! also renders the views with a loose render grid (that margin and dilation) and prints the
//! PSNR it loses: the fog figure).

use std::time::Instant;

use nerf::fast::{
    render_occupancy, render_rays_fast_timed, FastConfig, FastTrainer, StageTimes, TrainingBudget,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    nerf::keep_freed_memory();
    simd::from_env()?;
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).ok_or("usage: fast_profile DATA [SECONDS]")?;
    let budget: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(60.0);
    let env = |name: &str| std::env::var(name).ok();
    let options = scene::LoadOptions {
        downscale: env("DOWNSCALE")
            .map(|v| v.parse())
            .transpose()?
            .unwrap_or(1),
        ..scene::LoadOptions::default()
    };
    let data = scene::load(path, &options)?;
    let mut config = FastConfig::for_dataset_within(&data, TrainingBudget::Seconds(budget))?;
    if let Some(w) = env("DISTORTION") {
        config.distortion = w.parse()?;
    }
    if let Some(patch) = env("FAST_CONFIG") {
        let mut json = serde_json::to_value(&config)?;
        let fields = serde_json::from_str::<serde_json::Value>(&patch)?;
        for (k, v) in fields
            .as_object()
            .ok_or("FAST_CONFIG must be a JSON object")?
        {
            if json.get(k).is_none() {
                return Err(format!("FAST_CONFIG: FastConfig has no field {k}").into());
            }
            json[k] = v.clone();
        }
        config = serde_json::from_value(json)?;
        config.validate()?;
        println!("FAST_CONFIG {patch}");
    }
    let val = data.val.as_ref().ok_or("no validation views")?;
    println!(
        "{}; {} rayon threads; {path}",
        simd::describe(),
        rayon::current_num_threads()
    );
    let mut trainer = FastTrainer::new(config.clone(), &data.train)?;
    let (mut trained, mut samples) = (0.0f64, 0usize);
    while trained < budget {
        let t0 = Instant::now();
        let s = trainer.step()?;
        trained += t0.elapsed().as_secs_f64();
        samples += s.samples;
    }
    let steps = trainer.step_count();
    println!(
        "\ntraining: {steps} steps in {trained:.1} s ({:.4} s/step, {:.0} samples/step)",
        trained / steps as f64,
        samples as f64 / steps as f64
    );
    print!("{}", trainer.stage_times().table());
    let occ = trainer.occupancy();
    println!(
        "occupancy: cut {:.4} (threshold {:.4}, mean cell density {:.4})",
        occ.threshold(),
        nerf::fast::density_threshold(&config),
        occ.mean_density()
    );

    let grid = render_occupancy(trainer.field(), &config, Some(trainer.occupancy()), 1)?;
    let render_all = |grid: &sampling::OccupancyGrid, stages: &mut StageTimes| {
        let (mut psnr, mut best) = (0.0, f64::INFINITY);
        for v in 0..val.len() {
            let rays = val.image_rays(v)?;
            let t = Instant::now();
            let r = render_rays_fast_timed(
                trainer.field(),
                grid,
                &config,
                &rays,
                &mut |_, _| {},
                stages,
            )?;
            best = best.min(t.elapsed().as_secs_f64());
            psnr += metrics::psnr(&r.rgb, val.image(v))?;
        }
        Ok::<_, Box<dyn std::error::Error>>((psnr / val.len() as f64, best))
    };
    let mut stages = StageTimes::new();
    let (psnr, best) = render_all(&grid, &mut stages)?;
    println!(
        "\nrender: {} views of {}x{}, {:.3} s/frame (best {best:.3}), validation PSNR {psnr:.2} dB; \
         grids {:.1} % (training) and {:.1} % (render) occupied",
        val.len(),
        val.width(),
        val.height(),
        stages.total() / val.len() as f64,
        100.0 * trainer.occupancy().occupied_fraction(),
        100.0 * grid.occupied_fraction()
    );
    if let Some(loose) = env("LOOSE") {
        // The fog figure: the same views with a loose render grid (margin, dilation).
        let (m, d) = loose.split_once(',').ok_or("LOOSE=MARGIN,DILATION")?;
        let mut c = config.clone();
        c.render_grid_margin = m.parse()?;
        c.render_grid_dilation = d.parse()?;
        let g = render_occupancy(trainer.field(), &c, Some(trainer.occupancy()), 1)?;
        let (p, _) = render_all(&g, &mut StageTimes::new())?;
        println!(
            "loose render grid (margin {m}, dilation {d}, {:.1} % occupied): {p:.2} dB, \
             {:.2} dB below the tight one",
            100.0 * g.occupied_fraction(),
            psnr - p
        );
    }
    print!("{}", stages.table());
    let pixels = (val.len() * val.width() as usize * val.height() as usize) as f64;
    for (what, n) in stages.counts() {
        println!("{what}: {:.1} a pixel", *n as f64 / pixels);
    }
    Ok(())
}
