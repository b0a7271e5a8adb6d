//! Fits the spec 2D field to an image and prints the full-image PSNR at a few steps.
//!
//! `cargo run --release -p field2d --example fit -- IMAGE [STEPS]` (default 100 steps).

use std::time::Instant;

use field2d::{FieldConfig, Target, Trainer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: fit IMAGE [STEPS]")?;
    let steps: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(100);
    let (target, conversion) = Target::from_dynamic(&image::open(&path)?)?;
    if let Some(c) = conversion {
        eprintln!("{c}");
    }
    let mut t = Trainer::from_target(target, FieldConfig::spec())?;
    let mut seconds = 0.0;
    for _ in 0..steps {
        let start = Instant::now();
        let s = t.step()?;
        seconds += start.elapsed().as_secs_f64();
        if [1, 10, 50, 100, 200, 500, 1000, 2000].contains(&s.step) || s.step == steps {
            println!(
                "step {:5}  {:.4} s/step  batch PSNR {:.2} dB  full-image PSNR {:.2} dB",
                s.step,
                seconds / s.step as f64,
                s.psnr,
                t.psnr_full()
            );
        }
    }
    Ok(())
}
