//! Counters of the job service and their Prometheus text exposition (format 0.0.4).

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

use super::status::JobStatus;

/// Upper bounds [s] of the run-duration histogram buckets.
const DURATION_BUCKETS: [f64; 12] = [
    0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 60.0,
];

#[derive(Debug, Default)]
struct Histogram {
    /// Counts per bucket (not cumulative), plus one for +Inf.
    counts: [u64; DURATION_BUCKETS.len() + 1],
    sum: f64,
}

/// What the service counts.
#[derive(Debug, Default)]
pub struct Metrics {
    submitted: AtomicU64,
    rejected_queue_full: AtomicU64,
    finished: Mutex<BTreeMap<&'static str, u64>>,
    durations: Mutex<Histogram>,
    steps: AtomicU64,
    samples: AtomicU64,
    /// The worker threads' CPU time in runs [ns].
    run_cpu_ns: AtomicU64,
    /// The worker threads' wall time waiting for the store [ns].
    store_wait_ns: AtomicU64,
    running: AtomicUsize,
    member_runs: AtomicUsize,
    member_runs_stopped: AtomicU64,
    refused: Mutex<BTreeMap<&'static str, u64>>,
    deleted: AtomicU64,
}

/// A gauge read when the metrics are rendered.
#[derive(Debug, Clone, Default)]
pub struct Gauges {
    pub jobs_by_status: Vec<(String, u64)>,
    pub queue_depth: usize,
    pub queue_capacity: usize,
    pub workers: usize,
    /// Finished trajectories, and mirrors of jobs running on other replicas, in memory for
    /// their readers (one copy per job).
    pub trajectories_held: usize,
    /// Validations holding a place among `--validators` (their client may have left).
    pub validations_running: usize,
    /// `--validators`.
    pub validators: usize,
}

impl Metrics {
    pub fn submitted(&self) {
        self.submitted.fetch_add(1, Ordering::Relaxed);
    }

    /// Jobs deleted (one by one, or by gc).
    pub fn deleted(&self, jobs: u64) {
        self.deleted.fetch_add(jobs, Ordering::Relaxed);
    }

    pub fn rejected_queue_full(&self) {
        self.rejected_queue_full.fetch_add(1, Ordering::Relaxed);
    }

    pub fn run_started(&self) {
        self.running.fetch_add(1, Ordering::Relaxed);
    }

    pub fn run_ended(&self) {
        self.running.fetch_sub(1, Ordering::Relaxed);
    }

    pub fn member_run_started(&self) {
        self.member_runs.fetch_add(1, Ordering::Relaxed);
    }

    /// A member re-run ended; `stopped` when its client went away before the end.
    pub fn member_run_ended(&self, stopped: bool) {
        self.member_runs.fetch_sub(1, Ordering::Relaxed);
        if stopped {
            self.member_runs_stopped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Member re-runs computing now.
    pub fn member_runs(&self) -> usize {
        self.member_runs.load(Ordering::Relaxed)
    }

    /// A request refused by a bound of the service (`reason`: `disk`, `cost`, `readers`,
    /// `connections`).
    pub fn refused(&self, reason: &'static str) {
        *self
            .refused
            .lock()
            .expect("metrics lock")
            .entry(reason)
            .or_default() += 1;
    }

    pub fn running(&self) -> usize {
        self.running.load(Ordering::Relaxed)
    }

    /// Counts `seconds` of a worker thread's CPU time spent in a run.
    pub fn run_cpu(&self, seconds: f64) {
        self.run_cpu_ns
            .fetch_add((seconds.max(0.0) * 1e9) as u64, Ordering::Relaxed);
    }

    /// Counts `seconds` a worker thread waited for the store (a run's start to be stored,
    /// the end of its previous run).
    pub fn store_wait(&self, seconds: f64) {
        self.store_wait_ns
            .fetch_add((seconds.max(0.0) * 1e9) as u64, Ordering::Relaxed);
    }

    /// Records a run that ended: its status, wall time [s], steps and samples.
    pub fn finished(&self, status: JobStatus, seconds: Option<f64>, steps: u64, samples: u64) {
        *self
            .finished
            .lock()
            .expect("metrics lock")
            .entry(status.as_str())
            .or_default() += 1;
        self.steps.fetch_add(steps, Ordering::Relaxed);
        self.samples.fetch_add(samples, Ordering::Relaxed);
        if let Some(seconds) = seconds {
            let mut histogram = self.durations.lock().expect("metrics lock");
            let bucket = DURATION_BUCKETS
                .iter()
                .position(|&bound| seconds <= bound)
                .unwrap_or(DURATION_BUCKETS.len());
            histogram.counts[bucket] += 1;
            histogram.sum += seconds;
        }
    }

    /// The Prometheus text exposition.
    pub fn render(&self, gauges: &Gauges) -> String {
        let mut out = String::new();
        let mut family = |name: &str, kind: &str, help: &str| {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} {kind}");
        };
        family("backstep_jobs", "gauge", "Jobs in the database by status.");
        let mut text = String::new();
        for (status, count) in &gauges.jobs_by_status {
            let _ = writeln!(text, "backstep_jobs{{status=\"{status}\"}} {count}");
        }
        out.push_str(&text);
        let line = |out: &mut String, name: &str, kind: &str, help: &str, value: String| {
            let _ = writeln!(
                out,
                "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {value}"
            );
        };
        line(
            &mut out,
            "backstep_queue_depth",
            "gauge",
            "Jobs waiting for a worker.",
            gauges.queue_depth.to_string(),
        );
        line(
            &mut out,
            "backstep_queue_capacity",
            "gauge",
            "Jobs the queue holds before it answers 503.",
            gauges.queue_capacity.to_string(),
        );
        line(
            &mut out,
            "backstep_workers",
            "gauge",
            "Worker threads that run simulations.",
            gauges.workers.to_string(),
        );
        line(
            &mut out,
            "backstep_jobs_running",
            "gauge",
            "Jobs running now.",
            self.running().to_string(),
        );
        line(
            &mut out,
            "backstep_jobs_submitted_total",
            "counter",
            "Jobs accepted since start.",
            self.submitted.load(Ordering::Relaxed).to_string(),
        );
        line(
            &mut out,
            "backstep_jobs_deleted_total",
            "counter",
            "Jobs deleted since start, one by one or by gc.",
            self.deleted.load(Ordering::Relaxed).to_string(),
        );
        line(
            &mut out,
            "backstep_jobs_rejected_queue_full_total",
            "counter",
            "Submissions answered 503 because the queue was full.",
            self.rejected_queue_full.load(Ordering::Relaxed).to_string(),
        );
        line(
            &mut out,
            "backstep_simulated_steps_total",
            "counter",
            "Time steps simulated since start.",
            self.steps.load(Ordering::Relaxed).to_string(),
        );
        line(
            &mut out,
            "backstep_run_cpu_seconds_total",
            "counter",
            "CPU time of the worker threads in their runs since start (a study's members on other threads not counted): against the process's CPU time, the share that goes to simulating.",
            format!("{:.6}", self.run_cpu_ns.load(Ordering::Relaxed) as f64 * 1e-9),
        );
        line(
            &mut out,
            "backstep_worker_store_wait_seconds_total",
            "counter",
            "Wall time the worker threads spent waiting for the store since start (a run's start to be stored, the end of their previous run): time a worker's core may stand idle; against the workers' wall time, how much the database holds them back.",
            format!("{:.6}", self.store_wait_ns.load(Ordering::Relaxed) as f64 * 1e-9),
        );
        line(
            &mut out,
            "backstep_samples_recorded_total",
            "counter",
            "Trajectory samples recorded since start.",
            self.samples.load(Ordering::Relaxed).to_string(),
        );
        line(
            &mut out,
            "backstep_trajectories_held",
            "gauge",
            "Finished trajectories, and mirrors of jobs running on other replicas, in memory for their readers, one shared copy per job.",
            gauges.trajectories_held.to_string(),
        );
        line(
            &mut out,
            "backstep_validations_running",
            "gauge",
            "Validations holding one of the --validators places, also those whose client left.",
            gauges.validations_running.to_string(),
        );
        line(
            &mut out,
            "backstep_validators",
            "gauge",
            "Validations that may run at once (--validators).",
            gauges.validators.to_string(),
        );
        line(
            &mut out,
            "backstep_member_runs_running",
            "gauge",
            "Ensemble members being re-run alone for a trajectory request.",
            self.member_runs().to_string(),
        );
        line(
            &mut out,
            "backstep_member_runs_stopped_total",
            "counter",
            "Member re-runs stopped because their client went away.",
            self.member_runs_stopped.load(Ordering::Relaxed).to_string(),
        );
        let _ = writeln!(
            out,
            "# HELP backstep_refused_total Requests refused by a bound of the service, by bound.\n\
             # TYPE backstep_refused_total counter"
        );
        for (reason, count) in self.refused.lock().expect("metrics lock").iter() {
            let _ = writeln!(out, "backstep_refused_total{{bound=\"{reason}\"}} {count}");
        }
        let _ = writeln!(
            out,
            "# HELP backstep_jobs_finished_total Jobs that ended since start, by status.\n\
             # TYPE backstep_jobs_finished_total counter"
        );
        for (status, count) in self.finished.lock().expect("metrics lock").iter() {
            let _ = writeln!(
                out,
                "backstep_jobs_finished_total{{status=\"{status}\"}} {count}"
            );
        }
        let histogram = self.durations.lock().expect("metrics lock");
        let _ = writeln!(
            out,
            "# HELP backstep_run_duration_seconds Wall time of finished runs.\n\
             # TYPE backstep_run_duration_seconds histogram"
        );
        let mut cumulative = 0;
        for (bound, count) in DURATION_BUCKETS.iter().zip(histogram.counts.iter()) {
            cumulative += count;
            let _ = writeln!(
                out,
                "backstep_run_duration_seconds_bucket{{le=\"{bound}\"}} {cumulative}"
            );
        }
        cumulative += histogram.counts[DURATION_BUCKETS.len()];
        let _ = writeln!(
            out,
            "backstep_run_duration_seconds_bucket{{le=\"+Inf\"}} {cumulative}\n\
             backstep_run_duration_seconds_sum {}\n\
             backstep_run_duration_seconds_count {cumulative}",
            histogram.sum
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::jobs::JobStatus as Status;

    #[test]
    fn histogram_buckets_are_cumulative() {
        let metrics = Metrics::default();
        metrics.finished(Status::Completed, Some(0.003), 10, 2);
        metrics.finished(Status::Completed, Some(0.3), 10, 2);
        metrics.finished(Status::Cancelled, Some(100.0), 5, 1);
        let text = metrics.render(&Gauges::default());
        assert!(text.contains("backstep_run_duration_seconds_bucket{le=\"0.005\"} 1\n"));
        assert!(text.contains("backstep_run_duration_seconds_bucket{le=\"0.5\"} 2\n"));
        assert!(text.contains("backstep_run_duration_seconds_bucket{le=\"60\"} 2\n"));
        assert!(text.contains("backstep_run_duration_seconds_bucket{le=\"+Inf\"} 3\n"));
        assert!(text.contains("backstep_run_duration_seconds_count 3\n"));
        assert!(text.contains("backstep_simulated_steps_total 25\n"));
        assert!(text.contains("backstep_jobs_finished_total{status=\"completed\"} 2\n"));
    }
}
