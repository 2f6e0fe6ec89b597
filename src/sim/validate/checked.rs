//! The checked [`Spec`] that validation produces, the service [`Limits`] it checks against,
//! and the constants that bound a spec.

use crate::sim::actuator::Actuator;
use crate::sim::controller::Controller;
use crate::sim::plant::Plant;
use crate::sim::reference::Reference;
use crate::sim::result::Warning;
use crate::sim::spec::{NoiseChannels, OnStateViolation, SpecInput};

/// Limits on what one run may ask for. The service sets them from its configuration; the
/// command line uses the defaults.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Steps per run, N = t_end / dt.
    pub max_steps: u64,
    /// Recorded samples per run.
    pub max_samples: u64,
    /// Nodes of one network.
    pub max_nodes: u64,
    /// Characters of one expression.
    pub max_expression_len: usize,
    /// Members of one ensemble.
    pub max_runs: usize,
    /// Variants of one comparison.
    pub max_variants: usize,
    /// Cost of one job in member-steps ([`super::cost`]): points x variants x levels x
    /// (members + fault tables) x time points.
    pub max_job_steps: u64,
    /// Bytes of one job's stored trajectory: samples x columns x 8.
    pub max_job_bytes: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_steps: 20_000_000,
            max_samples: 200_001,
            max_nodes: 1_000_000,
            max_expression_len: 1000,
            max_runs: 10_000,
            max_variants: 8,
            max_job_steps: 10_000_000_000,
            max_job_bytes: 32 * 1024 * 1024,
        }
    }
}

/// Runs of up to this many steps tabulate the fault effectiveness kappa(t_k).
pub const KAPPA_TABLE_STEPS: u64 = 2_000_000;

/// The largest plant order.
pub const MAX_ORDER: usize = 8;
/// The largest number of inputs of one network.
pub const MAX_NETWORK_INPUTS: usize = crate::sim::controller::MAX_INPUTS;

/// A spec that passed every check, with its parts compiled for the stepper.
#[derive(Debug, Clone)]
pub struct Spec {
    /// The spec as resolved (presets and overrides applied, defaults filled in).
    pub input: SpecInput,
    pub n: usize,
    pub plant: Plant,
    pub reference: Reference,
    pub kc: Option<Vec<f64>>,
    pub controller: Controller,
    pub theta0: Vec<f64>,
    pub actuator: Actuator,
    pub intensity: f64,
    pub seed: u64,
    pub channels: NoiseChannels,
    pub t_end: f64,
    pub dt: f64,
    /// N = round(t_end / dt).
    pub steps: u64,
    /// Record a sample every this many steps.
    pub sample_every: u64,
    pub sample_dt: f64,
    pub x0: Vec<f64>,
    pub on_state_violation: OnStateViolation,
    pub settling_band: f64,
    pub warnings: Vec<Warning>,
    /// Compared variants (name, checked spec), when the spec has `compare`.
    pub variants: Vec<(String, Spec)>,
    /// Scheme, control timing, Brownian path and convergence levels (SPEC 6.1–6.3).
    pub numerics: crate::sim::numerics::Numerics,
    /// The job's cost in member-steps ([`super::cost`]): what the job cost limit and a
    /// workspace's `max_steps_per_job` are checked against, a study's points included.
    pub cost: u64,
    /// A member of an ensemble or study ([`crate::study::member_spec`]), run alone: its
    /// run goes through the batched loop when that supports the spec (SPEC 6.1), so that it
    /// is the bits of the same member in a batch. False for a spec as validated (a single
    /// run: the scalar loop).
    pub member: bool,
}

impl Spec {
    /// Number of samples a full run records.
    pub fn sample_count(&self) -> u64 {
        self.steps / self.sample_every + 1
    }

    /// The same spec with another noise seed (ensemble members; [`Spec::member`] as it is).
    pub fn with_seed(&self, seed: u64) -> Spec {
        let mut spec = self.clone();
        spec.seed = seed;
        spec.input.noise.seed = seed;
        spec
    }
}
