//! Benchmarks of the matrix-multiply backend (`mlp::gemm`) against the two crates it was chosen
//! over, on the shapes of the NeRF trunk and of the fast preset's small MLPs.
//!
//! Candidates: `hand` (mlp's own kernels on the path [`simd::active`] picks, or `NERF_SIMD`
//! forces: AVX-512, AVX2 + FMA, NEON or scalar), `matrixmultiply` (0.3, threading) and
//! `gemm` (0.18, rayon). All compute `C = A B` (beta = 0) with C row-major; `nt` multiplies by a
//! transposed view of a row-major B (`dX = dY W^T`), `tn` by a transposed A (`dW = X^T dY`).
//! Shapes `m x k x n`; the 1,024-row ones are the chunks the `mlp` layers actually multiply.
//!
//! Before criterion's own output the bench prints the path that runs and its FMA peak probe of
//! the same run ([`benches::path_header`]: the probe of the same instruction width, on as many
//! threads as rayon uses) and a table of GFLOP/s and ratio to that peak per shape and candidate
//! (best of several interleaved rounds). `GEMM_TABLE_ONLY=1` prints the table and skips
//! criterion's runs.

// criterion_group! generates an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mlp::gemm::{sgemm, MatRef};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// One benchmarked product: `op(A) [m, k] x op(B) [k, n]`.
struct Shape {
    name: &'static str,
    m: usize,
    k: usize,
    n: usize,
    /// A is stored as a row-major [k, m] and used transposed.
    ta: bool,
    /// B is stored as a row-major [n, k] and used transposed.
    tb: bool,
}

const SHAPES: &[Shape] = &[
    Shape {
        name: "sgemm_nn_65536x256x256",
        m: 65536,
        k: 256,
        n: 256,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nt_65536x256x256",
        m: 65536,
        k: 256,
        n: 256,
        ta: false,
        tb: true,
    },
    Shape {
        name: "sgemm_tn_256x65536x256",
        m: 256,
        k: 65536,
        n: 256,
        ta: true,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_65536x63x256",
        m: 65536,
        k: 63,
        n: 256,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_65536x64x64",
        m: 65536,
        k: 64,
        n: 64,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_65536x32x64",
        m: 65536,
        k: 32,
        n: 64,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_65536x64x16",
        m: 65536,
        k: 64,
        n: 16,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_1024x256x256",
        m: 1024,
        k: 256,
        n: 256,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nt_1024x256x256",
        m: 1024,
        k: 256,
        n: 256,
        ta: false,
        tb: true,
    },
    Shape {
        name: "sgemm_tn_256x1024x256",
        m: 256,
        k: 1024,
        n: 256,
        ta: true,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_1250x256x256",
        m: 1250,
        k: 256,
        n: 256,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nt_1250x256x256",
        m: 1250,
        k: 256,
        n: 256,
        ta: false,
        tb: true,
    },
    Shape {
        name: "sgemm_tn_256x1250x256",
        m: 256,
        k: 1250,
        n: 256,
        ta: true,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_1024x32x64",
        m: 1024,
        k: 32,
        n: 64,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nn_1024x64x64",
        m: 1024,
        k: 64,
        n: 64,
        ta: false,
        tb: false,
    },
    Shape {
        name: "sgemm_nt_1024x64x32",
        m: 1024,
        k: 64,
        n: 32,
        ta: false,
        tb: true,
    },
    Shape {
        name: "sgemm_tn_64x1024x64",
        m: 64,
        k: 1024,
        n: 64,
        ta: true,
        tb: false,
    },
];

const CANDIDATES: [&str; 3] = ["hand", "matrixmultiply", "gemm"];

/// Seeded inputs of one shape.
struct Inputs {
    a: Vec<f32>,
    b: Vec<f32>,
    c: Vec<f32>,
}

impl Shape {
    fn inputs(&self, seed: u64) -> Inputs {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut v = |len: usize| {
            (0..len)
                .map(|_| rng.gen_range(-1.0f32..1.0))
                .collect::<Vec<_>>()
        };
        Inputs {
            a: v(self.m * self.k),
            b: v(self.k * self.n),
            c: vec![0.0; self.m * self.n],
        }
    }

    fn views<'a>(&self, x: &'a Inputs) -> (MatRef<'a>, MatRef<'a>) {
        let a = if self.ta {
            MatRef::row_major(&x.a, self.k, self.m).t()
        } else {
            MatRef::row_major(&x.a, self.m, self.k)
        };
        let b = if self.tb {
            MatRef::row_major(&x.b, self.n, self.k).t()
        } else {
            MatRef::row_major(&x.b, self.k, self.n)
        };
        (a, b)
    }

    fn flops(&self) -> u64 {
        2 * (self.m * self.k * self.n) as u64
    }
}

/// `C = A B` with candidate `which`.
fn run(which: &str, a: MatRef<'_>, b: MatRef<'_>, c: &mut [f32]) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    match which {
        "hand" => sgemm(1.0, a, b, 0.0, c),
        // SAFETY: the views lie within their slices and `c` holds m * n values.
        "matrixmultiply" => unsafe {
            matrixmultiply::sgemm(
                m,
                k,
                n,
                1.0,
                a.data.as_ptr(),
                a.row_stride as isize,
                a.col_stride as isize,
                b.data.as_ptr(),
                b.row_stride as isize,
                b.col_stride as isize,
                0.0,
                c.as_mut_ptr(),
                n as isize,
                1,
            )
        },
        // SAFETY: as above. gemm computes dst = alpha dst + beta lhs rhs; read_dst = false.
        "gemm" => unsafe {
            gemm::gemm(
                m,
                n,
                k,
                c.as_mut_ptr(),
                1,
                n as isize,
                false,
                a.data.as_ptr(),
                a.col_stride as isize,
                a.row_stride as isize,
                b.data.as_ptr(),
                b.col_stride as isize,
                b.row_stride as isize,
                0.0,
                1.0,
                false,
                false,
                false,
                gemm::Parallelism::Rayon(rayon::current_num_threads()),
            )
        },
        _ => unreachable!("unknown candidate {which}"),
    }
}

/// The table: the peak probe, then per shape the best GFLOP/s of each candidate over interleaved
/// rounds (so load from other processes hits all candidates alike) and its ratio to the peak.
fn print_table() {
    let threads = rayon::current_num_threads();
    let (header, _) = benches::path_header(threads);
    println!();
    println!("{header} (`hand` runs this path; each cell's ratio is to the probe of its round)");
    println!(
        "{:<26} {:>16} {:>16} {:>16}",
        "shape (m x k x n)", CANDIDATES[0], CANDIDATES[1], CANDIDATES[2]
    );
    for s in SHAPES {
        let x = s.inputs(7);
        let (a, b) = s.views(&x);
        let mut c = x.c.clone();
        // Enough rounds for about 0.5 s per candidate at 100 GFLOP/s, at most 12.
        let rounds = (50e9 / s.flops() as f64).clamp(3.0, 12.0) as usize;
        let mut best = [f64::MAX; 3];
        // Each round probes the peak again and each cell keeps its best ratio to the probe of
        // its own round: the load from other processes on a shared machine changes from
        // second to second.
        let mut ratio = [0.0f64; 3];
        let mut probes = (f64::MAX, 0.0f64);
        for w in CANDIDATES {
            run(w, a, b, &mut c); // warm-up
        }
        for _ in 0..rounds {
            let pk = benches::fma_peak_gflops_for(simd::active(), threads);
            probes = (probes.0.min(pk), probes.1.max(pk));
            for (i, w) in CANDIDATES.iter().enumerate() {
                let t = Instant::now();
                run(w, a, b, black_box(&mut c));
                let dt = t.elapsed().as_secs_f64();
                best[i] = best[i].min(dt);
                ratio[i] = ratio[i].max(s.flops() as f64 / dt / 1e9 / pk);
            }
        }
        let cell = |i: usize| {
            let g = s.flops() as f64 / best[i] / 1e9;
            format!("{g:7.1} ({:.2})", ratio[i])
        };
        println!(
            "{:<26} {:>16} {:>16} {:>16}   probe {:.0}-{:.0}",
            s.name.trim_start_matches("sgemm_"),
            cell(0),
            cell(1),
            cell(2),
            probes.0,
            probes.1
        );
    }
    let after = benches::fma_peak_gflops_for(simd::active(), threads);
    println!("FMA peak probe again after the table: {after:.1} GFLOP/s");
    println!(
        "(cells: best GFLOP/s of interleaved rounds (best ratio to the FMA probe of the same \
         round); probe: its range over the shape's rounds)"
    );
    println!();
}

fn bench_gemm(cr: &mut Criterion) {
    print_table();
    if std::env::var_os("GEMM_TABLE_ONLY").is_some() {
        return;
    }
    for s in SHAPES {
        let x = s.inputs(7);
        let (a, b) = s.views(&x);
        let mut c = x.c.clone();
        let mut g = cr.benchmark_group(s.name);
        g.sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2))
            .throughput(Throughput::Elements(s.flops()));
        for w in CANDIDATES {
            g.bench_function(BenchmarkId::from_parameter(w), |bch| {
                bch.iter(|| run(w, a, b, black_box(&mut c)))
            });
        }
        g.finish();
    }
}

criterion_group!(gemm_benches, bench_gemm);
criterion_main!(gemm_benches);
