//! Integration tests of the file formats a run writes (one module per file kind).

use std::fs;
use std::path::Path;

use formats::*;
use test_support::fs::entries;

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

// PNG images: round trip, NaN refused, grey normalisation.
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
    fn finite_range_ignores_non_finite_values() {
        assert_eq!(
            finite_range(&[2.0, f32::NAN, 6.0, f32::NEG_INFINITY]),
            Some((2.0, 6.0))
        );
        assert_eq!(finite_range(&[]), None);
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
