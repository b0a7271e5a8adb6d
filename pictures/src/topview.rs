//! A [`Geometry`] seen from above: orthographic projection onto the x-y plane (z up), drawn into
//! an 8-bit image with a scale bar and axis arrows, so a person can check camera placement.

use image::{Rgb, RgbImage};

use formats::{Error, Geometry, Result};

use crate::font;

/// The canvas colour of a [`TopView`], the picture's own background (the text and scale bar
/// take the opposite colour).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Canvas {
    /// White, black text.
    #[default]
    White,
    /// Near-black (`[24, 24, 24]`), light grey text: for light-coloured geometry.
    Dark,
}

impl Canvas {
    fn colours(self) -> ([u8; 3], [u8; 3]) {
        match self {
            Canvas::White => ([255, 255, 255], [0, 0, 0]),
            Canvas::Dark => ([24, 24, 24], [230, 230, 230]),
        }
    }
}

/// How to draw a top view. [`TopView::default`]: 800 x 800 pixels, a 40-pixel margin, white
/// canvas, points 3 x 3 pixels (`point_radius` 1), labels on.
///
/// The view looks down the -z axis: world +x is to the right and world +y is up in the picture;
/// z only decides what is drawn on top (higher z last, as seen from above). The x-y bounds of
/// all the geometry are fitted inside the margin with one scale for both axes, centred.
///
/// ```
/// use formats::Geometry;
/// use pictures::TopView;
/// let mut g = Geometry::new();
/// g.add_point([-1.0, -1.0, 0.0], [255, 0, 0]);
/// g.add_point([1.0, 1.0, 0.0], [0, 0, 255]);
/// let view = TopView { width: 100, height: 100, margin: 10, point_radius: 0, labels: false, ..TopView::default() };
/// let img = view.render(&g).unwrap();
/// // the fit maps [-1, 1] onto pixel centres 10.5 ..= 89.5: (1, 1) lands in pixel (89, 10)
/// assert_eq!(img.get_pixel(89, 10).0, [0, 0, 255]);
/// assert_eq!(img.get_pixel(10, 89).0, [255, 0, 0]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TopView {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Empty border on every side, in pixels (the labels are drawn in it).
    pub margin: u32,
    /// The canvas colour.
    pub canvas: Canvas,
    /// Points are drawn as discs of this radius in pixels (0: one pixel).
    pub point_radius: u32,
    /// Draw a title line, a scale bar (bottom left) and x / y arrows (bottom right).
    pub labels: bool,
    /// The title line (top left) when `labels` is on; `None` gives "top view (z up)".
    pub title: Option<String>,
}

impl Default for TopView {
    fn default() -> Self {
        TopView {
            width: 800,
            height: 800,
            margin: 40,
            canvas: Canvas::White,
            point_radius: 1,
            labels: true,
            title: None,
        }
    }
}

/// The world-to-picture map a [`TopView`] fitted: `px = width / 2 + (x - centre[0]) * scale`,
/// `py = height / 2 - (y - centre[1]) * scale` in continuous pixel coordinates (pixel `(i, j)`
/// covers `[i, i + 1) x [j, j + 1)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopProjection {
    /// World (x, y) at the picture's centre: the middle of the geometry's x-y bounds.
    pub centre: [f32; 2],
    /// Pixels per world unit.
    pub scale: f32,
    /// Picture width in pixels.
    pub width: u32,
    /// Picture height in pixels.
    pub height: u32,
}

impl TopProjection {
    /// Continuous pixel coordinates `(px, py)` of a world point (z is dropped).
    pub fn project(&self, p: [f32; 3]) -> [f32; 2] {
        [
            self.width as f32 / 2.0 + (p[0] - self.centre[0]) * self.scale,
            self.height as f32 / 2.0 - (p[1] - self.centre[1]) * self.scale,
        ]
    }

    /// The pixel `(column, row)` a world point falls in, `None` outside the picture.
    pub fn pixel(&self, p: [f32; 3]) -> Option<(u32, u32)> {
        let [x, y] = self.project(p);
        let (i, j) = (x.floor(), y.floor());
        (i >= 0.0 && j >= 0.0 && i < self.width as f32 && j < self.height as f32)
            .then_some((i as u32, j as u32))
    }
}

/// Text size of the labels in pixels per em.
const LABEL_PX: f32 = 12.0;

impl TopView {
    /// Fit the geometry's x-y bounds into the picture: the bounds' extremes land on the centres
    /// of the first and last pixels inside the margin, so
    /// `scale = min((width - 2 margin - 1) / span_x, (height - 2 margin - 1) / span_y)`
    /// (a zero span is left out; a single point gets a span of 1).
    ///
    /// Errors: empty geometry, a non-finite position, a margin that leaves less than 2 pixels.
    pub fn fit(&self, geometry: &Geometry) -> Result<TopProjection> {
        geometry.check_all_finite()?;
        let (lo, hi) = geometry
            .bounds()
            .ok_or_else(|| Error::input("the geometry is empty: nothing to draw"))?;
        let inner = |size: u32| size as i64 - 2 * self.margin as i64 - 1;
        let (iw, ih) = (inner(self.width), inner(self.height));
        if iw < 1 || ih < 1 {
            return Err(Error::input(format!(
                "a {}x{} picture with a margin of {} leaves no room to draw",
                self.width, self.height, self.margin
            )));
        }
        let ratio = |room: i64, span: f32| {
            if span > 0.0 {
                room as f32 / span
            } else {
                f32::INFINITY
            }
        };
        let mut scale = ratio(iw, hi[0] - lo[0]).min(ratio(ih, hi[1] - lo[1]));
        if !scale.is_finite() {
            scale = iw.min(ih) as f32;
        }
        Ok(TopProjection {
            centre: [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])],
            scale,
            width: self.width,
            height: self.height,
        })
    }

    /// Draw the geometry: segments as 1-pixel lines, points as discs, everything in order of
    /// height (a segment's height is its midpoint's z) so that what is higher covers what is
    /// lower; then, when `labels` is on, the title, scale bar and axis arrows.
    ///
    /// Errors: as [`fit`](Self::fit).
    pub fn render(&self, geometry: &Geometry) -> Result<RgbImage> {
        let proj = self.fit(geometry)?;
        let (background, ink) = self.canvas.colours();
        let mut img = RgbImage::from_pixel(self.width, self.height, Rgb(background));
        enum Item {
            Point(usize),
            Segment(usize),
        }
        let mut items: Vec<(f32, Item)> = geometry
            .segments
            .iter()
            .enumerate()
            .map(|(i, s)| (0.5 * (s.0[2] + s.1[2]), Item::Segment(i)))
            .chain(
                geometry
                    .points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (p.0[2], Item::Point(i))),
            )
            .collect();
        items.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, item) in items {
            match item {
                Item::Segment(i) => {
                    let (a, b, c) = geometry.segments[i];
                    draw_line(&mut img, proj.project(a), proj.project(b), c);
                }
                Item::Point(i) => {
                    let (p, c) = geometry.points[i];
                    draw_disc(&mut img, proj.project(p), self.point_radius, c);
                }
            }
        }
        if self.labels {
            self.draw_labels(&mut img, &proj, ink);
        }
        Ok(img)
    }

    fn draw_labels(&self, img: &mut RgbImage, proj: &TopProjection, ink: [u8; 3]) {
        let (w, h) = (self.width as f32, self.height as f32);
        let m = self.margin as f32;
        let title = self.title.as_deref().unwrap_or("top view (z up)");
        font::draw_text(img, 4.0, 2.0, title, LABEL_PX, ink);
        let text_h = font::line_height(LABEL_PX);
        // Scale bar: a 1-2-5 length near a fifth of the drawing's width, bottom left.
        let length = nice_length(0.2 * (w - 2.0 * m).max(1.0) / proj.scale);
        let bar = length * proj.scale;
        let y = h - 6.0;
        let x0 = m.max(4.0);
        draw_line(img, [x0, y], [x0 + bar, y], ink);
        for x in [x0, x0 + bar] {
            draw_line(img, [x, y - 4.0], [x, y + 1.0], ink);
        }
        let label = format_length(length);
        font::draw_text(img, x0 + bar + 4.0, y - text_h + 2.0, &label, LABEL_PX, ink);
        // Axis arrows, bottom right: +x to the right, +y up.
        let arrow = 24.0;
        let (ox, oy) = (w - arrow - 14.0, h - 8.0);
        draw_line(img, [ox, oy], [ox + arrow, oy], ink);
        draw_line(img, [ox + arrow, oy], [ox + arrow - 4.0, oy - 3.0], ink);
        draw_line(img, [ox + arrow, oy], [ox + arrow - 4.0, oy + 3.0], ink);
        font::draw_text(img, ox + arrow + 2.0, oy - text_h / 2.0, "x", LABEL_PX, ink);
        draw_line(img, [ox, oy], [ox, oy - arrow], ink);
        draw_line(img, [ox, oy - arrow], [ox - 3.0, oy - arrow + 4.0], ink);
        draw_line(img, [ox, oy - arrow], [ox + 3.0, oy - arrow + 4.0], ink);
        font::draw_text(img, ox + 3.0, oy - arrow - text_h + 2.0, "y", LABEL_PX, ink);
    }
}

/// The largest of 1, 2, 5 times a power of ten that is at most `target` (> 0).
fn nice_length(target: f32) -> f32 {
    let power = 10f32.powf(target.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * power)
        .find(|&l| l <= target * 1.0001)
        .unwrap_or(power)
}

/// `length` with as many decimals as its power of ten needs ("0.05", "2", "500").
fn format_length(length: f32) -> String {
    let decimals = (-length.log10().floor()).max(0.0) as usize;
    format!("{length:.decimals$}")
}

fn put(img: &mut RgbImage, x: i64, y: i64, colour: [u8; 3]) {
    if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
        img.put_pixel(x as u32, y as u32, Rgb(colour));
    }
}

/// A 1-pixel line between two continuous pixel positions (one sample per pixel step).
fn draw_line(img: &mut RgbImage, a: [f32; 2], b: [f32; 2], colour: [u8; 3]) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    // Clip absurdly long lines (far-away geometry is fitted, so this only guards the labels).
    let steps = dx.abs().max(dy.abs()).ceil().min(1e6) as i64;
    for s in 0..=steps {
        let t = if steps == 0 {
            0.0
        } else {
            s as f32 / steps as f32
        };
        let (x, y) = (a[0] + t * dx, a[1] + t * dy);
        put(img, x.floor() as i64, y.floor() as i64, colour);
    }
}

/// A filled disc of `radius` pixels around the pixel that holds `centre`.
fn draw_disc(img: &mut RgbImage, centre: [f32; 2], radius: u32, colour: [u8; 3]) {
    let (cx, cy) = (centre[0].floor() as i64, centre[1].floor() as i64);
    let r = radius as i64;
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r + r {
                put(img, cx + dx, cy + dy, colour);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_lengths_are_one_two_five() {
        assert_eq!(nice_length(0.7), 0.5);
        assert_eq!(nice_length(3.0), 2.0);
        assert_eq!(nice_length(1.0), 1.0);
        assert_eq!(nice_length(99.0), 50.0);
        assert_eq!(format_length(0.05), "0.05");
        assert_eq!(format_length(2.0), "2");
        assert_eq!(format_length(500.0), "500");
    }
}
