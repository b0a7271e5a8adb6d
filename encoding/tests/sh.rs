//! The spherical-harmonics encoding: known values, its gradient against finite differences
//! (shared harness `gradcheck`), orthonormality and the addition theorem.
//!
//! Step. The outputs are cubic polynomials with coefficients up to ~3 on the unit ball, so the
//! central-difference truncation error is about `h^2 |f'''| / 6 ~ 3 h^2` and the f32 rounding
//! noise about `1e-7 sqrt(16) / (2h)`; `h = 1e-3` keeps both near 1e-4.

use encoding::{Encoding, Error, SphericalHarmonics};
use gradcheck::{assert_gradients, check, Config, Differentiable};
use proptest::prelude::*;

struct Sh {
    sh: SphericalHarmonics,
    d: Vec<f32>,
    scale: f32,
}

impl Differentiable for Sh {
    fn name(&self) -> String {
        format!("spherical harmonics, {} bands", self.sh.degree())
    }
    fn point(&self) -> Vec<f32> {
        self.d.clone()
    }
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.sh.encode(x).unwrap()
    }
    fn vjp(&self, x: &[f32], g: &[f32]) -> Vec<f32> {
        let mut gx = vec![0.0; x.len()];
        self.sh.backward(x, g, Some(&mut gx), &mut []).unwrap();
        gx.iter().map(|v| v * self.scale).collect()
    }
}

fn cfg() -> Config {
    Config::default().with_step(1e-3).with_tolerance(5e-4, 1e-3)
}

/// `n` unit directions on a Fibonacci sphere (f64).
fn fibonacci(n: usize) -> Vec<[f64; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect()
}

fn unit_dirs(n: usize) -> Vec<f32> {
    fibonacci(n)
        .iter()
        .flat_map(|d| d.map(|v| v as f32))
        .collect()
}

#[test]
fn values_at_plus_z_are_the_zonal_constants() {
    // At +z only the m = 0 terms survive, Y_l0(+z) = sqrt((2l+1) / (4 pi)):
    // 1/(2 sqrt(pi)) = 0.28209479, sqrt(3/(4pi)) = 0.48860251, sqrt(5/(4pi)) = 0.63078313,
    // sqrt(7/(4pi)) = 0.74635267.
    let y = SphericalHarmonics::new(4)
        .unwrap()
        .encode(&[0.0, 0.0, 1.0])
        .unwrap();
    let mut want = [0.0f32; 16];
    want[0] = 0.282_094_79;
    want[2] = 0.488_602_51;
    want[6] = 0.630_783_13;
    want[12] = 0.746_352_7;
    for k in 0..16 {
        assert!((y[k] - want[k]).abs() < 1e-6, "Y[{k}] = {}", y[k]);
    }
}

#[test]
fn values_at_plus_x_and_plus_y() {
    let sh = SphericalHarmonics::new(4).unwrap();
    let y = sh.encode(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]).unwrap();
    let (ex, ey) = (&y[..16], &y[16..]);
    // +x: Y3 = -C1, Y6 = -sqrt(5/(16pi)), Y8 = sqrt(15/(16pi)), Y13 = sqrt(21/(32pi)),
    // Y15 = -sqrt(35/(32pi)), all others 0.
    let mut wx = [0.0f32; 16];
    wx[0] = 0.282_094_79;
    wx[3] = -0.488_602_51;
    wx[6] = -0.315_391_57;
    wx[8] = 0.546_274_2;
    wx[13] = 0.457_045_8;
    wx[15] = -0.590_043_6;
    // +y: Y1 = -C1, Y6 = -0.31539157, Y8 = -0.5462742, Y9 = +0.5900436, Y11 = 0.4570458.
    let mut wy = [0.0f32; 16];
    wy[0] = 0.282_094_79;
    wy[1] = -0.488_602_51;
    wy[6] = -0.315_391_57;
    wy[8] = -0.546_274_2;
    wy[9] = 0.590_043_6;
    wy[11] = 0.457_045_8;
    for k in 0..16 {
        assert!((ex[k] - wx[k]).abs() < 1e-6, "+x Y[{k}] = {}", ex[k]);
        assert!((ey[k] - wy[k]).abs() < 1e-6, "+y Y[{k}] = {}", ey[k]);
    }
}

#[test]
fn lower_degrees_are_prefixes_of_degree_four() {
    let d = unit_dirs(7);
    let all = SphericalHarmonics::new(4).unwrap().encode(&d).unwrap();
    for deg in 1..=3 {
        let y = SphericalHarmonics::new(deg).unwrap().encode(&d).unwrap();
        let od = deg * deg;
        for r in 0..7 {
            assert_eq!(&y[r * od..(r + 1) * od], &all[r * 16..r * 16 + od]);
        }
    }
}

#[test]
fn degree_four_is_orthonormal_over_the_sphere() {
    // int Y_i Y_j dOmega ~ (4 pi / n) sum over a Fibonacci sphere (quadrature error ~1e-4 at
    // these degrees for n = 20,000).
    let n = 20_000;
    let y = SphericalHarmonics::new(4)
        .unwrap()
        .encode(&unit_dirs(n))
        .unwrap();
    let w = 4.0 * std::f64::consts::PI / n as f64;
    for i in 0..16 {
        for j in 0..16 {
            let s: f64 = (0..n)
                .map(|r| y[16 * r + i] as f64 * y[16 * r + j] as f64)
                .sum::<f64>()
                * w;
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((s - want).abs() < 1e-3, "<Y{i}, Y{j}> = {s}");
        }
    }
}

#[test]
fn gradient_at_ordinary_directions() {
    for deg in 1..=4 {
        let piece = Sh {
            sh: SphericalHarmonics::new(deg).unwrap(),
            d: unit_dirs(9),
            scale: 1.0,
        };
        let r = assert_gradients(&piece, &cfg(), 0.0);
        println!("{r:?}");
        assert_eq!(r.checked, 27);
    }
}

#[test]
fn gradient_along_the_axes() {
    let d = vec![
        1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0,
    ];
    let piece = Sh {
        sh: SphericalHarmonics::new(4).unwrap(),
        d,
        scale: 1.0,
    };
    let r = assert_gradients(&piece, &cfg(), 0.0);
    assert_eq!(r.checked, 18);
}

#[test]
fn a_one_percent_error_is_caught() {
    let piece = Sh {
        sh: SphericalHarmonics::new(4).unwrap(),
        d: unit_dirs(5),
        scale: 1.01,
    };
    assert!(check(&piece, &cfg()).is_err());
}

#[test]
fn results_are_bit_identical_for_any_thread_count() {
    let d = unit_dirs(20_000);
    let sh = SphericalHarmonics::new(4).unwrap();
    let g: Vec<f32> = (0..16 * 20_000).map(|i| (i % 13) as f32 - 6.0).collect();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let y = sh.encode(&d).unwrap();
                let mut gx = vec![0.0; d.len()];
                sh.backward(&d, &g, Some(&mut gx), &mut []).unwrap();
                (y, gx)
            })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

#[test]
fn bad_degree_is_an_error() {
    assert_eq!(
        SphericalHarmonics::new(5),
        Err(Error::OutOfRange {
            name: "degree",
            expected: "in 1..=4",
            got: 5.0
        })
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn band_power_is_constant_on_the_sphere(
        v in prop::array::uniform3(-1.0f64..1.0).prop_filter("not tiny", |v| {
            v.iter().map(|a| a * a).sum::<f64>() > 1e-2
        }),
    ) {
        // Addition theorem: sum_m Y_lm(d)^2 = (2l + 1) / (4 pi) for every unit d.
        let r = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        let d: Vec<f32> = v.iter().map(|a| (a / r) as f32).collect();
        let y = SphericalHarmonics::new(4).unwrap().encode(&d).unwrap();
        for l in 0..4usize {
            let p: f64 = y[l * l..(l + 1) * (l + 1)].iter().map(|&a| a as f64 * a as f64).sum();
            let want = (2 * l + 1) as f64 / (4.0 * std::f64::consts::PI);
            prop_assert!((p - want).abs() < 2e-6, "band {}: {} vs {}", l, p, want);
        }
    }
}
