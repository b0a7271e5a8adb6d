//! Property and statistical tests of `sampling`: stratified samples, deltas, points,
//! importance sampling, merging and ray-box intersection.

mod common;

use camera::Aabb;
use common::{cube, rng};
use proptest::prelude::*;
use sampling::{
    deltas_from_t, importance, merge, midpoints, points, ray_aabb, repeat_directions, sample_pdf,
    stratified, Bounds, Mode, Samples,
};

// ---------------------------------------------------------------- shared generators

/// (near, far) with near in [0, 10) and length in [0.05, 20).
fn range() -> impl Strategy<Value = (f32, f32)> {
    (0.0f32..10.0, 0.05f32..20.0).prop_map(|(near, len)| (near, near + len))
}

fn mode() -> impl Strategy<Value = Mode> {
    prop_oneof![Just(Mode::Jitter), Just(Mode::Midpoint)]
}

/// Per-ray ranges for 1..6 rays.
fn ranges() -> impl Strategy<Value = Vec<(f32, f32)>> {
    prop::collection::vec(range(), 1..6)
}

/// Bin edge `e_i` as the crate defines it: `near + i (far - near) / N`, `e_N = far`.
fn edge(near: f32, far: f32, n: usize, i: usize) -> f32 {
    if i == n {
        far
    } else {
        near + i as f32 * ((far - near) / n as f32)
    }
}

// ---------------------------------------------------------------- statistics helpers

/// Kolmogorov-Smirnov statistic `D = sup |F_n(x) - F(x)|` of `xs` against the cdf `f`.
fn ks_statistic(xs: &mut [f64], f: impl Fn(f64) -> f64) -> f64 {
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = xs.len() as f64;
    xs.iter()
        .enumerate()
        .map(|(i, &x)| {
            let fx = f(x);
            (fx - i as f64 / n)
                .abs()
                .max(((i + 1) as f64 / n - fx).abs())
        })
        .fold(0.0, f64::max)
}

/// KS critical value at significance 0.001 for large n: `1.949 / sqrt(n)`.
fn ks_critical_001(n: usize) -> f64 {
    1.949 / (n as f64).sqrt()
}

/// Pearson's chi-square over cells with expected count >= 5; returns (statistic, cells used).
fn chi_square(observed: &[f64], expected: &[f64]) -> (f64, usize) {
    let mut stat = 0.0;
    let mut cells = 0;
    for (o, e) in observed.iter().zip(expected) {
        if *e >= 5.0 {
            stat += (o - e) * (o - e) / e;
            cells += 1;
        }
    }
    (stat, cells)
}

// ---------------------------------------------------------------- stratified

proptest! {
    #[test]
    fn stratified_t_sorted_one_per_bin_within_bounds(
        (near, far) in range(), n in 1usize..130, rays in 1usize..5, m in mode(), seed: u64,
    ) {
        let s = stratified(rays, Bounds::global(near, far), n, m, &mut rng(seed)).unwrap();
        prop_assert_eq!((s.n_rays, s.n_samples, s.t.len(), s.deltas.len()), (rays, n, rays * n, rays * n));
        for r in 0..rays {
            let t = s.ray_t(r).unwrap();
            for i in 0..n {
                prop_assert!(t[i] >= near && t[i] <= far);
                // exactly one sample in bin i: e_i <= t_i < e_{i+1}
                prop_assert!(edge(near, far, n, i) <= t[i] && t[i] < edge(near, far, n, i + 1),
                    "t[{}] = {} not in bin [{}, {})", i, t[i], edge(near, far, n, i), edge(near, far, n, i + 1));
                if i > 0 {
                    prop_assert!(t[i] > t[i - 1]);
                }
            }
        }
    }

    #[test]
    fn per_ray_bounds_give_one_sample_per_bin_of_each_ray(rs in ranges(), n in 1usize..100, m in mode(), seed: u64) {
        let near: Vec<f32> = rs.iter().map(|r| r.0).collect();
        let far: Vec<f32> = rs.iter().map(|r| r.1).collect();
        let s = stratified(rs.len(), Bounds::PerRay { near: &near, far: &far }, n, m, &mut rng(seed)).unwrap();
        for (r, &(lo, hi)) in rs.iter().enumerate() {
            let t = s.ray_t(r).unwrap();
            let d = s.ray_deltas(r).unwrap();
            for i in 0..n {
                prop_assert!(edge(lo, hi, n, i) <= t[i] && t[i] < edge(lo, hi, n, i + 1));
            }
            prop_assert_eq!(d[n - 1], (hi - lo) / n as f32);
        }
    }

    #[test]
    fn midpoints_are_bin_centres((near, far) in range(), n in 1usize..130) {
        let s = midpoints(2, Bounds::global(near, far), n).unwrap();
        let w = (far - near) / n as f32;
        for r in 0..2 {
            for (i, &t) in s.ray_t(r).unwrap().iter().enumerate() {
                let centre = 0.5 * (edge(near, far, n, i) + edge(near, far, n, i + 1));
                prop_assert!((t - centre).abs() <= 4.0 * f32::EPSILON * far, "t {} centre {}", t, centre);
                // every delta is the bin width, exactly (the course's step_size)
                prop_assert_eq!(s.ray_deltas(r).unwrap()[i], w);
            }
        }
    }

    #[test]
    fn deltas_positive_last_is_bin_width_and_t_plus_delta_is_next_t(
        (near, far) in range(), n in 1usize..130, m in mode(), seed: u64,
    ) {
        let s = stratified(3, Bounds::global(near, far), n, m, &mut rng(seed)).unwrap();
        let w = (far - near) / n as f32;
        let tol = 4.0 * f32::EPSILON * (far + w);
        for r in 0..3 {
            let (t, d) = (s.ray_t(r).unwrap(), s.ray_deltas(r).unwrap());
            prop_assert!(d.iter().all(|&x| x > 0.0));
            prop_assert_eq!(d[n - 1], w);
            for i in 0..n - 1 {
                prop_assert!((t[i] + d[i] - t[i + 1]).abs() <= tol);
            }
            // the intervals tile [t_0, t_last + w]: sum of deltas = t_last + w - t_0
            let sum: f64 = d.iter().map(|&x| x as f64).sum();
            let span = t[n - 1] as f64 + w as f64 - t[0] as f64;
            prop_assert!((sum - span).abs() <= n as f64 * tol as f64, "sum {} span {}", sum, span);
        }
        // deltas_from_t with last = bin width reproduces the jittered deltas
        if m == Mode::Jitter {
            prop_assert_eq!(deltas_from_t(&s.t, n, w).unwrap(), s.deltas);
        }
    }

    #[test]
    fn same_seed_gives_same_samples(seed: u64, (near, far) in range(), n in 1usize..64) {
        let a = stratified(4, Bounds::global(near, far), n, Mode::Jitter, &mut rng(seed)).unwrap();
        let b = stratified(4, Bounds::global(near, far), n, Mode::Jitter, &mut rng(seed)).unwrap();
        prop_assert_eq!(&a, &b);
        let c = stratified(4, Bounds::global(near, far), n, Mode::Jitter, &mut rng(seed ^ 1)).unwrap();
        prop_assert_ne!(&a.t, &c.t);
        let w = vec![0.5; 4 * n];
        let fa = importance(&a, &w, 16, Mode::Jitter, &mut rng(seed)).unwrap();
        let fb = importance(&b, &w, 16, Mode::Jitter, &mut rng(seed)).unwrap();
        prop_assert_eq!(fa, fb);
    }
}

/// Normalised jitter offsets `(t_i - e_i) / (e_{i+1} - e_i)` of 400 rays x 64 bins in [2, 6].
fn jitter_offsets(seed: u64) -> Vec<f64> {
    let (near, far, n) = (2.0f32, 6.0f32, 64);
    let s = stratified(
        400,
        Bounds::global(near, far),
        n,
        Mode::Jitter,
        &mut rng(seed),
    )
    .unwrap();
    s.t.iter()
        .enumerate()
        .map(|(k, &t)| {
            let i = k % n;
            let (lo, hi) = (edge(near, far, n, i), edge(near, far, n, i + 1));
            ((t - lo) as f64) / ((hi - lo) as f64)
        })
        .collect()
}

#[test]
fn jitter_is_uniform_within_bins_ks() {
    // 25,600 pooled offsets at seed 2024; under H0 (U[0,1)) the KS statistic exceeds
    // 1.949 / sqrt(25600) = 0.0122 with probability 0.001.
    let mut u = jitter_offsets(2024);
    let n = u.len();
    let d = ks_statistic(&mut u, |x| x.clamp(0.0, 1.0));
    eprintln!(
        "jitter offsets: KS D = {d:.5}, critical {:.5}",
        ks_critical_001(n)
    );
    assert!(
        d < ks_critical_001(n),
        "KS D = {d} >= {}",
        ks_critical_001(n)
    );
    // the mean offset of each bin position (400 draws each) is 0.5 within 5 sd (sd = sqrt(1/12/400) = 0.0144)
    let offsets = jitter_offsets(2024);
    for i in 0..64 {
        let mean: f64 = offsets.iter().skip(i).step_by(64).sum::<f64>() / 400.0;
        assert!(
            (mean - 0.5).abs() < 5.0 * 0.0144,
            "bin {i}: mean offset {mean}"
        );
    }
}

#[test]
fn ks_rejects_a_biased_jitter() {
    // A generator biased towards the bin starts: offsets u^2 (cdf sqrt(x), sup |sqrt x - x| = 1/4)
    // must be rejected by the same test at the same threshold.
    let mut biased: Vec<f64> = jitter_offsets(2024).iter().map(|u| u * u).collect();
    let n = biased.len();
    let d = ks_statistic(&mut biased, |x| x.clamp(0.0, 1.0));
    eprintln!("biased offsets: KS D = {d:.4}");
    assert!(d > ks_critical_001(n), "biased offsets passed: D = {d}");
    assert!((d - 0.25).abs() < 0.02, "D = {d}, expected about 1/4");
}

// ---------------------------------------------------------------- points

proptest! {
    #[test]
    fn points_are_origin_plus_t_times_direction(
        o in prop::collection::vec(-10.0f32..10.0, 6), d in prop::collection::vec(-1.0f32..1.0, 6),
        (near, far) in range(), n in 1usize..20, seed: u64,
    ) {
        let s = stratified(2, Bounds::global(near, far), n, Mode::Jitter, &mut rng(seed)).unwrap();
        let x = points(&o, &d, &s.t, n).unwrap();
        let dirs = repeat_directions(&d, n).unwrap();
        prop_assert_eq!(x.len(), 2 * n * 3);
        for r in 0..2 {
            for i in 0..n {
                let row = r * n + i;
                for a in 0..3 {
                    let expect = o[3 * r + a] as f64 + s.t[row] as f64 * d[3 * r + a] as f64;
                    prop_assert!((x[3 * row + a] as f64 - expect).abs() <= 1e-5 * (1.0 + expect.abs()));
                    prop_assert_eq!(dirs[3 * row + a], d[3 * r + a]);
                }
            }
        }
    }
}

// ---------------------------------------------------------------- importance sampling

/// Piecewise-constant pdf used by the chi-square tests: unequal bins, one empty bin.
const EDGES: [f32; 7] = [0.0, 0.5, 1.5, 2.0, 4.0, 4.2, 5.0];
const WEIGHTS: [f32; 6] = [1.0, 4.0, 0.0, 2.0, 0.5, 3.0];

/// Counts of `samples` in the two halves of every bin of `EDGES` (12 cells).
fn half_bin_counts(samples: &[f32]) -> Vec<f64> {
    let mut counts = vec![0.0; 12];
    for &t in samples {
        let k = (0..6).rfind(|&k| t >= EDGES[k]).unwrap();
        let mid = 0.5 * (EDGES[k] + EDGES[k + 1]);
        counts[2 * k + usize::from(t >= mid)] += 1.0;
    }
    counts
}

/// Expected counts of `total` samples in the 12 half-bin cells under the weights (+ eps).
fn half_bin_expected(weights: &[f32], total: f64) -> Vec<f64> {
    let eps = sampling::WEIGHT_EPSILON as f64;
    let sum: f64 = weights.iter().map(|&w| w as f64 + eps).sum();
    weights
        .iter()
        .flat_map(|&w| {
            let half = total * (w as f64 + eps) / sum / 2.0;
            [half, half]
        })
        .collect()
}

fn draw_pdf_samples(seed: u64) -> Vec<f32> {
    // 200 rays with the same pdf, 128 samples each: 25,600 samples
    let edges: Vec<f32> = EDGES.iter().copied().cycle().take(200 * 7).collect();
    let weights: Vec<f32> = WEIGHTS.iter().copied().cycle().take(200 * 6).collect();
    sample_pdf(&edges, &weights, 6, 128, Mode::Jitter, &mut rng(seed))
        .unwrap()
        .t
}

#[test]
fn importance_samples_follow_the_pdf_chi_square() {
    // 12 half-bin cells, the 2 of the empty bin have expected ~0.02 and are left out:
    // 10 cells, 9 degrees of freedom; chi-square(9) exceeds 27.88 with probability 0.001.
    // The u of each ray are stratified (one per 1/128), which keeps the statistic well below
    // its distribution for independent draws (about 0.7 here): the threshold is conservative.
    let samples = draw_pdf_samples(7);
    let observed = half_bin_counts(&samples);
    let expected = half_bin_expected(&WEIGHTS, samples.len() as f64);
    let (stat, cells) = chi_square(&observed, &expected);
    eprintln!("importance: chi-square = {stat:.2} over {cells} cells, critical 27.88");
    assert_eq!(cells, 10);
    assert!(
        stat < 27.88,
        "chi-square {stat} >= 27.88, observed {observed:?}"
    );
    // the empty bin [1.5, 2] receives (almost) nothing: expected 25600 * 1e-5 / 10.5 = 0.02
    assert!(observed[4] + observed[5] <= 2.0, "{observed:?}");
}

#[test]
fn chi_square_rejects_the_wrong_pdf() {
    // The same samples against a pdf uniform in t (mass proportional to bin width) must fail.
    let samples = draw_pdf_samples(7);
    let observed = half_bin_counts(&samples);
    let widths: Vec<f32> = EDGES.windows(2).map(|e| e[1] - e[0]).collect();
    let expected = half_bin_expected(&widths, samples.len() as f64);
    let (stat, _) = chi_square(&observed, &expected);
    eprintln!("wrong pdf: chi-square = {stat:.1}");
    assert!(stat > 27.88, "wrong pdf accepted: chi-square {stat}");
}

#[test]
fn importance_samples_concentrate_where_weights_are_high() {
    // 64 midpoint samples in [2, 6] (width w = 1/16); sample 40 at 2 + 40.5 w = 4.53125 stands
    // for the interval [4.53125, 4.59375] (t_i to t_i + delta_i). Weight 1 there, 0.001
    // elsewhere: that interval holds 1 / (1 + 63 * 0.001) = 94% of the mass.
    let coarse = midpoints(10, Bounds::global(2.0, 6.0), 64).unwrap();
    let weights: Vec<f32> = (0..640)
        .map(|k| if k % 64 == 40 { 1.0 } else { 0.001 })
        .collect();
    let fine = importance(&coarse, &weights, 128, Mode::Jitter, &mut rng(3)).unwrap();
    let inside = fine
        .t
        .iter()
        .filter(|&&t| (4.53125..=4.59375).contains(&t))
        .count();
    let frac = inside as f64 / fine.t.len() as f64;
    assert!(
        frac > 0.92 && frac < 0.96,
        "fraction in the heavy interval: {frac}"
    );
}

#[test]
fn zero_weights_fall_back_to_uniform() {
    // Midpoint samples c_i = 2 + (i + 1/2) w, w = 1/16, stand for [c_i, c_i + w]: together
    // [2 + w/2, 6 + w/2]. Weights all 0: every interval gets mass eps / (64 eps) = 1/64, the
    // pdf is uniform there; midpoint u_j = (j + 1/2) / 128 map to 2 + w/2 + 4 (j + 1/2) / 128.
    let w = 1.0 / 16.0;
    let coarse = midpoints(3, Bounds::global(2.0, 6.0), 64).unwrap();
    let fine = importance(&coarse, &[0.0; 3 * 64], 128, Mode::Midpoint, &mut rng(0)).unwrap();
    for (k, &t) in fine.t.iter().enumerate() {
        let j = (k % 128) as f32;
        let expect = 2.0 + 0.5 * w + 4.0 * (j + 0.5) / 128.0;
        assert!((t - expect).abs() < 1e-5, "t {t} expected {expect}");
    }
    // and jittered: KS against U[2 + w/2, 6 + w/2] at the 0.001 threshold
    let fine = importance(&coarse, &[0.0; 3 * 64], 128, Mode::Jitter, &mut rng(5)).unwrap();
    let mut xs: Vec<f64> = fine.t.iter().map(|&t| t as f64).collect();
    let n = xs.len();
    let d = ks_statistic(&mut xs, |x| {
        ((x - 2.0 - 0.5 * w as f64) / 4.0).clamp(0.0, 1.0)
    });
    assert!(d < ks_critical_001(n), "D = {d}");
}

#[test]
fn importance_equals_sample_pdf_on_the_coarse_intervals() {
    let coarse = stratified(5, Bounds::global(2.0, 6.0), 16, Mode::Jitter, &mut rng(9)).unwrap();
    let weights: Vec<f32> = (0..80).map(|k| ((k * 7) % 5) as f32 * 0.1).collect();
    let mut edges = Vec::new();
    for r in 0..5 {
        edges.extend_from_slice(coarse.ray_t(r).unwrap());
        edges.push(coarse.range_ends().unwrap()[r]);
    }
    let a = importance(&coarse, &weights, 32, Mode::Jitter, &mut rng(1)).unwrap();
    let b = sample_pdf(&edges, &weights, 16, 32, Mode::Jitter, &mut rng(1)).unwrap();
    assert_eq!(a, b);
}

/// Exact cdf of the piecewise-constant pdf (with eps) at `x`.
fn pdf_cdf(edges: &[f32], weights: &[f32], x: f64) -> f64 {
    let eps = sampling::WEIGHT_EPSILON as f64;
    let sum: f64 = weights.iter().map(|&w| w as f64 + eps).sum();
    let mut c = 0.0;
    for k in 0..weights.len() {
        let (lo, hi) = (edges[k] as f64, edges[k + 1] as f64);
        let p = (weights[k] as f64 + eps) / sum;
        if x >= hi {
            c += p;
        } else if x > lo {
            c += p * (x - lo) / (hi - lo);
        }
    }
    c
}

proptest! {
    #[test]
    fn importance_sorted_within_range_with_deltas_to_the_end(
        (near, far) in range(), s in 1usize..64, m_new in 1usize..130, m in mode(), seed: u64,
        w in prop::collection::vec(prop_oneof![Just(0.0f32), 0.0f32..1.0, 0.0f32..1e6], 3 * 64),
    ) {
        let coarse = stratified(3, Bounds::global(near, far), s, Mode::Jitter, &mut rng(seed)).unwrap();
        let fine = importance(&coarse, &w[..3 * s], m_new, m, &mut rng(seed)).unwrap();
        let ends = coarse.range_ends().unwrap();
        for r in 0..3 {
            let (t, d) = (fine.ray_t(r).unwrap(), fine.ray_deltas(r).unwrap());
            let start = coarse.ray_t(r).unwrap()[0];
            prop_assert!(t.iter().all(|&x| x >= start && x <= ends[r]));
            prop_assert!(t.windows(2).all(|p| p[0] <= p[1]));
            prop_assert!(d.iter().all(|&x| x >= 0.0));
            prop_assert!((t[m_new - 1] + d[m_new - 1] - ends[r]).abs() <= 4.0 * f32::EPSILON * ends[r]);
        }
    }

    #[test]
    fn midpoint_importance_matches_the_cdf_within_half_over_m(
        w in prop::collection::vec(0.0f32..1.0, 1..40), m_new in 1usize..200, seed: u64,
    ) {
        // Deterministic u_j = (j + 1/2) / M: the empirical cdf of the samples is within 1/(2M)
        // of the exact cdf at every sample (KS D <= 1/(2M) + rounding).
        let s = w.len();
        let mut edges = vec![0.0f32];
        let mut r = rng(seed);
        for _ in 0..s {
            let next = edges.last().unwrap() + 0.1 + rand::Rng::gen::<f32>(&mut r);
            edges.push(next);
        }
        let fine = sample_pdf(&edges, &w, s, m_new, Mode::Midpoint, &mut r).unwrap();
        for (j, &t) in fine.t.iter().enumerate() {
            let u = (j as f64 + 0.5) / m_new as f64;
            prop_assert!((pdf_cdf(&edges, &w, t as f64) - u).abs() < 1e-5, "cdf(t_{}) vs u {}", j, u);
        }
    }

    #[test]
    fn merge_keeps_every_sample_sorted_and_ends_with_the_coarse_range(
        (near, far) in range(), s in 1usize..64, m_new in 1usize..64, seed: u64,
        w in prop::collection::vec(0.0f32..1.0, 2 * 64),
    ) {
        let coarse = stratified(2, Bounds::global(near, far), s, Mode::Jitter, &mut rng(seed)).unwrap();
        let fine = importance(&coarse, &w[..2 * s], m_new, Mode::Jitter, &mut rng(seed)).unwrap();
        let all = merge(&coarse, &fine).unwrap();
        prop_assert_eq!(all.n_samples, s + m_new);
        let ends = coarse.range_ends().unwrap();
        for r in 0..2 {
            let t = all.ray_t(r).unwrap();
            prop_assert!(t.windows(2).all(|p| p[0] <= p[1]));
            let mut expect: Vec<f32> = coarse.ray_t(r).unwrap().iter().chain(fine.ray_t(r).unwrap()).copied().collect();
            expect.sort_by(|a, b| a.partial_cmp(b).unwrap());
            prop_assert_eq!(t, &expect[..]);
            let n = s + m_new;
            prop_assert!((t[n - 1] + all.ray_deltas(r).unwrap()[n - 1] - ends[r]).abs() <= 4.0 * f32::EPSILON * ends[r]);
        }
    }
}

// ---------------------------------------------------------------- ray / box

#[test]
fn ray_through_the_centre_hits_at_hand_worked_distances() {
    // from (-3, -3, -3) along (1, 1, 1) / sqrt(3): the corner (-1, -1, -1) is 2 sqrt(3) away,
    // (1, 1, 1) is 4 sqrt(3) away.
    let k = 1.0 / 3.0f32.sqrt();
    let hit = ray_aabb(&[-3.0; 3], &[k; 3], &cube()).unwrap()[0].unwrap();
    approx::assert_relative_eq!(hit.t_near, 2.0 * 3.0f32.sqrt(), max_relative = 1e-6);
    approx::assert_relative_eq!(hit.t_far, 4.0 * 3.0f32.sqrt(), max_relative = 1e-6);
    // box [0, 2] x [0, 4] x [1, 3] from (1, 2, -1) along (0, 0, 2): z = 1 at t = 1, z = 3 at t = 2
    let b = Aabb::new([0.0, 0.0, 1.0], [2.0, 4.0, 3.0]).unwrap();
    let hit = b
        .intersect([1.0, 2.0, -1.0], [0.0, 0.0, 2.0])
        .unwrap()
        .unwrap();
    assert_eq!((hit.t_near, hit.t_far), (1.0, 2.0));
}

#[test]
fn rays_parallel_to_a_face_outside_miss() {
    // y = 2 is outside the slab [-1, 1] and d_y = 0: miss (both signs of zero)
    let o = [0.0, 2.0, -5.0, 0.0, 2.0, -5.0, 1.5, 0.0, 0.0];
    let d = [0.0, 0.0, 1.0, 0.0, -0.0, 1.0, 0.0, 1.0, -0.0];
    let hits = ray_aabb(&o, &d, &cube()).unwrap();
    assert_eq!(hits, vec![None, None, None]);
    // on the face plane y = 1 exactly, parallel to it: a hit along the face, no NaN
    let hit = cube()
        .intersect([0.0, 1.0, -5.0], [0.0, 0.0, 1.0])
        .unwrap()
        .unwrap();
    assert_eq!((hit.t_near, hit.t_far), (4.0, 6.0));
    // origin on the planes x = 1 and y = 1 with subnormal components pointing inwards:
    // x and y slabs are [-0, +inf) (0 / -1e-40 = -0, -2 / -1e-40 = +inf), z gives [4, 6]
    let hit = cube()
        .intersect([1.0, 1.0, -5.0], [-1e-40, -1e-40, 1.0])
        .unwrap()
        .unwrap();
    assert_eq!((hit.t_near, hit.t_far), (4.0, 6.0));
    // pointing outwards along x, it leaves the box at t = 0: a miss, not NaN
    assert_eq!(
        cube()
            .intersect([1.0, 1.0, -5.0], [1e-40, -1e-40, 1.0])
            .unwrap(),
        None
    );
}

#[test]
fn rays_from_inside_have_negative_t_near_and_rays_away_miss() {
    // from the centre along +x: the line is in the box for t in [-1, 1]
    let hit = cube()
        .intersect([0.0; 3], [1.0, 0.0, 0.0])
        .unwrap()
        .unwrap();
    assert_eq!((hit.t_near, hit.t_far), (-1.0, 1.0));
    // from (0.5, 0, 0) along (0, 0, -2): z = 1 at t = -0.5, z = -1 at t = 0.5
    let hit = cube()
        .intersect([0.5, 0.0, 0.0], [0.0, 0.0, -2.0])
        .unwrap()
        .unwrap();
    assert_eq!((hit.t_near, hit.t_far), (-0.5, 0.5));
    // the box behind the origin: miss; leaving the box exactly at the origin: miss
    assert_eq!(
        cube().intersect([0.0, 0.0, 5.0], [0.0, 0.0, 1.0]).unwrap(),
        None
    );
    assert_eq!(
        cube().intersect([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]).unwrap(),
        None
    );
}

fn on_surface(b: &Aabb, p: [f32; 3], tol: f32) -> bool {
    let (lo, hi) = (b.min(), b.max());
    let inside = (0..3).all(|a| p[a] >= lo[a] - tol && p[a] <= hi[a] + tol);
    let on_face = (0..3).any(|a| (p[a] - lo[a]).abs() <= tol || (p[a] - hi[a]).abs() <= tol);
    inside && on_face
}

fn boxes() -> impl Strategy<Value = Aabb> {
    (
        prop::array::uniform3(-5.0f32..5.0),
        prop::array::uniform3(0.1f32..5.0),
    )
        .prop_map(|(lo, size)| {
            Aabb::new(lo, [lo[0] + size[0], lo[1] + size[1], lo[2] + size[2]]).unwrap()
        })
}

proptest! {
    #[test]
    fn points_at_t_near_and_t_far_lie_on_the_box_surface(
        b in boxes(), o in prop::array::uniform3(-10.0f32..10.0), f in prop::array::uniform3(0.0f32..1.0),
    ) {
        // aim at a point inside the box: the ray is in the box at t = 1
        let (lo, hi) = (b.min(), b.max());
        let target: Vec<f32> = (0..3).map(|a| lo[a] + f[a] * (hi[a] - lo[a])).collect();
        let d = [target[0] - o[0], target[1] - o[1], target[2] - o[2]];
        prop_assume!(d.iter().map(|x| x * x).sum::<f32>() > 1e-4);
        let hit = b.intersect(o, d).unwrap();
        prop_assert!(hit.is_some());
        let hit = hit.unwrap();
        let scale = 1.0 + o.iter().chain(&d).map(|x| x.abs()).fold(0.0, f32::max) * (1.0 + hit.t_far.abs().max(hit.t_near.abs()));
        prop_assert!(hit.t_near <= 1.0 + 1e-5 && hit.t_far >= 1.0 - 1e-5);
        for t in [hit.t_near, hit.t_far] {
            let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
            prop_assert!(on_surface(&b, p, 1e-5 * scale), "p {:?} at t {} not on the surface of {:?}", p, t, b);
        }
        // the origin is inside exactly when t_near <= 0
        if b.contains(o) {
            prop_assert!(hit.t_near <= 0.0);
        }
    }

    #[test]
    fn a_miss_has_no_point_inside_ahead_and_a_hit_has_its_middle_inside(
        b in boxes(), o in prop::array::uniform3(-10.0f32..10.0), d in prop::array::uniform3(-1.0f32..1.0),
        zero_axis in 0usize..4,
    ) {
        let mut d = d;
        if zero_axis < 3 {
            d[zero_axis] = 0.0;
        }
        prop_assume!(d.iter().any(|&x| x != 0.0));
        let hit = ray_aabb(&o, &d, &b).unwrap()[0];
        // the box shrunk by a margin, to stay clear of rounding at the faces
        let shrunk = |p: [f32; 3]| (0..3).all(|a| p[a] > b.min()[a] + 1e-3 && p[a] < b.max()[a] - 1e-3);
        match hit {
            None => {
                for k in 0..4000 {
                    let t = k as f32 * 0.01;
                    let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
                    prop_assert!(!shrunk(p), "miss, but p {:?} at t {} is inside", p, t);
                }
            }
            Some(h) => {
                prop_assert!(h.t_near.is_finite() && h.t_far.is_finite() && h.t_near <= h.t_far && h.t_far > 0.0);
                let t = 0.5 * (h.t_near + h.t_far);
                let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
                let grown = (0..3).all(|a| p[a] >= b.min()[a] - 1e-3 && p[a] <= b.max()[a] + 1e-3);
                prop_assert!(grown, "hit, but the middle p {:?} is outside", p);
            }
        }
    }
}

#[test]
fn clipped_per_ray_bounds_sample_inside_the_box() {
    // ray-box -> per-ray [max(t_near, 0), t_far] -> stratified: every point is in the box
    let o = [0.0, 0.0, -4.0, 0.3, -0.2, 0.0, -3.0, -3.0, -3.0];
    let d = [0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0];
    let hits = ray_aabb(&o, &d, &cube()).unwrap();
    let near: Vec<f32> = hits.iter().map(|h| h.unwrap().t_near.max(0.0)).collect();
    let far: Vec<f32> = hits.iter().map(|h| h.unwrap().t_far).collect();
    let s: Samples = stratified(
        3,
        Bounds::PerRay {
            near: &near,
            far: &far,
        },
        32,
        Mode::Jitter,
        &mut rng(4),
    )
    .unwrap();
    let x = points(&o, &d, &s.t, 32).unwrap();
    for p in x.chunks_exact(3) {
        assert!(p.iter().all(|v| v.abs() <= 1.0 + 1e-5), "{p:?}");
    }
}
