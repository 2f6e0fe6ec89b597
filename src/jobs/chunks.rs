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

use super::store::chunks::ClaimedChunk;
use super::{now_ms, Inner, JobStatus, LiveJob};
use crate::sim::Spec;
use crate::study::any_plan::AnyPlan;
use crate::study::design::Design;
use crate::study::plan::{self, Plan};
use crate::study::{self, Statistics};

/// The shortest interval between two progress reports of a study.
const PROGRESS_INTERVAL: Duration = Duration::from_millis(250);
/// How often the holder looks for chunks stored by others while it has none to run.
const POLL_INTERVAL: Duration = Duration::from_millis(100);
/// The longest pause between two tries of a database that does not answer.
const RETRY_MAX: Duration = Duration::from_secs(5);

/// What a chunked study left: the result of every item that ran (in item order), whether
/// every item ran, and how many items each replica ran.
pub(super) struct Chunked<T> {
    pub results: Vec<Option<T>>,
    pub complete: bool,
    pub runners: BTreeMap<String, u64>,
}

/// Told of a study's results so far (in item order) and how many there are.
pub(super) type Progress<'a, T> = &'a (dyn Fn(&[Option<T>], usize) + Sync);

/// A study job being run by the replica that holds it.
pub(super) struct Holder<'a> {
    pub inner: &'a Inner,
    pub job: &'a LiveJob,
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

    /// Runs every item of `plan` in chunks; `progress(results, done)` is called at most
    /// four times a second while results arrive, and once at the end.
    pub fn run<P: Plan>(
        &self,
        plan: &P,
        threads: usize,
        progress: Progress<'_, P::Item>,
    ) -> Chunked<P::Item> {
        let id = self.job.id();
        let store = &self.inner.store;
        let total = plan.items();
        let results: Mutex<Vec<Option<P::Item>>> = Mutex::new(vec![None; total]);
        let mut last_report = Instant::now();
        let report = |last: &mut Instant, force: bool| {
            if force || last.elapsed() >= PROGRESS_INTERVAL {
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
        Chunked {
            results: results.into_inner().expect("study results"),
            complete,
            runners,
        }
    }
}

/// An ensemble or comparison (SPEC 5.5) in chunks; its running statistics (without bands)
/// go to the job's readers.
pub(super) fn ensemble(
    holder: &Holder<'_>,
    spec: &Spec,
    threads: usize,
) -> super::model::RunResult {
    let plan = study::EnsemblePlan::new(spec);
    let job = holder.job;
    let chunked = holder.run(&plan, threads, &|results, done| {
        let statistics = plan.statistics(results, false);
        {
            let mut state = job.state();
            let runs = state.runs.map_or(0, |(_, runs)| runs);
            state.runs = Some((done, runs));
            state.statistics = Some(statistics);
            state.progress_version += 1;
        }
        job.samples.notify();
    });
    let statistics: Statistics = plan.statistics(&chunked.results, true);
    super::model::RunResult {
        status: if chunked.complete {
            JobStatus::Completed
        } else {
            JobStatus::Cancelled
        },
        statistics: Some(statistics),
        runners: chunked.complete.then_some(chunked.runners),
        ..super::model::RunResult::empty()
    }
}

/// A convergence study (SPEC 6.3) in chunks; progress (runs done of members times levels)
/// goes to the job's readers without statistics.
pub(super) fn convergence(
    holder: &Holder<'_>,
    spec: &Spec,
    threads: usize,
) -> super::model::RunResult {
    let levels = spec.numerics.convergence_levels.unwrap_or(1);
    let plan = study::convergence::ConvergencePlan::new(spec, levels);
    let job = holder.job;
    let total = plan.items();
    let chunked = holder.run(&plan, threads, &|_, done| {
        {
            let mut state = job.state();
            state.runs = Some((done, total));
            state.progress_version += 1;
        }
        job.samples.notify();
    });
    let convergence = chunked
        .complete
        .then(|| plan.reduce(&chunked.results))
        .flatten();
    super::model::RunResult {
        status: if convergence.is_some() {
            JobStatus::Completed
        } else {
            JobStatus::Cancelled
        },
        convergence,
        runners: chunked.complete.then_some(chunked.runners),
        ..super::model::RunResult::empty()
    }
}

/// A sweep (SPEC 6.5) in chunks: progress in member runs, and the points whose members
/// all have results in the job's state as they complete.
pub(super) fn sweep(holder: &Holder<'_>, spec: &Spec, threads: usize) -> super::model::RunResult {
    let plan = study::sweep::SweepPlan::new(spec, &holder.inner.config.limits);
    let job = holder.job;
    let total = plan.items();
    let reported: Mutex<Vec<bool>> = Mutex::new(vec![false; plan.point_count()]);
    let chunked = holder.run(&plan, threads, &|results, done| {
        let mut reported = reported.lock().expect("reported points");
        let mut grew = false;
        for (p, seen) in reported.iter_mut().enumerate() {
            if !*seen && results[plan.point_items(p)].iter().all(Option::is_some) {
                *seen = true;
                grew = true;
            }
        }
        {
            let mut state = job.state();
            state.runs = Some((done, total));
            state.progress_version += 1;
            if grew {
                state.design = Some(Design::Sweep(plan.reduce(results)));
            }
        }
        job.samples.notify();
    });
    super::model::RunResult {
        status: if chunked.complete {
            JobStatus::Completed
        } else {
            JobStatus::Cancelled
        },
        design: Some(Design::Sweep(plan.reduce(&chunked.results))),
        runners: chunked.complete.then_some(chunked.runners),
        ..super::model::RunResult::empty()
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
    if let Some(spec) = inner.cached_spec(id) {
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
    inner.cache_spec(id, &spec);
    Ok(spec)
}
