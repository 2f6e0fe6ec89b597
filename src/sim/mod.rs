//! The paper's closed loop (SPEC 2): plant, reference, RBF networks, actuator, controller,
//! stepper, metrics, spec validation and presets.
//!
//! This module knows nothing of async, HTTP or storage. It takes a validated [`Spec`],
//! steps it deterministically for its seed, and reports samples to an [`Observer`].

pub mod actuator;
mod adaptive;
pub mod batch;
pub mod brownian;
pub mod controller;
pub mod design;
mod dopri5;
pub mod expr;
pub mod math;
pub mod members;
mod metrics;
pub mod numerics;
pub mod plant;
pub mod presets;
pub mod rbf;
pub mod reference;
pub mod result;
mod schemes;
pub mod spec;
pub mod stepper;
mod turns;
pub mod validate;

pub use batch::simulate_seeds;
pub use members::BASE;
pub use result::{column_names, EndedAt, StateViolation, Status, Summary, Warning};
pub use spec::SpecInput;
pub use stepper::{member_seed, simulate, simulate_direct, Flow, Observer, Outcome, Recorder};
pub use validate::{
    apply_set, parse_document, prepare, prepare_with, resolve_request, validate, validate_with,
    Cancel, Limits, Problem, Resolved, Spec,
};

#[cfg(test)]
mod adaptive_tests;
#[cfg(test)]
mod baseline_tests;
#[cfg(test)]
mod batch_tests;
#[cfg(test)]
mod digests;
#[cfg(test)]
mod path_tests;
#[cfg(test)]
mod tests;
