//! Part 4: volume rendering with extreme densities and many samples (transmittance
//! underflow), zero sample spacing, and the saturation of the colour sigmoid.
//!
//! For optical thickness per sample `tau = sigma * delta` from 1e-8 to 1e30 (and an
//! overflowing product), rays of 64 and 10,000 samples are composited by `volume` and by its
//! `f64` reference (`volume::reference`): outputs finite, weights in [0, 1] summing to at most
//! 1, gradients finite, and the error of each against the reference.

use mlp::Activation;
use test_support::rays::ThickRay;
use volume::{
    composite, composite_backward, reference, render_weight_from_density, CompositeGrads,
    CompositeInput,
};

use crate::common::{self, num, Ctx, Res};

/// One ray's measurements.
struct RayCheck {
    finite: bool,
    weights_in_unit: bool,
    weight_sum_minus_one: f64,
    colour_err: f64,
    opacity_err: f64,
    weight_err: f64,
    /// Largest `|g - g_ref|` over `dL/dsigma`, relative to the largest `|g_ref|` of the ray
    /// (floored at 1e-30).
    grad_rel_err: f64,
    /// The same for `dL/dc` (absolute: those are weights times `g`).
    grad_rgb_err: f64,
}

/// A ray of `n` samples with per-sample thickness `tau * f_i` (`f_i` in [0, 2], every 7th
/// sample 0), spacing `delta_i` around `4 / n`, random colours; checked against the reference.
fn check_ray(tau: f64, n: usize, seed: u64) -> Res<RayCheck> {
    let ThickRay {
        sigmas,
        deltas,
        rgbs,
        t,
        ..
    } = ThickRay::new(tau, n, seed);
    let input = CompositeInput::new(n, &sigmas, &rgbs, &deltas)
        .with_t(&t)
        .with_background([0.2, 0.5, 0.9]);
    let out = composite(&input)?;
    let want = reference::composite(&input)?;
    let w = render_weight_from_density(&sigmas, &deltas, n)?;
    let (_, _, w_ref, _) = reference::render_weight_from_density(&sigmas, &deltas, n)?;
    let g = [0.7f32, -0.4, 0.25];
    let gi = composite_backward(&input, &CompositeGrads::rgb(&g))?;
    let gi_ref = reference::composite_backward(&input, &CompositeGrads::rgb(&g))?;
    let max_diff = |a: &[f32], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| (x as f64 - y).abs())
            .fold(0.0, f64::max)
    };
    let finite = out.rgb.iter().chain(&out.opacity).all(|v| v.is_finite())
        && out
            .depth
            .as_ref()
            .is_some_and(|d| d.iter().all(|v| v.is_finite()))
        && gi.sigmas.iter().chain(&gi.rgbs).all(|v| v.is_finite());
    let sum: f64 = w.weights.iter().map(|&x| x as f64).sum();
    let g_scale = gi_ref.sigmas.iter().map(|v| v.abs()).fold(0.0, f64::max);
    Ok(RayCheck {
        finite,
        weights_in_unit: w.weights.iter().all(|x| (0.0..=1.0).contains(x)),
        weight_sum_minus_one: sum - 1.0,
        colour_err: max_diff(&out.rgb, &want.rgb),
        opacity_err: max_diff(&out.opacity, &want.opacity),
        weight_err: max_diff(&w.weights, &w_ref),
        // Relative to the ray's largest reference gradient, floored at 1e-30: beyond that the
        // whole gradient lies below f32's normal range (tau >= 100 here) and f32 rounds it to 0.
        grad_rel_err: max_diff(&gi.sigmas, &gi_ref.sigmas) / g_scale.max(1e-30),
        grad_rgb_err: max_diff(&gi.rgbs, &gi_ref.rgbs),
    })
}

fn extremes(ctx: &Ctx) -> Res {
    let taus: Vec<f64> = (-8..=30).map(|e| 10f64.powi(e)).collect();
    let lens: Vec<usize> = ctx.size(vec![64, 10_000], vec![64, 1000]);
    let mut rows = vec![];
    let mut pts: Vec<Vec<(f64, f64)>> = vec![vec![]; 2 * lens.len()];
    for (li, &n) in lens.iter().enumerate() {
        for &tau in &taus {
            let c = check_ray(tau, n, 5)?;
            let err = c.colour_err.max(c.opacity_err).max(c.weight_err);
            rows.push(vec![
                n.to_string(),
                num(tau),
                c.finite.to_string(),
                c.weights_in_unit.to_string(),
                num(c.weight_sum_minus_one),
                num(c.colour_err),
                num(c.opacity_err),
                num(c.weight_err),
                num(c.grad_rel_err),
                num(c.grad_rgb_err),
            ]);
            pts[2 * li].push((tau, common::log10_floor(err, 1e-12)));
            pts[2 * li + 1].push((tau, common::log10_floor(c.grad_rel_err, 1e-12)));
        }
        println!("  {n} samples a ray done at {:.0} s", ctx.elapsed());
    }
    let header = [
        "samples",
        "sigma_delta",
        "finite",
        "weights_in_0_1",
        "weight_sum_minus_1",
        "colour_err",
        "opacity_err",
        "weight_err",
        "grad_sigma_rel_err",
        "grad_rgb_err",
    ];
    ctx.csv("volume_extremes", &header, &rows)?;
    let mut chart = common::chart(
        "Compositing error against the f64 reference vs per-sample optical thickness",
        "sigma * delta per sample (times a factor in [0, 2])",
        "log10 max abs error (1e-12 floor)",
        pictures::LegendPosition::UpperRight,
    )
    .with_x_log(true);
    for (li, &n) in lens.iter().enumerate() {
        chart = chart
            .with_series(common::series(
                &format!("{n} samples: colour, opacity, weights"),
                pts[2 * li].clone(),
            ))
            .with_series(common::series(
                &format!("{n} samples: dL/dsigma (relative to its max)"),
                pts[2 * li + 1].clone(),
            ));
    }
    ctx.chart("volume_extremes", &chart)?;
    let shown: Vec<Vec<String>> = rows
        .iter()
        .filter(|r| {
            [
                "1.000e-8", "1.000e-4", "0.100", "1.000", "10.000", "1.000e5", "1.000e30",
            ]
            .contains(&r[1].as_str())
        })
        .cloned()
        .collect();
    common::table(&header, &shown);
    Ok(())
}

/// Edge cases: zero spacing, an overflowing product, non-finite densities.
fn edge_cases(ctx: &Ctx) -> Res {
    let mut rows = vec![];
    let bg = [0.2f32, 0.5, 0.9];
    let n = 8;
    let rgbs = vec![0.6f32; 3 * n];
    let g = [1.0f32, 1.0, 1.0];
    let mut case = |name: &str, sigmas: Vec<f32>, deltas: Vec<f32>| -> Res {
        let input = CompositeInput::new(n, &sigmas, &rgbs, &deltas).with_background(bg);
        let row = match (
            composite(&input),
            composite_backward(&input, &CompositeGrads::rgb(&g)),
        ) {
            (Ok(o), Ok(gi)) => vec![
                name.to_string(),
                "ok".into(),
                format!("{:.6} {:.6} {:.6}", o.rgb[0], o.rgb[1], o.rgb[2]),
                num(o.opacity[0] as f64),
                gi.sigmas
                    .iter()
                    .chain(&gi.rgbs)
                    .all(|v| v.is_finite())
                    .to_string(),
                num(gi.sigmas.iter().map(|v| v.abs() as f64).fold(0.0, f64::max)),
            ],
            (Err(e), _) | (_, Err(e)) => vec![
                name.to_string(),
                format!("error: {e}"),
                "-".into(),
                "-".into(),
                "-".into(),
                "-".into(),
            ],
        };
        rows.push(row);
        Ok(())
    };
    case("delta = 0, sigma = 0", vec![0.0; n], vec![0.0; n])?;
    case("delta = 0, sigma = 1", vec![1.0; n], vec![0.0; n])?;
    case("delta = 0, sigma = 1e30", vec![1e30; n], vec![0.0; n])?;
    case(
        "delta alternately 0 and 0.5, sigma = 1e30",
        vec![1e30; n],
        (0..n).map(|i| if i % 2 == 0 { 0.0 } else { 0.5 }).collect(),
    )?;
    case(
        "sigma * delta overflows (3e38 * 2)",
        vec![3e38; n],
        vec![2.0; n],
    )?;
    case("sigma = inf", vec![f32::INFINITY; n], vec![0.5; n])?;
    case("sigma = NaN", vec![f32::NAN; n], vec![0.5; n])?;
    case("delta = -0.5", vec![1.0; n], vec![-0.5; n])?;
    let header = [
        "case",
        "result",
        "rgb",
        "opacity",
        "grads_finite",
        "max_abs_dL_dsigma",
    ];
    ctx.csv("volume_edge_cases", &header, &rows)?;
    common::table(&header, &rows);
    Ok(())
}

/// The colour sigmoid: `y = sigmoid(z)` and `y' = y (1 - y)` (from the output, as the MLP's
/// backward computes it) against `f64`.
fn sigmoid(ctx: &Ctx) -> Res {
    let mut rows = vec![];
    let (mut p_y, mut p_d, mut p_true) = (vec![], vec![], vec![]);
    let mut first_zero: Option<f64> = None;
    let mut z = -120.0f64;
    while z <= 120.0 + 1e-9 {
        let zf = z as f32;
        let y = Activation::Sigmoid.apply(zf);
        let d = Activation::Sigmoid.derivative_from_output(y);
        let z64 = zf as f64;
        let y_ref = 1.0 / (1.0 + (-z64).exp());
        let d_ref = y_ref * (1.0 - y_ref);
        let d_rel = if d_ref > 0.0 {
            (d as f64 - d_ref).abs() / d_ref
        } else {
            0.0
        };
        if d == 0.0 && z > 0.0 && first_zero.is_none() {
            first_zero = Some(z);
        }
        rows.push(vec![
            format!("{z:.2}"),
            num(y as f64),
            num((y as f64 - y_ref).abs()),
            num(d as f64),
            num(d_ref),
            num(d_rel),
        ]);
        p_y.push((
            z,
            common::log10_floor((y as f64 - y_ref).abs() / y_ref, 1e-12),
        ));
        p_d.push((z, common::log10_floor(d_rel, 1e-12)));
        p_true.push((z, common::log10_floor(d_ref, 1e-60)));
        z += 0.25;
    }
    let header = [
        "z",
        "sigmoid",
        "sigmoid_abs_err",
        "derivative",
        "derivative_f64",
        "derivative_rel_err",
    ];
    ctx.csv("sigmoid_saturation", &header, &rows)?;
    ctx.chart(
        "sigmoid_saturation",
        &common::chart(
            "Colour sigmoid in f32: relative errors of y and of y' = y(1 - y) against f64",
            "pre-activation z",
            "log10 (1e-12 floor); the true y' for scale",
            pictures::LegendPosition::LowerLeft,
        )
        .with_series(common::series("relative error of y", p_y))
        .with_series(common::series("relative error of y' (from y)", p_d))
        .with_series(common::series("log10 of the true y'", p_true)),
    )?;
    println!(
        "  sigmoid: y' = y (1 - y) is exactly 0 from z = {} on (true y' there: {:.2e}); y' = 0 for z <= {}",
        first_zero.map_or("-".into(), |z| format!("{z:.2}")),
        first_zero.map_or(0.0, |z| {
            let y: f64 = 1.0 / (1.0 + (-z).exp());
            y * (1.0 - y)
        }),
        rows.iter()
            .filter(|r| r[3] == "0" && r[0].starts_with('-'))
            .map(|r| r[0].clone())
            .next_back()
            .unwrap_or_else(|| "-".into()),
    );
    let _ = ctx;
    Ok(())
}

/// Runs part 4.
pub fn run(ctx: &Ctx) -> Res {
    extremes(ctx)?;
    edge_cases(ctx)?;
    sigmoid(ctx)
}
