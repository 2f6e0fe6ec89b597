//! The store's chunks of studies (SPEC 6.7) on both backends: creation once, claims in
//! order, a lapsed lease claimed again with a new generation, results stored only under
//! the claim's generation (fencing), releases, renewals, who ran what, and the chunks gone
//! with the job's end.

use std::sync::Arc;

use backstep::jobs::store::chunks::ClaimedChunk;
use backstep::jobs::store::{Database, Finish, Lease, Store};
use backstep::jobs::{JobRecord, JobStatus};
use serde_json::json;
use uuid::Uuid;

use crate::on_both_backends;

async fn store_of(backend: &crate::helpers::Backend, data: &std::path::Path) -> Store {
    match backend {
        crate::helpers::Backend::Sqlite => Store::open(data).await.unwrap(),
        crate::helpers::Backend::Postgres(url) => Store::connect(
            &Database::parse(url).unwrap(),
            std::time::Duration::from_secs(5),
            None,
        )
        .await
        .unwrap(),
    }
}

fn running_job() -> JobRecord {
    let (spec, _) = backstep::sim::prepare(
        &json!({"preset": "example1", "overrides": {"ensemble": {"runs": 10}}}),
        &backstep::sim::Limits::default(),
    )
    .unwrap();
    JobRecord {
        preset: Some("example1".into()),
        spec: Some(Arc::new(spec.input.clone())),
        ..JobRecord::new(Uuid::new_v4(), 0, spec.t_end)
    }
}

fn lease(owner: &str, expires: i64) -> Lease {
    Lease {
        owner: owner.into(),
        expires,
    }
}

on_both_backends! {
async fn chunks_are_claimed_fenced_and_gone_with_the_job(backend) {
    let data = tempfile::tempdir().unwrap();
    let store = store_of(&backend, data.path()).await;
    let job = running_job();
    let id = job.id;
    store.insert(&job, &lease("a", 1_000)).await.unwrap();
    // A queued job's chunks are nobody's to claim yet.
    assert_eq!(store.create_chunks(id, 10, 4).await.unwrap(), 3);
    assert_eq!(store.claim_chunk(None, &lease("a", 1_000), 0).await.unwrap(), None);
    assert!(store.mark_running(id, 0, 1, "host:1", 1).await.unwrap());
    // Created once: a second call (a study taken over) keeps them.
    assert_eq!(store.create_chunks(id, 10, 4).await.unwrap(), 3);

    let mut claims: Vec<ClaimedChunk> = Vec::new();
    for _ in 0..3 {
        claims.push(store.claim_chunk(Some(id), &lease("a", 1_000), 0).await.unwrap().unwrap());
    }
    let spans: Vec<(i64, usize, usize, i64)> =
        claims.iter().map(|c| (c.chunk, c.first, c.count, c.generation)).collect();
    assert_eq!(spans, [(0, 0, 4, 1), (1, 4, 4, 1), (2, 8, 2, 1)]);
    assert_eq!(store.claim_chunk(None, &lease("b", 9_000), 500).await.unwrap(), None, "all held");

    // Past a's leases, b claims chunk 0 again; a's late result is refused.
    let again = store.claim_chunk(None, &lease("b", 9_000), 2_000).await.unwrap().unwrap();
    assert_eq!((again.job, again.chunk, again.generation), (id, 0, 2));
    assert!(!store.chunk_held(&claims[0]).await.unwrap());
    assert!(store.chunk_held(&again).await.unwrap());
    assert!(!store.finish_chunk(&claims[0], "host:1", b"late").await.unwrap());
    assert!(store.finish_chunk(&again, "host:2", b"zero").await.unwrap());
    assert!(!store.finish_chunk(&again, "host:2", b"twice").await.unwrap(), "done once");

    // a gives chunk 1 back and renews chunk 2.
    store.release_chunk(&claims[1]).await.unwrap();
    assert_eq!(store.renew_chunk_leases("a", 5_000).await.unwrap(), 1);
    let one = store.claim_chunk(Some(id), &lease("b", 9_000), 2_000).await.unwrap().unwrap();
    assert_eq!((one.chunk, one.generation), (1, 2), "the released chunk, not the renewed one");
    assert!(store.finish_chunk(&one, "host:2", b"one").await.unwrap());
    assert!(store.finish_chunk(&claims[2], "host:1", b"two").await.unwrap());

    let (done, total) = store.done_chunks(id).await.unwrap();
    assert_eq!(total, 3);
    assert_eq!(done.iter().map(|c| c.chunk).collect::<Vec<_>>(), [0, 1, 2]);
    assert_eq!(store.chunk_result(id, 0).await.unwrap().as_deref(), Some(&b"zero"[..]));
    let runners = store.chunk_runners(id).await.unwrap();
    assert_eq!(runners.get("host:2"), Some(&8));
    assert_eq!(runners.get("host:1"), Some(&2));

    // A damaged result runs again.
    store.reset_chunk(id, 1).await.unwrap();
    assert_eq!(store.done_chunks(id).await.unwrap().0.len(), 2);
    assert_eq!(store.chunk_result(id, 1).await.unwrap(), None);

    // The runners are written under the job's generation only; the end takes the chunks.
    assert!(!store.record_runners(id, &runners, Some(7)).await.unwrap());
    assert!(store.record_runners(id, &runners, Some(1)).await.unwrap());
    let finish = Finish::without_result(JobStatus::Completed, Some(1), None, 1);
    assert!(store.finish_claimed(id, &finish, Some(1)).await.unwrap());
    assert_eq!(store.done_chunks(id).await.unwrap(), (Vec::new(), 0));
    let stored = store.get(id).await.unwrap().unwrap();
    assert_eq!(stored.runners, Some(runners));
    store.close().await;
}
}

on_both_backends! {
/// A study interrupted by a shutdown resumes from its stored chunks when the server starts
/// again: a done chunk (marked here as an earlier process's) is not run again, and the
/// statistics equal the command line's.
async fn an_interrupted_study_resumes_from_its_stored_chunks(backend) {
    let body = crate::helpers::example1(json!({
        "sim": {"t_end": 20.0, "sample_dt": 0.1},
        "ensemble": {"runs": 64, "seed": 9}}));
    let app = crate::helpers::spawn_app_with(None, |c| backend.configure(c)).await;
    let url = backend.url(app.data.path());
    let id = app.submit(&body).await["id"].as_str().unwrap().to_string();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    loop {
        let rows = crate::helpers::study_chunks(&url, &id).await;
        if rows.iter().filter(|(s, _)| s == "done").count() >= 2 {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "no chunk was stored: {rows:?}");
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    let data = app.shutdown().await;
    let rows = crate::helpers::study_chunks(&url, &id).await;
    let done = rows.iter().filter(|(s, _)| s == "done").count();
    assert!(done < rows.len(), "the study was cut short: {rows:?}");
    // The done chunks are marked as an earlier process's: a resumed study keeps them.
    backend
        .tamper(data.path(), &[format!(
            "UPDATE study_chunks SET runner = 'earlier:1' WHERE job_id = '{id}' AND status = 'done'"
        )])
        .await;

    let app = crate::helpers::spawn_app_with(Some(data), |c| backend.configure(c)).await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "completed", "{job}");
    let runners = job["runners"].as_object().expect("runners");
    let kept = runners.get("earlier:1").and_then(|v| v.as_u64()).unwrap_or(0);
    assert!(kept >= 2, "the stored chunks were kept, not run again: {runners:?}");
    let counted: u64 = runners.values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(counted, 64, "{runners:?}");

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.json");
    std::fs::write(&file, body.to_string()).unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["simulate", "--format", "json", "--spec"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let mut cli: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let object = cli.as_object_mut().unwrap();
    object.remove("status");
    object.remove("wall_ms");
    assert_eq!(job["statistics"], cli);
    app.shutdown().await;
}
}
