//! Zip archives and `.npz` files (a zip of `NAME.npy` members, as `np.savez` writes), and the
//! members of small valid course-layout npz files to break one member at a time.
//!
//! Archives are written by the `zip` crate, the one `scene` reads them with. The npz writers
//! take members named by any string type (`&str` or `String`); the zip writers take
//! [`Member`]s, so that `("a.npy".into(), bytes)` needs no annotation.

use std::io::{Cursor, Write};
use std::path::Path;

use crate::npy::{npy, npy_f64};

/// One archive member: its name and its bytes.
pub type Member = (String, Vec<u8>);

fn zip_with(members: &[Member], method: zip::CompressionMethod) -> Vec<u8> {
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(method);
    for (name, data) in members {
        zip.start_file(name.as_str(), opts).unwrap();
        zip.write_all(data).unwrap();
    }
    zip.finish().unwrap().into_inner()
}

/// A zip archive of stored (uncompressed) members `(name, bytes)`, in order, as `np.savez`
/// writes.
pub fn zip_stored(members: &[Member]) -> Vec<u8> {
    zip_with(members, zip::CompressionMethod::Stored)
}

/// A zip archive of deflated members `(name, bytes)`, in order, as `np.savez_compressed`
/// writes.
pub fn zip_deflated(members: &[Member]) -> Vec<u8> {
    zip_with(members, zip::CompressionMethod::Deflated)
}

fn named<S: AsRef<str>>(members: &[(S, Vec<u8>)]) -> Vec<Member> {
    members
        .iter()
        .map(|(n, b)| (format!("{}.npy", n.as_ref()), b.clone()))
        .collect()
}

/// The bytes of an npz: every member `(NAME, npy bytes)` stored as `NAME.npy`.
pub fn npz<S: AsRef<str>>(members: &[(S, Vec<u8>)]) -> Vec<u8> {
    zip_stored(&named(members))
}

/// The bytes of a compressed npz: every member `(NAME, npy bytes)` deflated as `NAME.npy`.
pub fn npz_deflated<S: AsRef<str>>(members: &[(S, Vec<u8>)]) -> Vec<u8> {
    zip_deflated(&named(members))
}

/// Writes [`npz`]`(members)` (stored, uncompressed) at `path`.
pub fn write_npz<S: AsRef<str>>(path: &Path, members: &[(S, Vec<u8>)]) {
    std::fs::write(path, npz(members)).unwrap();
}

/// Writes [`npz_deflated`]`(members)` (compressed) at `path`.
pub fn write_npz_deflated<S: AsRef<str>>(path: &Path, members: &[(S, Vec<u8>)]) {
    std::fs::write(path, npz_deflated(members)).unwrap();
}

/// Camera-to-world 4x4 (row-major) of a camera at `(0, 0, z)` with identity rotation.
pub fn pose_at(z: f64) -> [f64; 16] {
    [
        1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., z, 0., 0., 0., 1.,
    ]
}

/// The members of a valid course npz, in this order: `images_train` (`train` views),
/// `c2ws_train`, `images_val` (one view), `c2ws_val`, `c2ws_test` (`test` poses, omitted when
/// 0) and `focal`. Views are `side x side` u8 RGB whose byte `i` is `i * step % 256`; view
/// (or pose) `i` is [`pose_at`]`(4 + i)`; every pose array is f64.
pub fn course_npz_members(
    train: usize,
    side: usize,
    step: usize,
    test: usize,
    focal: f64,
) -> Vec<Member> {
    let poses = |k: usize| -> Vec<f64> { (0..k).flat_map(|i| pose_at(4.0 + i as f64)).collect() };
    let images = |k: usize| -> Vec<u8> {
        (0..k * side * side * 3)
            .map(|i| (i * step % 256) as u8)
            .collect()
    };
    let mut m: Vec<Member> = vec![
        (
            "images_train".into(),
            npy("|u1", &[train, side, side, 3], &images(train)),
        ),
        ("c2ws_train".into(), npy_f64(&[train, 4, 4], &poses(train))),
        (
            "images_val".into(),
            npy("|u1", &[1, side, side, 3], &images(1)),
        ),
        ("c2ws_val".into(), npy_f64(&[1, 4, 4], &poses(1))),
    ];
    if test > 0 {
        m.push(("c2ws_test".into(), npy_f64(&[test, 4, 4], &poses(test))));
    }
    m.push(("focal".into(), npy_f64(&[], &[focal])));
    m
}

/// The members of a valid tiny course npz: `n` train views of 2x2 pixels (bytes `i * 10`),
/// one val view, two test poses, focal 2 ([`course_npz_members`]`(n, 2, 10, 2, 2.0)`).
pub fn tiny_npz_members(n: usize) -> Vec<Member> {
    course_npz_members(n, 2, 10, 2, 2.0)
}

/// The members of a valid small course npz: `n` train views of 4x4 pixels (bytes `i * 7`),
/// one val view, no test poses, focal 4 ([`course_npz_members`]`(n, 4, 7, 0, 4.0)`).
pub fn small_npz_members(n: usize) -> Vec<Member> {
    course_npz_members(n, 4, 7, 0, 4.0)
}

/// `members` with member `name` replaced by `bytes` (moved to the end), or added.
pub fn with_member(mut members: Vec<Member>, name: &str, bytes: Vec<u8>) -> Vec<Member> {
    members.retain(|(n, _)| n != name);
    members.push((name.into(), bytes));
    members
}

/// `members` without member `name`.
pub fn without_member(mut members: Vec<Member>, name: &str) -> Vec<Member> {
    members.retain(|(n, _)| n != name);
    members
}

#[cfg(test)]
mod tests {
    use std::io::Read;

    use super::*;

    fn read(bytes: Vec<u8>) -> Vec<(String, zip::CompressionMethod, Vec<u8>)> {
        let mut z = zip::ZipArchive::new(Cursor::new(bytes)).unwrap();
        (0..z.len())
            .map(|i| {
                let mut f = z.by_index(i).unwrap();
                let mut data = Vec::new();
                f.read_to_end(&mut data).unwrap();
                (f.name().unwrap().to_string(), f.compression(), data)
            })
            .collect()
    }

    #[test]
    fn npz_members_are_named_npy_in_order() {
        let m = with_member(small_npz_members(2), "focal", vec![1, 2]);
        let m = without_member(m, "c2ws_val");
        let got = read(npz(&m));
        let names: Vec<&str> = got.iter().map(|(n, _, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "images_train.npy",
                "c2ws_train.npy",
                "images_val.npy",
                "focal.npy"
            ]
        );
        assert!(got
            .iter()
            .all(|(_, c, _)| *c == zip::CompressionMethod::Stored));
        assert_eq!(got[3].2, [1, 2]);
        let deflated = read(npz_deflated(&[("a", vec![0; 100])]));
        assert_eq!(deflated[0].1, zip::CompressionMethod::Deflated);
        assert_eq!(deflated[0].2, [0; 100]);
    }

    #[test]
    fn tiny_members_hold_the_documented_values() {
        let m = tiny_npz_members(3);
        assert_eq!(m.len(), 6);
        assert_eq!(m[0].0, "images_train");
        let images = &m[0].1[m[0].1.len() - 3 * 12..];
        assert_eq!(&images[..3], [0, 10, 20]);
        assert_eq!(m[5].0, "focal");
    }
}
