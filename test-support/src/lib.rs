//! Fixture writers shared by the workspace's tests and the fuzz seed generator
//! (`fuzz/seedgen`): small input files crafted in code, so that no test copies one from a data
//! folder and no two tests keep their own copy of a writer.
//!
//! - [`npy`]: version-1 `.npy` arrays, with a well-formed header or any header text.
//! - [`npz`]: zip archives (stored or deflated), `.npz` files of named arrays, and the members
//!   of small valid course-layout npz files (`images_*`, `c2ws_*`, `focal`).
//! - [`png`]: PNGs through the `image` encoder (every pixel format it writes), and by hand: a
//!   palette PNG, any IHDR over any pixel rows, and a header that claims an absurd size.
//! - [`flags`]: the tiny-model flag lists of the command-line tests.
//! - [`fs`]: what a test wrote (the sorted entries of a directory).
//! - [`rays`]: the samples of one ray of the volume stability study.
//!
//! Test code only: every function panics on an I/O or encoder error. It is a dev-dependency of
//! the crates whose tests use it and is never published.
//!
//! ```
//! use test_support::npz::{npz, tiny_npz_members, with_member};
//! use test_support::npy::npy_f64;
//!
//! let members = with_member(tiny_npz_members(3), "focal", npy_f64(&[], &[-1.0]));
//! let bytes = npz(&members);
//! assert_eq!(&bytes[..2], b"PK");
//! ```

pub mod flags;
pub mod fs;
pub mod npy;
pub mod npz;
pub mod png;
pub mod rays;
