//! Bad configs and images are typed errors; grayscale, RGBA and 16-bit images are converted
//! and the conversion is reported.

use field2d::image::{DynamicImage, GrayImage, ImageBuffer, Luma, LumaA, Rgb, RgbImage, Rgba};
use field2d::{rgb8_from_colors, Error, Field2d, FieldConfig, Target, Trainer};

fn what(e: Error) -> &'static str {
    match e {
        Error::InvalidConfig { what, .. } => what,
        other => panic!("not a config error: {other}"),
    }
}

#[test]
fn bad_configs_are_errors_naming_the_value() {
    let spec = FieldConfig::spec();
    assert_eq!(what(spec.with_width(0).validate().unwrap_err()), "width");
    assert_eq!(what(spec.with_depth(0).validate().unwrap_err()), "depth");
    assert_eq!(what(spec.with_batch(0).validate().unwrap_err()), "batch");
    for lr in [0.0, -1e-2, f32::NAN, f32::INFINITY] {
        assert_eq!(what(spec.with_lr(lr).validate().unwrap_err()), "lr");
    }
    let e = spec.with_freqs(31).validate().unwrap_err();
    assert_eq!(e.to_string(), "freqs must be at most 30, got 31");
    assert_eq!(
        spec.with_batch(0).validate().unwrap_err().to_string(),
        "batch must be >= 1, got 0"
    );
    // The constructors check too.
    assert!(Field2d::new(&spec.with_depth(0)).is_err());
    let img = RgbImage::new(4, 4);
    assert!(Trainer::new(&img, spec.with_lr(-1.0)).is_err());
    // Edge values that are fine: L = 0, L = 30, depth 1 (a linear map), width 1, batch 1.
    for ok in [
        spec.with_freqs(0),
        spec.with_freqs(30),
        spec.with_depth(1),
        spec.with_width(1).with_batch(1),
    ] {
        let mut t = Trainer::new(&img, ok).unwrap();
        assert!(t.step().unwrap().loss.is_finite());
    }
    assert_eq!(spec.with_depth(1).widths(), vec![42, 3]);
}

#[test]
fn config_round_trips_through_json() {
    let c = FieldConfig::spec().with_seed(42);
    let json = serde_json::to_string(&c).unwrap();
    assert_eq!(
        json,
        r#"{"freqs":10,"width":256,"depth":4,"lr":0.01,"batch":10000,"seed":42}"#
    );
    assert_eq!(serde_json::from_str::<FieldConfig>(&json).unwrap(), c);
}

#[test]
fn empty_images_are_errors() {
    let e = Target::from_rgb(&RgbImage::new(0, 7)).unwrap_err();
    assert_eq!(
        e,
        Error::EmptyImage {
            width: 0,
            height: 7
        }
    );
    assert!(Trainer::new(&RgbImage::new(5, 0), FieldConfig::spec()).is_err());
    assert!(Target::from_dynamic(&DynamicImage::ImageLuma8(GrayImage::new(0, 0))).is_err());
    assert!(Target::from_data(2, 2, vec![0.5; 11]).is_err());
    assert!(Target::from_data(1, 1, vec![0.5, 1.5, 0.0]).is_err());
    assert!(rgb8_from_colors(2, 1, &[0.0; 5]).is_err());
}

#[test]
fn rgb8_is_taken_as_is_in_unit_range() {
    let img = RgbImage::from_fn(3, 2, |u, v| Rgb([u as u8 * 100, v as u8 * 255, 51]));
    let (t, conv) = Target::from_dynamic(&DynamicImage::ImageRgb8(img.clone())).unwrap();
    assert_eq!(conv, None);
    assert_eq!(t, Target::from_rgb(&img).unwrap());
    // (u, v) = (2, 1): bytes (200, 255, 51) -> (0.784.., 1, 0.2).
    assert_eq!(t.color(2, 1).unwrap(), [200.0 / 255.0, 1.0, 0.2]);
    assert_eq!(t.to_rgb8(), img);
    assert_eq!(rgb8_from_colors(3, 2, t.data()).unwrap(), img);
}

#[test]
fn grayscale_rgba_and_16_bit_are_converted_and_reported() {
    let gray = DynamicImage::ImageLuma8(ImageBuffer::from_pixel(2, 2, Luma([51u8])));
    let (t, c) = Target::from_dynamic(&gray).unwrap();
    let c = c.unwrap();
    assert!(c.gray_expanded() && !c.alpha_dropped() && !c.depth_reduced());
    assert_eq!(
        c.to_string(),
        "converted 8-bit grayscale to 8-bit RGB (gray copied to R, G and B)"
    );
    assert_eq!(t.color(1, 1).unwrap(), [0.2, 0.2, 0.2]);

    let rgba = DynamicImage::ImageRgba8(ImageBuffer::from_pixel(3, 1, Rgba([255u8, 0, 51, 0])));
    let (t, c) = Target::from_dynamic(&rgba).unwrap();
    let c = c.unwrap();
    assert!(c.alpha_dropped() && !c.gray_expanded());
    assert_eq!(
        c.to_string(),
        "converted 8-bit RGBA to 8-bit RGB (alpha dropped)"
    );
    // Alpha 0 is dropped, not composited: the stored colour stays.
    assert_eq!(t.color(2, 0).unwrap(), [1.0, 0.0, 0.2]);

    // 16-bit: 65535 -> 255, 13107 = 0.2 * 65535 -> 51.
    let rgba16 = DynamicImage::ImageRgba16(ImageBuffer::from_pixel(
        2,
        3,
        Rgba([65535u16, 13107, 0, 40000]),
    ));
    let (t, c) = Target::from_dynamic(&rgba16).unwrap();
    let c = c.unwrap();
    assert!(c.alpha_dropped() && c.depth_reduced());
    assert_eq!(
        c.to_string(),
        "converted 16-bit RGBA to 8-bit RGB (alpha dropped)"
    );
    assert_eq!((t.width(), t.height()), (2, 3));
    assert_eq!(t.color(0, 2).unwrap(), [1.0, 0.2, 0.0]);

    let la16 = DynamicImage::ImageLumaA16(ImageBuffer::from_pixel(1, 1, LumaA([0u16, 1])));
    assert_eq!(
        Target::from_dynamic(&la16).unwrap().1.unwrap().to_string(),
        "converted 16-bit grayscale+alpha to 8-bit RGB (gray copied to R, G and B, alpha dropped)"
    );
    let rgb16 = DynamicImage::ImageRgb16(ImageBuffer::from_pixel(1, 1, Rgb([0u16, 1, 2])));
    assert_eq!(
        Target::from_dynamic(&rgb16).unwrap().1.unwrap().to_string(),
        "converted 16-bit RGB to 8-bit RGB"
    );
}
