//! COLMAP's sparse model files, binary (`cameras.bin`, `images.bin`, `points3D.bin`) and text
//! (`.txt`), read and written as COLMAP's `src/colmap/scene/reconstruction_io.cc` does.
//! Every count, index and value is checked against the bytes that remain, so a truncated or
//! hostile file is an error naming the file and where, never a huge allocation or a panic.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A COLMAP camera model this project can form rays for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraModel {
    /// `f, cx, cy`.
    SimplePinhole,
    /// `fx, fy, cx, cy`.
    Pinhole,
    /// `f, cx, cy, k`.
    SimpleRadial,
    /// `f, cx, cy, k1, k2`.
    Radial,
    /// `fx, fy, cx, cy, k1, k2, p1, p2`.
    Opencv,
}

/// COLMAP's model names, by model id (`src/colmap/sensor/models.h`).
const MODEL_NAMES: [&str; 11] = [
    "SIMPLE_PINHOLE",
    "PINHOLE",
    "SIMPLE_RADIAL",
    "RADIAL",
    "OPENCV",
    "OPENCV_FISHEYE",
    "FULL_OPENCV",
    "FOV",
    "SIMPLE_RADIAL_FISHEYE",
    "RADIAL_FISHEYE",
    "THIN_PRISM_FISHEYE",
];

/// The number of parameters of each model id.
const MODEL_PARAMS: [usize; 11] = [3, 4, 4, 5, 8, 8, 12, 5, 4, 5, 12];

/// The models supported here.
const SUPPORTED: &str = "SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV";

impl CameraModel {
    /// COLMAP's id of the model.
    pub fn id(self) -> i32 {
        self as i32
    }

    /// COLMAP's name of the model (`"SIMPLE_PINHOLE"`, ...).
    pub fn name(self) -> &'static str {
        MODEL_NAMES[self as usize]
    }

    /// How many parameters the model has.
    pub fn num_params(self) -> usize {
        MODEL_PARAMS[self as usize]
    }

    fn from_id(id: i32) -> std::result::Result<Self, String> {
        Ok(match id {
            0 => Self::SimplePinhole,
            1 => Self::Pinhole,
            2 => Self::SimpleRadial,
            3 => Self::Radial,
            4 => Self::Opencv,
            5..=10 => {
                return Err(format!(
                    "camera model {} is not supported (supported: {SUPPORTED})",
                    MODEL_NAMES[id as usize]
                ))
            }
            _ => return Err(format!("unknown camera model id {id}")),
        })
    }

    fn from_name(name: &str) -> std::result::Result<Self, String> {
        match MODEL_NAMES.iter().position(|n| *n == name) {
            Some(id) => Self::from_id(id as i32),
            None => Err(format!("unknown camera model {name:?}")),
        }
    }
}

/// One camera of `cameras.bin|txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapCamera {
    /// Its model.
    pub model: CameraModel,
    /// Width in pixels of the images it describes.
    pub width: u64,
    /// Height in pixels.
    pub height: u64,
    /// The model's parameters, in COLMAP's order ([`CameraModel`]).
    pub params: Vec<f64>,
}

/// One registered image of `images.bin|txt`: its world-to-camera pose (`x_cam = R(q) x + t`,
/// OpenCV camera axes) and the camera it was taken with.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapImage {
    /// COLMAP's image id.
    pub id: u32,
    /// Rotation quaternion `(w, x, y, z)`.
    pub qvec: [f64; 4],
    /// Translation.
    pub tvec: [f64; 3],
    /// The id of its camera.
    pub camera_id: u32,
    /// The file name, relative to the image folder.
    pub name: String,
}

/// One point of `points3D.bin|txt` (its track is counted, not kept).
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapPoint {
    /// Position, world frame.
    pub xyz: [f64; 3],
    /// Colour.
    pub rgb: [u8; 3],
    /// Mean reprojection error in pixels.
    pub error: f64,
    /// How many image observations it has.
    pub track_length: usize,
}

/// A sparse COLMAP model: cameras by id, images in file order, points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ColmapModel {
    /// The cameras, by id.
    pub cameras: BTreeMap<u32, ColmapCamera>,
    /// The registered images, in file order.
    pub images: Vec<ColmapImage>,
    /// The sparse points.
    pub points: Vec<ColmapPoint>,
}

/// The three files of a model in one format.
#[derive(Debug, Clone)]
pub struct ModelFiles {
    /// `cameras.bin` or `cameras.txt`.
    pub cameras: PathBuf,
    /// `images.bin` or `images.txt`.
    pub images: PathBuf,
    /// `points3D.bin` or `points3D.txt`.
    pub points: PathBuf,
    /// Whether they are the binary files.
    pub binary: bool,
}

impl ModelFiles {
    /// The model files in `dir`: the binary ones when `cameras.bin` is there, else the text
    /// ones when `cameras.txt` is; `None` when neither is.
    pub fn find(dir: &Path) -> Option<Self> {
        for (ext, binary) in [("bin", true), ("txt", false)] {
            if dir.join(format!("cameras.{ext}")).is_file() {
                return Some(Self {
                    cameras: dir.join(format!("cameras.{ext}")),
                    images: dir.join(format!("images.{ext}")),
                    points: dir.join(format!("points3D.{ext}")),
                    binary,
                });
            }
        }
        None
    }
}

fn bad(path: &Path, reason: String) -> Error {
    Error::Colmap {
        path: path.to_path_buf(),
        reason,
    }
}

impl ColmapModel {
    /// Reads the model files `files` (all three must exist; a missing `points3D` is an error
    /// too, since the scene's box comes from the points).
    ///
    /// Errors: [`Error::Io`], [`Error::Colmap`] (naming the file and the byte offset or line).
    pub fn read(files: &ModelFiles) -> Result<Self> {
        let read = |p: &Path| {
            std::fs::read(p).map_err(|source| Error::Io {
                path: p.to_path_buf(),
                source,
            })
        };
        let (c, i, p) = (
            read(&files.cameras)?,
            read(&files.images)?,
            read(&files.points)?,
        );
        if files.binary {
            Ok(Self {
                cameras: parse_cameras_bin(&c, &files.cameras)?,
                images: parse_images_bin(&i, &files.images)?,
                points: parse_points_bin(&p, &files.points)?,
            })
        } else {
            let text = |b: Vec<u8>, p: &Path| {
                String::from_utf8(b).map_err(|e| bad(p, format!("not UTF-8 text: {e}")))
            };
            Ok(Self {
                cameras: parse_cameras_txt(&text(c, &files.cameras)?, &files.cameras)?,
                images: parse_images_txt(&text(i, &files.images)?, &files.images)?,
                points: parse_points_txt(&text(p, &files.points)?, &files.points)?,
            })
        }
    }

    /// Writes the model as COLMAP does into `dir` (binary or text); images get no 2D points
    /// and points empty tracks of `track_length` dummy observations.
    ///
    /// Errors: [`Error::Io`].
    pub fn write(&self, dir: &Path, binary: bool) -> Result<()> {
        let files = [
            ("cameras", self.cameras_bytes(binary)),
            ("images", self.images_bytes(binary)),
            ("points3D", self.points_bytes(binary)),
        ];
        for (name, bytes) in files {
            let ext = if binary { "bin" } else { "txt" };
            let path = dir.join(format!("{name}.{ext}"));
            std::fs::write(&path, bytes).map_err(|source| Error::Io { path, source })?;
        }
        Ok(())
    }

    fn cameras_bytes(&self, binary: bool) -> Vec<u8> {
        if !binary {
            let mut s = String::from("# Camera list with one line of data per camera:\n");
            s += "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
            for (id, c) in &self.cameras {
                let _ = write!(s, "{id} {} {} {}", c.model.name(), c.width, c.height);
                for p in &c.params {
                    let _ = write!(s, " {p:?}");
                }
                s.push('\n');
            }
            return s.into_bytes();
        }
        let mut b = (self.cameras.len() as u64).to_le_bytes().to_vec();
        for (id, c) in &self.cameras {
            b.extend((*id as i32).to_le_bytes());
            b.extend(c.model.id().to_le_bytes());
            b.extend(c.width.to_le_bytes());
            b.extend(c.height.to_le_bytes());
            for p in &c.params {
                b.extend(p.to_le_bytes());
            }
        }
        b
    }

    fn images_bytes(&self, binary: bool) -> Vec<u8> {
        if !binary {
            let mut s = String::from("# Image list with two lines of data per image:\n");
            s += "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n";
            s += "#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
            for im in &self.images {
                let [qw, qx, qy, qz] = im.qvec;
                let [tx, ty, tz] = im.tvec;
                let _ = writeln!(
                    s,
                    "{} {qw:?} {qx:?} {qy:?} {qz:?} {tx:?} {ty:?} {tz:?} {} {}\n",
                    im.id, im.camera_id, im.name
                );
            }
            return s.into_bytes();
        }
        let mut b = (self.images.len() as u64).to_le_bytes().to_vec();
        for im in &self.images {
            b.extend((im.id as i32).to_le_bytes());
            for v in im.qvec.iter().chain(&im.tvec) {
                b.extend(v.to_le_bytes());
            }
            b.extend((im.camera_id as i32).to_le_bytes());
            b.extend(im.name.as_bytes());
            b.push(0);
            b.extend(0u64.to_le_bytes());
        }
        b
    }

    fn points_bytes(&self, binary: bool) -> Vec<u8> {
        if !binary {
            let mut s = String::from("# 3D point list with one line of data per point:\n");
            s += "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
            for (i, p) in self.points.iter().enumerate() {
                let [x, y, z] = p.xyz;
                let [r, g, bl] = p.rgb;
                let _ = write!(s, "{} {x:?} {y:?} {z:?} {r} {g} {bl} {:?}", i + 1, p.error);
                for t in 0..p.track_length {
                    let _ = write!(s, " 1 {t}");
                }
                s.push('\n');
            }
            return s.into_bytes();
        }
        let mut b = (self.points.len() as u64).to_le_bytes().to_vec();
        for (i, p) in self.points.iter().enumerate() {
            b.extend((i as u64 + 1).to_le_bytes());
            for v in p.xyz {
                b.extend(v.to_le_bytes());
            }
            b.extend(p.rgb);
            b.extend(p.error.to_le_bytes());
            b.extend((p.track_length as u64).to_le_bytes());
            for t in 0..p.track_length {
                b.extend(1i32.to_le_bytes());
                b.extend((t as i32).to_le_bytes());
            }
        }
        b
    }
}

/// A little-endian reader over a binary model file that names the file and the offset of
/// whatever is wrong.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    path: &'a Path,
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8], path: &'a Path) -> Self {
        Self { bytes, at: 0, path }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(bad(
                self.path,
                format!(
                    "truncated: {what} at byte {} needs {n} bytes, {} remain",
                    self.at,
                    self.bytes.len() - self.at
                ),
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u64(&mut self, what: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }

    fn i32(&mut self, what: &str) -> Result<i32> {
        Ok(i32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }

    fn f64(&mut self, what: &str) -> Result<f64> {
        let at = self.at;
        let v = f64::from_le_bytes(self.take(8, what)?.try_into().expect("8 bytes"));
        if !v.is_finite() {
            return Err(bad(self.path, format!("{what} at byte {at} is {v}")));
        }
        Ok(v)
    }

    /// A count of records of at least `min_size` bytes each, checked against what remains.
    fn count(&mut self, what: &str, min_size: usize) -> Result<usize> {
        let at = self.at;
        let n = self.u64(what)?;
        let remain = (self.bytes.len() - self.at) as u64;
        if n.checked_mul(min_size as u64)
            .is_none_or(|need| need > remain)
        {
            return Err(bad(
                self.path,
                format!(
                    "{what} at byte {at} is {n}, but only {remain} bytes follow (at least \
                     {min_size} per entry)"
                ),
            ));
        }
        Ok(n as usize)
    }

    fn id(&mut self, what: &str) -> Result<u32> {
        let at = self.at;
        let v = self.i32(what)?;
        u32::try_from(v).map_err(|_| bad(self.path, format!("{what} at byte {at} is {v}")))
    }

    fn finish(&self) -> Result<()> {
        if self.at != self.bytes.len() {
            return Err(bad(
                self.path,
                format!(
                    "{} bytes of trailing data after the last entry (byte {})",
                    self.bytes.len() - self.at,
                    self.at
                ),
            ));
        }
        Ok(())
    }
}

/// Checks a camera's size and parameters.
fn check_camera(path: &Path, where_: &str, id: u32, c: &ColmapCamera) -> Result<()> {
    if c.width == 0 || c.height == 0 || c.width > u32::MAX as u64 || c.height > u32::MAX as u64 {
        return Err(bad(
            path,
            format!("{where_}: camera {id} has size {}x{}", c.width, c.height),
        ));
    }
    let focal = match c.model {
        CameraModel::Pinhole | CameraModel::Opencv => &c.params[..2],
        _ => &c.params[..1],
    };
    if focal.iter().any(|&f| f <= 0.0) {
        return Err(bad(
            path,
            format!("{where_}: camera {id} has focal length {focal:?} (must be > 0)"),
        ));
    }
    Ok(())
}

/// `cameras.bin`: count, then per camera `i32 id, i32 model, u64 width, u64 height, f64 params`.
pub fn parse_cameras_bin(bytes: &[u8], path: &Path) -> Result<BTreeMap<u32, ColmapCamera>> {
    let mut r = Reader::new(bytes, path);
    let n = r.count("the camera count", 24)?;
    let mut cameras = BTreeMap::new();
    for _ in 0..n {
        let at = r.at;
        let id = r.id("a camera id")?;
        let model = r.i32("a camera model")?;
        let model = CameraModel::from_id(model)
            .map_err(|e| bad(path, format!("camera {id} at byte {at}: {e}")))?;
        let width = r.u64("a camera width")?;
        let height = r.u64("a camera height")?;
        let params = (0..model.num_params())
            .map(|_| r.f64("a camera parameter"))
            .collect::<Result<Vec<_>>>()?;
        let c = ColmapCamera {
            model,
            width,
            height,
            params,
        };
        check_camera(path, &format!("byte {at}"), id, &c)?;
        if cameras.insert(id, c).is_some() {
            return Err(bad(
                path,
                format!("camera id {id} appears twice (byte {at})"),
            ));
        }
    }
    r.finish()?;
    Ok(cameras)
}

/// `images.bin`: count, then per image `i32 id, f64 qvec[4], f64 tvec[3], i32 camera_id,`
/// a NUL-terminated name, `u64 n, (f64 x, f64 y, i64 point3D_id) x n`.
pub fn parse_images_bin(bytes: &[u8], path: &Path) -> Result<Vec<ColmapImage>> {
    let mut r = Reader::new(bytes, path);
    let n = r.count("the image count", 73)?;
    let mut images = Vec::with_capacity(n);
    for _ in 0..n {
        let at = r.at;
        let id = r.id("an image id")?;
        let mut q = [0.0; 4];
        for v in &mut q {
            *v = r.f64("a quaternion entry")?;
        }
        let mut t = [0.0; 3];
        for v in &mut t {
            *v = r.f64("a translation entry")?;
        }
        let camera_id = r.id("a camera id")?;
        let rest = &r.bytes[r.at..];
        let Some(len) = rest.iter().position(|&b| b == 0) else {
            return Err(bad(
                path,
                format!(
                    "truncated: the name of image {id} (byte {}) has no end",
                    r.at
                ),
            ));
        };
        let name = std::str::from_utf8(r.take(len, "an image name")?)
            .map_err(|_| bad(path, format!("the name of image {id} is not UTF-8")))?
            .to_owned();
        r.take(1, "a name's end")?;
        let points = r.count("a 2D point count", 24)?;
        r.take(points * 24, "2D points")?;
        let image = ColmapImage {
            id,
            qvec: q,
            tvec: t,
            camera_id,
            name,
        };
        check_image(path, &format!("byte {at}"), &image)?;
        images.push(image);
    }
    r.finish()?;
    Ok(images)
}

fn check_image(path: &Path, where_: &str, im: &ColmapImage) -> Result<()> {
    if im.name.is_empty() {
        return Err(bad(
            path,
            format!("{where_}: image {} has an empty name", im.id),
        ));
    }
    let norm = im.qvec.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(bad(
            path,
            format!(
                "{where_}: image {} ({}) has quaternion {:?} of norm {norm}, not a rotation",
                im.id, im.name, im.qvec
            ),
        ));
    }
    Ok(())
}

/// `points3D.bin`: count, then per point `u64 id, f64 xyz[3], u8 rgb[3], f64 error,`
/// `u64 n, (i32 image_id, i32 point2D_idx) x n`.
pub fn parse_points_bin(bytes: &[u8], path: &Path) -> Result<Vec<ColmapPoint>> {
    let mut r = Reader::new(bytes, path);
    let n = r.count("the point count", 51)?;
    let mut points = Vec::with_capacity(n);
    for _ in 0..n {
        r.u64("a point id")?;
        let mut xyz = [0.0; 3];
        for v in &mut xyz {
            *v = r.f64("a point coordinate")?;
        }
        let c = r.take(3, "a point colour")?;
        let error = r.f64("a point error")?;
        let track_length = r.count("a track length", 8)?;
        r.take(track_length * 8, "a track")?;
        points.push(ColmapPoint {
            xyz,
            rgb: [c[0], c[1], c[2]],
            error,
            track_length,
        });
    }
    r.finish()?;
    Ok(points)
}

/// The data lines of a text model file: `(line number, fields)`, comments and blank lines
/// skipped unless `keep_blank` (the 2D-point lines of `images.txt` may be empty).
fn lines(text: &str, keep_blank: bool) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(move |(i, l)| {
        let l = l.trim();
        if l.starts_with('#') || (l.is_empty() && !keep_blank) {
            None
        } else {
            Some((i + 1, l.split_whitespace().collect()))
        }
    })
}

fn field<T: std::str::FromStr>(path: &Path, line: usize, what: &str, s: &str) -> Result<T> {
    s.parse().map_err(|_| {
        bad(
            path,
            format!("line {line}: {what} {s:?} is not a valid number"),
        )
    })
}

fn finite(path: &Path, line: usize, what: &str, s: &str) -> Result<f64> {
    let v: f64 = field(path, line, what, s)?;
    if !v.is_finite() {
        return Err(bad(path, format!("line {line}: {what} is {v}")));
    }
    Ok(v)
}

/// `cameras.txt`: `CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]` per line.
pub fn parse_cameras_txt(text: &str, path: &Path) -> Result<BTreeMap<u32, ColmapCamera>> {
    let mut cameras = BTreeMap::new();
    for (line, f) in lines(text, false) {
        if f.len() < 4 {
            return Err(bad(
                path,
                format!("line {line}: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]"),
            ));
        }
        let id: u32 = field(path, line, "the camera id", f[0])?;
        let model =
            CameraModel::from_name(f[1]).map_err(|e| bad(path, format!("line {line}: {e}")))?;
        if f.len() != 4 + model.num_params() {
            return Err(bad(
                path,
                format!(
                    "line {line}: {} takes {} parameters, the line has {}",
                    model.name(),
                    model.num_params(),
                    f.len() - 4
                ),
            ));
        }
        let c = ColmapCamera {
            model,
            width: field(path, line, "the width", f[2])?,
            height: field(path, line, "the height", f[3])?,
            params: f[4..]
                .iter()
                .map(|s| finite(path, line, "a parameter", s))
                .collect::<Result<_>>()?,
        };
        check_camera(path, &format!("line {line}"), id, &c)?;
        if cameras.insert(id, c).is_some() {
            return Err(bad(
                path,
                format!("line {line}: camera id {id} appears twice"),
            ));
        }
    }
    Ok(cameras)
}

/// `images.txt`: two lines per image, `IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME` and its 2D
/// points (ignored here; the line may be empty).
pub fn parse_images_txt(text: &str, path: &Path) -> Result<Vec<ColmapImage>> {
    let mut images = Vec::new();
    let mut it = lines(text, true).peekable();
    while let Some((line, f)) = it.next() {
        if f.is_empty() {
            continue;
        }
        if f.len() < 10 {
            return Err(bad(
                path,
                format!("line {line}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME"),
            ));
        }
        let num = |i: usize, what: &str| finite(path, line, what, f[i]);
        let image = ColmapImage {
            id: field(path, line, "the image id", f[0])?,
            qvec: [num(1, "QW")?, num(2, "QX")?, num(3, "QY")?, num(4, "QZ")?],
            tvec: [num(5, "TX")?, num(6, "TY")?, num(7, "TZ")?],
            camera_id: field(path, line, "the camera id", f[8])?,
            // A name may hold spaces: everything after the camera id.
            name: f[9..].join(" "),
        };
        check_image(path, &format!("line {line}"), &image)?;
        images.push(image);
        // The 2D points line (possibly empty) belongs to this image.
        it.next();
    }
    Ok(images)
}

/// `points3D.txt`: `POINT3D_ID X Y Z R G B ERROR TRACK[]` per line.
pub fn parse_points_txt(text: &str, path: &Path) -> Result<Vec<ColmapPoint>> {
    let mut points = Vec::new();
    for (line, f) in lines(text, false) {
        if f.len() < 8 || (f.len() - 8) % 2 != 0 {
            return Err(bad(
                path,
                format!("line {line}: expected POINT3D_ID X Y Z R G B ERROR TRACK[] (pairs)"),
            ));
        }
        let c = |i: usize| field::<u8>(path, line, "a colour", f[i]);
        points.push(ColmapPoint {
            xyz: [
                finite(path, line, "X", f[1])?,
                finite(path, line, "Y", f[2])?,
                finite(path, line, "Z", f[3])?,
            ],
            rgb: [c(4)?, c(5)?, c(6)?],
            error: finite(path, line, "the error", f[7])?,
            track_length: (f.len() - 8) / 2,
        });
    }
    Ok(points)
}
