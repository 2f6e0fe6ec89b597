//! Gain tuning under chance constraints (SPEC 6.5): Nelder–Mead over the tuned fields, each
//! candidate an ensemble on the spec's own (common) Brownian paths, then the best re-run on
//! fresh paths.
//!
//! What this module decides where SPEC 6.5 is silent:
//! - The search is a Nelder–Mead simplex (reflection 1, expansion 2, contraction 1/2,
//!   shrink 1/2) in the unit cube of the parameters: u = (x - lo) / (hi - lo), or of ln x
//!   for a log parameter; candidates are clamped into the cube. The first vertex is the
//!   spec's own values, the others step 0.1 of the range along one axis each (down when up
//!   would leave the cube). It stops at the budget or when the simplex is narrower than
//!   1e-6 of the ranges.
//! - Candidates are ranked by (violation, objective): violation is the sum over the
//!   constraints of how far the mean (or probability) lies past its bound, relative to
//!   max(|bound|, 1e-9); a feasible candidate has 0. A candidate whose spec is invalid,
//!   or whose objective does not exist (no member has the metric), ranks last. The best is
//!   the first evaluation of the lowest rank, so it is never worse than the spec itself.
//! - An integer field (one the spec writes as an integer, such as
//!   `controller.networks.0.grid.per_axis`) takes each candidate's value rounded to the nearest
//!   integer (halves away from zero) inside [ceil(lo), floor(hi)]; its evaluations report
//!   the rounded value, which is the one that ran.
//! - The validation ensemble has the same members on seed `tune.seed` (default: the
//!   ensemble seed + 1); `constraints_hold` compares its point estimates with the bounds.

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

use crate::sim::design::{AxisScale, ConstraintInput, TuneInput};
use crate::sim::validate::sweep::{base_document, canonical, validation_seed, with_values};
use crate::sim::{Limits, Spec, Status};

use super::sweep::{run_point, scalar_mean};
use super::Statistics;

/// One candidate the search ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Evaluation {
    /// The tuned fields' values, by path.
    pub values: BTreeMap<String, f64>,
    /// The mean (or probability) of the minimised metric; null when the candidate is
    /// invalid or no member has the metric.
    pub objective: Option<f64>,
    /// True when every constraint holds for this candidate's ensemble.
    pub feasible: bool,
    /// How far past their bounds the constraints are (0 when feasible; see the module).
    pub violation: f64,
    /// Why the candidate could not run (its spec is invalid), if so.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The best candidate with its statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Best {
    /// The evaluation it was (0 is the spec itself).
    pub evaluation: usize,
    #[schema(value_type = Object)]
    pub values: BTreeMap<String, f64>,
    pub objective: Option<f64>,
    pub feasible: bool,
    pub statistics: Statistics,
}

/// The best candidate re-run on fresh paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Validation {
    /// The ensemble seed of the fresh paths.
    pub seed: u64,
    pub objective: Option<f64>,
    /// True when every constraint holds on the fresh paths.
    pub constraints_hold: bool,
    pub statistics: Statistics,
}

/// The result of a tuning run (SPEC 6.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TuneResult {
    /// The search method: `nelder_mead`.
    pub method: String,
    /// The minimised metric.
    pub minimize: String,
    /// The constraints, as given.
    pub subject_to: Vec<ConstraintInput>,
    /// Evaluations allowed.
    pub budget: usize,
    /// The ensemble seed of every evaluation (the common paths).
    pub seed: u64,
    /// Every candidate, in the order it ran.
    pub evaluations: Vec<Evaluation>,
    /// The best candidate (none only when cancelled before the first finished).
    pub best: Option<Best>,
    /// The best re-run on fresh paths; none when cancelled.
    pub validation: Option<Validation>,
}

/// What a running tuning run reports: after each evaluation, the study so far (its
/// evaluations, the best so far by the rule of the final `best`, no validation yet).
pub trait TuneObserver: Sync {
    fn evaluation(&self, _so_far: &TuneResult) {}
}

impl TuneObserver for () {}

/// The end of a tuning run: `completed`, or `cancelled` with the evaluations so far.
#[derive(Debug, Clone)]
pub struct TuneReport {
    pub status: Status,
    pub tune: TuneResult,
}

/// How far the constraints lie past their bounds for `statistics` (0 when all hold).
fn violation(constraints: &[ConstraintInput], statistics: &Statistics) -> f64 {
    let base = &statistics.variants[crate::sim::BASE];
    constraints
        .iter()
        .map(|c| match scalar_mean(base, &c.metric) {
            None => 1.0,
            Some(value) => {
                let over = |bound: f64, excess: f64| excess.max(0.0) / bound.abs().max(1e-9);
                c.max.map_or(0.0, |max| over(max, value - max))
                    + c.min.map_or(0.0, |min| over(min, min - value))
            }
        })
        .sum()
}

/// The unit-cube coordinate of `value` in a parameter's range, and back.
fn to_unit(value: f64, lo: f64, hi: f64, scale: AxisScale) -> f64 {
    match scale {
        AxisScale::Linear => (value - lo) / (hi - lo),
        AxisScale::Log => (value.ln() - lo.ln()) / (hi.ln() - lo.ln()),
    }
}

fn from_unit(u: f64, lo: f64, hi: f64, scale: AxisScale) -> f64 {
    let u = u.clamp(0.0, 1.0);
    match scale {
        AxisScale::Linear => lo + u * (hi - lo),
        AxisScale::Log => (lo.ln() + u * (hi.ln() - lo.ln())).exp().clamp(lo, hi),
    }
}

/// Ranks compare lexicographically: (violation, objective).
type Rank = (f64, f64);

fn better(a: Rank, b: Rank) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

/// Minimises `f` by Nelder–Mead from `start` in the unit cube [0, 1]^d (each candidate
/// clamped into it), with an initial step `step`, at most `budget` evaluations; stops early
/// when every vertex lies within `tolerance` of the best on every axis. Ranks compare
/// lexicographically. Answers every point evaluated, in order, with its rank.
pub fn nelder_mead(
    f: &mut dyn FnMut(&[f64]) -> Option<Rank>,
    start: &[f64],
    step: f64,
    budget: usize,
    tolerance: f64,
) -> Vec<(Vec<f64>, Rank)> {
    let d = start.len();
    let mut history: Vec<(Vec<f64>, Rank)> = Vec::new();
    // Evaluates a point unless the budget is spent (or the run was stopped: None).
    let mut eval = |x: Vec<f64>, history: &mut Vec<(Vec<f64>, Rank)>| -> Option<Rank> {
        if history.len() >= budget {
            return None;
        }
        let rank = f(&x)?;
        history.push((x, rank));
        Some(rank)
    };
    let clamp = |x: Vec<f64>| -> Vec<f64> { x.into_iter().map(|v| v.clamp(0.0, 1.0)).collect() };
    let mut simplex: Vec<(Vec<f64>, Rank)> = Vec::with_capacity(d + 1);
    let first = clamp(start.to_vec());
    let Some(rank) = eval(first.clone(), &mut history) else {
        return history;
    };
    simplex.push((first.clone(), rank));
    for i in 0..d {
        let mut x = first.clone();
        x[i] = if x[i] + step <= 1.0 {
            x[i] + step
        } else {
            x[i] - step
        };
        let Some(rank) = eval(x.clone(), &mut history) else {
            return history;
        };
        simplex.push((x, rank));
    }
    loop {
        // Stable: among equal ranks the earlier vertex stays first.
        simplex.sort_by(|a, b| {
            if better(a.1, b.1) {
                std::cmp::Ordering::Less
            } else if better(b.1, a.1) {
                std::cmp::Ordering::Greater
            } else {
                std::cmp::Ordering::Equal
            }
        });
        let width = simplex
            .iter()
            .flat_map(|(x, _)| x.iter().zip(&simplex[0].0).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        if width < tolerance {
            return history;
        }
        let worst = simplex[d].clone();
        let centroid: Vec<f64> = (0..d)
            .map(|i| simplex[..d].iter().map(|(x, _)| x[i]).sum::<f64>() / d as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            clamp(
                centroid
                    .iter()
                    .zip(&worst.0)
                    .map(|(c, w)| c + t * (c - w))
                    .collect(),
            )
        };
        let reflected = along(1.0);
        let Some(r) = eval(reflected.clone(), &mut history) else {
            return history;
        };
        if better(r, simplex[0].1) {
            let expanded = along(2.0);
            let Some(e) = eval(expanded.clone(), &mut history) else {
                return history;
            };
            simplex[d] = if better(e, r) {
                (expanded, e)
            } else {
                (reflected, r)
            };
            continue;
        }
        if better(r, simplex[d - 1].1) {
            simplex[d] = (reflected, r);
            continue;
        }
        // Contract towards the better of the reflected and the worst point.
        let (t, against) = if better(r, worst.1) {
            (0.5, r)
        } else {
            (-0.5, worst.1)
        };
        let contracted = along(t);
        let Some(k) = eval(contracted.clone(), &mut history) else {
            return history;
        };
        if better(k, against) || k == against {
            simplex[d] = (contracted, k);
            continue;
        }
        // Shrink every vertex towards the best.
        let best = simplex[0].0.clone();
        for vertex in simplex.iter_mut().skip(1) {
            let x: Vec<f64> = vertex
                .0
                .iter()
                .zip(&best)
                .map(|(v, b)| b + 0.5 * (v - b))
                .collect();
            let Some(rank) = eval(x.clone(), &mut history) else {
                return history;
            };
            *vertex = (x, rank);
        }
    }
}

/// Runs the tuning study of a checked spec with a `tune` on `threads` threads.
pub fn run_tune(
    spec: &Spec,
    limits: &Limits,
    threads: usize,
    observer: &dyn TuneObserver,
    cancel: &AtomicBool,
) -> TuneReport {
    let tune: &TuneInput = spec.input.tune.as_ref().expect("a spec with `tune`");
    let base = base_document(&spec.input);
    let parameters: Vec<(String, f64, f64, AxisScale)> = tune
        .parameters
        .iter()
        .map(|p| (canonical(&p.path), p.lo, p.hi, p.scale))
        .collect();
    let start: Vec<f64> = parameters
        .iter()
        .map(|(path, lo, hi, scale)| {
            let value = base
                .pointer(&format!("/{}", path.replace('.', "/")))
                .and_then(Value::as_f64)
                .expect("a checked numeric path");
            to_unit(value, *lo, *hi, *scale)
        })
        .collect();
    let start_values: BTreeMap<String, f64> = parameters
        .iter()
        .map(|(path, ..)| {
            let value = base.pointer(&format!("/{}", path.replace('.', "/")));
            (
                path.clone(),
                value.and_then(Value::as_f64).expect("a number"),
            )
        })
        .collect();
    // An integer field (the spec writes it as an integer: `controller.networks.0.grid.per_axis`)
    // takes each candidate rounded to the nearest integer inside its range.
    let integers: std::collections::BTreeSet<&str> = parameters
        .iter()
        .filter(|(path, ..)| {
            base.pointer(&format!("/{}", path.replace('.', "/")))
                .is_some_and(|value| value.is_u64() || value.is_i64())
        })
        .map(|(path, ..)| path.as_str())
        .collect();
    // The first candidate is the spec's own values exactly, not their round trip.
    let values_at = |u: &[f64]| -> BTreeMap<String, f64> {
        if u == start.as_slice() {
            return start_values.clone();
        }
        parameters
            .iter()
            .zip(u)
            .map(|((path, lo, hi, scale), &u)| {
                let value = from_unit(u, *lo, *hi, *scale);
                let value = if integers.contains(path.as_str()) {
                    value.round().clamp(lo.ceil(), hi.floor().max(lo.ceil()))
                } else {
                    value
                };
                (path.clone(), value)
            })
            .collect()
    };
    let as_json = |values: &BTreeMap<String, f64>| -> BTreeMap<String, Value> {
        values
            .iter()
            .map(|(path, &v)| {
                let value = if integers.contains(path.as_str()) {
                    Value::from(v as i64)
                } else {
                    Value::from(v)
                };
                (path.clone(), value)
            })
            .collect()
    };
    let mut evaluations: Vec<Evaluation> = Vec::new();
    let mut statistics_of: Vec<Option<Statistics>> = Vec::new();
    let mut cancelled = false;
    // The best evaluation so far: a later one replaces it only when strictly better.
    let mut best_index: Option<usize> = None;
    let seed = crate::sim::validate::sweep::evaluation_seed(spec);
    let result = |evaluations: Vec<Evaluation>, best: Option<Best>, validation| TuneResult {
        method: "nelder_mead".into(),
        minimize: tune.minimize.clone(),
        subject_to: tune.subject_to.clone(),
        budget: tune.budget,
        seed,
        evaluations,
        best,
        validation,
    };
    let best_of = |i: usize, evaluations: &[Evaluation], statistics_of: &[Option<Statistics>]| {
        Some(Best {
            evaluation: i,
            values: evaluations[i].values.clone(),
            objective: evaluations[i].objective,
            feasible: evaluations[i].feasible,
            statistics: statistics_of[i].clone()?,
        })
    };
    {
        let mut objective = |u: &[f64]| -> Option<Rank> {
            let values = values_at(u);
            let (evaluation, statistics) = match with_values(&base, &as_json(&values), limits) {
                Err(problems) => {
                    let reasons: Vec<String> = problems.iter().map(ToString::to_string).collect();
                    let evaluation = Evaluation {
                        values,
                        objective: None,
                        feasible: false,
                        violation: f64::INFINITY,
                        error: Some(reasons.join("; ")),
                    };
                    (evaluation, None)
                }
                Ok(candidate) => {
                    let Some(statistics) = run_point(&candidate, threads, cancel) else {
                        cancelled = true;
                        return None;
                    };
                    let objective =
                        scalar_mean(&statistics.variants[crate::sim::BASE], &tune.minimize);
                    let violation = violation(&tune.subject_to, &statistics);
                    let evaluation = Evaluation {
                        values,
                        objective,
                        feasible: violation == 0.0,
                        violation,
                        error: None,
                    };
                    (evaluation, Some(statistics))
                }
            };
            let rank = rank_of(&evaluation);
            if best_index.is_none_or(|b| better(rank, rank_of(&evaluations[b]))) {
                best_index = Some(evaluations.len());
            }
            evaluations.push(evaluation);
            statistics_of.push(statistics);
            let best = best_index.and_then(|i| best_of(i, &evaluations, &statistics_of));
            observer.evaluation(&result(evaluations.clone(), best, None));
            Some(rank)
        };
        nelder_mead(&mut objective, &start, 0.1, tune.budget, 1e-6);
    }
    let best = best_index.and_then(|i| best_of(i, &evaluations, &statistics_of));
    let validation = match (&best, cancelled) {
        (Some(best), false) => {
            let fresh = validation_seed(spec);
            let mut values = as_json(&best.values);
            let seed_path = if spec.input.ensemble.is_some() {
                "ensemble.seed"
            } else {
                "noise.seed"
            };
            values.insert(seed_path.to_string(), Value::from(fresh));
            let candidate = with_values(&base, &values, limits).expect("the best is valid");
            run_point(&candidate, threads, cancel).map(|statistics| Validation {
                seed: fresh,
                objective: scalar_mean(&statistics.variants[crate::sim::BASE], &tune.minimize),
                constraints_hold: violation(&tune.subject_to, &statistics) == 0.0,
                statistics,
            })
        }
        _ => None,
    };
    let status = if validation.is_some() {
        Status::Completed
    } else {
        Status::Cancelled
    };
    TuneReport {
        status,
        tune: result(evaluations, best, validation),
    }
}

fn rank_of(evaluation: &Evaluation) -> Rank {
    match evaluation.objective {
        Some(objective) if evaluation.error.is_none() => (evaluation.violation, objective),
        _ => (f64::INFINITY, f64::INFINITY),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim;

    /// Maps the unit cube onto [-2, 2]^2 for the test functions.
    fn box4(u: &[f64]) -> Vec<f64> {
        u.iter().map(|&v| -2.0 + 4.0 * v).collect()
    }

    /// A convex quadratic with a cross term: its minimum, where the gradient vanishes, is
    /// found to 1e-4 in each coordinate, and the best is never worse than the start.
    #[test]
    fn nelder_mead_finds_the_minimum_of_a_quadratic() {
        let mut f = |u: &[f64]| {
            let x = box4(u);
            Some((
                0.0,
                3.0 + (x[0] - 0.7).powi(2) + 4.0 * (x[1] + 1.1).powi(2) + 0.5 * x[0] * x[1],
            ))
        };
        let history = nelder_mead(&mut f, &[0.5, 0.5], 0.1, 400, 1e-9);
        let best = history
            .iter()
            .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .unwrap();
        // The gradient vanishes where 2(x - 0.7) + y/2 = 0 and 8(y + 1.1) + x/2 = 0.
        let (x, y) = {
            // Linear system: 2x + 0.5y = 1.4; 0.5x + 8y = -8.8.
            let det = 2.0 * 8.0 - 0.25;
            (
                (1.4 * 8.0 - 0.5 * -8.8) / det,
                (2.0 * -8.8 - 0.5 * 1.4) / det,
            )
        };
        let found = box4(&best.0);
        assert!(
            (found[0] - x).abs() < 1e-4 && (found[1] - y).abs() < 1e-4,
            "{found:?} vs ({x}, {y})"
        );
        assert!(best.1 .1 <= history[0].1 .1);
    }

    /// Rosenbrock's valley, minimum 0 at (1, 1), from (-1.2, 1).
    #[test]
    fn nelder_mead_finds_the_minimum_of_rosenbrock() {
        let mut f = |u: &[f64]| {
            let x = box4(u);
            Some((
                0.0,
                100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
            ))
        };
        let start = [(-1.2 + 2.0) / 4.0, (1.0 + 2.0) / 4.0];
        let history = nelder_mead(&mut f, &start, 0.1, 2000, 1e-10);
        let best = history
            .iter()
            .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .unwrap();
        let found = box4(&best.0);
        assert!(
            (found[0] - 1.0).abs() < 1e-3 && (found[1] - 1.0).abs() < 1e-3,
            "{found:?} after {} evaluations",
            history.len()
        );
    }

    /// A constrained minimum on the boundary: minimise x subject to x >= 0.3 (in the unit
    /// square, through the violation rank) ends at 0.3, and infeasible points rank behind
    /// every feasible one.
    #[test]
    fn violations_rank_before_objectives() {
        let mut f = |u: &[f64]| Some(((0.3 - u[0]).max(0.0), u[0] + u[1]));
        let history = nelder_mead(&mut f, &[0.9, 0.9], 0.1, 500, 1e-9);
        let best = history
            .iter()
            .fold(None::<&(Vec<f64>, Rank)>, |b, h| match b {
                Some(b) if !better(h.1, b.1) => Some(b),
                _ => Some(h),
            })
            .unwrap();
        assert_eq!(best.1 .0, 0.0);
        assert!(
            (best.0[0] - 0.3).abs() < 1e-4 && best.0[1] < 1e-4,
            "{:?}",
            best.0
        );
    }

    /// A tuning run on a short Example 1 ensemble: the spec itself is evaluation 0, the
    /// best is no worse than it, every evaluation is in the result within the budget, the
    /// validation runs on its own seed, and a second run gives the same result exactly.
    #[test]
    fn a_tuning_run_starts_from_the_spec_and_is_reproducible() {
        let body = serde_json::json!({"preset": "example1", "overrides": {
            "sim": {"t_end": 1.0},
            "ensemble": {"runs": 3, "seed": 5},
            "tune": {"parameters": [{"path": "controller.lambda.0", "lo": 1.0, "hi": 20.0, "scale": "log"}],
                     "minimize": "output_index",
                     "subject_to": [{"metric": "p_barrier_crossed", "max": 0.0}],
                     "budget": 6}
        }});
        let (spec, _) = sim::prepare(&body, &Limits::default()).unwrap();
        let cancel = AtomicBool::new(false);
        let report = run_tune(&spec, &Limits::default(), 2, &(), &cancel);
        assert_eq!(report.status, Status::Completed);
        let tune = &report.tune;
        assert!(tune.evaluations.len() <= 6 && tune.evaluations.len() >= 2);
        let lambda0 = spec.input.controller.lambda[0];
        assert_eq!(tune.evaluations[0].values["controller.lambda.0"], lambda0);
        let best = tune.best.as_ref().unwrap();
        let start = &tune.evaluations[0];
        assert!(!better(
            rank_of(start),
            rank_of(&tune.evaluations[best.evaluation])
        ));
        assert_eq!(best.objective, tune.evaluations[best.evaluation].objective);
        let validation = tune.validation.as_ref().unwrap();
        assert_eq!(validation.seed, 6);
        assert_ne!(validation.statistics, best.statistics);
        let again = run_tune(&spec, &Limits::default(), 1, &(), &cancel);
        assert_eq!(
            serde_json::to_string(&again.tune).unwrap(),
            serde_json::to_string(tune).unwrap()
        );
    }
}
