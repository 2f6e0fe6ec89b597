//! One step of each integration scheme of SPEC 6.2, from (t_k, x_k, theta_k) to t_{k+1},
//! given what the loop evaluated at t_k: Euler–Maruyama, Milstein, and the classical
//! Runge–Kutta step of the drift (with a sampled-data or a continuous-time controller)
//! plus the diffusion's increment.

// The stages index several equally long vectors by channel.
#![allow(clippy::needless_range_loop)]

use super::actuator::ActuatorState;
use super::controller::{BarrierCrossed, ControlOutput};
use super::plant::Dynamics;
use super::reference::{ReferenceValue, Walk};
use super::spec::Scheme;
use super::stepper::Values;
use super::validate::Spec;

/// What the loop evaluated at t_k = k dt that a step to t_{k+1} uses.
pub(super) struct Instant<'a> {
    pub(super) k: u64,
    pub(super) t: f64,
    /// f(t_k, x_k, u_k).
    pub(super) drift: &'a [f64],
    /// psi(t_k, x_k).
    pub(super) diffusion: &'a [f64],
    /// The Brownian increments over the step, scaled by the intensity; with one shared
    /// motion every entry is the same.
    pub(super) noise: &'a [f64],
    pub(super) shared: bool,
    /// v, rho and the actuator state at t_k.
    pub(super) held: Held,
}

impl Stages {
    /// x_{k+1} and theta_{k+1} from x_k, theta_k by the spec's scheme. `out` holds the law
    /// at t_k (its theta'); a continuous-time `rk4` step evaluates the law at its stages
    /// into it and fails with the time and crossing of a stage that meets its barrier.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn step<P: Dynamics>(
        &mut self,
        spec: &Spec,
        plant: &P,
        now: &Instant,
        x: &mut [f64],
        theta: &mut [f64],
        out: &mut ControlOutput,
        env: &mut [f64],
    ) -> Result<(), (f64, BarrierCrossed)> {
        match spec.numerics.scheme {
            Scheme::EulerMaruyama => {
                euler_maruyama(spec.dt, now, x, theta, &out.theta_dot);
                Ok(())
            }
            Scheme::Milstein => {
                self.milstein(spec, plant, now, x, theta, &out.theta_dot, env);
                Ok(())
            }
            Scheme::Rk4 => self.rk4(spec, plant, now, x, theta, out, env),
            // Step-size control has a loop of its own (`sim::adaptive`), which the stepper
            // chooses before it builds this one.
            Scheme::Dopri5 => unreachable!("dopri5 is stepped by sim::adaptive"),
        }
    }

    /// Milstein's scheme (SPEC 6.2): the Euler–Maruyama update plus the correction of
    /// [`Stages::milstein_correction`] from x_k.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn milstein<P: Dynamics>(
        &mut self,
        spec: &Spec,
        plant: &P,
        now: &Instant,
        x: &mut [f64],
        theta: &mut [f64],
        theta_dot: &[f64],
        env: &mut [f64],
    ) {
        self.milstein_correction(spec, plant, now, x, env);
        euler_maruyama(spec.dt, now, x, theta, theta_dot);
        for (xi, correction) in x.iter_mut().zip(&self.correction) {
            *xi += correction;
        }
    }

    /// Milstein's correction (SPEC 6.2) into `self.correction`: with one shared Brownian
    /// motion (commutative noise) 1/2 sum_{j<=i} (d psi_i/d x_j) psi_j (dW^2 - q^2 dt);
    /// with independent channels (validation made the diffusion diagonal)
    /// 1/2 (d psi_i/d x_i) psi_i (dW_i^2 - q^2 dt). dW are the increments scaled by the
    /// intensity q, so q^2 dt is their variance.
    #[inline]
    fn milstein_correction<P: Dynamics>(
        &mut self,
        spec: &Spec,
        plant: &P,
        now: &Instant,
        x: &[f64],
        env: &mut [f64],
    ) {
        let n = x.len();
        let variance = spec.intensity * spec.intensity * spec.dt;
        let (psi, dw) = (now.diffusion, now.noise);
        plant.diffusion_jacobian(now.t, x, env, &mut self.jacobian);
        for i in 0..n {
            let row = &self.jacobian[i * n..i * n + n];
            self.correction[i] = if now.shared {
                let sum: f64 = (0..=i).map(|j| row[j] * psi[j]).sum();
                0.5 * sum * (dw[0] * dw[0] - variance)
            } else {
                0.5 * row[i] * psi[i] * (dw[i] * dw[i] - variance)
            };
        }
    }

    /// The classical Runge–Kutta step of the drift (SPEC 6.2), with the sampled-data
    /// controller's v, rho held or the continuous-time law at every stage, then theta by
    /// the rate at t_k (sampled) and x by the diffusion's increment psi(t_k, x_k) dW.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rk4<P: Dynamics>(
        &mut self,
        spec: &Spec,
        plant: &P,
        now: &Instant,
        x: &mut [f64],
        theta: &mut [f64],
        out: &mut ControlOutput,
        env: &mut [f64],
    ) -> Result<(), (f64, BarrierCrossed)> {
        let (k, t) = (now.k, now.t);
        if spec.numerics.control == super::numerics::Control::Continuous {
            self.continuous(spec, plant, k, t, x, theta, now.drift, out, now.held, env)?;
        } else {
            self.sampled(spec, plant, k, t, x, now.drift, &now.held, env);
            for (theta, rate) in theta.iter_mut().zip(&out.theta_dot) {
                *theta += rate * spec.dt;
            }
        }
        for (xi, (psi, dw)) in x.iter_mut().zip(now.diffusion.iter().zip(now.noise)) {
            *xi += psi * dw;
        }
        Ok(())
    }
}

/// The Euler–Maruyama update x += f dt + psi dW, theta += theta' dt (the v1 loop's).
#[inline(always)]
fn euler_maruyama(dt: f64, now: &Instant, x: &mut [f64], theta: &mut [f64], theta_dot: &[f64]) {
    let n = x.len();
    // Equal lengths up front, so that the update needs no bounds checks.
    let (x, theta) = (&mut x[..n], &mut theta[..n]);
    let (f, psi, dw) = (&now.drift[..n], &now.diffusion[..n], &now.noise[..n]);
    let theta_dot = &theta_dot[..n];
    for i in 0..n {
        x[i] += f[i] * dt + psi[i] * dw[i];
        theta[i] += theta_dot[i] * dt;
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
pub(super) struct Held {
    pub(super) v: f64,
    pub(super) rho: f64,
    pub(super) state: ActuatorState,
}

/// kappa(t_k + dt/2) of step k from the middle table, or (direct) its expression at
/// `env` = `[t_k + dt/2, ..]`.
#[inline(always)]
fn kappa_middle(values: Values, fault: &super::actuator::Fault, k: u64, env: &[f64]) -> f64 {
    match values {
        Values::Walked => fault.kappa_middle(k, env),
        Values::Direct => fault.effectiveness.eval(env),
    }
}

/// kappa at the last stage of step k by its expression, where the tabulated run reads it:
/// at (k + 1) dt, the time of its table entry, when the run has tables, and at the stage's
/// own t_k + dt otherwise (kappa depends on t alone).
#[inline(always)]
fn kappa_next(fault: &super::actuator::Fault, k: u64, dt: f64, at: f64) -> f64 {
    let t = if fault.tables.grid().is_some() {
        (k + 1) as f64 * dt
    } else {
        at
    };
    fault.effectiveness.eval(&[t])
}

/// Scratch of the multi-stage schemes.
pub(super) struct Stages {
    k: [Vec<f64>; 4],
    k_theta: [Vec<f64>; 4],
    x: Vec<f64>,
    theta: Vec<f64>,
    out: ControlOutput,
    /// The time and reference of the last stage of a continuous-time `rk4` step.
    pub(super) reference_at_end: Option<(f64, ReferenceValue)>,
    jacobian: Vec<f64>,
    correction: Vec<f64>,
    values: Values,
    /// The reference at the control instants, and at the middle stages' t_k + dt/2.
    walk: Walk,
    walk_middle: Walk,
}

impl Stages {
    pub(super) fn new(spec: &Spec, values: Values, control_every: u64) -> Stages {
        let (n, scheme) = (spec.n, spec.numerics.scheme);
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
            values,
            walk: Walk::new(&spec.reference, control_every as f64 * spec.dt),
            walk_middle: Walk::new(&spec.reference, spec.dt),
        }
    }

    /// The reference at control instant j (step j m), time t.
    #[inline(always)]
    pub(super) fn reference(&mut self, j: u64, t: f64, spec: &Spec) -> ReferenceValue {
        match self.values {
            Values::Walked => self.walk.at(j, t),
            Values::Direct => spec.reference.at(t),
        }
    }

    /// The step whose kappa(t_k) the fault's table holds, when the run reads the tables.
    #[inline(always)]
    pub(super) fn table_step(&self, k: u64) -> Option<u64> {
        match self.values {
            Values::Walked => Some(k),
            Values::Direct => None,
        }
    }

    /// The classical Runge–Kutta step of the drift with the controller's v, rho held and u
    /// re-evaluated at every stage from the stage's time and state (SPEC 6.2); x becomes
    /// x_k + dt/6 (k1 + 2 k2 + 2 k3 + k4). `drift` is f(t_k, x_k, u_k), which the loop has
    /// already evaluated: it is k1.
    #[allow(clippy::too_many_arguments)]
    fn sampled<P: Dynamics>(
        &mut self,
        spec: &Spec,
        plant: &P,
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
        let (mut kappa_middle_value, values) = (None, self.values);
        for stage in 1..4 {
            let (step, at) = stage_step(stage, t, dt);
            for i in 0..n {
                self.x[i] = x[i] + step * self.k[stage - 1][i];
            }
            env[0] = at;
            // A loop, not copy_from_slice: for two or three states the call to memcpy
            // costs more than the copy (and a zip, not indexing: no bounds checks).
            for (slot, &xi) in env[1..].iter_mut().zip(&self.x) {
                *slot = xi;
            }
            let u = if stage == 3 {
                match values {
                    Values::Walked => spec.actuator.output(held.v, held.rho, at, Some(k + 1), env),
                    Values::Direct => {
                        spec.actuator
                            .output_with(held.v, held.rho, at, env, |fault| {
                                kappa_next(fault, k, dt, at)
                            })
                    }
                }
            } else {
                spec.actuator
                    .output_with(held.v, held.rho, at, env, |fault| {
                        *kappa_middle_value
                            .get_or_insert_with(|| kappa_middle(values, fault, k, env))
                    })
            };
            let (_, after) = self.k.split_at_mut(stage);
            plant.drift(at, &self.x, u, env, &mut after[0]);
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
    fn continuous<P: Dynamics>(
        &mut self,
        spec: &Spec,
        plant: &P,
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
        let values = self.values;
        let reference_middle = match self.values {
            Values::Walked => self.walk_middle.at(k, t + half),
            Values::Direct => spec.reference.at(t + half),
        };
        let mut kappa_middle_value = None;
        for stage in 1..4 {
            let (step, at) = stage_step(stage, t, dt);
            for i in 0..n {
                self.x[i] = x[i] + step * self.k[stage - 1][i];
                self.theta[i] = theta[i] + step * self.k_theta[stage - 1][i];
            }
            let reference = if stage == 3 {
                // The next control instant's (continuous: every step is one).
                self.reference(k + 1, at, spec)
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
            for (slot, &xi) in env[1..].iter_mut().zip(&self.x) {
                *slot = xi;
            }
            let u = if stage == 3 {
                match values {
                    Values::Walked => spec.actuator.output(law.v, rho, at, Some(k + 1), env),
                    Values::Direct => spec
                        .actuator
                        .output_with(law.v, rho, at, env, |fault| kappa_next(fault, k, dt, at)),
                }
            } else {
                spec.actuator.output_with(law.v, rho, at, env, |fault| {
                    *kappa_middle_value.get_or_insert_with(|| kappa_middle(values, fault, k, env))
                })
            };
            let (_, after) = self.k.split_at_mut(stage);
            plant.drift(at, &self.x, u, env, &mut after[0]);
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
