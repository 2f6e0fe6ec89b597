//! `api/openapi.yaml` is what the code generates, and every path it describes is routed.

use reqwest::StatusCode;
use serde_json::json;

use crate::helpers::spawn_app;

#[test]
fn the_committed_openapi_file_is_what_the_code_generates() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/api/openapi.yaml");
    let committed = std::fs::read_to_string(path).expect("api/openapi.yaml exists");
    let generated = backstep::http::openapi_yaml();
    assert!(
        committed == generated,
        "api/openapi.yaml is out of date: regenerate it with \
         `cargo run -- openapi > api/openapi.yaml`"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_described_operation_is_routed() {
    let app = spawn_app().await;
    let job = app
        .submit(&json!({"preset": "example1", "overrides": {"sim": {"t_end": 0.5}}}))
        .await;
    let id = job["id"].as_str().unwrap().to_string();
    app.wait_finished(&id).await;

    let document: serde_json::Value = app
        .client
        .get(app.url("/api/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let paths = document["paths"].as_object().expect("paths");
    let operations: usize = paths.values().map(|p| p.as_object().unwrap().len()).sum();
    assert_eq!(operations, 22, "{:?}", paths.keys());
    for (template, operations) in paths {
        let path = template
            .replace("{id}", &id)
            .replace("{name}", "example1")
            .replace("{member}", "student-01");
        for method in operations.as_object().unwrap().keys() {
            let method = reqwest::Method::from_bytes(method.to_uppercase().as_bytes()).unwrap();
            let mut request = app.client.request(method.clone(), app.url(&path));
            if method == reqwest::Method::POST {
                request = request.json(&json!({"preset": "example1"}));
            }
            let response = request.send().await.unwrap();
            let status = response.status();
            let body = response.text().await.unwrap();
            assert!(
                !(status == StatusCode::NOT_FOUND && body.contains("no route"))
                    && status != StatusCode::METHOD_NOT_ALLOWED,
                "{method} {template} is described but not routed: {status} {body}"
            );
            let documented = operations[method.as_str().to_lowercase()]["responses"]
                .as_object()
                .unwrap()
                .contains_key(status.as_str());
            assert!(
                documented,
                "{method} {template} answered {status}, which is not described"
            );
        }
    }
    app.shutdown().await;
}
