//! The metrics of SPEC 2.6 and the diagnostics of SPEC 6.4, accumulated beside the loop
//! from what each step computed.

// The passes index several equally long vectors by channel.
#![allow(clippy::needless_range_loop)]

use super::controller::{BarrierCrossed, ControlOutput};
use super::numerics::Control;
use super::result::{EndedAt, StateViolation, Status, Summary, Warning};
use super::validate::Spec;

/// max(extreme, value) for an extreme that is not NaN: a NaN value or a tie keeps it.
#[inline(always)]
fn larger(extreme: f64, value: f64) -> f64 {
    if value > extreme {
        value
    } else {
        extreme
    }
}

/// min(extreme, value) for an extreme that is not NaN: a NaN value or a tie keeps it.
#[inline(always)]
fn smaller(extreme: f64, value: f64) -> f64 {
    if value < extreme {
        value
    } else {
        extreme
    }
}

/// Accumulates the metrics of SPEC 2.6 as the run goes.
pub(super) struct Metrics {
    sum_sq_error: f64,
    sum_abs_error: f64,
    sum_sq_u: f64,
    samples: u64,
    max_abs_z: Vec<f64>,
    max_abs_x: Vec<f64>,
    min_margin: Vec<f64>,
    max_abs_alpha: Vec<f64>,
    kc: Option<Vec<f64>>,
    band: f64,
    /// Time of the last control instant with |z1| >= band, if any.
    last_outside_band: Option<f64>,
    violation: Option<StateViolation>,
    violation_steps: u64,
    /// Under step-size control (`dopri5`): the next point after the last one with
    /// |z1| >= band, and the time spent outside the state constraints, step by step.
    outside_until: Option<f64>,
    violation_time: Option<f64>,
    max_blf: f64,
    /// The smallest control gain d f_n / d u seen, and its time.
    min_gain: Option<(f64, f64)>,
}

impl Metrics {
    pub(super) fn new(spec: &Spec) -> Metrics {
        let n = spec.n;
        Metrics {
            sum_sq_error: 0.0,
            sum_abs_error: 0.0,
            sum_sq_u: 0.0,
            samples: 0,
            max_abs_z: vec![0.0; n],
            max_abs_x: vec![0.0; n],
            min_margin: vec![f64::INFINITY; n],
            max_abs_alpha: vec![0.0; n - 1],
            kc: spec.kc.clone(),
            band: spec.settling_band,
            last_outside_band: None,
            violation: None,
            violation_steps: 0,
            outside_until: None,
            violation_time: None,
            max_blf: 0.0,
            min_gain: None,
        }
    }

    /// Bookkeeping of a control instant: the settling band on z1 and the barrier
    /// Lyapunov function (SPEC 6.4).
    #[inline]
    pub(super) fn control(&mut self, t: f64, out: &ControlOutput) {
        if out.z[0].abs() >= self.band {
            self.last_outside_band = Some(t);
        }
        self.max_blf = larger(self.max_blf, out.blf);
    }

    /// [`Metrics::control`] at a point t of a run under step-size control whose next point
    /// is `until`: |z1| outside the band holds until then.
    #[inline]
    pub(super) fn control_until(&mut self, t: f64, until: f64, out: &ControlOutput) {
        self.control(t, out);
        if self.last_outside_band == Some(t) {
            self.outside_until = Some(until);
        }
    }

    /// Under step-size control: the state constraints were violated over a step of `h`.
    #[inline]
    pub(super) fn violated_for(&mut self, h: f64) {
        *self.violation_time.get_or_insert(0.0) += h;
    }

    /// The smallest control gain seen so far, if any: a gain that cannot be below it need
    /// not be computed.
    #[inline(always)]
    pub(super) fn least_gain(&self) -> Option<f64> {
        self.min_gain.map(|(least, _)| least)
    }

    /// The law met its barrier on channel `crossed.channel`: its margin at the crossing.
    pub(super) fn crossed(&mut self, crossed: &BarrierCrossed) {
        let margin = &mut self.min_margin[crossed.channel];
        *margin = margin.min(crossed.kb - crossed.z.abs());
    }

    /// The control gain d f_n / d u at one step (SPEC 6.4).
    #[inline]
    pub(super) fn control_gain(&mut self, t: f64, gain: f64) {
        match self.min_gain {
            _ if gain.is_nan() => {}
            Some((least, _)) if gain >= least => {}
            _ => self.min_gain = Some((gain, t)),
        }
    }

    /// Per-step bookkeeping; returns the first violated channel and its bound, if any.
    /// The extremes of z, the barrier margin and alpha move only at a control instant:
    /// between instants `out` is held, and folding the same values again changes nothing.
    /// Inlined into the loop, where a held step runs only its pass over x.
    #[inline(always)]
    pub(super) fn step(
        &mut self,
        t: f64,
        x: &[f64],
        out: &ControlOutput,
        control_instant: bool,
    ) -> Option<(usize, f64)> {
        let n = x.len();
        // The running extremes are never NaN (they start at 0 and infinity and only take
        // values that compare), so these comparisons are f64::max and f64::min exactly:
        // a NaN value leaves the extreme as it was, and a tie keeps it.
        if control_instant {
            // Equal lengths up front, so that the loop below needs no bounds checks.
            let (max_z, min_margin) = (&mut self.max_abs_z[..n], &mut self.min_margin[..n]);
            let (z, margin) = (&out.z[..n], &out.margin[..n]);
            for i in 0..n {
                max_z[i] = larger(max_z[i], z[i].abs());
                min_margin[i] = smaller(min_margin[i], margin[i]);
            }
            for (max, alpha) in self.max_abs_alpha.iter_mut().zip(&out.alpha) {
                *max = larger(*max, alpha.abs());
            }
        }
        // One pass over x for its extremes and the state constraints.
        let max_x = &mut self.max_abs_x[..n];
        let Some(kc) = self.kc.as_deref() else {
            for i in 0..n {
                max_x[i] = larger(max_x[i], x[i].abs());
            }
            return None;
        };
        let kc = &kc[..n];
        let mut violated = None;
        for i in 0..n {
            let magnitude = x[i].abs();
            max_x[i] = larger(max_x[i], magnitude);
            if magnitude >= kc[i] && violated.is_none() {
                violated = Some(i);
            }
        }
        let i = violated?;
        let bound = kc[i];
        self.violation_steps += 1;
        if self.violation.is_none() {
            self.violation = Some(StateViolation {
                time: t,
                channel: i + 1,
                value: x[i],
                bound,
                duration: 0.0,
            });
        }
        Some((i, bound))
    }

    #[inline]
    pub(super) fn sample(&mut self, error: f64, u: f64) {
        self.sum_sq_error += error * error;
        self.sum_abs_error += error.abs();
        self.sum_sq_u += u * u;
        self.samples += 1;
    }

    pub(super) fn finish(
        self,
        spec: &Spec,
        status: Status,
        ended_at: Option<EndedAt>,
        steps: u64,
        wall_ms: f64,
    ) -> Summary {
        // The first time after which |z1| stays in the band: one control period (or step)
        // after the last control instant outside it. It counts only when the band held for
        // the dwell at the end (SPEC 6.4).
        let period = match spec.numerics.control {
            Control::Sampled { every } => every as f64 * spec.dt,
            Control::Continuous => spec.dt,
        };
        let entered = match (status, self.last_outside_band) {
            (Status::Completed, None) => Some(0.0),
            (Status::Completed, Some(t)) if self.outside_until.is_some() && t < spec.t_end => {
                self.outside_until
            }
            (Status::Completed, Some(t)) if t < spec.t_end - 0.5 * spec.dt => Some(t + period),
            _ => None,
        };
        let dwell = spec.numerics.settling_dwell;
        let settling_time = entered.filter(|&time| spec.t_end - time >= dwell - 0.5 * spec.dt);
        let mut warnings = spec.warnings.clone();
        if let Some((gain, time)) = self.min_gain {
            if gain <= 0.0 {
                warnings.push(Warning {
                    path: "plant".into(),
                    message: format!(
                        "the control gain d f{n}/d u reached {} at t = {}: Assumption 1 needs it > 0 (the sign of the control's effect changed)",
                        super::validate::short(gain),
                        super::validate::short(time),
                        n = spec.n
                    ),
                });
            }
        }
        if let Some(kc) = &spec.kc {
            for i in 1..spec.n {
                let bound = kc[i] - spec.controller.kb[i];
                let seen = self.max_abs_alpha[i - 1];
                if seen >= bound {
                    warnings.push(Warning {
                        path: format!("controller.kb[{i}]"),
                        message: format!(
                            "max |alpha{i}| = {} >= A{j} = kc{j} - kb{j} = {}: the guarantee |x{j}| < kc{j} does not follow from |z{j}| < kb{j}",
                            super::validate::short(seen),
                            super::validate::short(bound),
                            j = i + 1
                        ),
                    });
                }
            }
        }
        let violation = self.violation.map(|mut v| {
            v.duration = self
                .violation_time
                .unwrap_or(self.violation_steps as f64 * spec.dt);
            v
        });
        let alpha_bound = (1..spec.n)
            .map(|i| spec.kc.as_ref().map(|kc| kc[i] - spec.controller.kb[i]))
            .collect();
        Summary {
            output_index: self.sum_sq_error,
            control_effort_index: self.sum_sq_u,
            ise: self.sum_sq_error * spec.sample_dt,
            iae: self.sum_abs_error * spec.sample_dt,
            max_abs_z: self.max_abs_z,
            max_abs_x: self.max_abs_x,
            min_barrier_margin: self
                .min_margin
                .into_iter()
                .map(|m| if m.is_finite() { m } else { 0.0 })
                .collect(),
            max_abs_alpha: self.max_abs_alpha,
            alpha_bound,
            settling_time,
            settled: settling_time.is_some(),
            max_blf: self.max_blf,
            min_control_gain: self.min_gain.map(|g| g.0),
            min_control_gain_time: self.min_gain.map(|g| g.1),
            state_violation: violation,
            steps,
            samples: self.samples,
            wall_ms,
            warnings,
            ended_at,
        }
    }
}
