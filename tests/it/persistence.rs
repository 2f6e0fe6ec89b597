//! Restarts on the same data folder: old jobs are still served; a job interrupted by a
//! crash or a shutdown runs again with the same result; one that crashed twice is failed.

use std::path::Path;

use serde_json::{json, Value};
use sqlx::sqlite::SqlitePoolOptions;

use crate::helpers::{example1, long_job, spawn_app, spawn_app_with, stream_all};

/// The summary without its wall time, which differs between runs.
fn deterministic(summary: &Value) -> Value {
    let mut summary = summary.clone();
    summary.as_object_mut().unwrap().remove("wall_ms");
    summary
}

/// Runs SQL on the database of a stopped server, as a crash would have left it.
async fn tamper(data: &Path, statements: &[String]) {
    let url = format!("sqlite://{}", data.join("jobs.sqlite").display());
    let pool = SqlitePoolOptions::new()
        .max_connections(1)
        .connect(&url)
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

/// Leaves job `id` as a process that died mid-run leaves it, after `attempts` attempts.
fn crashed_while_running(id: &str, attempts: u32) -> Vec<String> {
    vec![
        format!(
            "UPDATE jobs SET status = 'running', finished_at = NULL, summary = NULL, \
             samples = 0, last_t = NULL, attempts = {attempts} WHERE id = '{id}'"
        ),
        format!("DELETE FROM trajectories WHERE job_id = '{id}'"),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restarted_server_still_serves_the_old_jobs() {
    let app = spawn_app().await;
    let job = app.submit(&example1(json!({"sim": {"t_end": 5.0}}))).await;
    let id = job["id"].as_str().unwrap().to_string();
    let before = app.wait_finished(&id).await;
    let trajectory = app.trajectory(&id).await;
    let data = app.shutdown().await;

    let app = spawn_app_with(Some(data), |_| {}).await;
    let after = app.job(&id).await;
    assert_eq!(after, before, "the same job object after a restart");
    assert_eq!(app.trajectory(&id).await, trajectory);
    let (_, page) = app.get("/api/jobs").await;
    assert_eq!(page["total"], 1);
    let streamed = stream_all(&app.ws_url(&id)).await;
    assert_eq!(streamed.samples, 501);
    assert_eq!(streamed.last["summary"], before["summary"]);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_running_when_the_process_died_runs_again_with_the_same_result() {
    let app = spawn_app().await;
    let body = example1(json!({"sim": {"t_end": 5.0}, "noise": {"seed": 42}}));
    let job = app.submit(&body).await;
    let id = job["id"].as_str().unwrap().to_string();
    let first = app.wait_finished(&id).await;
    assert_eq!(first["status"], "completed");
    let trajectory = app.trajectory(&id).await;
    let data = app.shutdown().await;

    tamper(data.path(), &crashed_while_running(&id, 1)).await;
    let app = spawn_app_with(Some(data), |_| {}).await;
    let again = app.wait_finished(&id).await;
    assert_eq!(again["status"], "completed", "{again}");
    assert_eq!(
        deterministic(&again["summary"]),
        deterministic(&first["summary"])
    );
    assert_eq!(
        app.trajectory(&id).await,
        trajectory,
        "same spec and seed, same samples"
    );
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_that_died_with_the_process_twice_is_failed_with_the_reason() {
    let app = spawn_app().await;
    let job = app.submit(&example1(json!({"sim": {"t_end": 0.5}}))).await;
    let id = job["id"].as_str().unwrap().to_string();
    app.wait_finished(&id).await;
    let data = app.shutdown().await;

    tamper(data.path(), &crashed_while_running(&id, 2)).await;
    let app = spawn_app_with(Some(data), |_| {}).await;
    let failed = app.job(&id).await;
    assert_eq!(failed["status"], "failed");
    let reason = failed["error"].as_str().unwrap();
    assert!(reason.contains("2 times"), "{reason}");
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_keeps_queued_jobs_and_interrupted_ones_run_again_on_start() {
    let app = spawn_app_with(None, |config| config.jobs.workers = 1).await;
    let running = app.submit(&long_job(10_000.0)).await;
    let running = running["id"].as_str().unwrap().to_string();
    app.wait_running(&running).await;
    let queued = app.submit(&example1(json!({"sim": {"t_end": 1.0}}))).await;
    let queued = queued["id"].as_str().unwrap().to_string();
    // No grace: the running job is interrupted at once.
    let data = app.shutdown().await;

    let app = spawn_app_with(Some(data), |config| config.jobs.workers = 1).await;
    let rerun = app
        .wait_until(&running, |job| job["status"] == "running")
        .await;
    assert!(rerun["summary"].is_null());
    app.delete(&format!("/api/jobs/{running}")).await;
    assert_eq!(app.wait_finished(&running).await["status"], "cancelled");
    let done = app.wait_finished(&queued).await;
    assert_eq!(done["status"], "completed");
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_lets_a_running_job_finish_within_the_grace_period() {
    let grace = |config: &mut backstep::http::ServerConfig| {
        config.jobs.grace = std::time::Duration::from_secs(10);
    };
    let app = spawn_app_with(None, grace).await;
    let job = app.submit(&long_job(500.0)).await;
    let id = job["id"].as_str().unwrap().to_string();
    app.wait_running(&id).await;
    let data = app.shutdown().await;

    let app = spawn_app_with(Some(data), grace).await;
    let done = app.job(&id).await;
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(done["summary"]["samples"], 501);
    app.shutdown().await;
}
