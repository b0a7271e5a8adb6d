//! The embedded font (DejaVu Sans, from the `dejavu` crate) and a small text rasteriser.
//!
//! No system fonts are used anywhere, so a chart or a caption looks the same on every machine.

use std::sync::Once;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use image::RgbImage;

/// DejaVu Sans regular, embedded in the binary.
pub(crate) fn regular() -> FontRef<'static> {
    FontRef::try_from_slice(dejavu::sans::regular()).expect("the embedded DejaVu font is valid")
}

/// Register DejaVu Sans as plotters' "sans-serif" family (once per process).
pub(crate) fn register_plotters_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        use plotters::style::{register_font, FontStyle};
        // The embedded fonts are valid TrueType files; a failure here would be a packaging bug
        // and only disables text, so it is ignored rather than panicking.
        let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Width in pixels of `text` set at `px` pixels per em.
pub(crate) fn text_width(text: &str, px: f32) -> f32 {
    let font = regular();
    let scaled = font.as_scaled(PxScale::from(px));
    let mut width = 0.0;
    let mut prev = None;
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            width += scaled.kern(p, id);
        }
        width += scaled.h_advance(id);
        prev = Some(id);
    }
    width
}

/// Draw `text` with its top-left corner at (`x`, `y`) at `px` pixels per em, blending
/// `colour` over the image by glyph coverage. Pixels outside the image are skipped.
pub(crate) fn draw_text(img: &mut RgbImage, x: f32, y: f32, text: &str, px: f32, colour: [u8; 3]) {
    let font = regular();
    let scaled = font.as_scaled(PxScale::from(px));
    let baseline = y + scaled.ascent();
    let mut caret = x;
    let mut prev = None;
    let (w, h) = img.dimensions();
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            caret += scaled.kern(p, id);
        }
        let glyph = id.with_scale_and_position(px, ab_glyph::point(caret, baseline));
        caret += scaled.h_advance(id);
        prev = Some(id);
        if let Some(outline) = font.outline_glyph(glyph) {
            let bounds = outline.px_bounds();
            outline.draw(|gx, gy, coverage| {
                let px_x = bounds.min.x as i64 + gx as i64;
                let px_y = bounds.min.y as i64 + gy as i64;
                if px_x < 0 || px_y < 0 || px_x >= w as i64 || px_y >= h as i64 {
                    return;
                }
                let a = coverage.clamp(0.0, 1.0);
                let p = img.get_pixel_mut(px_x as u32, px_y as u32);
                for k in 0..3 {
                    let v = p[k] as f32 * (1.0 - a) + colour[k] as f32 * a;
                    p[k] = v.round() as u8;
                }
            });
        }
    }
}

/// Height in pixels of one line of text at `px` pixels per em (ascent - descent).
pub(crate) fn line_height(px: f32) -> f32 {
    let font = regular();
    let scaled = font.as_scaled(PxScale::from(px));
    scaled.ascent() - scaled.descent()
}
