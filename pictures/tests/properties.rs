//! Property tests of the Pareto front and of the "smallest within tolerance" choice.

use pictures::{dominates, pareto_front, smallest_within};
use proptest::prelude::*;

/// Sweeps of up to 40 (cost, value) points on a coarse grid, so that ties happen.
fn sweep() -> impl Strategy<Value = Vec<(f64, f64)>> {
    prop::collection::vec(
        (0u32..20, 0u32..20).prop_map(|(c, v)| (c as f64, v as f64 * 0.5)),
        0..40,
    )
}

proptest! {
    #[test]
    fn every_non_front_point_is_dominated_by_a_front_point(pts in sweep()) {
        let front = pareto_front(&pts);
        for i in 0..pts.len() {
            if !front.contains(&i) {
                prop_assert!(front.iter().any(|&f| dominates(pts[f], pts[i])), "point {i} {:?}", pts[i]);
            }
        }
    }

    #[test]
    fn no_front_point_is_dominated(pts in sweep()) {
        for &f in &pareto_front(&pts) {
            prop_assert!(!pts.iter().any(|&q| dominates(q, pts[f])));
        }
    }

    #[test]
    fn front_is_sorted_by_cost_with_rising_value(pts in sweep()) {
        let front = pareto_front(&pts);
        for w in front.windows(2) {
            let (a, b) = (pts[w[0]], pts[w[1]]);
            prop_assert!(a.0 <= b.0);
            // Along the front, more cost buys strictly more value (or it is a duplicate).
            prop_assert!(b.1 > a.1 || a == b);
        }
        prop_assert_eq!(front.is_empty(), pts.is_empty());
    }

    #[test]
    fn smallest_within_is_the_cheapest_near_best_and_on_the_front(pts in sweep(), tol in 0.0f64..3.0) {
        match smallest_within(&pts, tol) {
            None => prop_assert!(pts.is_empty()),
            Some(i) => {
                let best = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(pts[i].1 >= best - tol);
                prop_assert!(pts.iter().all(|p| p.1 < best - tol || p.0 >= pts[i].0));
                prop_assert!(pareto_front(&pts).contains(&i));
            }
        }
    }
}

#[test]
fn non_finite_points_are_ignored() {
    let pts = [
        (1.0, f64::NAN),
        (2.0, 5.0),
        (f64::INFINITY, 9.0),
        (3.0, 4.0),
    ];
    assert_eq!(pareto_front(&pts), vec![1]);
    assert_eq!(smallest_within(&pts, 10.0), Some(1));
}

#[test]
fn duplicates_are_all_kept() {
    // Identical points do not dominate each other.
    let pts = [(1.0, 2.0), (1.0, 2.0), (1.0, 1.0)];
    assert_eq!(pareto_front(&pts), vec![0, 1]);
}
