//! A deserialiser's error as a [`Problem`] with the kinds it names. serde words its errors
//! through the default methods of `serde::de::Error` ("invalid type: string \"abc\",
//! expected f64", "unknown field `x`, expected one of `a`, `b`", "missing field `kb`"); this
//! is the one place that reads that wording, so that a client reads the problem's `expected`
//! and `received` fields instead (docs/wire.md, "Errors"). The tests make serde itself write
//! each wording, so a serde that words them otherwise fails here, not in a user's page.

use super::problems::{Expected, Problem};

/// The problem of a failed deserialisation at `path`, with `reason` serde's message and
/// the kinds that message names, where it names them.
pub fn deserialisation_problem(path: impl Into<String>, reason: impl Into<String>) -> Problem {
    let reason = reason.into();
    let (expected, received) = kinds(&reason);
    Problem::new(path, reason.clone()).with_kinds(expected, received)
}

/// What serde's message says was expected and what was found.
fn kinds(reason: &str) -> (Option<Expected>, Option<&'static str>) {
    let typed = reason
        .strip_prefix("invalid type: ")
        .or_else(|| reason.strip_prefix("invalid value: "));
    if let Some(rest) = typed {
        // The value found comes first and may hold any text (a string the user wrote).
        let Some((unexpected, expected)) = rest.rsplit_once(", expected ") else {
            return (None, None);
        };
        let expected = expected_kind(expected).map(|kind| Expected::Kind(kind.to_string()));
        return (expected, received_kind(unexpected));
    }
    for (prefix, received) in [
        ("unknown field `", "unknown field"),
        ("unknown variant `", "unknown variant"),
    ] {
        if let Some(rest) = reason.strip_prefix(prefix) {
            // "`, expected one of `a`, `b`", "`, expected `a` or `b`", "`, there are no fields".
            let allowed = rest
                .rsplit_once("`, expected ")
                .map(|(_, names)| quoted(names))
                .unwrap_or_default();
            return (Some(Expected::OneOf(allowed)), Some(received));
        }
    }
    if let Some(rest) = reason.strip_prefix("missing field `") {
        if let Some((name, _)) = rest.split_once('`') {
            return (
                Some(Expected::OneOf(vec![name.to_string()])),
                Some("missing field"),
            );
        }
    }
    (None, None)
}

/// The names between backquotes: "one of `a`, `b`" -> [a, b].
fn quoted(text: &str) -> Vec<String> {
    text.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// The JSON kind of what serde expected ("f64", "a sequence", "struct Plant").
fn expected_kind(expected: &str) -> Option<&'static str> {
    Some(match expected {
        "f64" | "f32" | "a number" => "number",
        "u8" | "u16" | "u32" | "u64" | "u128" | "usize" => "unsigned integer",
        "i8" | "i16" | "i32" | "i64" | "i128" | "isize" => "integer",
        "a boolean" => "boolean",
        "a string" | "a borrowed string" | "a character" | "a char" => "string",
        "a map" => "object",
        other if other.starts_with("struct ") || other.starts_with("a map") => "object",
        other if other.starts_with("a sequence") || other.starts_with("a tuple") => "array",
        other if other.starts_with("tuple struct ") || other.starts_with("an array") => "array",
        _ => return None,
    })
}

/// The JSON kind of what serde found (`serde::de::Unexpected`'s wording).
fn received_kind(unexpected: &str) -> Option<&'static str> {
    Some(match unexpected {
        "null" | "unit value" | "Option value" => "null",
        "sequence" => "array",
        "map" => "object",
        other if other.starts_with("string ") || other.starts_with("character ") => "string",
        other if other.starts_with("integer `") || other.starts_with("floating point `") => {
            "number"
        }
        other if other.starts_with("boolean `") => "boolean",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Part {
        gains: Vec<f64>,
        count: u32,
        offset: i32,
        on: bool,
        name: String,
        mode: Mode,
    }

    #[derive(Debug, Deserialize)]
    #[serde(rename_all = "snake_case")]
    #[allow(dead_code)]
    enum Mode {
        Alpha,
        Beta,
        Gamma,
    }

    /// The problem serde's own error gives for `json` (a `Part` with one field changed).
    fn problem(json: &str) -> Problem {
        let value: serde_json::Value = serde_json::from_str(json).unwrap();
        let error = serde_path_to_error::deserialize::<_, Part>(&value).unwrap_err();
        deserialisation_problem(error.path().to_string(), error.inner().to_string())
    }

    fn part(change: &str) -> String {
        let mut fields = vec![
            ("gains", "[1.5]"),
            ("count", "3"),
            ("offset", "-2"),
            ("on", "true"),
            ("name", "\"a\""),
            ("mode", "\"beta\""),
        ];
        if let Some((key, value)) = change.split_once('=') {
            match fields.iter_mut().find(|(k, _)| *k == key) {
                Some(field) => field.1 = value,
                None => fields.push((key, value)),
            }
        } else {
            fields.retain(|(k, _)| *k != change);
        }
        let body: Vec<String> = fields
            .iter()
            .map(|(k, v)| format!("\"{k}\": {v}"))
            .collect();
        format!("{{{}}}", body.join(", "))
    }

    fn kind(k: &str) -> Option<Expected> {
        Some(Expected::Kind(k.to_string()))
    }

    fn names(n: &[&str]) -> Option<Expected> {
        Some(Expected::OneOf(n.iter().map(|s| s.to_string()).collect()))
    }

    #[test]
    fn type_mismatches_name_the_kind_expected_and_the_kind_received() {
        for (change, path, expected, received) in [
            (
                r#"gains=["abc, expected f64"]"#,
                "gains[0]",
                "number",
                "string",
            ),
            ("gains=[null]", "gains[0]", "number", "null"),
            ("gains=[true]", "gains[0]", "number", "boolean"),
            ("gains=[{}]", "gains[0]", "number", "object"),
            ("gains=[[1]]", "gains[0]", "number", "array"),
            ("gains=2", "gains", "array", "number"),
            ("count=1.5", "count", "unsigned integer", "number"),
            ("count=-1", "count", "unsigned integer", "number"),
            ("offset=\"x\"", "offset", "integer", "string"),
            ("on=1", "on", "boolean", "number"),
            ("name=7", "name", "string", "number"),
        ] {
            let p = problem(&part(change));
            assert_eq!(p.path, path, "{change}: {}", p.reason);
            assert_eq!(p.expected, kind(expected), "{change}: {}", p.reason);
            assert_eq!(
                p.received.as_deref(),
                Some(received),
                "{change}: {}",
                p.reason
            );
        }
    }

    #[test]
    fn unknown_fields_and_variants_list_the_allowed_names_and_a_missing_field_its_own() {
        let p = problem(&part("colour=1"));
        assert_eq!(p.path, "colour");
        assert_eq!(p.received.as_deref(), Some("unknown field"));
        assert_eq!(
            p.expected,
            names(&["gains", "count", "offset", "on", "name", "mode"])
        );
        let p = problem(&part("mode=\"delta\""));
        assert_eq!(p.path, "mode");
        assert_eq!(p.received.as_deref(), Some("unknown variant"));
        assert_eq!(p.expected, names(&["alpha", "beta", "gamma"]));
        let p = problem(&part("count"));
        assert_eq!(p.received.as_deref(), Some("missing field"));
        assert_eq!(p.expected, names(&["count"]));
    }

    #[test]
    fn a_message_in_other_words_carries_no_kinds() {
        let p = deserialisation_problem("plant", "data did not match any variant");
        assert_eq!((p.expected, p.received), (None, None));
        assert_eq!(p.reason, "data did not match any variant");
    }
}
