//! The backstepping law of [`Controller::evaluate`] for `L` members side by side (the
//! batches of SPEC 6.1): eqs. (20), (30)/(45), (65) and (70) lane by lane, with the own
//! `ln` and `exp` of `sim::math` across the lanes. Every lane goes through the same
//! operations in the same order, so a member's law is the same bits in every lane of every
//! width; the scalar [`Controller::evaluate`] (the platform's functions) agrees to the
//! last bits.

use std::cmp::Ordering;

use super::{BarrierCrossed, Controller, Signal};
use crate::sim::math::{self, F};

/// The law of `L` members at one instant each: what [`super::ControlOutput`] holds, by lanes,
/// and the axis sums of the last evaluation (kept while an axis's inputs repeat).
#[derive(Debug, Clone)]
pub struct LawLanes<const L: usize> {
    pub z: Vec<F<L>>,
    pub alpha: Vec<F<L>>,
    pub v: F<L>,
    pub theta_dot: Vec<F<L>>,
    pub margin: Vec<F<L>>,
    pub blf: F<L>,
    /// The first channel whose |z| reached its barrier (or is NaN), by lane.
    pub crossed: [Option<BarrierCrossed>; L],
    sums: Vec<F<L>>,
    inputs: Vec<Option<[u64; L]>>,
}

impl<const L: usize> LawLanes<L> {
    pub fn new(controller: &Controller, n: usize) -> LawLanes<L> {
        let zero = F::splat(0.0);
        LawLanes {
            z: vec![zero; n],
            alpha: vec![zero; n.saturating_sub(1)],
            v: zero,
            theta_dot: vec![zero; n],
            margin: vec![zero; n],
            blf: zero,
            crossed: [None; L],
            sums: vec![zero; controller.axes.len()],
            inputs: vec![None; controller.axes.len()],
        }
    }
}

/// -x lane by lane (0 - x would turn -0 into +0).
#[inline(always)]
fn neg<const L: usize>(x: F<L>) -> F<L> {
    F(x.0.map(|v| -v))
}

impl Controller {
    /// Whether [`Controller::evaluate_lanes`] computes this law: the backstepping law on
    /// grid networks (not the PID baseline, not list networks).
    pub fn has_lanes(&self) -> bool {
        self.pid.is_none() && self.networks.iter().all(|network| network.is_grid())
    }

    /// [`Controller::evaluate`] of `L` members: x and theta by channel, `reference` the
    /// lanes of y_d, its first and its second derivative. A lane whose error reaches its
    /// barrier is marked in `out.crossed` (its other values are then meaningless); the
    /// others are computed as if it were not there.
    #[inline(always)]
    pub fn evaluate_lanes<const L: usize>(
        &self,
        x: &[F<L>],
        theta: &[F<L>],
        reference: [F<L>; 3],
        out: &mut LawLanes<L>,
    ) {
        debug_assert!(self.has_lanes());
        let s = F::<L>::splat;
        let n = x.len();
        let finite_power = 4.0 * self.beta - 3.0;
        let barrier_power = 1.0 - self.beta;
        out.z[0] = x[0] - reference[0];
        out.blf = s(0.0);
        out.crossed = [None; L];
        for (i, (channel, network)) in self.channels.iter().zip(&self.networks).enumerate() {
            if i >= n {
                break;
            }
            let z = out.z[i];
            let kb = channel.kb;
            let abs_z = F(z.0.map(f64::abs));
            out.margin[i] = s(kb) - abs_z;
            // Lane by lane only where some lane reached its barrier (or is NaN).
            if self.barrier
                && abs_z
                    .mask(s(kb), |a, b| a.partial_cmp(&b) != Some(Ordering::Less))
                    .any()
            {
                for (lane, crossed) in out.crossed.iter_mut().enumerate() {
                    let (z, abs_z) = (z.0[lane], abs_z.0[lane]);
                    if crossed.is_none() && abs_z.partial_cmp(&kb) != Some(Ordering::Less) {
                        *crossed = Some(BarrierCrossed { channel: i, z, kb });
                    }
                }
            }
            let z2 = z * z;
            let z3 = z2 * z;
            let d = if self.barrier {
                s(channel.kb4) - z2 * z2
            } else {
                s(1.0)
            };
            let grid = network
                .grid_axis()
                .expect("a law in lanes has grid networks");
            let mut p = s(1.0);
            for k in 0..channel.count {
                let at = channel.first + k;
                let axis = self.axes[at];
                let sum = match axis.reuse {
                    Some(earlier) => out.sums[earlier],
                    None => {
                        let value = match axis.signal {
                            Signal::X(k) => x[k],
                            Signal::Yd => reference[0],
                            Signal::YdDot => reference[1],
                            Signal::YdDdot => reference[2],
                            Signal::Theta(k) => theta[k],
                            Signal::Z(k) => out.z[k],
                        };
                        // The sum is a function of the input alone: the same bits in
                        // every lane give the same sums.
                        let bits = value.0.map(f64::to_bits);
                        let same = out.inputs[at].is_some_and(|last| {
                            last.iter().zip(bits).fold(0, |acc, (a, b)| acc | (a ^ b)) == 0
                        });
                        if !same {
                            out.inputs[at] = Some(bits);
                            out.sums[at] = grid.sum_lanes(value);
                        }
                        out.sums[at]
                    }
                };
                out.sums[at] = sum;
                p = p * sum;
            }
            let two_gamma2 = s(channel.two_gamma2);
            let ln_d = if barrier_power == 0.0 {
                s(0.0)
            } else {
                math::ln_lanes(d)
            };
            out.blf = out.blf
                + if self.barrier {
                    let ln_d = if barrier_power == 0.0 {
                        math::ln_lanes(d)
                    } else {
                        ln_d
                    };
                    s(channel.quarter_ln_kb4) - s(0.25) * ln_d
                } else {
                    s(0.25) * z2 * z2
                };
            let finite_time = if barrier_power == 0.0 {
                s(channel.lambda) * z
            } else {
                let magnitude = math::exp_lanes(
                    s(finite_power) * math::ln_lanes(abs_z) + s(barrier_power) * ln_d,
                );
                let signed = magnitude.select(z.mask(s(0.0), |a, b| a < b), neg(magnitude));
                s(channel.lambda) * signed
            };
            let theta_i = theta[i];
            let mut law =
                neg(finite_time) - z3 / (s(2.0) * d) - z3 * theta_i * p / (two_gamma2 * d);
            if i + 1 < n {
                let cube_root = if barrier_power == 0.0 {
                    F(d.0.map(f64::cbrt))
                } else {
                    math::exp_lanes(ln_d * s(1.0 / 3.0))
                };
                law = law - s(3.0) * z / (s(4.0) * cube_root);
                out.alpha[i] = law;
                out.z[i + 1] = x[i + 1] - law;
            } else {
                out.v = law;
            }
            let z6 = z3 * z3;
            out.theta_dot[i] = if self.adapt {
                s(-channel.sigma) * theta_i + z6 * p / (two_gamma2 * d * d)
            } else {
                s(0.0)
            };
        }
    }
}
