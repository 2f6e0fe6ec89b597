//! Sweeps and tuning (SPEC 6.5) from the command line and as jobs: the same points either
//! way, progress in runs, the result point by point, a cancelled sweep keeping the points
//! it finished, the CSV of one row per point and variant, and every bad field rejected
//! with its path and nothing run.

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

/// Example 1 over 1 s, three members, a comparison and a grid over lambda_1 and a whole kb.
fn sweep() -> Value {
    example1(json!({
        "sim": {"t_end": 1.0},
        "ensemble": {"runs": 3, "seed": 4},
        "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}],
        "sweep": {"axes": [
            {"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0, "points": 3, "scale": "log"},
            {"path": "controller.kb", "values": [[1.1, 1.74], [1.3, 2.0]]}
        ]}
    }))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_job_streams_progress_and_equals_the_command_line() {
    let app = spawn_app().await;
    let job = app.submit(&sweep()).await;
    assert_eq!(job["progress"]["runs"], 18, "6 points of 3 members: {job}");
    let id = job["id"].as_str().unwrap().to_string();
    let streamed = stream_all(&app.ws_url(&id)).await;
    assert_eq!(streamed.last["status"], "completed", "{}", streamed.last);
    let from_frame = streamed.last["sweep"].clone();
    let done = app.wait_finished(&id).await;
    assert_eq!(done["sweep"], from_frame);
    let points = done["sweep"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 6);
    assert_eq!(points[1]["values"]["controller.kb"], json!([1.3, 2.0]));
    assert_eq!(points[5]["values"]["controller.lambda.0"], json!(12.0));
    for point in points {
        let variants = point["statistics"]["variants"].as_object().unwrap();
        assert_eq!(variants.len(), 2, "every variant at every point");
        assert_eq!(point["statistics"]["runs"], 3);
    }
    for variant in ["base", "beta1"] {
        let front = done["sweep"]["pareto"][variant].as_array().unwrap();
        assert!(!front.is_empty());
        assert_eq!(
            done["sweep"]["fronts"][variant].as_array().unwrap().len(),
            front.len()
        );
    }

    // The command line runs the same points on the same paths: the same numbers.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sweep.json");
    std::fs::write(&path, serde_json::to_string(&sweep()).unwrap()).unwrap();
    let output = backstep(&["simulate", "--spec", path.to_str().unwrap()]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let printed: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(printed["sweep"], done["sweep"]);
    let output = backstep(&[
        "simulate",
        "--spec",
        path.to_str().unwrap(),
        "--format",
        "csv",
    ]);
    let csv = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 6 * 2, "{csv}");
    assert!(lines[0].starts_with("point,controller.lambda.0,controller.kb,variant,runs,"));
    assert!(lines[1].starts_with("0,3,1.1;1.74,base,3,"), "{}", lines[1]);

    // The job survives a restart with its result.
    let data = app.shutdown().await;
    let again = crate::helpers::spawn_app_with(Some(data), |_| {}).await;
    let (status, stored) = again.get(&format!("/api/jobs/{id}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(stored["sweep"], done["sweep"]);
}

/// A long sweep cancelled after its first points keeps the points that finished, each
/// complete, and its fronts over them.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_sweep_keeps_its_finished_points() {
    let app = spawn_app().await;
    let job = app
        .submit(&example1(json!({
            "sim": {"t_end": 5.0},
            "sweep": {"axes": [{"path": "controller.lambda.1", "lo": 2.0, "hi": 8.0, "points": 200}]}
        })))
        .await;
    let id = job["id"].as_str().unwrap().to_string();
    let running = app
        .wait_until(&id, |job| {
            job["sweep"]["points"]
                .as_array()
                .is_some_and(|p| p.len() >= 2)
        })
        .await;
    assert_eq!(running["status"], "running", "{running}");
    let (status, _) = app.delete(&format!("/api/jobs/{id}")).await;
    assert_eq!(status, StatusCode::OK);
    let done = app.wait_finished(&id).await;
    assert_eq!(done["status"], "cancelled");
    let points = done["sweep"]["points"].as_array().unwrap();
    assert!(points.len() >= 2 && points.len() < 200, "{}", points.len());
    assert_eq!(done["sweep"]["requested_points"], 200);
    for point in points {
        assert_eq!(point["statistics"]["runs"], 1);
    }
}

/// Each bad field answers 422 on the service and exit 2 on the command line with its
/// path and reason; nothing is run.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_sweeps_and_tunes_are_rejected_with_their_paths() {
    let app = spawn_app().await;
    let dir = tempfile::tempdir().unwrap();
    let tune = |extra: Value| {
        let mut tune = json!({"parameters": [{"path": "controller.lambda.0", "lo": 1.0, "hi": 10.0}],
                              "minimize": "output_index", "budget": 4});
        json_patch::merge(&mut tune, &extra);
        json!({ "tune": tune })
    };
    let axis = |a: Value| json!({"sweep": {"axes": [a]}});
    for (overrides, path, reason) in [
        (
            axis(json!({"path": "controller.lamda.0", "values": [1]})),
            "sweep.axes[0].path",
            "unknown path",
        ),
        (
            axis(json!({"path": "controller.lambda.7", "values": [1]})),
            "sweep.axes[0].path",
            "past the end",
        ),
        (
            axis(json!({"path": "plant.model", "values": [1]})),
            "sweep.axes[0].path",
            "not a number",
        ),
        (
            axis(json!({"path": "controller.beta", "values": []})),
            "sweep.axes[0].values",
            "at least one value",
        ),
        (
            axis(json!({"path": "controller.beta", "lo": 0.8, "hi": 0.9, "points": 0})),
            "sweep.axes[0].points",
            "no points",
        ),
        (
            axis(json!({"path": "controller.beta", "lo": 0.9, "hi": 0.8, "points": 3})),
            "sweep.axes[0].lo",
            "lo must be < hi",
        ),
        (
            axis(
                json!({"path": "noise.intensity", "lo": 0.0, "hi": 1.0, "points": 3, "scale": "log"}),
            ),
            "sweep.axes[0].lo",
            "log",
        ),
        (
            axis(json!({"path": "controller.beta", "values": [0.5]})),
            "sweep.points[0].controller.beta",
            "beta",
        ),
        (
            json!({"ensemble": {"runs": 1000}, "sweep": {"axes": [{"path": "controller.lambda", "lo": 1, "hi": 10, "points": 1000}]}}),
            "sweep",
            "job cost limit",
        ),
        (
            tune(json!({"minimize": "speed"})),
            "tune.minimize",
            "unknown metric",
        ),
        (
            tune(json!({"subject_to": [{"metric": "p_crash", "max": 0.1}]})),
            "tune.subject_to[0].metric",
            "unknown metric",
        ),
        (
            tune(json!({"parameters": [{"path": "controller.lambda.0", "lo": 7.0, "hi": 10.0}]})),
            "tune.parameters[0].path",
            "outside",
        ),
    ] {
        let response = app.post("/api/jobs", &example1(overrides.clone())).await;
        assert_eq!(
            response.status(),
            StatusCode::UNPROCESSABLE_ENTITY,
            "{overrides}"
        );
        let body: Value = response.json().await.unwrap();
        let details = body["error"]["details"].as_array().unwrap();
        assert!(
            details
                .iter()
                .any(|d| d["path"] == path && d["reason"].as_str().unwrap().contains(reason)),
            "{overrides}: {body}"
        );
        let file = dir.path().join("bad.json");
        std::fs::write(&file, example1(overrides.clone()).to_string()).unwrap();
        let output = backstep(&["simulate", "--spec", file.to_str().unwrap()]);
        assert_eq!(output.status.code(), Some(2), "{overrides}");
        assert!(
            String::from_utf8_lossy(&output.stderr).contains(path),
            "{overrides}"
        );
    }
    let (_, list) = app.get("/api/jobs").await;
    assert_eq!(list["total"], 0, "nothing was accepted");
}

/// A tuning job: the spec itself first, no more evaluations than the budget, progress
/// towards budget + 1 ensembles, and the same result as the command line.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tuning_job_equals_the_command_line() {
    let app = spawn_app().await;
    let body = example1(json!({
        "sim": {"t_end": 1.0},
        "ensemble": {"runs": 2, "seed": 3},
        "tune": {"parameters": [{"path": "controller.lambda.0", "lo": 2.0, "hi": 12.0, "scale": "log"},
                                {"path": "controller.gamma.1", "lo": 0.05, "hi": 1.0}],
                 "minimize": "output_index",
                 "subject_to": [{"metric": "p_barrier_crossed", "max": 0.0},
                                {"metric": "control_effort_index", "max": 400.0}],
                 "budget": 8, "seed": 99}
    }));
    let job = app.submit(&body).await;
    assert_eq!(job["progress"]["runs"], 18, "9 ensembles of 2: {job}");
    let id = job["id"].as_str().unwrap().to_string();
    let done = app.wait_finished(&id).await;
    assert_eq!(done["status"], "completed", "{done}");
    let tune = &done["tune"];
    let evaluations = tune["evaluations"].as_array().unwrap();
    assert!(evaluations.len() <= 8);
    assert_eq!(evaluations[0]["values"]["controller.lambda.0"], json!(6.0));
    assert_eq!(tune["validation"]["seed"], 99);
    assert!(tune["validation"]["constraints_hold"].is_boolean());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tune.json");
    std::fs::write(&path, serde_json::to_string(&body).unwrap()).unwrap();
    let output = backstep(&["simulate", "--spec", path.to_str().unwrap()]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let printed: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(printed["tune"], *tune);
}

/// A running tune shows its evaluations and the best so far: `GET` carries `tune` without
/// a validation, and the stream sends each evaluation once, numbered, in order, so that the
/// frames put together are the final evaluations and the last best so far is the final best.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_running_tune_shows_its_evaluations_and_best_so_far_live() {
    let app = spawn_app().await;
    let body = example1(json!({
        "sim": {"t_end": 20.0},
        "ensemble": {"runs": 4, "seed": 3},
        "tune": {"parameters": [{"path": "controller.lambda.0", "lo": 2.0, "hi": 12.0},
                                {"path": "controller.gamma.1", "lo": 0.05, "hi": 1.0}],
                 "minimize": "output_index", "budget": 8, "seed": 5}
    }));
    let job = app.submit(&body).await;
    let id = job["id"].as_str().unwrap().to_string();
    let url = app.ws_url(&id);
    let stream = tokio::spawn(async move { crate::helpers::stream_all(&url).await });
    let running = app
        .wait_until(&id, |job| {
            job["status"] != "running"
                || job["tune"]["evaluations"]
                    .as_array()
                    .is_some_and(|e| !e.is_empty())
        })
        .await;
    let streamed = stream.await.unwrap();
    let done = app.wait_finished(&id).await;
    assert_eq!(done["status"], "completed", "{done}");
    let tune = &done["tune"];
    let evaluations = tune["evaluations"].as_array().unwrap();
    if running["status"] == "running" {
        let so_far = &running["tune"];
        assert!(so_far["validation"].is_null(), "{so_far}");
        let seen = so_far["evaluations"].as_array().unwrap();
        assert_eq!(
            seen[..],
            evaluations[..seen.len()],
            "a prefix of the final ones"
        );
    }
    assert!(
        !streamed.tune.is_empty(),
        "no tune_progress frame: {:?}",
        streamed.last
    );
    let mut joined = Vec::new();
    for frame in &streamed.tune {
        assert_eq!(frame["from"], joined.len(), "no gap, no repeat: {frame}");
        assert_eq!(frame["budget"], 8);
        let batch = frame["evaluations"].as_array().unwrap();
        assert!(!batch.is_empty(), "{frame}");
        joined.extend(batch.iter().cloned());
    }
    assert_eq!(
        joined[..],
        evaluations[..],
        "the frames are the evaluations"
    );
    assert_eq!(streamed.tune.last().unwrap()["best"], tune["best"]);
    assert!(streamed.last["tune"]["validation"].is_object());
    app.shutdown().await;
}

/// A study's cost (SPEC 2.7: points x variants x (members + fault tables) x time points)
/// counts against the service's own
/// job cost limit (`--max-job-steps`), and the 422 names that limit and how to raise it.
#[tokio::test]
async fn a_sweep_past_the_servers_job_cost_limit_is_refused_naming_the_limit() {
    let app = crate::helpers::spawn_app_with(None, |config| {
        config.jobs.limits.max_job_steps = 100_000;
    })
    .await;
    // Example 1 over 1 s at dt = 1 ms: 1,000 steps a member.
    let sweep = |points: u32| {
        example1(json!({
            "sim": {"t_end": 1.0},
            "ensemble": {"runs": 10, "seed": 1},
            "sweep": {"axes": [{"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0, "points": points}]}
        }))
    };
    let response = app.post("/api/jobs", &sweep(20)).await;
    assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["error"]["code"], "limit_exceeded", "{body}");
    let detail = &body["error"]["details"][0];
    assert_eq!(detail["path"], "sweep", "{body}");
    let reason = detail["reason"].as_str().unwrap();
    assert!(reason.contains("at most 100000 member-steps"), "{reason}");
    assert!(reason.contains("--max-job-steps"), "{reason}");
    assert!(
        reason.contains(
            "20 points x 1 variants x (10 members + 2 fault tables) x 1001 time points = 240240"
        ),
        "{reason}"
    );
    // Five points are 60,060 member-steps: within the limit.
    let response = app.post("/api/validate", &sweep(5)).await;
    assert_eq!(response.status(), StatusCode::OK);
    let (_, list) = app.get("/api/jobs").await;
    assert_eq!(list["total"], 0, "nothing was accepted");
}
