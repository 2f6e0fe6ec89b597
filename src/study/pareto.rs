//! Pareto fronts of two objectives, both minimised (SPEC 6.5): the points of a sweep that no
//! other point beats on mean output index and mean control effort at once.

/// The indices of the non-dominated points of `points` (pairs of objectives to minimise),
/// in increasing order of the second objective (then the first, then the index). A point
/// is dominated when another is no worse in both objectives and better in one; points
/// with a non-finite objective are left out and dominate nothing. Equal points are both
/// on the front.
pub fn front(points: &[(f64, f64)]) -> Vec<usize> {
    let finite = |(a, b): (f64, f64)| a.is_finite() && b.is_finite();
    let mut on_front: Vec<usize> = (0..points.len())
        .filter(|&i| finite(points[i]))
        .filter(|&i| {
            let (a, b) = points[i];
            !points
                .iter()
                .any(|&(c, d)| finite((c, d)) && c <= a && d <= b && (c < a || d < b))
        })
        .collect();
    on_front.sort_by(|&i, &j| {
        let (a, b) = points[i];
        let (c, d) = points[j];
        b.total_cmp(&d).then(a.total_cmp(&c)).then(i.cmp(&j))
    });
    on_front
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn dominates(p: (f64, f64), q: (f64, f64)) -> bool {
        p.0 <= q.0 && p.1 <= q.1 && (p.0 < q.0 || p.1 < q.1)
    }

    /// On random clouds (with ties from a coarse grid of values), the front holds exactly
    /// the points that no other point dominates: none on it is dominated, and every point
    /// left off is dominated by some point.
    #[test]
    fn the_front_is_exactly_the_non_dominated_points() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        for trial in 0..300 {
            let size = rng.random_range(0..40);
            let coarse = trial % 2 == 0;
            let points: Vec<(f64, f64)> = (0..size)
                .map(|_| {
                    let (a, b): (f64, f64) = (rng.random(), rng.random());
                    if coarse {
                        ((a * 5.0).floor(), (b * 5.0).floor())
                    } else {
                        (a, b)
                    }
                })
                .collect();
            let on = front(&points);
            for (i, &p) in points.iter().enumerate() {
                let dominated = points.iter().any(|&q| dominates(q, p));
                assert_eq!(on.contains(&i), !dominated, "trial {trial}, point {i}");
            }
            // Along the front, effort rises and the output index falls.
            for w in on.windows(2) {
                let (p, q) = (points[w[0]], points[w[1]]);
                assert!(p.1 <= q.1 && p.0 >= q.0, "{p:?} then {q:?}");
            }
        }
    }

    #[test]
    fn non_finite_points_are_left_out() {
        let points = [
            (1.0, 1.0),
            (f64::NAN, 0.0),
            (0.5, f64::INFINITY),
            (2.0, 0.5),
        ];
        assert_eq!(front(&points), vec![3, 0]);
    }
}
