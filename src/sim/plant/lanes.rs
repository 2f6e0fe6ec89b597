//! The built-in plants of eqs. (82) and (89)/(90) for `L` members side by side (the
//! batches of SPEC 6.1), with the own `sin_cos` of `sim::math` across the lanes: the same
//! operations as their [`Dynamics`] in every lane, so a member's values are the same bits
//! in every lane of every width.

use super::{Arm, Dynamics, Example1};
use crate::sim::math::{sin_cos_lanes, F};

/// A plant of order 2 whose drift, diffusion and control gain do not depend on t, in lanes.
pub trait LanePlant: Dynamics {
    /// f(x, u) of every lane.
    fn drift_lanes<const L: usize>(&self, x: [F<L>; 2], u: F<L>) -> [F<L>; 2];

    /// f(x, u), psi(x) and the control gain d f_2 / d u of every lane.
    fn evaluate_lanes<const L: usize>(&self, x: [F<L>; 2], u: F<L>) -> Evaluated<L>;
}

/// What [`LanePlant::evaluate_lanes`] gives.
#[derive(Debug, Clone, Copy)]
pub struct Evaluated<const L: usize> {
    pub drift: [F<L>; 2],
    pub diffusion: [F<L>; 2],
    pub gain: F<L>,
}

impl LanePlant for Example1 {
    #[inline(always)]
    fn drift_lanes<const L: usize>(&self, x: [F<L>; 2], u: F<L>) -> [F<L>; 2] {
        let [x1, x2] = x;
        let (x1s, x2s) = (x1 * x1, x2 * x2);
        let s = F::<L>::splat;
        let (sin_x1s, _) = sin_cos_lanes(x1s);
        let (sin_x2s, _) = sin_cos_lanes(x2s);
        let (sin_us, _) = sin_cos_lanes(u * u);
        [
            x1s + s(5.0) * x2 + s(0.5) * sin_x1s,
            x2s * sin_x2s + s(3.0) * u + sin_us,
        ]
    }

    #[inline(always)]
    fn evaluate_lanes<const L: usize>(&self, x: [F<L>; 2], u: F<L>) -> Evaluated<L> {
        let [x1, x2] = x;
        let (x1s, x2s) = (x1 * x1, x2 * x2);
        let s = F::<L>::splat;
        let (sin_x1s, _) = sin_cos_lanes(x1s);
        let (sin_x2s, _) = sin_cos_lanes(x2s);
        // sin(u^2) for the drift and cos(u^2) for the gain from one reduction.
        let (sin_us, cos_us) = sin_cos_lanes(u * u);
        let (sin_x1, _) = sin_cos_lanes(x1);
        let (_, cos_x1x2) = sin_cos_lanes(x1 * x2);
        Evaluated {
            drift: [
                x1s + s(5.0) * x2 + s(0.5) * sin_x1s,
                x2s * sin_x2s + s(3.0) * u + sin_us,
            ],
            diffusion: [sin_x1, cos_x1x2],
            gain: s(3.0) + s(2.0) * u * cos_us,
        }
    }
}

impl LanePlant for Arm {
    #[inline(always)]
    fn drift_lanes<const L: usize>(&self, x: [F<L>; 2], u: F<L>) -> [F<L>; 2] {
        let [x1, x2] = x;
        let s = F::<L>::splat;
        let (_, cos_x1) = sin_cos_lanes(x1);
        [
            x2,
            (u - s(self.damping) * x2 - s(self.weight_arm) * cos_x1) / s(self.inertia),
        ]
    }

    #[inline(always)]
    fn evaluate_lanes<const L: usize>(&self, x: [F<L>; 2], u: F<L>) -> Evaluated<L> {
        let [x1, x2] = x;
        let s = F::<L>::splat;
        let (_, cos_x1) = sin_cos_lanes(x1);
        let (sin_x1s, _) = sin_cos_lanes(x1 * x1);
        Evaluated {
            drift: [
                x2,
                (u - s(self.damping) * x2 - s(self.weight_arm) * cos_x1) / s(self.inertia),
            ],
            diffusion: [s(0.1) * sin_x1s, s(0.1) * x2 * cos_x1],
            gain: s(1.0 / self.inertia),
        }
    }
}
