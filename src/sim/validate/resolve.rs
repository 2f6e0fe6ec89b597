//! Input resolution before validation (SPEC 5.1, 5.3): presets with their merge patch,
//! `--set` overrides, and deserialisation that reports the path of a type error.

use serde_json::Value;

use crate::sim::presets::{preset, preset_names, PRESETS};
use crate::sim::spec::SpecInput;

use super::deserialise::deserialisation_problem;
use super::{Expected, Limits, Problem, Spec};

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
            problems.push(
                Problem::new(
                    written_key(key),
                    "unknown field: a preset job has only `preset` and `overrides`",
                )
                .with_kinds(
                    Some(Expected::OneOf(vec!["preset".into(), "overrides".into()])),
                    Some("unknown field"),
                ),
            );
        }
    }
    let name = match object.get("preset") {
        Some(Value::String(name)) => Some(name.clone()),
        _ => {
            problems.push(
                Problem::new("preset", "must be a preset name (a string)")
                    .with_kinds(Some(Expected::Kind("string".into())), None),
            );
            None
        }
    };
    let mut document = None;
    if let Some(name) = &name {
        match preset(name) {
            Some(spec) => document = Some(spec),
            None => problems.push(
                Problem::new(
                    "preset",
                    format!("unknown preset `{name}`: one of {}", preset_names()),
                )
                .with_kinds(
                    Some(Expected::OneOf(
                        PRESETS.iter().map(|p| p.name.to_string()).collect(),
                    )),
                    Some("unknown variant"),
                ),
            ),
        }
    }
    let overrides = object.get("overrides").cloned().unwrap_or(Value::Null);
    if !(overrides.is_object() || overrides.is_null()) {
        problems.push(
            Problem::new(
                "overrides",
                "must be an object (a JSON merge patch of the spec)",
            )
            .with_kinds(Some(Expected::Kind("object".into())), None),
        );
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
        let reason = error.inner().to_string();
        let path = if path == "." || path.is_empty() {
            // A missing field of the spec itself: name it, as every problem names a field.
            named_field(&reason).unwrap_or_default()
        } else {
            path
        };
        vec![deserialisation_problem(path, reason)]
    })
}

/// The field a serde message names, as in "missing field `plant`".
fn named_field(reason: &str) -> Option<String> {
    let rest = reason
        .strip_prefix("missing field `")
        .or_else(|| reason.strip_prefix("unknown field `"))?;
    rest.split_once('`').map(|(name, _)| written_key(name))
}

/// A key as a field path; an empty key is still a field the user wrote: `""`.
fn written_key(key: &str) -> String {
    if key.is_empty() {
        "\"\"".to_string()
    } else {
        key.to_string()
    }
}

/// Resolves, deserialises and validates a job body in one go.
pub fn prepare(body: &Value, limits: &Limits) -> Result<(Spec, Option<String>), Vec<Problem>> {
    prepare_with(body, limits, &super::Cancel::default())
}

/// [`prepare`], stopped early (with a problem) once `cancel` is set.
pub fn prepare_with(
    body: &Value,
    limits: &Limits,
    cancel: &super::Cancel,
) -> Result<(Spec, Option<String>), Vec<Problem>> {
    let resolved = resolve_request(body)?;
    let input = parse_document(&resolved.document)?;
    let spec = super::validate_with(input, limits, cancel)?;
    Ok((spec, resolved.preset))
}
