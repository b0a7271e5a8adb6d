//! Loading a DATA argument (a course npz, a Blender folder, an instant-ngp/nerfstudio
//! `transforms.json`), the options that go with it, and evaluating a field on a split.

use std::path::Path;

use anyhow::Result;
use session::data::DataOptions;

/// `--background`: a [`scene::Background`] by name, one of black, white, random (with clap's
/// help per value; `config.json` writes it as that name).
fn background_parser() -> impl clap::builder::TypedValueParser<Value = scene::Background> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new("black").help("Black (the course npz's convention)"),
        PossibleValue::new("white").help("White (the usual Blender convention)"),
        PossibleValue::new("random").help(
            "A random colour per training ray (fast preset; the validation views and renders \
             are on black), composited with each pixel's alpha as the images hold it",
        ),
    ])
    .map(|name| {
        name.parse::<scene::Background>()
            .expect("the possible values are background names")
    })
}

/// Flags that say how to read DATA.
#[derive(clap::Args, Debug, Clone)]
pub struct DataArgs {
    /// Background [--preset fast: random on images with alpha, learned on captures; else black]
    #[arg(long, value_parser = background_parser())]
    pub background: Option<scene::Background>,
    /// Integer downscale factor of the images (area-averaged), e.g. 2 for the 400x400 Blender
    /// lego at the course's 200x200 [default: 1; for real captures (instant-ngp, COLMAP) with
    /// photos over 512 px on the long side, the smallest factor that fits, with a note]
    #[arg(long, value_name = "N")]
    pub downscale: Option<u32>,
    /// Without a validation split, every N-th frame is held out for validation (0: none).
    #[arg(long, value_name = "N", default_value_t = 8)]
    pub holdout_every: usize,
}

impl DataArgs {
    /// The options as given (no `--downscale`: 1), as `--resume` compares them with a run's.
    pub fn options(&self) -> DataOptions {
        DataOptions {
            background: self.background.unwrap_or(scene::Background::Black),
            downscale: self.downscale.unwrap_or(1),
            holdout_every: self.holdout_every,
            learned_background: false,
        }
    }

    /// The options to read `data` with, as `config.json` records them: without `--downscale`,
    /// the working resolution of a large capture is chosen ([`session::data::resolve_downscale`],
    /// its note printed).
    pub fn resolved(&self, data: &Path) -> Result<DataOptions> {
        let (downscale, note) = session::data::resolve_downscale(data, self.downscale)?;
        print_notes(note.as_slice());
        Ok(DataOptions {
            downscale,
            ..self.options()
        })
    }
}

/// Loads `run`'s training data (`data`, or its `config.json`'s path) as it was trained.
pub fn load_for_run(run: &session::data::Run, data: Option<&Path>) -> Result<scene::Dataset> {
    use anyhow::Context;
    load(data.unwrap_or(&run.data.path), &run.data.options).with_context(|| match data {
        None => format!(
            "reading the training data named in {} (give --data if it has moved)",
            run.dir.join(nerf::checkpoint::CONFIG_FILE).display()
        ),
        Some(_) => "reading --data".to_string(),
    })
}

/// Loads DATA ([`session::data::load`]), printing what the loader converted (grayscale,
/// 16-bit, palette or RGBA frames) as `note:` lines on stderr.
pub fn load(path: &Path, options: &DataOptions) -> Result<scene::Dataset> {
    let data = session::data::load(path, options)?;
    print_notes(&data.notes);
    Ok(data)
}

/// Pixel formats other than 8-bit RGB were converted on load: says so on stderr, one `note:`
/// line per kind ([`scene::Dataset::notes`]).
pub fn print_notes(notes: &[String]) {
    for note in notes {
        eprintln!("note: {note}");
    }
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
