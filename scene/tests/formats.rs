//! Frames in pixel formats other than 8-bit RGB are converted (the project's decision: valid
//! pictures are not refused), with the right values and one note per kind; images whose header
//! claims an absurd size, empty files and non-images are refused before decoding.

use std::path::Path;

use image::{DynamicImage as D, ImageBuffer as B, Luma, LumaA, Rgb, Rgba};
use scene::{decode_image_bytes, load_blender, Background, BlenderOptions, Error};
use test_support::png::{png_of, png_raw};

/// A 2x2 palette PNG: red, blue / blue, red.
fn palette_png() -> Vec<u8> {
    test_support::png::palette_png(2, 2, &[[255, 0, 0], [0, 0, 255]], |x, y| {
        ((x + y) % 2) as u8
    })
}

/// A Blender folder whose train split is the one 2x2 frame `bytes`.
fn folder_with(dir: &Path, bytes: &[u8]) {
    std::fs::write(dir.join("f.png"), bytes).unwrap();
    std::fs::write(
        dir.join("transforms_train.json"),
        r#"{"camera_angle_x": 0.7, "frames": [{"file_path": "./f",
            "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}]}"#,
    )
    .unwrap();
}

fn load_on(bytes: &[u8], background: Background) -> scene::Dataset {
    let dir = tempfile::tempdir().unwrap();
    folder_with(dir.path(), bytes);
    let opts = BlenderOptions {
        background,
        ..Default::default()
    };
    load_blender(dir.path(), &opts).unwrap()
}

fn assert_close(got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-6, "got {got:?}, want {want:?}");
    }
}

/// Asserts that the first of `d`'s notes passes `ok`.
fn assert_first_note(d: &scene::Dataset, ok: impl Fn(&str) -> bool) {
    assert!(ok(&d.notes[0]), "{:?}", d.notes);
}

/// Loads the one frame `bytes` on `background` ([`load_on`]), checks its colours against
/// `want` within 1e-6 and returns the dataset (for its notes).
fn load_close(bytes: &[u8], background: Background, want: &[f32]) -> scene::Dataset {
    let d = load_on(bytes, background);
    assert_close(d.train.image(0), want);
    d
}

#[test]
fn sixteen_bit_samples_are_divided_by_65535() {
    let img = D::ImageRgb16(B::from_fn(2, 2, |x, _| Rgb([9000 * x as u16, 65535, 0])));
    // 9000 / 65535 = 0.137331...
    let v = 9000.0 / 65535.0;
    let want = [0., 1., 0., v, 1., 0., 0., 1., 0., v, 1., 0.];
    let d = load_close(&png_of(&img), Background::Black, &want);
    assert_eq!(d.notes.len(), 1);
    assert_first_note(&d, |n| {
        n.ends_with("f.png: converted 16-bit RGB to RGB (samples / 65535)")
    });
}

#[test]
fn palette_indices_are_expanded_to_their_colours() {
    let (r, b) = ([1., 0., 0.], [0., 0., 1.]);
    let d = load_close(&palette_png(), Background::Black, &[r, b, b, r].concat());
    assert_first_note(&d, |n| {
        n.ends_with("converted 8-bit palette RGB to RGB (palette expanded)")
    });
}

#[test]
fn gray_is_copied_to_the_three_channels() {
    let img = D::ImageLuma8(B::from_fn(2, 2, |x, y| Luma([60 * (x + 2 * y) as u8])));
    let g = |k: f32| [60.0 * k / 255.0; 3];
    let want = [g(0.), g(1.), g(2.), g(3.)].concat();
    let d = load_close(&png_of(&img), Background::Black, &want);
    assert_first_note(&d, |n| n.contains("gray copied to R, G and B"));
}

#[test]
fn alpha_is_composited_on_the_chosen_background() {
    // gray 60, alpha 128: on black 60/255 * 128/255; on white that + (1 - 128/255).
    let img = D::ImageLumaA8(B::from_fn(2, 2, |_, _| LumaA([60, 128])));
    let (c, a) = (60.0 / 255.0, 128.0 / 255.0);
    load_close(&png_of(&img), Background::Black, &[c * a; 12]);
    let white = load_close(&png_of(&img), Background::White, &[c * a + 1.0 - a; 12]);
    assert_first_note(&white, |n| {
        n.ends_with("converted 8-bit grayscale+alpha to RGB (gray copied to R, G and B, alpha composited on white)")
    });
    // RGBA: (200, 0, 100) at alpha 51 = 0.2 on white: 0.2 * 200/255 + 0.8 = 0.95686...
    let img = D::ImageRgba8(B::from_fn(2, 2, |_, _| Rgba([200, 0, 100, 51])));
    let a = 51.0 / 255.0;
    let px = [
        a * 200.0 / 255.0 + 1.0 - a,
        1.0 - a,
        a * 100.0 / 255.0 + 1.0 - a,
    ];
    let d = load_close(&png_of(&img), Background::White, &[px; 4].concat());
    assert_first_note(&d, |n| n.contains("converted 8-bit RGBA to RGB"));
}

#[test]
fn eight_bit_rgb_needs_no_note() {
    let img = D::ImageRgb8(B::from_fn(2, 2, |x, _| Rgb([x as u8, 2, 3])));
    assert!(load_on(&png_of(&img), Background::Black).notes.is_empty());
}

#[test]
fn absurd_header_size_is_refused_before_decoding() {
    // 10^6 x 10^6 RGB claimed over 4 bytes of pixel data.
    let png = png_raw(1_000_000, 1_000_000, 2, &[], &[0, 1, 2, 3]);
    let err = decode_image_bytes(&png, Path::new("huge.png")).unwrap_err();
    assert!(
        matches!(
            err,
            Error::ImageTooLarge {
                width: 1_000_000,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        "huge.png: image header claims 1000000x1000000 pixels, more than the limit of 33554432 pixels; refused before decoding"
    );
    // Just above the limit (2^25 + 1 pixels) is refused too; a small one decodes.
    let png = png_raw(8193, 4096, 2, &[], &[0]);
    assert!(matches!(
        decode_image_bytes(&png, Path::new("x.png")),
        Err(Error::ImageTooLarge { .. })
    ));
    assert!(decode_image_bytes(&palette_png(), Path::new("p.png")).is_ok());
}

#[test]
fn empty_text_and_truncated_files_are_refused_by_name() {
    let p = Path::new("frame.png");
    let empty = decode_image_bytes(b"", p).unwrap_err().to_string();
    assert_eq!(
        empty,
        "frame.png: not a PNG or JPEG image: the file is empty (0 bytes)"
    );
    let text = decode_image_bytes(b"hello, world", p)
        .unwrap_err()
        .to_string();
    assert!(
        text.starts_with("frame.png: not a PNG or JPEG image: its first bytes"),
        "{text}"
    );
    let png = palette_png();
    let cut = decode_image_bytes(&png[..png.len() - 20], p).unwrap_err();
    assert!(matches!(cut, Error::Image { .. }), "{cut}");
    assert!(
        cut.to_string()
            .starts_with("frame.png: cannot decode image"),
        "{cut}"
    );
}
