//! Tests of the packed layout: CSR offsets and `ray_indices` agree with the per-ray counts,
//! `ray(i)` slices tile the arrays, the dense layout repacks, and marched samples are valid
//! packed samples whose points `points_packed` computes.

use camera::Aabb;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sampling::{
    march, points, points_packed, stratified, Bounds, MarchConfig, Mode, OccupancyGrid,
    PackedSamples,
};

/// Per-ray sample counts for 0..12 rays, each 0..8 (rays with no samples included).
fn counts() -> impl Strategy<Value = Vec<usize>> {
    prop::collection::vec(0usize..8, 0..12)
}

/// Packed samples with the given counts: ray `r`'s `t` increasing from `r`, deltas 0.25.
fn packed_from_counts(counts: &[usize]) -> PackedSamples {
    let mut offsets = vec![0u32];
    let mut t = Vec::new();
    for (r, &c) in counts.iter().enumerate() {
        t.extend((0..c).map(|i| r as f32 + 0.1 * i as f32));
        offsets.push(t.len() as u32);
    }
    let deltas = vec![0.25; t.len()];
    PackedSamples::new(offsets, t, deltas).unwrap()
}

#[test]
fn hand_built_layout() {
    // counts [2, 0, 3]: offsets [0, 2, 2, 5], ray_indices [0, 0, 2, 2, 2]
    let p = packed_from_counts(&[2, 0, 3]);
    assert_eq!(p.ray_offsets, vec![0, 2, 2, 5]);
    assert_eq!(p.ray_indices, vec![0, 0, 2, 2, 2]);
    assert_eq!((p.n_rays(), p.total()), (3, 5));
    assert_eq!(p.count(1), Ok(0));
    let (t, d) = p.ray(2).unwrap();
    assert_eq!(t, &[2.0, 2.1, 2.2]);
    assert_eq!(d, &[0.25; 3]);
    // t_ends = t + 0.25
    assert_eq!(p.t_ends()[..2], [0.25, 0.35]);
    let e = PackedSamples::empty(4);
    assert_eq!((e.n_rays(), e.total()), (4, 0));
    assert!(e.validate().is_ok());
}

#[test]
fn dense_samples_repack_row_by_row() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let dense = stratified(3, Bounds::global(2.0, 6.0), 8, Mode::Jitter, &mut rng).unwrap();
    let p = PackedSamples::from_dense(&dense).unwrap();
    assert_eq!(p.ray_offsets, vec![0, 8, 16, 24]);
    for r in 0..3 {
        let (t, d) = p.ray(r).unwrap();
        assert_eq!(t, dense.ray_t(r).unwrap());
        assert_eq!(d, dense.ray_deltas(r).unwrap());
    }
    // the packed points equal the dense ones
    let o = [0.0, 0.0, -4.0, 1.0, 0.0, -4.0, 0.0, 1.0, -4.0];
    let dir = [0.0, 0.0, 1.0, 0.0, 0.6, 0.8, 0.8, 0.0, 0.6];
    assert_eq!(
        points(&o, &dir, &dense.t, 8).unwrap(),
        points_packed(&o, &dir, &p.ray_indices, &p.t).unwrap()
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// `ray_offsets` is the running sum of the counts, `ray_indices` names each sample's ray,
    /// and the `ray(i)` slices tile `t` and `deltas` in order.
    #[test]
    fn csr_offsets_are_consistent_with_counts(counts in counts()) {
        let p = packed_from_counts(&counts);
        prop_assert_eq!(p.n_rays(), counts.len());
        prop_assert_eq!(p.total(), counts.iter().sum::<usize>());
        prop_assert_eq!(p.ray_offsets[0], 0);
        let mut joined_t = Vec::new();
        let mut joined_d = Vec::new();
        for (r, &c) in counts.iter().enumerate() {
            prop_assert_eq!((p.ray_offsets[r + 1] - p.ray_offsets[r]) as usize, c);
            prop_assert_eq!(p.count(r).unwrap(), c);
            let (t, d) = p.ray(r).unwrap();
            prop_assert_eq!(t.len(), c);
            joined_t.extend_from_slice(t);
            joined_d.extend_from_slice(d);
            let a = p.ray_offsets[r] as usize;
            prop_assert!(p.ray_indices[a..a + c].iter().all(|&i| i as usize == r));
        }
        prop_assert_eq!(&joined_t, &p.t);
        prop_assert_eq!(&joined_d, &p.deltas);
        prop_assert!(p.ray(counts.len()).is_err());
    }

    /// Moving one sample to another ray in `ray_indices`, or breaking the offsets, is caught.
    #[test]
    fn validate_catches_inconsistent_indices(counts in counts(), pick in any::<prop::sample::Index>()) {
        let p = packed_from_counts(&counts);
        prop_assume!(p.total() > 0 && p.n_rays() > 1);
        let j = pick.index(p.total());
        let mut bad = p.clone();
        bad.ray_indices[j] = (bad.ray_indices[j] + 1) % p.n_rays() as u32;
        prop_assert!(bad.validate().is_err());
        let mut bad = p.clone();
        *bad.ray_offsets.last_mut().unwrap() += 1;
        prop_assert!(bad.validate().is_err());
    }

    /// Marching gives valid packed samples over all the rays: offsets `[n + 1]` ending at the
    /// total, each ray's `t` increasing by whole steps, deltas equal to the step.
    #[test]
    fn marched_samples_are_valid_packed_samples(seed in any::<u64>(), p_occ in 0.0f64..0.8, n in 0usize..30) {
        let mut g = ChaCha8Rng::seed_from_u64(seed);
        let d: Vec<f32> = (0..512).map(|_| if g.gen_bool(p_occ) { 1.0 } else { 0.0 }).collect();
        let grid = OccupancyGrid::from_densities(Aabb::new([-1.0; 3], [1.0; 3]).unwrap(), 8, d, 0.01).unwrap();
        let rays_o: Vec<f32> = (0..3 * n).map(|_| g.gen_range(-2.0..2.0)).collect();
        let rays_d: Vec<f32> = (0..3 * n).map(|_| g.gen_range(-1.0f32..1.0) + 1e-3).collect();
        let step = 0.05;
        let cfg = MarchConfig { jitter: true, ..MarchConfig::new(0.0, 8.0, step) };
        let s = march(&rays_o, &rays_d, &grid, &cfg, &mut g).unwrap();
        prop_assert!(s.validate().is_ok());
        prop_assert_eq!(s.ray_offsets.len(), n + 1);
        prop_assert_eq!(*s.ray_offsets.last().unwrap() as usize, s.total());
        prop_assert!(s.deltas.iter().all(|&x| x == step));
        for r in 0..n {
            let (t, _) = s.ray(r).unwrap();
            for w in t.windows(2) {
                let k = (w[1] - w[0]) / step;
                prop_assert!(k > 0.99 && (k - k.round()).abs() < 1e-2, "gap {} steps", k);
            }
        }
        let x = points_packed(&rays_o, &rays_d, &s.ray_indices, &s.t).unwrap();
        prop_assert_eq!(x.len(), 3 * s.total());
    }
}
