//! Prints the kernel paths this CPU supports, one a line, best last (for scripts such as
//! `.ci/run`, which runs the kernel tests once per path), and the ones it cannot run on stderr.
//!
//! `cargo run -q -p simd --example paths`

fn main() {
    for p in simd::supported() {
        println!("{p}");
    }
    let missing = simd::unsupported();
    if !missing.is_empty() {
        let names: Vec<_> = missing.iter().map(|p| p.name()).collect();
        eprintln!("not testable on this CPU: {}", names.join(", "));
    }
}
