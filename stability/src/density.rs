//! Part 3: density activation (ReLU, softplus, shifted softplus) and initialisation: how often
//! the spec NeRF collapses (every density 0, no gradient, the render equal to the
//! background) on the built-in scene.
//!
//! Two measurements:
//! - at initialisation only, the full spec model (8 x 256, PE 10/4, 64 samples in [2, 6]) over
//!   many seeds: the fraction of probe samples with a live ReLU density, and the opacity the
//!   three activations render;
//! - training a small spec model (8 x 64 with the skip, PE 10/4, the spec's lr 5e-4) for a
//!   hundred steps per activation x initialisation x seed, and classifying the end state.

use mlp::Adam;
use nerf::{
    DensityActivation, FieldGrads, ModelConfig, NerfConfig, RadianceField, Trainer, Workspace,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use volume::{composite, composite_backward, CompositeGrads, CompositeInput};

use crate::common::{self, num, Ctx, Res};

/// Probe rays: `per_view` pixels drawn at random (seeded) from each of the first `views`
/// training views.
struct Probe {
    origins: Vec<f32>,
    dirs: Vec<f32>,
    target: Vec<f32>,
}

impl Probe {
    fn new(split: &scene::Split, views: usize, per_view: usize) -> Res<Self> {
        let (mut origins, mut dirs, mut target) = (vec![], vec![], vec![]);
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        for v in 0..views.min(split.len()) {
            let r = split.image_rays(v)?;
            let img = split.image(v);
            for _ in 0..per_view {
                let i = rng.gen_range(0..r.len());
                origins.extend_from_slice(&r.origins[3 * i..3 * i + 3]);
                dirs.extend_from_slice(&r.directions[3 * i..3 * i + 3]);
                target.extend_from_slice(&img[3 * i..3 * i + 3]);
            }
        }
        Ok(Probe {
            origins,
            dirs,
            target,
        })
    }

    fn rays(&self) -> usize {
        self.dirs.len() / 3
    }
}

/// What the probe saw.
#[derive(Clone, Copy, Debug)]
struct Diag {
    /// Fraction of probe samples with `sigma > 0`.
    alive: f64,
    /// Largest rendered opacity over the probe rays.
    max_opacity: f64,
    /// Mean rendered opacity.
    mean_opacity: f64,
    /// Norm of the gradient of the probe MSE with respect to the density column of the head
    /// (its weights and bias).
    density_grad: f64,
    /// PSNR of the probe rays against the training colours.
    psnr: f64,
}

impl Diag {
    /// `dead`: every density 0 and no gradient reaches them (the render is the background, and
    /// stays so); `faint`: almost nothing rendered (max opacity < 0.01); else `alive`.
    fn state(&self) -> &'static str {
        if self.alive == 0.0 || (self.max_opacity < 1e-6 && self.density_grad < 1e-12) {
            "dead"
        } else if self.max_opacity < 0.01 {
            "faint"
        } else {
            "alive"
        }
    }
}

/// Midpoint samples of the probe through `field`, composited, with the density-column gradient
/// when `grad` is set.
fn diagnose(field: &RadianceField, cfg: &NerfConfig, probe: &Probe, grad: bool) -> Res<Diag> {
    let s = cfg.render.samples;
    let n = probe.rays();
    let bins = sampling::midpoints(
        n,
        sampling::Bounds::global(cfg.render.near, cfg.render.far),
        s,
    )?;
    let pts = sampling::points(&probe.origins, &probe.dirs, &bins.t, s)?;
    let bg = cfg.render.background.rgb();
    let (sigma, out, density_grad) = if grad {
        let mut ws = Workspace::default();
        field.forward_train(&pts, &probe.dirs, s, &mut ws)?;
        let input = CompositeInput::new(s, ws.sigma(), ws.rgb(), &bins.deltas).with_background(bg);
        let out = composite(&input)?;
        let norm = 2.0 / (3 * n) as f32;
        let d_rgb: Vec<f32> = out
            .rgb
            .iter()
            .zip(&probe.target)
            .map(|(p, y)| norm * (p - y))
            .collect();
        let gi = composite_backward(&input, &CompositeGrads::rgb(&d_rgb))?;
        let mut grads: FieldGrads = field.zero_grads();
        field.backward(&gi.sigmas, &gi.rgbs, &mut ws, &mut grads)?;
        let cols = 1 + field.config().feature;
        let mut g2 = 0.0f64;
        for (net, t) in field.tensors() {
            if net != 1 {
                continue;
            }
            let r = t.range.clone();
            let stride = if t.name.ends_with("weight") {
                cols
            } else {
                r.len()
            };
            for i in (r.start..r.end).step_by(stride) {
                g2 += (grads.head[i] as f64).powi(2);
            }
        }
        (ws.sigma().to_vec(), out, g2.sqrt())
    } else {
        let (sigma, rgb) = field.query(&pts, &probe.dirs, s)?;
        let out =
            composite(&CompositeInput::new(s, &sigma, &rgb, &bins.deltas).with_background(bg))?;
        (sigma, out, f64::NAN)
    };
    let alive = sigma.iter().filter(|&&v| v > 0.0).count() as f64 / sigma.len() as f64;
    let max_opacity = out.opacity.iter().fold(0.0f32, |a, &b| a.max(b)) as f64;
    let mean_opacity =
        out.opacity.iter().map(|&a| a as f64).sum::<f64>() / out.opacity.len() as f64;
    Ok(Diag {
        alive,
        max_opacity,
        mean_opacity,
        density_grad,
        psnr: common::psnr(common::mse(&out.rgb, &probe.target)),
    })
}

/// The initialisations compared.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Init {
    /// PyTorch's `nn.Linear` default (uniform, `1/sqrt(fan_in)`), the project's.
    Default,
    /// Every trunk weight scaled by `sqrt(6)`: He (Kaiming) variance `2 / fan_in`, which keeps
    /// the activations' scale through a ReLU trunk.
    He,
    /// The default with the density bias of the head set to +0.5.
    DensityBias,
}

impl Init {
    fn name(self) -> &'static str {
        match self {
            Init::Default => "default",
            Init::He => "he_trunk",
            Init::DensityBias => "density_bias_0.5",
        }
    }

    fn apply(self, field: &mut RadianceField) {
        let tensors = field.tensors();
        let [trunk, head, _] = field.params_mut();
        match self {
            Init::Default => {}
            Init::He => {
                let k = 6f32.sqrt();
                for (net, t) in &tensors {
                    if *net == 0 && t.name.ends_with("weight") {
                        trunk[t.range.clone()].iter_mut().for_each(|w| *w *= k);
                    }
                }
            }
            Init::DensityBias => {
                for (net, t) in &tensors {
                    if *net == 1 && t.name.ends_with("bias") {
                        head[t.range.start] = 0.5;
                    }
                }
            }
        }
    }
}

fn act_name(a: DensityActivation) -> &'static str {
    match a {
        DensityActivation::Relu => "relu",
        DensityActivation::Softplus => "softplus",
        DensityActivation::ShiftedSoftplus => "shifted_softplus",
    }
}

const ACTS: [DensityActivation; 3] = [
    DensityActivation::Relu,
    DensityActivation::Softplus,
    DensityActivation::ShiftedSoftplus,
];

/// At initialisation only: the full spec model over many seeds. The activation does not
/// change the initial weights, so one query of a softplus field per seed gives the density
/// pre-activations `x = ln(e^sigma - 1)`, from which each activation's densities follow.
fn at_init(ctx: &Ctx, split: &scene::Split) -> Res<Vec<Vec<String>>> {
    let seeds = ctx.size(20u64, 2);
    let probe = Probe::new(split, 2, ctx.size(128, 32))?;
    let mut cfg = NerfConfig::spec();
    cfg.render.near = scene::PROCEDURAL_NEAR;
    cfg.render.far = scene::PROCEDURAL_FAR;
    let s = cfg.render.samples;
    println!(
        "  at init: spec model (8 x 256, PE 10/4), {} probe rays x {s} samples, {seeds} seeds",
        probe.rays()
    );
    let bins = sampling::midpoints(
        probe.rays(),
        sampling::Bounds::global(cfg.render.near, cfg.render.far),
        s,
    )?;
    let pts = sampling::points(&probe.origins, &probe.dirs, &bins.t, s)?;
    let mut rows = vec![];
    for seed in 0..seeds {
        for init in [Init::Default, Init::He] {
            cfg.model = ModelConfig {
                density: DensityActivation::Softplus,
                seed,
                ..ModelConfig::spec()
            };
            let mut f = RadianceField::new(&cfg.model)?;
            init.apply(&mut f);
            let (sp, rgb) = f.query(&pts, &probe.dirs, s)?;
            let pre: Vec<f32> = sp
                .iter()
                .map(|&y| if y > 15.0 { y } else { y.exp_m1().ln() })
                .collect();
            let mut row = vec![seed.to_string(), init.name().to_string()];
            for act in ACTS {
                let sigma: Vec<f32> = pre.iter().map(|&x| act.apply(x)).collect();
                let out = composite(
                    &CompositeInput::new(s, &sigma, &rgb, &bins.deltas)
                        .with_background(cfg.render.background.rgb()),
                )?;
                if act == DensityActivation::Relu {
                    let alive = sigma.iter().filter(|&&v| v > 0.0).count();
                    row.push(num(alive as f64 / sigma.len() as f64));
                }
                let mean =
                    out.opacity.iter().map(|&a| a as f64).sum::<f64>() / out.opacity.len() as f64;
                row.push(num(mean));
            }
            let (lo, hi) = pre
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            row.push(num(lo as f64));
            row.push(num(hi as f64));
            rows.push(row);
        }
    }
    Ok(rows)
}

/// The small spec model trained for `steps` steps.
fn trained(ctx: &Ctx, split: &scene::Split) -> Res<Vec<Vec<String>>> {
    let seeds = ctx.size(5u64, 2);
    let steps = ctx.size(100u64, 5);
    let probe = Probe::new(split, 3, ctx.size(128, 32))?;
    let mut rows = vec![];
    let inits = [Init::Default, Init::He, Init::DensityBias];
    let black = vec![0.0f32; probe.target.len()];
    println!(
        "  the background (black) alone scores {:.2} dB on the {} probe rays",
        common::psnr(common::mse(&black, &probe.target)),
        probe.rays()
    );
    println!(
        "  trained: small spec model (8 x 64, skip 4, PE 10/4), 128 rays x 32 samples a step, lr 5e-4, {steps} steps, {seeds} seeds"
    );
    for act in ACTS {
        for init in inits {
            for seed in 0..seeds {
                let cfg = NerfConfig::small_spec_on_builtin(act, seed, 32, 128);
                let mut field = RadianceField::new(&cfg.model)?;
                init.apply(&mut field);
                let d0 = diagnose(&field, &cfg, &probe, true)?;
                let adams = [0, 1, 2].map(|i| {
                    Adam::new(
                        mlp::AdamConfig::with_lr(cfg.train.lr),
                        field.networks()[i].1.num_params(),
                    )
                    .expect("valid Adam")
                });
                let mut t = Trainer::from_parts(cfg.clone(), field, adams, 0, split)?;
                let mut failed = None;
                for _ in 0..steps {
                    if let Err(e) = t.step() {
                        failed = Some(e.to_string());
                        break;
                    }
                }
                let d1 = diagnose(t.field(), &cfg, &probe, true)?;
                rows.push(vec![
                    act_name(act).into(),
                    init.name().into(),
                    seed.to_string(),
                    num(d0.alive),
                    num(d0.max_opacity),
                    num(d0.mean_opacity),
                    num(d0.density_grad),
                    d0.state().into(),
                    num(d0.psnr),
                    num(d1.alive),
                    num(d1.max_opacity),
                    num(d1.mean_opacity),
                    num(d1.density_grad),
                    d1.state().into(),
                    num(d1.psnr),
                    failed.unwrap_or_else(|| "-".into()),
                ]);
            }
            println!(
                "  {} / {} done at {:.0} s",
                act_name(act),
                init.name(),
                ctx.elapsed()
            );
        }
    }
    Ok(rows)
}

/// Runs part 3.
pub fn run(ctx: &Ctx) -> Res {
    let built = scene::procedural_scene(&scene::ProceduralOptions::default())?;
    let split = &built.dataset.train;
    let init_rows = at_init(ctx, split)?;
    let h0 = [
        "seed",
        "init",
        "relu_alive_fraction",
        "relu_mean_opacity",
        "softplus_mean_opacity",
        "shifted_softplus_mean_opacity",
        "pre_activation_min",
        "pre_activation_max",
    ];
    ctx.csv("density_init_spec", &h0, &init_rows)?;
    let dead = |init: &str| {
        let sel: Vec<_> = init_rows.iter().filter(|r| r[1] == init).collect();
        let d = sel.iter().filter(|r| r[2] == "0").count();
        (d, sel.len())
    };
    for init in ["default", "he_trunk"] {
        let (d, n) = dead(init);
        println!("  spec model at init ({init}): ReLU density dead at every probe sample for {d} of {n} seeds");
    }
    let rows = trained(ctx, split)?;
    let h1 = [
        "activation",
        "init",
        "seed",
        "alive0",
        "max_opacity0",
        "mean_opacity0",
        "density_grad0",
        "state0",
        "psnr0",
        "alive",
        "max_opacity",
        "mean_opacity",
        "density_grad",
        "state",
        "psnr",
        "error",
    ];
    ctx.csv("density_collapse", &h1, &rows)?;
    // Summary: collapses per activation x init, and the mean PSNR reached.
    let mut summary = vec![];
    for act in ACTS.iter() {
        for init in ["default", "he_trunk", "density_bias_0.5"].iter() {
            let sel: Vec<_> = rows
                .iter()
                .filter(|r| r[0] == act_name(*act) && r[1] == *init)
                .collect();
            let dead0 = sel.iter().filter(|r| r[7] == "dead").count();
            let dead1 = sel.iter().filter(|r| r[13] == "dead").count();
            let faint1 = sel.iter().filter(|r| r[13] == "faint").count();
            let mean_psnr = sel
                .iter()
                .map(|r| r[14].parse::<f64>().unwrap_or(f64::NAN))
                .sum::<f64>()
                / sel.len() as f64;
            summary.push(vec![
                act_name(*act).into(),
                init.to_string(),
                sel.len().to_string(),
                dead0.to_string(),
                dead1.to_string(),
                faint1.to_string(),
                num(mean_psnr),
            ]);
        }
    }
    let hs = [
        "activation",
        "init",
        "seeds",
        "dead_at_init",
        "dead_after",
        "faint_after",
        "mean_psnr_after",
    ];
    ctx.csv("density_summary", &hs, &summary)?;
    let mut chart = common::chart(
        "Small spec NeRF, built-in scene: probe PSNR after training, by seed",
        "initialisation: 0 default, 1 He trunk, 2 density bias 0.5 (offset by activation)",
        "probe PSNR (dB); dead runs sit at the background level",
        pictures::LegendPosition::LowerRight,
    );
    for (ai, act) in ACTS.iter().enumerate() {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r[0] == act_name(*act))
            .map(|r| {
                let ii = ["default", "he_trunk", "density_bias_0.5"]
                    .iter()
                    .position(|i| *i == r[1])
                    .unwrap_or(0);
                (
                    ii as f64 + 0.15 * ai as f64,
                    r[14].parse::<f64>().unwrap_or(f64::NAN),
                )
            })
            .collect();
        chart = chart.with_series(pictures::Series::points(act_name(*act), pts));
    }
    ctx.chart("density_collapse", &chart)?;
    common::table(&hs, &summary);
    Ok(())
}
