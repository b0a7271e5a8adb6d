//! Every kernel path this CPU supports gives the same bits as the portable scalar path.
//!
//! The design promises that each element of C is summed over k in an order fixed by k alone
//! (K blocks of 256, split-K chunks fixed by k, fused multiply-adds throughout), so the
//! AVX-512, AVX2, NEON and scalar families agree bit for bit, whatever their tile sizes, the
//! thread count, or whether B was packed. These tests check that on many shapes (edge tiles,
//! sizes that are no multiple of any tile, k across K-block and split-K boundaries), with
//! `beta = 0` over NaN in C, bias and ReLU, transposed views and packed B, on one and two
//! threads; the scalar path itself is checked against an f64 product. Paths this CPU cannot
//! run are listed in the test output (not testable here).

use mlp::gemm::{
    sgemm_on, sgemm_packed, sgemm_packed_serial, sgemm_tn_accumulate_on, sgemm_with_on,
    sgemm_with_serial_on, Epilogue, MatRef, PackedB, Path,
};

// `values` (deterministic values in [-1, 1), a small LCG) and `in_pool`, shared with the unit
// tests of `src/gemm/mod.rs`.
#[path = "common/gemm.rs"]
mod gemm_common;
use gemm_common::{in_pool, values};

/// Under user-mode emulation (the aarch64 cross-build runs under qemu) the shapes are cut down.
const EMULATED: bool = cfg!(target_arch = "aarch64");

fn note_untestable() {
    let msg = format!(
        "gemm kernel paths tested: {:?}; not testable on this CPU: {:?}",
        simd::supported(),
        simd::unsupported()
    );
    println!("{msg}");
    eprintln!("{msg}");
}

fn same_bits(x: &[f32], y: &[f32]) -> Option<usize> {
    x.iter()
        .zip(y)
        .position(|(a, b)| a.to_bits() != b.to_bits())
        .or((x.len() != y.len()).then_some(usize::MAX))
}

/// One case: `C = epi(alpha op(A) op(B) + beta C)`.
#[derive(Clone, Copy, Debug)]
struct Case {
    m: usize,
    k: usize,
    n: usize,
    ta: bool,
    tb: bool,
    alpha: f32,
    beta: f32,
    /// 0: none, 1: bias, 2: bias + ReLU, 3: ReLU only.
    epi: u8,
}

struct Data {
    a: Vec<f32>,
    b: Vec<f32>,
    bias: Vec<f32>,
    c0: Vec<f32>,
}

impl Case {
    fn data(&self) -> Data {
        let seed = (self.m * 31 + self.k * 7 + self.n) as u64;
        let mut c0 = values(self.m * self.n, seed + 3);
        if self.beta == 0.0 {
            // beta = 0 must not read C: NaN there must not reach the result.
            c0.iter_mut().step_by(3).for_each(|x| *x = f32::NAN);
        }
        Data {
            a: values(self.m * self.k, seed),
            b: values(self.k * self.n, seed + 1),
            // Some negative outputs are clamped by the ReLU, some bias values are large.
            bias: values(self.n, seed + 2).iter().map(|x| 2.0 * x).collect(),
            c0,
        }
    }

    fn views<'a>(&self, d: &'a Data) -> (MatRef<'a>, MatRef<'a>, Epilogue<'a>) {
        let a = if self.ta {
            MatRef::row_major(&d.a, self.k, self.m).t()
        } else {
            MatRef::row_major(&d.a, self.m, self.k)
        };
        let b = if self.tb {
            MatRef::row_major(&d.b, self.n, self.k).t()
        } else {
            MatRef::row_major(&d.b, self.k, self.n)
        };
        let epi = Epilogue {
            bias: (self.epi == 1 || self.epi == 2).then_some(&d.bias[..]),
            relu: self.epi >= 2,
        };
        (a, b, epi)
    }

    /// The results of every entry point on `path`: parallel on 1 and 2 threads, serial, and
    /// packed (parallel and serial).
    fn run(&self, path: Path, d: &Data) -> Vec<(&'static str, Vec<f32>)> {
        let (a, b, epi) = self.views(d);
        let mut out = Vec::new();
        for (name, threads) in [("parallel, 1 thread", 1), ("parallel, 2 threads", 2)] {
            let c = in_pool(threads, || {
                let mut c = d.c0.clone();
                sgemm_with_on(path, self.alpha, a, b, self.beta, &mut c, epi);
                c
            });
            out.push((name, c));
        }
        let mut c = d.c0.clone();
        sgemm_with_serial_on(path, self.alpha, a, b, self.beta, &mut c, epi);
        out.push(("serial", c));
        let packed = PackedB::new_for(path, b);
        assert_eq!(packed.path(), path);
        let c = in_pool(2, || {
            let mut c = d.c0.clone();
            sgemm_packed(self.alpha, a, &packed, self.beta, &mut c, epi);
            c
        });
        out.push(("packed, 2 threads", c));
        let mut c = d.c0.clone();
        sgemm_packed_serial(self.alpha, a, &packed, self.beta, &mut c, epi);
        out.push(("packed, serial", c));
        out
    }

    /// The product by the definition in f64, and a tolerance for f32 sums of k terms.
    fn check_against_f64(&self, d: &Data, got: &[f32]) {
        let (a, b, epi) = self.views(d);
        let at = |v: &MatRef<'_>, i: usize, j: usize| v.data[i * v.row_stride + j * v.col_stride];
        let tol = 2e-6 * (self.k as f64).sqrt() * 8.0;
        // Every row of small products; of large ones a sample, the edges included.
        let step = (self.m * self.n * self.k / 2_000_000).clamp(1, 7);
        for i in (0..self.m).filter(|&i| i % step == 0 || i + 1 == self.m) {
            for j in 0..self.n {
                let (mut s, mut mag) = (0.0f64, 0.0f64);
                for p in 0..self.k {
                    let t = at(&a, i, p) as f64 * at(&b, p, j) as f64;
                    s += t;
                    mag += t.abs();
                }
                let mut y = self.alpha as f64 * s;
                if self.beta != 0.0 {
                    y += self.beta as f64 * d.c0[i * self.n + j] as f64;
                }
                if let Some(bias) = epi.bias {
                    y += bias[j] as f64;
                }
                if epi.relu {
                    y = y.max(0.0);
                }
                let g = got[i * self.n + j] as f64;
                assert!(
                    (g - y).abs() <= tol * (1.0 + mag + y.abs()),
                    "{self:?}: C[{i}, {j}] = {g}, want {y}"
                );
            }
        }
    }
}

/// Runs every case on every supported path and compares with the scalar path bit for bit.
fn check_cases(cases: &[Case]) {
    note_untestable();
    for case in cases {
        let d = case.data();
        let reference = case.run(Path::Scalar, &d);
        let want = &reference[2].1;
        case.check_against_f64(&d, want);
        for path in simd::supported() {
            let got = if path == Path::Scalar {
                reference.clone()
            } else {
                case.run(path, &d)
            };
            for (name, c) in &got {
                if let Some(at) = same_bits(c, want) {
                    panic!(
                        "{path} ({name}) differs from scalar at {at}: {case:?}: {} vs {}",
                        c.get(at).copied().unwrap_or(f32::NAN),
                        want.get(at).copied().unwrap_or(f32::NAN)
                    );
                }
            }
        }
    }
}

/// The (alpha, beta, epilogue) variants each shape runs with.
fn variants(m: usize, k: usize, n: usize, ta: bool, tb: bool) -> Vec<Case> {
    [
        (1.0, 0.0, 0),
        (1.0, 0.0, 2),
        (0.5, 1.0, 1),
        (-1.5, -0.5, 3),
        (1.0, 1.0, 2),
    ]
    .into_iter()
    .map(|(alpha, beta, epi)| Case {
        m,
        k,
        n,
        ta,
        tb,
        alpha,
        beta,
        epi,
    })
    .collect()
}

#[test]
fn every_path_matches_scalar_on_edge_tiles_and_odd_sizes() {
    let dims: &[usize] = if EMULATED {
        &[1, 5, 17, 33]
    } else {
        &[1, 3, 6, 7, 13, 14, 15, 17, 29, 33, 65]
    };
    let ks: &[usize] = if EMULATED {
        &[1, 9, 257]
    } else {
        &[1, 2, 9, 63, 256, 257, 513]
    };
    let mut cases = Vec::new();
    for (i, &m) in dims.iter().enumerate() {
        for (j, &n) in dims.iter().enumerate() {
            // Every k with every transposition, rotated over the (m, n) pairs.
            let k = ks[(i + j) % ks.len()];
            let (ta, tb) =
                [(false, false), (false, true), (true, false), (true, true)][(i + 2 * j) % 4];
            let v = variants(m, k, n, ta, tb);
            cases.push(v[(i + j) % v.len()]);
            cases.push(v[(i + j + 1) % v.len()]);
        }
    }
    check_cases(&cases);
}

#[test]
fn every_path_matches_scalar_on_the_networks_shapes() {
    // The spec trunk / 2D field (256 wide), the fast preset's nets (16-64 wide, 3-wide heads),
    // as forward (nn), input gradient (nt) and weight gradient (tn) products.
    let rows = if EMULATED { 40 } else { 300 };
    let mut cases = Vec::new();
    let shapes: &[(usize, usize)] = if EMULATED {
        &[(32, 64), (64, 3), (64, 16), (42, 256)]
    } else {
        &[
            (256, 256),
            (63, 256),
            (319, 256),
            (42, 256),
            (256, 3),
            (32, 64),
            (64, 64),
            (64, 16),
            (64, 3),
            (16, 64),
        ]
    };
    for &(fan_in, out) in shapes {
        cases.extend(
            variants(rows, fan_in, out, false, false)
                .into_iter()
                .take(2),
        );
        cases.extend(variants(rows, out, fan_in, false, true).into_iter().take(1));
        let mut tn = variants(fan_in, rows, out, true, false);
        tn.truncate(1);
        tn.push(Case { beta: 1.0, ..tn[0] });
        cases.extend(tn);
    }
    check_cases(&cases);
}

#[test]
fn every_path_matches_scalar_across_split_k() {
    // k >= 16,384 with a small C: split into fixed chunks along k, added in order.
    let cases: Vec<Case> = if EMULATED {
        vec![Case {
            m: 5,
            k: 16_384 + 300,
            n: 3,
            ta: true,
            tb: false,
            alpha: 1.0,
            beta: 1.0,
            epi: 0,
        }]
    } else {
        vec![
            Case {
                m: 40,
                k: 16_384 + 300,
                n: 24,
                ta: true,
                tb: false,
                alpha: 1.0,
                beta: 0.0,
                epi: 0,
            },
            Case {
                m: 33,
                k: 17_000,
                n: 70,
                ta: true,
                tb: false,
                alpha: -0.5,
                beta: 2.0,
                epi: 2,
            },
            Case {
                m: 7,
                k: 3 * 8192 + 5,
                n: 9,
                ta: false,
                tb: true,
                alpha: 1.0,
                beta: 1.0,
                epi: 1,
            },
        ]
    };
    check_cases(&cases);
}

#[test]
fn weight_gradient_accumulates_identically_on_every_path() {
    note_untestable();
    let (rows, d_in, d_out) = if EMULATED {
        (300, 9, 5)
    } else {
        (3000, 63, 70)
    };
    let x = values(rows * d_in, 1);
    let dy = values(rows * d_out, 2);
    let xm = MatRef::row_major(&x, rows, d_in);
    let dym = MatRef::row_major(&dy, rows, d_out);
    let run = |path: Path| {
        in_pool(2, || {
            let mut dw = values(d_in * d_out, 3);
            sgemm_tn_accumulate_on(path, xm, dym, &mut dw);
            sgemm_tn_accumulate_on(path, xm, dym, &mut dw);
            dw
        })
    };
    let want = run(Path::Scalar);
    // Not a no-op: dW changed.
    assert!(same_bits(&want, &values(d_in * d_out, 3)).is_some());
    for path in simd::supported() {
        assert_eq!(same_bits(&run(path), &want), None, "{path}");
    }
}

#[test]
fn unsupported_paths_are_refused_not_run() {
    note_untestable();
    let a = [1.0f32; 4];
    // C = A A with A the 2 x 2 matrix of ones, on `path`.
    let product = |path: Path| {
        let mut c = [0.0f32; 4];
        sgemm_on(
            path,
            1.0,
            MatRef::row_major(&a, 2, 2),
            MatRef::row_major(&a, 2, 2),
            0.0,
            &mut c,
        );
        c
    };
    for path in simd::unsupported() {
        let r = std::panic::catch_unwind(|| product(path));
        assert!(r.is_err(), "{path} ran on a CPU without it");
        let r = std::panic::catch_unwind(|| PackedB::new_for(path, MatRef::row_major(&a, 2, 2)));
        assert!(r.is_err(), "{path} packed on a CPU without it");
    }
    for path in simd::supported() {
        let c = product(path);
        assert_eq!(c, [2.0; 4], "{path}");
    }
}

/// The environment variable that makes [`a_training_step_is_bit_identical_on_every_path`] the
/// child that computes one step (on the path `NERF_SIMD` names) and prints its bits.
const CHILD: &str = "MLP_PATHS_TEST_CHILD";

/// One forward + backward of a small spec-like network through [`mlp::Mlp`] (which runs on
/// `simd::active()`): output, parameter gradients and input gradient, as one FNV-1a hash of
/// their bits and their count.
fn step_digest() -> (u64, usize) {
    use mlp::{Cache, Mlp, MlpConfig};
    let rows = if EMULATED { 300 } else { 2100 };
    let net = Mlp::new(
        &MlpConfig::new(vec![42, 96, 96, 3])
            .with_skips(vec![2])
            .with_output(mlp::Activation::Sigmoid)
            .with_seed(5),
    )
    .unwrap();
    let x = values(rows * 42, 8);
    let dy = values(rows * 3, 9);
    let mut cache = Cache::new();
    let y = net.forward_train(&x, rows, &mut cache).unwrap().to_vec();
    let mut grads = net.zero_grads();
    let mut gx = vec![0.0; rows * 42];
    net.backward(&mut cache, &dy, &mut grads, Some(&mut gx))
        .unwrap();
    let mut h = 0xcbf29ce484222325u64;
    let all: Vec<f32> = y.into_iter().chain(grads).chain(gx).collect();
    for v in &all {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x100000001b3);
        }
    }
    (h, all.len())
}

#[test]
fn a_training_step_is_bit_identical_on_every_path() {
    if std::env::var_os(CHILD).is_some() {
        let (h, n) = step_digest();
        println!("DIGEST {} {h:016x} {n}", simd::active());
        return;
    }
    note_untestable();
    // `simd::active()` is read once per process: each path runs in a child process of this
    // test binary with NERF_SIMD set.
    let exe = std::env::current_exe().expect("test binary");
    let mut digests = Vec::new();
    for path in simd::supported() {
        let out = std::process::Command::new(&exe)
            .args([
                "--exact",
                "a_training_step_is_bit_identical_on_every_path",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD, "1")
            .env(simd::ENV, path.name())
            .output();
        let out = match out {
            Ok(o) => o,
            Err(e) if EMULATED => {
                // Under user-mode emulation a child may not start; the products are compared
                // path by path above.
                let msg = format!("not testable here: cannot start a child process ({e})");
                println!("{msg}");
                eprintln!("{msg}");
                return;
            }
            Err(e) => panic!("cannot run the child for {path}: {e}"),
        };
        let stdout = String::from_utf8_lossy(&out.stdout);
        // (libtest prints the test's name first, on the same line.)
        let line = stdout
            .lines()
            .find_map(|l| l.find("DIGEST ").map(|i| &l[i..]));
        let line = match line {
            Some(l) => l,
            None if EMULATED => {
                // Under user-mode emulation the child (an aarch64 binary started from inside
                // QEMU) may not run at all.
                let msg = format!(
                    "not testable here: the child process did not run ({}); the products are \
                     compared path by path above",
                    out.status
                );
                println!("{msg}");
                eprintln!("{msg}");
                return;
            }
            None => panic!("{path}: no digest in the child's output:\n{stdout}"),
        };
        let fields: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(fields[1], path.name(), "the child ran on another path");
        digests.push((path, fields[2].to_string(), fields[3].to_string()));
    }
    let (h0, n0) = step_digest();
    println!("training-step digests per path: {digests:?}");
    for (path, h, n) in &digests {
        assert_eq!(
            (h.as_str(), n.as_str()),
            (format!("{h0:016x}").as_str(), n0.to_string().as_str()),
            "{path} differs from this process's {} step",
            simd::active()
        );
    }
}
