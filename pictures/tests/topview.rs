//! Top views: the fitted projection puts points in the expected pixels, y is up, higher z
//! covers lower z, and labels stay in the margin.

use formats::Geometry;
use pictures::*;

const BG: [u8; 3] = [255, 255, 255];

fn plain(width: u32, height: u32, margin: u32) -> TopView {
    TopView {
        width,
        height,
        margin,
        point_radius: 0,
        labels: false,
        ..TopView::default()
    }
}

#[test]
fn points_land_in_the_expected_pixels() {
    // bounds x, y in [-1, 1]; 100 x 100, margin 10: scale = (100 - 20 - 1) / 2 = 39.5 px per
    // unit around the centre (50, 50). (1, 1) -> (50 + 39.5, 50 - 39.5) = (89.5, 10.5): pixel
    // (89, 10); (-1, -1) -> pixel (10, 89); (0.5, 0) -> (69.75, 50): pixel (69, 50).
    let mut g = Geometry::new();
    g.add_point([-1.0, -1.0, 0.0], [255, 0, 0]);
    g.add_point([1.0, 1.0, 0.0], [0, 0, 255]);
    g.add_point([0.5, 0.0, 0.0], [0, 200, 0]);
    let view = plain(100, 100, 10);
    let proj = view.fit(&g).unwrap();
    assert_eq!(proj.scale, 39.5);
    assert_eq!(proj.centre, [0.0, 0.0]);
    assert_eq!(proj.pixel([0.5, 0.0, 0.0]), Some((69, 50)));
    let img = view.render(&g).unwrap();
    assert_eq!(img.get_pixel(89, 10).0, [0, 0, 255]);
    assert_eq!(img.get_pixel(10, 89).0, [255, 0, 0]);
    assert_eq!(img.get_pixel(69, 50).0, [0, 200, 0]);
    let coloured = img.pixels().filter(|p| p.0 != BG).count();
    assert_eq!(coloured, 3, "radius 0 draws one pixel a point");
}

#[test]
fn the_fit_keeps_the_aspect_ratio_and_centres_the_bounds() {
    // x in [2, 6], y in [0, 1] on 200 x 100 with margin 0: scale = min(199 / 4, 99 / 1) = 49.75;
    // centre (4, 0.5): (2, 0) -> (100 - 99.5, 50 + 24.875) = (0.5, 74.875): pixel (0, 74)
    let mut g = Geometry::new();
    g.add_segment([2.0, 0.0, 0.0], [6.0, 1.0, 0.0], [0; 3]);
    let proj = plain(200, 100, 0).fit(&g).unwrap();
    assert_eq!(proj.scale, 49.75);
    assert_eq!(proj.centre, [4.0, 0.5]);
    assert_eq!(proj.pixel([2.0, 0.0, 0.0]), Some((0, 74)));
    assert_eq!(proj.pixel([6.0, 1.0, 0.0]), Some((199, 25)));
    assert_eq!(proj.pixel([7.0, 0.0, 0.0]), None);
}

#[test]
fn world_y_points_up_in_the_picture() {
    let mut g = Geometry::new();
    g.add_point([0.0, 0.0, 0.0], [255, 0, 0]);
    g.add_point([0.0, 3.0, 0.0], [0, 0, 255]);
    let proj = plain(64, 64, 4).fit(&g).unwrap();
    let (low, high) = (
        proj.pixel([0.0, 0.0, 0.0]).unwrap(),
        proj.pixel([0.0, 3.0, 0.0]).unwrap(),
    );
    assert_eq!(low.0, high.0);
    assert!(high.1 < low.1, "larger y must be higher up (smaller row)");
}

#[test]
fn higher_z_is_drawn_on_top() {
    for order in [[0.0f32, 1.0], [1.0, 0.0]] {
        let mut g = Geometry::new();
        let colour = |z: f32| if z > 0.5 { [0, 0, 255] } else { [255, 0, 0] };
        for z in order {
            g.add_point([0.0, 0.0, z], colour(z));
        }
        g.add_point([1.0, 1.0, 0.0], [0; 3]);
        let view = plain(50, 50, 5);
        let (i, j) = view.fit(&g).unwrap().pixel([0.0, 0.0, 0.0]).unwrap();
        assert_eq!(view.render(&g).unwrap().get_pixel(i, j).0, [0, 0, 255]);
    }
}

#[test]
fn a_segment_is_drawn_between_its_ends() {
    // (-1, 0) .. (1, 0) on 100 x 100, margin 10: row 50, columns 10 ..= 89
    let mut g = Geometry::new();
    g.add_segment([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0, 128, 0]);
    let img = plain(100, 100, 10).render(&g).unwrap();
    for x in 10..=89 {
        assert_eq!(img.get_pixel(x, 50).0, [0, 128, 0], "column {x}");
    }
    assert_eq!(img.get_pixel(9, 50).0, BG);
    assert_eq!(img.get_pixel(90, 50).0, BG);
    assert_eq!(img.get_pixel(50, 49).0, BG);
}

#[test]
fn labels_stay_in_the_margin_and_follow_the_background() {
    let mut g = Geometry::new();
    g.add_frustum(
        &[
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
        50.0,
        50.0,
        25.0,
        25.0,
        50,
        50,
        1.0,
        [200, 0, 0],
    )
    .unwrap();
    for (canvas, bg) in [(Canvas::White, BG), (Canvas::Dark, [24, 24, 24])] {
        let view = TopView {
            width: 300,
            height: 200,
            canvas,
            ..TopView::default()
        };
        let img = view.render(&g).unwrap();
        let m = view.margin;
        let in_margin = |x: u32, y: u32| x < m || y < m || x >= 300 - m || y >= 200 - m;
        let mut label_pixels = 0;
        for (x, y, p) in img.enumerate_pixels() {
            if p.0 != bg && p.0 != [200, 0, 0] {
                assert!(in_margin(x, y), "label pixel ({x}, {y}) inside the drawing");
                label_pixels += 1;
            }
        }
        assert!(
            label_pixels > 50,
            "title, scale bar and arrows drawn: {label_pixels}"
        );
        assert_eq!(img.get_pixel(0, 199).0, bg);
    }
}

#[test]
fn bad_geometry_or_size_is_refused() {
    assert!(TopView::default().render(&Geometry::new()).is_err());
    let mut g = Geometry::new();
    g.add_point([0.0, f32::NAN, 0.0], [0; 3]);
    assert!(TopView::default().render(&g).is_err());
    let mut g = Geometry::new();
    g.add_point([0.0; 3], [0; 3]);
    assert!(plain(20, 20, 10).render(&g).is_err());
    // a single point is fine: it lands in the middle
    let img = plain(21, 21, 2).render(&g).unwrap();
    assert_eq!(img.get_pixel(10, 10).0, [0; 3]);
}
