//! The events of `dopri5` (SPEC 6.2) inside a step, located on the pair's dense output so
//! that the step can be cut to end on them:
//! - the turns of v, where v's derivative changes sign: from v and its slope at the step's
//!   ends and, where that is not yet precise, from v on the dense output ([`locate`]), so
//!   that no step of the exact hysteresis update (SPEC 2.3, which assumes v monotone)
//!   straddles one;
//! - the zero crossings of z_i, where |z_i|^(4 beta - 3) is not smooth ([`crossing`]), so
//!   that the embedded error estimate sees that non-smooth point at a step's end, where the
//!   nodes sample it, rather than between two nodes.

/// v and its slope (per unit of the step's fraction theta) at the fraction `at`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    pub at: f64,
    pub value: f64,
    pub slope: f64,
}

/// The cubic Hermite interpolant on [0, 1] of values va, vb and slopes da, db (per unit
/// of tau) at tau.
pub fn hermite(va: f64, da: f64, vb: f64, db: f64, tau: f64) -> f64 {
    let (t2, t3) = (tau * tau, tau * tau * tau);
    (2.0 * t3 - 3.0 * t2 + 1.0) * va
        + (t3 - 2.0 * t2 + tau) * da
        + (-2.0 * t3 + 3.0 * t2) * vb
        + (t3 - t2) * db
}

/// Where in [0, 1] the derivative of that interpolant vanishes, for end slopes of
/// opposite signs (or one of them 0): the one root of a quadratic whose values at 0 and 1
/// are da and db. Bisection's point when the quadratic degenerates.
pub fn hermite_turn(va: f64, da: f64, vb: f64, db: f64) -> f64 {
    // p'(tau) = a tau^2 + b tau + c.
    let a = 6.0 * va + 3.0 * da - 6.0 * vb + 3.0 * db;
    let b = -6.0 * va - 4.0 * da + 6.0 * vb - 2.0 * db;
    let c = da;
    let in_range = |tau: f64| tau.is_finite() && (0.0..=1.0).contains(&tau);
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 {
        return 0.5;
    }
    if a.abs() <= 1e-12 * scale {
        let tau = -c / b;
        return if in_range(tau) { tau } else { 0.5 };
    }
    let discriminant = (b * b - 4.0 * a * c).max(0.0);
    // The root of the larger magnitude without cancellation, then the other from the
    // product of the roots c / a.
    let q = -0.5 * (b + b.signum() * discriminant.sqrt());
    let roots = [q / a, if q != 0.0 { c / q } else { f64::NAN }];
    roots
        .into_iter()
        .filter(|&tau| in_range(tau))
        .min_by(|x, y| (x - 0.5).abs().total_cmp(&(y - 0.5).abs()))
        .unwrap_or(if da - db != 0.0 { da / (da - db) } else { 0.5 })
}

/// The turn of g in (a.at, b.at), whose slopes there have opposite signs (a's may be 0:
/// a turn just landed on): the extremum of the Hermite interpolant of the bracket, refined
/// by up to `probes` evaluations of g and its slope (`probe`, None when g cannot be
/// evaluated there), each narrowing the bracket to the side whose slopes still differ in
/// sign, until two successive estimates differ by at most `tolerance`. Returns the turn's
/// fraction and v there (the interpolant's).
pub fn locate(
    mut a: Knot,
    mut b: Knot,
    mut probe: impl FnMut(f64) -> Option<Knot>,
    tolerance: f64,
    probes: usize,
) -> (f64, f64) {
    let estimate = |a: &Knot, b: &Knot| {
        let length = b.at - a.at;
        let (da, db) = (a.slope * length, b.slope * length);
        let tau = hermite_turn(a.value, da, b.value, db);
        (a.at + tau * length, hermite(a.value, da, b.value, db, tau))
    };
    let mut guess = estimate(&a, &b);
    for _ in 0..probes {
        let Some(knot) = probe(guess.0) else {
            break;
        };
        if knot.slope == 0.0 {
            return (knot.at, knot.value);
        }
        if knot.slope.signum() == b.slope.signum() {
            b = knot;
        } else {
            a = knot;
        }
        let next = estimate(&a, &b);
        let moved = (next.0 - guess.0).abs();
        guess = next;
        if moved <= tolerance {
            break;
        }
    }
    guess
}

/// The zero of g in (0, 1) from g(0) = ga and g(1) = gb of opposite signs: the Illinois
/// variant of regula falsi with up to `probes` evaluations of g (`probe`, None when g cannot
/// be evaluated there), until the bracket is at most `tolerance` wide or g vanishes.
pub fn crossing(
    ga: f64,
    gb: f64,
    mut probe: impl FnMut(f64) -> Option<f64>,
    tolerance: f64,
    probes: usize,
) -> f64 {
    // The bracket's ends (a, ga) and (b, gb), b the latest; not ordered.
    let (mut a, mut ga, mut b, mut gb) = (0.0f64, ga, 1.0f64, gb);
    let mut at = (a * gb - b * ga) / (gb - ga);
    for _ in 0..probes {
        if (b - a).abs() <= tolerance {
            break;
        }
        let Some(g) = probe(at) else {
            break;
        };
        if g == 0.0 {
            return at;
        }
        if g * gb < 0.0 {
            (a, ga) = (b, gb);
        } else {
            // Illinois: halve the kept end's value, so that it does not stay forever.
            ga *= 0.5;
        }
        (b, gb) = (at, g);
        at = (a * gb - b * ga) / (gb - ga);
        if !at.is_finite() {
            at = 0.5 * (a + b);
        }
    }
    at.clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knot(g: &impl Fn(f64) -> f64, dg: &impl Fn(f64) -> f64, at: f64) -> Knot {
        Knot {
            at,
            value: g(at),
            slope: dg(at),
        }
    }

    /// A cubic is its own Hermite interpolant: its extremum comes out exactly, with no
    /// probe.
    #[test]
    fn a_cubic_turn_is_exact_from_the_ends() {
        // g = (theta - 0.3) (theta - 0.3) (1.2 - theta) has a minimum at 0.3 and a maximum at
        // 0.9: between 0.5 and 1 the slope goes from + to -.
        let g = |t: f64| (t - 0.3) * (t - 0.3) * (1.2 - t);
        let dg = |t: f64| 2.0 * (t - 0.3) * (1.2 - t) - (t - 0.3) * (t - 0.3);
        let (a, b) = (knot(&g, &dg, 0.5), knot(&g, &dg, 1.0));
        let (at, value) = locate(a, b, |_| panic!("no probe needed"), 1e-9, 0);
        assert!((at - 0.9).abs() < 1e-12, "{at}");
        assert!((value - g(0.9)).abs() < 1e-12, "{value}");
    }

    /// A turn of sin located from the ends and probes of the function and its closed-form
    /// slope: to the tolerance, with the bracket always around the true turn.
    #[test]
    fn a_sine_turn_is_located_to_the_tolerance() {
        for (omega, phase) in [(2.0, 0.1), (5.0, -1.3), (9.0, 0.7), (3.1, 0.0)] {
            let g = |t: f64| (omega * t + phase).sin();
            let dg = |t: f64| omega * (omega * t + phase).cos();
            // The first zero of the slope after 0: omega t + phase = pi/2 + k pi.
            let k = ((-phase) / std::f64::consts::PI + 0.5).ceil() - 1.0;
            let mut turn = (std::f64::consts::FRAC_PI_2 + k * std::f64::consts::PI - phase) / omega;
            if turn <= 0.0 {
                turn += std::f64::consts::PI / omega;
            }
            assert!(turn > 0.0 && turn < 1.0, "{omega} {phase}: {turn}");
            // The step ends before the next turn.
            let end = (turn + 0.5 * std::f64::consts::PI / omega).min(1.0);
            let (a, b) = (knot(&g, &dg, 0.0), knot(&g, &dg, end));
            let mut probes = 0;
            let (at, value) = locate(
                a,
                b,
                |t| {
                    probes += 1;
                    Some(knot(&g, &dg, t))
                },
                1e-6,
                6,
            );
            assert!(
                (at - turn).abs() < 1e-5,
                "{omega} {phase}: {at} against {turn}"
            );
            assert!((value - g(turn)).abs() < 1e-7, "{value}");
            assert!(probes <= 6);
        }
    }

    /// A turn where the function is only Holder-smooth in its second derivative
    /// (|theta - t*|^1.9, as |z|^(4 beta - 3) makes v near z = 0): still located, because each
    /// probe halves the bracket at least as fast as the sign test decides.
    #[test]
    fn a_turn_of_a_non_smooth_function_is_bracketed() {
        let turn = 0.613;
        let g = |t: f64| -(t - turn).abs().powf(1.9);
        let dg = |t: f64| -1.9 * (t - turn).abs().powf(0.9) * (t - turn).signum();
        let (a, b) = (knot(&g, &dg, 0.0), knot(&g, &dg, 1.0));
        let (at, value) = locate(a, b, |t| Some(knot(&g, &dg, t)), 1e-7, 12);
        assert!((at - turn).abs() < 1e-4, "{at}");
        assert!(value.abs() < 1e-6, "{value}");
    }

    /// Zero crossings of closed forms (a smooth one and one of |s|^p sign s, the shape of
    /// |z|^(4 beta - 3) sign z) located to the tolerance.
    #[test]
    fn zero_crossings_are_located_to_the_tolerance() {
        let cases: [(f64, &dyn Fn(f64) -> f64); 3] = [
            (0.3, &|t: f64| (3.0 * t).exp() - (0.9f64).exp()),
            (0.777, &|t: f64| {
                let s = t - 0.777;
                s.abs().powf(109.0 / 121.0) * s.signum() + 0.2 * s * s
            }),
            (0.05, &|t: f64| (1.0 - (t / 0.05)) * (2.0 + t)),
        ];
        for (root, g) in cases {
            let mut probes = 0;
            let at = crossing(
                g(0.0),
                g(1.0),
                |t| {
                    probes += 1;
                    Some(g(t))
                },
                1e-6,
                60,
            );
            assert!((at - root).abs() < 1e-6, "{root}: {at}");
            assert!(probes < 60, "{root}: {probes} probes");
        }
    }

    #[test]
    fn the_hermite_turn_lies_between_slopes_of_opposite_signs() {
        for (va, da, vb, db) in [
            (0.0, 1.0, 0.0, -1.0),
            (0.0, 3.0, 2.9, -0.1),
            (1.0, -0.2, -5.0, 8.0),
            (0.0, 0.0, -1.0, -2.0),
        ] {
            let tau = hermite_turn(va, da, vb, db);
            assert!((0.0..=1.0).contains(&tau), "{tau}");
            let h = 1e-7;
            let slope =
                (hermite(va, da, vb, db, tau + h) - hermite(va, da, vb, db, tau - h)) / (2.0 * h);
            assert!(slope.abs() < 1e-6 * (da.abs() + db.abs() + 1.0), "{slope}");
        }
    }
}
