//! An expression's traced program for `L` independent environments at once (the members
//! of a batch, SPEC 6.1): the steps of [`Program::Tree`] in order, each on the lanes of its
//! operands. Arithmetic is the f64 operation lane by lane (the scalar program's bits);
//! sin, cos, exp and ln are `sim::math`'s lane functions (each within 1 ulp, as the
//! platform's are, so within 2 ulp of [`Expression::eval`]'s call); every other operator is
//! its scalar function lane by lane. A lane's value is a function of its own environment
//! alone: the same bits in any lane at any width.

use super::{power, sign, Expression, Program, Src, Step};
use crate::sim::math::{self, F};

/// The lanes of an operand: an environment slot, an earlier step's value or a constant.
#[inline(always)]
fn read<const L: usize>(src: Src, env: &[F<L>], values: &[F<L>]) -> F<L> {
    match src {
        Src::Env(slot) => env[slot],
        Src::Step(step) => values[step],
        Src::Const(c) => F::splat(c),
    }
}

/// `f` of every lane.
#[inline(always)]
fn map<const L: usize>(a: F<L>, f: impl Fn(f64) -> f64) -> F<L> {
    F(a.0.map(f))
}

/// `f` of every pair of lanes.
#[inline(always)]
fn zip<const L: usize>(a: F<L>, b: F<L>, f: impl Fn(f64, f64) -> f64) -> F<L> {
    F(std::array::from_fn(|lane| f(a.0[lane], b.0[lane])))
}

/// The value of one step on its operands' lanes.
#[inline(always)]
fn step_lanes<const L: usize>(step: Step, env: &[F<L>], values: &[F<L>]) -> F<L> {
    let read = |src: Src| read(src, env, values);
    match step {
        Step::Neg(a) => map(read(a), |a| -a),
        Step::Copy(a) => read(a),
        Step::Sin(a) => math::sin_cos_lanes(read(a)).0,
        Step::Cos(a) => math::sin_cos_lanes(read(a)).1,
        Step::Exp(a) => math::exp_lanes(read(a)),
        Step::Ln(a) => math::ln_lanes(read(a)),
        Step::Sqrt(a) => map(read(a), f64::sqrt),
        Step::Abs(a) => map(read(a), f64::abs),
        Step::Tanh(a) => map(read(a), f64::tanh),
        Step::Sign(a) => map(read(a), sign),
        Step::Unary(f, a) => map(read(a), f),
        Step::Add(a, b) => read(a) + read(b),
        Step::Sub(a, b) => read(a) - read(b),
        Step::Mul(a, b) => read(a) * read(b),
        Step::Div(a, b) => read(a) / read(b),
        Step::Min(a, b) => zip(read(a), read(b), f64::min),
        Step::Max(a, b) => zip(read(a), read(b), f64::max),
        Step::Square(a) => {
            let a = read(a);
            a * a
        }
        Step::Powi(a, e) => map(read(a), |a| a.powi(e)),
        Step::Powf(a, e) => map(read(a), |a| a.powf(e)),
        Step::Pow(a, b) => zip(read(a), read(b), power),
        Step::Binary(f, a, b) => zip(read(a), read(b), f),
    }
}

/// The longest program [`Expression::eval_lanes`] evaluates without its scratch space.
const SHORT: usize = 8;

impl Expression {
    /// The expression of `L` environments at once: `env[slot]` holds slot `slot` of every
    /// lane (the layout of [`Expression::eval`]'s environment). `values` is scratch space
    /// (one entry a step; kept between calls so that it is allocated once).
    #[inline(always)]
    pub fn eval_lanes<const L: usize>(&self, env: &[F<L>], values: &mut Vec<F<L>>) -> F<L> {
        match &self.program {
            Program::Const(c) => F::splat(*c),
            Program::Slot(slot) => env[*slot],
            Program::Tree { steps, .. } if steps.len() <= SHORT => {
                // A short program's values stay on the stack (a fault's bias is a few steps).
                let mut short = [F::splat(0.0); SHORT];
                for (at, &step) in steps.iter().enumerate() {
                    short[at] = step_lanes(step, env, &short[..at]);
                }
                short[steps.len() - 1]
            }
            Program::Tree { steps, .. } => {
                values.clear();
                for &step in steps.iter() {
                    let value = step_lanes(step, env, values);
                    values.push(value);
                }
                // A tree has at least one step, its root the last.
                values[steps.len() - 1]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::expr::tests::{bits, env_names, Generator};
    use rand::{Rng, SeedableRng};

    /// A step's scalar operation on its operands' values.
    type Operation = Box<dyn Fn(&[f64]) -> f64>;

    /// The value of `step` by the scalar operations on scalar operands, and a first-order
    /// bound on how far an evaluation whose sin, cos, exp and ln calls are each within
    /// `ulps` ulp of this one's (and whose operands are within their bounds) can lie from it.
    /// Other operators pass a difference of their operands through only where it is 0.
    fn bounded(step: Step, env: &[f64], values: &[(f64, f64)], ulps: f64) -> (f64, f64) {
        let read = |src: Src| match src {
            Src::Env(slot) => (env[slot], 0.0),
            Src::Step(j) => values[j],
            Src::Const(c) => (c, 0.0),
        };
        // One ulp of |v| (the spacing above it), and the rounding of an arithmetic result.
        let ulp = |v: f64| {
            let v = v.abs();
            if v.is_finite() {
                f64::from_bits(v.to_bits() + 1) - v
            } else {
                f64::INFINITY
            }
        };
        let exact_only = |value: f64, errors: &[f64]| {
            let bound = if errors.iter().all(|&e| e == 0.0) {
                0.0
            } else {
                f64::INFINITY
            };
            (value, bound)
        };
        let arithmetic = |value: f64, propagated: f64| {
            let bound = if propagated == 0.0 {
                0.0
            } else {
                propagated + ulp(value)
            };
            (value, bound)
        };
        match step {
            Step::Neg(a) => (-read(a).0, read(a).1),
            Step::Copy(a) | Step::Abs(a) => {
                let (v, e) = read(a);
                (
                    if matches!(step, Step::Abs(_)) {
                        v.abs()
                    } else {
                        v
                    },
                    e,
                )
            }
            Step::Sin(a) | Step::Cos(a) => {
                let (x, e) = read(a);
                let v = if matches!(step, Step::Sin(_)) {
                    x.sin()
                } else {
                    x.cos()
                };
                (v, e + ulps * ulp(v))
            }
            Step::Exp(a) => {
                let (x, e) = read(a);
                let v = x.exp();
                (v, (x + e).exp() - v + ulps * ulp(v))
            }
            Step::Ln(a) => {
                let (x, e) = read(a);
                let v = x.ln();
                let bound = if e < x {
                    v - (x - e).ln()
                } else {
                    f64::INFINITY
                };
                (v, bound + ulps * ulp(v))
            }
            Step::Add(a, b) | Step::Sub(a, b) => {
                let ((x, ex), (y, ey)) = (read(a), read(b));
                let v = if matches!(step, Step::Add(..)) {
                    x + y
                } else {
                    x - y
                };
                arithmetic(v, ex + ey)
            }
            Step::Mul(a, b) => {
                let ((x, ex), (y, ey)) = (read(a), read(b));
                arithmetic(x * y, x.abs() * ey + y.abs() * ex + ex * ey)
            }
            Step::Square(a) => {
                let (x, e) = read(a);
                arithmetic(x * x, 2.0 * x.abs() * e + e * e)
            }
            Step::Div(a, b) => {
                let ((x, ex), (y, ey)) = (read(a), read(b));
                let bound = if ey < y.abs() {
                    (ex + (x / y).abs() * ey) / (y.abs() - ey)
                } else {
                    f64::INFINITY
                };
                arithmetic(x / y, bound)
            }
            other => {
                // The scalar program's own operation, through a one-step program.
                let (operands, f): (Vec<(f64, f64)>, Operation) = match other {
                    Step::Sqrt(a) => (vec![read(a)], Box::new(|v| v[0].sqrt())),
                    Step::Tanh(a) => (vec![read(a)], Box::new(|v| v[0].tanh())),
                    Step::Sign(a) => (vec![read(a)], Box::new(|v| sign(v[0]))),
                    Step::Unary(f, a) => (vec![read(a)], Box::new(move |v| f(v[0]))),
                    Step::Powi(a, n) => (vec![read(a)], Box::new(move |v| v[0].powi(n))),
                    Step::Powf(a, p) => (vec![read(a)], Box::new(move |v| v[0].powf(p))),
                    Step::Min(a, b) => (vec![read(a), read(b)], Box::new(|v| v[0].min(v[1]))),
                    Step::Max(a, b) => (vec![read(a), read(b)], Box::new(|v| v[0].max(v[1]))),
                    Step::Pow(a, b) => (vec![read(a), read(b)], Box::new(|v| power(v[0], v[1]))),
                    Step::Binary(f, a, b) => {
                        (vec![read(a), read(b)], Box::new(move |v| f(v[0], v[1])))
                    }
                    _ => unreachable!("handled above"),
                };
                let args: Vec<f64> = operands.iter().map(|o| o.0).collect();
                let errors: Vec<f64> = operands.iter().map(|o| o.1).collect();
                exact_only(f(&args), &errors)
            }
        }
    }

    /// Generated expressions at random points, in 4 lanes, against [`Expression::eval`]:
    /// within the first-order bound of 2 ulp a transcendental call carried through the
    /// arithmetic (with a factor 2 for the first order and the rounding of the bound
    /// itself), and exactly where no transcendental call lies between the variables and
    /// the result; and every lane the same bits as the same environment alone (1 lane) and
    /// in 2 lanes.
    #[test]
    fn lanes_are_the_scalar_program_within_the_lane_functions_ulps() {
        let names = env_names();
        let mut generator = Generator {
            rng: rand_pcg::Pcg64::seed_from_u64(20261224),
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(25);
        let (mut compared, mut bounded_inexact, mut exact, mut differ) = (0, 0, 0, 0);
        let mut worst = 0.0f64;
        for _ in 0..1500 {
            let text = generator.expression(3);
            let Ok(e) = Expression::compile(&text, &names) else {
                continue;
            };
            let points: [[f64; 4]; 4] =
                std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-3.0..3.0)));
            let env4: Vec<F<4>> = (0..4)
                .map(|slot| F(std::array::from_fn(|lane| points[lane][slot])))
                .collect();
            let got4 = e.eval_lanes(&env4, &mut Vec::new());
            for (lane, point) in points.iter().enumerate() {
                let env1: Vec<F<1>> = point.iter().map(|&v| F([v])).collect();
                let got1 = e.eval_lanes(&env1, &mut Vec::new()).0[0];
                let env2: Vec<F<2>> = point.iter().map(|&v| F([1.5, v])).collect();
                let got2 = e.eval_lanes(&env2, &mut Vec::new()).0[1];
                let got = got4.0[lane];
                assert_eq!(bits(got), bits(got1), "{text} at {point:?}: lane {lane}");
                assert_eq!(bits(got), bits(got2), "{text} at {point:?}: 2 lanes");
                let want = e.eval(point);
                let (value, bound) = match &e.program {
                    Program::Tree { steps, .. } => {
                        let mut values = Vec::new();
                        for &step in steps.iter() {
                            values.push(bounded(step, point, &values, 2.0));
                        }
                        *values.last().unwrap()
                    }
                    _ => (want, 0.0),
                };
                assert_eq!(bits(value), bits(want), "{text}: the bound's own walk");
                differ += usize::from(bits(got) != bits(want));
                if bound == 0.0 {
                    exact += 1;
                    assert_eq!(bits(got), bits(want), "{text} at {point:?}");
                } else if bound.is_finite() && want.is_finite() {
                    bounded_inexact += 1;
                    let d = (got - want).abs();
                    assert!(
                        d <= 2.0 * bound,
                        "{text} at {point:?}: {got:e} vs {want:e}, bound {bound:e}"
                    );
                    if want != 0.0 {
                        worst = worst.max(d / want.abs());
                    }
                }
                compared += 1;
            }
        }
        println!(
            "{compared} values, {exact} exact, {bounded_inexact} within a bound, {differ} differ, worst relative {worst:e}"
        );
        // The test reaches both kinds, and the lane functions are not the platform's bits.
        assert!(
            exact > 1000 && bounded_inexact > 300,
            "{exact}, {bounded_inexact}"
        );
        assert!(differ > 20, "{differ}");
    }

    /// The presets' bias cos(x1)^2 x2 in lanes against the scalar program: within 6 ulp of
    /// its value, relative (2 ulp of cos, doubled by the square, and one ulp for each of the
    /// two roundings of different operands).
    #[test]
    fn the_preset_bias_in_lanes() {
        let e = Expression::compile("cos(x1)^2*x2", &env_names()).unwrap();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let mut worst = 0.0f64;
        for _ in 0..2000 {
            let x: [[f64; 2]; 4] =
                std::array::from_fn(|_| [rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0)]);
            let env: Vec<F<4>> = (0..4)
                .map(|slot| {
                    F(std::array::from_fn(|lane| match slot {
                        1 | 2 => x[lane][slot - 1],
                        _ => 0.0,
                    }))
                })
                .collect();
            let got = e.eval_lanes(&env, &mut Vec::new());
            for lane in 0..4 {
                let want = e.eval(&[0.0, x[lane][0], x[lane][1], 0.0]);
                let relative = (got.0[lane] - want).abs() / want.abs();
                worst = worst.max(relative);
                assert!(relative <= 6.0 * f64::EPSILON, "{x:?}: {relative:e}");
            }
        }
        println!("worst relative difference {worst:e}");
    }
}
