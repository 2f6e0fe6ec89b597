//! Lab exercises (`--presets DIR`, SPEC 6.6) on a real server: listed beside the built-in
//! presets with their task and locked fields, locked fields enforced (422 naming the
//! path), and a malformed file refused at start naming the file and the field.

use std::path::Path;
use std::process::Command;

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::spawn_app_with;

fn write(dir: &Path, name: &str, value: &Value) {
    std::fs::write(dir.join(name), serde_json::to_string_pretty(value).unwrap()).unwrap();
}

fn exercise() -> Value {
    json!({"title": "Lab 1: the first gain", "task": "Tune lambda1.\nKeep kb.",
           "preset": "example1", "overrides": {"sim": {"t_end": 2.0}},
           "locked": ["controller.kb", "sim.t_end"]})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lab_preset_is_listed_runs_and_keeps_its_locked_fields() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "lab1.json", &exercise());
    let folder = dir.path().to_path_buf();
    let app = spawn_app_with(None, |config| config.presets_dir = Some(folder)).await;

    let (status, list) = app.get("/api/presets").await;
    assert_eq!(status, StatusCode::OK);
    let names: Vec<&str> = list["presets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "example1",
            "example1-printed",
            "example2",
            "example2-printed",
            "example1-transient",
            "example2-transient",
            "lab1"
        ]
    );
    let lab = &list["presets"][6];
    assert_eq!(lab["exercise"]["task"], "Tune lambda1.\nKeep kb.");
    assert_eq!(
        lab["exercise"]["locked"],
        json!(["controller.kb", "sim.t_end"])
    );
    assert!(list["presets"][0].get("exercise").is_none());
    let (status, detail) = app.get("/api/presets/lab1").await;
    assert_eq!(status, StatusCode::OK, "{detail}");
    assert_eq!(detail["spec"]["sim"]["t_end"], 2.0);
    assert_eq!(detail["exercise"]["title"], "Lab 1: the first gain");

    let job = app
        .submit(&json!({"preset": "lab1", "overrides": {"controller": {"lambda": [7.0, 4.0]}}}))
        .await;
    assert_eq!(job["preset"], "lab1");
    let job = app.wait_finished(job["id"].as_str().unwrap()).await;
    assert_eq!(job["status"], "completed", "{job}");
    assert_eq!(job["spec"]["controller"]["lambda"], json!([7.0, 4.0]));
    assert_eq!(job["spec"]["sim"]["t_end"], 2.0);

    // Changing a locked field, however the patch reaches it, is refused with the path.
    for (overrides, path) in [
        (json!({"controller": {"kb": [1.0, 1.74]}}), "controller.kb"),
        (json!({"sim": {"t_end": 50.0}}), "sim.t_end"),
        (json!({"sim": null}), "sim.t_end"),
    ] {
        let body = json!({"preset": "lab1", "overrides": overrides});
        let response = app.post("/api/jobs", &body).await;
        let status = response.status();
        let error: Value = response.json().await.unwrap();
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}: {error}");
        assert_eq!(error["error"]["details"][0]["path"], path, "{error}");
        assert!(
            error["error"]["details"][0]["reason"]
                .as_str()
                .unwrap()
                .contains("locked by the exercise `lab1`"),
            "{error}"
        );
    }
    let (_, list) = app.get("/api/jobs").await;
    assert_eq!(list["total"], 1, "no refused job was stored");
    // Unchanged, and with the locked value written out, it runs.
    app.submit(&json!({"preset": "lab1"})).await;
    app.submit(&json!({"preset": "lab1", "overrides": {"sim": {"t_end": 2.0}}}))
        .await;
}

#[test]
fn a_malformed_preset_file_stops_the_start_naming_the_file_and_the_field() {
    let cases = [
        (
            json!({"title": "t", "preset": "example1"}),
            "lab.json: `task`: missing",
        ),
        (
            json!({"title": "t", "task": "x", "preset": "example1", "locked": ["controller.kz"]}),
            "lab.json: `locked[0]`: `controller.kz` is not a field",
        ),
        (
            json!({"title": "t", "task": "x", "spec": {"plant": {"model": "example1"}}}),
            "lab.json: `spec`: ",
        ),
    ];
    for (value, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        let presets = dir.path().join("presets");
        std::fs::create_dir(&presets).unwrap();
        write(&presets, "lab.json", &value);
        let data = dir.path().join("data");
        let output = Command::new(env!("CARGO_BIN_EXE_backstep"))
            .args(["serve", "--addr", "127.0.0.1:0", "--data"])
            .arg(&data)
            .arg("--presets")
            .arg(&presets)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains("the lab presets: ") && stderr.contains(expected),
            "{value}: {stderr}"
        );
        assert!(
            !data.join("jobs.sqlite").exists(),
            "nothing was opened: {stderr}"
        );
    }
}
