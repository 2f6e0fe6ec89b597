//! The HTTP API of SPEC 5.4 and docs/wire.md: jobs, trajectories, presets, errors, the
//! queue bound, cancellation, health and metrics.

use std::time::{Duration, Instant};

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{example1, long_job, spawn_app, spawn_app_with};

fn column(trajectory: &Value, name: &str) -> Vec<f64> {
    trajectory["columns"][name]
        .as_array()
        .unwrap_or_else(|| panic!("no column {name}"))
        .iter()
        .map(|v| v.as_f64().expect("a number"))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_runs_to_completion_and_its_trajectory_comes_as_json_and_csv() {
    let app = spawn_app().await;
    let job = app.submit(&json!({"preset": "example1"})).await;
    assert_eq!(job["status"], "queued");
    assert_eq!(job["preset"], "example1");
    assert_eq!(
        job["spec"]["plant"]["model"], "example1",
        "the resolved spec"
    );
    assert_eq!(job["spec"]["noise"]["intensity"], 0.1);
    assert!(job["summary"].is_null());
    assert_eq!(job["warnings"][0]["path"], "controller.kb[0]");
    let created = job["created_at"].as_str().unwrap();
    assert!(created.ends_with('Z') && created.len() == 24, "{created}");
    let id = job["id"].as_str().unwrap();

    let done = app.wait_finished(id).await;
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(done["summary"]["samples"], 5001);
    assert_eq!(done["summary"]["steps"], 50001);
    assert_eq!(
        done["progress"],
        json!({"t": 50.0, "t_end": 50.0, "samples": 5001})
    );
    assert!(done["started_at"].as_str().unwrap() >= created);
    assert!(done["finished_at"].as_str().unwrap() >= done["started_at"].as_str().unwrap());
    assert!(done["summary"]["output_index"].as_f64().unwrap() > 0.0);

    let trajectory = app.trajectory(id).await;
    let names: Vec<&str> = trajectory["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["t", "yd", "x1", "x2", "z1", "z2", "alpha1", "theta1", "theta2", "V", "v", "rho", "u"]
    );
    let t = column(&trajectory, "t");
    assert_eq!(t.len(), 5001);
    assert_eq!((t[0], t[5000]), (0.0, 50.0));
    // Eq. (87) recomputed from the trajectory: sum of (x1 - yd)^2 over the samples.
    let (x1, yd) = (column(&trajectory, "x1"), column(&trajectory, "yd"));
    let output_index: f64 = x1.iter().zip(&yd).map(|(x, y)| (x - y).powi(2)).sum();
    let reported = done["summary"]["output_index"].as_f64().unwrap();
    assert!(
        (output_index - reported).abs() <= 1e-9 * reported,
        "{output_index} vs {reported}"
    );

    let response = app
        .client
        .get(app.url(&format!("/api/jobs/{id}/trajectory?format=csv")))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/csv"));
    let csv = response.text().await.unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 5002, "a header and one row per sample");
    assert_eq!(lines[0], names.join(","));
    for row in [1, 2500, 5001] {
        let values: Vec<f64> = lines[row].split(',').map(|v| v.parse().unwrap()).collect();
        for (k, name) in names.iter().enumerate() {
            assert_eq!(
                values[k],
                column(&trajectory, name)[row - 1],
                "{name} row {row}"
            );
        }
    }
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_are_listed_newest_first_with_paging_and_without_specs() {
    let app = spawn_app().await;
    let mut ids = Vec::new();
    for seed in 1..=3 {
        let job = app
            .submit(&example1(
                json!({"sim": {"t_end": 0.5}, "noise": {"seed": seed}}),
            ))
            .await;
        ids.push(job["id"].as_str().unwrap().to_string());
    }
    for id in &ids {
        app.wait_finished(id).await;
    }
    let (status, page) = app.get("/api/jobs?limit=2").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(page["total"], 3);
    let listed: Vec<&str> = page["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(listed, [ids[2].as_str(), ids[1].as_str()]);
    assert!(
        page["jobs"][0].get("spec").is_none(),
        "listings leave the spec out"
    );
    assert_eq!(page["jobs"][0]["status"], "completed");
    let (_, rest) = app.get("/api/jobs?limit=2&offset=2").await;
    assert_eq!(rest["jobs"].as_array().unwrap().len(), 1);
    assert_eq!(rest["jobs"][0]["id"], ids[0].as_str());
    app.shutdown().await;
}

/// Sends a raw body and answers the status and the error object.
async fn post_raw(app: &crate::helpers::TestApp, body: Vec<u8>) -> (StatusCode, Value) {
    let response = app
        .client
        .post(app.url("/api/jobs"))
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    let status = response.status();
    (status, response.json().await.unwrap())
}

fn paths(error: &Value) -> Vec<&str> {
    error["error"]["details"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["path"].as_str().unwrap())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_kind_of_bad_input_gets_its_status_code_and_field_path() {
    let app = spawn_app().await;

    let (status, error) = post_raw(&app, b"{\"preset\": \"example1\",".to_vec()).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert_eq!(error["error"]["code"], "malformed_json");

    let bad_kb = example1(json!({"controller": {"kb": [1.1, -1.0]}}));
    let response = app.post("/api/jobs", &bad_kb).await;
    assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let error: Value = response.json().await.unwrap();
    assert_eq!(error["error"]["code"], "invalid_spec");
    assert!(paths(&error).contains(&"controller.kb[1]"), "{error}");

    // Every problem is listed, each with its path.
    let two = example1(json!({"controller": {"kb": [1.1, -1.0]}, "sim": {"dt": -0.001}}));
    let error: Value = app.post("/api/jobs", &two).await.json().await.unwrap();
    let listed = paths(&error);
    assert!(
        listed.contains(&"controller.kb[1]") && listed.contains(&"sim.dt"),
        "{error}"
    );

    let error: Value = app
        .post("/api/jobs", &json!({"preset": "example1-printed"}))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(
        error["error"]["code"], "invalid_spec",
        "z2(0) > kb2: {error}"
    );

    let unknown = json!({"preset": "example1", "overrides": {"sim": {"t_stop": 3}}});
    let response = app.post("/api/jobs", &unknown).await;
    assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let error: Value = response.json().await.unwrap();
    assert!(
        paths(&error).iter().any(|p| p.starts_with("sim")),
        "{error}"
    );

    // Service limits: 422 `limit_exceeded`, naming the field and the limit.
    let steps = example1(json!({"sim": {"t_end": 1e6}}));
    let response = app.post("/api/jobs", &steps).await;
    assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let error: Value = response.json().await.unwrap();
    assert_eq!(error["error"]["code"], "limit_exceeded");
    assert!(paths(&error).contains(&"sim.dt"), "{error}");
    assert!(error["error"]["details"][0]["reason"]
        .as_str()
        .unwrap()
        .contains("step limit"));
    let nodes = example1(json!({"controller": {"networks": [
        {"inputs": ["x1", "yd"], "width": 2.0, "grid": {"lo": -5, "hi": 5, "per_axis": 7}},
        {"inputs": ["x1", "x2", "theta1"], "width": 2.0, "grid": {"lo": -5, "hi": 5, "per_axis": 1000}}
    ]}}));
    let error: Value = app.post("/api/jobs", &nodes).await.json().await.unwrap();
    assert_eq!(error["error"]["code"], "limit_exceeded");
    assert!(
        paths(&error).contains(&"controller.networks[1].grid.per_axis"),
        "{error}"
    );

    // 413 over 256 KiB, before anything is parsed.
    let big = format!(
        "{{\"preset\": \"example1\", \"pad\": \"{}\"}}",
        "x".repeat(300 * 1024)
    );
    let (status, error) = post_raw(&app, big.into_bytes()).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(error["error"]["code"], "payload_too_large");

    // A body that is not declared JSON.
    let response = app
        .client
        .post(app.url("/api/jobs"))
        .body("{}")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);

    // 404 for unknown jobs, ids that are not ids, presets and routes.
    for path in [
        "/api/jobs/6f1c0c3e-0000-4000-8000-000000000000",
        "/api/jobs/not-an-id",
        "/api/jobs/6f1c0c3e-0000-4000-8000-000000000000/trajectory",
        "/api/presets/example9",
        "/api/nothing",
    ] {
        let (status, error) = app.get(path).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{path}");
        assert_eq!(error["error"]["code"], "not_found", "{path}");
    }
    let (status, error) = app.get("/api/jobs?limit=many").await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert_eq!(error["error"]["code"], "bad_request");

    // Nothing above was stored.
    let (_, page) = app.get("/api/jobs").await;
    assert_eq!(page["total"], 0);
    app.shutdown().await;
}

/// Each problem of a deserialisation names what the field should hold and what it held, as
/// fields (docs/wire.md, "Errors"), so that a client words them without reading serde's text.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_problems_carry_the_kinds_expected_and_received() {
    let app = spawn_app().await;
    let detail = |error: &Value| -> Value { error["error"]["details"][0].clone() };
    // (body, path, expected, received): a JSON kind, or the allowed names (a subset here).
    let table = [
        (
            example1(json!({"controller": {"kb": ["abc", 1.74]}})),
            "controller.kb[0]",
            json!("number"),
            "string",
        ),
        (
            example1(json!({"sim": {"dt": true}})),
            "sim.dt",
            json!("number"),
            "boolean",
        ),
        (
            example1(json!({"ensemble": {"runs": 2.5}})),
            "ensemble.runs",
            json!("unsigned integer"),
            "number",
        ),
        (
            example1(json!({"sim": {"x0": 0.1}})),
            "sim.x0",
            json!("array"),
            "number",
        ),
        (
            example1(json!({"sim": {"t_stop": 3}})),
            "sim.t_stop",
            json!(["t_end", "dt"]),
            "unknown field",
        ),
        (
            example1(json!({"sim": {"scheme": "rk9"}})),
            "sim.scheme",
            json!(["euler_maruyama", "milstein"]),
            "unknown variant",
        ),
        (
            json!({"preset": "example9"}),
            "preset",
            json!(["example1"]),
            "unknown variant",
        ),
        (
            json!({"preset": "example1", "colour": 1}),
            "colour",
            json!(["preset", "overrides"]),
            "unknown field",
        ),
    ];
    for (body, path, expected, received) in table {
        let response = app.post("/api/validate", &body).await;
        assert_eq!(
            response.status(),
            StatusCode::UNPROCESSABLE_ENTITY,
            "{body}"
        );
        let error: Value = response.json().await.unwrap();
        let d = detail(&error);
        assert_eq!(d["path"], path, "{error}");
        assert_eq!(d["received"], received, "{error}");
        match expected {
            Value::Array(names) => {
                let allowed = d["expected"].as_array().expect("a list of names");
                for name in names {
                    assert!(allowed.contains(&name), "{name} in {error}");
                }
            }
            kind => assert_eq!(d["expected"], kind, "{error}"),
        }
    }
    // A missing field: its name is what was expected.
    let mut spec = app.get("/api/presets/example1").await.1["spec"].clone();
    spec.as_object_mut().unwrap().remove("plant");
    let error: Value = app.post("/api/validate", &spec).await.json().await.unwrap();
    assert_eq!(detail(&error)["path"], "plant", "{error}");
    assert_eq!(detail(&error)["received"], "missing field", "{error}");
    assert_eq!(detail(&error)["expected"], json!(["plant"]), "{error}");
    // A value out of range has neither: its reason says it all.
    let error: Value = app
        .post(
            "/api/validate",
            &example1(json!({"controller": {"kb": [1.1, -1.0]}})),
        )
        .await
        .json()
        .await
        .unwrap();
    let d = detail(&error);
    assert_eq!(d["path"], "controller.kb[1]", "{error}");
    assert!(
        d.get("expected").is_none() && d.get("received").is_none(),
        "{error}"
    );
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn validate_resolves_a_job_without_running_it() {
    let app = spawn_app().await;
    let response = app
        .post(
            "/api/validate",
            &example1(json!({"controller": {"lambda": [8, 4]}})),
        )
        .await;
    assert_eq!(response.status(), StatusCode::OK);
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["spec"]["controller"]["lambda"], json!([8.0, 4.0]));
    assert_eq!(body["warnings"][0]["path"], "controller.kb[0]");
    let response = app
        .post(
            "/api/validate",
            &example1(json!({"controller": {"kb": [1.1, -1.0]}})),
        )
        .await;
    assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let (_, page) = app.get("/api/jobs").await;
    assert_eq!(page["total"], 0, "validation stores nothing");
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn presets_are_listed_and_served_with_their_specs() {
    let app = spawn_app().await;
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
            "example2-transient"
        ]
    );
    let (status, preset) = app.get("/api/presets/example2").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(preset["spec"]["plant"]["model"], "manipulator");
    assert!(!preset["description"].as_str().unwrap().is_empty());
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancelling_a_running_job_stops_it_and_keeps_its_samples() {
    let app = spawn_app().await;
    let job = app.submit(&long_job(10_000.0)).await;
    let id = job["id"].as_str().unwrap();
    app.wait_running(id).await;

    // The answer comes once the run has stopped (how long that takes is measured by
    // `cargo bench --bench load`, not asserted here).
    let (status, cancelled) = app.delete(&format!("/api/jobs/{id}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(cancelled["status"], "cancelled", "{cancelled}");
    let summary = &cancelled["summary"];
    assert_eq!(summary["ended_at"]["reason"], "cancelled");
    let samples = summary["samples"].as_u64().unwrap();
    assert!(samples > 0 && samples < 10_001, "{samples}");

    let trajectory = app.trajectory(id).await;
    let t = column(&trajectory, "t");
    assert_eq!(t.len() as u64, samples, "what was computed is kept");
    // The run stopped at its next sample or its next check between samples (SPEC 2.5
    // records no sample after the stop), so the last sample is at most one interval back.
    let ended = summary["ended_at"]["time"].as_f64().unwrap();
    let last = *t.last().unwrap();
    assert!(
        last <= ended && ended - last < 1.0,
        "last sample {last}, ended {ended}"
    );
    // Cancelling again answers the job as it is.
    let (status, again) = app.delete(&format!("/api/jobs/{id}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(again["summary"], cancelled["summary"]);
    app.shutdown().await;
}

/// A job that records a sample only at each end (sample_dt = t_end) is still cancelled
/// mid-run: the stepper asks its observer every few thousand steps, so the run stops
/// between its two samples instead of running on to the second.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancelling_a_job_with_sparse_samples_stops_it_between_samples() {
    let app = spawn_app().await;
    let job = app
        .submit(&example1(
            json!({"sim": {"t_end": 5000.0, "sample_dt": 5000.0},
                                 "noise": {"intensity": 0.0}}),
        ))
        .await;
    let id = job["id"].as_str().unwrap();
    app.wait_running(id).await;
    let (status, cancelled) = app.delete(&format!("/api/jobs/{id}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(cancelled["status"], "cancelled", "{cancelled}");
    let ended = cancelled["summary"]["ended_at"]["time"].as_f64().unwrap();
    assert!(ended > 0.0 && ended < 5000.0, "{ended}");
    assert_eq!(cancelled["summary"]["samples"], 1);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_queue_answers_503_with_retry_after_and_a_queued_job_can_be_cancelled() {
    let app = spawn_app_with(None, |config| {
        config.jobs.workers = 1;
        config.jobs.queue_capacity = 1;
    })
    .await;
    let running = app.submit(&long_job(10_000.0)).await;
    let running = running["id"].as_str().unwrap();
    app.wait_running(running).await;
    let queued = app.submit(&long_job(10_000.0)).await;
    let queued = queued["id"].as_str().unwrap();

    let response = app.post("/api/jobs", &long_job(10_000.0)).await;
    assert_eq!(response.status(), StatusCode::SERVICE_UNAVAILABLE);
    let retry: u64 = response.headers()["retry-after"]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!(retry >= 1);
    let error: Value = response.json().await.unwrap();
    assert_eq!(error["error"]["code"], "queue_full");

    let (_, health) = app.get("/api/health").await;
    assert_eq!(health["queue_depth"], 1);
    assert_eq!(health["running"], 1);

    let (status, cancelled) = app.delete(&format!("/api/jobs/{queued}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(cancelled["status"], "cancelled");
    assert!(cancelled["summary"].is_null(), "it never ran");
    // Its place is free again.
    let third = app.submit(&long_job(10_000.0)).await;
    for id in [running, third["id"].as_str().unwrap()] {
        app.delete(&format!("/api/jobs/{id}")).await;
        assert_eq!(app.wait_finished(id).await["status"], "cancelled");
    }
    assert_eq!(app.job(queued).await["status"], "cancelled");
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_and_metrics_report_jobs_queue_durations_and_steps() {
    let app = spawn_app().await;
    let (status, health) = app.get("/api/health").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(health["status"], "ok");
    assert_eq!(health["workers"], 2);

    let submitted = Instant::now();
    let job = app.submit(&example1(json!({"sim": {"t_end": 1.0}}))).await;
    app.wait_finished(job["id"].as_str().unwrap()).await;
    // The job counts come from the database, which may lag the job's end by a moment; the
    // deadline only keeps a broken server from hanging the test.
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let response = app.client.get(app.url("/metrics")).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK);
        assert!(response.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/plain"));
        let text = response.text().await.unwrap();
        let missing: Vec<&str> = [
            "backstep_jobs{status=\"completed\"} 1",
            "backstep_queue_depth 0",
            "backstep_run_duration_seconds_count 1",
            "backstep_simulated_steps_total 1001",
            "backstep_jobs_finished_total{status=\"completed\"} 1",
        ]
        .into_iter()
        .filter(|line| !text.lines().any(|l| l == *line))
        .collect();
        if missing.is_empty() {
            // The worker's CPU time in the run: some, and no more than the time since the
            // job was submitted (one run on one thread).
            let run_cpu: f64 = text
                .lines()
                .find_map(|l| l.strip_prefix("backstep_run_cpu_seconds_total "))
                .and_then(|v| v.trim().parse().ok())
                .unwrap_or_else(|| panic!("no backstep_run_cpu_seconds_total in\n{text}"));
            let elapsed = submitted.elapsed().as_secs_f64();
            assert!(
                run_cpu > 0.0 && run_cpu <= elapsed,
                "{run_cpu} s in {elapsed} s"
            );
            // The workers' waits for the store: the job's start was stored while its
            // worker waited, and two workers cannot have waited longer than the test ran.
            let waits: f64 = text
                .lines()
                .find_map(|l| l.strip_prefix("backstep_worker_store_wait_seconds_total "))
                .and_then(|v| v.trim().parse().ok())
                .unwrap_or_else(|| {
                    panic!("no backstep_worker_store_wait_seconds_total in\n{text}")
                });
            assert!(
                waits > 0.0 && waits <= 2.0 * elapsed,
                "{waits} s of waits in {elapsed} s"
            );
            break;
        }
        assert!(Instant::now() < deadline, "no {missing:?} in\n{text}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_docs_and_vendored_plot_library_are_served() {
    let app = spawn_app().await;
    for (path, kind) in [
        ("/", "text/html"),
        ("/vendor/uplot/uPlot.iife.min.js", "javascript"),
        ("/docs/", "text/html"),
        ("/api/openapi.json", "application/json"),
    ] {
        let response = app.client.get(app.url(path)).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{path}");
        let content_type = response.headers()["content-type"]
            .to_str()
            .unwrap()
            .to_string();
        assert!(content_type.contains(kind), "{path}: {content_type}");
    }
    app.shutdown().await;
}
