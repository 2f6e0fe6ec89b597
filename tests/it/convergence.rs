//! Convergence studies (SPEC 6.3) from the command line and as jobs on the service: the
//! same study either way, progress in runs, the result in the job and its final frame,
//! and every bad numerical field rejected with its path.

use std::process::{Command, Output};

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app, stream_all};

fn backstep(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(args)
        .env("BACKSTEP_THREADS", "2")
        .output()
        .expect("backstep runs")
}

/// Example 1 over 2 s, three members, two halvings of dt at a 1 ms control period.
fn study() -> Value {
    example1(json!({"sim": {"t_end": 2.0, "scheme": "euler_maruyama"},
                    "ensemble": {"runs": 3, "seed": 4},
                    "convergence": {"levels": 2}}))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_convergence_job_streams_progress_and_equals_the_command_line() {
    let app = spawn_app().await;
    let job = app.submit(&study()).await;
    assert_eq!(job["progress"]["runs"], 9, "3 members at 3 levels: {job}");
    assert!(job["ensemble"].is_null(), "a study, not an ensemble: {job}");
    let id = job["id"].as_str().unwrap().to_string();
    let streamed = stream_all(&app.ws_url(&id)).await;
    assert_eq!(
        streamed.samples, 0,
        "a study keeps no trajectory of its own"
    );
    assert_eq!(streamed.last["status"], "completed");
    let from_frame = streamed.last["convergence"].clone();
    assert!(from_frame.is_object(), "{}", streamed.last);
    let done = app.wait_finished(&id).await;
    assert_eq!(done["convergence"], from_frame);
    assert_eq!(done["progress"]["runs_done"], 9);
    for frame in &streamed.progress {
        assert_eq!(frame["runs"], 9);
        assert!(frame["statistics"].is_null());
    }
    let result = &done["convergence"];
    assert_eq!(result["members"], 3);
    let levels = result["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 3);
    let dts: Vec<f64> = levels.iter().map(|l| l["dt"].as_f64().unwrap()).collect();
    assert_eq!(dts, [0.001, 0.0005, 0.00025]);
    assert!(levels[2]["strong_error"].is_null());
    assert!(levels[0]["strong_error"].as_f64().unwrap() > 0.0);

    // The command line runs the same study on the same paths: the same numbers.
    let document = serde_json::to_string(&study()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("study.json");
    std::fs::write(&path, document).unwrap();
    let output = backstep(&["converge", "--spec", path.to_str().unwrap()]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let printed: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(printed, *result);

    // The job survives a restart with its result.
    let data = app.shutdown().await;
    let again = crate::helpers::spawn_app_with(Some(data), |_| {}).await;
    let (status, stored) = again.get(&format!("/api/jobs/{id}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(stored["convergence"], *result);
}

/// Bad numerical fields answer 422 with their paths on the service and exit 2 on the
/// command line, and nothing is run.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_numerical_fields_are_rejected_with_their_paths() {
    let app = spawn_app().await;
    for (overrides, path) in [
        (json!({"sim": {"control_dt": 0.003}}), "sim.control_dt"),
        (json!({"convergence": {"levels": 9}}), "convergence.levels"),
        (
            json!({"noise": {"channels": "independent"}, "sim": {"scheme": "milstein"}}),
            "sim.scheme",
        ),
        (
            json!({"sim": {"dt": 1e-5, "control_dt": 1e-5}, "convergence": {"levels": 6}}),
            "convergence.levels",
        ),
        (json!({"controller": {"beta": 0.6}}), "controller.beta"),
    ] {
        let response = app.post("/api/jobs", &example1(overrides.clone())).await;
        assert_eq!(
            response.status(),
            StatusCode::UNPROCESSABLE_ENTITY,
            "{overrides}"
        );
        let body: Value = response.json().await.unwrap();
        let paths: Vec<&str> = body["error"]["details"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d["path"].as_str().unwrap())
            .collect();
        assert!(paths.contains(&path), "{overrides}: {body}");
    }
    let (_, list) = app.get("/api/jobs").await;
    assert_eq!(list["total"], 0, "nothing was accepted");
    let output = backstep(&["converge", "--preset", "example1", "--levels", "0"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("convergence.levels"));
    let output = backstep(&[
        "simulate",
        "--preset",
        "example1",
        "--set",
        "sim.control_dt=0.0015",
    ]);
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("sim.control_dt") && stderr.contains("power of two"),
        "{stderr}"
    );
}
