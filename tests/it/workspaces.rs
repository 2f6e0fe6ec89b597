//! Workspaces for teaching labs (SPEC 6.6) over HTTP and the websocket: three tokens (two
//! students and their instructor) and the admin; isolation (another's job answers 404),
//! quotas (429 with the limit named) and the fair share of the pool across owners.

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{example1, long_job, spawn_app_with, TestApp};

const ADMIN: &str = "admin-token-for-the-tests-0123";

async fn lab(configure: impl FnOnce(&mut backstep::http::ServerConfig)) -> TestApp {
    spawn_app_with(None, |config| {
        config.admin_token = Some(ADMIN.to_string());
        configure(config);
    })
    .await
}

async fn call(
    app: &TestApp,
    method: reqwest::Method,
    path: &str,
    token: Option<&str>,
    body: Option<&Value>,
) -> (StatusCode, Value, reqwest::header::HeaderMap) {
    let mut request = app.client.request(method, app.url(path));
    if let Some(token) = token {
        request = request.bearer_auth(token);
    }
    if let Some(body) = body {
        request = request.json(body);
    }
    let response = request.send().await.unwrap();
    let status = response.status();
    let headers = response.headers().clone();
    let text = response.text().await.unwrap();
    (
        status,
        serde_json::from_str(&text).unwrap_or(Value::Null),
        headers,
    )
}

async fn workspace(app: &TestApp, body: Value) -> Value {
    let (status, created, _) = call(
        app,
        reqwest::Method::POST,
        "/api/workspaces",
        Some(ADMIN),
        Some(&body),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    created
}

async fn submit_as(app: &TestApp, token: &str, body: &Value) -> String {
    let (status, job, _) = call(
        app,
        reqwest::Method::POST,
        "/api/jobs",
        Some(token),
        Some(body),
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{job}");
    job["id"].as_str().unwrap().to_string()
}

async fn status_as(app: &TestApp, token: &str, id: &str) -> Value {
    let (status, job, _) = call(
        app,
        reqwest::Method::GET,
        &format!("/api/jobs/{id}"),
        Some(token),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{job}");
    job
}

fn tokens(created: &Value) -> (String, String, String) {
    let students = created["student_tokens"].as_array().unwrap();
    (
        created["instructor_token"].as_str().unwrap().to_string(),
        students[0].as_str().unwrap().to_string(),
        students[1].as_str().unwrap().to_string(),
    )
}

// On both backends: the workspace queries are the ones whose SQL differs most.
crate::on_both_backends! {
async fn a_student_sees_only_its_own_jobs_and_the_instructor_sees_the_workspace(backend) {
    let app = lab(|c| backend.configure(c)).await;
    let created = workspace(&app, json!({"name": "lab1", "students": 2})).await;
    assert_eq!(
        created["members"],
        json!(["instructor", "student-01", "student-02"])
    );
    let (instructor, alice, bob) = tokens(&created);
    let other = workspace(&app, json!({"name": "lab2", "students": 1})).await;
    let stranger = other["student_tokens"][0].as_str().unwrap().to_string();

    let id = submit_as(&app, &alice, &example1(json!({"sim": {"t_end": 1.0}}))).await;
    let job = status_as(&app, &alice, &id).await;
    assert_eq!(job["owner"]["member"], "student-01");

    // Another student, and a student of another workspace: as if the job did not exist.
    for token in [&bob, &stranger] {
        for (method, path) in [
            (reqwest::Method::GET, format!("/api/jobs/{id}")),
            (reqwest::Method::GET, format!("/api/jobs/{id}/trajectory")),
            (reqwest::Method::DELETE, format!("/api/jobs/{id}")),
        ] {
            let (status, body, _) = call(&app, method.clone(), &path, Some(token), None).await;
            assert_eq!(status, StatusCode::NOT_FOUND, "{method} {path}: {body}");
            assert_eq!(body["error"]["message"], format!("no job `{id}`"));
        }
        let (_, list, _) = call(&app, reqwest::Method::GET, "/api/jobs", Some(token), None).await;
        assert_eq!(list["total"], 0, "{list}");
        let refused =
            tokio_tungstenite::connect_async(format!("{}?token={token}", app.ws_url(&id)))
                .await
                .expect_err("no stream of another's job");
        match refused {
            tokio_tungstenite::tungstenite::Error::Http(response) => {
                assert_eq!(response.status(), 404)
            }
            other => panic!("expected a 404 answer, got {other}"),
        }
    }
    // Bob's DELETE changed nothing.
    let finished = app_wait(&app, &alice, &id).await;
    assert_eq!(finished["status"], "completed");

    // Alice streams her own job with ?token=.
    let streamed = crate::helpers::stream_all(&format!("{}?token={alice}", app.ws_url(&id))).await;
    assert_eq!(streamed.last["status"], "completed");

    // The instructor sees the workspace's jobs by student; the admin sees everything.
    let bobs = submit_as(&app, &bob, &example1(json!({"sim": {"t_end": 1.0}}))).await;
    let strangers = submit_as(&app, &stranger, &example1(json!({"sim": {"t_end": 1.0}}))).await;
    let (_, list, _) = call(
        &app,
        reqwest::Method::GET,
        "/api/jobs",
        Some(&instructor),
        None,
    )
    .await;
    let mut seen: Vec<(String, String)> = list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| {
            (
                j["id"].as_str().unwrap().to_string(),
                j["owner"]["member"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    seen.sort();
    let mut expected = vec![
        (id.clone(), "student-01".to_string()),
        (bobs.clone(), "student-02".to_string()),
    ];
    expected.sort();
    assert_eq!(seen, expected);
    let (status, _, _) = call(
        &app,
        reqwest::Method::GET,
        &format!("/api/jobs/{strangers}"),
        Some(&instructor),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (_, all, _) = call(&app, reqwest::Method::GET, "/api/jobs", Some(ADMIN), None).await;
    assert_eq!(all["total"], 3);

    // Who is signed in.
    let (_, me, _) = call(&app, reqwest::Method::GET, "/api/whoami", Some(&bob), None).await;
    assert_eq!(
        (
            me["role"].as_str(),
            me["member"].as_str(),
            me["workspace_name"].as_str()
        ),
        (Some("student"), Some("student-02"), Some("lab1"))
    );
    app.shutdown().await;
}
}

async fn app_wait(app: &TestApp, token: &str, id: &str) -> Value {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    loop {
        let job = status_as(app, token, id).await;
        if !matches!(job["status"].as_str(), Some("queued" | "running")) {
            return job;
        }
        assert!(std::time::Instant::now() < deadline, "{job}");
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_tokens_and_wrong_roles_get_clear_errors_and_change_nothing() {
    let clock = backstep::jobs::clock::Clock::default();
    let app = lab(|config| config.jobs.clock = clock.clone()).await;
    let (status, body, headers) = call(&app, reqwest::Method::GET, "/api/jobs", None, None).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("Bearer"),
        "{body}"
    );
    assert_eq!(headers["www-authenticate"], "Bearer");
    let (status, body, _) = call(
        &app,
        reqwest::Method::GET,
        "/api/jobs",
        Some("bst_nonsense"),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .starts_with("unknown token"));
    // The health check needs no token; the dashboard's files neither.
    let (status, _, _) = call(&app, reqwest::Method::GET, "/api/health", None, None).await;
    assert_eq!(status, StatusCode::OK);

    let created = workspace(&app, json!({"name": "lab1", "students": 1})).await;
    let (instructor, _, _) = (created["instructor_token"].as_str().unwrap(), 0, 0);
    let (status, body, _) = call(
        &app,
        reqwest::Method::POST,
        "/api/workspaces",
        Some(instructor),
        Some(&json!({"name": "mine", "students": 3})),
    )
    .await;
    assert_eq!(status, StatusCode::FORBIDDEN, "{body}");
    // Bad workspace requests name the field.
    for (request, path) in [
        (json!({"name": "lab 1", "students": 3}), "name"),
        (json!({"name": "lab3", "students": 0}), "students"),
        (
            json!({"name": "lab3", "students": 2, "quota": {"max_runing": 1}}),
            "quota",
        ),
        (
            json!({"name": "lab3", "students": 2, "expires_in_days": -1}),
            "expires_in_days",
        ),
    ] {
        let (status, body, _) = call(
            &app,
            reqwest::Method::POST,
            "/api/workspaces",
            Some(ADMIN),
            Some(&request),
        )
        .await;
        assert_eq!(
            status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{request}: {body}"
        );
        assert!(
            body["error"]["details"][0]["path"]
                .as_str()
                .unwrap()
                .starts_with(path),
            "{request}: {body}"
        );
    }
    let (status, _, _) = call(
        &app,
        reqwest::Method::POST,
        "/api/workspaces",
        Some(ADMIN),
        Some(&json!({"name": "lab1", "students": 1})),
    )
    .await;
    assert_eq!(status, StatusCode::CONFLICT);

    // An expired token: a workspace whose tokens last a day, two days on.
    let brief = workspace(
        &app,
        json!({"name": "brief", "students": 1, "expires_in_days": 1.0}),
    )
    .await;
    let token = brief["student_tokens"][0].as_str().unwrap();
    let (status, body, _) = call(&app, reqwest::Method::GET, "/api/jobs", Some(token), None).await;
    assert_eq!(status, StatusCode::OK, "a token within its day: {body}");
    clock.advance(std::time::Duration::from_secs(2 * 86_400));
    let (status, body, _) = call(&app, reqwest::Method::GET, "/api/jobs", Some(token), None).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("expired"),
        "{body}"
    );

    // A deleted workspace's tokens stop working.
    let id = created["id"].as_str().unwrap();
    let (status, _, _) = call(
        &app,
        reqwest::Method::DELETE,
        &format!("/api/workspaces/{id}"),
        Some(ADMIN),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NO_CONTENT);
    let (status, _, _) = call(
        &app,
        reqwest::Method::GET,
        "/api/jobs",
        Some(instructor),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn quotas_answer_429_naming_the_limit() {
    let app = lab(|config| config.jobs.workers = 1).await;
    let created = workspace(
        &app,
        json!({"name": "lab1", "students": 2, "quota":
            {"max_running": 1, "max_queued": 1, "max_steps_per_job": 5000000, "max_samples_per_job": 5001}}),
    )
    .await;
    let (_, alice, bob) = tokens(&created);
    // 50 s at the presets' dt = 1 ms: 50,001 time points; 120 members and the fault's two
    // tables (SPEC 2.7) are 6,100,122, over 5,000,000.
    let big = example1(json!({"ensemble": {"runs": 120}}));
    let (status, body, headers) = call(
        &app,
        reqwest::Method::POST,
        "/api/jobs",
        Some(&alice),
        Some(&big),
    )
    .await;
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS, "{body}");
    assert_eq!(body["error"]["code"], "quota_exceeded");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("max_steps_per_job"),
        "{body}"
    );
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("6100122"),
        "{body}"
    );
    assert!(
        headers.get("retry-after").is_none(),
        "waiting does not help"
    );
    let (status, body, _) = call(
        &app,
        reqwest::Method::POST,
        "/api/jobs",
        Some(&alice),
        Some(&example1(json!({"sim": {"sample_dt": 0.005}}))),
    )
    .await;
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS, "{body}");
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .contains("max_samples_per_job"));

    // One running, one queued, the next refused with Retry-After; Bob is not affected.
    let first = submit_as(&app, &alice, &long_job(4000.0)).await;
    let second = submit_as(&app, &alice, &long_job(4000.0)).await;
    let (status, body, headers) = call(
        &app,
        reqwest::Method::POST,
        "/api/jobs",
        Some(&alice),
        Some(&long_job(4000.0)),
    )
    .await;
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("max_queued"),
        "{body}"
    );
    assert!(headers.contains_key("retry-after"));
    let bobs = submit_as(&app, &bob, &long_job(4000.0)).await;
    for id in [&first, &second] {
        call(
            &app,
            reqwest::Method::DELETE,
            &format!("/api/jobs/{id}"),
            Some(&alice),
            None,
        )
        .await;
    }
    call(
        &app,
        reqwest::Method::DELETE,
        &format!("/api/jobs/{bobs}"),
        Some(&bob),
        None,
    )
    .await;
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_owners_twenty_queued_jobs_do_not_hold_back_anothers_one() {
    let app = lab(|config| config.jobs.workers = 1).await;
    let created = workspace(
        &app,
        json!({"name": "lab1", "students": 2, "quota":
            {"max_running": null, "max_queued": null, "max_steps_per_job": null, "max_samples_per_job": null}}),
    )
    .await;
    let (_, alice, bob) = tokens(&created);
    let mut alices = Vec::new();
    for _ in 0..20 {
        alices.push(submit_as(&app, &alice, &long_job(4000.0)).await);
    }
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while status_as(&app, &alice, &alices[0]).await["status"] != "running" {
        assert!(std::time::Instant::now() < deadline);
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    let bobs = submit_as(&app, &bob, &long_job(4000.0)).await;
    // Alice's running job ends: Bob's one job is next, before Alice's other 19.
    call(
        &app,
        reqwest::Method::DELETE,
        &format!("/api/jobs/{}", alices[0]),
        Some(&alice),
        None,
    )
    .await;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while status_as(&app, &bob, &bobs).await["status"] != "running" {
        assert!(
            std::time::Instant::now() < deadline,
            "Bob's job never started"
        );
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    for id in &alices[1..] {
        assert_eq!(status_as(&app, &alice, id).await["status"], "queued");
    }
    // Then the turns alternate: Alice's second job after Bob's.
    call(
        &app,
        reqwest::Method::DELETE,
        &format!("/api/jobs/{bobs}"),
        Some(&bob),
        None,
    )
    .await;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while status_as(&app, &alice, &alices[1]).await["status"] != "running" {
        assert!(
            std::time::Instant::now() < deadline,
            "Alice's second job never started"
        );
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_auth_nothing_needs_a_token() {
    let app = spawn_app_with(None, |_| {}).await;
    let (status, me, _) = call(&app, reqwest::Method::GET, "/api/whoami", None, None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(me["auth"], false);
    let (status, body, _) = call(
        &app,
        reqwest::Method::POST,
        "/api/workspaces",
        None,
        Some(&json!({"name": "lab1", "students": 2})),
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
    let id = app.submit(&example1(json!({"sim": {"t_end": 1.0}}))).await;
    assert!(id.get("owner").is_none(), "{id}");
    app.shutdown().await;
}
