//! Times the spec training step on a synthetic split: `cargo run --release -p nerf --example
//! step_time -- RAYS STEPS` (default 1024 rays, 3 steps). Prints seconds per step, samples per
//! second, the chunk workspace and the peak resident memory.

use camera::{Intrinsics, Pose};
use nerf::{NerfConfig, Trainer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let rays: usize = args.get(1).map_or(Ok(1024), |s| s.parse())?;
    let steps: usize = args.get(2).map_or(Ok(3), |s| s.parse())?;
    let k = Intrinsics::from_focal(277.78, 200, 200)?;
    let poses: Vec<Pose> = (0..10)
        .map(|i| {
            let a = i as f32 * 0.6;
            Pose::look_at(
                [4.0 * a.cos(), 4.0 * a.sin(), 2.0],
                [0.0; 3],
                [0.0, 0.0, 1.0],
            )
        })
        .collect::<Result<_, _>>()?;
    let images = vec![0.5f32; 10 * 200 * 200 * 3];
    let split = scene::Split::new(k, poses, images)?;
    let mut config = NerfConfig::spec();
    config.train.batch_rays = rays;
    let mut t = Trainer::new(config, &split)?;
    for i in 0..steps {
        let t0 = std::time::Instant::now();
        let s = t.step()?;
        let dt = t0.elapsed().as_secs_f64();
        println!(
            "step {i}: {dt:.3} s, {:.0} samples/s, loss {:.4}, workspace {:.0} MiB, peak RSS {:.0} MiB",
            (rays * 64) as f64 / dt,
            s.loss,
            t.workspace_bytes() as f64 / (1 << 20) as f64,
            peak_rss_mib()
        );
    }
    Ok(())
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}
