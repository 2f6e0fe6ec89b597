//! The metrics of SPEC 2.6 and the diagnostics of SPEC 6.4, accumulated beside the loop
//! from what each step computed.

// The passes index several equally long vectors by channel.
#![allow(clippy::needless_range_loop)]

use super::controller::{BarrierCrossed, ControlOutput};
use super::math::F;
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
        Some(self.violated(t, x, violated?))
    }

    /// Channel `i` of x violates its bound at t: counted, the first violation kept; the
    /// channel and its bound.
    #[inline]
    fn violated(&mut self, t: f64, x: &[f64], i: usize) -> (usize, f64) {
        let bound = self.kc.as_deref().expect("state constraints")[i];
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
        (i, bound)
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

/// `then` in the lanes of `mask`, `otherwise` in the others (a select, which the compiler
/// packs into vector instructions).
#[inline(always)]
fn select<const L: usize>(mask: [bool; L], then: F<L>, otherwise: F<L>) -> F<L> {
    otherwise.or_where(mask, then)
}

/// |x| lane by lane.
#[inline(always)]
fn abs<const L: usize>(x: F<L>) -> F<L> {
    F(x.0.map(f64::abs))
}

/// The running extremes of [`Metrics`] for the `L` members of a batch (`sim::batch`, SPEC
/// 6.1), for a plant of order 2: what [`Metrics::control`], [`Metrics::control_gain`] and
/// [`Metrics::step`] fold step by step, folded in lanes with the same comparisons (a lane
/// the same bits as those calls for its member alone), and handed to the member's
/// [`Metrics`] when its lane ends ([`LaneExtremes::hand_over`]). A lane of a mask that is
/// false is left as it was.
#[derive(Debug, Clone, Copy)]
pub(super) struct LaneExtremes<const L: usize> {
    max_abs_z: [F<L>; 2],
    max_abs_x: [F<L>; 2],
    min_margin: [F<L>; 2],
    max_abs_alpha: F<L>,
    max_blf: F<L>,
    /// The time of the last control instant with |z1| >= band; -inf for none.
    last_outside_band: F<L>,
    /// The smallest control gain and its time; NaN for none (a NaN gain is never kept).
    min_gain: F<L>,
    min_gain_time: F<L>,
}

impl<const L: usize> LaneExtremes<L> {
    pub(super) fn new() -> LaneExtremes<L> {
        let mut lanes = LaneExtremes {
            max_abs_z: [F::splat(0.0); 2],
            max_abs_x: [F::splat(0.0); 2],
            min_margin: [F::splat(0.0); 2],
            max_abs_alpha: F::splat(0.0),
            max_blf: F::splat(0.0),
            last_outside_band: F::splat(0.0),
            min_gain: F::splat(0.0),
            min_gain_time: F::splat(0.0),
        };
        for j in 0..L {
            lanes.start(j);
        }
        lanes
    }

    /// Lane `j` as [`Metrics::new`] starts a member.
    pub(super) fn start(&mut self, j: usize) {
        for i in 0..2 {
            self.max_abs_z[i].0[j] = 0.0;
            self.max_abs_x[i].0[j] = 0.0;
            self.min_margin[i].0[j] = f64::INFINITY;
        }
        self.max_abs_alpha.0[j] = 0.0;
        self.max_blf.0[j] = 0.0;
        self.last_outside_band.0[j] = f64::NEG_INFINITY;
        self.min_gain.0[j] = f64::NAN;
        self.min_gain_time.0[j] = 0.0;
    }

    /// [`Metrics::control`] in the lanes of `mask`, at times `t`, with z1 and the barrier
    /// Lyapunov function of the instant.
    #[inline(always)]
    pub(super) fn control(&mut self, mask: [bool; L], t: F<L>, z1: F<L>, blf: F<L>, band: f64) {
        let abs_z1 = abs(z1);
        let mut outside = mask;
        for j in 0..L {
            outside[j] = mask[j] && abs_z1.0[j] >= band;
        }
        self.last_outside_band = select(outside, t, self.last_outside_band);
        self.max_blf = select(mask, fold_lanes(self.max_blf, blf, larger), self.max_blf);
    }

    /// The control instant's part of [`Metrics::step`] in the lanes of `mask`: the extremes
    /// of z, the barrier margin and alpha.
    #[inline(always)]
    pub(super) fn instant(
        &mut self,
        mask: [bool; L],
        z: [F<L>; 2],
        margin: [F<L>; 2],
        alpha: F<L>,
    ) {
        for i in 0..2 {
            let max = fold_lanes(self.max_abs_z[i], abs(z[i]), larger);
            self.max_abs_z[i] = select(mask, max, self.max_abs_z[i]);
            let min = fold_lanes(self.min_margin[i], margin[i], smaller);
            self.min_margin[i] = select(mask, min, self.min_margin[i]);
        }
        let max = fold_lanes(self.max_abs_alpha, abs(alpha), larger);
        self.max_abs_alpha = select(mask, max, self.max_abs_alpha);
    }

    /// [`Metrics::control_gain`] in the lanes of `mask`.
    #[inline(always)]
    pub(super) fn control_gain(&mut self, mask: [bool; L], t: F<L>, gain: F<L>) {
        let mut smaller = mask;
        for j in 0..L {
            let (gain, least) = (gain.0[j], self.min_gain.0[j]);
            // None (NaN) takes any gain that is not NaN; Some(least) one below it.
            smaller[j] = mask[j] && !gain.is_nan() && (least.is_nan() || gain < least);
        }
        self.min_gain = select(smaller, gain, self.min_gain);
        self.min_gain_time = select(smaller, t, self.min_gain_time);
    }

    /// The extremes of x of [`Metrics::step`] in the lanes of `mask`.
    #[inline(always)]
    pub(super) fn state(&mut self, mask: [bool; L], x: [F<L>; 2]) {
        for i in 0..2 {
            let max = fold_lanes(self.max_abs_x[i], abs(x[i]), larger);
            self.max_abs_x[i] = select(mask, max, self.max_abs_x[i]);
        }
    }

    /// Lane `j`'s extremes into its member's `metrics`, which folded none of them.
    pub(super) fn hand_over(&self, j: usize, metrics: &mut Metrics) {
        for i in 0..2 {
            metrics.max_abs_z[i] = self.max_abs_z[i].0[j];
            metrics.max_abs_x[i] = self.max_abs_x[i].0[j];
            metrics.min_margin[i] = self.min_margin[i].0[j];
        }
        metrics.max_abs_alpha[0] = self.max_abs_alpha.0[j];
        metrics.max_blf = self.max_blf.0[j];
        let last = self.last_outside_band.0[j];
        metrics.last_outside_band = (last != f64::NEG_INFINITY).then_some(last);
        let gain = self.min_gain.0[j];
        metrics.min_gain = (!gain.is_nan()).then_some((gain, self.min_gain_time.0[j]));
    }
}

/// `fold` ([`larger`] or [`smaller`]) of the extremes and the values, lane by lane.
#[inline(always)]
fn fold_lanes<const L: usize>(extreme: F<L>, value: F<L>, fold: impl Fn(f64, f64) -> f64) -> F<L> {
    let mut out = extreme.0;
    for (out, &value) in out.iter_mut().zip(&value.0) {
        *out = fold(*out, value);
    }
    F(out)
}

impl Metrics {
    /// The state constraints of [`Metrics::step`] at (t, x), without its extremes (which
    /// [`LaneExtremes::state`] folds): the first violated channel and its bound, if any.
    #[inline]
    pub(super) fn constraints(&mut self, t: f64, x: &[f64]) -> Option<(usize, f64)> {
        let kc = self.kc.as_deref()?;
        let i = (0..x.len()).find(|&i| x[i].abs() >= kc[i])?;
        Some(self.violated(t, x, i))
    }
}
