//! The expression compiler against exmex, bit for bit, and the shapes it recognises.
use super::*;

pub(super) fn env_names() -> Vec<(&'static str, usize)> {
    vec![("t", 0), ("x1", 1), ("x2", 2), ("u", 3)]
}

/// The shape a + b exp(c t) is found in the forms it is written in, with its
/// constants, and nothing else passes for it.
#[test]
fn exp_affine_shapes_are_found() {
    let names = env_names();
    let found = |text: &str| Expression::compile(text, &names).unwrap().exp_affine(0);
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-15 * y.abs().max(1.0);
    for (text, (a, b, c)) in [
        ("0.2 + 0.8*exp(-0.2*t)", (0.2, 0.8, -0.2)),
        ("exp(-t/5)*0.8 + 0.2", (0.2, 0.8, -0.2)),
        ("1 - 0.5*exp(0.1*t - 1)", (1.0, -0.5 * (-1.0f64).exp(), 0.1)),
        ("(3 - exp(2*t))/4", (0.75, -0.25, 2.0)),
        ("-exp(-t)", (0.0, -1.0, -1.0)),
    ] {
        let shape = found(text).unwrap_or_else(|| panic!("{text}: not found"));
        assert!(
            close(shape.offset, a) && close(shape.scale, b) && close(shape.rate, c),
            "{text}: {shape:?}"
        );
    }
    for text in [
        "0.5",
        "t",
        "exp(-0.2*t^2)",
        "t*exp(-t)",
        "exp(-t) + exp(-2*t)",
        "exp(exp(t))",
        "0.2 + 0.8*exp(-0.2*x1)",
        "exp(-0.2*t) * x1",
        "0*exp(t)",
        "exp(0*t)",
    ] {
        assert_eq!(found(text), None, "{text}");
    }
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

/// Numbers in scientific notation, and the `e` that stays Euler's number.
#[test]
fn scientific_notation() {
    let names = env_names();
    let env = [0.0, 4.0, 0.0, 0.0];
    let value = |text: &str| Expression::compile(text, &names).unwrap().eval(&env);
    assert_eq!(value("1e-3*x1"), 1e-3 * 4.0);
    assert_eq!(value("2.5E+2"), 250.0);
    assert_eq!(value("1.5e3 + .5e1 + 3E2"), 1500.0 + 5.0 + 300.0);
    assert_eq!(value("1e-3"), 0.001);
    assert_eq!(value("x1*2e0"), 8.0);
    // Without digits after it, e is Euler's number: 2*e - 3, not 2e-3.
    assert_eq!(value("2*e-3"), 2.0 * std::f64::consts::E - 3.0);
    assert_eq!(value("e^2"), std::f64::consts::E * std::f64::consts::E);
    for bad in ["2e", "1e+", "1e-3e2", "1.2.3e4"] {
        assert!(
            matches!(Expression::compile(bad, &names), Err(ExprError::Syntax(_))),
            "{bad}"
        );
    }
    // A name that merely contains an exponent is a name.
    assert_eq!(
        Expression::compile("x1e3", &names).unwrap_err(),
        ExprError::UnknownVariable("x1e3".into())
    );
    assert_eq!(Literal::is_literal("1e-3*x1"), Some("1e-3"));
    assert_eq!(Literal::is_literal("2.e5+"), Some("2.e5"));
    assert_eq!(Literal::is_literal("2E+x"), Some("2"));
    assert_eq!(Literal::is_literal("."), None);
    assert_eq!(Literal::is_literal("x"), None);
}

/// Random expressions in the grammar of SPEC 5.1, without and with parentheses,
/// spanning every operator.
pub(super) struct Generator {
    pub(super) rng: rand_pcg::Pcg64,
}

impl Generator {
    fn pick<'a>(&mut self, choices: &[&'a str]) -> &'a str {
        use rand::Rng;
        choices[self.rng.random_range(0..choices.len())]
    }

    fn chance(&mut self, p: f64) -> bool {
        use rand::Rng;
        self.rng.random_bool(p)
    }

    fn leaf(&mut self) -> String {
        if self.chance(0.55) {
            self.pick(&["t", "x1", "x2", "u"]).to_string()
        } else {
            self.pick(&[
                "2", "0.5", "3.25", "1e-3", "2.5E+1", "7", ".5", "1.", "PI", "e", "0", "1", "16",
                "4e0",
            ])
            .to_string()
        }
    }

    fn term(&mut self, depth: u32) -> String {
        if depth == 0 || self.chance(0.35) {
            let leaf = self.leaf();
            return if self.chance(0.1) {
                format!("-{leaf}")
            } else {
                leaf
            };
        }
        let inner = self.expression(depth - 1);
        if self.chance(0.2) {
            let other = self.expression(depth - 1);
            let f = self.pick(&["min", "max"]);
            return format!("{f}({inner}, {other})");
        }
        if self.chance(0.3) {
            return format!("({inner})");
        }
        let f = self.pick(&[
            "sin", "cos", "exp", "ln", "sqrt", "abs", "tanh", "sign", "atan", "cosh", "log10",
            "cbrt", "floor", "-",
        ]);
        format!("{f}({inner})")
    }

    pub(super) fn expression(&mut self, depth: u32) -> String {
        let mut text = self.term(depth);
        let more = if self.chance(0.5) { 1 } else { 3 };
        for _ in 0..more {
            if self.chance(0.25) {
                break;
            }
            let op = self.pick(&["+", "-", "*", "/", "^", "*", "+"]);
            let right = if op == "^" && self.chance(0.7) {
                self.pick(&["2", "3", "-1", "0.5", "4", "17", "2.5", "0"])
                    .to_string()
            } else {
                self.term(depth)
            };
            text = format!("{text} {op} {right}");
        }
        text
    }
}

/// Bits of a value, with every NaN alike.
pub(super) fn bits(value: f64) -> u64 {
    if value.is_nan() {
        f64::NAN.to_bits()
    } else {
        value.to_bits()
    }
}

/// The programs against exmex's own evaluation, bit for bit, on generated expressions
/// and points, and the same for their symbolic derivatives.
#[test]
fn program_equals_exmex_bit_for_bit() {
    use rand::{Rng, SeedableRng};
    let names = env_names();
    let mut generator = Generator {
        rng: rand_pcg::Pcg64::seed_from_u64(20261216),
    };
    let mut points = vec![[0.0; 4], [1.0, -1.0, 2.0, 0.5], [0.3, 1e-3, -7.5, 40.0]];
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    for _ in 0..12 {
        points.push(std::array::from_fn(|_| rng.random_range(-3.0..3.0)));
    }
    let (mut compiled, mut derivatives, mut steps) = (0, 0, 0);
    for _ in 0..1500 {
        let text = generator.expression(3);
        let Ok(e) = Expression::compile(&text, &names) else {
            continue;
        };
        compiled += 1;
        if let Program::Tree { steps: s, .. } = &e.program {
            steps += s.len();
        }
        for point in &points {
            assert_eq!(
                bits(e.eval(point)),
                bits(e.eval_exmex(point)),
                "{text} at {point:?}"
            );
        }
        for name in ["t", "x1", "x2", "u"] {
            let Ok(d) = e.partial(name) else { continue };
            derivatives += 1;
            for point in &points {
                assert_eq!(
                    bits(d.eval(point)),
                    bits(d.eval_exmex(point)),
                    "d({text})/d{name} at {point:?}"
                );
            }
        }
    }
    // The generator reaches the evaluator: most texts parse, many derive.
    assert!(compiled > 1000, "{compiled} of 1500 compiled");
    assert!(derivatives > 500, "{derivatives} derivatives");
    assert!(steps > 10 * compiled, "{steps} steps");
}

/// The fault bias of the presets: three steps, cos, square and product.
#[test]
fn preset_bias_is_three_steps() {
    let e = Expression::compile("cos(x1)^2*x2", &env_names()).unwrap();
    let Program::Tree { steps, .. } = &e.program else {
        panic!("{:?}", e.program)
    };
    assert_eq!(steps.len(), 3);
    let env = [0.0, 0.7, -1.3, 0.0];
    let c = 0.7f64.cos();
    assert_eq!(e.eval(&env), c * c * -1.3);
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
