//! Shared helpers of the benchmarks: the machine's f32 FMA peak probe.
//!
//! Benchmarks report their throughput as a ratio to what the cores can do at best, measured in
//! the same run (so that load from other processes and the current clock affect both figures
//! alike). [`fma_peak_gflops`] runs a loop of independent fused multiply-add chains on `threads`
//! OS threads and returns the achieved GFLOP/s (one FMA on one f32 lane = 2 FLOP).
//!
//! ```
//! let peak = benches::fma_peak_gflops(1);
//! assert!(peak > 0.0);
//! ```
//!
//! On the reference machine (Sapphire Rapids under KVM, 2 cores, two 512-bit FMA ports per
//! core) the AVX-512 probe gives 214 GFLOP/s on 1 thread and 414-429 on 2 threads, the AVX2 one
//! about 224 on 2 threads (2026-12-13, `cargo test --release -p benches --lib -- --nocapture`).
//! That is 64 FLOP a cycle per core at about 3.3 GHz, the turbo clock: the rounds are short and
//! the best is kept. A C loop of the same 16 chains held for 0.17 s per round reaches about 200
//! on one core, so the sustained peak is within 7 % of the probe's. DESIGN.md's "about 270 on
//! both cores" is lower than either; the benchmarks divide by this probe's figure, measured in
//! the same run, which is the harder comparison.
#![deny(missing_docs)]

use std::hint::black_box;
use std::sync::Barrier;
use std::time::Instant;

/// Independent accumulator chains per thread: FMA latency (4 cycles) x 2 ports = 8 chains are
/// the minimum to keep both ports busy; 16 leave a margin and still fit in the 32 zmm / 16 ymm
/// registers with the two operands.
const CHAINS: usize = 16;

/// Chains of the AVX2 loop: 14 + 2 operands = the 16 ymm registers (still 7 x latency-ports).
const AVX2_CHAINS: usize = 14;

/// Iterations of the inner loop (each does `CHAINS` vector FMAs) for one timed round:
/// 2^21 x 16 = 34 M vector FMAs, about 4.5 ms per core at AVX-512 speed.
const ITERS: u64 = 1 << 21;

/// Timed rounds; the best is reported (other processes only ever slow the loop down, and short
/// rounds are more likely to find the cores free on a shared machine).
const REPEATS: usize = 30;

/// Which instruction set a probe runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Isa {
    /// 512-bit `vfmadd` on zmm registers (16 f32 lanes).
    Avx512,
    /// 256-bit `vfmadd` on ymm registers (8 f32 lanes).
    Avx2,
    /// 128-bit `fmla` on NEON q registers (4 f32 lanes).
    Neon,
    /// Whatever the compiler makes of `f32::mul_add` over arrays of 8 lanes.
    Portable,
}

impl Isa {
    fn lanes(self) -> usize {
        match self {
            Isa::Avx512 => 16,
            Isa::Avx2 | Isa::Portable => 8,
            Isa::Neon => 4,
        }
    }

    fn chains(self) -> usize {
        match self {
            Isa::Avx2 => AVX2_CHAINS,
            Isa::Avx512 | Isa::Portable | Isa::Neon => CHAINS,
        }
    }

    /// The probe of the same instruction width as a kernel path.
    fn of_path(path: simd::Path) -> Isa {
        match path {
            simd::Path::Avx512 => Isa::Avx512,
            simd::Path::Avx2 => Isa::Avx2,
            simd::Path::Neon => Isa::Neon,
            simd::Path::Scalar => Isa::Portable,
        }
    }
}

fn best_isa(allow_avx512: bool) -> Isa {
    #[cfg(target_arch = "x86_64")]
    {
        if allow_avx512 && is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            return Isa::Avx512;
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            return Isa::Avx2;
        }
    }
    let _ = allow_avx512;
    Isa::Portable
}

/// `ITERS` rounds of `CHAINS` dependent chains `acc = acc * a + b` on zmm registers.
///
/// # Safety
/// The CPU must support AVX-512F and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn fma_loop_avx512(iters: u64, a: f32, b: f32) -> f32 {
    use std::arch::x86_64::*;
    let va = _mm512_set1_ps(a);
    let vb = _mm512_set1_ps(b);
    let mut acc = [_mm512_setzero_ps(); CHAINS];
    for (j, x) in acc.iter_mut().enumerate() {
        *x = _mm512_set1_ps(j as f32 * 1e-3);
    }
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = _mm512_fmadd_ps(*x, va, vb);
        }
    }
    let mut s = _mm512_setzero_ps();
    for x in acc {
        s = _mm512_add_ps(s, x);
    }
    _mm512_reduce_add_ps(s)
}

/// The same loop on ymm registers.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_loop_avx2(iters: u64, a: f32, b: f32) -> f32 {
    use std::arch::x86_64::*;
    let va = _mm256_set1_ps(a);
    let vb = _mm256_set1_ps(b);
    let mut acc = [_mm256_setzero_ps(); AVX2_CHAINS];
    for (j, x) in acc.iter_mut().enumerate() {
        *x = _mm256_set1_ps(j as f32 * 1e-3);
    }
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = _mm256_fmadd_ps(*x, va, vb);
        }
    }
    let mut s = _mm256_setzero_ps();
    for x in acc {
        s = _mm256_add_ps(s, x);
    }
    let mut out = [0.0f32; 8];
    // SAFETY: `out` holds the 8 lanes the unaligned store writes.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), s) };
    out.iter().sum()
}

/// The same loop on NEON q registers.
///
/// # Safety
/// The CPU must support NEON (every aarch64 CPU does).
#[cfg(target_arch = "aarch64")]
#[target_feature(enable = "neon")]
unsafe fn fma_loop_neon(iters: u64, a: f32, b: f32) -> f32 {
    use std::arch::aarch64::*;
    let va = vdupq_n_f32(a);
    let vb = vdupq_n_f32(b);
    let mut acc = [vdupq_n_f32(0.0); CHAINS];
    for (j, x) in acc.iter_mut().enumerate() {
        *x = vdupq_n_f32(j as f32 * 1e-3);
    }
    for _ in 0..iters {
        for x in acc.iter_mut() {
            // fmla: vb + x * va, the same chain as the x86 loops.
            *x = vfmaq_f32(vb, *x, va);
        }
    }
    let mut s = vdupq_n_f32(0.0);
    for x in acc {
        s = vaddq_f32(s, x);
    }
    vaddvq_f32(s)
}

/// Portable version: arrays of 8 lanes that the compiler may vectorise.
fn fma_loop_portable(iters: u64, a: f32, b: f32) -> f32 {
    let mut acc = [[0.0f32; 8]; CHAINS];
    for (j, x) in acc.iter_mut().enumerate() {
        *x = [j as f32 * 1e-3; 8];
    }
    for _ in 0..iters {
        for x in acc.iter_mut() {
            for v in x.iter_mut() {
                *v = v.mul_add(a, b);
            }
        }
    }
    acc.iter().flatten().sum()
}

/// Runs the loop of `isa` once; returns the checksum (so the work cannot be optimised away).
fn run_loop(isa: Isa, iters: u64) -> f32 {
    // Operands the compiler cannot see through; |a| < 1 keeps the chains finite.
    let a = black_box(0.999_999_f32);
    let b = black_box(1e-6_f32);
    match isa {
        // SAFETY: `best_isa` returned Avx512 / Avx2 only after detecting the features.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { fma_loop_avx512(iters, a, b) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { fma_loop_avx2(iters, a, b) },
        // SAFETY: NEON is part of the aarch64 base ISA.
        #[cfg(target_arch = "aarch64")]
        Isa::Neon => unsafe { fma_loop_neon(iters, a, b) },
        _ => fma_loop_portable(iters, a, b),
    }
}

/// Measures GFLOP/s of `isa` on `threads` threads: best of `REPEATS` timed rounds. The threads
/// are started once; each round begins for all of them at a barrier, and lasts from the first
/// thread's start to the last thread's end, as the threads themselves time it (a coordinating
/// thread could be scheduled late on a loaded machine and misjudge the start).
fn probe(isa: Isa, threads: usize) -> f64 {
    let threads = threads.max(1);
    let flop_per_round = (2 * isa.lanes() * isa.chains()) as f64 * ITERS as f64 * threads as f64;
    let start = Barrier::new(threads);
    let times: Vec<Vec<(Instant, Instant)>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    // Warm-up: lets the core reach its AVX-512 frequency licence first.
                    black_box(run_loop(isa, ITERS));
                    (0..REPEATS)
                        .map(|_| {
                            start.wait();
                            let t0 = Instant::now();
                            black_box(run_loop(isa, ITERS));
                            (t0, Instant::now())
                        })
                        .collect()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("FMA probe thread panicked"))
            .collect()
    });
    (0..REPEATS)
        .map(|r| {
            let t0 = times
                .iter()
                .map(|t| t[r].0)
                .min()
                .expect("one thread at least");
            let t1 = times
                .iter()
                .map(|t| t[r].1)
                .max()
                .expect("one thread at least");
            flop_per_round / (t1 - t0).as_secs_f64() / 1e9
        })
        .fold(0.0, f64::max)
}

/// The f32 FMA peak of `threads` threads in GFLOP/s, with the widest vectors available.
///
/// Runs 16 independent chains `acc = acc * a + b` of 512-bit FMAs (AVX-512F; else 14 chains
/// of 256-bit AVX2 and FMA; else a portable loop over `f32::mul_add`) on `threads` OS threads
/// started together, 2^25 vector FMAs per thread per round, and reports the best of 30 rounds
/// of `2 * lanes * fmas * threads / seconds` (about 0.15 s in all on the reference machine).
/// `threads = 0` counts as 1. Pass the number of cores the benchmark under comparison uses.
pub fn fma_peak_gflops(threads: usize) -> f64 {
    probe(best_isa(true), threads)
}

/// The f32 FMA peak of `threads` threads in GFLOP/s with 256-bit AVX2 + FMA only (what code
/// without AVX-512 kernels, such as OpenBLAS's AVX2 sgemm, could reach at best).
///
/// Same loop and timing as [`fma_peak_gflops`]; falls back to the portable loop without AVX2.
pub fn fma_peak_gflops_avx2(threads: usize) -> f64 {
    probe(best_isa(false), threads)
}

/// The f32 FMA peak of `threads` threads in GFLOP/s on the instruction width of a kernel path:
/// the figure a kernel running on `path` is divided by (a kernel forced onto the AVX2 path of
/// an AVX-512 machine is compared with the 256-bit probe, not the 512-bit one).
///
/// `Path::Scalar` runs the portable loop. A path the CPU cannot run falls back to the portable
/// loop too; check [`simd::Path::is_supported`] first.
pub fn fma_peak_gflops_for(path: simd::Path, threads: usize) -> f64 {
    let isa = if path.is_supported() {
        Isa::of_path(path)
    } else {
        Isa::Portable
    };
    probe(isa, threads)
}

/// One line for a benchmark's header: the kernel path that runs (`simd::active()`, as
/// `NERF_SIMD` may force it), what the CPU supports, and that path's FMA peak on `threads`
/// threads, e.g. `kernels: avx2 (supported: scalar, avx2); avx2 FMA peak 2 threads: 198 GFLOP/s`.
/// Returns the line and the peak.
pub fn path_header(threads: usize) -> (String, f64) {
    let path = simd::active();
    let peak = fma_peak_gflops_for(path, threads);
    (
        format!(
            "{}; {path} FMA peak {threads} thread(s): {peak:.0} GFLOP/s",
            simd::describe()
        ),
        peak,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The checksum of `chains` x `lanes` chains `x <- x a + b` started at `j * 1e-3`, in f64.
    fn reference(chains: usize, lanes: usize, iters: u64, a: f32, b: f32) -> f64 {
        (0..chains)
            .map(|j| {
                let mut x = (j as f32 * 1e-3) as f64;
                for _ in 0..iters {
                    x = x * a as f64 + b as f64;
                }
                x * lanes as f64
            })
            .sum()
    }

    #[test]
    fn every_loop_computes_its_chains() {
        // run_loop uses a = 0.999999, b = 1e-6; after 1000 rounds chain j holds about
        // j * 1e-3 * 0.999 + 1e-3, so the sum is about lanes * chains * (0.0075 + 0.001).
        let mut isas = vec![best_isa(true), best_isa(false), Isa::Portable];
        if simd::Path::Neon.is_supported() {
            isas.push(Isa::Neon);
        }
        for isa in isas {
            let got = run_loop(isa, 1000) as f64;
            let want = reference(isa.chains(), isa.lanes(), 1000, 0.999_999, 1e-6);
            assert!(
                (got - want).abs() <= 1e-4 * want,
                "{isa:?}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn peak_is_positive_and_finite() {
        let g = fma_peak_gflops(1);
        assert!(g.is_finite() && g > 0.0, "{g}");
        println!(
            "fma peak 1 thread {g:.1}, 2 threads {:.1}, avx2 2 threads {:.1} GFLOP/s",
            fma_peak_gflops(2),
            fma_peak_gflops_avx2(2)
        );
    }
}
