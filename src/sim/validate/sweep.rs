//! Checks of a design study (SPEC 6.5): a `sweep`'s axes and points, a `tune`'s parameters,
//! metrics and budget, and the work either may ask for. Every point of a sweep is checked
//! as a whole spec before anything runs.
//!
//! What this module decides where SPEC 6.5 is silent:
//! - A path is dotted with array indexes (`controller.lambda.0`; `controller.lambda[0]` is
//!   read the same) and must name a number, or a whole array of numbers, of the spec as
//!   resolved (defaults filled in). Paths into `ensemble`, `compare`, `convergence`,
//!   `sweep`, `tune` and `noise.seed` are refused: every point runs on the same paths.
//! - A grid's points are the product of its axes, the first axis slowest. A range axis has
//!   `points` values from lo to hi, both included. A Latin hypercube takes `samples` points;
//!   axis j's range is cut into `samples` equal strata (of the logarithm for a log axis) and
//!   point i lies in stratum perm_j(i) at a uniform offset, both drawn from a Pcg64 seeded
//!   by `sweep.seed` (default 1).
//! - An array axis with a range moves every element by the same fraction of its own range
//!   (a number for lo or hi stands for every element).
//! - The work of a study, sum over its points (or evaluations) of members x variants x
//!   steps, is bounded by the service's job cost limit, [`Limits::max_job_steps`]
//!   (`backstep serve --max-job-steps`), as any other job's members x variants x steps;
//!   points by [`MAX_SWEEP_POINTS`], a tuning budget by [`MAX_TUNE_BUDGET`].

use std::collections::BTreeMap;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde_json::Value;

use crate::sim::design::{AxisInput, AxisScale, SweepInput, SweepMode};
use crate::sim::spec::SpecInput;

use super::problems::Checker;
use super::{parse_document, Limits, Problem, Spec};

/// The most points of one sweep.
pub const MAX_SWEEP_POINTS: usize = 1000;
/// The most evaluations of one tuning run.
pub const MAX_TUNE_BUDGET: usize = 500;
/// The metrics a tuning run may minimise or bound: the scalar metrics of a study's
/// statistics (their means) and the probabilities of how members ended.
pub const DESIGN_METRICS: &[&str] = &[
    "output_index",
    "control_effort_index",
    "ise",
    "iae",
    "settling_time",
    "state_violation_time",
    "state_violation_duration",
    "end_time",
    "max_blf",
    "min_control_gain",
    "p_barrier_crossed",
    "p_completed",
    "p_diverged",
    "p_state_violation",
    "p_settled",
];

/// Fields a study may not move: they decide which paths and members run.
const FIXED: &[&str] = &[
    "ensemble",
    "compare",
    "convergence",
    "sweep",
    "tune",
    "noise.seed",
];

/// One point of a sweep: the values of its axes, by path, and the spec they give.
#[derive(Debug, Clone)]
pub struct SweepPoint {
    pub values: BTreeMap<String, Value>,
    pub spec: Spec,
}

/// The points of a checked spec's sweep, each a checked spec (without the sweep). Empty for
/// a spec without one.
pub fn sweep_points(spec: &Spec, limits: &Limits) -> Vec<SweepPoint> {
    let Some(sweep) = &spec.input.sweep else {
        return Vec::new();
    };
    let base = base_document(&spec.input);
    point_values(sweep, &base)
        .into_iter()
        .map(|values| {
            let spec = with_values(&base, &values, limits).expect("a checked sweep point");
            SweepPoint { values, spec }
        })
        .collect()
}

/// The swept paths of a spec's sweep, in the order of its axes (canonical form).
pub fn sweep_axes(spec: &Spec) -> Vec<String> {
    spec.input.sweep.as_ref().map_or_else(Vec::new, |sweep| {
        sweep.axes.iter().map(|a| canonical(&a.path)).collect()
    })
}

/// The spec document of a study without its `sweep` and `tune`: what every point changes.
pub fn base_document(input: &SpecInput) -> Value {
    let mut document = serde_json::to_value(input).expect("a spec serialises");
    if let Some(map) = document.as_object_mut() {
        map.remove("sweep");
        map.remove("tune");
    }
    document
}

/// The checked spec of `base` with each path set to its value.
pub fn with_values(
    base: &Value,
    values: &BTreeMap<String, Value>,
    limits: &Limits,
) -> Result<Spec, Vec<Problem>> {
    with_values_in(base, values, limits, Checker::default())
}

/// [`with_values`], validated with `checker` (a point of a study's pass).
fn with_values_in(
    base: &Value,
    values: &BTreeMap<String, Value>,
    limits: &Limits,
    checker: Checker,
) -> Result<Spec, Vec<Problem>> {
    let mut document = base.clone();
    for (path, value) in values {
        *lookup_mut(&mut document, path).map_err(|e| vec![Problem::new(path.clone(), e)])? =
            value.clone();
    }
    let input = parse_document(&document)?;
    super::validate_in(input, limits, checker)
}

/// The path's parts: dots and `[k]` both separate.
fn parts(path: &str) -> Vec<String> {
    path.replace('[', ".")
        .replace(']', "")
        .split('.')
        .map(str::to_string)
        .collect()
}

/// The canonical form of a path: dotted, indexes as parts.
pub fn canonical(path: &str) -> String {
    parts(path).join(".")
}

fn lookup_mut<'a>(document: &'a mut Value, path: &str) -> Result<&'a mut Value, String> {
    let mut target = document;
    let mut walked = String::new();
    for part in parts(path) {
        let here = if walked.is_empty() {
            "the spec".to_string()
        } else {
            format!("`{walked}`")
        };
        target = match target {
            Value::Object(map) => map
                .get_mut(&part)
                .ok_or_else(|| format!("unknown path: {here} has no field `{part}`"))?,
            Value::Array(items) => {
                let len = items.len();
                let index: usize = part.parse().map_err(|_| {
                    format!("unknown path: {here} is an array; `{part}` is not an index")
                })?;
                items.get_mut(index).ok_or_else(|| {
                    format!("unknown path: index {index} is past the end of {here} ({len} entries)")
                })?
            }
            _ => {
                return Err(format!(
                    "unknown path: {here} is a value, not an object or array"
                ))
            }
        };
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(&part);
    }
    Ok(target)
}

/// What a path names: a number, or an array of this many numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Kind {
    Number(f64),
    Array(usize),
}

/// The kind of the field at `path` in `base`, or why it cannot be swept.
pub(super) fn field_kind(base: &Value, path: &str) -> Result<Kind, String> {
    let canonical = canonical(path);
    if path.trim().is_empty() {
        return Err("must name a field of the spec".into());
    }
    if let Some(fixed) = FIXED
        .iter()
        .find(|f| canonical == **f || canonical.starts_with(&format!("{f}.")))
    {
        return Err(format!(
            "`{fixed}` cannot be swept or tuned: every point runs the same members on the same paths"
        ));
    }
    let mut document = base.clone();
    let target = lookup_mut(&mut document, path)?;
    match target {
        Value::Number(number) => Ok(Kind::Number(number.as_f64().unwrap_or(f64::NAN))),
        Value::Array(items) if !items.is_empty() && items.iter().all(Value::is_number) => {
            Ok(Kind::Array(items.len()))
        }
        other => Err(format!(
            "`{canonical}` is not a number or an array of numbers ({})",
            describe(other)
        )),
    }
}

fn describe(value: &Value) -> &'static str {
    match value {
        Value::Null => "it is null",
        Value::Bool(_) => "it is a boolean",
        Value::String(_) => "it is a string",
        Value::Array(_) => "it is an array of other things",
        Value::Object(_) => "it is an object",
        Value::Number(_) => "it is a number",
    }
}

/// A value of the axis's kind: a finite number, or an array of `len` finite numbers.
fn of_kind(value: &Value, kind: Kind) -> Option<Vec<f64>> {
    let finite = |v: &Value| v.as_f64().filter(|x| x.is_finite());
    match (kind, value) {
        (Kind::Number(_), v) => finite(v).map(|x| vec![x]),
        (Kind::Array(len), Value::Array(items)) if items.len() == len => {
            items.iter().map(finite).collect()
        }
        _ => None,
    }
}

/// An end of a range for an axis of `kind`: a number (every element) or an array.
fn range_end(value: &Value, kind: Kind) -> Option<Vec<f64>> {
    match kind {
        Kind::Array(len) if value.is_number() => value
            .as_f64()
            .filter(|x| x.is_finite())
            .map(|x| vec![x; len]),
        _ => of_kind(value, kind),
    }
}

/// A checked axis: listed values, or a range with its scale.
#[derive(Debug, Clone)]
enum Axis {
    Values(Vec<Value>),
    Range {
        lo: Vec<f64>,
        hi: Vec<f64>,
        log: bool,
        array: bool,
        points: usize,
    },
}

impl Axis {
    fn count(&self) -> usize {
        match self {
            Axis::Values(values) => values.len(),
            Axis::Range { points, .. } => *points,
        }
    }

    /// The value at fraction u of the range (0 = lo, 1 = hi, both exactly).
    fn at(&self, u: f64) -> Value {
        let Axis::Range {
            lo, hi, log, array, ..
        } = self
        else {
            unreachable!("fractions are of ranges")
        };
        let values: Vec<f64> = lo
            .iter()
            .zip(hi)
            .map(|(&lo, &hi)| {
                if u == 0.0 {
                    lo
                } else if u == 1.0 {
                    hi
                } else if *log {
                    (lo.ln() + u * (hi.ln() - lo.ln())).exp()
                } else {
                    lo + u * (hi - lo)
                }
            })
            .collect();
        if *array {
            Value::from(values)
        } else {
            Value::from(values[0])
        }
    }

    /// Value k of a grid axis.
    fn grid_value(&self, k: usize) -> Value {
        match self {
            Axis::Values(values) => values[k].clone(),
            Axis::Range { points, .. } => {
                let u = if *points <= 1 {
                    0.0
                } else {
                    k as f64 / (*points - 1) as f64
                };
                self.at(u)
            }
        }
    }
}

/// Checks one axis against the base document.
fn check_axis(
    axis: &AxisInput,
    at: &str,
    mode: SweepMode,
    base: &Value,
    c: &mut Checker,
) -> Option<Axis> {
    let kind = match field_kind(base, &axis.path) {
        Ok(kind) => kind,
        Err(reason) => {
            c.fail(format!("{at}.path"), reason);
            return None;
        }
    };
    let shape = match kind {
        Kind::Number(_) => "a finite number".to_string(),
        Kind::Array(len) => format!("an array of {len} finite numbers"),
    };
    let ranged = axis.lo.is_some() || axis.hi.is_some();
    match (&axis.values, ranged) {
        (Some(_), true) => {
            c.fail(at, "give `values` or a range (`lo`, `hi`), not both");
            None
        }
        (Some(values), false) => {
            if mode == SweepMode::Latin {
                c.fail(
                    format!("{at}.values"),
                    "a latin sweep samples ranges: give `lo` and `hi`",
                );
                return None;
            }
            if axis.points.is_some() {
                c.fail(
                    format!("{at}.points"),
                    "is for a range; `values` lists the points",
                );
            }
            if values.is_empty() {
                c.fail(format!("{at}.values"), "an axis needs at least one value");
                return None;
            }
            let mut ok = true;
            for (k, value) in values.iter().enumerate() {
                match of_kind(value, kind) {
                    None => {
                        c.fail(format!("{at}.values[{k}]"), format!("must be {shape}"));
                        ok = false;
                    }
                    Some(xs) if axis.scale == AxisScale::Log && xs.iter().any(|&x| x <= 0.0) => {
                        c.fail(format!("{at}.values[{k}]"), "a log axis needs values > 0");
                        ok = false;
                    }
                    Some(_) => {}
                }
            }
            ok.then(|| Axis::Values(values.clone()))
        }
        (None, false) => {
            c.fail(at, "an axis needs `values` or a range (`lo`, `hi`)");
            None
        }
        (None, true) => {
            let end = |name: &str, value: &Option<Value>, c: &mut Checker| match value {
                None => {
                    c.fail(format!("{at}.{name}"), "a range needs both `lo` and `hi`");
                    None
                }
                Some(value) => {
                    let got = range_end(value, kind);
                    if got.is_none() {
                        c.fail(format!("{at}.{name}"), format!("must be {shape}"));
                    }
                    got
                }
            };
            let lo = end("lo", &axis.lo, c);
            let hi = end("hi", &axis.hi, c);
            let points = match (mode, axis.points) {
                (SweepMode::Grid, None) => {
                    c.fail(format!("{at}.points"), "a grid range needs `points` (>= 1)");
                    None
                }
                (SweepMode::Grid, Some(0)) => {
                    c.fail(
                        format!("{at}.points"),
                        "an axis with no points: must be >= 1",
                    );
                    None
                }
                (SweepMode::Grid, Some(points)) => Some(points),
                (SweepMode::Latin, Some(_)) => {
                    c.fail(
                        format!("{at}.points"),
                        "a latin sweep takes `sweep.samples` points, not points per axis",
                    );
                    None
                }
                (SweepMode::Latin, None) => Some(0),
            };
            let (lo, hi) = (lo?, hi?);
            let mut ok = true;
            for (i, (&l, &h)) in lo.iter().zip(&hi).enumerate() {
                let element = if matches!(kind, Kind::Array(_)) {
                    format!(" (element {i})")
                } else {
                    String::new()
                };
                if l >= h {
                    c.fail(
                        format!("{at}.lo"),
                        format!("lo must be < hi{element} (got lo = {l}, hi = {h})"),
                    );
                    ok = false;
                } else if axis.scale == AxisScale::Log && l <= 0.0 {
                    c.fail(
                        format!("{at}.lo"),
                        format!("a log axis needs lo > 0{element} (got {l})"),
                    );
                    ok = false;
                }
            }
            let points = points?;
            ok.then_some(Axis::Range {
                lo,
                hi,
                log: axis.scale == AxisScale::Log,
                array: matches!(kind, Kind::Array(_)),
                points,
            })
        }
    }
}

/// The checked axes of a sweep (None when any has a problem).
fn check_axes(sweep: &SweepInput, base: &Value, c: &mut Checker) -> Option<Vec<(String, Axis)>> {
    if sweep.axes.is_empty() {
        c.fail("sweep.axes", "a sweep needs at least one axis");
        return None;
    }
    let mut axes = Vec::new();
    let mut ok = true;
    for (j, axis) in sweep.axes.iter().enumerate() {
        let at = format!("sweep.axes[{j}]");
        let path = canonical(&axis.path);
        if let Some((other, _)) = axes.iter().find(|(p, _): &&(String, Axis)| {
            *p == path || path.starts_with(&format!("{p}.")) || p.starts_with(&format!("{path}."))
        }) {
            c.fail(
                format!("{at}.path"),
                format!("`{path}` overlaps the axis of `{other}`"),
            );
            ok = false;
            continue;
        }
        match check_axis(axis, &at, sweep.mode, base, c) {
            Some(checked) => axes.push((path, checked)),
            None => ok = false,
        }
    }
    match (sweep.mode, sweep.samples) {
        (SweepMode::Latin, None) | (SweepMode::Latin, Some(0)) => {
            c.fail("sweep.samples", "a latin sweep needs `samples` >= 1 points");
            ok = false;
        }
        (SweepMode::Grid, Some(_)) => {
            c.fail(
                "sweep.samples",
                "is for a latin sweep; a grid has the product of its axes",
            );
            ok = false;
        }
        _ => {}
    }
    ok.then_some(axes)
}

/// The number of points of checked axes.
fn point_count(sweep: &SweepInput, axes: &[(String, Axis)]) -> usize {
    match sweep.mode {
        SweepMode::Grid => axes
            .iter()
            .map(|(_, a)| a.count())
            .fold(1usize, |n, k| n.saturating_mul(k)),
        SweepMode::Latin => sweep.samples.unwrap_or(0),
    }
}

/// The values of every point of a sweep whose axes are sound.
fn point_values(sweep: &SweepInput, base: &Value) -> Vec<BTreeMap<String, Value>> {
    let mut c = Checker::default();
    let axes = check_axes(sweep, base, &mut c).expect("checked axes");
    placements(sweep, &axes)
}

fn placements(sweep: &SweepInput, axes: &[(String, Axis)]) -> Vec<BTreeMap<String, Value>> {
    let count = point_count(sweep, axes);
    match sweep.mode {
        SweepMode::Grid => (0..count)
            .map(|mut index| {
                // Row-major: the last axis moves fastest.
                let mut at = vec![0; axes.len()];
                for (j, (_, axis)) in axes.iter().enumerate().rev() {
                    at[j] = index % axis.count();
                    index /= axis.count();
                }
                axes.iter()
                    .zip(at)
                    .map(|((path, axis), k)| (path.clone(), axis.grid_value(k)))
                    .collect()
            })
            .collect(),
        SweepMode::Latin => {
            let fractions = latin_hypercube(count, axes.len(), sweep.seed.unwrap_or(1));
            fractions
                .iter()
                .map(|point| {
                    axes.iter()
                        .zip(point)
                        .map(|((path, axis), &u)| (path.clone(), axis.at(u)))
                        .collect()
                })
                .collect()
        }
    }
}

/// A Latin hypercube of `samples` points in [0, 1)^dims: on every axis, each of the
/// `samples` strata [k/samples, (k+1)/samples) holds exactly one point.
pub fn latin_hypercube(samples: usize, dims: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut points = vec![vec![0.0; dims]; samples];
    for j in 0..dims {
        let mut strata: Vec<usize> = (0..samples).collect();
        strata.shuffle(&mut rng);
        for (point, stratum) in points.iter_mut().zip(strata) {
            let offset: f64 = rng.random();
            point[j] = (stratum as f64 + offset) / samples as f64;
        }
    }
    points
}

/// Points of a checked spec's sweep, or evaluations (the validation included) of its
/// tuning run; None for other specs.
pub fn design_size(input: &SpecInput) -> Option<usize> {
    if let Some(tune) = &input.tune {
        return Some(tune.budget + 1);
    }
    let sweep = input.sweep.as_ref()?;
    let base = base_document(input);
    let mut c = Checker::default();
    let axes = check_axes(sweep, &base, &mut c)?;
    Some(point_count(sweep, &axes))
}

/// The cost of one evaluation of a spec ([`super::cost`]).
pub(super) fn work(spec: &Spec) -> u64 {
    super::cost::RunCost::of(spec).total().unwrap_or(u64::MAX)
}

/// Checks the spec's `sweep` or `tune` against the checked base spec; answers the
/// design's cost (the job's, [`super::cost`]), None for a spec without one. A sweep whose
/// points draw their Brownian paths on other intervals than the base's (an axis moves the
/// control period or dt and no common `sim.path_dt` is set) adds a warning at `sweep`; a
/// tuned parameter that moves the path's interval, one at `tune.parameters[j].path`.
pub(super) fn check_design(
    spec: &Spec,
    limits: &Limits,
    c: &mut Checker,
    warnings: &mut Vec<crate::sim::result::Warning>,
) -> Option<u64> {
    let input = &spec.input;
    if input.sweep.is_none() && input.tune.is_none() {
        return None;
    }
    if input.sweep.is_some() && input.tune.is_some() {
        c.fail("tune", "a spec has a sweep or a tune, not both");
        return None;
    }
    if input.convergence.is_some() {
        c.fail(
            "convergence",
            "a convergence study cannot be combined with a sweep or a tune",
        );
        return None;
    }
    let base = base_document(input);
    if let Some(sweep) = &input.sweep {
        let mut other_paths = 0;
        let cost = check_sweep(sweep, spec, &base, limits, c, &mut other_paths);
        if other_paths > 0 && spec.intensity > 0.0 {
            warnings.push(crate::sim::result::Warning {
                path: "sweep".into(),
                message: format!(
                    "{other_paths} points draw their Brownian paths on other intervals than the base's {} s (the sweep moves the control period or dt), so their members are not on the base's paths: set sim.path_dt to a common interval to pair them",
                    spec.numerics.path_interval
                ),
            });
        }
        return cost;
    }
    input
        .tune
        .as_ref()
        .and_then(|tune| super::tune::check_tune(tune, spec, &base, limits, c, warnings))
}

fn check_sweep(
    sweep: &SweepInput,
    spec: &Spec,
    base: &Value,
    limits: &Limits,
    c: &mut Checker,
    other_paths: &mut usize,
) -> Option<u64> {
    let axes = check_axes(sweep, base, c)?;
    let count = point_count(sweep, &axes);
    if count > MAX_SWEEP_POINTS {
        c.over_limit(
            "sweep",
            format!("point limit: at most {MAX_SWEEP_POINTS} points (got {count})"),
        );
        return None;
    }
    // A first estimate on the base spec's grid, before any point is checked.
    let estimate = work(spec).saturating_mul(count as u64);
    if estimate > limits.max_job_steps {
        c.over_limit(
            "sweep",
            work_reason(count, "points", spec, estimate, limits),
        );
        return None;
    }
    let mut total = 0u64;
    let mut bad = 0;
    for (k, values) in placements(sweep, &axes).iter().enumerate() {
        if c.cancelled() {
            return None;
        }
        match with_values_in(base, values, limits, c.inner()) {
            Ok(point) => {
                total = total.saturating_add(work(&point));
                if point.numerics.path_interval != spec.numerics.path_interval {
                    *other_paths += 1;
                }
            }
            Err(problems) => {
                bad += 1;
                if bad <= 3 {
                    let at: Vec<String> =
                        values.iter().map(|(p, v)| format!("{p} = {v}")).collect();
                    for p in problems {
                        let path = if p.path.is_empty() {
                            format!("sweep.points[{k}]")
                        } else {
                            format!("sweep.points[{k}].{}", p.path)
                        };
                        c.push(Problem {
                            path,
                            reason: format!("{} (at {})", p.reason, at.join(", ")),
                            ..p
                        });
                    }
                }
            }
        }
    }
    if bad > 3 {
        c.fail(
            "sweep",
            format!("{bad} of {count} points are invalid; the first three are shown"),
        );
    }
    if bad == 0 && total > limits.max_job_steps {
        c.over_limit("sweep", work_reason(count, "points", spec, total, limits));
    }
    Some(total)
}

/// The job cost limit's reason for a study: the same limit, unit and flag as a single job's
/// (SPEC 2.7), with the study's product spelled out.
pub(super) fn work_reason(
    count: usize,
    what: &str,
    spec: &Spec,
    total: u64,
    limits: &Limits,
) -> String {
    format!(
        "job cost limit: at most {} member-steps per job (raise it with `backstep serve \
         --max-job-steps` or BACKSTEP_MAX_JOB_STEPS) ({count} {what} x {} = {total})",
        limits.max_job_steps,
        super::cost::RunCost::of(spec).spelled(),
    )
}

pub use super::tune::{evaluation_seed, validation_seed};

#[cfg(test)]
mod tests {
    use super::*;

    /// Every axis of a Latin hypercube has exactly one point in each of its strata, for
    /// several sizes and seeds, and the points lie in [0, 1).
    #[test]
    fn a_latin_hypercube_has_one_point_per_stratum_on_every_axis() {
        for (samples, dims, seed) in [(1, 1, 1), (7, 3, 2), (50, 4, 9), (200, 2, 123)] {
            let points = latin_hypercube(samples, dims, seed);
            assert_eq!(points.len(), samples);
            for j in 0..dims {
                let mut strata: Vec<usize> = points
                    .iter()
                    .map(|p| {
                        assert!((0.0..1.0).contains(&p[j]));
                        (p[j] * samples as f64).floor() as usize
                    })
                    .collect();
                strata.sort_unstable();
                assert_eq!(strata, (0..samples).collect::<Vec<_>>());
            }
        }
        // The same seed places the same points; another seed others.
        assert_eq!(latin_hypercube(10, 2, 5), latin_hypercube(10, 2, 5));
        assert_ne!(latin_hypercube(10, 2, 5), latin_hypercube(10, 2, 6));
    }

    /// A grid is the row-major product of its axes; ranges include both ends; a log range
    /// spaces logarithms evenly; an array range moves every element by the same fraction.
    #[test]
    fn grid_points_are_the_product_of_the_axes() {
        let sweep: SweepInput = serde_json::from_value(serde_json::json!({
            "axes": [
                {"path": "a", "lo": 1.0, "hi": 100.0, "points": 3, "scale": "log"},
                {"path": "b", "values": [5, 6]},
                {"path": "c", "lo": [0, 10], "hi": [1, 20], "points": 2}
            ]
        }))
        .unwrap();
        let base = serde_json::json!({"a": 2.0, "b": 1, "c": [0.5, 0.5]});
        let points = point_values(&sweep, &base);
        assert_eq!(points.len(), 12);
        let a: Vec<f64> = points.iter().map(|p| p["a"].as_f64().unwrap()).collect();
        assert!((a[0] - 1.0).abs() < 1e-12 && (a[4] - 10.0).abs() < 1e-12);
        assert!((a[8] - 100.0).abs() < 1e-9);
        assert_eq!(points[1]["c"], serde_json::json!([1.0, 20.0]));
        assert_eq!(points[0]["c"], serde_json::json!([0.0, 10.0]));
        assert_eq!(points[2]["b"], serde_json::json!(6));
        assert_eq!(points[3]["a"], points[0]["a"]);
    }
}
