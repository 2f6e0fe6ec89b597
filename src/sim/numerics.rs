//! The numerical set-up of a run (SPEC 6.1–6.3): the integration scheme, the control
//! timing (sampled-data or continuous-time), the layout of the Brownian path, the
//! settling dwell, and the step-size levels of a convergence study.
//!
//! Validation (`validate::numerics`) checks the fields and builds [`Numerics`];
//! `validate::levels` derives the spec of each level of a convergence study.

use std::sync::Arc;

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
    /// The relative and absolute tolerance of `dopri5`'s step-size control (SPEC 6.2);
    /// the defaults, unused, under the fixed-step schemes.
    pub rtol: f64,
    pub atol: f64,
}
