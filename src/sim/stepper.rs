//! The closed loop stepped by Euler–Maruyama in exactly the order of SPEC 2.5, reporting
//! samples to an [`Observer`] that can stop the run.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;

use super::controller::ControlOutput;
use super::result::{EndedAt, StateViolation, Status, Summary};
use super::spec::{NoiseChannels, OnStateViolation};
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
pub fn simulate(spec: &Spec, observer: &mut impl Observer) -> Outcome {
    let started = std::time::Instant::now();
    let n = spec.n;
    let dt = spec.dt;
    let sqrt_dt = dt.sqrt() * spec.intensity;
    let mut rng = Pcg64::seed_from_u64(spec.seed);

    let mut x = spec.x0.clone();
    let mut theta = spec.theta0.clone();
    let mut state = spec.actuator.initial_state();
    let mut out = ControlOutput::new(n);
    let mut drift = vec![0.0; n];
    let mut diffusion = vec![0.0; n];
    let mut env = vec![0.0; n + 2];
    let mut sample = vec![0.0; 4 * n + 4];
    let mut noise = vec![0.0; n];

    let mut metrics = Metrics::new(spec);
    let mut status = Status::Completed;
    let mut ended_at = None;
    let mut steps_taken = 0u64;
    let mut until_sample = 0u64;
    let mut until_check = CHECK_EVERY;

    for k in 0..=spec.steps {
        let t = k as f64 * dt;
        steps_taken = k + 1;
        // 1. Reference, error coordinates and the law at t_k.
        let reference = spec.reference.at(t);
        if let Err(crossed) = spec.controller.evaluate(&x, &theta, &reference, &mut out) {
            let finite = crossed.z.is_finite();
            let margin = &mut metrics.min_margin[crossed.channel];
            *margin = margin.min(crossed.kb - crossed.z.abs());
            status = if finite {
                Status::BarrierCrossed
            } else {
                Status::Diverged
            };
            ended_at = Some(EndedAt {
                time: t,
                reason: status,
                channel: Some(crossed.channel + 1),
                value: finite.then_some(crossed.z),
                bound: finite.then_some(crossed.kb),
            });
            break;
        }
        // 2. Hysteresis from v_{k-1} to v_k, then the fault model at t_k, x_k.
        if spec.actuator.reads_env(t) {
            env[0] = t;
            env[1..=n].copy_from_slice(&x);
        }
        let (rho, u) = spec.actuator.apply(&mut state, out.v, k, t, &env);
        if !u.is_finite() || !out.v.is_finite() {
            status = Status::Diverged;
            ended_at = Some(EndedAt::without_channel(t, status));
            break;
        }
        if let Some(violation) = metrics.step(t, &x, &out) {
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
            sample[0] = t;
            sample[1] = reference.yd;
            sample[2..2 + n].copy_from_slice(&x);
            sample[2 + n..2 + 2 * n].copy_from_slice(&out.z);
            let mut at = 2 + 2 * n;
            sample[at..at + n - 1].copy_from_slice(&out.alpha);
            at += n - 1;
            sample[at..at + n].copy_from_slice(&theta);
            at += n;
            sample[at] = out.v;
            sample[at + 1] = rho;
            sample[at + 2] = u;
            metrics.sample(x[0] - reference.yd, u);
            if observer.sample(&sample) == Flow::Stop {
                status = Status::Cancelled;
                ended_at = Some(EndedAt::without_channel(t, status));
                break;
            }
        }
        // 4. Stop at t_end; otherwise one Euler–Maruyama step.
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
        match spec.channels {
            NoiseChannels::Shared => {
                let dw: f64 = StandardNormal.sample(&mut rng);
                noise.fill(dw * sqrt_dt);
            }
            NoiseChannels::Independent => {
                for value in noise.iter_mut() {
                    let dw: f64 = StandardNormal.sample(&mut rng);
                    *value = dw * sqrt_dt;
                }
            }
        }
        spec.plant
            .evaluate(t, &x, u, &mut env, &mut drift, &mut diffusion);
        {
            // Equal lengths up front, so that the update needs no bounds checks.
            let (x, theta) = (&mut x[..n], &mut theta[..n]);
            let (f, psi, dw) = (&drift[..n], &diffusion[..n], &noise[..n]);
            let theta_dot = &out.theta_dot[..n];
            for i in 0..n {
                x[i] += f[i] * dt + psi[i] * dw[i];
                theta[i] += theta_dot[i] * dt;
            }
        }
        let bad = (0..n).find(|&i| !(x[i].is_finite() && theta[i].is_finite()));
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
    Outcome { status, summary }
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
    /// Time of the last step with |z1| >= band, if any.
    last_outside_band: Option<f64>,
    violation: Option<StateViolation>,
    violation_steps: u64,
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
        }
    }

    /// Per-step bookkeeping; returns the first violated channel and its bound, if any.
    #[inline]
    fn step(&mut self, t: f64, x: &[f64], out: &ControlOutput) -> Option<(usize, f64)> {
        let n = x.len();
        // Equal lengths up front, so that the loop below needs no bounds checks.
        let (max_z, max_x, min_margin) = (
            &mut self.max_abs_z[..n],
            &mut self.max_abs_x[..n],
            &mut self.min_margin[..n],
        );
        let (z, margin) = (&out.z[..n], &out.margin[..n]);
        // The running extremes are never NaN (they start at 0 and infinity and only take
        // values that compare), so these comparisons are f64::max and f64::min exactly:
        // a NaN value leaves the extreme as it was, and a tie keeps it.
        for i in 0..n {
            max_z[i] = larger(max_z[i], z[i].abs());
            max_x[i] = larger(max_x[i], x[i].abs());
            min_margin[i] = smaller(min_margin[i], margin[i]);
        }
        for (max, alpha) in self.max_abs_alpha.iter_mut().zip(&out.alpha) {
            *max = larger(*max, alpha.abs());
        }
        if z[0].abs() >= self.band {
            self.last_outside_band = Some(t);
        }
        let kc = self.kc.as_deref()?;
        let i = x.iter().zip(kc).position(|(xi, kci)| xi.abs() >= *kci)?;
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
        let settling_time = match (status, self.last_outside_band) {
            (Status::Completed, None) => Some(0.0),
            (Status::Completed, Some(t)) if t < spec.t_end - 0.5 * spec.dt => Some(t + spec.dt),
            _ => None,
        };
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
            state_violation: violation,
            steps,
            samples: self.samples,
            wall_ms,
            warnings: spec.warnings.clone(),
            ended_at,
        }
    }
}
