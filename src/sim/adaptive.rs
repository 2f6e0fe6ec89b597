//! Step-size control by the Dormand–Prince 5(4) pair (SPEC 6.2, `sim.scheme = "dopri5"`):
//! the noise-free closed loop with the continuous-time controller of SPEC 6.1 (the law in
//! the right-hand side of (x, theta), the hysteresis committed at every accepted point),
//! samples on the sample grid from the pair's dense output, and the fault onset as an
//! event on which a step lands.
//!
//! The non-smooth points and how the stepping meets them:
//! - the fault onset t_f, where u jumps: a step that would pass it ends on it exactly, its
//!   stages at t = t_f take u's left limit (the healthy branch), and the first stage of the
//!   next step is evaluated afresh on the right (no first-same-as-last across t_f);
//! - the turns of v, where the hysteresis switches branch (the exact update of SPEC 2.3
//!   assumes v monotone over a step, and across a turn it misses the excursion, an error of
//!   first order in it that no error estimate sees): events too. The slope of v at each
//!   accepted point (a difference quotient along f) and a sign change of it over a step
//!   mark a turn, located by [`super::turns::locate`] on the dense output; the step is cut
//!   to end on it (first same as last holds there: the right-hand side is continuous);
//! - |z_i|^(4 beta - 3) at z_i = 0 (Holder continuous with exponent 4 beta - 3 < 1): the
//!   right-hand side is continuous there but not smooth, so a step across such a point has
//!   a local error of lower order; the embedded error estimate sees it and the controller
//!   shrinks the step until it meets the tolerance. A step floor h_min = [`FLOOR`] t_end
//!   ends the shrinking should it not: a step at the floor is accepted whatever its
//!   estimate, counted, and reported as a warning.

// The stages index several equally long vectors by component.
#![allow(clippy::needless_range_loop)]

use super::actuator::ActuatorState;
use super::controller::{BarrierCrossed, ControlOutput};
use super::metrics::Metrics;
use super::plant::Dynamics;
use super::result::{EndedAt, Status, Warning};
use super::spec::OnStateViolation;
use super::stepper::{barrier_end, Flow, Observer, Outcome, CHECK_EVERY};
use super::validate::Spec;

pub(super) use super::dopri5::{Dense, A, C, E};

#[path = "adaptive_events.rs"]
mod events;

/// The safety factor of the step-size rule.
pub const SAFETY: f64 = 0.9;
/// The least and largest factor by which one step changes the next.
pub const FAC_MIN: f64 = 0.2;
pub const FAC_MAX: f64 = 5.0;
/// The step floor, relative to t_end.
pub const FLOOR: f64 = 1e-10;
/// The most step attempts (accepted and rejected) of one run: the service's default step
/// limit.
pub const MAX_ATTEMPTS: u64 = 20_000_000;

/// The weighted RMS norm of SPEC 6.2: sqrt(mean_i (e_i / (atol + rtol max(|y_i|, |w_i|)))^2).
#[inline]
pub(super) fn error_norm(e: &[f64], y: &[f64], w: &[f64], rtol: f64, atol: f64) -> f64 {
    let sum: f64 = e
        .iter()
        .zip(y.iter().zip(w))
        .map(|(e, (y, w))| {
            let scaled = e / (atol + rtol * y.abs().max(w.abs()));
            scaled * scaled
        })
        .sum();
    (sum / e.len() as f64).sqrt()
}

/// The weight of the last accepted step's error in the step-size rule (Gustafsson's PI
/// control as in Hairer and Wanner's DOPRI5: beta = 0.04).
pub const PI_BETA: f64 = 0.04;
/// The least error norm that the rule remembers of an accepted step.
pub const ERR_FLOOR: f64 = 1e-4;

/// The next step from an accepted (or rejected) step h with error norm `err`, the last
/// accepted step's being `err_old` (SPEC 6.2): h min(FAC_MAX, max(FAC_MIN, SAFETY
/// err^(-(1/5 - 3 beta / 4)) err_old^beta)), never larger right after a rejection.
#[inline]
pub(super) fn next_step(h: f64, err: f64, err_old: f64, after_rejection: bool) -> f64 {
    let fac = if err == 0.0 {
        FAC_MAX
    } else {
        (SAFETY * err.powf(-(0.2 - 0.75 * PI_BETA)) * err_old.powf(PI_BETA)).clamp(FAC_MIN, FAC_MAX)
    };
    h * if after_rejection { fac.min(1.0) } else { fac }
}

/// The difference quotient of v along the solution, relative to the step: v at (t -+ eps,
/// y -+ eps f) with eps = SLOPE_STEP h.
pub const SLOPE_STEP: f64 = 1e-6;
/// A turn is located to this fraction of its step (two successive estimates).
pub const TURN_TOLERANCE: f64 = 1e-3;
/// The most evaluations of v (each with its slope) that locating one turn takes.
pub const TURN_PROBES: usize = 2;
/// A zero crossing of z_i is located to this fraction of its step, with at most
/// CROSSING_PROBES evaluations of the law.
pub const CROSSING_TOLERANCE: f64 = 1e-3;
pub const CROSSING_PROBES: usize = 4;

/// What a step ends on besides a plain point.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Landed {
    Free,
    /// The fault onset: the next step's first stage is its own.
    Onset,
    /// An event located in an earlier attempt.
    On(Event),
}

/// An event inside a step (SPEC 6.2), which the steps land on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// A turn of v.
    Turn,
    /// A zero crossing of some z_i.
    Crossing,
}

/// The right-hand side of (x, theta): the law from the stage's time, x and theta, rho by
/// the exact update from the committed state to the stage's v (SPEC 6.1), u by the fault
/// model, the plant's drift and the law's theta'.
struct Rhs<'a, P> {
    spec: &'a Spec,
    plant: &'a P,
    /// The hysteresis state at the last accepted point.
    state: ActuatorState,
    env: Vec<f64>,
    /// The largest time before the onset: u's left limit at the onset is taken there.
    before_onset: Option<f64>,
}

impl<P: Dynamics> Rhs<'_, P> {
    /// f(t, y) into `dy` and the law into `out`; returns u, or the crossing of a law that
    /// met its barrier. `left`: at the onset, u's left limit.
    fn eval(
        &mut self,
        t: f64,
        y: &[f64],
        left: bool,
        out: &mut ControlOutput,
        dy: &mut [f64],
    ) -> Result<f64, BarrierCrossed> {
        let spec = self.spec;
        let n = spec.n;
        let (x, theta) = y.split_at(n);
        let reference = spec.reference.at(t);
        spec.controller.evaluate(x, theta, &reference, out)?;
        let u = self.output(t, x, out.v, left);
        let (dx, dtheta) = dy.split_at_mut(n);
        self.plant.drift(t, x, u, &mut self.env, dx);
        dtheta.copy_from_slice(&out.theta_dot);
        Ok(u)
    }

    /// u at (t, x) for the law's v, with rho moved from the committed state to v.
    fn output(&mut self, t: f64, x: &[f64], v: f64, left: bool) -> f64 {
        let spec = self.spec;
        let rho = spec.actuator.rho_towards(&self.state, v);
        self.env[0] = t;
        self.env[1..=x.len()].copy_from_slice(x);
        let at = match self.before_onset {
            Some(before) if left => t.min(before),
            _ => t,
        };
        spec.actuator.output(v, rho, at, None, &self.env)
    }
}

/// How a step attempt ended.
enum Attempt {
    Accepted {
        err: f64,
    },
    Rejected {
        err: f64,
    },
    /// A stage's law met its barrier or a value was not finite, at the stage's time.
    Failed {
        at: f64,
        crossed: Option<BarrierCrossed>,
    },
}

/// Runs `spec` under `dopri5` (validation made it noise-free and continuous-time).
pub(super) fn run<P: Dynamics>(spec: &Spec, plant: &P, observer: &mut impl Observer) -> Outcome {
    run_traced(spec, plant, observer, None)
}

/// [`run`], writing the time of every accepted point into `trace`.
pub(super) fn run_traced<P: Dynamics>(
    spec: &Spec,
    plant: &P,
    observer: &mut impl Observer,
    trace: Option<&mut Vec<f64>>,
) -> Outcome {
    let started = std::time::Instant::now();
    let mut stepping = Stepping::new(spec, plant);
    stepping.trace = trace;
    let ended = stepping.go(observer);

    let status = ended.as_ref().map_or(Status::Completed, |end| end.reason);
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let Stepping {
        metrics,
        points,
        floored,
        y,
        ..
    } = stepping;
    let mut summary = metrics.finish(spec, status, ended, points, wall_ms);
    if floored > 0 {
        summary.warnings.push(Warning {
            path: "sim.rtol".into(),
            message: format!(
                "{floored} steps were taken at the step floor h_min = {} with their error estimate above the tolerance: the right-hand side is not smooth enough there for this rtol and atol",
                super::validate::short(FLOOR * spec.t_end)
            ),
        });
    }
    Outcome {
        status,
        summary,
        final_state: y[..spec.n].to_vec(),
    }
}

/// The state of a run under step-size control.
struct Stepping<'a, 't, P> {
    /// The times of the accepted points, when a test asks.
    trace: Option<&'t mut Vec<f64>>,
    spec: &'a Spec,
    rhs: Rhs<'a, P>,
    metrics: Metrics,
    /// (x, theta) at the current point t, and the trial point.
    t: f64,
    y: Vec<f64>,
    y_new: Vec<f64>,
    stage: Vec<f64>,
    k: [Vec<f64>; 7],
    error: Vec<f64>,
    /// The law at the current point, at the trial point (stage 7), and at other stages.
    point: ControlOutput,
    trial: ControlOutput,
    scratch: ControlOutput,
    /// Whether the actuator has a hysteresis, whose turns of v are events.
    hysteretic: bool,
    /// v's slope dv/dt at the current point (0 on a turn just landed on) and at the trial
    /// point, and the sign of the direction v moves in from the current point (0 unknown).
    slope: f64,
    slope_trial: f64,
    direction: f64,
    /// Whether the zero crossings of z_i are events (the law has |z_i|^(4 beta - 3)).
    crossings: bool,
    /// A located event ahead, which the steps land on.
    event: Option<(f64, Event)>,
    /// u at the current point and at the trial point.
    u: f64,
    u_trial: f64,
    dense: Dense,
    interpolated: Vec<f64>,
    sample: Vec<f64>,
    /// The next sample's index.
    next_sample: u64,
    /// Points reached (t = 0 included), attempts, and steps accepted at the floor.
    points: u64,
    attempts: u64,
    floored: u64,
    /// Whether the current point violates a state constraint.
    violating: bool,
}

impl<'a, P: Dynamics> Stepping<'a, '_, P> {
    fn new(spec: &'a Spec, plant: &'a P) -> Self {
        let n = spec.n;
        let mut y = spec.x0.clone();
        y.extend_from_slice(&spec.theta0);
        let m = y.len();
        let before_onset = spec
            .actuator
            .fault
            .as_ref()
            .map(|fault| fault.onset)
            .filter(|&onset| onset > 0.0 && onset.is_finite())
            .map(|onset| f64::from_bits(onset.to_bits() - 1));
        Stepping {
            trace: None,
            spec,
            rhs: Rhs {
                spec,
                plant,
                state: spec.actuator.initial_state(),
                env: vec![0.0; n + 2],
                before_onset,
            },
            metrics: Metrics::new(spec),
            t: 0.0,
            y_new: vec![0.0; m],
            stage: vec![0.0; m],
            k: std::array::from_fn(|_| vec![0.0; m]),
            error: vec![0.0; m],
            y,
            point: ControlOutput::new(n),
            trial: ControlOutput::new(n),
            scratch: ControlOutput::new(n),
            hysteretic: !matches!(spec.actuator.hysteresis, super::actuator::Hysteresis::None),
            slope: 0.0,
            slope_trial: f64::NAN,
            direction: 0.0,
            crossings: spec.controller.has_holder_term(),
            event: None,
            u: 0.0,
            u_trial: 0.0,
            dense: Dense::new(m),
            interpolated: vec![0.0; m],
            sample: vec![0.0; 4 * n + 5],
            next_sample: 0,
            points: 0,
            attempts: 0,
            floored: 0,
            violating: false,
        }
    }

    /// The onset, when it lies inside the run.
    fn onset(&self) -> Option<f64> {
        self.spec
            .actuator
            .fault
            .as_ref()
            .map(|fault| fault.onset)
            .filter(|&onset| onset > 0.0 && onset < self.spec.t_end)
    }

    /// The time of sample j: j sample_dt, and t_end for the last.
    fn sample_time(&self, j: u64) -> f64 {
        if j == self.spec.steps {
            self.spec.t_end
        } else {
            j as f64 * self.spec.sample_dt
        }
    }

    /// Steps from t = 0 to t_end; the end of a run that ended early.
    fn go(&mut self, observer: &mut impl Observer) -> Option<EndedAt> {
        let spec = self.spec;
        let t_end = spec.t_end;
        let h_max = spec.dt;
        let h_min = (FLOOR * t_end).min(h_max);
        let onset = self.onset();
        // The point t = 0: the law, the hysteresis from v_prev = 0, u, and f.
        if let Err(end) = self.fresh_point(0.0) {
            return Some(end);
        }
        if let Err(end) = self.at_point() {
            return Some(end);
        }
        if let Err(end) = self.record(0.0, observer) {
            return Some(end);
        }
        let mut h = self.initial_step().min(h_max);
        let mut after_rejection = false;
        let mut err_old = ERR_FLOOR;
        let mut until_check = CHECK_EVERY;
        while self.t < t_end {
            let t = self.t;
            // Land on the onset, on a located turn of v and on t_end; stretch a step by up
            // to 1 % to reach them.
            let mut target = match onset {
                Some(onset) if t < onset => onset,
                _ => t_end,
            };
            let event = self.event.filter(|&(at, _)| at > t && at < target);
            if let Some((at, _)) = event {
                target = at;
            }
            let landing = t + 1.01 * h >= target;
            if landing {
                h = target - t;
            }
            let t_new = if landing { target } else { t + h };
            let landed = match event {
                Some((at, kind)) if landing && at == target => Landed::On(kind),
                _ if landing && Some(target) == onset => Landed::Onset,
                _ => Landed::Free,
            };
            let left = landed == Landed::Onset;
            self.attempts += 1;
            if self.attempts > MAX_ATTEMPTS {
                return Some(EndedAt::without_channel(t, Status::Diverged));
            }
            match self.attempt(t, h, t_new, left) {
                Attempt::Failed { at, crossed } => {
                    if h <= h_min {
                        return Some(match crossed {
                            Some(crossed) => {
                                self.metrics.crossed(&crossed);
                                barrier_end(at, &crossed)
                            }
                            None => EndedAt::without_channel(at, Status::Diverged),
                        });
                    }
                    h = (0.25 * h).max(h_min);
                    after_rejection = true;
                    continue;
                }
                Attempt::Rejected { err } if h > h_min => {
                    h = next_step(h, err, err_old, true).max(h_min);
                    after_rejection = true;
                    continue;
                }
                Attempt::Rejected { err } => {
                    self.floored += 1;
                    self.dense.prepare(h, &self.y, &self.y_new, &self.k);
                    self.slope_trial = self.end_slope(t_new, h);
                    if let Err(end) = self.accept(t, h, t_new, landed, observer) {
                        return Some(end);
                    }
                    h = next_step(h, err, err_old, true);
                    err_old = err.max(ERR_FLOOR);
                }
                Attempt::Accepted { err } => {
                    self.dense.prepare(h, &self.y, &self.y_new, &self.k);
                    if self.hysteretic && landed != Landed::On(Event::Turn) {
                        self.slope_trial = self.end_slope(t_new, h);
                    }
                    if !matches!(landed, Landed::On(_)) {
                        let crossing = self
                            .crossings
                            .then(|| self.crossing_within(t, h))
                            .flatten()
                            .map(|at| (at, Event::Crossing));
                        let turn = self
                            .hysteretic
                            .then(|| self.turn_within(t, h))
                            .flatten()
                            .map(|at| (at, Event::Turn));
                        let first = [crossing, turn]
                            .into_iter()
                            .flatten()
                            .filter(|&(at, _)| at - t >= h_min)
                            .min_by(|a, b| a.0.total_cmp(&b.0));
                        if let Some(first) = first {
                            // Cut the step to end on the event.
                            self.event = Some(first);
                            h = first.0 - t;
                            continue;
                        }
                    }
                    if let Err(end) = self.accept(t, h, t_new, landed, observer) {
                        return Some(end);
                    }
                    h = next_step(h, err, err_old, after_rejection);
                    err_old = err.max(ERR_FLOOR);
                }
            }
            after_rejection = false;
            h = h.clamp(h_min, h_max);
            until_check -= 1;
            if until_check == 0 {
                until_check = CHECK_EVERY;
                if observer.check() == Flow::Stop {
                    return Some(EndedAt::without_channel(self.t, Status::Cancelled));
                }
            }
        }
        None
    }

    /// The law, u and f at a point reached without a first stage to reuse (t = 0, the
    /// onset), then the hysteresis committed at its v: the rho that u used is the
    /// committed one (`advance` is `rho_towards` and a store).
    fn fresh_point(&mut self, t: f64) -> Result<(), EndedAt> {
        let law = self
            .rhs
            .eval(t, &self.y, false, &mut self.point, &mut self.k[0]);
        match law {
            Ok(u) => self.u = u,
            Err(crossed) => {
                self.metrics.crossed(&crossed);
                return Err(barrier_end(t, &crossed));
            }
        }
        self.commit();
        // u may jump here (the onset), and v's slope with it: the slope ahead.
        self.event = None;
        if self.hysteretic {
            let eps = SLOPE_STEP * self.spec.dt;
            for i in 0..self.y.len() {
                self.stage[i] = self.y[i] + eps * self.k[0][i];
            }
            self.slope = self
                .law_v(t + eps, true)
                .map_or(0.0, |v| (v - self.point.v) / eps);
            self.direction = if self.slope.is_finite() {
                self.slope.signum()
            } else {
                0.0
            };
        }
        Ok(())
    }

    /// Moves the committed hysteresis state to the current point's v.
    fn commit(&mut self) {
        let v = self.point.v;
        self.spec.actuator.advance(&mut self.rhs.state, v);
    }

    /// The bookkeeping of the current point: divergence, the control gain, the extremes
    /// and the state constraints.
    fn at_point(&mut self) -> Result<(), EndedAt> {
        let spec = self.spec;
        let (t, n) = (self.t, spec.n);
        self.points += 1;
        if let Some(trace) = self.trace.as_deref_mut() {
            trace.push(t);
        }
        if !self.u.is_finite() || !self.point.v.is_finite() {
            return Err(EndedAt::without_channel(t, Status::Diverged));
        }
        if let Some(i) = (0..self.y.len()).find(|&i| !self.y[i].is_finite()) {
            return Err(EndedAt {
                time: t,
                reason: Status::Diverged,
                channel: Some(i % n + 1),
                value: None,
                bound: None,
            });
        }
        let x = &self.y[..n];
        let plant = self.rhs.plant;
        let skip = matches!(
            (self.metrics.least_gain(), plant.gain_floor(self.u)),
            (Some(least), Some(floor)) if floor >= least
        );
        if !skip {
            if let Some(gain) = plant.control_gain(t, x, self.u, &mut self.rhs.env) {
                self.metrics.control_gain(t, gain);
            }
        }
        let violation = self.metrics.step(t, x, &self.point, true);
        self.violating = violation.is_some();
        if let Some((channel, bound)) = violation {
            if spec.on_state_violation == OnStateViolation::Stop {
                return Err(EndedAt {
                    time: t,
                    reason: Status::StateViolation,
                    channel: Some(channel + 1),
                    value: Some(x[channel]),
                    bound: Some(bound),
                });
            }
        }
        Ok(())
    }

    /// A first step size (Hairer, Norsett & Wanner's starting step, with one explicit
    /// Euler step).
    fn initial_step(&mut self) -> f64 {
        let spec = self.spec;
        let (rtol, atol) = (spec.numerics.rtol, spec.numerics.atol);
        let norm = |v: &[f64], y: &[f64]| error_norm(v, y, y, rtol, atol);
        let d0 = norm(&self.y, &self.y);
        let d1 = norm(&self.k[0], &self.y);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(spec.dt);
        for i in 0..self.y.len() {
            self.stage[i] = self.y[i] + h0 * self.k[0][i];
        }
        let probe = self
            .rhs
            .eval(h0, &self.stage, false, &mut self.scratch, &mut self.k[1]);
        if probe.is_err() || self.k[1].iter().any(|v| !v.is_finite()) {
            return h0;
        }
        for i in 0..self.y.len() {
            self.error[i] = (self.k[1][i] - self.k[0][i]) / h0;
        }
        let d2 = norm(&self.error, &self.y);
        let largest = d1.max(d2);
        let h1 = if largest <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / largest).powf(0.2)
        };
        (100.0 * h0).min(h1)
    }

    /// One step attempt from (t, y) of length h to t_new.
    fn attempt(&mut self, t: f64, h: f64, t_new: f64, left: bool) -> Attempt {
        if let Err(failed) = self.stages(1, t, h, t_new, left) {
            return failed;
        }
        let m = self.y.len();
        for i in 0..m {
            self.error[i] = h * (0..7).map(|j| E[j] * self.k[j][i]).sum::<f64>();
        }
        let spec = self.spec;
        let err = error_norm(
            &self.error,
            &self.y,
            &self.y_new,
            spec.numerics.rtol,
            spec.numerics.atol,
        );
        if !err.is_finite() {
            return Attempt::Failed {
                at: t_new,
                crossed: None,
            };
        }
        if err <= 1.0 {
            Attempt::Accepted { err }
        } else {
            Attempt::Rejected { err }
        }
    }

    /// Stages `from` + 1 to 7 (0-based `from` >= 1) of a step from (t, y) of length h to
    /// t_new.
    fn stages(
        &mut self,
        from: usize,
        t: f64,
        h: f64,
        t_new: f64,
        left: bool,
    ) -> Result<(), Attempt> {
        let m = self.y.len();
        for s in from..7 {
            let row = &A[s];
            let target = if s == 6 {
                &mut self.y_new
            } else {
                &mut self.stage
            };
            for i in 0..m {
                let mut sum = 0.0;
                for j in 0..s {
                    sum += row[j] * self.k[j][i];
                }
                target[i] = self.y[i] + h * sum;
            }
            let at = if C[s] == 1.0 { t_new } else { t + C[s] * h };
            let (_, after) = self.k.split_at_mut(s);
            let (state, out) = if s == 6 {
                (&self.y_new, &mut self.trial)
            } else {
                (&self.stage, &mut self.scratch)
            };
            match self.rhs.eval(at, state, left, out, &mut after[0]) {
                Ok(u) => {
                    if s == 6 {
                        self.u_trial = u;
                    }
                }
                Err(crossed) => {
                    return Err(Attempt::Failed {
                        at,
                        crossed: Some(crossed),
                    })
                }
            }
        }
        Ok(())
    }

    /// Takes the step to t_new (its dense output prepared): the metrics of the point left,
    /// the samples in (t, t_new] from the dense output, then the new point (the hysteresis
    /// committed at its v, and v's slope and direction there: on a turn, the direction
    /// reverses).
    fn accept(
        &mut self,
        t: f64,
        h: f64,
        t_new: f64,
        landed: Landed,
        observer: &mut impl Observer,
    ) -> Result<(), EndedAt> {
        self.metrics.control_until(t, t_new, &self.point);
        if self.violating {
            self.metrics.violated_for(h);
        }
        let last = self.spec.steps;
        while self.next_sample <= last {
            let at = self.sample_time(self.next_sample);
            if at > t_new {
                break;
            }
            if at >= t_new {
                self.interpolated.copy_from_slice(&self.y_new);
            } else {
                self.dense.at((at - t) / h, &mut self.interpolated);
            }
            let law = {
                let spec = self.spec;
                let n = spec.n;
                let (x, theta) = self.interpolated.split_at(n);
                spec.controller
                    .evaluate(x, theta, &spec.reference.at(at), &mut self.scratch)
            };
            if let Err(crossed) = law {
                self.metrics.crossed(&crossed);
                return Err(barrier_end(at, &crossed));
            }
            self.record(at, observer)?;
        }
        std::mem::swap(&mut self.y, &mut self.y_new);
        std::mem::swap(&mut self.point, &mut self.trial);
        self.t = t_new;
        if matches!(landed, Landed::On(_)) {
            self.event = None;
        }
        if landed == Landed::On(Event::Turn) {
            self.slope = 0.0;
            self.direction = -self.direction;
        } else if self.slope_trial.is_finite() {
            self.slope = self.slope_trial;
            if self.slope != 0.0 {
                self.direction = self.slope.signum();
            }
        }
        self.slope_trial = f64::NAN;
        if landed == Landed::Onset {
            // The onset: u jumps, so the first stage of the next step is its own.
            self.fresh_point(t_new)?;
        } else {
            // First same as last: stage 7 was f at the new point, with rho from the state
            // committed at t to this v, which is what committing it now gives.
            self.commit();
            self.u = self.u_trial;
            let (first, rest) = self.k.split_at_mut(6);
            first[0].copy_from_slice(&rest[0]);
        }
        self.at_point()
    }

    /// A sample at `at` (the current point's when `at` is 0, otherwise the interpolated
    /// state with the law in `scratch`), as in SPEC 2.5's columns.
    fn record(&mut self, at: f64, observer: &mut impl Observer) -> Result<(), EndedAt> {
        let spec = self.spec;
        let n = spec.n;
        let (y, out) = if self.next_sample == 0 {
            (&self.y, &self.point)
        } else {
            (&self.interpolated, &self.scratch)
        };
        let rho = if self.next_sample == 0 {
            self.rhs.state.rho
        } else {
            // From the committed state: no turn of v lies inside a step.
            spec.actuator.rho_towards(&self.rhs.state, out.v)
        };
        let (x, theta) = y.split_at(n);
        let u = if self.next_sample == 0 {
            self.u
        } else {
            self.rhs.env[0] = at;
            self.rhs.env[1..=n].copy_from_slice(x);
            spec.actuator.output(out.v, rho, at, None, &self.rhs.env)
        };
        let yd = spec.reference.at(at).yd;
        let sample = &mut self.sample;
        sample[0] = at;
        sample[1] = yd;
        sample[2..2 + n].copy_from_slice(x);
        sample[2 + n..2 + 2 * n].copy_from_slice(&out.z);
        let mut i = 2 + 2 * n;
        sample[i..i + n - 1].copy_from_slice(&out.alpha);
        i += n - 1;
        sample[i..i + n].copy_from_slice(theta);
        i += n;
        sample[i] = out.blf;
        sample[i + 1] = out.v;
        sample[i + 2] = rho;
        sample[i + 3] = u;
        self.metrics.sample(x[0] - yd, u);
        self.next_sample += 1;
        if observer.sample(sample) == Flow::Stop {
            return Err(EndedAt::without_channel(at, Status::Cancelled));
        }
        Ok(())
    }
}
