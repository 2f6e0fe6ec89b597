//! Three `backstep serve` replicas on one PostgreSQL database (SPEC 6.7): they share the
//! jobs; one is killed (SIGKILL) mid-run, its lease lapses and the others claim its jobs
//! again, the attempt counted; every job completes once, with the command line's result.
//! Runs when `BACKSTEP_TEST_POSTGRES` names a server (`.ci/test` starts one).

use std::collections::{HashMap, HashSet};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use crate::helpers::Backend;
use crate::process::serve;

const JOBS: usize = 60;

/// Job `k`: Example 1 with noise of seed `k`, about 0.2 s of work.
fn job(k: usize) -> Value {
    json!({"preset": "example1", "overrides": {
        "sim": {"t_end": 300.0, "sample_dt": 0.5}, "noise": {"seed": k}}})
}

/// The summary without its wall time, which differs between runs.
fn deterministic(summary: &Value) -> Value {
    let mut summary = summary.clone();
    summary.as_object_mut().unwrap().remove("wall_ms");
    summary
}

async fn get(base: &str, path: &str) -> Value {
    reqwest::get(format!("{base}{path}"))
        .await
        .unwrap()
        .json()
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_replicas_share_the_jobs_and_survive_one_killed_mid_run() {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let folders: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    let mut replicas: Vec<_> = folders.iter().map(|f| serve(f.path(), &backend)).collect();
    let bases: Vec<String> = replicas.iter().map(|(_, base)| base.clone()).collect();
    let host = get(&bases[0], "/api/health").await;
    assert!(host.is_object());
    let client = reqwest::Client::new();
    let mut ids = Vec::new();
    for k in 0..JOBS {
        let created: Value = client
            .post(format!("{}/api/jobs", bases[k % 3]))
            .json(&job(k))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        ids.push(created["id"].as_str().expect("accepted").to_string());
    }

    // Replica 0 is killed while it runs a job, after it completed two.
    let victim = replicas[0].0.id();
    let deadline = Instant::now() + Duration::from_secs(60);
    let running_there = loop {
        let mut completed = 0;
        let mut running = None;
        for id in ids.iter().step_by(3) {
            let job = get(&bases[0], &format!("/api/jobs/{id}")).await;
            let ran_here = job["runner"]
                .as_str()
                .is_some_and(|r| r.ends_with(&format!(":{victim}")));
            match job["status"].as_str() {
                Some("completed") if ran_here => completed += 1,
                Some("running") if ran_here && job["progress"]["t"].as_f64() < Some(100.0) => {
                    running = Some(id.clone())
                }
                _ => {}
            }
        }
        if let (true, Some(id)) = (completed >= 2, running) {
            break id;
        }
        assert!(Instant::now() < deadline, "replica 0 never got going");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    replicas[0].0.kill().unwrap();
    replicas[0].0.wait().unwrap();

    // The survivors finish everything, the killed replica's queue and run included.
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut finished: HashMap<String, Value> = HashMap::new();
    while finished.len() < JOBS {
        for id in &ids {
            if finished.contains_key(id) {
                continue;
            }
            let job = get(&bases[1], &format!("/api/jobs/{id}")).await;
            if !matches!(job["status"].as_str(), Some("queued" | "running")) {
                finished.insert(id.clone(), job);
            }
        }
        assert!(
            Instant::now() < deadline,
            "{} of {JOBS} jobs finished",
            finished.len()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    let mut runners = HashSet::new();
    for (k, id) in ids.iter().enumerate() {
        let job = &finished[id];
        assert_eq!(job["status"], "completed", "job {k}: {job}");
        let runner = job["runner"].as_str().expect("a runner").to_string();
        if *id == running_there {
            // Claimed again after the lease lapsed, the lost run counted.
            assert_eq!(job["attempts"], 2, "{job}");
            assert!(!runner.ends_with(&format!(":{victim}")), "{job}");
        } else {
            assert_eq!(job["attempts"], 1, "job {k} ran once: {job}");
        }
        runners.insert(runner);
        // The same job object from the other survivor: one stored result.
        assert_eq!(&get(&bases[2], &format!("/api/jobs/{id}")).await, job);
    }
    assert_eq!(runners.len(), 3, "every replica ran jobs: {runners:?}");

    // Each result is the command line's for the same spec and seed.
    for (k, id) in ids.iter().enumerate() {
        let output = Command::new(env!("CARGO_BIN_EXE_backstep"))
            .args(["simulate", "--preset", "example1", "--format", "summary"])
            .args(["--set", "sim.t_end=300", "--set", "sim.sample_dt=0.5"])
            .arg("--set")
            .arg(format!("noise.seed={k}"))
            .output()
            .unwrap();
        assert!(output.status.success());
        let mut cli: Value = serde_json::from_slice(&output.stdout).unwrap();
        // The command line says the status inside its summary object.
        let status = cli.as_object_mut().unwrap().remove("status");
        assert_eq!(status, Some(json!("completed")), "job {k}");
        assert_eq!(
            deterministic(&finished[id]["summary"]),
            deterministic(&cli),
            "job {k}"
        );
    }
    for (child, _) in replicas.iter_mut().skip(1) {
        child.kill().unwrap();
        child.wait().unwrap();
    }
}
