//! The closed loop stepped in the order of SPEC 2.5 and 6.1 (a sampled-data or
//! continuous-time controller; Euler–Maruyama, Milstein or Runge–Kutta, SPEC 6.2) on the
//! run's Brownian path, reporting samples to an [`Observer`] that can stop the run.

use super::actuator::ActuatorState;
use super::adaptive;
use super::brownian::BrownianPath;
use super::controller::{BarrierCrossed, ControlOutput};
use super::metrics::Metrics;
use super::numerics::Control;
use super::plant::{self, Arm, Dynamics, Example1, Expressions, Plant};
use super::reference::ReferenceValue;
use super::result::{EndedAt, Status, Summary};
use super::schemes::{Held, Instant, Stages};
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
/// except that the reference and the fault effectiveness come from their walks on the
/// grid (SPEC 6.1): v1 results are reproduced to a relative 1e-12, and bit for bit by
/// [`simulate_direct`].
///
/// A member of an ensemble run alone ([`Spec::member`], `study::member_spec`) of the batched
/// loop's configurations (SPEC 6.1, [`super::batch::supports`]) runs there, in a batch of its
/// own: with the own functions of `sim::math` for the transcendental work, so that it is the
/// bits of the same member in any batch. A single run runs the scalar loop (the platform's
/// functions), which differs from the member with its seed in the last bits only.
pub fn simulate(spec: &Spec, observer: &mut impl Observer) -> Outcome {
    if spec.member && super::batch::supports(spec) {
        return super::batch::simulate_alone(spec, observer);
    }
    simulate_with(spec, observer, Values::Walked)
}

/// [`simulate`] by the scalar loop whatever the spec, a member too (the platform's
/// functions, the values of t alone walked): the batched loop is tested against it.
#[cfg(test)]
pub(super) fn simulate_scalar(spec: &Spec, observer: &mut impl Observer) -> Outcome {
    simulate_with(spec, observer, Values::Walked)
}

/// [`simulate`] with every value of t alone from its formula at its own instant: the
/// reference by [`super::reference::Reference::at`] and the fault effectiveness by its
/// expression, as every run computed them before the walks and recurrences of SPEC 6.1.
/// The digests of `sim::digests` are this path's, and [`simulate`] is tested against it.
pub fn simulate_direct(spec: &Spec, observer: &mut impl Observer) -> Outcome {
    simulate_with(spec, observer, Values::Direct)
}

/// How a run gets the values that depend on t alone (the reference, kappa).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Values {
    /// On the step grid by recurrence (the reference's walk, kappa's tables).
    Walked,
    /// From the formula at every instant.
    Direct,
}

fn simulate_with(spec: &Spec, observer: &mut impl Observer, values: Values) -> Outcome {
    if spec.numerics.scheme == Scheme::Dopri5 {
        // Step-size control has no grid: its values of t are their formulas' (SPEC 6.2).
        return match &spec.plant {
            Plant::Example1 => adaptive::run(spec, &Example1, observer),
            Plant::Manipulator {
                mass,
                length,
                gravity,
                damping,
            } => adaptive::run(
                spec,
                &Arm::new(*mass, *length, *gravity, *damping),
                observer,
            ),
            Plant::Custom { drift, diffusion } => {
                let plant = Expressions {
                    drift,
                    diffusion,
                    derivatives: &spec.numerics.derivatives,
                };
                adaptive::run(spec, &plant, observer)
            }
        };
    }
    match &spec.plant {
        Plant::Example1 => run(spec, &Example1, observer, values),
        Plant::Manipulator {
            mass,
            length,
            gravity,
            damping,
        } => run(
            spec,
            &Arm::new(*mass, *length, *gravity, *damping),
            observer,
            values,
        ),
        Plant::Custom { drift, diffusion } => {
            let plant = Expressions {
                drift,
                diffusion,
                derivatives: &spec.numerics.derivatives,
            };
            run(spec, &plant, observer, values)
        }
    }
}

/// [`simulate`] for one kind of plant.
fn run<P: Dynamics>(
    spec: &Spec,
    plant: &P,
    observer: &mut impl Observer,
    values: Values,
) -> Outcome {
    let started = std::time::Instant::now();
    let mut run = Loop::new(spec, plant, values);
    let mut steps_taken = 0u64;
    let mut ended = None;
    for k in 0..=spec.steps {
        steps_taken = k + 1;
        if let Err(end) = run.step(k, observer) {
            steps_taken = end.steps.unwrap_or(steps_taken);
            ended = Some(end.at);
            break;
        }
    }
    let status = ended.as_ref().map_or(Status::Completed, |end| end.reason);
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let summary = run
        .metrics
        .finish(spec, status, ended, steps_taken, wall_ms);
    Outcome {
        status,
        summary,
        final_state: run.x,
    }
}

/// How a run ended before t_end.
struct End {
    at: EndedAt,
    /// The steps taken, when the step that ended the run was taken (divergence).
    steps: Option<u64>,
}

impl End {
    fn at(at: EndedAt) -> End {
        End { at, steps: None }
    }
}

/// The closed loop between two steps: its state, the scratch of its evaluations, and the
/// countdowns to the next control instant, sample and observer check.
struct Loop<'a, P> {
    spec: &'a Spec,
    plant: &'a P,
    control_every: u64,
    path: BrownianPath,
    substeps: u64,
    shared: bool,
    x: Vec<f64>,
    theta: Vec<f64>,
    state: ActuatorState,
    out: ControlOutput,
    /// rho at the last control instant, held until the next.
    rho: f64,
    /// The reference at the last control instant.
    reference: ReferenceValue,
    drift: Vec<f64>,
    diffusion: Vec<f64>,
    env: Vec<f64>,
    sample: Vec<f64>,
    noise: Vec<f64>,
    stages: Stages,
    metrics: Metrics,
    until_sample: u64,
    until_check: u64,
    until_control: u64,
    substep: u64,
}

impl<'a, P: Dynamics> Loop<'a, P> {
    fn new(spec: &'a Spec, plant: &'a P, values: Values) -> Self {
        let n = spec.n;
        let numerics = &spec.numerics;
        let control_every = match numerics.control {
            Control::Sampled { every } => every,
            Control::Continuous => 1,
        };
        let path = BrownianPath::new(
            spec.seed,
            spec.channels,
            n,
            numerics.path_interval,
            numerics.path_levels,
            spec.intensity,
        );
        Loop {
            spec,
            plant,
            control_every,
            substeps: path.substeps() as u64,
            shared: path.motions() == 1,
            path,
            x: spec.x0.clone(),
            theta: spec.theta0.clone(),
            state: spec.actuator.initial_state(),
            out: ControlOutput::new(n),
            rho: 0.0,
            reference: spec.reference.at(0.0),
            drift: vec![0.0; n],
            diffusion: vec![0.0; n],
            env: vec![0.0; n + 2],
            sample: vec![0.0; 4 * n + 5],
            noise: vec![0.0; n],
            stages: Stages::new(spec, values, control_every),
            metrics: Metrics::new(spec),
            until_sample: 0,
            until_check: CHECK_EVERY,
            until_control: 0,
            substep: 0,
        }
    }

    /// Step k of [`simulate`]'s order: the law at a control instant, the actuator and the
    /// plant at t_k, a sample, and (unless k = N) the step to t_{k+1}.
    #[inline(always)]
    fn step(&mut self, k: u64, observer: &mut impl Observer) -> Result<(), End> {
        let t = k as f64 * self.spec.dt;
        let control_instant = self.control(k, t)?;
        let u = self.actuate(k, t, control_instant)?;
        self.record(t, u, control_instant, observer)?;
        if k == self.spec.steps {
            return Ok(());
        }
        self.advance(k, t, observer)
    }

    /// Step 1, at a control instant: reference, error coordinates and the law at t_k, then the
    /// hysteresis from the previous v to this one. Returns whether t_k is one.
    #[inline(always)]
    fn control(&mut self, k: u64, t: f64) -> Result<bool, End> {
        let control_instant = self.until_control == 0;
        self.until_control = if control_instant {
            self.control_every - 1
        } else {
            self.until_control - 1
        };
        if control_instant {
            let spec = self.spec;
            // The last stage of a continuous-time rk4 step ends at t_k + dt, which is
            // often t_{k+1} to the bit: its reference is then this one.
            self.reference = match self.stages.reference_at_end.take() {
                Some((end, value)) if end.to_bits() == t.to_bits() => value,
                _ => self.stages.reference(k / self.control_every, t, spec),
            };
            let law =
                spec.controller
                    .evaluate(&self.x, &self.theta, &self.reference, &mut self.out);
            if let Err(crossed) = law {
                self.metrics.crossed(&crossed);
                return Err(End::at(barrier_end(t, &crossed)));
            }
            self.rho = spec.actuator.advance(&mut self.state, self.out.v);
            self.metrics.control(t, &self.out);
        }
        Ok(control_instant)
    }

    /// Step 2: u_k by the fault model at t_k, x_k with the held rho; the plant there with its
    /// control gain (watched at every step; the drift and diffusion serve the step to
    /// t_{k+1}); the state constraints.
    #[inline(always)]
    fn actuate(&mut self, k: u64, t: f64, control_instant: bool) -> Result<f64, End> {
        let spec = self.spec;
        let n = spec.n;
        if spec.actuator.reads_env(t) {
            self.env[0] = t;
            // A loop, not copy_from_slice: for two or three states the call to memcpy
            // costs more than the copy.
            for (slot, &xi) in self.env[1..=n].iter_mut().zip(&self.x) {
                *slot = xi;
            }
        }
        let u = spec.actuator.output(
            self.out.v,
            self.rho,
            t,
            self.stages.table_step(k),
            &self.env,
        );
        if !u.is_finite() || !self.out.v.is_finite() {
            return Err(End::at(EndedAt::without_channel(t, Status::Diverged)));
        }
        if let Some(gain) = plant::evaluate(
            self.plant,
            t,
            &self.x,
            u,
            self.metrics.least_gain(),
            &mut self.env,
            &mut self.drift,
            &mut self.diffusion,
        ) {
            self.metrics.control_gain(t, gain);
        }
        let violation = self.metrics.step(t, &self.x, &self.out, control_instant);
        if let Some((channel, bound)) = violation {
            if spec.on_state_violation == OnStateViolation::Stop {
                return Err(End::at(EndedAt {
                    time: t,
                    reason: Status::StateViolation,
                    channel: Some(channel + 1),
                    value: Some(self.x[channel]),
                    bound: Some(bound),
                }));
            }
        }
        Ok(u)
    }

    /// Step 3: a sample when k is a multiple of sample_every (the countdown is at zero).
    #[inline(always)]
    fn record(
        &mut self,
        t: f64,
        u: f64,
        control_instant: bool,
        observer: &mut impl Observer,
    ) -> Result<(), End> {
        let record = self.until_sample == 0;
        self.until_sample = if record {
            self.spec.sample_every - 1
        } else {
            self.until_sample - 1
        };
        if !record {
            return Ok(());
        }
        let yd = if control_instant {
            self.reference.yd
        } else {
            self.spec.reference.at(t).yd
        };
        let sample = &mut self.sample;
        write_sample(sample, t, yd, &self.x, &self.out, &self.theta, self.rho, u);
        self.metrics.sample(self.x[0] - yd, u);
        if observer.sample(sample) == Flow::Stop {
            return Err(End::at(EndedAt::without_channel(t, Status::Cancelled)));
        }
        Ok(())
    }

    /// Step 4: the step to t_{k+1}: the observer's check, the Brownian increments, the scheme,
    /// and divergence.
    #[inline(always)]
    fn advance(&mut self, k: u64, t: f64, observer: &mut impl Observer) -> Result<(), End> {
        self.until_check -= 1;
        if self.until_check == 0 {
            self.until_check = CHECK_EVERY;
            if observer.check() == Flow::Stop {
                return Err(End::at(EndedAt::without_channel(t, Status::Cancelled)));
            }
        }
        if self.substep == 0 {
            self.path.advance();
        }
        let within = self.substep as usize;
        self.substep = if self.substep + 1 == self.substeps {
            0
        } else {
            self.substep + 1
        };
        if self.shared {
            self.noise.fill(self.path.increment(0, within));
        } else {
            for (channel, value) in self.noise.iter_mut().enumerate() {
                *value = self.path.increment(channel, within);
            }
        }
        let now = Instant {
            k,
            t,
            drift: &self.drift,
            diffusion: &self.diffusion,
            noise: &self.noise,
            shared: self.shared,
            held: Held {
                v: self.out.v,
                rho: self.rho,
                state: self.state,
            },
        };
        let stepped = self.stages.step(
            self.spec,
            self.plant,
            &now,
            &mut self.x,
            &mut self.theta,
            &mut self.out,
            &mut self.env,
        );
        if let Err((time, crossed)) = stepped {
            return Err(End::at(barrier_end(time, &crossed)));
        }
        self.diverged(k, t)
    }

    /// The run diverged in the step from t_k when some x_i or theta_i is not finite.
    #[inline(always)]
    fn diverged(&self, k: u64, t: f64) -> Result<(), End> {
        let (x, theta) = (&self.x, &self.theta);
        // v * 0 is +-0 for a finite v and NaN otherwise, so the sum is NaN exactly when
        // some x_i or theta_i is not finite: one branch a step instead of one a channel.
        let poisoned = x
            .iter()
            .zip(theta.iter())
            .fold(0.0, |sum, (xi, ti)| sum + xi * 0.0 + ti * 0.0);
        if !poisoned.is_nan() {
            return Ok(());
        }
        let Some(i) = (0..x.len()).find(|&i| !(x[i].is_finite() && theta[i].is_finite())) else {
            return Ok(());
        };
        Err(End {
            at: EndedAt {
                time: t + self.spec.dt,
                reason: Status::Diverged,
                channel: Some(i + 1),
                value: None,
                bound: None,
            },
            steps: Some(k + 2),
        })
    }
}

/// The end of a run whose law met its barrier (or a non-finite error) at `time`.
pub(super) fn barrier_end(time: f64, crossed: &BarrierCrossed) -> EndedAt {
    let finite = crossed.z.is_finite();
    EndedAt {
        time,
        reason: if finite {
            Status::BarrierCrossed
        } else {
            Status::Diverged
        },
        channel: Some(crossed.channel + 1),
        value: finite.then_some(crossed.z),
        bound: finite.then_some(crossed.kb),
    }
}

/// One recorded sample in the column order of `column_names` (SPEC 5.2): t, y_d, x, z,
/// alpha, theta, V, v, rho, u. The scalar loop and the batched one write it alike.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn write_sample(
    sample: &mut [f64],
    t: f64,
    yd: f64,
    x: &[f64],
    out: &ControlOutput,
    theta: &[f64],
    rho: f64,
    u: f64,
) {
    let n = x.len();
    sample[0] = t;
    sample[1] = yd;
    sample[2..2 + n].copy_from_slice(x);
    sample[2 + n..2 + 2 * n].copy_from_slice(&out.z);
    let mut at = 2 + 2 * n;
    sample[at..at + n - 1].copy_from_slice(&out.alpha);
    at += n - 1;
    sample[at..at + n].copy_from_slice(theta);
    at += n;
    sample[at] = out.blf;
    sample[at + 1] = out.v;
    sample[at + 2] = rho;
    sample[at + 3] = u;
}
