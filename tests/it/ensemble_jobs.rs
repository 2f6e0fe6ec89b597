//! Ensemble jobs through the HTTP API: what kind of job they are, progress in members,
//! listings without bands, the bands and members' trajectories on request.

use std::sync::atomic::AtomicBool;

use backstep::sim::{self, Limits};
use backstep::study::run_ensemble;
use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app, TestApp};

/// Example 1 over 2 s, three members, with the beta = 1 baseline as a variant.
fn small_ensemble() -> Value {
    example1(
        json!({"sim": {"t_end": 2.0}, "ensemble": {"runs": 3, "seed": 7},
                    "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]}),
    )
}

fn column(trajectory: &Value, name: &str) -> Vec<f64> {
    trajectory["columns"][name]
        .as_array()
        .unwrap_or_else(|| panic!("no column {name}"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// A member re-run (the batched loop) against the single run on its seed (the scalar loop):
/// the same run but for the last bits (SPEC 6.1: within 1e-13 of each column's scale).
fn assert_same_run(member: &Value, single: &Value) {
    let columns = |t: &Value| t["columns"].as_object().unwrap().clone();
    let (a, b) = (columns(member), columns(single));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for name in a.keys() {
        assert_close(name, &column(member, name), &column(single, name));
    }
    let rest = |t: &Value| {
        let mut t = t.as_object().unwrap().clone();
        t.remove("columns");
        t
    };
    assert_eq!(rest(member), rest(single));
}

/// `x` and `y` of the same length, within 1e-13 of y's largest magnitude (or 1).
fn assert_close(name: &str, x: &[f64], y: &[f64]) {
    assert_eq!(x.len(), y.len(), "{name}");
    let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for (x, y) in x.iter().zip(y) {
        assert!((x - y).abs() <= 1e-13 * scale, "{name}: {x} vs {y}");
    }
}

/// [`assert_same_run`] for two trajectories as CSV: the same header, every column close.
fn assert_same_csv(member: &str, single: &str) {
    let table = |csv: &str| {
        let mut lines = csv.lines();
        let header = lines.next().unwrap().to_string();
        let rows: Vec<Vec<f64>> = lines
            .map(|line| line.split(',').map(|cell| cell.parse().unwrap()).collect())
            .collect();
        (header, rows)
    };
    let ((header, a), (single_header, b)) = (table(member), table(single));
    assert_eq!(header, single_header);
    assert_eq!(a.len(), b.len());
    for (j, name) in header.split(',').enumerate() {
        let of = |rows: &[Vec<f64>]| rows.iter().map(|row| row[j]).collect::<Vec<_>>();
        assert_close(name, &of(&a), &of(&b));
    }
}

/// GET a trajectory as JSON; it must answer 200.
async fn trajectory(app: &TestApp, id: &str, query: &str) -> Value {
    let (status, body) = app.get(&format!("/api/jobs/{id}/trajectory?{query}")).await;
    assert_eq!(status, StatusCode::OK, "{query}: {body}");
    body
}

async fn get_text(app: &TestApp, path: &str) -> (StatusCode, String, String) {
    let response = app.client.get(app.url(path)).send().await.unwrap();
    let status = response.status();
    let content_type = response.headers()["content-type"]
        .to_str()
        .unwrap()
        .to_string();
    (status, content_type, response.text().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ensemble_jobs_say_what_they_are_and_listings_leave_out_the_bands() {
    let app = spawn_app().await;
    let job = app.submit(&small_ensemble()).await;
    assert_eq!(
        job["ensemble"],
        json!({"runs": 3, "variants": ["base", "beta1"]})
    );
    assert_eq!(job["progress"]["runs_done"], 0);
    assert_eq!(job["progress"]["runs"], 3);
    let id = job["id"].as_str().unwrap().to_string();
    let single = app.submit(&example1(json!({"sim": {"t_end": 0.5}}))).await;
    assert!(single["ensemble"].is_null(), "{single}");
    assert!(single["progress"].get("runs_done").is_none());
    let single_id = single["id"].as_str().unwrap().to_string();
    // A comparison without `ensemble` is a one-member ensemble.
    let compared = app
        .submit(&example1(json!({"sim": {"t_end": 0.5},
            "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]})))
        .await;
    assert_eq!(
        compared["ensemble"],
        json!({"runs": 1, "variants": ["base", "beta1"]})
    );

    let done = app.wait_finished(&id).await;
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(done["progress"]["runs_done"], 3);
    assert_eq!(done["progress"]["runs"], 3);
    assert!(done["statistics"]["bands"]["base"]["x1"]["q95"].is_array());
    app.wait_finished(&single_id).await;
    app.wait_finished(compared["id"].as_str().unwrap()).await;

    // The service runs members on the worker pool's threads; the statistics are those of a
    // run on one thread.
    let spec = sim::prepare(&small_ensemble(), &Limits::default())
        .unwrap()
        .0;
    let alone = run_ensemble(&spec, 1, &|_, _| {}, &AtomicBool::new(false));
    assert_eq!(done["statistics"], alone.statistics);

    let (status, page) = app.get("/api/jobs").await;
    assert_eq!(status, StatusCode::OK);
    let listed = |id: &str| {
        page["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|j| j["id"] == id)
            .unwrap_or_else(|| panic!("{id} listed"))
            .clone()
    };
    let item = listed(&id);
    assert_eq!(item["ensemble"], done["ensemble"]);
    assert_eq!(item["progress"], done["progress"]);
    let mut without_bands = done["statistics"].clone();
    without_bands.as_object_mut().unwrap().remove("bands");
    assert_eq!(item["statistics"], without_bands, "all but the bands");
    assert!(item.get("spec").is_none());
    assert!(listed(&single_id)["ensemble"].is_null());
    assert_eq!(
        listed(compared["id"].as_str().unwrap())["progress"]["runs_done"],
        1
    );

    // The same after a restart, from the store alone; and from a database of the first
    // schema, which the migration fills in from the stored specs.
    let before = page;
    let mut data = app.shutdown().await;
    for migrated in [false, true] {
        if migrated {
            let url = format!("sqlite://{}", data.path().join("jobs.sqlite").display());
            let pool = sqlx::sqlite::SqlitePoolOptions::new()
                .max_connections(1)
                .connect(&url)
                .await
                .unwrap();
            for statement in [
                "ALTER TABLE jobs DROP COLUMN ensemble",
                "DELETE FROM _sqlx_migrations WHERE version = 20261214000000",
            ] {
                sqlx::query(statement).execute(&pool).await.unwrap();
            }
            pool.close().await;
        }
        let app = crate::helpers::spawn_app_with(Some(data), |_| {}).await;
        let (_, page) = app.get("/api/jobs").await;
        assert_eq!(page, before, "migrated: {migrated}");
        assert_eq!(app.job(&id).await["statistics"], done["statistics"]);
        data = app.shutdown().await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_progress_of_a_running_ensemble_counts_members_done() {
    let app = spawn_app().await;
    let runs = 200;
    let job = app
        .submit(&example1(
            json!({"sim": {"t_end": 20.0}, "ensemble": {"runs": runs, "seed": 1}}),
        ))
        .await;
    let id = job["id"].as_str().unwrap();
    let seen = std::sync::Mutex::new(Vec::new());
    let done = app
        .wait_until(id, |job| {
            assert_eq!(job["progress"]["runs"], runs);
            let done = job["progress"]["runs_done"].as_u64().unwrap();
            let running = job["status"] == "running";
            if running && done > 0 {
                // The running statistics cover the members done.
                assert_eq!(job["statistics"]["runs"], done, "{}", job["statistics"]);
            }
            seen.lock().unwrap().push(done);
            !matches!(job["status"].as_str(), Some("queued" | "running"))
        })
        .await;
    assert_eq!(done["progress"]["runs_done"], runs);
    assert_eq!(done["statistics"]["runs"], runs);
    let seen = seen.into_inner().unwrap();
    assert!(seen.windows(2).all(|w| w[0] <= w[1]), "{seen:?}");
    // A poll caught the job between reports (a 200-member ensemble takes longer than one
    // report interval of 250 ms on any machine this runs on).
    assert!(
        seen.iter().any(|&k| k > 0 && k < runs),
        "members done counted up while running: {seen:?}"
    );
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_ensemble_answers_its_bands_and_members_trajectories_on_request() {
    let app = spawn_app().await;
    let job = app.submit(&small_ensemble()).await;
    let id = job["id"].as_str().unwrap().to_string();
    let done = app.wait_finished(&id).await;

    // Without `member`: the bands.
    let bands = app.trajectory(&id).await;
    assert_eq!(bands, done["statistics"]["bands"]);
    let (status, content_type, csv) =
        get_text(&app, &format!("/api/jobs/{id}/trajectory?format=csv")).await;
    assert_eq!(status, StatusCode::OK);
    assert!(content_type.starts_with("text/csv"), "{content_type}");
    let mut lines = csv.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("variant,t,members,e_mean,e_q05,e_q50,e_q95,x1_mean"));
    assert_eq!(lines.count(), 2 * 201, "one row per variant and sample");

    // Member k of a variant is the single run on member k's seed (to the last bits).
    let mut output_indexes = Vec::new();
    for k in 0..3 {
        let member = trajectory(&app, &id, &format!("member={k}")).await;
        let x1 = column(&member, "x1");
        assert_eq!(x1.len(), 201);
        let yd = column(&member, "yd");
        output_indexes.push(
            x1.iter()
                .zip(&yd)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>(),
        );
        if k == 1 {
            let single = app
                .submit(&example1(json!({"sim": {"t_end": 2.0},
                                         "noise": {"seed": sim::member_seed(7, 1)}})))
                .await;
            let single_id = single["id"].as_str().unwrap();
            let single_done = app.wait_finished(single_id).await;
            assert_same_run(&member, &app.trajectory(single_id).await);
            let reported = single_done["summary"]["output_index"].as_f64().unwrap();
            assert!((output_indexes[1] - reported).abs() <= 1e-9 * reported);
        }
    }
    let base = &done["statistics"]["variants"]["base"]["output_index"];
    let min = output_indexes.iter().copied().fold(f64::MAX, f64::min);
    let max = output_indexes.iter().copied().fold(f64::MIN, f64::max);
    let mean = output_indexes.iter().sum::<f64>() / 3.0;
    for (name, value) in [("min", min), ("max", max), ("mean", mean)] {
        let reported = base[name].as_f64().unwrap();
        assert!(
            (value - reported).abs() <= 1e-9 * reported,
            "{name}: {value} vs {reported}"
        );
    }

    // A variant's member: the single run of that variant on the member's seed (to the last
    // bits).
    let member = trajectory(&app, &id, "member=2&variant=beta1").await;
    let single = app
        .submit(&example1(
            json!({"sim": {"t_end": 2.0}, "controller": {"beta": 1.0},
                                 "noise": {"seed": sim::member_seed(7, 2)}}),
        ))
        .await;
    let single_id = single["id"].as_str().unwrap();
    app.wait_finished(single_id).await;
    assert_same_run(&member, &app.trajectory(single_id).await);
    let (status, content_type, csv) = get_text(
        &app,
        &format!("/api/jobs/{id}/trajectory?member=2&variant=beta1&format=csv"),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert!(content_type.starts_with("text/csv"));
    let (_, _, single_csv) = get_text(
        &app,
        &format!("/api/jobs/{single_id}/trajectory?format=csv"),
    )
    .await;
    assert_same_csv(&csv, &single_csv);

    // Members and variants that do not exist, and malformed requests.
    for (query, status, needle) in [
        ("member=3", StatusCode::NOT_FOUND, "members are 0 to 2"),
        (
            "member=0&variant=nope",
            StatusCode::NOT_FOUND,
            "one of base, beta1",
        ),
        ("member=-1", StatusCode::BAD_REQUEST, "member"),
        ("member=x", StatusCode::BAD_REQUEST, "member"),
        ("variant=beta1", StatusCode::BAD_REQUEST, "`member`"),
    ] {
        let (got, body) = app.get(&format!("/api/jobs/{id}/trajectory?{query}")).await;
        assert_eq!(got, status, "{query}: {body}");
        let message = body["error"]["message"].as_str().unwrap();
        assert!(message.contains(needle), "{query}: {message}");
    }
    let (got, body) = app
        .get(&format!("/api/jobs/{single_id}/trajectory?member=0"))
        .await;
    assert_eq!(got, StatusCode::NOT_FOUND, "{body}");
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .contains("single run"));
    let (got, _) = app
        .get(&format!(
            "/api/jobs/{}/trajectory?member=0",
            uuid::Uuid::new_v4()
        ))
        .await;
    assert_eq!(got, StatusCode::NOT_FOUND);
    app.shutdown().await;
}
