//! One server per data folder, with real processes: a second `backstep serve` on a folder
//! in use exits with a message naming the folder and the holder's pid and changes nothing;
//! a busy port fails before the database is touched; SIGTERM while the server is still
//! recovering its jobs stops it cleanly with every job kept.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

use serde_json::Value;

use crate::helpers::remote::{job, long_job, submit, wait_for};

fn command(data: &Path, addr: &str) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_backstep"));
    command
        .args(["serve", "--addr", addr, "--workers", "1", "--grace", "0"])
        .arg("--data")
        .arg(data)
        .env("BACKSTEP_LOG_FORMAT", "json")
        .env("RUST_LOG", "info");
    command
}

/// Starts a server and reads its log until a line whose message is `until`; answers the
/// child and the address it listens on (once known).
fn start(data: &Path, addr: &str, until: &str) -> (Child, Option<String>) {
    let mut child = command(data, addr)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut listening = None;
    loop {
        let line = lines.next().expect("a log line").expect("readable");
        let entry: Value = serde_json::from_str(&line).expect("a JSON log line");
        if let Some(addr) = entry["fields"]["addr"].as_str() {
            listening = Some(format!("http://{addr}"));
        }
        if entry["fields"]["message"] == until {
            break;
        }
    }
    std::thread::spawn(move || for _ in lines {});
    (child, listening)
}

fn terminate(child: &Child) {
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_server_on_a_folder_in_use_names_the_holder_and_changes_nothing() {
    let data = tempfile::tempdir().unwrap();
    let (mut first, base) = start(data.path(), "127.0.0.1:0", "backstep listening");
    let base = base.expect("an address");
    let id = submit(&base, &long_job()).await;
    let running = wait_for(&base, &id, "running").await;

    let second = command(data.path(), "127.0.0.1:0").output().unwrap();
    assert!(!second.status.success(), "the second server must not run");
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(
        stderr.contains(&data.path().display().to_string()),
        "names the folder: {stderr}"
    );
    assert!(
        stderr.contains(&format!("pid {}", first.id())),
        "names the holder: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");

    // The first server's job was neither re-run nor touched.
    let after = job(&base, &id).await;
    assert_eq!(after["status"], "running");
    assert_eq!(after["attempts"], running["attempts"]);
    assert_eq!(after["started_at"], running["started_at"]);
    first.kill().unwrap();
    first.wait().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_busy_port_fails_cleanly_before_the_database_is_created() {
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = busy.local_addr().unwrap().to_string();
    let data = tempfile::tempdir().unwrap();
    let output = command(data.path(), &addr).output().unwrap();
    assert_eq!(output.status.code(), Some(1), "{output:?}");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains(&format!("listening on {addr}")), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        !data.path().join("jobs.sqlite").exists(),
        "no database was created"
    );
    // The folder is free again for the next attempt.
    drop(busy);
    backstep::datadir::DataLock::take(data.path()).expect("the lock went with the process");
}

#[cfg(unix)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_while_recovering_stops_cleanly_and_keeps_every_job() {
    let data = tempfile::tempdir().unwrap();
    let (first, base) = start(data.path(), "127.0.0.1:0", "backstep listening");
    let base = base.expect("an address");
    let running = submit(&base, &long_job()).await;
    wait_for(&base, &running, "running").await;
    let mut queued = Vec::new();
    for _ in 0..20 {
        queued.push(submit(&base, &long_job()).await);
    }
    terminate(&first);
    assert!(first.wait_with_output().unwrap().status.success());

    // SIGTERM as soon as the folder is taken: before or during the recovery of 21 jobs.
    let (second, _) = start(data.path(), "127.0.0.1:0", "data folder taken");
    terminate(&second);
    let output = second.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{:?}: {stderr}", output.status);
    assert!(!stderr.contains("panicked"), "{stderr}");

    let (mut third, base) = start(data.path(), "127.0.0.1:0", "backstep listening");
    let base = base.expect("an address");
    for id in std::iter::once(&running).chain(&queued) {
        let job = job(&base, id).await;
        assert!(
            matches!(job["status"].as_str(), Some("queued" | "running")),
            "job {id} kept to run: {job}"
        );
    }
    third.kill().unwrap();
    third.wait().unwrap();
}
