//! Design studies as they arrive (SPEC 6.5): the `sweep` and `tune` parts of a job spec.
//!
//! A sweep runs the spec at points of a grid or a Latin hypercube over some of its numeric
//! fields; tuning searches such fields for the smallest value of a metric under bounds on
//! others. Both are checked in `sim::validate::sweep`; the study engine that runs them is
//! `crate::study::sweep` and `crate::study::tune`.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// How a sweep places its points.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum SweepMode {
    /// Every combination of the axes' values (the product of their point counts).
    #[default]
    Grid,
    /// `samples` points of a Latin hypercube over the axes' ranges: each axis's range cut
    /// into `samples` equal strata (in log space for a log axis), one point in each.
    Latin,
}

/// How an axis or a tuned parameter spaces its values between lo and hi.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum AxisScale {
    /// Evenly spaced values.
    #[default]
    Linear,
    /// Evenly spaced logarithms (lo and hi must be > 0).
    Log,
}

/// A sweep over numeric fields of the spec (SPEC 6.5).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepInput {
    /// `grid` (default) or `latin`.
    #[serde(default)]
    pub mode: SweepMode,
    /// The swept fields, one axis each.
    pub axes: Vec<AxisInput>,
    /// Points of a `latin` sweep (required there; not used by a grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// Seed of a `latin` sweep's placement (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// One axis of a sweep: a field path with listed values, or a range.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AxisInput {
    /// A numeric field of the spec, dotted with array indexes (`controller.lambda.0`), or a
    /// whole array of numbers (`controller.lambda`).
    pub path: String,
    /// The values to run, in order: numbers, or arrays of numbers for an array field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Object>>)]
    pub values: Option<Vec<serde_json::Value>>,
    /// The low end of a range: a number, or an array (element by element) for an array field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub lo: Option<serde_json::Value>,
    /// The high end of a range (> lo, element by element).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub hi: Option<serde_json::Value>,
    /// Values of a grid axis over [lo, hi], both ends included (>= 1; 1 gives lo).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<usize>,
    /// `linear` (default) or `log`.
    #[serde(default)]
    pub scale: AxisScale,
}

/// Gain tuning under chance constraints (SPEC 6.5).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TuneInput {
    /// The tuned fields with their bounds; the spec's own values are the first candidate.
    pub parameters: Vec<ParameterInput>,
    /// The metric whose ensemble mean is minimised (`output_index`, ...,
    /// `p_barrier_crossed`, `p_state_violation`).
    pub minimize: String,
    /// Bounds on the ensemble means (or probabilities) of other metrics.
    #[serde(default)]
    pub subject_to: Vec<ConstraintInput>,
    /// Evaluations (ensembles) the search may spend, the first candidate included (>= 1).
    pub budget: usize,
    /// Seed of the validation ensemble, run on fresh paths (default: the ensemble seed + 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// One tuned field.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ParameterInput {
    /// A numeric field of the spec, dotted with array indexes (`controller.lambda.0`).
    pub path: String,
    /// The smallest value tried.
    pub lo: f64,
    /// The largest value tried (> lo).
    pub hi: f64,
    /// `linear` (default) or `log`: the search moves in log space (lo > 0).
    #[serde(default)]
    pub scale: AxisScale,
}

/// A bound on one metric of a candidate's ensemble.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ConstraintInput {
    /// The metric (as in `minimize`).
    pub metric: String,
    /// The largest allowed mean (or probability).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// The smallest allowed mean (or probability).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
}
