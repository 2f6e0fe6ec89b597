//! Housekeeping (SPEC 6.6) on a real server and a real SQLite file: deleting jobs, gc by
//! age (the route and the command line, which respects the data folder's lock), the
//! database shrinking after deletions, exports (CSV and zip), and a database that is full.

use std::io::Read;
use std::path::Path;
use std::process::Command;

use reqwest::StatusCode;
use serde_json::{json, Value};
use sqlx::sqlite::SqlitePoolOptions;

use crate::helpers::{example1, long_job, spawn_app, spawn_app_with, TestApp};

const ADMIN: &str = "admin-token-for-the-tests-0123";

/// A short run: 2 s, 201 samples.
fn short() -> Value {
    example1(json!({"sim": {"t_end": 2.0}}))
}

/// A run whose stored trajectory is large: 20 s at 1 ms sampling (20,001 samples).
fn large() -> Value {
    example1(json!({"sim": {"t_end": 20.0, "sample_dt": 0.001}}))
}

async fn purge(app: &TestApp, id: &str, token: Option<&str>) -> (StatusCode, Value) {
    let mut request = app
        .client
        .delete(app.url(&format!("/api/jobs/{id}?purge=true")));
    if let Some(token) = token {
        request = request.bearer_auth(token);
    }
    let response = request.send().await.unwrap();
    let status = response.status();
    let text = response.text().await.unwrap();
    (status, serde_json::from_str(&text).unwrap_or(Value::Null))
}

async fn post_as(
    app: &TestApp,
    path: &str,
    token: Option<&str>,
    body: &Value,
) -> (StatusCode, Value) {
    let mut request = app.client.post(app.url(path)).json(body);
    if let Some(token) = token {
        request = request.bearer_auth(token);
    }
    let response = request.send().await.unwrap();
    let status = response.status();
    (status, response.json().await.unwrap_or(Value::Null))
}

async fn get_as(app: &TestApp, path: &str, token: &str) -> (StatusCode, Vec<u8>) {
    let response = app
        .client
        .get(app.url(path))
        .bearer_auth(token)
        .send()
        .await
        .unwrap();
    let status = response.status();
    (status, response.bytes().await.unwrap().to_vec())
}

async fn ids_listed(app: &TestApp) -> Vec<String> {
    let (_, list) = app.get("/api/jobs?limit=1000").await;
    list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|job| job["id"].as_str().unwrap().to_string())
        .collect()
}

/// Runs SQL on the database beside a running server (SQLite allows a second connection).
async fn sql(data: &Path, statement: &str) {
    let url = format!("sqlite://{}", data.join("jobs.sqlite").display());
    let pool = SqlitePoolOptions::new()
        .max_connections(1)
        .connect(&url)
        .await
        .unwrap();
    sqlx::query(sqlx::AssertSqlSafe(statement.to_string()))
        .execute(&pool)
        .await
        .unwrap();
    pool.close().await;
}

/// Waits until the end of job `id` is in the database with its trajectory (read from the
/// file itself, not through the server).
async fn wait_stored(data: &Path, id: &str) {
    let url = format!("sqlite://{}", data.join("jobs.sqlite").display());
    let pool = SqlitePoolOptions::new()
        .max_connections(1)
        .connect(&url)
        .await
        .unwrap();
    for _ in 0..400 {
        let stored: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM trajectories WHERE job_id = ?")
            .bind(id)
            .fetch_one(&pool)
            .await
            .unwrap();
        if stored > 0 {
            pool.close().await;
            return;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    panic!("the trajectory of {id} was not stored within 20 s");
}

/// The database's bytes on disk: the file and its write-ahead log.
fn db_bytes(data: &Path) -> u64 {
    let size = |name: &str| std::fs::metadata(data.join(name)).map_or(0, |m| m.len());
    size("jobs.sqlite") + size("jobs.sqlite-wal")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_deleted_job_is_gone_with_its_trajectory_and_a_running_one_is_cancelled_first() {
    let app = spawn_app().await;
    let done = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let kept = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_finished(&done).await;
    app.wait_finished(&kept).await;
    assert!(!app.trajectory(&done).await["columns"]["t"]
        .as_array()
        .unwrap()
        .is_empty());

    let (status, body) = purge(&app, &done, None).await;
    assert_eq!(status, StatusCode::NO_CONTENT, "{body}");
    let (status, body) = app.get(&format!("/api/jobs/{done}")).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
    let (status, _) = app.get(&format!("/api/jobs/{done}/trajectory")).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(ids_listed(&app).await, vec![kept.clone()]);
    let (status, body) = purge(&app, &done, None).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
    // A plain DELETE still cancels (and keeps) a job.
    let (status, body) = app.delete(&format!("/api/jobs/{kept}")).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(body["status"], "completed");
    let response = app
        .client
        .delete(app.url(&format!("/api/jobs/{kept}?purge=maybe")))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::BAD_REQUEST);
    let (status, _) = purge(&app, &kept, None).await;
    assert_eq!(status, StatusCode::NO_CONTENT);

    // A running job is cancelled, then deleted; it does not come back after a restart.
    let running = app.submit(&long_job(10_000.0)).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let queued = app.submit(&long_job(10_000.0)).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let waiting = app.submit(&long_job(10_000.0)).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_running(&running).await;
    for id in [&running, &waiting] {
        let (status, body) = purge(&app, id, None).await;
        assert_eq!(status, StatusCode::NO_CONTENT, "{body}");
    }
    let data = app.shutdown().await;
    let app = spawn_app_with(Some(data), |_| {}).await;
    assert_eq!(ids_listed(&app).await, vec![queued.clone()]);
    let (status, _) = app.get(&format!("/api/jobs/{running}")).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (status, _) = purge(&app, &queued, None).await;
    assert_eq!(status, StatusCode::NO_CONTENT);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_student_deletes_only_its_own_jobs_and_the_instructor_any_in_the_workspace() {
    let app = spawn_app_with(None, |config| config.admin_token = Some(ADMIN.into())).await;
    let (status, lab) = post_as(
        &app,
        "/api/workspaces",
        Some(ADMIN),
        &json!({"name": "lab", "students": 2}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{lab}");
    let instructor = lab["instructor_token"].as_str().unwrap().to_string();
    let alice = lab["student_tokens"][0].as_str().unwrap().to_string();
    let bob = lab["student_tokens"][1].as_str().unwrap().to_string();
    let (status, job) = post_as(&app, "/api/jobs", Some(&alice), &short()).await;
    assert_eq!(status, StatusCode::ACCEPTED, "{job}");
    let first = job["id"].as_str().unwrap().to_string();
    let (_, job) = post_as(&app, "/api/jobs", Some(&alice), &short()).await;
    let second = job["id"].as_str().unwrap().to_string();

    let (status, body) = purge(&app, &first, Some(&bob)).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
    let (status, _) = get_as(&app, &format!("/api/jobs/{first}"), &alice).await;
    assert_eq!(status, StatusCode::OK, "Bob's delete changed nothing");
    let (status, _) = purge(&app, &first, Some(&alice)).await;
    assert_eq!(status, StatusCode::NO_CONTENT);
    let (status, _) = purge(&app, &second, Some(&instructor)).await;
    assert_eq!(status, StatusCode::NO_CONTENT);
    let (status, _) = get_as(&app, &format!("/api/jobs/{second}"), ADMIN).await;
    assert_eq!(status, StatusCode::NOT_FOUND);

    // gc is the admin's.
    let (status, body) = post_as(
        &app,
        "/api/admin/gc",
        Some(&instructor),
        &json!({"older_than": "1d"}),
    )
    .await;
    assert_eq!(status, StatusCode::FORBIDDEN, "{body}");
    let (status, body) = post_as(
        &app,
        "/api/admin/gc",
        Some(ADMIN),
        &json!({"older_than": "1d"}),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{body}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gc_deletes_the_jobs_that_ended_before_the_cutoff_and_nothing_else() {
    let app = spawn_app().await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        ids.push(
            app.submit(&short()).await["id"]
                .as_str()
                .unwrap()
                .to_string(),
        );
    }
    for id in &ids {
        app.wait_finished(id).await;
    }
    let running = app.submit(&long_job(10_000.0)).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_running(&running).await;
    // Two of the ended jobs ended 40 days ago; the running one was submitted then.
    let day = 86_400_000i64;
    let old = format!("(strftime('%s','now') * 1000 - 40 * {day})");
    sql(
        app.data.path(),
        &format!(
            "UPDATE jobs SET finished_at = {old} WHERE id IN ('{}', '{}')",
            ids[0], ids[1]
        ),
    )
    .await;
    sql(
        app.data.path(),
        &format!("UPDATE jobs SET created_at = {old} WHERE id = '{running}'"),
    )
    .await;

    for (bad, reason) in [
        (json!({"older_than": "30x"}), "unknown unit `x`"),
        (json!({"older_than": "thirty days"}), "not a duration"),
        (json!({"older_than": "30"}), "no unit"),
        (json!({"older_than": 30}), "invalid type"),
        (json!({}), "missing field `older_than`"),
    ] {
        let (status, body) = post_as(&app, "/api/admin/gc", None, &bad).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{bad}: {body}");
        assert_eq!(body["error"]["details"][0]["path"], "older_than", "{body}");
        assert!(
            body["error"]["message"].as_str().unwrap().contains(reason),
            "{body}"
        );
    }
    assert_eq!(
        ids_listed(&app).await.len(),
        4,
        "a refused gc deleted nothing"
    );

    let (status, report) =
        post_as(&app, "/api/admin/gc", None, &json!({"older_than": "30d"})).await;
    assert_eq!(status, StatusCode::OK, "{report}");
    assert_eq!(report["deleted"], 2, "{report}");
    let listed = ids_listed(&app).await;
    assert_eq!(listed.len(), 2);
    assert!(listed.contains(&ids[2]) && listed.contains(&running));
    let (status, _) = app.get(&format!("/api/jobs/{}/trajectory", ids[0])).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (_, report) = post_as(&app, "/api/admin/gc", None, &json!({"older_than": "12h"})).await;
    assert_eq!(
        report["deleted"], 0,
        "the rest ended just now, or has not ended: {report}"
    );
}

fn backstep(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(args)
        .output()
        .expect("backstep runs")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_gc_command_refuses_a_folder_a_server_holds_and_works_on_it_once_stopped() {
    let app = spawn_app().await;
    let id = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let recent = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_finished(&id).await;
    app.wait_finished(&recent).await;
    sql(app.data.path(), &format!(
        "UPDATE jobs SET finished_at = strftime('%s','now') * 1000 - 31 * 86400000 WHERE id = '{id}'"
    )).await;
    let folder = app.data.path().display().to_string();

    let output = backstep(&["gc", "--older-than", "30d", "--data", &folder]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("in use by another backstep process") && stderr.contains("/api/admin/gc"),
        "{stderr}"
    );

    let output = backstep(&["gc", "--older-than", "30 days", "--data", &folder]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--older-than `30 days`"), "{stderr}");

    let data = app.shutdown().await;
    let output = backstep(&["gc", "--older-than", "30d", "--data", &folder]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("deleted 1 jobs"), "{stdout}");
    let app = spawn_app_with(Some(data), |_| {}).await;
    assert_eq!(ids_listed(&app).await, vec![recent]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_database_file_shrinks_after_large_jobs_are_deleted() {
    let app = spawn_app().await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        ids.push(
            app.submit(&large()).await["id"]
                .as_str()
                .unwrap()
                .to_string(),
        );
    }
    for id in &ids {
        assert_eq!(app.wait_finished(id).await["progress"]["samples"], 20_001);
        wait_stored(app.data.path(), id).await;
    }
    // Each trajectory: 20,001 samples x 11 stored columns x 8 bytes = 1.76 MB.
    let before = db_bytes(app.data.path());
    assert!(before > 3 * 1_700_000, "{before}");
    for id in &ids {
        let (status, _) = purge(&app, id, None).await;
        assert_eq!(status, StatusCode::NO_CONTENT);
    }
    let after = db_bytes(app.data.path());
    assert!(after < 1_000_000, "{before} bytes before, {after} after");
}

async fn text_as(app: &TestApp, path: &str, token: Option<&str>) -> (StatusCode, String) {
    let mut request = app.client.get(app.url(path));
    if let Some(token) = token {
        request = request.bearer_auth(token);
    }
    let response = request.send().await.unwrap();
    (response.status(), response.text().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_history_exports_as_one_csv_of_summaries_with_escaped_names() {
    let app = spawn_app().await;
    let single = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let compared = app
        .submit(&example1(json!({"sim": {"t_end": 1.0},
            "compare": [{"name": "=HYPERLINK(\"x\")", "overrides": {"controller": {"lambda": [5.0, 4.0]}}}]})))
        .await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let single_job = app.wait_finished(&single).await;
    app.wait_finished(&compared).await;
    let (status, text) = text_as(&app, "/api/export/summaries.csv", None).await;
    assert_eq!(status, StatusCode::OK);
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("id,status,preset,workspace,member,created_at"),
        "{}",
        lines[0]
    );
    assert_eq!(lines.len(), 3, "{text}");
    let columns: Vec<&str> = lines[0].split(',').collect();
    // Newest first: the comparison, then the single run.
    assert!(
        lines[1].starts_with(&compared) && lines[2].starts_with(&single),
        "{text}"
    );
    assert!(
        lines[1].contains(",\"base;=HYPERLINK(\"\"x\"\")\","),
        "{}",
        lines[1]
    );
    let row: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(row.len(), columns.len(), "{}", lines[2]);
    let value = |name: &str| row[columns.iter().position(|c| *c == name).unwrap()];
    assert_eq!(value("status"), "completed");
    assert_eq!(value("preset"), "example1");
    assert_eq!(value("samples"), "201");
    let oi: f64 = value("output_index").parse().unwrap();
    assert_eq!(oi, single_job["summary"]["output_index"].as_f64().unwrap());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_workspace_exports_as_a_zip_of_every_job_in_the_callers_scope() {
    let app = spawn_app_with(None, |config| config.admin_token = Some(ADMIN.into())).await;
    let (_, lab) = post_as(
        &app,
        "/api/workspaces",
        Some(ADMIN),
        &json!({"name": "lab", "students": 2}),
    )
    .await;
    let instructor = lab["instructor_token"].as_str().unwrap().to_string();
    let alice = lab["student_tokens"][0].as_str().unwrap().to_string();
    let bob = lab["student_tokens"][1].as_str().unwrap().to_string();
    let (_, job) = post_as(&app, "/api/jobs", Some(&alice), &short()).await;
    let mine = job["id"].as_str().unwrap().to_string();
    let (_, job) = post_as(
        &app,
        "/api/jobs",
        Some(&bob),
        &example1(json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": 2}})),
    )
    .await;
    let theirs = job["id"].as_str().unwrap().to_string();
    for (id, token) in [(&mine, &alice), (&theirs, &bob)] {
        for _ in 0..400 {
            let (_, body) = get_as(&app, &format!("/api/jobs/{id}"), token).await;
            let job: Value = serde_json::from_slice(&body).unwrap();
            if job["finished_at"].is_string() {
                break;
            }
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    }
    let open = |bytes: Vec<u8>| zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    let names_of = |archive: &zip::ZipArchive<std::io::Cursor<Vec<u8>>>| -> Vec<String> {
        let mut names: Vec<String> = archive
            .file_names()
            .map(|n| n.unwrap().into_owned())
            .collect();
        names.sort();
        names
    };
    let read = |archive: &mut zip::ZipArchive<std::io::Cursor<Vec<u8>>>, name: &str| {
        let mut text = String::new();
        archive
            .by_name(name)
            .unwrap_or_else(|_| panic!("{name}"))
            .read_to_string(&mut text)
            .unwrap();
        text
    };

    let (status, bytes) = get_as(&app, "/api/export/jobs.zip", &instructor).await;
    assert_eq!(status, StatusCode::OK);
    let mut archive = open(bytes);
    assert_eq!(
        names_of(&archive),
        vec![
            format!("student-01/{mine}/job.json"),
            format!("student-01/{mine}/trajectory.csv"),
            format!("student-02/{theirs}/bands.csv"),
            format!("student-02/{theirs}/job.json"),
            "summaries.csv".to_string(),
        ]
    );
    let (_, csv) = get_as(
        &app,
        &format!("/api/jobs/{mine}/trajectory?format=csv"),
        &alice,
    )
    .await;
    assert_eq!(
        read(&mut archive, &format!("student-01/{mine}/trajectory.csv")).as_bytes(),
        csv
    );
    let job: Value =
        serde_json::from_str(&read(&mut archive, &format!("student-01/{mine}/job.json"))).unwrap();
    assert_eq!(job["spec"]["sim"]["t_end"], 2.0);
    assert_eq!(job["summary"]["samples"], 201);
    assert_eq!(read(&mut archive, "summaries.csv").lines().count(), 3);

    // A student's zip holds its own jobs only.
    let (status, bytes) = get_as(&app, "/api/export/jobs.zip", &alice).await;
    assert_eq!(status, StatusCode::OK);
    let archive = open(bytes);
    let names = names_of(&archive);
    assert_eq!(names.len(), 3, "{names:?}");
    assert!(
        names
            .iter()
            .all(|n| n == "summaries.csv" || n.starts_with("student-01/")),
        "{names:?}"
    );
    let (status, text) = get_as(&app, "/api/export/summaries.csv", &bob).await;
    assert_eq!(status, StatusCode::OK);
    let text = String::from_utf8(text).unwrap();
    assert_eq!(text.lines().count(), 2);
    assert!(text.contains(&theirs) && !text.contains(&mine));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_export_over_its_bound_is_refused_before_anything_is_built() {
    // The spec is about 900 bytes, the trajectory 17,688.
    let app = spawn_app_with(None, |config| config.jobs.max_export_bytes = 10_000).await;
    let id = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_finished(&id).await;
    wait_stored(app.data.path(), &id).await;
    let (status, body) = app.get("/api/export/jobs.zip").await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    assert_eq!(body["error"]["code"], "export_too_large");
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .contains("--max-export-bytes"));
    let (status, _) = text_as(&app, "/api/export/summaries.csv", None).await;
    assert_eq!(status, StatusCode::OK, "the summaries are not bound by it");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn on_a_full_database_runs_end_without_their_trajectory_submissions_get_507_and_nothing_acknowledged_is_lost(
) {
    // 512 KiB of database: a large trajectory (1.76 MB) does not fit.
    let cap = 512 * 1024;
    let app = spawn_app_with(None, |config| config.jobs.max_db_bytes = Some(cap)).await;
    let big = app.submit(&large()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    // The end is stored without the trajectory, and the job says why.
    let job = app.wait_until(&big, |job| job["error"].is_string()).await;
    assert_eq!(job["status"], "completed", "{job}");
    assert!(
        job["error"]
            .as_str()
            .unwrap()
            .contains("the trajectory could not be stored"),
        "{job}"
    );
    assert!(
        job["summary"]["output_index"].is_number(),
        "the summary is kept: {job}"
    );

    // Fill the database with accepted jobs until a submission is answered 507, while
    // readers keep arriving (they keep SQLite's own checkpoints from restarting the log).
    let on_disk = |name: &str| std::fs::metadata(app.data.path().join(name)).map_or(0, |m| m.len());
    let reading = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let readers: Vec<_> = (0..3)
        .map(|_| {
            let (client, url) = (reqwest::Client::new(), app.url("/api/jobs?limit=200"));
            let reading = std::sync::Arc::clone(&reading);
            tokio::spawn(async move {
                while reading.load(std::sync::atomic::Ordering::Relaxed) {
                    let _ = client.get(&url).send().await.map(|r| r.bytes());
                }
            })
        })
        .collect();
    let mut accepted = vec![big.clone()];
    let mut refused = None;
    let mut most = 0;
    for k in 0..2000 {
        most = most.max(on_disk("jobs.sqlite") + on_disk("jobs.sqlite-wal"));
        let body = example1(json!({"sim": {"t_end": 1.0, "sample_dt": 0.5}, "noise": {"seed": k}}));
        let response = app.post("/api/jobs", &body).await;
        let status = response.status();
        let body: Value = response.json().await.unwrap();
        match status {
            StatusCode::ACCEPTED => accepted.push(body["id"].as_str().unwrap().to_string()),
            StatusCode::SERVICE_UNAVAILABLE => {
                tokio::time::sleep(std::time::Duration::from_millis(20)).await
            }
            _ => {
                refused = Some((status, body));
                break;
            }
        }
    }
    reading.store(false, std::sync::atomic::Ordering::Relaxed);
    for reader in readers {
        reader.await.unwrap();
    }
    let (status, body) = refused.expect("the database filled up");
    assert_eq!(status, StatusCode::INSUFFICIENT_STORAGE, "{body}");
    // The limit holds for the file and its WAL together, all along.
    let held = most.max(on_disk("jobs.sqlite") + on_disk("jobs.sqlite-wal"));
    assert!(held <= cap, "{held} bytes on disk past the limit");
    assert_eq!(body["error"]["code"], "insufficient_storage");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("database is full"),
        "{body}"
    );
    // Every accepted job ends, and none is shown `running` forever.
    for id in &accepted {
        let job = app.wait_finished(id).await;
        assert!(job["finished_at"].is_string(), "{job}");
    }
    // After a restart with room, every acknowledged job is there and has ended.
    let data = app.shutdown().await;
    let app = spawn_app_with(Some(data), |_| {}).await;
    for id in &accepted {
        let job = app.wait_finished(id).await;
        assert!(
            ["completed", "cancelled"].contains(&job["status"].as_str().unwrap()),
            "{job}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn retain_deletes_the_old_jobs_at_start() {
    let app = spawn_app().await;
    let old = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let recent = app.submit(&short()).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    app.wait_finished(&old).await;
    app.wait_finished(&recent).await;
    let data = app.shutdown().await;
    sql(data.path(), &format!(
        "UPDATE jobs SET finished_at = strftime('%s','now') * 1000 - 8 * 86400000 WHERE id = '{old}'"
    )).await;
    let app = spawn_app_with(Some(data), |config| {
        config.retain = Some(std::time::Duration::from_secs(7 * 86_400))
    })
    .await;
    for _ in 0..400 {
        if ids_listed(&app).await == vec![recent.clone()] {
            return;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    panic!(
        "--retain 7d kept the 8-day-old job: {:?}",
        ids_listed(&app).await
    );
}

/// Exports are snapshots (issue 21, point 7): past one page (200 jobs), `summaries.csv`
/// read while jobs are submitted between its pages, and `jobs.zip` built while jobs are
/// submitted, list each job once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn exports_taken_while_jobs_are_submitted_list_each_job_once() {
    let app = crate::helpers::spawn_app_with(None, |config| {
        config.jobs.queue_capacity = 1024;
        config.jobs.workers = 1;
    })
    .await;
    // Noise-free 10 ms runs: 1,000 jobs in a few seconds.
    let tiny = example1(json!({"sim": {"t_end": 0.01}, "noise": {"intensity": 0.0}}));
    for _ in 0..230 {
        app.submit(&tiny).await;
    }
    // The CSV streams page by page as the client reads: submit between its pages.
    let mut response = app
        .client
        .get(app.url("/api/export/summaries.csv"))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let mut text = String::new();
    let first = response.chunk().await.unwrap().expect("a first page");
    text.push_str(std::str::from_utf8(&first).unwrap());
    for _ in 0..30 {
        app.submit(&tiny).await;
    }
    while let Some(chunk) = response.chunk().await.unwrap() {
        text.push_str(std::str::from_utf8(&chunk).unwrap());
    }
    let ids: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|line| line.split(',').next().unwrap())
        .collect();
    let unique: std::collections::HashSet<&str> = ids.iter().copied().collect();
    assert_eq!(unique.len(), ids.len(), "a job listed twice in the CSV");
    assert!(ids.len() >= 230, "{} lines", ids.len());
    // The zip is built while another client submits.
    let submitting = {
        let client = app.client.clone();
        let url = app.url("/api/jobs");
        let tiny = tiny.clone();
        tokio::spawn(async move {
            for _ in 0..200 {
                let response = client.post(&url).json(&tiny).send().await.unwrap();
                assert_eq!(response.status(), StatusCode::ACCEPTED);
            }
        })
    };
    for _ in 0..3 {
        let response = app
            .client
            .get(app.url("/api/export/jobs.zip"))
            .send()
            .await
            .unwrap();
        let status = response.status();
        let bytes = response.bytes().await.unwrap().to_vec();
        assert_eq!(
            status,
            StatusCode::OK,
            "{}",
            String::from_utf8_lossy(&bytes)
        );
        let archive = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
        let names: Vec<String> = archive
            .file_names()
            .map(|name| name.unwrap().into_owned())
            .collect();
        let folders: std::collections::HashSet<&str> = names
            .iter()
            .filter_map(|name| name.strip_suffix("/job.json"))
            .collect();
        assert!(folders.len() >= 260, "{} jobs in the zip", folders.len());
    }
    submitting.await.unwrap();
}
