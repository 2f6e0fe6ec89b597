//! The worker threads: each takes a job from the queue and runs it, claim -> execute ->
//! persist; the runs never on the async runtime, the end's store call on it (beside the
//! worker's next run); the end of a run is stored before its readers learn of it.

use std::panic::AssertUnwindSafe;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use uuid::Uuid;

use super::live::{LiveJob, STOP_INTERRUPT, STOP_NONE};
use super::model::RunResult;
use super::now_ms;
use super::{chunks, relay, store, sweep, Inner, JobStatus};
use crate::sim::{self, Flow, Observer, Spec, Summary};
use crate::study::convergence::Convergence;
use crate::study::{self, Statistics};

/// Samples are published to readers in batches of at most this many (a websocket frame's
/// worth, `http::stream::MAX_BATCH`: each publication wakes the readers and costs each a
/// frame)...
const FLUSH_SAMPLES: usize = 1000;
/// ...or at least this often, whichever comes first. The first sample goes at once.
const FLUSH_INTERVAL: Duration = Duration::from_millis(4);

/// Feeds the samples of a run into its job's shared buffer and stops the run on request.
struct BufferObserver<'a> {
    job: &'a LiveJob,
    pending: Vec<Vec<f64>>,
    last_flush: Instant,
    published: bool,
}

impl BufferObserver<'_> {
    fn flush(&mut self) {
        self.job.samples.append(&mut self.pending);
        self.last_flush = Instant::now();
        self.published = true;
    }
}

impl Observer for BufferObserver<'_> {
    fn sample(&mut self, sample: &[f64]) -> Flow {
        if self.pending.is_empty() {
            self.pending = vec![Vec::with_capacity(FLUSH_SAMPLES); sample.len()];
        }
        for (column, &value) in self.pending.iter_mut().zip(sample) {
            column.push(value);
        }
        if !self.published
            || self.pending[0].len() >= FLUSH_SAMPLES
            || self.last_flush.elapsed() >= FLUSH_INTERVAL
        {
            self.flush();
        }
        self.check()
    }

    fn check(&mut self) -> Flow {
        if self.job.stop.load(Ordering::Relaxed) == STOP_NONE {
            Flow::Continue
        } else {
            Flow::Stop
        }
    }
}

fn execute(inner: &Inner, job: &LiveJob, spec: &Spec, threads: usize) -> RunResult {
    let holder = chunks::Holder::new(inner, job, threads);
    if spec.is_design() {
        if spec.input.tune.is_none() {
            return chunks::sweep(&holder, spec);
        }
        // Tuning is sequential: it runs whole here.
        let (status, design) = sweep::tune_run(job, spec, threads, &inner.config.limits);
        return RunResult {
            status,
            design: Some(design),
            ..RunResult::empty()
        };
    }
    if spec.is_convergence() {
        return chunks::convergence(&holder, spec);
    }
    if spec.is_ensemble() {
        return chunks::ensemble(&holder, spec);
    }
    let mut observer = BufferObserver {
        job,
        pending: Vec::new(),
        last_flush: Instant::now(),
        published: false,
    };
    let outcome = sim::simulate(spec, &mut observer);
    observer.flush();
    RunResult {
        status: outcome.status.into(),
        summary: Some(outcome.summary),
        ..RunResult::empty()
    }
}

/// This thread's CPU time [s] (0 where the clock is not available).
fn thread_cpu_seconds() -> f64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid timespec for the call to write.
    if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut now) } != 0 {
        return 0.0;
    }
    now.tv_sec as f64 + now.tv_nsec as f64 * 1e-9
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    if let Some(text) = panic.downcast_ref::<&str>() {
        (*text).to_string()
    } else if let Some(text) = panic.downcast_ref::<String>() {
        text.clone()
    } else {
        "unknown panic".into()
    }
}

/// One worker thread: takes jobs from the queue until it closes.
///
/// The end of a run is stored on the runtime while the worker starts its next run: the
/// store's wait (the database's commit of the trajectory) does not leave the worker's core
/// idle. When the next job can be taken at once, its start is stored first (a one-row
/// update), then the end is handed to the store: the start would otherwise wait for the
/// end's write (SQLite has one writer), and the run is not begun before its start (its
/// attempt) is stored. At most one store of an end is under way a worker: the next run's
/// end waits for it, and so does the worker's own end (a shutdown closes the store only
/// after).
pub(super) fn worker(inner: Arc<Inner>) {
    let mut storing = None;
    let mut ended: Option<Ended> = None;
    loop {
        // With an end to store, only a job that can be taken now and was checked at its
        // submission (a claim that validates could take long) is claimed before it.
        let next = match &ended {
            Some(_) => inner.queue.try_pop(),
            None => None,
        };
        let next = match next {
            Some(job) if job.checked_spec().is_some() => Some(job),
            next => {
                if let Some(end) = ended.take() {
                    store_end(&inner, end, &mut storing);
                }
                next.or_else(|| inner.queue.pop())
            }
        };
        let Some(job) = next else {
            break;
        };
        let claimed = claim(&inner, &job);
        if let Some(end) = ended.take() {
            store_end(&inner, end, &mut storing);
        }
        match claimed {
            Some(claim) => ended = Some(run_claimed(&inner, job, claim)),
            None => inner.queue.done(&job),
        }
    }
    if let Some(end) = ended.take() {
        store_end(&inner, end, &mut storing);
    }
    wait_for(&inner, storing.take());
}

/// Waits for a store of the end of a run that a worker began.
fn wait_for(inner: &Inner, storing: Option<tokio::task::JoinHandle<()>>) {
    if let Some(task) = storing {
        if let Err(error) = wait_on_store(inner, task) {
            tracing::error!(%error, "storing the end of a run did not finish");
        }
    }
}

/// Blocks the worker on a store call, the wait counted
/// (`backstep_worker_store_wait_seconds_total`).
fn wait_on_store<T>(inner: &Inner, call: impl std::future::Future<Output = T>) -> T {
    let began = Instant::now();
    let answer = inner.runtime.block_on(call);
    inner.metrics.store_wait(began.elapsed().as_secs_f64());
    answer
}

/// A run's end that the worker has yet to hand to the store.
struct Ended {
    job: Arc<LiveJob>,
    generation: i64,
    end: End,
    trajectory: Option<store::Blob>,
}

/// A job's life on a worker: claim -> execute -> persist. Each step is one store call and
/// one update of the live job; the last runs beside the worker's next job
/// ([`store_end`]). This is the execute: the run of a claimed job, and its end.
fn run_claimed(inner: &Arc<Inner>, job: Arc<LiveJob>, claim: Claim) -> Ended {
    let generation = claim.generation;
    let end = execute_claimed(inner, &job, claim);
    // Encoded here, on the worker: the one copy of the samples the store needs, and the
    // runtime does not compute.
    let keep_samples = end.status != JobStatus::Interrupted && !job.is_study();
    let trajectory = keep_samples.then(|| job.samples.blob());
    Ended {
        job,
        generation,
        end,
        trajectory,
    }
}

/// The persist: hands a run's end to the store on the runtime, after the worker's last
/// one was stored.
fn store_end(inner: &Arc<Inner>, ended: Ended, storing: &mut Option<tokio::task::JoinHandle<()>>) {
    wait_for(inner, storing.take());
    let Ended {
        job,
        generation,
        end,
        trajectory,
    } = ended;
    let done = Done(Arc::clone(inner), job);
    *storing = Some(inner.runtime.spawn(async move {
        persist(&done.0, &done.1, generation, end, trajectory).await;
    }));
}

/// Gives a job back to the queue when its end is stored, or when the store's task ends
/// otherwise (a panic, the runtime's end): its owner may run another.
struct Done(Arc<Inner>, Arc<LiveJob>);

impl Drop for Done {
    fn drop(&mut self) {
        self.0.queue.done(&self.1);
    }
}

/// A job this worker holds: its checked spec (or why it no longer validates) and the
/// generation of its lease.
struct Claim {
    compiled: Result<Arc<Spec>, String>,
    generation: i64,
    attempts: u32,
}

/// Takes the job: queued -> running, in memory and in the store. None when the job is not
/// this worker's to run (cancelled while queued, a shutdown began, another replica holds
/// its lease).
fn claim(inner: &Arc<Inner>, job: &LiveJob) -> Option<Claim> {
    let id = job.id();
    // The spec as its submission checked it. A job queued again from the database (a
    // restart, or a claim of another replica's job) has only its input: it is validated
    // here, once; a spec accepted under other limits fails here.
    let compiled: Result<Arc<Spec>, String> = match job.checked_spec() {
        Some(spec) => Ok(spec),
        None => sim::validate(job.input().clone(), &inner.config.limits)
            .map(Arc::new)
            .map_err(|problems| {
                let reasons: Vec<String> = problems.iter().map(ToString::to_string).collect();
                format!(
                    "the stored spec does not pass validation any more: {}",
                    reasons.join("; ")
                )
            }),
    };
    let started_at = now_ms();
    let attempts = {
        let mut state = job.state();
        // Cancelled while queued; or taken just as a shutdown began: it stays queued.
        if state.status != JobStatus::Queued || !inner.accepting.load(Ordering::Acquire) {
            return None;
        }
        state.status = JobStatus::Running;
        state.started_at = Some(started_at);
        state.attempts += 1;
        state.runner = Some(inner.runner.clone());
        state.attempts
    };
    let generation = inner.generation(id).unwrap_or(0);
    if let (false, Ok(spec)) = (job.is_study(), &compiled) {
        job.samples.reserve(spec.sample_count() as usize);
    }
    job.samples.notify();
    inner.metrics.run_started();
    let marked = wait_on_store(
        inner,
        inner
            .store
            .mark_running(id, started_at, attempts, &inner.runner, generation),
    );
    match marked {
        Ok(true) => {}
        Ok(false) => {
            // Another replica claimed the job after this one's lease lapsed: it is theirs.
            tracing::warn!(%id, "a job's lease was lost before its run started; leaving it to the replica that holds it");
            inner.metrics.run_ended();
            job.samples.close();
            inner.forget(id);
            return None;
        }
        Err(error) => tracing::error!(%id, %error, "storing the start of a run"),
    }
    tracing::debug!(%id, attempts, "run started");
    Some(Claim {
        compiled,
        generation,
        attempts,
    })
}

/// Runs a claimed job (streaming it to other replicas on PostgreSQL, SPEC 6.7) and says
/// how it ended; a panic ends it `failed` with the panic's message.
fn execute_claimed(inner: &Arc<Inner>, job: &LiveJob, claim: Claim) -> End {
    let id = job.id();
    let publisher = relay::publish(inner, id, claim.generation);
    let began = Instant::now();
    let cpu = thread_cpu_seconds();
    let result = match &claim.compiled {
        Ok(spec) => std::panic::catch_unwind(AssertUnwindSafe(|| {
            execute(inner, job, spec, inner.config.workers.max(1))
        })),
        Err(reason) => {
            tracing::error!(%id, %reason, "a queued job no longer validates");
            Ok(RunResult {
                error: Some(reason.clone()),
                ..RunResult::empty()
            })
        }
    };
    // The compiled spec (its tables) leaves memory with the run.
    drop(claim.compiled);
    job.checked.lock().expect("checked spec lock").take();
    let seconds = began.elapsed().as_secs_f64();
    inner.metrics.run_cpu(thread_cpu_seconds() - cpu);
    inner.metrics.run_ended();

    let interrupted = job.stop.load(Ordering::Acquire) == STOP_INTERRUPT;
    let mut end = match result {
        // An interruption by a shutdown is not a failed attempt; the job runs again from
        // its start, so it keeps no result.
        Ok(run) if interrupted && run.status == JobStatus::Cancelled => End {
            attempts: claim.attempts - 1,
            ..End::without_result(JobStatus::Interrupted, None, claim.attempts)
        },
        // A sweep or tuning run keeps what it finished, cancelled or not (SPEC 6.5).
        Ok(run) => End::of_run(run, claim.attempts),
        Err(panic) => {
            // A panic is deterministic for a spec and seed: running again would repeat it.
            let message = format!("internal error: {}", panic_message(&*panic));
            tracing::error!(%id, %message, "run panicked");
            End::without_result(JobStatus::Failed, Some(message), claim.attempts)
        }
    };
    match end.status {
        JobStatus::Interrupted => end.finished_at = None,
        // A failed study has no result to keep.
        JobStatus::Failed => end.design = None,
        _ => {}
    }
    if let Some(runners) = &end.runners {
        // Written before the end, so that the finished job has them (fenced alike).
        if let Err(error) = inner.runtime.block_on(inner.store.record_runners(
            id,
            runners,
            Some(claim.generation),
        )) {
            tracing::warn!(%id, %error, "storing which replicas ran a study");
        }
    }
    if let Some(publisher) = publisher {
        inner.runtime.block_on(publisher.stop());
    }
    let steps = end.summary.as_ref().map_or(0, |s| s.steps);
    inner
        .metrics
        .finished(end.status, Some(seconds), steps, job.samples.len() as u64);
    tracing::info!(%id, status = end.status.as_str(), wall_ms = seconds * 1e3, steps, "run ended");
    end
}

/// How a run ended, owned: what the store records and the live job shows.
#[derive(Debug, Clone)]
struct End {
    status: JobStatus,
    finished_at: Option<i64>,
    summary: Option<Summary>,
    statistics: Option<Statistics>,
    convergence: Option<Convergence>,
    design: Option<study::design::Design>,
    error: Option<String>,
    attempts: u32,
    runners: Option<std::collections::BTreeMap<String, u64>>,
}

impl End {
    fn of_run(run: RunResult, attempts: u32) -> End {
        End {
            status: run.status,
            finished_at: Some(now_ms()),
            summary: run.summary,
            statistics: run.statistics,
            convergence: run.convergence,
            design: run.design,
            error: run.error,
            attempts,
            runners: run.runners,
        }
    }

    fn without_result(status: JobStatus, error: Option<String>, attempts: u32) -> End {
        End::of_run(
            RunResult {
                status,
                error,
                ..RunResult::empty()
            },
            attempts,
        )
    }

    /// The store's record of this end, with `trajectory` (and its length) when given.
    fn finish<'a>(&'a self, trajectory: Option<&'a store::Blob>) -> store::Finish<'a> {
        store::Finish {
            summary: self.summary.as_ref(),
            statistics: self.statistics.as_ref(),
            convergence: self.convergence.as_ref(),
            design: self.design.as_ref(),
            samples: trajectory.map_or(0, |t| t.samples as u64),
            last_t: trajectory.and_then(|t| t.last_t),
            trajectory,
            ..store::Finish::without_result(
                self.status,
                self.finished_at,
                self.error.as_deref(),
                self.attempts,
            )
        }
    }

    /// Shows the end to the job's readers and closes its stream.
    fn publish(&self, job: &LiveJob) {
        {
            let mut state = job.state();
            state.status = self.status;
            state.finished_at = self.finished_at;
            state.summary = self.summary.clone();
            state.statistics = self.statistics.clone();
            state.convergence = self.convergence.clone();
            state.error = self.error.clone();
            state.attempts = self.attempts;
            state.runners = self.runners.clone();
            state.design = self.design.clone();
        }
        job.samples.close();
    }
}

/// Stores how the job ended, then lets its readers learn of it: a job answered as ended is
/// one the database has, for every replica and command. The end is stored with its
/// trajectory; when that fails (a full disk, most likely) without it, its error saying
/// why; when that fails too, the job stays in memory with its final state (not shown
/// `running`) and a background task stores the end once there is room (its row says
/// `running` until then, so a restart runs it again: nothing is lost).
async fn persist(
    inner: &Arc<Inner>,
    job: &LiveJob,
    generation: i64,
    end: End,
    trajectory: Option<store::Blob>,
) {
    let id = job.id();
    let first = inner
        .store
        .finish_claimed(id, &end.finish(trajectory.as_ref()), Some(generation))
        .await;
    let (end, stored) = match first {
        Err(error) => {
            tracing::error!(%id, %error, "storing the end of a run; storing it without its trajectory");
            let end = End {
                error: Some(format!(
                    "{}the trajectory could not be stored ({error})",
                    error_note(end.error.as_deref())
                )),
                ..end
            };
            let stored = inner
                .store
                .finish_claimed(id, &end.finish(None), Some(generation))
                .await;
            (end, stored)
        }
        stored => (end, stored),
    };
    end.publish(job);
    match stored {
        Ok(true) => inner.forget(id),
        Ok(false) => {
            // Fencing (SPEC 6.7): this replica's lease lapsed and another claimed the job;
            // its result (the same, for the same spec and seed) is the one that counts.
            tracing::warn!(%id, "a job's lease was lost during its run; its result is left to the replica that holds it");
            inner.forget(id);
        }
        Err(error) => {
            tracing::error!(%id, %error, "storing the end of a run failed again; trying again in the background (a restart runs it again)");
            tokio::spawn(store_end_later(Arc::clone(inner), id, end));
        }
    }
}

/// Stores `end` (without its trajectory) once the database takes it (after a gc, a
/// deletion or a freed disk), trying again with a growing pause up to 30 s; the job leaves
/// memory then. Stops when the store closes (a shutdown): the row still says `running`,
/// so the next start runs the job again.
async fn store_end_later(inner: Arc<Inner>, id: Uuid, end: End) {
    let mut pause = Duration::from_millis(500);
    loop {
        tokio::time::sleep(pause).await;
        if inner.store.is_closed() {
            return;
        }
        let generation = inner.generation(id);
        match inner
            .store
            .finish_claimed(id, &end.finish(None), generation)
            .await
        {
            Ok(false) => {
                // Another replica claimed the job meanwhile (SPEC 6.7): its end counts.
                inner.forget(id);
                return;
            }
            Ok(true) => {
                inner.forget(id);
                tracing::info!(%id, "the end of a run is stored at last");
                return;
            }
            Err(error) => {
                tracing::debug!(%id, %error, "the database still takes no end of run");
                pause = (pause * 2).min(Duration::from_secs(30));
            }
        }
    }
}

/// An existing error message followed by "; ", or nothing.
fn error_note(error: Option<&str>) -> String {
    error.map_or_else(String::new, |e| format!("{e}; "))
}
