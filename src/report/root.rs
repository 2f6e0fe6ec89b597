//! A root of a function that is costly to evaluate (an ensemble a value): Brent's method.

/// The state of Brent's method (R. P. Brent, *Algorithms for Minimization without
/// Derivatives*, 1973, ch. 4, the procedure `zeroin`) on a bracket of a root: inverse
/// quadratic interpolation or the secant where they fall well inside the bracket, bisection
/// where they would not shrink it fast enough: it converges on any change of sign (a jump
/// too) and superlinearly on a smooth function.
///
/// `f` gives f(x) and whether x is close enough (the caller's own test, on f's value);
/// the search stops there, when the bracket is within `x_tolerance` of a root, or after
/// `max_evaluations` calls of `f`. It answers the last x evaluated when the caller's test
/// stopped it, else the end of the final bracket with the smaller |f| (Brent's estimate);
/// an error of `f` ends the search with that error.
pub(super) fn brent<E>(
    (a, fa): (f64, f64),
    (b, fb): (f64, f64),
    x_tolerance: f64,
    max_evaluations: usize,
    mut f: impl FnMut(f64) -> Result<(f64, bool), E>,
) -> Result<f64, E> {
    debug_assert!(fa.signum() != fb.signum() || fa == 0.0 || fb == 0.0);
    let (mut a, mut fa, mut b, mut fb) = (a, fa, b, fb);
    if fa == 0.0 {
        return Ok(a);
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..max_evaluations {
        // b is the best estimate, [b, c] brackets the root, a is the previous b.
        if (fb > 0.0) == (fc > 0.0) {
            (c, fc) = (a, fa);
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            (a, fa) = (b, fb);
            (b, fb) = (c, fc);
            (c, fc) = (a, fa);
        }
        let tolerance = 2.0 * f64::EPSILON * b.abs() + 0.5 * x_tolerance;
        let m = 0.5 * (c - b);
        if m.abs() <= tolerance || fb == 0.0 {
            break;
        }
        if e.abs() >= tolerance && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q) = if a == c {
                // The secant through a and b.
                (2.0 * m * s, 1.0 - s)
            } else {
                // Inverse quadratic interpolation through a, b and c.
                let (q, r) = (fa / fc, fb / fc);
                (
                    s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0)),
                    (q - 1.0) * (r - 1.0) * (s - 1.0),
                )
            };
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * m * q - (tolerance * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        (a, fa) = (b, fb);
        b += if d.abs() > tolerance {
            d
        } else {
            tolerance.copysign(m)
        };
        let (value, done) = f(b)?;
        fb = value;
        if done {
            return Ok(b);
        }
    }
    // The loop's first lines again: b is the bracket's end of the smaller |f|.
    if (fb > 0.0) == (fc > 0.0) {
        c = a;
        fc = fa;
    }
    Ok(if fc.abs() < fb.abs() { c } else { b })
}

#[cfg(test)]
mod tests {
    use super::brent;

    /// Runs `brent` on `f` over [a, b] and answers its root and the evaluations it took.
    fn solve(f: impl Fn(f64) -> f64, a: f64, b: f64, tolerance: f64) -> (f64, usize) {
        let mut evaluations = 0;
        let root = brent::<()>((a, f(a)), (b, f(b)), 1e-14, 100, |x| {
            evaluations += 1;
            let value = f(x);
            Ok((value, value.abs() < tolerance))
        })
        .unwrap();
        (root, evaluations)
    }

    /// Known roots: Newton's x^3 - 2x - 5 (2.0945514815423265...), cos x = x (the Dottie
    /// number 0.7390851332151607), and e^x = 2 (ln 2), each to 1e-12 in far fewer
    /// evaluations than the 40 that bisection takes from a bracket of width 1 or more.
    #[test]
    fn finds_known_roots_in_few_evaluations() {
        type Case = (fn(f64) -> f64, f64, f64, f64);
        let cases: [Case; 3] = [
            (
                |x| x * x * x - 2.0 * x - 5.0,
                2.0,
                3.0,
                2.094_551_481_542_326_5,
            ),
            (|x| x.cos() - x, 0.0, 1.5, 0.739_085_133_215_160_7),
            (|x| x.exp() - 2.0, -1.0, 3.0, std::f64::consts::LN_2),
        ];
        for (f, a, b, root) in cases {
            let (found, evaluations) = solve(f, a, b, 1e-13);
            assert!((found - root).abs() < 1e-12, "{found} vs {root}");
            assert!(evaluations <= 12, "{evaluations} evaluations for {root}");
        }
    }

    /// A function with a jump (no root, only a change of sign): the search still narrows the
    /// bracket onto the jump and answers a point beside it.
    #[test]
    fn narrows_onto_a_jump_as_bisection_would() {
        let f = |x: f64| if x < 0.3 { -1.0 } else { 1.0 + x };
        let (found, evaluations) = solve(f, 0.0, 1.0, 1e-300);
        assert!((found - 0.3).abs() < 1e-12, "{found}");
        assert!(evaluations <= 50, "{evaluations}");
    }

    /// The caller's test stops the search at once, and an error of `f` ends it.
    #[test]
    fn the_callers_test_and_errors_end_the_search() {
        let mut calls = 0;
        let found = brent::<()>((0.0, -1.0), (2.0, 1.0), 1e-14, 100, |x| {
            calls += 1;
            Ok((x - 1.0, true))
        })
        .unwrap();
        assert_eq!(calls, 1);
        assert!((0.0..=2.0).contains(&found));
        let failed = brent((0.0, -1.0), (2.0, 1.0), 1e-14, 100, |_| Err("no ensemble"));
        assert_eq!(failed, Err("no ensemble"));
        // Without evaluations the better end of the bracket.
        let found = brent::<()>((0.0, -1.0), (2.0, 0.5), 1e-14, 0, |_| unreachable!()).unwrap();
        assert_eq!(found, 2.0);
    }
}
