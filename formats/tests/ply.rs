//! PLY files of coloured points and segments: header, counts and values parse back; frustums
//! and rays land where the camera model says.

use formats::*;

/// One element of a PLY header: name, count, properties as (type, name).
#[derive(Debug, PartialEq)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<(String, String)>,
}

/// A value of a parsed PLY body (every property as f64).
type Rows = Vec<Vec<f64>>;

/// A tiny PLY reader: the header, then each element's rows for ascii or binary_little_endian
/// with the types float, int and uchar.
fn parse_ply(bytes: &[u8]) -> (String, Vec<Element>, Vec<Rows>) {
    let end = b"end_header\n";
    let header_len = bytes
        .windows(end.len())
        .position(|w| w == end)
        .expect("no end_header")
        + end.len();
    let header = std::str::from_utf8(&bytes[..header_len]).unwrap();
    let mut lines = header.lines();
    assert_eq!(lines.next(), Some("ply"));
    let mut format = String::new();
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words[0] {
            "format" => {
                assert_eq!(words[2], "1.0");
                format = words[1].to_string();
            }
            "comment" | "end_header" => {}
            "element" => elements.push(Element {
                name: words[1].into(),
                count: words[2].parse().unwrap(),
                properties: Vec::new(),
            }),
            "property" => elements
                .last_mut()
                .unwrap()
                .properties
                .push((words[1].into(), words[2].into())),
            other => panic!("unexpected header line {other:?}"),
        }
    }
    let body = &bytes[header_len..];
    let mut rows = Vec::new();
    if format == "ascii" {
        let text = std::str::from_utf8(body).unwrap();
        let mut lines = text.lines();
        for e in &elements {
            let r: Rows = (0..e.count)
                .map(|_| {
                    let v: Vec<f64> = lines
                        .next()
                        .unwrap()
                        .split_whitespace()
                        .map(|w| w.parse().unwrap())
                        .collect();
                    assert_eq!(v.len(), e.properties.len());
                    v
                })
                .collect();
            rows.push(r);
        }
        assert_eq!(lines.next(), None, "trailing lines");
    } else {
        assert_eq!(format, "binary_little_endian");
        let mut at = 0;
        for e in &elements {
            let mut r = Rows::new();
            for _ in 0..e.count {
                let mut row = Vec::new();
                for (ty, _) in &e.properties {
                    let (v, n) = match ty.as_str() {
                        "float" => (
                            f32::from_le_bytes(body[at..at + 4].try_into().unwrap()) as f64,
                            4,
                        ),
                        "int" => (
                            i32::from_le_bytes(body[at..at + 4].try_into().unwrap()) as f64,
                            4,
                        ),
                        "uchar" => (body[at] as f64, 1),
                        other => panic!("unknown type {other}"),
                    };
                    row.push(v);
                    at += n;
                }
                r.push(row);
            }
            rows.push(r);
        }
        assert_eq!(at, body.len(), "trailing bytes");
    }
    (format, elements, rows)
}

fn scene() -> Geometry {
    let mut g = Geometry::new();
    g.add_point([1.5, -2.0, 0.25], [255, 0, 0]);
    g.add_point([0.0, 0.0, 1e-3], [0, 255, 0]);
    g.add_segment([0.0; 3], [1.0, 2.0, 3.0], [10, 20, 30]);
    g.add_ray([0.0, 0.0, -4.0], [0.0, 0.6, 0.8], 2.0, 6.0, [0, 0, 255])
        .unwrap();
    g
}

#[test]
fn ply_header_counts_and_values_parse_back_in_both_formats() {
    let g = scene();
    for format in [PlyFormat::BinaryLittleEndian, PlyFormat::Ascii] {
        let (name, elements, rows) = parse_ply(&ply_bytes(&g, format).unwrap());
        assert_eq!(
            name,
            match format {
                PlyFormat::Ascii => "ascii",
                PlyFormat::BinaryLittleEndian => "binary_little_endian",
            }
        );
        let names = |e: &Element| e.properties.iter().map(|p| p.1.clone()).collect::<Vec<_>>();
        // 2 points + 2 segments x 2 ends = 6 vertices; 2 edges
        assert_eq!(elements[0].name, "vertex");
        assert_eq!(elements[0].count, 6);
        assert_eq!(names(&elements[0]), ["x", "y", "z", "red", "green", "blue"]);
        assert_eq!(elements[0].properties[0].0, "float");
        assert_eq!(elements[0].properties[3].0, "uchar");
        assert_eq!(elements[1].name, "edge");
        assert_eq!(elements[1].count, 2);
        assert_eq!(
            names(&elements[1]),
            ["vertex1", "vertex2", "red", "green", "blue"]
        );
        assert_eq!(elements[1].properties[0].0, "int");
        let (v, e) = (&rows[0], &rows[1]);
        assert_eq!(v[0], [1.5, -2.0, 0.25, 255.0, 0.0, 0.0]);
        // the f32 round-trips exactly in both encodings
        assert_eq!(v[1][2] as f32, 1e-3f32);
        assert_eq!(v[3], [1.0, 2.0, 3.0, 10.0, 20.0, 30.0]);
        // the ray: o + 2 d = (0, 1.2, -2.4), o + 6 d = (0, 3.6, 0.8)
        for (got, want) in v[4][..3].iter().zip([0.0, 1.2, -2.4]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        for (got, want) in v[5][..3].iter().zip([0.0, 3.6, 0.8]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        // edge k joins vertices 2 + 2k and 3 + 2k, with the segment's colour
        assert_eq!(e[0], [2.0, 3.0, 10.0, 20.0, 30.0]);
        assert_eq!(e[1], [4.0, 5.0, 0.0, 0.0, 255.0]);
    }
}

#[test]
fn write_ply_writes_the_bytes_atomically_and_refuses_nan() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rays.ply");
    let g = scene();
    write_ply(&path, &g, PlyFormat::BinaryLittleEndian).unwrap();
    assert_eq!(
        std::fs::read(&path).unwrap(),
        ply_bytes(&g, PlyFormat::BinaryLittleEndian).unwrap()
    );
    let mut bad = g.clone();
    bad.add_point([f32::NAN, 0.0, 0.0], [0; 3]);
    let other = dir.path().join("bad.ply");
    let e = write_ply(&other, &bad, PlyFormat::Ascii).unwrap_err();
    assert!(e.to_string().contains("point 2 is not finite"), "{e}");
    assert!(e.to_string().contains("bad.ply"), "{e}");
    assert!(!other.exists());
    // only the finished file is left in the directory (no temp files)
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

#[test]
fn empty_geometry_is_a_valid_ply() {
    let (_, elements, rows) = parse_ply(&ply_bytes(&Geometry::new(), PlyFormat::Ascii).unwrap());
    assert_eq!((elements[0].count, elements[1].count), (0, 0));
    assert!(rows.iter().all(|r| r.is_empty()));
}

/// A camera at (1, 2, 3) rotated 30 degrees about world z, then tilted 20 degrees about its x.
fn pose() -> [[f32; 4]; 4] {
    let (a, b) = (30f32.to_radians(), 20f32.to_radians());
    let rz = [
        [a.cos(), -a.sin(), 0.0],
        [a.sin(), a.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ];
    let rx = [
        [1.0, 0.0, 0.0],
        [0.0, b.cos(), -b.sin()],
        [0.0, b.sin(), b.cos()],
    ];
    let mut m = [[0.0f32; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| rz[i][k] * rx[k][j]).sum();
        }
    }
    m[0][3] = 1.0;
    m[1][3] = 2.0;
    m[2][3] = 3.0;
    m[3][3] = 1.0;
    m
}

#[test]
fn frustum_apex_is_the_camera_centre_and_corners_lie_at_depth_scale() {
    let c2w = pose();
    let (fx, fy, cx, cy, w, h, s) = (120.0, 100.0, 70.0, 45.0, 160usize, 100usize, 0.5);
    let mut g = Geometry::new();
    let f = g
        .add_frustum(&c2w, fx, fy, cx, cy, w, h, s, [200, 0, 0])
        .unwrap();
    assert_eq!(f.apex, [1.0, 2.0, 3.0]);
    assert_eq!(g.segments.len(), Geometry::FRUSTUM_SEGMENTS);
    let pixel_corners = [
        (0.0, 0.0),
        (w as f32, 0.0),
        (w as f32, h as f32),
        (0.0, h as f32),
    ];
    for (corner, (u, v)) in f.corners.iter().zip(pixel_corners) {
        // back to camera space: p = R^T (X - t)
        let d = [0, 1, 2].map(|i| corner[i] - f.apex[i]);
        let p = [0, 1, 2].map(|j| (0..3).map(|i| c2w[i][j] * d[i]).sum::<f32>());
        assert!((p[2] - s).abs() < 1e-5, "depth {}", p[2]);
        // and through K onto the pixel corner
        assert!((fx * p[0] / p[2] + cx - u).abs() < 1e-3);
        assert!((fy * p[1] / p[2] + cy - v).abs() < 1e-3);
    }
    // every apex edge starts at the apex and ends at a corner
    for k in 0..4 {
        assert_eq!(g.segments[2 * k].0, f.apex);
        assert_eq!(g.segments[2 * k].1, f.corners[k]);
    }
    // a 3 x 4 pose gives the same frustum
    let mut g3 = Geometry::new();
    let f3 = g3
        .add_frustum(&c2w[..3], fx, fy, cx, cy, w, h, s, [200, 0, 0])
        .unwrap();
    assert_eq!(f3, f);
    assert_eq!(g3, g);
}

#[test]
fn frustum_follows_opencv_axes() {
    // identity pose: +z forward, +y down. Pixel corner (0, 0) with cx = 50, cy = 40, f = 100 at
    // depth 2 is ((0 - 50) * 2 / 100, (0 - 40) * 2 / 100, 2) = (-1, -0.8, 2): left and up.
    let id = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ];
    let mut g = Geometry::new();
    let f = g
        .add_frustum(&id, 100.0, 100.0, 50.0, 40.0, 100, 80, 2.0, [0; 3])
        .unwrap();
    assert_eq!(f.corners[0], [-1.0, -0.8, 2.0]);
    assert_eq!(f.corners[2], [1.0, 0.8, 2.0]);
    // the up triangle's tip is above the top edge (more negative y): pixel (50, -20)
    let tip = g.segments[8].1;
    assert!((tip[0] - 0.0).abs() < 1e-6 && (tip[1] - -1.2).abs() < 1e-6 && tip[2] == 2.0);
}

#[test]
fn bad_frustum_and_ray_arguments_are_refused() {
    let c2w = pose();
    let mut g = Geometry::new();
    let bad = [
        g.add_frustum(&c2w[..2], 1.0, 1.0, 0.0, 0.0, 4, 4, 1.0, [0; 3]),
        g.add_frustum(&c2w, 0.0, 1.0, 0.0, 0.0, 4, 4, 1.0, [0; 3]),
        g.add_frustum(&c2w, 1.0, f32::NAN, 0.0, 0.0, 4, 4, 1.0, [0; 3]),
        g.add_frustum(&c2w, 1.0, 1.0, 0.0, 0.0, 0, 4, 1.0, [0; 3]),
        g.add_frustum(&c2w, 1.0, 1.0, 0.0, 0.0, 4, 4, -1.0, [0; 3]),
    ];
    for r in bad {
        assert!(r.is_err());
    }
    let mut nan_pose = c2w;
    nan_pose[1][3] = f32::NAN;
    let e = g
        .add_frustum(&nan_pose, 1.0, 1.0, 0.0, 0.0, 4, 4, 1.0, [0; 3])
        .unwrap_err();
    assert!(e.to_string().contains("row 1"), "{e}");
    let e = g
        .add_frustum(&c2w, 0.0, 1.0, 0.0, 0.0, 4, 4, 1.0, [0; 3])
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid input: fx must be finite and > 0, got 0"
    );
    assert!(g
        .add_ray([0.0; 3], [f32::INFINITY, 0.0, 0.0], 0.0, 1.0, [0; 3])
        .is_err());
    assert!(g
        .add_ray([0.0; 3], [1.0, 0.0, 0.0], 0.0, f32::NAN, [0; 3])
        .is_err());
    assert!(g.add_axes([0.0; 3], 0.0).is_err());
    assert_eq!(g, Geometry::new(), "failed calls add nothing");
}

#[test]
fn bounds_cover_points_and_segment_ends() {
    let g = scene();
    let (lo, hi) = g.bounds().unwrap();
    assert_eq!(lo, [0.0, -2.0, -2.4]);
    for (got, want) in hi.iter().zip([1.5, 3.6, 3.0]) {
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }
    assert_eq!(Geometry::new().bounds(), None);
}
