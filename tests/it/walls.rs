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
