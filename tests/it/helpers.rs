//! `spawn_app()`: the real server in-process on port 0 with a temporary data folder, and
//! small clients for its HTTP API and websocket. [`Backend`] and [`on_both_backends!`] run
//! a test on SQLite and on a fresh database of the PostgreSQL server that
//! `BACKSTEP_TEST_POSTGRES` names (`.ci/test` starts a throwaway one).

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use backstep::http::{self, Server, ServerConfig};
use futures::StreamExt;
use reqwest::StatusCode;
use serde_json::{json, Value};
use tempfile::TempDir;
use tokio_tungstenite::tungstenite::Message;

/// A running server and the folder its database lives in.
pub struct TestApp {
    pub addr: SocketAddr,
    pub client: reqwest::Client,
    pub data: TempDir,
    server: Server,
}

/// A server with two workers, a queue of 64 and no shutdown grace.
pub async fn spawn_app() -> TestApp {
    spawn_app_with(None, |_| {}).await
}

/// A server on `data` (a new temporary folder if None), configured by `configure`.
pub async fn spawn_app_with(
    data: Option<TempDir>,
    configure: impl FnOnce(&mut ServerConfig),
) -> TestApp {
    let data = data.unwrap_or_else(|| tempfile::tempdir().expect("a temporary folder"));
    let mut config = ServerConfig::new("127.0.0.1:0", data.path());
    config.jobs.workers = 2;
    config.jobs.queue_capacity = 64;
    config.jobs.grace = Duration::ZERO;
    configure(&mut config);
    let server = http::start(config).await.expect("the server starts");
    TestApp {
        addr: server.addr,
        client: reqwest::Client::new(),
        data,
        server,
    }
}

/// The database a test runs on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Backend {
    /// `jobs.sqlite` in the data folder (the default).
    Sqlite,
    /// A database of its own on the test server, by URL.
    Postgres(String),
}

impl Backend {
    /// A new, empty database on the server of `BACKSTEP_TEST_POSTGRES`; None when unset.
    pub async fn postgres() -> Option<Backend> {
        let server = std::env::var("BACKSTEP_TEST_POSTGRES").ok()?;
        Some(Backend::Postgres(fresh_postgres_database(&server).await))
    }

    /// Points the server at this database.
    pub fn configure(&self, config: &mut ServerConfig) {
        if let Backend::Postgres(url) = self {
            config.jobs.database =
                Some(backstep::jobs::store::Database::parse(url).expect("a test database URL"));
        }
    }

    /// The URL of the database, for the data folder `data`.
    pub fn url(&self, data: &std::path::Path) -> String {
        match self {
            Backend::Sqlite => format!("sqlite://{}", data.join("jobs.sqlite").display()),
            Backend::Postgres(url) => url.clone(),
        }
    }

    /// Runs SQL on the database of a stopped server, as a crash would have left it.
    pub async fn tamper(&self, data: &std::path::Path, statements: &[String]) {
        sqlx::any::install_default_drivers();
        let pool = sqlx::any::AnyPoolOptions::new()
            .max_connections(1)
            .connect(&self.url(data))
            .await
            .unwrap();
        for statement in statements {
            sqlx::query(sqlx::AssertSqlSafe(statement.clone()))
                .execute(&pool)
                .await
                .unwrap();
        }
        pool.close().await;
    }
}

/// Creates a database with a random name on the PostgreSQL server `server` (a URL) and
/// answers its URL.
pub async fn fresh_postgres_database(server: &str) -> String {
    use sqlx::Connection;
    let mut connection = sqlx::postgres::PgConnection::connect(server)
        .await
        .expect("the test PostgreSQL server of BACKSTEP_TEST_POSTGRES answers");
    let name = format!("backstep_test_{}", uuid::Uuid::new_v4().simple());
    sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
        .execute(&mut connection)
        .await
        .expect("CREATE DATABASE");
    connection.close().await.ok();
    let (base, query) = match server.split_once('?') {
        Some((base, query)) => (base, format!("?{query}")),
        None => (server, String::new()),
    };
    let (root, _) = base
        .rsplit_once('/')
        .filter(|(root, _)| root.contains("://") && !root.ends_with('/'))
        .unwrap_or((base, ""));
    format!("{root}/{name}{query}")
}

/// Defines a module `NAME` with two tests, `NAME::sqlite` and `NAME::postgres`, each
/// running the body with `backend` bound to its [`Backend`]. The PostgreSQL one says it
/// was skipped (and passes) when `BACKSTEP_TEST_POSTGRES` is unset; `.ci/test` sets it.
#[macro_export]
macro_rules! on_both_backends {
    ($(#[$meta:meta])* async fn $name:ident($backend:ident) $body:block) => {
        $(#[$meta])*
        mod $name {
            #[allow(unused_imports)]
            use super::*;
            async fn run($backend: $crate::helpers::Backend) $body

            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn sqlite() {
                run($crate::helpers::Backend::Sqlite).await
            }

            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn postgres() {
                match $crate::helpers::Backend::postgres().await {
                    Some(backend) => run(backend).await,
                    None => eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset"),
                }
            }
        }
    };
}

/// Example 1 with overrides.
pub fn example1(overrides: Value) -> Value {
    json!({"preset": "example1", "overrides": overrides})
}

/// Example 1 without noise running for `t_end` seconds with one sample a second: a long
/// job with few samples (about 0.5 s of work per 1000 s).
pub fn long_job(t_end: f64) -> Value {
    example1(json!({"sim": {"t_end": t_end, "sample_dt": 1.0}, "noise": {"intensity": 0.0}}))
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    pub fn ws_url(&self, id: &str) -> String {
        format!("ws://{}/api/jobs/{id}/stream", self.addr)
    }

    pub async fn post(&self, path: &str, body: &Value) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .expect("POST")
    }

    /// GET as JSON: the status and the body.
    pub async fn get(&self, path: &str) -> (StatusCode, Value) {
        let response = self.client.get(self.url(path)).send().await.expect("GET");
        let status = response.status();
        (status, response.json().await.expect("a JSON body"))
    }

    pub async fn delete(&self, path: &str) -> (StatusCode, Value) {
        let response = self
            .client
            .delete(self.url(path))
            .send()
            .await
            .expect("DELETE");
        let status = response.status();
        (status, response.json().await.expect("a JSON body"))
    }

    /// Submits a job that must be accepted; answers the job object.
    pub async fn submit(&self, body: &Value) -> Value {
        let response = self.post("/api/jobs", body).await;
        let status = response.status();
        let job: Value = response.json().await.expect("a JSON body");
        assert_eq!(status, StatusCode::ACCEPTED, "{job}");
        job
    }

    pub async fn job(&self, id: &str) -> Value {
        let (status, job) = self.get(&format!("/api/jobs/{id}")).await;
        assert_eq!(status, StatusCode::OK, "{job}");
        job
    }

    /// Polls the job until `done` holds for it (at most 20 s).
    pub async fn wait_until(&self, id: &str, done: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let job = self.job(id).await;
            if done(&job) {
                return job;
            }
            assert!(
                Instant::now() < deadline,
                "job {id} did not get there: {job}"
            );
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    }

    /// Polls the job until it has ended.
    pub async fn wait_finished(&self, id: &str) -> Value {
        self.wait_until(id, |job| {
            !matches!(job["status"].as_str(), Some("queued" | "running"))
        })
        .await
    }

    /// Polls the job until it runs and has at least one sample.
    pub async fn wait_running(&self, id: &str) -> Value {
        self.wait_until(id, |job| {
            job["status"] == "running" && job["progress"]["samples"].as_u64() > Some(0)
        })
        .await
    }

    /// The trajectory as JSON.
    pub async fn trajectory(&self, id: &str) -> Value {
        let (status, body) = self.get(&format!("/api/jobs/{id}/trajectory")).await;
        assert_eq!(status, StatusCode::OK, "{body}");
        body
    }

    /// Graceful shutdown; answers the data folder for a restart.
    pub async fn shutdown(self) -> TempDir {
        self.server.shutdown().await;
        self.data
    }
}

/// Everything one websocket connection received.
#[derive(Debug, Default)]
pub struct Streamed {
    pub hello: Value,
    /// Column name -> every value received, in order.
    pub columns: serde_json::Map<String, Value>,
    pub samples: usize,
    pub frames: usize,
    pub progress: Vec<Value>,
    /// A tuning job's `tune_progress` frames.
    pub tune: Vec<Value>,
    pub last: Value,
}

/// Connects to a job's stream and reads it to the end, checking the frame protocol: one
/// `hello` first, `samples` batches whose `start` is the count so far, one `final` last.
pub async fn stream_all(url: &str) -> Streamed {
    let (mut socket, _) = tokio_tungstenite::connect_async(url)
        .await
        .expect("the websocket connects");
    let mut streamed = Streamed::default();
    let deadline = Duration::from_secs(30);
    loop {
        let message = tokio::time::timeout(deadline, socket.next())
            .await
            .expect("a frame within 30 s");
        let Some(message) = message else {
            panic!("the socket closed before the final frame")
        };
        let text = match message.expect("a websocket message") {
            Message::Text(text) => text,
            Message::Close(_) => panic!("closed before the final frame"),
            _ => continue,
        };
        let frame: Value = serde_json::from_str(&text).expect("a JSON frame");
        match frame["type"].as_str() {
            Some("hello") => {
                assert_eq!(streamed.frames, 0, "hello comes first");
                let names = frame["names"].as_array().expect("names").clone();
                for name in names {
                    let name = name.as_str().unwrap().to_string();
                    streamed.columns.insert(name, Value::Array(Vec::new()));
                }
                streamed.hello = frame;
            }
            Some("samples") => {
                assert!(streamed.frames > 0, "hello before samples");
                assert_eq!(
                    frame["start"].as_u64(),
                    Some(streamed.samples as u64),
                    "no gap, no repeat"
                );
                let columns = frame["columns"].as_object().expect("columns");
                assert_eq!(columns.len(), streamed.columns.len(), "every column");
                let mut length = None;
                for (name, values) in columns {
                    let values = values.as_array().expect("an array");
                    assert!(!values.is_empty(), "no empty batches");
                    assert!(length.is_none_or(|l| l == values.len()), "equal lengths");
                    length = Some(values.len());
                    streamed.columns[name]
                        .as_array_mut()
                        .expect("a known column")
                        .extend(values.iter().cloned());
                }
                streamed.samples += length.unwrap_or(0);
            }
            Some("ensemble_progress") => streamed.progress.push(frame),
            Some("tune_progress") => streamed.tune.push(frame),
            Some("final") => {
                streamed.frames += 1;
                streamed.last = frame;
                break;
            }
            other => panic!("unknown frame type {other:?}"),
        }
        streamed.frames += 1;
    }
    // The server closes the socket after the final frame, with a normal closure (1000).
    let closing = tokio::time::timeout(Duration::from_secs(5), socket.next()).await;
    match closing {
        Ok(Some(Ok(Message::Close(Some(frame))))) => {
            assert_eq!(u16::from(frame.code), 1000, "a normal closure: {frame:?}")
        }
        other => panic!("expected a close frame after the final frame: {other:?}"),
    }
    streamed
}

/// The chunks of study job `id` (SPEC 6.7) as (status, runner) rows, read from the database
/// at `url` itself, not through a server.
pub async fn study_chunks(url: &str, id: &str) -> Vec<(String, Option<String>)> {
    sqlx::any::install_default_drivers();
    let pool = sqlx::any::AnyPoolOptions::new()
        .max_connections(1)
        .connect(url)
        .await
        .unwrap();
    let rows = sqlx::query_as("SELECT status, runner FROM study_chunks WHERE job_id = $1")
        .bind(id)
        .fetch_all(&pool)
        .await
        .unwrap();
    pool.close().await;
    rows
}

/// Polls `check` every 10 ms until it answers `Some`, for at most `within`; past it the
/// test fails saying what it waited for. How a test waits for a condition instead of a
/// fixed time.
pub async fn eventually<T, F, Fut>(what: &str, within: Duration, mut check: F) -> T
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Option<T>>,
{
    let deadline = Instant::now() + within;
    loop {
        if let Some(value) = check().await {
            return value;
        }
        assert!(
            Instant::now() < deadline,
            "waited {within:?} for {what}, in vain"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// Clients of a server that runs as a process (or on another replica), by its base URL
/// (`http://127.0.0.1:PORT`): what the process, data folder, replica and relay tests send.
pub mod remote {
    use std::time::Duration;

    use serde_json::Value;

    /// GET `path` as JSON.
    pub async fn get(base: &str, path: &str) -> Value {
        reqwest::get(format!("{base}{path}"))
            .await
            .unwrap()
            .json()
            .await
            .unwrap()
    }

    /// The job `id` as GET answers it.
    pub async fn job(base: &str, id: &str) -> Value {
        get(base, &format!("/api/jobs/{id}")).await
    }

    /// Submits a job that must be accepted; answers its id.
    pub async fn submit(base: &str, body: &Value) -> String {
        let job: Value = reqwest::Client::new()
            .post(format!("{base}/api/jobs"))
            .json(body)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        job["id"]
            .as_str()
            .unwrap_or_else(|| panic!("not accepted: {job}"))
            .to_string()
    }

    /// Polls job `id` until `done` holds for it (at most 30 s).
    pub async fn wait_until(base: &str, id: &str, done: impl Fn(&Value) -> bool) -> Value {
        let done = &done;
        let what = format!("job {id} on {base}");
        super::eventually(&what, Duration::from_secs(30), move || async move {
            let job = job(base, id).await;
            done(&job).then_some(job)
        })
        .await
    }

    /// Polls job `id` until it has `status` and at least one sample.
    pub async fn wait_for(base: &str, id: &str, status: &str) -> Value {
        wait_until(base, id, |job| {
            job["status"] == status && job["progress"]["samples"].as_u64() > Some(0)
        })
        .await
    }

    /// Example 1 without noise for 4,000 s at one sample a second: a job that runs for
    /// seconds with few samples.
    pub fn long_job() -> Value {
        serde_json::json!({"preset": "example1", "overrides": {
            "sim": {"t_end": 4000.0, "sample_dt": 1.0}, "noise": {"intensity": 0.0}}})
    }
}
