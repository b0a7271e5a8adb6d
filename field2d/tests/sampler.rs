//! The pixel sampler: uniform coverage (chi-square over cells, every row and column), the
//! coordinate convention, the colours it returns, determinism and its errors.

use field2d::{pixel_at, pixel_center, Error, PixelSampler, Target};

/// A `w x h` target whose colour encodes the pixel: r = u / (w - 1), g = v / (h - 1), b = 0.25.
fn coded_target(w: u32, h: u32) -> Target {
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    for v in 0..h {
        for u in 0..w {
            data.extend([u as f32 / (w - 1) as f32, v as f32 / (h - 1) as f32, 0.25]);
        }
    }
    Target::from_data(w, h, data).unwrap()
}

/// Per-pixel counts of `steps` batches of `batch` pixels.
fn counts(w: u32, h: u32, batch: usize, steps: usize, seed: u64) -> Vec<u64> {
    let target = coded_target(w, h);
    let mut s = PixelSampler::new(w, h, batch, seed).unwrap();
    let mut c = vec![0u64; (w * h) as usize];
    for _ in 0..steps {
        for &i in s.sample(&target).unwrap().indices {
            c[i] += 1;
        }
    }
    c
}

#[test]
fn sampler_is_uniform_over_cells_chi_square() {
    // 40 x 30 image, cells of 5 x 5 pixels: an 8 x 6 grid of 48 equal cells; 100 batches of
    // 1,000 draws, expected 100,000 / 48 = 2,083.3 per cell.
    let (w, h) = (40u32, 30u32);
    let c = counts(w, h, 1000, 100, 2024);
    let mut cells = [0u64; 48];
    for v in 0..h {
        for u in 0..w {
            cells[(v / 5 * 8 + u / 5) as usize] += c[(v * w + u) as usize];
        }
    }
    let expected = 100_000.0 / 48.0;
    let chi2: f64 = cells
        .iter()
        .map(|&o| (o as f64 - expected).powi(2) / expected)
        .sum();
    // 47 degrees of freedom; Wilson-Hilferty quantiles: 0.1 % = 22.5, 99.9 % = 82.8. Too small
    // a statistic would mean a sampler more even than random draws (a stratified grid).
    println!("chi-square over 48 cells: {chi2:.1}");
    assert!(chi2 > 22.5 && chi2 < 82.8, "chi-square {chi2:.1}");
}

#[test]
fn sampler_covers_every_pixel_row_and_column() {
    // 100,000 draws over 1,200 pixels: 83.3 per pixel expected (P(a pixel is never drawn) =
    // e^-83); rows expect 3,333.3 (sd about 57), columns 2,500 (sd about 50).
    let (w, h) = (40u32, 30u32);
    let c = counts(w, h, 1000, 100, 7);
    assert!(c.iter().all(|&n| n > 0), "a pixel was never drawn");
    assert_eq!(c.iter().sum::<u64>(), 100_000);
    for v in 0..h {
        let row: u64 = (0..w).map(|u| c[(v * w + u) as usize]).sum();
        assert!((row as f64 - 3333.3).abs() < 333.0, "row {v}: {row}");
    }
    for u in 0..w {
        let col: u64 = (0..h).map(|v| c[(v * w + u) as usize]).sum();
        assert!((col as f64 - 2500.0).abs() < 250.0, "column {u}: {col}");
    }
}

#[test]
fn coordinates_map_back_to_their_pixel_and_colour() {
    let (w, h) = (37u32, 23u32);
    let target = coded_target(w, h);
    let mut s = PixelSampler::new(w, h, 4096, 11).unwrap();
    let b = s.sample(&target).unwrap();
    for ((&i, xy), rgb) in b
        .indices
        .iter()
        .zip(b.coords.chunks(2))
        .zip(b.colors.chunks(3))
    {
        assert!(
            xy.iter().all(|&c| c > 0.0 && c < 1.0),
            "{xy:?} not in (0, 1)"
        );
        let (u, v) = pixel_at(xy[0], xy[1], w, h).unwrap();
        assert_eq!((v * w + u) as usize, i);
        assert_eq!(pixel_center(u, v, w, h), [xy[0], xy[1]]);
        assert_eq!(rgb, target.color(u, v).unwrap());
        // The colour code gives the pixel back too: r = u / 36, g = v / 22.
        assert_eq!((rgb[0] * 36.0).round() as u32, u);
        assert_eq!((rgb[1] * 22.0).round() as u32, v);
    }
}

#[test]
fn pixel_centers_of_the_corners() {
    // 4 x 2: u = 0 -> 0.5 / 4 = 0.125, u = 3 -> 3.5 / 4 = 0.875; v = 1 -> 1.5 / 2 = 0.75.
    assert_eq!(pixel_center(0, 0, 4, 2), [0.125, 0.25]);
    assert_eq!(pixel_center(3, 1, 4, 2), [0.875, 0.75]);
    // Edges: x = 0 is column 0, x = 1 the last column (not one past it).
    assert_eq!(pixel_at(0.0, 0.0, 4, 2).unwrap(), (0, 0));
    assert_eq!(pixel_at(1.0, 1.0, 4, 2).unwrap(), (3, 1));
    assert_eq!(pixel_at(0.2499, 0.4999, 4, 2).unwrap(), (0, 0));
    assert_eq!(pixel_at(0.25, 0.5, 4, 2).unwrap(), (1, 1));
}

#[test]
fn same_seed_same_batches_other_seed_others() {
    let target = coded_target(16, 16);
    let draw = |seed| {
        let mut s = PixelSampler::new(16, 16, 64, seed).unwrap();
        let mut all = Vec::new();
        for _ in 0..3 {
            all.extend_from_slice(s.sample(&target).unwrap().indices);
        }
        all
    };
    assert_eq!(draw(5), draw(5));
    assert_ne!(draw(5), draw(6));
}

#[test]
fn sampler_rejects_bad_arguments() {
    assert!(matches!(
        PixelSampler::new(0, 5, 10, 0),
        Err(Error::EmptyImage {
            width: 0,
            height: 5
        })
    ));
    assert!(matches!(
        PixelSampler::new(5, 5, 0, 0),
        Err(Error::InvalidConfig { what: "batch", .. })
    ));
    let mut s = PixelSampler::new(5, 5, 3, 0).unwrap();
    assert!(s.sample(&coded_target(5, 4)).is_err());
    assert!(pixel_at(1.5, 0.5, 4, 4).is_err());
    assert!(pixel_at(f32::NAN, 0.5, 4, 4).is_err());
    assert!(pixel_at(-0.1, 0.5, 4, 4).is_err());
}
