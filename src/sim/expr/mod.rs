//! User expressions (custom plants, fault effectiveness and bias), parsed once by exmex
//! and evaluated many times against a fixed slot layout.
//!
//! Variables are bound to slots of an environment slice `[t, x1, .., xn, u]` when the
//! expression is compiled. exmex parses the text (with numbers in scientific notation, see
//! [`Literal`]) and derives it symbolically; the evaluation is ours: the expression is
//! traced once into a short program of f64 operations ([`Program`]) that reads its
//! variables from the environment in place.
//!
//! The program performs exactly the operations exmex's `FlatEx::eval` performs, in the same
//! order and on the same operands, so it gives the same f64, bit for bit. This holds by
//! construction: the program is recorded by running exmex's own parser, constant folding
//! and evaluation on a tracing number type ([`Trace`]) whose operators are those of
//! [`BackstepOps`] in the same order with the same priorities, so exmex builds the same
//! flat expression for it and applies the same operators to it in the same order; each
//! operator is recorded instead of computed, and an operator on two constants is computed
//! at once by the f64 operator itself. The test `program_equals_exmex_bit_for_bit` checks
//! it on generated expressions and points.

use std::cell::RefCell;
use std::str::FromStr;
use std::sync::{Arc, OnceLock};

use exmex::prelude::*;
use exmex::{BinOp, FloatOpsFactory, MakeOperators, MatchLiteral, Operator};

mod affine;
mod lanes;
pub use affine::ExpAffine;
use affine::{shape_of, Shape};

/// x^b as `^` computes it: small whole exponents by repeated multiplication (x^2 is x*x,
/// not powf).
#[inline]
fn power(a: f64, b: f64) -> f64 {
    if b == 2.0 {
        a * a
    } else if b.fract() == 0.0 && b.abs() <= 16.0 {
        a.powi(b as i32)
    } else {
        a.powf(b)
    }
}

/// sign(a): -1, 0 or 1 (NaN for NaN, which compares false both ways and gives 0).
#[inline]
fn sign(a: f64) -> f64 {
    if a > 0.0 {
        1.0
    } else if a < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The operators of SPEC 5.1: exmex's float operators plus `sign`, with `min(a, b)` and
/// `max(a, b)` written as functions.
#[derive(Clone, Debug)]
pub struct BackstepOps;

impl MakeOperators<f64> for BackstepOps {
    fn make<'a>() -> Vec<Operator<'a, f64>> {
        let mut ops = FloatOpsFactory::<f64>::make();
        ops.retain(|op| op.repr() != "^");
        ops.push(Operator::make_bin(
            "^",
            BinOp {
                apply: power,
                prio: 4,
                is_commutative: false,
            },
        ));
        ops.push(Operator::make_unary("sign", sign));
        // exmex's min and max are infix; the rewrite below turns min(a, b) into (a) min (b).
        ops.retain(|op| op.repr() != "min" && op.repr() != "max");
        ops.push(Operator::make_bin(
            "min",
            BinOp {
                apply: |a: f64, b: f64| a.min(b),
                prio: 0,
                is_commutative: true,
            },
        ));
        ops.push(Operator::make_bin(
            "max",
            BinOp {
                apply: |a: f64, b: f64| a.max(b),
                prio: 0,
                is_commutative: true,
            },
        ));
        ops
    }
}

/// Number literals: exmex's (digits with at most one dot: `2`, `0.5`, `.5`, `1.`) with an
/// optional exponent, `e` or `E`, an optional sign and at least one digit: `1e-3`,
/// `2.5E+2`. Without an exponent's digits the `e` stays Euler's number, as before.
#[derive(Clone, Debug)]
pub struct Literal;

impl MatchLiteral for Literal {
    fn is_literal(text: &str) -> Option<&str> {
        let bytes = text.as_bytes();
        let mantissa = bytes
            .iter()
            .take_while(|b| b.is_ascii_digit() || **b == b'.')
            .count();
        let dots = bytes[..mantissa].iter().filter(|b| **b == b'.').count();
        if !((mantissa > 1 && dots < 2) || (mantissa == 1 && dots == 0)) {
            return None;
        }
        let mut end = mantissa;
        if matches!(bytes.get(end), Some(b'e' | b'E')) {
            let mut at = end + 1;
            if matches!(bytes.get(at), Some(b'+' | b'-')) {
                at += 1;
            }
            let digits = bytes[at.min(bytes.len())..]
                .iter()
                .take_while(|b| b.is_ascii_digit())
                .count();
            if digits > 0 {
                end = at + digits;
            }
        }
        Some(&text[..end])
    }
}

type Flat = FlatEx<f64, BackstepOps, Literal>;
type TraceFlat = FlatEx<Trace, TraceOps, Literal>;

/// [`BackstepOps`], made once: the tracing operators refer to them by index.
fn f64_ops() -> &'static [Operator<'static, f64>] {
    static OPS: OnceLock<Vec<Operator<'static, f64>>> = OnceLock::new();
    OPS.get_or_init(BackstepOps::make)
}

/// A number while an expression is traced: a constant (computed at once), a variable of
/// the expression (exmex's index), or the result of a recorded operation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Trace {
    Const(f64),
    Var(usize),
    Op(usize),
}

impl Default for Trace {
    fn default() -> Self {
        Trace::Const(0.0)
    }
}

impl FromStr for Trace {
    type Err = std::num::ParseFloatError;
    /// A literal as exmex reads it for f64.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        f64::from_str(s).map(Trace::Const)
    }
}

// The conversions exmex's symbolic derivatives use for their constants, as for f64.
impl From<f32> for Trace {
    fn from(value: f32) -> Self {
        Trace::Const(f64::from(value))
    }
}

impl From<u8> for Trace {
    fn from(value: u8) -> Self {
        Trace::Const(f64::from(value))
    }
}

/// One recorded operation: the index of its operator in [`BackstepOps`], unary or binary,
/// and its operands.
#[derive(Clone, Copy, Debug)]
struct Recorded {
    op: usize,
    operands: (Trace, Option<Trace>),
}

thread_local! {
    /// The operations recorded by the current trace.
    static TAPE: RefCell<Vec<Recorded>> = const { RefCell::new(Vec::new()) };
}

/// The tracing version of binary operator `K`: on two constants, the f64 operator itself;
/// otherwise the operation is recorded.
fn trace_binary<const K: usize>(a: Trace, b: Trace) -> Trace {
    match (a, b) {
        (Trace::Const(a), Trace::Const(b)) => {
            let op = f64_ops()[K].bin().expect("a binary operator");
            Trace::Const((op.apply)(a, b))
        }
        _ => record(K, a, Some(b)),
    }
}

/// The tracing version of unary operator `K`.
fn trace_unary<const K: usize>(a: Trace) -> Trace {
    match a {
        Trace::Const(a) => {
            let op = f64_ops()[K].unary().expect("a unary operator");
            Trace::Const(op(a))
        }
        _ => record(K, a, None),
    }
}

fn record(op: usize, a: Trace, b: Option<Trace>) -> Trace {
    TAPE.with(|tape| {
        let mut tape = tape.borrow_mut();
        tape.push(Recorded {
            op,
            operands: (a, b),
        });
        Trace::Op(tape.len() - 1)
    })
}

/// The most operators [`TraceOps`] can mirror (BackstepOps has 41).
const MAX_OPS: usize = 64;

macro_rules! tables {
    ($($k:literal)*) => {
        const BINARY: [fn(Trace, Trace) -> Trace; MAX_OPS] = [$(trace_binary::<$k>),*];
        const UNARY: [fn(Trace) -> Trace; MAX_OPS] = [$(trace_unary::<$k>),*];
    };
}
tables!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31
    32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61
    62 63);

/// [`BackstepOps`] for [`Trace`]: the same operators in the same order, with the same
/// representations, priorities and commutativity, so that exmex parses a text into the
/// same flat expression for both number types.
#[derive(Clone, Debug)]
pub struct TraceOps;

impl MakeOperators<Trace> for TraceOps {
    fn make<'a>() -> Vec<Operator<'a, Trace>> {
        let ops = f64_ops();
        assert!(ops.len() <= MAX_OPS, "more operators than the trace tables");
        ops.iter()
            .enumerate()
            .map(|(k, op)| {
                let binary = op.bin().ok().map(|b| BinOp {
                    apply: BINARY[k],
                    prio: b.prio,
                    is_commutative: b.is_commutative,
                });
                match (op.constant(), binary, op.has_unary()) {
                    (Some(c), _, _) => Operator::make_constant(op.repr(), Trace::Const(c)),
                    (None, Some(b), true) => Operator::make_bin_unary(op.repr(), b, UNARY[k]),
                    (None, Some(b), false) => Operator::make_bin(op.repr(), b),
                    (None, None, _) => Operator::make_unary(op.repr(), UNARY[k]),
                }
            })
            .collect()
    }
}

/// An operand of a program step: an environment slot, an earlier step's result, or a
/// constant.
#[derive(Clone, Copy, Debug)]
enum Src {
    Env(usize),
    Step(usize),
    Const(f64),
}

/// One step of a program. The named steps are the operators of [`BackstepOps`] written
/// out (the same f64 expressions as there and in exmex's `FloatOpsFactory`); any other
/// operator is called through exmex's own function pointer.
#[derive(Clone, Copy, Debug)]
enum Step {
    Neg(Src),
    Copy(Src),
    Sin(Src),
    Cos(Src),
    Exp(Src),
    Ln(Src),
    Sqrt(Src),
    Abs(Src),
    Tanh(Src),
    Sign(Src),
    Unary(fn(f64) -> f64, Src),
    Add(Src, Src),
    Sub(Src, Src),
    Mul(Src, Src),
    Div(Src, Src),
    Min(Src, Src),
    Max(Src, Src),
    /// `^` with a constant exponent 2: a * a, the first branch of [`power`].
    Square(Src),
    /// `^` with another constant whole exponent of at most 16 in magnitude: powi.
    Powi(Src, i32),
    /// `^` with another constant exponent: powf.
    Powf(Src, f64),
    /// `^` with an exponent known only at run time: [`power`].
    Pow(Src, Src),
    Binary(fn(f64, f64) -> f64, Src, Src),
}

/// A compiled subexpression: a closure over the environment.
type Node = Arc<dyn Fn(&[f64]) -> f64 + Send + Sync>;

/// An operand while the closures are built.
enum Operand {
    Env(usize),
    Const(f64),
    Node(Node),
}

/// How a closure reads one operand; each kind is its own type, so that reading a slot or
/// a constant is inlined into the closure that uses it.
trait Read: Send + Sync + 'static {
    fn read(&self, env: &[f64]) -> f64;
}

struct FromEnv(usize);
struct FromConst(f64);
struct FromNode(Node);

impl Read for FromEnv {
    #[inline(always)]
    fn read(&self, env: &[f64]) -> f64 {
        env[self.0]
    }
}

impl Read for FromConst {
    #[inline(always)]
    fn read(&self, _: &[f64]) -> f64 {
        self.0
    }
}

impl Read for FromNode {
    #[inline(always)]
    fn read(&self, env: &[f64]) -> f64 {
        (self.0)(env)
    }
}

fn unary_with<F, A>(f: F, a: A) -> Node
where
    F: Fn(f64) -> f64 + Send + Sync + 'static,
    A: Read,
{
    Arc::new(move |env: &[f64]| f(a.read(env)))
}

/// The closure of a unary operation `f` on `a`.
fn unary<F>(f: F, a: Operand) -> Node
where
    F: Fn(f64) -> f64 + Send + Sync + 'static,
{
    match a {
        Operand::Env(slot) => unary_with(f, FromEnv(slot)),
        Operand::Const(c) => unary_with(f, FromConst(c)),
        Operand::Node(node) => unary_with(f, FromNode(node)),
    }
}

fn binary_with<F, A, B>(f: F, a: A, b: B) -> Node
where
    F: Fn(f64, f64) -> f64 + Send + Sync + 'static,
    A: Read,
    B: Read,
{
    Arc::new(move |env: &[f64]| f(a.read(env), b.read(env)))
}

fn binary_then<F, A>(f: F, a: A, b: Operand) -> Node
where
    F: Fn(f64, f64) -> f64 + Send + Sync + 'static,
    A: Read,
{
    match b {
        Operand::Env(slot) => binary_with(f, a, FromEnv(slot)),
        Operand::Const(c) => binary_with(f, a, FromConst(c)),
        Operand::Node(node) => binary_with(f, a, FromNode(node)),
    }
}

/// The closure of a binary operation `f` on `a` and `b`.
fn binary<F>(f: F, a: Operand, b: Operand) -> Node
where
    F: Fn(f64, f64) -> f64 + Send + Sync + 'static,
{
    match a {
        Operand::Env(slot) => binary_then(f, FromEnv(slot), b),
        Operand::Const(c) => binary_then(f, FromConst(c), b),
        Operand::Node(node) => binary_then(f, FromNode(node), b),
    }
}

/// The tree of closures of `steps`, rooted at the last step.
fn build(steps: &[Step]) -> Result<Node, String> {
    let mut nodes: Vec<Option<Node>> = Vec::with_capacity(steps.len());
    for step in steps {
        let mut operand = |src: Src| match src {
            Src::Env(slot) => Ok(Operand::Env(slot)),
            Src::Const(c) => Ok(Operand::Const(c)),
            Src::Step(j) => nodes
                .get_mut(j)
                .and_then(Option::take)
                .map(Operand::Node)
                .ok_or_else(|| format!("step {j} is used twice or before it is made")),
        };
        let node = match *step {
            Step::Neg(a) => unary(|a: f64| -a, operand(a)?),
            Step::Copy(a) => unary(|a: f64| a, operand(a)?),
            Step::Sin(a) => unary(f64::sin, operand(a)?),
            Step::Cos(a) => unary(f64::cos, operand(a)?),
            Step::Exp(a) => unary(f64::exp, operand(a)?),
            Step::Ln(a) => unary(f64::ln, operand(a)?),
            Step::Sqrt(a) => unary(f64::sqrt, operand(a)?),
            Step::Abs(a) => unary(f64::abs, operand(a)?),
            Step::Tanh(a) => unary(f64::tanh, operand(a)?),
            Step::Sign(a) => unary(sign, operand(a)?),
            Step::Unary(f, a) => unary(f, operand(a)?),
            Step::Add(a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(|a: f64, b: f64| a + b, a, b)
            }
            Step::Sub(a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(|a: f64, b: f64| a - b, a, b)
            }
            Step::Mul(a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(|a: f64, b: f64| a * b, a, b)
            }
            Step::Div(a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(|a: f64, b: f64| a / b, a, b)
            }
            Step::Min(a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(f64::min, a, b)
            }
            Step::Max(a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(f64::max, a, b)
            }
            Step::Square(a) => unary(|a: f64| a * a, operand(a)?),
            Step::Powi(a, e) => unary(move |a: f64| a.powi(e), operand(a)?),
            Step::Powf(a, e) => unary(move |a: f64| a.powf(e), operand(a)?),
            Step::Pow(a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(power, a, b)
            }
            Step::Binary(f, a, b) => {
                let (a, b) = (operand(a)?, operand(b)?);
                binary(f, a, b)
            }
        };
        nodes.push(Some(node));
    }
    let root = nodes.pop().flatten().ok_or("no steps")?;
    if nodes.iter().any(Option::is_some) {
        return Err("a step's result is not used".into());
    }
    Ok(root)
}

/// An expression compiled to f64 operations.
#[derive(Clone)]
enum Program {
    /// The expression is a constant (exmex folded it, or the trace did).
    Const(f64),
    /// The expression is one variable, read from this slot.
    Slot(usize),
    /// The recorded steps, and the same steps as nested closures: every step's result is
    /// the operand of exactly one later step (exmex consumes each number once), so the
    /// steps form a tree whose root is the last step. Each closure computes its operands
    /// and then its operation: the same f64 operation on the same operands as the step.
    /// `lanes` is the same steps for lanes ([`lanes::LaneProgram`]).
    Tree {
        steps: Box<[Step]>,
        root: Node,
        lanes: lanes::LaneProgram,
    },
}

impl std::fmt::Debug for Program {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Program::Const(c) => write!(f, "Const({c:?})"),
            Program::Slot(slot) => write!(f, "Slot({slot})"),
            Program::Tree { steps, .. } => f.debug_list().entries(steps.iter()).finish(),
        }
    }
}

impl Program {
    /// Traces `flat` (whose variables live in `slots`) into a program.
    fn trace(flat: &TraceFlat, slots: &[usize]) -> Result<Program, String> {
        TAPE.with(|tape| tape.borrow_mut().clear());
        let vars: Vec<Trace> = (0..slots.len()).map(Trace::Var).collect();
        let result = flat.eval(&vars).map_err(|e| e.to_string());
        let tape = TAPE.with(|tape| std::mem::take(&mut *tape.borrow_mut()));
        let src = |t: Trace| match t {
            Trace::Const(c) => Src::Const(c),
            Trace::Var(i) => Src::Env(slots[i]),
            Trace::Op(k) => Src::Step(k),
        };
        let ops = f64_ops();
        let mut steps = Vec::with_capacity(tape.len());
        for recorded in &tape {
            let op = &ops[recorded.op];
            let a = src(recorded.operands.0);
            let step = match recorded.operands.1 {
                None => match op.repr() {
                    "-" => Step::Neg(a),
                    "+" => Step::Copy(a),
                    "sin" => Step::Sin(a),
                    "cos" => Step::Cos(a),
                    "exp" => Step::Exp(a),
                    "ln" | "log" => Step::Ln(a),
                    "sqrt" => Step::Sqrt(a),
                    "abs" => Step::Abs(a),
                    "tanh" => Step::Tanh(a),
                    "sign" => Step::Sign(a),
                    _ => Step::Unary(op.unary().map_err(|e| e.to_string())?, a),
                },
                Some(b) => {
                    let b = src(b);
                    match op.repr() {
                        "+" => Step::Add(a, b),
                        "-" => Step::Sub(a, b),
                        "*" => Step::Mul(a, b),
                        "/" => Step::Div(a, b),
                        "min" => Step::Min(a, b),
                        "max" => Step::Max(a, b),
                        // The branches of `power`, taken once for a constant exponent.
                        "^" => match b {
                            Src::Const(2.0) => Step::Square(a),
                            Src::Const(e) if e.fract() == 0.0 && e.abs() <= 16.0 => {
                                Step::Powi(a, e as i32)
                            }
                            Src::Const(e) => Step::Powf(a, e),
                            _ => Step::Pow(a, b),
                        },
                        _ => Step::Binary((op.bin().map_err(|e| e.to_string())?).apply, a, b),
                    }
                }
            };
            steps.push(step);
        }
        Ok(match result? {
            Trace::Const(c) => Program::Const(c),
            Trace::Var(i) => Program::Slot(slots[i]),
            // Every recorded operation feeds the result, so the last one is the result.
            Trace::Op(k) if k + 1 == steps.len() => Program::Tree {
                root: build(&steps)?,
                lanes: lanes::LaneProgram::new(&steps),
                steps: steps.into_boxed_slice(),
            },
            Trace::Op(_) => return Err("the trace did not end with its result".into()),
        })
    }

    #[inline]
    fn eval(&self, env: &[f64]) -> f64 {
        match self {
            Program::Const(c) => *c,
            Program::Slot(slot) => env[*slot],
            Program::Tree { root, .. } => root(env),
        }
    }
}

/// A compiled expression bound to environment slots.
#[derive(Clone, Debug)]
pub struct Expression {
    text: String,
    /// exmex's expression: the variable names and the symbolic derivatives. Boxed, as is
    /// `traced`: exmex keeps tens of kilobytes inline, and a spec holds many expressions
    /// (an unboxed `Expression` made validation's stack frames hundreds of kilobytes).
    flat: Box<Flat>,
    /// The same expression for the tracing number type, whose derivatives trace into
    /// programs.
    traced: Box<TraceFlat>,
    /// For each exmex variable (in exmex's alphabetical order), its slot in the environment.
    slots: Vec<usize>,
    /// What an evaluation runs.
    program: Program,
}

/// Why an expression was rejected.
#[derive(Debug, Clone, PartialEq)]
pub enum ExprError {
    /// The text does not parse.
    Syntax(String),
    /// A variable that this expression may not use.
    UnknownVariable(String),
}

impl std::fmt::Display for ExprError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExprError::Syntax(m) => write!(f, "does not parse: {m}"),
            ExprError::UnknownVariable(v) => write!(f, "uses `{v}`, which is not allowed here"),
        }
    }
}

impl Expression {
    /// Parses `text`; `allowed` maps each variable name the expression may use to its slot.
    pub fn compile(text: &str, allowed: &[(&str, usize)]) -> Result<Expression, ExprError> {
        if text.trim().is_empty() {
            return Err(ExprError::Syntax("the expression is empty".into()));
        }
        let rewritten = rewrite_functions(text).map_err(ExprError::Syntax)?;
        let flat = Flat::parse(&rewritten).map_err(|e| ExprError::Syntax(e.to_string()))?;
        let mut slots = Vec::new();
        for name in flat.var_names() {
            match allowed.iter().find(|(n, _)| n == name) {
                Some((_, slot)) => slots.push(*slot),
                None => return Err(ExprError::UnknownVariable(name.clone())),
            }
        }
        let traced = TraceFlat::parse(&rewritten).map_err(|e| ExprError::Syntax(e.to_string()))?;
        let program = Program::trace(&traced, &slots).map_err(ExprError::Syntax)?;
        Ok(Expression {
            text: text.to_string(),
            flat: Box::new(flat),
            traced: Box::new(traced),
            slots,
            program,
        })
    }

    /// The variable names the expression uses.
    pub fn variables(&self) -> &[String] {
        self.flat.var_names()
    }

    /// The partial derivative with respect to the variable `name`, symbolically (exmex),
    /// bound to the same slots. A variable the expression does not use gives 0. Fails for
    /// operators without a derivative rule (`abs`, `sign`, `min`, `max`).
    pub fn partial(&self, name: &str) -> Result<Expression, String> {
        let Some(index) = self.flat.var_names().iter().position(|v| v == name) else {
            return Expression::compile("0", &[]).map_err(|e| e.to_string());
        };
        let derivative = (*self.flat)
            .clone()
            .partial(index)
            .map_err(|e| format!("has no symbolic derivative in {name}: {e}"))?;
        // The same derivative of the tracing expression: exmex's differentiation depends on
        // the operators and the kinds of the nodes, never on the numbers' type.
        let traced = (*self.traced)
            .clone()
            .partial(index)
            .map_err(|e| format!("has no symbolic derivative in {name}: {e}"))?;
        if traced.var_names() != derivative.var_names() {
            return Err(format!(
                "the derivative in {name} has variables {:?} and, traced, {:?}",
                derivative.var_names(),
                traced.var_names()
            ));
        }
        // The derivative takes the same parameters as the expression, by name.
        let mut slots = Vec::new();
        for var in derivative.var_names() {
            let at = self.flat.var_names().iter().position(|v| v == var);
            match at {
                Some(at) => slots.push(self.slots[at]),
                None => return Err(format!("derivative uses unknown variable `{var}`")),
            }
        }
        let program = Program::trace(&traced, &slots)?;
        Ok(Expression {
            text: format!("d({})/d{name}", self.text),
            flat: Box::new(derivative),
            traced: Box::new(traced),
            slots,
            program,
        })
    }

    /// Some when the expression is `offset + scale * exp(rate * s)` in the variable of
    /// environment slot `slot` alone (with rate and scale not zero), like the fault
    /// effectiveness of the presets: such a function on an equally spaced grid follows by
    /// one multiplication a point (see `actuator::kappa_table`). The constants are those of
    /// the expression up to rounding.
    pub fn exp_affine(&self, slot: usize) -> Option<ExpAffine> {
        let Program::Tree { steps, .. } = &self.program else {
            return None;
        };
        match shape_of(steps, Src::Step(steps.len().checked_sub(1)?), slot)? {
            Shape::Exp(offset, scale, rate) if scale != 0.0 && rate != 0.0 => Some(ExpAffine {
                offset,
                scale,
                rate,
            }),
            _ => None,
        }
    }

    /// The text as the user wrote it.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Evaluates against `env`; a failed evaluation gives NaN, which the stepper reports as
    /// divergence with the time and channel.
    #[inline]
    pub fn eval(&self, env: &[f64]) -> f64 {
        self.program.eval(env)
    }

    /// Evaluates through exmex's `FlatEx::eval`, as every evaluation did before the
    /// programs: the reference the programs are tested against.
    pub fn eval_exmex(&self, env: &[f64]) -> f64 {
        let values: Vec<f64> = self.slots.iter().map(|&slot| env[slot]).collect();
        self.flat.eval(&values).unwrap_or(f64::NAN)
    }
}

/// Rewrites `min(a, b)` and `max(a, b)` into exmex's infix form `((a) min (b))`.
fn rewrite_functions(text: &str) -> Result<String, String> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len() + 8);
    let mut i = 0;
    while i < chars.len() {
        let rest: String = chars[i..].iter().take(4).collect();
        let at_word_start = i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
        let name = if rest.starts_with("min") {
            Some("min")
        } else if rest.starts_with("max") {
            Some("max")
        } else {
            None
        };
        if let (true, Some(name)) = (at_word_start, name) {
            let mut j = i + 3;
            while j < chars.len() && chars[j].is_whitespace() {
                j += 1;
            }
            if j < chars.len() && chars[j] == '(' {
                let (args, end) = split_call(&chars, j)?;
                if args.len() != 2 {
                    return Err(format!("{name} takes two arguments, got {}", args.len()));
                }
                let a = rewrite_functions(&args[0])?;
                let b = rewrite_functions(&args[1])?;
                out.push_str(&format!("(({a}) {name} ({b}))"));
                i = end + 1;
                continue;
            }
        }
        out.push(chars[i]);
        i += 1;
    }
    Ok(out)
}

/// Splits the argument list that opens at `chars[open] == '('` on its top-level commas;
/// returns the arguments and the index of the closing parenthesis.
fn split_call(chars: &[char], open: usize) -> Result<(Vec<String>, usize), String> {
    let mut depth = 0usize;
    let mut args = vec![String::new()];
    for (k, &c) in chars.iter().enumerate().skip(open) {
        match c {
            '(' => {
                depth += 1;
                if depth > 1 {
                    args.last_mut().unwrap().push(c);
                }
            }
            ')' => {
                depth -= 1;
                if depth == 0 {
                    return Ok((args, k));
                }
                args.last_mut().unwrap().push(c);
            }
            ',' if depth == 1 => args.push(String::new()),
            _ => args.last_mut().unwrap().push(c),
        }
    }
    Err("unbalanced parentheses".into())
}

#[cfg(test)]
mod tests;
