//! Lab exercises (`--presets DIR`, SPEC 6.6): presets read from JSON files at start, each
//! with a title, a task text the dashboard shows, and optionally the spec fields a student
//! may not change. They sit beside the built-in presets of SPEC 3, which stay.
//!
//! A file `DIR/NAME.json` is the preset `NAME`:
//!
//! ```json
//! {"title": "Lab 1: the first gain", "task": "Make the tracking error settle ...",
//!  "preset": "example1", "overrides": {"sim": {"t_end": 20}},
//!  "locked": ["plant", "controller.kb", "sim.t_end"]}
//! ```
//!
//! with either `preset` (a built-in, and `overrides` as a merge patch) or `spec` (a full
//! spec). Every file is checked at start (its spec validated, its locked paths found in
//! it); one bad file stops the start with a message naming the file and the field.

use std::path::Path;

use serde_json::Value;

use crate::sim::validate::Expected;
use crate::sim::{self, Limits, Problem};

/// One lab exercise.
#[derive(Debug, Clone, PartialEq)]
pub struct LabPreset {
    /// The file's stem.
    pub name: String,
    pub title: String,
    /// What the student is asked to do (plain text, shown on the dashboard).
    pub task: String,
    /// Spec paths a job of this preset may not change (`controller.kb`, `controller.kb[0]`).
    pub locked: Vec<String>,
    /// The full spec document.
    pub document: Value,
    /// What a job of this exercise must reach, graded when the job is read.
    pub goal: Option<crate::lab::Goal>,
    /// Overrides that meet the goal (for the instructor; checked at start like a job's).
    pub solution: Option<Value>,
}

/// The lab exercises of a server; empty without `--presets`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabPresets {
    presets: Vec<LabPreset>,
}

/// The keys a preset file may hold.
const KEYS: [&str; 8] = [
    "title",
    "task",
    "preset",
    "overrides",
    "spec",
    "locked",
    "goal",
    "solution",
];

/// The largest exercise file read.
const MAX_FILE_BYTES: u64 = 256 * 1024;

impl LabPresets {
    /// Reads every `*.json` file of `dir` (in name order); the first problem stops it, with
    /// the file and the field named.
    pub fn load(dir: &Path, limits: &Limits) -> Result<LabPresets, String> {
        let entries =
            std::fs::read_dir(dir).map_err(|e| format!("--presets {}: {e}", dir.display()))?;
        let mut files: Vec<_> = entries
            .filter_map(Result::ok)
            .map(|entry| entry.path())
            .filter(|path| path.extension().is_some_and(|ext| ext == "json"))
            .collect();
        files.sort();
        if files.len() > 200 {
            return Err(format!(
                "--presets {}: {} files, at most 200",
                dir.display(),
                files.len()
            ));
        }
        let mut presets = Vec::new();
        for file in files {
            let preset =
                load_file(&file, limits).map_err(|e| format!("{}: {e}", file.display()))?;
            presets.push(preset);
        }
        Ok(LabPresets { presets })
    }

    pub fn iter(&self) -> impl Iterator<Item = &LabPreset> {
        self.presets.iter()
    }

    pub fn get(&self, name: &str) -> Option<&LabPreset> {
        self.presets.iter().find(|p| p.name == name)
    }

    /// A job body that names one of these presets, resolved to its full document: the
    /// overrides applied, and the problems of any that changes a locked field (each named).
    /// None when the body names no lab preset.
    pub fn resolve(&self, body: &Value) -> Option<Result<(Value, String), Vec<Problem>>> {
        let name = body.get("preset")?.as_str()?;
        let preset = self.get(name)?;
        let object = body.as_object()?;
        let mut problems = Vec::new();
        for key in object.keys() {
            if key != "preset" && key != "overrides" {
                problems.push(
                    Problem::new(
                        key.clone(),
                        "unknown field: a preset job has only `preset` and `overrides`",
                    )
                    .with_kinds(
                        Some(Expected::OneOf(vec!["preset".into(), "overrides".into()])),
                        Some("unknown field"),
                    ),
                );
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
            return Some(Err(problems));
        }
        let mut document = preset.document.clone();
        if overrides.is_object() {
            json_patch::merge(&mut document, &overrides);
        }
        problems.extend(preset.locked_problems(&document));
        if !problems.is_empty() {
            return Some(Err(problems));
        }
        Some(Ok((document, name.to_string())))
    }
}

impl LabPreset {
    /// The problems of a resolved document that changes a locked field: directly, through
    /// a `compare` variant's overrides, or by a sweep axis or tuned parameter on or under
    /// (or above) a locked path. Numbers compare as numbers: 20.0 is 20.
    pub fn locked_problems(&self, document: &Value) -> Vec<Problem> {
        let mut problems = Vec::new();
        let name = &self.name;
        let must_stay = |path: &str| {
            let value = self
                .document
                .pointer(&pointer(path))
                .map_or_else(String::new, Value::to_string);
            format!(
                "locked by the exercise `{name}`: `{path}` must stay {}",
                if value.len() > 120 {
                    "as the preset has it"
                } else {
                    &value
                }
            )
        };
        let changed = |document: &Value, path: &str| {
            let pointer = pointer(path);
            match (document.pointer(&pointer), self.document.pointer(&pointer)) {
                (Some(a), Some(b)) => !crate::lab::same(a, b),
                (a, b) => a.is_some() != b.is_some(),
            }
        };
        for path in &self.locked {
            if changed(document, path) {
                problems.push(Problem::new(path.clone(), must_stay(path)));
            }
        }
        if let Some(Value::Array(variants)) = document.get("compare") {
            for (k, variant) in variants.iter().enumerate() {
                let Some(overrides) = variant.get("overrides").filter(|o| o.is_object()) else {
                    continue;
                };
                let mut merged = document.clone();
                json_patch::merge(&mut merged, overrides);
                for path in &self.locked {
                    if changed(&merged, path) {
                        problems.push(Problem::new(
                            format!("compare[{k}].overrides.{path}"),
                            must_stay(path),
                        ));
                    }
                }
            }
        }
        let studies = [
            ("sweep", "axes", document.pointer("/sweep/axes")),
            ("tune", "parameters", document.pointer("/tune/parameters")),
        ];
        for (study, list, items) in studies {
            let Some(Value::Array(items)) = items else {
                continue;
            };
            for (k, item) in items.iter().enumerate() {
                let Some(varied) = item.get("path").and_then(Value::as_str) else {
                    continue;
                };
                let varied = pointer(varied);
                for path in &self.locked {
                    let locked = pointer(path);
                    if nested(&varied, &locked) || nested(&locked, &varied) {
                        problems.push(Problem::new(
                            format!("{study}.{list}[{k}].path"),
                            must_stay(path),
                        ));
                    }
                }
            }
        }
        problems
    }
}

/// Whether the field at JSON pointer `inner` is the field at `outer` or inside it.
fn nested(inner: &str, outer: &str) -> bool {
    inner == outer
        || inner
            .strip_prefix(outer)
            .is_some_and(|rest| rest.starts_with('/'))
}

/// A field path (`controller.kb[0]`, `controller.kb.0`, `plant`) as a JSON pointer.
fn pointer(path: &str) -> String {
    let mut out = String::new();
    for part in path.replace('[', ".").replace(']', "").split('.') {
        if part.is_empty() {
            continue;
        }
        out.push('/');
        out.push_str(&part.replace('~', "~0").replace('/', "~1"));
    }
    out
}

fn load_file(file: &Path, limits: &Limits) -> Result<LabPreset, String> {
    let name = file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or_default()
        .to_string();
    let name_ok = (1..=64).contains(&name.len())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !name_ok {
        return Err(format!(
            "the file name `{name}` is the preset's name: 1 to 64 letters, digits, `-` or `_`"
        ));
    }
    if sim::presets::preset(&name).is_some() {
        return Err(format!(
            "`{name}` is a built-in preset's name; name the file otherwise"
        ));
    }
    let text = read_regular(file)?;
    let value: Value = serde_json::from_str(&text).map_err(|e| format!("not JSON: {e}"))?;
    let Some(object) = value.as_object() else {
        return Err("must be a JSON object with `title`, `task` and `preset` or `spec`".into());
    };
    if let Some(key) = object.keys().find(|key| !KEYS.contains(&key.as_str())) {
        return Err(format!(
            "`{key}`: unknown field: one of {}",
            KEYS.join(", ")
        ));
    }
    let text_field = |key: &str, max: usize| -> Result<String, String> {
        match object.get(key) {
            Some(Value::String(text)) if !text.trim().is_empty() && text.len() <= max => {
                Ok(text.clone())
            }
            Some(Value::String(text)) if text.len() > max => {
                Err(format!("`{key}`: {} characters, at most {max}", text.len()))
            }
            Some(Value::String(_)) => Err(format!("`{key}`: must not be empty")),
            Some(_) => Err(format!("`{key}`: must be a string")),
            None => Err(format!("`{key}`: missing (a string)")),
        }
    };
    let title = text_field("title", 200)?;
    let task = text_field("task", 20_000)?;
    let document = match (object.get("preset"), object.get("spec")) {
        (Some(_), Some(_)) => {
            return Err("`spec` and `preset`: give one of them, not both".into());
        }
        (None, None) => {
            return Err(
                "`preset` or `spec`: missing (a built-in preset's name, or a full spec)".into(),
            )
        }
        (None, Some(spec)) => {
            if object.contains_key("overrides") {
                return Err("`overrides`: goes with `preset`; write them into `spec`".into());
            }
            spec.clone()
        }
        (Some(_), None) => {
            let mut job = serde_json::Map::new();
            for key in ["preset", "overrides"] {
                if let Some(value) = object.get(key) {
                    job.insert(key.to_string(), value.clone());
                }
            }
            sim::resolve_request(&Value::Object(job))
                .map_err(|problems| render(&problems))?
                .document
        }
    };
    if !document.is_object() {
        return Err("`spec`: must be an object (a full spec)".into());
    }
    // The spec must run as it is: validated here, so that a bad file stops the start.
    let input = sim::parse_document(&document)
        .map_err(|problems| format!("`spec`: {}", render(&problems)))?;
    sim::validate(input, limits).map_err(|problems| format!("`spec`: {}", render(&problems)))?;
    let locked = match object.get("locked") {
        None | Some(Value::Null) => Vec::new(),
        Some(Value::Array(items)) => {
            let mut locked = Vec::new();
            for (k, item) in items.iter().enumerate() {
                let Some(path) = item.as_str().filter(|p| !p.trim().is_empty()) else {
                    return Err(format!("`locked[{k}]`: must be a spec path (a string)"));
                };
                if document.pointer(&pointer(path)).is_none() {
                    return Err(format!(
                        "`locked[{k}]`: `{path}` is not a field of this preset's spec"
                    ));
                }
                locked.push(path.to_string());
            }
            locked
        }
        Some(_) => return Err("`locked`: must be a list of spec paths".into()),
    };
    let goal = match object.get("goal") {
        None | Some(Value::Null) => None,
        Some(goal) => {
            let goal: crate::lab::Goal = serde_path_to_error::deserialize(goal)
                .map_err(|e| format!("`goal.{}`: {}", e.path(), e.inner()))?;
            goal.check()?;
            Some(goal)
        }
    };
    let mut preset = LabPreset {
        name,
        title,
        task,
        locked,
        document,
        goal,
        solution: None,
    };
    if let Some(solution) = object.get("solution").filter(|s| !s.is_null()) {
        if !solution.is_object() {
            return Err("`solution`: must be an object (overrides of the exercise)".into());
        }
        let mut solved = preset.document.clone();
        json_patch::merge(&mut solved, solution);
        if let Some(problem) = preset.locked_problems(&solved).first() {
            return Err(format!("`solution`: {problem}"));
        }
        let input = sim::parse_document(&solved)
            .map_err(|problems| format!("`solution`: {}", render(&problems)))?;
        sim::validate(input, limits)
            .map_err(|problems| format!("`solution`: {}", render(&problems)))?;
        preset.solution = Some(solution.clone());
    }
    Ok(preset)
}

/// Reads an exercise file: a regular file (a symbolic link to one is followed) of at most
/// [`MAX_FILE_BYTES`]. A FIFO, a device or a folder is refused before it is opened (opening
/// a FIFO waits for a writer; `/dev/zero` never ends), and the read stops past the cap
/// whatever the file's size said a moment before.
fn read_regular(file: &Path) -> Result<String, String> {
    use std::io::Read;
    let metadata = std::fs::metadata(file).map_err(|e| e.to_string())?;
    if !metadata.is_file() {
        let kind = if metadata.is_dir() {
            "a folder"
        } else {
            "not a regular file (a FIFO, socket or device)"
        };
        return Err(format!("{kind}: an exercise must be a regular JSON file"));
    }
    if metadata.len() > MAX_FILE_BYTES {
        return Err(format!("{} bytes, at most 256 KiB", metadata.len()));
    }
    let opened = std::fs::File::open(file).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    opened
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err("more than 256 KiB".into());
    }
    String::from_utf8(bytes).map_err(|_| "not UTF-8 text".into())
}

fn render(problems: &[Problem]) -> String {
    problems
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn write(dir: &Path, name: &str, value: &Value) {
        std::fs::write(dir.join(name), value.to_string()).unwrap();
    }

    #[test]
    fn paths_become_pointers() {
        assert_eq!(pointer("controller.kb[0]"), "/controller/kb/0");
        assert_eq!(pointer("controller.kb.1"), "/controller/kb/1");
        assert_eq!(pointer("plant"), "/plant");
    }

    #[test]
    fn a_lab_preset_keeps_its_locked_fields_and_takes_other_overrides() {
        let dir = tempfile::tempdir().unwrap();
        write(
            dir.path(),
            "lab1.json",
            &json!({"title": "Lab 1", "task": "Tune lambda.", "preset": "example1",
                    "overrides": {"sim": {"t_end": 2.0}}, "locked": ["controller.kb[1]", "sim.t_end"]}),
        );
        let presets = LabPresets::load(dir.path(), &Limits::default()).unwrap();
        let lab = presets.get("lab1").unwrap();
        assert_eq!(lab.document["sim"]["t_end"], json!(2.0));
        let ok = json!({"preset": "lab1", "overrides": {"controller": {"lambda": [5.0, 4.0]}}});
        let (document, name) = presets.resolve(&ok).unwrap().unwrap();
        assert_eq!(name, "lab1");
        assert_eq!(document["controller"]["lambda"], json!([5.0, 4.0]));
        // kb[1] changes when the whole kb array is replaced; kb[0] is free.
        let bad = json!({"preset": "lab1", "overrides": {"controller": {"kb": [1.0, 1.9]}, "sim": {"t_end": 3.0}}});
        let problems = presets.resolve(&bad).unwrap().unwrap_err();
        let paths: Vec<&str> = problems.iter().map(|p| p.path.as_str()).collect();
        assert_eq!(paths, ["controller.kb[1]", "sim.t_end"]);
        let same = json!({"preset": "lab1", "overrides": {"controller": {"kb": [1.0, 1.74]}}});
        assert!(presets.resolve(&same).unwrap().is_ok());
        assert!(presets.resolve(&json!({"preset": "example1"})).is_none());
    }

    #[test]
    fn malformed_files_are_refused_naming_the_file_and_the_field() {
        let cases = [
            (
                json!({"task": "x", "preset": "example1"}),
                "`title`: missing",
            ),
            (
                json!({"title": "t", "task": 3, "preset": "example1"}),
                "`task`: must be a string",
            ),
            (
                json!({"title": "t", "task": "x"}),
                "`preset` or `spec`: missing",
            ),
            (
                json!({"title": "t", "task": "x", "preset": "nope"}),
                "preset: unknown preset `nope`",
            ),
            (
                json!({"title": "t", "task": "x", "preset": "example1", "locked": ["controller.kz"]}),
                "`locked[0]`: `controller.kz` is not a field",
            ),
            (
                json!({"title": "t", "task": "x", "preset": "example1",
                    "overrides": {"controller": {"kb": [-1.0, 1.74]}}}),
                "`spec`: controller.kb[0]",
            ),
            (
                json!({"title": "t", "task": "x", "preset": "example1", "colour": 1}),
                "`colour`: unknown field",
            ),
        ];
        for (value, expected) in cases {
            let dir = tempfile::tempdir().unwrap();
            write(dir.path(), "lab.json", &value);
            let error = LabPresets::load(dir.path(), &Limits::default()).unwrap_err();
            assert!(error.contains("lab.json: "), "{error}");
            assert!(error.contains(expected), "{value}: {error}");
        }
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("broken.json"), "{\"title\": ").unwrap();
        let error = LabPresets::load(dir.path(), &Limits::default()).unwrap_err();
        assert!(error.contains("broken.json: not JSON"), "{error}");
        write(dir.path(), "example1.json", &json!({}));
        std::fs::remove_file(dir.path().join("broken.json")).unwrap();
        let error = LabPresets::load(dir.path(), &Limits::default()).unwrap_err();
        assert!(error.contains("built-in preset"), "{error}");
    }
}
