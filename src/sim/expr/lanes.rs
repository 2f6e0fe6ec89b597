//! An expression's traced program for `L` independent environments at once (the members
//! of a batch, SPEC 6.1): the steps of [`Program::Tree`] in order ([`LaneProgram`]), each on
//! the lanes of its operands. Arithmetic is the f64 operation lane by lane (the scalar program's bits);
//! sin, cos, exp and ln are `sim::math`'s lane functions (each within 1 ulp, as the
//! platform's are, so within 2 ulp of [`Expression::eval`]'s call); every other operator is
//! its scalar function lane by lane. A lane's value is a function of its own environment
//! alone: the same bits in any lane at any width.

use super::{power, sign, Expression, Program, Src, Step};
use crate::sim::math::{self, F};

/// A traced program for lanes: every operand an index into one array of lanes that holds
/// the program's constants, then the values of its steps in order, then the environment's
/// slots. A step reads its operands without asking where they live (a [`Src`]'s kind cost a
/// test and a branch an operand), and nothing is zeroed before a call: the array is the
/// caller's scratch space, written before it is read.
#[derive(Clone, Debug)]
pub(super) struct LaneProgram {
    /// The environment slots the program reads lie below this.
    slots: usize,
    consts: Box<[f64]>,
    ops: Box<[Op]>,
}

/// A [`Step`] on indices into the lanes of a [`LaneProgram`].
#[derive(Clone, Copy, Debug)]
enum Op {
    Neg(u32),
    Copy(u32),
    Sin(u32),
    Cos(u32),
    Exp(u32),
    Ln(u32),
    Sqrt(u32),
    Abs(u32),
    Tanh(u32),
    Sign(u32),
    Unary(fn(f64) -> f64, u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Min(u32, u32),
    Max(u32, u32),
    Square(u32),
    Powi(u32, i32),
    /// The exponent is the constant at the second index.
    Powf(u32, u32),
    Pow(u32, u32),
    Binary(fn(f64, f64) -> f64, u32, u32),
}

impl LaneProgram {
    /// The steps of a traced program (each operand an earlier step, a slot or a constant).
    pub(super) fn new(steps: &[Step]) -> LaneProgram {
        let mut slots = 0;
        let mut consts: Vec<f64> = Vec::new();
        let operands = |step: &Step| -> Vec<Src> {
            match *step {
                Step::Neg(a)
                | Step::Copy(a)
                | Step::Sin(a)
                | Step::Cos(a)
                | Step::Exp(a)
                | Step::Ln(a)
                | Step::Sqrt(a)
                | Step::Abs(a)
                | Step::Tanh(a)
                | Step::Sign(a)
                | Step::Unary(_, a)
                | Step::Square(a)
                | Step::Powi(a, _) => vec![a],
                Step::Powf(a, e) => vec![a, Src::Const(e)],
                Step::Add(a, b)
                | Step::Sub(a, b)
                | Step::Mul(a, b)
                | Step::Div(a, b)
                | Step::Min(a, b)
                | Step::Max(a, b)
                | Step::Pow(a, b)
                | Step::Binary(_, a, b) => vec![a, b],
            }
        };
        for src in steps.iter().flat_map(operands) {
            match src {
                Src::Env(slot) => slots = slots.max(slot + 1),
                Src::Const(c) if !consts.iter().any(|k| k.to_bits() == c.to_bits()) => {
                    consts.push(c)
                }
                _ => {}
            }
        }
        let env = consts.len() + steps.len();
        let index = |src: Src| -> u32 {
            let at = match src {
                Src::Const(c) => consts
                    .iter()
                    .position(|k| k.to_bits() == c.to_bits())
                    .expect("listed"),
                Src::Step(step) => consts.len() + step,
                Src::Env(slot) => env + slot,
            };
            u32::try_from(at).expect("a program of fewer than 2^32 values")
        };
        let ops = steps
            .iter()
            .map(|&step| match step {
                Step::Neg(a) => Op::Neg(index(a)),
                Step::Copy(a) => Op::Copy(index(a)),
                Step::Sin(a) => Op::Sin(index(a)),
                Step::Cos(a) => Op::Cos(index(a)),
                Step::Exp(a) => Op::Exp(index(a)),
                Step::Ln(a) => Op::Ln(index(a)),
                Step::Sqrt(a) => Op::Sqrt(index(a)),
                Step::Abs(a) => Op::Abs(index(a)),
                Step::Tanh(a) => Op::Tanh(index(a)),
                Step::Sign(a) => Op::Sign(index(a)),
                Step::Unary(f, a) => Op::Unary(f, index(a)),
                Step::Add(a, b) => Op::Add(index(a), index(b)),
                Step::Sub(a, b) => Op::Sub(index(a), index(b)),
                Step::Mul(a, b) => Op::Mul(index(a), index(b)),
                Step::Div(a, b) => Op::Div(index(a), index(b)),
                Step::Min(a, b) => Op::Min(index(a), index(b)),
                Step::Max(a, b) => Op::Max(index(a), index(b)),
                Step::Square(a) => Op::Square(index(a)),
                Step::Powi(a, e) => Op::Powi(index(a), e),
                Step::Powf(a, e) => Op::Powf(index(a), index(Src::Const(e))),
                Step::Pow(a, b) => Op::Pow(index(a), index(b)),
                Step::Binary(f, a, b) => Op::Binary(f, index(a), index(b)),
            })
            .collect();
        LaneProgram {
            slots,
            consts: consts.into_boxed_slice(),
            ops,
        }
    }

    /// The program on the `N` slots of `env`'s lanes, `values` its scratch space (kept
    /// between calls so that it is allocated once).
    #[inline(always)]
    fn eval<const L: usize, const N: usize>(
        &self,
        env: &[F<L>; N],
        values: &mut Vec<F<L>>,
    ) -> F<L> {
        assert!(self.slots <= N, "the environment has the program's slots");
        let steps = self.consts.len() + self.ops.len();
        if values.len() < steps + N {
            values.resize(steps + N, F::splat(0.0));
        }
        let values = &mut values[..steps + N];
        values[steps..].copy_from_slice(env);
        for (value, &c) in values.iter_mut().zip(self.consts.iter()) {
            *value = F::splat(c);
        }
        let base = self.consts.len();
        for (at, &op) in self.ops.iter().enumerate() {
            // The operands of step `at` are constants, earlier steps or slots.
            values[base + at] = op_lanes(op, values);
        }
        // A tree has at least one step, its root the last.
        values[steps - 1]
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

/// The value of one step on the lanes of its operands (the scalar program's f64
/// operations, lane by lane; sin, cos, exp and ln `sim::math`'s lane functions).
#[inline(always)]
fn op_lanes<const L: usize>(op: Op, values: &[F<L>]) -> F<L> {
    let read = |at: u32| values[at as usize];
    match op {
        Op::Neg(a) => map(read(a), |a| -a),
        Op::Copy(a) => read(a),
        Op::Sin(a) => math::sin_cos_lanes(read(a)).0,
        Op::Cos(a) => math::sin_cos_lanes(read(a)).1,
        Op::Exp(a) => math::exp_lanes(read(a)),
        Op::Ln(a) => math::ln_lanes(read(a)),
        Op::Sqrt(a) => map(read(a), f64::sqrt),
        Op::Abs(a) => map(read(a), f64::abs),
        Op::Tanh(a) => map(read(a), f64::tanh),
        Op::Sign(a) => map(read(a), sign),
        Op::Unary(f, a) => map(read(a), f),
        Op::Add(a, b) => read(a) + read(b),
        Op::Sub(a, b) => read(a) - read(b),
        Op::Mul(a, b) => read(a) * read(b),
        Op::Div(a, b) => read(a) / read(b),
        Op::Min(a, b) => zip(read(a), read(b), f64::min),
        Op::Max(a, b) => zip(read(a), read(b), f64::max),
        Op::Square(a) => {
            let a = read(a);
            a * a
        }
        Op::Powi(a, e) => map(read(a), |a| a.powi(e)),
        Op::Powf(a, e) => {
            let e = read(e).0[0];
            map(read(a), |a| a.powf(e))
        }
        Op::Pow(a, b) => zip(read(a), read(b), power),
        Op::Binary(f, a, b) => zip(read(a), read(b), f),
    }
}

impl Expression {
    /// The expression of `L` environments at once: `env[slot]` holds slot `slot` of every
    /// lane (the layout of [`Expression::eval`]'s environment). `values` is scratch space
    /// (kept between calls so that it is allocated once).
    #[inline(always)]
    pub fn eval_lanes<const L: usize, const N: usize>(
        &self,
        env: &[F<L>; N],
        values: &mut Vec<F<L>>,
    ) -> F<L> {
        match &self.program {
            Program::Const(c) => F::splat(*c),
            Program::Slot(slot) => env[*slot],
            Program::Tree { lanes, .. } => lanes.eval(env, values),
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
        let mut scratch = Vec::new();
        for _ in 0..1500 {
            let text = generator.expression(3);
            let Ok(e) = Expression::compile(&text, &names) else {
                continue;
            };
            let points: [[f64; 4]; 4] =
                std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-3.0..3.0)));
            let env4: [F<4>; 4] =
                std::array::from_fn(|slot| F(std::array::from_fn(|lane| points[lane][slot])));
            // One scratch space for every program (as a batch keeps its own between calls):
            // what an earlier, longer program left in it is never read.
            let got4 = e.eval_lanes(&env4, &mut scratch);
            for (lane, point) in points.iter().enumerate() {
                let env1: [F<1>; 4] = point.map(|v| F([v]));
                let got1 = e.eval_lanes(&env1, &mut Vec::new()).0[0];
                let env2: [F<2>; 4] = point.map(|v| F([1.5, v]));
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
            let env: [F<4>; 4] = std::array::from_fn(|slot| {
                F(std::array::from_fn(|lane| match slot {
                    1 | 2 => x[lane][slot - 1],
                    _ => 0.0,
                }))
            });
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
