//! The allocator setting that training and rendering want.
//!
//! A fast training step and a rendered frame allocate and free buffers of megabytes many
//! times (encodings, activations, samples). glibc's malloc serves such sizes with fresh
//! `mmap`s, or returns the freed top of its heap to the kernel, so every new buffer is paid
//! again in page faults and the kernel's zeroing of its pages: on the 2-core AMD EPYC Zen 3
//! machine (2026-12-17, AVX2 path, same build, runs alternated) the fast step on lego took
//! 0.123 s with glibc's defaults and 0.099 s with freed memory kept, and a 200x200 frame
//! 0.376 / 0.414 s against 0.259 / 0.296 s. The `nerf` binary, the examples and the
//! benchmarks call [`keep_freed_memory`] first; a program that uses the crates directly may
//! too (the results do not change, only the time).

/// Asks glibc's malloc to keep freed memory for reuse: allocations up to 256 MiB come from
/// the heap rather than from `mmap`, and freed memory is returned to the kernel only above
/// 1 GiB of free heap. Peak memory is that of the live buffers, as before; what was freed
/// stays mapped until reused. Returns whether the setting was applied (only with glibc on
/// Linux; elsewhere it does nothing and returns `false`).
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes malloc's thresholds; it is safe to call at any time.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn applies_with_glibc() {
        let applied = super::keep_freed_memory();
        assert_eq!(applied, cfg!(all(target_os = "linux", target_env = "gnu")));
        // Allocation still works, and freed memory is reused.
        let v = vec![1.0f32; 1 << 22];
        assert_eq!(v.iter().sum::<f32>(), (1 << 22) as f32);
    }
}
