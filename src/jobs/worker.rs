//! The worker threads: each takes a job from the queue and runs it, claim -> execute ->
//! persist, never on the async runtime; the end of a run is stored before its readers
//! learn of it.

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

/// Samples are published to readers in batches of at most this many...
const FLUSH_SAMPLES: usize = 256;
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
    let holder = chunks::Holder { inner, job };
    if spec.is_design() {
        if spec.input.tune.is_none() {
            return chunks::sweep(&holder, spec, threads);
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
        return chunks::convergence(&holder, spec, threads);
    }
    if spec.is_ensemble() {
        return chunks::ensemble(&holder, spec, threads);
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
pub(super) fn worker(inner: Arc<Inner>) {
    while let Some(job) = inner.queue.pop() {
        run_job(&inner, &job);
        inner.queue.done(&job);
    }
}

fn run_job(inner: &Arc<Inner>, job: &LiveJob) {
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
            return;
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
    match inner.runtime.block_on(inner.store.mark_running(
        id,
        started_at,
        attempts,
        &inner.runner,
        generation,
    )) {
        Ok(true) => {}
        Ok(false) => {
            // Another replica claimed the job after this one's lease lapsed: it is theirs.
            tracing::warn!(%id, "a job's lease was lost before its run started; leaving it to the replica that holds it");
            inner.metrics.run_ended();
            job.samples.close();
            inner.forget(id);
            return;
        }
        Err(error) => tracing::error!(%id, %error, "storing the start of a run"),
    }
    // On PostgreSQL, other replicas stream the run from the database (SPEC 6.7).
    let publisher = relay::publish(inner, id, generation);
    tracing::debug!(%id, attempts, "run started");
    let began = Instant::now();
    let result = match &compiled {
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
    drop(compiled);
    job.checked.lock().expect("checked spec lock").take();
    let seconds = began.elapsed().as_secs_f64();
    inner.metrics.run_ended();

    let interrupted = job.stop.load(Ordering::Acquire) == STOP_INTERRUPT;
    let (status, summary, statistics, convergence, error, runners) = match result {
        Ok(run) if interrupted && run.status == JobStatus::Cancelled => {
            (JobStatus::Interrupted, None, None, None, None, None)
        }
        Ok(run) => {
            // A sweep or tuning run keeps what it finished, cancelled or not (SPEC 6.5).
            job.state().design = run.design;
            (
                run.status,
                run.summary,
                run.statistics,
                run.convergence,
                run.error,
                run.runners,
            )
        }
        Err(panic) => {
            // A panic is deterministic for a spec and seed: running again would repeat it.
            let message = format!("internal error: {}", panic_message(&*panic));
            tracing::error!(%id, %message, "run panicked");
            (JobStatus::Failed, None, None, None, Some(message), None)
        }
    };
    if let Some(runners) = &runners {
        // Written before the end, so that the finished job has them (fenced alike).
        if let Err(error) =
            inner
                .runtime
                .block_on(inner.store.record_runners(id, runners, Some(generation)))
        {
            tracing::warn!(%id, %error, "storing which replicas ran a study");
        }
    }
    let finished_at = now_ms();
    let attempts = if status == JobStatus::Interrupted {
        // An interruption by a shutdown is not a failed attempt.
        attempts - 1
    } else {
        attempts
    };
    // The job's readers learn of its end once it is stored (or storing it failed): a job
    // answered as ended is one the database has, for every replica and command.
    let publish_end = |error: Option<String>| {
        {
            let mut state = job.state();
            state.status = status;
            state.finished_at = (status != JobStatus::Interrupted).then_some(finished_at);
            state.summary = summary.clone();
            state.statistics = statistics.clone();
            state.convergence = convergence.clone();
            state.error = error;
            state.attempts = attempts;
            state.runners = runners.clone();
        }
        job.samples.close();
    };
    // An interrupted study runs again from its start; a failed one has no result.
    let design = {
        let mut state = job.state();
        if matches!(status, JobStatus::Interrupted | JobStatus::Failed) {
            state.design = None;
        }
        state.design.clone()
    };
    if let Some(publisher) = publisher {
        inner.runtime.block_on(publisher.stop());
    }
    let steps = summary.as_ref().map_or(0, |s| s.steps);
    inner
        .metrics
        .finished(status, Some(seconds), steps, job.samples.len() as u64);

    let keep_samples = status != JobStatus::Interrupted && !job.is_study();
    let trajectory = keep_samples.then(|| job.samples.snapshot());
    let finish = store::Finish {
        status,
        finished_at: (status != JobStatus::Interrupted).then_some(finished_at),
        summary: summary.as_ref(),
        statistics: statistics.as_ref(),
        convergence: convergence.as_ref(),
        design: design.as_ref(),
        error: error.as_deref(),
        attempts,
        samples: if keep_samples {
            job.samples.len() as u64
        } else {
            0
        },
        last_t: if keep_samples {
            job.samples.last_t()
        } else {
            None
        },
        trajectory: trajectory.as_ref(),
    };
    let stored = inner
        .runtime
        .block_on(inner.store.finish_claimed(id, &finish, Some(generation)));
    if let Ok(false) = stored {
        // Fencing (SPEC 6.7): this replica's lease lapsed and another claimed the job; its
        // result (the same, for the same spec and seed) is the one that counts.
        tracing::warn!(%id, "a job's lease was lost during its run; its result is left to the replica that holds it");
        publish_end(error.clone());
        inner.forget(id);
        return;
    }
    if let Err(ref error) = stored {
        // A full disk, most likely: store how the job ended without its trajectory.
        tracing::error!(%id, %error, "storing the end of a run; storing it without its trajectory");
        let note = format!(
            "{}the trajectory could not be stored ({error})",
            error_note(finish.error)
        );
        let without = finish.without_trajectory(&note);
        let stored_again =
            inner
                .runtime
                .block_on(inner.store.finish_claimed(id, &without, Some(generation)));
        publish_end(Some(note.clone()));
        if let Err(error) = stored_again {
            // The job stays in memory with its final state (it is not shown `running`),
            // and its end is stored as soon as there is room again; its row says
            // `running` until then, so a restart runs it again: nothing is lost.
            tracing::error!(%id, %error, "storing the end of a run failed again; trying again in the background (a restart runs it again)");
            let end = StoredEnd {
                status,
                finished_at: without.finished_at,
                summary: summary.clone(),
                statistics: statistics.clone(),
                convergence: convergence.clone(),
                design: design.clone(),
                error: note,
                attempts,
            };
            inner
                .runtime
                .spawn(store_end_later(Arc::clone(inner), id, end));
            return;
        }
    }
    if stored.is_ok() {
        publish_end(error.clone());
    }
    inner.forget(id);
    tracing::info!(%id, status = status.as_str(), wall_ms = seconds * 1e3, steps, "run ended");
}

/// The end of a run, without its trajectory, that waits for room in the database.
struct StoredEnd {
    status: JobStatus,
    finished_at: Option<i64>,
    summary: Option<Summary>,
    statistics: Option<Statistics>,
    convergence: Option<Convergence>,
    design: Option<study::design::Design>,
    error: String,
    attempts: u32,
}

/// Stores `end` once the database takes it (after a gc, a deletion or a freed disk),
/// trying again with a growing pause up to 30 s; the job leaves memory then. Stops when
/// the store closes (a shutdown): the row still says `running`, so the next start runs
/// the job again.
async fn store_end_later(inner: Arc<Inner>, id: Uuid, end: StoredEnd) {
    let mut pause = Duration::from_millis(500);
    loop {
        tokio::time::sleep(pause).await;
        if inner.store.is_closed() {
            return;
        }
        let finish = store::Finish {
            summary: end.summary.as_ref(),
            statistics: end.statistics.as_ref(),
            convergence: end.convergence.as_ref(),
            design: end.design.as_ref(),
            ..store::Finish::without_result(
                end.status,
                end.finished_at,
                Some(&end.error),
                end.attempts,
            )
        };
        let generation = inner.generation(id);
        match inner.store.finish_claimed(id, &finish, generation).await {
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
