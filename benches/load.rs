//! A small load tool for a running `backstep serve` (not a criterion bench).
//!
//!   backstep serve --addr 127.0.0.1:8080 --data /tmp/load-data &
//!   cargo bench --bench load -- [URL] [--latency N] [--clients C] [--seconds S] [--cancel N]
//!                                  [--burst N]
//!
//! 1. Latency: N jobs one after another; for each, the time from sending `POST /api/jobs`
//!    to the first websocket frame (`hello`) and to the first `samples` frame.
//! 2. Throughput: C clients, each in a loop for S seconds: submit an `example1` job, follow
//!    its stream to the final frame. Reports jobs/s, how busy the workers were (sum of the
//!    runs' wall time over elapsed time and workers), failures and 503s. Every request has a
//!    timeout, so a hang shows as a failure, not as a stuck tool.
//! 3. Cancel latency: N long jobs, each cancelled once it runs; the time `DELETE` takes to
//!    answer with the job `cancelled`, for a job that records a sample every 0.01 s and for
//!    one that records a sample only at each end (the stepper's checks between samples).
//!    The integration tests check that a cancel stops the run; how fast is measured here.
//! 4. Burst (`--burst N`, issue 25): N default `example1` jobs posted at once, each followed
//!    to its final frame; jobs per second from the first POST to the last final frame,
//!    against the compute bound workers / (one run's time), one run's time being the median
//!    of 5 runs of the same preset in this process (release build), before and after the
//!    burst. The ratio is what submission, storage and streaming leave of the workers.
//!    `--burst N --latency 0 --cancel 0 --clients 0` runs it alone. On a shared machine the
//!    wall-clock ratio measures the other builds as much as the service; with
//!    `--server-pid PID` (the server's process) the tool also prints the server's CPU time
//!    during the burst (user + system, /proc/PID/stat) per job against one run's thread CPU
//!    time in this process: the share of the service's CPU that the runs take, which the
//!    load does not change; and, from the server's `/metrics`
//!    (`backstep_run_cpu_seconds_total`), its worker threads' CPU time in the runs against
//!    the server's CPU: the same split measured inside the one process; and one run's
//!    thread CPU time while as many runs as the server has workers go at once in this
//!    process (what a run costs when runs share the caches, as the workers' do). It also
//!    prints where the machine's cores went during the burst (/proc/stat: the server, this
//!    tool's own process, which follows every stream on the same cores, anything else) and
//!    the jobs per second against the compute bound of the cores the client left to the
//!    service (min(workers, cores - the client's share) / one run), and the server's CPU a
//!    job by kind of thread (workers, runtime, SQLite's connection threads). `--format json` follows
//!    the streams in JSON `samples` frames instead of binary ones (`format=binary`, what the
//!    dashboard asks for: the default).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;

struct Options {
    /// `cargo bench` passes `--bench`; `cargo test --all-targets` does not, and then the
    /// tool does nothing (there is no server to load).
    bench: bool,
    base: String,
    latency_jobs: usize,
    clients: usize,
    seconds: f64,
    cancels: usize,
    burst: usize,
    server_pid: Option<u32>,
    /// Binary sample frames (the dashboard's), or JSON ones.
    binary: bool,
}

fn options() -> Options {
    let mut options = Options {
        bench: false,
        base: "http://127.0.0.1:8080".into(),
        latency_jobs: 200,
        clients: 50,
        seconds: 20.0,
        cancels: 20,
        burst: 0,
        server_pid: None,
        binary: true,
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = || args.next().expect("a value after the option");
        match arg.as_str() {
            "--latency" => options.latency_jobs = value().parse().expect("a count"),
            "--clients" => options.clients = value().parse().expect("a count"),
            "--seconds" => options.seconds = value().parse().expect("seconds"),
            "--cancel" => options.cancels = value().parse().expect("a count"),
            "--burst" => options.burst = value().parse().expect("a count"),
            "--server-pid" => options.server_pid = Some(value().parse().expect("a pid")),
            "--format" => {
                options.binary = match value().as_str() {
                    "binary" => true,
                    "json" => false,
                    other => panic!("--format binary or json, not {other}"),
                }
            }
            "--bench" => options.bench = true,
            url if url.starts_with("http") => options.base = url.trim_end_matches('/').into(),
            other => panic!("unknown argument {other}"),
        }
    }
    options
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (p * (sorted.len() - 1) as f64).round() as usize;
    sorted[rank]
}

fn describe(label: &str, values: &mut [f64]) {
    values.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "{label}: n = {}, p50 = {:.2} ms, p90 = {:.2} ms, p99 = {:.2} ms, max = {:.2} ms",
        values.len(),
        percentile(values, 0.5),
        percentile(values, 0.9),
        percentile(values, 0.99),
        values.last().copied().unwrap_or(f64::NAN)
    );
}

/// What following one job produced.
struct Followed {
    to_hello_ms: f64,
    to_samples_ms: Option<f64>,
    samples: u64,
    wall_ms: f64,
}

#[derive(Debug)]
enum Failure {
    QueueFull,
    Other(String),
}

const TIMEOUT: Duration = Duration::from_secs(60);

/// Submits example1 and follows its stream to the final frame.
async fn submit_and_follow(
    client: &reqwest::Client,
    base: &str,
    binary: bool,
) -> Result<Followed, Failure> {
    let started = Instant::now();
    let response = client
        .post(format!("{base}/api/jobs"))
        .json(&json!({"preset": "example1"}))
        .timeout(TIMEOUT)
        .send()
        .await
        .map_err(|e| Failure::Other(format!("POST: {e}")))?;
    if response.status() == 503 {
        return Err(Failure::QueueFull);
    }
    if response.status() != 202 {
        return Err(Failure::Other(format!(
            "POST answered {}",
            response.status()
        )));
    }
    let job: Value = response
        .json()
        .await
        .map_err(|e| Failure::Other(format!("POST body: {e}")))?;
    let id = job["id"].as_str().ok_or(Failure::Other("no id".into()))?;
    let format = if binary { "?format=binary" } else { "" };
    let url = format!(
        "{}/api/jobs/{id}/stream{format}",
        base.replacen("http", "ws", 1)
    );
    let (mut socket, _) = tokio::time::timeout(TIMEOUT, tokio_tungstenite::connect_async(url))
        .await
        .map_err(|_| Failure::Other("websocket connect timed out".into()))?
        .map_err(|e| Failure::Other(format!("websocket: {e}")))?;
    let mut followed = Followed {
        to_hello_ms: f64::NAN,
        to_samples_ms: None,
        samples: 0,
        wall_ms: 0.0,
    };
    loop {
        let message = tokio::time::timeout(TIMEOUT, socket.next())
            .await
            .map_err(|_| Failure::Other("no frame for 60 s".into()))?
            .ok_or(Failure::Other("closed before the final frame".into()))?
            .map_err(|e| Failure::Other(format!("websocket: {e}")))?;
        let text = match message {
            Message::Text(text) => text,
            Message::Binary(frame) => {
                // `BSS1`, start, count, columns (docs/wire.md).
                followed
                    .to_samples_ms
                    .get_or_insert(started.elapsed().as_secs_f64() * 1e3);
                let count = frame
                    .get(8..12)
                    .ok_or(Failure::Other("short frame".into()))?;
                followed.samples += u64::from(u32::from_le_bytes(count.try_into().unwrap()));
                continue;
            }
            _ => continue,
        };
        let frame: Value =
            serde_json::from_str(&text).map_err(|e| Failure::Other(format!("frame: {e}")))?;
        let elapsed = started.elapsed().as_secs_f64() * 1e3;
        match frame["type"].as_str() {
            Some("hello") => followed.to_hello_ms = elapsed,
            Some("samples") => {
                followed.to_samples_ms.get_or_insert(elapsed);
                followed.samples += frame["columns"]["t"].as_array().map_or(0, Vec::len) as u64;
            }
            Some("final") => {
                if frame["status"] != "completed" {
                    return Err(Failure::Other(format!("status {}", frame["status"])));
                }
                followed.wall_ms = frame["summary"]["wall_ms"].as_f64().unwrap_or(0.0);
                return Ok(followed);
            }
            _ => {}
        }
    }
}

/// Submits `body`, waits until it runs, and times the `DELETE` that cancels it [ms].
async fn cancel_latency(client: &reqwest::Client, base: &str, body: &Value) -> Result<f64, String> {
    let job: Value = client
        .post(format!("{base}/api/jobs"))
        .json(body)
        .timeout(TIMEOUT)
        .send()
        .await
        .map_err(|e| format!("POST: {e}"))?
        .json()
        .await
        .map_err(|e| format!("POST body: {e}"))?;
    let id = job["id"].as_str().ok_or("no id")?.to_string();
    let url = format!("{base}/api/jobs/{id}");
    let deadline = Instant::now() + TIMEOUT;
    loop {
        let now: Value = client
            .get(&url)
            .send()
            .await
            .map_err(|e| format!("GET: {e}"))?
            .json()
            .await
            .map_err(|e| format!("GET body: {e}"))?;
        if now["status"] == "running" {
            break;
        }
        if Instant::now() > deadline {
            return Err(format!("never running: {}", now["status"]));
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let asked = Instant::now();
    let cancelled: Value = client
        .delete(&url)
        .timeout(TIMEOUT)
        .send()
        .await
        .map_err(|e| format!("DELETE: {e}"))?
        .json()
        .await
        .map_err(|e| format!("DELETE body: {e}"))?;
    let took = asked.elapsed().as_secs_f64() * 1e3;
    if cancelled["status"] != "cancelled" {
        return Err(format!("status {} after DELETE", cancelled["status"]));
    }
    Ok(took)
}

async fn cancel_latencies(client: &reqwest::Client, base: &str, count: usize) {
    let dense = json!({"preset": "example1", "overrides": {"sim": {"t_end": 10000.0, "sample_dt": 0.05},
                       "noise": {"intensity": 0.0}}});
    let sparse = json!({"preset": "example1", "overrides": {"sim": {"t_end": 5000.0, "sample_dt": 5000.0},
                        "noise": {"intensity": 0.0}}});
    for (label, body) in [
        (
            "DELETE of a running job -> cancelled (samples every 0.05 s)",
            dense,
        ),
        (
            "DELETE of a running job -> cancelled (one sample at each end)",
            sparse,
        ),
    ] {
        let mut times = Vec::new();
        for _ in 0..count {
            match cancel_latency(client, base, &body).await {
                Ok(ms) => times.push(ms),
                Err(reason) => println!("cancel failed: {reason}"),
            }
        }
        describe(label, &mut times);
    }
}

/// This thread's CPU time [s].
fn thread_cpu() -> f64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid timespec for the call to write.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut now) };
    assert_eq!(status, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    now.tv_sec as f64 + now.tv_nsec as f64 * 1e-9
}

/// The user + system CPU time of process `pid` [s], from /proc/PID/stat.
fn process_cpu(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("the server's stat");
    // The fields after the command's closing parenthesis; utime and stime are 14 and 15.
    let rest = &stat[stat.rfind(')').expect("a stat line") + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    // SAFETY: sysconf has no preconditions.
    ticks / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

/// The user + system CPU time of each kind of thread of process `pid` so far [s], from
/// /proc/PID/task/*/stat, by thread name: the workers (`backstep-worker-N`), the runtime
/// (`backstep-http`: HTTP, websockets, validation, the store's async side), SQLite's
/// connection threads (`sqlx-sqlite-worker-N`, the kernel truncates the name) and the rest.
fn threads_cpu(pid: u32) -> std::collections::BTreeMap<&'static str, f64> {
    let mut by_kind = std::collections::BTreeMap::new();
    // SAFETY: sysconf has no preconditions.
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return by_kind;
    };
    for task in tasks.flatten() {
        let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else {
            continue;
        };
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = &stat[open + 1..close];
        let kind = if name.starts_with("backstep-worker") {
            "workers"
        } else if name.starts_with("backstep-http") {
            "runtime"
        } else if name.starts_with("sqlx-sqlite") {
            "SQLite"
        } else {
            "other"
        };
        let fields: Vec<&str> = stat[close + 2..].split_whitespace().collect();
        let ticks =
            fields[11].parse::<f64>().unwrap_or(0.0) + fields[12].parse::<f64>().unwrap_or(0.0);
        *by_kind.entry(kind).or_insert(0.0) += ticks / tick;
    }
    by_kind
}

/// The machine's busy and total CPU time so far, over every core [s] (the first line of
/// /proc/stat; idle and iowait count as not busy).
fn machine_cpu() -> (f64, f64) {
    let stat = std::fs::read_to_string("/proc/stat").expect("/proc/stat");
    let ticks: Vec<f64> = stat
        .lines()
        .next()
        .expect("the cpu line")
        .split_whitespace()
        .skip(1)
        .map(|field| field.parse().expect("a tick count"))
        .collect();
    let total: f64 = ticks.iter().take(8).sum();
    let idle = ticks[3] + ticks[4];
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    ((total - idle) / hz, total / hz)
}

/// The server's `backstep_run_cpu_seconds_total` (its worker threads' CPU time in runs)
/// [s]; None from a server that does not count it.
async fn server_run_cpu(client: &reqwest::Client, base: &str) -> Option<f64> {
    server_counter(client, base, "backstep_run_cpu_seconds_total").await
}

/// The server's counter `name` from `/metrics`; None from a server that does not count it.
async fn server_counter(client: &reqwest::Client, base: &str, name: &str) -> Option<f64> {
    let text = client
        .get(format!("{base}/metrics"))
        .timeout(TIMEOUT)
        .send()
        .await
        .ok()?
        .text()
        .await
        .ok()?;
    text.lines()
        .find_map(|line| line.strip_prefix(name)?.strip_prefix(' '))
        .and_then(|value| value.trim().parse().ok())
}

/// The median wall and thread CPU time of 5 in-process runs of the default `example1`
/// preset [s].
fn single_run_seconds() -> (f64, f64) {
    let document = backstep::sim::presets::preset("example1").expect("the preset");
    let input = backstep::sim::parse_document(&document).expect("the preset parses");
    let spec = backstep::sim::validate(input, &backstep::sim::Limits::default())
        .expect("the preset validates");
    let (mut walls, mut cpus): (Vec<f64>, Vec<f64>) = (0..5)
        .map(|_| {
            let (started, cpu) = (Instant::now(), thread_cpu());
            let mut recorder = backstep::sim::Recorder::default();
            backstep::sim::simulate(&spec, &mut recorder);
            std::hint::black_box(&recorder);
            (started.elapsed().as_secs_f64(), thread_cpu() - cpu)
        })
        .unzip();
    walls.sort_by(|a, b| a.partial_cmp(b).unwrap());
    cpus.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (walls[2], cpus[2])
}

/// The median thread CPU time [s] of one run of the default `example1` preset while
/// `threads` such runs go at once (3 each), as the server's workers run them: what one run
/// costs when the runs share the machine's caches and memory.
fn concurrent_run_cpu(threads: usize) -> f64 {
    let mut cpus: Vec<f64> = std::thread::scope(|scope| {
        let runs: Vec<_> = (0..threads.max(1))
            .map(|_| {
                scope.spawn(|| {
                    let document = backstep::sim::presets::preset("example1").expect("preset");
                    let input = backstep::sim::parse_document(&document).expect("it parses");
                    let spec = backstep::sim::validate(input, &backstep::sim::Limits::default())
                        .expect("it validates");
                    (0..3)
                        .map(|_| {
                            let cpu = thread_cpu();
                            let mut recorder = backstep::sim::Recorder::default();
                            backstep::sim::simulate(&spec, &mut recorder);
                            std::hint::black_box(&recorder);
                            thread_cpu() - cpu
                        })
                        .collect::<Vec<f64>>()
                })
            })
            .collect();
        runs.into_iter()
            .flat_map(|run| run.join().expect("a run thread"))
            .collect()
    });
    cpus.sort_by(|a, b| a.partial_cmp(b).unwrap());
    cpus[cpus.len() / 2]
}

/// The server's counter of its workers' waits for the store.
const STORE_WAIT: &str = "backstep_worker_store_wait_seconds_total";

/// Point 4 of the header: `count` jobs at once against the compute bound.
async fn burst(
    client: &reqwest::Client,
    base: &str,
    count: usize,
    workers: f64,
    server_pid: Option<u32>,
    binary: bool,
) {
    let (before, cpu_before) = tokio::task::spawn_blocking(single_run_seconds)
        .await
        .expect("the single runs");
    let server_cpu = server_pid.map(process_cpu);
    let threads_before = server_pid.map(threads_cpu);
    let run_cpu = server_run_cpu(client, base).await;
    let waits = server_counter(client, base, STORE_WAIT).await;
    let (own_cpu, machine) = (process_cpu(std::process::id()), machine_cpu());
    let started = Instant::now();
    let tasks: Vec<_> = (0..count)
        .map(|_| {
            let (client, base) = (client.clone(), base.to_string());
            tokio::spawn(async move { submit_and_follow(&client, &base, binary).await })
        })
        .collect();
    let (mut completed, mut failed) = (0usize, 0usize);
    for task in tasks {
        match task.await.expect("a burst task") {
            Ok(_) => completed += 1,
            Err(failure) => {
                failed += 1;
                eprintln!("burst job failed: {failure:?}");
            }
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    let own_cpu = process_cpu(std::process::id()) - own_cpu;
    let machine = {
        let now = machine_cpu();
        (now.0 - machine.0, now.1 - machine.1)
    };
    let server_cpu = server_pid
        .zip(server_cpu)
        .map(|(pid, was)| process_cpu(pid) - was);
    let threads_during = server_pid.zip(threads_before).map(|(pid, was)| {
        let mut now = threads_cpu(pid);
        for (kind, cpu) in now.iter_mut() {
            *cpu -= was.get(kind).copied().unwrap_or(0.0);
        }
        now
    });
    let run_cpu = match (run_cpu, server_run_cpu(client, base).await) {
        (Some(was), Some(now)) => Some(now - was),
        _ => None,
    };
    let waits = match (waits, server_counter(client, base, STORE_WAIT).await) {
        (Some(was), Some(now)) => Some(now - was),
        _ => None,
    };
    let (after, cpu_after) = tokio::task::spawn_blocking(single_run_seconds)
        .await
        .expect("the single runs");
    let threads = workers as usize;
    let concurrent = tokio::task::spawn_blocking(move || concurrent_run_cpu(threads))
        .await
        .expect("the concurrent runs");
    let rate = completed as f64 / elapsed;
    let (fast, slow) = (before.min(after), before.max(after));
    println!(
        "burst of {count} example1 jobs ({} sample frames): {completed} completed, {failed} failed in {elapsed:.2} s \
         ({rate:.2} jobs/s); one run {:.1} ms before, {:.1} ms after (in process)",
        if binary { "binary" } else { "JSON" },
        before * 1e3,
        after * 1e3
    );
    println!(
        "jobs/s against the compute bound ({workers} workers / one run): {:.0}% \
         (between {:.0}% and {:.0}% for the run times before and after)",
        100.0 * rate * (before + after) / 2.0 / workers,
        100.0 * rate * fast / workers,
        100.0 * rate * slow / workers
    );
    // Where the machine's cores went during the burst: the server, this tool's client
    // (posting, following every stream, its sockets' kernel time), anything else, idle.
    let cores = machine.1 / elapsed;
    let client_cores = own_cpu / elapsed;
    println!(
        "the machine's {cores:.2} cores in the burst: busy {:.0}% (the server {}, this client \
         {:.0}%, anything else {})",
        100.0 * machine.0 / machine.1,
        server_cpu.map_or("unknown".into(), |cpu| format!(
            "{:.0}%",
            100.0 * cpu / machine.1
        )),
        100.0 * own_cpu / machine.1,
        server_cpu.map_or("unknown".into(), |cpu| format!(
            "{:.0}%",
            100.0 * (machine.0 - cpu - own_cpu).max(0.0) / machine.1
        )),
    );
    let left = workers.min(cores - client_cores);
    println!(
        "jobs/s against the compute bound of the cores this client left to the service \
         ({left:.2} = min(workers, cores - the client's {client_cores:.2}) / one run): {:.0}%",
        100.0 * rate * (before + after) / 2.0 / left
    );
    if let Some(cpu) = server_cpu {
        let per_job = cpu / completed.max(1) as f64;
        let run = (cpu_before + cpu_after) / 2.0;
        println!(
            "server CPU {cpu:.2} s for the burst, {:.1} ms a job; one run's thread CPU time \
             {:.1} ms before, {:.1} ms after: the runs take {:.0}% of the service's CPU",
            per_job * 1e3,
            cpu_before * 1e3,
            cpu_after * 1e3,
            100.0 * run / per_job
        );
        println!(
            "one run's thread CPU time while {workers} run at once (as the workers do): \
             {:.1} ms; against it the runs take {:.0}% of the service's CPU",
            concurrent * 1e3,
            100.0 * concurrent / per_job
        );
        if let Some(threads) = &threads_during {
            // A thread that started and ended within the burst (a blocking thread) is not
            // in either reading: the kinds may sum to less than the process.
            let split: Vec<String> = threads
                .iter()
                .map(|(kind, cpu)| format!("{kind} {:.2}", cpu / completed.max(1) as f64 * 1e3))
                .collect();
            println!(
                "the server's CPU a job by thread [ms]: {}",
                split.join(", ")
            );
        }
        if let Some(waits) = waits {
            println!(
                "the workers' waits for the store: {:.2} ms a job, {:.1}% of the workers' \
                 wall time in the burst",
                waits / completed.max(1) as f64 * 1e3,
                100.0 * waits / (workers * elapsed)
            );
        }
        if let Some(runs) = run_cpu {
            // Both in the server's process, under the same load: the split that the load
            // changes least.
            println!(
                "inside the server, the runs' thread CPU time {:.1} ms a job: {:.0}% of the \
                 server's CPU; the rest, {:.1} ms a job, is submission, storage and streaming",
                runs / completed.max(1) as f64 * 1e3,
                100.0 * runs / cpu,
                (cpu - runs) / completed.max(1) as f64 * 1e3
            );
            // The bound from what a run cost in the burst itself (its worker's thread CPU
            // time there), not from a run in this process: the share of the workers' wall
            // time that went to runs, which the in-process run's swings do not move.
            println!(
                "jobs/s against the compute bound of the runs' own CPU time in the server \
                 ({workers} workers / {:.1} ms): {:.0}%",
                runs / completed.max(1) as f64 * 1e3,
                100.0 * rate * (runs / completed.max(1) as f64) / workers
            );
        }
    }
}

#[tokio::main]
async fn main() {
    let options = options();
    if !options.bench {
        println!("load: a tool for a running server; run it with `cargo bench --bench load`");
        return;
    }
    let client = reqwest::Client::new();
    let health: Value = client
        .get(format!("{}/api/health", options.base))
        .send()
        .await
        .expect("the server answers /api/health")
        .json()
        .await
        .expect("health JSON");
    let workers = health["workers"].as_u64().unwrap_or(1) as f64;
    println!("server {} with {workers} workers", options.base);

    let mut to_hello = Vec::new();
    let mut to_samples = Vec::new();
    for _ in 0..options.latency_jobs {
        match submit_and_follow(&client, &options.base, options.binary).await {
            Ok(followed) => {
                to_hello.push(followed.to_hello_ms);
                to_samples.extend(followed.to_samples_ms);
                assert_eq!(followed.samples, 5001, "every sample of example1");
            }
            Err(failure) => println!("latency job failed: {failure:?}"),
        }
    }
    if options.latency_jobs > 0 {
        describe("POST -> first websocket frame (hello)", &mut to_hello);
        describe("POST -> first samples frame", &mut to_samples);
    }

    if options.cancels > 0 {
        cancel_latencies(&client, &options.base, options.cancels).await;
    }
    if options.burst > 0 {
        burst(
            &client,
            &options.base,
            options.burst,
            workers,
            options.server_pid,
            options.binary,
        )
        .await;
    }
    if options.clients == 0 {
        return;
    }
    let done = Arc::new(AtomicU64::new(0));
    let queue_full = Arc::new(AtomicU64::new(0));
    let failed = Arc::new(AtomicU64::new(0));
    let deadline = Instant::now() + Duration::from_secs_f64(options.seconds);
    let started = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..options.clients {
        let (client, base) = (client.clone(), options.base.clone());
        let binary = options.binary;
        let (done, queue_full, failed) = (done.clone(), queue_full.clone(), failed.clone());
        tasks.push(tokio::spawn(async move {
            let mut per_job = Vec::new();
            let mut wall = 0.0;
            while Instant::now() < deadline {
                let began = Instant::now();
                match submit_and_follow(&client, &base, binary).await {
                    Ok(followed) => {
                        done.fetch_add(1, Ordering::Relaxed);
                        wall += followed.wall_ms;
                        per_job.push(began.elapsed().as_secs_f64() * 1e3);
                    }
                    Err(Failure::QueueFull) => {
                        queue_full.fetch_add(1, Ordering::Relaxed);
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                    Err(Failure::Other(reason)) => {
                        failed.fetch_add(1, Ordering::Relaxed);
                        eprintln!("job failed: {reason}");
                    }
                }
            }
            (per_job, wall)
        }));
    }
    let mut per_job = Vec::new();
    let mut wall_ms = 0.0;
    for task in tasks {
        let (times, wall) = task.await.expect("a client task");
        per_job.extend(times);
        wall_ms += wall;
    }
    let elapsed = started.elapsed().as_secs_f64();
    let jobs = done.load(Ordering::Relaxed);
    println!(
        "{} clients for {elapsed:.1} s: {jobs} jobs completed ({:.1} jobs/s, {:.0} samples/s \
         streamed), {} failed, {} answered 503",
        options.clients,
        jobs as f64 / elapsed,
        jobs as f64 * 5001.0 / elapsed,
        failed.load(Ordering::Relaxed),
        queue_full.load(Ordering::Relaxed)
    );
    println!(
        "worker utilisation: {:.0}% (sum of run wall times / (elapsed x {workers} workers))",
        100.0 * wall_ms / 1e3 / (elapsed * workers)
    );
    describe("submit -> final frame, under load", &mut per_job);
}
