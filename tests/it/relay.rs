//! Two `backstep serve` replicas on one PostgreSQL database (SPEC 6.7): a websocket on
//! replica A follows, live, a job that runs on replica B, with the frames a websocket on B
//! would send (JSON and binary, from 0 and from a sample K, no gap, no repeat), ending in
//! the samples of B's stored trajectory bit for bit; an ensemble's progress comes through
//! too; `DELETE` on A cancels a job running (or queued) on B. Runs when
//! `BACKSTEP_TEST_POSTGRES` names a server (`.ci/test` starts one).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;

use crate::helpers::remote::{get, submit, wait_until};
use crate::helpers::{eventually, long_job, Backend};

/// A `backstep serve` process, killed when the test ends (passed or not).
struct Replica(std::process::Child);

impl Replica {
    fn id(&self) -> u32 {
        self.0.id()
    }
}

impl Drop for Replica {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Replicas A and B on `backend`'s database, and their base URLs.
fn two_replicas(backend: &Backend, folders: &[tempfile::TempDir; 2]) -> [(Replica, String); 2] {
    folders.each_ref().map(|folder| {
        let (child, base) = crate::process::serve(folder.path(), backend);
        (Replica(child), base)
    })
}

/// What one websocket received, checked against the protocol of docs/wire.md as it came.
#[derive(Debug, Default)]
struct Received {
    hello: Value,
    /// Column by column, from the first sample asked for.
    columns: Vec<Vec<f64>>,
    sample_frames: usize,
    /// `samples` frames received while the job's own replica still said `running`.
    while_running: usize,
    progress: Vec<Value>,
    /// A tuning job's `tune_progress` frames.
    tune: Vec<Value>,
    last: Value,
    /// When each samples frame came, with the sample count after it.
    arrivals: Vec<(usize, Instant)>,
}

/// Reads a job's stream on `url` to its end; every samples frame must start where the
/// previous one ended (from `from`); the job (`runner`: its replica's base URL and its id)
/// is polled after the first frames to see it still running there.
async fn receive(url: &str, from: usize, runner: Option<(&str, &str)>) -> Received {
    receive_counting(url, from, runner, &AtomicUsize::new(0)).await
}

/// [`receive`], counting in `seen` the samples received so far (for a test that waits
/// until a follower has some).
async fn receive_counting(
    url: &str,
    from: usize,
    runner: Option<(&str, &str)>,
    seen: &AtomicUsize,
) -> Received {
    let (mut socket, _) = tokio_tungstenite::connect_async(url)
        .await
        .expect("the websocket connects");
    let mut received = Received::default();
    let mut next = from;
    let mut frames = 0;
    let mut add = |received: &mut Received, start: usize, columns: Vec<Vec<f64>>| {
        assert_eq!(start, next, "no gap, no repeat");
        let count = columns[0].len();
        assert!(count > 0, "no empty batches");
        if received.columns.is_empty() {
            received.columns = vec![Vec::new(); columns.len()];
        }
        assert_eq!(columns.len(), received.columns.len(), "every column");
        for (all, new) in received.columns.iter_mut().zip(columns) {
            assert_eq!(new.len(), count, "equal lengths");
            all.extend(new);
        }
        next += count;
        seen.store(next - from, Ordering::Release);
        received.sample_frames += 1;
        received.arrivals.push((next, Instant::now()));
    };
    loop {
        let message = tokio::time::timeout(Duration::from_secs(30), socket.next())
            .await
            .expect("a frame within 30 s")
            .expect("the socket stays open until the final frame")
            .expect("a websocket message");
        match message {
            Message::Binary(bytes) => {
                assert!(frames > 0, "hello first");
                assert_eq!(&bytes[..4], b"BSS1");
                let word = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
                let (start, count, width) = (word(4) as usize, word(8) as usize, word(12) as usize);
                assert_eq!(bytes.len(), 16 + 8 * count * width);
                let columns = (0..width)
                    .map(|c| {
                        (0..count)
                            .map(|k| {
                                let at = 16 + 8 * (c * count + k);
                                f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
                            })
                            .collect()
                    })
                    .collect();
                add(&mut received, start, columns);
            }
            Message::Text(text) => {
                let frame: Value = serde_json::from_str(&text).unwrap();
                match frame["type"].as_str() {
                    Some("hello") => {
                        assert_eq!(frames, 0, "hello comes first");
                        received.hello = frame;
                    }
                    Some("samples") => {
                        assert!(frames > 0, "hello first");
                        let names = received.hello["names"].as_array().unwrap();
                        let columns = names
                            .iter()
                            .map(|name| {
                                frame["columns"][name.as_str().unwrap()]
                                    .as_array()
                                    .expect("every column")
                                    .iter()
                                    .map(|v| v.as_f64().unwrap())
                                    .collect()
                            })
                            .collect();
                        add(
                            &mut received,
                            frame["start"].as_u64().unwrap() as usize,
                            columns,
                        );
                    }
                    Some("ensemble_progress") => received.progress.push(frame),
                    Some("tune_progress") => received.tune.push(frame),
                    Some("final") => {
                        received.last = frame;
                        break;
                    }
                    other => panic!("unknown frame type {other:?}"),
                }
            }
            Message::Close(frame) => panic!("closed before the final frame: {frame:?}"),
            _ => {}
        }
        frames += 1;
        if let Some((base, id)) = runner.filter(|_| (1..=3).contains(&received.sample_frames)) {
            let job = get(base, &format!("/api/jobs/{id}")).await;
            if job["status"] == "running" {
                received.while_running += 1;
            }
        }
    }
    let closing = tokio::time::timeout(Duration::from_secs(5), socket.next()).await;
    match closing {
        Ok(Some(Ok(Message::Close(Some(frame))))) => {
            assert_eq!(u16::from(frame.code), 1000, "a normal closure: {frame:?}")
        }
        other => panic!("expected a close frame after the final frame: {other:?}"),
    }
    received
}

/// The stored trajectory of job `id` on `base`, in the order of the stream's names.
async fn stored(base: &str, id: &str, names: &[Value]) -> Vec<Vec<f64>> {
    let body = get(base, &format!("/api/jobs/{id}/trajectory")).await;
    names
        .iter()
        .map(|name| {
            body["columns"][name.as_str().unwrap()]
                .as_array()
                .unwrap_or_else(|| panic!("column {name} in {body}"))
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        })
        .collect()
}

fn bits(columns: &[Vec<f64>]) -> Vec<Vec<u64>> {
    columns
        .iter()
        .map(|c| c.iter().map(|v| v.to_bits()).collect())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_websocket_on_one_replica_follows_a_run_on_another_live_and_bit_for_bit() {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let folders = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let [(_a, base_a), (b, base_b)] = two_replicas(&backend, &folders);
    // A run of some seconds on B, which accepted it and holds it.
    let id = submit(&base_b, &long_job(4000.0)).await;
    wait_until(&base_b, &id, |job| {
        job["status"] == "running" && job["progress"]["samples"].as_u64() > Some(0)
    })
    .await;
    let ws = |base: &str, query: &str| {
        format!(
            "{}/api/jobs/{id}/stream{query}",
            base.replacen("http://", "ws://", 1)
        )
    };
    let began = Instant::now();
    let from = 1500;
    let urls = [
        ws(&base_a, ""),
        ws(&base_a, "?format=binary"),
        ws(&base_a, &format!("?format=binary&from={from}")),
        ws(&base_b, ""),
    ];
    // While the three follow, A holds one mirror of the job for them all.
    let seen = [(); 3].map(|_| AtomicUsize::new(0));
    let held = async {
        let seen = &seen;
        eventually(
            "samples on each of A's followers",
            Duration::from_secs(20),
            move || async move {
                seen.iter()
                    .all(|seen| seen.load(Ordering::Acquire) > 0)
                    .then_some(())
            },
        )
        .await;
        let text = reqwest::get(format!("{base_a}/metrics"))
            .await
            .unwrap()
            .text()
            .await
            .unwrap();
        text.lines()
            .find_map(|line| line.strip_prefix("backstep_trajectories_held "))
            .map(|n| n.trim().parse::<u64>().unwrap())
    };
    let (whole, binary, resumed, on_b, held) = tokio::join!(
        receive_counting(&urls[0], 0, Some((&base_b, &id)), &seen[0]),
        receive_counting(&urls[1], 0, Some((&base_b, &id)), &seen[1]),
        receive_counting(&urls[2], from, Some((&base_b, &id)), &seen[2]),
        receive(&urls[3], 0, None),
        held,
    );
    assert_eq!(held, Some(1), "one shared mirror on A while three follow");
    let followed = began.elapsed();
    let job = get(&base_b, &format!("/api/jobs/{id}")).await;
    assert_eq!(job["status"], "completed", "{job}");
    assert!(
        job["runner"]
            .as_str()
            .is_some_and(|r| r.ends_with(&format!(":{}", b.id()))),
        "B ran it: {job}"
    );

    for received in [&whole, &binary, &resumed] {
        assert_eq!(received.hello["job"]["id"], id.as_str());
        assert_eq!(received.last["status"], "completed", "{}", received.last);
        assert_eq!(received.last["summary"], job["summary"]);
        assert!(
            received.while_running > 0,
            "samples came while the job ran on B ({} frames)",
            received.sample_frames
        );
        assert!(received.sample_frames > 2, "in several frames");
    }
    let names = whole.hello["names"].as_array().unwrap().clone();
    assert_eq!(binary.hello["names"], whole.hello["names"]);
    let trajectory = stored(&base_b, &id, &names).await;
    assert_eq!(trajectory[0].len(), 4001);
    assert_eq!(bits(&whole.columns), bits(&trajectory), "JSON frames");
    assert_eq!(bits(&binary.columns), bits(&trajectory), "binary frames");
    let tail: Vec<Vec<f64>> = trajectory.iter().map(|c| c[from..].to_vec()).collect();
    assert_eq!(
        bits(&resumed.columns),
        bits(&tail),
        "binary frames from {from}"
    );
    // A's own trajectory answer, from the stored row now, is the same.
    assert_eq!(bits(&stored(&base_a, &id, &names).await), bits(&trajectory));
    // The same as B's own websocket, which reads the job in memory.
    assert_eq!(bits(&on_b.columns), bits(&trajectory));
    assert_eq!(on_b.last["status"], whole.last["status"]);
    assert_eq!(on_b.hello["names"], whole.hello["names"]);
    // How far A's frames lag behind B's, for the first and the last sample of each frame on
    // A: since B's websocket sent that sample.
    let sent = |sample: usize| {
        on_b.arrivals
            .iter()
            .find(|(had, _)| *had > sample)
            .map(|a| a.1)
    };
    let mut first = Vec::new();
    let mut last = Vec::new();
    for (k, &(end, at)) in whole.arrivals.iter().enumerate() {
        let start = if k == 0 { 0 } else { whole.arrivals[k - 1].0 };
        let lag =
            |sample| sent(sample).map(|b| at.saturating_duration_since(b).as_secs_f64() * 1e3);
        first.extend(lag(start));
        last.extend(lag(end - 1));
    }
    for lags in [&mut first, &mut last] {
        lags.sort_by(f64::total_cmp);
    }
    eprintln!(
        "A's frames behind B's websocket over {} frames: first sample median {:.0} ms, max {:.0} ms; \
         last sample median {:.0} ms, max {:.0} ms",
        first.len(),
        first[first.len() / 2],
        first[first.len() - 1],
        last[last.len() / 2],
        last[last.len() - 1]
    );
    eprintln!(
        "followed {} samples in {} JSON frames on A for {:.2} s",
        whole.columns[0].len(),
        whole.sample_frames,
        followed.as_secs_f64()
    );

    // A late joiner on A, after the end, reads the stored job as before.
    let late = receive(&ws(&base_a, ""), 0, Some((&base_b, &id))).await;
    assert_eq!(bits(&late.columns), bits(&trajectory));
    assert_eq!(late.while_running, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stream_goes_on_without_gap_or_repeat_when_its_replica_dies_and_another_runs_the_job_again(
) {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let folders = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let [(_a, base_a), (mut b, base_b)] = two_replicas(&backend, &folders);
    let id = submit(&base_b, &long_job(4000.0)).await;
    wait_until(&base_b, &id, |job| {
        job["status"] == "running" && job["progress"]["samples"].as_u64() > Some(300)
    })
    .await;
    let url = format!(
        "{}/api/jobs/{id}/stream?format=binary",
        base_a.replacen("http://", "ws://", 1)
    );
    let seen = Arc::new(AtomicUsize::new(0));
    let follower = {
        let seen = Arc::clone(&seen);
        tokio::spawn(async move { receive_counting(&url, 0, None, &seen).await })
    };
    // B dies once A has relayed some of its samples; A claims the job when B's lease (1 s)
    // lapses and runs it again from its start.
    let counted = &seen;
    eventually(
        "samples relayed by A",
        Duration::from_secs(20),
        move || async move { (counted.load(Ordering::Acquire) > 0).then_some(()) },
    )
    .await;
    let victim = b.id();
    let killed_at = Instant::now();
    b.0.kill().unwrap();
    b.0.wait().unwrap();
    let followed = follower.await.unwrap();
    assert_eq!(followed.last["status"], "completed", "{}", followed.last);
    let job = get(&base_a, &format!("/api/jobs/{id}")).await;
    assert_eq!(job["attempts"], 2, "{job}");
    assert!(
        !job["runner"]
            .as_str()
            .unwrap()
            .ends_with(&format!(":{victim}")),
        "A ran it again: {job}"
    );
    // Part came from B's run before it died, the rest from A's run.
    let before = followed
        .arrivals
        .iter()
        .filter(|(_, at)| *at < killed_at)
        .map(|&(samples, _)| samples)
        .max()
        .unwrap_or(0);
    assert!(
        before > 0 && before < 4001,
        "{before} samples before B died"
    );
    let names: Vec<Value> = followed.hello["names"].as_array().unwrap().clone();
    let trajectory = stored(&base_a, &id, &names).await;
    assert_eq!(trajectory[0].len(), 4001);
    assert_eq!(
        bits(&followed.columns),
        bits(&trajectory),
        "no gap, no repeat"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_ensemble_on_another_replica_streams_its_progress() {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let folders = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let [(_a, base_a), (_b, base_b)] = two_replicas(&backend, &folders);
    let body = json!({"preset": "example1", "overrides": {
        "sim": {"t_end": 400.0, "sample_dt": 1.0}, "ensemble": {"runs": 24}}});
    let id = submit(&base_b, &body).await;
    wait_until(&base_b, &id, |job| job["status"] == "running").await;
    let url = format!(
        "{}/api/jobs/{id}/stream",
        base_a.replacen("http://", "ws://", 1)
    );
    let received = receive(&url, 0, Some((&base_b, &id))).await;
    // A's mirror ends when the row does; B's memory follows the row a moment later.
    let job = wait_until(&base_b, &id, |job| job["status"] != "running").await;
    assert_eq!(job["status"], "completed", "{job}");
    assert_eq!(received.last["status"], "completed");
    assert_eq!(received.last["statistics"], job["statistics"]);
    assert!(!received.progress.is_empty(), "ensemble_progress frames");
    let done: Vec<u64> = received
        .progress
        .iter()
        .map(|p| p["done"].as_u64().unwrap())
        .collect();
    assert!(done.windows(2).all(|w| w[0] <= w[1]), "{done:?}");
    assert!(received.progress.iter().all(|p| p["runs"] == 24));
    assert_eq!(
        received.sample_frames, 0,
        "an ensemble has no samples of its own"
    );
}

/// A tune that runs on B, followed on A: A's stream sends its evaluations as B publishes
/// them, numbered without gap or repeat, and they add up to the final evaluations.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tune_on_another_replica_streams_its_evaluations() {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let folders = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let [(_a, base_a), (_b, base_b)] = two_replicas(&backend, &folders);
    let body = json!({"preset": "example1", "overrides": {
        "sim": {"t_end": 40.0, "sample_dt": 1.0}, "ensemble": {"runs": 4, "seed": 3},
        "tune": {"parameters": [{"path": "controller.lambda.0", "lo": 2.0, "hi": 12.0}],
                 "minimize": "output_index", "budget": 6, "seed": 5}}});
    let id = submit(&base_b, &body).await;
    wait_until(&base_b, &id, |job| job["status"] == "running").await;
    let url = format!(
        "{}/api/jobs/{id}/stream",
        base_a.replacen("http://", "ws://", 1)
    );
    let received = receive(&url, 0, Some((&base_b, &id))).await;
    let job = wait_until(&base_b, &id, |job| job["status"] != "running").await;
    assert_eq!(job["status"], "completed", "{job}");
    let evaluations = job["tune"]["evaluations"].as_array().unwrap();
    assert!(!received.tune.is_empty(), "tune_progress frames on A");
    let mut joined = Vec::new();
    for frame in &received.tune {
        assert_eq!(frame["from"], joined.len(), "no gap, no repeat: {frame}");
        joined.extend(frame["evaluations"].as_array().unwrap().iter().cloned());
    }
    assert_eq!(
        joined[..],
        evaluations[..joined.len()],
        "a prefix of the final ones"
    );
    assert_eq!(received.last["tune"], job["tune"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn delete_on_one_replica_cancels_a_job_running_or_queued_on_another() {
    let Some(backend) = Backend::postgres().await else {
        eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
        return;
    };
    let folders = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let [(_a, base_a), (b, base_b)] = two_replicas(&backend, &folders);
    // B has one worker: the first runs, the second waits in B's queue.
    let running = submit(&base_b, &long_job(20_000.0)).await;
    let queued = submit(&base_b, &long_job(20_000.0)).await;
    wait_until(&base_b, &running, |job| {
        job["status"] == "running" && job["progress"]["samples"].as_u64() > Some(0)
    })
    .await;
    let url = format!(
        "{}/api/jobs/{running}/stream",
        base_a.replacen("http://", "ws://", 1)
    );
    let seen = Arc::new(AtomicUsize::new(0));
    let follower = {
        let seen = Arc::clone(&seen);
        tokio::spawn(async move { receive_counting(&url, 0, None, &seen).await })
    };
    let counted = &seen;
    eventually(
        "the follower's first samples",
        Duration::from_secs(20),
        move || async move { (counted.load(Ordering::Acquire) > 0).then_some(()) },
    )
    .await;

    let client = reqwest::Client::new();
    // The queued one is cancelled on A, before it ever ran; the other runs on.
    let response = client
        .delete(format!("{base_a}/api/jobs/{queued}"))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    let answered: Value = response.json().await.unwrap();
    assert_eq!(answered["status"], "cancelled", "{answered}");
    assert!(answered["started_at"].is_null(), "{answered}");
    let on_b = get(&base_b, &format!("/api/jobs/{queued}")).await;
    assert_eq!(on_b["status"], "cancelled");
    let other = get(&base_b, &format!("/api/jobs/{running}")).await;
    assert_eq!(other["status"], "running", "{other}");

    let began = Instant::now();
    let response = client
        .delete(format!("{base_a}/api/jobs/{running}"))
        .send()
        .await
        .unwrap();
    let took = began.elapsed();
    assert_eq!(response.status(), 200);
    let answered: Value = response.json().await.unwrap();
    assert_eq!(answered["status"], "cancelled", "{answered}");
    // A answers from the database, which B writes before it shows the end in its own
    // memory: B says so too a moment later.
    let job_on_b = format!("/api/jobs/{running}");
    let on_b = eventually("B shows the cancellation", Duration::from_secs(10), || {
        let (base_b, job_on_b) = (&base_b, &job_on_b);
        async move {
            let job = get(base_b, job_on_b).await;
            (job["status"] == "cancelled").then_some(job)
        }
    })
    .await;
    let kept = on_b["progress"]["samples"].as_u64().unwrap();
    assert!(
        kept > 0 && kept < 20_001,
        "what was computed is kept: {on_b}"
    );
    assert!(on_b["runner"]
        .as_str()
        .unwrap()
        .ends_with(&format!(":{}", b.id())));
    // The follower on A ends with the cancellation and every kept sample.
    let followed = follower.await.unwrap();
    assert_eq!(followed.last["status"], "cancelled", "{}", followed.last);
    assert_eq!(followed.columns[0].len() as u64, kept);

    // B is free again: a new job runs there.
    let next = submit(&base_b, &long_job(100.0)).await;
    let done = wait_until(&base_b, &next, |job| job["status"] == "completed").await;
    assert!(done["runner"]
        .as_str()
        .unwrap()
        .ends_with(&format!(":{}", b.id())));
    // A job that has ended is answered as it is.
    let again: Value = client
        .delete(format!("{base_a}/api/jobs/{running}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(again["status"], "cancelled");
    eprintln!(
        "DELETE on A of a job running on B answered in {} ms",
        took.as_millis()
    );
}
