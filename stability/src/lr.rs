//! Part 2: learning-rate sweeps of the 2D field and of the fast NeRF: where training diverges
//! or stalls.
//!
//! A run *diverged* when a step's loss or gradient was not finite, or its final PSNR is below
//! the PSNR it started from; it *stalled* when it gained less than 1 dB.

use encoding::ArgumentReduction;
use nerf::fast::{render_rays_fast, FastConfig, FastTrainer};

use crate::common::{self, num, Ctx, Res};
use crate::pe::{fit_2d, Image2d};

/// The learning rates swept: 1e-5 to 3 in half-decade steps (1, 3, 10, 30, ...).
fn rates(ctx: &Ctx) -> Vec<f64> {
    if ctx.quick {
        vec![1e-4, 1e-2, 1.0]
    } else {
        vec![
            1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 3e-1, 1.0, 3.0,
        ]
    }
}

/// `diverged`, `collapsed`, `stalled` or `ok`: diverged when a step failed (a non-finite
/// loss or gradient) or the PSNR fell below the start; collapsed when the caller's collapse
/// test holds (the 2D field: over 90 % of the outputs pinned within 0.005 of 0 or 1, the
/// sigmoid saturated; the NeRF: mean opacity below 0.01, every ray shows the background);
/// stalled when it gained less than 1 dB.
pub fn verdict(psnr0: f64, psnr: f64, failed: bool, collapsed: bool) -> &'static str {
    if failed || !psnr.is_finite() {
        "diverged"
    } else if collapsed {
        "collapsed"
    } else if psnr < psnr0 {
        "diverged"
    } else if psnr < psnr0 + 1.0 {
        "stalled"
    } else {
        "ok"
    }
}

/// The widest run of consecutive rates (in sweep order) whose PSNR is within `tol` dB of the
/// best: the "safe range".
fn safe_range(lrs: &[f64], psnr: &[f64], ok: &[bool], tol: f64) -> Option<(f64, f64)> {
    let best = psnr
        .iter()
        .zip(ok)
        .filter(|(_, &o)| o)
        .map(|(p, _)| *p)
        .fold(f64::NEG_INFINITY, f64::max);
    let good: Vec<bool> = psnr
        .iter()
        .zip(ok)
        .map(|(p, &o)| o && *p >= best - tol)
        .collect();
    let (mut best_span, mut start) = (None::<(usize, usize)>, None);
    for i in 0..=good.len() {
        if i < good.len() && good[i] {
            start.get_or_insert(i);
        } else if let Some(s) = start.take() {
            if best_span.is_none_or(|(a, b)| i - 1 - s > b - a) {
                best_span = Some((s, i - 1));
            }
        }
    }
    best_span.map(|(a, b)| (lrs[a], lrs[b]))
}

fn sweep_2d(ctx: &Ctx) -> Res<Vec<Vec<String>>> {
    let size = ctx.size(128, 32);
    let Some(path) = ["images/kodim05.png", "images/kodim23.png", "images/fox.jpg"]
        .iter()
        .find_map(|p| ctx.data_path(p))
    else {
        println!("  no images under the data folder: the 2D sweep is skipped");
        return Ok(vec![]);
    };
    let img = field2d::image::open(&path)?.to_rgb8();
    let (w, h) = img.dimensions();
    let (x0, y0) = ((w - size) / 2, (h - size) / 2);
    let rgb: Vec<f32> = (0..size * size)
        .flat_map(|i| {
            img.get_pixel(x0 + i % size, y0 + i / size)
                .0
                .map(|c| c as f32 / 255.0)
        })
        .collect();
    let image = Image2d::new(rgb, size, 10);
    let steps = ctx.size(300, 10);
    // The spec model (L = 10, 4 x 256), a smaller batch than the spec's 10,000.
    let base = field2d::FieldConfig::spec().with_batch(ctx.size(2048, 256));
    println!(
        "  2D field: spec model (L 10, 4 x 256), batch {}, {steps} steps, {} {size}x{size} crop",
        base.batch,
        path.file_name().unwrap().to_string_lossy()
    );
    let mut rows = Vec::new();
    for lr in rates(ctx) {
        let f = fit_2d(
            &image,
            &base.with_lr(lr as f32),
            ArgumentReduction::Exact,
            steps,
        )?;
        let v = verdict(f.psnr0, f.train, f.failed_at.is_some(), f.saturated > 0.9);
        rows.push(vec![
            "field2d".into(),
            num(lr),
            num(f.psnr0),
            num(f.train),
            f.failed_at.map_or("-".into(), |s| s.to_string()),
            v.into(),
            num(f.saturated),
        ]);
        println!(
            "  2D lr {lr:e}: {:.2} dB ({v}) at {:.0} s",
            f.train,
            ctx.elapsed()
        );
    }
    Ok(rows)
}

/// Mean PSNR of the fast trainer's renders of the first `views` val views, and their mean
/// opacity.
fn val_psnr(t: &FastTrainer, val: &scene::Split, views: usize) -> Res<(f64, f64)> {
    let (mut sum, mut opacity) = (0.0, 0.0);
    let n = views.min(val.len());
    for v in 0..n {
        let rays = val.image_rays(v)?;
        let r = render_rays_fast(t.field(), t.occupancy(), t.config(), &rays, &mut |_, _| {})?;
        sum += common::psnr(common::mse(&r.rgb, val.image(v)));
        opacity += r.opacity.iter().map(|&a| a as f64).sum::<f64>() / r.opacity.len() as f64;
    }
    Ok((sum / n as f64, opacity / n as f64))
}

fn sweep_nerf(ctx: &Ctx) -> Res<Vec<Vec<String>>> {
    let built = scene::procedural_scene(&scene::ProceduralOptions::default())?;
    let data = &built.dataset;
    let val = data
        .val
        .as_ref()
        .ok_or("the built-in scene has val views")?;
    let steps = ctx.size(200, 10);
    let views = ctx.size(4, 1);
    let mut base = FastConfig::for_dataset(data)?;
    base.target_samples = 1 << 13;
    base.initial_rays = 512;
    println!(
        "  fast NeRF: built-in scene 64x64, {steps} steps of about {} samples, PSNR over {views} val views (default lr {})",
        base.target_samples, base.lr
    );
    let mut rows = Vec::new();
    for lr in rates(ctx) {
        let mut c = base.clone();
        c.lr = lr as f32;
        let mut t = FastTrainer::new(c, &data.train)?;
        let (psnr0, _) = val_psnr(&t, val, views)?;
        let mut failed = None;
        for _ in 0..steps {
            match t.step() {
                Ok(_) => {}
                Err(nerf::Error::NonFinite { step, .. }) => {
                    failed = Some(step);
                    break;
                }
                Err(e) => return Err(e.into()),
            }
        }
        let (psnr, opacity) = val_psnr(&t, val, views)?;
        let v = verdict(psnr0, psnr, failed.is_some(), opacity < 0.01);
        rows.push(vec![
            "nerf_fast".into(),
            num(lr),
            num(psnr0),
            num(psnr),
            failed.map_or("-".into(), |s| s.to_string()),
            v.into(),
            num(opacity),
        ]);
        println!(
            "  NeRF lr {lr:e}: {psnr:.2} dB ({v}) at {:.0} s",
            ctx.elapsed()
        );
    }
    Ok(rows)
}

/// Runs part 2.
pub fn run(ctx: &Ctx) -> Res {
    let mut rows = sweep_2d(ctx)?;
    rows.extend(sweep_nerf(ctx)?);
    let header = [
        "model",
        "lr",
        "psnr_init",
        "psnr_final",
        "failed_step",
        "verdict",
        "saturated_fraction_or_val_opacity",
    ];
    ctx.csv("lr_sweep", &header, &rows)?;
    let mut chart = common::chart(
        "Final PSNR vs learning rate (non-finite runs drawn at their starting PSNR)",
        "Adam learning rate",
        "PSNR after the budget (dB)",
        pictures::LegendPosition::LowerLeft,
    )
    .with_x_log(true);
    for (model, label) in [
        ("field2d", "2D field (spec model)"),
        ("nerf_fast", "fast NeRF (built-in scene)"),
    ] {
        let sel: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == model).collect();
        if sel.is_empty() {
            continue;
        }
        let parse = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
        let lrs: Vec<f64> = sel.iter().map(|r| parse(&r[1])).collect();
        let p0: Vec<f64> = sel.iter().map(|r| parse(&r[2])).collect();
        let p: Vec<f64> = sel.iter().map(|r| parse(&r[3])).collect();
        let ok: Vec<bool> = sel.iter().map(|r| r[5] == "ok").collect();
        let shown: Vec<(f64, f64)> = (0..lrs.len())
            .map(|i| (lrs[i], if p[i].is_finite() { p[i] } else { p0[i] }))
            .collect();
        chart = chart.with_series(common::series(label, shown.clone()));
        for (verdict, colour) in [
            ("diverged", [214, 39, 40]),
            ("collapsed", [148, 103, 189]),
            ("stalled", [127, 127, 127]),
        ] {
            let pts: Vec<(f64, f64)> = (0..sel.len())
                .filter(|&i| sel[i][5] == verdict)
                .map(|i| shown[i])
                .collect();
            if !pts.is_empty() {
                chart = chart.with_series(
                    pictures::Series::points(format!("{label}: {verdict}"), pts)
                        .with_colour(colour),
                );
            }
        }
        if let Some((a, b)) = safe_range(&lrs, &p, &ok, 2.0) {
            println!("  {label}: within 2 dB of the best for lr {a:e} ..= {b:e}");
        }
    }
    ctx.chart("lr_sweep", &chart)?;
    common::table(&header, &rows);
    Ok(())
}
