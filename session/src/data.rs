//! The data a NeRF run trains on, as its `config.json` records it: where it came from and how
//! it was read, the built-in scene, loading, and a trained run read back from its directory.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nerf::RenderConfig;
use serde::{Deserialize, Serialize};

/// How to read a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataOptions {
    /// Background for RGBA images (Blender and instant-ngp layouts; the npz is black).
    pub background: scene::Background,
    /// Integer downscale factor of the images (area-averaged).
    pub downscale: u32,
    /// Without a validation split, every N-th frame is held out for validation (0: none).
    pub holdout_every: usize,
    /// The fast preset learns what lies outside the box
    /// ([`nerf::fast::FastConfig::learned_background`]): chosen for real captures when no
    /// `--background` is given ([`default_fast_background`]); runs recorded before it existed
    /// read as `false`, as they were trained.
    #[serde(default)]
    pub learned_background: bool,
}

impl DataOptions {
    /// How `scene` reads a dataset with these options (every frame).
    pub fn load_options(&self) -> scene::LoadOptions {
        scene::LoadOptions {
            background: self.background,
            downscale: self.downscale,
            max_frames: None,
            holdout_every: self.holdout_every,
        }
    }
}

impl Default for DataOptions {
    fn default() -> Self {
        DataOptions {
            background: scene::Background::Black,
            downscale: 1,
            holdout_every: 8,
            learned_background: false,
        }
    }
}

/// The long side, in pixels, real captures are trained at when no downscale is given: the
/// largest that keeps a 2-core training step's evaluation and a render affordable (the fox's
/// 1080 x 1920 photos give 270 x 480: 130,000 pixels a view, about 2 s to render after 5
/// minutes of training). nerfstudio caps at 1,600 for a GPU.
pub const AUTO_LONG_SIDE: u32 = 512;

/// The downscale factor to read DATA with: `given` when the user gave one; else, for a real
/// capture whose photos are larger than [`AUTO_LONG_SIDE`] on their long side
/// ([`scene::capture_photo_size`]), the smallest factor that brings the long side within it
/// and divides both sides, with a note saying what was chosen and how to override it; else 1.
pub fn resolve_downscale(path: &Path, given: Option<u32>) -> Result<(u32, Option<String>)> {
    if let Some(f) = given {
        return Ok((f, None));
    }
    // The built-in scene's name is no path: capture_photo_size says None for it.
    let Some((w, h)) = scene::capture_photo_size(path)? else {
        return Ok((1, None));
    };
    let long = w.max(h);
    if long <= AUTO_LONG_SIDE {
        return Ok((1, None));
    }
    let first = long.div_ceil(AUTO_LONG_SIDE);
    let Some(f) = (first..=4 * first).find(|f| w % f == 0 && h % f == 0) else {
        let note = format!(
            "{}: the photos are {w}x{h}, larger than {AUTO_LONG_SIDE} px on the long side, but \
             no factor from {first} to {} divides both sides: training at full size (give \
             --downscale N to choose)",
            path.display(),
            4 * first
        );
        return Ok((1, Some(note)));
    };
    let note = format!(
        "{}: the photos are {w}x{h}; training at {}x{} (--downscale {f}, chosen so that the \
         long side is at most {AUTO_LONG_SIDE} px; --downscale 1 trains at full size)",
        path.display(),
        w / f,
        h / f
    );
    Ok((f, Some(note)))
}

/// Where a dataset came from, for `config.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DataInfo {
    /// The path as given.
    pub path: PathBuf,
    /// How it was read.
    pub options: DataOptions,
}

/// The DATA name of the built-in procedural scene at its default size; `builtin:procedural:N`
/// gives it at N x N pixels.
pub const BUILTIN: &str = "builtin:procedural";

/// The built-in scene named by a DATA argument (`builtin:procedural[:N]`), if it names it.
pub fn builtin(path: &Path) -> Result<Option<scene::ProceduralScene>> {
    let Some(name) = builtin_name(path) else {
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

/// DATA as a name of the built-in scene (`builtin:procedural...`), if it is one; the scene is
/// not built.
fn builtin_name(path: &Path) -> Option<&str> {
    path.to_str().filter(|s| s.starts_with(BUILTIN))
}

/// Loads DATA: a `.npz` in the course layout, a folder with `transforms_train.json`
/// (Blender) or `transforms.json` (instant-ngp / nerfstudio), such a JSON file itself, or the
/// built-in scene ([`BUILTIN`]). What the loader converted (grayscale, 16-bit, palette or
/// RGBA frames) is in [`scene::Dataset::notes`], one line per kind.
pub fn load(path: &Path, options: &DataOptions) -> Result<scene::Dataset> {
    if let Some(b) = builtin(path)? {
        return Ok(b.dataset);
    }
    Ok(scene::load(path, &options.load_options())?)
}

/// Sets the background the fast preset trains on when `--background` is not given into
/// `options`, and returns its note: random (each training ray on a colour of its own,
/// [`scene::Background::Random`]) when some training pixel of DATA is transparent; for a real
/// capture whose box comes with the data (instant-ngp's `aabb_scale`, a COLMAP model's points)
/// a learned background ([`DataOptions::learned_background`]); black otherwise (the npz, the
/// built-in scene), with no note. Trained on one colour, a NeRF learns that colour into the
/// object where the two meet (`docs/stability.md`, finding 5: lego trained on black renders
/// 26.8 dB on black and 20.8 on white, on random backgrounds 28.7 and 28.3); a capture's room
/// outside the box, on one colour, is painted as fog inside it (`docs/right-sizing.md`).
/// Evaluations and renders are on black, or on the learned background.
pub fn default_fast_background(
    path: &Path,
    data: &scene::Dataset,
    options: &mut DataOptions,
) -> Option<String> {
    let transparent = builtin_name(path).is_none()
        && data
            .train
            .transparency()
            .is_some_and(|t| t.iter().any(|&a| a > 0.0));
    if !transparent {
        options.background = scene::Background::Black;
        options.learned_background = nerf::fast::is_capture(data);
        return options.learned_background.then(|| {
            format!(
                "{}: a capture whose box comes with the data: the fast preset learns what lies \
                 outside the box as a background that depends on the ray's direction \
                 (learned_background in config.json; --background black or white puts one \
                 colour there instead)",
                path.display()
            )
        });
    }
    let note = format!(
        "{}: the images have transparent pixels, so the fast preset trains on random \
         backgrounds (evaluations and renders on black; --background black or white trains on \
         one colour)",
        path.display()
    );
    options.background = scene::Background::Random;
    Some(note)
}

/// With `--background random`, the transparency `1 - alpha` of every training pixel of `data`
/// (loaded by [`load`], which keeps each pixel's alpha; image files without alpha are opaque).
/// `None` for the other backgrounds.
///
/// The built-in scene gives its coverage instead.
///
/// Errors: DATA without alpha (an npz), and the loader's.
pub fn train_transparency(
    path: &Path,
    options: &DataOptions,
    data: &scene::Dataset,
) -> Result<Option<Vec<f32>>> {
    if !options.background.is_random() {
        return Ok(None);
    }
    if let Some(t) = data.train.transparency() {
        return Ok(Some(t.to_vec()));
    }
    let images = path.is_dir() || path.extension().is_some_and(|e| e == "json");
    if !images {
        anyhow::bail!(
            "--background random needs RGBA images (a Blender or instant-ngp folder); {} has \
             no alpha",
            path.display()
        );
    }
    // Image files without an alpha channel: every pixel is opaque.
    Ok(Some(vec![
        0.0;
        data.train.len() * data.train.pixels_per_image()
    ]))
}

/// The render settings for a dataset: its bounds and background.
pub fn render_for(data: &scene::Dataset, mut render: RenderConfig) -> RenderConfig {
    render.near = data.near;
    render.far = data.far;
    render.background = data.background;
    render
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

#[cfg(test)]
mod tests {
    use super::*;

    fn transforms(dir: &Path, w: u32, h: u32) -> PathBuf {
        let json = serde_json::json!({ "w": w, "h": h, "fl_x": 100.0, "frames": [] });
        std::fs::write(dir.join("transforms.json"), json.to_string()).unwrap();
        dir.to_path_buf()
    }

    #[test]
    fn large_captures_get_a_working_resolution_with_a_note() {
        let dir = tempfile::tempdir().unwrap();
        // The fox: 1080 x 1920 -> 270 x 480.
        let fox = transforms(dir.path(), 1080, 1920);
        let (f, note) = resolve_downscale(&fox, None).unwrap();
        assert_eq!(f, 4);
        let note = note.unwrap();
        assert!(
            note.contains("270x480") && note.contains("--downscale 1"),
            "{note}"
        );
        // What the user gives wins, silently.
        assert_eq!(resolve_downscale(&fox, Some(1)).unwrap(), (1, None));
        // Small enough already.
        transforms(dir.path(), 480, 360);
        assert_eq!(resolve_downscale(dir.path(), None).unwrap(), (1, None));
        // 1000 x 1001: no factor from 2 to 8 divides both sides: full size, said so.
        transforms(dir.path(), 1000, 1001);
        let (f, note) = resolve_downscale(dir.path(), None).unwrap();
        assert!(f == 1 && note.unwrap().contains("no factor"));
        // Synthetic layouts and the built-in scene keep their size.
        let blender = tempfile::tempdir().unwrap();
        std::fs::write(blender.path().join("transforms_train.json"), "{}").unwrap();
        assert_eq!(resolve_downscale(blender.path(), None).unwrap(), (1, None));
        assert_eq!(
            resolve_downscale(Path::new(BUILTIN), None).unwrap(),
            (1, None)
        );
    }

    #[test]
    fn a_capture_given_no_background_learns_one_and_other_data_do_not() {
        use crate::settings::Overrides;
        let built = scene::procedural_scene(&scene::ProceduralOptions {
            width: 8,
            height: 8,
            train_views: 2,
            val_views: 0,
            test_views: 0,
            supersample: 1,
            ..Default::default()
        })
        .unwrap();
        let mut data = built.dataset;
        // Opaque photos: the same views without their coverage (alpha).
        let t = &data.train;
        data.train =
            scene::Split::new(*t.intrinsics(), t.poses().to_vec(), t.images().to_vec()).unwrap();
        // Data with no box of its own (the npz, Blender folders, the built-in scene): black,
        // nothing said.
        let mut options = DataOptions::default();
        let note = default_fast_background(Path::new("scene.npz"), &data, &mut options);
        assert!(note.is_none() && !options.learned_background);
        assert_eq!(options.background, scene::Background::Black);
        // A capture (its box from aabb_scale or the sparse points), opaque: learned, said so.
        data.aabb = Some(camera::Aabb::new([-1.0; 3], [1.0; 3]).unwrap());
        let note = default_fast_background(Path::new("fox"), &data, &mut options).unwrap();
        assert!(options.learned_background, "{note}");
        assert!(
            note.starts_with("fox: ") && note.contains("--background black or white"),
            "{note}"
        );
        // And the trainer it builds has one, with its distortion weight.
        let budget = nerf::fast::TrainingBudget::Steps(10);
        let path = Path::new("fox");
        let (_, config) =
            crate::nerf_run::new_fast_trainer(&Overrides::default(), &data, path, &options, budget)
                .unwrap();
        assert!(config.learned_background);
        assert_eq!(config.distortion, nerf::fast::LEARNED_BACKGROUND_DISTORTION);
        assert_eq!(
            config.grid_cut_ramp,
            nerf::fast::LEARNED_BACKGROUND_GRID_CUT_RAMP
        );
        // As `--background black` leaves it (the options as given): one colour.
        let (_, config) = crate::nerf_run::new_fast_trainer(
            &Overrides::default(),
            &data,
            path,
            &DataOptions::default(),
            budget,
        )
        .unwrap();
        assert!(!config.learned_background);
        assert_eq!(config.distortion, nerf::fast::DISTORTION);
        assert_eq!(config.grid_cut_ramp, 0);
    }
}
