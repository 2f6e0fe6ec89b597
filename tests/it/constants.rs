//! `GET /api/constants`: the statuses, metrics, presets and field help that clients take
//! from the service instead of copying them.

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app, TestApp};

async fn constants(app: &TestApp) -> Value {
    let (status, body) = app.get("/api/constants").await;
    assert_eq!(status, StatusCode::OK, "{body}");
    body
}

async fn validate(app: &TestApp, body: &Value) -> (StatusCode, Value) {
    let response = app.post("/api/validate", body).await;
    let status = response.status();
    (status, response.json().await.expect("a JSON body"))
}

/// Every path of leaves in a JSON document, without array indexes: `sim.x0`,
/// `controller.networks.grid.lo`.
fn leaf_paths(value: &Value, prefix: &str, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            for (key, inner) in map {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                leaf_paths(inner, &path, out);
            }
        }
        Value::Array(items) if items.iter().any(Value::is_object) => {
            for item in items {
                leaf_paths(item, prefix, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_statuses_are_those_of_the_result_contract_with_which_are_final() {
    let app = spawn_app().await;
    let document = constants(&app).await;
    let statuses = document["statuses"].as_array().unwrap();
    let names: Vec<&str> = statuses
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "queued",
            "running",
            "completed",
            "barrier_crossed",
            "diverged",
            "state_violation",
            "cancelled",
            "failed",
            "interrupted"
        ]
    );
    for status in statuses {
        let name = status["name"].as_str().unwrap();
        // An interrupted job runs again at the next start, so it is not final (SPEC 5.2).
        let is_final = !matches!(name, "queued" | "running" | "interrupted");
        assert_eq!(status["final"], is_final, "{status}");
        assert_eq!(
            status["ends_early"],
            is_final && name != "completed",
            "{status}"
        );
        assert!(!status["description"].as_str().unwrap().is_empty());
    }
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_summary_field_and_ensemble_statistic_is_described() {
    let app = spawn_app().await;
    let document = constants(&app).await;
    let described = |list: &str| -> Vec<String> {
        document[list]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                assert!(
                    !m["description"].as_str().unwrap_or_default().is_empty(),
                    "{m}"
                );
                m["name"].as_str().unwrap().to_string()
            })
            .collect()
    };
    let metrics = described("metrics");
    let ensemble_metrics = described("ensemble_metrics");

    let job = app.submit(&example1(json!({"sim": {"t_end": 0.5}}))).await;
    let done = app.wait_finished(job["id"].as_str().unwrap()).await;
    let summary = done["summary"].as_object().unwrap();
    for key in summary.keys() {
        assert_eq!(
            metrics.iter().filter(|m| *m == key).count(),
            1,
            "summary field {key} in {metrics:?}"
        );
    }
    assert_eq!(metrics.len(), summary.len(), "{metrics:?}");
    let find = |name: &str| {
        document["metrics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == name)
            .unwrap()
            .clone()
    };
    assert_eq!(find("settling_time")["unit"], "s");
    assert_eq!(find("wall_ms")["unit"], "ms");
    assert_eq!(find("output_index")["better"], "lower");
    assert_eq!(find("min_barrier_margin")["better"], "higher");
    assert_eq!(find("max_abs_x")["per_channel"], "x");
    assert_eq!(find("max_abs_alpha")["per_channel"], "alpha");

    let ensemble = app
        .submit(&example1(
            json!({"sim": {"t_end": 0.5}, "ensemble": {"runs": 3, "seed": 4}}),
        ))
        .await;
    let done = app.wait_finished(ensemble["id"].as_str().unwrap()).await;
    let base = done["statistics"]["variants"]["base"].as_object().unwrap();
    for key in base.keys().filter(|k| *k != "status_counts") {
        assert!(
            metrics.contains(key) || ensemble_metrics.contains(key),
            "statistic {key} is not described"
        );
    }
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_presets_are_the_served_presets() {
    let app = spawn_app().await;
    let document = constants(&app).await;
    let (_, presets) = app.get("/api/presets").await;
    assert_eq!(document["presets"], presets["presets"]);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_field_of_a_full_spec_has_help_and_every_default_is_what_the_service_fills_in() {
    let app = spawn_app().await;
    let document = constants(&app).await;
    let fields = document["fields"].as_object().unwrap();
    let (_, preset) = app.get("/api/presets/example2").await;
    let mut spec = preset["spec"].clone();
    spec["ensemble"] = json!({"runs": 2, "seed": 3});
    spec["compare"] = json!([{"name": "b", "overrides": {}}]);

    let mut paths = Vec::new();
    leaf_paths(&spec, "", &mut paths);
    for path in &paths {
        let help = fields
            .get(path)
            .and_then(|f| f["description"].as_str())
            .unwrap_or_default();
        assert!(!help.is_empty(), "no help for {path}");
    }

    // Leaving a field with a default out of the spec gives that default in the resolved
    // spec: one field at a time.
    let mut checked = 0;
    for (path, info) in fields {
        let Some(default) = info.get("default") else {
            continue;
        };
        let parts: Vec<&str> = path.split('.').collect();
        let (last, parents) = parts.split_last().unwrap();
        let mut document = spec.clone();
        let Some(parent) = parents
            .iter()
            .try_fold(&mut document, |node, key| node.get_mut(*key))
            .and_then(Value::as_object_mut)
        else {
            continue; // under an array (reference.sines.phase): not a single field
        };
        if parent.remove(*last).is_none() {
            continue;
        }
        let (status, validated) = validate(&app, &document).await;
        assert_eq!(status, StatusCode::OK, "without {path}: {validated}");
        let resolved = parts
            .iter()
            .fold(&validated["spec"], |node, key| &node[*key]);
        assert_eq!(resolved, default, "the default of {path}");
        checked += 1;
    }
    assert!(checked >= 12, "only {checked} defaults checked");
    let default = |path: &str| fields[path]["default"].clone();
    assert_eq!(default("sim.dt"), 0.001);
    assert_eq!(default("plant.mass"), 1.0);
    assert_eq!(default("controller.beta"), 118.0 / 121.0);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_listed_choice_is_accepted_and_others_are_not() {
    let app = spawn_app().await;
    let document = constants(&app).await;
    let fields = document["fields"].as_object().unwrap();
    for path in ["sim.scheme", "sim.on_state_violation", "noise.channels"] {
        let values = fields[path]["values"].as_array().unwrap();
        assert!(!values.is_empty(), "{path}");
        let (section, key) = path.split_once('.').unwrap();
        for value in values {
            let mut body = json!({"preset": "example1", "overrides": {section: {key: value}}});
            if value == "dopri5" {
                // Step-size control is for noise-free continuous-time runs (SPEC 6.2).
                body["overrides"]["noise"] = json!({"intensity": 0.0});
                body["overrides"]["sim"]["control_dt"] = json!(0.0);
            }
            let (status, answer) = validate(&app, &body).await;
            assert_eq!(status, StatusCode::OK, "{path} = {value}: {answer}");
        }
        let body = json!({"preset": "example1", "overrides": {section: {key: "no_such_value"}}});
        let (status, _) = validate(&app, &body).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{path}");
    }
    let models = fields["plant.model"]["values"].as_array().unwrap();
    assert_eq!(
        models,
        &[json!("example1"), json!("manipulator"), json!("custom")]
    );
    for model in models {
        let meaning = &fields["plant.model"]["value_descriptions"][model.as_str().unwrap()];
        assert!(!meaning.as_str().unwrap_or_default().is_empty(), "{model}");
    }
    // The paper's actuator, for a client that switches hysteresis or the fault on.
    let (_, preset) = app.get("/api/presets/example1").await;
    assert_eq!(
        document["examples"]["actuator.fault"],
        preset["spec"]["actuator"]["fault"]
    );
    assert_eq!(
        document["examples"]["actuator.hysteresis"],
        preset["spec"]["actuator"]["hysteresis"]
    );
    app.shutdown().await;
}
