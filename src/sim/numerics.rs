//! The numerical set-up of a run (SPEC 6.1–6.3): the integration scheme, the control
//! timing (sampled-data or continuous-time), the layout of the Brownian path, the
//! settling dwell, and the step-size levels of a convergence study.
//!
//! Validation (`validate::numerics`) checks the fields and builds [`Numerics`];
//! `validate::levels` derives the spec of each level of a convergence study.

use std::sync::Arc;

use super::actuator::Fault;
use super::plant::PlantDerivatives;
use super::spec::Scheme;

/// The most step-size halvings of a convergence study.
pub const MAX_CONVERGENCE_LEVELS: u32 = 8;

/// When the controller computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// At every `every`-th integration step (m = control_dt / dt = 2^k), held in between.
    Sampled { every: u64 },
    /// Part of the right-hand side: at every step, and at every stage of `rk4`.
    Continuous,
}

/// The numerical set-up of a checked spec.
#[derive(Debug, Clone)]
pub struct Numerics {
    pub scheme: Scheme,
    pub control: Control,
    /// The control period [s]; 0 for a continuous-time controller.
    pub control_dt: f64,
    /// Length [s] of the intervals whose increments come from the member's stream.
    pub path_interval: f64,
    /// Bisections of each path interval: 2^path_levels integration steps per interval.
    pub path_levels: u32,
    /// |z1| must stay in the band this long [s] at the end for a run to count as settled.
    pub settling_dwell: f64,
    /// The halvings of a convergence study, if the spec asks for one.
    pub convergence_levels: Option<u32>,
    /// Symbolic derivatives of a custom plant (control gain, Milstein's Jacobian).
    pub derivatives: Arc<PlantDerivatives>,
}

/// kappa(t_k) for k = 0..=steps at step dt (NaN before the onset), as the stepper reads it.
pub fn kappa_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    // kappa depends on t alone (slot 0 of the environment).
    let mut env = [0.0f64; 1];
    (0..=steps)
        .map(|k| {
            let t = k as f64 * dt;
            if t < fault.onset {
                return f64::NAN;
            }
            env[0] = t;
            fault.effectiveness.eval(&env)
        })
        .collect()
}

/// kappa(t_k + dt/2) for k = 0..steps (NaN before the onset): the middle stages of `rk4`,
/// whose time is k dt + 0.5 dt, computed as the stepper computes it.
pub fn kappa_middle_table(fault: &Fault, dt: f64, steps: u64) -> Arc<[f64]> {
    // kappa depends on t alone (slot 0 of the environment).
    let mut env = [0.0f64; 1];
    let half = 0.5 * dt;
    (0..steps)
        .map(|k| {
            let t = k as f64 * dt + half;
            if t < fault.onset {
                return f64::NAN;
            }
            env[0] = t;
            fault.effectiveness.eval(&env)
        })
        .collect()
}
