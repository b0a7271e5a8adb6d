//! The hash grid's forward and parameter backward on every kernel path this CPU supports,
//! timed in the same run (paths interleaved, best of `REPS`), with the ratio to the scalar
//! path. A quick check that builds only this crate; the criterion benches in `benches`
//! (`encoding_fast`) are the reference figures.
//!
//! `cargo run --release -p encoding --example hashgrid_paths [-- points reps [cpu]]`
//!
//! With `cpu` (Linux), the calls are of 2,048 points each (so they run on the calling
//! thread: one thread) and are timed by that thread's CPU time, which time taken by other
//! processes does not inflate: the steadier comparison on a shared machine.
//!
//! Sizes are the fast preset's: 16 levels, F = 2, T = 2^17, base 16, finest 512 and 1024,
//! points along random rays through the box in ray order (as a training step orders them).

use camera::Aabb;
use encoding::{huge_page_buffer, Encoding, HashGrid, HashGridConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

// `ray_points` and `BOX`, shared with the `encoding_fast` bench of `benches`.
#[path = "common/rays.rs"]
mod rays;
use rays::BOX;

/// `n` points: random lines through the box, 32 evenly spaced samples each, in ray order.
fn ray_points(n: usize, seed: u64) -> Vec<f32> {
    let mut pts = rays::ray_points(n.div_ceil(32), 32, seed);
    pts.truncate(n * 3);
    pts
}

/// This thread's CPU time in seconds (Linux `CLOCK_THREAD_CPUTIME_ID`).
#[cfg(target_os = "linux")]
fn thread_cpu_seconds() -> f64 {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, t: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `t` is a valid, writable timespec (64-bit Linux layout); the call only
    // writes it.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    t.sec as f64 + t.nsec as f64 * 1e-9
}

#[cfg(not(target_os = "linux"))]
fn thread_cpu_seconds() -> f64 {
    panic!("the cpu mode needs Linux's CLOCK_THREAD_CPUTIME_ID");
}

/// Seconds `f` takes: wall-clock, or this thread's CPU time when `cpu`.
fn seconds(cpu: bool, f: impl FnOnce()) -> f64 {
    if cpu {
        let t = thread_cpu_seconds();
        f();
        thread_cpu_seconds() - t
    } else {
        let t = Instant::now();
        f();
        t.elapsed().as_secs_f64()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, default: usize| {
        args.get(i).map_or(default, |a| {
            a.parse().expect("points and reps are integers")
        })
    };
    let (n, reps) = (num(0, 1 << 17), num(1, 15));
    let cpu = args.get(2).is_some_and(|a| a == "cpu");
    // In cpu mode, calls of 2,048 points (one task of the crate: no rayon).
    let call = if cpu { 2048 } else { n };
    let paths = simd::supported();
    if cpu {
        println!(
            "{}; 1 thread, CPU time; {n} points, best of {reps}",
            simd::describe()
        );
    } else {
        println!(
            "{}; {} rayon threads, wall-clock; {n} points, best of {reps}",
            simd::describe(),
            rayon::current_num_threads()
        );
    }
    for finest in [512u32, 1024] {
        let cfg = HashGridConfig {
            levels: 16,
            log2_table_size: 17,
            features_per_level: 2,
            base_resolution: 16,
            finest_resolution: finest,
            seed: 0,
        };
        let grid = HashGrid::new(cfg, Aabb::new(BOX[0], BOX[1]).unwrap()).unwrap();
        let x = ray_points(n, 5);
        let od = grid.output_dim();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let g: Vec<f32> = (0..n * od).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut out = vec![0.0f32; n * od];
        let mut gp = huge_page_buffer(grid.num_params());
        let mut fwd = vec![f64::INFINITY; paths.len()];
        let mut bwd = vec![f64::INFINITY; paths.len()];
        // Interleave the paths so that load from other processes hits them alike.
        for _ in 0..reps {
            for (j, &p) in paths.iter().enumerate() {
                let t = seconds(cpu, || {
                    for (xc, oc) in x.chunks(call * 3).zip(out.chunks_mut(call * od)) {
                        grid.forward_on(p, xc, oc).unwrap();
                    }
                });
                fwd[j] = fwd[j].min(t);
                let t = seconds(cpu, || {
                    for (xc, gc) in x.chunks(call * 3).zip(g.chunks(call * od)) {
                        grid.backward_on(p, xc, gc, None, &mut gp).unwrap();
                    }
                });
                bwd[j] = bwd[j].min(t);
            }
        }
        for (j, p) in paths.iter().enumerate() {
            println!(
                "L16 F2 T2^17 N{finest:<5} {p:>7}: forward {:6.2} M points/s ({:.2}x scalar), \
                 backward (params) {:6.2} M points/s ({:.2}x scalar)",
                n as f64 / fwd[j] / 1e6,
                fwd[0] / fwd[j],
                n as f64 / bwd[j] / 1e6,
                bwd[0] / bwd[j],
            );
        }
    }
}
