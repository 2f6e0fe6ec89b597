//! Checks of a tuning study (SPEC 6.5): its parameters (paths of the spec as the sweep's
//! axes name them, with their ranges), its metrics and budget, and the work its
//! evaluations ask for; and the seeds of its evaluations and validation.

use serde_json::Value;

use crate::sim::design::{AxisScale, TuneInput};

use super::problems::Checker;
use super::sweep::{
    canonical, field_kind, work, work_reason, Kind, DESIGN_METRICS, MAX_TUNE_BUDGET,
};
use super::{Limits, Spec};

fn check_metric(name: &str, at: &str, c: &mut Checker) {
    if !DESIGN_METRICS.contains(&name) {
        c.fail(
            at,
            format!(
                "unknown metric `{name}`: one of {}",
                DESIGN_METRICS.join(", ")
            ),
        );
    }
}

pub(super) fn check_tune(
    tune: &TuneInput,
    spec: &Spec,
    base: &Value,
    limits: &Limits,
    c: &mut Checker,
    warnings: &mut Vec<crate::sim::result::Warning>,
) -> Option<u64> {
    if tune.parameters.is_empty() {
        c.fail("tune.parameters", "tuning needs at least one parameter");
    }
    let mut seen: Vec<String> = Vec::new();
    for (j, parameter) in tune.parameters.iter().enumerate() {
        let at = format!("tune.parameters[{j}]");
        let path = canonical(&parameter.path);
        if seen.contains(&path) {
            c.fail(format!("{at}.path"), format!("`{path}` is tuned twice"));
            continue;
        }
        seen.push(path.clone());
        if let Some(warning) = path_warning(&path, spec) {
            warnings.push(crate::sim::result::Warning {
                path: format!("{at}.path"),
                message: warning,
            });
        }
        let value = match field_kind(base, &parameter.path) {
            Ok(Kind::Number(value)) => value,
            Ok(Kind::Array(_)) => {
                c.fail(
                    format!("{at}.path"),
                    format!("`{path}` is an array: tune its elements (`{path}.0`, ...)"),
                );
                continue;
            }
            Err(reason) => {
                c.fail(format!("{at}.path"), reason);
                continue;
            }
        };
        let (lo, hi) = (parameter.lo, parameter.hi);
        if !(lo.is_finite() && hi.is_finite()) {
            c.fail(format!("{at}.lo"), "lo and hi must be finite numbers");
        } else if lo >= hi {
            c.fail(
                format!("{at}.lo"),
                format!("lo must be < hi (got lo = {lo}, hi = {hi})"),
            );
        } else if parameter.scale == AxisScale::Log && lo <= 0.0 {
            c.fail(
                format!("{at}.lo"),
                format!("a log parameter needs lo > 0 (got {lo})"),
            );
        } else if !(lo..=hi).contains(&value) {
            c.fail(
                format!("{at}.path"),
                format!(
                    "the spec's value {value} is outside [{lo}, {hi}]: the search starts from it"
                ),
            );
        }
    }
    check_metric(&tune.minimize, "tune.minimize", c);
    for (k, constraint) in tune.subject_to.iter().enumerate() {
        let at = format!("tune.subject_to[{k}]");
        check_metric(&constraint.metric, &format!("{at}.metric"), c);
        match (constraint.min, constraint.max) {
            (None, None) => c.fail(at, "a constraint needs `max` or `min`"),
            (min, max) => {
                for (name, bound) in [("min", min), ("max", max)] {
                    if bound.is_some_and(|b| !b.is_finite()) {
                        c.fail(format!("{at}.{name}"), "must be a finite number");
                    }
                }
                if let (Some(min), Some(max)) = (min, max) {
                    if min > max {
                        c.fail(
                            format!("{at}.min"),
                            format!("min must be <= max (got {min} > {max})"),
                        );
                    }
                }
            }
        }
    }
    let mut cost = None;
    if tune.budget == 0 {
        c.fail(
            "tune.budget",
            "must be >= 1 (the first candidate is the spec itself)",
        );
    } else if tune.budget > MAX_TUNE_BUDGET {
        c.over_limit(
            "tune.budget",
            format!(
                "budget limit: at most {MAX_TUNE_BUDGET} evaluations (got {})",
                tune.budget
            ),
        );
    } else {
        let evaluations = tune.budget + 1;
        let total = work(spec).saturating_mul(evaluations as u64);
        cost = Some(total);
        if total > limits.max_job_steps {
            c.over_limit(
                "tune.budget",
                work_reason(
                    evaluations,
                    "evaluations (with the validation)",
                    spec,
                    total,
                    limits,
                ),
            );
        }
    }
    if tune.seed.is_some() && tune.seed == Some(evaluation_seed(spec)) {
        c.fail(
            "tune.seed",
            "must differ from the ensemble's seed: the validation runs on fresh paths",
        );
    }
    cost
}

/// Why a tuned `path` leaves the candidates on other Brownian paths than the spec's, if it
/// does (SPEC 6.1, 6.5): with noise and no `sim.path_dt`, the path's interval is the control
/// period (or dt for a continuous-time controller), so tuning it gives every candidate paths
/// of its own, and the search compares the candidates' paths as much as their values.
fn path_warning(path: &str, spec: &Spec) -> Option<String> {
    let moves_the_path = match path {
        "sim.control_dt" => true,
        "sim.dt" => spec.numerics.control == crate::sim::numerics::Control::Continuous,
        _ => false,
    };
    let pinned = spec.input.sim.path_dt.is_some();
    let has_path = spec.numerics.scheme != crate::sim::spec::Scheme::Dopri5;
    (moves_the_path && !pinned && has_path && spec.intensity > 0.0).then(|| {
        format!(
            "tuning `{path}` moves the interval the Brownian paths are drawn on (now {} s), so every candidate runs on paths of its own and the search compares paths as well as values: set sim.path_dt to a common interval to pair them",
            spec.numerics.path_interval
        )
    })
}

/// The seed of a tuning run's evaluations: the ensemble's, else the spec's noise seed.
pub fn evaluation_seed(spec: &Spec) -> u64 {
    spec.input.ensemble.as_ref().map_or(spec.seed, |e| e.seed)
}

/// The seed of a tuning run's validation ensemble: `tune.seed`, else the evaluation seed + 1.
pub fn validation_seed(spec: &Spec) -> u64 {
    spec.input
        .tune
        .as_ref()
        .and_then(|t| t.seed)
        .unwrap_or_else(|| evaluation_seed(spec).wrapping_add(1))
}
