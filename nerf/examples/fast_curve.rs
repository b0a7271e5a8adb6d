//! Trains the fast preset on a dataset for a wall-clock budget and prints the validation PSNR
//! curve: `cargo run --release -p nerf --example fast_curve -- DATA SECONDS [EVAL_EVERY_S]`.

use std::time::Instant;

use nerf::fast::{render_rays_fast, FastConfig, FastTrainer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    nerf::keep_freed_memory();
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .ok_or("usage: fast_curve DATA SECONDS [EVAL_EVERY_S]")?;
    let budget: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(60.0);
    let every: f64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(10.0);
    let data = scene::load(path, &scene::LoadOptions::default())?;
    let config = FastConfig::for_dataset(&data)?;
    println!("config {config:?}");
    let val = data.val.as_ref().ok_or("no validation views")?;
    let mut trainer = FastTrainer::new(config.clone(), &data.train)?;
    println!("params {}", trainer.field().num_params());
    let mut trained = 0.0f64;
    let mut next_eval = every;
    while trained < budget {
        let t0 = Instant::now();
        let s = trainer.step()?;
        trained += t0.elapsed().as_secs_f64();
        if s.step % 50 == 0 {
            println!(
                "step {} {:.1}s loss {:.5} psnr {:.2} rays {} marched {} samples {} occ {:.3}",
                s.step, trained, s.loss, s.psnr, s.rays, s.marched, s.samples, s.occupied
            );
        }
        if trained >= next_eval || trained >= budget {
            next_eval += every;
            let t1 = Instant::now();
            let mut psnrs = Vec::new();
            for v in 0..val.len() {
                let rays = val.image_rays(v)?;
                let r = render_rays_fast(
                    trainer.field(),
                    trainer.occupancy(),
                    trainer.config(),
                    &rays,
                    &mut |_, _| {},
                )?;
                let mse: f64 = r
                    .rgb
                    .iter()
                    .zip(val.image(v))
                    .map(|(&a, &b)| ((a - b) as f64).powi(2))
                    .sum::<f64>()
                    / r.rgb.len() as f64;
                psnrs.push(-10.0 * mse.log10());
            }
            let mean = psnrs.iter().sum::<f64>() / psnrs.len() as f64;
            println!(
                "EVAL step {} train_s {:.1} val_psnr {:.2} render_s_per_view {:.3}",
                trainer.step_count(),
                trained,
                mean,
                t1.elapsed().as_secs_f64() / val.len() as f64
            );
        }
    }
    Ok(())
}
