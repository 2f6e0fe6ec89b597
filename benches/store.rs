//! What the database costs a job, on SQLite and on PostgreSQL (SPEC 6.7); not a criterion
//! bench (the figures are round trips to a server, not CPU loops).
//!
//!   source .ci/postgres && backstep_postgres_start        # or any server you may use
//!   BACKSTEP_BENCH_POSTGRES=$BACKSTEP_TEST_POSTGRES cargo bench --bench store
//!
//! 1. Per job: the store's work for one `example1` run (insert with its lease, the start
//!    under the claim's generation, the end with its 50,001-sample trajectory), against the
//!    run's own time on this machine and build.
//! 2. Claim latency: one `claim` of one job whose lease lapsed (a transaction: BEGIN, the
//!    `SELECT ... FOR UPDATE SKIP LOCKED`, one `UPDATE ... RETURNING` per job, COMMIT: k + 3
//!    round trips for k jobs), and of 16 jobs at once.
//! 3. Per study member: the store's work for one chunk of an `example1` ensemble as the
//!    service does it (the claim, 1 round trip; storing its result, 1; the holder's look
//!    at what is done, 1; and its read of the result, 1, which it needs only for a chunk
//!    another replica ran), divided by the members in the chunk,
//!    against a member's own run time; for the chunk size of a 400- and of a 1,000-member
//!    ensemble on one thread.
//!
//! Without `--bench` (as `cargo test --all-targets` runs it) it does nothing.

use std::sync::Arc;
use std::time::{Duration, Instant};

use backstep::jobs::store::{Blob, Database, Finish, Lease, Store};
use backstep::jobs::{Columns, JobRecord, JobStatus};
use backstep::sim::{self, Limits};
use backstep::study::plan::{self, Plan};
use serde_json::json;
use uuid::Uuid;

fn now_ms() -> i64 {
    backstep::jobs::now_ms()
}

fn record(input: &Arc<sim::SpecInput>) -> JobRecord {
    JobRecord {
        preset: Some("example1".into()),
        spec: Some(Arc::clone(input)),
        ..JobRecord::new(Uuid::new_v4(), now_ms(), 50.0)
    }
}

/// Mean and sample standard deviation in milliseconds.
fn stats(samples: &[Duration]) -> (f64, f64) {
    let ms: Vec<f64> = samples.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    let mean = ms.iter().sum::<f64>() / ms.len() as f64;
    let var = ms.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (ms.len() as f64 - 1.0);
    (mean, var.sqrt())
}

fn percentile(samples: &[Duration], p: f64) -> f64 {
    let mut ms: Vec<f64> = samples.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    ms.sort_by(f64::total_cmp);
    ms[((ms.len() - 1) as f64 * p).round() as usize]
}

async fn measure(
    name: &str,
    store: &Store,
    input: &Arc<sim::SpecInput>,
    columns: &Columns,
    run_ms: f64,
) {
    let lease = || Lease {
        owner: "bench:1".into(),
        expires: now_ms() + 10_000,
    };
    let jobs = 200;
    let mut per_job = Vec::new();
    for _ in 0..jobs {
        let job = record(input);
        let began = Instant::now();
        store.insert(&job, &lease()).await.unwrap();
        assert!(store
            .mark_running(job.id, now_ms(), 1, "bench:1", 1)
            .await
            .unwrap());
        // Encoding the trajectory is part of the store's work for a job.
        let blob = Blob::of(&columns.0);
        let finish = Finish {
            samples: columns.samples() as u64,
            last_t: Some(50.0),
            trajectory: Some(&blob),
            ..Finish::without_result(JobStatus::Completed, Some(now_ms()), None, 1)
        };
        assert!(store
            .finish_claimed(job.id, &finish, Some(1))
            .await
            .unwrap());
        per_job.push(began.elapsed());
    }
    let (mean, sd) = stats(&per_job);
    println!(
        "{name}: store work per job {mean:.2} ms (sd {sd:.2}, p95 {:.2}, n = {jobs}) = {:.1} % of an example1 run ({run_ms:.1} ms here)",
        percentile(&per_job, 0.95),
        100.0 * mean / run_ms
    );
    for batch in [1usize, 16] {
        let mut latencies = Vec::new();
        for _ in 0..50 {
            for _ in 0..batch {
                let job = record(input);
                store
                    .insert(
                        &job,
                        &Lease {
                            owner: "gone:1".into(),
                            expires: 0,
                        },
                    )
                    .await
                    .unwrap();
            }
            let began = Instant::now();
            let claimed = store.claim(&lease(), batch, false).await.unwrap();
            latencies.push(began.elapsed());
            assert_eq!(claimed.len(), batch);
            for (job, generation) in claimed {
                let finish = Finish::without_result(JobStatus::Cancelled, Some(now_ms()), None, 0);
                store
                    .finish_claimed(job.id, &finish, Some(generation))
                    .await
                    .unwrap();
            }
        }
        let (mean, sd) = stats(&latencies);
        println!(
            "{name}: claim of {batch} job(s): {mean:.2} ms (sd {sd:.2}, p95 {:.2}, n = 50), {} round trips",
            percentile(&latencies, 0.95),
            batch + 3
        );
    }
}

/// Section 3: the store's work per member of a study chunk.
async fn measure_chunks(name: &str, store: &Store, input: &Arc<sim::SpecInput>) {
    let lease = || Lease {
        owner: "bench:1".into(),
        expires: now_ms() + 10_000,
    };
    for members in [400usize, 1000] {
        let body = json!({"preset": "example1", "overrides": {
            "ensemble": {"runs": members, "seed": 1}}});
        let (spec, _) = sim::prepare(&body, &Limits::default()).unwrap();
        let study = backstep::study::EnsemblePlan::new(&spec);
        let size = plan::chunk_size(study.items(), 1);
        let cancel = std::sync::atomic::AtomicBool::new(false);
        let began = Instant::now();
        let blob = plan::run_chunk(&study, 0..size, 1, &cancel).unwrap();
        let member_ms = began.elapsed().as_secs_f64() * 1e3 / size as f64;
        let mut per_chunk = Vec::new();
        for _ in 0..20 {
            let mut job = record(input);
            job.status = JobStatus::Queued;
            store.insert(&job, &lease()).await.unwrap();
            assert!(store
                .mark_running(job.id, now_ms(), 1, "bench:1", 1)
                .await
                .unwrap());
            let chunks = store.create_chunks(job.id, members, size).await.unwrap();
            for _ in 0..chunks {
                let began = Instant::now();
                let claimed = store
                    .claim_chunk(Some(job.id), &lease(), now_ms())
                    .await
                    .unwrap()
                    .unwrap();
                assert!(store
                    .finish_chunk(&claimed, "bench:1", &blob)
                    .await
                    .unwrap());
                let (done, _) = store.done_chunks(job.id).await.unwrap();
                assert!(!done.is_empty());
                let stored = store.chunk_result(job.id, claimed.chunk).await.unwrap();
                assert_eq!(stored.as_deref().map(<[u8]>::len), Some(blob.len()));
                per_chunk.push(began.elapsed());
            }
        }
        let (mean, sd) = stats(&per_chunk);
        let per_member = mean / size as f64;
        println!(
            "{name}: a {members}-member ensemble's chunk of {size} members ({} KB stored): {mean:.2} ms of store work (sd {sd:.2}, p95 {:.2}, n = {}), 4 round trips; per member {per_member:.3} ms = {:.2} % of a member's run ({member_ms:.1} ms here)",
            blob.len() / 1024,
            percentile(&per_chunk, 0.95),
            per_chunk.len(),
            100.0 * per_member / member_ms
        );
    }
}

#[tokio::main]
async fn main() {
    if !std::env::args().any(|arg| arg == "--bench") {
        println!("store: run it with `cargo bench --bench store` (see its header)");
        return;
    }
    let (spec, _) = sim::prepare(&json!({"preset": "example1"}), &Limits::default()).unwrap();
    let input = Arc::new(spec.input.clone());
    let mut runs = Vec::new();
    let mut recorder = sim::Recorder::default();
    for _ in 0..5 {
        recorder = sim::Recorder::default();
        let began = Instant::now();
        sim::simulate(&spec, &mut recorder);
        runs.push(began.elapsed());
    }
    let (run_ms, run_sd) = stats(&runs);
    let columns = Columns(recorder.columns);
    println!(
        "example1 run: {run_ms:.1} ms (sd {run_sd:.1}, n = 5), {} samples x {} columns",
        columns.samples(),
        columns.0.len()
    );

    let folder = tempfile::tempdir().unwrap();
    let sqlite = Store::open(folder.path()).await.unwrap();
    measure("sqlite", &sqlite, &input, &columns, run_ms).await;
    measure_chunks("sqlite", &sqlite, &input).await;
    sqlite.close().await;

    match std::env::var("BACKSTEP_BENCH_POSTGRES") {
        Ok(server) => {
            use sqlx::Connection;
            let mut connection = sqlx::postgres::PgConnection::connect(&server)
                .await
                .unwrap();
            let name = format!("backstep_bench_{}", Uuid::new_v4().simple());
            sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
                .execute(&mut connection)
                .await
                .unwrap();
            let (root, _) = server.rsplit_once('/').unwrap();
            let url = format!("{root}/{name}");
            let postgres = Store::connect(
                &Database::parse(&url).unwrap(),
                Duration::from_secs(5),
                None,
            )
            .await
            .unwrap();
            measure("postgres", &postgres, &input, &columns, run_ms).await;
            measure_chunks("postgres", &postgres, &input).await;
            postgres.close().await;
        }
        Err(_) => println!("postgres: skipped (set BACKSTEP_BENCH_POSTGRES to a server URL)"),
    }
}
