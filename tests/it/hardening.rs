//! What a hostile or careless client must not be able to do: freeze the service with CPU
//! work, hold its memory, descriptors or disk, spread damage from one row, or get a wrong
//! answer for a spec SPEC 2.6 rules out.

use std::time::Duration;

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app, spawn_app_with};

/// Example 1 with a fault whose effectiveness is a long expression, swept over 1000 points
/// whose gains move the feasibility checks: a heavy validation (seconds in a test build)
/// now that validation tabulates nothing (SPEC 2.7).
fn heavy_validation() -> Value {
    let term = "0.01*exp(-0.001*t)*cos(0.1*t)^2";
    let effectiveness = format!("0.2 + {}", [term; 8].join(" + "));
    example1(json!({
        "sim": {"t_end": 2000.0, "dt": 0.001, "control_dt": 0.001, "sample_dt": 1.0,
                "scheme": "euler_maruyama"},
        "actuator": {"fault": {"onset": 0.0, "effectiveness": effectiveness, "bias": "0"}},
        "sweep": {"axes": [{"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0, "points": 1000}]}
    }))
}

/// Validation runs on blocking threads with a budget: while several of the heaviest
/// validations are in flight (more than the budget of one), every other route answers.
/// The test runtime has a single thread, so a validation on it would hold the health
/// request until the validations were done. The validations are abandoned at the end
/// (their clients hang up), which cancels them.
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
    // Once a validation holds the one validator place (the gauge says so), health must
    // answer before the last validation ends.
    crate::helpers::eventually(
        "a validation to hold the validator",
        Duration::from_secs(30),
        || async {
            let text = app
                .client
                .get(app.url("/metrics"))
                .send()
                .await
                .ok()?
                .text()
                .await
                .ok()?;
            text.lines()
                .any(|line| line == "backstep_validations_running 1")
                .then_some(())
        },
    )
    .await;
    let (status, health) = app.get("/api/health").await;
    assert_eq!(status, StatusCode::OK, "{health}");
    assert!(
        pending.iter().any(|task| !task.is_finished()),
        "the validations ended before health answered: the test proves nothing"
    );
    for task in &pending {
        task.abort();
    }
    // The cancelled validations give their place back: a light one answers.
    let response = app
        .client
        .post(app.url("/api/validate"))
        .json(&example1(json!({"sim": {"t_end": 1.0}})))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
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

/// A short run with many samples (20,001 at dt = 1 ms).
fn many_samples() -> Value {
    example1(json!({"sim": {"t_end": 20.0, "sample_dt": 0.001}}))
}

async fn gauge(app: &crate::helpers::TestApp, name: &str) -> f64 {
    let text = app
        .client
        .get(app.url("/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    text.lines()
        .find_map(|line| line.strip_prefix(&format!("{name} ")))
        .unwrap_or_else(|| panic!("no {name} in {text}"))
        .parse()
        .unwrap()
}

/// Every reader of a finished job shares one copy of its trajectory, and the copies in
/// memory are bounded (`max_readers`): a reader of another job waits for a place and is
/// answered 503 `busy` when none frees, never 500. A plain GET of a stream is answered 400
/// without reading any samples.
#[tokio::test]
async fn readers_of_finished_trajectories_share_one_copy_within_a_bound() {
    let app = spawn_app_with(None, |config| {
        config.jobs.max_readers = 1;
        config.jobs.reader_wait = Duration::from_millis(300);
    })
    .await;
    let a = app.submit(&many_samples()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let b = app.submit(&many_samples()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_finished(&a).await;
    app.wait_finished(&b).await;

    // 100 websockets on job a that read their hello and then stop reading.
    let mut sockets = Vec::new();
    for _ in 0..100 {
        let (mut socket, _) = tokio_tungstenite::connect_async(app.ws_url(&a))
            .await
            .expect("the websocket connects");
        let hello = futures::StreamExt::next(&mut socket)
            .await
            .unwrap()
            .unwrap();
        assert!(hello.to_text().unwrap().contains("\"hello\""));
        sockets.push(socket);
    }
    assert_eq!(gauge(&app, "backstep_trajectories_held").await, 1.0);
    // Job a's trajectory comes from the same copy; job b has no place.
    let trajectory = app.trajectory(&a).await;
    assert_eq!(trajectory["columns"]["t"].as_array().unwrap().len(), 20001);
    let response = app
        .client
        .get(app.url(&format!("/api/jobs/{b}/trajectory")))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::SERVICE_UNAVAILABLE);
    assert!(response.headers().contains_key("retry-after"));
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["error"]["code"], "busy", "{body}");
    // Not an upgrade: 400 at once, though no place is free.
    let (status, body) = app.get(&format!("/api/jobs/{b}/stream")).await;
    assert_eq!(status, StatusCode::BAD_REQUEST, "{body}");

    drop(sockets);
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while gauge(&app, "backstep_trajectories_held").await > 0.0 {
        assert!(
            std::time::Instant::now() < deadline,
            "the copy was not let go"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let trajectory = app.trajectory(&b).await;
    assert_eq!(trajectory["columns"]["u"].as_array().unwrap().len(), 20001);
}

/// Reads from a raw connection until the server closes it; answers what it sent. Fails
/// if the server keeps the connection open for 20 s (the hang this test is about).
async fn read_until_closed(stream: &mut tokio::net::TcpStream) -> String {
    use tokio::io::AsyncReadExt;
    let mut received = Vec::new();
    let mut buffer = [0u8; 4096];
    loop {
        let read = tokio::time::timeout(Duration::from_secs(20), stream.read(&mut buffer))
            .await
            .expect("the server closes the connection");
        match read {
            Ok(0) | Err(_) => return String::from_utf8_lossy(&received).into_owned(),
            Ok(n) => received.extend_from_slice(&buffer[..n]),
        }
    }
}

/// A connection that sends half a request head, or a body shorter than its length, or
/// nothing at all, is closed by the server after its timeout (here 300 ms).
#[tokio::test]
async fn slow_and_idle_connections_are_closed() {
    use tokio::io::AsyncWriteExt;
    let app = spawn_app_with(None, |config| {
        config.connections.header_timeout = Duration::from_millis(300);
        config.connections.body_timeout = Duration::from_millis(300);
    })
    .await;
    // Nothing sent.
    let mut idle = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    assert_eq!(read_until_closed(&mut idle).await, "");
    // Half a head.
    let mut partial = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    partial
        .write_all(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")
        .await
        .unwrap();
    assert_eq!(read_until_closed(&mut partial).await, "");
    // A body that never comes: answered with an error, then closed.
    let mut body = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    body.write_all(
        b"POST /api/validate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
          Content-Length: 100000\r\n\r\n{\"pr",
    )
    .await
    .unwrap();
    let answer = read_until_closed(&mut body).await;
    assert!(answer.starts_with("HTTP/1.1 4"), "{answer}");
    // A keep-alive connection is closed once idle past the timeout after its answer.
    let mut kept = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    kept.write_all(b"GET /api/health HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let answer = read_until_closed(&mut kept).await;
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
}

/// A response sent before the request's body was read (413 over the body limit, 415 for a
/// body not declared JSON) says `Connection: close` and the connection closes after it, so a
/// client never sends its next request into a connection the server is closing; a request
/// whose body was read keeps its connection (two answers on one socket).
#[tokio::test]
async fn an_answer_before_the_body_was_read_closes_its_connection() {
    use tokio::io::AsyncWriteExt;
    let app = spawn_app().await;
    let head_of = |answer: &str| answer.split("\r\n\r\n").next().unwrap_or("").to_lowercase();

    // Over the 256 KiB limit: only the head and a little of the body are sent.
    let mut big = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    big.write_all(
        b"POST /api/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
          Content-Length: 300000\r\n\r\n{\"preset\": \"example1\", \"pad\": \"xxxx",
    )
    .await
    .unwrap();
    let answer = read_until_closed(&mut big).await;
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    assert!(head_of(&answer).contains("connection: close"), "{answer}");

    // A whole body of the wrong type, never read.
    let mut plain = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    plain
        .write_all(
            b"POST /api/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\n\
              Content-Length: 2\r\n\r\n{}",
        )
        .await
        .unwrap();
    let answer = read_until_closed(&mut plain).await;
    assert!(answer.starts_with("HTTP/1.1 415"), "{answer}");
    assert!(head_of(&answer).contains("connection: close"), "{answer}");

    // A body that was read (a 422 names the field): the connection serves a second request.
    let mut kept = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    let body = br#"{"preset": "example1", "overrides": {"sim": {"dt": -1}}}"#;
    let mut request = format!(
        "POST /api/validate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\n\r\n",
        body.len()
    )
    .into_bytes();
    request.extend_from_slice(body);
    request.extend_from_slice(b"GET /api/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    kept.write_all(&request).await.unwrap();
    let answer = read_until_closed(&mut kept).await;
    assert!(answer.starts_with("HTTP/1.1 422"), "{answer}");
    assert!(!head_of(&answer).contains("connection: close"), "{answer}");
    assert!(
        answer.contains("HTTP/1.1 200"),
        "the second request was answered: {answer}"
    );

    // The same through a pooling client, many times: every request is answered.
    for _ in 0..20 {
        let response = app
            .client
            .post(app.url("/api/jobs"))
            .header("content-type", "application/json")
            .body(vec![b' '; 300 * 1024])
            .send()
            .await
            .expect("POST");
        assert_eq!(response.status(), StatusCode::PAYLOAD_TOO_LARGE);
        let response = app
            .client
            .post(app.url("/api/jobs"))
            .body("{}")
            .send()
            .await
            .expect("POST");
        assert_eq!(response.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);
        let (status, _) = app.get("/api/nothing").await;
        assert_eq!(status, StatusCode::NOT_FOUND);
    }
}

/// At most `max_connections` are open: one more waits until one closes, then is served.
#[tokio::test]
async fn connections_past_the_cap_wait_for_a_place() {
    let app = spawn_app_with(None, |config| {
        config.connections.max_connections = 2;
        config.connections.header_timeout = Duration::from_secs(60);
    })
    .await;
    let first = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    let _second = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    let client = reqwest::Client::new();
    let url = app.url("/api/health");
    let third = tokio::spawn(async move { client.get(url).send().await.unwrap().status() });
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(!third.is_finished(), "a third connection was served");
    drop(first);
    assert_eq!(third.await.unwrap(), StatusCode::OK);
}

/// One job's cost (members x variants x time points) and stored size are bounded; the
/// rejection names the field and how the operator raises the limit.
#[tokio::test]
async fn a_job_past_its_cost_or_stored_size_is_refused_naming_the_field() {
    let app = spawn_app().await;
    let variants: Vec<Value> = (0..8)
        .map(|k| json!({"name": format!("v{k}"), "overrides": {"controller": {"lambda": [6.0 + k as f64, 4.0]}}}))
        .collect();
    let costly = rejection(
        &app,
        &example1(
            json!({"sim": {"t_end": 20000.0, "sample_dt": 1.0}, "ensemble": {"runs": 10000},
                         "compare": variants}),
        ),
    )
    .await;
    assert_eq!(costly["error"]["code"], "limit_exceeded");
    let detail = &costly["error"]["details"][0];
    assert_eq!(detail["path"], "ensemble.runs", "{costly}");
    let reason = detail["reason"].as_str().unwrap();
    assert!(
        reason.contains("9 variants x 10000 members x 20000001 time points"),
        "{reason}"
    );
    assert!(reason.contains("--max-job-steps"), "{reason}");

    // An order-8 plant at 200,001 samples would store 59 MB.
    let drift: Vec<String> = (1..8)
        .map(|i| format!("x{}", i + 1))
        .chain(["u".into()])
        .collect();
    let networks: Vec<Value> = (0..8)
        .map(
            |_| json!({"inputs": ["x1"], "width": 2.0, "grid": {"lo": -1, "hi": 1, "per_axis": 3}}),
        )
        .collect();
    let big = json!({
        "plant": {"model": "custom", "drift": drift, "diffusion": vec!["0"; 8]},
        "reference": {"sines": [{"amplitude": 0.1, "frequency": 1.0}]},
        "controller": {"lambda": vec![1.0; 8], "sigma": vec![0.0; 8], "gamma": vec![1.0; 8],
                       "kb": vec![5.0; 8], "networks": networks},
        "sim": {"t_end": 200.0, "dt": 0.001, "sample_dt": 0.001, "x0": vec![0.0; 8]}
    });
    let stored = rejection(&app, &big).await;
    let detail = &stored["error"]["details"][0];
    assert_eq!(detail["path"], "sim.sample_dt", "{stored}");
    assert!(detail["reason"]
        .as_str()
        .unwrap()
        .contains("stored size limit"));
}

/// Size-aware admission: with less free disk than the reserve (set past any disk here),
/// a submission is answered 507 and nothing is stored; validation still answers.
#[tokio::test]
async fn a_nearly_full_disk_refuses_submissions_with_507() {
    let app = spawn_app_with(None, |config| config.jobs.min_free_disk = u64::MAX / 4).await;
    let response = app.post("/api/jobs", &json!({"preset": "example1"})).await;
    assert_eq!(response.status(), StatusCode::INSUFFICIENT_STORAGE);
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["error"]["code"], "insufficient_storage", "{body}");
    let (_, list) = app.get("/api/jobs").await;
    assert_eq!(list["total"], 0);
    let response = app
        .post("/api/validate", &json!({"preset": "example1"}))
        .await;
    assert_eq!(response.status(), StatusCode::OK);
}

/// A member re-run whose client goes away stops instead of running to its end.
#[tokio::test]
async fn a_member_rerun_stops_when_its_client_goes_away() {
    let app = spawn_app().await;
    let job = app
        .submit(&example1(
            json!({"sim": {"t_end": 0.1}, "ensemble": {"runs": 2}}),
        ))
        .await;
    let id = job["id"].as_str().unwrap().to_string();
    app.wait_finished(&id).await;
    // Re-running a member of a long job: make the stored spec long by a new job instead.
    let long = app
        .submit(&example1(json!({
            "sim": {"t_end": 5000.0, "sample_dt": 1.0}, "noise": {"intensity": 0.0},
            "ensemble": {"runs": 1}
        })))
        .await;
    let long_id = long["id"].as_str().unwrap().to_string();
    app.delete(&format!("/api/jobs/{long_id}")).await;
    let client = reqwest::Client::builder()
        .timeout(Duration::from_millis(500))
        .build()
        .unwrap();
    let gone = client
        .get(app.url(&format!("/api/jobs/{long_id}/trajectory?member=0")))
        .send()
        .await;
    assert!(gone.is_err(), "the member re-run answered within 0.5 s");
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while gauge(&app, "backstep_member_runs_stopped_total").await < 1.0 {
        assert!(
            std::time::Instant::now() < deadline,
            "the member re-run did not stop"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(gauge(&app, "backstep_member_runs_running").await, 0.0);
}

/// A row whose JSON does not parse costs that row only: it is listed and served as a
/// damaged `failed` job, the others as they were, and the service starts.
#[tokio::test]
async fn a_damaged_row_costs_that_row_only() {
    let app = spawn_app().await;
    let good = app.submit(&example1(json!({"sim": {"t_end": 0.1}}))).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let bad = app.submit(&example1(json!({"sim": {"t_end": 0.1}}))).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let queued = app.submit(&crate::helpers::long_job(10000.0)).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_finished(&good).await;
    app.wait_finished(&bad).await;
    let data = app.shutdown().await;
    {
        use sqlx::Connection;
        let url = format!("sqlite:{}", data.path().join("jobs.sqlite").display());
        let mut db = sqlx::SqliteConnection::connect(&url).await.unwrap();
        sqlx::query("UPDATE jobs SET summary = '{\"output_index\": 1,' WHERE id = ?")
            .bind(&bad)
            .execute(&mut db)
            .await
            .unwrap();
        sqlx::query("UPDATE jobs SET spec = 'not json' WHERE id = ?")
            .bind(&queued)
            .execute(&mut db)
            .await
            .unwrap();
        db.close().await.unwrap();
    }
    let app = spawn_app_with(Some(data), |_| {}).await;
    let (status, list) = app.get("/api/jobs").await;
    assert_eq!(status, StatusCode::OK, "{list}");
    assert_eq!(list["total"], 3);
    let by_id = |id: &str| {
        list["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|job| job["id"] == id)
            .cloned()
            .unwrap()
    };
    assert_eq!(by_id(&good)["status"], "completed");
    for damaged in [&bad, &queued] {
        let job = by_id(damaged);
        assert_eq!(job["status"], "failed", "{job}");
        assert!(
            job["error"].as_str().unwrap().starts_with("damaged row: "),
            "{job}"
        );
    }
    let (status, job) = app.get(&format!("/api/jobs/{bad}")).await;
    assert_eq!(status, StatusCode::OK, "{job}");
    assert_eq!(job["status"], "failed");
}

/// A database file emptied to 0 bytes is refused at start, not taken for a new one.
#[tokio::test]
async fn an_empty_database_file_is_refused_at_start() {
    let data = tempfile::tempdir().unwrap();
    std::fs::write(data.path().join("jobs.sqlite"), b"").unwrap();
    let config = backstep::http::ServerConfig::new("127.0.0.1:0", data.path());
    let error = backstep::http::start(config)
        .await
        .err()
        .expect("the start is refused");
    let message = format!("{error:#}");
    assert!(message.contains("is empty (0 bytes)"), "{message}");
    assert_eq!(
        std::fs::metadata(data.path().join("jobs.sqlite"))
            .unwrap()
            .len(),
        0
    );
}
