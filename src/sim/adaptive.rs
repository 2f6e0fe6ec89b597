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
//! - |z_i|^(4 beta - 3) at z_i = 0 (Holder continuous with exponent 4 beta - 3 < 1) and
//!   the turning points of v, where the hysteresis switches branch: the right-hand side is
//!   continuous there but not smooth, so a step across such a point has a local error of
//!   lower order; the embedded error estimate sees it and the controller shrinks the step
//!   until it meets the tolerance. A step floor h_min = [`FLOOR`] t_end ends the shrinking
//!   should it not: a step at the floor is accepted whatever its estimate, counted, and
//!   reported as a warning.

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

pub(super) use super::dopri5::{A, C, D, E};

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

/// The next step from an accepted (or rejected) step h with error norm `err` (SPEC 6.2):
/// h min(FAC_MAX, max(FAC_MIN, SAFETY err^(-1/5))), never larger right after a rejection.
#[inline]
pub(super) fn next_step(h: f64, err: f64, after_rejection: bool) -> f64 {
    let fac = if err == 0.0 {
        FAC_MAX
    } else {
        (SAFETY * err.powf(-0.2)).clamp(FAC_MIN, FAC_MAX)
    };
    h * if after_rejection { fac.min(1.0) } else { fac }
}

/// Where v turns within a step, as a fraction of it, and v there, from v at the stages:
/// the nodes 0, 1/5, 3/10, 4/5, 8/9 of stages 1 to 5 and 1 of stage 7 (at the new point;
/// stage 6 shares its node) increase, so a sign change of v's consecutive differences is
/// a turn, and the parabola through the three values around it gives its vertex.
pub(super) fn turning_point(v: &[f64; 7]) -> Option<(f64, f64)> {
    let nodes = [C[0], C[1], C[2], C[3], C[4], C[6]];
    let values = [v[0], v[1], v[2], v[3], v[4], v[6]];
    (1..5).find_map(|s| {
        let (c0, c1, c2) = (nodes[s - 1], nodes[s], nodes[s + 1]);
        let (v0, v1, v2) = (values[s - 1], values[s], values[s + 1]);
        let (before, after) = (v1 - v0, v2 - v1);
        if before * after >= 0.0 {
            return None;
        }
        // Newton's divided differences: v = v0 + d01 (c - c0) + q (c - c0) (c - c1).
        let d01 = before / (c1 - c0);
        let d12 = after / (c2 - c1);
        let q = (d12 - d01) / (c2 - c0);
        let vertex = (0.5 * (c0 + c1) - d01 / (2.0 * q)).clamp(c0, c2);
        let extremum = v0 + d01 * (vertex - c0) + q * (vertex - c0) * (vertex - c1);
        (vertex.is_finite() && extremum.is_finite()).then_some((vertex, extremum))
    })
}

/// The dense output of an accepted step from (t, y) of length h (y0 + theta (r1 + (1 -
/// theta) (r2 + theta (r3 + (1 - theta) r4)))).
struct Dense {
    r: [Vec<f64>; 5],
}

impl Dense {
    fn new(m: usize) -> Dense {
        Dense {
            r: std::array::from_fn(|_| vec![0.0; m]),
        }
    }

    fn prepare(&mut self, h: f64, y: &[f64], y_new: &[f64], k: &[Vec<f64>; 7]) {
        for i in 0..y.len() {
            let difference = y_new[i] - y[i];
            let spline = h * k[0][i] - difference;
            self.r[0][i] = y[i];
            self.r[1][i] = difference;
            self.r[2][i] = spline;
            self.r[3][i] = difference - h * k[6][i] - spline;
            self.r[4][i] = h * (0..7).map(|j| D[j] * k[j][i]).sum::<f64>();
        }
    }

    fn at(&self, theta: f64, out: &mut [f64]) {
        let rest = 1.0 - theta;
        for i in 0..out.len() {
            let r = &self.r;
            out[i] =
                r[0][i] + theta * (r[1][i] + rest * (r[2][i] + theta * (r[3][i] + rest * r[4][i])));
        }
    }
}

/// The right-hand side of (x, theta): the law from the stage's time, x and theta, rho by
/// the exact update from the committed state to the stage's v (SPEC 6.1), u by the fault
/// model, the plant's drift and the law's theta'.
struct Rhs<'a, P> {
    spec: &'a Spec,
    plant: &'a P,
    /// The hysteresis state at the last accepted point.
    state: ActuatorState,
    /// A turn of v within the step being tried: its time and the committed state moved
    /// to v there. Evaluations after it move rho from that state (SPEC 6.2).
    turn: Option<(f64, ActuatorState)>,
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

    /// The state that rho at time t of the step moves from: the committed one, or the one
    /// at the step's turn of v for a time after it.
    fn from(&self, t: f64) -> &ActuatorState {
        match &self.turn {
            Some((at, state)) if t > *at => state,
            _ => &self.state,
        }
    }

    /// u at (t, x) for the law's v, with rho moved from the committed state to v.
    fn output(&mut self, t: f64, x: &[f64], v: f64, left: bool) -> f64 {
        let spec = self.spec;
        let rho = spec.actuator.rho_towards(self.from(t), v);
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
    /// v at the stages of the last attempt (stage 1: the current point).
    v: [f64; 7],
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
                turn: None,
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
            v: [0.0; 7],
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
        let mut until_check = CHECK_EVERY;
        while self.t < t_end {
            let t = self.t;
            // Land on the onset and on t_end; stretch a step by up to 1 % to reach them.
            let target = match onset {
                Some(onset) if t < onset => onset,
                _ => t_end,
            };
            let landing = t + 1.01 * h >= target;
            if landing {
                h = target - t;
            }
            let t_new = if landing { target } else { t + h };
            let left = landing && Some(target) == onset;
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
                    h = next_step(h, err, true).max(h_min);
                    after_rejection = true;
                    continue;
                }
                Attempt::Rejected { err } => {
                    self.floored += 1;
                    if let Err(end) = self.accept(t, h, t_new, left, observer) {
                        return Some(end);
                    }
                    h = next_step(h, err, true);
                }
                Attempt::Accepted { err } => {
                    if let Err(end) = self.accept(t, h, t_new, left, observer) {
                        return Some(end);
                    }
                    h = next_step(h, err, after_rejection);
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
        self.rhs.turn = None;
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
        Ok(())
    }

    /// Moves the committed hysteresis state to the current point's v (through the step's
    /// turn of v, if it had one).
    fn commit(&mut self) {
        let mut state = *self.rhs.from(self.t);
        self.spec.actuator.advance(&mut state, self.point.v);
        self.rhs.state = state;
        self.rhs.turn = None;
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
        self.rhs.turn = None;
        if let Err(failed) = self.stages(1, t, h, t_new, left) {
            return failed;
        }
        // A turn of v within the step: the exact update of the hysteresis assumes v
        // monotone, so the stages after the turn are evaluated again with rho moved
        // through v's extremum, unless that moves rho at the new point by less than a
        // tenth of its tolerance.
        let actuator = &self.spec.actuator;
        let hysteretic = !matches!(actuator.hysteresis, super::actuator::Hysteresis::None);
        if let Some((fraction, extremum)) = turning_point(&self.v).filter(|_| hysteretic) {
            let mut state = self.rhs.state;
            actuator.advance(&mut state, extremum);
            let direct = actuator.rho_towards(&self.rhs.state, self.v[6]);
            let through = actuator.rho_towards(&state, self.v[6]);
            let numerics = &self.spec.numerics;
            let weight = numerics.atol + numerics.rtol * direct.abs();
            if (through - direct).abs() > 0.1 * weight {
                let at = t + fraction * h;
                self.rhs.turn = Some((at, state));
                let after = (1..7).find(|&s| t + C[s] * h > at).unwrap_or(6);
                if let Err(failed) = self.stages(after, t, h, t_new, left) {
                    return failed;
                }
            }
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
    /// t_new, and v at each.
    fn stages(
        &mut self,
        from: usize,
        t: f64,
        h: f64,
        t_new: f64,
        left: bool,
    ) -> Result<(), Attempt> {
        let m = self.y.len();
        self.v[0] = self.point.v;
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
                    self.v[s] = out.v;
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

    /// Takes the step to t_new: the metrics of the point left, the samples in (t, t_new]
    /// from the dense output, then the new point (the hysteresis committed at its v).
    fn accept(
        &mut self,
        t: f64,
        h: f64,
        t_new: f64,
        left: bool,
        observer: &mut impl Observer,
    ) -> Result<(), EndedAt> {
        self.metrics.control_until(t, t_new, &self.point);
        if self.violating {
            self.metrics.violated_for(h);
        }
        self.dense.prepare(h, &self.y, &self.y_new, &self.k);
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
        if left {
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
            // From the committed state, or through the step's turn of v after it.
            spec.actuator.rho_towards(self.rhs.from(at), out.v)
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
