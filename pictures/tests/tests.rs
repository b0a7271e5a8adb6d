//! Integration tests of the pictures a run draws (one module per kind).

use std::fs;
use std::path::Path;
use std::time::Duration;

use formats::*;
use pictures::*;
use test_support::fs::entries;

// Image strips: tiles laid out with gaps, captions drawn, bad input refused.
mod strips {
    use super::*;

    #[test]
    fn hstack_lays_out_tiles_and_draws_captions() {
        let red = RgbImage::from_pixel(30, 20, image::Rgb([255, 0, 0]));
        let blue = RgbImage::from_pixel(40, 20, image::Rgb([0, 0, 255]));
        let plain = hstack(&[red.clone(), blue.clone()], &[] as &[&str]).unwrap();
        // width: 4 + 30 + 4 + 40 + 4; height: 4 + 20 + 4
        assert_eq!(plain.dimensions(), (82, 28));
        assert_eq!(plain.get_pixel(4, 4).0, [255, 0, 0]);
        assert_eq!(plain.get_pixel(36, 4).0, [255, 255, 255]); // the gap at x 34..38
        assert_eq!(plain.get_pixel(42, 23).0, [0, 0, 255]);

        let captioned = hstack(&[red, blue], &["step 1", "step 100"]).unwrap();
        assert_eq!(captioned.width(), 82);
        assert!(captioned.height() > 28 + 10);
        // The caption strip under the tiles holds dark (text) pixels.
        let dark = (24..captioned.height())
            .flat_map(|y| (0..82).map(move |x| (x, y)))
            .filter(|&(x, y)| captioned.get_pixel(x, y).0[0] < 100)
            .count();
        assert!(dark > 20, "only {dark} dark pixels in the captions");
    }

    #[test]
    fn grid_wraps_rows_and_checks_its_input() {
        let tile = RgbImage::from_pixel(10, 10, image::Rgb([0, 255, 0]));
        let tiles = vec![tile.clone(); 5];
        let g = grid(&tiles, &[] as &[&str], 2).unwrap();
        // 2 columns: 4 + 2 * 14 = 32 wide; 3 rows: 4 + 3 * 14 = 46 high
        assert_eq!(g.dimensions(), (32, 46));
        let tall = RgbImage::new(10, 11);
        let err = hstack(&[tile.clone(), tall], &[] as &[&str])
            .unwrap_err()
            .to_string();
        assert!(err.contains("same height"), "{err}");
        assert!(hstack(std::slice::from_ref(&tile), &["a", "b"]).is_err());
        assert!(hstack(&[] as &[RgbImage], &[] as &[&str]).is_err());
        assert!(grid(&[tile], &[] as &[&str], 0).is_err());
    }
}

// Animated GIFs: frame count, size, delay, looping; bad frames refused.
mod gifs {
    use super::*;

    fn decode(path: &Path) -> (u16, u16, Vec<gif::Frame<'static>>, gif::Repeat) {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut dec = opts.read_info(fs::File::open(path).unwrap()).unwrap();
        let (w, h) = (dec.width(), dec.height());
        let mut frames = Vec::new();
        while let Some(f) = dec.read_next_frame().unwrap() {
            frames.push(f.clone());
        }
        (w, h, frames, dec.repeat())
    }

    #[test]
    fn gif_has_the_frame_count_size_delay_and_loops_forever() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rgb.gif");
        let frames: Vec<RgbImage> = (0..5u8)
            .map(|k| {
                RgbImage::from_fn(12, 7, |x, y| {
                    image::Rgb([k * 50, x as u8 * 20, y as u8 * 30])
                })
            })
            .collect();
        write_gif(&path, &frames, Duration::from_millis(120)).unwrap();
        let (w, h, decoded, repeat) = decode(&path);
        assert_eq!((w, h), (12, 7));
        assert_eq!(decoded.len(), 5);
        assert!(decoded
            .iter()
            .all(|f| f.delay == 12 && f.width == 12 && f.height == 7));
        assert_eq!(repeat, gif::Repeat::Infinite);
        // Colours survive quantisation closely: frame 4, pixel (x 3, y 2) is (200, 60, 60).
        let px = &decoded[4].buffer[(2 * 12 + 3) * 4..][..3];
        for (a, b) in px.iter().zip([200u8, 60, 60]) {
            assert!((*a as i32 - b as i32).abs() <= 16, "{px:?}");
        }
        assert_eq!(entries(dir.path()), vec!["rgb.gif"]);
    }

    #[test]
    fn f32_frames_are_converted_and_nan_frames_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("depth.gif");
        let a = vec![0.5f32; 4 * 3 * 3];
        let mut b = a.clone();
        write_gif_f32(&path, &[&a, &b], 4, 3, Duration::from_millis(50)).unwrap();
        assert_eq!(decode(&path).2.len(), 2);
        b[5] = f32::NAN;
        let err = write_gif_f32(
            dir.path().join("bad.gif"),
            &[&a, &b],
            4,
            3,
            Duration::from_millis(50),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("bad.gif") && err.contains("frame 1"), "{err}");
        assert!(!dir.path().join("bad.gif").exists());
    }

    #[test]
    fn empty_or_mismatched_frames_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.gif");
        assert!(write_gif(&path, &[], Duration::from_millis(10)).is_err());
        let err = write_gif(
            &path,
            &[RgbImage::new(3, 3), RgbImage::new(4, 3)],
            Duration::ZERO,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("frame 1 is 4x3"), "{err}");
        assert!(entries(dir.path()).is_empty());
    }
}

// Charts: SVG structure, PNG size and content, bad data refused.
mod charts {
    use super::*;

    fn psnr_chart() -> Chart {
        let train: Vec<(f64, f64)> = (1..=50)
            .map(|i| (i as f64 * 10.0, 10.0 + (i as f64).ln() * 4.0))
            .collect();
        let val: Vec<(f64, f64)> = train
            .iter()
            .step_by(10)
            .map(|&(x, y)| (x, y - 1.0))
            .collect();
        let scatter: Vec<(f64, f64)> = train
            .iter()
            .step_by(7)
            .map(|&(x, y)| (x, y + 2.0))
            .collect();
        Chart::new("PSNR of fox.jpg", "step", "PSNR (dB)")
            .with_series(Series::line("train", train))
            .with_series(Series::line_and_points("validation", val))
            .with_series(Series::points("other", scatter))
            .with_marker(100.0, 20.0, "best")
    }

    /// Checks that every element opened is closed, in order (a small well-formedness test).
    fn assert_balanced(svg: &str) {
        let mut stack: Vec<String> = Vec::new();
        let mut rest = svg;
        while let Some(i) = rest.find('<') {
            rest = &rest[i + 1..];
            let end = rest.find('>').expect("unterminated tag");
            let tag = &rest[..end];
            rest = &rest[end + 1..];
            if tag.starts_with('?') || tag.starts_with('!') {
                continue;
            }
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(
                    stack.pop().as_deref(),
                    Some(name.trim()),
                    "mismatched </{name}>"
                );
            } else if !tag.ends_with('/') {
                let name = tag.split_whitespace().next().unwrap();
                stack.push(name.to_string());
            }
        }
        assert!(stack.is_empty(), "unclosed elements: {stack:?}");
    }

    #[test]
    fn svg_is_well_formed_with_title_lines_and_legend() {
        let chart = psnr_chart();
        let svg = render_svg(&chart).unwrap();
        assert!(svg.trim_start().starts_with("<svg"));
        assert_balanced(&svg);
        for text in [
            "PSNR of fox.jpg",
            "step",
            "PSNR (dB)",
            "train",
            "validation",
            "other",
            "best",
        ] {
            assert!(
                svg.contains(&format!(">\n{text}\n<")) || svg.contains(&format!(">{text}<")),
                "missing text {text}"
            );
        }
        // One polyline per line series in its palette colour, plus its legend sample; the
        // scatter series has no polyline, only dots.
        let polylines_in = |hex: &str| {
            svg.split("<polyline")
                .skip(1)
                .filter(|p| p[..p.find('>').unwrap()].to_uppercase().contains(hex))
                .count()
        };
        assert_eq!(polylines_in("#1F77B4"), 2, "train");
        assert_eq!(polylines_in("#FF7F0E"), 2, "validation");
        assert_eq!(polylines_in("#2CA02C"), 0, "scatter");
        assert!(svg.matches("<circle").count() > 5 + 8);
    }

    #[test]
    fn png_has_the_chart_size_and_is_not_blank() {
        let dir = tempfile::tempdir().unwrap();
        let chart = psnr_chart().with_x_log(true);
        let (svg, png) = save_chart(&chart, dir.path().join("psnr")).unwrap();
        assert_eq!(svg, dir.path().join("psnr.svg"));
        let img = image::open(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (900, 560));
        let non_white = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
        assert!(
            non_white > 900 * 560 / 100,
            "only {non_white} non-white pixels"
        );
        // The train series' blue is drawn.
        let blue = img.pixels().filter(|p| p.0 == [31, 119, 180]).count();
        assert!(blue > 100, "{blue} blue pixels");
        // Text is drawn with the embedded font: the title band holds dark pixels.
        let dark_title = (0..40)
            .flat_map(|y| (0..900).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0[0] < 80)
            .count();
        assert!(dark_title > 100, "{dark_title}");
        assert_eq!(entries(dir.path()), vec!["psnr.png", "psnr.svg"]);
    }

    #[test]
    fn log_axis_refuses_non_positive_x() {
        let chart = Chart::new("t", "x", "y")
            .with_x_log(true)
            .with_series(Series::line("s", vec![(0.0, 1.0), (1.0, 2.0)]));
        let err = render_svg(&chart).unwrap_err().to_string();
        assert!(
            err.contains("series \"s\": x = 0 cannot be drawn on a log axis"),
            "{err}"
        );
        let dir = tempfile::tempdir().unwrap();
        let err = save_chart(&chart, dir.path().join("c"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("c.svg"), "{err}");
        assert!(entries(dir.path()).is_empty());
    }

    #[test]
    fn empty_and_degenerate_charts_still_draw() {
        let empty = Chart::new("nothing yet", "x", "y");
        assert!(render_png(&empty).is_ok());
        let one = Chart::new("one", "x", "y")
            .with_series(Series::points("p", vec![(3.0, 3.0), (f64::NAN, 1.0)]));
        assert!(render_svg(&one).unwrap().contains("<circle"));
    }

    #[test]
    fn pareto_chart_marks_the_front_and_the_smallest_near_best() {
        // (params, PSNR): front = 0, 1, 2, 4; index 3 is dominated by 2; best is 30.0 (4),
        // within 0.5 dB of it: 2 (29.7) and 4; the cheaper is 2.
        let pts = [
            (1e3, 20.0),
            (1e4, 26.0),
            (1e5, 29.7),
            (2e5, 28.0),
            (1e6, 30.0),
        ];
        let names = ["L0", "L4", "L10 w64", "L10 w96", "L10 w256"];
        let base = Chart::new("sweep", "parameters", "PSNR (dB)").with_x_log(true);
        let chart = pareto_chart(base, &pts, &names, 0.5, "dB");
        assert_eq!(chart.series[0].points.len(), 5);
        assert_eq!(chart.series[1].points, vec![pts[0], pts[1], pts[2], pts[4]]);
        assert_eq!(chart.markers[0].label, "smallest within 0.5 dB: L10 w64");
        assert_eq!((chart.markers[0].x, chart.markers[0].y), pts[2]);
        let svg = render_svg(&chart).unwrap();
        assert!(svg.contains("Pareto front") && svg.contains("smallest within 0.5 dB: L10 w64"));
    }
}
