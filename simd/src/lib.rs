//! Which SIMD kernel family the workspace's hot loops run: detected once at run time, or
//! forced with the `NERF_SIMD` environment variable.
//!
//! Every crate with hand-written kernels (`mlp`'s matrix products, `encoding`'s hash grid and
//! positional encoding, ...) has one family per [`Path`]:
//!
//! | path | needs | vector width |
//! | --- | --- | --- |
//! | [`Path::Avx512`] | x86-64 with AVX-512F, AVX2 and FMA | 512 bits (16 f32) |
//! | [`Path::Avx2`] | x86-64 with AVX2 and FMA | 256 bits (8 f32) |
//! | [`Path::Neon`] | aarch64 (NEON is part of the base ISA) | 128 bits (4 f32) |
//! | [`Path::Scalar`] | any CPU | 1 f32 (portable Rust, no intrinsics) |
//!
//! [`active`] is the path that runs: the best one the CPU supports ([`best`]), unless
//! `NERF_SIMD=avx512|avx2|neon|scalar` names another. A named path the CPU lacks is an error
//! ([`from_env`] returns it; programs check it first so that a user sees one line, not a
//! panic). Kernels also take a [`Path`] explicitly, so tests compare every supported path
//! with the scalar one in one process ([`supported`] lists them), and say which ones this CPU
//! could not run ([`unsupported`]).
//!
//! ```
//! let p = simd::active();
//! assert!(p.is_supported());
//! assert!(simd::supported().contains(&simd::Path::Scalar));
//! assert_eq!("avx2".parse::<simd::Path>().unwrap(), simd::Path::Avx2);
//! ```

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

/// The environment variable that forces a path.
pub const ENV: &str = "NERF_SIMD";

/// A kernel family: one instruction set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Path {
    /// Portable Rust loops, no intrinsics: the reference every other path is tested against.
    Scalar,
    /// ARM NEON (aarch64): 4 f32 lanes, 32 vector registers.
    Neon,
    /// x86-64 AVX2 + FMA: 8 f32 lanes, 16 ymm registers.
    Avx2,
    /// x86-64 AVX-512F (+ AVX2, FMA): 16 f32 lanes, 32 zmm registers and mask registers.
    Avx512,
}

impl Path {
    /// Every path, scalar first.
    pub const ALL: [Path; 4] = [Path::Scalar, Path::Neon, Path::Avx2, Path::Avx512];

    /// The name `NERF_SIMD` takes and reports print: `avx512`, `avx2`, `neon`, `scalar`.
    pub fn name(self) -> &'static str {
        match self {
            Path::Scalar => "scalar",
            Path::Neon => "neon",
            Path::Avx2 => "avx2",
            Path::Avx512 => "avx512",
        }
    }

    /// f32 lanes of one vector register (1 for scalar).
    pub fn lanes(self) -> usize {
        match self {
            Path::Scalar => 1,
            Path::Neon => 4,
            Path::Avx2 => 8,
            Path::Avx512 => 16,
        }
    }

    /// Whether this CPU can run the path (detected at run time; cached by std).
    pub fn is_supported(self) -> bool {
        match self {
            Path::Scalar => true,
            Path::Avx2 => x86_has(&["avx2", "fma"]),
            Path::Avx512 => x86_has(&["avx512f", "avx2", "fma"]),
            Path::Neon => neon_detected(),
        }
    }

    /// What the path needs, for error messages.
    fn needs(self) -> &'static str {
        match self {
            Path::Scalar => "nothing",
            Path::Neon => "an aarch64 CPU (NEON)",
            Path::Avx2 => "an x86-64 CPU with AVX2 and FMA",
            Path::Avx512 => "an x86-64 CPU with AVX-512F, AVX2 and FMA",
        }
    }
}

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a path name was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// Not one of the four names.
    #[error("{ENV}={0} is not a kernel path: use avx512, avx2, neon or scalar")]
    Unknown(String),
    /// A path this CPU cannot run.
    #[error("{ENV}={path}: this CPU cannot run it (it needs {needs}); supported here: {here}")]
    Unsupported {
        /// The path asked for.
        path: Path,
        /// What it needs.
        needs: &'static str,
        /// The supported paths, comma-separated.
        here: String,
    },
}

impl FromStr for Path {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        match s.trim().to_ascii_lowercase().as_str() {
            "scalar" => Ok(Path::Scalar),
            "neon" => Ok(Path::Neon),
            "avx2" => Ok(Path::Avx2),
            "avx512" | "avx-512" => Ok(Path::Avx512),
            _ => Err(Error::Unknown(s.to_string())),
        }
    }
}

fn x86_has(features: &[&str]) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        features.iter().all(|f| match *f {
            "avx2" => std::arch::is_x86_feature_detected!("avx2"),
            "fma" => std::arch::is_x86_feature_detected!("fma"),
            "avx512f" => std::arch::is_x86_feature_detected!("avx512f"),
            _ => false,
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = features;
        false
    }
}

fn neon_detected() -> bool {
    #[cfg(target_arch = "aarch64")]
    {
        std::arch::is_aarch64_feature_detected!("neon")
    }
    #[cfg(not(target_arch = "aarch64"))]
    {
        false
    }
}

/// The fastest path this CPU supports (AVX-512, then AVX2, then NEON, then scalar).
pub fn best() -> Path {
    *Path::ALL
        .iter()
        .rev()
        .find(|p| p.is_supported())
        .unwrap_or(&Path::Scalar)
}

/// The paths this CPU supports, scalar first.
pub fn supported() -> Vec<Path> {
    Path::ALL.into_iter().filter(|p| p.is_supported()).collect()
}

/// The paths this CPU cannot run (tests print these as "not testable on this CPU").
pub fn unsupported() -> Vec<Path> {
    Path::ALL
        .into_iter()
        .filter(|p| !p.is_supported())
        .collect()
}

/// Checks a path name (as `NERF_SIMD` would hold it) against this CPU.
pub fn parse_supported(name: &str) -> Result<Path, Error> {
    let path: Path = name.parse()?;
    if path.is_supported() {
        Ok(path)
    } else {
        Err(Error::Unsupported {
            path,
            needs: path.needs(),
            here: supported()
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(", "),
        })
    }
}

/// The path `NERF_SIMD` asks for (checked against this CPU), or [`best`] when it is unset or
/// empty.
pub fn from_env() -> Result<Path, Error> {
    match std::env::var(ENV) {
        Ok(v) if !v.trim().is_empty() => parse_supported(&v),
        _ => Ok(best()),
    }
}

/// The path every kernel runs unless told otherwise: [`from_env`], read once per process.
///
/// # Panics
/// When `NERF_SIMD` names an unknown path or one this CPU lacks. Programs call [`from_env`]
/// first and report its error instead (the `nerf` binary exits with it), so only a library
/// user who set a bad value sees this, with the same message.
pub fn active() -> Path {
    static ACTIVE: OnceLock<Result<Path, Error>> = OnceLock::new();
    match ACTIVE.get_or_init(from_env) {
        Ok(p) => *p,
        Err(e) => panic!("{e}"),
    }
}

/// One line for logs and benchmark tables: the active path and what the CPU supports, e.g.
/// `kernels: avx2 (supported: scalar, avx2)`.
pub fn describe() -> String {
    format!(
        "kernels: {} (supported: {})",
        active(),
        supported()
            .iter()
            .map(|p| p.name())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for p in Path::ALL {
            assert_eq!(p.name().parse::<Path>().unwrap(), p);
            assert_eq!(p.to_string(), p.name());
        }
        assert_eq!(" AVX512 ".parse::<Path>().unwrap(), Path::Avx512);
        assert!(matches!("sse".parse::<Path>(), Err(Error::Unknown(_))));
    }

    #[test]
    fn scalar_always_supported_and_best_is_supported() {
        assert!(Path::Scalar.is_supported());
        assert!(best().is_supported());
        let s = supported();
        assert_eq!(s[0], Path::Scalar);
        assert_eq!(*s.last().unwrap(), best());
        assert_eq!(s.len() + unsupported().len(), 4);
    }

    #[test]
    fn x86_and_arm_are_exclusive() {
        assert!(!(Path::Neon.is_supported() && Path::Avx2.is_supported()));
        // AVX-512 implies AVX2 on every CPU that has it.
        if Path::Avx512.is_supported() {
            assert!(Path::Avx2.is_supported());
        }
    }

    #[test]
    fn unsupported_path_is_refused_with_what_it_needs() {
        for p in unsupported() {
            let e = parse_supported(p.name()).unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("NERF_SIMD={p}")), "{msg}");
            assert!(msg.contains("supported here: scalar"), "{msg}");
        }
        for p in supported() {
            assert_eq!(parse_supported(p.name()).unwrap(), p);
        }
    }

    #[test]
    fn active_is_supported() {
        assert!(active().is_supported());
        assert!(describe().starts_with("kernels: "));
    }
}
