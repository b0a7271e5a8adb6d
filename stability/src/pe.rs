//! Part 1: positional encoding with `f32` vs `f64` arguments as `L` grows, and the PSNR the
//! 2D field reaches with each.
//!
//! Error of every term `sin/cos(2^k pi x)`, `k = 0..24`, against an `f64` reference, for
//! (a) the naive `f32` formula ([`ArgumentReduction::NaiveF32`]), (b) the project's encoding
//! ([`ArgumentReduction::Exact`]), both from the same `f32` inputs, and (c) the floor that no
//! `f32` method can beat: the encoding of the `f32`-rounded coordinate against that of the
//! exact (`f64`) coordinate. Then the 2D field (the spec's layout, smaller) fitted to a crop of
//! a photograph with each encoding at a few `L`.

use encoding::{ArgumentReduction, Encoding, PositionalEncoding};
use field2d::FieldConfig;
use mlp::{Adam, AdamConfig, Cache, Mlp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{self, num, Ctx, Res};

/// Highest frequency index studied (`L = 24`).
const KMAX: usize = 24;

/// Per-`k` error statistics over a set of inputs.
struct Errs {
    max: Vec<f64>,
    mean: Vec<f64>,
}

/// Errors of `enc` (L = KMAX, raw input kept) at `x32` against the `f64` terms at `x_ref`.
fn term_errors(x32: &[f32], x_ref: &[f64], reduction: Option<ArgumentReduction>) -> Errs {
    let (mut max, mut sum) = (vec![0.0f64; KMAX], vec![0.0f64; KMAX]);
    let pe = PositionalEncoding::with_options(1, KMAX, false).unwrap();
    let got: Option<Vec<f32>> = reduction.map(|r| pe.with_reduction(r).encode(x32).unwrap());
    for (i, &xr) in x_ref.iter().enumerate() {
        for k in 0..KMAX {
            let a = (1u64 << k) as f64 * std::f64::consts::PI * xr;
            let (s, c) = a.sin_cos();
            let (gs, gc) = match &got {
                Some(g) => (
                    g[i * 2 * KMAX + 2 * k] as f64,
                    g[i * 2 * KMAX + 2 * k + 1] as f64,
                ),
                None => {
                    // The floor: the exact terms of the f32-rounded coordinate.
                    let a32 = (1u64 << k) as f64 * std::f64::consts::PI * (x32[i] as f64);
                    a32.sin_cos()
                }
            };
            let e = (gs - s).abs().max((gc - c).abs());
            max[k] = max[k].max(e);
            sum[k] += e;
        }
    }
    let n = x_ref.len() as f64;
    Errs {
        max,
        mean: sum.into_iter().map(|s| s / n).collect(),
    }
}

/// The encoding-error half of the part: CSV, chart and table rows.
fn encoding_errors(ctx: &Ctx) -> Res {
    let n: i64 = ctx.size(200_000, 20_000);
    let mut rows = Vec::new();
    let mut charts = Vec::new();
    for (range, lo, hi) in [("[-1,1]", -1.0f64, 1.0f64), ("[-4,4]", -4.0, 4.0)] {
        // x_ref: an f64 grid (not f32 values); x32 its rounding. The offset 0.318 is only an
        // arbitrary fraction (not 1/pi) that keeps the points off dyadic rationals.
        #[allow(clippy::approx_constant)]
        let x_ref: Vec<f64> = (0..=n)
            .map(|i| lo + (hi - lo) * (i as f64 + 0.318) / (n as f64 + 1.0))
            .collect();
        let x32: Vec<f32> = x_ref.iter().map(|&x| x as f32).collect();
        let x_same: Vec<f64> = x32.iter().map(|&x| x as f64).collect();
        let naive = term_errors(&x32, &x_same, Some(ArgumentReduction::NaiveF32));
        let exact = term_errors(&x32, &x_same, Some(ArgumentReduction::Exact));
        let floor = term_errors(&x32, &x_ref, None);
        // The error of an encoding with L frequencies is the worst of its terms k < L.
        let upto = |v: &[f64], l: usize| v[..l].iter().cloned().fold(0.0, f64::max);
        let mut pts = [vec![], vec![], vec![], vec![]];
        for l in 4..=KMAX {
            rows.push(vec![
                range.to_string(),
                l.to_string(),
                num(upto(&naive.max, l)),
                num(upto(&naive.mean, l)),
                num(upto(&exact.max, l)),
                num(upto(&exact.mean, l)),
                num(upto(&floor.max, l)),
                num(upto(&floor.mean, l)),
            ]);
            let lf = l as f64;
            pts[0].push((lf, common::log10_floor(upto(&naive.max, l), 1e-9)));
            pts[1].push((lf, common::log10_floor(upto(&exact.max, l), 1e-9)));
            pts[2].push((lf, common::log10_floor(upto(&floor.max, l), 1e-9)));
            pts[3].push((lf, common::log10_floor(upto(&naive.mean, l), 1e-9)));
        }
        let [a, b, c, d] = pts;
        charts.push((
            range,
            common::chart(
                &format!("Positional encoding error, x in {range} (f64 reference)"),
                "L (frequencies; top term sin(2^(L-1) pi x))",
                "log10 of the max abs error over all terms",
                pictures::LegendPosition::UpperLeft,
            )
            .with_series(common::series("naive f32 sin(fl(2^k pi x)), max", a))
            .with_series(common::series("naive f32, mean", d))
            .with_series(common::series("project (exact reduction), max", b))
            .with_series(common::series(
                "f32 rounding of x itself (any f32 method), max",
                c,
            )),
        ));
    }
    let header = [
        "range",
        "L",
        "naive_max",
        "naive_mean",
        "exact_max",
        "exact_mean",
        "input_rounding_max",
        "input_rounding_mean",
    ];
    ctx.csv("pe_error", &header, &rows)?;
    for (range, c) in &charts {
        let name = if range.starts_with("[-1") {
            "pe_error_1"
        } else {
            "pe_error_4"
        };
        ctx.chart(name, c)?;
    }
    let shown: Vec<Vec<String>> = rows
        .iter()
        .filter(|r| ["4", "8", "10", "12", "16", "20", "24"].contains(&r[1].as_str()))
        .map(|r| r[..7].to_vec())
        .collect();
    common::table(&header[..7], &shown);
    Ok(())
}

/// A crop of a photograph as colours `[h * w, 3]` in [0, 1], and its size.
fn load_crop(ctx: &Ctx, size: u32) -> Res<Option<(Vec<f32>, u32, String)>> {
    let Some(path) = ["images/kodim05.png", "images/kodim23.png", "images/fox.jpg"]
        .iter()
        .find_map(|p| ctx.data_path(p))
    else {
        return Ok(None);
    };
    let img = field2d::image::open(&path)?.to_rgb8();
    let (w, h) = img.dimensions();
    let (x0, y0) = ((w.saturating_sub(size)) / 2, (h.saturating_sub(size)) / 2);
    let mut out = Vec::with_capacity((size * size * 3) as usize);
    for v in 0..size {
        for u in 0..size {
            let p = img.get_pixel(x0 + u, y0 + v);
            out.extend(p.0.iter().map(|&c| c as f32 / 255.0));
        }
    }
    let name = format!(
        "{} (centre {size}x{size} crop)",
        path.file_name().unwrap().to_string_lossy()
    );
    Ok(Some((out, size, name)))
}

/// One fit of the 2D field's model to an image (a loop with the field trainer's pieces, so that
/// the encoding's argument reduction can be chosen): returns the PSNR before training, the
/// PSNR on the training pixels and on held-out pixels after `steps`, and whether a step failed.
pub struct Fit2d {
    /// PSNR of the untrained model on the training pixels.
    pub psnr0: f64,
    /// PSNR on the training pixels after training.
    pub train: f64,
    /// PSNR on the held-out pixels after training.
    pub heldout: f64,
    /// Step at which the loss was not finite (the run stopped there).
    pub failed_at: Option<u64>,
    /// Fraction of the output values (all pixels) within 0.005 of 0 or 1 after training.
    pub saturated: f64,
}

/// The image to fit: colours `[size * size, 3]`, with one pixel in `holdout_every` held out.
pub struct Image2d {
    /// Colours `[n, 3]`.
    pub rgb: Vec<f32>,
    /// Side in pixels.
    pub size: u32,
    /// Indices of the training pixels.
    pub train: Vec<usize>,
    /// Indices of the held-out pixels.
    pub heldout: Vec<usize>,
}

impl Image2d {
    /// Splits the pixels at random (seeded): every `holdout_every`-th on average is held out.
    pub fn new(rgb: Vec<f32>, size: u32, holdout_every: u32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut train, mut heldout) = (vec![], vec![]);
        for i in 0..(size * size) as usize {
            if rng.gen_range(0..holdout_every) == 0 {
                heldout.push(i);
            } else {
                train.push(i);
            }
        }
        Image2d {
            rgb,
            size,
            train,
            heldout,
        }
    }

    /// The pixel centre of pixel `i` in [0, 1]^2 (the field's convention).
    fn coord(&self, i: usize) -> [f32; 2] {
        let s = self.size as usize;
        let (u, v) = (i % s, i / s);
        [
            (u as f32 + 0.5) / self.size as f32,
            (v as f32 + 0.5) / self.size as f32,
        ]
    }

    /// Fraction of the model's output values over every pixel within 0.005 of 0 or 1.
    fn saturated(&self, pe: &PositionalEncoding, mlp: &Mlp) -> f64 {
        let n = (self.size * self.size) as usize;
        let coords: Vec<f32> = (0..n).flat_map(|i| self.coord(i)).collect();
        let pred = mlp
            .forward_inference(&pe.encode(&coords).unwrap(), n)
            .unwrap();
        pred.iter()
            .filter(|&&y| !(0.005..=0.995).contains(&y))
            .count() as f64
            / pred.len() as f64
    }

    fn psnr_of(&self, pe: &PositionalEncoding, mlp: &Mlp, idx: &[usize]) -> f64 {
        let coords: Vec<f32> = idx.iter().flat_map(|&i| self.coord(i)).collect();
        let enc = pe.encode(&coords).unwrap();
        let pred = mlp.forward_inference(&enc, idx.len()).unwrap();
        let want: Vec<f32> = idx
            .iter()
            .flat_map(|&i| self.rgb[3 * i..3 * i + 3].to_vec())
            .collect();
        common::psnr(common::mse(&pred, &want))
    }
}

/// Trains `config`'s model (encoding with `reduction`) for `steps` steps on `img`.
pub fn fit_2d(
    img: &Image2d,
    config: &FieldConfig,
    reduction: ArgumentReduction,
    steps: u64,
) -> Res<Fit2d> {
    let pe = PositionalEncoding::new(2, config.freqs)?.with_reduction(reduction);
    let mut mlp = Mlp::new(&config.mlp_config())?;
    let mut adam = Adam::new(AdamConfig::with_lr(config.lr), mlp.num_params())?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    rng.set_stream(1);
    let b = config.batch;
    let (mut coords, mut target) = (vec![0.0f32; 2 * b], vec![0.0f32; 3 * b]);
    let mut enc = vec![0.0f32; b * pe.output_dim()];
    let mut cache = Cache::new();
    let mut grads = mlp.zero_grads();
    let mut grad_out = vec![0.0f32; 3 * b];
    let psnr0 = img.psnr_of(&pe, &mlp, &img.train);
    let mut failed_at = None;
    for step in 1..=steps {
        for r in 0..b {
            let i = img.train[rng.gen_range(0..img.train.len())];
            coords[2 * r..2 * r + 2].copy_from_slice(&img.coord(i));
            target[3 * r..3 * r + 3].copy_from_slice(&img.rgb[3 * i..3 * i + 3]);
        }
        pe.forward(&coords, &mut enc)?;
        let pred = mlp.forward_train(&enc, b, &mut cache)?;
        let loss = mlp::mse_chunk(pred, &target, 3 * b, &mut grad_out)?;
        if !loss.is_finite() {
            failed_at = Some(step);
            break;
        }
        grads.fill(0.0);
        mlp.backward(&mut cache, &grad_out, &mut grads, None)?;
        if grads.iter().any(|g| !g.is_finite()) {
            failed_at = Some(step);
            break;
        }
        adam.step(mlp.params_mut(), &grads)?;
    }
    let ok = mlp.params().iter().all(|p| p.is_finite());
    Ok(Fit2d {
        psnr0,
        train: if ok {
            img.psnr_of(&pe, &mlp, &img.train)
        } else {
            f64::NAN
        },
        heldout: if ok {
            img.psnr_of(&pe, &mlp, &img.heldout)
        } else {
            f64::NAN
        },
        failed_at,
        saturated: if ok { img.saturated(&pe, &mlp) } else { 1.0 },
    })
}

/// The small 2D model of the study: the spec's layout (ReLU MLP, sigmoid, Adam 1e-2) at
/// width 128, 4 layers, 4,096 pixels a step.
pub fn small_2d(freqs: usize) -> FieldConfig {
    FieldConfig::spec()
        .with_freqs(freqs)
        .with_width(128)
        .with_batch(4096)
}

/// The PSNR half of the part.
fn field_psnr(ctx: &Ctx) -> Res {
    let size = ctx.size(128, 48);
    let Some((rgb, size, name)) = load_crop(ctx, size)? else {
        println!(
            "  NERF_DATA_DIR (or ../shared/data) has no images/: the 2D-field PSNR is skipped"
        );
        return Ok(());
    };
    let img = Image2d::new(rgb, size, 10);
    let steps = ctx.size(300, 20);
    let ls: Vec<usize> = ctx.size(vec![4, 8, 10, 12, 16, 20, 24], vec![4, 16]);
    println!(
        "  {name}: {} training / {} held-out pixels, {steps} steps",
        img.train.len(),
        img.heldout.len()
    );
    let seeds: u64 = ctx.size(3, 1);
    let mut rows = Vec::new();
    let mut pts = [vec![], vec![], vec![], vec![]];
    for &l in &ls {
        for (j, (rname, r)) in [
            ("naive_f32", ArgumentReduction::NaiveF32),
            ("exact", ArgumentReduction::Exact),
        ]
        .into_iter()
        .enumerate()
        {
            let (mut tr, mut ho) = (vec![], vec![]);
            for seed in 0..seeds {
                let f = fit_2d(&img, &small_2d(l).with_seed(seed), r, steps)?;
                rows.push(vec![
                    l.to_string(),
                    rname.to_string(),
                    seed.to_string(),
                    num(f.psnr0),
                    num(f.train),
                    num(f.heldout),
                    f.failed_at.map_or("-".into(), |s| s.to_string()),
                ]);
                tr.push(f.train);
                ho.push(f.heldout);
            }
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            pts[j].push((l as f64, mean(&tr)));
            pts[2 + j].push((l as f64, mean(&ho)));
        }
        println!("  L = {l} done at {:.0} s", ctx.elapsed());
    }
    let header = [
        "L",
        "encoding",
        "seed",
        "psnr_init",
        "psnr_train",
        "psnr_heldout",
        "failed_step",
    ];
    ctx.csv("pe_psnr", &header, &rows)?;
    let [a, b, c, d] = pts;
    ctx.chart(
        "pe_psnr",
        &common::chart(
            &format!("2D field PSNR after {steps} steps vs L (mean of {seeds} seeds): {name}"),
            "L (frequencies)",
            "PSNR (dB)",
            pictures::LegendPosition::LowerLeft,
        )
        .with_series(common::series("naive f32, training pixels", a))
        .with_series(common::series("project (exact), training pixels", b))
        .with_series(common::series("naive f32, held-out pixels", c))
        .with_series(common::series("project (exact), held-out pixels", d)),
    )?;
    common::table(&header, &rows);
    Ok(())
}

/// Runs part 1.
pub fn run(ctx: &Ctx) -> Res {
    encoding_errors(ctx)?;
    field_psnr(ctx)
}
