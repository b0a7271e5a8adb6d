//! Loading a DATA argument (a course npz, a Blender folder, an instant-ngp/nerfstudio
//! `transforms.json`), the options that go with it, and evaluating a field on a split.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nerf::{RenderConfig, RenderedImage};
use serde::{Deserialize, Serialize};

/// The colour RGBA images are composited on.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackgroundArg {
    /// Black (the course npz's convention).
    Black,
    /// White (the usual Blender convention).
    White,
    /// A random colour per training ray (fast preset; the validation views and renders are
    /// on black): the images' alpha is recovered from their composites on black and white.
    Random,
}

impl BackgroundArg {
    /// The colour the loaded images are composited on (black for `random`, whose training
    /// colours are drawn per ray from the images composited on black and their transparency).
    pub fn composite_on(self) -> scene::Background {
        match self {
            BackgroundArg::Black | BackgroundArg::Random => scene::Background::Black,
            BackgroundArg::White => scene::Background::White,
        }
    }
}

/// Flags that say how to read DATA.
#[derive(clap::Args, Debug, Clone, Serialize, Deserialize)]
pub struct DataArgs {
    /// Background for RGBA images (Blender and instant-ngp layouts; the npz is black).
    #[arg(long, value_enum, default_value = "black")]
    pub background: BackgroundArg,
    /// Integer downscale factor of the images (area-averaged), e.g. 2 for the 400x400 Blender
    /// lego at the course's 200x200.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub downscale: u32,
    /// Without a validation split, every N-th frame is held out for validation (0: none).
    #[arg(long, value_name = "N", default_value_t = 8)]
    pub holdout_every: usize,
}

impl Default for DataArgs {
    fn default() -> Self {
        DataArgs {
            background: BackgroundArg::Black,
            downscale: 1,
            holdout_every: 8,
        }
    }
}

/// Where a dataset came from, for `config.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DataInfo {
    /// The path as given.
    pub path: PathBuf,
    /// How it was read.
    pub options: DataArgs,
}

/// The DATA name of the built-in procedural scene at its default size; `builtin:procedural:N`
/// gives it at N x N pixels.
pub const BUILTIN: &str = "builtin:procedural";

/// The built-in scene named by a DATA argument (`builtin:procedural[:N]`), if it names it.
pub fn builtin(path: &Path) -> Result<Option<scene::ProceduralScene>> {
    let Some(name) = path.to_str().filter(|s| s.starts_with(BUILTIN)) else {
        return Ok(None);
    };
    let mut options = scene::ProceduralOptions::default();
    match &name[BUILTIN.len()..] {
        "" => {}
        rest => {
            let size: u32 = rest
                .strip_prefix(':')
                .and_then(|n| n.parse().ok())
                .filter(|n| (16..=512).contains(n))
                .with_context(|| {
                    format!("{name}: expected {BUILTIN} or {BUILTIN}:N with N in 16..=512")
                })?;
            options.width = size;
            options.height = size;
        }
    }
    Ok(Some(scene::procedural_scene(&options)?))
}

/// Loads DATA: a `.npz` in the course layout, a folder with `transforms_train.json`
/// (Blender) or `transforms.json` (instant-ngp / nerfstudio), such a JSON file itself, or the
/// built-in scene ([`BUILTIN`]). What the loader converted (grayscale, 16-bit, palette or
/// RGBA frames) is printed as `note:` lines on stderr ([`scene::Dataset::notes`]).
pub fn load(path: &Path, args: &DataArgs) -> Result<scene::Dataset> {
    if let Some(b) = builtin(path)? {
        return Ok(b.dataset);
    }
    let background = args.background.composite_on();
    let options = scene::LoadOptions {
        background,
        downscale: args.downscale,
        max_frames: None,
        holdout_every: args.holdout_every,
    };
    let data = scene::load(path, &options)?;
    // Pixel formats other than 8-bit RGB were converted on load: say so, one line per kind.
    for note in &data.notes {
        eprintln!("note: {note}");
    }
    Ok(data)
}

/// With `--background random`, the transparency `1 - alpha` of every training pixel of `data`
/// (loaded on black by [`load`]): DATA loaded again on white, the difference of the two.
/// `None` for the other backgrounds.
///
/// The built-in scene gives its coverage instead.
///
/// Errors: DATA without alpha (an npz), and the loader's.
pub fn train_transparency(
    path: &Path,
    args: &DataArgs,
    data: &scene::Dataset,
) -> Result<Option<Vec<f32>>> {
    if args.background != BackgroundArg::Random {
        return Ok(None);
    }
    if let Some(b) = builtin(path)? {
        return Ok(Some(b.train_coverage.iter().map(|a| 1.0 - a).collect()));
    }
    let rgba = path.is_dir() || path.extension().is_some_and(|e| e == "json");
    if !rgba {
        anyhow::bail!(
            "--background random needs RGBA images (a Blender or instant-ngp folder); {} has \
             no alpha",
            path.display()
        );
    }
    // The loader itself, not `load`: its conversion notes were printed with the first load.
    let on_white = scene::load(
        path,
        &scene::LoadOptions {
            background: scene::Background::White,
            downscale: args.downscale,
            max_frames: None,
            holdout_every: args.holdout_every,
        },
    )?;
    Ok(Some(nerf::split_transparency(
        &data.train,
        &on_white.train,
    )?))
}

/// The render settings for a dataset: its bounds and background.
pub fn render_for(data: &scene::Dataset, mut render: RenderConfig) -> RenderConfig {
    render.near = data.near;
    render.far = data.far;
    render.background = data.background.rgb();
    render
}

/// One evaluated view.
pub struct ViewEval {
    /// The render.
    pub image: RenderedImage,
    /// PSNR against the ground truth, dB.
    pub psnr: f64,
}

/// Renders view `i` of `split` with `model` and compares it with its image.
pub fn eval_view(model: &nerf::Model, split: &scene::Split, i: usize) -> Result<ViewEval> {
    let rays = nerf::view_rays(split, i)?;
    let image = model
        .render_image_rays(split.width(), split.height(), &rays)
        .with_context(|| format!("rendering view {i}"))?;
    let psnr = metrics::psnr(&image.rays.rgb, split.image(i))?;
    Ok(ViewEval { image, psnr })
}

/// Ground truth | render | depth (normalised over this image), as one captioned strip.
pub fn comparison(truth: &[f32], view: &ViewEval, caption: &str) -> Result<artifacts::RgbImage> {
    let (w, h) = (view.image.width as usize, view.image.height as usize);
    let gt = artifacts::rgb_f32_to_image(truth, w, h)?;
    let render = artifacts::rgb_f32_to_image(&view.image.rays.rgb, w, h)?;
    let depth = depth_image(&view.image, None)?;
    Ok(artifacts::hstack(
        &[gt, render, depth],
        &[
            "ground truth".to_string(),
            format!("{caption}: {:.2} dB", view.psnr),
            "depth".to_string(),
        ],
    )?)
}

/// The depth of a render as an RGB image (near = dark, far = light) over `range`, or over the
/// image's own range of opaque pixels when `None`. Pixels of opacity < 0.5 show as black.
pub fn depth_image(
    image: &RenderedImage,
    range: Option<(f32, f32)>,
) -> Result<artifacts::RgbImage> {
    let d = masked_depth(image);
    let (lo, hi) = range
        .or_else(|| artifacts::finite_range(&d))
        .unwrap_or((0.0, 1.0));
    let hi = if hi > lo { hi } else { lo + 1.0 };
    // Opaque pixels map to [40, 255] so that the nearest is still distinguishable from empty.
    let grey: Vec<f32> = d
        .iter()
        .map(|&v| {
            if v.is_finite() {
                (40.0 + 215.0 * ((v - lo) / (hi - lo)).clamp(0.0, 1.0)) / 255.0
            } else {
                0.0
            }
        })
        .collect();
    let rgb: Vec<f32> = grey.iter().flat_map(|&g| [g, g, g]).collect();
    Ok(artifacts::rgb_f32_to_image(
        &rgb,
        image.width as usize,
        image.height as usize,
    )?)
}

/// Normalised depth where opacity >= 0.5, infinity elsewhere.
pub fn masked_depth(image: &RenderedImage) -> Vec<f32> {
    image
        .rays
        .normalized_depth()
        .iter()
        .zip(&image.rays.opacity)
        .map(|(&d, &a)| if a >= 0.5 { d } else { f32::INFINITY })
        .collect()
}

/// A trained run read back from its directory: the dataset named in `config.json` and the
/// checkpoint (the model of either preset with its render settings, and its step).
pub struct Run {
    /// The run directory as given.
    pub dir: PathBuf,
    /// The dataset of its `config.json`.
    pub data: DataInfo,
    /// Its `checkpoint.safetensors`.
    pub checkpoint: nerf::LoadedModel,
}

/// The part of a run's `config.json` that rendering needs.
#[derive(serde::Deserialize)]
struct RunHeader {
    data: DataInfo,
}

/// Reads a run directory written by `nerf train` (or the checkpoint file itself): a missing
/// directory, a directory without `checkpoint.safetensors` or `config.json`, and a truncated or
/// corrupt checkpoint are errors naming the file.
pub fn load_run(dir_or_file: &Path) -> Result<Run> {
    use nerf::checkpoint;
    if !dir_or_file.exists() {
        anyhow::bail!("{}: no such run directory", dir_or_file.display());
    }
    let ck = checkpoint::checkpoint_path(dir_or_file);
    let dir = if dir_or_file.is_file() {
        dir_or_file
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf()
    } else {
        dir_or_file.to_path_buf()
    };
    if !ck.is_file() {
        anyhow::bail!(
            "{} holds no checkpoint ({} does not exist); expected the directory of a `nerf train` run",
            dir.display(),
            ck.display()
        );
    }
    let cfg_path = dir.join(checkpoint::CONFIG_FILE);
    let text = std::fs::read_to_string(&cfg_path)
        .with_context(|| format!("cannot read {}", cfg_path.display()))?;
    let header: RunHeader = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a `nerf train` config", cfg_path.display()))?;
    let checkpoint = nerf::load_model(&ck)?;
    Ok(Run {
        dir,
        data: header.data,
        checkpoint,
    })
}

/// The rays of every pixel of a novel view: the camera of `split` (intrinsics and lens
/// distortion) placed at `pose`, in image order.
pub fn pose_rays(split: &scene::Split, pose: &camera::Pose) -> Result<camera::Rays> {
    let k = split.intrinsics();
    Ok(match split.distortion() {
        Some(d) => camera::image_rays_distorted(k, d, pose)?,
        None => camera::image_rays(k, pose),
    })
}

/// The world range `(lo, hi)` of the opaque pixels' depth ([`masked_depth`]) over all
/// `images`, for depth pictures normalised over a whole video; `None` when no pixel is opaque.
pub fn depth_range<'a>(images: impl IntoIterator<Item = &'a RenderedImage>) -> Option<(f32, f32)> {
    images
        .into_iter()
        .filter_map(|im| artifacts::finite_range(&masked_depth(im)))
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
}

/// A progress bar over the views of a render or an evaluation: position, views per second,
/// a message (e.g. the last PSNR), ETA. Drawn only when stderr is a terminal.
pub fn views_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let template = format!(
        "{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {what}, {{per_sec}}, ETA {{eta}} {{msg}}"
    );
    let style = indicatif::ProgressStyle::with_template(&template)
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> ");
    indicatif::ProgressBar::with_draw_target(Some(len), indicatif::ProgressDrawTarget::stderr())
        .with_style(style)
}
