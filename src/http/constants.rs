//! `GET /api/constants` (SPEC 5.4): what a client would otherwise copy from the code. The
//! statuses and whether each is final, the summary metrics with their help and units, the
//! presets, and for every spec field its help text, default and allowed values.
//!
//! Nothing here is written twice: the help texts are the doc comments that the OpenAPI
//! description carries, the defaults are what serde fills in for a field left out, and the
//! statuses are the `Status` enum's own.

use std::collections::BTreeMap;
use std::sync::Arc;

use axum::extract::State;

use axum::Json;
use serde::Serialize;
use serde_json::{json, Map, Value};
use utoipa::ToSchema;

use super::AppState;
use crate::jobs::JobStatus as Status;
use crate::sim::presets::{preset, PRESETS};
use crate::sim::spec::*;

/// The constants document.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Constants {
    /// Every job status of SPEC 5.2, in order.
    pub statuses: Vec<StatusInfo>,
    /// The summary fields of SPEC 2.6 and 5.2, in display order.
    pub metrics: Vec<MetricInfo>,
    /// What ensemble statistics add to the metrics of a run (SPEC 5.5).
    pub ensemble_metrics: Vec<MetricInfo>,
    /// The presets of SPEC 3.
    pub presets: Vec<PresetName>,
    /// Spec fields by path without array indexes (`sim.dt`, `controller.networks.width`).
    pub fields: BTreeMap<String, FieldInfo>,
    /// The paper's values for parts of a spec a client may switch on, by path.
    #[schema(value_type = Object)]
    pub examples: BTreeMap<String, Value>,
}

/// One job status.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct StatusInfo {
    /// The status as the API writes it.
    pub name: Status,
    /// True once a job with this status will not change any more.
    #[serde(rename = "final")]
    pub is_final: bool,
    /// A final status of a run that stopped before t_end.
    pub ends_early: bool,
    /// What the status means.
    pub description: String,
}

/// One metric of a summary or of ensemble statistics.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MetricInfo {
    /// The field name in the summary (or in a variant's statistics).
    pub name: String,
    /// What it measures: the doc comment of the summary field.
    pub description: String,
    /// Unit of the value when it is a time (`s`, `ms`); null otherwise.
    pub unit: Option<String>,
    /// For a metric with one entry per channel, the symbol of the channel: entry i is
    /// channel i + 1 (`z`, `x`), or i + 2 for `alpha`.
    pub per_channel: Option<String>,
    /// Which way is better, where one is: `lower` or `higher`.
    pub better: Option<String>,
}

/// A preset's name and description.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct PresetName {
    pub name: String,
    pub description: String,
}

/// One spec field.
#[derive(Debug, Clone, Default, Serialize, ToSchema)]
pub struct FieldInfo {
    /// The help text (units in brackets).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The value used when the field is left out.
    /// Any JSON value: a number, a string, a boolean, an array or an object.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub default: Option<Value>,
    /// The allowed values of an enumeration, in order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<String>>,
    /// What each allowed value means, where the schema says.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub value_descriptions: BTreeMap<String, String>,
}

/// The statuses, the metrics, the presets, and every spec field's help, default and values.
#[utoipa::path(get, path = "/api/constants", tag = "operations",
    responses((status = 200, description = "The constants document", body = Constants)))]
pub async fn constants(State(state): State<AppState>) -> Json<Arc<Constants>> {
    Json(state.constants.clone())
}

/// Builds the document from the service's OpenAPI description and the spec types (once,
/// when the router is built).
pub fn build(openapi: &utoipa::openapi::OpenApi) -> Constants {
    let openapi = serde_json::to_value(openapi).expect("the OpenAPI description serialises");
    let schemas = &openapi["components"]["schemas"];
    let mut fields = BTreeMap::new();
    walk(schemas, &schemas["SpecInput"], "", &mut fields);
    for (path, value) in defaults() {
        fields
            .entry(path)
            .or_insert_with(FieldInfo::default)
            .default = Some(value);
    }
    Constants {
        statuses: statuses(schemas),
        metrics: metrics(schemas),
        ensemble_metrics: ensemble_metrics(),
        presets: PRESETS
            .iter()
            .map(|p| PresetName {
                name: p.name.to_string(),
                description: p.description.to_string(),
            })
            .collect(),
        fields,
        examples: examples(),
    }
}

/// What a status means. The match is exhaustive, so a new status needs its sentence.
fn describe(status: Status) -> &'static str {
    match status {
        Status::Queued => "Waiting for a worker.",
        Status::Running => "Being computed; samples stream as they come.",
        Status::Completed => "Ran to t_end.",
        Status::BarrierCrossed => "|z_i| reached kb_i; the law is undefined there (SPEC 2.5).",
        Status::Diverged => "A value became non-finite.",
        Status::StateViolation => "|x_i| reached kc_i with sim.on_state_violation = \"stop\".",
        Status::Cancelled => "Cancelled; what was computed is kept.",
        Status::Failed => "An internal error, with a message.",
        Status::Interrupted => {
            "The server stopped mid-run; the job runs again when the server next starts."
        }
    }
}

/// Every status, in the order of the schema's enumeration (the enum's order).
fn statuses(schemas: &Value) -> Vec<StatusInfo> {
    let names = schemas["JobStatus"]["enum"]
        .as_array()
        .expect("the JobStatus schema is an enumeration");
    names
        .iter()
        .filter_map(|name| Status::parse(name.as_str()?))
        .map(|status| StatusInfo {
            name: status,
            is_final: status.is_final(),
            ends_early: status.is_final() && status != Status::Completed,
            description: describe(status).to_string(),
        })
        .collect()
}

/// A summary field's name, unit, channel symbol and better direction.
type MetricStyle = (
    &'static str,
    Option<&'static str>,
    Option<&'static str>,
    Option<&'static str>,
);

/// Display order, unit, channel symbol and better direction of the summary fields; fields
/// not listed here follow in the schema's order, without them.
const METRIC_ORDER: &[MetricStyle] = &[
    ("output_index", None, None, Some("lower")),
    ("control_effort_index", None, None, Some("lower")),
    ("ise", None, None, Some("lower")),
    ("iae", None, None, Some("lower")),
    ("settling_time", Some("s"), None, Some("lower")),
    ("settled", None, None, None),
    ("max_blf", None, None, Some("lower")),
    ("min_control_gain", None, None, Some("higher")),
    ("min_control_gain_time", Some("s"), None, None),
    ("max_abs_z", None, Some("z"), Some("lower")),
    ("min_barrier_margin", None, Some("z"), Some("higher")),
    ("max_abs_x", None, Some("x"), Some("lower")),
    ("max_abs_alpha", None, Some("alpha"), None),
    ("alpha_bound", None, Some("alpha"), None),
    ("state_violation", None, None, None),
    ("ended_at", None, None, None),
    ("steps", None, None, None),
    ("samples", None, None, None),
    ("wall_ms", Some("ms"), None, None),
    ("warnings", None, None, None),
];

fn metrics(schemas: &Value) -> Vec<MetricInfo> {
    let properties = schemas["Summary"]["properties"]
        .as_object()
        .expect("the Summary schema has properties");
    let mut names: Vec<&str> = METRIC_ORDER
        .iter()
        .map(|m| m.0)
        .filter(|name| properties.contains_key(*name))
        .collect();
    names.extend(
        properties
            .keys()
            .map(String::as_str)
            .filter(|name| !names.contains(name))
            .collect::<Vec<_>>(),
    );
    names
        .into_iter()
        .map(|name| {
            let known = METRIC_ORDER.iter().find(|m| m.0 == name);
            let owned = |v: Option<&str>| v.map(str::to_string);
            MetricInfo {
                name: name.to_string(),
                description: description(schemas, &properties[name]).unwrap_or_default(),
                unit: owned(known.and_then(|m| m.1)),
                per_channel: owned(known.and_then(|m| m.2)),
                better: owned(known.and_then(|m| m.3)),
            }
        })
        .collect()
}

/// The statistics of SPEC 5.5 that are not summary fields of a single run.
fn ensemble_metrics() -> Vec<MetricInfo> {
    let metric =
        |name: &str, description: &str, unit: Option<&str>, better: Option<&str>| MetricInfo {
            name: name.into(),
            description: description.into(),
            unit: unit.map(Into::into),
            per_channel: None,
            better: better.map(Into::into),
        };
    vec![
        metric(
            "end_time",
            "Time the member stopped: t_end, or when it ended early.",
            Some("s"),
            Some("higher"),
        ),
        metric(
            "state_violation_time",
            "First time with |x_i| >= kc_i, over the members that violated a constraint.",
            Some("s"),
            Some("higher"),
        ),
        metric(
            "state_violation_duration",
            "Time spent with some |x_i| >= kc_i.",
            Some("s"),
            Some("lower"),
        ),
        metric(
            "p_barrier_crossed",
            "Probability that a member crosses a barrier |z_i| = kb_i (Wilson interval).",
            None,
            Some("lower"),
        ),
        metric(
            "p_state_violation",
            "Probability that a member violates a state constraint |x_i| < kc_i (Wilson interval).",
            None,
            Some("lower"),
        ),
        metric(
            "p_diverged",
            "Probability that a member diverges (Wilson interval).",
            None,
            Some("lower"),
        ),
        metric(
            "p_completed",
            "Probability that a member runs to t_end (Wilson interval).",
            None,
            Some("higher"),
        ),
        metric(
            "p_settled",
            "Probability that a member settles: |z1| inside the band for the dwell at the end (Wilson interval).",
            None,
            Some("higher"),
        ),
        metric(
            "ms_settling_time",
            "Settling in mean square: the first time after which the mean of z1^2 over the members stays below band^2 (SPEC 6.4).",
            Some("s"),
            Some("lower"),
        ),
    ]
}

/// The schema a `$ref` names, or the node itself.
fn resolve<'a>(schemas: &'a Value, node: &'a Value) -> &'a Value {
    match node["$ref"].as_str() {
        Some(reference) => {
            let name = reference.rsplit('/').next().unwrap_or_default();
            &schemas[name]
        }
        None => node,
    }
}

/// A node's own description, else that of the schema it refers to, else that of its first
/// alternative that is not null (an `Option` field is `oneOf: [T, null]`).
fn description(schemas: &Value, node: &Value) -> Option<String> {
    if let Some(text) = node["description"].as_str() {
        return Some(text.to_string());
    }
    let target = resolve(schemas, node);
    if let Some(text) = target["description"].as_str() {
        return Some(text.to_string());
    }
    target["oneOf"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|alternative| alternative["type"] != "null")
        .find_map(|alternative| description(schemas, alternative))
}

/// Records what the schema `node` says about `path` and walks into its properties, array
/// items and alternatives.
fn walk(schemas: &Value, node: &Value, path: &str, fields: &mut BTreeMap<String, FieldInfo>) {
    if !path.is_empty() {
        let entry = fields.entry(path.to_string()).or_default();
        if entry.description.is_none() {
            entry.description = description(schemas, node);
        }
        let target = resolve(schemas, node);
        if let Some(values) = target["enum"].as_array() {
            let known = entry.values.get_or_insert_with(Vec::new);
            for value in values.iter().filter_map(Value::as_str) {
                if !known.iter().any(|k| k == value) {
                    known.push(value.to_string());
                }
            }
        }
    }
    let target = resolve(schemas, node);
    for key in ["oneOf", "anyOf", "allOf"] {
        for alternative in target[key].as_array().into_iter().flatten() {
            let alternative = resolve(schemas, alternative);
            if alternative["type"] == "null" {
                continue;
            }
            // A tagged alternative (`{"model": "manipulator", ...}`): its description is
            // what that value of the tag means, and the tag itself is described by the
            // union it chooses from.
            if let Some(properties) = alternative["properties"].as_object() {
                for (tag, schema) in properties {
                    if let (Some([value]), Some(meaning)) = (
                        schema["enum"].as_array().map(Vec::as_slice),
                        alternative["description"].as_str(),
                    ) {
                        let entry = fields.entry(join(path, tag)).or_default();
                        entry
                            .value_descriptions
                            .insert(value.as_str().unwrap_or_default().into(), meaning.into());
                        if entry.description.is_none() {
                            entry.description = description(schemas, node);
                        }
                    }
                }
            }
            walk_inside(schemas, alternative, path, fields);
        }
    }
    walk_inside(schemas, target, path, fields);
}

/// Walks the properties and array items of one schema.
fn walk_inside(
    schemas: &Value,
    schema: &Value,
    path: &str,
    fields: &mut BTreeMap<String, FieldInfo>,
) {
    if let Some(properties) = schema["properties"].as_object() {
        for (key, property) in properties {
            walk(schemas, property, &join(path, key), fields);
        }
    }
    if let Some(items) = schema.get("items") {
        let items = resolve(schemas, items);
        if items["properties"].is_object() || items["oneOf"].is_array() {
            walk_inside(schemas, items, path, fields);
        }
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// The defaults serde fills in: each input type deserialised from only its required fields,
/// and every field that then appears beyond those is a default.
fn defaults() -> Vec<(String, Value)> {
    fn left_out<T>(given: Value, prefix: &str, out: &mut Vec<(String, Value)>)
    where
        T: serde::de::DeserializeOwned + Serialize,
    {
        let Ok(value) = serde_json::from_value::<T>(given.clone()) else {
            return;
        };
        let full = serde_json::to_value(value).expect("a spec part serialises");
        let given: Map<String, Value> = given.as_object().cloned().unwrap_or_default();
        for (key, value) in full.as_object().into_iter().flatten() {
            if !given.contains_key(key) {
                out.push((join(prefix, key), value.clone()));
            }
        }
    }
    let mut out = Vec::new();
    let empty = json!({});
    left_out::<SimInput>(json!({"x0": []}), "sim", &mut out);
    left_out::<NoiseInput>(empty.clone(), "noise", &mut out);
    left_out::<ReferenceInput>(empty.clone(), "reference", &mut out);
    left_out::<SineInput>(
        json!({"amplitude": 0, "frequency": 0}),
        "reference.sines",
        &mut out,
    );
    left_out::<ActuatorInput>(empty, "actuator", &mut out);
    left_out::<ControllerInput>(
        json!({"lambda": [], "sigma": [], "gamma": [], "kb": [], "networks": []}),
        "controller",
        &mut out,
    );
    left_out::<PlantInput>(json!({"model": "manipulator"}), "plant", &mut out);
    left_out::<HysteresisInput>(
        json!({"model": "backlash_like", "alpha": 1, "c": 2, "b1": 1}),
        "actuator.hysteresis",
        &mut out,
    );
    left_out::<FaultInput>(
        json!({"onset": 0, "effectiveness": "1", "bias": "0"}),
        "actuator.fault",
        &mut out,
    );
    left_out::<EnsembleInput>(json!({"runs": 1}), "ensemble", &mut out);
    out
}

/// The paper's hysteresis and fault (SPEC 2.3), as the `example1` preset has them.
fn examples() -> BTreeMap<String, Value> {
    let example = preset("example1").expect("the example1 preset");
    let mut out = BTreeMap::new();
    for part in ["hysteresis", "fault"] {
        let value = &example["actuator"][part];
        if !value.is_null() {
            out.insert(format!("actuator.{part}"), value.clone());
        }
    }
    out
}
