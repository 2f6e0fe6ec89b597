//! Three `backstep serve` replicas on one PostgreSQL database (SPEC 6.7): they share the
//! jobs; one is killed (SIGKILL) mid-run, its lease lapses and the others claim its jobs
//! again, the attempt counted; every job completes once, with the command line's result.
//! Runs when `BACKSTEP_TEST_POSTGRES` names a server (`.ci/test` starts one).

use std::collections::{HashMap, HashSet};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use crate::helpers::remote::get;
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

    // Replica 0 is killed while it runs a job, after it completed two: at once when the
    // job is seen running early in its run (replica 0 runs its jobs in order, one at a
    // time, so the ones it completed come first).
    let victim = replicas[0].0.id();
    let deadline = Instant::now() + Duration::from_secs(60);
    let running_there = 'watch: loop {
        let mut completed = 0;
        for id in ids.iter().step_by(3) {
            let job = get(&bases[0], &format!("/api/jobs/{id}")).await;
            let ran_here = job["runner"]
                .as_str()
                .is_some_and(|r| r.ends_with(&format!(":{victim}")));
            match job["status"].as_str() {
                Some("completed") if ran_here => completed += 1,
                Some("running")
                    if ran_here
                        && completed >= 2
                        && job["progress"]["t"].as_f64() < Some(100.0) =>
                {
                    replicas[0].0.kill().unwrap();
                    break 'watch id.clone();
                }
                _ => {}
            }
        }
        assert!(Instant::now() < deadline, "replica 0 never got going");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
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

/// Replica processes, killed when the test ends, passed or failed.
struct Replicas(Vec<(std::process::Child, String)>);

impl Drop for Replicas {
    fn drop(&mut self) {
        for (child, _) in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Members of the ensemble of [`an_ensemble_spreads_over_the_replicas_and_survives_its_holder_killed`].
const MEMBERS: usize = 400;

/// The ensemble: Example 1 with noise, beta = 1 compared with the paper's beta, 400 members
/// of about 25 ms of work each.
fn ensemble_job() -> Value {
    json!({"preset": "example1", "overrides": {
        "sim": {"t_end": 20.0, "sample_dt": 0.1},
        "ensemble": {"runs": MEMBERS, "seed": 11},
        "compare": [{"name": "beta1", "overrides": {"controller": {"beta": 1.0}}}]}})
}

/// A 400-member comparison submitted to one replica runs in chunks on all three; its
/// holder is killed (SIGKILL) once every replica stored chunks of it; another claims the
/// job, keeps the stored chunks and runs the rest. The statistics, bands included, equal
/// the command line's bit for bit (their JSON is equal), `runners` names all three
/// replicas with every member counted once, and the chunks are gone at the end.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_ensemble_spreads_over_the_replicas_and_survives_its_holder_killed() {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let crate::helpers::Backend::Postgres(url) = &backend else {
        unreachable!()
    };
    let folders: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    let mut replicas = Replicas(folders.iter().map(|f| serve(f.path(), &backend)).collect());
    let bases: Vec<String> = replicas.0.iter().map(|(_, base)| base.clone()).collect();
    let pids: Vec<u32> = replicas.0.iter().map(|(child, _)| child.id()).collect();
    let created: Value = reqwest::Client::new()
        .post(format!("{}/api/jobs", bases[0]))
        .json(&ensemble_job())
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = created["id"].as_str().expect("accepted").to_string();

    // The holder is killed once each replica has stored a chunk, with chunks left to run.
    let ran_by = |rows: &[(String, Option<String>)], pid: u32| {
        rows.iter().any(|(status, runner)| {
            status == "done"
                && runner
                    .as_deref()
                    .is_some_and(|r| r.ends_with(&format!(":{pid}")))
        })
    };
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let rows = crate::helpers::study_chunks(url, &id).await;
        let open = rows.iter().filter(|(status, _)| status != "done").count();
        if pids.iter().all(|&pid| ran_by(&rows, pid)) && open >= 4 {
            break;
        }
        assert!(
            open > 0 || rows.is_empty(),
            "the study ended before every replica ran a chunk: {rows:?}"
        );
        assert!(
            Instant::now() < deadline,
            "the chunks never spread: {rows:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    replicas.0[0].0.kill().unwrap();
    replicas.0[0].0.wait().unwrap();

    let deadline = Instant::now() + Duration::from_secs(240);
    let job = loop {
        let job = get(&bases[1], &format!("/api/jobs/{id}")).await;
        if !matches!(job["status"].as_str(), Some("queued" | "running")) {
            break job;
        }
        assert!(Instant::now() < deadline, "the study never ended: {job}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(job["status"], "completed", "{job}");
    assert_eq!(job["attempts"], 2, "the killed holder's run counts: {job}");
    let runner = job["runner"].as_str().unwrap();
    assert!(!runner.ends_with(&format!(":{}", pids[0])), "{job}");
    let runners = job["runners"].as_object().expect("runners");
    assert_eq!(runners.len(), 3, "every replica ran members: {runners:?}");
    for pid in &pids {
        assert!(
            runners.keys().any(|r| r.ends_with(&format!(":{pid}"))),
            "{runners:?}"
        );
    }
    let counted: u64 = runners.values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(counted, MEMBERS as u64, "each member ran once: {runners:?}");
    // The job's end and the deletion of its chunks are one transaction, which the holder
    // commits just after its own answers say `completed`.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !crate::helpers::study_chunks(url, &id).await.is_empty() {
        assert!(Instant::now() < deadline, "the chunks were never deleted");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(job["statistics"]["runs"], MEMBERS);

    // The command line runs the same study in one process.
    let spec_file = folders[1].path().join("ensemble.json");
    std::fs::write(&spec_file, ensemble_job().to_string()).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["simulate", "--format", "json", "--spec"])
        .arg(&spec_file)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let mut cli: Value = serde_json::from_slice(&output.stdout).unwrap();
    let object = cli.as_object_mut().unwrap();
    assert_eq!(object.remove("status"), Some(json!("completed")));
    object.remove("wall_ms");
    assert!(job["statistics"]["bands"].is_object());
    assert_eq!(
        job["statistics"], cli,
        "the service's statistics are the command line's"
    );
}

/// A sweep and a convergence study submitted to one of two replicas run on both (each job's
/// `runners` names both, every item counted once) and equal the command line's results.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sweeps_and_convergence_studies_spread_over_the_replicas() {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let sweep = json!({"preset": "example1", "overrides": {
        "sim": {"t_end": 40.0, "sample_dt": 0.1},
        "ensemble": {"runs": 16, "seed": 5},
        "sweep": {"axes": [
            {"path": "controller.lambda.0", "lo": 3.0, "hi": 12.0, "points": 4, "scale": "log"}]}}});
    let convergence = json!({"preset": "example1", "overrides": {
        "sim": {"t_end": 60.0, "sample_dt": 0.1, "scheme": "euler_maruyama"},
        "ensemble": {"runs": 8, "seed": 4},
        "convergence": {"levels": 2}}});
    let folders: Vec<_> = (0..2).map(|_| tempfile::tempdir().unwrap()).collect();
    let replicas = Replicas(folders.iter().map(|f| serve(f.path(), &backend)).collect());
    let bases: Vec<String> = replicas.0.iter().map(|(_, base)| base.clone()).collect();
    let client = reqwest::Client::new();
    let mut ids = Vec::new();
    for body in [&sweep, &convergence] {
        let created: Value = client
            .post(format!("{}/api/jobs", bases[0]))
            .json(body)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        ids.push(created["id"].as_str().expect("accepted").to_string());
    }
    let mut done = Vec::new();
    for id in &ids {
        let deadline = Instant::now() + Duration::from_secs(240);
        done.push(loop {
            let job = get(&bases[1], &format!("/api/jobs/{id}")).await;
            if !matches!(job["status"].as_str(), Some("queued" | "running")) {
                break job;
            }
            assert!(Instant::now() < deadline, "the study never ended: {job}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        });
    }
    for (job, items) in done.iter().zip([4 * 16, 8 * 3]) {
        assert_eq!(job["status"], "completed", "{job}");
        let runners = job["runners"].as_object().expect("runners");
        assert_eq!(runners.len(), 2, "both replicas ran items: {runners:?}");
        let counted: u64 = runners.values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(counted, items, "each item ran once: {runners:?}");
    }

    let run = |args: &[&str], body: &Value| -> Value {
        let file = folders[1].path().join("study.json");
        std::fs::write(&file, body.to_string()).unwrap();
        let output = Command::new(env!("CARGO_BIN_EXE_backstep"))
            .args(args)
            .arg("--spec")
            .arg(&file)
            .output()
            .unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        serde_json::from_slice(&output.stdout).unwrap()
    };
    assert_eq!(run(&["simulate"], &sweep)["sweep"], done[0]["sweep"]);
    assert_eq!(run(&["converge"], &convergence), done[1]["convergence"]);
    drop(replicas);
}
