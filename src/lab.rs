//! What a lab needs beside the exercises themselves (SPEC 6.6): an exercise's goal, graded
//! from a finished job's summary or ensemble statistics, and what a job changed against the
//! preset it came from. Both are computed when a job is read, from what the store holds
//! already (the spec, the preset's name, the summary and statistics), so nothing new is
//! stored and a goal edited between two starts grades every job by the new goal.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

use crate::jobs::JobStatus;
use crate::sim::Summary;
use crate::study::Statistics;

/// What an exercise asks of a job (the `goal` of an exercise file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// The least ensemble size graded: 1 grades single runs, more asks for an ensemble of
    /// at least that many members (default 1).
    #[serde(default = "one")]
    pub runs: usize,
    /// Every check must hold for the goal to pass.
    pub checks: Vec<GoalCheck>,
}

fn one() -> usize {
    1
}

/// One bound on a metric: of the summary (SPEC 2.6) for a single run, of the statistics of
/// the base variant (SPEC 5.5) for an ensemble.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GoalCheck {
    /// A metric of the summary (`output_index`, `settling_time`, `max_abs_z[0]`, ...) or an
    /// outcome of the statistics (`p_barrier_crossed`, `p_settled`, ...).
    pub metric: String,
    /// For an ensemble: `mean` (default), `min`, `max`, `sd`, `ci95_low` or `ci95_high` of
    /// a metric; `p` (default), `ci95_low` or `ci95_high` of an outcome. Not used for a
    /// single run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stat: Option<String>,
    /// The value must be below this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
    /// The value must be above this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
}

/// The outcomes of the statistics, and the job statuses that make them 1 for a single run.
const OUTCOMES: [(&str, JobStatus); 4] = [
    ("p_barrier_crossed", JobStatus::BarrierCrossed),
    ("p_completed", JobStatus::Completed),
    ("p_diverged", JobStatus::Diverged),
    ("p_state_violation", JobStatus::StateViolation),
];
const STATS: [&str; 6] = ["mean", "min", "max", "sd", "ci95_low", "ci95_high"];

impl Goal {
    /// Checks a goal as an exercise file gives it; each problem names its field.
    pub fn check(&self) -> Result<(), String> {
        if self.runs == 0 || self.runs > 10_000 {
            return Err(format!(
                "`goal.runs`: must be 1 to 10000 (got {})",
                self.runs
            ));
        }
        if self.checks.is_empty() || self.checks.len() > 20 {
            return Err("`goal.checks`: 1 to 20 checks".into());
        }
        for (k, check) in self.checks.iter().enumerate() {
            let at = format!("`goal.checks[{k}]");
            let base = check.metric.split('[').next().unwrap_or_default();
            let outcome = base.starts_with("p_");
            let known = if outcome {
                OUTCOMES.iter().any(|(name, _)| *name == base) || base == "p_settled"
            } else {
                crate::study::Metric::ALL.iter().any(|m| m.name() == base)
            };
            if !known {
                return Err(format!(
                    "{at}.metric`: unknown metric `{}` (a metric of the summary or an outcome such as p_barrier_crossed)",
                    check.metric
                ));
            }
            if let Some(stat) = &check.stat {
                let allowed: &[&str] = if outcome {
                    &["p", "ci95_low", "ci95_high"]
                } else {
                    &STATS
                };
                if !allowed.contains(&stat.as_str()) {
                    return Err(format!(
                        "{at}.stat`: `{stat}` is not one of {}",
                        allowed.join(", ")
                    ));
                }
            }
            match (check.below, check.above) {
                (None, None) => return Err(format!("{at}`: give `below` or `above`")),
                (Some(b), _) | (_, Some(b)) if !b.is_finite() => {
                    return Err(format!("{at}`: the bound must be a finite number"))
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// How a finished job of an exercise meets its goal.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct Grade {
    /// False when the job cannot be graded (see `reason`).
    pub graded: bool,
    /// Whether every check holds; absent when not graded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub passed: Option<bool>,
    /// Each check with the job's value; empty when not graded.
    pub checks: Vec<CheckResult>,
    /// Why the job is not graded (an ensemble smaller than the goal's `runs`, a job that
    /// did not finish).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// One check of a goal with the job's value.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct CheckResult {
    pub metric: String,
    /// The statistic graded; absent for a single run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stat: Option<String>,
    /// The job's value; null when the job has none (a run that never settled).
    pub value: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
    pub ok: bool,
}

impl Grade {
    fn not_graded(reason: impl Into<String>) -> Grade {
        Grade {
            graded: false,
            passed: None,
            checks: Vec::new(),
            reason: Some(reason.into()),
        }
    }

    /// How many checks hold: what makes one grade better than another.
    pub fn checks_ok(&self) -> usize {
        self.checks.iter().filter(|c| c.ok).count()
    }
}

/// Grades a job that ended: None while it runs; not graded when it was cancelled, failed
/// or is an ensemble smaller than the goal asks.
pub fn grade(
    goal: &Goal,
    status: JobStatus,
    summary: Option<&Summary>,
    statistics: Option<&Statistics>,
) -> Option<Grade> {
    if !status.is_final() {
        return None;
    }
    if matches!(status, JobStatus::Cancelled | JobStatus::Failed) {
        return Some(Grade::not_graded(format!(
            "the job was {}: only a finished run is graded",
            status.as_str()
        )));
    }
    let base = match statistics {
        Some(statistics) => {
            if statistics.runs < goal.runs {
                return Some(Grade::not_graded(format!(
                    "an ensemble of {} members; the goal grades ensembles of at least {}",
                    statistics.runs, goal.runs
                )));
            }
            match statistics.variants.get("base") {
                Some(base) => Some(serde_json::to_value(base).unwrap_or(Value::Null)),
                None => return Some(Grade::not_graded("the statistics have no base variant")),
            }
        }
        None if goal.runs > 1 => {
            return Some(Grade::not_graded(format!(
                "a single run; the goal grades ensembles of at least {} members (`ensemble.runs`)",
                goal.runs
            )))
        }
        None => None,
    };
    let summary = match (&base, summary) {
        (None, Some(summary)) => Some(serde_json::to_value(summary).unwrap_or(Value::Null)),
        (None, None) => return Some(Grade::not_graded("the job has no summary")),
        _ => None,
    };
    let checks: Vec<CheckResult> = goal
        .checks
        .iter()
        .map(|check| {
            let (name, index) = split_index(&check.metric);
            let (value, stat) = match &base {
                Some(base) => {
                    let outcome = name.starts_with("p_");
                    let stat = check
                        .stat
                        .clone()
                        .unwrap_or_else(|| if outcome { "p" } else { "mean" }.to_string());
                    let mut node = base.get(name);
                    if let (Some(Value::Array(items)), Some(k)) = (node, index) {
                        node = items.get(k);
                    } else if let Some(Value::Array(items)) = node {
                        node = items.first();
                    }
                    let value = node.and_then(|node| match stat.as_str() {
                        "ci95_low" => node.get("ci95").and_then(|c| c.get(0)),
                        "ci95_high" => node.get("ci95").and_then(|c| c.get(1)),
                        stat => node.get(stat),
                    });
                    (value.and_then(Value::as_f64), Some(stat))
                }
                None => {
                    let outcome = OUTCOMES.iter().find(|(o, _)| *o == name);
                    let value = match outcome {
                        Some((_, which)) => Some(if *which == status { 1.0 } else { 0.0 }),
                        None if name == "p_settled" => summary
                            .as_ref()
                            .and_then(|s| s.get("settled"))
                            .and_then(Value::as_bool)
                            .map(|settled| if settled { 1.0 } else { 0.0 }),
                        None => {
                            let node = summary.as_ref().and_then(|s| s.get(name));
                            match node {
                                Some(Value::Array(items)) => items.get(index.unwrap_or(0)),
                                node => node,
                            }
                            .and_then(Value::as_f64)
                        }
                    };
                    (value, None)
                }
            };
            let ok = value.is_some_and(|v| {
                check.below.is_none_or(|b| v < b) && check.above.is_none_or(|a| v > a)
            });
            CheckResult {
                metric: check.metric.clone(),
                stat,
                value,
                below: check.below,
                above: check.above,
                ok,
            }
        })
        .collect();
    Some(Grade {
        graded: true,
        passed: Some(checks.iter().all(|c| c.ok)),
        checks,
        reason: None,
    })
}

/// `max_abs_z[1]` as (`max_abs_z`, Some(1)).
fn split_index(metric: &str) -> (&str, Option<usize>) {
    match metric.split_once('[') {
        Some((name, rest)) => (name, rest.trim_end_matches(']').parse().ok()),
        None => (metric, None),
    }
}

/// One field a job changed against its preset.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct Change {
    /// The field, dotted with array indexes in brackets (`controller.lambda[0]`).
    pub path: String,
    /// The preset's value; absent when the preset has no such field.
    #[schema(value_type = Option<Object>)]
    pub from: Option<Value>,
    /// The job's value; absent when the job leaves out a field the preset has.
    #[schema(value_type = Option<Object>)]
    pub to: Option<Value>,
}

/// The fields in which `document` differs from `preset`, in document order; numbers equal
/// as numbers (20 and 20.0 are one value). Arrays of the same length compare element by
/// element, others as a whole.
pub fn changes(preset: &Value, document: &Value) -> Vec<Change> {
    let mut out = Vec::new();
    diff("", preset, document, &mut out);
    out
}

fn diff(path: &str, from: &Value, to: &Value, out: &mut Vec<Change>) {
    match (from, to) {
        (Value::Object(a), Value::Object(b)) => {
            for (key, value) in b {
                let at = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                match a.get(key) {
                    Some(old) => diff(&at, old, value, out),
                    None if value.is_null() => {}
                    None => out.push(Change {
                        path: at,
                        from: None,
                        to: Some(value.clone()),
                    }),
                }
            }
            for (key, value) in a {
                if !b.contains_key(key) && !value.is_null() {
                    let at = if path.is_empty() {
                        key.clone()
                    } else {
                        format!("{path}.{key}")
                    };
                    out.push(Change {
                        path: at,
                        from: Some(value.clone()),
                        to: None,
                    });
                }
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (k, (old, new)) in a.iter().zip(b).enumerate() {
                diff(&format!("{path}[{k}]"), old, new, out);
            }
        }
        (a, b) if same(a, b) => {}
        (a, b) => out.push(Change {
            path: path.to_string(),
            from: Some(a.clone()),
            to: Some(b.clone()),
        }),
    }
}

/// JSON equality with numbers compared as numbers: 20 and 20.0 are the same value.
pub fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y,
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(key, value)| y.get(key).is_some_and(|other| same(value, other)))
        }
        (a, b) => a == b,
    }
}

/// A spec's fields as its parsed form writes them (defaults filled in), so that two specs
/// compare field by field whatever their documents left out. None when it does not parse.
pub fn normalised(document: &Value) -> Option<Value> {
    let input = crate::sim::parse_document(document).ok()?;
    serde_json::to_value(input).ok()
}
