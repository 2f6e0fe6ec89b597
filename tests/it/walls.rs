//! The walls between a lab's members (SPEC 6.6), tried as a hostile student would: every
//! route that takes a job id, with every spelling of another member's id that names the
//! same job to the handler (each character percent-encoded in turn, upper case, without
//! hyphens, braced, `urn:uuid:`), answers 404 and changes nothing; the owner's own token,
//! with the same spellings, reaches the job (so the 404s are the wall, not a bad URL).

use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::helpers::{example1, long_job, spawn_app_with, TestApp};

const ADMIN: &str = "admin-token-for-the-walls-0123";

/// Every spelling of `id` that a percent-decoding, UUID-parsing handler reads as `id`.
fn spellings(id: &str) -> Vec<String> {
    let mut all = vec![id.to_string(), id.to_uppercase(), id.replace('-', "")];
    all.push(format!("%7B{id}%7D"));
    all.push(format!("urn:uuid:{id}"));
    for (i, c) in id.char_indices() {
        for encoded in [format!("%{:02X}", c as u32), format!("%{:02x}", c as u32)] {
            let spelled = format!("{}{encoded}{}", &id[..i], &id[i + 1..]);
            if !all.contains(&spelled) {
                all.push(spelled);
            }
        }
    }
    // Every character encoded at once.
    all.push(id.chars().map(|c| format!("%{:02X}", c as u32)).collect());
    all
}

#[test]
fn the_spellings_all_name_the_same_job() {
    let id = uuid::Uuid::new_v4();
    let spelled = spellings(&id.to_string());
    assert!(spelled.len() > 40, "{}", spelled.len());
    for text in spelled {
        let decoded = percent_decode(&text);
        assert_eq!(uuid::Uuid::parse_str(&decoded).ok(), Some(id), "{text}");
    }
}

fn percent_decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            out.push(u8::from_str_radix(&text[i + 1..i + 3], 16).unwrap());
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap()
}

async fn call(app: &TestApp, method: Method, path: &str, token: &str) -> (StatusCode, Value) {
    let response = app
        .client
        .request(method, app.url(path))
        .bearer_auth(token)
        .send()
        .await
        .unwrap();
    let status = response.status();
    let text = response.text().await.unwrap();
    (status, serde_json::from_str(&text).unwrap_or(Value::Null))
}

async fn ws_status(app: &TestApp, spelled: &str, token: &str) -> u16 {
    let url = format!("ws://{}/api/jobs/{spelled}/stream?token={token}", app.addr);
    match tokio_tungstenite::connect_async(url).await {
        Ok((mut socket, response)) => {
            let _ = socket.close(None).await;
            response.status().as_u16()
        }
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => response.status().as_u16(),
        Err(other) => panic!("the websocket to {spelled}: {other}"),
    }
}

/// The read-only routes that take a job id.
fn reads(spelled: &str) -> Vec<String> {
    vec![
        format!("/api/jobs/{spelled}"),
        format!("/api/jobs/{spelled}/trajectory"),
        format!("/api/jobs/{spelled}/trajectory?format=csv"),
        format!("/api/jobs/{spelled}/trajectory?member=0"),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_spelling_of_an_id_crosses_a_wall_on_any_route() {
    let app = spawn_app_with(None, |config| {
        config.admin_token = Some(ADMIN.to_string());
        config.jobs.workers = 2;
    })
    .await;
    let response = app
        .client
        .post(app.url("/api/workspaces"))
        .bearer_auth(ADMIN)
        .json(&json!({"name": "walls", "students": 2, "quota": {"max_running": 2}}))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::CREATED);
    let created: Value = response.json().await.unwrap();
    let alice = created["student_tokens"][0].as_str().unwrap().to_string();
    let bob = created["student_tokens"][1].as_str().unwrap().to_string();
    let instructor = created["instructor_token"].as_str().unwrap().to_string();
    let workspace = created["id"].as_str().unwrap().to_string();

    let submit = |body: Value| {
        let app = &app;
        let alice = alice.clone();
        async move {
            let response = app
                .client
                .post(app.url("/api/jobs"))
                .bearer_auth(&alice)
                .json(&body)
                .send()
                .await
                .unwrap();
            let status = response.status();
            let job: Value = response.json().await.unwrap();
            assert_eq!(status, StatusCode::ACCEPTED, "{job}");
            job["id"].as_str().unwrap().to_string()
        }
    };
    // A finished job (read from the database) and a running one (held in memory).
    let finished = submit(example1(json!({"sim": {"t_end": 0.5}}))).await;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    loop {
        let (_, job) = call(&app, Method::GET, &format!("/api/jobs/{finished}"), &alice).await;
        if job["status"] == "completed" {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "{job}");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    let running = submit(long_job(20_000.0)).await;

    for id in [&finished, &running] {
        for spelled in spellings(id) {
            for path in reads(&spelled) {
                let (status, body) = call(&app, Method::GET, &path, &bob).await;
                assert_eq!(status, StatusCode::NOT_FOUND, "bob GET {path}: {body}");
            }
            assert_eq!(
                ws_status(&app, &spelled, &bob).await,
                404,
                "bob ws {spelled}"
            );
            for path in [
                format!("/api/jobs/{spelled}"),
                format!("/api/jobs/{spelled}?purge=true"),
            ] {
                let (status, body) = call(&app, Method::DELETE, &path, &bob).await;
                assert_eq!(status, StatusCode::NOT_FOUND, "bob DELETE {path}: {body}");
            }
            // Alice's own token reaches her job under the same spelling.
            let (status, body) =
                call(&app, Method::GET, &format!("/api/jobs/{spelled}"), &alice).await;
            assert_eq!(status, StatusCode::OK, "alice GET {spelled}: {body}");
            assert_eq!(body["id"].as_str(), Some(id.as_str()));
        }
    }
    // Nothing Bob tried changed either job.
    let (_, job) = call(&app, Method::GET, &format!("/api/jobs/{running}"), &alice).await;
    assert_eq!(job["status"], "running", "{job}");
    let (_, job) = call(&app, Method::GET, &format!("/api/jobs/{finished}"), &alice).await;
    assert_eq!(job["status"], "completed", "{job}");
    // The instructor of the workspace sees both; the websocket upgrades for the owner.
    assert_eq!(ws_status(&app, &running, &alice).await, 101);
    let (status, _) = call(
        &app,
        Method::GET,
        &format!("/api/jobs/{running}"),
        &instructor,
    )
    .await;
    assert_eq!(status, StatusCode::OK);

    // The admin's routes, in every spelling of a workspace id, refuse members.
    for spelled in spellings(&workspace) {
        for token in [&alice, &bob, &instructor] {
            for method in [Method::GET, Method::DELETE] {
                let path = format!("/api/workspaces/{spelled}");
                let (status, body) = call(&app, method.clone(), &path, token).await;
                assert_eq!(status, StatusCode::FORBIDDEN, "{method} {path}: {body}");
            }
        }
    }
    for (method, path) in [
        (Method::GET, "/api/workspaces"),
        (Method::POST, "/api/admin/gc"),
        (Method::GET, "/metrics"),
    ] {
        let (status, body) = call(&app, method.clone(), path, &alice).await;
        assert_eq!(status, StatusCode::FORBIDDEN, "{method} {path}: {body}");
    }
    let (status, _) = call(
        &app,
        Method::GET,
        &format!("/api/workspaces/{workspace}"),
        ADMIN,
    )
    .await;
    assert_eq!(status, StatusCode::OK);

    // Cancelled by its owner, in a percent-encoded spelling.
    let spelled = format!("%{:02X}{}", running.as_bytes()[0], &running[1..]);
    let (status, job) = call(
        &app,
        Method::DELETE,
        &format!("/api/jobs/{spelled}"),
        &alice,
    )
    .await;
    assert_eq!(
        (status, job["status"].as_str()),
        (StatusCode::OK, Some("cancelled"))
    );
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bearer_scheme_is_case_insensitive() {
    let app = spawn_app_with(None, |config| {
        config.admin_token = Some(ADMIN.to_string());
    })
    .await;
    for scheme in ["Bearer", "bearer", "BEARER", "bEaReR"] {
        let response = app
            .client
            .get(app.url("/api/workspaces"))
            .header("Authorization", format!("{scheme} {ADMIN}"))
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{scheme}");
    }
    let response = app
        .client
        .get(app.url("/api/workspaces"))
        .header("Authorization", format!("Basic {ADMIN}"))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::UNAUTHORIZED);
    app.shutdown().await;
}

/// The cost of a job, computed here from SPEC 2.7's formula (not the service's code):
/// points x variants x levels' step factor x (members + fault tables) x time points.
/// Example 1 has a fault and runs `rk4`: two tables (kappa at t_k and at t_k + dt/2).
fn cost(points: u64, variants: u64, levels: u64, members: u64, t_end: f64) -> u64 {
    let time_points = (t_end / 0.001).round() as u64 + 1;
    points * variants * levels * (members + 2) * time_points
}

/// Every kind of job, at a size within a student's `max_steps_per_job` and one past it,
/// with the cost the 429 must name.
fn jobs_of_every_kind() -> Vec<(&'static str, Value, u64, Value, u64)> {
    let sweep = |points: u32, runs: u32| {
        json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": runs, "seed": 3},
               "sweep": {"axes": [{"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0, "points": points}]}})
    };
    let latin = |samples: u32, runs: u32| {
        json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": runs, "seed": 3},
               "sweep": {"mode": "latin", "samples": samples,
                         "axes": [{"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0}]}})
    };
    let tune = |budget: u32, runs: u32| {
        json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": runs, "seed": 3},
               "tune": {"parameters": [{"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0}],
                        "minimize": "output_index", "budget": budget}})
    };
    let compare = |runs: u32| {
        json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": runs, "seed": 3},
               "compare": [{"name": "a", "overrides": {"controller": {"lambda": [8.0, 4.0]}}},
                           {"name": "b", "overrides": {"controller": {"lambda": [10.0, 4.0]}}}]})
    };
    let convergence = |runs: u32| {
        json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": runs, "seed": 3},
               "convergence": {"levels": 2}})
    };
    let ensemble =
        |runs: u32| json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": runs, "seed": 3}});
    vec![
        (
            "ensemble",
            ensemble(200),
            cost(1, 1, 1, 200, 1.0),
            ensemble(2000),
            cost(1, 1, 1, 2000, 1.0),
        ),
        (
            "sweep",
            sweep(100, 10),
            cost(100, 1, 1, 10, 1.0),
            sweep(100, 20),
            cost(100, 1, 1, 20, 1.0),
        ),
        (
            "latin",
            latin(150, 10),
            cost(150, 1, 1, 10, 1.0),
            latin(150, 20),
            cost(150, 1, 1, 20, 1.0),
        ),
        // A tune runs its budget and the validation on fresh paths.
        (
            "tune",
            tune(100, 5),
            cost(101, 1, 1, 5, 1.0),
            tune(400, 5),
            cost(401, 1, 1, 5, 1.0),
        ),
        (
            "compare",
            compare(100),
            cost(1, 3, 1, 100, 1.0),
            compare(700),
            cost(1, 3, 1, 700, 1.0),
        ),
        (
            "convergence",
            convergence(20),
            cost(1, 1, 7, 20, 1.0),
            convergence(300),
            cost(1, 1, 7, 300, 1.0),
        ),
    ]
}

/// Quotas hold for every kind of job: one cost function (members x variants x points x
/// levels x evaluations x time points, with the fault tables) decides, and the 429 names
/// the cost asked; the same job within the quota is accepted. The server-wide job cost
/// limit counts the same cost.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn quotas_and_the_job_cost_limit_count_every_kind_of_job_the_same() {
    const QUOTA: u64 = 2_000_000;
    let app = spawn_app_with(None, |config| {
        config.admin_token = Some(ADMIN.to_string());
    })
    .await;
    let response = app
        .client
        .post(app.url("/api/workspaces"))
        .bearer_auth(ADMIN)
        .json(&json!({"name": "quota", "students": 1,
                      "quota": {"max_steps_per_job": QUOTA, "max_queued": 50, "max_running": 1}}))
        .send()
        .await
        .unwrap();
    let created: Value = response.json().await.unwrap();
    let student = created["student_tokens"][0].as_str().unwrap().to_string();
    for (kind, within, within_cost, past, past_cost) in jobs_of_every_kind() {
        assert!(within_cost <= QUOTA && past_cost > QUOTA, "{kind}");
        let response = app
            .client
            .post(app.url("/api/jobs"))
            .bearer_auth(&student)
            .json(&example1(past))
            .send()
            .await
            .unwrap();
        let status = response.status();
        let body: Value = response.json().await.unwrap();
        assert_eq!(status, StatusCode::TOO_MANY_REQUESTS, "{kind}: {body}");
        let detail = &body["error"]["details"][0];
        assert_eq!(detail["path"], "max_steps_per_job", "{kind}: {body}");
        assert_eq!(
            detail["reason"],
            format!("at most {QUOTA}, asked {past_cost}"),
            "{kind}"
        );
        let response = app
            .client
            .post(app.url("/api/jobs"))
            .bearer_auth(&student)
            .json(&example1(within))
            .send()
            .await
            .unwrap();
        let status = response.status();
        let body: Value = response.json().await.unwrap();
        assert_eq!(status, StatusCode::ACCEPTED, "{kind}: {body}");
        let id = body["id"].as_str().unwrap();
        let (status, _) = call(
            &app,
            Method::DELETE,
            &format!("/api/jobs/{id}?purge=true"),
            &student,
        )
        .await;
        assert_eq!(status, StatusCode::NO_CONTENT, "{kind}");
    }
    app.shutdown().await;

    // The server-wide limit, at the same cost: the past-quota jobs exceed it, by the same
    // count, and the within-quota ones pass validation.
    let app = spawn_app_with(None, |config| config.jobs.limits.max_job_steps = QUOTA).await;
    for (kind, within, _, past, past_cost) in jobs_of_every_kind() {
        let response = app.post("/api/validate", &example1(past)).await;
        let status = response.status();
        let body: Value = response.json().await.unwrap();
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{kind}: {body}");
        assert_eq!(body["error"]["code"], "limit_exceeded", "{kind}: {body}");
        let reason = body["error"]["details"][0]["reason"].as_str().unwrap();
        assert!(
            reason.contains(&format!("= {past_cost}")),
            "{kind}: {reason}"
        );
        let response = app.post("/api/validate", &example1(within)).await;
        assert_eq!(response.status(), StatusCode::OK, "{kind}");
    }
    app.shutdown().await;
}

/// A request whose Content-Length is past the body limit is answered 413 at once, without
/// waiting for a body that will never come.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_declared_past_the_limit_is_refused_before_it_arrives() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let app = crate::helpers::spawn_app().await;
    for path in ["/api/jobs", "/api/validate"] {
        let mut socket = tokio::net::TcpStream::connect(app.addr).await.unwrap();
        let head = format!(
            "POST {path} HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\n\
             Content-Length: 1073741824\r\n\r\n{{}}"
        );
        socket.write_all(head.as_bytes()).await.unwrap();
        let mut answer = vec![0u8; 512];
        // The body timeout is 30 s: an answer within 5 s did not wait for the body.
        let read =
            tokio::time::timeout(std::time::Duration::from_secs(5), socket.read(&mut answer))
                .await
                .expect("answered before the body arrived")
                .unwrap();
        let text = String::from_utf8_lossy(&answer[..read]);
        assert!(text.starts_with("HTTP/1.1 413"), "{path}: {text}");
        assert!(text.contains("payload_too_large"), "{path}: {text}");
    }
    app.shutdown().await;
}

/// Past a burst of wrong tokens, an address is answered 429 with Retry-After (the token is
/// not looked up); the admin's token still works.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_tokens_are_throttled_per_address() {
    let app = spawn_app_with(None, |config| {
        config.admin_token = Some(ADMIN.to_string());
    })
    .await;
    let burst = backstep::http::auth::WRONG_TOKEN_BURST as usize;
    let mut statuses = Vec::new();
    let mut retry_after = None;
    for k in 0..burst + 5 {
        let response = app
            .client
            .get(app.url("/api/jobs"))
            .bearer_auth(format!("wrong-token-{k:04}-xxxxxxxxxxxx"))
            .send()
            .await
            .unwrap();
        statuses.push(response.status().as_u16());
        if response.status() == StatusCode::TOO_MANY_REQUESTS {
            retry_after = response
                .headers()
                .get("retry-after")
                .map(|v| v.to_str().unwrap().parse::<u64>().unwrap());
        }
    }
    // The burst is answered 401, then (allowing a refill of a token or two while the loop
    // ran) 429.
    assert!(statuses[..burst].iter().all(|&s| s == 401), "{statuses:?}");
    assert_eq!(statuses.last(), Some(&429), "{statuses:?}");
    assert!(retry_after.is_some_and(|s| s >= 1), "{retry_after:?}");
    let (status, _) = call(&app, Method::GET, "/api/jobs", ADMIN).await;
    assert_eq!(status, StatusCode::OK);
    app.shutdown().await;
}

/// No token reaches a log line, at any level: a process at RUST_LOG=trace, asked with
/// `?token=` (right and wrong) and with the header, never writes either token.
#[test]
fn tokens_never_reach_the_log() {
    use std::io::Read;
    let data = tempfile::tempdir().unwrap();
    let log = data.path().join("serve.log");
    let admin = "admin-token-that-must-not-be-logged-77";
    let wrong = "wrong-token-that-must-not-be-logged-88";
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["serve", "--addr", "127.0.0.1:0", "--workers", "1", "--auth"])
        .arg("--data")
        .arg(data.path().join("data"))
        .env("BACKSTEP_ADMIN_TOKEN", admin)
        .env("RUST_LOG", "trace")
        .env("BACKSTEP_LOG_FORMAT", "json")
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("the binary starts");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let addr = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if let Some(addr) = text.lines().find_map(|line| {
            let entry: Value = serde_json::from_str(line).ok()?;
            entry["fields"]["addr"].as_str().map(str::to_string)
        }) {
            break addr;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the server did not start"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let client = reqwest::Client::new();
        for token in [admin, wrong] {
            let _ = client
                .get(format!("http://{addr}/api/jobs?limit=1&token={token}"))
                .send()
                .await
                .unwrap();
            let _ = client
                .get(format!("http://{addr}/api/jobs"))
                .bearer_auth(token)
                .send()
                .await
                .unwrap();
        }
    });
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    child.wait().unwrap();
    let mut text = String::new();
    std::fs::File::open(&log)
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    assert!(text.contains("/api/jobs"), "the requests were logged");
    assert!(
        text.contains("token=REDACTED"),
        "the query was logged, redacted"
    );
    assert!(
        !text.contains(admin) && !text.contains(wrong),
        "a token was logged"
    );
}
