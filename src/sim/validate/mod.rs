//! Turning what arrives into a checked [`Spec`]: preset resolution, merge patches,
//! `--set` overrides, deserialisation with field paths, and one validation pass that
//! collects every problem (SPEC 2.7, 5.1). Nothing after this module re-checks a spec.
//!
//! [`validate`] is the one entry point. It calls one check per part of the spec, in a fixed
//! order; each check takes its part of the input (and n, the limits, the `Checker`),
//! reports problems with their field paths, and returns what it compiled. The checks that
//! need the whole spec to be sound (the fault effectiveness, feasibility at t = 0, the variants)
//! run only when nothing has been found before them.

mod actuator;
mod checked;
mod controller;
pub mod cost;
mod deserialise;
mod feasibility;
mod levels;
mod numerics;
mod plant;
mod problems;
mod resolve;
pub mod sweep;
mod timing;
mod tune;
mod variants;

pub use checked::{Limits, Spec, KAPPA_TABLE_STEPS, MAX_NETWORK_INPUTS, MAX_ORDER};
pub use deserialise::deserialisation_problem;
pub use problems::{short, Cancel, Expected, Problem, CANCELLED};
pub use resolve::{apply_set, parse_document, prepare, prepare_with, resolve_request, Resolved};

use super::actuator::Actuator;
use super::spec::SpecInput;
use problems::Checker;

/// Validates a deserialised spec and compiles it. Every problem is reported with its path.
pub fn validate(input: SpecInput, limits: &Limits) -> Result<Spec, Vec<Problem>> {
    validate_with(input, limits, &Cancel::default())
}

/// [`validate`], stopped early (with a problem) once `cancel` is set.
pub fn validate_with(
    input: SpecInput,
    limits: &Limits,
    cancel: &Cancel,
) -> Result<Spec, Vec<Problem>> {
    validate_in(input, limits, Checker::with_cancel(cancel))
}

/// Validates `input` with `checker`: a new pass, or one inside another
/// ([`Checker::inner`]: a variant, a sweep's point).
fn validate_in(
    input: SpecInput,
    limits: &Limits,
    mut checker: Checker,
) -> Result<Spec, Vec<Problem>> {
    match check_spec(&input, limits, &mut checker) {
        Some(spec) if checker.is_clean() => Ok(spec),
        _ => Err(checker.into_problems()),
    }
}

/// Runs the part checks in order and assembles the [`Spec`]; `None` when a problem was found.
fn check_spec(input: &SpecInput, limits: &Limits, c: &mut Checker) -> Option<Spec> {
    // Every part is checked, so that one pass reports every problem; only an unknown plant
    // order stops the pass here, since the other parts are sized by n.
    let (n, plant) = plant::check_plant(&input.plant, limits, c)?;
    let reference = plant::check_reference(&input.reference, c);
    let kc = plant::check_constraints(input.constraints.as_ref(), n, c);
    let controller = controller::check_controller(&input.controller, n, limits, c);
    let mut actuator = actuator::check_actuator(&input.actuator, n, limits, c);
    timing::check_noise(&input.noise, c);
    let stepping = timing::check_stepping(&input.sim, n, limits, c);
    timing::check_ensemble(input.ensemble.as_ref(), limits, c);
    timing::check_job_size(input, n, &stepping, limits, c);
    // Scheme, control period, Brownian path and convergence levels (SPEC 6.1–6.3).
    let (mut numeric_problems, mut numeric_warnings) = (Vec::new(), Vec::new());
    let numerics = numerics::check_numerics(
        input,
        plant.as_ref(),
        input.sim.dt,
        stepping.steps,
        limits,
        &mut numeric_problems,
        &mut numeric_warnings,
    );
    for problem in numeric_problems {
        c.push(problem);
    }

    // The effectiveness check needs a sound time grid, so it waits for the checks above.
    if let (
        Some(Actuator {
            fault: Some(fault), ..
        }),
        true,
    ) = (&mut actuator, c.is_clean())
    {
        // Under dopri5 the run's nominal grid is the sample grid (`timing::Stepping`).
        let grid_dt = if input.sim.scheme == crate::sim::spec::Scheme::Dopri5 {
            input.sim.sample_dt
        } else {
            input.sim.dt
        };
        actuator::check_effectiveness(fault, &stepping, grid_dt, input.sim.scheme, c);
    }
    if !c.is_clean() {
        return None;
    }
    let (plant, actuator, numerics) = (plant?, actuator?, numerics?);
    let (controller, theta0) = controller.build(&input.controller, &input.sim.x0);

    let s = &input.sim;
    if !feasibility::check_feasibility(&controller, &s.x0, &theta0, &reference, n, c) {
        return None;
    }
    let mut warnings = numeric_warnings;
    warnings.extend(feasibility::warnings(
        &input.controller,
        kc.as_deref(),
        &reference,
        &plant,
        n,
    ));
    let variants = variants::check_variants(input, limits, c)?;
    warnings.extend(variants::path_warnings(&variants, &numerics, input));

    let mut spec = Spec {
        input: input.clone(),
        n,
        plant,
        reference,
        kc,
        controller,
        theta0,
        actuator,
        intensity: input.noise.intensity,
        seed: input.noise.seed,
        channels: input.noise.channels,
        t_end: s.t_end,
        dt: s.dt,
        steps: stepping.steps,
        sample_every: stepping.sample_every,
        sample_dt: s.sample_dt,
        x0: s.x0.clone(),
        on_state_violation: s.on_state_violation,
        settling_band: s.settling_band,
        warnings,
        variants,
        numerics,
        cost: 0,
        member: false,
    };
    spec.input.controller.theta0 = Some(spec.theta0.clone());
    // A sweep's points or a tune's parameters (SPEC 6.5), against the whole base spec; the
    // job's cost is the design's when it has one.
    let runs = cost::RunCost::of(&spec).total().unwrap_or(u64::MAX);
    let mut design_warnings = Vec::new();
    spec.cost = sweep::check_design(&spec, limits, c, &mut design_warnings).unwrap_or(runs);
    spec.warnings.extend(design_warnings);
    c.is_clean().then_some(spec)
}
