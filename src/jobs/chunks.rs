//! Studies in chunks (SPEC 6.7). The replica that holds a study job cuts its plan
//! ([`crate::study::plan`]) into chunks in the database, then claims and runs them one
//! after the other on its worker's threads, storing each chunk's results; on PostgreSQL,
//! replicas with nothing else to do claim chunks of the same study ([`help`]). The holder
//! reads back what the others stored, reports progress from every result it has, and
//! reduces once every chunk is done, in item order: the statistics are bit-identical
//! whoever ran which member, and a replica that dies loses at most the chunk it ran
//! (its lease lapses and the chunk is claimed again), never the chunks already stored.

use std::collections::{BTreeMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use uuid::Uuid;

use super::model::RunResult;
use super::store::chunks::ClaimedChunk;
use super::{now_ms, Inner, JobStatus, LiveJob};
use crate::sim::Spec;
use crate::study;
use crate::study::any_plan::AnyPlan;
use crate::study::design::Design;
use crate::study::plan::{self, Plan};

/// How often the holder looks for chunks stored by others while it has none to run.
const POLL_INTERVAL: Duration = Duration::from_millis(100);
/// The longest pause between two tries of a database that does not answer.
const RETRY_MAX: Duration = Duration::from_secs(5);

/// A study job being run by the replica that holds it, on `threads` threads: the executor
/// ([`plan::Executor`]) of the service's studies. After a complete run, `runners` says how
/// many items each replica ran.
pub(super) struct Holder<'a> {
    pub inner: &'a Inner,
    pub job: &'a LiveJob,
    pub threads: usize,
    pub runners: Mutex<Option<BTreeMap<String, u64>>>,
}

impl<'a> Holder<'a> {
    pub fn new(inner: &'a Inner, job: &'a LiveJob, threads: usize) -> Holder<'a> {
        Holder {
            inner,
            job,
            threads,
            runners: Mutex::new(None),
        }
    }

    /// How many items each replica ran, once every chunk is done.
    fn runners(&self) -> Option<BTreeMap<String, u64>> {
        self.runners.lock().expect("study runners").take()
    }
}

impl plan::Executor for Holder<'_> {
    /// Runs every item of `plan` in chunks; `progress(results, done)` is called at most
    /// four times a second while results arrive (from this replica or others), and once at
    /// the end.
    fn execute<P: Plan>(
        &self,
        plan: &P,
        progress: plan::Progress<'_, P::Item>,
    ) -> plan::Ran<P::Item> {
        let (results, complete, runners) = self.run(plan, self.threads, progress);
        if complete {
            *self.runners.lock().expect("study runners") = Some(runners);
        }
        plan::Ran { results, complete }
    }
}

impl Holder<'_> {
    /// Runs `op` against the database until it answers, pausing longer each time (up to
    /// [`RETRY_MAX`]); None when the job was stopped meanwhile.
    fn retry<T, F>(&self, what: &str, op: impl Fn() -> F) -> Option<T>
    where
        F: std::future::Future<Output = sqlx::Result<T>>,
    {
        let mut pause = Duration::from_millis(100);
        loop {
            match self.inner.runtime.block_on(op()) {
                Ok(value) => return Some(value),
                Err(error) => {
                    tracing::warn!(id = %self.job.id(), %error, what, "a study's database step failed; trying again")
                }
            }
            if self.wait(pause) {
                return None;
            }
            pause = (pause * 2).min(RETRY_MAX);
        }
    }

    /// Sleeps up to `pause`; true when the job was stopped meanwhile.
    fn wait(&self, pause: Duration) -> bool {
        let until = Instant::now() + pause;
        while Instant::now() < until {
            if self.job.halt.load(Ordering::Acquire) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20).min(pause));
        }
        self.job.halt.load(Ordering::Acquire)
    }

    /// [`plan::Executor::execute`]: the results in item order, whether every chunk is done,
    /// and how many items each replica ran.
    #[allow(clippy::type_complexity)]
    fn run<P: Plan>(
        &self,
        plan: &P,
        threads: usize,
        progress: plan::Progress<'_, P::Item>,
    ) -> (Vec<Option<P::Item>>, bool, BTreeMap<String, u64>) {
        let id = self.job.id();
        let store = &self.inner.store;
        let total = plan.items();
        let results: Mutex<Vec<Option<P::Item>>> = Mutex::new(vec![None; total]);
        let mut last_report = Instant::now();
        let report = |last: &mut Instant, force: bool| {
            if force || last.elapsed() >= plan::PROGRESS_INTERVAL {
                let results = results.lock().expect("study results");
                let done = results.iter().filter(|r| r.is_some()).count();
                progress(&results, done);
                *last = Instant::now();
            }
        };
        let size = plan::chunk_size(total, threads);
        let mut complete = false;
        let mut loaded: HashSet<i64> = HashSet::new();
        if self
            .retry("creating chunks", || store.create_chunks(id, total, size))
            .is_some()
        {
            // What this and other replicas stored, read back once per chunk.
            while let Some((done, chunks)) = self.retry("reading chunks", || store.done_chunks(id))
            {
                let new: Vec<_> = done
                    .into_iter()
                    .filter(|c| !loaded.contains(&c.chunk))
                    .collect();
                for chunk in &new {
                    let Some(bytes) =
                        self.retry("reading a chunk", || store.chunk_result(id, chunk.chunk))
                    else {
                        break;
                    };
                    match bytes.and_then(|b| plan::decode_chunk(plan, &b, chunk.count)) {
                        Some(items) if chunk.first + items.len() <= total => {
                            let mut results = results.lock().expect("study results");
                            for (k, item) in items.into_iter().enumerate() {
                                results[chunk.first + k] = Some(item);
                            }
                            loaded.insert(chunk.chunk);
                        }
                        _ => {
                            tracing::error!(%id, chunk = chunk.chunk, "a stored chunk cannot be read back; running it again");
                            let _ = self
                                .retry("resetting a chunk", || store.reset_chunk(id, chunk.chunk));
                        }
                    }
                }
                if loaded.len() as i64 == chunks {
                    complete = true;
                    break;
                }
                report(&mut last_report, false);
                if self.job.halt.load(Ordering::Acquire) {
                    break;
                }
                let lease = self.inner.lease();
                let Some(claimed) = self.retry("claiming a chunk", || {
                    store.claim_chunk(Some(id), &lease, now_ms())
                }) else {
                    break;
                };
                let Some(claimed) = claimed else {
                    // Every chunk left runs elsewhere: wait for what they store.
                    if self.wait(POLL_INTERVAL) {
                        break;
                    }
                    continue;
                };
                let range = claimed.first..claimed.first + claimed.count;
                let last = Mutex::new(last_report);
                let ran = plan::run_range(
                    plan,
                    range.clone(),
                    threads,
                    &self.job.halt,
                    &|index, item| {
                        results.lock().expect("study results")[index] = Some(item);
                        if let Ok(mut last) = last.try_lock() {
                            report(&mut last, false);
                        }
                    },
                );
                last_report = last.into_inner().expect("progress clock");
                if !ran {
                    let _ = self.inner.runtime.block_on(store.release_chunk(&claimed));
                    break;
                }
                let blob = {
                    let results = results.lock().expect("study results");
                    let items: Vec<P::Item> = results[range].iter().flatten().cloned().collect();
                    plan::encode_chunk(plan, &items)
                };
                let runner = &self.inner.runner;
                match self.retry("storing a chunk", || {
                    store.finish_chunk(&claimed, runner, &blob)
                }) {
                    Some(true) => {
                        loaded.insert(claimed.chunk);
                    }
                    // Claimed again by another replica after this one's lease lapsed:
                    // its result (the same) is read back once stored.
                    Some(false) => {}
                    None => break,
                }
            }
        }
        let runners = if complete {
            self.retry("reading who ran the chunks", || store.chunk_runners(id))
                .unwrap_or_default()
        } else {
            BTreeMap::new()
        };
        report(&mut last_report, true);
        (
            results.into_inner().expect("study results"),
            complete,
            runners,
        )
    }
}

/// The status of a study that ran every item or was stopped.
fn status(complete: bool) -> JobStatus {
    if complete {
        JobStatus::Completed
    } else {
        JobStatus::Cancelled
    }
}

/// Shows a study's progress (`done` of `total` runs) to the job's readers, with `update`
/// applied to its state.
fn show_progress(
    job: &LiveJob,
    done: usize,
    total: Option<usize>,
    update: impl FnOnce(&mut super::live::JobState),
) {
    {
        let mut state = job.state();
        let total = total.unwrap_or_else(|| state.runs.map_or(0, |(_, runs)| runs));
        state.runs = Some((done, total));
        update(&mut state);
        state.progress_version += 1;
    }
    job.samples.notify();
}

/// An ensemble or comparison (SPEC 5.5) in chunks; its running statistics (without bands)
/// go to the job's readers.
pub(super) fn ensemble(holder: &Holder<'_>, spec: &Spec) -> RunResult {
    let plan = study::EnsemblePlan::new(spec);
    let report = study::run_on(holder, &plan, &|done, statistics| {
        show_progress(holder.job, done, None, |state| {
            state.statistics = Some(statistics.clone())
        })
    });
    let complete = report.status == crate::sim::Status::Completed;
    RunResult {
        status: status(complete),
        statistics: Some(report.statistics),
        runners: holder.runners(),
        ..RunResult::empty()
    }
}

/// A convergence study (SPEC 6.3) in chunks; progress (runs done of members times levels)
/// goes to the job's readers without statistics.
pub(super) fn convergence(holder: &Holder<'_>, spec: &Spec) -> RunResult {
    let levels = spec.numerics.convergence_levels.unwrap_or(1);
    let plan = study::convergence::ConvergencePlan::new(spec, levels);
    let report = study::convergence::convergence_on(holder, &plan, &|done, total| {
        show_progress(holder.job, done, Some(total), |_| {})
    });
    RunResult {
        status: status(report.convergence.is_some()),
        convergence: report.convergence,
        runners: holder.runners(),
        ..RunResult::empty()
    }
}

/// A sweep (SPEC 6.5) in chunks: progress in member runs, and the points whose members
/// all have results in the job's state as they complete.
pub(super) fn sweep(holder: &Holder<'_>, spec: &Spec) -> RunResult {
    let plan = study::sweep::SweepPlan::new(spec, &holder.inner.config.limits);
    let report = study::sweep::sweep_on(holder, &plan, &|done, total, points| {
        show_progress(holder.job, done, Some(total), |state| {
            if let Some(points) = points {
                state.design = Some(Design::Sweep(points));
            }
        })
    });
    RunResult {
        status: status(report.status == crate::sim::Status::Completed),
        design: Some(Design::Sweep(report.sweep)),
        runners: holder.runners(),
        ..RunResult::empty()
    }
}

/// A chunk this replica runs for a study it does not hold.
pub(super) struct Helping {
    pub chunk: ClaimedChunk,
    pub cancel: Arc<AtomicBool>,
}

/// On PostgreSQL, while this replica has nothing else to run: claims a chunk of any
/// running study and runs it on a thread of its own with the pool's thread count, stores
/// its result, and claims the next while the replica stays idle. One chunk at a time; the
/// lease loop renews its lease, and stops it when the study ended or the chunk was
/// claimed again ([`watch`]). Answers whether a chunk was claimed.
pub(super) async fn help(inner: &Arc<Inner>) -> sqlx::Result<bool> {
    if inner.helping.lock().expect("helping lock").is_some() {
        return Ok(false);
    }
    let Some(claimed) = inner
        .store
        .claim_chunk(None, &inner.lease(), now_ms())
        .await?
    else {
        return Ok(false);
    };
    let cancel = Arc::new(AtomicBool::new(false));
    *inner.helping.lock().expect("helping lock") = Some(Helping {
        chunk: claimed.clone(),
        cancel: Arc::clone(&cancel),
    });
    let worker = Arc::clone(inner);
    let given = claimed.clone();
    let spawned = std::thread::Builder::new()
        .name("backstep-chunk".into())
        .stack_size(8 << 20)
        .spawn(move || help_from(&worker, given, cancel));
    if let Err(error) = spawned {
        *inner.helping.lock().expect("helping lock") = None;
        inner.store.release_chunk(&claimed).await?;
        tracing::warn!(%error, "starting a thread for a chunk");
        return Ok(false);
    }
    Ok(true)
}

/// The helper thread: runs `claimed`, then each next chunk it can claim while the
/// replica has no job of its own to run.
fn help_from(inner: &Arc<Inner>, mut claimed: ClaimedChunk, mut cancel: Arc<AtomicBool>) {
    let threads = inner.config.workers.max(1);
    loop {
        let result = match study_spec(inner, claimed.job) {
            Ok(spec) => {
                // A panic is the spec's (the holder meets it too, and fails the job): the
                // chunk goes back to be run there.
                let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    AnyPlan::of(&spec, &inner.config.limits).and_then(|plan| {
                        plan.run_chunk(
                            claimed.first..claimed.first + claimed.count,
                            threads,
                            &cancel,
                        )
                    })
                }));
                ran.unwrap_or_else(|_| {
                    tracing::error!(id = %claimed.job, chunk = claimed.chunk, "a chunk of a study panicked here; giving it back");
                    None
                })
            }
            Err(reason) => {
                tracing::warn!(id = %claimed.job, reason, "cannot help with a study; giving its chunk back");
                None
            }
        };
        let stored = match result {
            Some(blob) => {
                inner
                    .runtime
                    .block_on(inner.store.finish_chunk(&claimed, &inner.runner, &blob))
            }
            None => inner
                .runtime
                .block_on(inner.store.release_chunk(&claimed))
                .map(|()| false),
        };
        match stored {
            Ok(true) => {
                tracing::debug!(id = %claimed.job, chunk = claimed.chunk, "ran a chunk of a study held elsewhere")
            }
            Ok(false) => {}
            Err(error) => {
                tracing::warn!(id = %claimed.job, %error, "storing a chunk run for another replica; its lease will lapse")
            }
        }
        let idle = inner.accepting.load(Ordering::Acquire)
            && !cancel.load(Ordering::Acquire)
            && inner.queue.depth() + inner.metrics.running() == 0;
        let next = if idle {
            inner
                .runtime
                .block_on(inner.store.claim_chunk(None, &inner.lease(), now_ms()))
                .ok()
                .flatten()
        } else {
            None
        };
        let mut helping = inner.helping.lock().expect("helping lock");
        match next {
            Some(next) if inner.accepting.load(Ordering::Acquire) => {
                cancel = Arc::new(AtomicBool::new(false));
                *helping = Some(Helping {
                    chunk: next.clone(),
                    cancel: Arc::clone(&cancel),
                });
                claimed = next;
            }
            Some(next) => {
                // A shutdown began meanwhile: the chunk goes back.
                *helping = None;
                drop(helping);
                let _ = inner.runtime.block_on(inner.store.release_chunk(&next));
                return;
            }
            None => {
                *helping = None;
                return;
            }
        }
    }
}

/// Stops the chunk this replica helps with when its study ended or another replica
/// claimed it (its lease lapsed); called at each turn of the lease loop.
pub(super) async fn watch(inner: &Inner) {
    let helping = inner
        .helping
        .lock()
        .expect("helping lock")
        .as_ref()
        .map(|h| (h.chunk.clone(), Arc::clone(&h.cancel)));
    if let Some((chunk, cancel)) = helping {
        if let Ok(false) = inner.store.chunk_held(&chunk).await {
            cancel.store(true, Ordering::Release);
        }
    }
}

/// Stops the chunk this replica helps with (a shutdown); its lease is given back with
/// the others'.
pub(super) fn stop_helping(inner: &Inner) {
    if let Some(helping) = inner.helping.lock().expect("helping lock").as_ref() {
        helping.cancel.store(true, Ordering::Release);
    }
}

/// The checked spec of study `id` (on the helper thread), validated once on this replica
/// and kept by id, as a replica helps with one study chunk after chunk.
fn study_spec(inner: &Inner, id: Uuid) -> Result<Arc<Spec>, String> {
    if let Some(spec) = inner.held.cached_spec(id) {
        return Ok(spec);
    }
    let record = inner
        .runtime
        .block_on(inner.store.get(id))
        .map_err(|e| e.to_string())?
        .ok_or("the job is gone")?;
    let input = record.spec.ok_or("the job's spec is damaged")?;
    let spec =
        crate::sim::validate((*input).clone(), &inner.config.limits).map_err(|problems| {
            format!(
                "the spec does not validate here: {} problems",
                problems.len()
            )
        })?;
    let spec = Arc::new(spec);
    inner.held.cache_spec(id, &spec);
    Ok(spec)
}
