//! Turning what arrives into a checked [`Spec`]: preset resolution, merge patches,
//! `--set` overrides, deserialisation with field paths, and one validation pass that
//! collects every problem (SPEC 2.7, 5.1). Nothing after this module re-checks a spec.

use serde_json::Value;

use super::actuator::{Actuator, Backlash, Fault, Hysteresis};
use super::controller::{ControlOutput, Controller, Signal};
use super::expr::{ExprError, Expression};
use super::plant::Plant;
use super::presets::{preset, preset_names};
use super::rbf::Network;
use super::reference::Reference;
use super::result::Warning;
use super::spec::*;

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
    /// True when the problem is a service limit rather than an invalid value.
    #[serde(skip)]
    pub limit: bool,
}

impl Problem {
    pub fn new(path: impl Into<String>, reason: impl Into<String>) -> Problem {
        Problem {
            path: path.into(),
            reason: reason.into(),
            limit: false,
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
        if self.path.is_empty() {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "{}: {}", self.path, self.reason)
        }
    }
}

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
        }
    }
}

/// Runs of up to this many steps tabulate the fault effectiveness kappa(t_k).
pub const KAPPA_TABLE_STEPS: u64 = 2_000_000;

/// The largest plant order.
pub const MAX_ORDER: usize = 8;
/// The largest number of inputs of one network.
pub const MAX_NETWORK_INPUTS: usize = super::controller::MAX_INPUTS;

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
    pub numerics: super::numerics::Numerics,
}

impl Spec {
    /// Number of samples a full run records.
    pub fn sample_count(&self) -> u64 {
        self.steps / self.sample_every + 1
    }

    /// The same spec with another noise seed (ensemble members).
    pub fn with_seed(&self, seed: u64) -> Spec {
        let mut spec = self.clone();
        spec.seed = seed;
        spec.input.noise.seed = seed;
        spec
    }
}

/// A request resolved to a full spec document.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The full spec document.
    pub document: Value,
    /// The preset it came from, if any.
    pub preset: Option<String>,
}

/// Resolves a job body: a full spec, or `{"preset": NAME, "overrides": {...}}` with the
/// overrides applied as a JSON merge patch (RFC 7386).
pub fn resolve_request(body: &Value) -> Result<Resolved, Vec<Problem>> {
    let Some(object) = body.as_object() else {
        return Err(vec![Problem::new(
            "",
            "the job must be a JSON object: a full spec or {\"preset\": NAME, \"overrides\": {...}}",
        )]);
    };
    if !object.contains_key("preset") {
        return Ok(Resolved {
            document: body.clone(),
            preset: None,
        });
    }
    let mut problems = Vec::new();
    for key in object.keys() {
        if key != "preset" && key != "overrides" {
            problems.push(Problem::new(
                key.clone(),
                "unknown field: a preset job has only `preset` and `overrides`",
            ));
        }
    }
    let name = match object.get("preset") {
        Some(Value::String(name)) => Some(name.clone()),
        _ => {
            problems.push(Problem::new("preset", "must be a preset name (a string)"));
            None
        }
    };
    let mut document = None;
    if let Some(name) = &name {
        match preset(name) {
            Some(spec) => document = Some(spec),
            None => problems.push(Problem::new(
                "preset",
                format!("unknown preset `{name}`: one of {}", preset_names()),
            )),
        }
    }
    let overrides = object.get("overrides").cloned().unwrap_or(Value::Null);
    if !(overrides.is_object() || overrides.is_null()) {
        problems.push(Problem::new(
            "overrides",
            "must be an object (a JSON merge patch of the spec)",
        ));
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    let mut document = document.expect("a known preset");
    if overrides.is_object() {
        json_patch::merge(&mut document, &overrides);
    }
    Ok(Resolved {
        document,
        preset: name,
    })
}

/// Applies one `--set PATH=VALUE` override: PATH is dotted with array indexes
/// (`controller.lambda.1`); VALUE is JSON, or a bare string when it does not parse as JSON.
pub fn apply_set(document: &mut Value, assignment: &str) -> Result<(), String> {
    let (path, text) = assignment
        .split_once('=')
        .ok_or_else(|| format!("`{assignment}`: expected PATH=VALUE"))?;
    let value: Value =
        serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()));
    let mut target = document;
    let parts: Vec<&str> = path.split('.').collect();
    for (depth, part) in parts.iter().enumerate() {
        let last = depth + 1 == parts.len();
        target = match target {
            Value::Array(items) => {
                let index: usize = part
                    .parse()
                    .map_err(|_| format!("`{path}`: `{part}` is not an array index"))?;
                let len = items.len();
                items
                    .get_mut(index)
                    .ok_or_else(|| format!("`{path}`: index {index} is past the end ({len})"))?
            }
            Value::Object(map) => {
                if last {
                    map.insert(part.to_string(), value);
                    return Ok(());
                }
                map.entry(part.to_string())
                    .or_insert_with(|| Value::Object(Default::default()))
            }
            Value::Null => {
                *target = Value::Object(Default::default());
                target
                    .as_object_mut()
                    .unwrap()
                    .entry(part.to_string())
                    .or_insert(Value::Null)
            }
            _ => {
                return Err(format!(
                    "`{path}`: `{part}` is inside a value, not an object"
                ))
            }
        };
        if last {
            *target = value;
            return Ok(());
        }
    }
    Ok(())
}

/// Deserialises a full spec document, reporting the path of a type error.
pub fn parse_document(document: &Value) -> Result<SpecInput, Vec<Problem>> {
    let result: Result<SpecInput, _> = serde_path_to_error::deserialize(document);
    result.map_err(|error| {
        let path = error.path().to_string();
        let path = if path == "." { String::new() } else { path };
        vec![Problem::new(path, error.inner().to_string())]
    })
}

/// Resolves, deserialises and validates a job body in one go.
pub fn prepare(body: &Value, limits: &Limits) -> Result<(Spec, Option<String>), Vec<Problem>> {
    let resolved = resolve_request(body)?;
    let input = parse_document(&resolved.document)?;
    let spec = validate(input, limits)?;
    Ok((spec, resolved.preset))
}

/// Collects problems under a path prefix.
struct Checker<'a> {
    problems: &'a mut Vec<Problem>,
}

impl Checker<'_> {
    fn fail(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        self.problems.push(Problem::new(path, reason));
    }

    fn finite(&mut self, path: &str, value: f64) -> bool {
        if value.is_finite() {
            true
        } else {
            self.fail(path, "must be a finite number");
            false
        }
    }

    fn positive(&mut self, path: &str, value: f64) {
        if self.finite(path, value) && value <= 0.0 {
            self.fail(path, format!("must be > 0 (got {value})"));
        }
    }

    fn non_negative(&mut self, path: &str, value: f64) {
        if self.finite(path, value) && value < 0.0 {
            self.fail(path, format!("must be >= 0 (got {value})"));
        }
    }

    /// Checks that `values` has `n` entries; returns true when it has.
    fn length(&mut self, path: &str, values: &[f64], n: usize) -> bool {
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

    fn each_finite(&mut self, path: &str, values: &[f64]) {
        for (i, &v) in values.iter().enumerate() {
            self.finite(&format!("{path}[{i}]"), v);
        }
    }

    fn each_positive(&mut self, path: &str, values: &[f64]) {
        for (i, &v) in values.iter().enumerate() {
            self.positive(&format!("{path}[{i}]"), v);
        }
    }
}

/// Names of the expression environment `[t, x1, .., xn, u]`.
fn environment_names(n: usize) -> Vec<String> {
    let mut names = vec!["t".to_string()];
    names.extend((1..=n).map(|i| format!("x{i}")));
    names.push("u".into());
    names
}

fn compile(
    checker: &mut Checker,
    path: &str,
    text: &str,
    allowed: &[(&str, usize)],
    rule: &str,
    limits: &Limits,
) -> Option<Expression> {
    if text.chars().count() > limits.max_expression_len {
        checker.problems.push(Problem::limit(
            path,
            format!(
                "expression length limit: at most {} characters (got {})",
                limits.max_expression_len,
                text.chars().count()
            ),
        ));
        return None;
    }
    match Expression::compile(text, allowed) {
        Ok(e) => Some(e),
        Err(ExprError::UnknownVariable(v)) => {
            checker.fail(path, format!("uses `{v}`; {rule}"));
            None
        }
        Err(e) => {
            checker.fail(path, e.to_string());
            None
        }
    }
}

/// Validates a deserialised spec and compiles it. Every problem is reported with its path.
pub fn validate(input: SpecInput, limits: &Limits) -> Result<Spec, Vec<Problem>> {
    let mut problems = Vec::new();
    let spec = validate_into(&input, limits, &mut problems);
    match spec {
        Some(spec) if problems.is_empty() => Ok(spec),
        _ => Err(problems),
    }
}

fn validate_into(input: &SpecInput, limits: &Limits, problems: &mut Vec<Problem>) -> Option<Spec> {
    let mut c = Checker { problems };
    let names = environment_names(MAX_ORDER);

    // Plant and its order n.
    let (n, plant) = match &input.plant {
        PlantInput::Example1 => (2, Some(Plant::Example1)),
        PlantInput::Manipulator {
            mass,
            length,
            gravity,
            damping,
        } => {
            c.positive("plant.mass", *mass);
            c.positive("plant.length", *length);
            c.finite("plant.gravity", *gravity);
            c.non_negative("plant.damping", *damping);
            (
                2,
                Some(Plant::Manipulator {
                    mass: *mass,
                    length: *length,
                    gravity: *gravity,
                    damping: *damping,
                }),
            )
        }
        PlantInput::Custom { drift, diffusion } => {
            let n = drift.len();
            if n == 0 || n > MAX_ORDER {
                c.fail(
                    "plant.drift",
                    format!("must have 1 to {MAX_ORDER} expressions (got {n})"),
                );
                return None;
            }
            if diffusion.len() != n {
                c.fail(
                    "plant.diffusion",
                    format!(
                        "must have {n} expressions, one per drift (got {})",
                        diffusion.len()
                    ),
                );
            }
            let env: Vec<String> = environment_names(n);
            let u_slot = n + 1;
            let mut compiled_drift = Vec::new();
            let mut compiled_diffusion = Vec::new();
            for (i, text) in drift.iter().enumerate() {
                // Pure-feedback form: f_i(x_1..x_{i+1}), and f_n(x_1..x_n, u).
                let highest = (i + 2).min(n);
                let mut allowed: Vec<(&str, usize)> = (0..=highest)
                    .map(|slot| (env[slot].as_str(), slot))
                    .collect();
                let rule = if i + 1 == n {
                    allowed.push(("u", u_slot));
                    format!("drift {} may use t, x1..x{n} and u", i + 1)
                } else {
                    format!(
                        "drift {} may use t and x1..x{} only (pure-feedback form); u enters the last drift only",
                        i + 1,
                        highest
                    )
                };
                let path = format!("plant.drift[{i}]");
                if let Some(e) = compile(&mut c, &path, text, &allowed, &rule, limits) {
                    compiled_drift.push(e);
                }
            }
            for (i, text) in diffusion.iter().enumerate().take(n) {
                let allowed: Vec<(&str, usize)> =
                    (0..=i + 1).map(|slot| (env[slot].as_str(), slot)).collect();
                let rule = format!("diffusion {} may use t and x1..x{} only", i + 1, i + 1);
                let path = format!("plant.diffusion[{i}]");
                if let Some(e) = compile(&mut c, &path, text, &allowed, &rule, limits) {
                    compiled_diffusion.push(e);
                }
            }
            let complete = compiled_drift.len() == n && compiled_diffusion.len() == n;
            (
                n,
                complete.then_some(Plant::Custom {
                    drift: compiled_drift,
                    diffusion: compiled_diffusion,
                }),
            )
        }
    };

    // Reference.
    c.finite("reference.offset", input.reference.offset);
    for (k, sine) in input.reference.sines.iter().enumerate() {
        c.finite(&format!("reference.sines[{k}].amplitude"), sine.amplitude);
        c.finite(&format!("reference.sines[{k}].frequency"), sine.frequency);
        c.finite(&format!("reference.sines[{k}].phase"), sine.phase);
    }
    let reference = Reference {
        offset: input.reference.offset,
        sines: input
            .reference
            .sines
            .iter()
            .map(|s| (s.amplitude, s.frequency, s.phase))
            .collect(),
    };

    // Constraints.
    let kc = input.constraints.as_ref().map(|k| k.kc.clone());
    if let Some(kc) = &kc {
        if c.length("constraints.kc", kc, n) {
            c.each_positive("constraints.kc", kc);
        }
    }

    // Controller.
    let ctl = &input.controller;
    // The law has |z|^(4 beta - 3): the theorem needs 3/4 < beta <= 1 (SPEC 6.4).
    if c.finite("controller.beta", ctl.beta) && !(ctl.beta > 0.75 && ctl.beta <= 1.0) {
        c.fail(
            "controller.beta",
            format!(
                "must be in (3/4, 1] (got {}): the law has |z|^(4 beta - 3); 1 gives the baseline law",
                ctl.beta
            ),
        );
    }
    for (path, values, may_be_zero) in [
        ("controller.lambda", &ctl.lambda, false),
        ("controller.sigma", &ctl.sigma, true),
        ("controller.gamma", &ctl.gamma, false),
        ("controller.kb", &ctl.kb, false),
    ] {
        if c.length(path, values, n) {
            for (i, &v) in values.iter().enumerate() {
                let p = format!("{path}[{i}]");
                if may_be_zero {
                    c.non_negative(&p, v);
                } else {
                    c.positive(&p, v);
                }
            }
        }
    }
    let theta0 = ctl.theta0.clone().unwrap_or_else(|| vec![0.0; n]);
    if c.length("controller.theta0", &theta0, n) {
        c.each_finite("controller.theta0", &theta0);
    }
    let mut networks = Vec::new();
    let mut network_inputs = Vec::new();
    if ctl.networks.len() != n {
        c.fail(
            "controller.networks",
            format!(
                "must have {n} networks, one per step of the design (got {})",
                ctl.networks.len()
            ),
        );
    }
    for (j, net) in ctl.networks.iter().enumerate().take(n) {
        let path = format!("controller.networks[{j}]");
        let dims = net.inputs.len();
        let mut signals = Vec::new();
        if dims == 0 || dims > MAX_NETWORK_INPUTS {
            c.fail(
                format!("{path}.inputs"),
                format!("must name 1 to {MAX_NETWORK_INPUTS} signals (got {dims})"),
            );
        }
        for (k, name) in net.inputs.iter().enumerate() {
            match Signal::parse(name, n, j) {
                Ok(s) => signals.push(s),
                Err(reason) => c.fail(format!("{path}.inputs[{k}]"), reason),
            }
        }
        c.positive(&format!("{path}.width"), net.width);
        if net.width > 0.0 && !(2.0 / (net.width * net.width)).is_finite() {
            c.fail(
                format!("{path}.width"),
                format!(
                    "is too small to compute with (got {}); use at least 1e-150",
                    short(net.width)
                ),
            );
        }
        let network = match (&net.grid, &net.centres) {
            (Some(grid), None) => {
                let ok_lo = c.finite(&format!("{path}.grid.lo"), grid.lo);
                let ok_hi = c.finite(&format!("{path}.grid.hi"), grid.hi);
                if grid.per_axis == 0 {
                    c.fail(format!("{path}.grid.per_axis"), "must be >= 1");
                } else if ok_lo && ok_hi && grid.per_axis > 1 && grid.lo >= grid.hi {
                    c.fail(
                        format!("{path}.grid.hi"),
                        format!("must be > lo = {} (got {})", grid.lo, grid.hi),
                    );
                }
                let nodes = (grid.per_axis as f64).powi(dims as i32);
                if nodes > limits.max_nodes as f64 {
                    c.problems.push(Problem::limit(
                        format!("{path}.grid.per_axis"),
                        format!(
                            "network node limit: at most {} nodes (per_axis^{dims} = {nodes})",
                            limits.max_nodes
                        ),
                    ));
                }
                Some(Network::grid(
                    dims,
                    grid.lo,
                    grid.hi,
                    grid.per_axis,
                    net.width,
                ))
            }
            (None, Some(centres)) => {
                if centres.is_empty() {
                    c.fail(format!("{path}.centres"), "must list at least one centre");
                }
                if centres.len() as u64 > limits.max_nodes {
                    c.problems.push(Problem::limit(
                        format!("{path}.centres"),
                        format!(
                            "network node limit: at most {} nodes (got {})",
                            limits.max_nodes,
                            centres.len()
                        ),
                    ));
                }
                for (k, centre) in centres.iter().enumerate() {
                    let p = format!("{path}.centres[{k}]");
                    if centre.len() != dims {
                        c.fail(
                            p,
                            format!(
                                "must have {dims} values, one per input (got {})",
                                centre.len()
                            ),
                        );
                    } else if centre.iter().any(|v| !v.is_finite()) {
                        c.fail(p, "must be finite numbers");
                    }
                }
                Some(Network::list(dims, centres, net.width))
            }
            _ => {
                c.fail(path.clone(), "give exactly one of `grid` and `centres`");
                None
            }
        };
        if let Some(network) = network {
            networks.push(network);
        }
        network_inputs.push(signals);
    }

    // Actuator.
    let env_names: Vec<(&str, usize)> = (0..=n).map(|slot| (names[slot].as_str(), slot)).collect();
    let hysteresis = match &input.actuator.hysteresis {
        HysteresisInput::None => Hysteresis::None,
        HysteresisInput::BacklashLike {
            alpha,
            c: slope,
            b1,
            rho0,
        } => {
            let p = "actuator.hysteresis";
            c.non_negative(&format!("{p}.alpha"), *alpha);
            c.finite(&format!("{p}.rho0"), *rho0);
            if c.finite(&format!("{p}.b1"), *b1) && *b1 <= 0.0 {
                c.fail(format!("{p}.b1"), format!("must be > 0 (got {b1})"));
            }
            if c.finite(&format!("{p}.c"), *slope) && *slope <= *b1 {
                c.fail(
                    format!("{p}.c"),
                    format!("must be > b1 = {b1} (got {slope}): the model needs c > B1 > 0"),
                );
            }
            Hysteresis::Backlash(Backlash {
                alpha: *alpha,
                c: *slope,
                b1: *b1,
            })
        }
    };
    let rho0 = match &input.actuator.hysteresis {
        HysteresisInput::BacklashLike { rho0, .. } => *rho0,
        HysteresisInput::None => 0.0,
    };
    let mut fault = None;
    let mut fault_ok = true;
    if let Some(f) = &input.actuator.fault {
        let p = "actuator.fault";
        c.finite(&format!("{p}.onset"), f.onset);
        let effectiveness = compile(
            &mut c,
            &format!("{p}.effectiveness"),
            &f.effectiveness,
            &env_names[..1],
            "the effectiveness kappa(t) may use t only",
            limits,
        );
        let bias = compile(
            &mut c,
            &format!("{p}.bias"),
            &f.bias,
            &env_names,
            &format!("the bias omega(t, x) may use t and x1..x{n}"),
            limits,
        );
        match (effectiveness, bias) {
            (Some(effectiveness), Some(bias)) => {
                fault = Some(Fault {
                    onset: f.onset,
                    effectiveness,
                    bias,
                    hysteresis_before_onset: f.hysteresis_before_onset,
                    kappa_table: None,
                })
            }
            _ => fault_ok = false,
        }
    }

    // Noise.
    c.non_negative("noise.intensity", input.noise.intensity);

    // Time stepping.
    let s = &input.sim;
    c.positive("sim.t_end", s.t_end);
    c.positive("sim.dt", s.dt);
    c.positive("sim.settling_band", s.settling_band);
    let mut steps = 0u64;
    let mut sample_every = 1u64;
    if s.t_end.is_finite() && s.dt.is_finite() && s.t_end > 0.0 && s.dt > 0.0 {
        let ratio = s.t_end / s.dt;
        if s.dt > s.t_end {
            c.fail(
                "sim.dt",
                format!("must be <= t_end = {} (got {})", s.t_end, s.dt),
            );
        } else if ratio > limits.max_steps as f64 {
            c.problems.push(Problem::limit(
                "sim.dt",
                format!(
                    "step limit: at most {} steps per run (t_end / dt = {ratio:.0})",
                    limits.max_steps
                ),
            ));
        } else {
            steps = ratio.round() as u64;
        }
        if c.finite("sim.sample_dt", s.sample_dt) {
            let every = s.sample_dt / s.dt;
            if s.sample_dt <= 0.0 {
                c.fail(
                    "sim.sample_dt",
                    format!("must be > 0 (got {})", s.sample_dt),
                );
            } else if every.round() < 1.0 || (every - every.round()).abs() > 1e-9 * every {
                c.fail(
                    "sim.sample_dt",
                    format!(
                        "must be a whole multiple of dt = {} (got {}, {} steps)",
                        short(s.dt),
                        short(s.sample_dt),
                        short(every)
                    ),
                );
            } else {
                sample_every = every.round() as u64;
                let samples = steps / sample_every + 1;
                if steps > 0 && samples > limits.max_samples {
                    c.problems.push(Problem::limit(
                        "sim.sample_dt",
                        format!(
                            "sample limit: at most {} samples per run (got {samples})",
                            limits.max_samples
                        ),
                    ));
                }
            }
        }
    }
    if c.length("sim.x0", &s.x0, n) {
        c.each_finite("sim.x0", &s.x0);
    }

    // Ensemble and comparison (the variants are checked as whole specs below).
    if let Some(e) = &input.ensemble {
        if e.runs == 0 {
            c.fail("ensemble.runs", "must be >= 1");
        } else if e.runs > limits.max_runs {
            c.problems.push(Problem::limit(
                "ensemble.runs",
                format!(
                    "ensemble limit: at most {} runs (got {})",
                    limits.max_runs, e.runs
                ),
            ));
        }
    }

    // The fault effectiveness must lie in (0, 1] over the run (Assumption 3). It depends
    // on t alone, so for runs of up to KAPPA_TABLE_STEPS steps it is tabulated at every
    // step t_k = k dt (checked there, and looked up by the stepper); longer runs check it
    // on the sample grid and evaluate it as they go.
    if let (Some(f), true) = (&mut fault, c.problems.is_empty()) {
        let kappa_at = |t: f64| {
            let mut env = [0.0; MAX_ORDER + 2];
            env[0] = t;
            f.effectiveness.eval(&env)
        };
        let mut bad = None;
        if steps <= KAPPA_TABLE_STEPS {
            let table: Vec<f64> = (0..=steps)
                .map(|k| {
                    let t = k as f64 * s.dt;
                    if t < f.onset {
                        return f64::NAN;
                    }
                    let kappa = kappa_at(t);
                    if bad.is_none() && !(kappa > 0.0 && kappa <= 1.0) {
                        bad = Some((t, kappa));
                    }
                    kappa
                })
                .collect();
            f.kappa_table = Some(table.into());
        } else {
            let count = steps / sample_every;
            for k in 0..=count {
                let t = (k * sample_every) as f64 * s.dt;
                let kappa = kappa_at(t);
                if t >= f.onset && !(kappa > 0.0 && kappa <= 1.0) {
                    bad = Some((t, kappa));
                    break;
                }
            }
        }
        if let Some((t, kappa)) = bad {
            c.fail(
                "actuator.fault.effectiveness",
                format!(
                    "must lie in (0, 1] from the onset to t_end; kappa({}) = {}",
                    short(t),
                    short(kappa)
                ),
            );
        }
    }

    // Numerics: scheme, control period, Brownian path, convergence levels (SPEC 6.1–6.3).
    let mut numeric_warnings = Vec::new();
    let numerics = super::numerics::check(
        input,
        plant.as_ref(),
        s.dt,
        steps,
        limits,
        c.problems,
        &mut numeric_warnings,
    );

    if !c.problems.is_empty() || !fault_ok {
        return None;
    }
    let plant = plant?;
    let numerics = numerics?;
    let controller = Controller::new(
        ctl.beta,
        [
            ctl.lambda.clone(),
            ctl.sigma.clone(),
            ctl.gamma.clone(),
            ctl.kb.clone(),
        ],
        networks,
        network_inputs,
    );

    // Feasibility at t = 0 (SPEC 2.7): the barrier functions need |z_i(0)| < kb_i.
    let mut out = ControlOutput::new(n);
    if let Err(crossed) = controller.evaluate(&s.x0, &theta0, &reference.at(0.0), &mut out) {
        let i = crossed.channel + 1;
        if !crossed.z.is_finite() {
            c.fail(
                "sim.x0",
                format!(
                    "the law is not finite at t = 0: z{i}(0) = {} (check the gains, network widths and grids of the earlier steps)",
                    crossed.z
                ),
            );
            return None;
        }
        let mut reason = format!(
            "infeasible initial state: z{i}(0) = {:.4} lies outside its barrier, |z{i}(0)| must be < kb{i} = {}",
            crossed.z, crossed.kb
        );
        if i > 1 {
            reason.push_str(&format!(
                " (z{i}(0) = x{i}(0) - alpha{}(0) with alpha{}(0) = {:.4}); start closer to the reference or widen kb{i}",
                i - 1,
                i - 1,
                out.alpha[i - 2]
            ));
        }
        c.fail("sim.x0", reason);
        return None;
    }

    // Warnings (SPEC 2.7): the run goes ahead.
    let mut warnings = numeric_warnings;
    if let Some(kc) = &kc {
        let bound = reference.bound();
        if ctl.kb[0] > kc[0] - bound {
            warnings.push(Warning {
                path: "controller.kb[0]".into(),
                message: format!(
                    "kb1 = {} > kc1 - max|yd| = {} - {} = {}: the guarantee |x1| < kc1 needs kb1 <= kc1 - max|yd|",
                    ctl.kb[0],
                    kc[0],
                    short(bound),
                    short(kc[0] - bound)
                ),
            });
        }
        for (i, (&kb, &kci)) in ctl.kb.iter().zip(kc).enumerate().skip(1) {
            if kb > kci {
                warnings.push(Warning {
                    path: format!("controller.kb[{i}]"),
                    message: format!(
                        "kb{} = {} > kc{} = {}: the guarantee |x{}| < kc{} needs kb{} = kc{} - A{} with |alpha{}| < A{}",
                        i + 1, kb, i + 1, kci, i + 1, i + 1, i + 1, i + 1, i + 1, i, i + 1
                    ),
                });
            }
        }
    }
    if let Plant::Custom { drift, .. } = &plant {
        if !drift[n - 1].variables().iter().any(|v| v == "u") {
            warnings.push(Warning {
                path: format!("plant.drift[{}]", n - 1),
                message: "the last drift does not use u: the control has no effect".into(),
            });
        }
    }

    let mut spec = Spec {
        input: input.clone(),
        n,
        plant,
        reference,
        kc,
        controller,
        theta0,
        actuator: Actuator {
            hysteresis,
            fault,
            rho0,
        },
        intensity: input.noise.intensity,
        seed: input.noise.seed,
        channels: input.noise.channels,
        t_end: s.t_end,
        dt: s.dt,
        steps,
        sample_every,
        sample_dt: s.sample_dt,
        x0: s.x0.clone(),
        on_state_violation: s.on_state_violation,
        settling_band: s.settling_band,
        warnings,
        variants: Vec::new(),
        numerics,
    };
    spec.input.controller.theta0 = Some(spec.theta0.clone());

    // Comparison variants: the base with each merge patch, checked as whole specs.
    if let Some(variants) = &input.compare {
        if variants.len() > limits.max_variants {
            c.problems.push(Problem::limit(
                "compare",
                format!(
                    "variant limit: at most {} variants (got {})",
                    limits.max_variants,
                    variants.len()
                ),
            ));
            return None;
        }
        let mut base = serde_json::to_value(input).expect("a spec serialises");
        if let Some(map) = base.as_object_mut() {
            map.remove("compare");
        }
        let mut seen = std::collections::HashSet::new();
        for (k, variant) in variants.iter().enumerate() {
            let path = format!("compare[{k}]");
            if variant.name.trim().is_empty() || variant.name == "base" {
                c.fail(
                    format!("{path}.name"),
                    "must be a non-empty name other than `base`",
                );
            } else if !seen.insert(variant.name.clone()) {
                c.fail(
                    format!("{path}.name"),
                    format!("`{}` names two variants", variant.name),
                );
            }
            if !(variant.overrides.is_object() || variant.overrides.is_null()) {
                c.fail(
                    format!("{path}.overrides"),
                    "must be an object (a JSON merge patch)",
                );
                continue;
            }
            let mut document = base.clone();
            if variant.overrides.is_object() {
                json_patch::merge(&mut document, &variant.overrides);
            }
            let prefix = format!("{path}.overrides");
            let result = parse_document(&document).and_then(|v| {
                if v.ensemble != input.ensemble {
                    return Err(vec![Problem::new(
                        "ensemble",
                        "a variant runs on the base's ensemble; it may not change it",
                    )]);
                }
                if v.noise.seed != input.noise.seed {
                    return Err(vec![Problem::new(
                        "noise.seed",
                        "a variant runs on the base's noise paths; it may not change the seed",
                    )]);
                }
                validate(v, limits)
            });
            match result {
                Ok(variant_spec) => spec.variants.push((variant.name.clone(), variant_spec)),
                Err(inner) => {
                    for p in inner {
                        c.problems.push(Problem {
                            path: if p.path.is_empty() {
                                prefix.clone()
                            } else {
                                format!("{prefix}.{}", p.path)
                            },
                            ..p
                        });
                    }
                }
            }
        }
        if !c.problems.is_empty() {
            return None;
        }
    }
    Some(spec)
}
