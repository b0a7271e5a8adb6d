//! Real spherical-harmonics encoding of directions, forward and backward.

use crate::{validate, Encoding, Error};

/// The largest accepted number of bands (`degree`): 4 bands, 16 outputs.
pub const MAX_SH_DEGREE: usize = 4;

/// Rows per parallel task (a fixed split, so results do not depend on the thread count).
const ROWS_PER_TASK: usize = 4096;

// Normalisation constants, as in tiny-cuda-nn's `SphericalHarmonics` (sqrt((2l+1)/(4 pi)
// (l-m)!/(l+m)!) times the Legendre factors).
const C0: f32 = 0.282_094_79; // 1 / (2 sqrt(pi))
const C1: f32 = 0.488_602_51; // sqrt(3 / (4 pi))
const C2A: f32 = 1.092_548_4; // sqrt(15 / (4 pi))
const C2B: f32 = 0.946_174_7; // 3 sqrt(5 / (16 pi))
const C2C: f32 = 0.315_391_57; // sqrt(5 / (16 pi))
const C2D: f32 = 0.546_274_2; // sqrt(15 / (16 pi))
const C3A: f32 = 0.590_043_6; // sqrt(35 / (32 pi))
const C3B: f32 = 2.890_611_4; // sqrt(105 / (4 pi))
const C3C: f32 = 0.457_045_8; // sqrt(21 / (32 pi))
const C3D: f32 = 0.373_176_33; // sqrt(7 / (16 pi))
const C3E: f32 = 1.445_305_7; // sqrt(105 / (16 pi))

/// Real spherical harmonics of unit directions with `degree` bands (1 to 4), `degree^2`
/// outputs, in tiny-cuda-nn's order and signs (`Y_l^m`, `m = -l..=l` within band `l`):
///
/// ```text
/// band 0: 0.28209479
/// band 1: -0.48860251 y, 0.48860251 z, -0.48860251 x
/// band 2: 1.0925484 xy, -1.0925484 yz, 0.94617470 z^2 - 0.31539157, -1.0925484 xz,
///         0.54627421 (x^2 - y^2)
/// band 3: 0.59004359 y (y^2 - 3 x^2), 2.8906114 xyz, 0.45704580 y (1 - 5 z^2),
///         0.37317633 z (5 z^2 - 3), 0.45704580 x (1 - 5 z^2), 1.4453057 z (x^2 - y^2),
///         0.59004359 x (3 y^2 - x^2)
/// ```
///
/// `x: [n, 3]` are directions `(x, y, z)`, `out: [n, degree^2]`. The polynomials are
/// evaluated as given, without normalising: on unit directions they are orthonormal over the
/// sphere; the caller passes unit vectors (ray directions). The backward is the gradient of
/// these polynomials, `dL/dd = sum_k g_k dY_k/dd` (no projection onto the sphere). Rows run
/// in fixed chunks in parallel; results do not depend on the thread count.
///
/// ```
/// use encoding::{Encoding, SphericalHarmonics};
///
/// let sh = SphericalHarmonics::new(2)?;
/// assert_eq!(sh.output_dim(), 4);
/// // d = +z: [1 / (2 sqrt(pi)), 0, sqrt(3 / (4 pi)), 0]
/// let y = sh.encode(&[0.0, 0.0, 1.0])?;
/// let want = [0.282_094_8, 0.0, 0.488_602_5, 0.0];
/// assert!(y.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6));
/// # Ok::<(), encoding::Error>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SphericalHarmonics {
    degree: usize,
}

impl SphericalHarmonics {
    /// Spherical harmonics with `degree` bands (`degree^2` outputs).
    ///
    /// Errors: `degree` outside `1..=MAX_SH_DEGREE`.
    pub fn new(degree: usize) -> Result<Self, Error> {
        if !(1..=MAX_SH_DEGREE).contains(&degree) {
            return Err(Error::OutOfRange {
                name: "degree",
                expected: "in 1..=4",
                got: degree as f64,
            });
        }
        Ok(SphericalHarmonics { degree })
    }

    /// Number of bands.
    pub fn degree(&self) -> usize {
        self.degree
    }

    fn forward_rows(&self, x: &[f32], out: &mut [f32]) {
        let od = self.output_dim();
        for (d, o) in x.chunks_exact(3).zip(out.chunks_exact_mut(od)) {
            let all = sh16(d[0], d[1], d[2]);
            o.copy_from_slice(&all[..od]);
        }
    }

    fn backward_rows(&self, x: &[f32], g: &[f32], gx: &mut [f32]) {
        let od = self.output_dim();
        for ((d, gr), gxr) in x
            .chunks_exact(3)
            .zip(g.chunks_exact(od))
            .zip(gx.chunks_exact_mut(3))
        {
            let mut g16 = [0.0f32; 16];
            g16[..od].copy_from_slice(gr);
            gxr.copy_from_slice(&sh16_vjp(d[0], d[1], d[2], &g16));
        }
    }
}

/// All 16 values of bands 0..=3 at `(x, y, z)`.
#[inline(always)]
fn sh16(x: f32, y: f32, z: f32) -> [f32; 16] {
    let (x2, y2, z2) = (x * x, y * y, z * z);
    [
        C0,
        -C1 * y,
        C1 * z,
        -C1 * x,
        C2A * x * y,
        -C2A * y * z,
        C2B * z2 - C2C,
        -C2A * x * z,
        C2D * (x2 - y2),
        C3A * y * (y2 - 3.0 * x2),
        C3B * x * y * z,
        C3C * y * (1.0 - 5.0 * z2),
        C3D * z * (5.0 * z2 - 3.0),
        C3C * x * (1.0 - 5.0 * z2),
        C3E * z * (x2 - y2),
        C3A * x * (3.0 * y2 - x2),
    ]
}

/// `sum_k g_k dY_k/d(x, y, z)` (unused bands have `g_k = 0`).
#[inline(always)]
fn sh16_vjp(x: f32, y: f32, z: f32, g: &[f32; 16]) -> [f32; 3] {
    let (x2, y2, z2) = (x * x, y * y, z * z);
    let mut dx = -C1 * g[3];
    let mut dy = -C1 * g[1];
    let mut dz = C1 * g[2];
    // band 2
    dx += C2A * y * g[4] - C2A * z * g[7] + 2.0 * C2D * x * g[8];
    dy += C2A * x * g[4] - C2A * z * g[5] - 2.0 * C2D * y * g[8];
    dz += -C2A * y * g[5] + 2.0 * C2B * z * g[6] - C2A * x * g[7];
    // band 3
    dx += -6.0 * C3A * x * y * g[9]
        + C3B * y * z * g[10]
        + C3C * (1.0 - 5.0 * z2) * g[13]
        + 2.0 * C3E * x * z * g[14]
        + 3.0 * C3A * (y2 - x2) * g[15];
    dy += 3.0 * C3A * (y2 - x2) * g[9] + C3B * x * z * g[10] + C3C * (1.0 - 5.0 * z2) * g[11]
        - 2.0 * C3E * y * z * g[14]
        + 6.0 * C3A * x * y * g[15];
    dz += C3B * x * y * g[10] - 10.0 * C3C * y * z * g[11] + C3D * (15.0 * z2 - 3.0) * g[12]
        - 10.0 * C3C * x * z * g[13]
        + C3E * (x2 - y2) * g[14];
    [dx, dy, dz]
}

impl Encoding for SphericalHarmonics {
    fn input_dim(&self) -> usize {
        3
    }

    fn output_dim(&self) -> usize {
        self.degree * self.degree
    }

    validate::row_wise_forward_backward!(ROWS_PER_TASK);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degree_out_of_range_is_an_error() {
        for d in [0, 5] {
            let e = SphericalHarmonics::new(d).unwrap_err();
            assert_eq!(e.to_string(), format!("degree must be in 1..=4, got {d}"));
        }
        let dims: Vec<usize> = (1..=4)
            .map(|d| SphericalHarmonics::new(d).unwrap().output_dim())
            .collect();
        assert_eq!(dims, [1, 4, 9, 16]);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let sh = SphericalHarmonics::new(3).unwrap();
        let mut out = vec![0.0; 9];
        assert!(sh.forward(&[0.0; 2], &mut out).is_err());
        assert!(sh.forward(&[0.0; 3], &mut out[..8]).is_err());
        assert!(sh.forward(&[0.0, 0.0, f32::NAN], &mut out).is_err());
        let mut gx = [0.0; 3];
        assert!(matches!(
            sh.backward(&[0.0; 3], &[0.0; 9], Some(&mut gx), &mut [0.0]),
            Err(Error::ParamsLength { .. })
        ));
        assert!(sh
            .backward(&[0.0; 3], &[0.0; 8], Some(&mut gx), &mut [])
            .is_err());
        assert!(sh
            .backward(&[f32::NAN, 0.0, 0.0], &[0.0; 9], None, &mut [])
            .is_err());
    }
}
