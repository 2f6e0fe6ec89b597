//! Restarts on the same data folder and database: old jobs are still served; a job
//! interrupted by a crash or a shutdown runs again with the same result; one that crashed
//! twice is failed. Each test runs on SQLite and on PostgreSQL (`on_both_backends!`).

use serde_json::{json, Value};

use crate::helpers::{example1, long_job, spawn_app_with, stream_all};
use crate::on_both_backends;

/// The summary without its wall time, which differs between runs.
fn deterministic(summary: &Value) -> Value {
    let mut summary = summary.clone();
    summary.as_object_mut().unwrap().remove("wall_ms");
    summary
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

on_both_backends! {
async fn a_restarted_server_still_serves_the_old_jobs(backend) {
    let app = spawn_app_with(None, |c| backend.configure(c)).await;
    let job = app.submit(&example1(json!({"sim": {"t_end": 5.0}}))).await;
    let id = job["id"].as_str().unwrap().to_string();
    let before = app.wait_finished(&id).await;
    let trajectory = app.trajectory(&id).await;
    let data = app.shutdown().await;

    let app = spawn_app_with(Some(data), |c| backend.configure(c)).await;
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
}

on_both_backends! {
async fn a_job_running_when_the_process_died_runs_again_with_the_same_result(backend) {
    let app = spawn_app_with(None, |c| backend.configure(c)).await;
    let body = example1(json!({"sim": {"t_end": 5.0}, "noise": {"seed": 42}}));
    let job = app.submit(&body).await;
    let id = job["id"].as_str().unwrap().to_string();
    let first = app.wait_finished(&id).await;
    assert_eq!(first["status"], "completed");
    let trajectory = app.trajectory(&id).await;
    let data = app.shutdown().await;

    backend.tamper(data.path(), &crashed_while_running(&id, 1)).await;
    let app = spawn_app_with(Some(data), |c| backend.configure(c)).await;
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
}

on_both_backends! {
async fn a_job_that_died_with_the_process_twice_is_failed_with_the_reason(backend) {
    let app = spawn_app_with(None, |c| backend.configure(c)).await;
    let job = app.submit(&example1(json!({"sim": {"t_end": 0.5}}))).await;
    let id = job["id"].as_str().unwrap().to_string();
    app.wait_finished(&id).await;
    let data = app.shutdown().await;

    backend.tamper(data.path(), &crashed_while_running(&id, 2)).await;
    let app = spawn_app_with(Some(data), |c| backend.configure(c)).await;
    let failed = app.job(&id).await;
    assert_eq!(failed["status"], "failed");
    let reason = failed["error"].as_str().unwrap();
    assert!(reason.contains("2 times"), "{reason}");
    app.shutdown().await;
}
}

on_both_backends! {
async fn a_shutdown_keeps_queued_jobs_and_interrupted_ones_run_again_on_start(backend) {
    let one_worker = |config: &mut backstep::http::ServerConfig| {
        backend.configure(config);
        config.jobs.workers = 1;
    };
    let app = spawn_app_with(None, one_worker).await;
    let running = app.submit(&long_job(10_000.0)).await;
    let running = running["id"].as_str().unwrap().to_string();
    app.wait_running(&running).await;
    let queued = app.submit(&example1(json!({"sim": {"t_end": 1.0}}))).await;
    let queued = queued["id"].as_str().unwrap().to_string();
    // No grace: the running job is interrupted at once.
    let data = app.shutdown().await;

    let app = spawn_app_with(Some(data), one_worker).await;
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
}

on_both_backends! {
async fn a_shutdown_lets_a_running_job_finish_within_the_grace_period(backend) {
    let grace = |config: &mut backstep::http::ServerConfig| {
        backend.configure(config);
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
}

on_both_backends! {
async fn a_schema_from_a_newer_version_is_refused_naming_its_version(backend) {
    let app = spawn_app_with(None, |c| backend.configure(c)).await;
    let data = app.shutdown().await;
    backend
        .tamper(
            data.path(),
            &[format!(
                "INSERT INTO _sqlx_migrations (version, description, success, checksum, \
                 execution_time) VALUES (20991231000000, 'from the future', TRUE, {}, 0)",
                match backend {
                    crate::helpers::Backend::Sqlite => "X'00'",
                    crate::helpers::Backend::Postgres(_) => "'\\x00'::bytea",
                }
            )],
        )
        .await;
    let mut config = backstep::http::ServerConfig::new("127.0.0.1:0", data.path());
    backend.configure(&mut config);
    let error = backstep::http::start(config).await.err().expect("the start is refused");
    let message = format!("{error:#}");
    assert!(message.contains("schema version 20991231000000"), "{message}");
    assert!(message.contains("newer than this backstep's"), "{message}");
}
}
