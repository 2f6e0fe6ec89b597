//! The events of `dopri5` inside a step (SPEC 6.2): v's slope at a point, the turns of v
//! and the zero crossings of z_i, located on the step's dense output ([`super::turns`]
//! holds the locating itself).

use super::{
    Stepping, CROSSING_PROBES, CROSSING_TOLERANCE, SLOPE_STEP, TURN_PROBES, TURN_TOLERANCE,
};
use crate::sim::plant::Dynamics;
use crate::sim::turns::{self, Knot};

impl<P: Dynamics> Stepping<'_, '_, P> {
    /// v of the law at `t` for the state in `stage` (`from_stage`) or `interpolated`; None
    /// where the law meets its barrier.
    pub(super) fn law_v(&mut self, t: f64, from_stage: bool) -> Option<f64> {
        let spec = self.spec;
        let y = if from_stage {
            &self.stage
        } else {
            &self.interpolated
        };
        let (x, theta) = y.split_at(spec.n);
        spec.controller
            .evaluate(x, theta, &spec.reference.at(t), &mut self.scratch)
            .ok()
            .map(|_| self.scratch.v)
    }

    /// dv/dt at the trial point t_new of a step of length h: the difference quotient of v
    /// back along f there (NaN where the law meets its barrier).
    pub(super) fn end_slope(&mut self, t_new: f64, h: f64) -> f64 {
        let eps = SLOPE_STEP * h;
        for i in 0..self.y.len() {
            self.stage[i] = self.y_new[i] - eps * self.k[6][i];
        }
        self.law_v(t_new - eps, true)
            .map_or(f64::NAN, |v| (self.trial.v - v) / eps)
    }

    /// A turn of v within the step from t of length h whose dense output is prepared: its
    /// time, when v's slope at the trial point has the sign opposite to the direction v
    /// left the current point in, and moving rho through v's extremum changes rho at the
    /// trial point by more than a tenth of its weight atol + rtol |rho| (SPEC 6.2).
    pub(super) fn turn_within(&mut self, t: f64, h: f64) -> Option<f64> {
        let slope = self.slope_trial;
        if !slope.is_finite() || slope == 0.0 || self.direction == 0.0 {
            return None;
        }
        if slope.signum() == self.direction {
            return None;
        }
        let start = Knot {
            at: 0.0,
            value: self.point.v,
            slope: if self.slope.is_finite() {
                self.slope * h
            } else {
                0.0
            },
        };
        let end = Knot {
            at: 1.0,
            value: self.trial.v,
            slope: slope * h,
        };
        let (at, extremum) = turns::locate(
            start,
            end,
            |fraction| self.probe(t, h, fraction),
            TURN_TOLERANCE,
            TURN_PROBES,
        );
        if !(at.is_finite() && extremum.is_finite())
            || at <= TURN_TOLERANCE
            || at >= 1.0 - TURN_TOLERANCE
        {
            return None;
        }
        let actuator = &self.spec.actuator;
        let mut through = self.rhs.state;
        actuator.advance(&mut through, extremum);
        let through = actuator.rho_towards(&through, self.trial.v);
        let direct = actuator.rho_towards(&self.rhs.state, self.trial.v);
        let numerics = &self.spec.numerics;
        let weight = numerics.atol + numerics.rtol * direct.abs();
        ((through - direct).abs() > 0.1 * weight).then_some(t + at * h)
    }

    /// The first zero crossing of some z_i within the step from t of length h whose dense
    /// output is prepared: z_i at the current and the trial point of opposite signs, the
    /// crossing located by [`turns::crossing`] on z_i of the law on the dense output.
    pub(super) fn crossing_within(&mut self, t: f64, h: f64) -> Option<f64> {
        let mut first: Option<f64> = None;
        for i in 0..self.spec.n {
            let (za, zb) = (self.point.z[i], self.trial.z[i]);
            let product = za * zb;
            if product.is_nan() || product >= 0.0 {
                continue;
            }
            let spec = self.spec;
            let at = turns::crossing(
                za,
                zb,
                |fraction| {
                    self.dense.at(fraction, &mut self.interpolated);
                    let at = t + fraction * h;
                    if i == 0 {
                        // z_1 = x_1 - y_d needs no law.
                        return Some(self.interpolated[0] - spec.reference.at(at).yd);
                    }
                    let (x, theta) = self.interpolated.split_at(spec.n);
                    spec.controller
                        .evaluate(x, theta, &spec.reference.at(at), &mut self.scratch)
                        .ok()
                        .map(|_| self.scratch.z[i])
                },
                CROSSING_TOLERANCE,
                CROSSING_PROBES,
            );
            if at > CROSSING_TOLERANCE && at < 1.0 - CROSSING_TOLERANCE {
                first = Some(first.map_or(at, |first: f64| first.min(at)));
            }
        }
        first.map(|at| t + at * h)
    }

    /// v and its slope (per unit of the fraction) at a fraction of the step from t of
    /// length h, from the dense output.
    pub(super) fn probe(&mut self, t: f64, h: f64, fraction: f64) -> Option<Knot> {
        let delta = SLOPE_STEP;
        self.dense.at(fraction, &mut self.interpolated);
        let value = self.law_v(t + fraction * h, false)?;
        self.dense.at(fraction - delta, &mut self.interpolated);
        let before = self.law_v(t + (fraction - delta) * h, false)?;
        Some(Knot {
            at: fraction,
            value,
            slope: (value - before) / delta,
        })
    }
}
