//! Part 5: background handling on the RGBA Blender data (lego, downscaled 4x to 100x100):
//! the fast preset trained on black, on white and on a random colour per ray
//! ([`scene::Background::Random`]), each evaluated on the validation views composited on
//! black and on white.
//!
//! Where the methods differ is measured on the ground-truth alpha (recovered as
//! `a = 1 - (c_white - c_black)`): fog (mean rendered opacity where the true alpha is 0), holes
//! (mean `1 - opacity` where the true alpha is 1), and the colour error on the object and on
//! its edge, which shows a background colour learnt into the object.

use nerf::fast::{render_rays_fast, FastConfig, FastTrainer};

use crate::common::{self, num, Ctx, Res};

/// One trained model's figures.
struct Eval {
    psnr_black: f64,
    psnr_white: f64,
    fog: f64,
    holes: f64,
    object_rmse: f64,
    edge_rmse: f64,
}

fn evaluate(
    t: &FastTrainer,
    black: &scene::Split,
    white: &scene::Split,
    views: usize,
) -> Res<Eval> {
    let (mut pb, mut pw) = (0.0, 0.0);
    let (mut fog, mut nfog, mut holes, mut nholes) = (0.0f64, 0usize, 0.0f64, 0usize);
    let (mut obj, mut nobj, mut edge, mut nedge) = (0.0f64, 0usize, 0.0f64, 0usize);
    let n = views.min(black.len());
    for v in 0..n {
        let rays = black.image_rays(v)?;
        let mut cfg: FastConfig = t.config().clone();
        cfg.background = scene::Background::Black;
        let rb = render_rays_fast(t.field(), t.occupancy(), &cfg, &rays, &mut |_, _| {})?;
        cfg.background = scene::Background::White;
        let rw = render_rays_fast(t.field(), t.occupancy(), &cfg, &rays, &mut |_, _| {})?;
        let (ib, iw) = (black.image(v), white.image(v));
        pb += common::psnr(common::mse(&rb.rgb, ib));
        pw += common::psnr(common::mse(&rw.rgb, iw));
        for p in 0..rays.len() {
            let alpha: f64 = (0..3)
                .map(|c| 1.0 - (iw[3 * p + c] as f64 - ib[3 * p + c] as f64))
                .sum::<f64>()
                / 3.0;
            let a = rb.opacity[p] as f64;
            // Colour error of the premultiplied colour on black.
            let e2: f64 = (0..3)
                .map(|c| (rb.rgb[3 * p + c] as f64 - ib[3 * p + c] as f64).powi(2))
                .sum::<f64>()
                / 3.0;
            if alpha < 0.01 {
                fog += a;
                nfog += 1;
            } else if alpha > 0.99 {
                holes += 1.0 - a;
                nholes += 1;
                obj += e2;
                nobj += 1;
            } else {
                edge += e2;
                nedge += 1;
            }
        }
    }
    let mean = |s: f64, k: usize| s / k.max(1) as f64;
    Ok(Eval {
        psnr_black: pb / n as f64,
        psnr_white: pw / n as f64,
        fog: mean(fog, nfog),
        holes: mean(holes, nholes),
        object_rmse: mean(obj, nobj).sqrt(),
        edge_rmse: mean(edge, nedge).sqrt(),
    })
}

/// Runs part 5.
pub fn run(ctx: &Ctx) -> Res {
    let Some(path) = ctx.data_path("nerf_synthetic/lego") else {
        println!(
            "  NERF_DATA_DIR (or ../shared/data) has no nerf_synthetic/lego: part 5 is skipped"
        );
        return Ok(());
    };
    let load = |background| {
        scene::load(
            &path,
            &scene::LoadOptions {
                background,
                downscale: 4,
                max_frames: if ctx.quick { Some(10) } else { None },
                ..scene::LoadOptions::default()
            },
        )
    };
    let black = load(scene::Background::Black)?;
    let white = load(scene::Background::White)?;
    let (vb, vw) = (
        black.val.as_ref().ok_or("lego has val views")?,
        white.val.as_ref().ok_or("lego has val views")?,
    );
    let steps = ctx.size(400u64, 10);
    let views = ctx.size(5, 1);
    println!(
        "  lego {}x{} (downscale 4), {} train views, fast preset with 2^15 samples a step, {steps} steps, {views} val views",
        black.train.width(),
        black.train.height(),
        black.train.len()
    );
    // Kept by the loader from the RGBA frames (as their composites on black and white give it).
    let transparency = black
        .train
        .transparency()
        .ok_or("lego's frames have alpha")?
        .to_vec();
    let mut rows = vec![];
    for name in ["black", "white", "random"] {
        let data = if name == "white" { &white } else { &black };
        let mut cfg = FastConfig::for_dataset(data)?;
        cfg.target_samples = 1 << 15;
        if name == "random" {
            cfg.background = scene::Background::Random;
        }
        let mut t = FastTrainer::new(cfg, &data.train)?;
        if name == "random" {
            // Colours on black plus each pixel's transparency: the trainer composites the
            // target on each ray's random colour.
            t.set_transparency(transparency.clone())?;
        }
        for _ in 0..steps {
            t.step()?;
        }
        let e = evaluate(&t, vb, vw, views)?;
        rows.push(vec![
            name.to_string(),
            num(e.psnr_black),
            num(e.psnr_white),
            num(e.fog),
            num(e.holes),
            num(e.object_rmse),
            num(e.edge_rmse),
        ]);
        println!("  trained on {name} at {:.0} s", ctx.elapsed());
    }
    let header = [
        "trained_on",
        "val_psnr_on_black",
        "val_psnr_on_white",
        "fog_opacity_where_alpha_0",
        "holes_where_alpha_1",
        "object_rmse",
        "edge_rmse",
    ];
    ctx.csv("background", &header, &rows)?;
    let mut chart = common::chart(
        &format!("lego 100x100, fast preset, {steps} steps: validation PSNR by background"),
        "evaluated on: 0 black, 1 white",
        "validation PSNR (dB)",
        pictures::LegendPosition::LowerRight,
    );
    for r in &rows {
        let p = |i: usize| r[i].parse::<f64>().unwrap_or(f64::NAN);
        chart = chart.with_series(common::series(
            &format!("trained on {}", r[0]),
            vec![(0.0, p(1)), (1.0, p(2))],
        ));
    }
    ctx.chart("background", &chart)?;
    common::table(&header, &rows);
    Ok(())
}
