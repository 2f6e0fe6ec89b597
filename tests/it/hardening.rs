//! What a hostile or careless client must not be able to do: freeze the service with CPU
//! work, hold its memory, descriptors or disk, spread damage from one row, or get a wrong
//! answer for a spec SPEC 2.6 rules out.

use std::time::Duration;

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app, spawn_app_with};

/// Example 1 with a fault whose effectiveness is a long expression, tabulated at each of
/// 2 million steps: the heaviest single validation (about a second or more in a test build).
fn heavy_validation() -> Value {
    let term = "0.01*exp(-0.001*t)*cos(0.1*t)^2";
    let effectiveness = format!("0.2 + {}", vec![term; 8].join(" + "));
    example1(json!({
        "sim": {"t_end": 2000.0, "dt": 0.001, "control_dt": 0.001, "sample_dt": 1.0,
                "scheme": "euler_maruyama"},
        "actuator": {"fault": {"onset": 0.0, "effectiveness": effectiveness, "bias": "0"}}
    }))
}

/// Validation runs on blocking threads with a budget: while several of the heaviest
/// validations are in flight (more than the budget of one), every other route answers.
/// The test runtime has a single thread, so a validation on it would hold the health
/// request until the validations were done.
#[tokio::test]
async fn health_answers_while_heavy_validations_run() {
    let app = spawn_app_with(None, |config| config.jobs.validators = 1).await;
    let body = heavy_validation();
    let mut pending = Vec::new();
    for _ in 0..3 {
        let client = app.client.clone();
        let url = app.url("/api/validate");
        let body = body.clone();
        pending.push(tokio::spawn(async move {
            client
                .post(url)
                .json(&body)
                .send()
                .await
                .expect("POST")
                .status()
        }));
    }
    // Let the requests arrive; then health must answer before the last validation ends.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let (status, health) = app.get("/api/health").await;
    assert_eq!(status, StatusCode::OK, "{health}");
    assert!(
        pending.iter().any(|task| !task.is_finished()),
        "the validations ended before health answered: the test proves nothing"
    );
    for task in pending {
        assert_eq!(task.await.unwrap(), StatusCode::OK);
    }
}

async fn rejection(app: &crate::helpers::TestApp, body: &Value) -> Value {
    let response = app.post("/api/validate", body).await;
    let status = response.status();
    let body: Value = response.json().await.unwrap();
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    body
}

/// The samples are at 0, sample_dt, ..., t_end (SPEC 2.6): a sample_dt past t_end, or one
/// that does not divide t_end, is rejected naming `sim.sample_dt`; the presets pass.
#[tokio::test]
async fn sample_dt_must_divide_t_end() {
    let app = spawn_app().await;
    let past = rejection(
        &app,
        &example1(json!({"sim": {"t_end": 1.0, "sample_dt": 2.0}})),
    )
    .await;
    assert_eq!(past["error"]["details"][0]["path"], "sim.sample_dt");
    assert!(past["error"]["details"][0]["reason"]
        .as_str()
        .unwrap()
        .contains("must be <= t_end = 1"));
    let uneven = rejection(
        &app,
        &example1(json!({"sim": {"t_end": 1.0, "sample_dt": 0.3}})),
    )
    .await;
    assert_eq!(uneven["error"]["details"][0]["path"], "sim.sample_dt");
    assert!(uneven["error"]["details"][0]["reason"]
        .as_str()
        .unwrap()
        .contains("must divide t_end = 1 (t_end / sample_dt = 3.33333)"));
    // Equal to t_end: two samples, at 0 and t_end.
    let response = app
        .post(
            "/api/validate",
            &example1(json!({"sim": {"t_end": 1.0, "sample_dt": 1.0}})),
        )
        .await;
    assert_eq!(response.status(), StatusCode::OK);
    for preset in ["example1", "example2"] {
        let response = app.post("/api/validate", &json!({"preset": preset})).await;
        assert_eq!(response.status(), StatusCode::OK, "{preset}");
    }
}

/// Variant names are the user's text: in the bands CSV they are quoted, and a name a
/// spreadsheet would run as a formula is neutralised; the file name of a member's CSV keeps
/// only safe characters.
#[tokio::test]
async fn csv_escapes_the_names_users_chose() {
    let app = spawn_app().await;
    let name = "=HYPERLINK(\"http://x\",\"y\")";
    let job = app
        .submit(&example1(json!({
            "sim": {"t_end": 0.5},
            "compare": [{"name": name, "overrides": {"controller": {"beta": 1.0}}}]
        })))
        .await;
    let id = job["id"].as_str().unwrap().to_string();
    app.wait_finished(&id).await;
    let response = app
        .client
        .get(app.url(&format!("/api/jobs/{id}/trajectory?format=csv")))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let text = response.text().await.unwrap();
    let escaped = "\"'=HYPERLINK(\"\"http://x\"\",\"\"y\"\")\"";
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with(escaped)).collect();
    assert!(!rows.is_empty(), "{}", &text[..text.len().min(400)]);
    assert!(
        !text.lines().any(|l| l.starts_with('=')),
        "no row starts with a formula"
    );
    let member = app
        .client
        .get(app.url(&format!(
            "/api/jobs/{id}/trajectory?member=0&format=csv&variant={}",
            urlencode(name)
        )))
        .send()
        .await
        .unwrap();
    assert_eq!(member.status(), StatusCode::OK);
    let disposition = member.headers()["content-disposition"].to_str().unwrap();
    assert_eq!(
        disposition,
        format!("attachment; filename=\"backstep-{id}-_HYPERLINK__http___x___y__-0.csv\"")
    );
}

fn urlencode(text: &str) -> String {
    text.bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect()
}
