//! The one shape of expression the stepper tabulates by recurrence (SPEC 6.1):
//! `offset + scale * exp(rate * s)` in one variable s, found by following the compiled
//! program's steps.

use super::{Src, Step};

/// An expression of one variable s of the form `offset + scale * exp(rate * s)` (up to the
/// rounding of its constants): what [`Expression::exp_affine`] finds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpAffine {
    pub offset: f64,
    pub scale: f64,
    pub rate: f64,
}

/// The shape of a subexpression in one variable s, as far as [`Expression::exp_affine`]
/// follows it.
#[derive(Debug, Clone, Copy)]
pub(super) enum Shape {
    Const(f64),
    /// p + q s.
    Linear(f64, f64),
    /// a + b exp(c s).
    Exp(f64, f64, f64),
}

impl Shape {
    fn shift(self, k: f64) -> Shape {
        match self {
            Shape::Const(c) => Shape::Const(c + k),
            Shape::Linear(p, q) => Shape::Linear(p + k, q),
            Shape::Exp(a, b, c) => Shape::Exp(a + k, b, c),
        }
    }

    fn scale(self, k: f64) -> Shape {
        match self {
            Shape::Const(c) => Shape::Const(c * k),
            Shape::Linear(p, q) => Shape::Linear(p * k, q * k),
            Shape::Exp(a, b, c) => Shape::Exp(a * k, b * k, c),
        }
    }

    fn add(self, other: Shape) -> Option<Shape> {
        match (self, other) {
            (Shape::Const(k), shape) | (shape, Shape::Const(k)) => Some(shape.shift(k)),
            (Shape::Linear(p, q), Shape::Linear(r, s)) => Some(Shape::Linear(p + r, q + s)),
            _ => None,
        }
    }

    fn mul(self, other: Shape) -> Option<Shape> {
        match (self, other) {
            (Shape::Const(k), shape) | (shape, Shape::Const(k)) => Some(shape.scale(k)),
            _ => None,
        }
    }
}

/// The shape of `src` in the variable of environment slot `slot`, or None when it is
/// none of [`Shape`]'s.
pub(super) fn shape_of(steps: &[Step], src: Src, slot: usize) -> Option<Shape> {
    match src {
        Src::Const(c) => Some(Shape::Const(c)),
        Src::Env(s) if s == slot => Some(Shape::Linear(0.0, 1.0)),
        Src::Env(_) => None,
        Src::Step(i) => {
            let of = |src: Src| shape_of(steps, src, slot);
            match *steps.get(i)? {
                Step::Neg(a) => Some(of(a)?.scale(-1.0)),
                Step::Copy(a) => of(a),
                Step::Exp(a) => match of(a)? {
                    Shape::Const(c) => Some(Shape::Const(c.exp())),
                    Shape::Linear(p, q) => Some(Shape::Exp(0.0, p.exp(), q)),
                    Shape::Exp(..) => None,
                },
                Step::Add(a, b) => of(a)?.add(of(b)?),
                Step::Sub(a, b) => of(a)?.add(of(b)?.scale(-1.0)),
                Step::Mul(a, b) => of(a)?.mul(of(b)?),
                Step::Div(a, b) => match of(b)? {
                    Shape::Const(k) => Some(of(a)?.scale(1.0 / k)),
                    _ => None,
                },
                _ => None,
            }
        }
    }
}
