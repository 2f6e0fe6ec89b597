//! The own functions of `sim::math` against the platform's over their ranges (the largest
//! distance in ulp), at their edges, and lane by lane at every width.

use super::*;

/// A deterministic stream of uniform numbers in [0, 1) (SplitMix64).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// The distance in ulp between two doubles of the same sign or zero (the count of doubles
/// between them), 0 for two NaNs, u64::MAX when exactly one is NaN.
fn ulps(a: f64, b: f64) -> u64 {
    if a.is_nan() || b.is_nan() {
        return if a.is_nan() && b.is_nan() {
            0
        } else {
            u64::MAX
        };
    }
    let ordered = |v: f64| {
        let bits = v.to_bits() as i64;
        if bits < 0 {
            i64::MIN - bits
        } else {
            bits
        }
    };
    ordered(a).abs_diff(ordered(b))
}

/// The number of points, the largest distance in ulp of `own` from `libm` at them, and
/// the first point at that distance.
fn worst(
    points: impl Iterator<Item = f64>,
    own: impl Fn(f64) -> f64,
    libm: impl Fn(f64) -> f64,
) -> (u64, f64, usize) {
    let (mut largest, mut at, mut count) = (0u64, f64::NAN, 0usize);
    for x in points {
        count += 1;
        let d = ulps(own(x), libm(x));
        if d > largest || at.is_nan() {
            (largest, at) = (d.max(largest), x);
        }
    }
    (largest, at, count)
}

fn uniform(seed: u64, count: usize, lo: f64, hi: f64) -> impl Iterator<Item = f64> {
    let mut u = Uniform(seed);
    (0..count).map(move |_| u.between(lo, hi))
}

/// 10^e for e uniform in [lo, hi]: every binade alike.
fn log_uniform(seed: u64, count: usize, lo: f64, hi: f64) -> impl Iterator<Item = f64> {
    uniform(seed, count, lo, hi).map(|e| 10f64.powf(e))
}

#[test]
fn exp_is_within_one_ulp_of_the_platform() {
    let ranges: [(f64, f64); 5] = [
        (-1.0, 1.0),
        (-40.0, 40.0),
        (-708.0, 709.78),
        (-1e-8, 1e-8),
        // Subnormal results: the ulp is 2^-1074 there.
        (-745.1, -708.4),
    ];
    for (i, (lo, hi)) in ranges.into_iter().enumerate() {
        let (d, at, n) = worst(uniform(i as u64, 200_000, lo, hi), exp, f64::exp);
        println!("exp on [{lo}, {hi}]: {n} points, largest distance {d} ulp at {at:e}");
        assert!(d <= 1, "exp({at:e}): {d} ulp");
    }
}

#[test]
fn exp_at_its_edges() {
    assert_eq!(exp(0.0), 1.0);
    assert_eq!(exp(-0.0), 1.0);
    assert!(exp(f64::NAN).is_nan());
    assert_eq!(exp(f64::INFINITY), f64::INFINITY);
    assert_eq!(exp(f64::NEG_INFINITY), 0.0);
    // Overflow: the largest finite result and the first infinite one, as the platform's.
    for x in [709.782712893383, 709.7827128933841, 709.79, 710.0, 1e300] {
        assert_eq!(exp(x).is_infinite(), x.exp().is_infinite(), "{x}");
        assert!(ulps(exp(x), x.exp()) <= 1, "{x}");
    }
    // Underflow: the smallest subnormal results and zero.
    for x in [-745.0, -745.13, -745.1332191019411, -745.14, -746.0, -1e300] {
        assert!(
            ulps(exp(x), x.exp()) <= 1,
            "{x}: {:e} vs {:e}",
            exp(x),
            x.exp()
        );
    }
    assert_eq!(exp(-745.2), 0.0);
    assert!(exp(-745.0) > 0.0);
    // Tiny arguments: 1 + x to the bit.
    for x in [1e-300, -1e-300, 1e-17, -1e-17, f64::MIN_POSITIVE] {
        assert_eq!(exp(x), 1.0);
    }
    assert!(ulps(exp(1.0), std::f64::consts::E) <= 1);
}

#[test]
fn ln_is_within_one_ulp_of_the_platform() {
    let cases: [(u64, Box<dyn Iterator<Item = f64>>, &str); 5] = [
        (0, Box::new(uniform(10, 200_000, 0.5, 2.0)), "[0.5, 2]"),
        (
            1,
            Box::new(uniform(11, 200_000, 1.0 - 1e-6, 1.0 + 1e-6)),
            "1 +- 1e-6",
        ),
        (
            2,
            Box::new(log_uniform(12, 200_000, -307.0, 308.0)),
            "1e-307..1e308",
        ),
        (
            3,
            Box::new(log_uniform(13, 100_000, -323.0, -308.0)),
            "subnormal",
        ),
        (
            4,
            Box::new(uniform(14, 100_000, 0.0, 1.22)),
            "the barrier's D in (0, kb^4)",
        ),
    ];
    for (_, points, label) in cases {
        let (d, at, n) = worst(points, ln, f64::ln);
        println!("ln on {label}: {n} points, largest distance {d} ulp at {at:e}");
        assert!(d <= 1, "ln({at:e}): {d} ulp");
    }
}

#[test]
fn ln_at_its_edges() {
    assert_eq!(ln(1.0), 0.0);
    assert_eq!(ln(0.0), f64::NEG_INFINITY);
    assert_eq!(ln(-0.0), f64::NEG_INFINITY);
    assert!(ln(-1.0).is_nan());
    assert!(ln(-1e-310).is_nan());
    assert!(ln(f64::NEG_INFINITY).is_nan());
    assert!(ln(f64::NAN).is_nan());
    assert_eq!(ln(f64::INFINITY), f64::INFINITY);
    for x in [
        f64::from_bits(1),
        f64::from_bits(2),
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE * (1.0 - f64::EPSILON),
        f64::MAX,
        std::f64::consts::E,
        2.0,
        0.5,
        std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::SQRT_2,
    ] {
        assert!(
            ulps(ln(x), x.ln()) <= 1,
            "ln({x:e}) = {:e} vs {:e}",
            ln(x),
            x.ln()
        );
    }
    // Exact at powers of two up to the rounding of k ln 2.
    for k in [-1074, -1022, -1, 1, 52, 1023] {
        let x = 2f64.powi(k);
        assert!(ulps(ln(x), x.ln()) <= 1, "2^{k}");
    }
}

#[test]
fn sin_and_cos_are_within_one_ulp_of_the_platform() {
    let mut cases: Vec<(String, Vec<f64>)> = vec![
        (
            "[-pi/4, pi/4]".into(),
            uniform(20, 200_000, -0.786, 0.786).collect(),
        ),
        (
            "[-10, 10]".into(),
            uniform(21, 200_000, -10.0, 10.0).collect(),
        ),
        (
            "[-1e4, 1e4]".into(),
            uniform(22, 200_000, -1e4, 1e4).collect(),
        ),
        (
            "[-1.6e6, 1.6e6]".into(),
            uniform(23, 200_000, -1.64e6, 1.64e6).collect(),
        ),
        (
            "tiny".into(),
            log_uniform(24, 50_000, -300.0, -5.0).collect(),
        ),
    ];
    // The hard cases of the reduction: the doubles nearest to multiples of pi/2, where x
    // mod pi/2 cancels to a few bits, and their neighbours.
    let mut near = Vec::new();
    for n in (1..1_000_000u64).step_by(997).chain(1..200) {
        let x = n as f64 * std::f64::consts::FRAC_PI_2;
        for bits in [x.to_bits() - 1, x.to_bits(), x.to_bits() + 1] {
            near.push(f64::from_bits(bits));
            near.push(-f64::from_bits(bits));
        }
    }
    cases.push(("near n pi/2".into(), near));
    for (label, points) in cases {
        // Never beyond 1 (Example 1's gain floor rests on |cos| <= 1).
        assert!(points.iter().all(|&x| {
            let (s, c) = sin_cos(x);
            s.abs() <= 1.0 && c.abs() <= 1.0
        }));
        let (ds, ats, n) = worst(points.iter().copied(), |x| sin_cos(x).0, f64::sin);
        let (dc, atc, _) = worst(points.iter().copied(), |x| sin_cos(x).1, f64::cos);
        println!(
            "sin on {label}: {n} points, largest distance {ds} ulp at {ats:e}; cos {dc} at {atc:e}"
        );
        assert!(ds <= 1, "sin({ats:e}): {ds} ulp");
        assert!(dc <= 1, "cos({atc:e}): {dc} ulp");
    }
}

#[test]
fn sin_and_cos_at_their_edges() {
    assert_eq!(sin_cos(0.0), (0.0, 1.0));
    let (s, c) = sin_cos(-0.0);
    assert_eq!((s.to_bits(), c), ((-0.0f64).to_bits(), 1.0));
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let (s, c) = sin_cos(x);
        assert!(s.is_nan() && c.is_nan(), "{x}");
    }
    // Beyond the reduction's reach: the platform's values to the bit.
    for x in [
        SIN_COS_REDUCED,
        -SIN_COS_REDUCED,
        1e7,
        1e22,
        -3.5e300,
        f64::MAX,
    ] {
        assert_eq!(sin_cos(x), x.sin_cos(), "{x}");
    }
    // Just inside it.
    let x = f64::from_bits(SIN_COS_REDUCED.to_bits() - 1);
    assert!(ulps(sin_cos(x).0, x.sin()) <= 1 && ulps(sin_cos(x).1, x.cos()) <= 1);
    // The identities the quadrants rest on.
    let (s, c) = sin_cos(std::f64::consts::FRAC_PI_2);
    assert_eq!(s, 1.0);
    assert!((c - 6.123233995736766e-17).abs() < 1e-32);
    for x in [1e-300, -1e-300, f64::from_bits(1), 1e-9] {
        assert_eq!(sin_cos(x).0, x);
        assert_eq!(sin_cos(x).1, 1.0);
    }
}

/// Inputs with every special case among ordinary numbers.
fn mixed(seed: u64, count: usize) -> Vec<f64> {
    let specials = [
        0.0,
        -0.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::from_bits(1),
        -745.2,
        709.8,
        2e6,
        -1e300,
    ];
    let mut u = Uniform(seed);
    (0..count)
        .map(|i| {
            if i % 7 == 3 {
                specials[i % specials.len()]
            } else {
                u.between(-50.0, 50.0) * 10f64.powi((i % 5) as i32 - 2)
            }
        })
        .collect()
}

fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// The lanes of every width give every value the scalar function's bits, in every lane.
fn lanes_of_width<const L: usize>() {
    let values = mixed(L as u64, 997);
    for start in 0..values.len() - L {
        let mut lanes = [0.0; L];
        lanes.copy_from_slice(&values[start..start + L]);
        let e = exp_lanes(F(lanes)).0;
        let l = ln_lanes(F(lanes)).0;
        let (s, c) = sin_cos_lanes(F(lanes));
        let (s, c) = (s.0, c.0);
        for lane in 0..L {
            let x = lanes[lane];
            assert!(same_bits(e[lane], exp(x)), "exp({x:e}) lane {lane} of {L}");
            assert!(same_bits(l[lane], ln(x)), "ln({x:e}) lane {lane} of {L}");
            let (sx, cx) = sin_cos(x);
            assert!(same_bits(s[lane], sx), "sin({x:e}) lane {lane} of {L}");
            assert!(same_bits(c[lane], cx), "cos({x:e}) lane {lane} of {L}");
            assert!(same_bits(Lanes::sin(x), sx) && same_bits(Lanes::cos(x), cx));
            assert!(same_bits(Lanes::exp(x), exp(x)) && same_bits(Lanes::ln(x), ln(x)));
        }
        // The trait's packed forms: the own functions' lanes, the platform's per value.
        let (ts, tc) = Lanes::sin_cos_lanes(lanes);
        let (ps, pc) = Libm::sin_cos_lanes(lanes);
        for lane in 0..L {
            let x = lanes[lane];
            assert!(same_bits(Lanes::exp_lanes(lanes)[lane], e[lane]));
            assert!(same_bits(Lanes::ln_lanes(lanes)[lane], l[lane]));
            assert!(same_bits(Lanes::sin_lanes(lanes)[lane], s[lane]));
            assert!(same_bits(ts[lane], s[lane]) && same_bits(tc[lane], c[lane]));
            assert!(same_bits(Libm::exp_lanes(lanes)[lane], x.exp()));
            assert!(same_bits(Libm::ln_lanes(lanes)[lane], x.ln()));
            assert!(same_bits(Libm::sin_lanes(lanes)[lane], x.sin()));
            assert!(same_bits(ps[lane], x.sin()) && same_bits(pc[lane], x.cos()));
        }
    }
}

#[test]
fn every_lane_of_every_width_is_the_scalar_function() {
    lanes_of_width::<1>();
    lanes_of_width::<2>();
    lanes_of_width::<4>();
    lanes_of_width::<8>();
}
