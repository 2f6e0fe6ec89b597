//! The store's queries whose SQL differs between SQLite and PostgreSQL, on both: a listing
//! leaves out the statistics' bands (`json_remove` against `jsonb -`) and pages newest
//! first, and everything reads back the same after a restart.

use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app_with};
use crate::on_both_backends;

on_both_backends! {
async fn listings_leave_out_the_bands_and_read_back_the_same_after_a_restart(backend) {
    let app = spawn_app_with(None, |c| backend.configure(c)).await;
    let ensemble = app
        .submit(&example1(json!({"sim": {"t_end": 1.0}, "ensemble": {"runs": 3},
            "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]})))
        .await;
    let ensemble = ensemble["id"].as_str().unwrap().to_string();
    let single = app.submit(&example1(json!({"sim": {"t_end": 0.5}}))).await;
    let single = single["id"].as_str().unwrap().to_string();
    let done = app.wait_finished(&ensemble).await;
    assert_eq!(done["status"], "completed", "{done}");
    assert!(done["statistics"]["bands"]["beta1"]["x1"]["q95"].is_array());
    let single_done = app.wait_finished(&single).await;
    let trajectory = app.trajectory(&single).await;

    let (_, page) = app.get("/api/jobs?limit=1").await;
    assert_eq!(page["total"], 2);
    assert_eq!(page["jobs"][0]["id"], single.as_str(), "newest first: {page}");
    let (_, page) = app.get("/api/jobs?limit=1&offset=1").await;
    let item: &Value = &page["jobs"][0];
    assert_eq!(item["id"], ensemble.as_str());
    let mut without_bands = done["statistics"].clone();
    without_bands.as_object_mut().unwrap().remove("bands");
    assert_eq!(item["statistics"], without_bands, "all but the bands");

    let data = app.shutdown().await;
    let app = spawn_app_with(Some(data), |c| backend.configure(c)).await;
    assert_eq!(app.job(&ensemble).await, done);
    assert_eq!(app.job(&single).await, single_done);
    assert_eq!(app.trajectory(&single).await, trajectory, "the trajectory blob");
    let (_, again) = app.get("/api/jobs?limit=1&offset=1").await;
    assert_eq!(again, page);
    app.shutdown().await;
}
}
