//! The crate's error type: every variant names the file and says what was wrong with it.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// What went wrong while loading a dataset. Each variant carries the file it concerns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened or read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The npz (zip) container is truncated or corrupt.
    #[error("{}: not a readable npz archive (truncated or corrupt?): {reason}", path.display())]
    Archive {
        /// The archive.
        path: PathBuf,
        /// What the zip reader reported.
        reason: String,
    },
    /// An array the layout requires is absent from the archive.
    #[error("{}: missing array `{key}` (the archive holds: {available})", path.display())]
    MissingKey {
        /// The archive.
        path: PathBuf,
        /// The missing array's name.
        key: String,
        /// The names the archive does hold, comma-separated.
        available: String,
    },
    /// An array's `.npy` header or data is malformed.
    #[error("{}: array `{key}` is not a valid .npy: {reason}", path.display())]
    Npy {
        /// The archive.
        path: PathBuf,
        /// The array's name.
        key: String,
        /// What was wrong.
        reason: String,
    },
    /// An array has a data type the loader does not accept.
    #[error("{}: array `{key}` has dtype {found}, expected {expected}", path.display())]
    Dtype {
        /// The archive.
        path: PathBuf,
        /// The array's name.
        key: String,
        /// The dtype found (numpy `descr`, e.g. `<i8`).
        found: String,
        /// The accepted dtypes.
        expected: &'static str,
    },
    /// An array has the wrong shape.
    #[error("{}: array `{key}` has shape {found:?}, expected {expected}", path.display())]
    Shape {
        /// The archive.
        path: PathBuf,
        /// The array's name.
        key: String,
        /// The shape found.
        found: Vec<usize>,
        /// The expected shape, in words (`(n, h, w, 3)`).
        expected: String,
    },
    /// A split has a different number of images and poses.
    #[error("{}: split `{split}` has {images} images but {poses} poses", path.display())]
    CountMismatch {
        /// The file.
        path: PathBuf,
        /// The split (`train`, `val`).
        split: String,
        /// Number of images.
        images: usize,
        /// Number of poses.
        poses: usize,
    },
    /// A camera-to-world matrix is not a finite rigid transform.
    #[error("{}: pose {index} of `{what}` is invalid: {source}", path.display())]
    Pose {
        /// The file.
        path: PathBuf,
        /// The array or split holding the pose.
        what: String,
        /// The pose's index in it.
        index: usize,
        /// Why the camera crate refused it.
        #[source]
        source: camera::Error,
    },
    /// The focal length, field of view or image size does not make valid intrinsics.
    #[error("{}: invalid intrinsics: {source}", path.display())]
    Intrinsics {
        /// The file.
        path: PathBuf,
        /// Why the camera crate refused them.
        #[source]
        source: camera::Error,
    },
    /// A JSON file is malformed or misses a field.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message (it names the missing field and the line).
        #[source]
        source: serde_json::Error,
    },
    /// A frame points at an image file that does not exist.
    #[error("{}: frame {frame} points at {}, which does not exist", json.display(), image.display())]
    MissingImage {
        /// The transforms file.
        json: PathBuf,
        /// The frame's index.
        frame: usize,
        /// The image path the frame resolves to.
        image: PathBuf,
    },
    /// An image file could not be decoded.
    #[error("{}: cannot decode image: {source}", path.display())]
    Image {
        /// The image.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },
    /// An image file is empty or is neither a PNG nor a JPEG.
    #[error("{}: not a PNG or JPEG image: {reason}", path.display())]
    ImageFormat {
        /// The image.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// An image's header claims more pixels than [`formats::MAX_IMAGE_PIXELS`]; it is refused
    /// before decoding.
    #[error(
        "{}: image header claims {width}x{height} pixels, more than the limit of {limit} pixels; refused before decoding",
        path.display()
    )]
    ImageTooLarge {
        /// The image.
        path: PathBuf,
        /// The width in the header.
        width: u64,
        /// The height in the header.
        height: u64,
        /// [`formats::MAX_IMAGE_PIXELS`].
        limit: u64,
    },
    /// An image's size differs from the split's or is not divisible by the downscale factor.
    #[error("{}: image is {width}x{height}, {reason}", path.display())]
    ImageSize {
        /// The image.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// Why that size does not fit.
        reason: String,
    },
    /// The downscale factor is 0.
    #[error("downscale factor must be >= 1, got {0}")]
    InvalidDownscale(u32),
    /// A split holds no frames.
    #[error("{}: split `{split}` has no frames", path.display())]
    EmptySplit {
        /// The file.
        path: PathBuf,
        /// The split.
        split: String,
    },
    /// Image buffer length does not match `n * height * width * 3`.
    #[error("split images hold {len} values, expected {n} x {height} x {width} x 3 = {expected}")]
    ImageBufferLength {
        /// Values given.
        len: usize,
        /// Number of images.
        n: usize,
        /// Image height.
        height: u32,
        /// Image width.
        width: u32,
        /// Values expected.
        expected: usize,
    },
    /// A JSON field is missing, of the wrong type, or has a value out of range
    /// (`fl_x <= 0`, `w` not a positive integer, a malformed `transform_matrix`, ...).
    #[error("{}: `{key}` {reason}", path.display())]
    Field {
        /// The file.
        path: PathBuf,
        /// The field, with its frame when it is one (`frames[3].transform_matrix`).
        key: String,
        /// What is wrong with it, with the value found.
        reason: String,
    },
    /// A JSON file holds `NaN` or `Infinity` (written by Python's `json.dump` for non-finite
    /// numbers), which JSON does not allow.
    #[error(
        "{}: line {line}, column {column}: NaN or Infinity is not valid JSON (a non-finite value, e.g. a NaN pose)",
        path.display()
    )]
    NonFiniteJson {
        /// The file.
        path: PathBuf,
        /// Line of the first offending token (1-based).
        line: usize,
        /// Its column (1-based).
        column: usize,
    },
    /// A frame states an image size (`w` or `h`) other than the dataset's: every frame of a
    /// transforms file must have one size (other intrinsics may differ per frame).
    #[error(
        "{}: frame {frame} has `{key}` = {value}, but the dataset's is {global}; all frames must have one image size",
        path.display()
    )]
    PerFrameIntrinsics {
        /// The file.
        path: PathBuf,
        /// The frame's index.
        frame: usize,
        /// The parameter (`w` or `h`).
        key: &'static str,
        /// The frame's value.
        value: f64,
        /// The dataset's value (top level, or else the first frame's).
        global: f64,
    },
    /// The lens distortion is invalid or cannot be inverted over the image.
    #[error("{}: distortion k1, k2, p1, p2 unusable: {source}", path.display())]
    Distortion {
        /// The file.
        path: PathBuf,
        /// Why the camera crate refused it.
        #[source]
        source: camera::Error,
    },
    /// A path that holds none of the known dataset layouts.
    #[error(
        "{}: {reason}; expected a course .npz file, a folder holding transforms_train.json (Blender) or transforms.json (instant-ngp / nerfstudio), or a transforms.json file",
        path.display()
    )]
    UnknownLayout {
        /// The path given.
        path: PathBuf,
        /// What was found there.
        reason: String,
    },
    /// A COLMAP model file that cannot be read as one (truncated, malformed, an unsupported
    /// camera model, an image whose photo is missing, ...).
    #[error("{}: {reason}", path.display())]
    Colmap {
        /// The model file.
        path: PathBuf,
        /// What is wrong, and where (byte offset or line).
        reason: String,
    },
    /// Per-view cameras that do not fit the split ([`crate::Split::with_view_cameras`]).
    #[error("per-view cameras: {reason}")]
    ViewCameras {
        /// What does not fit.
        reason: String,
    },
    /// A transparency that is not one value per pixel of a split.
    #[error("split transparency holds {len} values, expected one per pixel = {expected}")]
    TransparencyLength {
        /// Values given.
        len: usize,
        /// `n * height * width`.
        expected: usize,
    },
    /// A transparency value outside `[0, 1]`.
    #[error("split transparency [{index}] must be in [0, 1], got {value}")]
    TransparencyValue {
        /// Flat index of the value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// Two composites of one split ([`crate::split_transparency`]) of different sizes.
    #[error(
        "the split on black holds {black} values and the one on white {white}: not the same views and size"
    )]
    SplitsDiffer {
        /// Values of the split on black.
        black: usize,
        /// Values of the split on white.
        white: usize,
    },
    /// A split the data does not have ([`crate::load_split`]): no val split (none in the
    /// files and none held out), or test images from a layout other than Blender's.
    #[error("{}: has no {}", path.display(), missing_split(*split))]
    NoSplit {
        /// The dataset.
        path: PathBuf,
        /// The split asked for.
        split: crate::SplitKind,
    },
    /// A view index past the end of a split.
    #[error("view {view} is out of range: the split has {len} views")]
    ViewIndex {
        /// The index given.
        view: usize,
        /// Number of views.
        len: usize,
    },
    /// A flat pixel index past the end of an image.
    #[error("pixel index {index} is out of range: the image has {pixels} pixels")]
    PixelIndex {
        /// The index given.
        index: u32,
        /// `width * height`.
        pixels: usize,
    },
    /// A camera computation (rays, undistortion) refused its input.
    #[error("camera: {0}")]
    Camera(#[source] camera::Error),
}

/// What a dataset without `split` lacks, in words.
fn missing_split(split: crate::SplitKind) -> &'static str {
    match split {
        crate::SplitKind::Val => {
            "validation split (and no frames were held out: holdout_every = 0)"
        }
        crate::SplitKind::Test => {
            "test split with images (only a Blender folder's transforms_test.json has them)"
        }
        crate::SplitKind::Train => "training split",
    }
}
