//! What validation reports: [`Problem`] with its field path, [`short`] numbers for the
//! messages, and the [`Checker`] that the part checks push problems into.

use crate::sim::expr::{ExprError, Expression};

use super::Limits;

/// A number for a message: at most six significant digits.
pub fn short(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let magnitude = value.abs();
    if !(1e-4..1e9).contains(&magnitude) {
        // Scientific notation, mantissa without trailing zeros: 1e-300, 2.5e12.
        let text = format!("{value:.5e}");
        let (mantissa, exponent) = text.split_once('e').expect("an exponent");
        let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
        return format!("{mantissa}e{exponent}");
    }
    let digits = 6 - 1 - value.abs().log10().floor() as i32;
    let rounded = if digits > 0 {
        let scale = 10f64.powi(digits.min(15));
        (value * scale).round() / scale
    } else {
        value.round()
    };
    format!("{rounded}")
}

/// One problem with a spec: where, and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct Problem {
    /// Field path, e.g. `controller.kb[1]`.
    pub path: String,
    /// What is wrong, with the numbers.
    pub reason: String,
    /// What the field should hold, where it is known (docs/wire.md, "Errors"): a JSON kind
    /// (`number`, `integer`, `unsigned integer`, `boolean`, `string`, `array`, `object`) or the
    /// names allowed there (an object's fields, an enum's variants, the presets).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expected: Option<Expected>,
    /// What the field held, where it is known: a JSON kind (`number`, `boolean`, `string`,
    /// `array`, `object`, `null`), or `unknown field`, `unknown variant`, `missing field`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub received: Option<String>,
    /// True when the problem is a service limit rather than an invalid value.
    #[serde(skip)]
    pub limit: bool,
}

/// What a field should hold: a JSON kind, or the names allowed there.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum Expected {
    /// A JSON kind: `number`, `integer`, `unsigned integer`, `boolean`, `string`, `array`,
    /// `object`.
    Kind(String),
    /// The names allowed: an object's fields, an enum's variants (for a missing field, the
    /// one that is missing).
    OneOf(Vec<String>),
}

impl Problem {
    pub fn new(path: impl Into<String>, reason: impl Into<String>) -> Problem {
        Problem {
            path: path.into(),
            reason: reason.into(),
            expected: None,
            received: None,
            limit: false,
        }
    }

    /// This problem with the kinds it names: what the field should hold and what it held.
    pub fn with_kinds(self, expected: Option<Expected>, received: Option<&str>) -> Problem {
        Problem {
            expected,
            received: received.map(str::to_string),
            ..self
        }
    }

    fn limit(path: impl Into<String>, reason: impl Into<String>) -> Problem {
        Problem {
            limit: true,
            ..Problem::new(path, reason)
        }
    }
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.path.is_empty(), paper_label(&self.path)) {
            (true, _) => write!(f, "{}", self.reason),
            (false, Some(label)) => write!(f, "{} ({label}): {}", self.path, self.reason),
            (false, None) => write!(f, "{}: {}", self.path, self.reason),
        }
    }
}

/// The paper's 1-based name of a 0-based path (`controller.kb[0]` is kb1), so that a
/// message says both forms once.
pub fn paper_label(path: &str) -> Option<String> {
    let last = path.rsplit('.').next()?;
    let (name, index) = last.strip_suffix(']')?.split_once('[')?;
    let k = index.parse::<usize>().ok()? + 1;
    match name {
        "kb" | "kc" | "lambda" | "sigma" | "gamma" => Some(format!("{name}{k}")),
        "x0" => Some(format!("x{k}(0)")),
        "theta0" => Some(format!("theta{k}(0)")),
        "drift" => Some(format!("f{k}")),
        "networks" => Some(format!("network {k}")),
        _ => None,
    }
}

#[cfg(test)]
mod label_tests {
    use super::paper_label;

    #[test]
    fn zero_based_paths_carry_the_papers_one_based_names() {
        assert_eq!(paper_label("controller.kb[0]").as_deref(), Some("kb1"));
        assert_eq!(paper_label("constraints.kc[1]").as_deref(), Some("kc2"));
        assert_eq!(paper_label("sim.x0[1]").as_deref(), Some("x2(0)"));
        assert_eq!(
            paper_label("controller.networks[0]").as_deref(),
            Some("network 1")
        );
        assert_eq!(paper_label("controller.beta"), None);
        assert_eq!(paper_label("controller.networks[0].width"), None);
    }
}

/// Stops a validation that nobody waits for any more (its client hung up): the checks
/// whose work grows with the spec (a study's points and candidates, the fault
/// effectiveness) look at it in every loop, and a cancelled validation ends with a problem
/// that nobody reads.
#[derive(Debug, Clone, Default)]
pub struct Cancel(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Cancel {
    pub fn cancel(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Release);
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Acquire)
    }
}

/// The reason of the problem a cancelled validation ends with.
pub const CANCELLED: &str = "validation cancelled: the client went away";

/// What one validation pass shares with the validations it runs inside itself (a
/// comparison's variants, a sweep's points): its cancellation, and the work whose result
/// depends only on its inputs, so that a study validates its base once and each point
/// only for what it changes: compiled expressions by text and variables, and the fault
/// effectiveness check by expression and time grid.
#[derive(Debug, Default)]
pub(super) struct Pass {
    cancel: Cancel,
    expressions: std::sync::Mutex<std::collections::HashMap<(String, String), Expression>>,
    effectiveness: std::sync::Mutex<std::collections::HashMap<String, Option<(f64, f64)>>>,
}

/// Entries a pass remembers of each kind; past that it computes without remembering.
const PASS_MEMORY: usize = 64;

impl Pass {
    /// The fault effectiveness check of `key` (expression, onset and time grid): its first
    /// instant outside (0, 1], or None; computed by `check` the first time.
    pub(super) fn effectiveness(
        &self,
        key: String,
        check: impl FnOnce() -> Option<(f64, f64)>,
    ) -> Option<(f64, f64)> {
        if let Some(found) = self.effectiveness.lock().expect("pass lock").get(&key) {
            return *found;
        }
        let found = check();
        let mut known = self.effectiveness.lock().expect("pass lock");
        if known.len() < PASS_MEMORY {
            known.insert(key, found);
        }
        found
    }
}

/// Collects the problems of one validation pass, in the order the part checks find them.
#[derive(Debug, Default)]
pub(super) struct Checker {
    problems: Vec<Problem>,
    pass: std::sync::Arc<Pass>,
}

impl Checker {
    /// A checker of a new pass that stops when `cancel` is set.
    pub(super) fn with_cancel(cancel: &Cancel) -> Checker {
        Checker {
            problems: Vec::new(),
            pass: std::sync::Arc::new(Pass {
                cancel: cancel.clone(),
                ..Pass::default()
            }),
        }
    }

    /// A checker for a validation inside this one (a variant, a sweep's point): the same
    /// pass, its own problems.
    pub(super) fn inner(&self) -> Checker {
        Checker {
            problems: Vec::new(),
            pass: std::sync::Arc::clone(&self.pass),
        }
    }

    /// What this pass shares with the validations inside it.
    pub(super) fn pass(&self) -> &Pass {
        &self.pass
    }

    /// True when the validation was cancelled; the first call after that records why, so
    /// that a cancelled pass never passes.
    pub(super) fn cancelled(&mut self) -> bool {
        if !self.pass.cancel.is_cancelled() {
            return false;
        }
        if !self.problems.iter().any(|p| p.reason == CANCELLED) {
            self.fail("", CANCELLED);
        }
        true
    }

    /// True while no problem has been found; later checks that need earlier parts to be
    /// sound (the kappa table, feasibility at t = 0, the variants) run only then.
    pub(super) fn is_clean(&self) -> bool {
        self.problems.is_empty()
    }

    /// Every problem found, in order.
    pub(super) fn into_problems(self) -> Vec<Problem> {
        self.problems
    }

    /// Adds a problem that is already built (a variant's, with its path prefixed).
    pub(super) fn push(&mut self, problem: Problem) {
        self.problems.push(problem);
    }

    /// An invalid value.
    pub(super) fn fail(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        self.problems.push(Problem::new(path, reason));
    }

    /// A value past a service limit ([`Limits`]) rather than an invalid one.
    pub(super) fn over_limit(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        self.problems.push(Problem::limit(path, reason));
    }

    /// The one size rule of validation: every count the spec drives (network nodes, table
    /// entries, samples, steps, member-steps) is computed with checked arithmetic (`None`
    /// when it overflows u64) and compared with its limit here, before anything of that
    /// size is allocated. Returns the count when it is within `limit`; otherwise reports
    /// `what: at most LIMIT UNIT (HOW = COUNT)` under `path` as a limit problem.
    pub(super) fn count_within(
        &mut self,
        path: &str,
        what: &str,
        unit: &str,
        count: Option<u64>,
        limit: u64,
        how: &str,
    ) -> Option<u64> {
        match count {
            Some(count) if count <= limit => Some(count),
            Some(count) => {
                self.over_limit(
                    path,
                    format!("{what}: at most {limit} {unit} ({how} = {count})"),
                );
                None
            }
            None => {
                self.over_limit(
                    path,
                    format!("{what}: at most {limit} {unit} ({how} is more than 2^64)"),
                );
                None
            }
        }
    }

    pub(super) fn finite(&mut self, path: &str, value: f64) -> bool {
        if value.is_finite() {
            true
        } else {
            self.fail(path, "must be a finite number");
            false
        }
    }

    pub(super) fn positive(&mut self, path: &str, value: f64) {
        if self.finite(path, value) && value <= 0.0 {
            self.fail(path, format!("must be > 0 (got {value})"));
        }
    }

    pub(super) fn non_negative(&mut self, path: &str, value: f64) {
        if self.finite(path, value) && value < 0.0 {
            self.fail(path, format!("must be >= 0 (got {value})"));
        }
    }

    /// Checks that `values` has `n` entries; returns true when it has.
    pub(super) fn length(&mut self, path: &str, values: &[f64], n: usize) -> bool {
        if values.len() == n {
            true
        } else {
            self.fail(
                path,
                format!(
                    "must have {n} entries, one per state (the plant has order {n}); got {}",
                    values.len()
                ),
            );
            false
        }
    }

    pub(super) fn each_finite(&mut self, path: &str, values: &[f64]) {
        for (i, &v) in values.iter().enumerate() {
            self.finite(&format!("{path}[{i}]"), v);
        }
    }

    pub(super) fn each_positive(&mut self, path: &str, values: &[f64]) {
        for (i, &v) in values.iter().enumerate() {
            self.positive(&format!("{path}[{i}]"), v);
        }
    }

    /// Compiles an expression of SPEC 5.1 over the variables `allowed` (name, slot of the
    /// environment); `rule` says which variables may be used when another one is.
    pub(super) fn expression(
        &mut self,
        path: &str,
        text: &str,
        allowed: &[(&str, usize)],
        rule: &str,
        limits: &Limits,
    ) -> Option<Expression> {
        if text.chars().count() > limits.max_expression_len {
            self.over_limit(
                path,
                format!(
                    "expression length limit: at most {} characters (got {})",
                    limits.max_expression_len,
                    text.chars().count()
                ),
            );
            return None;
        }
        let key = (
            text.to_string(),
            allowed
                .iter()
                .map(|(name, slot)| format!("{name}:{slot}"))
                .collect::<Vec<_>>()
                .join(","),
        );
        if let Some(known) = self.pass.expressions.lock().expect("pass lock").get(&key) {
            return Some(known.clone());
        }
        match Expression::compile(text, allowed) {
            Ok(e) => {
                let mut known = self.pass.expressions.lock().expect("pass lock");
                if known.len() < PASS_MEMORY {
                    known.insert(key, e.clone());
                }
                Some(e)
            }
            Err(ExprError::UnknownVariable(v)) => {
                self.fail(path, format!("uses `{v}`; {rule}"));
                None
            }
            Err(e) => {
                self.fail(path, e.to_string());
                None
            }
        }
    }
}
