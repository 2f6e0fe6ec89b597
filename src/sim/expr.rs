//! User expressions (custom plants, fault effectiveness and bias), parsed once by exmex
//! and evaluated many times against a fixed slot layout.
//!
//! Variables are bound to slots of an environment slice `[t, x1, .., xn, u]` when the
//! expression is compiled, so an evaluation copies a handful of numbers and never looks a
//! name up.

use exmex::prelude::*;
use exmex::{BinOp, FloatOpsFactory, MakeOperators, Operator};

/// The operators of SPEC 5.1: exmex's float operators plus `sign`, with `min(a, b)` and
/// `max(a, b)` written as functions.
#[derive(Clone, Debug)]
pub struct BackstepOps;

impl MakeOperators<f64> for BackstepOps {
    fn make<'a>() -> Vec<Operator<'a, f64>> {
        let mut ops = FloatOpsFactory::<f64>::make();
        // Small whole exponents by repeated multiplication: x^2 is x*x, not powf.
        ops.retain(|op| op.repr() != "^");
        ops.push(Operator::make_bin(
            "^",
            BinOp {
                apply: |a: f64, b: f64| {
                    if b == 2.0 {
                        a * a
                    } else if b.fract() == 0.0 && b.abs() <= 16.0 {
                        a.powi(b as i32)
                    } else {
                        a.powf(b)
                    }
                },
                prio: 4,
                is_commutative: false,
            },
        ));
        ops.push(Operator::make_unary("sign", |a: f64| {
            if a > 0.0 {
                1.0
            } else if a < 0.0 {
                -1.0
            } else {
                0.0
            }
        }));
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

type Flat = FlatEx<f64, BackstepOps>;

/// A compiled expression bound to environment slots.
#[derive(Clone, Debug)]
pub struct Expression {
    text: String,
    flat: Flat,
    /// For each exmex variable (in exmex's alphabetical order), its slot in the environment.
    slots: Vec<usize>,
    /// Some(first slot) when the slots are consecutive, first, first + 1, ...
    contiguous: Option<usize>,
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
        let contiguous = contiguous_start(&slots);
        Ok(Expression {
            text: text.to_string(),
            flat,
            slots,
            contiguous,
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
        let derivative = self
            .flat
            .clone()
            .partial(index)
            .map_err(|e| format!("has no symbolic derivative in {name}: {e}"))?;
        // The derivative takes the same parameters as the expression, by name.
        let mut slots = Vec::new();
        for var in derivative.var_names() {
            let at = self.flat.var_names().iter().position(|v| v == var);
            match at {
                Some(at) => slots.push(self.slots[at]),
                None => return Err(format!("derivative uses unknown variable `{var}`")),
            }
        }
        let contiguous = contiguous_start(&slots);
        Ok(Expression {
            text: format!("d({})/d{name}", self.text),
            flat: derivative,
            slots,
            contiguous,
        })
    }

    /// The text as the user wrote it.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Evaluates against `env`; a failed evaluation gives NaN, which the stepper reports as
    /// divergence with the time and channel.
    #[inline]
    pub fn eval(&self, env: &[f64]) -> f64 {
        if let Some(start) = self.contiguous {
            // The variables are env[start..start + n] in order: no copy needed.
            if let Some(values) = env.get(start..start + self.slots.len()) {
                return self.flat.eval(values).unwrap_or(f64::NAN);
            }
        }
        let mut values = [0.0f64; 12];
        let n = self.slots.len();
        for (value, slot) in values.iter_mut().zip(&self.slots) {
            *value = env[*slot];
        }
        self.flat.eval(&values[..n]).unwrap_or(f64::NAN)
    }
}

/// Some(first slot) when the slots are consecutive (first, first + 1, ...): the values
/// can then be read from the environment in place.
fn contiguous_start(slots: &[usize]) -> Option<usize> {
    slots
        .iter()
        .enumerate()
        .all(|(k, &slot)| slot == slots[0] + k)
        .then(|| slots.first().copied().unwrap_or(0))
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
mod tests {
    use super::*;

    fn env_names() -> Vec<(&'static str, usize)> {
        vec![("t", 0), ("x1", 1), ("x2", 2), ("u", 3)]
    }

    #[test]
    fn evaluates_with_slots_in_any_order() {
        let e = Expression::compile("x2 - 2*x1 + u^2 + t", &env_names()).unwrap();
        assert_eq!(e.eval(&[0.5, 1.0, 3.0, 2.0]), 3.0 - 2.0 + 4.0 + 0.5);
    }

    #[test]
    fn functions_of_the_spec() {
        let names = env_names();
        let e = Expression::compile("min(x1, max(x2, 4)) + sign(-x1) + abs(-2)", &names).unwrap();
        assert_eq!(e.eval(&[0.0, 5.0, 1.0, 0.0]), 4.0 - 1.0 + 2.0);
        let e = Expression::compile("tanh(0) + sqrt(4) + ln(exp(1))", &names).unwrap();
        assert!((e.eval(&[0.0; 4]) - 3.0).abs() < 1e-15);
    }

    /// Symbolic derivatives against closed forms, on the custom `^` and the slot layout.
    #[test]
    fn partial_derivatives_match_closed_forms() {
        let names = env_names();
        let e = Expression::compile("x2^2*sin(x1) + 3*u + sin(u^2)", &names).unwrap();
        let env = [0.3, 0.7, -1.2, 0.9];
        let d_u = e.partial("u").unwrap();
        assert!((d_u.eval(&env) - (3.0 + 2.0 * 0.9 * (0.81f64).cos())).abs() < 1e-12);
        let d_x1 = e.partial("x1").unwrap();
        assert!((d_x1.eval(&env) - 1.44 * 0.7f64.cos()).abs() < 1e-12);
        let d_x2 = e.partial("x2").unwrap();
        assert!((d_x2.eval(&env) - 2.0 * -1.2 * 0.7f64.sin()).abs() < 1e-12);
        assert_eq!(e.partial("t").unwrap().eval(&env), 0.0);
        let cubic = Expression::compile("x1^3", &names).unwrap();
        assert!((cubic.partial("x1").unwrap().eval(&env) - 3.0 * 0.49).abs() < 1e-12);
        assert!(Expression::compile("abs(x1)", &names)
            .unwrap()
            .partial("x1")
            .is_err());
    }

    #[test]
    fn rejects_unknown_variables_and_bad_syntax() {
        let names = env_names();
        assert_eq!(
            Expression::compile("x3 + 1", &names).unwrap_err(),
            ExprError::UnknownVariable("x3".into())
        );
        assert!(matches!(
            Expression::compile("x1 + ", &names),
            Err(ExprError::Syntax(_))
        ));
        assert!(matches!(
            Expression::compile("min(x1)", &names),
            Err(ExprError::Syntax(_))
        ));
    }
}
