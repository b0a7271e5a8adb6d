//! One split of a dataset by name ([`scene::load_split`], [`scene::load_test_split`]) and the
//! rays of a split's camera at a novel pose ([`scene::Split::pose_rays`]), on a small Blender
//! folder.

use std::path::Path;

use camera::{Distortion, Pose};
use scene::{load_split, load_test_split, Error, LoadOptions, SplitKind};

/// An OpenGL camera-to-world of a camera at `(0, 0, z)` looking down -z.
fn gl_at(z: f32) -> String {
    format!("[[1,0,0,0],[0,1,0,0],[0,0,1,{z}],[0,0,0,1]]")
}

/// `dir/transforms_{split}.json` with `n` frames `{split}/r_{i}`, each a 4x2 RGBA PNG whose
/// alpha is 0 in column 0 and 255 elsewhere.
fn split(dir: &Path, split: &str, n: usize) {
    std::fs::create_dir_all(dir.join(split)).unwrap();
    let mut frames = Vec::new();
    for i in 0..n {
        image::RgbaImage::from_fn(4, 2, |x, y| {
            image::Rgba([
                40 * x as u8 + i as u8,
                100 * y as u8,
                200,
                if x == 0 { 0 } else { 255 },
            ])
        })
        .save(dir.join(format!("{split}/r_{i}.png")))
        .unwrap();
        frames.push(format!(
            r#"{{"file_path": "./{split}/r_{i}", "transform_matrix": {}}}"#,
            gl_at(4.0 + i as f32)
        ));
    }
    let json = format!(
        r#"{{"camera_angle_x": 0.7, "frames": [{}]}}"#,
        frames.join(", ")
    );
    std::fs::write(dir.join(format!("transforms_{split}.json")), json).unwrap();
}

fn blender(dir: &Path, with: &[(&str, usize)]) {
    for &(s, n) in with {
        split(dir, s, n);
    }
}

#[test]
fn each_split_loads_by_name() {
    let dir = tempfile::tempdir().unwrap();
    blender(dir.path(), &[("train", 3), ("val", 2), ("test", 4)]);
    let opts = LoadOptions::default();
    let lens: Vec<usize> = [SplitKind::Train, SplitKind::Val, SplitKind::Test]
        .iter()
        .map(|&k| {
            load_split(dir.path(), k, &opts, &mut Vec::new())
                .unwrap()
                .len()
        })
        .collect();
    assert_eq!(lens, [3, 2, 4]);
    // The RGBA frames were converted: train and val say so, test has no notes.
    let mut notes = Vec::new();
    load_split(dir.path(), SplitKind::Train, &opts, &mut notes).unwrap();
    assert!(notes.iter().any(|n| n.contains("RGBA")), "{notes:?}");
    let mut notes = Vec::new();
    load_split(dir.path(), SplitKind::Test, &opts, &mut notes).unwrap();
    assert!(notes.is_empty(), "{notes:?}");
    // The test split by the train json's path too.
    let t = load_test_split(dir.path().join("transforms_train.json"), &opts).unwrap();
    assert_eq!(t.len(), 4);
    assert_eq!(t.poses()[3].origin(), [0.0, 0.0, 7.0]);
    assert_eq!(
        ["train", "val", "test"].map(|s| s.parse::<SplitKind>().unwrap().name()),
        ["train", "val", "test"]
    );
    assert!("tests".parse::<SplitKind>().is_err());
}

#[test]
fn a_split_the_data_lacks_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    blender(dir.path(), &[("train", 3)]);
    let no_holdout = LoadOptions {
        holdout_every: 0,
        ..LoadOptions::default()
    };
    let err = load_split(dir.path(), SplitKind::Val, &no_holdout, &mut Vec::new()).unwrap_err();
    assert!(
        matches!(
            err,
            Error::NoSplit {
                split: SplitKind::Val,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("has no validation split"), "{err}");
    // With the default hold-out, frame 0 is val.
    let val = load_split(
        dir.path(),
        SplitKind::Val,
        &LoadOptions::default(),
        &mut Vec::new(),
    )
    .unwrap();
    assert_eq!(val.len(), 1);
    let err = load_test_split(dir.path(), &no_holdout).unwrap_err();
    assert!(
        matches!(
            err,
            Error::NoSplit {
                split: SplitKind::Test,
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string().contains("has no test split with images"),
        "{err}"
    );
    // A missing dataset is reported as missing, not as lacking a split.
    let err = load_test_split(dir.path().join("nope"), &no_holdout).unwrap_err();
    assert!(matches!(err, Error::UnknownLayout { .. }), "{err}");
}

#[test]
fn pose_rays_are_the_splits_camera_at_the_pose() {
    let dir = tempfile::tempdir().unwrap();
    blender(dir.path(), &[("train", 2), ("val", 1)]);
    let opts = LoadOptions::default();
    let s = load_split(dir.path(), SplitKind::Train, &opts, &mut Vec::new()).unwrap();
    // At a view's own pose: that view's rays.
    assert_eq!(
        s.pose_rays(&s.poses()[1]).unwrap(),
        s.image_rays(1).unwrap()
    );
    // At a novel pose: the pinhole rays of the split's intrinsics there.
    let pose = Pose::look_at([3.0, 0.0, 0.0], [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    assert_eq!(
        s.pose_rays(&pose).unwrap(),
        camera::image_rays(s.intrinsics(), &pose)
    );
    // With a lens distortion, the distorted rays.
    let d = Distortion::new(0.05, 0.0, 0.0, 0.0).unwrap();
    let sd = s.with_distortion(d).unwrap();
    assert_eq!(
        sd.pose_rays(&pose).unwrap(),
        camera::image_rays_distorted(sd.intrinsics(), &d, &pose).unwrap()
    );
}
