//! The Pareto front of (cost, value) points, and the cheapest point near the best.

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// Whether `a` dominates `b`: it costs no more, is worth no less, and is strictly better in
/// at least one of the two.
pub fn dominates(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 <= b.0 && a.1 >= b.1 && (a.0 < b.0 || a.1 > b.1)
}

/// Indices of the points on the Pareto front of `points: [(cost, value)]` (lower cost and
/// higher value are better): those that no other point dominates (see [`dominates`]).
///
/// Points with a NaN or infinite coordinate are ignored (never on the front, never
/// dominating). Identical points do not dominate each other, so duplicates are all kept. The
/// result is sorted by increasing cost (ties by index), ready to be drawn as a line. The
/// direct O(n^2) definition: sweeps have dozens to hundreds of points.
///
/// ```
/// // (seconds, PSNR): the second point costs more and is worse, so it is dominated.
/// let pts = [(1.0, 20.0), (2.0, 19.0), (3.0, 25.0), (0.5, 10.0)];
/// assert_eq!(pictures::pareto_front(&pts), vec![3, 0, 2]);
/// ```
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| {
            finite(&points[i]) && !points.iter().any(|q| finite(q) && dominates(*q, points[i]))
        })
        .collect();
    front.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(a.cmp(&b)));
    front
}

/// The index of the cheapest point whose value is within `tolerance` of the best value
/// (e.g. "the smallest model within 0.5 dB of the best PSNR"); ties in cost go to the higher
/// value, then the lower index. `None` when no point is finite or `tolerance` is negative or
/// NaN.
///
/// ```
/// // best PSNR 30.0; within 0.5 dB: 29.6 (cost 2) and 30.0 (cost 8); the cheaper wins.
/// let pts = [(1.0, 25.0), (2.0, 29.6), (8.0, 30.0)];
/// assert_eq!(pictures::smallest_within(&pts, 0.5), Some(1));
/// ```
pub fn smallest_within(points: &[(f64, f64)], tolerance: f64) -> Option<usize> {
    if tolerance.is_nan() || tolerance < 0.0 {
        return None;
    }
    let best = points
        .iter()
        .filter(|p| finite(p))
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    (0..points.len())
        .filter(|&i| finite(&points[i]) && points[i].1 >= best - tolerance)
        .min_by(|&a, &b| {
            points[a]
                .0
                .total_cmp(&points[b].0)
                .then(points[b].1.total_cmp(&points[a].1))
                .then(a.cmp(&b))
        })
}
