//! The loaders keep each pixel's alpha as the split's transparency `1 - alpha`: bit for bit what
//! the images composited on black and on white give ([`scene::split_transparency`]), whatever
//! background they are composited on, 0 for frames without alpha, none without any alpha.

use std::path::Path;

use scene::{load, split_transparency, Background, Error, LoadOptions, Split};

/// `dir/{name}.png`, 4x4: alpha `(x, y) -> 17 (4 y + x)` (RGBA) or none (RGB), and colours
/// that vary in every channel.
fn png(dir: &Path, name: &str, rgba: bool) {
    let px = |x: u32, y: u32| [(50 * x + 7) as u8, (60 * y + 3) as u8, (13 * (x + y)) as u8];
    let path = dir.join(format!("{name}.png"));
    if rgba {
        image::RgbaImage::from_fn(4, 4, |x, y| {
            let [r, g, b] = px(x, y);
            image::Rgba([r, g, b, (17 * (4 * y + x)) as u8])
        })
        .save(path)
        .unwrap();
    } else {
        image::RgbImage::from_fn(4, 4, |x, y| image::Rgb(px(x, y)))
            .save(path)
            .unwrap();
    }
}

/// A Blender folder (train and val) of 4x4 frames; `rgba[i]` says whether train frame `i` has
/// alpha (val: one RGBA frame).
fn blender(dir: &Path, rgba: &[bool]) {
    let frame = |name: &str, z: usize| {
        format!(
            r#"{{"file_path": "./{name}", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,{}],[0,0,0,1]]}}"#,
            4 + z
        )
    };
    let mut train = Vec::new();
    for (i, &a) in rgba.iter().enumerate() {
        png(dir, &format!("t{i}"), a);
        train.push(frame(&format!("t{i}"), i));
    }
    png(dir, "v0", true);
    for (split, frames) in [("train", train), ("val", vec![frame("v0", 0)])] {
        std::fs::write(
            dir.join(format!("transforms_{split}.json")),
            format!(
                r#"{{"camera_angle_x": 0.7, "frames": [{}]}}"#,
                frames.join(", ")
            ),
        )
        .unwrap();
    }
}

fn on(dir: &Path, background: Background, downscale: u32) -> scene::Dataset {
    let opts = LoadOptions {
        background,
        downscale,
        ..LoadOptions::default()
    };
    load(dir, &opts).unwrap()
}

/// What the transparency of `split` must be: from the same data loaded on black and on white.
fn from_composites(
    dir: &Path,
    downscale: u32,
    split: impl Fn(&scene::Dataset) -> &Split,
) -> Vec<f32> {
    let black = on(dir, Background::Black, downscale);
    let white = on(dir, Background::White, downscale);
    split_transparency(split(&black), split(&white)).unwrap()
}

#[test]
fn transparency_is_that_of_the_composites_on_black_and_white_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    blender(dir.path(), &[true, false, true]);
    for downscale in [1, 2] {
        let want = from_composites(dir.path(), downscale, |d| &d.train);
        let want_val = from_composites(dir.path(), downscale, |d| d.val.as_ref().unwrap());
        for bg in [
            Background::Black,
            Background::White,
            Background::Random,
            Background::Colour([0.2, 0.5, 0.9]),
        ] {
            let d = on(dir.path(), bg, downscale);
            assert_eq!(
                d.train.transparency().unwrap(),
                &want[..],
                "{bg} / {downscale}"
            );
            assert_eq!(
                d.val.as_ref().unwrap().transparency().unwrap(),
                &want_val[..]
            );
        }
        // Frame 1 has no alpha: all opaque; the others' transparency is 1 - alpha.
        let p = 16 / (downscale * downscale) as usize;
        assert!(want[p..2 * p].iter().all(|&t| t == 0.0));
        if downscale == 1 {
            for (i, t) in want[..p].iter().enumerate() {
                let a = (17 * i) as f32 / 255.0;
                assert!((t - (1.0 - a)).abs() < 1e-6, "{t} vs 1 - {a}");
            }
        }
    }
}

#[test]
fn random_is_kept_on_black_with_the_alpha() {
    let dir = tempfile::tempdir().unwrap();
    blender(dir.path(), &[true, true]);
    let (random, black) = (
        on(dir.path(), Background::Random, 1),
        on(dir.path(), Background::Black, 1),
    );
    assert_eq!(random.train.images(), black.train.images());
    assert_eq!(random.background, Background::Random);
    // The training colour on a background bg: c_black + t bg; on white that is the white load.
    let white = on(dir.path(), Background::White, 1);
    let t = random.train.transparency().unwrap();
    for (i, (c, w)) in random
        .train
        .images()
        .iter()
        .zip(white.train.images())
        .enumerate()
    {
        assert!((c + t[i / 3] - w).abs() < 1e-6);
    }
}

#[test]
fn images_without_alpha_keep_none() {
    let dir = tempfile::tempdir().unwrap();
    blender(dir.path(), &[false, false]);
    let d = on(dir.path(), Background::Black, 1);
    assert!(d.train.transparency().is_none());
    // The val frame is RGBA.
    assert!(d.val.unwrap().transparency().is_some());
}

#[test]
fn the_builtin_scene_keeps_one_minus_its_coverage() {
    let opts = scene::ProceduralOptions {
        width: 16,
        height: 16,
        train_views: 3,
        val_views: 1,
        test_views: 0,
        ..Default::default()
    };
    let s = scene::procedural_scene(&opts).unwrap();
    let t = s.dataset.train.transparency().unwrap();
    assert_eq!(t.len(), s.train_coverage.len());
    for (t, a) in t.iter().zip(&s.train_coverage) {
        assert_eq!(*t, 1.0 - a);
    }
}

#[test]
fn a_transparency_must_fit_the_split() {
    let k = camera::Intrinsics::from_focal(2.0, 2, 1).unwrap();
    let split = Split::new(k, vec![camera::Pose::identity()], vec![0.5; 6]).unwrap();
    assert!(split.transparency().is_none());
    assert!(matches!(
        split.clone().with_transparency(vec![0.0; 3]),
        Err(Error::TransparencyLength {
            len: 3,
            expected: 2
        })
    ));
    assert!(matches!(
        split.clone().with_transparency(vec![0.0, 1.5]),
        Err(Error::TransparencyValue { index: 1, .. })
    ));
    let s = split.with_transparency(vec![0.25, 1.0]).unwrap();
    assert_eq!(s.transparency().unwrap(), [0.25, 1.0]);
    let other = Split::new(k, vec![camera::Pose::identity(); 2], vec![0.5; 12]).unwrap();
    assert!(matches!(
        split_transparency(&s, &other),
        Err(Error::SplitsDiffer { .. })
    ));
}

#[test]
fn the_instant_ngp_reader_keeps_it_too() {
    // Without transforms_val.json the frames go through the instant-ngp reader (hold-out).
    let dir = tempfile::tempdir().unwrap();
    blender(dir.path(), &[true, false, true, true]);
    std::fs::remove_file(dir.path().join("transforms_val.json")).unwrap();
    for downscale in [1, 2] {
        let want = from_composites(dir.path(), downscale, |d| &d.train);
        let d = on(dir.path(), Background::Random, downscale);
        assert_eq!(d.train.len(), 3);
        assert_eq!(d.train.transparency().unwrap(), &want[..]);
        assert!(d.val.unwrap().transparency().is_some());
    }
}
