//! The closed loop stepped in the order of SPEC 2.5 and 6.1 (a sampled-data or
//! continuous-time controller; Euler–Maruyama, Milstein or Runge–Kutta, SPEC 6.2) on the
//! run's Brownian path, reporting samples to an [`Observer`] that can stop the run.

// The stages index several equally long vectors by channel.
#![allow(clippy::needless_range_loop)]

use super::actuator::ActuatorState;
use super::brownian::BrownianPath;
use super::controller::{BarrierCrossed, ControlOutput};
use super::numerics::Control;
use super::reference::ReferenceValue;
use super::result::{EndedAt, StateViolation, Status, Summary, Warning};
use super::spec::{OnStateViolation, Scheme};
use super::validate::Spec;

/// What an observer tells the simulator after a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// Receives the recorded samples of a run, in order. A sample is one value per column of
/// [`super::column_names`]. Returning [`Flow::Stop`] ends the run as `cancelled`.
pub trait Observer {
    fn sample(&mut self, sample: &[f64]) -> Flow;

    /// Called every [`CHECK_EVERY`] steps whether or not a sample is due, so that a run
    /// with sparse samples can still be stopped promptly. Returning [`Flow::Stop`] ends the
    /// run as `cancelled`.
    #[inline]
    fn check(&mut self) -> Flow {
        Flow::Continue
    }
}

/// Steps between two calls of [`Observer::check`].
pub const CHECK_EVERY: u64 = 4096;

/// The no-op observer.
impl Observer for () {
    #[inline]
    fn sample(&mut self, _: &[f64]) -> Flow {
        Flow::Continue
    }
}

impl<F: FnMut(&[f64]) -> Flow> Observer for F {
    #[inline]
    fn sample(&mut self, sample: &[f64]) -> Flow {
        self(sample)
    }
}

/// Collects every sample column by column.
#[derive(Debug, Clone, Default)]
pub struct Recorder {
    pub columns: Vec<Vec<f64>>,
}

impl Observer for Recorder {
    fn sample(&mut self, sample: &[f64]) -> Flow {
        if self.columns.is_empty() {
            self.columns = vec![Vec::new(); sample.len()];
        }
        for (column, &value) in self.columns.iter_mut().zip(sample) {
            column.push(value);
        }
        Flow::Continue
    }
}

/// The end of a run: its status and summary.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub status: Status,
    pub summary: Summary,
    /// x at the end of the run (the strong error of a convergence study).
    pub final_state: Vec<f64>,
}

/// The noise seed of ensemble member k, derived from the ensemble seed S and k alone
/// (SPEC 5.5), by two rounds of the SplitMix64 finaliser.
pub fn member_seed(ensemble_seed: u64, member: u64) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    mix(mix(ensemble_seed) ^ member.wrapping_mul(0xD6E8_FEB8_6659_FD93))
}

/// Runs the closed loop of `spec` from t = 0 to t_end, or until it ends early.
///
/// The order of one integration step k (t_k = k dt) follows SPEC 2.5 and 6.1:
/// 1. at a control instant (every step for m = 1 and for a continuous-time controller),
///    y_d, z, alpha, v and theta' from x_k and theta_k; |z_i| >= kb_i ends the run;
///    the hysteresis moves from the previous v to this one;
/// 2. u_k by the fault model at t_k, x_k with the held rho (v before the onset); the state
///    constraints are checked at every step;
/// 3. a sample when k is a multiple of round(sample_dt / dt);
/// 4. unless k = N, x_{k+1} by the scheme on the run's Brownian path and
///    theta_{k+1} = theta_k + theta' dt (by the stages of `rk4` when the controller is
///    continuous-time).
///
/// With m = 1 and `euler_maruyama` every operation is the v1 loop's, in the same order,
/// so v1 results are reproduced bit for bit.
pub fn simulate(spec: &Spec, observer: &mut impl Observer) -> Outcome {
    let started = std::time::Instant::now();
    let n = spec.n;
    let dt = spec.dt;
    let numerics = &spec.numerics;
    let scheme = numerics.scheme;
    let (continuous, control_every) = match numerics.control {
        Control::Sampled { every } => (false, every),
        Control::Continuous => (true, 1),
    };
    let mut path = BrownianPath::new(
        spec.seed,
        spec.channels,
        n,
        numerics.path_interval,
        numerics.path_levels,
        spec.intensity,
    );
    let substeps = path.substeps() as u64;
    let shared = path.motions() == 1;
    let noise_variance = spec.intensity * spec.intensity * dt;

    let mut x = spec.x0.clone();
    let mut theta = spec.theta0.clone();
    let mut state = spec.actuator.initial_state();
    let mut out = ControlOutput::new(n);
    let mut drift = vec![0.0; n];
    let mut diffusion = vec![0.0; n];
    let mut env = vec![0.0; n + 2];
    let mut sample = vec![0.0; 4 * n + 5];
    let mut noise = vec![0.0; n];
    let mut stages = Stages::new(n, scheme);

    let mut metrics = Metrics::new(spec);
    let mut status = Status::Completed;
    let mut ended_at = None;
    let mut steps_taken = 0u64;
    let mut until_sample = 0u64;
    let mut until_check = CHECK_EVERY;
    let mut until_control = 0u64;
    let mut substep = 0u64;
    let mut rho = 0.0;
    let mut reference = spec.reference.at(0.0);

    for k in 0..=spec.steps {
        let t = k as f64 * dt;
        steps_taken = k + 1;
        // 1. At a control instant: reference, error coordinates and the law at t_k, then
        // the hysteresis from the previous v to this one.
        let control_instant = until_control == 0;
        until_control = if control_instant {
            control_every - 1
        } else {
            until_control - 1
        };
        if control_instant {
            // The last stage of a continuous-time rk4 step ends at t_k + dt, which is
            // often t_{k+1} to the bit: its reference is then this one.
            reference = match stages.reference_at_end.take() {
                Some((end, value)) if end.to_bits() == t.to_bits() => value,
                _ => spec.reference.at(t),
            };
            if let Err(crossed) = spec.controller.evaluate(&x, &theta, &reference, &mut out) {
                let (end, crossed_status) = barrier_end(t, &crossed);
                let margin = &mut metrics.min_margin[crossed.channel];
                *margin = margin.min(crossed.kb - crossed.z.abs());
                status = crossed_status;
                ended_at = Some(end);
                break;
            }
            rho = spec.actuator.advance(&mut state, out.v);
            metrics.control(t, &out);
        }
        // 2. The fault model at t_k, x_k with the held rho.
        if spec.actuator.reads_env(t) {
            env[0] = t;
            // A loop, not copy_from_slice: for two or three states the call to memcpy
            // costs more than the copy.
            for (slot, &xi) in env[1..=n].iter_mut().zip(&x) {
                *slot = xi;
            }
        }
        let u = spec.actuator.output(out.v, rho, t, Some(k), &env);
        if !u.is_finite() || !out.v.is_finite() {
            status = Status::Diverged;
            ended_at = Some(EndedAt::without_channel(t, status));
            break;
        }
        // The plant at t_k, x_k, u_k, with its control gain: the gain is watched at every
        // step, the drift and diffusion serve the step to t_{k+1} below.
        if let Some(gain) = spec.plant.evaluate(
            &numerics.derivatives,
            t,
            &x,
            u,
            metrics.min_gain.map(|(least, _)| least),
            &mut env,
            &mut drift,
            &mut diffusion,
        ) {
            metrics.control_gain(t, gain);
        }
        if let Some(violation) = metrics.step(t, &x, &out, control_instant) {
            if spec.on_state_violation == OnStateViolation::Stop {
                status = Status::StateViolation;
                ended_at = Some(EndedAt {
                    time: t,
                    reason: status,
                    channel: Some(violation.0 + 1),
                    value: Some(x[violation.0]),
                    bound: Some(violation.1),
                });
                break;
            }
        }
        // 3. Record a sample.
        // k is a multiple of sample_every exactly when the countdown is at zero.
        let record = until_sample == 0;
        until_sample = if record {
            spec.sample_every - 1
        } else {
            until_sample - 1
        };
        if record {
            let yd = if control_instant {
                reference.yd
            } else {
                spec.reference.at(t).yd
            };
            sample[0] = t;
            sample[1] = yd;
            sample[2..2 + n].copy_from_slice(&x);
            sample[2 + n..2 + 2 * n].copy_from_slice(&out.z);
            let mut at = 2 + 2 * n;
            sample[at..at + n - 1].copy_from_slice(&out.alpha);
            at += n - 1;
            sample[at..at + n].copy_from_slice(&theta);
            at += n;
            sample[at] = out.blf;
            sample[at + 1] = out.v;
            sample[at + 2] = rho;
            sample[at + 3] = u;
            metrics.sample(x[0] - yd, u);
            if observer.sample(&sample) == Flow::Stop {
                status = Status::Cancelled;
                ended_at = Some(EndedAt::without_channel(t, status));
                break;
            }
        }
        // 4. Stop at t_end; otherwise one step of the scheme.
        if k == spec.steps {
            break;
        }
        until_check -= 1;
        if until_check == 0 {
            until_check = CHECK_EVERY;
            if observer.check() == Flow::Stop {
                status = Status::Cancelled;
                ended_at = Some(EndedAt::without_channel(t, status));
                break;
            }
        }
        if substep == 0 {
            path.advance();
        }
        let within = substep as usize;
        substep = if substep + 1 == substeps {
            0
        } else {
            substep + 1
        };
        if shared {
            noise.fill(path.increment(0, within));
        } else {
            for (channel, value) in noise.iter_mut().enumerate() {
                *value = path.increment(channel, within);
            }
        }
        match scheme {
            Scheme::EulerMaruyama | Scheme::Milstein => {
                if scheme == Scheme::Milstein {
                    milstein_correction(
                        spec,
                        t,
                        &x,
                        &diffusion,
                        &noise,
                        shared,
                        noise_variance,
                        &mut env,
                        &mut stages,
                    );
                }
                // Equal lengths up front, so that the update needs no bounds checks.
                let (x, theta) = (&mut x[..n], &mut theta[..n]);
                let (f, psi, dw) = (&drift[..n], &diffusion[..n], &noise[..n]);
                let theta_dot = &out.theta_dot[..n];
                for i in 0..n {
                    x[i] += f[i] * dt + psi[i] * dw[i];
                    theta[i] += theta_dot[i] * dt;
                }
                if scheme == Scheme::Milstein {
                    for (xi, correction) in x.iter_mut().zip(&stages.correction) {
                        *xi += correction;
                    }
                }
            }
            Scheme::Rk4 => {
                let held = Held {
                    v: out.v,
                    rho,
                    state,
                };
                let stepped = if continuous {
                    stages.continuous(
                        spec, k, t, &mut x, &mut theta, &drift, &mut out, held, &mut env,
                    )
                } else {
                    stages.sampled(spec, k, t, &mut x, &drift, &held, &mut env);
                    for (theta, rate) in theta.iter_mut().zip(&out.theta_dot) {
                        *theta += rate * dt;
                    }
                    Ok(())
                };
                if let Err((time, crossed)) = stepped {
                    let (end, crossed_status) = barrier_end(time, &crossed);
                    status = crossed_status;
                    ended_at = Some(end);
                    break;
                }
                for (xi, (psi, dw)) in x.iter_mut().zip(diffusion.iter().zip(&noise)) {
                    *xi += psi * dw;
                }
            }
        }
        // v * 0 is +-0 for a finite v and NaN otherwise, so the sum is NaN exactly when
        // some x_i or theta_i is not finite: one branch a step instead of one a channel.
        let poisoned = x
            .iter()
            .zip(theta.iter())
            .fold(0.0, |sum, (xi, ti)| sum + xi * 0.0 + ti * 0.0);
        let bad = if poisoned.is_nan() {
            (0..n).find(|&i| !(x[i].is_finite() && theta[i].is_finite()))
        } else {
            None
        };
        if let Some(i) = bad {
            status = Status::Diverged;
            steps_taken = k + 2;
            ended_at = Some(EndedAt {
                time: t + dt,
                reason: status,
                channel: Some(i + 1),
                value: None,
                bound: None,
            });
            break;
        }
    }

    let summary = metrics.finish(
        spec,
        status,
        ended_at,
        steps_taken,
        started.elapsed().as_secs_f64() * 1e3,
    );
    Outcome {
        status,
        summary,
        final_state: x,
    }
}

/// The end of a run whose law met its barrier (or a non-finite error) at `time`.
fn barrier_end(time: f64, crossed: &BarrierCrossed) -> (EndedAt, Status) {
    let finite = crossed.z.is_finite();
    let status = if finite {
        Status::BarrierCrossed
    } else {
        Status::Diverged
    };
    let end = EndedAt {
        time,
        reason: status,
        channel: Some(crossed.channel + 1),
        value: finite.then_some(crossed.z),
        bound: finite.then_some(crossed.kb),
    };
    (end, status)
}

/// Milstein's correction (SPEC 6.2) into `stages.correction`: with one shared Brownian
/// motion (commutative noise) 1/2 sum_{j<=i} (d psi_i/d x_j) psi_j (dW^2 - q^2 dt); with
/// independent channels (validation made the diffusion diagonal)
/// 1/2 (d psi_i/d x_i) psi_i (dW_i^2 - q^2 dt). dW are the increments scaled by the
/// intensity q, so q^2 dt is their variance.
#[allow(clippy::too_many_arguments)]
#[inline]
fn milstein_correction(
    spec: &Spec,
    t: f64,
    x: &[f64],
    psi: &[f64],
    dw: &[f64],
    shared: bool,
    variance: f64,
    env: &mut [f64],
    stages: &mut Stages,
) {
    let n = x.len();
    spec.plant
        .diffusion_jacobian(&spec.numerics.derivatives, t, x, env, &mut stages.jacobian);
    for i in 0..n {
        let row = &stages.jacobian[i * n..i * n + n];
        stages.correction[i] = if shared {
            let sum: f64 = (0..=i).map(|j| row[j] * psi[j]).sum();
            0.5 * sum * (dw[0] * dw[0] - variance)
        } else {
            0.5 * row[i] * psi[i] * (dw[i] * dw[i] - variance)
        };
    }
}

/// The step from x_k and the time of Runge–Kutta stage `stage` (0-based, 1..=3): half a
/// step to t_k + dt/2 for stages 2 and 3, a whole step to t_k + dt for stage 4.
#[inline]
fn stage_step(stage: usize, t: f64, dt: f64) -> (f64, f64) {
    let half = 0.5 * dt;
    match stage {
        1 | 2 => (half, t + half),
        _ => (dt, t + dt),
    }
}

/// What a sampled-data controller holds over a control period, and the actuator state
/// the stages of a continuous-time controller start from.
#[derive(Debug, Clone, Copy)]
struct Held {
    v: f64,
    rho: f64,
    state: ActuatorState,
}

/// Scratch of the multi-stage schemes.
struct Stages {
    k: [Vec<f64>; 4],
    k_theta: [Vec<f64>; 4],
    x: Vec<f64>,
    theta: Vec<f64>,
    out: ControlOutput,
    /// The time and reference of the last stage of a continuous-time `rk4` step.
    reference_at_end: Option<(f64, ReferenceValue)>,
    jacobian: Vec<f64>,
    correction: Vec<f64>,
}

impl Stages {
    fn new(n: usize, scheme: Scheme) -> Stages {
        let size = if scheme == Scheme::Rk4 { n } else { 0 };
        Stages {
            k: std::array::from_fn(|_| vec![0.0; size]),
            k_theta: std::array::from_fn(|_| vec![0.0; size]),
            x: vec![0.0; size],
            theta: vec![0.0; size],
            out: ControlOutput::new(n),
            reference_at_end: None,
            jacobian: vec![0.0; n * n],
            correction: vec![0.0; n],
        }
    }

    /// The classical Runge–Kutta step of the drift with the controller's v, rho held and u
    /// re-evaluated at every stage from the stage's time and state (SPEC 6.2); x becomes
    /// x_k + dt/6 (k1 + 2 k2 + 2 k3 + k4). `drift` is f(t_k, x_k, u_k), which the loop has
    /// already evaluated: it is k1.
    #[allow(clippy::too_many_arguments)]
    fn sampled(
        &mut self,
        spec: &Spec,
        k: u64,
        t: f64,
        x: &mut [f64],
        drift: &[f64],
        held: &Held,
        env: &mut [f64],
    ) {
        let n = x.len();
        let dt = spec.dt;
        self.k[0].copy_from_slice(drift);
        // Stages 2 and 3 share t_k + dt/2, and kappa there.
        let mut kappa_middle = None;
        for stage in 1..4 {
            let (step, at) = stage_step(stage, t, dt);
            for i in 0..n {
                self.x[i] = x[i] + step * self.k[stage - 1][i];
            }
            env[0] = at;
            env[1..=n].copy_from_slice(&self.x);
            let u = if stage == 3 {
                spec.actuator.output(held.v, held.rho, at, Some(k + 1), env)
            } else {
                spec.actuator
                    .output_with(held.v, held.rho, at, env, |fault| {
                        *kappa_middle.get_or_insert_with(|| fault.kappa_middle(k, env))
                    })
            };
            let (_, after) = self.k.split_at_mut(stage);
            spec.plant.drift(at, &self.x, u, env, &mut after[0]);
        }
        for i in 0..n {
            x[i] +=
                dt / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
    }

    /// The classical Runge–Kutta step of (x, theta) with the law in the right-hand side
    /// (`control_dt = 0`, SPEC 6.1): at every stage the law is evaluated from the stage's
    /// time, x and theta, rho is advanced by the exact update from v(t_k) to the stage's v
    /// (without moving the committed state), and u follows from the fault model. Stage 1 is
    /// the law already evaluated at t_k, with `drift` = f(t_k, x_k, u_k) as the loop
    /// evaluated it. A stage whose error meets its barrier ends the step with that time and
    /// crossing.
    ///
    /// The last stage evaluates the law into `out`, which the next step's control instant
    /// overwrites anyway: the sums of the network axes whose inputs have not changed since
    /// (the reference, when t_k + dt is t_{k+1} to the bit) are then kept.
    #[allow(clippy::too_many_arguments)]
    fn continuous(
        &mut self,
        spec: &Spec,
        k: u64,
        t: f64,
        x: &mut [f64],
        theta: &mut [f64],
        drift: &[f64],
        out: &mut ControlOutput,
        held: Held,
        env: &mut [f64],
    ) -> Result<(), (f64, BarrierCrossed)> {
        let n = x.len();
        let dt = spec.dt;
        let half = 0.5 * dt;
        self.k[0].copy_from_slice(drift);
        self.k_theta[0].copy_from_slice(&out.theta_dot);
        // Stages 2 and 3 share t_k + dt/2: the reference there, and kappa.
        let reference_middle = spec.reference.at(t + half);
        let mut kappa_middle = None;
        for stage in 1..4 {
            let (step, at) = stage_step(stage, t, dt);
            for i in 0..n {
                self.x[i] = x[i] + step * self.k[stage - 1][i];
                self.theta[i] = theta[i] + step * self.k_theta[stage - 1][i];
            }
            let reference = if stage == 3 {
                spec.reference.at(at)
            } else {
                reference_middle
            };
            let law = if stage == 3 {
                self.reference_at_end = Some((at, reference));
                &mut *out
            } else {
                &mut self.out
            };
            spec.controller
                .evaluate(&self.x, &self.theta, &reference, law)
                .map_err(|crossed| (at, crossed))?;
            let rho = spec.actuator.rho_towards(&held.state, law.v);
            env[0] = at;
            env[1..=n].copy_from_slice(&self.x);
            let u = if stage == 3 {
                spec.actuator.output(law.v, rho, at, Some(k + 1), env)
            } else {
                spec.actuator.output_with(law.v, rho, at, env, |fault| {
                    *kappa_middle.get_or_insert_with(|| fault.kappa_middle(k, env))
                })
            };
            let (_, after) = self.k.split_at_mut(stage);
            spec.plant.drift(at, &self.x, u, env, &mut after[0]);
            self.k_theta[stage].copy_from_slice(&law.theta_dot);
        }
        for i in 0..n {
            x[i] +=
                dt / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
            theta[i] += dt / 6.0
                * (self.k_theta[0][i]
                    + 2.0 * self.k_theta[1][i]
                    + 2.0 * self.k_theta[2][i]
                    + self.k_theta[3][i]);
        }
        Ok(())
    }
}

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
struct Metrics {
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
    max_blf: f64,
    /// The smallest control gain d f_n / d u seen, and its time.
    min_gain: Option<(f64, f64)>,
}

impl Metrics {
    fn new(spec: &Spec) -> Metrics {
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
            max_blf: 0.0,
            min_gain: None,
        }
    }

    /// Bookkeeping of a control instant: the settling band on z1 and the barrier
    /// Lyapunov function (SPEC 6.4).
    #[inline]
    fn control(&mut self, t: f64, out: &ControlOutput) {
        if out.z[0].abs() >= self.band {
            self.last_outside_band = Some(t);
        }
        self.max_blf = larger(self.max_blf, out.blf);
    }

    /// The control gain d f_n / d u at one step (SPEC 6.4).
    #[inline]
    fn control_gain(&mut self, t: f64, gain: f64) {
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
    fn step(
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
    fn sample(&mut self, error: f64, u: f64) {
        self.sum_sq_error += error * error;
        self.sum_abs_error += error.abs();
        self.sum_sq_u += u * u;
        self.samples += 1;
    }

    fn finish(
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
            v.duration = self.violation_steps as f64 * spec.dt;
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
