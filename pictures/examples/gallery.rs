//! Writes one of each picture (charts, a captioned strip and grid, a GIF) into a directory,
//! to look at them:
//! `cargo run -p pictures --example gallery -- /tmp/gallery`.

use std::time::Duration;

use formats::*;
use pictures::*;

fn main() -> Result<(), Error> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "gallery".into());
    let out = std::path::Path::new(&out);
    ensure_dir(out)?;

    // A PSNR curve against steps on a log axis, two series.
    let train: Vec<(f64, f64)> = (1..=200)
        .map(|i| {
            let s = i as f64 * 10.0;
            (s, 30.0 - 18.0 * (-s / 300.0).exp() + 0.3 * (i as f64).sin())
        })
        .collect();
    let val: Vec<(f64, f64)> = train
        .iter()
        .step_by(20)
        .map(|&(s, p)| (s, p - 1.0))
        .collect();
    let chart = Chart::new("fox.jpg: PSNR during training", "step", "PSNR (dB)")
        .with_x_log(true)
        .with_series(Series::line("train (batch)", train.clone()))
        .with_series(Series::line_and_points("full image", val));
    save_chart(&chart, out.join("psnr"))?;
    let mut lin = chart.clone().with_x_log(false);
    lin.title = "linear x".into();
    save_chart(&lin, out.join("psnr_linear"))?;

    // A sweep: PSNR against parameter count with the Pareto front.
    let mut pts = Vec::new();
    let mut names = Vec::new();
    for (li, l) in [0, 4, 10].iter().enumerate() {
        for (wi, w) in [32, 64, 128, 256].iter().enumerate() {
            let params = (2 + 4 * l) as f64 * *w as f64 + 3.0 * (*w as f64) * (*w as f64);
            let psnr = 18.0 + 3.0 * li as f64 + 1.5 * wi as f64 - 0.4 * (li * wi) as f64;
            pts.push((params, psnr));
            names.push(format!("L={l}, {w} wide"));
        }
    }
    let sweep = pareto_chart(
        Chart::new("sweep: PSNR vs size", "parameters", "PSNR (dB)").with_x_log(true),
        &pts,
        &names,
        0.5,
        "dB",
    );
    save_chart(&sweep, out.join("sweep_params"))?;

    // A captioned strip and a GIF of gradients.
    let frames: Vec<RgbImage> = (0..6)
        .map(|k| {
            let (w, h) = (96usize, 64usize);
            let mut rgb = vec![0.0f32; w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let i = (y * w + x) * 3;
                    rgb[i] = x as f32 / w as f32;
                    rgb[i + 1] = y as f32 / h as f32;
                    rgb[i + 2] = k as f32 / 5.0;
                }
            }
            rgb_f32_to_image(&rgb, w, h)
        })
        .collect::<Result<_, _>>()?;
    let captions: Vec<String> = (0..6)
        .map(|k| format!("step {}", 10usize.pow(k as u32 / 2) * (1 + k)))
        .collect();
    save_png(out.join("progress.png"), &hstack(&frames, &captions)?)?;
    save_png(out.join("grid.png"), &grid(&frames, &captions, 4)?)?;
    write_gif(
        out.join("progress.gif"),
        &frames,
        Duration::from_millis(300),
    )?;
    println!("wrote {}", out.display());
    Ok(())
}
