//! The `backstep serve` process itself: SIGTERM shuts it down gracefully, and a job that was
//! running when the process was killed outright runs again on the next start, on SQLite and
//! on PostgreSQL. A `--database` that does not parse, a server that does not answer and a
//! schema from a newer version stop the start with a clear message.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

use serde_json::Value;

use crate::helpers::remote::{long_job, submit, wait_for};
use crate::helpers::Backend;
use crate::on_both_backends;

/// Starts `backstep serve` on port 0 with `data` and the database of `backend`; answers the
/// child and its base URL, read from its first JSON log line with an address.
/// On PostgreSQL the lease is 1 s, so that a killed replica's job is claimed again soon.
pub(crate) fn serve(data: &std::path::Path, backend: &Backend) -> (Child, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_backstep"));
    if let Backend::Postgres(url) = backend {
        command.args(["--database", url, "--lease", "1"]);
    }
    let mut child = command
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--workers",
            "1",
            "--grace",
            "0",
        ])
        .arg("--data")
        .arg(data)
        .env("BACKSTEP_LOG_FORMAT", "json")
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let addr = loop {
        let line = lines.next().expect("a log line").expect("readable");
        let entry: Value = serde_json::from_str(&line).expect("a JSON log line");
        if let Some(addr) = entry["fields"]["addr"].as_str() {
            break addr.to_string();
        }
    };
    // Keep draining the log so the process never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    (child, format!("http://{addr}"))
}

on_both_backends! {
async fn sigterm_stops_the_process_and_the_interrupted_job_runs_again_on_start(backend) {
    let data = tempfile::tempdir().unwrap();
    let (child, base) = serve(data.path(), &backend);
    let id = submit(&base, &long_job()).await;
    wait_for(&base, &id, "running").await;
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "exit status {:?}", output.status);

    let (mut child, base) = serve(data.path(), &backend);
    let again = wait_for(&base, &id, "running").await;
    assert!(again["summary"].is_null());
    child.kill().unwrap();
    child.wait().unwrap();
}
}

on_both_backends! {
async fn a_job_running_when_the_process_is_killed_runs_again_after_a_restart(backend) {
    let data = tempfile::tempdir().unwrap();
    let (mut child, base) = serve(data.path(), &backend);
    let id = submit(&base, &long_job()).await;
    let first = wait_for(&base, &id, "running").await;
    // SIGKILL: no shutdown, the database says `running`.
    child.kill().unwrap();
    child.wait().unwrap();

    let (mut child, base) = serve(data.path(), &backend);
    let again = wait_for(&base, &id, "running").await;
    assert!(
        again["started_at"].as_str() > first["started_at"].as_str(),
        "a new run: {again}"
    );
    let client = reqwest::Client::new();
    let cancelled: Value = client
        .delete(format!("{base}/api/jobs/{id}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(cancelled["status"], "cancelled");
    child.kill().unwrap();
    child.wait().unwrap();
}
}

/// Runs `backstep serve` with `args` and answers its exit status and standard error.
fn serve_fails(data: &std::path::Path, args: &[&str]) -> (std::process::ExitStatus, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["serve", "--addr", "127.0.0.1:0"])
        .arg("--data")
        .arg(data)
        .args(args)
        .stdout(Stdio::null())
        .output()
        .expect("the binary starts");
    (
        output.status,
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn a_database_url_that_does_not_parse_is_refused_naming_the_option() {
    let data = tempfile::tempdir().unwrap();
    for (url, says) in [
        ("mysql://root@localhost/jobs", "not a database URL"),
        (
            "postgres://user:secret@host:notaport/db",
            "postgres://user:***@host:notaport/db",
        ),
        ("sqlite://", "sqlite://PATH"),
    ] {
        let (status, stderr) = serve_fails(data.path(), &["--database", url]);
        assert_eq!(status.code(), Some(2), "{url}: {stderr}");
        assert!(stderr.contains("--database"), "{url}: {stderr}");
        // clap repeats the argument as given; the reason hides the password.
        assert!(stderr.contains(says), "{url}: {stderr}");
    }
}

#[test]
fn a_database_server_that_does_not_answer_stops_the_start_after_retrying() {
    // A port nobody listens on: bound, then closed.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let data = tempfile::tempdir().unwrap();
    let url = format!("postgres://backstep:secret@127.0.0.1:{port}/jobs");
    let output = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["serve", "--addr", "127.0.0.1:0", "--database", &url])
        .arg("--data")
        .arg(data.path())
        .env("BACKSTEP_DATABASE_WAIT", "1")
        .env("RUST_LOG", "warn")
        .output()
        .expect("the binary starts");
    let stderr = String::from_utf8_lossy(&output.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(!output.status.success());
    assert!(
        stderr.contains(&format!(
            "cannot reach the database postgres://backstep:***@127.0.0.1:{port}/jobs"
        )),
        "{stderr}"
    );
    assert!(
        !stderr.contains("secret") && !stdout.contains("secret"),
        "{stderr}{stdout}"
    );
    // It tried more than once before giving up.
    assert!(stdout.contains("trying again"), "{stdout}");
}
