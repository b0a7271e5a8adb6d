//! Integration tests of the files a run writes (one module per file kind).

use std::fs;
use std::path::Path;
use std::time::Duration;

use artifacts::*;

/// Names of the entries of a directory, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Whether this process can create files in a directory whose mode is 0555 (root can).
#[cfg(unix)]
fn permissions_are_enforced(dir: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(dir, fs::Permissions::from_mode(0o555)).unwrap();
    let probe = dir.join("probe");
    let enforced = fs::write(&probe, b"x").is_err();
    let _ = fs::remove_file(&probe);
    enforced
}

// Atomic writes: replacement, no temp files left, clear errors, old file kept on failure.
mod atomic {
    use super::*;

    #[test]
    fn write_atomic_replaces_contents_and_leaves_no_temp_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.json");
        write_atomic(&path, b"old contents").unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert_eq!(entries(dir.path()), vec!["config.json"]);
    }

    #[cfg(unix)]
    #[test]
    fn written_files_are_readable_by_others() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        write_atomic(&path, b"x").unwrap();
        assert_eq!(
            fs::metadata(&path).unwrap().permissions().mode() & 0o777,
            0o644
        );
    }

    #[test]
    fn write_into_a_missing_directory_fails_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing/final.png");
        let err = write_atomic(&path, b"x").unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("cannot write "), "{msg}");
        assert!(msg.contains("missing/final.png"), "{msg}");
        assert!(msg.ends_with("no such file or directory"), "{msg}");
        assert_eq!(err.path(), Some(path.as_path()));
        assert!(entries(dir.path()).is_empty());
    }

    #[test]
    fn write_under_a_regular_file_fails_even_as_root() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("file.txt");
        fs::write(&file, b"keep").unwrap();
        let err = write_atomic(file.join("x.png"), b"new")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("cannot write ") && err.ends_with("file.txt/x.png: not a directory"),
            "{err}"
        );
        assert_eq!(fs::read(&file).unwrap(), b"keep");
        assert_eq!(entries(dir.path()), vec!["file.txt"]);
    }

    #[test]
    fn ensure_dir_creates_parents_and_refuses_a_path_under_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("runs/a/b");
        ensure_dir(&run).unwrap();
        assert!(run.is_dir());
        assert!(
            entries(&run).is_empty(),
            "the writability probe must be removed"
        );

        let file = dir.path().join("file.txt");
        fs::write(&file, b"x").unwrap();
        let err = ensure_dir(file.join("sub")).unwrap_err().to_string();
        assert!(err.contains("cannot create directory"), "{err}");
        assert!(err.contains("file.txt/sub"), "{err}");
        let err = ensure_dir(&file).unwrap_err().to_string();
        assert!(err.contains("not a directory"), "{err}");
    }

    #[cfg(unix)]
    #[test]
    fn read_only_directory_is_reported_and_left_untouched() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let ro = dir.path().join("ro");
        fs::create_dir(&ro).unwrap();
        fs::write(ro.join("final.png"), b"old").unwrap();
        if !permissions_are_enforced(&ro) {
            eprintln!("running as root: permission checks are not enforced, skipped");
            fs::set_permissions(&ro, fs::Permissions::from_mode(0o755)).unwrap();
            return;
        }
        let err = write_atomic(ro.join("final.png"), b"new")
            .unwrap_err()
            .to_string();
        assert!(err.ends_with("permission denied"), "{err}");
        let err = ensure_dir(&ro).unwrap_err().to_string();
        assert!(err.contains("cannot create files in directory"), "{err}");
        fs::set_permissions(&ro, fs::Permissions::from_mode(0o755)).unwrap();
        assert_eq!(fs::read(ro.join("final.png")).unwrap(), b"old");
        assert_eq!(entries(&ro), vec!["final.png"]);
    }

    #[test]
    fn write_json_atomic_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.json");
        let value = serde_json::json!({"lr": 0.01, "width": 256, "name": "fox"});
        write_json_atomic(&path, &value).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.ends_with('\n'));
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, value);
    }
}

// PNG images: round trip, NaN refused, grey normalisation, strips with captions.
mod images {
    use super::*;

    fn gradient(w: usize, h: usize) -> Vec<f32> {
        let mut v = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                v.extend([x as f32 / (w - 1) as f32, y as f32 / (h - 1) as f32, 0.3]);
            }
        }
        v
    }

    #[test]
    fn png_round_trip_is_within_one_level() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("final.png");
        let (w, h) = (17, 9);
        let rgb = gradient(w, h);
        save_rgb_png(&path, &rgb, w, h).unwrap();
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(back.dimensions(), (w as u32, h as u32));
        for (i, (&a, &b)) in rgb.iter().zip(back.as_raw()).enumerate() {
            assert!(
                (a - b as f32 / 255.0).abs() <= 0.5 / 255.0 + 1e-6,
                "value {i}: {a} vs {b}"
            );
        }
        // Row-major [h, w, 3]: pixel (x 16, y 0) is (1, 0, 0.3).
        assert_eq!(back.get_pixel(16, 0).0, [255, 0, 77]);
    }

    #[test]
    fn out_of_range_values_are_clamped() {
        let img = rgb_f32_to_image(&[-0.5, 1.5, 0.5], 1, 1).unwrap();
        assert_eq!(img.get_pixel(0, 0).0, [0, 255, 128]);
    }

    #[test]
    fn nan_image_is_refused_and_nothing_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("final.png");
        let mut rgb = gradient(4, 3);
        rgb[(2 * 4 + 1) * 3 + 2] = f32::NAN; // pixel x 1, y 2, channel 2
        let err = save_rgb_png(&path, &rgb, 4, 3).unwrap_err().to_string();
        assert!(err.contains("final.png"), "{err}");
        assert!(err.contains("pixel (x 1, y 2) channel 2 is NaN"), "{err}");
        assert!(entries(dir.path()).is_empty());

        // An existing file is kept as it was.
        save_rgb_png(&path, &gradient(4, 3), 4, 3).unwrap();
        let before = fs::read(&path).unwrap();
        rgb[0] = f32::INFINITY;
        assert!(save_rgb_png(&path, &rgb, 4, 3).is_err());
        assert_eq!(fs::read(&path).unwrap(), before);
    }

    #[test]
    fn wrong_length_is_refused() {
        let err = rgb_f32_to_image(&[0.0; 10], 2, 2).unwrap_err().to_string();
        assert!(err.contains("expected 2x2x3 = 12 values, got 10"), "{err}");
    }

    #[test]
    fn grey_map_maps_lo_to_black_and_hi_to_white() {
        // (v - 2) / (6 - 2): 2 -> 0, 4 -> 0.5 -> 128, 6 -> 255, 8 -> clamped 255, 0 -> 0
        let img = grey_f32_to_image(&[2.0, 4.0, 6.0, 8.0, 0.0, 3.0], 3, 2, 2.0, 6.0).unwrap();
        assert_eq!(img.as_raw(), &vec![0, 128, 255, 255, 0, 64]);
        assert!(grey_f32_to_image(&[1.0], 1, 1, 2.0, 2.0).is_err());
        assert!(grey_f32_to_image(&[f32::NAN], 1, 1, 0.0, 1.0).is_err());

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("depth.png");
        save_grey_f32_png(&path, &[2.0, 6.0], 2, 1, 2.0, 6.0).unwrap();
        let back = image::open(&path).unwrap();
        assert_eq!(back.color(), image::ColorType::L8);
        assert_eq!(back.to_luma8().as_raw(), &vec![0, 255]);
    }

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

    #[test]
    fn finite_range_ignores_non_finite_values() {
        assert_eq!(
            finite_range(&[2.0, f32::NAN, 6.0, f32::NEG_INFINITY]),
            Some((2.0, 6.0))
        );
        assert_eq!(finite_range(&[]), None);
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

// Metrics CSV: header once, rows, append with header check, partial rows.
mod metrics_csv {
    use super::*;

    const COLS: [&str; 4] = ["step", "seconds", "train_psnr", "val_psnr"];

    #[test]
    fn header_and_rows_are_written_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        let mut w = MetricsWriter::create(&path, &COLS).unwrap();
        w.write_row_opt(&[Some(1.0), Some(0.061), Some(12.345678901234), None])
            .unwrap();
        w.write_row(&[100.0, 6.1, 24.2, 23.9]).unwrap();
        // Written at once, without dropping or flushing the writer.
        let text = fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "step,seconds,train_psnr,val_psnr\n1,0.061,12.345678901234,\n100,6.1,24.2,23.9\n"
        );
        let m = read_metrics(&path).unwrap();
        assert_eq!(m.columns, COLS);
        assert_eq!(m.rows.len(), 2);
        assert_eq!(m.column("val_psnr").unwrap(), vec![None, Some(23.9)]);
        assert_eq!(m.rows[0][2], Some(12.345678901234));
    }

    #[test]
    fn values_keep_all_their_digits() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.csv");
        let vals = [0.1, 1e-7, 123456.789012345, 1e20, -2.5, f64::NAN];
        let mut w = MetricsWriter::create(&path, &["a", "b", "c", "d", "e", "f"]).unwrap();
        w.write_row(&vals).unwrap();
        let m = read_metrics(&path).unwrap();
        for (a, b) in vals[..5].iter().zip(&m.rows[0]) {
            assert_eq!(Some(*a), *b);
        }
        assert!(m.rows[0][5].unwrap().is_nan());
    }

    #[test]
    fn append_continues_a_file_with_the_same_header() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        {
            let mut w = MetricsWriter::create(&path, &COLS).unwrap();
            w.write_row(&[1.0, 0.1, 10.0, 9.0]).unwrap();
        }
        let mut w = MetricsWriter::append(&path, &COLS).unwrap();
        w.write_row(&[2.0, 0.2, 11.0, 10.0]).unwrap();
        let m = read_metrics(&path).unwrap();
        assert_eq!(m.column("step").unwrap(), vec![Some(1.0), Some(2.0)]);
        assert_eq!(
            fs::read_to_string(&path).unwrap().matches("step").count(),
            1
        );
        // Appending to a file that does not exist yet writes the header.
        let fresh = dir.path().join("fresh.csv");
        MetricsWriter::append(&fresh, &COLS)
            .unwrap()
            .write_row(&[1.0; 4])
            .unwrap();
        assert_eq!(
            fs::read_to_string(&fresh).unwrap(),
            "step,seconds,train_psnr,val_psnr\n1,1,1,1\n"
        );
    }

    #[test]
    fn append_refuses_a_different_header() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        MetricsWriter::create(&path, &["step", "psnr"]).unwrap();
        let err = MetricsWriter::append(&path, &COLS).unwrap_err().to_string();
        assert!(err.contains("metrics.csv"), "{err}");
        assert!(
            err.contains(
                "`step,psnr` does not match the expected `step,seconds,train_psnr,val_psnr`"
            ),
            "{err}"
        );
        assert_eq!(fs::read_to_string(&path).unwrap(), "step,psnr\n");
    }

    #[test]
    fn append_cuts_a_partial_last_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        fs::write(&path, "step,psnr\n1,10\n2,1").unwrap(); // crashed while writing row 2
        let mut w = MetricsWriter::append(&path, &["step", "psnr"]).unwrap();
        w.write_row(&[2.0, 11.0]).unwrap();
        assert_eq!(
            fs::read_to_string(&path).unwrap(),
            "step,psnr\n1,10\n2,11\n"
        );
    }

    #[test]
    fn bad_rows_and_columns_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        let mut w = MetricsWriter::create(&path, &["step", "psnr"]).unwrap();
        let err = w.write_row(&[1.0]).unwrap_err().to_string();
        assert!(
            err.contains("a row has 1 values but the header has 2 columns"),
            "{err}"
        );
        assert!(MetricsWriter::create(dir.path().join("b.csv"), &["a,b"]).is_err());
        assert!(MetricsWriter::create(dir.path().join("c.csv"), &["a", "a"]).is_err());
        assert!(MetricsWriter::create(dir.path().join("d.csv"), &[]).is_err());
    }
}

// Checkpoints: bit-exact round trip, metadata, and every kind of bad file refused.
mod checkpoints {
    use super::*;
    use safetensors::Dtype;

    fn sample() -> (Vec<f32>, Vec<f32>) {
        let w: Vec<f32> = (0..12)
            .map(|i| (i as f32 - 5.5) * 0.1 + f32::EPSILON * i as f32)
            .collect();
        // Edge values: -0.0, the smallest subnormal, the largest finite.
        let b = vec![-0.0, f32::from_bits(1), f32::MAX];
        (w, b)
    }

    fn save_sample(path: &Path) {
        let (w, b) = sample();
        save_checkpoint(
            path,
            &[
                TensorRef {
                    name: "layer0.weight",
                    shape: &[3, 4],
                    data: &w,
                },
                TensorRef {
                    name: "layer0.bias",
                    shape: &[3],
                    data: &b,
                },
            ],
            &[(CONFIG_KEY, r#"{"width":4}"#), ("step", "100")],
        )
        .unwrap();
    }

    const SHAPES: [(&str, &[usize]); 2] = [("layer0.weight", &[3, 4]), ("layer0.bias", &[3])];

    #[test]
    fn round_trip_is_bit_exact_and_keeps_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.safetensors");
        save_sample(&path);
        let ck = load_checkpoint(&path, &SHAPES).unwrap();
        let (w, b) = sample();
        assert_eq!(ck.tensors[0].name, "layer0.weight");
        assert_eq!(ck.tensors[0].shape, vec![3, 4]);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&ck.tensors[0].data), bits(&w));
        assert_eq!(bits(&ck.tensor("layer0.bias").unwrap().data), bits(&b));
        assert_eq!(ck.config(), Some(r#"{"width":4}"#));
        assert_eq!(ck.metadata["step"], "100");
        let any = load_checkpoint_any(&path).unwrap();
        assert_eq!(any.tensors.len(), 2);
        assert_eq!(any.tensors[0].name, "layer0.bias"); // sorted by name
        assert_eq!(entries(dir.path()), vec!["checkpoint.safetensors"]);
    }

    #[test]
    fn file_is_standard_safetensors() {
        // Header: u64 little-endian length, then JSON with dtype/shape/data_offsets and
        // __metadata__, as Python's safetensors.numpy.load_file expects.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.safetensors");
        save_sample(&path);
        let bytes = fs::read(&path).unwrap();
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
        assert_eq!(header["layer0.weight"]["dtype"], "F32");
        assert_eq!(header["layer0.weight"]["shape"], serde_json::json!([3, 4]));
        assert_eq!(header["__metadata__"]["step"], "100");
        assert_eq!(bytes.len(), 8 + n + 4 * (12 + 3));
    }

    #[test]
    fn missing_or_unexpected_tensor_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.safetensors");
        save_sample(&path);
        let err = load_checkpoint(
            &path,
            &[
                ("layer0.weight", &[3, 4]),
                ("layer0.bias", &[3]),
                ("layer1.weight", &[4, 4]),
            ],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("checkpoint.safetensors"), "{err}");
        assert!(err.contains("tensor \"layer1.weight\": missing"), "{err}");
        let err = load_checkpoint(&path, &[("layer0.weight", &[3, 4])])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("tensor \"layer0.bias\"") && err.contains("no such parameter"),
            "{err}"
        );
    }

    #[test]
    fn wrong_shape_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.safetensors");
        save_sample(&path);
        let err = load_checkpoint(&path, &[("layer0.weight", &[4, 3]), ("layer0.bias", &[3])])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("tensor \"layer0.weight\": shape is [3, 4], expected [4, 3]"),
            "{err}"
        );
    }

    #[test]
    fn wrong_dtype_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f64.safetensors");
        let data = [0u8; 8 * 3];
        let view = safetensors::tensor::TensorView::new(Dtype::F64, vec![3], &data).unwrap();
        fs::write(&path, safetensors::serialize([("w", view)], &None).unwrap()).unwrap();
        let err = load_checkpoint(&path, &[("w", &[3])])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("tensor \"w\": dtype is F64, expected F32"),
            "{err}"
        );
    }

    #[test]
    fn non_finite_values_are_refused_on_load_and_on_save() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nan.safetensors");
        let data: Vec<u8> = [1.0f32, f32::NAN]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let view = safetensors::tensor::TensorView::new(Dtype::F32, vec![2], &data).unwrap();
        fs::write(
            &path,
            safetensors::serialize([("sigma.bias", view)], &None).unwrap(),
        )
        .unwrap();
        let err = load_checkpoint(&path, &[("sigma.bias", &[2])])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("tensor \"sigma.bias\": value 1 is NaN"),
            "{err}"
        );

        let out = dir.path().join("out.safetensors");
        let err = save_checkpoint(
            &out,
            &[TensorRef {
                name: "w",
                shape: &[2],
                data: &[f32::INFINITY, 0.0],
            }],
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("tensor \"w\": value 0 is inf"), "{err}");
        assert!(!out.exists());
    }

    #[test]
    fn truncated_or_missing_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.safetensors");
        save_sample(&path);
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        let err = load_checkpoint(&path, &SHAPES).unwrap_err().to_string();
        assert!(
            err.contains("checkpoint.safetensors") && err.contains("not a valid safetensors file"),
            "{err}"
        );
        fs::write(&path, b"junk").unwrap();
        assert!(load_checkpoint(&path, &SHAPES).is_err());
        let err = load_checkpoint(dir.path().join("none.safetensors"), &SHAPES)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("cannot read ") && err.contains("none.safetensors"),
            "{err}"
        );
    }

    #[test]
    fn save_refuses_bad_tensors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.safetensors");
        let d = [0.0f32; 4];
        let err = save_checkpoint(
            &path,
            &[TensorRef {
                name: "w",
                shape: &[2, 3],
                data: &d,
            }],
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("tensor \"w\": shape [2, 3] needs 6 values, got 4"),
            "{err}"
        );
        let t = TensorRef {
            name: "w",
            shape: &[4],
            data: &d,
        };
        assert!(save_checkpoint(&path, &[t, t], &[]).is_err());
        assert!(!path.exists());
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
